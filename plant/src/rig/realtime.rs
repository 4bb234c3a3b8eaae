//! The real-time loop: once per period publish the state, wait for the matching command until
//! the deadline, apply it (or hold the last one), step the physics — on an absolute schedule.
//!
//! Overrun policy (written down, not accidental): a command not in by the deadline is a miss and
//! the previous command is held for the period; a command for an earlier period is counted as a
//! late reply and discarded, never applied out of order; if the plant falls more than a whole
//! period behind its schedule it re-anchors (counted as overruns) rather than bursting.

use super::link::{LinkError, PlantLink};
use super::supervisor::{ControllerProcess, ControllerSpec, SupervisorError};
use crate::model::Model;
use crate::observe::Observer;
use crate::offline::controller_setup;
use crate::simulation::Simulation;
use maglev_shared::clock::{monotonic_ns, Schedule, Waiting};
use maglev_shared::contract::RunId;
use maglev_shared::latency::{Histograms, LatencyRecorder, Metric, OnInterval, Percentiles};
use maglev_shared::messages::{Command, StateSample};
use maglev_shared::report::{LoopReport, ProcessReport, RunReport, Summary};
use maglev_shared::rt::{self, RtOutcome};
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// Fixed period against the wall clock, with deadlines.
    Realtime,
    /// Every command awaited, no sleeping: as fast as possible, bit-identical to `simulate`.
    Lockstep,
}

/// Where the controller comes from.
#[derive(Debug, Clone)]
pub enum ControllerSource {
    /// Started and supervised by the plant.
    Spawn(ControllerSpec),
    /// Started by hand with the printed run id; the plant waits for it.
    External,
}

