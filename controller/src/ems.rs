//! The EMS levitation law: per magnet, state feedback on its gap, gap rate and flux γ = i/h_z,
//! with integral action on the gap error — an LQR designed on the sampled single-magnet model
//! at the run's period — and the integrals taken over the car's rigid-body modes so that K
//! magnets under one rigid car never fight each other (docs/MODEL.md §7).
//!
//! **The magnet** ([`MagnetPlant`], linearised by the plant from its own force law and handed
//! in): mass m = M0/K below a rigid rail, gap h (closing as the magnet rises), flux variable γ:
//!
//! ```text
//! m ḧ = −(F_γ δγ + F_h δh)            (the attraction F(γ, h) = κ0 γ² (1 − κ_y), up on the magnet)
//! Γ0 γ̇ = V − R0 γ h                   (Eq. 30 with Γ0 = 2κ0: the flux linkage is Γ0 γ)
//! ```
//!
//! **The design** ([`design`]): the zero-order-hold discretisation at period T, augmented with
//! the integral `x_I[n+1] = x_I[n] + T δh[n]`, and the discrete LQR of `u = δV = −K (δh, δḣ, δγ,
//! x_I)` with Bryson weights ([`Weights`]: each state's and the voltage's largest acceptable
//! excursion).
//!
//! **The law at run time** ([`EmsLevitation`]): magnet k applies
//! `V_k = V0 − (k_gap e_k + k_rate ė_k + k_flux δγ_k + k_int S_k)`, clamped to the supply, with
//! `S_k = I_heave + (d_k − d̄) I_pitch`, `I_heave += T (min_k e_k + max_k e_k)/2` and `I_pitch +=
//! T Σ w_k e_k` (the least-squares pitch of the gap errors). For one magnet `S = ∫e`, the design's
//! integral exactly; for K magnets only the two combinations a rigid car can change are
//! integrated, the K − 2 others (how the weight is shared) are not, so no force fight can wind up.
//! On the module car (`ControllerSetup::groups` > 1) the same holds per module: each group of
//! magnets on one rigid frame has its own I_heave and I_pitch over its own offsets.
//!
//! Why the mid-range, not the mean, for heave: over a girder deflected under the car a rigid car
//! cannot zero every gap, and the mean of a curved rail's gaps leaves the end magnets about twice
//! as far from h_z0 as the middle ones (for MG-2 on the static deflection +3.67 / −2.30 mm); the
//! mid-range centres the extremes (±2.99 mm), which is what the margin to touching depends on.

use crate::riccati::{dare_gain, solve_dare, RiccatiError};
use crate::sampled::{self, Feedback, Plant};
use crate::MIN_GAP_M;
use maglev_shared::params::EmsWeights;
use nalgebra::{DMatrix, DVector};

/// The linearised single magnet, from the plant's force law at the operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetPlant {
    /// The mass one magnet carries (kg): M0/K for heave, I_T/Σd_k² for the pitch mode.
    pub mass_kg: f64,
    /// ∂F/∂γ at the operating point (N per A/m).
    pub force_per_flux: f64,
    /// ∂F/∂h at constant γ (N/m).
    pub force_per_gap: f64,
    pub resistance_ohm: f64,
    /// Γ0 of Eq. 30 (H·m).
    pub coil_hm: f64,
    /// Operating gap h_z0 (m) and flux γ_z0 = i0/h_z0 (A/m).
    pub gap0_m: f64,
    pub flux0: f64,
}

/// The two open-loop poles that bound what a levitation controller fights (1/s): the unstable
/// pole of the magnet with its current held (a perfect current amplifier) and with its voltage
/// held (the coil's lag in the loop).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OpenLoopPoles {
    pub current_held: f64,
    pub voltage_held: f64,
}

impl MagnetPlant {
    /// States (δh, δḣ, δγ), input δV.
    pub fn linear(&self) -> Plant {
        let (m, r, g) = (self.mass_kg, self.resistance_ohm, self.coil_hm);
        Plant {
            a: DMatrix::from_row_slice(
                3,
                3,
                &[
                    0.0,
                    1.0,
                    0.0,
                    -self.force_per_gap / m,
                    0.0,
                    -self.force_per_flux / m,
                    -r * self.flux0 / g,
                    0.0,
                    -r * self.gap0_m / g,
                ],
            ),
            b: DVector::from_vec(vec![0.0, 0.0, 1.0 / g]),
        }
    }

