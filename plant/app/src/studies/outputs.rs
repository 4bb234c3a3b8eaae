//! The studies' files: CSV tables of every crossing (a row per crossing, every model) and the
//! paper's figures, one set per model (the paper's under its names, the EMS's with `_ems`).

use super::jobs::{Excitation, Point};
use super::study_model::StudyModel;
use super::tasks::History;
use crate::output::csv::write_csv;
use crate::plot::{Chart, Panel, Series};
use anyhow::Result;
use maglev_shared::params::{CarKind, ModelKind};
use std::path::{Path, PathBuf};

/// `""` for the paper's files, `"_ems"` for the EMS's, `"_ems-modules"` for the module car's.
pub fn suffix(model: StudyModel) -> &'static str {
    match (model.model, model.car) {
        (ModelKind::Paper, _) => "",
        (ModelKind::Ems, CarKind::Rigid) => "_ems",
        (ModelKind::Ems, CarKind::Modules) => "_ems-modules",
    }
}

/// " (EMS)" in a figure's title for the EMS, nothing for the paper's.
fn title_note(model: StudyModel) -> &'static str {
    match (model.model, model.car) {
        (ModelKind::Paper, _) => "",
        (ModelKind::Ems, CarKind::Rigid) => " (EMS)",
        (ModelKind::Ems, CarKind::Modules) => " (EMS, module car)",
    }
}

pub fn write_histories(dir: &Path, model: StudyModel, hist: &[History]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let (sfx, note) = (suffix(model), title_note(model));
    for (h, name) in hist.iter().zip(["mg1", "mg2"]) {
        let p = dir.join(format!("histories{sfx}_{name}.csv"));
        write_csv(
            &p,
            "t_s,car_a_v_m_s2,car_a_l_m_s2,girder1_az_mid_m_s2,girder1_ay_mid_m_s2",
            (0..h.t.len()).map(|i| {
                format!(
                    "{},{:e},{:e},{:e},{:e}",
                    h.t[i], h.car_av[i], h.car_al[i], h.girder_az[i], h.girder_ay[i]
                )
            }),
        )?;
        files.push(p);
    }
    let pts = |h: &History, v: &[f64]| -> Vec<(f64, f64)> {
        h.t.iter().copied().zip(v.iter().copied()).collect()
    };
    let fig6 = Chart::new(
        format!("Fig. 6 — midpoint acceleration of the car at 100 km/h{note}"),
        "time (s)",
    )
    .panel(
        Panel::new("vertical (m/s²)")
            .series(Series::line("MG-1", pts(&hist[0], &hist[0].car_av)))
            .series(Series::line("MG-2", pts(&hist[1], &hist[1].car_av))),
    )
    .panel(
        Panel::new("lateral (m/s²)")
            .series(Series::line("MG-1", pts(&hist[0], &hist[0].car_al)))
            .series(Series::line("MG-2", pts(&hist[1], &hist[1].car_al))),
    );
    let p = dir.join(format!("fig6_car_acceleration{sfx}.svg"));
    fig6.write(&p)?;
    files.push(p);
    let end = |h: &History| h.t.iter().copied().take_while(|&t| t < 3.0).count();
    let first = |h: &History, v: &[f64]| -> Vec<(f64, f64)> {
        h.t.iter()
            .copied()
            .zip(v.iter().copied())
            .take(end(h))
            .collect()
    };
    let fig7 = Chart::new(
        format!("Fig. 7 — midspan acceleration of the first girder at 100 km/h{note}"),
        "time (s)",
    )
    .panel(
        Panel::new("vertical (m/s²)")
            .series(Series::line("MG-1", first(&hist[0], &hist[0].girder_az)))
            .series(Series::line("MG-2", first(&hist[1], &hist[1].girder_az))),
    )
    .panel(
        Panel::new("lateral, total (m/s²)")
            .series(Series::line("MG-1", first(&hist[0], &hist[0].girder_ay)))
            .series(Series::line("MG-2", first(&hist[1], &hist[1].girder_ay))),
    );
    let p = dir.join(format!("fig7_girder_acceleration{sfx}.svg"));
    fig7.write(&p)?;
    files.push(p);
    Ok(files)
}

