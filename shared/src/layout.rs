//! Every message's layout, listed once. The list makes both the layout hash (at compile time,
//! [`LAYOUT_HASH`]) and the tables that `maglev-plant contract` prints and
//! docs/PROTOCOL.md embeds, so the hash, the code and the document cannot drift apart: adding,
//! removing or moving a field changes all three, and a test fails until the document follows.

use crate::contract::{Channel, Hello, RunId, Welcome, HANDSHAKE_MAGIC, PROTOCOL_VERSION};
use crate::faults::FaultDirective;
use crate::ipc::qos;
use crate::messages::{CarSample, Command, ControllerSetup, MagnetSample, StateSample};
use crate::params::MAX_MAGNETS;
use crate::telemetry::{CarTelemetry, PeriodPhases, Telemetry};
use crate::udp::DatagramHeader;
use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;
use std::mem::{align_of, offset_of, size_of};

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FieldLayout {
    pub name: &'static str,
    /// The Rust type (`f64`, `u32`, `[f64; 32]`, `CarSample`).
    #[serde(rename = "type")]
    pub ty: String,
    pub offset: usize,
    pub size: usize,
    pub align: usize,
    pub meaning: &'static str,
}

/// One message type: `#[repr(C)]`, little-endian.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Layout {
    pub name: &'static str,
    /// The name iceoryx2 checks when a service is opened (`#[type_name]`).
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<FieldLayout>,
}

/// One service of a run, with the quality of service both sides must open it with.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ServiceSpec {
    pub channel: &'static str,
    /// The iceoryx2 service name.
    pub service: String,
    /// `publish_subscribe` or `event`.
    pub pattern: &'static str,
    /// `plant → controller`, `controller → plant` or `plant → onlookers`.
    pub direction: &'static str,
    /// The payload's layout name (none for the event).
    pub payload: Option<&'static str>,
    /// Publish-subscribe only.
    pub history: Option<usize>,
    pub subscriber_buffer: Option<usize>,
    /// The oldest sample is overwritten when a subscriber's buffer is full.
    pub safe_overflow: bool,
    pub max_publishers: usize,
    pub max_subscribers: usize,
}

/// One kind of datagram of the contract over UDP ([`crate::udp`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct DatagramSpec {
    /// `UDP_HELLO`, …
    pub kind: &'static str,
    pub code: u16,
    /// The message after the header (a layout's name).
    pub payload: &'static str,
    /// `plant → controller` or `controller → plant`.
    pub direction: &'static str,
    /// Bytes of the whole datagram with 4, 16 and `MAX_UDP_MAGNETS` magnets.
    pub length_4: usize,
    pub length_16: usize,
    pub length_max: usize,
}

/// The whole contract as the plant sees it: what a client in any language needs to attach.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contract {
    pub protocol_version: u32,
    /// 16 hex digits.
    pub layout_hash: String,
    pub max_magnets: usize,
    pub run_id: String,
    /// `config.global.prefix` of every iceoryx2 file of the run.
    pub iceoryx2_prefix: String,
    pub services: Vec<ServiceSpec>,
    /// Named values that fields take (`HELLO`, `ADMITTED`, `LAW_EMS`, …).
    pub constants: Vec<(&'static str, u64)>,
    /// Over UDP: one datagram per message, the header then the message.
    pub datagrams: Vec<DatagramSpec>,
    pub layouts: Vec<Layout>,
}

fn datagrams() -> Vec<DatagramSpec> {
    use crate::udp::{datagram_len, Kind, MAX_UDP_MAGNETS};
    Kind::ALL
        .iter()
        .map(|&k| DatagramSpec {
            kind: k.constant(),
            code: k.code(),
            payload: k.payload(),
            direction: match k {
                Kind::Hello | Kind::Command => "controller → plant",
                _ => "plant → controller",
            },
            length_4: datagram_len(k, 4),
            length_16: datagram_len(k, 16),
            length_max: datagram_len(k, MAX_UDP_MAGNETS as u32),
        })
        .collect()
}

