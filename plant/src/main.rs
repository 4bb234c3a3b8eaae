use clap::Parser;
use maglev_plant::cli::{self, Cli};
use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("maglev-plant: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
