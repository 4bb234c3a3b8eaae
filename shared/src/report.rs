//! Result types written by every run: `summary.json` (and, for real-time runs, `report.json`).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Ride and gap extremes of the car over the run (SI units).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleSummary {
    /// a_v,max of Eq. 47 (m/s²).
    pub a_v_max: f64,
    /// a_l,max of Eq. 47 (m/s²).
    pub a_l_max: f64,
    /// Smallest and largest levitation gap over all magnets and times (m).
    pub gap_z_min: f64,
    pub gap_z_max: f64,
    /// Smallest and largest lateral offset h_y over all magnets and times (m).
    pub gap_y_min: f64,
    pub gap_y_max: f64,
    /// True if any levitation gap closed.
    pub contact: bool,
    /// Simulated time of the first contact (s), if any.
    pub first_contact_s: Option<f64>,
}

/// Maxima of absolute values at one span's midspan.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SpanSummary {
    /// Vertical deflection (m) and acceleration (m/s²).
    pub uz_mid_max: f64,
    pub az_mid_max: f64,
    /// Total lateral displacement (m).
    pub uy_mid_max: f64,
    /// Lateral displacement relative to the chord between the span's supports (m).
    pub uy_rel_mid_max: f64,
    /// Total lateral acceleration (m/s²).
    pub ay_mid_max: f64,
}

/// Solver health over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SolverSummary {
    pub steps: u64,
    /// Mean and largest number of equilibrium iterations per step.
    pub iterations_mean: f64,
    pub iterations_max: u32,
    /// Steps whose unbalanced-force norm (Eq. 45) stayed above the tolerance.
    pub unconverged_steps: u64,
    /// Largest unbalanced-force norm left at the end of a step (N).
    pub residual_max_n: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub vehicle: VehicleSummary,
    /// Keyed by the 1-based span number.
    pub spans: BTreeMap<String, SpanSummary>,
    pub solver: SolverSummary,
    pub duration_s: f64,
    pub dt_s: f64,
}
