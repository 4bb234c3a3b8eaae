//! What `margins` writes: margins.json, margins.svg (the envelope: the gap's extremes against
//! each dimension, as a fraction of its margin) and the table on the terminal.

use super::dimension::Dimension;
use super::realtime::Confirmation;
use super::search::{Band, Probe, Search};
use super::Plan;
use crate::output::markdown::Table;
use crate::plot::{Chart, Panel, Series};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// Everything found for one dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DimensionResult {
    pub dimension: Dimension,
    /// From the linearised sampled loop, where theory has a prediction.
    pub predicted: Option<f64>,
    pub search: Search,
    /// The runs at 0.8× and 1.25× the margin (none without a margin, or with --no-realtime).
    pub realtime: Vec<Confirmation>,
}

impl DimensionResult {
    /// The real-time run at `factor` of the margin, if made.
    fn at(&self, factor: f64) -> Option<&Confirmation> {
        self.realtime.iter().find(|c| c.factor == factor)
    }

    pub fn survived_at(&self) -> Option<f64> {
        self.at(super::SURVIVE_FACTOR)
            .filter(|c| c.probe.survived)
            .map(|c| c.probe.value)
    }

    pub fn failed_at(&self) -> Option<f64> {
        self.at(super::FAIL_FACTOR)
            .filter(|c| !c.probe.survived)
            .map(|c| c.probe.value)
    }

    /// Both real-time runs made and as the margin says; `None` if they were not made.
    pub fn agrees(&self) -> Option<bool> {
        let (s, f) = (
            self.at(super::SURVIVE_FACTOR)?,
            self.at(super::FAIL_FACTOR)?,
        );
        Some(s.probe.survived && !f.probe.survived)
    }

    fn json(&self) -> Value {
        json!({
            "predicted": self.predicted,
            "virtual": self.search.threshold(),
            "virtual_survived": self.search.survived,
            "virtual_failed": self.search.failed,
            "realtime_survived_at": self.survived_at(),
            "realtime_failed_at": self.failed_at(),
            "realtime_agrees": self.agrees(),
            "realtime": self.realtime,
            "probes": self.search.probes,
        })
    }
}

/// margins.json.
pub fn json(plan: &Plan, results: &[DimensionResult]) -> Value {
    let mut margins = Map::new();
    for r in results {
        let mut m = r.json();
        match r.dimension {
            // Which jitter: each reply's delay drawn at random, or the worst pattern theory
            // finds, which every run of the dimension used (1 = a delay of J, 0 = none).
            Dimension::Jitter => m["case"] = json!("random"),
            Dimension::JitterWorst => {
                m["case"] = json!("worst");
                m["pattern"] = json!(plan.jitter_pattern);
            }
            _ => {}
        }
        margins.insert(r.dimension.key().into(), m);
    }
    json!({
        "model": plan.scenario.model.name(),
        "vehicle": plan.scenario.vehicle.name(),
        "scenario": plan.scenario,
        "criterion": {
            "gap0_m": plan.band.gap0_m,
            "band_m": plan.band.band_m,
            "rule": "a run fails if a magnet touches or a gap leaves gap0 ± band; no backup law (the last command is held)",
        },
        "tolerance": plan.tolerance,
        "quick": plan.quick,
        "controller": plan.controller,
        "margins": margins,
    })
}

/// The results a margins.json holds (what a reader of the file sees; for the docs' tables).
pub fn from_json(margins: &Value) -> Result<Vec<DimensionResult>> {
    let map = margins["margins"]
        .as_object()
        .context("margins.json has no object `margins`")?;
    let mut out = Vec::new();
    for d in Dimension::ALL {
        let Some(m) = map.get(d.key()) else {
            continue;
        };
        let search = Search {
            survived: m["virtual_survived"]
                .as_f64()
                .context("no virtual_survived")?,
            failed: m["virtual_failed"].as_f64(),
            probes: serde_json::from_value(m["probes"].clone())?,
        };
        out.push(DimensionResult {
            dimension: d,
            predicted: m["predicted"].as_f64(),
            search,
            realtime: serde_json::from_value(m["realtime"].clone())?,
        });
    }
    Ok(out)
}

/// One table of several margins.json files side by side: a column per file (`label`), a row
/// per dimension; each cell the virtual margin, with † where the real-time runs disagree.
pub fn side_by_side(files: &[(&str, &Value)]) -> Result<String> {
    let results: Vec<Vec<DimensionResult>> = files
        .iter()
        .map(|(_, v)| from_json(v))
        .collect::<Result<_>>()?;
    let mut head = vec!["dimension"];
    head.extend(files.iter().map(|(l, _)| *l));
    let mut t = Table::new(&head);
    for d in Dimension::ALL {
        // A dimension no file measured has no row.
        if !results.iter().any(|r| r.iter().any(|x| x.dimension == d)) {
            continue;
        }
        let mut row = vec![d.key().to_string()];
        for r in &results {
            row.push(match r.iter().find(|x| x.dimension == d) {
                None => "–".into(),
                Some(x) => {
                    let v = match x.search.threshold() {
                        Some(m) => d.show(m),
                        None => format!("> {}", d.show(x.search.survived)),
                    };
                    let p = x
                        .predicted
                        .map_or(String::new(), |p| format!(" ({})", d.show(p)));
                    let mark = if x.agrees() == Some(false) {
                        " †"
                    } else {
                        ""
                    };
                    format!("{v}{p}{mark}")
                }
            });
        }
        t.row(row);
    }
    Ok(t.render())
}

