//! Plots of what each fault did to the car: levitation gap and coil voltage around it, drawn
//! from the run's own `timeseries.csv` after the run (nothing of this runs in the loop).

use crate::plot::{Chart, Panel, Series};
use anyhow::{Context, Result};
use maglev_shared::report::FaultRecord;
use std::path::{Path, PathBuf};

/// Seconds shown before a fault and after its recovery (or detection).
const BEFORE_S: f64 = 0.2;
const AFTER_S: f64 = 0.5;

struct Columns {
    t: Vec<f64>,
    gap_min: Vec<f64>,
    gap_max: Vec<f64>,
    voltage: Vec<f64>,
}

fn read_columns(csv: &Path) -> Result<Columns> {
    let text =
        std::fs::read_to_string(csv).with_context(|| format!("cannot read {}", csv.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{} has no column {name}", csv.display()))
    };
    let (it, imin, imax, iv) = (
        col("t_s")?,
        col("gap_z_min_m")?,
        col("gap_z_max_m")?,
        col("voltage_mean_v")?,
    );
    let mut c = Columns {
        t: Vec::new(),
        gap_min: Vec::new(),
        gap_max: Vec::new(),
        voltage: Vec::new(),
    };
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let get = |i: usize| {
            f.get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or(f64::NAN)
        };
        c.t.push(get(it));
        c.gap_min.push(get(imin) * 1e3);
        c.gap_max.push(get(imax) * 1e3);
        c.voltage.push(get(iv));
    }
    Ok(c)
}

/// Writes `fault-<n>-<kind>.svg` in `dir` for every timeline entry; returns the files written.
pub fn write(dir: &Path, faults: &[FaultRecord]) -> Result<Vec<PathBuf>> {
    let csv = dir.join("timeseries.csv");
    if faults.is_empty() || !csv.exists() {
        return Ok(Vec::new());
    }
    let c = read_columns(&csv)?;
    let mut written = Vec::new();
    for (i, f) in faults.iter().enumerate() {
        let Some(start) = f.injected_at_s.or(f.detected_at_s) else {
            continue;
        };
        let end = [f.detected_at_s, f.recovered_at_s]
            .into_iter()
            .flatten()
            .fold(start + 0.1, f64::max);
        let (lo, hi) = (start - BEFORE_S, end + AFTER_S);
        let window = |v: &[f64]| -> Vec<(f64, f64)> {
            c.t.iter()
                .zip(v)
                .filter(|(t, _)| (lo..=hi).contains(*t))
                .map(|(&t, &y)| (t, y))
                .collect()
        };
        let name = f.injected.clone().unwrap_or_else(|| "not injected".into());
        let mut chart = Chart::new(
            format!("{name} → {}: levitation gap and coil voltage", f.kind),
            "simulated time (s)",
        )
        .panel(
            Panel::new("gap h_z (mm)")
                .series(Series::line("smallest gap", window(&c.gap_min)))
                .series(Series::line("largest gap", window(&c.gap_max)))
                .reference(0.0, "gap closed")
                .reference(20.0, "nominal"),
        )
        .panel(
            Panel::new("mean coil voltage (V)")
                .series(Series::line("voltage applied", window(&c.voltage))),
        )
        .x_range(lo, hi)
        .marker(start, format!("{name} injected"));
        if let Some(d) = f.detected_at_s {
            chart = chart.marker(d, format!("detected ({})", f.kind));
        }
        if let Some(r) = f.recovered_at_s {
            chart = chart.marker(r, "recovered");
        }
        let path = dir.join(format!("fault-{}-{}.svg", i + 1, f.kind));
        chart
            .write(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
