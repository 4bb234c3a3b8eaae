//! `maglev-plant run`: flags → a [`RunConfig`], the loop, and its outputs.

use crate::cli::{
    ControllerArg, ControllerWaitArg, FaultSideArg, OnLossArg, PaceArg, RunArgs, TransportArg,
    WaitingArg,
};
use crate::ending::{self, Ending};
use crate::output::RunDir;
use crate::rig::clock::WallClock;
use crate::rig::faults::FaultSide;
use crate::rig::supervisor::ControllerSpec;
use crate::rig::{self, ControllerSource, OnLoss, Pace, RunConfig};
use anyhow::{bail, Context, Result};
use maglev_shared::clock::Waiting;
use maglev_shared::contract::RunId;
use maglev_shared::faults::Fault;
use maglev_shared::ipc::Ipc;
use maglev_shared::scenario::{Scenario, VehicleKind};

pub fn run(args: RunArgs) -> Result<Ending> {
    let scenario = scenario(&args)?;
    let run_id = match &args.run_id {
        Some(id) => RunId::new(id)?,
        None => RunId::generate(),
    };
    let model = if args.allow_unstable {
        crate::inputs::model_unchecked(&scenario)?
    } else {
        crate::inputs::model(&scenario)?
    };
    // Everything is checked before anything is written.
    let mut cfg = config(&args, &scenario, &run_id)?;
    let viewer_bin = args.scope.then(super::viewer::sibling_binary).transpose()?;
    let dir = RunDir::create(&args.out, args.output.overwrite, "run")?;
    dir.write_scenario(&scenario)?;
    cfg.latency_log = Some(dir.path("latency.hlog"));
    // What runs killed with SIGKILL left (their ids never repeat, so nobody else would).
    let swept = maglev_shared::ipc::sweep_dead_runs();
    if !swept.is_empty() && !args.output.quiet {
        eprintln!(
            "maglev-plant: removed the shared-memory files of {} dead run(s): {}",
            swept.len(),
            swept.join(", ")
        );
    }
    if !args.output.quiet {
        eprintln!(
            "maglev-plant run {run_id}: {} over {} spans at {} km/h, period {} µs, {} pace",
            scenario.vehicle.name(),
            scenario.spans,
            scenario.speed_kmh,
            cfg.period_ns as f64 / 1e3,
            cfg.pace.name()
        );
    }
    let csv = if args.output.no_timeseries {
        None
    } else {
        Some(dir.timeseries_writer()?)
    };
    let clock = WallClock(cfg.waiting);
    let outputs = rig::run::Outputs {
        timeseries: csv,
        every: args.output.timeseries_every,
        misses: Some(Box::new(dir.writer("misses.csv")?)),
    };
    // The viewer waits for the run's services; it stops when this command returns.
    let _viewer = match &viewer_bin {
        Some(bin) => Some(super::viewer::start(bin, &args, &run_id)?),
        None => None,
    };
    let (outcome, csv) = match rig::run::run::<Ipc, _, _>(model, &cfg, clock, run_id, outputs) {
        Ok(done) => done,
        Err(rig::RigError::Interrupted { signal, stage }) => {
            eprintln!(
                "maglev-plant: interrupted by {signal} {stage}: nothing ran, nothing is written"
            );
            return Ok(Ending::Interrupted);
        }
        Err(e) => {
            return Err(e).context(match cfg.pace {
                rig::Pace::Realtime => "the real-time run failed",
                rig::Pace::Lockstep => "the lockstep run failed",
            })
        }
    };
    if let Some(w) = csv {
        dir.finish_timeseries(w)?;
    }
    dir.write_summary(&outcome.summary)?;
    let plots = crate::output::fault_plots::write(dir.partial(), &outcome.report.faults)?;
    let ending = ending::of_crossing(
        &outcome.summary,
        outcome.report.ended == "interrupted",
        ending::controller_lost(&outcome.report.faults),
        args.output.allow_contact,
    );
    let mut report = outcome.report;
    report.verdict = ending.name().into();
    report.exit_status = ending.code();
    dir.write_json("report.json", &report)?;
    // Results that cannot be put in place are kept where they are; the verdict is still said.
    let partial = dir.partial().to_path_buf();
    let committed = dir.commit();
    let out = committed.as_ref().map_or(partial, |out| out.clone());
    if !args.output.quiet {
        eprint!("{}", rig::report::table(&report));
        for p in plots.iter().filter_map(|p| p.file_name()) {
            eprintln!("  plot: {}", out.join(p).display());
        }
    }
    if let Some(w) = ending::unconverged_warning(&outcome.summary) {
        eprintln!("maglev-plant: {w}");
    }
    if committed.is_err() {
        // Exit 1 (the results are not where asked), but the run's own verdict is said.
        eprintln!(
            "maglev-plant: the run's verdict: {} ({}: {})",
            ending.name(),
            ending.code(),
            ending.meaning()
        );
    } else if ending != Ending::Ok && !args.output.quiet {
        eprintln!(
            "maglev-plant: exit status {}: {}",
            ending.code(),
            ending.meaning()
        );
    }
    committed?;
    Ok(ending)
}

