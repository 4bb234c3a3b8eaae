//! One magnet: levitation and guidance forces (Eqs. 6–8), its coil circuit (Eq. 30), its gap,
//! and the skids that carry the car when the gap leaves its range.
//!
//! Two geometries, chosen with the model when the simulation is built:
//! - [`Geometry::Printed`] (`--model paper`): Eq. 10 as printed, the gap opens as the car rises
//!   and closes as the rail rises; Eq. 8's signed χ, so the guidance force pushes the magnet
//!   away from the rail's centre; the landing skid acts when the gap closes.
//! - [`Geometry::Attractive`] (`--model ems`): the magnet hangs below the rail, so the gap closes
//!   as the car rises (the attraction grows as it closes: open-loop unstable); Eqs. 6–8 with |χ|,
//!   so the guidance force pulls the magnet back to the rail's centre; the magnet strikes the
//!   rail when the gap closes, and the car lands on its skids when the gap opens to
//!   [`LANDING_GAP_FACTOR`] × h_z0.

use maglev_controller::ems::MagnetPlant;
use maglev_shared::params::{ModelKind, VehicleParams};

/// Smallest gap the force law is evaluated at (m). G ∝ (i/h)² is singular at h = 0; below this
/// the skid carries the car, so the value only keeps the arithmetic finite.
pub const GAP_FLOOR_M: f64 = 1.0e-4;

/// The iron saturates: the attraction κ0 γ² never exceeds this multiple of its nominal value
/// κ0 γ_z0² (a flux density about twice nominal). The regulated loop keeps γ within a few per cent
/// of γ_z0, so this never acts in normal operation; it keeps a car that lost its controller from
/// being launched by the 1/h² force of a nearly closed gap.
pub const SATURATION_FACTOR: f64 = 4.0;

/// With the attractive geometry the car lands on its skids when the gap has opened to this
/// multiple of h_z0: it has fallen by its nominal gap.
pub const LANDING_GAP_FACTOR: f64 = 2.0;

/// χ = π h_y/(4 h_z) is kept above this: the guidance factors of Eq. 8 have a pole at χ = −1
/// (a lateral offset of −4h_z/π, far outside the model's range), which must not produce infinities.
const CHI_FLOOR: f64 = -0.5;

/// Which magnet the model flies on (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Geometry {
    Printed,
    Attractive,
}

/// Constants of the force law and circuit, taken once from the vehicle parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetModel {
    pub geometry: Geometry,
    /// Gap at which the attractive car lands on its skids (m); unused for the printed one.
    pub landing_gap_m: f64,
    pub kappa0: f64,
    /// Largest attraction κ0 γ² (N), see [`SATURATION_FACTOR`].
    pub attraction_max_n: f64,
    pub pole_width_m: f64,
    pub gamma0_hm: f64,
    pub resistance_ohm: f64,
    /// Landing skid: stiffness (N/m) and damping (N·s/m) per magnet, acting only while the gap
    /// is closed, pushing the magnet away from the rail.
    pub skid_stiffness_n_per_m: f64,
    pub skid_damping_n_s_per_m: f64,
}

/// Forces a magnet exerts on the car (the rail gets the opposite).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MagnetForce {
    /// Levitation G_z (magnetic) plus skid contact, upward on the car (N).
    pub z_n: f64,
    /// Guidance G_y, in the +y sense on the car (N).
    pub y_n: f64,
    /// The skids' share of `z_n` (N, upward on the car), zero while flying.
    pub contact_n: f64,
}

impl MagnetModel {
    pub fn new(v: &VehicleParams, model: ModelKind) -> Self {
        let magnet_mass = v.total_mass_kg() / v.magnets as f64;
        let skid_stiffness = 1.0e8;
        Self {
            geometry: match model {
                ModelKind::Paper => Geometry::Printed,
                ModelKind::Ems => Geometry::Attractive,
            },
            landing_gap_m: LANDING_GAP_FACTOR * v.gap_z0_m,
            kappa0: v.kappa0(),
            attraction_max_n: SATURATION_FACTOR * v.kappa0() * v.gamma_z0().powi(2),
            pole_width_m: v.pole_width_m,
            gamma0_hm: v.gamma0_hm,
            resistance_ohm: v.resistance_ohm,
            skid_stiffness_n_per_m: skid_stiffness,
            // Damping ratio ½ for the car's share of mass on one skid.
            skid_damping_n_s_per_m: (skid_stiffness * magnet_mass).sqrt(),
        }
    }

    /// The levitation gap of a magnet whose point of the car has moved `car` (up) over a rail
    /// that has moved `rail` (up), with irregularity `r` (> 0 opens the gap). Also for rates.
    #[inline]
    pub fn gap(&self, gap0: f64, car: f64, rail: f64, r: f64) -> f64 {
        match self.geometry {
            Geometry::Printed => gap0 + car - rail + r,
            Geometry::Attractive => gap0 - car + rail + r,
        }
    }

