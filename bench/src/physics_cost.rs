//! What the physics costs a 10 kHz loop: `maglev-plant run --period-us 100 --rt --dma-latency`
//! with the physics stepped and not (`--no-physics`), interleaved round by round, their deadline
//! misses compared (`ratios.misses_10khz_physics_on_vs_off`) and each variant's misses by cause;
//! interleaved with them, when it is installed, cyclictest at the same interval under
//! SCHED_FIFO 80 with /dev/cpu_dma_latency held at 0: the fraction of its wake-ups later than a
//! period, the machine's own floor (`ratios.misses_10khz_vs_cyclictest`: the loop's misses with
//! physics per period over it).

use crate::bins::Bins;
use crate::loop_runs::{self, LoopSpec};
use crate::pacing::{find_cyclictest, run_cyclictest, Cyclic};
use crate::report::Table;
use anyhow::Result;
use maglev_shared::telemetry::MissCause;
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

pub const PERIOD_US: u64 = 100;

/// One variant's totals over the rounds.
#[derive(Debug, Default, Clone, Serialize)]
pub struct Side {
    pub cycles: u64,
    pub deadline_misses: u64,
    pub late_wakeups: u64,
    pub overruns: u64,
    /// Misses per round, in order.
    pub misses_per_round: Vec<u64>,
    /// Whether the plant got SCHED_FIFO (and /dev/cpu_dma_latency) in every round.
    pub sched_fifo: bool,
    pub cpu_dma_latency: bool,
    /// The plant's per-period work at this rate, p50 / p99 (ns), from its reports.
    pub plant_step_p50_ns: u64,
    pub plant_step_p99_ns: u64,
    /// Every miss by its cause (`report.json → loop.misses_by_cause`), summed over the rounds.
    pub misses_by_cause: BTreeMap<String, u64>,
    /// What publishing the telemetry cost the loop per period, p50 / p99 (ns), the largest of
    /// the rounds' figures.
    pub telemetry_publish_p50_ns: u64,
    pub telemetry_publish_p99_ns: u64,
}

impl Side {
    fn miss_fraction(&self) -> f64 {
        self.deadline_misses as f64 / self.cycles.max(1) as f64
    }
}

/// cyclictest's rounds, summed.
#[derive(Debug, Default, Clone, Serialize)]
pub struct CyclicRounds {
    pub command: String,
    pub wakeups: u64,
    /// Wake-ups later than a period.
    pub late: u64,
    pub max_us: u64,
    pub late_per_round: Vec<u64>,
}

impl CyclicRounds {
    fn add(&mut self, c: &Cyclic) {
        let (late, total) = c.later_than(PERIOD_US);
        self.command.clone_from(&c.command);
        self.wakeups += total;
        self.late += late;
        self.max_us = self.max_us.max(c.max_us);
        self.late_per_round.push(late);
    }

    pub fn late_fraction(&self) -> Option<f64> {
        (self.wakeups > 0).then(|| self.late as f64 / self.wakeups as f64)
    }
}

pub struct PhysicsCost {
    pub on: Side,
    pub off: Side,
    /// Physics on with the live viewer beside the run (`--scope`) and a headless browser on
    /// its page, interleaved with the others.
    pub scope: Side,
    /// The browser that watched the page, or why there was none.
    pub browser: Result<&'static str, String>,
    pub cyclictest: Result<CyclicRounds, String>,
    pub rounds: usize,
    pub seconds: f64,
}

/// The variants of a round, in order: name, physics, viewer.
const VARIANTS: [(&str, bool, bool); 3] = [
    ("on", true, false),
    ("off", false, false),
    ("on + viewer", true, true),
];

