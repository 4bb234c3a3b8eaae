//! Telemetry: what a real-time run publishes once per period for onlookers (the live viewer
//! `maglev-scope`, a recorder, a test), and the per-period phase stamps behind the loop's own
//! accounting of its missed periods.
//!
//! The channel is publish-only from the plant and "latest value": no history, and a
//! subscriber's buffer that overwrites its oldest sample when full, so a slow or absent reader
//! can never block or slow the loop. Nothing in it is read back by the plant. Decimation is the
//! reader's business: the plant publishes every period.
//!
//! Times are `CLOCK_MONOTONIC` nanoseconds (the clock of both processes); 0 means "did not
//! happen in this period". Legs are durations in ns, [`UNKNOWN_NS`] when a stamp they need is
//! absent or impossible (a controller of an older protocol, or one that lies).

use crate::params::MAX_MAGNETS;
use iceoryx2::prelude::ZeroCopySend;

/// A leg whose stamps are absent, zero or out of order.
pub const UNKNOWN_NS: u64 = u64::MAX;

/// The instants of one period, in the order they happen.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("maglev::PeriodPhases")]
pub struct PeriodPhases {
    /// The period's start on the plant's absolute schedule.
    pub scheduled_ns: u64,
    /// When the plant, its own work for the previous period done, began to wait for this one
    /// (0 in lockstep, which keeps no schedule).
    pub wait_ns: u64,
    /// When the plant woke for it (0 in lockstep).
    pub woke_ns: u64,
    /// When the plant published the period's sample.
    pub sample_sent_ns: u64,
    /// The controller's own stamps, from the command that answered the sample in time: when
    /// it received the sample and when it sent the command (0: no answer in time).
    pub ctrl_received_ns: u64,
    pub ctrl_sent_ns: u64,
    /// When the plant read that command.
    pub command_seen_ns: u64,
    /// When the plant began the period's step and when the step and its observation were done.
    pub step_start_ns: u64,
    pub step_done_ns: u64,
}

/// A period's round trip split into its legs (ns; [`UNKNOWN_NS`] where a stamp is missing).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Legs {
    /// How late the plant woke after the scheduled start (or after it began to wait, when its
    /// own work ran past the start).
    pub wake_late_ns: u64,
    /// Sample published → received by the controller.
    pub plant_to_controller_ns: u64,
    /// Received → command sent, by the controller's clock.
    pub compute_ns: u64,
    /// Command sent → read by the plant.
    pub controller_to_plant_ns: u64,
    /// Sample published → command read, by the plant's clock alone.
    pub round_trip_ns: u64,
}

impl PeriodPhases {
    /// The legs of the round trip. The controller's stamps are trusted only when they lie in
    /// order between the plant's own (`sample_sent ≤ received ≤ sent ≤ seen`, none zero): a
    /// stamp that is absent or in the future makes the legs that use it unknown, never negative.
    pub fn legs(&self) -> Legs {
        let between = |a: u64, b: u64| {
            if a != 0 && b != 0 && a <= b {
                b - a
            } else {
                UNKNOWN_NS
            }
        };
        let round_trip_ns = between(self.sample_sent_ns, self.command_seen_ns);
        let stamps_ok = round_trip_ns != UNKNOWN_NS
            && self.ctrl_received_ns != 0
            && self.ctrl_sent_ns != 0
            && self.sample_sent_ns <= self.ctrl_received_ns
            && self.ctrl_received_ns <= self.ctrl_sent_ns
            && self.ctrl_sent_ns <= self.command_seen_ns;
        let (p2c, compute, c2p) = if stamps_ok {
            (
                self.ctrl_received_ns - self.sample_sent_ns,
                self.ctrl_sent_ns - self.ctrl_received_ns,
                self.command_seen_ns - self.ctrl_sent_ns,
            )
        } else {
            (UNKNOWN_NS, UNKNOWN_NS, UNKNOWN_NS)
        };
        Legs {
            wake_late_ns: between(self.scheduled_ns.max(self.wait_ns), self.woke_ns),
            plant_to_controller_ns: p2c,
            compute_ns: compute,
            controller_to_plant_ns: c2p,
            round_trip_ns,
        }
    }

