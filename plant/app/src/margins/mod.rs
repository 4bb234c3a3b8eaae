//! `maglev-plant margins`: how much delay, jitter, loss, stall and period stretch a controller
//! takes before the car touches or leaves its gap band — predicted by the linearised sampled
//! loop where theory can (delay, period), found by bisection in simulated time, and confirmed in
//! real time by one run just inside the margin (0.8×) that must survive and one just outside
//! (1.25×) that must fail.
//!
//! - [`dimension`]: the six dimensions and how a value of each becomes a scenario;
//! - [`search`]: one probe run, and the bisection;
//! - [`realtime`]: the child `maglev-plant run`s (the confirmations; every probe of an outside
//!   controller);
//! - [`outputs`]: margins.json, margins.svg, the table.
//!
//! There is no backup law in any of these runs (the last command is held), so a margin is the
//! controller's and the plant's. Each dimension is one task of the job list, so `--shard I/N` and
//! `maglev-plant merge` spread the dimensions over machines.

pub mod dimension;
pub mod outputs;
pub mod realtime;
pub mod search;

use crate::ending::{Ending, Interrupted};
use crate::output::RunDir;
use crate::shard::{self, Shard, ShardFile};
use anyhow::{bail, Context, Result};
use dimension::Dimension;
use maglev_plant::analysis::levitation_loops;
use maglev_plant::model::Model;
use maglev_shared::scenario::Scenario;
use outputs::DimensionResult;
use realtime::{Confirmation, Controller};
use search::{Band, Probe};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The confirmation runs, as fractions of the margin.
pub const SURVIVE_FACTOR: f64 = 0.8;
pub const FAIL_FACTOR: f64 = 1.25;

/// What decides the job list and its results (what a shard file records).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub scenario: Scenario,
    pub dimensions: Vec<Dimension>,
    pub band: Band,
    pub tolerance: f64,
    pub quick: bool,
    pub controller: Controller,
    pub realtime: bool,
    /// The worst jitter pattern theory finds (`jitter_worst_s` runs with it): `1,0`, ….
    #[serde(default)]
    pub jitter_pattern: String,
}

/// What the command was asked to do.
#[derive(Debug, Clone)]
pub struct MarginsConfig {
    pub plan: Plan,
    pub out: PathBuf,
    /// Replace a margins run already in `out`.
    pub overwrite: bool,
    pub jobs: usize,
    pub progress: bool,
    pub shard: Option<Shard>,
}

/// Checks the plan before anything runs: a controlled car, a band within (0, h_z0).
pub fn check(plan: &Plan) -> Result<Model> {
    let model = crate::inputs::model(&plan.scenario)?;
    if model.controller_setup().is_none() {
        bail!("margins need a controlled car: --vehicle mg1 or mg2");
    }
    let gap0 = model.vehicle.gap_z0_m;
    if !(plan.band.band_m > 0.0 && plan.band.band_m < gap0) {
        bail!(
            "--gap-band-mm {} is outside (0, {}): the band is a gap's allowed excursion from its \
             nominal {} mm, less than the gap itself",
            plan.band.band_m * 1e3,
            gap0 * 1e3,
            gap0 * 1e3
        );
    }
    if plan.dimensions.is_empty() {
        bail!("no dimension to measure");
    }
    if !plan.scenario.faults.is_empty() {
        bail!("margins add their own faults: the scenario must have none");
    }
    Ok(model)
}

/// Theory's margin, where it has one: the loops' delay margin and period limit.
pub fn predicted(model: &Model, d: Dimension) -> Result<Option<f64>> {
    let t = model.dt_s;
    let loops = levitation_loops(model);
    let min = |v: Vec<Option<f64>>| -> Option<f64> {
        v.into_iter()
            .collect::<Option<Vec<f64>>>()?
            .into_iter()
            .reduce(f64::min)
    };
    let each = |f: &dyn Fn(
        &maglev_plant::analysis::LevitationLoop,
    ) -> Result<Option<f64>, maglev_controller::eigen::EigenError>| {
        loops
            .iter()
            .map(f)
            .collect::<Result<Vec<_>, _>>()
            .context("the levitation loops cannot be analysed")
    };
    Ok(match d {
        Dimension::Delay => min(each(&|l| l.delay_margin(t))?),
        Dimension::JitterWorst => worst_jitter(model)?.map(|w| w.0),
        Dimension::Period => min(each(&|l| l.period_limit(t))?),
        _ => None,
    })
}

/// The smallest worst-case jitter margin of the model's loops, with its worst pattern (as the
/// fault grammar writes it).
pub fn worst_jitter(model: &Model) -> Result<Option<(f64, String)>> {
    let mut best: Option<(f64, String)> = None;
    for l in levitation_loops(model) {
        let w = l
            .worst_jitter_margin(model.dt_s)
            .context("the levitation loops cannot be analysed")?;
        if let Some((m, worst)) = w {
            if best.as_ref().is_none_or(|b| m < b.0) {
                best = Some((m, crate::commands::params::pattern_text(&worst.pattern)));
            }
        }
    }
    Ok(best)
}

