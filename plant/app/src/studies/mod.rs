//! `maglev-plant studies`: the paper's numerical investigations (Sec. 7) in one command — the
//! Z-N tuning run, the time histories, the speed sweeps with and without seismic input, the
//! magnet-count sweep — with CSV files, SVG plots, `studies.json` and a verdict on each of the
//! paper's claims computed from the same runs.
//!
//! - [`jobs`]: the crossings of each sweep and their headline results;
//! - [`zn`]: the Ziegler–Nichols tuning runs; [`claims`]: the verdicts;
//! - [`outputs`]: the CSV files and the figures.
//!
//! Runs are independent offline crossings, spread over the machine's cores by
//! [`crate::parallel`].

mod claims;
pub mod jobs;
mod outputs;
mod zn;

use crate::parallel::parallel;
use anyhow::{Context, Result};
use jobs::{base, Group, Point};
use maglev_plant::car::{LATERAL, VERTICAL};
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_shared::scenario::{Scenario, VehicleKind};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::PathBuf;

/// What the command was asked to do.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    pub out: PathBuf,
    pub quick: bool,
    /// Worker threads (default: the machine's cores).
    pub jobs: usize,
    pub progress: bool,
}

/// Histories of the car and the first girder (Figs. 6–7), every `every` steps.
#[derive(Debug, Clone, Default)]
pub(crate) struct History {
    pub t: Vec<f64>,
    pub car_av: Vec<f64>,
    pub car_al: Vec<f64>,
    pub girder_az: Vec<f64>,
    pub girder_ay: Vec<f64>,
}

fn history(vehicle: VehicleKind, duration_s: Option<f64>) -> Result<History> {
    let s = Scenario {
        duration_s,
        ..base(vehicle)
    };
    let mut h = History::default();
    ClosedLoop::new(Model::build(&s)?)?.run(|sim| {
        if sim.step_index().is_multiple_of(5) {
            let car = sim.car();
            let m = sim.guideway().midspan(0);
            h.t.push(sim.time_s());
            h.car_av.push(car.a[VERTICAL]);
            h.car_al.push(car.a[LATERAL]);
            h.girder_az.push(m.az);
            h.girder_ay.push(m.ay);
        }
    });
    Ok(h)
}

/// Everything `studies.json` holds.
#[derive(Debug, Serialize)]
struct StudiesJson {
    quick: bool,
    zn: Vec<zn::ZnResult>,
    speed_sweep: Vec<Point>,
    magnet_sweep: Vec<Point>,
    sensitivity: Vec<Point>,
    claims: Vec<claims::Claim>,
    files: Vec<String>,
}

pub fn run(cfg: &StudyConfig) -> Result<()> {
    std::fs::create_dir_all(&cfg.out)
        .with_context(|| format!("cannot create {}", cfg.out.display()))?;
    let started = std::time::Instant::now();
    let threads = cfg.jobs.max(1);
    let mut files = Vec::new();

    // Z-N tuning (Sec. 7.1, Fig. 5, Table 3).
    let zn_jobs = zn::jobs(cfg.quick);
    let zn_runs = parallel(
        &zn_jobs,
        threads,
        "studies: Z-N tuning",
        cfg.progress,
        zn::run_one,
    )?;
    let zn_results = zn::analyse(&zn_jobs, &zn_runs);
    files.extend(zn::write(&cfg.out, &zn_jobs, &zn_runs, &zn_results)?);

    // Time histories at 100 km/h (Figs. 6–7).
    let hist_duration = if cfg.quick { Some(20.0) } else { None };
    let vehicles = [VehicleKind::Mg1, VehicleKind::Mg2];
    let hist = parallel(
        &vehicles,
        threads,
        "studies: time histories",
        cfg.progress,
        |&v| history(v, hist_duration),
    )?;
    files.extend(outputs::write_histories(&cfg.out, &hist)?);

    // Sweeps.
    let all = jobs::jobs(cfg.quick);
    let points = parallel(
        &all,
        threads,
        "studies: sweeps",
        cfg.progress,
        jobs::Job::run,
    )?;
    let mut speed_sweep = Vec::new();
    let mut magnet_sweep = Vec::new();
    let mut sensitivity = Vec::new();
    for (j, p) in all.iter().zip(points) {
        match j.group {
            Group::Speed => speed_sweep.push(p),
            Group::Magnets => magnet_sweep.push(p),
            Group::Seeds | Group::Dt | Group::Modes => sensitivity.push(p),
        }
    }
    files.extend(outputs::write_sweeps(
        &cfg.out,
        &speed_sweep,
        &magnet_sweep,
        &sensitivity,
    )?);
    let claims = claims::evaluate(&speed_sweep, &magnet_sweep);
    let json = StudiesJson {
        quick: cfg.quick,
        zn: zn_results,
        speed_sweep,
        magnet_sweep,
        sensitivity,
        claims,
        files: files
            .iter()
            .map(|p| {
                p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect(),
    };
    let path = cfg.out.join("studies.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    if cfg.progress || std::io::stderr().is_terminal() {
        eprintln!(
            "studies: {} crossings in {:.0} s; results in {}",
            all.len() + zn_jobs.len() + 2,
            started.elapsed().as_secs_f64(),
            cfg.out.display()
        );
        for c in &json.claims {
            eprintln!(
                "  claim {}: {} — {}",
                c.id,
                if c.holds { "holds" } else { "does not hold" },
                c.claim
            );
        }
    }
    Ok(())
}