    /// Whether a command came with stamps the plant could not trust (its legs unknown).
    pub fn stamps_unknown(&self) -> bool {
        self.command_seen_ns != 0 && self.legs().compute_ns == UNKNOWN_NS
    }
}

/// `Telemetry::flags`: no command for this period was in by its deadline.
pub const FLAG_MISSED: u32 = 1 << 0;
/// The plant woke for this period after its reply deadline (the machine's scheduling).
pub const FLAG_LATE_WAKEUP: u32 = 1 << 1;
/// A reply to an earlier period arrived during this one.
pub const FLAG_LATE_REPLY: u32 = 1 << 2;
/// A command was rejected (invalid values, wrong count or sequence).
pub const FLAG_REJECTED: u32 = 1 << 3;
/// A command from a process other than the admitted controller arrived (ignored).
pub const FLAG_FOREIGN: u32 = 1 << 4;
/// The controller's command held over from an earlier period acted (degraded: hold).
pub const FLAG_HELD: u32 = 1 << 5;
/// The plant's backup law acted (degraded after a loss).
pub const FLAG_BACKUP: u32 = 1 << 6;
/// Zero voltage acted (`--on-loss zero`).
pub const FLAG_ZERO: u32 = 1 << 7;
/// A magnet touched in this period.
pub const FLAG_CONTACT: u32 = 1 << 8;
/// The schedule skipped whole periods after this one (the plant fell behind).
pub const FLAG_OVERRUN: u32 = 1 << 9;
/// The command that answered this period carried stamps the plant could not trust.
pub const FLAG_STAMPS_UNKNOWN: u32 = 1 << 10;

/// Every flag with its name, in bit order (`contract --json`, docs/PROTOCOL.md).
pub const FLAGS: [(&str, u32); 11] = [
    ("FLAG_MISSED", FLAG_MISSED),
    ("FLAG_LATE_WAKEUP", FLAG_LATE_WAKEUP),
    ("FLAG_LATE_REPLY", FLAG_LATE_REPLY),
    ("FLAG_REJECTED", FLAG_REJECTED),
    ("FLAG_FOREIGN", FLAG_FOREIGN),
    ("FLAG_HELD", FLAG_HELD),
    ("FLAG_BACKUP", FLAG_BACKUP),
    ("FLAG_ZERO", FLAG_ZERO),
    ("FLAG_CONTACT", FLAG_CONTACT),
    ("FLAG_OVERRUN", FLAG_OVERRUN),
    ("FLAG_STAMPS_UNKNOWN", FLAG_STAMPS_UNKNOWN),
];

/// `Telemetry::faults_active`: bit `i` set while a fault of kind `FAULT_KINDS[i]` is active.
pub const FAULT_KINDS: [&str; 11] = [
    "kill", "restart", "stall", "delay", "jitter", "drop", "corrupt", "repeat", "reorder",
    "insert", "overrun",
];

/// The bit of a fault kind's name in `Telemetry::faults_active` (None for an unknown kind).
pub fn fault_kind_bit(kind: &str) -> Option<u32> {
    FAULT_KINDS
        .iter()
        .position(|&k| k == kind)
        .map(|i| 1u32 << i)
}

/// `Telemetry::state`: the plant has created the run's services and waits for its controller.
pub const RUN_ATTACHING: u32 = 0;
/// The loop is running.
pub const RUN_RUNNING: u32 = 1;
/// The loop has ended: this is the run's last sample and `verdict` is final.
pub const RUN_ENDED: u32 = 2;

/// The car in one sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("maglev::CarTelemetry")]
pub struct CarTelemetry {
    /// Position of the car's front along the guideway (m).
    pub x_front_m: f64,
    /// max_k |ü_l + d_k θ̈_z| and max_k |ü_v + d_k θ̈_y| at this instant (m/s², Eq. 47).
    pub a_l_m_s2: f64,
    pub a_v_m_s2: f64,
    /// Lateral displacement u_lc (m), yaw θ_z (rad), vertical displacement u_vc (m, up) and
    /// pitch θ_y (rad) of the car's midpoint.
    pub lateral_m: f64,
    pub yaw_rad: f64,
    pub vertical_m: f64,
    pub pitch_rad: f64,
    /// The lateral force and yaw moment that acted (N, N·m).
    pub lateral_force_n: f64,
    pub yaw_moment_nm: f64,
}

