//! The real-time loop: once per period publish the state, wait for the matching command until
//! the deadline, rule on what acts, step the physics — on an absolute schedule.
//!
//! Overrun policy (written down, not accidental): a command not in by the deadline is a miss and
//! the previous command is held for the period; a command for an earlier period is counted as a
//! late reply and discarded, never applied out of order; if the plant falls more than a whole
//! period behind its schedule it re-anchors (counted as overruns) rather than bursting.
//!
//! Stages, in the order of a run: [`prepare`] (pin, budget, deadline), [`super::attach`], then
//! per period [`Rig::period`] = faults due → restarts and handshakes → wait → publish →
//! [`Rig::await_reply`] → [`super::ruling::rule`] → step and observe → bookkeeping; finally
//! [`Rig::finish`] (report); dropping the link cleans up on every path.

use super::attach::attach;
use super::clock::Clock;
use super::config::{ControllerSource, Pace, RunConfig};
use super::controller::{Attached, ControllerState};
use super::faults::{Action, Event, FaultPlan, FaultSide};
use super::link::PlantLink;
use super::misses::{self, MissLog, PhaseRecord};
use super::plant_side::{PeriodFaults, PlantSide};
use super::reply::{classify, Verdict};
use super::ruling::{rule, Ruling, Situation};
use super::spool::Spool;
use super::status::{rss_kb, Monitor, Status};
use super::supervisor::SupervisorThread;
use super::telemetry::{self, Trace};
use super::RigError;
use crate::ending::Ending;
use crate::output::timeseries::CsvRows;
use maglev_controller::ControlLaw;
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::observe::{CarReading, Observer};
use maglev_plant::simulation::Simulation;
use maglev_plant::timing::{Arrivals, Delivered, Due, Emulation, Extra, Fate, ReplyPath, Seen};
use maglev_shared::clock::{monotonic_ns, Schedule, Waiting};
use maglev_shared::contract::RunId;
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::Service;
use maglev_shared::latency::{Histograms, LatencyRecorder, Metric, Percentiles};
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::report::{LoopReport, ProcessReport, RunReport, Summary};
use maglev_shared::rt::{self, RtOutcome};
use maglev_shared::scenario::CommandTiming;
use maglev_shared::telemetry::{
    MissCause, Telemetry, FLAG_BACKUP, FLAG_CONTACT, FLAG_FOREIGN, FLAG_HELD, FLAG_LATE_REPLY,
    FLAG_LATE_WAKEUP, FLAG_MISSED, FLAG_OVERRUN, FLAG_REJECTED, FLAG_STAMPS_UNKNOWN, FLAG_ZERO,
    RUN_ENDED, RUN_RUNNING, UNKNOWN_NS,
};
use std::io::Write;
use std::time::Duration;

/// Where a run's records go: the time history (every `every`-th period) and `misses.csv`, each
/// written by a thread of its own.
pub struct Outputs<W> {
    pub timeseries: Option<W>,
    pub every: u64,
    pub misses: Option<Box<dyn Write + Send>>,
}

pub struct RunOutcome {
    pub summary: Summary,
    pub report: RunReport,
    pub latency: Histograms,
    /// (fault, injected at, detected at, recovered at) for the plots.
    pub windows: Vec<(String, f64, Option<f64>, Option<f64>)>,
}

/// The latest fraction of a period a command can act at.
const LAST_INSTANT: f64 = 1.0 - 1e-9;

/// The plant's own budget per period with `--no-physics` (ns).
const NO_PHYSICS_BUDGET_NS: u64 = 5_000;

/// Times a few hundred periods of the plant's own work on the same model — the step and the
/// observation with its time-history row, as the loop does them — to set the default deadline.
fn step_budget_ns(model: &Model) -> Result<u64, RigError> {
    // The physics alone: the run's faults are the rig's business, not the probe's. A run of the
    // probe's length, so that the guideway prepares no more than the probe steps.
    const PERIODS: u64 = 300;
    let mut probe_model = model.clone();
    probe_model.scenario.faults.clear();
    probe_model.steps = probe_model.steps.min(PERIODS);
    let mut probe = ClosedLoop::new(probe_model)?;
    let mut observer = Observer::new(probe.sim(), Some(1));
    let mut costs = Vec::with_capacity(PERIODS as usize);
    for _ in 0..PERIODS {
        if probe.finished() {
            break;
        }
        probe.control();
        let t0 = monotonic_ns();
        probe.step();
        std::hint::black_box(observer.observe(probe.sim()));
        costs.push(monotonic_ns() - t0);
    }
    costs.sort_unstable();
    let p99 = costs.get(costs.len() * 99 / 100).copied().unwrap_or(10_000);
    // Twice the p99 plus the publish and the bookkeeping: 10 µs at the least.
    Ok((2 * p99 + 5_000).max(10_000))
}

/// What the loop needs settled before it starts: the plant pinned and (if asked) real-time,
/// its step budget and the reply deadline.
struct Prepared {
    rt: RtOutcome,
    busy_before: Vec<String>,
    _dma: Option<std::fs::File>,
    step_budget_ns: u64,
    deadline_ns: u64,
}

fn prepare(model: &Model, cfg: &RunConfig) -> Result<Prepared, RigError> {
    let busy_before = if cfg.pace == Pace::Realtime {
        let cores: Vec<usize> = [cfg.plant_core, cfg.controller_core]
            .into_iter()
            .flatten()
            .collect();
        super::busy_cores::warnings(&cores)
    } else {
        Vec::new()
    };
    for w in &busy_before {
        eprintln!("maglev-plant: warning: {w}");
    }
    let mut plant_rt = RtOutcome::default();
    if let Some(core) = cfg.plant_core {
        rt::pin_to_core(core, &mut plant_rt);
    }
    let dma = cfg
        .rt
        .and_then(|(prio, dma)| rt::request_realtime(prio, dma, &mut plant_rt));
    for r in &plant_rt.refusals {
        eprintln!("maglev-plant: {r}");
    }
    // Without physics there is no step to budget for: only the publish and the bookkeeping.
    let step_budget_ns = if cfg.physics {
        step_budget_ns(model)?
    } else {
        NO_PHYSICS_BUDGET_NS
    };
    // In real time the period must hold the plant's own work after the deadline; lockstep
    // has no schedule to keep.
    if cfg.pace == Pace::Realtime && !cfg.allow_overrun {
        let after_deadline = cfg
            .deadline_ns
            .map_or(cfg.period_ns, |d| cfg.period_ns.saturating_sub(d));
        if cfg.period_ns < step_budget_ns
            || cfg.deadline_ns.is_some() && after_deadline < step_budget_ns
        {
            return Err(RigError::Overrun {
                period_us: cfg.period_ns as f64 / 1e3,
                deadline_us: cfg.deadline_ns.map(|d| d as f64 / 1e3),
                budget_us: step_budget_ns as f64 / 1e3,
            });
        }
    }
    let deadline_ns = cfg.deadline_ns.unwrap_or_else(|| {
        cfg.period_ns
            .saturating_sub(step_budget_ns)
            .max(cfg.period_ns / 4)
    });
    Ok(Prepared {
        rt: plant_rt,
        busy_before,
        _dma: dma,
        step_budget_ns,
        deadline_ns,
    })
}

