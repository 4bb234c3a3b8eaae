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
    /// True if any magnet touched: its gap closed or (EMS) the car landed on its skids.
    pub contact: bool,
    /// Simulated time of the first contact (s), if any.
    pub first_contact_s: Option<f64>,
    /// Fraction of magnet-periods whose commanded voltage was at the supply limit.
    #[serde(default)]
    pub saturated_fraction: f64,
    /// Simulated time the car's state first stopped being finite (NaN or infinite), if it did:
    /// nothing after it is physics, whatever the extremes above say.
    #[serde(default)]
    pub non_finite_at_s: Option<f64>,
    /// Simulated time a magnet first left the model's physical range (its gap or lateral
    /// offset beyond the range the force law covers): the car has left the rail.
    #[serde(default)]
    pub left_rail_at_s: Option<f64>,
    /// Simulated time the car first had an acceleration no car survives, outside contact.
    #[serde(default)]
    pub unsurvivable_at_s: Option<f64>,
    /// The module car's body: Sperling's ride index W_z, the largest of its front end, midpoint
    /// and rear end (docs/MODEL.md §10.5); absent for the rigid car.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sperling_wz: Option<f64>,
}

/// One levitation module's extremes over a run (`--car modules`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ModuleSummary {
    /// Smallest and largest gap of its magnets (m).
    pub gap_z_min: f64,
    pub gap_z_max: f64,
    /// Largest |vertical| acceleration of its magnets' points (m/s²) and of its lateral motion.
    pub a_z_max: f64,
    pub a_y_max: f64,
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
    /// The module car's modules, front first (`--car modules`); absent for the rigid car.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modules: Vec<ModuleSummary>,
}

pub use crate::rt::ThreadUsage;

/// The loop's timing over a real-time run (`report.json` → `"loop"`), times in ns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopReport {
    pub period_ns: u64,
    /// Reply deadline, from the start of each period.
    pub deadline_ns: u64,
    /// `realtime` or `lockstep`; the plant's waiting (`sleep`, `spin`, `hybrid`).
    pub pace: String,
    pub waiting: String,
    pub cycles: u64,
    /// Periods whose matching command was not in by the deadline (the last command was held).
    pub deadline_misses: u64,
    /// Periods in which the plant itself woke after the reply deadline (the machine's fault).
    pub late_wakeups: u64,
    /// Misses in periods where the plant woke in time: the loop's own misses.
    pub misses_excluding_late_wakeups: u64,
    /// Every deadline miss attributed to one cause ([`crate::telemetry::MissCause`] names):
    /// the values sum to `deadline_misses`; each miss is a row of `misses.csv`.
    #[serde(default)]
    pub misses_by_cause: BTreeMap<String, u64>,
    /// Commands whose controller stamps (`received_ns`, `sent_ns`) were absent, zero, out of
    /// order or in the future: their legs are reported unknown, never negative.
    #[serde(default)]
    pub unknown_stamps: u64,
    /// Telemetry samples published, and those that could not be (no slot: a reader holding
    /// every sample it was lent); the loop never waits for a reader.
    #[serde(default)]
    pub telemetry_published: u64,
    #[serde(default)]
    pub telemetry_failed: u64,
    /// What publishing the telemetry costs the loop each period (loan, copy, send).
    #[serde(default)]
    pub telemetry_publish_ns: crate::latency::Percentiles,
    /// What the kernel counted for the plant's loop thread over the loop (page faults, context
    /// switches, CPU time): a step that took far longer than its work was preempted or faulted.
    #[serde(default)]
    pub loop_thread: ThreadUsage,
    /// Plant steps (step + observe) that took more than 200 µs of wall time.
    #[serde(default)]
    pub plant_steps_over_200us: u64,
    /// When a command takes effect (`arrival`, `period-start`, `next-period`).
    #[serde(default)]
    pub command_timing: String,
    /// Commands that arrived after their period's deadline (for an earlier period).
    pub late_replies: u64,
    /// Late replies that took effect when they arrived (`arrival`, `next-period`), and those
    /// dropped: superseded by a newer command already applied, or (`period-start`) late at all.
    #[serde(default)]
    pub late_applied: u64,
    #[serde(default)]
    pub late_discarded: u64,
    /// Commands rejected as invalid (non-finite or out-of-range values, wrong sequence number).
    pub rejected_commands: u64,
    /// Commands whose sequence number the plant had received already (a repetition, an
    /// insertion): discarded, never applied.
    #[serde(default)]
    pub duplicate_commands: u64,
    /// Commands that arrived after one with a later sequence number (reordered, or overtaken
    /// under jitter): they act only if no newer command has.
    #[serde(default)]
    pub out_of_order_commands: u64,
    /// Commands from any node (over UDP: any address) but the admitted controller's: never
    /// applied, and never counted against the controller (a rogue or careless process on the
    /// same run, a spoofed source port).
    #[serde(default)]
    pub foreign_commands: u64,
    /// Over UDP: datagrams that were not a well-formed datagram of this contract (short, long,
    /// another magic, layout hash or protocol, an unknown kind, a length that disagrees with
    /// the header or the message's own count, a kind the plant never takes): dropped, never
    /// obeyed. 0 over iceoryx2 (docs/PROTOCOL.md, "Over UDP").
    #[serde(default)]
    pub malformed_datagrams: u64,
    /// Over UDP: datagrams the plant's socket would not take (its send buffer full): samples
    /// the controller never got. 0 over iceoryx2.
    #[serde(default)]
    pub unsent_datagrams: u64,
    /// Over UDP: the admitted controller's commands dropped unread because 16 more came from
    /// its address before the loop read one (a flood from that address). 0 over iceoryx2.
    #[serde(default)]
    pub dropped_datagrams: u64,
    /// `iceoryx2` or `udp`: how the controller was reached.
    #[serde(default)]
    pub transport: String,
    /// The admitted commands for a sample not yet published: discarded.
    #[serde(default)]
    pub premature_commands: u64,
    /// Greetings the plant refused (wrong layout, not the process it started, another
    /// controller admitted, a pid not its sender's); the run went on.
    #[serde(default)]
    pub refused_greetings: u64,
    pub controller_restarts: u64,
    /// Whole periods skipped because the plant fell more than a period behind its schedule.
    pub overruns: u64,
    /// Times the loop waited for the time-history writer to hand a buffer back (a disk seconds
    /// behind); 0 normally.
    #[serde(default)]
    pub timeseries_waits: u64,
    /// The plant's own step budget assumed for the default deadline.
    pub step_budget_ns: u64,
    /// Periods in which the last command was held, the plant's backup law ruled, or the
    /// voltage was zero (degraded operation after a loss, see `--on-loss`).
    pub held_periods: u64,
    pub backup_periods: u64,
    pub zero_periods: u64,
    pub round_trip_ns: crate::latency::Percentiles,
    pub plant_to_controller_ns: crate::latency::Percentiles,
    pub controller_compute_ns: crate::latency::Percentiles,
    pub controller_to_plant_ns: crate::latency::Percentiles,
    pub wakeup_late_ns: crate::latency::Percentiles,
    /// Cost of the plant's step + observation per period.
    pub plant_step_ns: crate::latency::Percentiles,
}

