//! Seismic ground motion: baseline correction, exact integration and scaling of a record
//! (parsed by [`super::record`]).
//!
//! # Ground motion
//!
//! Acceleration is taken as linear between samples; velocity and displacement are its exact
//! integrals (quadratic and cubic within a sample interval), so d'' = a holds exactly and the
//! ground starts at rest (d = v = 0) at t = 0.
//!
//! **Baseline correction.** From the raw displacement we subtract its least-squares fit by
//! p(t) = c2·t² + c3·t³ over the whole record, which amounts to subtracting p''(t) = 2c2 + 6c3·t
//! from the acceleration. An offset or linear drift in the recorded acceleration (pre-event
//! offset, instrument tilt, digitisation) grows into a quadratic or cubic displacement drift that,
//! over a record of a minute or more, dwarfs the true support displacement driving the guideway;
//! this fit removes exactly such trends. (PEER records are already processed, and on them it
//! changes the peaks by well under 1 %; it matters for raw CSV input.) The polynomial has
//! p(0) = p'(0) = 0, so the ground still starts at rest, and p'' is linear in t, so the corrected
//! acceleration stays piecewise linear and the corrected (a, v, d) remain exact integrals of one
//! another. The correction does not force the final
//! velocity to zero: what is left is reported by [`GroundMotion::residual_end_velocity`], and past
//! the end of the record the ground holds its final displacement at rest.

use super::record::Record;

/// A corrected record whose largest acceleration is below this fraction of the raw one had no
/// motion beyond the removed trend (e.g. a constant acceleration): scaling it would amplify noise.
const RESIDUAL_MOTION_FLOOR: f64 = 1e-9;

/// A record that cannot be made into a ground motion, or a bad scaling target.
#[derive(Debug, thiserror::Error)]
pub enum GroundMotionError {
    #[error("PGA must be finite, got {pga}")]
    NonFinitePga { pga: f64 },
    #[error("PGA must not be negative, got {pga} m/s²")]
    NegativePga { pga: f64 },
    #[error("record `{name}`: time step must be finite and positive, got {dt} s")]
    InvalidTimeStep { name: String, dt: f64 },
    #[error("record `{name}`: has {found} sample(s), at least 3 are needed")]
    TooFewSamples { name: String, found: usize },
    #[error("record `{name}`: sample {index} is not finite")]
    NonFiniteSample { name: String, index: usize },
    #[error("record `{name}`: acceleration is zero throughout; there is no motion to scale")]
    AllZero { name: String },
    #[error(
        "record `{name}`: nothing is left after baseline correction (the record is a pure \
         constant or linear acceleration trend)"
    )]
    NoMotionAfterCorrection { name: String },
}

/// Ground displacement, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GroundSample {
    pub disp_m: f64,
    pub vel_m_per_s: f64,
    pub acc_m_per_s2: f64,
}

/// State at a sample point and the acceleration slope (jerk) of the interval that starts there.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Knot {
    d: f64,
    v: f64,
    a: f64,
    jerk: f64,
}

impl Knot {
    /// The exact integral of the interval's linear acceleration, τ after the knot.
    #[inline]
    fn at(&self, tau: f64) -> GroundSample {
        GroundSample {
            disp_m: self.d + tau * (self.v + tau * (0.5 * self.a + tau * (self.jerk / 6.0))),
            vel_m_per_s: self.v + tau * (self.a + tau * (0.5 * self.jerk)),
            acc_m_per_s2: self.a + tau * self.jerk,
        }
    }
}

/// Knots of the exact integral of a piecewise-linear acceleration, starting at rest.
fn integrate(accel: &[f64], dt: f64) -> Vec<Knot> {
    let mut knots = Vec::with_capacity(accel.len());
    let (mut d, mut v) = (0.0, 0.0);
    for (i, &a) in accel.iter().enumerate() {
        let next = accel.get(i + 1).copied().unwrap_or(a);
        knots.push(Knot {
            d,
            v,
            a,
            jerk: (next - a) / dt,
        });
        d += dt * v + dt * dt * (2.0 * a + next) / 6.0;
        v += 0.5 * dt * (a + next);
    }
    knots
}