/// The run's scenario: the scenario flags, the period as the step, the faults added.
fn scenario(args: &RunArgs) -> Result<Scenario> {
    let mut scenario = args.scenario.resolve()?;
    // One period = one integration step.
    if let Some(p) = args.period_ns {
        if p == 0 {
            bail!("--period-us must be greater than 0");
        }
        let dt = p as f64 * 1e-9;
        if args.scenario.dt.is_some_and(|d| (d - dt).abs() > 1e-12) {
            bail!(
                "--dt {} and --period-us {} disagree: in a run the step is the period",
                args.scenario.dt.unwrap(),
                p / 1000
            );
        }
        scenario.dt_s = dt;
    }
    scenario.validate()?;
    if args.pace == PaceArg::Realtime && scenario.command_delay_s > 0.0 {
        bail!(
            "--command-delay-us (command_delay_s) is emulated in lockstep and simulate only: a \
             real-time run has the machine's own delay; add one with --fault delay@T1-T2:D"
        );
    }
    if !matches!(scenario.vehicle, VehicleKind::Mg1 | VehicleKind::Mg2) {
        bail!("a real-time run needs a controlled vehicle: --vehicle mg1 or mg2");
    }
    Ok(scenario)
}

/// The loop's configuration from the flags (without a latency log: the caller adds it).
fn config(args: &RunArgs, scenario: &Scenario, run_id: &RunId) -> Result<RunConfig> {
    let faults = scenario
        .faults
        .iter()
        .map(|f| f.parse::<Fault>())
        .collect::<Result<Vec<_>, _>>()?;
    refuse_faults_that_cannot_act(args, &faults)?;
    // A controller told to carry out its faults receives its whole schedule at once; more than
    // the control channel holds would be lost silently. Only then are directives sent: faults
    // the plant carries out (the default) or emulates (lockstep) have no such cap.
    let directed = args.pace == PaceArg::Realtime && args.fault_side == FaultSideArg::Controller;
    let carried = faults
        .iter()
        .filter(|f| f.directive(0, scenario.dt_s, 0).is_some())
        .count();
    let room = maglev_shared::ipc::qos(maglev_shared::contract::Channel::Control).buffer;
    if directed && carried > room {
        bail!(
            "{carried} faults for the controller to carry out (--fault-side controller); a run \
             takes at most {room} (with --fault-side plant, the default, there is no such cap)"
        );
    }
    if args.lost_after == 0 {
        bail!("--lost-after must be at least 1");
    }
    if args.admit_pid.is_some() && args.controller != ControllerArg::External {
        bail!("--admit-pid binds an external run to one controller: it needs --controller external (the plant admits only the controller it starts anyway)");
    }
    let udp = args.controller == ControllerArg::Udp || args.transport == TransportArg::Udp;
    if args.listen.is_some() && !udp {
        bail!("--listen is where a controller over UDP is awaited: it needs --controller udp (or --transport udp)");
    }
    if args.transport == TransportArg::Udp && args.controller == ControllerArg::External {
        bail!("--transport udp with a controller started by hand is --controller udp");
    }
    if !args.no_pin {
        let online = maglev_shared::rt::online_cores();
        for (flag, core) in [
            ("--plant-core", args.plant_core),
            ("--controller-core", args.controller_core),
        ] {
            if core >= online {
                bail!(
                    "{flag} {core}: this machine has {online} online cores (0 to {}); a run \
                     on a core that does not exist would not be pinned at all (or give --no-pin)",
                    online - 1
                );
            }
        }
    }
    let period_ns = (scenario.dt_s * 1e9).round() as u64;
    if period_ns == 0 {
        bail!("the period must be at least 1 ns");
    }
    if args.deadline_ns == Some(0) {
        bail!("--deadline-us must be greater than 0: no controller answers in no time");
    }
    if let Some(d) = args.deadline_ns.filter(|&d| d > period_ns) {
        bail!(
            "--deadline-us {} is longer than the period ({} µs)",
            d / 1000,
            period_ns / 1000
        );
    }
    Ok(RunConfig {
        period_ns,
        deadline_ns: args.deadline_ns,
        pace: match args.pace {
            PaceArg::Realtime => Pace::Realtime,
            PaceArg::Lockstep => Pace::Lockstep,
        },
        waiting: match args.waiting {
            WaitingArg::Sleep => Waiting::Sleep,
            WaitingArg::Spin => Waiting::Spin,
            WaitingArg::Hybrid => Waiting::Hybrid {
                spin_ns: args.spin_ns.unwrap_or_else(|| {
                    let default = 200_000;
                    if args.rt {
                        default.min(period_ns / 2)
                    } else {
                        default
                    }
                }),
            },
        },
        controller: controller_source(args, run_id),
        udp: match (args.controller, args.transport) {
            (ControllerArg::Udp, _) => Some(args.listen.unwrap_or(DEFAULT_LISTEN)),
            // The plant's own controller on loopback, on any free port.
            (_, TransportArg::Udp) => Some(args.listen.unwrap_or(SPAWNED_LISTEN)),
            _ => None,
        },
        admit_pid: args.admit_pid,
        notify: controller_wait(args) == ControllerWaitArg::Event
            || args.controller == ControllerArg::External,
        plant_core: (!args.no_pin).then_some(args.plant_core),
        controller_core: (!args.no_pin).then_some(args.controller_core),
        rt: args.rt.then_some((args.rt_priority, args.dma_latency)),
        connect_timeout: args.connect_timeout_s,
        lockstep_timeout: args.lockstep_timeout_s,
        status: !args.output.quiet,
        latency_log: None,
        faults,
        fault_seed: scenario.seed,
        lost_after: args.lost_after,
        on_loss: match args.on_loss {
            OnLossArg::HoldThenBackup => OnLoss::HoldThenBackup,
            OnLossArg::HoldThenZero => OnLoss::HoldThenZero,
            OnLossArg::Zero => OnLoss::Zero,
            OnLossArg::Hold => OnLoss::Hold,
        },
        hold_ns: args.hold.as_nanos() as u64,
        physics: !args.no_physics,
        allow_overrun: args.allow_overrun,
        fault_side: match args.fault_side {
            FaultSideArg::Plant => FaultSide::Plant,
            FaultSideArg::Controller => FaultSide::Controller,
        },
        allow_contact: args.output.allow_contact,
    })
}

