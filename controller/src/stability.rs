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
) -> Vec<Complex<f64>> {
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
) -> Vec<Complex<f64>> {
    if !(gamma0 > 0.0 && period_s > 0.0) {
        return Vec::new();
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
    let mut z: Vec<Complex<f64>> = m.complex_eigenvalues().iter().copied().collect();
    z.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(a.im.total_cmp(&b.im)));
    z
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
pub fn polynomial_roots(coeffs: &[f64]) -> Vec<Complex<f64>> {
    let first = match coeffs.iter().position(|&c| c != 0.0) {
        Some(i) => i,
        None => return Vec::new(),
    };
    let c = &coeffs[first..];
    let n = c.len() - 1;
    if n == 0 {
        return Vec::new();
    }
    // Companion matrix: ones on the subdiagonal, −c[n−j]/c[0] in the last column.
    let mut m = DMatrix::<f64>::zeros(n, n);
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    for i in 0..n {
        m[(i, n - 1)] = -c[n - i] / c[0];
    }
    let mut roots: Vec<Complex<f64>> = m.complex_eigenvalues().iter().copied().collect();
    // Stable order for printing: by real part, then imaginary part.
    roots.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    roots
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
                let poles = vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g);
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
            let poles = vertical_loop_poles(gamma0, c.kp, c.ki, R0, HZ0, G);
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
        let poles = vertical_loop_poles(0.0439, c.kp, c.ki, R0, HZ0, G);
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
        let below = vertical_loop_poles(critical * 0.99, c.kp, c.ki, R0, HZ0, G);
        let above = vertical_loop_poles(critical * 1.01, c.kp, c.ki, R0, HZ0, G);
        assert!(max_re(&below) < 0.0 && max_re(&above) > 0.0);
    }

    #[test]
    fn negligible_lag_reproduces_the_critical_period() {
        // Γ0 → 0, Ki = 0, Kp = K_cr = 0.2: (Kp + R0 h_z0) s² + 2 R0 g = 0, period 0.666 s.
        let poles = vertical_loop_poles(0.0, 0.2, 0.0, R0, HZ0, G);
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
        let poles = vertical_loop_poles(1e-8, 0.2, 0.0, R0, HZ0, G);
        show("Γ0 = 1e-8, Ki = 0, Kp = 0.2", &poles);
        let pair = poles.iter().find(|p| p.im > 0.0).unwrap();
        assert!((TAU / pair.im - 0.666).abs() < 5e-4);
        // With Table 3's gains and Γ0 = 0: stable, lightly damped (ζ ≈ 0.05, T ≈ 0.55 s).
        let poles = vertical_loop_poles(0.0, 0.130, 0.166, R0, HZ0, G);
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
                        sampled_vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g, t);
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
                    sampled_vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g, 5e-3);
                assert!(
                    z.iter().any(|z| z.norm() > 1.0 + 1e-6),
                    "{mode} at 5 ms: {z:?}"
                );
                // A fine period reproduces the continuous poles.
                let fine = 1e-6;
                let z =
                    sampled_vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g, fine);
                let mut s: Vec<Complex<f64>> = z[..3].iter().map(|z| z.ln() / fine).collect();
                s.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
                let p = vertical_loop_poles(DEFAULT_GAMMA0_HM, c.kp, c.ki, R0, HZ0, g);
                for (a, b) in s.iter().zip(&p) {
                    assert!((a - b).norm() < 1e-3 * b.norm(), "{a} vs {b}");
                }
            }
        }
        // The physical Γ0 is unstable sampled too.
        let z = sampled_vertical_loop_poles(0.0439, 0.130, 0.166, R0, HZ0, G, 0.001);
        assert!(z.iter().any(|z| z.norm() > 1.0 + 1e-6));
    }

    #[test]
    fn polynomial_roots_edge_cases() {
        assert!(polynomial_roots(&[0.0, 0.0]).is_empty());
        assert!(polynomial_roots(&[3.0]).is_empty());
        let r = polynomial_roots(&[2.0, -6.0]);
        assert_eq!(r.len(), 1);
        assert!((r[0].re - 3.0).abs() < 1e-15);
        let r = polynomial_roots(&[1.0, -6.0, 11.0, -6.0]);
        for (root, exact) in r.iter().zip([1.0, 2.0, 3.0]) {
            assert!((root.re - exact).abs() < 1e-12 && root.im.abs() < 1e-12);
        }
    }
}
