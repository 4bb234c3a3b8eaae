//! A linear plant under sampled state feedback with one integrator — the levitation loop of
//! either model, linearised — and what timing does to it: its poles, the same loop with an
//! added transport delay, the delay margin, the phase margin, and the longest period it stays
//! stable at with its gains fixed. The analysis `maglev-plant params` prints and the margins
//! predict from.
//!
//! Plant `ẋ = A x + B u` (n states, one input), held over each period T (zero-order hold).
//! Controller, per sample: `u_n = −k_x·x_n − k_c c_n`, `c_{n+1} = c_n + T (c·x_n)`. A transport
//! delay `D = kT + τ` (`0 ≤ τ < T`) means the input acting in period n is `u_{n−k−1}` until τ
//! and `u_{n−k}` after it:
//!
//! ```text
//! x_{n+1} = Φ x_n + Γ_new u_{n−k} + Γ_old u_{n−k−1},
//! Γ_new = ∫₀^{T−τ} e^{As} ds B,   Γ_old = e^{A(T−τ)} ∫₀^τ e^{As} ds B,
//! ```
//!
//! and the loop's state grows by the k + 1 inputs in flight.

use crate::eigen::{eigenvalues, EigenError};
use nalgebra::{Complex, DMatrix, DVector};

/// The most inputs in flight a delayed loop carries (its matrix grows by one row per period of
/// delay): delays beyond this many periods are not analysed.
pub const MAX_DELAY_PERIODS: usize = 200;

/// Bisection steps at the most: 200 halvings take any bracket of doubles to adjacent values.
const MAX_BISECTIONS: usize = 200;

/// A continuous linear plant with one input.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
}

/// Discrete state feedback with one integrator (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    pub kx: DVector<f64>,
    pub kc: f64,
    /// What the integrator sums: `c_{n+1} = c_n + T (c·x_n)`.
    pub c: DVector<f64>,
}

/// `(Φ, ∫₀^h e^{As} ds B)` for a hold of length `h`.
pub fn zoh(p: &Plant, h: f64) -> (DMatrix<f64>, DVector<f64>) {
    let n = p.a.nrows();
    let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&p.a);
    m.view_mut((0, n), (n, 1)).copy_from(&p.b);
    let e = (m * h).exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, 1)).column(0).into_owned(),
    )
}

/// The closed loop's transition matrix over one period `t` with an added delay `delay` (s).
pub fn closed_loop(p: &Plant, f: &Feedback, t: f64, delay: f64) -> DMatrix<f64> {
    let n = p.a.nrows();
    let k = (delay / t).floor() as usize;
    let tau = delay - k as f64 * t;
    let (phi, _) = zoh(p, t);
    let (_, g_new) = zoh(p, t - tau);
    let (_, g_tau) = zoh(p, tau);
    let g_old = zoh(p, t - tau).0 * g_tau;
    // State: x (n), c (1), u_{n−1} … u_{n−k−1} (k + 1).
    let dim = n + 1 + k + 1;
    let u_at = |j: usize| n + j; // u_{n−j}, j ≥ 1
    let mut m = DMatrix::<f64>::zeros(dim, dim);
    m.view_mut((0, 0), (n, n)).copy_from(&phi);
    for j in 0..n {
        m[(n, j)] = t * f.c[j];
    }
    m[(n, n)] = 1.0;
    // u_n = −k_x x_n − k_c c_n, as a row over the state.
    let mut law = DVector::<f64>::zeros(dim);
    for j in 0..n {
        law[j] = -f.kx[j];
    }
    law[n] = -f.kc;
    // The input acting now: u_{n−k} (Γ_new) and u_{n−k−1} (Γ_old).
    for i in 0..n {
        if k == 0 {
            for j in 0..dim {
                m[(i, j)] += g_new[i] * law[j];
            }
        } else {
            m[(i, u_at(k))] += g_new[i];
        }
        m[(i, u_at(k + 1))] += g_old[i];
    }
    // Shift the inputs in flight; the newest is today's law.
    for j in 0..dim {
        m[(u_at(1), j)] = law[j];
    }
    for j in 2..=k + 1 {
        m[(u_at(j), u_at(j - 1))] = 1.0;
    }
    m
}