/// `kill` and `restart` act on a process: refused up front where they could not act, with
/// the reason, instead of a run that reports them done or waits out its timeout.
fn refuse_faults_that_cannot_act(args: &RunArgs, faults: &[Fault]) -> Result<()> {
    if args.controller == ControllerArg::Udp
        && args.fault_side == FaultSideArg::Plant
        && faults.iter().any(|f| matches!(f, Fault::Stall { .. }))
    {
        bail!(
            "--fault stall@… on the plant's side stops the controller's process (SIGSTOP), and              a controller over UDP may be on another machine: use --fault-side controller (the              controller stalls itself) or stall it from its side"
        );
    }
    let process = |f: &&Fault| matches!(f, Fault::Kill { .. } | Fault::Restart { .. });
    let Some(f) = faults.iter().find(process) else {
        return Ok(());
    };
    let name = if matches!(f, Fault::Kill { .. }) {
        "kill"
    } else {
        "restart"
    };
    if args.pace == PaceArg::Lockstep {
        bail!(
            "--fault {name}@… needs --pace realtime: in lockstep the plant waits for every \
             command, so a killed controller stops the run (after --lockstep-timeout-s) instead \
             of being survived by the backup law, and there is no wall-clock moment to restart it"
        );
    }
    if args.controller == ControllerArg::Udp {
        bail!(
            "--fault {name}@… acts on the controller's process, and a controller over UDP              (--controller udp) may be on another machine or a board: the plant cannot signal              it. Kill or reset it from its side; the plant detects the silence (--lost-after)"
        );
    }
    if args.controller == ControllerArg::External
        && faults.iter().any(|f| matches!(f, Fault::Restart { .. }))
    {
        bail!(
            "--fault restart@… needs a controller the plant starts (not --controller external): \
             the plant cannot start again a process it did not start (kill@… can act on it)"
        );
    }
    Ok(())
}

