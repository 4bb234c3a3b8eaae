//! The commands of `maglev-plant`, one module each.

pub mod contract;
pub mod margins;
pub mod params;
pub mod run;
pub mod simulate;
pub mod viewer;

use crate::cli::{Cli, Command};
use crate::ending::Ending;
use anyhow::Result;

/// Runs the command; how it ended is the process's exit status. Every command stops cleanly on
/// [`maglev_shared::rt::STOP_SIGNALS`]: the long ones (`run`, `simulate`, `studies`, `margins`)
/// end early with what they have written and 130; a short one finishes its output, then 130.
pub fn run(cli: Cli) -> Result<Ending> {
    maglev_shared::rt::install_stop_handler();
    let ending = dispatch(cli)?;
    Ok(match ending {
        Ending::Ok if maglev_shared::rt::stop_requested() => Ending::Interrupted,
        e => e,
    })
}

fn dispatch(cli: Cli) -> Result<Ending> {
    let done = |r: Result<()>| r.map(|()| Ending::Ok);
    match cli.command {
        Command::Simulate(args) => simulate::run(*args),
        Command::Run(args) => run::run(*args),
        Command::Params(args) => done(params::run(args)),
        Command::Studies(args) => crate::studies::run(&crate::studies::StudyConfig {
            out: args.out,
            quick: args.quick,
            models: crate::studies::study_model::StudyModel::of(&args.model.models(), args.car)
                .map_err(anyhow::Error::msg)?,
            jobs: args
                .jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get())),
            progress: !args.quiet,
            shard: args.shard,
            overwrite: args.overwrite,
        }),
        Command::Margins(args) => margins::run(*args),
        Command::Contract(args) => done(contract::run(&args)),
        Command::Campaign(args) => crate::campaign::run(&crate::campaign::CampaignConfig {
            file: args.file,
            out: args.out,
            junit: args.junit,
            shard: args.shard,
            overwrite: args.overwrite,
            progress: !args.quiet,
        }),
        Command::Merge(args) => match crate::shard::command_of(&args.dirs)?.as_str() {
            "margins" => done(crate::margins::merge(&args.dirs, &args.out, args.overwrite)),
            "campaign" => crate::campaign::merge(&args.dirs, &args.out, args.overwrite),
            _ => done(crate::studies::merge(&args.dirs, &args.out, args.overwrite)),
        },
    }
}
