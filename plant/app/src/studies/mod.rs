//! `maglev-plant studies`: the paper's numerical investigations (Sec. 7) in one command — the
//! Z-N tuning run, the time histories, the speed sweeps with and without seismic input, the
//! magnet-count sweep — for the paper's model, the EMS or both, with CSV files, SVG plots,
//! `studies.json` and a verdict on each of the paper's claims computed from the same runs.
//!
//! - [`tasks`]: every crossing as one deterministic list, and what each gives;
//! - [`jobs`]: the sweeps' crossings; [`zn`]: the Ziegler–Nichols tuning runs;
//! - [`claims`]: the verdicts; [`outputs`]: the CSV files and the figures;
//! - [`report`]: `report.md`, the tables and verdicts rendered from `studies.json`.
//!
//! Tasks are spread over the machine's cores by [`crate::parallel`], or sliced across machines
//! with `--shard I/N` and joined by `maglev-plant merge` ([`crate::shard`]): the merge writes
//! exactly the files an unsharded run writes.

mod claims;
pub mod jobs;
mod outputs;
pub mod report;
pub mod study_model;
pub mod tasks;
mod zn;

use crate::ending::{Ending, Interrupted};
use crate::output::RunDir;
use crate::parallel::{all_done, parallel};
use crate::shard::{self, Shard, ShardFile};
use anyhow::{Context, Result};
use jobs::{Group, Point};
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use study_model::StudyModel;
use tasks::{History, Outcome, Task};

/// What the command was asked to do.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    pub out: PathBuf,
    pub quick: bool,
    pub models: Vec<StudyModel>,
    /// Worker threads (default: the machine's cores).
    pub jobs: usize,
    pub progress: bool,
    pub shard: Option<Shard>,
    /// Replace a studies run already in `out`.
    pub overwrite: bool,
}

/// The settings that decide the task list (what a shard file records).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub models: Vec<StudyModel>,
    pub quick: bool,
}

