//! Lateral LQR (Eqs. 15–21): the optimal state feedback for the car's lateral rigid-body motion
//! `M0·ü = g`, state `y = (u, u̇)`, cost `∫ y'Qy + R g² dt` with `Q = diag(k_w, 0)`,
//! `R = k_w/Ψ²`.
//!
//! The gain is computed numerically with [`crate::riccati::solve_care`] rather than typed in from
//! Eq. 21, so that the closed form is a *check* of the solver and of the paper's algebra, not an
//! assumption. The result is `g = −(G1·u + G2·u̇)` with `G1 = Ψ`, `G2 = √(2 M0 Ψ)`, whatever
//! `k_w` (only the ratio `k_w/R = Ψ²` matters).

use nalgebra::DMatrix;

use crate::riccati::{solve_care, RiccatiError};

/// Why [`LateralLqr::new`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    #[error("LQR parameter {name} = {value} must be a positive finite number")]
    NotPositive { name: &'static str, value: f64 },
    #[error("LQR Riccati equation for M0 = {mass_kg} kg, Ψ = {psi_n_per_m} N/m: {source}")]
    Riccati {
        mass_kg: f64,
        psi_n_per_m: f64,
        source: RiccatiError,
    },
}

/// The solved lateral regulator: gains `(G1, G2)` of `g = −(G1·u + G2·u̇)` and the Riccati
/// matrix behind them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralLqr {
    mass_kg: f64,
    psi_n_per_m: f64,
    k_w: f64,
    g1: f64,
    g2: f64,
    p: [[f64; 2]; 2],
}

impl LateralLqr {
    /// Solves the CARE for car mass `M0` (kg), stiffness `Ψ = Ψ0 + ψ` (N/m) and state weight
    /// `k_w` (any positive value gives the same gains; it only scales `P`).
    pub fn new(mass_kg: f64, psi_n_per_m: f64, k_w: f64) -> Result<Self, LqrError> {
        for (name, value) in [
            ("mass_kg", mass_kg),
            ("psi_n_per_m", psi_n_per_m),
            ("k_w", k_w),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LqrError::NotPositive { name, value });
            }
        }
        let (a, b, q, r) = system(mass_kg, psi_n_per_m, k_w);
        let p = solve_care(&a, &b, &q, &r).map_err(|source| LqrError::Riccati {
            mass_kg,
            psi_n_per_m,
            source,
        })?;
        // G = R⁻¹ B' P, with the minus sign kept in the law: g = −G y.
        let gain = (b.transpose() * &p) / r[(0, 0)];
        Ok(Self {
            mass_kg,
            psi_n_per_m,
            k_w,
            g1: gain[(0, 0)],
            g2: gain[(0, 1)],
            p: [[p[(0, 0)], p[(0, 1)]], [p[(1, 0)], p[(1, 1)]]],
        })
    }

    /// `(G1, G2)` (N/m, N·s/m), both positive: the law is `g = −(G1·u + G2·u̇)`.
    pub fn gains(&self) -> (f64, f64) {
        (self.g1, self.g2)
    }

    /// Eq. 21 with `R = k_w/Ψ²`: `(Ψ, √(2 M0 Ψ))`.
    pub fn closed_form_gains(mass_kg: f64, psi_n_per_m: f64) -> (f64, f64) {
        (psi_n_per_m, (2.0 * mass_kg * psi_n_per_m).sqrt())
    }

    /// The Riccati matrix `P` of the standard form `A'P + PA − P B R⁻¹ B' P + Q = 0`.
    pub fn riccati_matrix(&self) -> [[f64; 2]; 2] {
        self.p
    }

    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    pub fn psi_n_per_m(&self) -> f64 {
        self.psi_n_per_m
    }

    pub fn k_w(&self) -> f64 {
        self.k_w
    }
}

