//! The step-cost figure (`maglev_plant::plot`) and the linearity check behind it.

use crate::step_cost::StepCost;
use maglev_plant_app::plot::{Chart, Panel, Series};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Least-squares `mean = a + b · modes·spans` for one K.
#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    pub intercept_ns: f64,
    pub ns_per_mode_span: f64,
    pub r2: f64,
    /// Largest |measured − fitted| / measured over the K's cases.
    pub max_rel_dev: f64,
    pub cases: usize,
}

pub fn fits(results: &[StepCost]) -> BTreeMap<usize, Fit> {
    let mut by_k: BTreeMap<usize, Vec<(f64, f64)>> = BTreeMap::new();
    for r in results {
        by_k.entry(r.case.magnets)
            .or_default()
            .push(((r.case.modes * r.case.spans) as f64, r.mean_ns));
    }
    by_k.into_iter()
        .filter(|(_, pts)| pts.len() >= 3)
        .map(|(k, pts)| {
            let n = pts.len() as f64;
            let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
            let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
            let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
            let b = sxy / sxx.max(1e-30);
            let a = my - b * mx;
            let ss_res: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
            let ss_tot: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
            let max_rel_dev = pts
                .iter()
                .map(|p| (p.1 - a - b * p.0).abs() / p.1)
                .fold(0.0, f64::max);
            (
                k,
                Fit {
                    intercept_ns: a,
                    ns_per_mode_span: b,
                    r2: 1.0 - ss_res / ss_tot.max(1e-30),
                    max_rel_dev,
                    cases: pts.len(),
                },
            )
        })
        .collect()
}

/// Mean step cost against modes × spans, one series per K, the 20 µs target as a reference.
pub fn step_cost_svg(results: &[StepCost], path: &Path) -> std::io::Result<()> {
    let mut by_k: BTreeMap<usize, Vec<(f64, f64)>> = BTreeMap::new();
    for r in results {
        by_k.entry(r.case.magnets)
            .or_default()
            .push(((r.case.modes * r.case.spans) as f64, r.mean_ns / 1e3));
    }
    let mut panel = Panel::new("mean plant step [µs]");
    for (k, mut pts) in by_k {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        panel = panel.series(Series::with_markers(format!("K = {k} magnets"), pts));
    }
    panel = panel.reference(20.0, "20 µs target (MG-2, 80 spans, 20 modes)");
    Chart::new(
        "Plant step cost vs model size (maglev-bench step)",
        "modes per span × spans",
    )
    .panel(panel)
    .write(path)
}
