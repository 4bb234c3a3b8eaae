//! `--replay DIR`: a finished run's time history on the same page. timeseries.csv gives the
//! car's columns (docs/OUTPUTS.md: the gap's smallest and largest over the magnets, the mean
//! voltage, a_l, a_v …), report.json the period, the verdict and the fault timeline,
//! misses.csv the periods that missed. The file has no per-magnet columns and no per-period
//! latency legs, so a replay shows one gap envelope (all magnets) and the run's latency
//! percentiles from report.json instead of live ones.

use crate::envelope::{Envelope, Meta, Phase, Point};
use anyhow::{bail, Context, Result};
use maglev_shared::faults::Fault;
use maglev_shared::telemetry::{fault_kind_bit, FLAG_MISSED};
use std::collections::HashSet;
use std::path::Path;

fn column(header: &[&str], name: &str, file: &Path) -> Result<usize> {
    header
        .iter()
        .position(|h| *h == name)
        .with_context(|| format!("{} has no column {name}", file.display()))
}

/// A fault's stretch in simulated time.
struct Span {
    bit: u32,
    from_s: f64,
    to_s: f64,
}

/// Loads a finished run into an envelope.
pub fn load(dir: &Path) -> Result<Envelope> {
    let ts = dir.join("timeseries.csv");
    if !ts.is_file() {
        bail!(
            "--replay {}: no timeseries.csv there (a run's --out directory holds one; runs with \
             --no-timeseries cannot be replayed)",
            dir.display()
        );
    }
    let report: Option<serde_json::Value> = match std::fs::read_to_string(dir.join("report.json")) {
        Ok(t) => Some(serde_json::from_str(&t).context("report.json is not JSON")?),
        Err(_) => None,
    };
    let text =
        std::fs::read_to_string(&ts).with_context(|| format!("cannot read {}", ts.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| column(&header, n, &ts);
    let (c_t, c_gmin, c_gmax, c_v, c_al, c_av) = (
        col("t_s")?,
        col("gap_z_min_m")?,
        col("gap_z_max_m")?,
        col("voltage_mean_v")?,
        col("a_l_m_s2")?,
        col("a_v_m_s2")?,
    );
    let rows: Vec<Vec<f64>> = lines
        .filter(|l| !l.is_empty())
        .map(|l| {
            l.split(',')
                .map(|w| w.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    if rows.is_empty() {
        bail!("{} has no rows", ts.display());
    }
    let period_ns = report
        .as_ref()
        .and_then(|r| r["loop"]["period_ns"].as_u64())
        .or_else(|| {
            let dt = rows.get(1).map(|r| r[c_t] - rows[0][c_t])?;
            (dt > 0.0).then(|| (dt * 1e9).round() as u64)
        })
        .context("the period is unknown: no report.json and a single row")?;
    let dt = period_ns as f64 * 1e-9;
    let spans: Vec<Span> = report
        .as_ref()
        .and_then(|r| r["faults"].as_array().cloned())
        .unwrap_or_default()
        .iter()
        .filter_map(|f| {
            // The injected fault's kind (`kind` is what the plant detected).
            let injected: Fault = f["injected"].as_str()?.parse().ok()?;
            let bit = fault_kind_bit(injected.name())?;
            let from_s = f["injected_at_s"].as_f64()?;
            let to_s = f["recovered_at_s"].as_f64().unwrap_or(f64::INFINITY);
            Some(Span { bit, from_s, to_s })
        })
        .collect();
    let missed = missed_periods(dir)?;
    let mut e = Envelope::new(Meta {
        mode: "replay".into(),
        run_id: report
            .as_ref()
            .and_then(|r| r["run_id"].as_str().map(str::to_string))
            .unwrap_or_default(),
        source: dir.display().to_string(),
        period_ns,
        magnets: 0,
        series: 1,
        gap_z0_m: f64::NAN,
        gap_band_m: f64::NAN,
        landing_gap_m: f64::NAN,
        supply_limit_v: f64::NAN,
    });
    e.set_period(period_ns);
    let mut last = None;
    for r in &rows {
        let t = r[c_t];
        let seq = (t / dt).round() as u64;
        let faults = spans
            .iter()
            .filter(|s| t >= s.from_s && t < s.to_s)
            .fold(0, |b, s| b | s.bit);
        // The row at t = (p + 1)·Δt ends period p (misses.csv's `period`). With
        // --timeseries-every > 1 the misses of periods between rows are not shown.
        let flags = if seq > 0 && missed.contains(&(seq - 1)) {
            FLAG_MISSED
        } else {
            0
        };
        e.take(&Point {
            seq,
            t,
            gap_lo: &[r[c_gmin]],
            gap_hi: &[r[c_gmax]],
            volt_lo: &[r[c_v]],
            volt_hi: &[r[c_v]],
            a_l: r[c_al],
            a_v: r[c_av],
            legs_us: [f64::NAN; 5],
            flags,
            faults,
            scheduled_ns: 0,
        });
        last = Some(r);
    }
    e.close();
    let latest = last.map(|r| {
        let mut m = serde_json::Map::new();
        for (i, h) in header.iter().enumerate() {
            m.insert((*h).to_string(), serde_json::json!(r.get(i).copied()));
        }
        serde_json::Value::Object(m)
    });
    e.latest = latest;
    e.phase = Phase::Ended;
    e.verdict = report
        .as_ref()
        .and_then(|r| r["exit_status"].as_u64())
        .map(|v| v as u32);
    if let Some(r) = &report {
        e.notes.push(format!(
            "replay of {}: {} deadline misses in {} periods; round trip p50 {} µs, p99 {} µs \
             (report.json)",
            dir.display(),
            r["loop"]["deadline_misses"],
            r["loop"]["cycles"],
            us(&r["loop"]["round_trip_ns"]["p50"]),
            us(&r["loop"]["round_trip_ns"]["p99"]),
        ));
    } else {
        e.notes.push(format!(
            "replay of {}: no report.json (an offline run): no verdict, faults or misses",
            dir.display()
        ));
    }
    Ok(e)
}

fn us(v: &serde_json::Value) -> String {
    v.as_f64()
        .map_or_else(|| "?".into(), |ns| format!("{:.1}", ns / 1e3))
}

/// The periods misses.csv lists (none if the file is absent).
fn missed_periods(dir: &Path) -> Result<HashSet<u64>> {
    let p = dir.join("misses.csv");
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Ok(HashSet::new());
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let c = column(&header, "period", &p)?;
    Ok(lines
        .filter_map(|l| l.split(',').nth(c)?.parse::<u64>().ok())
        .collect())
}
