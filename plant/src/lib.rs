//! The plant's physics: a maglev car on K magnets crossing N simply supported spans whose
//! supports move with a travelling seismic wave (the model of docs/MODEL.md). A library with no
//! command line, no processes and no file I/O: records and scenarios are read by the app
//! (`plant/app`) and handed in.
//!
//! - [`model::Model`]: a scenario resolved into parameters, ground motion and rail profile;
//! - [`simulation::Simulation`]: the state and its deterministic `step` — the seam that the
//!   offline run and the real-time loop both call;
//! - [`observe::Observer`]: the maxima and time-history rows a run reports;
//! - [`timing`]: when a command takes effect in simulated time (drives, arrivals, the
//!   emulated controller timing of lockstep and `simulate`);
//! - [`closed_loop::ClosedLoop`]: plant and control law closed in one process.
//!
//! Physics modules: [`guideway`] (modal spans, pseudo-static support motion), [`car`] (rigid
//! 4-DOF body), [`magnet`] (forces, coil, skid), [`excitation`] (records, ground motion,
//! irregularity), [`newmark`] (the integrator). Independent reference solutions live with the
//! tests (`plant/tests/reference`).

pub mod analysis;
pub mod car;
pub mod closed_loop;
pub mod excitation;
pub mod guideway;
pub mod magnet;
pub mod model;
pub mod modules;
pub mod newmark;
pub mod observe;
pub mod ride;
pub mod simulation;
pub mod timing;