fn point_row(p: &Point) -> String {
    format!(
        "{},{},{},{},{:?},{},{},{},{:e},{:e},{:e},{:e},{:e},{},{:e},{:e}",
        p.model.name(),
        p.vehicle,
        p.magnets,
        p.speed_kmh,
        p.excitation,
        p.seed,
        p.dt_s,
        p.modes,
        p.a_v_max,
        p.a_l_max,
        p.gap_z_min,
        p.gap_z_max,
        p.saturated_fraction,
        p.contact,
        p.uz1_mid_max,
        p.uy1_mid_max
    )
}

const POINT_HEADER: &str = "model,vehicle,magnets,speed_kmh,excitation,seed,dt_s,modes,a_v_max_m_s2,a_l_max_m_s2,gap_z_min_m,gap_z_max_m,saturated_fraction,contact,uz1_mid_max_m,uy1_mid_max_m";

/// The three tables, every model's crossings in each.
pub fn write_tables(
    dir: &Path,
    speed: &[Point],
    magnets: &[Point],
    sensitivity: &[Point],
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (name, pts) in [
        ("speed_sweep.csv", speed),
        ("magnet_sweep.csv", magnets),
        ("sensitivity.csv", sensitivity),
    ] {
        let p = dir.join(name);
        write_csv(&p, POINT_HEADER, pts.iter().map(point_row))?;
        files.push(p);
    }
    Ok(files)
}

/// Figs. 9–11 of one model from its speed and magnet sweeps.
pub fn write_sweep_figures(
    dir: &Path,
    model: StudyModel,
    speed: &[Point],
    magnets: &[Point],
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let (sfx, note) = (suffix(model), title_note(model));
    let curve = |vehicle: &str, e: Excitation, f: fn(&Point) -> f64| -> Series {
        Series::with_markers(
            format!("{vehicle}, {}", e.label()),
            speed
                .iter()
                .filter(|p| p.vehicle == vehicle && p.excitation == e)
                .map(|p| (p.speed_kmh, f(p))),
        )
    };
    for (file, title, ylabel, f) in [
        (
            "fig9_al_max_vs_speed",
            "Fig. 9 — a_l,max of the car against speed",
            "a_l,max (m/s²)",
            (|p: &Point| p.a_l_max) as fn(&Point) -> f64,
        ),
        (
            "fig10_av_max_vs_speed",
            "Fig. 10 — a_v,max of the car against speed",
            "a_v,max (m/s²)",
            |p: &Point| p.a_v_max,
        ),
    ] {
        let mut panel = Panel::new(ylabel);
        for v in ["MG-1", "MG-2"] {
            for e in Excitation::ALL {
                panel = panel.series(curve(v, e, f));
            }
        }
        let p = dir.join(format!("{file}{sfx}.svg"));
        Chart::new(format!("{title}{note}"), "speed (km/h)")
            .panel(panel)
            .write(&p)?;
        files.push(p);
    }
    let mut panel = Panel::new("a_l,max (m/s²)");
    for e in [Excitation::Uniform, Excitation::Wave100] {
        panel = panel.series(Series::with_markers(
            e.label(),
            magnets
                .iter()
                .filter(|p| p.excitation == e)
                .map(|p| (p.magnets as f64, p.a_l_max)),
        ));
    }
    let p = dir.join(format!("fig11_al_max_vs_magnets{sfx}.svg"));
    Chart::new(
        format!("Fig. 11 — a_l,max against the number of magnets (100 km/h, M0 fixed){note}"),
        "number of magnets K",
    )
    .panel(panel)
    .write(&p)?;
    files.push(p);
    Ok(files)
}
