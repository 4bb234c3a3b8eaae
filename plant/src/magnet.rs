//! One magnet: levitation and guidance forces (Eqs. 6–8), its coil circuit (Eq. 30), and the
//! landing skid that carries it when the gap closes.

use maglev_shared::params::VehicleParams;

/// Smallest gap the force law is evaluated at (m). G ∝ (i/h)² is singular at h = 0; below this
/// the skid carries the car, so the value only keeps the arithmetic finite.
pub const GAP_FLOOR_M: f64 = 1.0e-4;

/// The iron saturates: the attraction κ0 γ² never exceeds this multiple of its nominal value
/// κ0 γ_z0² (a flux density about twice nominal). The regulated loop keeps γ within a few per cent
/// of γ_z0, so this never acts in normal operation; it keeps a car that lost its controller from
/// being launched by the 1/h² force of a nearly closed gap.
pub const SATURATION_FACTOR: f64 = 4.0;

/// χ = π h_y/(4 h_z) is kept above this: the guidance factors of Eq. 8 have a pole at χ = −1
/// (a lateral offset of −4h_z/π, far outside the model's range), which must not produce infinities.
const CHI_FLOOR: f64 = -0.5;

/// Constants of the force law and circuit, taken once from the vehicle parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnetModel {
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
    /// The skid's share of `z_n` (N), zero while flying.
    pub contact_n: f64,
}

impl MagnetModel {
    pub fn new(v: &VehicleParams) -> Self {
        let magnet_mass = v.total_mass_kg() / v.magnets as f64;
        let skid_stiffness = 1.0e8;
        Self {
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

    /// Eqs. 6–8 with γ = i/h_z, plus the skid when h_z < 0 (`gap_rate` is dh_z/dt).
    #[inline]
    pub fn force(&self, gamma: f64, gap_z: f64, gap_rate: f64, offset_y: f64) -> MagnetForce {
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
            let m = MagnetModel::new(&v);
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
        let m = MagnetModel::new(&v);
        let g = m.coil_step(1e-3, v.gamma_z0(), v.voltage0_v(), v.gap_z0_m, v.gap_z0_m);
        assert!((g / v.gamma_z0() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn coil_relaxes_with_its_time_constant() {
        // Fixed gap, zero voltage: γ decays as exp(−R0 h t/Γ0).
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let m = MagnetModel::new(&v);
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
        let m = MagnetModel::new(&v);
        assert_eq!(m.force(0.0, 0.001, 0.0, 0.002).contact_n, 0.0);
        let f = m.force(0.0, -0.001, 0.0, 0.002);
        assert!((f.contact_n - 1.0e5).abs() < 1e-6);
        // Separating fast: the skid does not pull.
        assert_eq!(m.force(0.0, -0.001, 10.0, 0.002).contact_n, 0.0);
        assert!(m.force(2000.0, -0.5, 0.0, -0.1).z_n.is_finite());
    }

    #[test]
    fn the_iron_saturates_at_four_times_the_nominal_attraction() {
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let m = MagnetModel::new(&v);
        let nominal = m.force(v.gamma_z0(), v.gap_z0_m, 0.0, 0.0).z_n;
        let near_contact = m.force(v.voltage0_v() / (v.resistance_ohm * 1e-4), 1e-4, 0.0, 0.0);
        assert!((near_contact.z_n / nominal - SATURATION_FACTOR).abs() < 1e-12);
        // A few per cent off γ_z0 is untouched.
        let f = m.force(1.05 * v.gamma_z0(), v.gap_z0_m, 0.0, 0.0).z_n;
        assert!((f / nominal - 1.05f64.powi(2)).abs() < 1e-12);
    }
}