/// The whole command, its outputs written as a transaction ([`RunDir`]). A stop signal ends it
/// once the crossings under way are done: those done are written to `interrupted.json` (a shard
/// file's shape) and it ends [`Ending::Interrupted`].
pub fn run(cfg: &StudyConfig) -> Result<Ending> {
    let dir = RunDir::create(&cfg.out, cfg.overwrite, "studies")?;
    let out = dir.partial().to_path_buf();
    let plan = Plan {
        models: cfg.models.clone(),
        quick: cfg.quick,
    };
    let all = tasks::tasks(&plan.models, plan.quick);
    let mine: Vec<(usize, &Task)> = all
        .iter()
        .enumerate()
        .filter(|(i, _)| cfg.shard.is_none_or(|s| s.takes(*i)))
        .collect();
    let started = std::time::Instant::now();
    let label = match cfg.shard {
        Some(s) => format!("studies {}/{}", s.index, s.count),
        None => "studies".into(),
    };
    let outcomes = parallel(&mine, cfg.jobs.max(1), &label, cfg.progress, |(_, t)| {
        t.run()
    })?;
    let show = cfg.progress || std::io::stderr().is_terminal();
    if let Err(stop) = Interrupted::check() {
        let results: Vec<(usize, Outcome)> = mine
            .iter()
            .map(|(i, _)| *i)
            .zip(outcomes)
            .filter_map(|(i, o)| o.map(|o| (i, o)))
            .collect();
        let done = results.len();
        let file = ShardFile {
            command: "studies".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            plan,
            fingerprint: shard::fingerprint(&all),
            shard: cfg.shard.map_or([0, 1], |s| [s.index, s.count]),
            tasks: all.len(),
            results,
        };
        let path = out.join(crate::margins::INTERRUPTED);
        std::fs::write(&path, serde_json::to_string(&file)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        let at = dir.commit()?;
        eprintln!(
            "{label}: {stop} after {done} of {} crossings; what was done is in {}",
            mine.len(),
            at.join(crate::margins::INTERRUPTED).display()
        );
        return Ok(Ending::Interrupted);
    }
    let outcomes = all_done(outcomes).context("a crossing was left undone")?;
    if let Some(s) = cfg.shard {
        let file = ShardFile {
            command: "studies".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            plan,
            fingerprint: shard::fingerprint(&all),
            shard: [s.index, s.count],
            tasks: all.len(),
            results: mine.iter().map(|(i, _)| *i).zip(outcomes).collect(),
        };
        let path = out.join(s.file_name());
        std::fs::write(&path, serde_json::to_string(&file)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        dir.commit()?;
        if show {
            eprintln!(
                "{label}: {} of {} tasks in {:.0} s; merge with `maglev-plant merge DIR... --out DIR`",
                mine.len(),
                all.len(),
                started.elapsed().as_secs_f64()
            );
        }
        return Ok(Ending::Ok);
    }
    let claims = assemble(&out, &plan, &all, outcomes)?;
    dir.commit()?;
    if show {
        eprintln!(
            "studies: {} crossings in {:.0} s; results in {}",
            all.len(),
            started.elapsed().as_secs_f64(),
            cfg.out.display()
        );
        print_claims(&claims);
    }
    Ok(Ending::Ok)
}

/// Joins the shard files in `dirs` into the outputs of one unsharded run, in `out`.
pub fn merge(dirs: &[PathBuf], out: &Path, overwrite: bool) -> Result<()> {
    let (plan, outcomes): (Plan, Vec<Outcome>) = shard::gather("studies", dirs)?;
    let all = tasks::tasks(&plan.models, plan.quick);
    let dir = RunDir::create(out, overwrite, "merge")?;
    let claims = assemble(dir.partial(), &plan, &all, outcomes)?;
    dir.commit()?;
    print_claims(&claims);
    Ok(())
}

fn print_claims(claims: &[claims::Claim]) {
    for c in claims {
        eprintln!(
            "  {} claim {}{}: {} — {}",
            c.model.name(),
            c.id,
            c.part.as_deref().unwrap_or(""),
            if c.holds { "holds" } else { "does not hold" },
            c.claim
        );
    }
}

/// The Markdown report's file name.
pub const REPORT: &str = "report.md";

/// Everything `studies.json` holds.
#[derive(Debug, Serialize)]
struct StudiesJson {
    quick: bool,
    models: Vec<StudyModel>,
    zn: Vec<zn::ZnResult>,
    speed_sweep: Vec<Point>,
    magnet_sweep: Vec<Point>,
    sensitivity: Vec<Point>,
    claims: Vec<claims::Claim>,
    files: Vec<String>,
}

/// Every file of the studies from the outcomes of every task (in task order).
fn assemble(
    out: &Path,
    plan: &Plan,
    all: &[Task],
    outcomes: Vec<Outcome>,
) -> Result<Vec<claims::Claim>> {
    let mut files = Vec::new();
    let (mut zn_jobs, mut zn_runs) = (Vec::new(), Vec::new());
    let mut histories: Vec<(StudyModel, History)> = Vec::new();
    let (mut speed, mut magnets, mut sensitivity) = (Vec::new(), Vec::new(), Vec::new());
    for (task, outcome) in all.iter().zip(outcomes) {
        match (task, outcome) {
            (Task::Zn(j), Outcome::Zn(r)) => {
                zn_jobs.push(j.clone());
                zn_runs.push(r);
            }
            (Task::History { model, .. }, Outcome::History(h)) => histories.push((*model, h)),
            (Task::Sweep(j), Outcome::Sweep(p)) => match j.group {
                Group::Speed => speed.push(p),
                Group::Magnets => magnets.push(p),
                Group::Seeds | Group::Dt | Group::Modes => sensitivity.push(p),
            },
            _ => anyhow::bail!("a task's outcome is of another kind: the shard files are damaged"),
        }
    }
    let zn_results = if zn_jobs.is_empty() {
        Vec::new()
    } else {
        let r = zn::analyse(&zn_jobs, &zn_runs);
        files.extend(zn::write(out, &zn_jobs, &zn_runs, &r)?);
        r
    };
    let mut claims = Vec::new();
    for &model in &plan.models {
        let hist: Vec<History> = histories
            .iter()
            .filter(|(m, _)| *m == model)
            .map(|(_, h)| h.clone())
            .collect();
        files.extend(outputs::write_histories(out, model, &hist)?);
        let of = |pts: &[Point]| -> Vec<Point> {
            pts.iter().filter(|p| p.model == model).cloned().collect()
        };
        let (s, m) = (of(&speed), of(&magnets));
        files.extend(outputs::write_sweep_figures(out, model, &s, &m)?);
        claims.extend(claims::evaluate(model, &s, &m));
    }
    files.extend(outputs::write_tables(out, &speed, &magnets, &sensitivity)?);
    files.push(out.join(REPORT));
    let json = StudiesJson {
        quick: plan.quick,
        models: plan.models.clone(),
        zn: zn_results,
        speed_sweep: speed,
        magnet_sweep: magnets,
        sensitivity,
        claims: claims.clone(),
        files: files
            .iter()
            .map(|p| {
                p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect(),
    };
    let text = serde_json::to_string_pretty(&json)? + "\n";
    let path = out.join("studies.json");
    std::fs::write(&path, &text).with_context(|| format!("cannot write {}", path.display()))?;
    // From the file's text, as a reader of studies.json would render it.
    let md = report::render(&serde_json::from_str(&text)?, "")?;
    let path = out.join(REPORT);
    std::fs::write(&path, md).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(claims)
}