/// Plant → onlookers, once per period, after the period's step.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("maglev::Telemetry")]
pub struct Telemetry {
    /// Period number, from 0 (the sample's `seq`).
    pub seq: u64,
    /// Simulated time after the period's step (s).
    pub t_sim_s: f64,
    pub phases: PeriodPhases,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// `RUN_ATTACHING`, `RUN_RUNNING` or `RUN_ENDED`.
    pub state: u32,
    /// Bit `i` set while a fault of kind `FAULT_KINDS[i]` is active.
    pub faults_active: u32,
    /// The verdict so far, as the exit status it would end the run with now (0 flying, 3
    /// contact, 5 controller lost, …; README "Exit status"); final when `state` is `RUN_ENDED`.
    pub verdict: u32,
    /// Bit `i` set while entry `i` of the fault schedule is active (the first 64).
    pub fault_entries_active: u64,
    /// Counts since the run began: deadline misses, late replies, rejected and foreign commands.
    pub misses_total: u64,
    pub late_replies_total: u64,
    pub rejected_total: u64,
    pub foreign_total: u64,
    /// The run's constants, in every sample so that a reader that joins late needs nothing
    /// else: the period (ns), the nominal gap h_z0, the band the gap is judged against, the gap
    /// at which a magnet lands (0: only a closed gap is contact) and the supply limit.
    pub period_ns: u64,
    pub gap_z0_m: f64,
    pub gap_band_m: f64,
    pub landing_gap_m: f64,
    pub supply_limit_v: f64,
    /// Valid entries in the per-magnet arrays.
    pub magnets: u32,
    pub _reserved: u32,
    pub car: CarTelemetry,
    /// Per magnet, front to back: the gap h_z (m), its rate (m/s), the coil current (A) and
    /// the voltage that acted over the period (V).
    pub gap_z_m: [f64; MAX_MAGNETS],
    pub gap_z_rate_m_per_s: [f64; MAX_MAGNETS],
    pub current_a: [f64; MAX_MAGNETS],
    pub voltage_v: [f64; MAX_MAGNETS],
}

impl Default for Telemetry {
    fn default() -> Self {
        Self {
            seq: 0,
            t_sim_s: 0.0,
            phases: PeriodPhases::default(),
            flags: 0,
            state: RUN_ATTACHING,
            faults_active: 0,
            verdict: 0,
            fault_entries_active: 0,
            misses_total: 0,
            late_replies_total: 0,
            rejected_total: 0,
            foreign_total: 0,
            period_ns: 0,
            gap_z0_m: 0.0,
            gap_band_m: 0.0,
            landing_gap_m: 0.0,
            supply_limit_v: 0.0,
            magnets: 0,
            _reserved: 0,
            car: CarTelemetry::default(),
            gap_z_m: [0.0; MAX_MAGNETS],
            gap_z_rate_m_per_s: [0.0; MAX_MAGNETS],
            current_a: [0.0; MAX_MAGNETS],
            voltage_v: [0.0; MAX_MAGNETS],
        }
    }
}

/// Why a period missed its deadline: each missed period is attributed to exactly one cause
/// (`report.json → loop.misses_by_cause`, `misses.csv`; docs/OUTPUTS.md says how).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MissCause {
    /// The plant woke late for the period (the machine's scheduling).
    PlantWokeLate,
    /// The plant's own work (the previous period's step, this period's bookkeeping before the
    /// publish) ran into the period.
    PlantOverran,
    /// The sample reached the controller late.
    SampleLate,
    /// The controller computed long.
    ControllerCompute,
    /// The command reached the plant late.
    CommandLate,
    /// The controller was gone, or an injected fault acted on it or on its reply.
    ControllerFault,
    /// The controller, alive and not faulted, never answered the sample (it did not read it
    /// before the next one replaced it, or chose not to answer).
    NoReply,
    /// The reply came with stamps that are absent or impossible, and the plant's own legs do
    /// not explain the miss: no leg can be blamed.
    Unknown,
}