    /// The same magnet carrying another mass (the pitch mode's I_T/Σd_k²).
    pub fn with_mass(&self, mass_kg: f64) -> Self {
        Self { mass_kg, ..*self }
    }

    pub fn open_loop_poles(&self) -> OpenLoopPoles {
        // Current held: δi = h0 δγ + γ0 δh = 0, so m ḧ = (F_γ γ0/h0 − F_h) δh.
        let stiffness = self.force_per_flux * self.flux0 / self.gap0_m - self.force_per_gap;
        let voltage_held = self
            .linear()
            .a
            .complex_eigenvalues()
            .iter()
            .map(|s| s.re)
            .fold(f64::NEG_INFINITY, f64::max);
        OpenLoopPoles {
            current_held: (stiffness / self.mass_kg).sqrt(),
            voltage_held,
        }
    }
}

/// Bryson weights of the design (see [`EmsWeights`]).
pub type Weights = EmsWeights;

/// The weights of every EMS run (docs/MODEL.md §7.3): a 1 mm gap, 0.1 m/s, 5 % of the flux,
/// 0.1 mm·s of integrated gap error, 50 V (a fifth of the supply).
pub const WEIGHTS: Weights = Weights {
    gap_m: 1e-3,
    gap_rate_m_per_s: 0.1,
    flux_fraction: 0.05,
    integral_m_s: 1e-4,
    voltage_v: 50.0,
};

/// The weights of the module car's magnets (docs/MODEL.md §10.3): those of [`WEIGHTS`] but a
/// five times smaller integral excursion, 0.02 mm·s. A module is light (its own mass per
/// magnet, a quarter to a fifth of the rigid car's share) and its loops are alike, so the
/// design keeps a delay margin several times the rigid car's with the tighter integral that
/// holds the gap while the body, resonant near the spans' passing frequency at 70–90 km/h,
/// works its air springs against the modules.
pub const MODULE_WEIGHTS: Weights = Weights {
    integral_m_s: 2e-5,
    ..WEIGHTS
};

/// The gains of the law, in the order of the state (δh, δḣ, δγ, x_I).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EmsGains {
    pub k_gap_v_per_m: f64,
    pub k_gap_rate_v_s_per_m: f64,
    pub k_flux_v_m_per_a: f64,
    pub k_integral_v_per_m_s: f64,
}