/// The two processes and where they ran.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessReport {
    pub plant_pid: u32,
    pub controller_pid: Option<u32>,
    pub plant_core: Option<usize>,
    pub controller_core: Option<usize>,
    pub plant_rt: crate::rt::RtOutcome,
    /// What the plant saw before a real-time run: each pinned core that was busy, and other
    /// runs or benchmarks going on (one line each; empty on a quiet machine).
    #[serde(default)]
    pub busy_before: Vec<String>,
}

/// What the plant detected of a fault (`report.json → faults[].kind`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detected {
    /// The fault left no trace.
    #[default]
    Undetected,
    /// The controller's process is gone.
    ControllerLost,
    /// A living controller stopped answering (`lost_after` misses in a row).
    ControllerStalled,
    /// Replies missed their deadline.
    DeadlineMisses,
    /// Replies arrived for periods already past.
    LateReplies,
    /// Replies never came while the controller kept answering others.
    DroppedReplies,
    /// Replies with values the plant refused.
    RejectedCommands,
    /// A new controller's first command was applied.
    ControllerRestart,
    /// A restarted controller exited before it could attach (its stderr says why: e.g. every
    /// port of a channel held by other processes).
    RestartFailed,
    /// Commands with a sequence number already received (repeated, inserted): discarded.
    DuplicateCommands,
    /// Replies that arrived after a later one (a wrong sequence).
    OutOfOrderReplies,
}

impl Detected {
    /// The name in `report.json` and in plot file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Undetected => "undetected",
            Self::ControllerLost => "controller_lost",
            Self::ControllerStalled => "controller_stalled",
            Self::DeadlineMisses => "deadline_misses",
            Self::LateReplies => "late_replies",
            Self::DroppedReplies => "dropped_replies",
            Self::RejectedCommands => "rejected_commands",
            Self::ControllerRestart => "controller_restart",
            Self::RestartFailed => "restart_failed",
            Self::DuplicateCommands => "duplicate_commands",
            Self::OutOfOrderReplies => "out_of_order_replies",
        }
    }
}