fn waiting_name(w: Waiting) -> String {
    match w {
        Waiting::Sleep => "sleep".into(),
        Waiting::Spin => "spin".into(),
        Waiting::Hybrid { spin_ns } => format!("hybrid (spin {} µs)", spin_ns / 1000),
    }
}

/// How a period's wait for the command ended.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)] // one on the stack per period; a box would allocate in the loop
enum Reply {
    /// This period's command, and when (wall clock, from the period's start) it arrived.
    Answered(Command, Due),
    /// Nothing valid by the deadline (or the controller is not awaited).
    Missed,
    /// Nothing for this period by the deadline, but a late reply to an earlier one that will
    /// act (`arrival`, `next-period`): a slow controller, not a lost one.
    LateOnly,
}

/// What a period's commands have brought so far.
#[derive(Default)]
struct Pending {
    /// This period's answer and when it arrived.
    answer: Option<(Command, Due)>,
    /// A late reply that will act arrived.
    late_acts: bool,
}

/// Everything the loop owns while it runs.
struct Rig<'a, S: Service, C: Clock, W: Write + Send + 'static> {
    cfg: &'a RunConfig,
    clock: C,
    supervisor: SupervisorThread,
    plan: FaultPlan,
    directives: Vec<FaultDirective>,
    setup: ControllerSetup,
    ctl: ControllerState,
    /// The faults the plant carries out on its side of the link (real time, `--fault-side
    /// plant`), and what they do in this period.
    plant_side: Option<PlantSide>,
    period_faults: PeriodFaults,
    first_pid: Option<u32>,
    monitor: Monitor,
    sim: Simulation,
    observer: Observer,
    rows: Option<Spool<CsvRows<W>>>,
    /// Every period's phases, to the writer that explains the misses.
    phases: Spool<MissLog<Box<dyn Write + Send>>>,
    /// This period's stamps and flags.
    trace: Trace,
    /// The sample onlookers get after each period, its run constants filled once.
    telemetry: Telemetry,
    /// Steps that did not converge so far (the verdict so far).
    unconverged: u64,
    contact: bool,
    sample: StateSample,
    /// The plant-side backup law runs in the shadow of the controller, on the same samples.
    backup: ControlLaw,
    backup_cmd: Command,
    /// The commands that arrived and when they act (before the first: the nominal command).
    arrivals: Arrivals,
    /// In lockstep, the controller's timing emulated in simulated time (the command delay and
    /// the timing faults); `None` in real time, where they are real.
    emulation: Option<Emulation>,
    /// In real time, what the plant's side of the link does to the replies (held back, swapped,
    /// repeated, stale ones inserted, skipped while an overrunning controller is busy).
    replies: ReplyPath,
    zero: Command,
    latency: LatencyRecorder<Status>,
    step_cost: hdrhistogram::Histogram<u64>,
    /// What the loop's telemetry publishing costs it each period.
    publish_cost: hdrhistogram::Histogram<u64>,
    schedule: Schedule,
    lp: LoopReport,
    status: Status,
    deadline_ns: u64,
    hold_periods: u64,
    magnets: usize,
    supply_limit_v: f64,
    /// Last: dropped after the controller is stopped, it cleans what the run left in iceoryx2.
    link: PlantLink<S>,
}

/// Runs the scenario over iceoryx2 service type `S` against `clock`, its records into `outputs`.
pub fn run<S: Service, C: Clock, W: Write + Send + 'static>(
    model: Model,
    cfg: &RunConfig,
    clock: C,
    run_id: RunId,
    outputs: Outputs<W>,
) -> Result<(RunOutcome, Option<W>), RigError> {
    let rss_start_kb = rss_kb();
    let prepared = prepare(&model, cfg)?;
    // Started after pinning, so the supervisor (and the controller's fork) inherit the plant's
    // core instead of landing on the controller's.
    let supervisor = SupervisorThread::start::<S>(&run_id)?;
    let setup = model.controller_setup().ok_or(RigError::Uncontrolled)?;
    // In lockstep the plant emulates the timing faults in simulated time; in real time the
    // plant carries them out on its side of the link, or tells the controller to.
    let side = match cfg.pace {
        Pace::Lockstep => FaultSide::Emulated,
        Pace::Realtime => cfg.fault_side,
    };
    let plan = FaultPlan::new(&cfg.faults, model.dt_s, side);
    let (directives, plant_side) = match side {
        FaultSide::Controller => (plan.directives(cfg.fault_seed), None),
        FaultSide::Plant => (
            Vec::new(),
            Some(PlantSide::new(&plan.directives(cfg.fault_seed))),
        ),
        FaultSide::Emulated => (Vec::new(), None),
    };
    let mut link = PlantLink::<S>::create(run_id.clone(), cfg.udp)?;
    // A controller the plant starts over UDP is told the address the socket got.
    let over_udp;
    let cfg = match (&cfg.controller, link.udp_addr()) {
        (ControllerSource::Spawn(spec), Some(addr)) => {
            over_udp = RunConfig {
                controller: ControllerSource::Spawn(spec.over_udp(addr)),
                ..cfg.clone()
            };
            &over_udp
        }
        _ => cfg,
    };
    let ctl = attach(&mut link, &supervisor, cfg, &setup, &directives)?;
    let mut rig = Rig::new(
        model,
        cfg,
        clock,
        link,
        supervisor,
        plan,
        directives,
        setup,
        ctl,
        plant_side,
        &prepared,
        outputs,
        rss_start_kb,
    )?;
    let ended = rig.run_periods()?;
    rig.finish(ended, &prepared)
}