/// One probe of the search: in this process for the built-in law, else a lockstep child run.
fn probe(plan: &Plan, base: &Model, d: Dimension, x: f64, out: &Path, n: usize) -> Result<Probe> {
    let s = d.apply(&plan.scenario, x, false, &plan.jitter_pattern);
    match &plan.controller {
        Controller::Builtin | Controller::BuiltinUdp => match d {
            // Only the timing differs: the model (rail profile, record) is the same.
            Dimension::Period => search::in_process(&s, &plan.band, x),
            _ => {
                let mut m = base.clone();
                m.scenario = s;
                search::in_process_model(m, &plan.band, x)
            }
        },
        c => realtime::run(
            &s,
            realtime::Pace::Lockstep,
            c,
            &plan.band,
            x,
            &realtime::dir_of(out, "virtual", d.key(), &n.to_string()),
        )
        .map(|r| r.probe),
    }
}

/// The search of one dimension, with progress lines.
fn search_one(
    plan: &Plan,
    base: &Model,
    d: Dimension,
    out: &Path,
    progress: bool,
) -> Result<(Option<f64>, search::Search)> {
    let predicted = predicted(base, d)?;
    let mut n = 0;
    let s = search::bisect(d, &plan.scenario, predicted, plan.tolerance, |x| {
        crate::ending::Interrupted::check()?;
        n += 1;
        let p = probe(plan, base, d, x, out, n)?;
        if progress {
            eprintln!(
                "margins {}: {} {} (gap {:.2}–{:.2} mm)",
                d.key(),
                d.show(x),
                if p.survived { "survives" } else { "fails" },
                p.gap_min_m * 1e3,
                p.gap_max_m * 1e3
            );
        }
        Ok(p)
    })?;
    Ok((predicted, s))
}

/// The real-time runs at 0.8× and 1.25× a margin.
fn confirm(
    plan: &Plan,
    d: Dimension,
    margin: f64,
    out: &Path,
    progress: bool,
) -> Result<Vec<Confirmation>> {
    let mut runs = Vec::new();
    let (_, cap) = d.range(&plan.scenario);
    for nominal in [SURVIVE_FACTOR, FAIL_FACTOR] {
        crate::ending::Interrupted::check()?;
        // Never beyond the dimension's largest value (a drop rate above 1 means nothing): the
        // value actually run is the probe's.
        let x = (nominal * margin).min(cap);
        let factor = nominal;
        let s = d.apply(&plan.scenario, x, true, &plan.jitter_pattern);
        let mut discarded = Vec::new();
        loop {
            let tag = match discarded.len() {
                0 => format!("x{nominal}"),
                n => format!("x{nominal}-attempt{}", n + 1),
            };
            let dir = realtime::dir_of(out, "realtime", d.key(), &tag);
            let r = realtime::run(
                &s,
                realtime::Pace::Realtime,
                &plan.controller,
                &plan.band,
                x,
                &dir,
            )?;
            let p = r.probe;
            if progress {
                eprintln!(
                    "margins {}: real time at {factor}× = {}: {} (gap {:.2}–{:.2} mm{})",
                    d.key(),
                    d.show(x),
                    if p.survived { "survived" } else { "failed" },
                    p.gap_min_m * 1e3,
                    p.gap_max_m * 1e3,
                    if r.overruns > 0 {
                        format!(", the machine stalled the plant: {} overruns", r.overruns)
                    } else {
                        String::new()
                    }
                );
            }
            let c = Confirmation {
                factor,
                probe: p,
                dir: dir
                    .strip_prefix(out)
                    .unwrap_or(&dir)
                    .to_string_lossy()
                    .into_owned(),
                overruns: r.overruns,
                discarded: Vec::new(),
            };
            // A must-survive run that failed while the machine stalled the plant proves
            // nothing about the controller: run it again (each attempt kept).
            let disturbed = factor < 1.0 && !c.probe.survived && c.overruns > 0;
            if disturbed && discarded.len() + 1 < realtime::MAX_ATTEMPTS {
                discarded.push(c);
                continue;
            }
            runs.push(Confirmation { discarded, ..c });
            break;
        }
    }
    Ok(runs)
}