impl MissCause {
    pub const ALL: [Self; 8] = [
        Self::PlantWokeLate,
        Self::PlantOverran,
        Self::SampleLate,
        Self::ControllerCompute,
        Self::CommandLate,
        Self::ControllerFault,
        Self::NoReply,
        Self::Unknown,
    ];

    /// The name in `report.json` and `misses.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Self::PlantWokeLate => "plant_woke_late",
            Self::PlantOverran => "plant_overran",
            Self::SampleLate => "sample_late",
            Self::ControllerCompute => "controller_compute",
            Self::CommandLate => "command_late",
            Self::ControllerFault => "controller_fault",
            Self::NoReply => "no_reply",
            Self::Unknown => "unknown",
        }
    }

    pub fn meaning(self) -> &'static str {
        match self {
            Self::PlantWokeLate => "the plant woke late for the period",
            Self::PlantOverran => "the plant's own work ran into the period",
            Self::SampleLate => "the sample reached the controller late",
            Self::ControllerCompute => "the controller computed long",
            Self::CommandLate => "the command reached the plant late",
            Self::ControllerFault => "the controller was gone or an injected fault acted",
            Self::NoReply => "the controller never answered the sample",
            Self::Unknown => "the reply's stamps are absent or impossible",
        }
    }

    /// A short label for the status line.
    pub fn short(self) -> &'static str {
        match self {
            Self::PlantWokeLate => "woke",
            Self::PlantOverran => "overran",
            Self::SampleLate => "to-ctl",
            Self::ControllerCompute => "compute",
            Self::CommandLate => "to-plant",
            Self::ControllerFault => "fault",
            Self::NoReply => "no-reply",
            Self::Unknown => "unknown",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phases() -> PeriodPhases {
        PeriodPhases {
            scheduled_ns: 1_000,
            wait_ns: 900,
            woke_ns: 1_010,
            sample_sent_ns: 1_100,
            ctrl_received_ns: 1_150,
            ctrl_sent_ns: 1_170,
            command_seen_ns: 1_200,
            step_start_ns: 1_210,
            step_done_ns: 1_300,
        }
    }

    #[test]
    fn legs_split_the_round_trip() {
        let l = phases().legs();
        assert_eq!(l.wake_late_ns, 10);
        assert_eq!(
            (
                l.plant_to_controller_ns,
                l.compute_ns,
                l.controller_to_plant_ns
            ),
            (50, 20, 30)
        );
        assert_eq!(l.round_trip_ns, 100);
        assert!(!phases().stamps_unknown());
    }

    #[test]
    fn absent_zero_or_future_stamps_make_unknown_legs_never_negative_ones() {
        for (received, sent) in [
            (0, 0),
            (0, 1_170),
            (1_150, 0),
            (1_250, 1_260),
            (1_170, 1_150),
            (1_050, 1_170),
        ] {
            let p = PeriodPhases {
                ctrl_received_ns: received,
                ctrl_sent_ns: sent,
                ..phases()
            };
            let l = p.legs();
            assert_eq!(l.compute_ns, UNKNOWN_NS, "{received} {sent}");
            assert_eq!(l.plant_to_controller_ns, UNKNOWN_NS);
            assert_eq!(l.controller_to_plant_ns, UNKNOWN_NS);
            assert_eq!(l.round_trip_ns, 100, "the plant's own clock still times it");
            assert!(p.stamps_unknown());
        }
        let none = PeriodPhases {
            scheduled_ns: 1_000,
            ..PeriodPhases::default()
        };
        assert_eq!(none.legs().round_trip_ns, UNKNOWN_NS);
        assert_eq!(none.legs().wake_late_ns, UNKNOWN_NS);
        assert!(!none.stamps_unknown(), "no command: nothing to distrust");
    }

    #[test]
    fn fault_kinds_have_distinct_bits() {
        assert_eq!(fault_kind_bit("kill"), Some(1));
        assert_eq!(fault_kind_bit("corrupt"), Some(1 << 6));
        assert_eq!(fault_kind_bit("nope"), None);
        assert!(FAULT_KINDS.len() <= 32);
    }
}
