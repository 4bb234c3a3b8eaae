//! Poles of the linearised single-magnet vertical loop (MODEL-NOTES, "Stability"): evidence
//! that the default Γ0 with Table 3's gains levitates stably, and that the physical Γ0 does not.
//!
//! One magnet of mass M0/K on a rigid track, force depending on γ = i/h_z only (Eqs. 6–7),
//! circuit Eq. 30, PI Eq. 31, with the printed sign convention `h_z = h_z0 + u_v` (Eq. 10). With
//! `x = ∫δγ dt` the loop is
//!
//! ```text
//! Γ0 s³ + (Kp + R0 h_z0) s² + Ki s + 2 R0 g = 0
//! ```
//!
//! (the constant term `R0 γ0 · 2κ0γ0K/M0 = 2 R0 g` is the same for every K). Routh: stable iff
//! `(Kp + R0 h_z0)·Ki > 2 R0 g Γ0`.

use crate::eigen::{eigenvalues, EigenError};
use nalgebra::{Complex, DMatrix};

/// Roots of `Γ0 s³ + (Kp + R0 h_z0) s² + Ki s + 2 R0 g`. `Γ0 = 0` is the paper's negligible-lag
/// limit (assumption 6): the cubic degenerates to a quadratic with two roots.
pub fn vertical_loop_poles(
    gamma0: f64,
    kp: f64,
    ki: f64,
    r0: f64,
    h_z0: f64,
    g: f64,
) -> Result<Vec<Complex<f64>>, EigenError> {
    polynomial_roots(&[gamma0, kp + r0 * h_z0, ki, 2.0 * r0 * g])
}

/// Eigenvalues `z` of the *sampled* loop: the same linearised magnet under the discrete PI of
/// [`crate::Pi`] (backward-rectangle integral, voltage held over each `period_s`, exact
/// zero-order-hold discretisation of the plant). Stable iff every `|z| < 1`, except one `z = 1`.
///
/// That unit eigenvalue is not in the cubic: state `(Γ0-scaled) (u, u̇, δγ, S)` has a family of
/// equilibria `δγ = 0, Ki·S = R0 γ0 u` (the car floats at *any* gap once the integrator supplies
/// `R0 i`), because a PI on γ = i/h_z alone does not regulate the gap. In continuous time this
/// is the pole `s = 0` of `s·(Γ0 s³ + …)`; the cubic is written for `x = ∫δγ`, where it cancels.
/// Needs `gamma0 > 0` and `period_s > 0`; returns no eigenvalues otherwise. Sorted by `|z|`.
pub fn sampled_vertical_loop_poles(
    gamma0: f64,
    kp: f64,
    ki: f64,
    r0: f64,
    h_z0: f64,
    g: f64,
    period_s: f64,
) -> Result<Vec<Complex<f64>>, EigenError> {
    if !(gamma0 > 0.0 && period_s > 0.0) {
        return Ok(Vec::new());
    }
    // States y = γ0·u, q = γ0·u̇, δγ (γ0 cancels): ẏ = q, q̇ = 2g·δγ,
    // Γ0·δγ̇ = δV − R0 h_z0 δγ − R0 y. Input δV, held over the period.
    // Augmented [[A, B], [0, 0]]·T: its exponential holds Φ = e^{AT} and Γ = ∫e^{Aτ}dτ·B.
    let mut aug = DMatrix::<f64>::zeros(4, 4);
    aug[(0, 1)] = 1.0;
    aug[(1, 2)] = 2.0 * g;
    aug[(2, 0)] = -r0 / gamma0;
    aug[(2, 2)] = -r0 * h_z0 / gamma0;
    aug[(2, 3)] = 1.0 / gamma0;
    let e = (aug * period_s).exp();
    // Closed loop on (x_n, S_{n−1}): e_n = −δγ_n, S_n = S_{n−1} + e_n T,
    // δV_n = Kp e_n + Ki S_n = −(Kp + Ki T) δγ_n + Ki S_{n−1}.
    let mut m = DMatrix::<f64>::zeros(4, 4);
    for i in 0..3 {
        for j in 0..3 {
            m[(i, j)] = e[(i, j)];
        }
        m[(i, 2)] -= e[(i, 3)] * (kp + ki * period_s);
        m[(i, 3)] = e[(i, 3)] * ki;
    }
    m[(3, 2)] = -period_s;
    m[(3, 3)] = 1.0;
    let mut z = eigenvalues(&m)?;
    z.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(a.im.total_cmp(&b.im)));
    Ok(z)
}

