//! Per-magnet PI on the flux variable γ = i/h_z (Eq. 31), discretised for a sampled controller.
//!
//! `e = γ_z0 − i/h_z`, `S += e·T` (backward rectangle: the integral includes the current period,
//! so integral action starts at the first sample), `V = V0 + Kp·e + Ki·S`, saturated to
//! `±limit`. The output is an increment on the feed-forward `V0 = R0·i0`, so with `S = 0` at the
//! start a car at the operating point (e = 0) gets exactly `V0`: the run starts in equilibrium
//! without pre-loading the integrator to `V0/Ki` (which would fail for `Ki = 0`).
//!
//! Anti-windup by conditional integration: when the output saturates, the period's increment
//! `e·T` is dropped if it would push `V` further into the limit, so leaving saturation does not
//! first have to unwind an integral that grew while the actuator could not follow.

/// Smallest gap (m) used to form γ = i/h_z. A measured gap ≤ 0 (magnet in contact, or a
/// corrupt reading) or a non-finite one would give ±∞ or NaN; the floor (0.5 % of the nominal
/// 20 mm) keeps γ finite and reads a closed gap as a very large γ, so the error is strongly
/// negative and the voltage goes to its lower limit: the safe reaction that releases the magnet.
pub const MIN_GAP_M: f64 = 1e-4;

/// Why [`Pi::new`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PiError {
    #[error("PI gain {name} = {value} must be finite")]
    NotFinite { name: &'static str, value: f64 },
    #[error("PI parameter {name} = {value} must be a positive finite number")]
    NotPositive { name: &'static str, value: f64 },
    #[error("feed-forward voltage V0 = {v0} V is outside the supply limit ±{limit_v} V: the operating point is unreachable")]
    V0OutsideLimit { v0: f64, limit_v: f64 },
}

/// One magnet's PI state and constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pi {
    kp: f64,
    ki: f64,
    period_s: f64,
    limit_v: f64,
    v0: f64,
    gamma0: f64,
    /// Running integral S of e (A·s/m).
    integral: f64,
}