/// The acceleration less p''(t) of the least-squares fit p = c2·t² + c3·t³ of its displacement.
fn baseline_correct(accel: &[f64], dt: f64) -> Vec<f64> {
    let knots = integrate(accel, dt);
    // Fit in normalised time u = t/T: sums of t⁶ over a long record would be badly scaled.
    let t_total = (accel.len() - 1) as f64 * dt;
    let (mut s44, mut s45, mut s55, mut r2, mut r3) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, k) in knots.iter().enumerate() {
        let u = i as f64 * dt / t_total;
        let (u2, u3) = (u * u, u * u * u);
        s44 += u2 * u2;
        s45 += u2 * u3;
        s55 += u3 * u3;
        r2 += k.d * u2;
        r3 += k.d * u3;
    }
    // Positive for three or more samples: u², u³ are independent on two distinct nonzero u.
    let det = s44 * s55 - s45 * s45;
    let b2 = (r2 * s55 - r3 * s45) / det;
    let b3 = (s44 * r3 - s45 * r2) / det;
    let (c2, c3) = (b2 / (t_total * t_total), b3 / (t_total * t_total * t_total));
    accel
        .iter()
        .enumerate()
        .map(|(i, a)| a - (2.0 * c2 + 6.0 * c3 * (i as f64 * dt)))
        .collect()
}

/// Largest |value| of a quadratic c0 + c1·τ + c2·τ² over 0 ≤ τ ≤ h.
fn quadratic_peak(c0: f64, c1: f64, c2: f64, h: f64) -> f64 {
    let f = |tau: f64| (c0 + tau * (c1 + tau * c2)).abs();
    let mut peak = f(0.0).max(f(h));
    if c2 != 0.0 {
        let tau = -c1 / (2.0 * c2);
        if tau > 0.0 && tau < h {
            peak = peak.max(f(tau));
        }
    }
    peak
}