/// Eigenvalues of the sampled closed loop with `delay`, sorted by modulus.
pub fn poles(p: &Plant, f: &Feedback, t: f64, delay: f64) -> Result<Vec<Complex<f64>>, EigenError> {
    let mut z = eigenvalues(&closed_loop(p, f, t, delay))?;
    z.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(a.im.total_cmp(&b.im)));
    Ok(z)
}

/// Largest |z| of the loop, leaving out a neutral eigenvalue at exactly 1 if `neutral` (the
/// paper's PI on γ floats at any gap: that mode is neither stable nor unstable).
/// A loop whose matrix is not finite (absurd gains) counts as unstable (infinite).
pub fn max_abs(
    p: &Plant,
    f: &Feedback,
    t: f64,
    delay: f64,
    neutral: bool,
) -> Result<f64, EigenError> {
    spectral_radius(&closed_loop(p, f, t, delay), neutral.then_some(1e-7))
}

/// The largest |z| of `m`, leaving out eigenvalues within `neutral` of 1 if given (a neutral
/// mode); infinite when the matrix is not finite or an eigenvalue is not a number.
pub fn spectral_radius(m: &DMatrix<f64>, neutral: Option<f64>) -> Result<f64, EigenError> {
    if m.iter().any(|x| !x.is_finite()) {
        return Ok(f64::INFINITY);
    }
    Ok(eigenvalues(m)?
        .iter()
        .filter(|z| neutral.is_none_or(|tol| (*z - Complex::new(1.0, 0.0)).norm() >= tol))
        .map(|z| {
            if z.norm().is_nan() {
                f64::INFINITY
            } else {
                z.norm()
            }
        })
        .fold(0.0, f64::max))
}

/// The continuous-time equivalents `s = ln z / T` of the sampled poles.
pub fn as_continuous(z: &[Complex<f64>], t: f64) -> Vec<Complex<f64>> {
    z.iter()
        .filter(|z| z.norm() > 0.0)
        .map(|z| z.ln() / t)
        .collect()
}

/// Eigenvalues of the same gains acting continuously (no sampling, `ċ = c·x`): the design's
/// continuous-time poles.
pub fn continuous_poles(p: &Plant, f: &Feedback) -> Result<Vec<Complex<f64>>, EigenError> {
    let n = p.a.nrows();
    let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&p.a);
    for i in 0..n {
        for j in 0..n {
            m[(i, j)] -= p.b[i] * f.kx[j];
        }
        m[(i, n)] = -p.b[i] * f.kc;
        m[(n, i)] = f.c[i];
    }
    let mut s = eigenvalues(&m)?;
    s.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(a.im.total_cmp(&b.im)));
    Ok(s)
}

/// The first point where `unstable(x)` turns true on (lo, hi], found by a scan of `steps` then
/// bisection to a relative `tol` (or until the bracket is two adjacent doubles); `None` if it
/// never does.
fn first_crossing(
    lo: f64,
    hi: f64,
    steps: usize,
    tol: f64,
    unstable: impl Fn(f64) -> Result<bool, EigenError>,
) -> Result<Option<f64>, EigenError> {
    let mut prev = lo;
    for i in 1..=steps {
        let x = lo + (hi - lo) * i as f64 / steps as f64;
        if unstable(x)? {
            return Ok(Some(bisect(prev, x, tol, |m| unstable(m).map(|u| !u))?));
        }
        prev = x;
    }
    Ok(None)
}

/// Bisects `[good, bad]` (where `ok(good)` holds and `ok(bad)` does not) to a relative `tol`,
/// or until the bracket can shrink no further in doubles, or [`MAX_BISECTIONS`] steps: the
/// last `good`.
pub fn bisect<E>(
    mut good: f64,
    mut bad: f64,
    tol: f64,
    ok: impl Fn(f64) -> Result<bool, E>,
) -> Result<f64, E> {
    for _ in 0..MAX_BISECTIONS {
        if (bad - good).abs() <= tol * bad.abs().max(good.abs()).max(1e-12) {
            break;
        }
        let mid = 0.5 * (good + bad);
        if mid == good || mid == bad {
            break;
        }
        if ok(mid)? {
            good = mid;
        } else {
            bad = mid;
        }
    }
    Ok(good)
}

