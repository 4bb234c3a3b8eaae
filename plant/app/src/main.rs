use clap::Parser;
use maglev_plant_app::cli::Cli;
use maglev_plant_app::ending;
use std::process::ExitCode;

fn main() -> ExitCode {
    match maglev_plant_app::commands::run(Cli::parse()) {
        Ok(ending) => ending.exit_code(),
        Err(e) => {
            eprintln!("maglev-plant: error: {e:#}");
            ExitCode::from(ending::ERROR)
        }
    }
}