pub fn measure(bins: &Bins, rounds: usize, seconds: f64, work: &Path) -> Result<PhysicsCost> {
    let mut sides = [Side::default(), Side::default(), Side::default()].map(|mut s| {
        (s.sched_fifo, s.cpu_dma_latency) = (true, true);
        s
    });
    let cyclic_bin = find_cyclictest().ok_or_else(|| {
        "cyclictest is not installed (not on PATH): `apt-get install rt-tests` provides it"
            .to_string()
    });
    let mut cyclictest = cyclic_bin.clone().map(|_| CyclicRounds::default());
    let browser_bin = crate::browser::find();
    let mut browser = browser_bin.ok_or_else(|| {
        "no browser: chromium is not installed (`apt-get install chromium`), the viewer ran alone"
            .to_string()
    });
    for r in 0..rounds {
        for ((name, physics, scope), side) in VARIANTS.into_iter().zip(sides.iter_mut()) {
            eprintln!(
                "  round {}/{rounds}: 10 kHz --rt, {name} ({seconds:.1} s)",
                r + 1
            );
            let scope_port = if scope {
                Some(crate::browser::free_port()?)
            } else {
                None
            };
            let spec = LoopSpec {
                physics,
                event: false,
                period_us: PERIOD_US,
                waiting: "hybrid",
                rt: true,
                scope_port,
                udp: false,
            };
            let dir = work.join(format!("physics-{}", name.replace(' ', "-")));
            let watching = match (scope_port, browser_bin) {
                (Some(port), Some(bin)) => Some(crate::browser::Browser::open_when_up(
                    bin,
                    port,
                    work.join("browser-profile"),
                )),
                _ => None,
            };
            let run = loop_runs::run(bins, &spec, seconds, &dir)?;
            if let Some(b) = watching {
                if !b.opened() {
                    browser = Err("the browser never reached the viewer's page".into());
                }
            }
            let (l, rt) = (&run.report.loop_, &run.report.processes.plant_rt);
            side.cycles += l.cycles;
            side.deadline_misses += l.deadline_misses;
            side.late_wakeups += l.late_wakeups;
            side.overruns += l.overruns;
            side.misses_per_round.push(l.deadline_misses);
            side.sched_fifo &= rt.sched_fifo;
            side.cpu_dma_latency &= rt.cpu_dma_latency;
            side.plant_step_p50_ns = side.plant_step_p50_ns.max(l.plant_step_ns.p50);
            side.plant_step_p99_ns = side.plant_step_p99_ns.max(l.plant_step_ns.p99);
            for (cause, n) in &l.misses_by_cause {
                *side.misses_by_cause.entry(cause.clone()).or_default() += n;
            }
            side.telemetry_publish_p50_ns = side
                .telemetry_publish_p50_ns
                .max(l.telemetry_publish_ns.p50);
            side.telemetry_publish_p99_ns = side
                .telemetry_publish_p99_ns
                .max(l.telemetry_publish_ns.p99);
        }
        // The machine's own floor, in the same round: SCHED_FIFO 80 and the CPU kept out of deep
        // idle, as the loop has them.
        if let (Ok(bin), Ok(sum)) = (&cyclic_bin, cyclictest.as_mut()) {
            let secs = seconds.ceil().max(1.0) as u64;
            eprintln!(
                "  round {}/{rounds}: cyclictest -i {PERIOD_US} -p 80 ({secs} s)",
                r + 1
            );
            let log = work.join("cyclictest-physics.log");
            match run_cyclictest(bin, PERIOD_US, secs, &["-p", "80"], &log) {
                Ok(c) => sum.add(&c),
                Err(e) => cyclictest = Err(format!("{e:#}")),
            }
        }
    }
    let [on, off, scope] = sides;
    Ok(PhysicsCost {
        on,
        off,
        scope,
        browser,
        cyclictest,
        rounds,
        seconds,
    })
}

impl PhysicsCost {
    /// Misses per period with physics over misses per period without; 1 when neither missed,
    /// infinite when only the physics did.
    pub fn ratio(&self) -> f64 {
        match (self.on.miss_fraction(), self.off.miss_fraction()) {
            (on, off) if off > 0.0 => on / off,
            (on, _) if on > 0.0 => f64::INFINITY,
            _ => 1.0,
        }
    }

    /// Misses per period with the viewer and its browser over misses without (physics on in
    /// both); 1 when neither missed, infinite when only the viewed runs did.
    pub fn scope_ratio(&self) -> f64 {
        match (self.scope.miss_fraction(), self.on.miss_fraction()) {
            (with, without) if without > 0.0 => with / without,
            (with, _) if with > 0.0 => f64::INFINITY,
            _ => 1.0,
        }
    }

    pub fn cyclictest_late_fraction(&self) -> Option<f64> {
        self.cyclictest
            .as_ref()
            .ok()
            .and_then(CyclicRounds::late_fraction)
    }

    /// The loop's misses (physics on) per period over cyclictest's wake-ups later than a period
    /// per wake-up, when cyclictest ran (infinite when only the loop missed).
    pub fn vs_cyclictest(&self) -> Option<f64> {
        let c = self.cyclictest_late_fraction()?;
        let l = self.on.miss_fraction();
        Some(match (l, c) {
            (l, c) if c > 0.0 => l / c,
            (l, _) if l > 0.0 => f64::INFINITY,
            _ => 1.0,
        })
    }