/// The largest added transport delay with every sampled pole inside the unit circle (s), to a
/// relative 1e-4; `None` if still stable at `limit_s` or at [`MAX_DELAY_PERIODS`] periods,
/// whichever is shorter ([`delay_limit`]).
pub fn delay_margin(
    p: &Plant,
    f: &Feedback,
    t: f64,
    neutral: bool,
    limit_s: f64,
) -> Result<Option<f64>, EigenError> {
    if max_abs(p, f, t, 0.0, neutral)? >= 1.0 {
        return Ok(Some(0.0));
    }
    let limit_s = delay_limit(t, limit_s);
    let steps = ((limit_s / t) * 8.0).ceil() as usize;
    first_crossing(0.0, limit_s, steps, 1e-4, |d| {
        Ok(max_abs(p, f, t, d, neutral)? >= 1.0)
    })
}

/// The longest delay [`delay_margin`] looks at for period `t` and a limit `limit_s` (s).
pub fn delay_limit(t: f64, limit_s: f64) -> f64 {
    limit_s.min(MAX_DELAY_PERIODS as f64 * t)
}

/// The longest period at which the loop with these gains is still stable (s), searched from
/// `t_design` up to `t_design · 100`; `None` if stable throughout.
pub fn period_limit(
    p: &Plant,
    f: &Feedback,
    t_design: f64,
    neutral: bool,
) -> Result<Option<f64>, EigenError> {
    first_crossing(t_design, 100.0 * t_design, 2000, 1e-5, |t| {
        Ok(max_abs(p, f, t, 0.0, neutral)? >= 1.0)
    })
}

