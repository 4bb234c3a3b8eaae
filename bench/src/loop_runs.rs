//! The project's own loop: `maglev-plant run` as a subprocess (it starts and pins
//! `maglev-controller` itself: plant core 0, controller core 1), its `report.json` and its
//! HdrHistogram interval log, whose intervals are merged across interleaved rounds.

use crate::bins::{fresh_out, run_logged_accepting, Bins};
use anyhow::{bail, Context, Result};
use base64::Engine;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::Histogram;
use maglev_plant_app::ending::Ending;
use maglev_shared::report::RunReport;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// A loop variant: `maglev-plant run [--no-physics] [--controller-wait event]`.
#[derive(Debug, Clone, Copy)]
pub struct LoopSpec {
    pub physics: bool,
    pub event: bool,
    pub period_us: u64,
    /// The plant's `--waiting` (`hybrid`, its default, or `sleep`).
    pub waiting: &'static str,
    /// `--rt --dma-latency`: SCHED_FIFO, locked memory, /dev/cpu_dma_latency held at 0.
    pub rt: bool,
    /// `--scope --scope-port P`: the live viewer beside the run.
    pub scope_port: Option<u16>,
    /// `--transport udp`: the controller over UDP on loopback.
    pub udp: bool,
}

/// What one run gave: its report and the merged histograms of its interval log.
pub struct LoopRun {
    pub report: RunReport,
    pub round_trip: Histogram<u64>,
    pub wakeup_late: Histogram<u64>,
}

/// Runs the plant for `duration_s` of wall time (real-time pace) into `dir`.
pub fn run(bins: &Bins, spec: &LoopSpec, duration_s: f64, dir: &Path) -> Result<LoopRun> {
    let log = fresh_out(dir)?;
    let mut cmd = Command::new(&bins.plant);
    cmd.arg("run")
        .args(["--period-us", &spec.period_us.to_string()])
        .args(["--duration", &format!("{duration_s}")])
        .args(["--waiting", spec.waiting])
        .args(["--quiet", "--no-timeseries", "--out"])
        .arg(dir)
        .env("IOX2_LOG_LEVEL", "Error");
    if !spec.physics {
        cmd.arg("--no-physics");
    }
    if spec.event {
        cmd.args(["--controller-wait", "event"]);
    }
    if spec.rt {
        cmd.args(["--rt", "--dma-latency"]);
    }
    if spec.udp {
        cmd.args(["--transport", "udp"]);
    }
    if let Some(port) = spec.scope_port {
        cmd.args(["--scope", "--scope-port", &port.to_string()]);
    }
    // Start-up (model, step budget, controller) plus the run, with a wide margin.
    let timeout = Duration::from_secs_f64(duration_s + 60.0);
    // A verdict (the car touched or left its rail, the solver, the controller lost) is a result:
    // the report is written and says so; the bench counts its misses like any other run's.
    // Only an interruption (130) is not: the bench was asked to stop.
    let verdicts: Vec<i32> = Ending::run_verdicts()
        .filter(|e| !matches!(e, Ending::Interrupted))
        .map(|e| i32::from(e.code()))
        .collect();
    let code = run_logged_accepting(&mut cmd, "maglev-plant run", &log, timeout, &verdicts)?;
    if code != 0 {
        eprintln!(
            "  (that run ended with exit status {code}: {})",
            Ending::ALL
                .iter()
                .find(|e| i32::from(e.code()) == code)
                .map_or("?", |e| e.meaning())
        );
    }
    read(dir)
}

/// Reads `report.json` and `latency.hlog` of a finished run.
pub fn read(dir: &Path) -> Result<LoopRun> {
    let path = dir.join("report.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let report: RunReport = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a run report", path.display()))?;
    let log = std::fs::read(dir.join("latency.hlog"))
        .with_context(|| format!("cannot read {}/latency.hlog", dir.display()))?;
    let round_trip = merge_tag(&log, "round_trip")?;
    let wakeup_late = merge_tag(&log, "wakeup_late")?;
    if round_trip.len() != report.loop_.round_trip_ns.count {
        bail!(
            "{}: the interval log holds {} round trips, report.json {}",
            dir.display(),
            round_trip.len(),
            report.loop_.round_trip_ns.count
        );
    }
    Ok(LoopRun {
        report,
        round_trip,
        wakeup_late,
    })
}

/// The sum of every interval of the log tagged `tag`.
pub fn merge_tag(log: &[u8], tag: &str) -> Result<Histogram<u64>> {
    let mut total = crate::harness::new_hist();
    let mut de = Deserializer::new();
    for entry in IntervalLogIterator::new(log) {
        match entry {
            Ok(LogEntry::Interval(h)) if h.tag().map(|t| t.as_str()) == Some(tag) => {
                let raw = base64::engine::general_purpose::STANDARD
                    .decode(h.encoded_histogram())
                    .context("interval log: bad base64")?;
                let part: Histogram<u64> = de
                    .deserialize(&mut &raw[..])
                    .map_err(|e| anyhow::anyhow!("interval log: {e:?}"))?;
                total
                    .add(&part)
                    .map_err(|e| anyhow::anyhow!("interval log: {e:?}"))?;
            }
            Ok(_) => {}
            Err(e) => bail!("interval log unreadable: {e:?}"),
        }
    }
    Ok(total)
}
