//! Period adherence of the loop at 1, 5, 10 and 20 kHz (`maglev-plant run --no-physics
//! --period-us 1000/200/100/50`): the plant's wake-up lateness, deadline misses and late
//! wake-ups; beside it cyclictest on the same machine, when it is installed.

use crate::bins::{Bins, Child};
use crate::harness::new_hist;
use crate::loop_runs::{self, LoopSpec};
use crate::report::{us, Pcts, Table};
use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use serde::Serialize;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

pub const PERIODS_US: [u64; 4] = [1000, 200, 100, 50];

#[derive(Debug, Default, Clone, Serialize)]
pub struct Rate {
    pub period_us: u64,
    /// The plant's `--waiting` (hybrid: its default; sleep: like cyclictest).
    pub waiting: &'static str,
    pub cycles: u64,
    pub deadline_misses: u64,
    pub late_wakeups: u64,
    pub misses_excluding_late_wakeups: u64,
    pub overruns: u64,
    pub deadline_us: f64,
    pub wakeup_late: Pcts,
    pub round_trip: Pcts,
    pub cyclictest: Option<Cyclic>,
}

/// cyclictest's figures for one interval (µs, as cyclictest reports them).
#[derive(Debug, Default, Clone, Serialize)]
pub struct Cyclic {
    pub command: String,
    pub samples: u64,
    pub min_us: u64,
    pub avg_us: u64,
    pub max_us: u64,
    /// From its histogram (`-h`), when it printed one.
    pub p50_us: Option<u64>,
    pub p99_us: Option<u64>,
    pub p999_us: Option<u64>,
    pub overflows: u64,
    /// The histogram: (latency µs, wake-ups).
    #[serde(skip)]
    pub histogram: Vec<(u64, u64)>,
}

impl Cyclic {
    /// (wake-ups later than `us`, wake-ups) from the histogram, the overflows counted late.
    pub fn later_than(&self, us: u64) -> (u64, u64) {
        let total: u64 = self.histogram.iter().map(|b| b.1).sum::<u64>() + self.overflows;
        let late: u64 = self
            .histogram
            .iter()
            .filter(|b| b.0 > us)
            .map(|b| b.1)
            .sum::<u64>()
            + self.overflows;
        (late, total)
    }
}

pub fn find_cyclictest() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("cyclictest"))
        .find(|p| p.is_file())
}

/// Runs `cyclictest -m -a 0 -t 1 -i I -D S -q -h 10000 --laptop` (default scheduler and no
/// `/dev/cpu_dma_latency`, as the plant by default) and parses its summary and histogram.
fn cyclictest(bin: &Path, interval_us: u64, seconds: u64, log: &Path) -> Result<Cyclic> {
    // Like the plant by default: do not hold /dev/cpu_dma_latency at 0 (cyclictest does
    // unless told otherwise).
    run_cyclictest(bin, interval_us, seconds, &["--laptop"], log)
}

/// Runs `cyclictest -m -a 0 -t 1 -i I -D S -q -h 10000 EXTRA…` and parses its summary and
/// histogram.
pub fn run_cyclictest(
    bin: &Path,
    interval_us: u64,
    seconds: u64,
    extra: &[&str],
    log: &Path,
) -> Result<Cyclic> {
    let mut args = vec![
        "-m".to_string(),
        "-a".into(),
        "0".into(),
        "-t".into(),
        "1".into(),
        "-i".into(),
        interval_us.to_string(),
        "-D".into(),
        seconds.to_string(),
        "-q".into(),
        "-h".into(),
        "10000".into(),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    let out = log.with_extension("out");
    let mut cmd = Command::new(bin);
    cmd.args(&args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out)?)
        .stderr(std::fs::File::create(log)?);
    let mut child = Child::spawn(&mut cmd, "cyclictest")?;
    let status = child.wait_or_stop(
        Duration::from_secs(seconds + 30),
        maglev_plant_app::process::STOP_GRACE,
    )?;
    let text = std::fs::read_to_string(&out)?;
    if !status.success() {
        anyhow::bail!(
            "cyclictest failed ({status}): {}",
            std::fs::read_to_string(log).unwrap_or_default().trim()
        );
    }
    let mut c = parse_cyclictest(&text).context("cyclictest printed no summary")?;
    c.command = format!("cyclictest {}", args.join(" "));
    Ok(c)
}