impl std::fmt::Display for Detected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One entry of the fault timeline (`report.json` → `"faults"`): an injected fault, or trouble
/// the plant saw without one being injected.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    /// What was detected.
    pub kind: Detected,
    /// The schedule entry (`kill@5`), or null for trouble nobody injected.
    pub injected: Option<String>,
    /// Simulated times of injection, detection (s).
    pub injected_at_s: Option<f64>,
    pub detected_at_s: Option<f64>,
    /// Wall-clock latency of detection from injection (ns); for a restart, from the new
    /// process's start to its first applied command.
    pub detection_latency_ns: Option<u64>,
    /// Periods from injection to detection.
    pub detection_periods: Option<u64>,
    pub recovered_at_s: Option<f64>,
    /// Misses, late replies or rejections attributed to this fault; for a fault the plant
    /// carried out on its side of the link (`--fault-side plant`), the replies it held back,
    /// dropped or altered.
    pub events: u64,
    /// Whether the fault acted at all: the plant carried it out (held back, dropped or altered
    /// a reply, stopped or killed the controller), or — carried out by the controller — its
    /// effect was seen. A fault that did not act is never credited with ordinary misses.
    #[serde(default)]
    pub acted: bool,
    /// Who carried it out: `plant` or `controller` (none for trouble nobody injected).
    #[serde(default)]
    pub side: Option<String>,
    /// Car extremes from injection until a second after recovery (or the end of the run).
    pub min_gap_z: f64,
    pub max_a_l: f64,
    pub contact: bool,
}

/// `report.json` of a real-time run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    pub run_id: String,
    #[serde(rename = "loop")]
    pub loop_: LoopReport,
    pub vehicle: VehicleSummary,
    pub faults: Vec<FaultRecord>,
    pub processes: ProcessReport,
    /// How the run ended: `completed` or `interrupted` (SIGINT/SIGTERM).
    pub ended: String,
    /// The verdict, as the exit status says it (README, "Exit status"): `flying`, `contact`,
    /// `unconverged`, `controller_lost` or `interrupted`, and that status.
    #[serde(default)]
    pub verdict: String,
    #[serde(default)]
    pub exit_status: u8,
    pub duration_s: f64,
    pub memory: MemoryReport,
}

/// The plant's resident memory, sampled once a second (kB): a soak shows growth here.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MemoryReport {
    pub rss_start_kb: u64,
    /// After the first second of the loop.
    pub rss_after_first_second_kb: u64,
    /// After the first minute: the baseline for growth (by then every shared-memory slot the
    /// loop cycles through has been touched once).
    pub rss_after_first_minute_kb: u64,
    pub rss_max_kb: u64,
    pub rss_end_kb: u64,
    /// At the end of every minute of the loop: a soak's growth, minute by minute.
    #[serde(default)]
    pub rss_per_minute_kb: Vec<u64>,
    /// The controller process of the moment, sampled with the plant (0 while none is running).
    #[serde(default)]
    pub controller_rss_max_kb: u64,
    #[serde(default)]
    pub controller_rss_per_minute_kb: Vec<u64>,
}

impl MemoryReport {
    /// Takes the sample at the end of the loop's `second`-th second (1-based).
    pub fn sample(&mut self, rss_kb: u64, controller_rss_kb: Option<u64>, second: u32) {
        self.rss_max_kb = self.rss_max_kb.max(rss_kb);
        let controller = controller_rss_kb.unwrap_or(0);
        self.controller_rss_max_kb = self.controller_rss_max_kb.max(controller);
        if second == 1 {
            self.rss_after_first_second_kb = rss_kb;
        }
        if second.is_multiple_of(60) {
            if second == 60 {
                self.rss_after_first_minute_kb = rss_kb;
            }
            self.rss_per_minute_kb.push(rss_kb);
            self.controller_rss_per_minute_kb.push(controller);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_samples_keep_the_max_the_baselines_and_one_value_a_minute() {
        let mut m = MemoryReport::default();
        for s in 1..=150u32 {
            let plant = 1000 + u64::from(s == 70) * 500;
            m.sample(plant, (s != 100).then_some(200 + u64::from(s)), s);
        }
        assert_eq!(m.rss_after_first_second_kb, 1000);
        assert_eq!(m.rss_after_first_minute_kb, 1000);
        assert_eq!(m.rss_max_kb, 1500);
        assert_eq!(m.rss_per_minute_kb, [1000, 1000]);
        assert_eq!(m.controller_rss_per_minute_kb, [260, 320]);
        assert_eq!(m.controller_rss_max_kb, 350);
    }
}