/// The whole command: the searches, the confirmations and the outputs, written as a
/// transaction ([`RunDir`]). A stop signal ends it after the probe under way: the dimensions
/// done are written to `interrupted.json` (a shard file's shape) and it ends [`Ending::Interrupted`].
pub fn run(cfg: &MarginsConfig) -> Result<Ending> {
    let plan = &cfg.plan;
    let base = check(plan)?;
    let dir = RunDir::create(&cfg.out, cfg.overwrite, "margins")?;
    let out = dir.partial().to_path_buf();
    // The faultless run must stay in the band, or there is no margin to find.
    let baseline = search::in_process(&plan.scenario, &plan.band, 0.0)?;
    if !baseline.survived {
        bail!(
            "without any timing fault the car already leaves the band: gap {:.2}–{:.2} mm against \
             {:.2}–{:.2} mm{}. Widen --gap-band-mm or choose a gentler scenario",
            baseline.gap_min_m * 1e3,
            baseline.gap_max_m * 1e3,
            (plan.band.gap0_m - plan.band.band_m) * 1e3,
            (plan.band.gap0_m + plan.band.band_m) * 1e3,
            if baseline.contact {
                ", and touches"
            } else {
                ""
            }
        );
    }
    let mine: Vec<(usize, Dimension)> = plan
        .dimensions
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| cfg.shard.is_none_or(|s| s.takes(*i)))
        .collect();
    if let Controller::External { run_id } = &plan.controller {
        eprintln!(
            "margins: each run waits for your controller on run id {run_id}: start it in a loop, \
             e.g. `while true; do maglev-controller --run-id {run_id}; done`"
        );
    }
    let started = std::time::Instant::now();
    // The searches: in parallel for the built-in law, one run at a time for another controller.
    let threads = match plan.controller {
        Controller::Builtin | Controller::BuiltinUdp => cfg.jobs.max(1),
        _ => 1,
    };
    let searches = crate::parallel::parallel(&mine, threads, "margins", false, |(_, d)| {
        search_one(plan, &base, *d, &out, cfg.progress)
    })?;
    // The confirmations: one at a time, the machine to themselves.
    let mut results = Vec::new();
    for ((i, d), searched) in mine.iter().zip(searches) {
        let Some((predicted, search)) = searched else {
            continue;
        };
        let realtime = match (plan.realtime, search.threshold()) {
            (true, Some(m)) => match confirm(plan, *d, m, &out, cfg.progress) {
                Err(e) if e.is::<Interrupted>() => break,
                r => r?,
            },
            _ => Vec::new(),
        };
        results.push((
            *i,
            DimensionResult {
                dimension: *d,
                predicted,
                search,
                realtime,
            },
        ));
    }
    if let Err(stop) = Interrupted::check() {
        let file = ShardFile {
            command: "margins".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            plan: plan.clone(),
            fingerprint: shard::fingerprint(&plan.dimensions),
            shard: cfg.shard.map_or([0, 1], |s| [s.index, s.count]),
            tasks: plan.dimensions.len(),
            results,
        };
        let done = file.results.len();
        let path = out.join(INTERRUPTED);
        std::fs::write(&path, serde_json::to_string(&file)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        let at = dir.commit()?;
        eprintln!(
            "margins: {stop} after {done} of {} dimensions; what was done is in {}",
            mine.len(),
            at.join(INTERRUPTED).display()
        );
        return Ok(Ending::Interrupted);
    }
    let results: Vec<DimensionResult> = results.into_iter().map(|(_, r)| r).collect();
    if let Some(s) = cfg.shard {
        let file = ShardFile {
            command: "margins".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            plan: plan.clone(),
            fingerprint: shard::fingerprint(&plan.dimensions),
            shard: [s.index, s.count],
            tasks: plan.dimensions.len(),
            results: mine.iter().map(|(i, _)| *i).zip(results).collect(),
        };
        let path = out.join(s.file_name());
        std::fs::write(&path, serde_json::to_string(&file)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        dir.commit()?;
        eprintln!(
            "margins {}/{}: {} of {} dimensions in {:.0} s; merge with `maglev-plant merge DIR... --out DIR`",
            s.index,
            s.count,
            mine.len(),
            plan.dimensions.len(),
            started.elapsed().as_secs_f64()
        );
        return Ok(Ending::Ok);
    }
    finish(&out, plan, &results)?;
    let at = dir.commit()?;
    eprintln!(
        "margins: {} dimensions in {:.0} s; results in {}",
        results.len(),
        started.elapsed().as_secs_f64(),
        at.display()
    );
    Ok(Ending::Ok)
}

/// What an interrupted `margins` or `studies` leaves: the tasks done, as a shard file holds them.
pub const INTERRUPTED: &str = "interrupted.json";

/// The outputs of a whole job list, and the table.
fn finish(out: &Path, plan: &Plan, results: &[DimensionResult]) -> Result<()> {
    let files = outputs::write(out, plan, results)?;
    eprint!("{}", outputs::table(results));
    // By name: they are still in the partial directory, which is renamed into place after.
    for f in files {
        let name = f.file_name().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        eprintln!("  {name}");
    }
    Ok(())
}

/// Joins the shard files in `dirs` into the outputs of one unsharded run, in `out`. The
/// real-time runs' directories stay in the shards'.
pub fn merge(dirs: &[PathBuf], out: &Path, overwrite: bool) -> Result<()> {
    let (plan, results): (Plan, Vec<DimensionResult>) = shard::gather("margins", dirs)?;
    let dir = RunDir::create(out, overwrite, "merge")?;
    finish(dir.partial(), &plan, &results)?;
    dir.commit()?;
    Ok(())
}