/// Parses `-h` output (`# Min Latencies: 00005`, bins `000012 000345`) or the `T:` summary line.
pub fn parse_cyclictest(text: &str) -> Option<Cyclic> {
    let mut c = Cyclic::default();
    let mut bins: Vec<(u64, u64)> = Vec::new();
    let mut found = false;
    let num = |s: &str| s.split_whitespace().next()?.parse::<u64>().ok();
    for line in text.lines() {
        let l = line.trim();
        if let Some(v) = l.strip_prefix("# Min Latencies:") {
            c.min_us = num(v)?;
            found = true;
        } else if let Some(v) = l.strip_prefix("# Avg Latencies:") {
            c.avg_us = num(v)?;
        } else if let Some(v) = l.strip_prefix("# Max Latencies:") {
            c.max_us = num(v)?;
        } else if let Some(v) = l.strip_prefix("# Total:") {
            c.samples = num(v)?;
        } else if let Some(v) = l.strip_prefix("# Histogram Overflows:") {
            c.overflows = num(v)?;
        } else if l.starts_with("T:") {
            let field = |key: &str| {
                l.split(key)
                    .nth(1)
                    .and_then(|r| r.split_whitespace().next()?.parse::<u64>().ok())
            };
            if !found {
                c.min_us = field("Min:")?;
                c.avg_us = field("Avg:")?;
                c.max_us = field("Max:")?;
                c.samples = field("C:").unwrap_or(0);
                found = true;
            }
        } else if !l.starts_with('#') {
            let mut it = l.split_whitespace();
            if let (Some(a), Some(b), None) = (it.next(), it.next(), it.next()) {
                if let (Ok(a), Ok(b)) = (a.parse::<u64>(), b.parse::<u64>()) {
                    bins.push((a, b));
                }
            }
        }
    }
    if !found {
        return None;
    }
    let total: u64 = bins.iter().map(|b| b.1).sum::<u64>() + c.overflows;
    if total > 0 {
        let q = |p: f64| {
            let want = (p * total as f64).ceil() as u64;
            let mut acc = 0;
            for &(v, n) in &bins {
                acc += n;
                if acc >= want {
                    return Some(v);
                }
            }
            None // in the overflow
        };
        c.p50_us = q(0.5);
        c.p99_us = q(0.99);
        c.p999_us = q(0.999);
        if c.samples == 0 {
            c.samples = total;
        }
    }
    c.histogram = bins;
    Some(c)
}

pub struct Pacing {
    pub rates: Vec<Rate>,
    pub cyclictest: Result<PathBuf, String>,
    pub rounds: usize,
    pub seconds: f64,
}

pub fn measure(
    bins: &Bins,
    rounds: usize,
    seconds: f64,
    cyclic_seconds: u64,
    work: &Path,
) -> Result<Pacing> {
    let mut rates: Vec<Rate> = PERIODS_US
        .iter()
        .map(|&p| (p, "hybrid"))
        .chain(std::iter::once((1000, "sleep")))
        .map(|(period_us, waiting)| Rate {
            period_us,
            waiting,
            ..Rate::default()
        })
        .collect();
    let mut wake: Vec<Histogram<u64>> = rates.iter().map(|_| new_hist()).collect();
    let mut rtt: Vec<Histogram<u64>> = rates.iter().map(|_| new_hist()).collect();
    for r in 0..rounds {
        for (i, rate) in rates.iter_mut().enumerate() {
            eprintln!(
                "  round {}/{rounds}: {} µs period, waiting {} ({seconds:.1} s)",
                r + 1,
                rate.period_us,
                rate.waiting
            );
            let spec = LoopSpec {
                physics: false,
                event: false,
                period_us: rate.period_us,
                waiting: rate.waiting,
                rt: false,
                scope_port: None,
                udp: false,
            };
            let dir = work.join(format!("pacing-{}-{}", rate.period_us, rate.waiting));
            let run = loop_runs::run(bins, &spec, seconds, &dir)?;
            let l = &run.report.loop_;
            rate.cycles += l.cycles;
            rate.deadline_misses += l.deadline_misses;
            rate.late_wakeups += l.late_wakeups;
            rate.misses_excluding_late_wakeups += l.misses_excluding_late_wakeups;
            rate.overruns += l.overruns;
            rate.deadline_us = l.deadline_ns as f64 / 1e3;
            wake[i].add(&run.wakeup_late)?;
            rtt[i].add(&run.round_trip)?;
        }
    }
    for (i, rate) in rates.iter_mut().enumerate() {
        rate.wakeup_late = Pcts::of(&wake[i]);
        rate.round_trip = Pcts::of(&rtt[i]);
    }
    let cyclictest = match find_cyclictest() {
        Some(bin) => {
            for rate in rates.iter_mut().filter(|r| r.waiting == "hybrid") {
                eprintln!("  cyclictest -i {} ({cyclic_seconds} s)", rate.period_us);
                let log = work.join(format!("cyclictest-{}.log", rate.period_us));
                match cyclictest(&bin, rate.period_us, cyclic_seconds, &log) {
                    Ok(c) => rate.cyclictest = Some(c),
                    Err(e) => eprintln!("maglev-bench: {}", maglev_shared::units::error_message(e.as_ref())),
                }
            }
            Ok(bin)
        }
        None => Err("cyclictest is not installed on this machine (not on PATH): no comparison; `apt-get install rt-tests` provides it".to_string()),
    };
    Ok(Pacing {
        rates,
        cyclictest,
        rounds,
        seconds,
    })
}