impl Pi {
    /// `kp` (V per A/m), `ki` (V per A·s/m), control period (s), supply limit (V),
    /// feed-forward `V0` (V), set-point `γ_z0 = i0/h_z0` (A/m).
    pub fn new(
        kp: f64,
        ki: f64,
        period_s: f64,
        limit_v: f64,
        v0: f64,
        gamma0: f64,
    ) -> Result<Self, PiError> {
        for (name, value) in [("kp", kp), ("ki", ki), ("v0", v0)] {
            if !value.is_finite() {
                return Err(PiError::NotFinite { name, value });
            }
        }
        for (name, value) in [
            ("period_s", period_s),
            ("limit_v", limit_v),
            ("gamma0", gamma0),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(PiError::NotPositive { name, value });
            }
        }
        if v0.abs() > limit_v {
            return Err(PiError::V0OutsideLimit { v0, limit_v });
        }
        Ok(Self {
            kp,
            ki,
            period_s,
            limit_v,
            v0,
            gamma0,
            integral: 0.0,
        })
    }

    /// One period: measured gap `h_z` (m) and current `i` (A) → coil voltage (V).
    ///
    /// A non-finite current carries no information: the error is taken as 0 for that period
    /// (the output holds `V0 + Ki·S`, the integral does not move) rather than sending NaN.
    #[inline]
    pub fn update(&mut self, gap_m: f64, current_a: f64) -> f64 {
        // `!(x > MIN)` also catches NaN; +∞ is treated as corrupt like −∞.
        let gap = if gap_m.is_finite() && gap_m > MIN_GAP_M {
            gap_m
        } else {
            MIN_GAP_M
        };
        let e = self.gamma0 - current_a / gap;
        let e = if e.is_finite() { e } else { 0.0 };

        let tentative = self.integral + e * self.period_s;
        let v = self.v0 + self.kp * e + self.ki * tentative;
        let push = self.ki * e; // sign of the change this period's accumulation makes to V
        let deepens = (v > self.limit_v && push > 0.0) || (v < -self.limit_v && push < 0.0);
        let v = if deepens {
            self.v0 + self.kp * e + self.ki * self.integral
        } else {
            self.integral = tentative;
            v
        };
        v.clamp(-self.limit_v, self.limit_v)
    }

    /// Back to the start state (S = 0).
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// The running integral S of the error (A·s/m).
    pub fn integral(&self) -> f64 {
        self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G0: f64 = 25.0 / 0.02;

    fn pi() -> Pi {
        Pi::new(0.130, 0.166, 0.005, 250.0, 25.0, G0).unwrap()
    }

    #[test]
    fn equilibrium_gives_v0() {
        let mut p = pi();
        for _ in 0..100 {
            assert_eq!(p.update(0.02, 25.0), 25.0);
        }
        assert_eq!(p.integral(), 0.0);
    }

    #[test]
    fn first_period_already_integrates() {
        let mut p = pi();
        // γ = 20/0.02 = 1000, e = 250.
        let v = p.update(0.02, 20.0);
        let e = 250.0;
        assert!((p.integral() - e * 0.005).abs() < 1e-12);
        assert!((v - (25.0 + 0.130 * e + 0.166 * e * 0.005)).abs() < 1e-12);
        let v2 = p.update(0.02, 20.0);
        assert!((v2 - (25.0 + 0.130 * e + 0.166 * 2.0 * e * 0.005)).abs() < 1e-12);
    }

    #[test]
    fn saturation_and_anti_windup() {
        let mut p = Pi::new(0.130, 10.0, 0.005, 30.0, 25.0, G0).unwrap();
        // Large positive error: saturates high and the integral stops growing.
        let mut last = 0.0;
        for _ in 0..1000 {
            let v = p.update(0.02, 0.0);
            assert!(v <= 30.0);
            last = v;
        }
        assert_eq!(last, 30.0);
        let s_high = p.integral();
        // 25 + 0.13·1250 = 187.5 > 30 already without any integral: S never accumulates.
        assert_eq!(s_high, 0.0);
        // The first period of negative error takes V off the limit at once.
        let v = p.update(0.02, 26.0); // e = −50: V = 25 − 6.5 − 2.5 = 16
        assert!((v - 16.0).abs() < 1e-12, "{v}");
        // Integrating out of saturation is allowed.
        assert!(p.integral() < 0.0);
    }

    #[test]
    fn integral_stops_only_in_the_deepening_direction() {
        // Saturated low by the integral; a positive error must still be integrated.
        let mut p = Pi::new(0.0, 1.0, 1.0, 30.0, 0.0, 1.0).unwrap();
        for _ in 0..50 {
            p.update(1.0, 2.0); // e = −1
        }
        assert_eq!(p.integral(), -30.0);
        assert_eq!(p.update(1.0, 2.0), -30.0);
        assert_eq!(p.integral(), -30.0);
        p.update(1.0, 0.0); // e = +1
        assert_eq!(p.integral(), -29.0);
        p.reset();
        assert_eq!(p.integral(), 0.0);
    }

    #[test]
    fn bad_gap_or_current_gives_no_nan() {
        for gap in [
            0.0,
            -0.01,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-300,
        ] {
            let mut p = pi();
            let v = p.update(gap, 25.0);
            assert!(v.is_finite(), "gap {gap}: {v}");
            // A closed gap reads as huge γ: voltage driven to the lower limit.
            assert_eq!(v, -250.0, "gap {gap}");
            assert!(p.integral().is_finite());
        }
        let mut p = pi();
        assert_eq!(p.update(0.02, f64::NAN), 25.0);
        assert_eq!(p.integral(), 0.0);
    }

    #[test]
    fn constructor_names_bad_values() {
        let e = Pi::new(0.1, 0.1, 0.0, 250.0, 25.0, G0).unwrap_err();
        assert!(e.to_string().contains("period_s = 0"), "{e}");
        let e = Pi::new(f64::NAN, 0.1, 0.005, 250.0, 25.0, G0).unwrap_err();
        assert!(e.to_string().contains("kp"), "{e}");
        let e = Pi::new(0.1, 0.1, 0.005, 20.0, 25.0, G0).unwrap_err();
        assert!(e.to_string().contains("V0 = 25"), "{e}");
    }
}
