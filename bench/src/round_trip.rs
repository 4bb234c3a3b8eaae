//! Round trip, side by side: the loop (`maglev-plant run`, physics off and on, busy and event
//! controller) against raw iceoryx2 and UNIX-socket ping-pongs of the same messages, pinned to
//! the same cores, paced at the same rate. Variants are interleaved round by round (the order
//! rotating each round) and each variant's rounds merged, so machine drift hits all alike.

use crate::bins::Bins;
use crate::harness::{new_hist, Counts, Pace};
use crate::loop_runs::{self, LoopSpec};
use crate::raw::{self, PongWait, RawSpec, Transport};
use crate::report::{us, Pcts, Table};
use anyhow::Result;
use hdrhistogram::Histogram;
use maglev_shared::clock::Waiting;
use serde::Serialize;
use serde_json::{json, Value};
use std::path::Path;
use std::time::Duration;

pub const PERIOD_US: u64 = 1000;
/// The plant's default waiting: sleep, then spin the last 200 µs.
pub const WAITING: Waiting = Waiting::Hybrid { spin_ns: 200_000 };

#[derive(Debug, Clone, Copy)]
pub enum Kind {
    Loop(LoopSpec),
    Raw(RawSpec),
}

#[derive(Debug, Clone, Copy)]
pub struct Variant {
    pub name: &'static str,
    pub what: &'static str,
    pub kind: Kind,
    /// Fraction of the round's duration (back-to-back runs need less time for many samples).
    pub share: f64,
}

pub fn variants() -> Vec<Variant> {
    let paced = Pace::Paced {
        period_ns: PERIOD_US * 1000,
        waiting: WAITING,
    };
    let lp = |physics, event, udp| {
        Kind::Loop(LoopSpec {
            physics,
            event,
            period_us: PERIOD_US,
            waiting: "hybrid",
            rt: false,
            scope_port: None,
            udp,
        })
    };
    let rw = |transport, wait, pace| {
        Kind::Raw(RawSpec {
            transport,
            wait,
            pace,
        })
    };
    use PongWait::*;
    use Transport::*;
    vec![
        Variant {
            name: "loop_physics_off",
            what: "loop, physics off, controller busy-polls",
            kind: lp(false, false, false),
            share: 1.0,
        },
        Variant {
            name: "loop_physics_on",
            what: "loop, physics on (MG-2, 80 spans, 20 modes)",
            kind: lp(true, false, false),
            share: 1.0,
        },
        Variant {
            name: "loop_event",
            what: "loop, physics off, controller on wake event",
            kind: lp(false, true, false),
            share: 1.0,
        },
        Variant {
            name: "iox_busy",
            what: "raw iceoryx2, pong busy-polls",
            kind: rw(Iox, Busy, paced),
            share: 1.0,
        },
        Variant {
            name: "iox_event",
            what: "raw iceoryx2, pong on wake event",
            kind: rw(Iox, Event, paced),
            share: 1.0,
        },
        Variant {
            name: "uds_busy",
            what: "UNIX socket, pong non-blocking spin",
            kind: rw(Uds, Busy, paced),
            share: 1.0,
        },
        Variant {
            name: "uds_blocking",
            what: "UNIX socket, pong blocking read",
            kind: rw(Uds, Blocking, paced),
            share: 1.0,
        },
        Variant {
            name: "loop_udp",
            what: "loop over UDP on loopback, physics off, controller busy-polls",
            kind: lp(false, false, true),
            share: 1.0,
        },
        Variant {
            name: "udp_busy",
            what: "raw UDP on loopback (the contract's datagrams), pong non-blocking spin",
            kind: rw(Udp, Busy, paced),
            share: 1.0,
        },
        Variant {
            name: "iox_busy_b2b",
            what: "raw iceoryx2, busy, back to back (unpaced)",
            kind: rw(Iox, Busy, Pace::BackToBack),
            share: 0.5,
        },
        Variant {
            name: "uds_busy_b2b",
            what: "UNIX socket, busy, back to back (unpaced)",
            kind: rw(Uds, Busy, Pace::BackToBack),
            share: 0.5,
        },
    ]
}

/// Counters summed over a loop variant's rounds.
#[derive(Debug, Default, Clone, Serialize)]
pub struct LoopCounts {
    pub cycles: u64,
    pub deadline_misses: u64,
    pub late_wakeups: u64,
    pub misses_excluding_late_wakeups: u64,
    pub late_replies: u64,
    pub overruns: u64,
    /// Every miss by its cause (`report.json → loop.misses_by_cause`).
    pub misses_by_cause: std::collections::BTreeMap<String, u64>,
    /// The plant's per-period work inside the run, its largest p50 and max over the rounds (ns).
    pub plant_step_p50_ns: u64,
    pub plant_step_max_ns: u64,
    /// Steps over 200 µs of wall time, and the loop thread's involuntary context switches
    /// (preemptions), summed over the rounds.
    pub plant_steps_over_200us: u64,
    pub loop_thread_involuntary_switches: u64,
}