/// How the spawned controller waits: as asked, else paced with --rt (it may then run SCHED_FIFO)
/// and spinning without.
fn controller_wait(args: &RunArgs) -> ControllerWaitArg {
    args.controller_wait.unwrap_or(if args.rt {
        ControllerWaitArg::Paced
    } else {
        ControllerWaitArg::Spin
    })
}

/// Where `--controller udp` listens unless told: loopback only.
pub const DEFAULT_LISTEN: std::net::SocketAddr = std::net::SocketAddr::V4(
    std::net::SocketAddrV4::new(std::net::Ipv4Addr::LOCALHOST, 47100),
);

/// Where the plant listens for a controller it starts over UDP unless told: loopback, any port.
const SPAWNED_LISTEN: std::net::SocketAddr = std::net::SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    0,
));

/// Who provides the controller, and with which flags the plant starts it.
fn controller_source(args: &RunArgs, run_id: &RunId) -> ControllerSource {
    if matches!(
        args.controller,
        ControllerArg::External | ControllerArg::Udp
    ) {
        return ControllerSource::External;
    }
    let mut a = vec![
        "--run-id".to_string(),
        run_id.to_string(),
        "--wait".into(),
        match controller_wait(args) {
            ControllerWaitArg::Spin => "spin".into(),
            ControllerWaitArg::Event => "event".into(),
            ControllerWaitArg::Paced => "paced".into(),
        },
        "--connect-timeout-s".into(),
        args.connect_timeout_s.as_secs_f64().to_string(),
        // It obeys this plant only (closes the race for its very first message).
        "--plant-pid".into(),
        std::process::id().to_string(),
    ];
    if !args.no_pin {
        a.extend(["--core".into(), args.controller_core.to_string()]);
    }
    // A busy-polling SCHED_FIFO controller never sleeps, so the kernel's RT throttling (95 % of
    // each second) stops it for 50 ms a second (docs/LATENCY.md): only a controller that sleeps
    // (on events, or paced until shortly before each sample) gets SCHED_FIFO.
    if args.rt && controller_wait(args) != ControllerWaitArg::Spin {
        a.extend([
            "--rt".into(),
            "--rt-priority".into(),
            args.rt_priority.to_string(),
        ]);
        if args.dma_latency {
            a.push("--dma-latency".into());
        }
    } else if args.rt && !args.output.quiet {
        eprintln!(
            "maglev-plant: --rt: SCHED_FIFO for the plant only; a spinning controller stays on the default scheduler (RT throttling would stop it 50 ms every second)"
        );
    }
    ControllerSource::Spawn(ControllerSpec {
        bin: args
            .controller_bin
            .clone()
            .unwrap_or_else(ControllerSpec::sibling_binary),
        args: a,
    })
}