impl EmsGains {
    /// The gains as the analysis's feedback (integrating the gap error).
    pub fn feedback(&self) -> Feedback {
        Feedback {
            kx: DVector::from_vec(vec![
                self.k_gap_v_per_m,
                self.k_gap_rate_v_s_per_m,
                self.k_flux_v_m_per_a,
            ]),
            kc: self.k_integral_v_per_m_s,
            c: DVector::from_vec(vec![1.0, 0.0, 0.0]),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    #[error("the EMS design needs a positive finite {name}, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("no stabilising EMS design at a period of {period_s} s: the discrete Riccati equation has no solution")]
    NoDesign {
        period_s: f64,
        #[source]
        source: RiccatiError,
    },
}

/// The discrete LQR of one magnet at `period_s` (see the module docs).
pub fn design(plant: &MagnetPlant, period_s: f64, w: &Weights) -> Result<EmsGains, DesignError> {
    for (name, value) in [
        ("period", period_s),
        ("mass", plant.mass_kg),
        ("coil constant", plant.coil_hm),
        ("resistance", plant.resistance_ohm),
        ("gap", plant.gap0_m),
        ("flux", plant.flux0),
        ("weight on the gap", w.gap_m),
        ("weight on the gap rate", w.gap_rate_m_per_s),
        ("weight on the flux", w.flux_fraction),
        ("weight on the integral", w.integral_m_s),
        ("weight on the voltage", w.voltage_v),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(DesignError::NotPositive { name, value });
        }
    }
    let t = period_s;
    let (phi, gam) = sampled::zoh(&plant.linear(), t);
    // Scaled coordinates x̃ = x / x_max, ũ = u / u_max keep the Riccati solve well conditioned.
    let scale = [
        w.gap_m,
        w.gap_rate_m_per_s,
        w.flux_fraction * plant.flux0,
        w.integral_m_s,
    ];
    let mut a = DMatrix::<f64>::zeros(4, 4);
    for i in 0..3 {
        for j in 0..3 {
            a[(i, j)] = phi[(i, j)] * scale[j] / scale[i];
        }
    }
    a[(3, 0)] = t * scale[0] / scale[3];
    a[(3, 3)] = 1.0;
    let mut b = DMatrix::<f64>::zeros(4, 1);
    for i in 0..3 {
        b[(i, 0)] = gam[i] * w.voltage_v / scale[i];
    }
    let q = DMatrix::<f64>::identity(4, 4);
    let r = DMatrix::<f64>::identity(1, 1);
    let p =
        solve_dare(&a, &b, &q, &r).map_err(|source| DesignError::NoDesign { period_s, source })?;
    let k = dare_gain(&a, &b, &r, &p).expect("R + B'PB > 0 for a DARE solution");
    let unscaled = |j: usize| k[(0, j)] * w.voltage_v / scale[j];
    Ok(EmsGains {
        k_gap_v_per_m: unscaled(0),
        k_gap_rate_v_s_per_m: unscaled(1),
        k_flux_v_m_per_a: unscaled(2),
        k_integral_v_per_m_s: unscaled(3),
    })
}

/// The levitation of every magnet of the car under the EMS law.
#[derive(Debug, Clone)]
pub struct EmsLevitation {
    gains: EmsGains,
    gap0_m: f64,
    flux0: f64,
    voltage0_v: f64,
    limit_v: f64,
    period_s: f64,
    /// Per magnet `d_k − d̄` and the pitch-fit weights `(d_k − d̄)/Σ(d_j − d̄)²` over its group.
    centred: [f64; maglev_shared::params::MAX_MAGNETS],
    fit: [f64; maglev_shared::params::MAX_MAGNETS],
    /// Magnets per group (the rigid frame the integrals act on) and the number of groups.
    group_size: usize,
    integral_heave: [f64; maglev_shared::params::MAX_MAGNETS],
    integral_pitch: [f64; maglev_shared::params::MAX_MAGNETS],
}

/// The magnets' frames for [`EmsLevitation::new`]: per magnet its centred offset and pitch-fit
/// weight within its group, and the groups' size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    pub centred: [f64; maglev_shared::params::MAX_MAGNETS],
    pub fit: [f64; maglev_shared::params::MAX_MAGNETS],
    pub group_size: usize,
}

impl Frames {
    /// One frame (the rigid car) of `magnets` magnets with these centred offsets and fit weights.
    pub fn one(
        magnets: usize,
        centred: [f64; maglev_shared::params::MAX_MAGNETS],
        fit: [f64; maglev_shared::params::MAX_MAGNETS],
    ) -> Self {
        Self {
            centred,
            fit,
            group_size: magnets.max(1),
        }
    }
}

impl EmsLevitation {
    pub fn new(
        gains: EmsGains,
        set_point: (f64, f64, f64),
        limit_v: f64,
        period_s: f64,
        frames: Frames,
    ) -> Self {
        let (gap0_m, flux0, voltage0_v) = set_point;
        Self {
            gains,
            gap0_m,
            flux0,
            voltage0_v,
            limit_v,
            period_s,
            centred: frames.centred,
            fit: frames.fit,
            group_size: frames.group_size.max(1),
            integral_heave: [0.0; maglev_shared::params::MAX_MAGNETS],
            integral_pitch: [0.0; maglev_shared::params::MAX_MAGNETS],
        }
    }

    /// One period: the voltages of the K magnets from their gaps, gap rates and currents, group
    /// by group (each group's integrals over its own heave and pitch).
    pub fn update(&mut self, magnets: &[maglev_shared::messages::MagnetSample], volts: &mut [f64]) {
        let n = self.group_size;
        for (g, (m, v)) in magnets.chunks(n).zip(volts.chunks_mut(n)).enumerate() {
            self.update_group(g, m, v);
        }
    }

