//! The fixed-layout messages that cross between plant and controller.
//!
//! Plain `#[repr(C)]` data of fixed capacity ([`MAX_MAGNETS`]): the same structs are used
//! in-process by the offline run and over shared memory by the real-time run, so the control law
//! sees bit-identical inputs in both.

use crate::params::{LateralReference, MAX_MAGNETS};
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
    /// CLOCK_MONOTONIC of the next period's start on the plant's schedule (ns): a controller
    /// may sleep until shortly before it instead of polling; 0 when there is no schedule
    /// (lockstep, offline).
    pub next_ns: u64,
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
            next_ns: 0,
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

impl Command {
    /// A stale copy, as the `insert` fault sends it: the sequence number before this one's and
    /// everything it commands negated, so that one obeyed would show in the car's motion.
    pub fn stale(&self) -> Self {
        let mut c = *self;
        c.answers_seq = self.answers_seq.saturating_sub(1);
        for v in c.voltage_v.iter_mut() {
            *v = -*v;
        }
        c.lateral_force_n = -c.lateral_force_n;
        c.yaw_moment_nm = -c.yaw_moment_nm;
        c
    }
}

/// `ControllerSetup::levitation_law`: the paper's PI on γ = i/h_z (Eq. 31).
pub const LAW_PAPER_PI: u32 = 0;
/// `ControllerSetup::levitation_law`: EMS state feedback on gap, gap rate and flux, with integral
/// action on the car's heave and pitch gap errors.
pub const LAW_EMS: u32 = 1;
/// `ControllerSetup::lateral_reference`: the magnets' offsets from the rail, fitted (default).
pub const LATERAL_GUIDEWAY: u32 = 0;
/// `ControllerSetup::lateral_reference`: the car's inertial lateral displacement and yaw.
pub const LATERAL_ABSOLUTE: u32 = 1;

/// Everything the control law needs, sent once when a controller attaches: the period, the set
/// points, every gain already computed by the plant (the controller derives nothing and keeps
/// no parameters of its own), and the magnets' positions. The law it describes is in
/// docs/MODEL.md §2.5–2.7 (`paper`) and §7 (`ems`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("maglev::ControllerSetup")]
pub struct ControllerSetup {
    /// Control period (s): the integrators advance by it each sample.
    pub period_s: f64,
    pub magnets: u32,
    /// [`LAW_PAPER_PI`] or [`LAW_EMS`].
    pub levitation_law: u32,
    /// [`LATERAL_GUIDEWAY`] or [`LATERAL_ABSOLUTE`].
    pub lateral_reference: u32,
    pub _reserved: u32,
    /// Supply limit: every voltage is saturated to ±this (V).
    pub supply_limit_v: f64,
    /// Feed-forward voltage V0 = R0·i0 (V).
    pub voltage0_v: f64,
    /// Set-point γ_z0 = i0/h_z0 (A/m).
    pub gamma_z0: f64,
    /// Set-point gap h_z0 (m) (EMS).
    pub gap_z0_m: f64,
    /// PI gains (paper): K_p (V per A/m), K_i (V per A/m per s).
    pub kp: f64,
    pub ki: f64,
    /// EMS state-feedback gains: V = V0 − (k_gap e + k_gap_rate ė + k_flux δγ + k_integral S).
    pub k_gap_v_per_m: f64,
    pub k_gap_rate_v_s_per_m: f64,
    pub k_flux_v_m_per_a: f64,
    pub k_integral_v_per_m_s: f64,
    /// Lateral law g = lateral_static_n − (lateral_gain u + lateral_rate_gain u̇) (N).
    pub lateral_static_n: f64,
    pub lateral_gain_n_per_m: f64,
    pub lateral_rate_gain_n_s_per_m: f64,
    /// Yaw law M_z = −yaw_scale (yaw_gain θ + yaw_rate_gain θ̇) (N·m): the paper's Eq. 29 has
    /// yaw_scale = l with the lateral gains; the EMS has yaw_scale = 1 with a yaw LQR's gains.
    pub yaw_scale_m: f64,
    pub yaw_gain: f64,
    pub yaw_rate_gain: f64,
    /// Nominal lateral offset h_y0 (m): the fit works on h_y − h_y0.
    pub gap_y0_m: f64,
    /// Magnet offsets d_k from the car's midpoint (m, forward positive).
    pub offset_m: [f64; MAX_MAGNETS],
    /// The rigid frames the magnets are mounted on: the K magnets in this many contiguous groups
    /// of K/groups, front to back, each group's EMS integrals over its own frame's heave and
    /// pitch. 1: one rigid car (`--car rigid`); the levitation modules (`--car modules`).
    pub groups: u32,
    pub _reserved_groups: u32,
}

impl Default for ControllerSetup {
    fn default() -> Self {
        Self {
            period_s: 0.0,
            magnets: 0,
            levitation_law: LAW_PAPER_PI,
            lateral_reference: LATERAL_GUIDEWAY,
            _reserved: 0,
            supply_limit_v: 0.0,
            voltage0_v: 0.0,
            gamma_z0: 0.0,
            gap_z0_m: 0.0,
            kp: 0.0,
            ki: 0.0,
            k_gap_v_per_m: 0.0,
            k_gap_rate_v_s_per_m: 0.0,
            k_flux_v_m_per_a: 0.0,
            k_integral_v_per_m_s: 0.0,
            lateral_static_n: 0.0,
            lateral_gain_n_per_m: 0.0,
            lateral_rate_gain_n_s_per_m: 0.0,
            yaw_scale_m: 0.0,
            yaw_gain: 0.0,
            yaw_rate_gain: 0.0,
            gap_y0_m: 0.0,
            offset_m: [0.0; MAX_MAGNETS],
            groups: 1,
            _reserved_groups: 0,
        }
    }
}

impl ControllerSetup {
    pub fn lateral_reference(&self) -> LateralReference {
        if self.lateral_reference == LATERAL_ABSOLUTE {
            LateralReference::Absolute
        } else {
            LateralReference::Guideway
        }
    }
}
