//! Physical and control parameters (Tables 1–3 of the paper), SI units throughout.
//!
//! Each struct holds what a table gives; everything the paper derives from it (M0, p0, κ0, Ψ0, Υ0,
//! γ_z0, natural frequencies, magnet offsets) is a method, so a derived value can never disagree
//! with its inputs. Both processes read these: the plant for the physics, the controller for its
//! gains and set-points.

use serde::{Deserialize, Serialize};

/// Gravity as the paper uses it (p0 = M0·g = 205.8 kN with M0 = 21 000 kg).
pub const GRAVITY_M_PER_S2: f64 = 9.8;

/// Largest number of magnets a car may carry: the capacity of the fixed-size messages.
#[cfg(not(feature = "alt-layout"))]
pub const MAX_MAGNETS: usize = 32;
/// Another layout, for the test that a mismatched controller is refused.
#[cfg(feature = "alt-layout")]
pub const MAX_MAGNETS: usize = 33;

/// Which magnet the car flies on (`--model`, scenario key `model`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The paper's model as printed: the gap opens as the car rises, Eq. 11's guidance sign, a
    /// small coil constant Γ0, the PI on γ = i/h (docs/MODEL.md §3).
    #[default]
    Paper,
    /// A physical electromagnetic suspension: the magnet hangs below the rail (the gap closes
    /// as the car rises), the real coil Γ0 = 2κ0, a restoring guidance force, and a
    /// gap-regulating per-magnet state feedback with integral action (docs/MODEL.md §7).
    Ems,
}

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Ems => "ems",
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Self::Paper),
            "ems" => Ok(Self::Ems),
            other => Err(format!("unknown model '{other}': expected paper or ems")),
        }
    }
}

/// How the car carries its magnets (`--car`, scenario key `car`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CarKind {
    /// The paper's rigid 4-DOF car with its K magnets bolted to it (docs/MODEL.md §2.4).
    #[default]
    Rigid,
    /// HSST-type levitation modules, each a rigid frame with its own heave, pitch and lateral
    /// motion carrying a group of magnets, under a body on one air spring per module
    /// (docs/MODEL.md §10).
    Modules,
}

impl CarKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Rigid => "rigid",
            Self::Modules => "modules",
        }
    }
}

impl std::str::FromStr for CarKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rigid" => Ok(Self::Rigid),
            "modules" => Ok(Self::Modules),
            other => Err(format!("unknown car '{other}': expected rigid or modules")),
        }
    }
}

/// The air springs of the module car, per spring (one per module): the secondary suspension
/// between each module and the body. Absent: the preset's (docs/MODEL.md §10.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirSpring {
    pub vertical_n_per_m: f64,
    pub vertical_n_s_per_m: f64,
    pub lateral_n_per_m: f64,
    pub lateral_n_s_per_m: f64,
}

/// Bryson weights of the EMS design: the largest excursion of each state and of the voltage that
/// the designer accepts (state weight 1/x², voltage weight 1/u²). docs/MODEL.md §7.3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmsWeights {
    pub gap_m: f64,
    pub gap_rate_m_per_s: f64,
    /// As a fraction of γ_z0.
    pub flux_fraction: f64,
    pub integral_m_s: f64,
    pub voltage_v: f64,
}

/// A series of identical simply supported spans (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuidewayParams {
    /// Span length L (m).
    pub span_length_m: f64,
    /// Number of spans N.
    pub spans: usize,
    /// Mass per unit length m (kg/m).
    pub mass_per_m: f64,
    /// Viscous damping per unit length c (N·s/m per m), mass-proportional: ζ_n = c/(2 m ω_n).
    pub damping_per_m: f64,
    /// Flexural rigidity for vertical bending, the paper's EI_y (N·m²).
    pub ei_vertical_nm2: f64,
    /// Flexural rigidity for lateral bending, the paper's EI_z (N·m²).
    pub ei_lateral_nm2: f64,
}

impl GuidewayParams {
    /// Table 1 of the paper.
    pub fn paper() -> Self {
        Self {
            span_length_m: 20.0,
            spans: 80,
            mass_per_m: 1500.0,
            damping_per_m: 940.0,
            ei_vertical_nm2: 2.43e9,
            ei_lateral_nm2: 2.40e11,
        }
    }

