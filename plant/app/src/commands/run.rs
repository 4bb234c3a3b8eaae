//! `maglev-plant run`: flags → a [`RunConfig`], the loop, and its outputs.

use crate::cli::{ControllerArg, ControllerWaitArg, OnLossArg, PaceArg, RunArgs, WaitingArg};
use crate::output::RunDir;
use crate::rig::realtime::{self, ControllerSource, OnLoss, Pace, RunConfig};
use crate::rig::supervisor::ControllerSpec;
use anyhow::{bail, Context, Result};
use maglev_shared::clock::Waiting;
use maglev_shared::contract::RunId;
use maglev_shared::latency::Percentiles;
use maglev_shared::report::RunReport;
use std::time::Duration;

pub fn run(args: RunArgs) -> Result<()> {
    let mut scenario = args.scenario.resolve()?;
    // One period = one integration step.
    if let Some(p) = args.period_us {
        if p == 0 {
            bail!("--period-us must be greater than 0");
        }
        let dt = p as f64 * 1e-6;
        if args.scenario.dt.is_some_and(|d| (d - dt).abs() > 1e-12) {
            bail!(
                "--dt {} and --period-us {p} disagree: in a run the step is the period",
                args.scenario.dt.unwrap()
            );
        }
        scenario.dt_s = dt;
    }
    scenario.faults.extend(args.faults.iter().cloned());
    scenario.validate()?;
    let faults = scenario
        .faults
        .iter()
        .map(|f| f.parse::<maglev_shared::faults::Fault>())
        .collect::<Result<Vec<_>, _>>()?;
    if !(args.hold_ms.is_finite() && args.hold_ms >= 0.0) {
        bail!("--hold-ms {} must be zero or positive", args.hold_ms);
    }
    if args.lost_after == 0 {
        bail!("--lost-after must be at least 1");
    }
    let period_ns = (scenario.dt_s * 1e9).round() as u64;
    if period_ns == 0 {
        bail!("the period must be at least 1 ns");
    }
    if args.deadline_us.is_some_and(|d| d * 1000 > period_ns) {
        bail!(
            "--deadline-us {} is longer than the period ({} µs)",
            args.deadline_us.unwrap(),
            period_ns / 1000
        );
    }
    if !matches!(
        scenario.vehicle,
        maglev_shared::scenario::VehicleKind::Mg1 | maglev_shared::scenario::VehicleKind::Mg2
    ) {
        bail!("a real-time run needs a controlled vehicle: --vehicle mg1 or mg2");
    }
    let run_id = match &args.run_id {
        Some(id) => RunId::new(id)?,
        None => RunId::generate(),
    };
    let model = crate::inputs::model(&scenario)?;
    let dir = RunDir::create(&args.out)?;
    dir.write_scenario(&scenario)?;
    maglev_shared::rt::install_stop_handler();

    let controller_core = (!args.no_pin).then_some(args.controller_core);
    let controller = match args.controller {
        ControllerArg::External => ControllerSource::External,
        ControllerArg::Spawn => {
            let mut a = vec![
                "--run-id".to_string(),
                run_id.to_string(),
                "--wait".into(),
                match args.controller_wait {
                    ControllerWaitArg::Spin => "spin".into(),
                    ControllerWaitArg::Event => "event".into(),
                },
                "--connect-timeout-s".into(),
                args.connect_timeout_s.to_string(),
            ];
            if let Some(c) = controller_core {
                a.extend(["--core".into(), c.to_string()]);
            }
            // A busy-polling SCHED_FIFO controller never sleeps, so the kernel's RT throttling
            // (95 % of each second) stops it for 50 ms a second: measured here, ~45 misses a
            // second at 1 kHz. Only a controller that sleeps on events gets SCHED_FIFO.
            if args.rt && args.controller_wait == ControllerWaitArg::Event {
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
    };
    let cfg = RunConfig {
        period_ns,
        deadline_ns: args.deadline_us.map(|d| d * 1000),
        pace: match args.pace {
            PaceArg::Realtime => Pace::Realtime,
            PaceArg::Lockstep => Pace::Lockstep,
        },
        waiting: match args.waiting {
            WaitingArg::Sleep => Waiting::Sleep,
            WaitingArg::Spin => Waiting::Spin,
            WaitingArg::Hybrid => Waiting::Hybrid {
                spin_ns: args.spin_us.map_or_else(
                    || {
                        let default = 200_000;
                        if args.rt {
                            default.min(period_ns / 2)
                        } else {
                            default
                        }
                    },
                    |us| us * 1000,
                ),
            },
        },
        controller,
        notify: args.controller_wait == ControllerWaitArg::Event
            || args.controller == ControllerArg::External,
        plant_core: (!args.no_pin).then_some(args.plant_core),
        controller_core,
        rt: args.rt.then_some((args.rt_priority, args.dma_latency)),
        connect_timeout: Duration::from_secs_f64(args.connect_timeout_s),
        lockstep_timeout: Duration::from_secs_f64(args.lockstep_timeout_s),
        status: !args.output.quiet,
        latency_log: Some(dir.path("latency.hlog")),
        faults,
        fault_seed: scenario.seed,
        lost_after: args.lost_after,
        on_loss: match args.on_loss {
            OnLossArg::HoldThenBackup => OnLoss::HoldThenBackup,
            OnLossArg::HoldThenZero => OnLoss::HoldThenZero,
            OnLossArg::Zero => OnLoss::Zero,
        },
        hold_ns: (args.hold_ms * 1e6) as u64,
        physics: !args.no_physics,
    };
    if !args.output.quiet {
        eprintln!(
            "maglev-plant run {run_id}: {} over {} spans at {} km/h, period {} µs, {} pace",
            scenario.vehicle.name(),
            scenario.spans,
            scenario.speed_kmh,
            period_ns as f64 / 1e3,
            match cfg.pace {
                Pace::Realtime => "realtime",
                Pace::Lockstep => "lockstep",
            }
        );
    }
    let csv = if args.output.no_timeseries {
        None
    } else {
        Some(dir.timeseries_writer()?)
    };
    let (outcome, csv) = realtime::run(model, &cfg, run_id, csv, args.output.timeseries_every)
        .context("the real-time run failed")?;
    if let Some(w) = csv {
        dir.finish_timeseries(w)?;
    }
    dir.write_summary(&outcome.summary)?;
    let plots = crate::output::fault_plots::write(&args.out, &outcome.report.faults)?;
    dir.write_json("report.json", &outcome.report)?;
    if !args.output.quiet {
        eprint!("{}", table(&outcome.report));
        for p in plots {
            eprintln!("  plot: {}", p.display());
        }
    }
    Ok(())
}

fn row(name: &str, p: &Percentiles) -> String {
    let us = |v: u64| v as f64 / 1e3;
    format!(
        "  {name:<22} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>9.2}\n",
        us(p.p50),
        us(p.p90),
        us(p.p99),
        us(p.p999),
        us(p.max),
        p.mean / 1e3
    )
}

/// The end-of-run table on the terminal.
pub fn table(r: &RunReport) -> String {
    let l = &r.loop_;
    let v = &r.vehicle;
    let mut s = format!(
        "\nrun {} {}: {} cycles of {} µs ({} pace, waiting {}), deadline {} µs\n",
        r.run_id,
        r.ended,
        l.cycles,
        l.period_ns as f64 / 1e3,
        l.pace,
        l.waiting,
        l.deadline_ns as f64 / 1e3
    );
    s += &format!(
        "  deadline misses {} (of which in late wake-ups {}; the loop's own {}), late replies {}, rejected {}, overruns {}\n",
        l.deadline_misses,
        l.deadline_misses - l.misses_excluding_late_wakeups,
        l.misses_excluding_late_wakeups,
        l.late_replies,
        l.rejected_commands,
        l.overruns
    );
    s += &format!(
        "  {:<22} {:>9} {:>9} {:>9} {:>9} {:>10} {:>9}\n",
        "latency (µs)", "p50", "p90", "p99", "p99.9", "max", "mean"
    );
    s += &row("round trip", &l.round_trip_ns);
    s += &row("  plant → controller", &l.plant_to_controller_ns);
    s += &row("  controller compute", &l.controller_compute_ns);
    s += &row("  controller → plant", &l.controller_to_plant_ns);
    s += &row("plant wake-up lateness", &l.wakeup_late_ns);
    s += &row("plant step + observe", &l.plant_step_ns);
    if !r.faults.is_empty() {
        s += &format!(
            "  faults ({} restarts; held {} periods, backup law {}, zero voltage {}):\n",
            l.controller_restarts, l.held_periods, l.backup_periods, l.zero_periods
        );
        let t = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.3} s"));
        for f in &r.faults {
            s += &format!(
                "    {:<22} {:<20} injected {:>9} detected {:>9} ({}) recovered {:>9}  events {:>5}  min gap {:6.2} mm{}\n",
                f.injected.as_deref().unwrap_or("(not injected)"),
                f.kind,
                t(f.injected_at_s),
                t(f.detected_at_s),
                f.detection_latency_ns
                    .map_or("—".to_string(), |ns| format!("{:.2} ms", ns as f64 / 1e6)),
                t(f.recovered_at_s),
                f.events,
                f.min_gap_z * 1e3,
                if f.contact { ", CONTACT" } else { "" }
            );
        }
    }
    s += &format!(
        "  car: a_v,max {:.4} m/s², a_l,max {:.4} m/s², gap_z {:.2}–{:.2} mm{}\n",
        v.a_v_max,
        v.a_l_max,
        v.gap_z_min * 1e3,
        v.gap_z_max * 1e3,
        if v.contact { ", CONTACT" } else { "" }
    );
    s
}
