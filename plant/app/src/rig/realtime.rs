//! The real-time loop: once per period publish the state, wait for the matching command until
//! the deadline, apply it (or hold the last one), step the physics — on an absolute schedule.
//!
//! Overrun policy (written down, not accidental): a command not in by the deadline is a miss and
//! the previous command is held for the period; a command for an earlier period is counted as a
//! late reply and discarded, never applied out of order; if the plant falls more than a whole
//! period behind its schedule it re-anchors (counted as overruns) rather than bursting.

use super::faults::{Action, Event, FaultPlan};
use super::link::{Handshake, LinkError, PlantLink};
use super::spool::Spool;
use super::supervisor::{ControllerProcess, ControllerSpec, SupervisorError, SupervisorThread};
use crate::output::timeseries::CsvRows;
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::observe::{CarReading, Observer};
use maglev_plant::simulation::Simulation;
use maglev_shared::clock::{monotonic_ns, Schedule, Waiting};
use maglev_shared::contract::RunId;
use maglev_shared::faults::Fault;
use maglev_shared::latency::{Histograms, LatencyRecorder, Metric, OnInterval, Percentiles};
use maglev_shared::messages::{Command, StateSample};
use maglev_shared::report::{LoopReport, MemoryReport, ProcessReport, RunReport, Summary};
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

/// What the plant does when the controller stops answering (documented in docs/FAULTS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnLoss {
    /// Hold the last command for the hold time, then run the plant-side backup law (what
    /// onboard electronics would fall back to).
    HoldThenBackup,
    /// Hold the last command for the hold time, then zero voltage.
    HoldThenZero,
    /// Zero voltage as soon as the loss is detected (power loss).
    Zero,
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
    /// The fault schedule.
    pub faults: Vec<Fault>,
    /// Seed of the controller's random fault draws.
    pub fault_seed: u64,
    /// Consecutive misses after which a living controller counts as stalled (lost).
    pub lost_after: u64,
    pub on_loss: OnLoss,
    /// How long the last command is held before the degraded mode takes over (ns).
    pub hold_ns: u64,
    /// Step the physics (off: the loop's transport alone, for benchmarks).
    pub physics: bool,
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
    /// (fault, injected at, detected at, recovered at) for the plots.
    pub windows: Vec<(String, f64, Option<f64>, Option<f64>)>,
}

/// Voltages beyond this multiple of the supply limit are not a saturating request but garbage.
const VOLTAGE_RANGE_FACTOR: f64 = 4.0;
/// Lateral force or yaw moment beyond this are garbage (N, N·m): ten times the car's weight.
const FORCE_RANGE_N: f64 = 2.0e6;

/// Checks a command before it may touch the plant: the right magnet count, finite values within
/// range. (Voltages within range but above the supply limit are saturated by the plant.)
fn valid(cmd: &Command, magnets: usize, supply_limit_v: f64) -> bool {
    let v_max = VOLTAGE_RANGE_FACTOR * supply_limit_v;
    cmd.magnets as usize == magnets
        && cmd.lateral_force_n.abs() <= FORCE_RANGE_N
        && cmd.yaw_moment_nm.abs() <= 10.0 * FORCE_RANGE_N
        && cmd.voltage_v[..magnets].iter().all(|v| v.abs() <= v_max)
}

/// The plant's own budget per period with `--no-physics` (ns).
const NO_PHYSICS_BUDGET_NS: u64 = 5_000;

/// Times a few hundred steps of the same model to set the default deadline.
fn step_budget_ns(model: &Model) -> Result<u64, RigError> {
    let mut probe = ClosedLoop::new(model.clone())?;
    let mut costs = Vec::with_capacity(300);
    for _ in 0..300 {
        if probe.finished() {
            break;
        }
        probe.control();
        let t0 = monotonic_ns();
        probe.step();
        costs.push(monotonic_ns() - t0);
    }
    costs.sort_unstable();
    let p99 = costs.get(costs.len() * 99 / 100).copied().unwrap_or(10_000);
    // Twice the p99 plus the observation and the publish: 10 µs at the least.
    Ok((2 * p99 + 5_000).max(10_000))
}

