//! The gain sheet: everything the law needs, computed once by the plant when a run is set up
//! and sent to the controller in [`ControllerSetup`] — PI gains, the lateral and yaw LQR gains,
//! the EMS state-feedback gains — so that a controller (ours or anyone's) only applies them.

use crate::ems::{self, DesignError, EmsGains, MagnetPlant, Weights};
use crate::lqr::{LateralLqr, LqrError};
use crate::LQR_STATE_WEIGHT;
use maglev_shared::messages::{
    ControllerSetup, LATERAL_ABSOLUTE, LATERAL_GUIDEWAY, LAW_EMS, LAW_PAPER_PI,
};
use maglev_shared::params::{ControlParams, LateralReference, VehicleParams, MAX_MAGNETS};

/// How the car levitates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Levitation {
    /// The paper's PI on γ with its printed gains; lateral Eqs. 28–29 as printed.
    PaperPi,
    /// The EMS law designed on `magnet` at `design_period_s` with `weights`; restoring guidance,
    /// so the lateral static force has the other sign, and a yaw LQR on I_T θ̈ = M_z.
    Ems {
        magnet: MagnetPlant,
        weights: Weights,
        design_period_s: f64,
        /// The rigid frames the magnets ride on ([`ControllerSetup::groups`]): 1 for the rigid
        /// car, the number of levitation modules for the module car (`magnet` is then one
        /// magnet of a module).
        groups: u32,
    },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    #[error("lateral LQR")]
    Lqr(#[from] LqrError),
    #[error("EMS levitation design")]
    Ems(#[from] DesignError),
    #[error("{magnets} magnets: the setup holds 1..={MAX_MAGNETS}")]
    Magnets { magnets: usize },
    #[error("{magnets} magnets do not divide into {groups} equal groups")]
    Groups { groups: u32, magnets: usize },
}

/// The setup of a car flying at `period_s`.
pub fn setup(
    vehicle: &VehicleParams,
    control: &ControlParams,
    period_s: f64,
    levitation: &Levitation,
) -> Result<ControllerSetup, SetupError> {
    let k = vehicle.magnets;
    if k == 0 || k > MAX_MAGNETS {
        return Err(SetupError::Magnets { magnets: k });
    }
    let mut offset_m = [0.0; MAX_MAGNETS];
    for (i, d) in offset_m.iter_mut().enumerate().take(k) {
        *d = vehicle.magnet_offset_m(i);
    }
    let psi0 = vehicle.psi0();
    // Ψ = Ψ0 + ψ with ψ = ratio·Ψ0 (Eq. 28); the gains of Eq. 21.
    let psi = psi0 + control.psi_extra_ratio * psi0;
    let (g1, g2) = LateralLqr::new(vehicle.total_mass_kg(), psi, LQR_STATE_WEIGHT)?.gains();
    let mut s = ControllerSetup {
        period_s,
        magnets: k as u32,
        levitation_law: LAW_PAPER_PI,
        lateral_reference: match control.lateral_reference {
            LateralReference::Guideway => LATERAL_GUIDEWAY,
            LateralReference::Absolute => LATERAL_ABSOLUTE,
        },
        _reserved: 0,
        supply_limit_v: control.supply_limit_v,
        voltage0_v: vehicle.voltage0_v(),
        gamma_z0: vehicle.gamma_z0(),
        gap_z0_m: vehicle.gap_z0_m,
        kp: control.kp,
        ki: control.ki,
        k_gap_v_per_m: 0.0,
        k_gap_rate_v_s_per_m: 0.0,
        k_flux_v_m_per_a: 0.0,
        k_integral_v_per_m_s: 0.0,
        // −Ψ0 h_y0 balances the printed guidance forces K·G_y0 (Eq. 26).
        lateral_static_n: -psi0 * vehicle.gap_y0_m,
        lateral_gain_n_per_m: g1,
        lateral_rate_gain_n_s_per_m: g2,
        // Eq. 29 as printed: the lateral gains times the car's length.
        yaw_scale_m: vehicle.car_length_m,
        yaw_gain: g1,
        yaw_rate_gain: g2,
        gap_y0_m: vehicle.gap_y0_m,
        offset_m,
        groups: 1,
        _reserved_groups: 0,
    };
    if let Levitation::Ems {
        magnet,
        weights,
        design_period_s,
        groups,
    } = levitation
    {
        if *groups == 0 || k % *groups as usize != 0 {
            return Err(SetupError::Groups {
                groups: *groups,
                magnets: k,
            });
        }
        s.groups = *groups;
        let EmsGains {
            k_gap_v_per_m,
            k_gap_rate_v_s_per_m,
            k_flux_v_m_per_a,
            k_integral_v_per_m_s,
        } = ems::design(magnet, *design_period_s, weights)?;
        s.levitation_law = LAW_EMS;
        s.kp = 0.0;
        s.ki = 0.0;
        s.k_gap_v_per_m = k_gap_v_per_m;
        s.k_gap_rate_v_s_per_m = k_gap_rate_v_s_per_m;
        s.k_flux_v_m_per_a = k_flux_v_m_per_a;
        s.k_integral_v_per_m_s = k_integral_v_per_m_s;
        // Restoring guidance pulls the magnets toward the rail's centre: the control force
        // holds the nominal offset against it.
        s.lateral_static_n = psi0 * vehicle.gap_y0_m;
        let (y1, y2) = yaw_gains(vehicle, psi)?;
        s.yaw_scale_m = 1.0;
        s.yaw_gain = y1;
        s.yaw_rate_gain = y2;
    }
    Ok(s)
}

/// The EMS yaw law: an LQR on I_T θ̈ = M_z with the stiffness the magnets' lateral springs give
/// the car in yaw, Ψ_θ = Ψ Σd_k²/K (each magnet's share Ψ/K at its offset d_k): M_z = −(Ψ_θ θ +
/// √(2 I_T Ψ_θ) θ̇), a moment, critically damped like the lateral loop (ζ = 1/√2).
pub fn yaw_gains(vehicle: &VehicleParams, psi: f64) -> Result<(f64, f64), LqrError> {
    let psi_theta = psi * vehicle.sum_offset_sq_m2() / vehicle.magnets as f64;
    if psi_theta <= 0.0 {
        // One magnet (or all at one offset): yaw is not observable, nothing to regulate.
        return Ok((0.0, 0.0));
    }
    Ok(LateralLqr::new(vehicle.inertia_kgm2, psi_theta, LQR_STATE_WEIGHT)?.gains())
}

/// The EMS gains a setup carries.
pub fn ems_gains(s: &ControllerSetup) -> EmsGains {
    EmsGains {
        k_gap_v_per_m: s.k_gap_v_per_m,
        k_gap_rate_v_s_per_m: s.k_gap_rate_v_s_per_m,
        k_flux_v_m_per_a: s.k_flux_v_m_per_a,
        k_integral_v_per_m_s: s.k_integral_v_per_m_s,
    }
}