pub struct Merged {
    pub variant: Variant,
    pub total: Histogram<u64>,
    pub rounds: Vec<Pcts>,
    pub loop_counts: LoopCounts,
    pub raw_counts: Counts,
    /// Loop variants: the merged plant wake-up lateness.
    pub wakeup: Histogram<u64>,
}

/// (ratio key, numerator variant, denominator variant, percentile).
type RatioDef = (&'static str, &'static str, &'static str, fn(&Pcts) -> u64);

pub struct RoundTrips {
    pub merged: Vec<Merged>,
    pub rounds: usize,
    pub seconds: f64,
}

pub fn measure(bins: &Bins, rounds: usize, seconds: f64, work: &Path) -> Result<RoundTrips> {
    let vs = variants();
    let mut merged: Vec<Merged> = vs
        .iter()
        .map(|&v| Merged {
            variant: v,
            total: new_hist(),
            rounds: Vec::new(),
            loop_counts: LoopCounts::default(),
            raw_counts: Counts::default(),
            wakeup: new_hist(),
        })
        .collect();
    for r in 0..rounds {
        for i in 0..vs.len() {
            let m = &mut merged[(i + r) % vs.len()];
            let secs = seconds * m.variant.share;
            eprintln!(
                "  round {}/{rounds}: {} ({secs:.1} s)",
                r + 1,
                m.variant.name
            );
            match m.variant.kind {
                Kind::Loop(spec) => {
                    let run = loop_runs::run(bins, &spec, secs, &work.join(m.variant.name))?;
                    let l = &run.report.loop_;
                    let c = &mut m.loop_counts;
                    c.cycles += l.cycles;
                    c.deadline_misses += l.deadline_misses;
                    c.late_wakeups += l.late_wakeups;
                    c.misses_excluding_late_wakeups += l.misses_excluding_late_wakeups;
                    c.late_replies += l.late_replies;
                    c.overruns += l.overruns;
                    for (cause, n) in &l.misses_by_cause {
                        *c.misses_by_cause.entry(cause.clone()).or_default() += n;
                    }
                    c.plant_step_p50_ns = c.plant_step_p50_ns.max(l.plant_step_ns.p50);
                    c.plant_step_max_ns = c.plant_step_max_ns.max(l.plant_step_ns.max);
                    c.plant_steps_over_200us += l.plant_steps_over_200us;
                    c.loop_thread_involuntary_switches += l.loop_thread.involuntary_switches;
                    m.rounds.push(Pcts::of(&run.round_trip));
                    m.total.add(&run.round_trip)?;
                    m.wakeup.add(&run.wakeup_late)?;
                }
                Kind::Raw(spec) => {
                    let mut h = new_hist();
                    let c = raw::measure(bins, &spec, Duration::from_secs_f64(secs), &mut h)?;
                    if c.wrong > 0 {
                        anyhow::bail!(
                            "{}: {} replies did not match their samples",
                            m.variant.name,
                            c.wrong
                        );
                    }
                    m.raw_counts.sent += c.sent;
                    m.raw_counts.lost += c.lost;
                    m.rounds.push(Pcts::of(&h));
                    m.total.add(&h)?;
                }
            }
        }
    }
    Ok(RoundTrips {
        merged,
        rounds,
        seconds,
    })
}

impl RoundTrips {
    fn get(&self, name: &str) -> &Merged {
        self.merged
            .iter()
            .find(|m| m.variant.name == name)
            .expect("known variant")
    }

    fn ratio(&self, a: &str, b: &str, q: fn(&Pcts) -> u64) -> f64 {
        let (x, y) = (
            q(&Pcts::of(&self.get(a).total)),
            q(&Pcts::of(&self.get(b).total)),
        );
        x as f64 / y.max(1) as f64
    }

    /// The ratio per round (a's round r over b's round r): its spread shows how much drift was left.
    fn round_ratios(&self, a: &str, b: &str, q: fn(&Pcts) -> u64) -> Vec<f64> {
        self.get(a)
            .rounds
            .iter()
            .zip(&self.get(b).rounds)
            .map(|(x, y)| q(x) as f64 / q(y).max(1) as f64)
            .collect()
    }

    pub fn ratios(&self) -> Vec<(&'static str, f64, Vec<f64>)> {
        let p50: fn(&Pcts) -> u64 = |p| p.p50;
        let p99: fn(&Pcts) -> u64 = |p| p.p99;
        let defs: [RatioDef; 14] = [
            ("loop_vs_raw_p50", "loop_physics_off", "iox_busy", p50),
            ("loop_vs_raw_p99", "loop_physics_off", "iox_busy", p99),
            ("loop_udp_vs_raw_udp_p50", "loop_udp", "udp_busy", p50),
            ("loop_udp_vs_raw_udp_p99", "loop_udp", "udp_busy", p99),
            ("udp_vs_raw_p50", "udp_busy", "iox_busy", p50),
            ("udp_vs_raw_p99", "udp_busy", "iox_busy", p99),
            ("socket_vs_raw_p50", "uds_busy", "iox_busy", p50),
            ("socket_vs_raw_p99", "uds_busy", "iox_busy", p99),
            (
                "loop_physics_on_vs_raw_p50",
                "loop_physics_on",
                "iox_busy",
                p50,
            ),
            (
                "loop_physics_on_vs_raw_p99",
                "loop_physics_on",
                "iox_busy",
                p99,
            ),
            (
                "loop_event_vs_raw_event_p50",
                "loop_event",
                "iox_event",
                p50,
            ),
            (
                "loop_event_vs_raw_event_p99",
                "loop_event",
                "iox_event",
                p99,
            ),
            (
                "socket_blocking_vs_raw_event_p50",
                "uds_blocking",
                "iox_event",
                p50,
            ),
            (
                "socket_blocking_vs_raw_event_p99",
                "uds_blocking",
                "iox_event",
                p99,
            ),
        ];
        defs.iter()
            .map(|&(k, a, b, q)| (k, self.ratio(a, b, q), self.round_ratios(a, b, q)))
            .collect()
    }

    pub fn table(&self) -> String {
        let mut t = Table::new(&[
            "variant (µs)",
            "p50",
            "p90",
            "p99",
            "p99.9",
            "p99.99",
            "max",
            "samples",
            "misses / lost",
        ]);
        for m in &self.merged {
            let p = Pcts::of(&m.total);
            let note = match m.variant.kind {
                Kind::Loop(_) => format!(
                    "{} ({} in late wake-ups)",
                    m.loop_counts.deadline_misses,
                    m.loop_counts.deadline_misses - m.loop_counts.misses_excluding_late_wakeups
                ),
                Kind::Raw(_) => format!("{}", m.raw_counts.lost),
            };
            t.row(vec![
                format!("`{}` {}", m.variant.name, m.variant.what),
                us(p.p50),
                us(p.p90),
                us(p.p99),
                us(p.p999),
                us(p.p9999),
                us(p.max),
                p.count.to_string(),
                note,
            ]);
        }
        t.render()
    }

    /// The loop variants' misses by cause.
    pub fn cause_table(&self) -> String {
        let rows: Vec<(&str, &std::collections::BTreeMap<String, u64>)> = self
            .merged
            .iter()
            .filter(|m| matches!(m.variant.kind, Kind::Loop(_)))
            .map(|m| (m.variant.name, &m.loop_counts.misses_by_cause))
            .collect();
        crate::physics_cost::cause_table(&rows)
    }

    /// The largest per-round ratio of `key` (see [`Self::ratios`]).
    pub fn round_max(&self, key: &str) -> Option<f64> {
        self.ratios()
            .into_iter()
            .find(|(k, ..)| *k == key)
            .map(|(_, _, rs)| rs.into_iter().fold(0.0, f64::max))
    }

    pub fn ratio_table(&self) -> String {
        let mut t = Table::new(&["ratio", "merged", "per round (min – max)"]);
        for (k, v, rs) in self.ratios() {
            let lo = rs.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = rs.iter().cloned().fold(0.0, f64::max);
            t.row(vec![
                format!("`{k}`"),
                format!("{v:.2}"),
                format!("{lo:.2} – {hi:.2}"),
            ]);
        }
        t.render()
    }

    /// (`round_trip` by variant, `ratios`, `round_trip_setup`).
    pub fn json(&self) -> (Value, Value, Value) {
        let mut rt = serde_json::Map::new();
        for m in &self.merged {
            let mut v = serde_json::to_value(Pcts::of(&m.total)).expect("plain data");
            let o = v.as_object_mut().expect("an object");
            o.insert("what".into(), m.variant.what.into());
            o.insert(
                "rounds".into(),
                serde_json::to_value(&m.rounds).expect("plain data"),
            );
            match m.variant.kind {
                Kind::Loop(_) => {
                    o.insert(
                        "loop".into(),
                        serde_json::to_value(&m.loop_counts).expect("plain data"),
                    );
                    o.insert(
                        "wakeup_late".into(),
                        serde_json::to_value(Pcts::of(&m.wakeup)).expect("plain data"),
                    );
                }
                Kind::Raw(_) => {
                    o.insert("sent".into(), m.raw_counts.sent.into());
                    o.insert("lost".into(), m.raw_counts.lost.into());
                }
            }
            rt.insert(m.variant.name.into(), v);
        }
        let mut ratios = serde_json::Map::new();
        for (k, v, rs) in self.ratios() {
            ratios.insert(k.into(), json!(v));
            ratios.insert(format!("{k}_rounds"), json!(rs));
        }
        let setup = json!({
            "rounds": self.rounds,
            "seconds_per_variant_per_round": self.seconds,
            "period_us": PERIOD_US,
            "waiting": "hybrid (sleep, spin the last 200 µs), as the plant's default",
            "cores": {"plant_or_ping": raw::PING_CORE, "controller_or_pong": raw::PONG_CORE},
            "payload_bytes": {"state_sample": std::mem::size_of::<maglev_shared::messages::StateSample>(), "command": std::mem::size_of::<maglev_shared::messages::Command>()},
            "round_trip": "plant/ping send stamp (after the loan, before the payload is written) to the matching reply received",
        });
        (rt.into(), ratios.into(), setup)
    }
}