/// Largest |d| over one interval: at its ends or where v(τ) = v + a·τ + jerk·τ²/2 vanishes.
fn cubic_disp_peak(k: &Knot, h: f64) -> f64 {
    let mut peak = k.at(0.0).disp_m.abs().max(k.at(h).disp_m.abs());
    let (qa, qb, qc) = (0.5 * k.jerk, k.a, k.v);
    let mut check = |tau: f64| {
        if tau > 0.0 && tau < h {
            peak = peak.max(k.at(tau).disp_m.abs());
        }
    };
    if qa == 0.0 {
        if qb != 0.0 {
            check(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            // Cancellation-free roots of a quadratic.
            let q = -0.5 * (qb + qb.signum() * disc.sqrt());
            check(q / qa);
            if q != 0.0 {
                check(qc / q);
            }
        }
    }
    peak
}

/// Baseline-corrected, scaled ground motion, evaluable at any time.
#[derive(Debug, Clone)]
pub struct GroundMotion {
    dt: f64,
    inv_dt: f64,
    duration: f64,
    knots: Vec<Knot>,
    /// Held after the end of the record: final displacement, at rest.
    hold: GroundSample,
    pga: f64,
    pgv: f64,
    pgd: f64,
}

impl GroundMotion {
    /// Baseline-corrects the record, integrates it, and scales it so that max|a| = pga_m_per_s2.
    pub fn new(record: &Record, pga_m_per_s2: f64) -> Result<Self, GroundMotionError> {
        let name = || record.name.clone();
        let pga = pga_m_per_s2;
        if !pga.is_finite() {
            return Err(GroundMotionError::NonFinitePga { pga });
        }
        if pga < 0.0 {
            return Err(GroundMotionError::NegativePga { pga });
        }
        let dt = record.dt_s;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(GroundMotionError::InvalidTimeStep { name: name(), dt });
        }
        let accel = &record.accel_m_per_s2;
        if accel.len() < 3 {
            return Err(GroundMotionError::TooFewSamples {
                name: name(),
                found: accel.len(),
            });
        }
        if let Some(index) = accel.iter().position(|a| !a.is_finite()) {
            return Err(GroundMotionError::NonFiniteSample {
                name: name(),
                index,
            });
        }
        let raw_peak = accel.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
        if raw_peak == 0.0 {
            return Err(GroundMotionError::AllZero { name: name() });
        }
        let corrected = baseline_correct(accel, dt);
        let peak = corrected.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
        if peak <= RESIDUAL_MOTION_FLOOR * raw_peak {
            return Err(GroundMotionError::NoMotionAfterCorrection { name: name() });
        }
        let factor = pga / peak;
        let scaled: Vec<f64> = corrected.iter().map(|a| a * factor).collect();
        Ok(Self::from_accel(&scaled, dt))
    }

    /// The exact integral of `accel` (at least two samples), without correction or scaling.
    fn from_accel(accel: &[f64], dt: f64) -> Self {
        let knots = integrate(accel, dt);
        let n = knots.len();
        // Intervals are between knots; the last knot starts none, and its values are the end of
        // the one before, so the peaks over the intervals cover it.
        let (mut pga, mut pgv, mut pgd) = (0.0_f64, 0.0_f64, 0.0_f64);
        for k in &knots[..n - 1] {
            pga = pga.max(k.a.abs()).max((k.a + dt * k.jerk).abs());
            pgv = pgv.max(quadratic_peak(k.v, k.a, 0.5 * k.jerk, dt));
            pgd = pgd.max(cubic_disp_peak(k, dt));
        }
        let duration = (n - 1) as f64 * dt;
        // Hold what `sample(duration)` gives, so that d is continuous bit for bit at the end.
        let end = knots[n - 2].at(duration - (n - 2) as f64 * dt);
        Self {
            dt,
            inv_dt: 1.0 / dt,
            duration,
            knots,
            hold: GroundSample {
                disp_m: end.disp_m,
                ..GroundSample::default()
            },
            pga,
            pgv,
            pgd,
        }
    }

    /// Ground motion that is zero everywhere (no seismic input).
    pub fn none() -> Self {
        Self {
            dt: 1.0,
            inv_dt: 1.0,
            duration: 0.0,
            knots: Vec::new(),
            hold: GroundSample::default(),
            pga: 0.0,
            pgv: 0.0,
            pgd: 0.0,
        }
    }

    /// Displacement, velocity and acceleration at time t (s); t < 0 gives zeros (at rest before the
    /// record); t past the end holds the final displacement with zero velocity and acceleration.
    /// A NaN time gives NaN (for a real record), so a bad clock shows up rather than hides.
    #[inline]
    pub fn sample(&self, t: f64) -> GroundSample {
        if t < 0.0 || self.knots.len() < 2 {
            return GroundSample::default();
        }
        if t > self.duration {
            return self.hold;
        }
        // The last knot starts no interval: t = duration evaluates the final one at τ = dt.
        let i = ((t * self.inv_dt) as usize).min(self.knots.len() - 2);
        self.knots[i].at(t - i as f64 * self.dt)
    }

    /// Length of the record (s): the time of its last sample.
    pub fn duration_s(&self) -> f64 {
        self.duration
    }

    /// Peak ground acceleration, max|a| (m/s²).
    pub fn pga(&self) -> f64 {
        self.pga
    }

    /// Peak ground velocity, max|v| over the continuous motion (m/s).
    pub fn pgv(&self) -> f64 {
        self.pgv
    }

    /// Peak ground displacement, max|d| over the continuous motion (m).
    pub fn pgd(&self) -> f64 {
        self.pgd
    }

    /// Velocity left at the end of the record after correction (m/s): documented residual.
    pub fn residual_end_velocity(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k.v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::excitation::record::{embedded_chichi, Record};

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    // ---- integration ----

    #[test]
    fn integration_is_exact_for_piecewise_linear_acceleration() {
        // Triangle pulse 0 → 1 → 0 over [0, 2] s, then zero: closed-form v and d below.
        let m = GroundMotion::from_accel(&[0.0, 1.0, 0.0, 0.0], 1.0);
        let exact = |t: f64| -> (f64, f64, f64) {
            if t <= 1.0 {
                (t * t * t / 6.0, t * t / 2.0, t)
            } else if t <= 2.0 {
                let s = t - 1.0;
                (
                    1.0 / 6.0 + s / 2.0 + s * s / 2.0 - s * s * s / 6.0,
                    0.5 + s - s * s / 2.0,
                    1.0 - s,
                )
            } else {
                (1.0 + (t - 2.0), 1.0, 0.0)
            }
        };
        for i in 0..=300 {
            let t = i as f64 * 0.01;
            let (d, v, a) = exact(t);
            let s = m.sample(t);
            assert!(close(s.disp_m, d, 1e-14), "d at {t}: {} vs {d}", s.disp_m);
            assert!(close(s.vel_m_per_s, v, 1e-14), "v at {t}");
            assert!(close(s.acc_m_per_s2, a, 1e-14), "a at {t}");
        }
        assert_eq!(m.residual_end_velocity(), 1.0);
        assert!(close(m.pgv(), 1.0, 1e-15));
        assert!(close(m.pgd(), 2.0, 1e-14));
    }

    #[test]
    fn integration_converges_for_a_sine() {
        // a = A sin ωt: v = A/ω (1 − cos ωt), d = A/ω (t − sin(ωt)/ω); error O(dt²).
        let (amp, w, dt) = (2.0, 3.0, 1e-3);
        let accel: Vec<f64> = (0..=10_000)
            .map(|i| amp * (w * i as f64 * dt).sin())
            .collect();
        let m = GroundMotion::from_accel(&accel, dt);
        for i in 0..=200 {
            let t = i as f64 * 0.05 + 0.000_37;
            let s = m.sample(t.min(10.0));
            let t = t.min(10.0);
            let v = amp / w * (1.0 - (w * t).cos());
            let d = amp / w * (t - (w * t).sin() / w);
            assert!(close(s.vel_m_per_s, v, 1e-6), "v at {t}");
            assert!(close(s.disp_m, d, 1e-5), "d at {t}");
            assert!(close(s.acc_m_per_s2, amp * (w * t).sin(), 1e-5), "a at {t}");
        }
    }

    #[test]
    fn constant_acceleration_is_removed_by_the_correction() {
        let accel = vec![0.3; 2001];
        let dt = 0.005;
        let corrected = baseline_correct(&accel, dt);
        let m = GroundMotion::from_accel(&corrected, dt);
        // The raw motion would reach ½·0.3·10² = 15 m; what remains is rounding.
        assert!(m.pga() < 1e-10, "pga {}", m.pga());
        assert!(
            m.pgv() < 1e-10 && m.pgd() < 1e-10,
            "{} {}",
            m.pgv(),
            m.pgd()
        );
        let e = GroundMotion::new(&record(accel, dt), 1.0).err();
        assert!(
            matches!(e, Some(GroundMotionError::NoMotionAfterCorrection { .. })),
            "{e:?}"
        );
    }

    #[test]
    fn linear_acceleration_trend_is_removed_exactly() {
        // The fit is linear in the data, so adding any trend 2c2 + 6c3·t to the acceleration
        // leaves the corrected record unchanged.
        let dt = 0.01;
        let signal: Vec<f64> = (0..3000)
            .map(|i| {
                let t = i as f64 * dt;
                (7.0 * t).sin() * (-0.1 * t).exp()
            })
            .collect();
        let trended: Vec<f64> = signal
            .iter()
            .enumerate()
            .map(|(i, a)| a + 0.05 - 0.004 * (i as f64 * dt))
            .collect();
        let clean = baseline_correct(&signal, dt);
        let fixed = baseline_correct(&trended, dt);
        for (x, y) in clean.iter().zip(&fixed) {
            assert!(close(*x, *y, 1e-9), "{x} vs {y}");
        }
    }

    fn record(accel: Vec<f64>, dt: f64) -> Record {
        Record {
            name: "synthetic".into(),
            dt_s: dt,
            accel_m_per_s2: accel,
        }
    }

    fn scaled_chichi() -> GroundMotion {
        GroundMotion::new(&embedded_chichi(), 0.108).expect("embedded record scales")
    }

    #[test]
    fn corrected_motion_is_continuous_and_consistent() {
        let m = scaled_chichi();
        assert_eq!(m.sample(0.0).disp_m, 0.0);
        assert_eq!(m.sample(0.0).vel_m_per_s, 0.0);
        let dt = 0.005;
        // Each interval's polynomial ends where the next one starts.
        for w in m.knots.windows(2) {
            let (end, start) = (w[0].at(dt), w[1].at(0.0));
            assert!(close(end.disp_m, start.disp_m, 1e-15 * m.pgd().max(1e-3)));
            assert!(close(end.vel_m_per_s, start.vel_m_per_s, 1e-13 * m.pgv()));
            assert!(close(end.acc_m_per_s2, start.acc_m_per_s2, 1e-13 * m.pga()));
        }
        // And so does `sample` either side of a boundary, up to the change over 2ε.
        let eps = 1e-9;
        for i in (1..17999).step_by(97) {
            let t = i as f64 * dt;
            let (l, r) = (m.sample(t - eps), m.sample(t + eps));
            assert!(
                close(l.disp_m, r.disp_m, 2.0 * eps * m.pgv() + 1e-15),
                "d jump at {t}"
            );
            let v_tol = 2.0 * eps * m.pga() + 1e-15;
            assert!(close(l.vel_m_per_s, r.vel_m_per_s, v_tol), "v jump at {t}");
            assert!(close(l.acc_m_per_s2, r.acc_m_per_s2, 1e-7), "a jump at {t}");
        }
        // Central differences of d and v give v and a (step inside one interval).
        let h = 1e-5;
        for k in 0..2000 {
            let t = 0.0123 + k as f64 * 0.044_4;
            let (lo, mid, hi) = (m.sample(t - h), m.sample(t), m.sample(t + h));
            let dv = (hi.disp_m - lo.disp_m) / (2.0 * h);
            let da = (hi.vel_m_per_s - lo.vel_m_per_s) / (2.0 * h);
            assert!(close(dv, mid.vel_m_per_s, 1e-8), "d' vs v at {t}");
            assert!(close(da, mid.acc_m_per_s2, 1e-6), "v' vs a at {t}");
        }
    }

    #[test]
    fn scaling_hits_the_target_pga() {
        let rec = embedded_chichi();
        for target in [0.108, 1.0, 4.3] {
            let m = GroundMotion::new(&rec, target).expect("scales");
            let n = rec.accel_m_per_s2.len();
            let peak = (0..n)
                .map(|i| m.sample(i as f64 * rec.dt_s).acc_m_per_s2.abs())
                .fold(0.0_f64, f64::max);
            assert!(close(peak, target, 1e-12 * target), "{peak} vs {target}");
            assert!(close(m.pga(), target, 1e-15 * target));
            // Peaks are over the continuous motion: no fine sample exceeds them.
            let (mut v, mut d) = (0.0_f64, 0.0_f64);
            for k in 0..=200_000 {
                let s = m.sample(k as f64 * m.duration_s() / 200_000.0);
                v = v.max(s.vel_m_per_s.abs());
                d = d.max(s.disp_m.abs());
            }
            assert!(v <= m.pgv() * (1.0 + 1e-12) && v >= m.pgv() * (1.0 - 1e-6));
            assert!(d <= m.pgd() * (1.0 + 1e-12) && d >= m.pgd() * (1.0 - 1e-6));
        }
        let zero = GroundMotion::new(&rec, 0.0).expect("zero PGA is allowed");
        assert_eq!(zero.sample(30.0), GroundSample::default());
        assert_eq!((zero.pga(), zero.pgv(), zero.pgd()), (0.0, 0.0, 0.0));
    }

    #[test]
    fn before_and_after_the_record() {
        let m = scaled_chichi();
        assert_eq!(m.duration_s(), 17999.0 * 0.005);
        assert_eq!(m.sample(-1e-9), GroundSample::default());
        assert_eq!(m.sample(-100.0), GroundSample::default());
        let end = m.sample(m.duration_s());
        assert!(close(end.vel_m_per_s, m.residual_end_velocity(), 1e-15));
        for t in [m.duration_s() + 1e-9, 200.0, f64::INFINITY] {
            let s = m.sample(t);
            assert_eq!(s.disp_m, end.disp_m);
            assert_eq!((s.vel_m_per_s, s.acc_m_per_s2), (0.0, 0.0));
        }
        assert!(m.sample(f64::NAN).disp_m.is_nan());
    }

    #[test]
    fn none_is_zero_everywhere() {
        let m = GroundMotion::none();
        for t in [-1.0, 0.0, 1.0, 1e6, f64::NAN] {
            assert_eq!(m.sample(t), GroundSample::default());
        }
        assert_eq!(m.duration_s(), 0.0);
        assert_eq!(m.residual_end_velocity(), 0.0);
        assert_eq!((m.pga(), m.pgv(), m.pgd()), (0.0, 0.0, 0.0));
    }

    #[test]
    fn deterministic() {
        let (a, b) = (scaled_chichi(), scaled_chichi());
        for k in 0..1000 {
            let t = k as f64 * 0.0917;
            assert_eq!(a.sample(t), b.sample(t));
        }
    }

    #[test]
    fn ground_motion_errors() {
        let ok = record(vec![0.0, 1.0, -1.0, 0.5], 0.01);
        for (pga, nonfinite) in [(f64::NAN, true), (f64::INFINITY, true), (-0.1, false)] {
            match GroundMotion::new(&ok, pga).err() {
                Some(GroundMotionError::NonFinitePga { .. }) => assert!(nonfinite),
                Some(GroundMotionError::NegativePga { .. }) => assert!(!nonfinite),
                other => panic!("pga {pga}: {other:?}"),
            }
        }
        let cases = [
            (record(vec![], 0.01), "has 0 sample"),
            (record(vec![1.0, 2.0], 0.01), "has 2 sample"),
            (record(vec![0.0; 10], 0.01), "zero throughout"),
            (record(vec![0.0, f64::NAN, 1.0], 0.01), "sample 1"),
            (record(vec![0.0, 1.0, 2.0], 0.0), "time step"),
            (record(vec![0.0, 1.0, 2.0], f64::NAN), "time step"),
        ];
        for (rec, expect) in cases {
            let e = GroundMotion::new(&rec, 1.0).expect_err(expect);
            let msg = e.to_string();
            assert!(msg.contains(expect) && msg.contains("synthetic"), "{msg}");
        }
        // Three samples is the least the fit needs.
        let m = GroundMotion::new(&record(vec![0.0, 1.0, 0.0], 0.01), 2.0).expect("fits");
        assert!(close(m.pga(), 2.0, 1e-12));
    }

    #[test]
    fn report_embedded_record_scaled_to_paper_pga() {
        let m = scaled_chichi();
        println!(
            "CHICHI_CHY101-N scaled to 0.108 m/s²: PGA {:.6} m/s², PGV {:.6e} m/s, PGD {:.6e} m, \
             residual end velocity {:.6e} m/s, final displacement {:.6e} m, duration {} s",
            m.pga(),
            m.pgv(),
            m.pgd(),
            m.residual_end_velocity(),
            m.sample(1e9).disp_m,
            m.duration_s()
        );
        assert!(m.residual_end_velocity().abs() < m.pgv());
        maglev_shared::docs::assert_measured(
            "excitation",
            "scaled to 10.8 gal",
            &format!(
                "PGA {:.6} m/s², PGV {:.4e} m/s, PGD {:.4e} m, residual end velocity {:.2e} m/s",
                m.pga(),
                m.pgv(),
                m.pgd(),
                m.residual_end_velocity()
            ),
        );
    }
}