/// The phase margin of the loop broken at the plant's input: the smallest `|180° + ∠L|` over the
/// crossings of `|L(e^{jωT})| = 1`, `L(z) = K (zI − Φ_a)⁻¹ Γ_a` — the phase change at a crossover
/// that would put the loop through −1. (For a plant unstable in open loop the nearest crossing
/// may need lead as well as lag; the delay margin is the lag-only answer.) Returns (ω in rad/s,
/// degrees).
pub fn phase_margin(p: &Plant, f: &Feedback, t: f64) -> Option<(f64, f64)> {
    let n = p.a.nrows();
    let (phi, gam) = zoh(p, t);
    let mut pa = DMatrix::<Complex<f64>>::zeros(n + 1, n + 1);
    let mut ga = DVector::<Complex<f64>>::zeros(n + 1);
    let mut ka = DVector::<Complex<f64>>::zeros(n + 1);
    for i in 0..n {
        for j in 0..n {
            pa[(i, j)] = Complex::new(phi[(i, j)], 0.0);
        }
        pa[(n, i)] = Complex::new(t * f.c[i], 0.0);
        ga[i] = Complex::new(gam[i], 0.0);
        ka[i] = Complex::new(f.kx[i], 0.0);
    }
    pa[(n, n)] = Complex::new(1.0, 0.0);
    ka[n] = Complex::new(f.kc, 0.0);
    let loop_gain = |w: f64| -> Complex<f64> {
        let z = Complex::new(0.0, w * t).exp();
        let m = DMatrix::<Complex<f64>>::identity(n + 1, n + 1) * z - &pa;
        match m.lu().solve(&ga) {
            Some(x) => ka.dot(&x),
            None => Complex::new(f64::INFINITY, 0.0),
        }
    };
    let nyquist = std::f64::consts::PI / t;
    let (w_lo, points) = (1e-2, 6000);
    let mut best: Option<(f64, f64)> = None;
    let mut prev: Option<(f64, f64)> = None;
    for i in 0..=points {
        let w = w_lo * (nyquist * 0.9999 / w_lo).powf(i as f64 / points as f64);
        let mag = loop_gain(w).norm();
        if let Some((w0, m0)) = prev {
            if (m0 - 1.0) * (mag - 1.0) <= 0.0 && m0.is_finite() && mag.is_finite() {
                // Refine the crossing by bisection in log ω.
                let (mut a, mut b) = (w0, w);
                for _ in 0..60 {
                    let mid = (a * b).sqrt();
                    if (loop_gain(a).norm() - 1.0) * (loop_gain(mid).norm() - 1.0) <= 0.0 {
                        b = mid;
                    } else {
                        a = mid;
                    }
                }
                let wc = (a * b).sqrt();
                let mut pm = 180.0 + loop_gain(wc).arg().to_degrees();
                pm = (pm + 180.0).rem_euclid(360.0) - 180.0;
                if best.is_none_or(|(_, b)| pm.abs() < b) {
                    best = Some((wc, pm.abs()));
                }
            }
        }
        prev = Some((w, mag));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = u under u = −k x, sampled: z = 1 − kT, and with a delay of one period z² − z + kT = 0.
    /// The loop's integrator is left unused (c = 0, k_c = 0): it is then a decoupled z = 1, which
    /// the analyses are told to leave out (`neutral`).
    fn integrator(k: f64) -> (Plant, Feedback) {
        (
            Plant {
                a: DMatrix::zeros(1, 1),
                b: DVector::from_element(1, 1.0),
            },
            Feedback {
                kx: DVector::from_element(1, k),
                kc: 0.0,
                c: DVector::zeros(1),
            },
        )
    }

    #[test]
    fn an_integrator_under_proportional_feedback_has_its_textbook_poles_and_margins() {
        let (p, f) = integrator(100.0);
        let t = 1e-3;
        let z = poles(&p, &f, t, 0.0).unwrap();
        assert!(z
            .iter()
            .any(|z| (z.re - 0.9).abs() < 1e-12 && z.im.abs() < 1e-12));
        // One period of delay: z² − z + 0.1 = 0 ⇒ z = (1 ± √0.6)/2.
        let z1 = poles(&p, &f, t, t).unwrap();
        let expected = (1.0 + 0.6f64.sqrt()) / 2.0;
        assert!(
            z1.iter().any(|z| (z.norm() - expected).abs() < 1e-9),
            "{z1:?}"
        );
        // Continuous: the loop 100/s has a 90° phase margin at 100 rad/s, so the delay margin
        // is π/2 / 100 = 15.7 ms; sampling (ZOH, ~T/2) takes about half a period off.
        let dm = delay_margin(&p, &f, t, true, 0.1).unwrap().unwrap();
        assert!(
            (dm - (std::f64::consts::FRAC_PI_2 / 100.0 - 0.5e-3)).abs() < 0.3e-3,
            "{dm}"
        );
        let (w, pm) = phase_margin(&p, &f, t).unwrap();
        assert!(
            (w - 100.0).abs() < 1.0 && (pm - 87.1).abs() < 0.5,
            "{w} {pm}"
        );
        // Fixed gain k: the sampled loop is stable while |1 − kT| < 1, i.e. T < 2/k = 20 ms.
        let limit = period_limit(&p, &f, t, true).unwrap().unwrap();
        assert!((limit - 0.02).abs() < 1e-6, "{limit}");
    }

    #[test]
    fn a_fractional_delay_splits_the_period_between_the_old_and_the_new_input() {
        // ẋ = −k u with the new input acting after τ: x⁺ = x − k(T − τ) u_n − kτ u_{n−1}, so
        // z² − (1 − k(T − τ)) z + kτ = 0.
        let (p, f) = integrator(300.0);
        let t = 1e-3;
        for tau in [0.2e-3, 0.4e-3, 0.9e-3] {
            let (b, c): (f64, f64) = (1.0 - 300.0 * (t - tau), 300.0 * tau);
            let disc = Complex::new(b * b - 4.0 * c, 0.0).sqrt();
            let expected = ((Complex::new(b, 0.0) + disc) / 2.0)
                .norm()
                .max(((Complex::new(b, 0.0) - disc) / 2.0).norm());
            let got = max_abs(&p, &f, t, tau, true).unwrap();
            assert!(
                (got - expected).abs() < 1e-9,
                "τ = {tau}: {got} vs {expected}"
            );
        }
        // Past a whole period the loop carries one more input in flight.
        assert_eq!(closed_loop(&p, &f, t, 1.5 * t).nrows(), 1 + 1 + 2);
    }
}