#[derive(Debug, Clone)]
pub struct RunConfig {
    pub period_ns: u64,
    /// Reply deadline from the start of each period; `None`: period minus the step budget.
    pub deadline_ns: Option<u64>,
    pub pace: Pace,
    pub waiting: Waiting,
    pub controller: ControllerSource,
    /// Notify the wake event after each sample (for controllers that wait on it).
    pub notify: bool,
    pub plant_core: Option<usize>,
    pub controller_core: Option<usize>,
    /// SCHED_FIFO priority and `/dev/cpu_dma_latency` for the plant, if asked.
    pub rt: Option<(i32, bool)>,
    /// How long to wait for a controller to attach.
    pub connect_timeout: Duration,
    /// Lockstep: how long one command may take before the controller counts as lost.
    pub lockstep_timeout: Duration,
    /// Print the once-a-second status line.
    pub status: bool,
    /// Interval log of the latency histograms.
    pub latency_log: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Supervisor(#[from] SupervisorError),
    #[error("no controller attached to run {run} within {timeout_s} s{detail}")]
    NoController {
        run: String,
        timeout_s: f64,
        detail: String,
    },
    #[error("the controller (pid {pid}) exited during start-up: {status}")]
    ControllerExited { pid: u32, status: String },
    #[error("the controller stopped answering (no command for {0:?} in lockstep)")]
    ControllerLost(Duration),
    #[error("control law: {0}")]
    Law(#[from] maglev_controller::LawError),
    #[error("writing results: {0}")]
    Io(#[from] std::io::Error),
}

/// Counters handed with each latency interval to the status printer.
#[derive(Debug, Clone, Copy, Default)]
struct Status {
    t_sim_s: f64,
    cycles: u64,
    misses: u64,
    late_replies: u64,
    gap_min_m: f64,
}

pub struct RunOutcome {
    pub summary: Summary,
    pub report: RunReport,
    pub latency: Histograms,
}

/// Checks a command before it may touch the plant.
fn valid(cmd: &Command, magnets: usize) -> bool {
    cmd.magnets as usize == magnets
        && cmd.lateral_force_n.is_finite()
        && cmd.yaw_moment_nm.is_finite()
        && cmd.voltage_v[..magnets].iter().all(|v| v.is_finite())
}

/// Times a few hundred steps of the same model to set the default deadline.
fn step_budget_ns(model: &Model) -> Result<u64, RigError> {
    let scenario = model.scenario.clone();
    let probe = Model::build(&scenario).expect("the model was built from this scenario");
    let mut law = crate::offline::control_law(&probe)?;
    let mut sim = Simulation::new(probe);
    let (mut sample, mut cmd) = (StateSample::default(), Command::default());
    let mut costs = Vec::with_capacity(300);
    for _ in 0..300 {
        if sim.finished() {
            break;
        }
        if let Some(l) = law.as_mut() {
            sim.sample(&mut sample);
            l.update(&sample, &mut cmd);
        }
        let t0 = monotonic_ns();
        sim.step(&cmd);
        costs.push(monotonic_ns() - t0);
    }
    costs.sort_unstable();
    let p99 = costs.get(costs.len() * 99 / 100).copied().unwrap_or(10_000);
    // Twice the p99 plus the observation and the publish: 10 µs at the least.
    Ok((2 * p99 + 5_000).max(10_000))
}

/// Attaches a controller: spawn (if asked), handshake, setup. Returns the child if spawned.
fn attach(
    link: &PlantLink,
    cfg: &RunConfig,
    model: &Model,
) -> Result<(Option<ControllerProcess>, u32), RigError> {
    let mut child = match &cfg.controller {
        ControllerSource::Spawn(spec) => Some(ControllerProcess::spawn(spec)?),
        ControllerSource::External => {
            eprintln!(
                "maglev-plant: waiting for a controller: maglev-controller --run-id {}",
                link.run
            );
            None
        }
    };
    let deadline = monotonic_ns() + cfg.connect_timeout.as_nanos() as u64;
    let check_child = |child: &mut Option<ControllerProcess>| -> Result<(), RigError> {
        if let Some(c) = child.as_mut() {
            if let Some(status) = c.exited() {
                return Err(RigError::ControllerExited {
                    pid: c.pid,
                    status: status.to_string(),
                });
            }
        }
        Ok(())
    };
    let timeout = |detail: &str| RigError::NoController {
        run: link.run.to_string(),
        timeout_s: cfg.connect_timeout.as_secs_f64(),
        detail: detail.to_string(),
    };
    let admitted = loop {
        match link.poll_hello() {
            Ok(Some(a)) => break a,
            Ok(None) => {}
            Err(e) => {
                // Let a refused controller read its answer and say why before it is stopped.
                if let Some(c) = child.as_mut() {
                    c.stop(Duration::from_secs(1));
                }
                return Err(e.into());
            }
        }
        check_child(&mut child)?;
        if monotonic_ns() > deadline || rt::stop_requested() {
            return Err(timeout(""));
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    while !link.poll_ready(admitted.pid)? {
        check_child(&mut child)?;
        if monotonic_ns() > deadline || rt::stop_requested() {
            return Err(timeout(": it was admitted but never became ready"));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    link.send_setup(&controller_setup(model))?;
    Ok((child, admitted.pid as u32))
}

/// Runs the scenario over IPC. The time history goes to `csv` (every `every`-th period).
pub fn run<W: Write>(
    model: Model,
    cfg: &RunConfig,
    run_id: RunId,
    csv: Option<W>,
    every: u64,
) -> Result<(RunOutcome, Option<W>), RigError> {
    let mut plant_rt = RtOutcome::default();
    if let Some(core) = cfg.plant_core {
        rt::pin_to_core(core, &mut plant_rt);
    }
    let _dma = cfg
        .rt
        .and_then(|(prio, dma)| rt::request_realtime(prio, dma, &mut plant_rt));
    for r in &plant_rt.refusals {
        eprintln!("maglev-plant: {r}");
    }
    let step_budget = step_budget_ns(&model)?;
    let deadline_ns = cfg.deadline_ns.unwrap_or_else(|| {
        cfg.period_ns
            .saturating_sub(step_budget)
            .max(cfg.period_ns / 4)
    });
    let magnets = model.vehicle.magnets;
    let link = PlantLink::create(run_id.clone())?;
    let (mut child, controller_pid) = attach(&link, cfg, &model)?;

    let mut sim = Simulation::new(model);
    let mut observer = Observer::new(&sim, csv, every)?;
    let mut sample = StateSample::default();
    // Before the first answer the plant holds the nominal command (equilibrium).
    let mut held = Command::default();
    {
        let mut law = crate::offline::control_law(sim.model())?.expect("a controlled vehicle");
        sim.sample(&mut sample);
        law.update(&sample, &mut held);
    }
    let on_interval: Option<OnInterval<Status>> = if cfg.status {
        Some(Box::new(|h: &Histograms, s: &Status| {
            let rt = h.percentiles(Metric::RoundTrip);
            eprintln!(
                "t = {:7.2} s  cycles {:>8}  round trip p50 {:>6.1} p99 {:>7.1} max {:>8.1} µs  misses {:>5}  late {:>4}  gap_min {:6.2} mm",
                s.t_sim_s,
                s.cycles,
                rt.p50 as f64 / 1e3,
                rt.p99 as f64 / 1e3,
                rt.max as f64 / 1e3,
                s.misses,
                s.late_replies,
                s.gap_min_m * 1e3
            );
        }))
    } else {
        None
    };
    let start = monotonic_ns() + 1_000_000;
    let mut latency = LatencyRecorder::new(cfg.latency_log.as_deref(), on_interval, start)?;
    let mut step_cost = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3)
        .expect("valid bounds");
    let mut schedule = Schedule::starting_at(start, cfg.period_ns);
    let mut lp = LoopReport {
        period_ns: cfg.period_ns,
        deadline_ns,
        step_budget_ns: step_budget,
        pace: match cfg.pace {
            Pace::Realtime => "realtime",
            Pace::Lockstep => "lockstep",
        }
        .into(),
        waiting: match cfg.waiting {
            Waiting::Sleep => "sleep".into(),
            Waiting::Spin => "spin".into(),
            Waiting::Hybrid { spin_ns } => format!("hybrid (spin {} µs)", spin_ns / 1000),
        },
        ..LoopReport::default()
    };
    let mut status = Status {
        gap_min_m: f64::INFINITY,
        ..Status::default()
    };
    let mut ended = "completed";
    let lockstep_timeout_ns = cfg.lockstep_timeout.as_nanos() as u64;

    while !sim.finished() {
        if rt::stop_requested() {
            ended = "interrupted";
            break;
        }
        let period_start = schedule.current_ns();
        let seq = sim.step_index();
        if cfg.pace == Pace::Realtime {
            let woke = cfg.waiting.until(period_start);
            latency.record(Metric::WakeupLate, woke.saturating_sub(period_start));
        }
        sim.sample(&mut sample);
        let sent = link.publish_state(&mut sample, cfg.notify)?;
        let reply_deadline = match cfg.pace {
            Pace::Realtime => period_start + deadline_ns,
            Pace::Lockstep => sent + lockstep_timeout_ns,
        };
        let late_wakeup = cfg.pace == Pace::Realtime && sent >= reply_deadline;
        lp.late_wakeups += u64::from(late_wakeup);
        let mut answered = false;
        loop {
            while let Some(c) = link.next_command()? {
                let now = monotonic_ns();
                if c.answers_seq == seq && !answered {
                    if valid(&c, magnets) {
                        held = c;
                        answered = true;
                        latency.record(Metric::RoundTrip, now.saturating_sub(sent));
                        latency.record(
                            Metric::PlantToController,
                            c.received_ns.saturating_sub(sent),
                        );
                        latency.record(
                            Metric::ControllerCompute,
                            c.sent_ns.saturating_sub(c.received_ns),
                        );
                        latency.record(Metric::ControllerToPlant, now.saturating_sub(c.sent_ns));
                    } else {
                        lp.rejected_commands += 1;
                    }
                } else if c.answers_seq < seq {
                    lp.late_replies += 1;
                } else {
                    lp.rejected_commands += 1;
                }
            }
            if answered {
                break;
            }
            if monotonic_ns() >= reply_deadline {
                if cfg.pace == Pace::Lockstep {
                    return Err(RigError::ControllerLost(cfg.lockstep_timeout));
                }
                lp.deadline_misses += 1;
                lp.misses_excluding_late_wakeups += u64::from(!late_wakeup);
                break;
            }
            if let Some(c) = child.as_mut() {
                if c.exited().is_some() && cfg.pace == Pace::Lockstep {
                    return Err(RigError::ControllerLost(Duration::ZERO));
                }
            }
            std::hint::spin_loop();
        }
        let t0 = monotonic_ns();
        sim.step(&held);
        observer.observe(&sim)?;
        let t1 = monotonic_ns();
        let _ = step_cost.record(t1 - t0);
        lp.cycles += 1;
        status.cycles = lp.cycles;
        status.t_sim_s = sim.time_s();
        status.misses = lp.deadline_misses;
        status.late_replies = lp.late_replies;
        if let Some(g) = sim.magnets().iter().map(|m| m.gap_z_m).reduce(f64::min) {
            status.gap_min_m = status.gap_min_m.min(g);
        }
        latency.tick(t1, status);
        schedule.advance(t1);
    }
    link.send_shutdown();
    if let Some(c) = child.as_mut() {
        c.stop(Duration::from_millis(500));
    }
    lp.overruns = schedule.overruns;
    let totals = latency.finish(monotonic_ns(), status)?;
    lp.round_trip_ns = totals.percentiles(Metric::RoundTrip);
    lp.plant_to_controller_ns = totals.percentiles(Metric::PlantToController);
    lp.controller_compute_ns = totals.percentiles(Metric::ControllerCompute);
    lp.controller_to_plant_ns = totals.percentiles(Metric::ControllerToPlant);
    lp.wakeup_late_ns = totals.percentiles(Metric::WakeupLate);
    lp.plant_step_ns = Percentiles::of(&step_cost);
    let duration_s = sim.time_s();
    let (summary, csv) = observer.finish(&sim);
    let report = RunReport {
        run_id: run_id.to_string(),
        loop_: lp,
        vehicle: summary.vehicle.clone(),
        faults: Vec::new(),
        processes: ProcessReport {
            plant_pid: std::process::id(),
            controller_pid: Some(controller_pid),
            plant_core: cfg.plant_core,
            controller_core: cfg.controller_core,
            plant_rt,
        },
        ended: ended.into(),
        duration_s,
    };
    drop(child);
    Ok((
        RunOutcome {
            summary,
            report,
            latency: totals,
        },
        csv,
    ))
}
