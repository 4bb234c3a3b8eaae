//! The telemetry sample as a ROS 2 message: a `ros2msg` schema and its CDR encoding, for the
//! Foxglove WebSocket channel and the MCAP recording alike.
//!
//! Why CDR with a `ros2msg` schema: it is binary and compact (about 0.9 kB a period with 16
//! magnets, where JSON takes about 3 kB and a float formatter per number — 10 kHz of JSON would
//! cost the viewer more than the loop's whole period budget), and it is read by every tool of
//! the field: Foxglove and Lichtblick (live and from MCAP), PlotJuggler (MCAP, and its
//! Foxglove-bridge client, which accepts `cdr` with `ros2msg` schemas only).
//!
//! One list of fields ([`visit`]) makes both the schema and the bytes, so they cannot drift.
//! The message is flat (no nested types) so that every reader's ros2msg parser takes it.

use maglev_shared::telemetry::{
    Telemetry, FAULT_KINDS, FLAG_CONTACT, FLAG_FOREIGN, FLAG_LATE_REPLY, FLAG_LATE_WAKEUP,
    FLAG_MISSED, FLAG_REJECTED, UNKNOWN_NS,
};

/// The schema's name (the ROS 2 convention `package/msg/Type`).
pub const SCHEMA_NAME: &str = "maglev_msgs/msg/Telemetry";
/// The topic the Foxglove channel and the MCAP recording carry it on.
pub const TOPIC: &str = "/maglev/telemetry";

/// What [`visit`] hands each field to.
pub trait Visitor {
    fn comment(&mut self, text: &str);
    fn u64(&mut self, name: &str, v: u64);
    fn u32(&mut self, name: &str, v: u32);
    fn f64(&mut self, name: &str, v: f64);
    fn bool(&mut self, name: &str, v: bool);
    fn f64s(&mut self, name: &str, v: &[f64]);
    fn strings(&mut self, name: &str, v: &[&str]);
}

fn us(ns: u64) -> f64 {
    if ns == UNKNOWN_NS {
        f64::NAN
    } else {
        ns as f64 / 1e3
    }
}