    fn omega(&self, ei: f64, mode: usize) -> f64 {
        let k = mode as f64 * std::f64::consts::PI / self.span_length_m;
        k * k * (ei / self.mass_per_m).sqrt()
    }

    /// Circular frequency of vertical mode n (1-based), rad/s.
    pub fn omega_vertical(&self, mode: usize) -> f64 {
        self.omega(self.ei_vertical_nm2, mode)
    }

    /// Circular frequency of lateral mode n (1-based), rad/s.
    pub fn omega_lateral(&self, mode: usize) -> f64 {
        self.omega(self.ei_lateral_nm2, mode)
    }

    /// First vertical natural frequency f_v1 (Hz).
    pub fn f_v1_hz(&self) -> f64 {
        self.omega_vertical(1) / std::f64::consts::TAU
    }

    /// First lateral natural frequency f_L1 (Hz).
    pub fn f_l1_hz(&self) -> f64 {
        self.omega_lateral(1) / std::f64::consts::TAU
    }

    /// Modal damping ratio of a mode of circular frequency ω.
    pub fn damping_ratio(&self, omega: f64) -> f64 {
        self.damping_per_m / (2.0 * self.mass_per_m * omega)
    }

    /// Total guideway length N·L (m).
    pub fn length_m(&self) -> f64 {
        self.spans as f64 * self.span_length_m
    }
}

/// The vehicle presets of Table 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VehiclePreset {
    /// Six magnets, m_w = 500 kg, I_T = 5.06e4 kg·m².
    Mg1,
    /// Sixteen magnets, m_w = 187.5 kg, I_T = 3.30e4 kg·m².
    Mg2,
}

impl VehiclePreset {
    pub fn name(self) -> &'static str {
        match self {
            Self::Mg1 => "mg1",
            Self::Mg2 => "mg2",
        }
    }
}

/// A rigid car on K equally spaced magnets (Table 2), with the coil circuit of Eq. 30.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Car length l (m).
    pub car_length_m: f64,
    /// Distributed mass of the car body m_v (kg/m).
    pub body_mass_per_m: f64,
    /// Number of magnets K.
    pub magnets: usize,
    /// Lumped mass of one magnet m_w (kg).
    pub magnet_mass_kg: f64,
    /// Mass moment of inertia I_T for pitch and yaw (kg·m²).
    pub inertia_kgm2: f64,
    /// Nominal levitation gap h_z0 (m).
    pub gap_z0_m: f64,
    /// Nominal lateral offset h_y0 (m).
    pub gap_y0_m: f64,
    /// Nominal coil current i0 (A). (Table 2 swaps the units of i0 and R0.)
    pub current0_a: f64,
    /// Coil resistance R0 (Ω).
    pub resistance_ohm: f64,
    /// Pole width W (m).
    pub pole_width_m: f64,
    /// Γ0 of Eq. 30 (H·m): the coil's inductance times the gap, L(h)·h. Not given by the paper;
    /// see docs/MODEL.md for why the default is small (the paper's assumption 6).
    pub gamma0_hm: f64,
}

/// Default Γ0 (H·m). The paper neglects the coil's lag (assumption 6); a physical value (2κ0 ≈
/// 0.044 H·m for MG-1) makes the printed PI gains unstable, and so does any Γ0 above about
/// 1.1e-4 for MG-2's pitch mode (its small I_T makes it the most demanding). Below about
/// 3.2·R0·h_z0·T the *sampled* PI (voltage held over a period T) goes unstable instead:
/// this value keeps both at bay for control periods up to 1.2 ms (MG-2; 1.24 ms for MG-1).
/// docs/MODEL.md §3.5 shows the loop's poles and bounds.
pub const DEFAULT_GAMMA0_HM: f64 = 8.0e-5;

