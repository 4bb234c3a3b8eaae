use clap::Parser;
use maglev_plant_app::cli::Cli;
use std::process::ExitCode;

fn main() -> ExitCode {
    match maglev_plant_app::commands::run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("maglev-plant: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