/// The mean of the first `n` values, summed in order (as the time history computes it).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// Every field of the message, in order.
pub fn visit(t: &Telemetry, v: &mut impl Visitor) {
    let n = (t.magnets as usize).min(t.gap_z_m.len());
    let legs = t.phases.legs();
    let p = &t.phases;
    let c = &t.car;
    let faults: Vec<&str> = FAULT_KINDS
        .iter()
        .enumerate()
        .filter(|(i, _)| t.faults_active & (1 << i) != 0)
        .map(|(_, k)| *k)
        .collect();
    v.comment(
        "maglev-hil telemetry: one sample per period of a real-time run, published by the plant",
    );
    v.comment(
        "after the period's step (docs/PROTOCOL.md, \"Watching a run\"). SI units; NaN: unknown.",
    );
    v.u64("seq", t.seq);
    v.f64("t_sim_s", t.t_sim_s);
    v.comment("0 attaching, 1 running, 2 ended (this is the run's last sample)");
    v.u32("state", t.state);
    v.comment(
        "the exit status the run would end with now (0 flying, 3 contact, 5 controller lost, ...)",
    );
    v.u32("verdict", t.verdict);
    v.comment("FLAG_* bits (docs/PROTOCOL.md) and the main ones as booleans");
    v.u32("flags", t.flags);
    v.bool("missed", t.flags & FLAG_MISSED != 0);
    v.bool("late_wakeup", t.flags & FLAG_LATE_WAKEUP != 0);
    v.bool("late_reply", t.flags & FLAG_LATE_REPLY != 0);
    v.bool("rejected", t.flags & FLAG_REJECTED != 0);
    v.bool("foreign", t.flags & FLAG_FOREIGN != 0);
    v.bool("contact", t.flags & FLAG_CONTACT != 0);
    v.comment(
        "bit i set while a fault of kind faults_kinds[i] is active; the active kinds by name",
    );
    v.u32("faults_active", t.faults_active);
    v.u64("fault_entries_active", t.fault_entries_active);
    v.strings("faults", &faults);
    v.u64("misses_total", t.misses_total);
    v.u64("late_replies_total", t.late_replies_total);
    v.u64("rejected_total", t.rejected_total);
    v.u64("foreign_total", t.foreign_total);
    v.comment("the period's round trip in legs (microseconds)");
    v.f64("wake_late_us", us(legs.wake_late_ns));
    v.f64("plant_to_controller_us", us(legs.plant_to_controller_ns));
    v.f64("compute_us", us(legs.compute_ns));
    v.f64("controller_to_plant_us", us(legs.controller_to_plant_ns));
    v.f64("round_trip_us", us(legs.round_trip_ns));
    v.comment("the period's instants, CLOCK_MONOTONIC ns (0: did not happen)");
    v.u64("scheduled_ns", p.scheduled_ns);
    v.u64("wait_ns", p.wait_ns);
    v.u64("woke_ns", p.woke_ns);
    v.u64("sample_sent_ns", p.sample_sent_ns);
    v.u64("ctrl_received_ns", p.ctrl_received_ns);
    v.u64("ctrl_sent_ns", p.ctrl_sent_ns);
    v.u64("command_seen_ns", p.command_seen_ns);
    v.u64("step_start_ns", p.step_start_ns);
    v.u64("step_done_ns", p.step_done_ns);
    v.comment("the car (timeseries.csv's columns of the same names, docs/OUTPUTS.md)");
    v.f64("x_front_m", c.x_front_m);
    v.f64("a_l_m_s2", c.a_l_m_s2);
    v.f64("a_v_m_s2", c.a_v_m_s2);
    v.f64("u_lc_m", c.lateral_m);
    v.f64("theta_z_rad", c.yaw_rad);
    v.f64("u_vc_m", c.vertical_m);
    v.f64("theta_y_rad", c.pitch_rad);
    v.f64("lateral_force_n", c.lateral_force_n);
    v.f64("yaw_moment_nm", c.yaw_moment_nm);
    let gaps = &t.gap_z_m[..n];
    v.f64(
        "gap_z_min_m",
        gaps.iter().copied().fold(f64::INFINITY, f64::min),
    );
    v.f64(
        "gap_z_max_m",
        gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    v.f64("voltage_mean_v", mean(&t.voltage_v[..n]));
    v.f64("current_mean_a", mean(&t.current_a[..n]));
    v.comment("per magnet, front to back: gap h_z, its rate, coil current, the voltage that acted");
    v.f64s("gap_z_m", gaps);
    v.f64s("gap_z_rate_m_per_s", &t.gap_z_rate_m_per_s[..n]);
    v.f64s("current_a", &t.current_a[..n]);
    v.f64s("voltage_v", &t.voltage_v[..n]);
    v.comment("the run's constants: period, nominal gap, the band it is judged against, landing gap, supply limit");
    v.u64("period_ns", t.period_ns);
    v.f64("gap_z0_m", t.gap_z0_m);
    v.f64("gap_band_m", t.gap_band_m);
    v.f64("landing_gap_m", t.landing_gap_m);
    v.f64("supply_limit_v", t.supply_limit_v);
}

/// The `ros2msg` schema text.
pub fn schema() -> String {
    struct S(String);
    impl S {
        fn line(&mut self, ty: &str, name: &str) {
            self.0.push_str(ty);
            self.0.push(' ');
            self.0.push_str(name);
            self.0.push('\n');
        }
    }
    impl Visitor for S {
        fn comment(&mut self, text: &str) {
            self.0.push_str("# ");
            self.0.push_str(text);
            self.0.push('\n');
        }
        fn u64(&mut self, name: &str, _: u64) {
            self.line("uint64", name)
        }
        fn u32(&mut self, name: &str, _: u32) {
            self.line("uint32", name)
        }
        fn f64(&mut self, name: &str, _: f64) {
            self.line("float64", name)
        }
        fn bool(&mut self, name: &str, _: bool) {
            self.line("bool", name)
        }
        fn f64s(&mut self, name: &str, _: &[f64]) {
            self.line("float64[]", name)
        }
        fn strings(&mut self, name: &str, _: &[&str]) {
            self.line("string[]", name)
        }
    }
    let mut s = S(String::new());
    visit(&Telemetry::default(), &mut s);
    s.0
}

/// CDR (XCDR1, little-endian), the encoding ROS 2 uses: a 4-byte encapsulation header, then
/// each value aligned to its size counted from the end of the header.
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    pub fn new() -> Self {
        let mut buf = Vec::with_capacity(1024);
        buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    fn put_u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn put_u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

impl Visitor for CdrWriter {
    fn comment(&mut self, _: &str) {}
    fn u64(&mut self, _: &str, v: u64) {
        self.put_u64(v)
    }
    fn u32(&mut self, _: &str, v: u32) {
        self.put_u32(v)
    }
    fn f64(&mut self, _: &str, v: f64) {
        self.put_u64(v.to_bits())
    }
    fn bool(&mut self, _: &str, v: bool) {
        self.buf.push(u8::from(v));
    }
    fn f64s(&mut self, _: &str, v: &[f64]) {
        self.put_u32(v.len() as u32);
        for x in v {
            self.put_u64(x.to_bits());
        }
    }
    fn strings(&mut self, _: &str, v: &[&str]) {
        self.put_u32(v.len() as u32);
        for s in v {
            // Length with the terminating NUL, then the bytes and the NUL.
            self.put_u32(s.len() as u32 + 1);
            self.buf.extend_from_slice(s.as_bytes());
            self.buf.push(0);
        }
    }
}

/// One sample in CDR.
pub fn encode(t: &Telemetry) -> Vec<u8> {
    let mut w = CdrWriter::new();
    visit(t, &mut w);
    w.into_bytes()
}

/// The time a sample is stamped with in MCAP and over Foxglove: its simulated time in ns, so
/// that a tool's time axis is the run's `t_s` (timeseries.csv) in live and recorded data alike.
pub fn log_time_ns(t: &Telemetry) -> u64 {
    (t.t_sim_s * 1e9).round().max(0.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_lists_every_encoded_field_once() {
        let s = schema();
        let fields: Vec<&str> = s
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().nth(1).unwrap())
            .collect();
        let mut unique = fields.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), fields.len(), "a field named twice");
        assert!(fields.contains(&"gap_z_m") && fields.contains(&"round_trip_us"));
    }

    #[test]
    fn cdr_aligns_eight_byte_values_after_the_header() {
        let mut w = CdrWriter::new();
        w.bool("b", true);
        w.f64("x", 1.5);
        let b = w.into_bytes();
        assert_eq!(&b[..5], &[0, 1, 0, 0, 1]);
        assert_eq!(b.len(), 4 + 8 + 8, "padded to 8 from the header's end");
        assert_eq!(f64::from_le_bytes(b[12..20].try_into().unwrap()), 1.5);
    }
}