/// How much stiffer the pitch loop is than the heave loop: ρ = M0·Σd_k² / (K·I_T). The rigid
/// car's pitch mode sees each magnet's force through the mass I_T/Σd_k² instead of M0/K, so its
/// loop is the heave loop with g replaced by ρ·g (about 7.6 for MG-1 and 11.9 for MG-2: the
/// paper's I_T is small for a 15 m car). Pass `g * pitch_ratio(v)` to the pole functions.
pub fn pitch_ratio(v: &maglev_shared::params::VehicleParams) -> f64 {
    v.total_mass_kg() * v.sum_offset_sq_m2() / (v.magnets as f64 * v.inertia_kgm2)
}

/// Roots of `c[0] sⁿ + c[1] sⁿ⁻¹ + … + c[n]` as the eigenvalues of the companion matrix.
/// Leading zero coefficients lower the degree; an all-zero or constant polynomial has no roots.
pub fn polynomial_roots(coeffs: &[f64]) -> Result<Vec<Complex<f64>>, EigenError> {
    let first = match coeffs.iter().position(|&c| c != 0.0) {
        Some(i) => i,
        None => return Ok(Vec::new()),
    };
    let c = &coeffs[first..];
    let n = c.len() - 1;
    if n == 0 {
        return Ok(Vec::new());
    }
    // Companion matrix: ones on the subdiagonal, −c[n−j]/c[0] in the last column.
    let mut m = DMatrix::<f64>::zeros(n, n);
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    for i in 0..n {
        m[(i, n - 1)] = -c[n - i] / c[0];
    }
    let mut roots = eigenvalues(&m)?;
    // Stable order for printing: by real part, then imaginary part.
    roots.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    Ok(roots)
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::params::{
        ControlParams, GainSet, VehicleParams, VehiclePreset, DEFAULT_GAMMA0_HM, GRAVITY_M_PER_S2,
    };
    use std::f64::consts::TAU;

    const R0: f64 = 1.0;
    const HZ0: f64 = 0.02;
    const G: f64 = GRAVITY_M_PER_S2;

    fn show(label: &str, poles: &[Complex<f64>]) {
        let text: Vec<String> = poles
            .iter()
            .map(|p| {
                if p.im != 0.0 {
                    format!(
                        "{:.4} {:+.4}i (T = {:.4} s, ζ = {:.4})",
                        p.re,
                        p.im,
                        TAU / p.im.abs(),
                        -p.re / p.norm()
                    )
                } else {
                    format!("{:.4}", p.re)
                }
            })
            .collect();
        eprintln!("{label}: {}", text.join(", "));
    }

    fn max_re(poles: &[Complex<f64>]) -> f64 {
        poles.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max)
    }

    /// The roots satisfy the cubic (to rounding).
    fn assert_roots(poles: &[Complex<f64>], coeffs: [f64; 4]) {
        for &s in poles {
            let value = coeffs
                .iter()
                .fold(Complex::new(0.0, 0.0), |acc, &c| acc * s + c);
            let scale: f64 = coeffs
                .iter()
                .enumerate()
                .map(|(i, c)| c.abs() * s.norm().powi(3 - i as i32))
                .sum();
            assert!(value.norm() < 1e-10 * scale, "p({s}) = {value}");
        }
    }

    #[test]
    fn table_3_gains_are_stable_with_the_default_gamma0_in_heave_and_pitch() {
        for preset in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let c = ControlParams::preset(preset, GainSet::Paper);
            let v = VehicleParams::preset(preset);
            for (mode, ratio) in [("heave", 1.0), ("pitch", pitch_ratio(&v))] {
                let g = G * ratio;
                let poles = vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g).unwrap();
                show(
                    &format!(
                        "{} {mode} (ρ = {ratio:.2}) Kp {} Ki {} Γ0 {DEFAULT_GAMMA0_HM}",
                        preset.name(),
                        c.kp,
                        c.ki
                    ),
                    &poles,
                );
                assert_eq!(poles.len(), 3);
                assert_roots(
                    &poles,
                    [DEFAULT_GAMMA0_HM, c.kp + R0 * HZ0, c.ki, 2.0 * R0 * g],
                );
                assert!(max_re(&poles) < 0.0, "{poles:?}");
                // Routh margin: (Kp + R0 h_z0) Ki / (2 R0 ρ g Γ0) > 1; pitch is the tight one.
                let margin = (c.kp + R0 * HZ0) * c.ki / (2.0 * R0 * g * DEFAULT_GAMMA0_HM);
                eprintln!("  Routh margin {margin:.3}");
                assert!(margin > 1.3, "{mode}: margin {margin}");
            }
        }
    }

    #[test]
    fn physical_gamma0_is_unstable() {
        let mut growing = Vec::new();
        for preset in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let c = ControlParams::preset(preset, GainSet::Paper);
            let gamma0 = 2.0 * VehicleParams::preset(preset).kappa0();
            let poles = vertical_loop_poles(gamma0, c.kp, c.ki, R0, HZ0, G).unwrap();
            show(&format!("{} Γ0 = 2κ0 = {gamma0:.4}", preset.name()), &poles);
            assert!(max_re(&poles) > 0.0, "{poles:?}");
            let p = poles.iter().find(|p| p.re > 0.0 && p.im > 0.0).unwrap();
            growing.push(format!("{:.3} ± {:.3}i ({:.3} s)", p.re, p.im, TAU / p.im));
        }
        maglev_shared::docs::assert_measured(
            "control law",
            "physical Γ0 = 2κ0 unstable",
            &growing.join(", "),
        );
        let c = ControlParams::preset(VehiclePreset::Mg1, GainSet::Paper);
        let poles = vertical_loop_poles(0.0439, c.kp, c.ki, R0, HZ0, G).unwrap();
        let growing = poles.iter().find(|p| p.re > 0.0).unwrap();
        // MODEL-NOTES: a growing oscillation of period ≈ 0.95 s.
        assert!((TAU / growing.im.abs() - 0.95).abs() < 0.02, "{growing}");
    }

    #[test]
    fn routh_boundary_is_where_the_poles_cross() {
        let c = ControlParams::preset(VehiclePreset::Mg1, GainSet::Paper);
        let critical = (c.kp + R0 * HZ0) * c.ki / (2.0 * R0 * G);
        assert!((critical - 1.27e-3).abs() < 1e-5);
        maglev_shared::docs::assert_measured(
            "control law",
            "Routh boundary",
            &format!("{critical:.4e} H·m"),
        );
        let below = vertical_loop_poles(critical * 0.99, c.kp, c.ki, R0, HZ0, G).unwrap();
        let above = vertical_loop_poles(critical * 1.01, c.kp, c.ki, R0, HZ0, G).unwrap();
        assert!(max_re(&below) < 0.0 && max_re(&above) > 0.0);
    }

    #[test]
    fn negligible_lag_reproduces_the_critical_period() {
        // Γ0 → 0, Ki = 0, Kp = K_cr = 0.2: (Kp + R0 h_z0) s² + 2 R0 g = 0, period 0.666 s.
        let poles = vertical_loop_poles(0.0, 0.2, 0.0, R0, HZ0, G).unwrap();
        show("Γ0 = 0, Ki = 0, Kp = 0.2", &poles);
        assert_eq!(poles.len(), 2);
        for p in &poles {
            assert!(p.re.abs() < 1e-12);
            assert!((TAU / p.im.abs() - 0.666).abs() < 5e-4, "{p}");
        }
        let w = poles[0].im.abs();
        maglev_shared::docs::assert_measured(
            "control law",
            "Γ0 = 0, K_i = 0, K_p = 0.2: T_cr",
            &format!("±{w:.4}i, {:.4} s", TAU / w),
        );
        // The limit is continuous: a tiny Γ0 adds a fast real root and barely moves the pair.
        let poles = vertical_loop_poles(1e-8, 0.2, 0.0, R0, HZ0, G).unwrap();
        show("Γ0 = 1e-8, Ki = 0, Kp = 0.2", &poles);
        let pair = poles.iter().find(|p| p.im > 0.0).unwrap();
        assert!((TAU / pair.im - 0.666).abs() < 5e-4);
        // With Table 3's gains and Γ0 = 0: stable, lightly damped (ζ ≈ 0.05, T ≈ 0.55 s).
        let poles = vertical_loop_poles(0.0, 0.130, 0.166, R0, HZ0, G).unwrap();
        show("Γ0 = 0, Table 3 MG-1", &poles);
        let pair = poles.iter().find(|p| p.im > 0.0).unwrap();
        let zeta = -pair.re / pair.norm();
        assert!(pair.re < 0.0 && (zeta - 0.05).abs() < 0.01 && (TAU / pair.im - 0.55).abs() < 0.01);
    }

    #[test]
    fn sampled_heave_and_pitch_are_stable_at_1_ms_and_100_us_but_not_5_ms() {
        for preset in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let c = ControlParams::preset(preset, GainSet::Paper);
            let v = VehicleParams::preset(preset);
            for (mode, ratio) in [("heave", 1.0), ("pitch", pitch_ratio(&v))] {
                let g = G * ratio;
                for t in [1e-4, 1e-3] {
                    let z =
                        sampled_vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g, t)
                            .unwrap();
                    let s: Vec<Complex<f64>> = z[..3].iter().map(|z| z.ln() / t).collect();
                    show(
                        &format!("{} {mode} sampled at {t} s, s = ln z / T", preset.name()),
                        &s,
                    );
                    assert!((z[3] - 1.0).norm() < 1e-9, "gap-offset mode {}", z[3]);
                    assert!(
                        z[..3].iter().all(|z| z.norm() < 1.0),
                        "{mode} at {t}: {z:?}"
                    );
                }
                // The paper's 5 ms step is too coarse for a PI on a coil this fast.
                let z =
                    sampled_vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g, 5e-3)
                        .unwrap();
                assert!(
                    z.iter().any(|z| z.norm() > 1.0 + 1e-6),
                    "{mode} at 5 ms: {z:?}"
                );
                // A fine period reproduces the continuous poles.
                let fine = 1e-6;
                let z =
                    sampled_vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g, fine)
                        .unwrap();
                let mut s: Vec<Complex<f64>> = z[..3].iter().map(|z| z.ln() / fine).collect();
                s.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
                let p = vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g).unwrap();
                for (a, b) in s.iter().zip(&p) {
                    assert!((a - b).norm() < 1e-3 * b.norm(), "{a} vs {b}");
                }
            }
        }
        // The physical Γ0 is unstable sampled too.
        let z = sampled_vertical_loop_poles(0.0439, 0.130, 0.166, R0, HZ0, G, 0.001).unwrap();
        assert!(z.iter().any(|z| z.norm() > 1.0 + 1e-6));
    }

    /// One car's two loops with Table 3's gains: heave (g) and pitch (ρ g).
    struct Car {
        name: &'static str,
        kp: f64,
        ki: f64,
        rho: f64,
        two_kappa0: f64,
    }

    impl Car {
        fn both() -> [Car; 2] {
            [(VehiclePreset::Mg1, "MG-1"), (VehiclePreset::Mg2, "MG-2")].map(|(preset, name)| {
                let c = ControlParams::preset(preset, GainSet::Paper);
                let v = VehicleParams::preset(preset);
                Car {
                    name,
                    kp: c.kp,
                    ki: c.ki,
                    rho: pitch_ratio(&v),
                    two_kappa0: 2.0 * v.kappa0(),
                }
            })
        }

        /// (name, ρ) of the heave and the pitch loop.
        fn loops(&self) -> [(&'static str, f64); 2] {
            [("heave", 1.0), ("pitch", self.rho)]
        }

        /// Continuous Routh bound on Γ0 of the loop with ratio ρ (H·m).
        fn routh_bound(&self, rho: f64) -> f64 {
            (self.kp + R0 * HZ0) * self.ki / (2.0 * R0 * G * rho)
        }

        fn poles(&self, gamma0: f64, rho: f64) -> Vec<Complex<f64>> {
            vertical_loop_poles(gamma0, self.kp, self.ki, R0, HZ0, G * rho).unwrap()
        }

        fn sampled(&self, gamma0: f64, rho: f64, t: f64) -> Vec<Complex<f64>> {
            sampled_vertical_loop_poles(gamma0, self.kp, self.ki, R0, HZ0, G * rho, t).unwrap()
        }

        /// The largest |z| of both loops but the neutral z = 1.
        fn sampled_max_abs(&self, gamma0: f64, t: f64) -> f64 {
            self.loops()
                .iter()
                .map(|&(_, rho)| max_abs(&self.sampled(gamma0, rho, t)))
                .fold(0.0, f64::max)
        }
    }

    /// The largest |z| but the neutral z = 1.
    fn max_abs(z: &[Complex<f64>]) -> f64 {
        z.iter()
            .filter(|z| (**z - 1.0).norm() > 1e-7)
            .map(|z| z.norm())
            .fold(0.0, f64::max)
    }

    /// The largest x ≥ `start` up to which `stable` holds: steps of `step`, then bisection to `tol`.
    fn upper_limit(start: f64, step: f64, tol: f64, stable: impl Fn(f64) -> bool) -> f64 {
        assert!(stable(start), "unstable at the start, {start}");
        let mut lo = start;
        while stable(lo + step) {
            lo += step;
            assert!(lo < 1.0, "no limit found");
        }
        let mut hi = lo + step;
        while hi - lo > tol {
            let mid = 0.5 * (lo + hi);
            if stable(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// `n` significant figures.
    fn sig(x: f64, n: i32) -> String {
        let d = (n - 1 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.d$}")
    }

    /// Rounded to two significant figures, without decimals (206.1 → 210).
    fn round2(x: f64) -> String {
        let unit = 10f64.powi(x.log10().floor() as i32 - 1);
        format!("{:.0}", (x / unit).round() * unit)
    }

    /// A true minus sign, as the document writes negative figures.
    fn minus(s: String) -> String {
        s.replace('-', "−")
    }

    /// The pair with positive imaginary part, and the real root(s).
    fn split(poles: &[Complex<f64>]) -> (Complex<f64>, Vec<Complex<f64>>) {
        let pair = *poles
            .iter()
            .find(|p| p.im > 1e-9 * p.norm())
            .expect("an oscillatory pair");
        let real = poles
            .iter()
            .filter(|p| p.im.abs() <= 1e-9 * p.norm())
            .copied()
            .collect();
        (pair, real)
    }

    /// "re ± imi" with `d` decimals.
    fn pair(p: Complex<f64>, d: usize) -> String {
        minus(format!("{:.d$} ± {:.d$}i", p.re, p.im.abs()))
    }

    fn table(header: &str, rows: &[(String, Vec<String>)]) -> String {
        let columns = header.matches('|').count() - 1;
        let mut t = format!("{header}\n|{}\n", " --- |".repeat(columns));
        for (label, cells) in rows {
            t += &format!("| {label} | {} |\n", cells.join(" | "));
        }
        t
    }

    /// docs/MODEL.md §3.5's figures: the bounds on Γ0 and the period, the continuous poles and
    /// the sampled loop, rendered here and compared with its blocks `gamma0 bounds`,
    /// `continuous poles` and `sampled loop`; §6 and §7.6 quote the same period limits, §5 and §7
    /// the ratio 2κ0/Γ0, §5 and §7.6 2κ0, §7.4 ρ.
    #[test]
    fn model_md_3_5_quotes_the_bounds_and_poles_computed_here() {
        let cars = Car::both();
        let per_car = |f: &dyn Fn(&Car) -> String| cars.iter().map(f).collect::<Vec<_>>();
        let coil = |car: &Car| {
            let k = car.kp / (R0 * HZ0);
            (k, 1.0 / ((k + 1.0) / (k - 1.0)).ln())
        };
        let stable_period = |car: &Car, t: f64| car.sampled_max_abs(DEFAULT_GAMMA0_HM, t) < 1.0;
        let period_limit = |car: &Car| upper_limit(1e-3, 1e-5, 1e-10, |t| stable_period(car, t));
        let limits = per_car(&|car| format!("{:.3} ms", 1e3 * period_limit(car)));
        // MG-2's pitch bound is the tightest of the four continuous ones.
        let tightest = cars[1].routh_bound(cars[1].rho);
        assert!(cars
            .iter()
            .flat_map(|c| c.loops().map(|(_, rho)| c.routh_bound(rho)))
            .all(|b| b >= tightest));
        for car in &cars {
            // §3.5's prose: 2κ0 is hundreds of times the default, 10–100 times the heave bound;
            // the coil-mode estimate of the period limit is within 1 % of the exact one.
            assert!((100.0..1000.0).contains(&(car.two_kappa0 / DEFAULT_GAMMA0_HM)));
            assert!((10.0..100.0).contains(&(car.two_kappa0 / car.routh_bound(1.0))));
            let estimate = DEFAULT_GAMMA0_HM / (coil(car).1 * R0 * HZ0);
            assert!(
                (period_limit(car) / estimate - 1.0).abs() < 0.01,
                "{}",
                car.name
            );
        }
        // The 5 ms scan: every Γ0 from 2e-4 to 8e-4 in steps of 1e-6.
        let scan_5ms = |car: &Car| {
            let z: Vec<(f64, f64)> = (0..=600)
                .map(|i| {
                    let gamma0 = 2e-4 + i as f64 * 1e-6;
                    (gamma0, car.sampled_max_abs(gamma0, 5e-3))
                })
                .collect();
            let stable: Vec<usize> = (0..z.len()).filter(|&i| z[i].1 < 1.0).collect();
            match (stable.first(), stable.last()) {
                (Some(&a), Some(&b)) => {
                    assert_eq!(b - a + 1, stable.len(), "{}: one window", car.name);
                    let least = stable.iter().map(|&i| z[i].1).fold(f64::INFINITY, f64::min);
                    format!("{:.3e} … {:.3e}, max \\|z\\| ≥ {least:.4}", z[a].0, z[b].0)
                }
                _ => {
                    let least = z.iter().map(|z| z.1).fold(f64::INFINITY, f64::min);
                    format!("none (max \\|z\\| ≥ {least:.4})")
                }
            }
        };
        let gamma0_limit = |car: &Car, t: f64| {
            upper_limit(DEFAULT_GAMMA0_HM, 1e-6, 1e-10, |g| {
                car.sampled_max_abs(g, t) < 1.0
            })
        };
        let bounds = table(
            "| Table 3 gains | MG-1 | MG-2 |",
            &[
                (
                    "K_p, K_i".into(),
                    per_car(&|c| format!("{:.3}, {:.3}", c.kp, c.ki)),
                ),
                (
                    "1. heave, continuous: Γ0 < (K_p + R0 h_z0) K_i / (2 R0 g)".into(),
                    per_car(&|c| format!("{:.3e} H·m", c.routh_bound(1.0))),
                ),
                (
                    "physical Γ0 = 2κ0; times the heave bound; its growing pair (period)".into(),
                    per_car(&|c| {
                        let (p, _) = split(&c.poles(c.two_kappa0, 1.0));
                        assert!(p.re > 0.0);
                        format!(
                            "{:.4} H·m; {:.0} ×; {} ({:.3} s)",
                            c.two_kappa0,
                            c.two_kappa0 / c.routh_bound(1.0),
                            pair(p, 2),
                            TAU / p.im
                        )
                    }),
                ),
                (
                    "2. ρ = M0 Σd_k² / (K I_T)".into(),
                    per_car(&|c| format!("{:.3}", c.rho)),
                ),
                (
                    "pitch, continuous: Γ0 < heave bound / ρ".into(),
                    per_car(&|c| format!("{:.3e} H·m", c.routh_bound(c.rho))),
                ),
                (
                    "3. sampled coil mode: k = K_p/(R0 h_z0); c = 1/ln((k+1)/(k−1))".into(),
                    per_car(&|c| {
                        let (k, c) = coil(c);
                        format!("{k:.1}; {c:.2}")
                    }),
                ),
                (
                    "sampled, T = 1 ms: Γ0 > c R0 h_z0 T".into(),
                    per_car(&|c| format!("{:.2e} H·m", coil(c).1 * R0 * HZ0 * 1e-3)),
                ),
                (
                    format!(
                        "Γ0 = {DEFAULT_GAMMA0_HM:e}: longest period, Γ0/(c R0 h_z0); exact \
                         (sampled eigenvalues of both loops)"
                    ),
                    per_car(&|c| {
                        format!(
                            "{:.2} ms; {:.3} ms",
                            1e3 * DEFAULT_GAMMA0_HM / (coil(c).1 * R0 * HZ0),
                            1e3 * period_limit(c)
                        )
                    }),
                ),
                (
                    "T = 5 ms: Γ0 > c R0 h_z0 T".into(),
                    per_car(&|c| format!("{:.2e} H·m", coil(c).1 * R0 * HZ0 * 5e-3)),
                ),
                (
                    "T = 5 ms: Γ0 with both loops stable (every 1e-6 from 2e-4 to 8e-4)".into(),
                    per_car(&scan_5ms),
                ),
                (
                    "largest Γ0 with both loops stable: continuous; sampled at 1 ms; at 0.1 ms"
                        .into(),
                    per_car(&|c| {
                        format!(
                            "{:.3e}; {:.3e}; {:.3e}",
                            c.routh_bound(c.rho),
                            gamma0_limit(c, 1e-3),
                            gamma0_limit(c, 1e-4)
                        )
                    }),
                ),
            ],
        );

        let mut continuous = Vec::new();
        for car in &cars {
            for (mode, rho) in car.loops() {
                let poles = car.poles(DEFAULT_GAMMA0_HM, rho);
                let (p, real) = split(&poles);
                assert_eq!(real.len(), 1);
                continuous.push((
                    format!("{} {mode}", car.name),
                    vec![
                        if rho == 1.0 {
                            "1".into()
                        } else {
                            format!("{rho:.3}")
                        },
                        minus(format!("{:.1}", real[0].re)),
                        pair(p, 3),
                        format!("{} s", sig(TAU / p.im, 3)),
                        sig(-p.re / p.norm(), 2),
                        format!("{:.1} s", -1.0 / p.re),
                        sig(car.routh_bound(rho) / DEFAULT_GAMMA0_HM, 3),
                    ],
                ));
            }
        }
        // The paper's assumption 6, Γ0 = 0: the cubic's fast root goes to −∞.
        let zero = &cars[0].poles(0.0, 1.0);
        assert_eq!(zero.len(), 2);
        let (p, _) = split(zero);
        continuous.push((
            "MG-1 heave, Γ0 = 0".into(),
            vec![
                "1".into(),
                "—".into(),
                pair(p, 3),
                format!("{} s", sig(TAU / p.im, 3)),
                sig(-p.re / p.norm(), 2),
                format!("{:.1} s", -1.0 / p.re),
                "—".into(),
            ],
        ));
        let continuous = table(
            "| loop | ρ | fast real pole (1/s) | oscillatory pair (1/s) | period | ζ | decay time \
             1/(ζω) | Routh margin |",
            &continuous,
        );

        let columns: Vec<(&Car, f64)> = cars
            .iter()
            .flat_map(|c| c.loops().map(|(_, rho)| (c, rho)))
            .collect();
        let mut sampled = Vec::new();
        for (label, t) in [("0.1 ms", 1e-4), ("1 ms", 1e-3), ("5 ms", 5e-3)] {
            sampled.push((
                format!("max \\|z\\| but z = 1, T = {label}"),
                columns
                    .iter()
                    .map(|&(c, rho)| {
                        let m = max_abs(&c.sampled(DEFAULT_GAMMA0_HM, rho, t));
                        if m < 1.0 {
                            format!("{m:.6}")
                        } else {
                            format!("{m:.3} (unstable)")
                        }
                    })
                    .collect(),
            ));
        }
        for (label, t) in [("1 ms", 1e-3), ("0.1 ms", 1e-4)] {
            let (mut pairs, mut coils) = (Vec::new(), Vec::new());
            for &(c, rho) in &columns {
                let z: Vec<Complex<f64>> = c
                    .sampled(DEFAULT_GAMMA0_HM, rho, t)
                    .into_iter()
                    .filter(|z| (*z - 1.0).norm() > 1e-7)
                    .collect();
                // The pair and the coil mode in z: ln z of a negative real z has im = π too.
                let (zp, coil) = split(&z);
                let p = zp.ln() / t;
                let zeta = -p.re / p.norm();
                // Sampling damps the slow pair; the pitch pair still decays over more than ten
                // periods.
                let (q, _) = split(&c.poles(DEFAULT_GAMMA0_HM, rho));
                assert!(zeta > -q.re / q.norm(), "{} {rho} at {t}", c.name);
                if rho != 1.0 {
                    for p in [p, q] {
                        assert!(-1.0 / p.re > 10.0 * TAU / p.im, "{} at {t}: {p}", c.name);
                    }
                }
                pairs.push(format!(
                    "{} ({}; {:.1} s)",
                    pair(p, 3),
                    sig(zeta, 2),
                    -1.0 / p.re
                ));
                assert_eq!(coil.len(), 1);
                let r = coil[0].re;
                let s = minus(format!("{:.1}", r.abs().ln() / t));
                coils.push(if r < 0.0 {
                    format!("{s} + iπ/T ({:.2})", r.abs())
                } else {
                    format!("{s} ({r:.2})")
                });
            }
            sampled.push((
                format!("slow pair s = ln z / T (ζ; 1/(ζω)), T = {label}"),
                pairs,
            ));
            sampled.push((format!("coil mode s (\\|z\\|), T = {label}"), coils));
        }
        let sampled = table(
            "| Γ0 = 8e-5, Table 3 gains | MG-1 heave | MG-1 pitch | MG-2 heave | MG-2 pitch |",
            &sampled,
        );
        assert_eq!(DEFAULT_GAMMA0_HM, 8e-5, "the sampled table's header");

        let doc = maglev_shared::docs::model_md();
        let mut failed = Vec::new();
        for (name, rendered) in [
            ("gamma0 bounds", &bounds),
            ("continuous poles", &continuous),
            ("sampled loop", &sampled),
        ] {
            if maglev_shared::docs::block(&doc, name) != Some(rendered.as_str()) {
                failed.push(format!("block {name} should be:\n{rendered}"));
            }
        }
        // §6 and §7.6 quote the period limits, §5 and §7 the ratio of the coils'
        // time constants, §5 and §7.6 2κ0, §7.4 ρ.
        let flat = doc.split_whitespace().collect::<Vec<_>>().join(" ");
        for sentence in [
            format!(
                "keeps the sampled loop stable for control periods up to {} (MG-1) and {} (MG-2)",
                limits[0], limits[1]
            ),
            format!(
                "| longest period | {} (MG-2, gains fixed, §3.5) |",
                limits[1]
            ),
            // §5 and §7.6 quote 2κ0 and its ratio to Γ0.
            format!(
                "(2κ0 ≈ {:.3} / {:.3} H·m) would make Table 3's gains unstable. The default Γ0 is \
                 {} (MG-1) and {} (MG-2) times smaller than 2κ0",
                cars[0].two_kappa0,
                cars[1].two_kappa0,
                round2(cars[0].two_kappa0 / DEFAULT_GAMMA0_HM),
                round2(cars[1].two_kappa0 / DEFAULT_GAMMA0_HM)
            ),
            format!(
                "| Γ0 | 8e-5 H·m | 2κ0 ({:.3} / {:.3} H·m) |",
                cars[0].two_kappa0, cars[1].two_kappa0
            ),
            // §7.4 quotes ρ.
            format!(
                "ρ = {:.2} MG-1, {:.2} MG-2 times lighter",
                cars[0].rho, cars[1].rho
            ),
            // §7: the paper's coil is 2κ0/Γ0 times faster than a U magnet's (2 figures).
            format!(
                "with a coil {}–{} times faster than a U magnet of its size (§3.5)",
                round2(cars[1].two_kappa0 / DEFAULT_GAMMA0_HM),
                round2(cars[0].two_kappa0 / DEFAULT_GAMMA0_HM)
            ),
        ] {
            if !flat.contains(&sentence) {
                failed.push(format!("no sentence \"{sentence}\""));
            }
        }
        assert!(
            failed.is_empty(),
            "docs/MODEL.md §3.5 (controller/src/stability.rs):\n{}",
            failed.join("\n")
        );
    }

    #[test]
    fn polynomial_roots_edge_cases() {
        assert!(polynomial_roots(&[0.0, 0.0]).unwrap().is_empty());
        assert!(polynomial_roots(&[3.0]).unwrap().is_empty());
        let r = polynomial_roots(&[2.0, -6.0]).unwrap();
        assert_eq!(r.len(), 1);
        assert!((r[0].re - 3.0).abs() < 1e-15);
        let r = polynomial_roots(&[1.0, -6.0, 11.0, -6.0]).unwrap();
        for (root, exact) in r.iter().zip([1.0, 2.0, 3.0]) {
            assert!((root.re - exact).abs() < 1e-12 && root.im.abs() < 1e-12);
        }
    }
}