impl Pacing {
    pub fn table(&self) -> String {
        let mut t = Table::new(&[
            "rate",
            "plant waiting",
            "cycles",
            "misses",
            "in late wake-ups",
            "loop's own",
            "wake-up late p50 µs",
            "p99",
            "p99.9",
            "max",
            "cyclictest avg / p99 / max µs",
        ]);
        for r in &self.rates {
            let w = &r.wakeup_late;
            let cyc = match (&r.cyclictest, &self.cyclictest) {
                (Some(c), _) => format!(
                    "{} / {} / {}",
                    c.avg_us,
                    c.p99_us.map_or("—".into(), |v| v.to_string()),
                    c.max_us
                ),
                (None, Ok(_)) if r.waiting == "hybrid" => "failed".into(),
                (None, Ok(_)) => "(see 1 kHz above)".into(),
                (None, Err(_)) => "not installed".into(),
            };
            t.row(vec![
                format!("{} kHz", 1000 / r.period_us),
                r.waiting.to_string(),
                r.cycles.to_string(),
                format!(
                    "{} ({:.3} %)",
                    r.deadline_misses,
                    100.0 * r.deadline_misses as f64 / r.cycles.max(1) as f64
                ),
                (r.deadline_misses - r.misses_excluding_late_wakeups).to_string(),
                r.misses_excluding_late_wakeups.to_string(),
                us(w.p50),
                us(w.p99),
                us(w.p999),
                us(w.max),
                cyc,
            ]);
        }
        t.render()
    }

    pub fn json(&self) -> Value {
        let mut rates = serde_json::Map::new();
        for r in &self.rates {
            rates.insert(
                format!("{}us", r.period_us),
                serde_json::to_value(r).expect("plain data"),
            );
        }
        json!({
            "rates": rates,
            "rounds": self.rounds,
            "seconds_per_rate_per_round": self.seconds,
            "command": "maglev-plant run --no-physics --period-us P --duration D --quiet --no-timeseries",
            "cyclictest": match &self.cyclictest {
                Ok(p) => json!({"available": true, "path": p.display().to_string()}),
                Err(why) => json!({"available": false, "note": why}),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_cyclictest_histogram_and_summary() {
        let h = "# Histogram\n000000 000000\n000001 000010\n000002 000080\n000050 000009\n000900 000001\n# Total: 000000100\n# Min Latencies: 00001\n# Avg Latencies: 00012\n# Max Latencies: 00900\n# Histogram Overflows: 00000\n";
        let c = parse_cyclictest(h).unwrap();
        assert_eq!((c.min_us, c.avg_us, c.max_us, c.samples), (1, 12, 900, 100));
        assert_eq!(
            (c.p50_us, c.p99_us, c.p999_us),
            (Some(2), Some(50), Some(900))
        );
        let s = "T: 0 ( 1234) P: 0 I:1000 C:   5000 Min:      5 Act:   10 Avg:   72 Max:    3570\n";
        let c = parse_cyclictest(s).unwrap();
        assert_eq!(
            (c.min_us, c.avg_us, c.max_us, c.samples),
            (5, 72, 3570, 5000)
        );
        assert!(parse_cyclictest("nothing").is_none());
        let c = parse_cyclictest(h).unwrap();
        assert_eq!(c.later_than(2), (10, 100));
        assert_eq!(c.later_than(1000).0, 0);
    }
}
