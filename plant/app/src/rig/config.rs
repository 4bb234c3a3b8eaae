//! What a real-time run is asked to do: pacing, the controller, faults and degraded modes.

use super::supervisor::ControllerSpec;
use maglev_shared::clock::Waiting;
use maglev_shared::faults::Fault;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// Fixed period against the wall clock, with deadlines.
    Realtime,
    /// Every command awaited, no sleeping: as fast as possible, bit-identical to `simulate`.
    Lockstep,
}

impl Pace {
    pub fn name(self) -> &'static str {
        match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        }
    }
}

/// What the plant does when the controller stops answering (documented in docs/FAULTS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnLoss {
    /// Hold the last command for the hold time, then run the plant-side backup law (what
    /// onboard electronics would fall back to).
    HoldThenBackup,
    /// Hold the last command for the hold time, then zero voltage.
    HoldThenZero,
    /// Zero voltage as soon as the loss is detected (power loss).
    Zero,
    /// Hold the last command for as long as no new one acts: no fallback, so a margin measured
    /// is the controller's and the plant's (what `simulate` and `margins` do).
    Hold,
}

/// Where the controller comes from.
#[derive(Debug, Clone)]
pub enum ControllerSource {
    /// Started and supervised by the plant.
    Spawn(ControllerSpec),
    /// Started by hand (over UDP: perhaps on another machine, or a board); the plant waits
    /// for it.
    External,
}

#[derive(Debug, Clone)]
pub struct RunConfig {
    pub period_ns: u64,
    /// Reply deadline from the start of each period; `None`: period minus the step budget.
    pub deadline_ns: Option<u64>,
    pub pace: Pace,
    pub waiting: Waiting,
    pub controller: ControllerSource,
    /// Reach the controller over UDP, listening on this address (docs/PROTOCOL.md, "Over
    /// UDP"); `None`: over iceoryx2.
    pub udp: Option<std::net::SocketAddr>,
    /// An external run bound to the controller with this pid (`--admit-pid`).
    pub admit_pid: Option<u32>,
    /// Notify the wake event after each sample (for controllers that wait on it).
    pub notify: bool,
    pub plant_core: Option<usize>,
    pub controller_core: Option<usize>,
    /// SCHED_FIFO priority and `/dev/cpu_dma_latency` for the plant, if asked.
    pub rt: Option<(i32, bool)>,
    /// How long to wait for a controller to attach.
    pub connect_timeout: Duration,
    /// Lockstep: how long one command may take before the controller counts as lost.
    pub lockstep_timeout: Duration,
    /// Print the once-a-second status line.
    pub status: bool,
    /// Interval log of the latency histograms.
    pub latency_log: Option<PathBuf>,
    /// The fault schedule.
    pub faults: Vec<Fault>,
    /// Seed of the controller's random fault draws.
    pub fault_seed: u64,
    /// Consecutive misses after which a living controller counts as stalled (lost).
    pub lost_after: u64,
    pub on_loss: OnLoss,
    /// How long the last command is held before the degraded mode takes over (ns).
    pub hold_ns: u64,
    /// Step the physics (off: the loop's transport alone, for benchmarks).
    pub physics: bool,
    /// Run even if the period cannot hold the plant's measured work.
    pub allow_overrun: bool,
    /// Who carries out the faults on the replies, in real time.
    pub fault_side: super::faults::FaultSide,
    /// Contact is allowed (`--allow-contact`): the verdict the last telemetry sample carries.
    pub allow_contact: bool,
}