    /// The law of one group `g` (magnets `g·n ..`).
    fn update_group(
        &mut self,
        g: usize,
        magnets: &[maglev_shared::messages::MagnetSample],
        volts: &mut [f64],
    ) {
        let gains = &self.gains;
        let first = g * self.group_size;
        let (heave, pitch) = (self.integral_heave[g], self.integral_pitch[g]);
        let (mut lowest, mut highest, mut pitch_e) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        let mut saturated = false;
        for (i, (m, v)) in magnets.iter().zip(volts.iter_mut()).enumerate() {
            let e = m.gap_z_m - self.gap0_m;
            // A corrupt reading contributes nothing this period (as in the paper's PI).
            let (e, rate, flux) =
                if e.is_finite() && m.gap_z_rate_m_per_s.is_finite() && m.current_a.is_finite() {
                    (
                        e,
                        m.gap_z_rate_m_per_s,
                        m.current_a / m.gap_z_m.max(MIN_GAP_M) - self.flux0,
                    )
                } else {
                    (0.0, 0.0, 0.0)
                };
            lowest = lowest.min(e);
            highest = highest.max(e);
            pitch_e += self.fit[first + i] * e;
            let integral = heave + self.centred[first + i] * pitch;
            let u = self.voltage0_v
                - (gains.k_gap_v_per_m * e
                    + gains.k_gap_rate_v_s_per_m * rate
                    + gains.k_flux_v_m_per_a * flux
                    + gains.k_integral_v_per_m_s * integral);
            *v = u.clamp(-self.limit_v, self.limit_v);
            saturated |= v.abs() >= self.limit_v;
        }
        // Anti-windup: while any magnet of the group is at the supply limit its integrals hold.
        if !saturated {
            self.integral_heave[g] += self.period_s * 0.5 * (lowest + highest);
            self.integral_pitch[g] += self.period_s * pitch_e;
        }
    }

    /// The first group's heave and pitch integrals (the rigid car's).
    pub fn integrals(&self) -> (f64, f64) {
        (self.integral_heave[0], self.integral_pitch[0])
    }

    pub fn reset(&mut self) {
        self.integral_heave = [0.0; maglev_shared::params::MAX_MAGNETS];
        self.integral_pitch = [0.0; maglev_shared::params::MAX_MAGNETS];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MG-1's magnet as the plant linearises it (κ0 = 0.021984 H·m, Γ0 = 2κ0).
    fn mg1() -> MagnetPlant {
        let kappa0 = 0.021_984_017_746_402_2;
        MagnetPlant {
            mass_kg: 3500.0,
            force_per_flux: 2.0 * 34_300.0 / 1250.0,
            force_per_gap: 2319.2,
            resistance_ohm: 1.0,
            coil_hm: 2.0 * kappa0,
            gap0_m: 0.02,
            flux0: 1250.0,
        }
    }

    #[test]
    fn open_loop_poles_are_the_current_and_voltage_held_divergences() {
        let p = mg1().open_loop_poles();
        // Current held: √(2g/h0) to first order (F_h is 0.07 % of 2F0/h0).
        assert!(
            (p.current_held - (2.0 * 9.8 / 0.02f64).sqrt()).abs() < 0.02,
            "{p:?}"
        );
        // Voltage held: the real root of Γ0 s³ + R h0 s² + F_h R h0/m s − 2 R g ≈ 0: 7.46 1/s.
        assert!((p.voltage_held - 7.46).abs() < 0.01, "{p:?}");
    }

    #[test]
    fn the_design_stabilises_heave_and_pitch_with_margin() {
        let t = 1e-3;
        let g = design(&mg1(), t, &WEIGHTS).unwrap();
        let plant = mg1().linear();
        let f = g.feedback();
        assert!(sampled::max_abs(&plant, &f, t, 0.0, false).unwrap() < 1.0);
        // The pitch mode of MG-1 (ρ = 7.57) is lighter per magnet but still stable.
        let pitch = mg1().with_mass(3500.0 / 7.565).linear();
        assert!(sampled::max_abs(&pitch, &f, t, 0.0, false).unwrap() < 1.0);
        let dm = sampled::delay_margin(&pitch, &f, t, false, 0.1)
            .unwrap()
            .unwrap();
        assert!(dm > 1e-3, "pitch delay margin {dm}");
        // Signs: a gap that opens asks for more voltage; more flux for less.
        assert!(g.k_gap_v_per_m < 0.0 && g.k_flux_v_m_per_a > 0.0);
    }

    #[test]
    fn a_bad_period_or_weight_is_refused() {
        for t in [0.0, -1.0, f64::NAN] {
            assert!(design(&mg1(), t, &WEIGHTS).is_err());
        }
        let w = Weights {
            voltage_v: 0.0,
            ..WEIGHTS
        };
        assert!(design(&mg1(), 1e-3, &w)
            .unwrap_err()
            .to_string()
            .contains("voltage"));
    }
}