    /// The gap's rate from the car's, the rail's and the irregularity's rates.
    #[inline]
    pub fn gap_rate(&self, car: f64, rail: f64, r: f64) -> f64 {
        match self.geometry {
            Geometry::Printed => car - rail + r,
            Geometry::Attractive => -car + rail + r,
        }
    }

    /// Eqs. 6–8 with γ = i/h_z, plus the skids (`gap_rate` is dh_z/dt).
    #[inline]
    pub fn force(&self, gamma: f64, gap_z: f64, gap_rate: f64, offset_y: f64) -> MagnetForce {
        match self.geometry {
            Geometry::Printed => self.printed_force(gamma, gap_z, gap_rate, offset_y),
            Geometry::Attractive => self.attractive_force(gamma, gap_z, gap_rate, offset_y),
        }
    }

    /// The paper's forces: signed χ (floored), the skid when the gap closes.
    #[inline]
    fn printed_force(&self, gamma: f64, gap_z: f64, gap_rate: f64, offset_y: f64) -> MagnetForce {
        let h = gap_z.max(GAP_FLOOR_M);
        let chi = (std::f64::consts::PI * offset_y / (4.0 * h)).max(CHI_FLOOR);
        let attraction = (self.kappa0 * gamma * gamma).min(self.attraction_max_n);
        let denom = self.pole_width_m * (1.0 + chi);
        let kappa_y = chi * offset_y / denom;
        let kappa_z = chi * h / denom;
        let contact_n = if gap_z < 0.0 {
            (-self.skid_stiffness_n_per_m * gap_z - self.skid_damping_n_s_per_m * gap_rate).max(0.0)
        } else {
            0.0
        };
        MagnetForce {
            z_n: attraction * (1.0 - kappa_y) + contact_n,
            y_n: attraction * kappa_z,
            contact_n,
        }
    }

    /// The attractive magnet's forces: |χ|, the guidance force toward the rail's centre; the
    /// rail pushes the magnet down when the gap closes, the landing skids push the car up when
    /// it has opened to the landing gap.
    #[inline]
    fn attractive_force(
        &self,
        gamma: f64,
        gap_z: f64,
        gap_rate: f64,
        offset_y: f64,
    ) -> MagnetForce {
        let h = gap_z.max(GAP_FLOOR_M);
        let chi = (std::f64::consts::PI * offset_y / (4.0 * h)).abs();
        let attraction = (self.kappa0 * gamma * gamma).min(self.attraction_max_n);
        let denom = self.pole_width_m * (1.0 + chi);
        let kappa_y = chi * offset_y.abs() / denom;
        let kappa_z = chi * h / denom;
        // Both stops act on the gap (positive opens it); the car moves against the gap.
        let (k, c) = (self.skid_stiffness_n_per_m, self.skid_damping_n_s_per_m);
        let opening = if gap_z < 0.0 {
            (-k * gap_z - c * gap_rate).max(0.0)
        } else if gap_z > self.landing_gap_m {
            (-k * (gap_z - self.landing_gap_m) - c * gap_rate).min(0.0)
        } else {
            0.0
        };
        let contact_n = -opening;
        MagnetForce {
            z_n: attraction * (1.0 - kappa_y) + contact_n,
            y_n: -offset_y.signum() * attraction * kappa_z,
            contact_n,
        }
    }

    /// Whether a gap is out of the flying range: closed, or (attractive) landed on the skids.
    #[inline]
    pub fn touches(&self, gap_z: f64) -> bool {
        gap_z <= 0.0 || (self.geometry == Geometry::Attractive && gap_z >= self.landing_gap_m)
    }

    /// The magnet linearised at flux `gamma`, gap `gap`, offset `offset_y`, carrying `mass_kg`:
    /// what the EMS design is computed from.
    pub fn linearized(&self, mass_kg: f64, gamma: f64, gap: f64, offset_y: f64) -> MagnetPlant {
        // F = κ0 γ² (1 − κ_y), κ_y = |χ||h_y|/(W(1 + |χ|)), χ = π h_y/(4h):
        // ∂F/∂γ = 2κ0 γ (1 − κ_y), ∂F/∂h = κ0 γ² |h_y| |χ| / (W h (1 + |χ|)²).
        let chi = (std::f64::consts::PI * offset_y / (4.0 * gap)).abs();
        let w = self.pole_width_m;
        let kappa_y = chi * offset_y.abs() / (w * (1.0 + chi));
        MagnetPlant {
            mass_kg,
            force_per_flux: 2.0 * self.kappa0 * gamma * (1.0 - kappa_y),
            force_per_gap: self.kappa0 * gamma * gamma * offset_y.abs() * chi
                / (w * gap * (1.0 + chi).powi(2)),
            resistance_ohm: self.resistance_ohm,
            coil_hm: self.gamma0_hm,
            gap0_m: gap,
            flux0: gamma,
        }
    }