/// A histogram of per-period costs, 1 ns to 10 s.
fn cost_histogram() -> hdrhistogram::Histogram<u64> {
    hdrhistogram::Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds")
}

impl<'a, S: Service, C: Clock, W: Write + Send + 'static> Rig<'a, S, C, W> {
    #[allow(clippy::too_many_arguments)] // the parts of a run, each made by its own stage
    fn new(
        model: Model,
        cfg: &'a RunConfig,
        clock: C,
        link: PlantLink<S>,
        supervisor: SupervisorThread,
        plan: FaultPlan,
        directives: Vec<FaultDirective>,
        setup: ControllerSetup,
        ctl: ControllerState,
        plant_side: Option<PlantSide>,
        prepared: &Prepared,
        outputs: Outputs<W>,
        rss_start_kb: u64,
    ) -> Result<Self, RigError> {
        let Outputs {
            timeseries: csv,
            every,
            misses: misses_csv,
        } = outputs;
        let magnets = model.vehicle.magnets;
        let supply_limit_v = model.control.supply_limit_v;
        let timing = model.scenario.command_timing;
        let emulation = match cfg.pace {
            Pace::Lockstep => Some(Emulation::new(
                model.scenario.command_delay_s,
                model.dt_s,
                &cfg.faults,
                cfg.fault_seed,
                true,
            )?),
            Pace::Realtime => None,
        };
        let telemetry = telemetry::for_run(&model, cfg.period_ns);
        let causes = misses::cause_counts();
        let phases = Spool::new(
            MissLog::new(
                misses_csv.unwrap_or_else(|| Box::new(std::io::sink())),
                prepared.deadline_ns,
                causes.clone(),
            ),
            misses::WORDS,
            "phases",
        )?;
        let sim = Simulation::new(model);
        let mut observer = Observer::new(&sim, csv.is_some().then_some(every));
        let mut rows = match csv {
            Some(w) => {
                let layout = observer.layout();
                let csv = CsvRows::of(w, &layout)?;
                Some(Spool::new(csv, layout.words(), "timeseries")?)
            }
            None => None,
        };
        if let (Some(row), Some(w)) = (observer.observe(&sim), rows.as_mut()) {
            w.push(row)?;
        }
        let mut sample = StateSample::default();
        let backup = ControlLaw::new(&setup)?;
        let mut held = Command::default();
        sim.sample(&mut sample);
        backup.clone().update(&sample, &mut held);
        // None for a controller over UDP that the plant did not start (its pid is a claim).
        let first_pid = ctl.pid;
        let monitor = Monitor::new(rss_start_kb, first_pid.unwrap_or(0), causes.clone());
        let start = clock.now_ns() + 1_000_000;
        let latency = LatencyRecorder::new(
            cfg.latency_log.as_deref(),
            Some(monitor.on_interval(cfg.status)),
            start,
        )?;
        Ok(Self {
            lp: LoopReport {
                period_ns: cfg.period_ns,
                deadline_ns: prepared.deadline_ns,
                step_budget_ns: prepared.step_budget_ns,
                pace: cfg.pace.name().into(),
                waiting: waiting_name(cfg.waiting),
                command_timing: timing.name().into(),
                ..LoopReport::default()
            },
            status: Status {
                gap_min_m: f64::INFINITY,
                ..Status::default()
            },
            deadline_ns: prepared.deadline_ns,
            hold_periods: cfg.hold_ns / cfg.period_ns.max(1),
            schedule: Schedule::starting_at(start, cfg.period_ns),
            step_cost: cost_histogram(),
            publish_cost: cost_histogram(),
            zero: Command {
                magnets: magnets as u32,
                ..Command::default()
            },
            backup_cmd: Command::default(),
            cfg,
            clock,
            link,
            supervisor,
            plan,
            directives,
            setup,
            ctl,
            plant_side,
            period_faults: PeriodFaults::default(),
            first_pid,
            monitor,
            sim,
            observer,
            rows,
            phases,
            trace: Trace::default(),
            telemetry,
            unconverged: 0,
            contact: false,
            sample,
            backup,
            arrivals: Arrivals::new(timing, &held),
            emulation,
            replies: ReplyPath::default(),
            latency,
            magnets,
            supply_limit_v,
        })
    }

    /// Every period until the scenario ends or a stop is asked for; how the run ended.
    fn run_periods(&mut self) -> Result<&'static str, RigError> {
        let usage = rt::thread_usage();
        let ended = self.run_until_done();
        self.lp.loop_thread = rt::thread_usage().since(&usage);
        #[cfg(test)]
        tests::loop_ended();
        ended
    }

    fn run_until_done(&mut self) -> Result<&'static str, RigError> {
        while !self.sim.finished() {
            if rt::stop_requested() {
                return Ok("interrupted");
            }
            #[cfg(test)]
            if self.lp.cycles == tests::WARM_PERIODS {
                tests::loop_warm();
            }
            self.period()?;
        }
        Ok("completed")
    }

    fn period(&mut self) -> Result<(), RigError> {
        let period_start = self.schedule.current_ns();
        let seq = self.sim.step_index();
        let t_s = self.sim.time_s();
        self.trace = Trace::starting(period_start);
        self.inject_faults(seq);
        self.collect_restart();
        if self.ctl.waiting() {
            self.restart_failed(seq, t_s);
        }
        let handshake = self.link.poll_handshake()?;
        if let Some(Attached(pid)) =
            self.ctl
                .on_handshake(handshake, &mut self.link, &self.setup, &self.directives)?
        {
            self.monitor.set_controller(pid);
        }
        if self.cfg.pace == Pace::Realtime {
            self.trace.phases.wait_ns = self.clock.now_ns();
            let woke = self.clock.wait_until(period_start);
            self.trace.phases.woke_ns = woke;
            self.latency
                .record(Metric::WakeupLate, woke.saturating_sub(period_start));
        }
        if let Some(p) = self.plant_side.as_mut() {
            let pid = self.ctl.awaited().then_some(self.ctl.pid).flatten();
            self.period_faults = p.period(seq, self.clock.now_ns(), pid);
            self.plan
                .acted(self.period_faults.stalled, seq, t_s, self.clock.now_ns());
        }
        self.sim.sample(&mut self.sample);
        // When the next sample is due, so that a controller may sleep until just before it.
        self.sample.next_ns = match self.cfg.pace {
            Pace::Realtime => period_start + self.cfg.period_ns,
            Pace::Lockstep => 0,
        };
        let fate = self.emulation.as_mut().map(|e| e.fate(seq));
        let reply = if matches!(fate, Some(Fate::Stalled | Fate::Busy)) {
            // An emulated stall or overrun: the controller does not read this sample at all.
            self.miss(true);
            Reply::Missed
        } else {
            // What came in since the last period, before this sample exists: late replies
            // (which act as they arrived), and no answer to it yet: one would be premature.
            let mut pending = Pending::default();
            self.take_commands(seq, t_s, period_start, None, &mut pending)?;
            let sent = self.link.publish_state(&mut self.sample, self.cfg.notify)?;
            self.trace.phases.sample_sent_ns = sent;
            let reply_deadline = match self.cfg.pace {
                Pace::Realtime => period_start + self.deadline_ns,
                Pace::Lockstep => sent + self.cfg.lockstep_timeout.as_nanos() as u64,
            };
            let late_wakeup = self.cfg.pace == Pace::Realtime && sent >= reply_deadline;
            self.lp.late_wakeups += u64::from(late_wakeup);
            if late_wakeup {
                self.trace.set(FLAG_LATE_WAKEUP);
            }
            self.await_reply(
                seq,
                t_s,
                period_start,
                sent,
                reply_deadline,
                late_wakeup,
                pending,
            )?
        };
        let reply = self.arrive(reply, fate, seq, t_s);
        let ruling = self.account(reply, seq, t_s);
        self.step(ruling, seq)?;
        self.close_period(seq, t_s)
    }

    /// Counts a deadline miss of this period (once), and whether the plant knows a fault or a
    /// lost controller caused it.
    fn miss(&mut self, faulted: bool) {
        if !self.trace.has(FLAG_MISSED) {
            self.lp.deadline_misses += 1;
            self.trace.set(FLAG_MISSED);
        }
        self.trace.faulted |= faulted;
    }

    /// The period's trace to the misses' writer and its telemetry to onlookers.
    fn close_period(&mut self, seq: u64, t_s: f64) -> Result<(), RigError> {
        let trace = self.trace;
        self.phases.push(&PhaseRecord::Period {
            seq,
            t_s,
            phases: trace.phases,
            flags: trace.flags,
            faulted: trace.faulted,
        })?;
        let verdict = self.verdict_so_far();
        let t = &mut self.telemetry;
        t.seq = seq;
        t.phases = trace.phases;
        t.flags = trace.flags;
        t.state = RUN_RUNNING;
        (t.faults_active, t.fault_entries_active) = self.plan.active(seq);
        t.verdict = verdict;
        t.misses_total = self.lp.deadline_misses;
        t.late_replies_total = self.lp.late_replies;
        t.rejected_total = self.lp.rejected_commands;
        t.foreign_total = self.lp.foreign_commands + self.link.datagram_counts().foreign;
        self.publish_telemetry();
        Ok(())
    }

    fn publish_telemetry(&mut self) {
        let t0 = self.clock.now_ns();
        let sent = self.link.publish_telemetry(&self.telemetry);
        let _ = self
            .publish_cost
            .record(self.clock.now_ns().saturating_sub(t0).max(1));
        if sent {
            self.lp.telemetry_published += 1;
        } else {
            self.lp.telemetry_failed += 1;
        }
    }

    /// The exit status the run would end with now (README, "Exit status").
    fn verdict_so_far(&self) -> u32 {
        let lost = self.ctl.lost && !self.ctl.attached;
        let unconverged = self.unconverged as f64
            > crate::ending::UNCONVERGED_LIMIT * self.lp.cycles.max(1) as f64;
        let ending = if self.contact {
            Ending::Contact
        } else if lost {
            Ending::ControllerLost
        } else if unconverged {
            Ending::Unconverged
        } else {
            Ending::Ok
        };
        u32::from(ending.code())
    }

    /// Sends the period's reply on its way: at its wall-clock arrival in real time, at its
    /// emulated one in lockstep (where a dropped or corrupt reply counts as missed).
    fn arrive(&mut self, reply: Reply, fate: Option<Fate>, seq: u64, t_s: f64) -> Reply {
        let Reply::Answered(cmd, arrived) = reply else {
            return reply;
        };
        // On the plant's side of the link, a reply that arrived is held back, dropped, altered,
        // swapped or repeated as the schedule says, exactly as the emulation does in simulated
        // time.
        let fate = match fate.or_else(|| self.plant_fate(arrived, seq, t_s)) {
            // Held back past its deadline, it reaches a plant that stopped waiting: read, and
            // acting, at the next period's start, as a reply that came that late would.
            Some(Fate::Arrives(due, x))
                if due > arrived
                    && due.period == seq
                    && due.fraction > self.deadline_fraction() =>
            {
                Fate::Arrives(Due::start_of(seq + 1), x)
            }
            f => f.unwrap_or(Fate::Arrives(arrived, Extra::None)),
        };
        let before = (self.arrivals.duplicates, self.arrivals.out_of_order);
        let delivered = match self.emulation.as_mut() {
            Some(e) => e.deliver(fate, &cmd, &mut self.arrivals),
            None => self.replies.deliver(fate, &cmd, &mut self.arrivals),
        };
        self.sequence_events(before, seq, t_s);
        match fate {
            Fate::Arrives(_, _) if delivered == Delivered::Duplicate => {
                self.miss(true);
                return Reply::Missed;
            }
            Fate::Arrives(due, _) => {
                // Held back by the plant past its deadline, in real time: as late as a reply
                // that came that late (a slow controller, not a lost one). One the plant did
                // not hold back was answered, however late the plant itself woke.
                if self.plant_side.is_some() && due > arrived && due.period > seq {
                    self.lp.late_replies += 1;
                    self.trace.set(FLAG_LATE_REPLY);
                    self.miss(true);
                    self.lp.misses_excluding_late_wakeups += 1;
                    return Reply::LateOnly;
                }
            }
            Fate::Corrupt => {
                self.lp.rejected_commands += 1;
                self.trace.set(FLAG_REJECTED);
                self.plan
                    .event(Event::Rejected, seq, t_s, self.clock.now_ns());
                self.miss(true);
                return Reply::Missed;
            }
            Fate::Dropped | Fate::Stalled | Fate::Busy | Fate::Held => {
                self.miss(true);
                return Reply::Missed;
            }
        }
        reply
    }

    /// The plant's receiver saw duplicates or commands out of order since `before` (its
    /// counts then): each is an event of the fault plan.
    fn sequence_events(&mut self, before: (u64, u64), seq: u64, t_s: f64) {
        let now = self.clock.now_ns();
        for _ in before.0..self.arrivals.duplicates {
            self.trace.set(FLAG_REJECTED);
            self.plan.event(Event::Duplicate, seq, t_s, now);
        }
        for _ in before.1..self.arrivals.out_of_order {
            self.plan.event(Event::OutOfOrder, seq, t_s, now);
        }
    }

    /// What the plant's side of the link does to this period's reply (None when it does not
    /// carry out the faults).
    /// The reply deadline as a fraction of the period.
    fn deadline_fraction(&self) -> f64 {
        self.deadline_ns as f64 / self.cfg.period_ns as f64
    }

    fn plant_fate(&mut self, arrived: Due, seq: u64, t_s: f64) -> Option<Fate> {
        self.plant_side.as_ref()?;
        let m = self.period_faults.reply;
        if m.acted_by != 0 {
            self.plan.acted(m.acted_by, seq, t_s, self.clock.now_ns());
        }
        let period_s = self.cfg.period_ns as f64 * 1e-9;
        Some(self.replies.fate(seq, &m, arrived.fraction, period_s))
    }

    /// The supervisor's faults due at this period (kill, restart).
    fn inject_faults(&mut self, seq: u64) {
        // Collected (the plan is changed below): a period with no fault action collects nothing
        // and allocates nothing; only a fault's own period may.
        for (i, action) in self.plan.actions_at(seq).collect::<Vec<_>>() {
            let now = self.clock.now_ns();
            match action {
                Action::Kill => {
                    if let Some(c) = self.ctl.child.as_ref() {
                        c.signal(libc::SIGKILL);
                        self.plan.mark_acted(i);
                    } else if let Some(pid) = self.ctl.pid.filter(|_| self.ctl.awaited()) {
                        // A controller started by hand: the pid of its Hello, checked to be
                        // the process that sent it.
                        // SAFETY: a signal to the admitted controller's process.
                        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
                        self.plan.mark_acted(i);
                    }
                }
                Action::Restart => {
                    if let ControllerSource::Spawn(spec) = &self.cfg.controller {
                        if let Some(c) = self.ctl.child.as_mut() {
                            if c.exited().is_none() {
                                c.signal(libc::SIGKILL);
                            }
                        }
                        if self.link.udp_addr().is_some() {
                            // Over UDP the dead process held no iceoryx2 ports to free.
                            self.supervisor.request_spawn(spec);
                        } else {
                            self.supervisor.request_respawn(spec, &self.link.run);
                        }
                        self.ctl.pending_restart = Some(i);
                    }
                }
            }
            self.plan.set_injected_ns(i, now);
        }
        self.plan.mark_injections(seq, self.clock.now_ns());
    }

    /// A restarted controller's process, once the supervisor has started it.
    fn collect_restart(&mut self) {
        match self.supervisor.poll_spawned() {
            Some(Ok((c, started_ns))) => {
                if let Some(i) = self.ctl.pending_restart.take() {
                    self.plan.set_injected_ns(i, started_ns);
                }
                // The old process (already killed) is reaped as it is dropped.
                self.ctl.install_child(c);
            }
            Some(Err(e)) => eprintln!("maglev-plant: restart failed: {e}"),
            None => {}
        }
    }

    /// A restarted controller that exited before attaching: reported as what it is.
    fn restart_failed(&mut self, seq: u64, t_s: f64) {
        if let Some((pid, status)) = self.ctl.exited_unattached() {
            eprintln!(
                "maglev-plant: the restarted controller (pid {pid}) exited before it attached ({status}); its messages above say why"
            );
            self.plan
                .event(Event::RestartFailed, seq, t_s, self.clock.now_ns());
        }
    }

    /// Takes every command waiting. Only the admitted controller's are considered (others are
    /// counted as foreign and touch nothing); `sent` is when this period's sample was
    /// published, `None` before it is (when an answer to it can only be premature).
    fn take_commands(
        &mut self,
        seq: u64,
        t_s: f64,
        period_start: u64,
        sent: Option<u64>,
        pending: &mut Pending,
    ) -> Result<(), RigError> {
        let period_ns = self.cfg.period_ns as f64;
        while let Some(received) = self.link.next_command()? {
            if !self.ctl.is_admitted(&received.sender) {
                self.lp.foreign_commands += 1;
                self.status.foreign_commands = self.lp.foreign_commands;
                self.trace.set(FLAG_FOREIGN);
                continue;
            }
            let c = received.value;
            let now = self.clock.now_ns();
            // Where in the schedule it arrived (a reply read late is dated when read).
            let arrived = Due::after(seq, now.saturating_sub(period_start) as f64 / period_ns);
            let verdict = classify(
                &c,
                seq,
                pending.answer.is_some(),
                self.magnets,
                self.supply_limit_v,
            );
            match (verdict, sent) {
                (Verdict::Answer, Some(_)) => {
                    // Accepted by its deadline, so within its period (if the plant itself
                    // woke late, at the period's end).
                    let within = Due {
                        period: seq,
                        fraction: if arrived.period == seq {
                            arrived.fraction
                        } else {
                            LAST_INSTANT
                        },
                    };
                    pending.answer = Some((c, within));
                    let p = &mut self.trace.phases;
                    (p.ctrl_received_ns, p.ctrl_sent_ns, p.command_seen_ns) =
                        (c.received_ns, c.sent_ns, now);
                    self.record_latency();
                }
                (Verdict::Late, _) => {
                    let before = (self.arrivals.duplicates, self.arrivals.out_of_order);
                    let seen = self.arrivals.arrive(arrived, &c);
                    if seen == Seen::New
                        && pending
                            .answer
                            .is_some_and(|(a, _)| a.answers_seq > c.answers_seq)
                    {
                        // After this period's answer, not yet delivered: out of order all the
                        // same.
                        self.arrivals.out_of_order += 1;
                    }
                    self.sequence_events(before, seq, t_s);
                    if seen == Seen::Duplicate {
                        // A repetition or an insertion: never a late reply, never acts.
                        continue;
                    }
                    self.lp.late_replies += 1;
                    self.trace.set(FLAG_LATE_REPLY);
                    self.phases.push(&PhaseRecord::LateReply {
                        answers_seq: c.answers_seq,
                        ctrl_received_ns: c.received_ns,
                        ctrl_sent_ns: c.sent_ns,
                        seen_ns: now,
                    })?;
                    self.plan.event(Event::LateReply, seq, t_s, now);
                    pending.late_acts |= self.arrivals.timing() != CommandTiming::PeriodStart;
                }
                (Verdict::Invalid, _) => {
                    self.lp.rejected_commands += 1;
                    self.trace.set(FLAG_REJECTED);
                    self.plan.event(Event::Rejected, seq, t_s, now);
                }
                (Verdict::Answer, None) => self.lp.premature_commands += 1,
                (Verdict::Unexpected, _) if c.answers_seq > seq => self.lp.premature_commands += 1,
                (Verdict::Unexpected, _) => {
                    // A second answer to this period: a duplicate of its sequence number.
                    self.arrivals.duplicates += 1;
                    self.trace.set(FLAG_REJECTED);
                    self.plan.event(Event::Duplicate, seq, t_s, now);
                }
            }
        }
        Ok(())
    }

    /// Takes every command that arrives until this period is answered or its deadline passes.
    #[allow(clippy::too_many_arguments)] // the period's instants, each from its own stage
    fn await_reply(
        &mut self,
        seq: u64,
        t_s: f64,
        period_start: u64,
        sent: u64,
        reply_deadline: u64,
        late_wakeup: bool,
        mut pending: Pending,
    ) -> Result<Reply, RigError> {
        let awaiting = self.ctl.awaited();
        loop {
            self.take_commands(seq, t_s, period_start, Some(sent), &mut pending)?;
            if pending.answer.is_some() || !awaiting {
                break;
            }
            if self.clock.now_ns() >= reply_deadline {
                if self.cfg.pace == Pace::Lockstep {
                    return Err(RigError::ControllerLost(self.cfg.lockstep_timeout));
                }
                self.miss(false);
                self.lp.misses_excluding_late_wakeups += u64::from(!late_wakeup);
                break;
            }
            std::hint::spin_loop();
        }
        Ok(match pending.answer {
            Some((c, arrived)) => Reply::Answered(c, arrived),
            None if pending.late_acts => Reply::LateOnly,
            None => Reply::Missed,
        })
    }

    /// The answered round trip's legs into the histograms; a leg whose stamps cannot be
    /// trusted is left out and counted, never recorded as a made-up duration.
    fn record_latency(&mut self) {
        let legs = self.trace.phases.legs();
        let l = &mut self.latency;
        l.record(Metric::RoundTrip, legs.round_trip_ns);
        if legs.compute_ns == UNKNOWN_NS {
            self.lp.unknown_stamps += 1;
            self.trace.set(FLAG_STAMPS_UNKNOWN);
            return;
        }
        l.record(Metric::PlantToController, legs.plant_to_controller_ns);
        l.record(Metric::ControllerCompute, legs.compute_ns);
        l.record(Metric::ControllerToPlant, legs.controller_to_plant_ns);
    }

    /// Books the period's reply against the controller and the fault plan, and rules on which
    /// command acts.
    fn account(&mut self, reply: Reply, seq: u64, t_s: f64) -> Ruling {
        let now = self.clock.now_ns();
        // A late reply that acts is a sign of life as good as an answer (the deadline miss is
        // counted all the same).
        let answered = matches!(reply, Reply::Answered(..) | Reply::LateOnly);
        if answered {
            self.ctl.consecutive_misses = 0;
            if matches!(reply, Reply::Answered(..)) {
                self.ctl.on_applied();
            }
            self.plan.event(Event::Applied, seq, t_s, now);
        } else {
            self.ctl.consecutive_misses += 1;
            if self.ctl.awaited() {
                self.plan.event(Event::Miss, seq, t_s, now);
                if self.ctl.is_gone(self.supervisor.peer_watch()) {
                    self.ctl.mark_lost();
                    self.trace.faulted = true;
                    self.plan.event(Event::Lost, seq, t_s, now);
                    self.supervisor.request_cleanup(&self.link.run);
                } else if self.ctl.consecutive_misses == self.cfg.lost_after {
                    self.plan.event(Event::Stalled, seq, t_s, now);
                }
            }
        }
        if self.trace.has(FLAG_MISSED) && !self.trace.faulted {
            // A fault the controller carries out, or a stopped or killed controller: the
            // schedule says whose doing the miss is (the plant's own reply faults said so above).
            self.trace.faulted = self.plan.blames_miss(seq);
        }
        // The shadow backup law sees every sample, so it is ready when needed.
        self.backup.update(&self.sample, &mut self.backup_cmd);
        let situation = Situation {
            answered,
            lost: self.ctl.lost
                || !self.ctl.attached
                || self.ctl.consecutive_misses >= self.cfg.lost_after,
            consecutive_misses: self.ctl.consecutive_misses,
        };
        let ruling = rule(situation, self.hold_periods, self.cfg.on_loss);
        self.trace.set(match ruling {
            Ruling::Controller => 0,
            Ruling::Held => FLAG_HELD,
            Ruling::Backup => FLAG_BACKUP,
            Ruling::Zero => FLAG_ZERO,
        });
        self.lp.held_periods += u64::from(ruling == Ruling::Held);
        self.lp.backup_periods += u64::from(ruling == Ruling::Backup);
        self.lp.zero_periods += u64::from(ruling == Ruling::Zero);
        ruling
    }

    /// Steps the physics with the ruling's command, observes, and advances the schedule.
    fn step(&mut self, ruling: Ruling, seq: u64) -> Result<(), RigError> {
        let t0 = self.clock.now_ns();
        self.trace.phases.step_start_ns = t0;
        // The controller's commands act as they arrived; a degraded mode overrides them.
        let override_cmd = match ruling {
            Ruling::Controller | Ruling::Held => None,
            Ruling::Backup => Some(&self.backup_cmd),
            Ruling::Zero => Some(&self.zero),
        };
        if let Some(c) = override_cmd {
            self.arrivals.overridden(seq, c);
        }
        if self.cfg.physics {
            match override_cmd {
                Some(c) => self.sim.step(c),
                None => self.sim.step_drive(self.arrivals.drive(seq)),
            };
            if let (Some(row), Some(w)) = (self.observer.observe(&self.sim), self.rows.as_mut()) {
                w.push(row)?;
            }
        } else {
            if override_cmd.is_none() {
                self.arrivals.drive(seq);
            }
            self.sim.step_frozen();
        }
        let t1 = self.clock.now_ns();
        self.trace.phases.step_done_ns = t1;
        let _ = self.step_cost.record(t1 - t0);
        let reading = CarReading::of(&self.sim);
        if let Some(r) = reading.as_ref() {
            self.plan.observe(seq + 1, r.gap_z_min, r.a_l, r.contact);
            self.status.gap_min_m = self.status.gap_min_m.min(r.gap_z_min);
            if r.contact {
                self.contact = true;
                self.trace.set(FLAG_CONTACT);
            }
        }
        self.unconverged += u64::from(!self.sim.last_step().converged);
        telemetry::fill_physics(&mut self.telemetry, &self.sim, reading.as_ref());
        self.lp.cycles += 1;
        self.status.cycles = self.lp.cycles;
        self.status.t_sim_s = self.sim.time_s();
        self.status.misses = self.lp.deadline_misses;
        self.status.late_replies = self.lp.late_replies;
        self.latency.tick(t1, self.status);
        let overruns = self.schedule.overruns;
        self.schedule.advance(t1);
        if self.schedule.overruns > overruns {
            self.trace.set(FLAG_OVERRUN);
        }
        Ok(())
    }

    /// Ends the run: the controller told and stopped, the latency log closed, the report
    /// assembled, the run's iceoryx2 files cleaned.
    fn finish(self, ended: &str, prepared: &Prepared) -> Result<(RunOutcome, Option<W>), RigError> {
        let Rig {
            mut link,
            mut ctl,
            supervisor,
            mut lp,
            latency,
            status,
            schedule,
            step_cost,
            publish_cost,
            observer,
            rows,
            sim,
            plan,
            monitor,
            cfg,
            clock,
            first_pid,
            arrivals,
            plant_side,
            phases,
            mut telemetry,
            ..
        } = self;
        // A controller stopped by a stall is resumed, so it can read the shutdown.
        drop(plant_side);
        link.send_shutdown();
        if let Some(c) = ctl.child.as_mut() {
            // It exits on the shutdown sample; one that does not is stopped.
            let _ = c.wait_or_stop(Duration::from_millis(500), Duration::from_millis(500));
        }
        lp.overruns = schedule.overruns;
        lp.late_applied = arrivals.late_applied;
        lp.late_discarded = arrivals.late_discarded;
        lp.duplicate_commands = arrivals.duplicates;
        lp.out_of_order_commands = arrivals.out_of_order;
        lp.controller_restarts = ctl.restarts;
        lp.refused_greetings = ctl.refused;
        let d = link.datagram_counts();
        (
            lp.malformed_datagrams,
            lp.unsent_datagrams,
            lp.dropped_datagrams,
        ) = (d.malformed, d.unsent, d.dropped);
        lp.foreign_commands += d.foreign;
        lp.transport = if link.udp_addr().is_some() {
            "udp"
        } else {
            "iceoryx2"
        }
        .into();
        let totals = latency.finish(clock.now_ns(), status)?;
        lp.round_trip_ns = totals.percentiles(Metric::RoundTrip);
        lp.plant_to_controller_ns = totals.percentiles(Metric::PlantToController);
        lp.controller_compute_ns = totals.percentiles(Metric::ControllerCompute);
        lp.controller_to_plant_ns = totals.percentiles(Metric::ControllerToPlant);
        lp.wakeup_late_ns = totals.percentiles(Metric::WakeupLate);
        lp.plant_step_ns = Percentiles::of(&step_cost);
        lp.telemetry_publish_ns = Percentiles::of(&publish_cost);
        lp.plant_steps_over_200us = step_cost.count_between(200_001, u64::MAX);
        let summary = observer.finish(&sim);
        let csv = match rows {
            Some(s) => {
                lp.timeseries_waits = s.waits;
                Some(s.finish()?)
            }
            None => None,
        };
        let misses = phases.finish()?;
        lp.misses_by_cause = MissCause::ALL
            .iter()
            .map(|c| (c.name().to_string(), misses.by_cause[c.index()]))
            .collect();
        let faults = plan.records();
        // The last sample onlookers get: the run has ended, with the verdict the command will
        // give (the same judgement).
        let ending = crate::ending::of_crossing(
            &summary,
            ended == "interrupted",
            crate::ending::controller_lost(&faults),
            cfg.allow_contact,
        );
        telemetry.state = RUN_ENDED;
        telemetry.verdict = u32::from(ending.code());
        telemetry.faults_active = 0;
        telemetry.fault_entries_active = 0;
        if link.publish_telemetry(&telemetry) {
            lp.telemetry_published += 1;
        } else {
            lp.telemetry_failed += 1;
        }
        let report = RunReport {
            run_id: link.run.to_string(),
            loop_: lp,
            vehicle: summary.vehicle.clone(),
            faults,
            processes: ProcessReport {
                plant_pid: std::process::id(),
                controller_pid: first_pid,
                plant_core: cfg.plant_core,
                controller_core: cfg.controller_core,
                plant_rt: prepared.rt.clone(),
                busy_before: prepared.busy_before.clone(),
            },
            ended: ended.into(),
            // Judged by the command, which knows what is allowed.
            verdict: String::new(),
            exit_status: 0,
            duration_s: sim.time_s(),
            memory: monitor.memory(),
        };
        // The controller first (stopped and reaped), so that dropping the link (last) finds
        // it dead and cleans what it left.
        drop(ctl);
        drop(supervisor);
        drop(link);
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::clock::WallClock;
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// Counts every allocation per thread (this test binary's allocator).
    struct Counting;

    thread_local! {
        static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    }

    // SAFETY: forwards to the system allocator; the count is a thread-local without drop.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static ALLOCATOR: Counting = Counting;

    /// Allocations made so far by the calling thread.
    pub fn allocations() -> u64 {
        ALLOCATIONS.with(Cell::get)
    }

    /// Periods the loop runs before its allocations are counted (first sends, first receives).
    pub const WARM_PERIODS: u64 = 20;
    /// The loop thread's allocations from its `WARM_PERIODS`-th period to its end.
    pub static LOOP_ALLOCATIONS: AtomicU64 = AtomicU64::new(u64::MAX);
    thread_local! {
        static AT_WARM: Cell<Option<u64>> = const { Cell::new(None) };
    }

    /// The loop reached `WARM_PERIODS`: counting starts.
    pub fn loop_warm() {
        AT_WARM.with(|w| w.set(Some(allocations())));
    }

    /// The loop ended: its allocations since warm go to `LOOP_ALLOCATIONS`.
    pub fn loop_ended() {
        if let Some(a) = AT_WARM.with(Cell::take) {
            LOOP_ALLOCATIONS.store(allocations() - a, Ordering::Relaxed);
        }
    }
    use crate::rig::{ControllerSource, OnLoss, Pace, RunConfig};
    use maglev_controller::client::{self, ClientConfig, Outcome};
    use maglev_shared::ipc::Local;
    use maglev_shared::scenario::Scenario;

    fn config(pace: Pace) -> RunConfig {
        RunConfig {
            period_ns: 1_000_000,
            deadline_ns: None,
            pace,
            admit_pid: None,
            waiting: Waiting::Hybrid { spin_ns: 200_000 },
            controller: ControllerSource::External,
            notify: true,
            plant_core: None,
            controller_core: None,
            rt: None,
            connect_timeout: Duration::from_secs(10),
            lockstep_timeout: Duration::from_secs(10),
            status: false,
            latency_log: None,
            faults: Vec::new(),
            fault_seed: 1,
            lost_after: 10,
            on_loss: OnLoss::HoldThenBackup,
            hold_ns: 20_000_000,
            physics: true,
            allow_overrun: false,
            fault_side: FaultSide::Plant,
            allow_contact: false,
            udp: None,
        }
    }

    /// A whole loop in one process: the rig and the controller's client on iceoryx2's
    /// process-local service, the client in a thread of its own.
    fn run_in_process(tag: &str, pace: Pace) -> (RunOutcome, Vec<u8>) {
        run_in_process_for(tag, pace, 0.3, Vec::new()).0
    }

    /// A loop of `duration_s` with `faults`; also the loop thread's allocations once warm.
    fn run_in_process_for(
        tag: &str,
        pace: Pace,
        duration_s: f64,
        faults: Vec<maglev_shared::faults::Fault>,
    ) -> ((RunOutcome, Vec<u8>), u64) {
        // One loop at a time: two spinning loops on two cores would measure each other.
        static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let scenario = Scenario {
            spans: 3,
            duration_s: Some(duration_s),
            ..Scenario::default()
        };
        let model = Model::build(&scenario).unwrap();
        let run_id = RunId::new(&format!("inproc-{tag}-{}", std::process::id())).unwrap();
        let client_cfg = ClientConfig {
            plant: client::PlantAt::Run(run_id.clone()),
            wait: client::Wait::Spin,
            realtime: false,
            before_send: None,
            connect_timeout: Duration::from_secs(10),
            silence: Duration::from_secs(1),
            plant_pid: None,
        };
        let controller = std::thread::spawn(move || client::run::<Local>(&client_cfg));
        let mut cfg = config(pace);
        cfg.faults = faults;
        let clock = WallClock(cfg.waiting);
        let (outcome, csv) = super::run::<Local, _, _>(
            model,
            &cfg,
            clock,
            run_id,
            Outputs {
                timeseries: Some(Vec::new()),
                every: 1,
                misses: None,
            },
        )
        .unwrap();
        assert_eq!(
            controller.join().unwrap().unwrap(),
            Outcome::Ended,
            "the client ends with the run"
        );
        // Read under the lock: the next loop resets it.
        let allocations = LOOP_ALLOCATIONS.swap(u64::MAX, Ordering::Relaxed);
        ((outcome, csv.unwrap()), allocations)
    }

    #[test]
    fn once_running_the_loop_allocates_only_iceoryx2s_loans_faults_and_misses_included() {
        use maglev_shared::faults::Fault;
        // 1.5 s: a latency interval handed over, chunks of rows and phases shipped to their
        // writers, a plant-side delay's misses and late replies, drops. (No stall: in one
        // process its SIGSTOP would stop the test itself.)
        let faults = vec![
            "delay@0.6-0.8:300us-2ms".parse::<Fault>().unwrap(),
            "drop@0.9-1.1:0.3".parse().unwrap(),
        ];
        let ((outcome, _), allocations) = run_in_process_for("alloc", Pace::Realtime, 1.5, faults);
        let l = &outcome.report.loop_;
        assert_eq!(l.cycles, 1500);
        assert!(l.deadline_misses > 0 && l.late_replies > 0, "{l:?}");
        // iceoryx2 0.10's `loan_uninit` allocates one Arc per sample (its
        // ChunkMutSharedState): the state and the telemetry, two a period. Anything more is
        // the loop's own.
        let loans = 2 * (l.cycles - WARM_PERIODS);
        assert_eq!(
            allocations, loans,
            "the loop thread allocated besides iceoryx2's loans once warm: {l:?}"
        );
    }

    #[test]
    fn a_whole_lockstep_loop_in_one_process_equals_the_offline_run() {
        let (outcome, csv) = run_in_process("lockstep", Pace::Lockstep);
        let l = &outcome.report.loop_;
        assert_eq!(l.cycles, 300);
        assert_eq!((l.deadline_misses, l.rejected_commands), (0, 0));
        assert_eq!(outcome.report.ended, "completed");
        let offline = ClosedLoop::summary(
            Model::build(&Scenario {
                spans: 3,
                duration_s: Some(0.3),
                ..Scenario::default()
            })
            .unwrap(),
        )
        .unwrap();
        assert_eq!(
            outcome.summary, offline,
            "lockstep over iceoryx2 = in-process"
        );
        let text = String::from_utf8(csv).unwrap();
        assert_eq!(
            text.lines().count(),
            1 + 301,
            "a header, t = 0, and a row a period"
        );
    }

    #[test]
    fn a_real_time_loop_in_one_process_is_paced_and_answered() {
        let started = std::time::Instant::now();
        let (outcome, _) = run_in_process("realtime", Pace::Realtime);
        let l = &outcome.report.loop_;
        assert_eq!(l.cycles, 300);
        assert!(
            started.elapsed() >= Duration::from_millis(300),
            "300 periods of 1 ms took {:?}",
            started.elapsed()
        );
        // The machine may steal a few periods; the controller answers the rest.
        assert!(l.round_trip_ns.count + l.deadline_misses >= 300, "{l:?}");
        assert!(l.round_trip_ns.count > 200, "{l:?}");
    }
}
