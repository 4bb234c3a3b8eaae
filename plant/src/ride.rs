//! Sperling's ride index W_z of a vertical acceleration history (docs/MODEL.md §10.5), as
//! maglev field tests report it beside the peak acceleration.
//!
//! For a harmonic of amplitude b (cm/s²) at f (Hz), W = 0.896 (b³ F(f)/f)^(1/10), with the
//! vertical frequency weighting F(f) = 0.325 f² (0.5–5.9 Hz), 400/f² (5.9–20 Hz), 1 above 20 Hz;
//! the harmonics of a record combine as W_z = (Σ W_i¹⁰)^(1/10) (Garg & Dukkipati, Dynamics of
//! Railway Vehicle Systems, 1984, §10; the form of GB 5599). The harmonics are the amplitude
//! spectrum of consecutive windows of [`WINDOW_S`] (0.2 Hz apart), 0.5–30 Hz; the index of a run
//! is its largest window's. A sum over spectral lines depends on their spacing, so the window is
//! fixed: indices of runs of any length compare.

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// The window W_z is evaluated over (s).
pub const WINDOW_S: f64 = 5.0;
/// The band summed (Hz).
pub const BAND_HZ: (f64, f64) = (0.5, 30.0);

/// Sperling's vertical frequency weighting F(f).
pub fn weighting(f: f64) -> f64 {
    if f < 5.9 {
        0.325 * f * f
    } else if f < 20.0 {
        400.0 / (f * f)
    } else {
        1.0
    }
}

/// W_z of one sinusoid of amplitude `amplitude_m_s2` at `f` Hz.
pub fn of_harmonic(amplitude_m_s2: f64, f: f64) -> f64 {
    let b = 100.0 * amplitude_m_s2;
    0.896 * (b.powi(3) * weighting(f) / f).powf(0.1)
}

/// W_z of a vertical acceleration history sampled every `dt` s: the largest over its whole
/// windows of [`WINDOW_S`] (the whole record if shorter). `None` for an empty record.
pub fn sperling_wz(acc_m_s2: &[f64], dt: f64) -> Option<f64> {
    if acc_m_s2.is_empty() {
        return None;
    }
    let n = ((WINDOW_S / dt).round() as usize).clamp(1, acc_m_s2.len());
    let fft = FftPlanner::<f64>::new().plan_fft_forward(n);
    let mut buf = vec![Complex::new(0.0, 0.0); n];
    let df = 1.0 / (n as f64 * dt);
    acc_m_s2
        .chunks_exact(n)
        .map(|w| {
            let mean = w.iter().sum::<f64>() / n as f64;
            for (b, a) in buf.iter_mut().zip(w) {
                *b = Complex::new(a - mean, 0.0);
            }
            fft.process(&mut buf);
            let sum: f64 = (1..=n / 2)
                .map(|i| (i as f64 * df, 2.0 * buf[i].norm() / n as f64))
                .filter(|(f, _)| (BAND_HZ.0..=BAND_HZ.1).contains(f))
                .map(|(f, b)| of_harmonic(b, f).powi(10))
                .sum();
            sum.powf(0.1)
        })
        .reduce(f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sinusoid_has_the_index_of_its_harmonic_and_the_sum_adds_tenth_powers() {
        let dt = 1e-3;
        // 0.2 m/s² at 1.2 Hz (a whole number of cycles in 5 s), and 0.1 m/s² at 8 Hz.
        let one: Vec<f64> = (0..10_000)
            .map(|i| 0.2 * (2.0 * std::f64::consts::PI * 1.2 * i as f64 * dt).sin())
            .collect();
        let w = sperling_wz(&one, dt).unwrap();
        let expected = of_harmonic(0.2, 1.2);
        assert!((w - expected).abs() < 1e-9 * expected, "{w} vs {expected}");
        // By hand: b = 20 cm/s², F = 0.325·1.44: 0.896 (8000·0.468/1.2)^0.1 = 2.003.
        assert!((expected - 2.003).abs() < 1e-3, "{expected}");
        let two: Vec<f64> = one
            .iter()
            .enumerate()
            .map(|(i, a)| a + 0.1 * (2.0 * std::f64::consts::PI * 8.0 * i as f64 * dt).sin())
            .collect();
        let w2 = sperling_wz(&two, dt).unwrap();
        let sum = (expected.powi(10) + of_harmonic(0.1, 8.0).powi(10)).powf(0.1);
        assert!((w2 - sum).abs() < 1e-9 * sum, "{w2} vs {sum}");
        assert!(sperling_wz(&[], dt).is_none());
    }
}