    /// γ = i/h at the end of a step of Eq. 30, Γ0 dγ/dt + R0 h γ = V, by the trapezoidal rule
    /// with the voltage held over the step and the gap going from `gap_old` to `gap_new`.
    #[inline]
    pub fn coil_step(&self, dt: f64, gamma: f64, voltage: f64, gap_old: f64, gap_new: f64) -> f64 {
        let g = self.gamma0_hm / dt;
        let half_r = 0.5 * self.resistance_ohm;
        let (h0, h1) = (gap_old.max(GAP_FLOOR_M), gap_new.max(GAP_FLOOR_M));
        (g * gamma + voltage - half_r * h0 * gamma) / (g + half_r * h1)
    }

    /// The coil current i = γ·h (A) the electronics measure.
    #[inline]
    pub fn current(gamma: f64, gap_z: f64) -> f64 {
        gamma * gap_z.max(GAP_FLOOR_M)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::params::{VehicleParams, VehiclePreset};

    #[test]
    fn nominal_state_carries_the_car_and_balances_the_lqr_offset() {
        for p in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let v = VehicleParams::preset(p);
            let m = MagnetModel::new(&v, ModelKind::Paper);
            let f = m.force(v.gamma_z0(), v.gap_z0_m, 0.0, v.gap_y0_m);
            let k = v.magnets as f64;
            assert!((k * f.z_n / v.weight_n() - 1.0).abs() < 1e-12);
            // K·G_y0 = Ψ0·h_y0 (Eq. 26).
            assert!((k * f.y_n / (v.psi0() * v.gap_y0_m) - 1.0).abs() < 1e-12);
            assert_eq!(f.contact_n, 0.0);
        }
    }

    #[test]
    fn coil_holds_nominal_current_at_nominal_voltage() {
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let m = MagnetModel::new(&v, ModelKind::Paper);
        let g = m.coil_step(1e-3, v.gamma_z0(), v.voltage0_v(), v.gap_z0_m, v.gap_z0_m);
        assert!((g / v.gamma_z0() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn coil_relaxes_with_its_time_constant() {
        // Fixed gap, zero voltage: γ decays as exp(−R0 h t/Γ0).
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let m = MagnetModel::new(&v, ModelKind::Paper);
        let (dt, h) = (1e-5, v.gap_z0_m);
        let mut g = 1.0;
        let t_end: f64 = 0.05;
        for _ in 0..(t_end / dt).round() as usize {
            g = m.coil_step(dt, g, 0.0, h, h);
        }
        let exact = (-v.resistance_ohm * h * t_end / v.gamma0_hm).exp();
        assert!((g - exact).abs() < 1e-6, "{g} vs {exact}");
    }

    #[test]
    fn skid_pushes_only_while_the_gap_is_closed() {
        let v = VehicleParams::preset(VehiclePreset::Mg2);
        let m = MagnetModel::new(&v, ModelKind::Paper);
        assert_eq!(m.force(0.0, 0.001, 0.0, 0.002).contact_n, 0.0);
        let f = m.force(0.0, -0.001, 0.0, 0.002);
        assert!((f.contact_n - 1.0e5).abs() < 1e-6);
        maglev_shared::docs::assert_measured(
            "parameters",
            "skid pushes only when closed, never pulls; finite at h = −0.5 m",
            &format!("{:.1e} N at h = −1 mm", f.contact_n),
        );
        // Separating fast: the skid does not pull.
        assert_eq!(m.force(0.0, -0.001, 10.0, 0.002).contact_n, 0.0);
        assert!(m.force(2000.0, -0.5, 0.0, -0.1).z_n.is_finite());
    }

    #[test]
    fn the_iron_saturates_at_four_times_the_nominal_attraction() {
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let m = MagnetModel::new(&v, ModelKind::Paper);
        let nominal = m.force(v.gamma_z0(), v.gap_z0_m, 0.0, 0.0).z_n;
        let near_contact = m.force(v.voltage0_v() / (v.resistance_ohm * 1e-4), 1e-4, 0.0, 0.0);
        assert!((near_contact.z_n / nominal - SATURATION_FACTOR).abs() < 1e-12);
        // A few per cent off γ_z0 is untouched.
        let f = m.force(1.05 * v.gamma_z0(), v.gap_z0_m, 0.0, 0.0).z_n;
        assert!((f / nominal - 1.05f64.powi(2)).abs() < 1e-12);
    }
}
