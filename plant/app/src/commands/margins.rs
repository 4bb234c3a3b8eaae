//! `maglev-plant margins`: flags → a margins plan, checked before anything runs.

use crate::cli::{MarginsArgs, MarginsControllerArg, TransportArg};
use crate::margins::dimension::Dimension;
use crate::margins::realtime::Controller;
use crate::margins::search::Band;
use crate::margins::{self, MarginsConfig, Plan};
use anyhow::{bail, Result};
use maglev_shared::contract::RunId;

/// Simulated seconds per run unless --duration says otherwise.
const DURATION_S: f64 = 10.0;
const QUICK_DURATION_S: f64 = 3.0;

pub fn run(args: MarginsArgs) -> Result<crate::ending::Ending> {
    let mut scenario = args.scenario.resolve()?;
    if scenario.duration_s.is_none() {
        scenario.duration_s = Some(if args.quick {
            QUICK_DURATION_S
        } else {
            DURATION_S
        });
    }
    if !(args.tolerance > 0.0 && args.tolerance < 0.5) {
        bail!("--tolerance {} must be within (0, 0.5)", args.tolerance);
    }
    if scenario.command_delay_s != 0.0 {
        bail!("--command-delay-us: margins vary the delay themselves (dimension delay_s)");
    }
    let model = crate::inputs::model_unchecked(&scenario)?;
    let gap0 = model.vehicle.gap_z0_m;
    let band_m = match args.gap_band_mm {
        Some(mm) => mm * 1e-3,
        None => model.default_gap_band_m(),
    };
    if args.transport == TransportArg::Udp
        && (args.controller_bin.is_some() || args.controller == MarginsControllerArg::External)
    {
        bail!("--transport udp is how the real-time runs reach the built-in controller: a program of yours (--controller-bin, --controller external) speaks iceoryx2 to margins");
    }
    let controller = match (&args.controller_bin, args.controller) {
        (Some(bin), _) => Controller::Bin(bin.clone()),
        (None, MarginsControllerArg::Builtin) if args.transport == TransportArg::Udp => {
            Controller::BuiltinUdp
        }
        (None, MarginsControllerArg::Builtin) => Controller::Builtin,
        (None, MarginsControllerArg::External) => {
            RunId::new(&args.run_id)?;
            Controller::External {
                run_id: args.run_id.clone(),
            }
        }
    };
    let dimensions = args.dimensions.unwrap_or_else(|| Dimension::ALL.to_vec());
    // The worst-case jitter runs with the worst pattern theory finds (alternating if none).
    let jitter_pattern = match dimensions.contains(&Dimension::JitterWorst) {
        true => crate::margins::worst_jitter(&model)?.map_or("1,0".into(), |w| w.1),
        false => String::new(),
    };
    let plan = Plan {
        scenario,
        dimensions,
        jitter_pattern,
        band: Band {
            gap0_m: gap0,
            band_m,
        },
        tolerance: args.tolerance,
        quick: args.quick,
        controller,
        realtime: !args.no_realtime,
    };
    margins::run(&MarginsConfig {
        plan,
        out: args.out,
        jobs: args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get())),
        progress: !args.quiet,
        shard: args.shard,
        overwrite: args.overwrite,
    })
}