fn show(d: Dimension, x: Option<f64>) -> String {
    x.map_or("–".into(), |x| d.show(x))
}

/// The terminal's table.
pub fn table(results: &[DimensionResult]) -> String {
    let mut t = Table::new(&[
        "dimension",
        "predicted",
        "virtual",
        "real time, 0.8×",
        "real time, 1.25×",
        "agrees",
    ]);
    for r in results {
        let d = r.dimension;
        let real = |f: f64| {
            r.at(f).map_or("–".into(), |c| {
                // Attempts the machine disturbed (the plant stalled) are counted, not hidden.
                let retried = match c.discarded.len() {
                    0 => String::new(),
                    n => format!(" (attempt {}: {n} stalled by the machine)", n + 1),
                };
                format!(
                    "{} {}{retried}",
                    d.show(c.probe.value),
                    if c.probe.survived {
                        "survived"
                    } else {
                        "failed"
                    }
                )
            })
        };
        let virtual_ = match r.search.threshold() {
            Some(x) => d.show(x),
            None => format!("> {}", d.show(r.search.survived)),
        };
        t.row(vec![
            d.key().into(),
            show(d, r.predicted),
            virtual_,
            real(super::SURVIVE_FACTOR),
            real(super::FAIL_FACTOR),
            r.agrees()
                .map_or("–".into(), |a| if a { "yes" } else { "**no**" }.into()),
        ]);
    }
    t.render()
}

/// margins.svg: every run's gap extremes against its value as a fraction of the margin (a
/// failed run's gap clipped to the plot: from the magnet at the rail to twice the nominal gap).
pub fn envelope(path: &Path, band: &Band, results: &[DimensionResult]) -> Result<()> {
    let (floor, ceiling) = (-1.0, 2e3 * band.gap0_m + 1.0);
    let mm = |m: f64| (m * 1e3).clamp(floor, ceiling);
    let (mut low, mut high) = (
        Panel::new("smallest gap (mm)"),
        Panel::new("largest gap (mm)"),
    );
    for r in results {
        let Some(m) = r.search.threshold() else {
            continue;
        };
        let mut probes: Vec<_> = r.search.probes.iter().collect();
        probes.sort_by(|a, b| a.value.total_cmp(&b.value));
        let key = r.dimension.key();
        low = low.series(Series::with_markers(
            key,
            probes.iter().map(|p| (p.value / m, mm(p.gap_min_m))),
        ));
        high = high.series(Series::with_markers(
            key,
            probes.iter().map(|p| (p.value / m, mm(p.gap_max_m))),
        ));
    }
    let real: Vec<&Confirmation> = results.iter().flat_map(|r| &r.realtime).collect();
    if !real.is_empty() {
        // Points, not a line (a NaN between two points breaks it): one per run.
        let points = |gap: fn(&Probe) -> f64| -> Vec<(f64, f64)> {
            real.iter()
                .flat_map(|c| [(c.factor, mm(gap(&c.probe))), (f64::NAN, f64::NAN)])
                .collect()
        };
        low = low.series(Series::with_markers(
            "real-time runs",
            points(|p| p.gap_min_m),
        ));
        high = high.series(Series::with_markers(
            "real-time runs",
            points(|p| p.gap_max_m),
        ));
    }
    let (lo, hi) = (mm(band.gap0_m - band.band_m), mm(band.gap0_m + band.band_m));
    Chart::new(
        "Timing margins: the gap's extremes against each dimension",
        "value / its margin (virtual time)",
    )
    .panel(
        low.reference(lo, "band")
            .reference(0.0, "contact")
            .y_range(floor, mm(band.gap0_m)),
    )
    .panel(high.reference(hi, "band").y_range(mm(band.gap0_m), ceiling))
    .marker(1.0, "margin")
    .x_range(0.0, 2.0)
    .write(path)
    .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes margins.json and margins.svg into `out`; returns their paths.
pub fn write(out: &Path, plan: &Plan, results: &[DimensionResult]) -> Result<Vec<PathBuf>> {
    let json_path = out.join("margins.json");
    let text = serde_json::to_string_pretty(&json(plan, results))? + "\n";
    std::fs::write(&json_path, &text)
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    let svg = out.join("margins.svg");
    envelope(&svg, &plan.band, results)?;
    // The table from the file, as a reader of margins.json would make it.
    let md = out.join("margins.md");
    let table = table(&from_json(&serde_json::from_str(&text)?)?);
    std::fs::write(&md, table).with_context(|| format!("cannot write {}", md.display()))?;
    Ok(vec![json_path, svg, md])
}