/// Attaches the first controller: spawn (if asked), handshake, setup. Returns the child if
/// spawned and the controller's pid.
fn attach(
    link: &PlantLink,
    supervisor: &SupervisorThread,
    cfg: &RunConfig,
    setup: &maglev_shared::messages::ControllerSetup,
    directives: &[maglev_shared::faults::FaultDirective],
) -> Result<(Option<ControllerProcess>, u32), RigError> {
    let mut child = match &cfg.controller {
        ControllerSource::Spawn(spec) => Some(supervisor.spawn(spec)?.0),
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
    let mut admitted: Option<u64> = None;
    loop {
        match link.poll_handshake()? {
            Some(Handshake::Greeting(g)) if !g.accepted => {
                // Let a refused controller read its answer and say why before it is stopped.
                if let Some(c) = child.as_mut() {
                    c.stop(Duration::from_secs(1));
                }
                return Err(g.refusal().into());
            }
            Some(Handshake::Greeting(g)) => admitted = Some(g.pid),
            Some(Handshake::Ready(pid)) if admitted == Some(pid) => break,
            Some(Handshake::Ready(_)) => {}
            None => {
                check_child(&mut child)?;
                if monotonic_ns() > deadline || rt::stop_requested() {
                    return Err(timeout(if admitted.is_some() {
                        ": it was admitted but never became ready"
                    } else {
                        ""
                    }));
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        }
    }
    let pid = admitted.expect("ready only after admission");
    link.send_setup(setup, directives)?;
    Ok((child, pid as u32))
}

/// Resident memory of this process (kB).
fn rss_kb() -> u64 {
    rss_kb_of("/proc/self/statm").unwrap_or(0)
}

/// Resident memory (kB) from a `/proc/<pid>/statm`; None if the process is gone.
fn rss_kb_of(statm: &str) -> Option<u64> {
    std::fs::read_to_string(statm)
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map(|pages| pages * 4)
}

/// Which command rules a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ruling {
    Controller,
    Held,
    Backup,
    Zero,
}

/// The controller's state as the plant sees it.
struct ControllerState {
    child: Option<ControllerProcess>,
    pid: Option<u32>,
    /// Admitted and ready; its commands are awaited.
    attached: bool,
    /// Its process is gone (killed, crashed).
    lost: bool,
    /// A greeting was admitted; waiting for its "ready".
    attaching: Option<u64>,
    consecutive_misses: u64,
    /// The restart entry waiting for its new process.
    pending_restart: Option<usize>,
}

/// Runs the scenario over IPC. The time history goes to `csv` (every `every`-th period), written
/// by a thread of its own ([`Spool`]).
pub fn run<W: Write + Send + 'static>(
    model: Model,
    cfg: &RunConfig,
    run_id: RunId,
    csv: Option<W>,
    every: u64,
) -> Result<(RunOutcome, Option<W>), RigError> {
    let rss_start_kb = rss_kb();
    let mut plant_rt = RtOutcome::default();
    if let Some(core) = cfg.plant_core {
        rt::pin_to_core(core, &mut plant_rt);
    }
    // Started after pinning, so the supervisor (and the controller's fork) inherit the plant's
    // core instead of landing on the controller's.
    let supervisor = SupervisorThread::start()?;
    let _dma = cfg
        .rt
        .and_then(|(prio, dma)| rt::request_realtime(prio, dma, &mut plant_rt));
    for r in &plant_rt.refusals {
        eprintln!("maglev-plant: {r}");
    }
    // Without physics there is no step to budget for: only the publish and the bookkeeping.
    let step_budget = if cfg.physics {
        step_budget_ns(&model)?
    } else {
        NO_PHYSICS_BUDGET_NS
    };
    let deadline_ns = cfg.deadline_ns.unwrap_or_else(|| {
        cfg.period_ns
            .saturating_sub(step_budget)
            .max(cfg.period_ns / 4)
    });
    let magnets = model.vehicle.magnets;
    let supply_limit = model.control.supply_limit_v;
    let setup = model.controller_setup();
    let mut plan = FaultPlan::new(&cfg.faults, model.dt_s);
    let directives = plan.directives(cfg.fault_seed);
    let link = PlantLink::create(run_id.clone())?;
    let (child, first_pid) = attach(&link, &supervisor, cfg, &setup, &directives)?;
    let mut ctl = ControllerState {
        child,
        pid: Some(first_pid),
        attached: true,
        lost: false,
        attaching: None,
        consecutive_misses: 0,
        pending_restart: None,
    };
    let controller_pid = first_pid;

    let mut sim = Simulation::new(model);
    let mut observer = Observer::new(&sim, csv.is_some().then_some(every));
    let mut rows = match csv {
        Some(w) => Some(CsvRows::new(Spool::new(w)?, observer.record_spans())?),
        None => None,
    };
    if let (Some(row), Some(w)) = (observer.observe(&sim), rows.as_mut()) {
        w.write(row)?;
    }
    let mut sample = StateSample::default();
    // The plant-side backup law runs in the shadow of the controller, on the same samples.
    let mut backup = maglev_controller::ControlLaw::new(&setup)?;
    let mut backup_cmd = Command::default();
    // Before the first answer the plant holds the nominal command (equilibrium).
    let mut held = Command::default();
    sim.sample(&mut sample);
    backup.clone().update(&sample, &mut held);
    let zero = Command {
        magnets: magnets as u32,
        ..Command::default()
    };
    let memory = std::sync::Arc::new(std::sync::Mutex::new(MemoryReport {
        rss_start_kb,
        rss_max_kb: rss_start_kb,
        ..MemoryReport::default()
    }));
    let memory_probe = memory.clone();
    // The controller of the moment (a restart changes it), for its memory in the same samples.
    let current_controller = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(first_pid));
    let controller_probe = current_controller.clone();
    let mut intervals = 0u32;
    let print_status = cfg.status;
    let on_interval: Option<OnInterval<Status>> = Some(Box::new(
        move |h: &Histograms, s: &Status| {
            intervals += 1;
            if let Ok(mut m) = memory_probe.lock() {
                let pid = controller_probe.load(std::sync::atomic::Ordering::Relaxed);
                let controller = rss_kb_of(&format!("/proc/{pid}/statm"));
                m.sample(rss_kb(), controller, intervals);
            }
            if !print_status {
                return;
            }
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
        },
    ));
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
    let hold_periods = cfg.hold_ns / cfg.period_ns.max(1);

    while !sim.finished() {
        if rt::stop_requested() {
            ended = "interrupted";
            break;
        }
        let period_start = schedule.current_ns();
        let seq = sim.step_index();
        let t_s = sim.time_s();

        // The supervisor's faults due now.
        for (i, action) in plan.actions_at(seq).collect::<Vec<_>>() {
            let now = monotonic_ns();
            match action {
                Action::Kill => {
                    if let Some(c) = ctl.child.as_ref() {
                        // SAFETY: signalling our own child by pid.
                        unsafe { libc::kill(c.pid as libc::pid_t, libc::SIGKILL) };
                    }
                }
                Action::Restart => {
                    if let ControllerSource::Spawn(spec) = &cfg.controller {
                        if let Some(c) = ctl.child.as_mut() {
                            if c.exited().is_none() {
                                // SAFETY: signalling our own child by pid.
                                unsafe { libc::kill(c.pid as libc::pid_t, libc::SIGKILL) };
                            }
                        }
                        supervisor.request_spawn(spec);
                        ctl.pending_restart = Some(i);
                    }
                }
            }
            plan.set_injected_ns(i, now);
        }
        plan.mark_injections(seq, monotonic_ns());
        if let Some(spawned) = supervisor.poll_spawned() {
            match spawned {
                Ok((c, started_ns)) => {
                    if let Some(i) = ctl.pending_restart.take() {
                        plan.set_injected_ns(i, started_ns);
                    }
                    // The old process (already killed) is reaped as it is dropped.
                    ctl.child = Some(c);
                }
                Err(e) => eprintln!("maglev-plant: restart failed: {e}"),
            }
        }
        // A (re)starting controller's handshake, never blocking the loop.
        match link.poll_handshake()? {
            Some(Handshake::Greeting(g)) if g.accepted => ctl.attaching = Some(g.pid),
            Some(Handshake::Greeting(g)) => eprintln!("maglev-plant: {}", g.refusal()),
            Some(Handshake::Ready(pid)) if ctl.attaching == Some(pid) => {
                link.send_setup(&setup, &directives)?;
                ctl.attaching = None;
                ctl.attached = true;
                ctl.lost = false;
                if ctl.pid != Some(pid as u32) {
                    lp.controller_restarts += 1;
                }
                ctl.pid = Some(pid as u32);
                current_controller.store(pid as u32, std::sync::atomic::Ordering::Relaxed);
            }
            _ => {}
        }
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
        let awaiting = ctl.attached && !ctl.lost;
        let mut answered = false;
        loop {
            while let Some(c) = link.next_command()? {
                let now = monotonic_ns();
                if c.answers_seq == seq && !answered {
                    if valid(&c, magnets, supply_limit) {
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
                        plan.event(Event::Rejected, seq, t_s, now);
                    }
                } else if c.answers_seq < seq {
                    lp.late_replies += 1;
                    plan.event(Event::LateReply, seq, t_s, now);
                } else {
                    lp.rejected_commands += 1;
                    plan.event(Event::Rejected, seq, t_s, now);
                }
            }
            if answered || !awaiting {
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
            std::hint::spin_loop();
        }
        let now = monotonic_ns();
        if answered {
            ctl.consecutive_misses = 0;
            plan.event(Event::Applied, seq, t_s, now);
        } else {
            ctl.consecutive_misses += 1;
            if awaiting {
                plan.event(Event::Miss, seq, t_s, now);
                // Is the controller's process still there? Cheap for our own child (waitpid);
                // a hand-started one is looked up in iceoryx2's node list, now and then.
                let gone = match ctl.child.as_mut() {
                    Some(c) if ctl.pending_restart.is_none() => c.exited().is_some(),
                    _ => {
                        (ctl.consecutive_misses == 1 || ctl.consecutive_misses.is_multiple_of(100))
                            && maglev_shared::ipc::dead_nodes(&link.run) > 0
                    }
                };
                if gone {
                    ctl.lost = true;
                    ctl.attached = false;
                    plan.event(Event::Lost, seq, t_s, now);
                    supervisor.request_cleanup(&link.run);
                } else if ctl.consecutive_misses == cfg.lost_after {
                    plan.event(Event::Stalled, seq, t_s, now);
                }
            }
        }
        // The shadow backup law sees every sample, so it is ready when needed.
        backup.update(&sample, &mut backup_cmd);
        let lost = ctl.lost || !ctl.attached || ctl.consecutive_misses >= cfg.lost_after;
        let ruling = if answered {
            Ruling::Controller
        } else if cfg.on_loss == OnLoss::Zero && lost {
            Ruling::Zero
        } else if ctl.consecutive_misses <= hold_periods {
            Ruling::Held
        } else if cfg.on_loss == OnLoss::HoldThenBackup {
            Ruling::Backup
        } else {
            Ruling::Zero
        };
        let applied = match ruling {
            Ruling::Controller | Ruling::Held => &held,
            Ruling::Backup => &backup_cmd,
            Ruling::Zero => &zero,
        };
        lp.held_periods += u64::from(ruling == Ruling::Held);
        lp.backup_periods += u64::from(ruling == Ruling::Backup);
        lp.zero_periods += u64::from(ruling == Ruling::Zero);

        let t0 = monotonic_ns();
        if cfg.physics {
            sim.step(applied);
            if let (Some(row), Some(w)) = (observer.observe(&sim), rows.as_mut()) {
                w.write(row)?;
            }
        } else {
            sim.step_frozen();
        }
        let t1 = monotonic_ns();
        let _ = step_cost.record(t1 - t0);
        if let Some(r) = CarReading::of(&sim) {
            plan.observe(seq + 1, r.gap_z_min, r.a_l, r.contact);
            status.gap_min_m = status.gap_min_m.min(r.gap_z_min);
        }
        lp.cycles += 1;
        status.cycles = lp.cycles;
        status.t_sim_s = sim.time_s();
        status.misses = lp.deadline_misses;
        status.late_replies = lp.late_replies;
        latency.tick(t1, status);
        schedule.advance(t1);
    }
    link.send_shutdown();
    if let Some(c) = ctl.child.as_mut() {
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
    let summary = observer.finish(&sim);
    let csv = match rows.map(CsvRows::into_inner) {
        Some(s) => {
            lp.timeseries_waits = s.waits;
            Some(s.finish()?)
        }
        None => None,
    };
    let memory = MemoryReport {
        rss_end_kb: rss_kb(),
        ..memory.lock().map(|m| m.clone()).unwrap_or_default()
    };
    let report = RunReport {
        run_id: run_id.to_string(),
        loop_: lp,
        vehicle: summary.vehicle.clone(),
        faults: plan.records(),
        processes: ProcessReport {
            plant_pid: std::process::id(),
            controller_pid: Some(controller_pid),
            plant_core: cfg.plant_core,
            controller_core: cfg.controller_core,
            plant_rt,
        },
        ended: ended.into(),
        duration_s,
        memory,
    };
    drop(ctl);
    drop(supervisor);
    // Killed controllers leave their nodes behind: clean them now, outside the loop, then the
    // run's last files.
    maglev_shared::ipc::clean_dead_nodes(&link.run);
    let run = link.run.clone();
    drop(link);
    remove_leftovers(&run);
    Ok((
        RunOutcome {
            summary,
            report,
            latency: totals,
            windows: plan.windows(),
        },
        csv,
    ))
}

/// Removes the run's last iceoryx2 file (a small management segment in /dev/shm that iceoryx2
/// keeps per prefix) once no node of the run is left.
fn remove_leftovers(run: &RunId) {
    if maglev_shared::ipc::alive_nodes(run) > 0 {
        return;
    }
    let prefix = run.prefix();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            if name.starts_with(&prefix) && name.ends_with("global_mgmt") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}