impl VehicleParams {
    /// A preset of Table 2, with `magnets` magnets (K). The car mass M0 = m_v·l + K·m_w follows K.
    pub fn preset(preset: VehiclePreset) -> Self {
        let (magnets, magnet_mass_kg, inertia_kgm2) = match preset {
            VehiclePreset::Mg1 => (6, 500.0, 5.06e4),
            VehiclePreset::Mg2 => (16, 187.5, 3.30e4),
        };
        Self {
            car_length_m: 15.0,
            body_mass_per_m: 1200.0,
            magnets,
            magnet_mass_kg,
            inertia_kgm2,
            gap_z0_m: 0.02,
            gap_y0_m: 0.002,
            current0_a: 25.0,
            resistance_ohm: 1.0,
            pole_width_m: 0.1,
            gamma0_hm: DEFAULT_GAMMA0_HM,
        }
    }

    /// Lumped mass M0 = m_v·l + K·m_w (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.body_mass_per_m * self.car_length_m + self.magnets as f64 * self.magnet_mass_kg
    }

    /// Weight p0 = M0·g (N).
    pub fn weight_n(&self) -> f64 {
        self.total_mass_kg() * GRAVITY_M_PER_S2
    }

    /// γ_z0 = i0/h_z0 (A/m).
    pub fn gamma_z0(&self) -> f64 {
        self.current0_a / self.gap_z0_m
    }

    /// χ0 = π h_y0 / (4 h_z0).
    pub fn chi0(&self) -> f64 {
        std::f64::consts::PI * self.gap_y0_m / (4.0 * self.gap_z0_m)
    }

    /// Coupling factor κ0 of Eq. 27 (H·m), chosen so that K magnets at (h_y0, h_z0, i0) carry p0.
    pub fn kappa0(&self) -> f64 {
        let chi0 = self.chi0();
        let g = self.gamma_z0();
        let kappa_y0 = chi0 * self.gap_y0_m / (self.pole_width_m * (1.0 + chi0));
        self.weight_n() / (self.magnets as f64 * g * g) / (1.0 - kappa_y0)
    }

    /// Initial LQR stiffness Ψ0 (N/m), below Eq. 27: Ψ0·h_y0 = K·G_y0.
    pub fn psi0(&self) -> f64 {
        let chi0 = self.chi0();
        (std::f64::consts::PI * self.weight_n() / (4.0 * self.pole_width_m))
            / (1.0 + (1.0 - self.gap_y0_m / self.pole_width_m) * chi0)
    }

    /// Υ0 of Eq. 35 (N): the static force scale κ0·γ_z0².
    pub fn upsilon0(&self) -> f64 {
        let chi0 = self.chi0();
        (1.0 + chi0) * self.weight_n()
            / self.magnets as f64
            / (1.0 + chi0 * (1.0 - self.gap_y0_m / self.pole_width_m))
    }

    /// Static voltage V0 = R0·i0 (V) that holds the nominal current.
    pub fn voltage0_v(&self) -> f64 {
        self.resistance_ohm * self.current0_a
    }

    /// Offset d_k of magnet k (0-based, k = 0 is the front) from the car's midpoint, positive
    /// forward: d_k = l/2 − (k + ½)·l/K. Equal spacing d = l/K; the front magnet sits d/2 behind
    /// the car's nose.
    pub fn magnet_offset_m(&self, k: usize) -> f64 {
        let l = self.car_length_m;
        l / 2.0 - (k as f64 + 0.5) * l / self.magnets as f64
    }

    /// Σ d_k² (m²).
    pub fn sum_offset_sq_m2(&self) -> f64 {
        (0..self.magnets)
            .map(|k| self.magnet_offset_m(k).powi(2))
            .sum()
    }

    /// Checks that the parameters describe a car the model can carry.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.magnets == 0 || self.magnets > MAX_MAGNETS {
            return Err(ParamError::Magnets(self.magnets));
        }
        let positive = [
            ("car_length_m", self.car_length_m),
            ("body_mass_per_m", self.body_mass_per_m),
            ("inertia_kgm2", self.inertia_kgm2),
            ("gap_z0_m", self.gap_z0_m),
            ("current0_a", self.current0_a),
            ("resistance_ohm", self.resistance_ohm),
            ("pole_width_m", self.pole_width_m),
            ("gamma0_hm", self.gamma0_hm),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamError::NotPositive { name, value });
            }
        }
        if !(self.magnet_mass_kg.is_finite() && self.magnet_mass_kg >= 0.0) {
            return Err(ParamError::NotPositive {
                name: "magnet_mass_kg",
                value: self.magnet_mass_kg,
            });
        }
        Ok(())
    }
}

