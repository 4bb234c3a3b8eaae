//! `maglev-plant simulate`: a whole crossing offline, plant and control law in one process, as
//! fast as the machine allows.

use crate::cli::SimulateArgs;
use crate::ending::{self, Ending};
use crate::output::timeseries::CsvRows;
use crate::output::RunDir;
use anyhow::{Context, Result};
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::observe::Observer;
use std::io::IsTerminal;

pub fn run(args: SimulateArgs) -> Result<Ending> {
    let scenario = args.scenario.resolve()?;
    let model = if args.allow_unstable {
        crate::inputs::model_unchecked(&scenario)?
    } else {
        crate::inputs::model(&scenario)?
    };
    let duration = model.duration_s;
    // Everything is checked (the law, the emulated timing's faults) before anything is written.
    let mut lp = ClosedLoop::new(model)?;
    let dir = RunDir::create(&args.out, args.output.overwrite, "simulate")?;
    dir.write_scenario(&scenario)?;
    let show = !args.output.quiet && std::io::stderr().is_terminal();
    let started = std::time::Instant::now();
    let every = (!args.output.no_timeseries).then_some(args.output.timeseries_every);
    let mut observer = Observer::new(lp.sim(), every);
    let mut csv = match every {
        Some(_) => Some(CsvRows::of(dir.timeseries_writer()?, &observer.layout())?),
        None => None,
    };
    let write = "cannot write timeseries.csv";
    if let (Some(row), Some(w)) = (observer.observe(lp.sim()), csv.as_mut()) {
        w.write(row).context(write)?;
    }
    let mut interrupted = false;
    while !lp.finished() {
        // A stop signal ends the crossing here; what ran is written (exit 130).
        if maglev_shared::rt::stop_requested() {
            interrupted = true;
            break;
        }
        lp.period();
        if let (Some(row), Some(w)) = (observer.observe(lp.sim()), csv.as_mut()) {
            w.write(row).context(write)?;
        }
        let sim = lp.sim();
        if show && sim.step_index().is_multiple_of(1000) {
            let t = sim.time_s();
            eprint!(
                "\rsimulate: t = {t:7.2} / {duration:.2} s ({:3.0}%)",
                100.0 * t / duration
            );
        }
    }
    if show {
        eprintln!();
    }
    if let Some(w) = csv {
        dir.finish_timeseries(w.into_inner())?;
    }
    let summary = observer.finish(lp.sim());
    dir.write_summary(&summary)?;
    dir.commit()?;
    let v = &summary.vehicle;
    if !args.output.quiet {
        eprintln!(
            "simulate: {} steps in {:.2} s; a_l,max = {:.4} m/s², a_v,max = {:.4} m/s², gap_z {:.2}–{:.2} mm{}; results in {}",
            summary.solver.steps,
            started.elapsed().as_secs_f64(),
            v.a_l_max,
            v.a_v_max,
            v.gap_z_min * 1e3,
            v.gap_z_max * 1e3,
            if v.contact { ", CONTACT" } else { "" },
            args.out.display()
        );
    }
    if let Some(w) = ending::unconverged_warning(&summary) {
        eprintln!("simulate: {w}");
    }
    if interrupted && !args.output.quiet {
        eprintln!(
            "simulate: interrupted by {} at t = {:.3} s; the crossing so far is written",
            maglev_shared::rt::stop_signal().unwrap_or("a signal"),
            lp.sim().time_s()
        );
    }
    Ok(ending::of_crossing(
        &summary,
        interrupted,
        false,
        args.output.allow_contact,
    ))
}
