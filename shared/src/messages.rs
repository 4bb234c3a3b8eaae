//! The fixed-layout messages that cross between plant and controller.
//!
//! Plain `#[repr(C)]` data of fixed capacity ([`MAX_MAGNETS`]): the same structs are used
//! in-process by the offline run and over shared memory by the real-time run, so the control law
//! sees bit-identical inputs in both.

use crate::params::{ControlParams, LateralReference, VehicleParams, MAX_MAGNETS};
use iceoryx2::prelude::ZeroCopySend;

/// What one magnet's electronics measure.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("maglev::MagnetSample")]
pub struct MagnetSample {
    /// Levitation air gap h_z (m).
    pub gap_z_m: f64,
    /// Its rate dh_z/dt (m/s).
    pub gap_z_rate_m_per_s: f64,
    /// Coil current i (A).
    pub current_a: f64,
    /// Lateral offset from the rail h_y (m); nominal h_y0.
    pub offset_y_m: f64,
    /// Its rate dh_y/dt (m/s).
    pub offset_y_rate_m_per_s: f64,
}

/// The car's rigid-body state, as an inertial unit on board would measure it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("maglev::CarSample")]
pub struct CarSample {
    /// Lateral displacement of the midpoint u_lc (m) and its rate (m/s).
    pub lateral_m: f64,
    pub lateral_rate_m_per_s: f64,
    /// Yaw θ_z (rad) and its rate (rad/s).
    pub yaw_rad: f64,
    pub yaw_rate_rad_per_s: f64,
    /// Vertical displacement of the midpoint u_vc (m, up) and its rate (m/s).
    pub vertical_m: f64,
    pub vertical_rate_m_per_s: f64,
    /// Pitch θ_y (rad, nose up) and its rate (rad/s).
    pub pitch_rad: f64,
    pub pitch_rate_rad_per_s: f64,
}

/// Plant → controller, once per period.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("maglev::StateSample")]
pub struct StateSample {
    /// Period number, from 0.
    pub seq: u64,
    /// Simulated time at which the state holds (s).
    pub t_sim_s: f64,
    /// CLOCK_MONOTONIC when the plant sent it (ns); 0 offline.
    pub sent_ns: u64,
    /// Number of valid entries in `magnet`.
    pub magnets: u32,
    pub _reserved: u32,
    pub car: CarSample,
    pub magnet: [MagnetSample; MAX_MAGNETS],
}

impl Default for StateSample {
    fn default() -> Self {
        Self {
            seq: 0,
            t_sim_s: 0.0,
            sent_ns: 0,
            magnets: 0,
            _reserved: 0,
            car: CarSample::default(),
            magnet: [MagnetSample::default(); MAX_MAGNETS],
        }
    }
}

/// Controller → plant, answering one [`StateSample`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("maglev::Command")]
pub struct Command {
    /// The `seq` of the sample this answers.
    pub answers_seq: u64,
    /// CLOCK_MONOTONIC when the controller received the sample and when it sent this (ns).
    pub received_ns: u64,
    pub sent_ns: u64,
    /// Number of valid entries in `voltage_v`.
    pub magnets: u32,
    pub _reserved: u32,
    /// Lateral control force g(t) on the car (N), Eq. 28.
    pub lateral_force_n: f64,
    /// Yaw control moment on the car (N·m), Eq. 29.
    pub yaw_moment_nm: f64,
    /// Coil voltage per magnet (V).
    pub voltage_v: [f64; MAX_MAGNETS],
}

impl Default for Command {
    fn default() -> Self {
        Self {
            answers_seq: 0,
            received_ns: 0,
            sent_ns: 0,
            magnets: 0,
            _reserved: 0,
            lateral_force_n: 0.0,
            yaw_moment_nm: 0.0,
            voltage_v: [0.0; MAX_MAGNETS],
        }
    }
}

/// Everything the control law needs to know about the car and its period, sent once when a
/// controller attaches. The controller holds no parameters of its own: the plant's scenario is
/// the single source.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("maglev::ControllerSetup")]
pub struct ControllerSetup {
    /// Control period (s): the PI integrates over it.
    pub period_s: f64,
    pub magnets: u32,
    /// 0 = guideway-relative lateral feedback, 1 = absolute (see [`LateralReference`]).
    pub lateral_reference: u32,
    /// Set-point γ_z0 = i0/h_z0 (A/m).
    pub gamma_z0: f64,
    /// Feed-forward voltage V0 = R0·i0 (V).
    pub voltage0_v: f64,
    pub kp: f64,
    pub ki: f64,
    pub supply_limit_v: f64,
    /// Car mass M0 (kg) and length l (m).
    pub mass_kg: f64,
    pub car_length_m: f64,
    /// Ψ0 (N/m), ψ (N/m) and h_y0 (m) of Eq. 28.
    pub psi0_n_per_m: f64,
    pub psi_extra_n_per_m: f64,
    pub gap_y0_m: f64,
    /// Magnet offsets d_k from the car's midpoint (m, forward positive).
    pub offset_m: [f64; MAX_MAGNETS],
}

impl ControllerSetup {
    pub fn new(vehicle: &VehicleParams, control: &ControlParams, period_s: f64) -> Self {
        let mut offset_m = [0.0; MAX_MAGNETS];
        for (k, d) in offset_m.iter_mut().enumerate().take(vehicle.magnets) {
            *d = vehicle.magnet_offset_m(k);
        }
        let psi0 = vehicle.psi0();
        Self {
            period_s,
            magnets: vehicle.magnets as u32,
            lateral_reference: match control.lateral_reference {
                LateralReference::Guideway => 0,
                LateralReference::Absolute => 1,
            },
            gamma_z0: vehicle.gamma_z0(),
            voltage0_v: vehicle.voltage0_v(),
            kp: control.kp,
            ki: control.ki,
            supply_limit_v: control.supply_limit_v,
            mass_kg: vehicle.total_mass_kg(),
            car_length_m: vehicle.car_length_m,
            psi0_n_per_m: psi0,
            psi_extra_n_per_m: control.psi_extra_ratio * psi0,
            gap_y0_m: vehicle.gap_y0_m,
            offset_m,
        }
    }

    pub fn lateral_reference(&self) -> LateralReference {
        if self.lateral_reference == 1 {
            LateralReference::Absolute
        } else {
            LateralReference::Guideway
        }
    }
}