    /// Misses by cause, a row per variant.
    pub fn cause_table(&self) -> String {
        cause_table(&[
            ("on", &self.on.misses_by_cause),
            ("off", &self.off.misses_by_cause),
            ("on + viewer", &self.scope.misses_by_cause),
        ])
    }

    pub fn table(&self) -> String {
        let mut t = Table::new(&[
            "physics",
            "cycles",
            "deadline misses",
            "per round",
            "late wake-ups",
            "overruns",
            "plant step p50 / p99 µs",
            "telemetry p50 / p99 µs",
            "SCHED_FIFO / dma",
        ]);
        for (name, s) in [
            ("on", &self.on),
            ("off", &self.off),
            ("on + viewer", &self.scope),
        ] {
            t.row(vec![
                name.into(),
                s.cycles.to_string(),
                format!("{} ({:.3} %)", s.deadline_misses, 100.0 * s.miss_fraction()),
                s.misses_per_round
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
                s.late_wakeups.to_string(),
                s.overruns.to_string(),
                format!(
                    "{:.1} / {:.1}",
                    s.plant_step_p50_ns as f64 / 1e3,
                    s.plant_step_p99_ns as f64 / 1e3
                ),
                format!(
                    "{:.2} / {:.2}",
                    s.telemetry_publish_p50_ns as f64 / 1e3,
                    s.telemetry_publish_p99_ns as f64 / 1e3
                ),
                format!("{} / {}", s.sched_fifo, s.cpu_dma_latency),
            ]);
        }
        let cyc = match (&self.cyclictest, self.cyclictest_late_fraction()) {
            (Ok(c), Some(f)) => format!(
                "cyclictest at {PERIOD_US} µs (SCHED_FIFO 80, /dev/cpu_dma_latency 0), a round of its own in every round: {:.3} % of {} wake-ups later than a period (per round {}; max {} µs); the loop's misses (physics on) per period over that: {:.2}×.",
                100.0 * f,
                c.wakeups,
                c.late_per_round
                    .iter()
                    .map(u64::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
                c.max_us,
                self.vs_cyclictest().unwrap_or(f64::NAN)
            ),
            (Ok(_), None) => "cyclictest printed no histogram.".into(),
            (Err(why), _) => why.clone(),
        };
        let viewer = match &self.browser {
            Ok(b) => format!("with the viewer (`--scope`) and headless {b} on its page"),
            Err(why) => format!("with the viewer (`--scope`) alone ({why})"),
        };
        format!(
            "{}\nMisses with physics / without (per period): {:.2}×; {viewer} / without: {:.2}×. {cyc}\n\nEvery miss by its cause (report.json → loop.misses_by_cause; docs/OUTPUTS.md):\n\n{}",
            t.render(),
            self.ratio(),
            self.scope_ratio(),
            self.cause_table()
        )
    }

    pub fn json(&self) -> Value {
        json!({
            "period_us": PERIOD_US,
            "rounds": self.rounds,
            "seconds_per_variant_per_round": self.seconds,
            "command": "maglev-plant run --period-us 100 --rt --dma-latency [--no-physics | --scope --scope-port P] --duration D --quiet --no-timeseries",
            "physics_on": self.on,
            "physics_off": self.off,
            "physics_on_viewer": self.scope,
            "viewer_browser": match &self.browser {
                Ok(b) => json!({"available": true, "browser": b}),
                Err(why) => json!({"available": false, "note": why}),
            },
            "cyclictest": match &self.cyclictest {
                Ok(c) => json!({
                    "available": true,
                    "command": c.command,
                    "samples": c.wakeups,
                    "later_than_period": c.late,
                    "later_than_period_per_round": c.late_per_round,
                    "max_us": c.max_us,
                    "later_than_period_fraction": self.cyclictest_late_fraction(),
                }),
                Err(why) => json!({"available": false, "note": why}),
            },
        })
    }
}

/// A table of misses by cause: a row per variant, a column per cause (and the sum, which is
/// every miss: each is attributed once).
pub fn cause_table(rows: &[(&str, &BTreeMap<String, u64>)]) -> String {
    let mut head = vec!["variant".to_string()];
    head.extend(MissCause::ALL.iter().map(|c| c.name().to_string()));
    head.push("all".into());
    let head: Vec<&str> = head.iter().map(String::as_str).collect();
    let mut t = Table::new(&head);
    for (name, by) in rows {
        let mut r = vec![name.to_string()];
        r.extend(
            MissCause::ALL
                .iter()
                .map(|c| by.get(c.name()).copied().unwrap_or(0).to_string()),
        );
        r.push(by.values().sum::<u64>().to_string());
        t.row(r);
    }
    t.render()
}