/// Gains of the per-magnet PI (Eq. 31) and the lateral LQR (Eqs. 21, 28–29).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlParams {
    /// Proportional gain K_p (V per A/m).
    pub kp: f64,
    /// Integral gain K_i (V per A/m per s).
    pub ki: f64,
    /// Extra LQR stiffness ψ as a fraction of Ψ0 (Eq. 28: ψ = Ψ0/4).
    pub psi_extra_ratio: f64,
    /// Supply limit: voltages are saturated to ±this (V).
    pub supply_limit_v: f64,
    /// What the lateral law regulates: the car's offset from the guideway under it (what gap
    /// sensors measure) or its absolute displacement (Eq. 28 read literally).
    pub lateral_reference: LateralReference,
}

/// The lateral displacement the LQR law feeds back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LateralReference {
    /// Rigid-body fit of the magnets' measured lateral offsets from the rail.
    Guideway,
    /// The car's absolute lateral displacement and yaw (inertial measurement).
    Absolute,
}

/// Named gain sets for the PI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainSet {
    /// Table 3 as printed.
    Paper,
    /// Table 3's K_cr and T_cr put through the Z-N rule (K_p = 0.45 K_cr, K_i = 0.54 K_cr/T_cr).
    ZnRule,
}

impl ControlParams {
    /// Gains for a preset. `GainSet::Paper` is Table 3 as printed.
    pub fn preset(preset: VehiclePreset, gains: GainSet) -> Self {
        let (k_cr, t_cr, kp, ki) = match preset {
            VehiclePreset::Mg1 => (0.2, 0.65, 0.130, 0.166),
            VehiclePreset::Mg2 => (0.2, 0.67, 0.134, 0.161),
        };
        let (kp, ki) = match gains {
            GainSet::Paper => (kp, ki),
            GainSet::ZnRule => (0.45 * k_cr, 0.54 * k_cr / t_cr),
        };
        Self {
            kp,
            ki,
            psi_extra_ratio: 0.25,
            supply_limit_v: 250.0,
            lateral_reference: LateralReference::Guideway,
        }
    }

    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, value) in [
            ("kp", self.kp),
            ("ki", self.ki),
            ("psi_extra_ratio", self.psi_extra_ratio),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamError::NotPositive { name, value });
            }
        }
        if !(self.supply_limit_v.is_finite() && self.supply_limit_v > 0.0) {
            return Err(ParamError::NotPositive {
                name: "supply_limit_v",
                value: self.supply_limit_v,
            });
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    #[error("number of magnets K = {0} is out of range: it must be 1..={MAX_MAGNETS} (the message capacity)")]
    Magnets(usize),
    #[error("parameter {name} = {value} must be a positive finite number")]
    NotPositive { name: &'static str, value: f64 },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::docs::assert_measured;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn natural_frequencies_match_table_1() {
        let g = GuidewayParams::paper();
        assert!(rel(g.f_v1_hz(), 5.0) < 2e-3, "f_v1 = {}", g.f_v1_hz());
        assert!(rel(g.f_l1_hz(), 49.67) < 1e-3, "f_L1 = {}", g.f_l1_hz());
        let quoted = format!("{:.4} Hz, {:.3} Hz", g.f_v1_hz(), g.f_l1_hz());
        assert_measured("parameters", "f_v1, f_L1", &quoted);
    }

    #[test]
    fn masses_and_weight_match_table_2() {
        for p in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let v = VehicleParams::preset(p);
            assert_eq!(v.total_mass_kg(), 21_000.0);
            assert!(rel(v.weight_n(), 205_800.0) < 1e-12);
            let quoted = format!("{:.0} kg, {:.0} N", v.total_mass_kg(), v.weight_n());
            assert_measured("parameters", "M0, p0 (both presets)", &quoted);
        }
    }

    #[test]
    fn psi0_and_lateral_static_balance() {
        let (mut psi0, mut balance) = (Vec::new(), Vec::new());
        for p in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let v = VehicleParams::preset(p);
            // Table 2: Ψ0 = 1500 kN/m.
            assert!(rel(v.psi0(), 1.50e6) < 1e-3, "Ψ0 = {}", v.psi0());
            // K·G_y0 = Ψ0·h_y0 (Eq. 26), G_y0 from Eq. 24 with κ0 of Eq. 27.
            let chi0 = v.chi0();
            let g = v.gamma_z0();
            let gy0 = v.kappa0() * g * g * chi0 * v.gap_z0_m / (v.pole_width_m * (1.0 + chi0));
            assert!(rel(v.magnets as f64 * gy0, v.psi0() * v.gap_y0_m) < 1e-12);
            // Υ0 (Eq. 35) is κ0 γ_z0².
            assert!(rel(v.upsilon0(), v.kappa0() * g * g) < 1e-12);
            psi0.push(format!("{:.0} N/m", v.psi0()));
            balance.push(format!("{:.2} N", v.magnets as f64 * gy0));
        }
        // One figure when the presets agree.
        psi0.dedup();
        balance.dedup();
        assert_measured("parameters", "Ψ0", &psi0.join(", "));
        assert_measured(
            "parameters",
            "K·G_y0 = Ψ0 h_y0; Υ0 = κ0 γ_z0²",
            &balance.join(", "),
        );
    }

    #[test]
    fn kappa0_values_from_model_notes() {
        let k6 = VehicleParams::preset(VehiclePreset::Mg1).kappa0();
        let k16 = VehicleParams::preset(VehiclePreset::Mg2).kappa0();
        assert!(rel(2.0 * k6, 0.0439) < 2e-3, "2κ0 = {}", 2.0 * k6);
        assert!(rel(2.0 * k16, 0.0165) < 2e-3, "2κ0 = {}", 2.0 * k16);
        let quoted = format!("{:.5} / {:.5} H·m", 2.0 * k6, 2.0 * k16);
        assert_measured("parameters", "2κ0", &quoted);
    }

    #[test]
    fn magnet_offsets_are_symmetric_and_equally_spaced() {
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let d: Vec<f64> = (0..v.magnets).map(|k| v.magnet_offset_m(k)).collect();
        assert!((d[0] - 6.25).abs() < 1e-12 && (d[5] + 6.25).abs() < 1e-12);
        assert!(d.iter().sum::<f64>().abs() < 1e-12);
        for w in d.windows(2) {
            assert!((w[0] - w[1] - 2.5).abs() < 1e-12);
        }
        let sum = d.iter().sum::<f64>();
        let quoted = format!("±{:.2}, ±{:.2}, ±{:.2} m, Σd_k = {sum}", d[0], d[1], d[2]);
        assert_measured("parameters", "offsets d_k (MG-1)", &quoted);
    }

    #[test]
    fn table_3_gains_and_zn_rule() {
        let paper = ControlParams::preset(VehiclePreset::Mg1, GainSet::Paper);
        assert_eq!((paper.kp, paper.ki), (0.130, 0.166));
        let zn = ControlParams::preset(VehiclePreset::Mg1, GainSet::ZnRule);
        assert!(rel(zn.kp, 0.09) < 1e-12);
        assert!(rel(zn.ki, 0.166) < 2e-3);
        let quoted = format!("{:.3}/{:.3}; {:.2}/{:.3}", paper.kp, paper.ki, zn.kp, zn.ki);
        assert_measured("parameters", "Table 3 and Z-N rule gains", &quoted);
    }

    #[test]
    fn validation_names_the_problem() {
        let mut v = VehicleParams::preset(VehiclePreset::Mg2);
        v.magnets = 0;
        assert_eq!(v.validate(), Err(ParamError::Magnets(0)));
        v.magnets = MAX_MAGNETS + 1;
        assert!(v.validate().unwrap_err().to_string().contains("33"));
        v.magnets = 16;
        v.gamma0_hm = -1.0;
        assert!(v.validate().unwrap_err().to_string().contains("gamma0_hm"));
    }
}
