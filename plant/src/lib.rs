//! The plant: a maglev car on K magnets crossing N simply supported spans whose supports move
//! with a travelling seismic wave (the model of docs/MODEL.md).
//!
//! - [`model::Model`]: a scenario resolved into parameters, ground motion and rail profile;
//! - [`simulation::Simulation`]: the state and its deterministic `step` — the seam that the
//!   offline run and the real-time loop both call;
//! - [`observe::Observer`]: the maxima and time history a run reports;
//! - [`offline`]: plant and control law closed in one process.
//!
//! Physics modules: [`guideway`] (modal spans, pseudo-static support motion), [`car`] (rigid
//! 4-DOF body), [`magnet`] (forces, coil, skid), [`excitation`] (ground motion, irregularity),
//! [`newmark`] (the integrator). [`verification`] holds independent reference solutions.

pub mod car;
pub mod cli;
pub mod derived;
pub mod excitation;
pub mod fault_plots;
pub mod guideway;
pub mod magnet;
pub mod model;
pub mod newmark;
pub mod observe;
pub mod offline;
pub mod output;
pub mod plot;
pub mod rig;
pub mod run_cmd;
pub mod simulation;
pub mod studies;
pub mod verification;
