//! The rig: wall time and processes around the physics — the iceoryx2 link, the controller's
//! process, and the fixed-period loop with its deadlines and latency measurement.
//!
//! - [`config`]: what a run is asked to do; [`busy_cores`]: whether its cores are someone
//!   else's; [`clock`]: the loop's time source;
//! - [`link`]: the plant's end of the channels (iceoryx2, or UDP through [`udp_link`]); [`supervisor`]: the controller's process;
//! - [`attach`]: admitting the first controller; [`controller`]: the controller as the plant
//!   sees it (attached, lost, restarted);
//! - [`run`]: the loop, one period at a time; [`reply`]: what an arriving command is;
//!   [`ruling`]: which command acts (the degraded modes);
//! - [`faults`]: the fault schedule and timeline; [`plant_side`]: faults the plant carries out
//!   on its side of the link; [`status`]: the status line and memory samples;
//!   [`spool`]: records written off the loop; [`misses`]: every missed period explained
//!   (`misses.csv`); [`telemetry`]: the period's trace and what onlookers get; [`report`]:
//!   the end table.
//!
//! Nothing is left behind: the link's last part ([`maglev_shared::ipc::Leftovers`]) cleans the
//! run's iceoryx2 files when it drops, whichever way the run ends.

pub mod attach;
pub mod busy_cores;
pub mod clock;
pub mod config;
pub mod controller;
pub mod faults;
pub mod link;
pub mod misses;
pub mod plant_side;
pub mod reply;
pub mod report;
pub mod ruling;
pub mod run;
pub mod spool;
pub mod status;
pub mod supervisor;
pub mod telemetry;
pub mod udp_link;

pub use config::{ControllerSource, OnLoss, Pace, RunConfig};

use std::time::Duration;

fn overrun_message(period_us: f64, deadline_us: Option<f64>, budget_us: f64) -> String {
    let asked = match deadline_us {
        Some(d) => format!(
            "a period of {period_us:.1} µs with the deadline at {d:.1} µs leaves {:.1} µs",
            period_us - d
        ),
        None => format!("a period of {period_us:.1} µs"),
    };
    format!(
        "{asked} for the plant's own work, measured at start-up at {budget_us:.1} µs a period (twice the p99 of the step with its observation, plus the publish): every period would overrun. Use a longer --period-us, an earlier --deadline-us, fewer --spans or --modes, or --allow-overrun to run it anyway"
    )
}

#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error(transparent)]
    Link(#[from] link::LinkError),
    #[error(transparent)]
    Supervisor(#[from] supervisor::SupervisorError),
    #[error("no controller attached to run {run} within {timeout_s} s{detail}")]
    NoController {
        run: String,
        timeout_s: f64,
        detail: String,
    },
    #[error("interrupted by {signal} {stage}")]
    Interrupted {
        signal: &'static str,
        stage: &'static str,
    },
    #[error("the controller (pid {pid}) exited during start-up: {status}")]
    ControllerExited { pid: u32, status: String },
    #[error("the controller stopped answering (no command for {0:?} in lockstep)")]
    ControllerLost(Duration),
    #[error("{}", overrun_message(*period_us, *deadline_us, *budget_us))]
    Overrun {
        period_us: f64,
        deadline_us: Option<f64>,
        budget_us: f64,
    },
    #[error("a real-time run needs a controlled vehicle (mg1 or mg2)")]
    Uncontrolled,
    #[error("control law")]
    Law(#[from] maglev_controller::LawError),
    #[error(transparent)]
    ClosedLoop(#[from] maglev_plant::closed_loop::ClosedLoopError),
    #[error(transparent)]
    Timing(#[from] maglev_plant::timing::EmulationError),
    #[error("writing results")]
    Io(#[from] std::io::Error),
}