/// `(A, B, Q, R)` of Eqs. 15, 19 with `R = k_w/Ψ²`.
fn system(
    mass_kg: f64,
    psi: f64,
    k_w: f64,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0 / mass_kg]);
    let q = DMatrix::from_row_slice(2, 2, &[k_w, 0.0, 0.0, 0.0]);
    let r = DMatrix::from_element(1, 1, k_w / (psi * psi));
    (a, b, q, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::params::{VehicleParams, VehiclePreset};

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    const CASES: [(f64, f64, f64); 7] = [
        (21_000.0, 1.875e6, 1.0), // about the paper's car: Ψ = 1.25 × 1.5e6
        (21_000.0, 1.5e6, 1e6),
        (21_000.0, 1.875e6, 1e-6),
        (1.0, 1.0, 1.0),
        (500.0, 2.0e4, 3.0),
        (5.0e4, 1.0e7, 1e9),
        (3500.0, 3.0e5, 0.01),
    ];

    #[test]
    fn numerical_gain_matches_closed_form_of_eq_21() {
        for (m0, psi, kw) in CASES {
            let lqr = LateralLqr::new(m0, psi, kw).unwrap();
            let (g1, g2) = lqr.gains();
            let (c1, c2) = LateralLqr::closed_form_gains(m0, psi);
            assert!(
                rel(g1, c1) < 1e-9,
                "M0 {m0} Ψ {psi} k_w {kw}: G1 {g1} vs {c1}"
            );
            assert!(
                rel(g2, c2) < 1e-9,
                "M0 {m0} Ψ {psi} k_w {kw}: G2 {g2} vs {c2}"
            );
        }
        // The paper's car itself: Ψ = 1.25 Ψ0 (Eq. 28) of the preset, not of Table 2's rounded Ψ0.
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let (m0, psi) = (v.total_mass_kg(), 1.25 * v.psi0());
        let (g1, g2) = LateralLqr::new(m0, psi, 1.0).unwrap().gains();
        let (c1, c2) = LateralLqr::closed_form_gains(m0, psi);
        assert!(rel(g1, c1) < 1e-9 && rel(g2, c2) < 1e-9);
        maglev_shared::docs::assert_measured(
            "control law",
            "LQR gain vs Eq. 21 closed form (7 cases and the paper's car)",
            &format!("G1 = {g1:.2}, G2 = {g2:.3} (paper's car)"),
        );
    }

    #[test]
    fn closed_loop_is_critically_damped_by_eq_22() {
        // M0 s² + √(2M0Ψ) s + Ψ: ζ = √(2M0Ψ)/(2√(M0Ψ)) = 1/√2 for any M0, Ψ.
        let (m0, psi) = (21_000.0, 1.875e6);
        let (g1, g2) = LateralLqr::new(m0, psi, 1.0).unwrap().gains();
        let zeta = g2 / (2.0 * (m0 * g1).sqrt());
        assert!(rel(zeta, std::f64::consts::FRAC_1_SQRT_2) < 1e-9);
    }

    #[test]
    fn paper_scaling_of_eqs_17_18_gives_the_same_gain() {
        // Eq. 17: PA − ½ P B R⁻¹ B' P + A'P + 2Q = 0 is the standard CARE with (2Q, 2R),
        // and Eq. 18: G = −½ R⁻¹ B' P; its P is twice the standard one, G is the same.
        for (m0, psi, kw) in CASES {
            let (a, b, q, r) = system(m0, psi, kw);
            let r0 = r[(0, 0)];
            let p_paper = solve_care(&a, &b, &(&q * 2.0), &(&r * 2.0)).unwrap();
            let gain = (b.transpose() * &p_paper) * (0.5 / r0);
            let (c1, c2) = LateralLqr::closed_form_gains(m0, psi);
            assert!(rel(gain[(0, 0)], c1) < 1e-9 && rel(gain[(0, 1)], c2) < 1e-9);

            let std_p = LateralLqr::new(m0, psi, kw).unwrap().riccati_matrix();
            for (i, j) in [(0, 0), (0, 1), (1, 1)] {
                assert!(rel(p_paper[(i, j)], 2.0 * std_p[i][j]) < 1e-9);
            }
            // Eq. 20's off-diagonal and (2,2) entries as printed.
            let s = (kw * r0).sqrt();
            assert!(rel(p_paper[(0, 1)], 2.0 * m0 * s) < 1e-9);
            assert!(rel(p_paper[(1, 1)], 2.0 * m0 * (2.0 * m0 * r0 * s).sqrt()) < 1e-9);
            // Its (1,1) entry as printed, 2M0·√(√(k_w/R)·k_w/M0), is not dimensionally a
            // solution (a typesetting slip that the gain does not use); the CARE's (1,2)
            // equation gives p11 = 2·√(2 M0 k_w √(k_w R)).
            assert!(rel(p_paper[(0, 0)], 2.0 * (2.0 * m0 * kw * s).sqrt()) < 1e-9);
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = LateralLqr::new(21_000.0, -1.0, 1.0).unwrap_err();
        assert_eq!(
            e,
            LqrError::NotPositive {
                name: "psi_n_per_m",
                value: -1.0
            }
        );
        assert!(e.to_string().contains("psi_n_per_m = -1"));
        assert!(LateralLqr::new(f64::NAN, 1.0, 1.0).is_err());
        assert!(LateralLqr::new(1.0, 1.0, 0.0).is_err());
    }
}