const fn fnv1a(words: &[u64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut i = 0;
    while i < words.len() {
        let bytes = words[i].to_le_bytes();
        let mut j = 0;
        while j < 8 {
            h ^= bytes[j] as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
            j += 1;
        }
        i += 1;
    }
    h
}

/// A hash of every message's layout — size, alignment and the offset of every field, nested
/// structs included — with the capacity and the protocol version ([`crate::layout`] lists
/// them). Both processes compute it at compile time; they talk only if they agree. (Names do not
/// enter: a renamed field keeps its place; a reordered, added or removed one changes the hash.)
pub const LAYOUT_HASH: u64 = fnv1a(LAYOUT_WORDS);

/// A controller's greeting carries the hash, so it is made here, beside it (the handshake's
/// types in [`crate::contract`] know nothing of the layouts).
impl Hello {
    pub fn new(kind: u32) -> Self {
        Self {
            magic: HANDSHAKE_MAGIC,
            layout_hash: LAYOUT_HASH,
            protocol: PROTOCOL_VERSION,
            kind,
            pid: std::process::id() as u64,
        }
    }
}

/// The contract for run `run`.
pub fn contract(run: &RunId) -> Contract {
    use crate::contract as c;
    use crate::faults as f;
    use crate::messages as m;
    use crate::telemetry as t;
    let services = Channel::ALL
        .iter()
        .map(|&ch| {
            let q = qos(ch);
            ServiceSpec {
                channel: ch.name(),
                service: run.service_name(ch),
                pattern: if ch.payload().is_some() {
                    "publish_subscribe"
                } else {
                    "event"
                },
                direction: ch.direction(),
                payload: ch.payload(),
                history: ch.payload().map(|_| q.history),
                subscriber_buffer: ch.payload().map(|_| q.buffer),
                safe_overflow: ch.payload().is_some(),
                max_publishers: q.max_publishers,
                max_subscribers: q.max_subscribers,
            }
        })
        .collect();
    Contract {
        protocol_version: PROTOCOL_VERSION,
        layout_hash: format!("{:016x}", LAYOUT_HASH),
        max_magnets: MAX_MAGNETS,
        run_id: run.to_string(),
        iceoryx2_prefix: run.prefix(),
        services,
        constants: vec![
            ("HANDSHAKE_MAGIC", c::HANDSHAKE_MAGIC),
            ("HELLO", c::HELLO.into()),
            ("READY", c::READY.into()),
            ("ADMITTED", c::ADMITTED.into()),
            ("SHUTDOWN_SEQ", c::SHUTDOWN_SEQ),
            ("LAW_PAPER_PI", m::LAW_PAPER_PI.into()),
            ("LAW_EMS", m::LAW_EMS.into()),
            ("LATERAL_GUIDEWAY", m::LATERAL_GUIDEWAY.into()),
            ("LATERAL_ABSOLUTE", m::LATERAL_ABSOLUTE.into()),
            ("DIRECTIVE_STALL", f::DIRECTIVE_STALL.into()),
            ("DIRECTIVE_DELAY", f::DIRECTIVE_DELAY.into()),
            ("DIRECTIVE_DROP", f::DIRECTIVE_DROP.into()),
            ("DIRECTIVE_CORRUPT", f::DIRECTIVE_CORRUPT.into()),
            ("DIRECTIVE_REPEAT", f::DIRECTIVE_REPEAT.into()),
            ("DIRECTIVE_REORDER", f::DIRECTIVE_REORDER.into()),
            ("DIRECTIVE_INSERT", f::DIRECTIVE_INSERT.into()),
            ("DIRECTIVE_OVERRUN", f::DIRECTIVE_OVERRUN.into()),
            ("DIRECTIVE_PATTERN", f::DIRECTIVE_PATTERN.into()),
            ("DATAGRAM_MAGIC", u64::from(crate::udp::DATAGRAM_MAGIC)),
            ("MAX_DATAGRAM", crate::udp::MAX_DATAGRAM as u64),
            ("MAX_UDP_MAGNETS", crate::udp::MAX_UDP_MAGNETS as u64),
            ("UNKNOWN_NS", t::UNKNOWN_NS),
            ("RUN_ATTACHING", t::RUN_ATTACHING.into()),
            ("RUN_RUNNING", t::RUN_RUNNING.into()),
            ("RUN_ENDED", t::RUN_ENDED.into()),
        ]
        .into_iter()
        .chain(
            crate::udp::Kind::ALL
                .iter()
                .map(|k| (k.constant(), u64::from(k.code()))),
        )
        .chain(t::FLAGS.iter().map(|&(n, v)| (n, u64::from(v))))
        .chain(
            t::FAULT_KINDS
                .iter()
                .zip(FAULT_KIND_CONSTANTS)
                .map(|(k, n)| (n, u64::from(t::fault_kind_bit(k).unwrap_or(0)))),
        )
        .collect(),
        datagrams: datagrams(),
        layouts: layouts(),
    }
}

/// The names of `Telemetry::faults_active`'s bits, in the order of
/// [`crate::telemetry::FAULT_KINDS`].
const FAULT_KIND_CONSTANTS: [&str; 11] = [
    "FAULT_KILL",
    "FAULT_RESTART",
    "FAULT_STALL",
    "FAULT_DELAY",
    "FAULT_JITTER",
    "FAULT_DROP",
    "FAULT_CORRUPT",
    "FAULT_REPEAT",
    "FAULT_REORDER",
    "FAULT_INSERT",
    "FAULT_OVERRUN",
];

/// `maglev_shared::messages::CarSample` → `CarSample`, inside arrays too.
fn short(ty: &str) -> String {
    ty.split(['[', ';', ']', ' '])
        .filter(|t| !t.is_empty())
        .fold(ty.to_string(), |acc, t| {
            acc.replace(t, t.rsplit("::").next().unwrap_or(t))
        })
}

fn field<T, F>(
    name: &'static str,
    offset: usize,
    _of: fn(&T) -> &F,
    meaning: &'static str,
) -> FieldLayout {
    FieldLayout {
        name,
        ty: short(std::any::type_name::<F>()),
        offset,
        size: size_of::<F>(),
        align: align_of::<F>(),
        meaning,
    }
}

macro_rules! messages {
    ($($t:ident { $($f:ident: $m:literal),* $(,)? }),* $(,)?) => {
        /// What the layout hash is computed from: the protocol version, the capacity, and per
        /// message its size, alignment and the offset of every field in order.
        pub(crate) const LAYOUT_WORDS: &[u64] = &[
            PROTOCOL_VERSION as u64,
            MAX_MAGNETS as u64,
            $(size_of::<$t>() as u64, align_of::<$t>() as u64,
              $(offset_of!($t, $f) as u64,)*)*
        ];

        /// Every message's layout, in the order the hash takes them.
        pub fn layouts() -> Vec<Layout> {
            vec![$(Layout {
                name: stringify!($t),
                // SAFETY: reading the name the derive macro gave the type; no other contract.
                type_name: unsafe { <$t as ZeroCopySend>::type_name() },
                size: size_of::<$t>(),
                align: align_of::<$t>(),
                fields: vec![$(field(stringify!($f), offset_of!($t, $f), |m: &$t| &m.$f, $m)),*],
            }),*]
        }
    };
}

messages! {
    Hello {
        magic: "`HANDSHAKE_MAGIC`, b\"MAGLEVH1\" little-endian",
        layout_hash: "the controller's layout hash",
        protocol: "the controller's protocol version",
        kind: "`HELLO` (0): admit me; `READY` (1): my data ports exist",
        pid: "the controller's pid (checked against the sender's)",
    },
    Welcome {
        magic: "`HANDSHAKE_MAGIC`",
        layout_hash: "the plant's layout hash (so a refused controller can say what it should be)",
        protocol: "the plant's protocol version",
        accepted: "`ADMITTED` (1), or a refusal code: 0 layout/protocol, 2 another controller is admitted, 3 not the one process the run admits (the plant's own controller, or --admit-pid), 4 a pid not the sender's",
        controller_pid: "the pid of the Hello this answers",
    },
    MagnetSample {
        gap_z_m: "levitation air gap h_z (m)",
        gap_z_rate_m_per_s: "its rate dh_z/dt (m/s)",
        current_a: "coil current i (A)",
        offset_y_m: "lateral offset from the rail h_y (m); nominal h_y0",
        offset_y_rate_m_per_s: "its rate dh_y/dt (m/s)",
    },
    CarSample {
        lateral_m: "lateral displacement of the car's midpoint u_lc (m)",
        lateral_rate_m_per_s: "its rate (m/s)",
        yaw_rad: "yaw θ_z (rad)",
        yaw_rate_rad_per_s: "its rate (rad/s)",
        vertical_m: "vertical displacement of the midpoint u_vc (m, up)",
        vertical_rate_m_per_s: "its rate (m/s)",
        pitch_rad: "pitch θ_y (rad, nose up)",
        pitch_rate_rad_per_s: "its rate (rad/s)",
    },
    StateSample {
        seq: "period number from 0; `SHUTDOWN_SEQ` (u64::MAX) ends the run",
        t_sim_s: "simulated time at which the state holds (s)",
        sent_ns: "CLOCK_MONOTONIC when the plant sent it (ns)",
        next_ns: "CLOCK_MONOTONIC of the next period's start on the plant's schedule (ns); 0 in lockstep",
        magnets: "valid entries in `magnet`",
        _reserved: "0",
        car: "the car's rigid-body state (`CarSample`)",
        magnet: "per magnet, front to back (`MagnetSample`)",
    },
    Command {
        answers_seq: "the `seq` of the sample this answers",
        received_ns: "CLOCK_MONOTONIC when the controller received the sample (ns)",
        sent_ns: "CLOCK_MONOTONIC when the controller sent this (ns)",
        magnets: "valid entries in `voltage_v` (must equal the sample's)",
        _reserved: "0",
        lateral_force_n: "lateral control force g(t) on the car (N)",
        yaw_moment_nm: "yaw control moment on the car (N·m)",
        voltage_v: "coil voltage per magnet (V); saturated by the plant to ±`supply_limit_v`",
    },
    ControllerSetup {
        period_s: "control period (s): the integrators advance by it each sample",
        magnets: "number of magnets K",
        levitation_law: "`LAW_PAPER_PI` (0) or `LAW_EMS` (1)",
        lateral_reference: "`LATERAL_GUIDEWAY` (0: offsets from the rail, fitted) or `LATERAL_ABSOLUTE` (1)",
        _reserved: "0",
        supply_limit_v: "every voltage is saturated to ±this (V)",
        voltage0_v: "feed-forward voltage V0 = R0·i0 (V)",
        gamma_z0: "set-point γ_z0 = i0/h_z0 (A/m)",
        gap_z0_m: "set-point gap h_z0 (m)",
        kp: "paper PI: K_p (V per A/m)",
        ki: "paper PI: K_i (V per A/m per s)",
        k_gap_v_per_m: "EMS: gain on the gap error e (V/m)",
        k_gap_rate_v_s_per_m: "EMS: gain on its rate ė (V·s/m)",
        k_flux_v_m_per_a: "EMS: gain on δγ = i/h_z − γ_z0 (V·m/A)",
        k_integral_v_per_m_s: "EMS: gain on the integral S of the gap error (V/(m·s))",
        lateral_static_n: "lateral law g = lateral_static_n − (lateral_gain u + lateral_rate_gain u̇) (N)",
        lateral_gain_n_per_m: "lateral LQR gain on u (N/m)",
        lateral_rate_gain_n_s_per_m: "lateral LQR gain on u̇ (N·s/m)",
        yaw_scale_m: "yaw law M_z = −yaw_scale (yaw_gain θ + yaw_rate_gain θ̇): l (paper, Eq. 29) or 1 (EMS)",
        yaw_gain: "yaw gain on θ",
        yaw_rate_gain: "yaw gain on θ̇",
        gap_y0_m: "nominal lateral offset h_y0 (m): the fit works on h_y − h_y0",
        offset_m: "magnet offsets d_k from the car's midpoint (m, forward positive)",
        groups: "rigid frames the magnets ride on: K/groups contiguous magnets each, front to back; the EMS integrals are per group (1: the rigid car)",
        _reserved_groups: "0",
    },
    FaultDirective {
        id: "the fault's index in the schedule",
        kind: "`DIRECTIVE_STALL` (1), `DIRECTIVE_DELAY` (2), `DIRECTIVE_DROP` (3), `DIRECTIVE_CORRUPT` (4), `DIRECTIVE_REPEAT` (5), `DIRECTIVE_REORDER` (6), `DIRECTIVE_INSERT` (7), `DIRECTIVE_OVERRUN` (8), `DIRECTIVE_PATTERN` (9)",
        from_seq: "first sample it covers",
        until_seq: "first sample after it",
        stall_ns: "stall: how long to stop answering (wall clock, ns)",
        delay_min_ns: "delay: each reply late by a uniform draw from [min, max] (ns); overrun: the compute stretched by this (ns)",
        delay_max_ns: "delay: the upper end (ns)",
        probability: "drop: probability of dropping each reply; insert: of a stale command after it",
        seed: "seed of the draws for this directive",
        pattern_bits: "pattern: bit i set if sample from_seq + i (repeating every pattern_len) is late by delay_max_ns, clear if not late",
        pattern_len: "pattern: its length (1–64)",
        _reserved: "0",
    },
    DatagramHeader {
        magic: "`DATAGRAM_MAGIC`, b\"MGLV\" little-endian",
        protocol: "the sender's protocol version",
        layout_hash: "the sender's layout hash",
        kind: "`UDP_HELLO` (1) … `UDP_DIRECTIVE` (6): the message that follows",
        count: "`UDP_SETUP`: the directives sent before it (the controller asks again if it holds fewer); 0 otherwise",
        length: "bytes of message after the header (a sample's and a command's per-magnet arrays cut after entry `magnets`)",
    },
    PeriodPhases {
        scheduled_ns: "the period's start on the plant's absolute schedule",
        wait_ns: "when the plant, its own work done, began to wait for it (0 in lockstep)",
        woke_ns: "when the plant woke for it (0 in lockstep)",
        sample_sent_ns: "when the plant published the period's sample",
        ctrl_received_ns: "the answering command's `received_ns` (0: no answer in time)",
        ctrl_sent_ns: "the answering command's `sent_ns` (0: no answer in time)",
        command_seen_ns: "when the plant read that command (0: none in time)",
        step_start_ns: "when the plant began the period's step",
        step_done_ns: "when the step and its observation were done",
    },
    CarTelemetry {
        x_front_m: "position of the car's front along the guideway (m)",
        a_l_m_s2: "lateral acceleration max_k |ü_l + d_k θ̈_z| now (m/s², Eq. 47)",
        a_v_m_s2: "vertical acceleration max_k |ü_v + d_k θ̈_y| now (m/s², Eq. 47)",
        lateral_m: "lateral displacement of the midpoint u_lc (m)",
        yaw_rad: "yaw θ_z (rad)",
        vertical_m: "vertical displacement of the midpoint u_vc (m, up)",
        pitch_rad: "pitch θ_y (rad, nose up)",
        lateral_force_n: "the lateral force that acted (N)",
        yaw_moment_nm: "the yaw moment that acted (N·m)",
    },
    Telemetry {
        seq: "period number from 0 (the sample's `seq`)",
        t_sim_s: "simulated time after the period's step (s)",
        phases: "the period's instants (`PeriodPhases`, CLOCK_MONOTONIC ns; 0: did not happen)",
        flags: "`FLAG_*` bits: missed, late wake-up, late reply, rejected, foreign, held, backup, zero, contact, overrun, stamps unknown",
        state: "`RUN_ATTACHING` (0), `RUN_RUNNING` (1) or `RUN_ENDED` (2: the run's last sample)",
        faults_active: "bit per fault kind active now (`FAULT_*`)",
        verdict: "the exit status the run would end with now (0 flying, 3 contact, 5 controller lost, …); final with `RUN_ENDED`",
        fault_entries_active: "bit i: entry i of the fault schedule is active (the first 64)",
        misses_total: "deadline misses since the run began",
        late_replies_total: "late replies since the run began",
        rejected_total: "rejected commands since the run began",
        foreign_total: "foreign commands since the run began",
        period_ns: "the loop's period (ns)",
        gap_z0_m: "nominal gap h_z0 (m)",
        gap_band_m: "half-width of the band the gap is judged against (m)",
        landing_gap_m: "gap at which a magnet lands on its skids (m; 0: only a closed gap is contact)",
        supply_limit_v: "coil supply limit ±V",
        magnets: "valid entries in the per-magnet arrays",
        _reserved: "0",
        car: "the car (`CarTelemetry`)",
        gap_z_m: "per magnet: gap h_z (m)",
        gap_z_rate_m_per_s: "per magnet: its rate (m/s)",
        current_a: "per magnet: coil current (A)",
        voltage_v: "per magnet: the voltage that acted over the period (V)",
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_hash_depends_on_the_layout() {
        assert_ne!(LAYOUT_HASH, 0);
        assert_ne!(fnv1a(&[1, 2, 3]), fnv1a(&[1, 2, 4]));
    }

    #[test]
    fn every_field_of_every_message_is_listed_and_the_tables_tile_each_struct() {
        for l in layouts() {
            // The listing is complete when the fields, in order, with only the padding their
            // alignment asks for, add up to the struct: a field left out leaves a hole.
            let pad = |end: usize, align: usize| (align - end % align) % align;
            let mut end = 0;
            for f in &l.fields {
                assert_eq!(f.offset, end + pad(end, f.align), "{}.{}", l.name, f.name);
                end = f.offset + f.size;
            }
            assert_eq!(
                l.size,
                end + pad(end, l.align),
                "{}: fields missing at its end",
                l.name
            );
            assert!(l.type_name.starts_with("maglev::"), "{}", l.type_name);
        }
        assert_eq!(
            short("[maglev_shared::messages::MagnetSample; 32]"),
            "[MagnetSample; 32]"
        );
    }
}
