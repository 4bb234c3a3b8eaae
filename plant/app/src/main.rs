// A closed stdout or stderr drops a message instead of panicking (maglev_shared::rt).
macro_rules! eprintln { ($($t:tt)*) => { maglev_shared::lossy_eprintln!($($t)*) } }

use clap::Parser;
use maglev_plant_app::cli::Cli;
use maglev_plant_app::ending;
use std::process::ExitCode;

fn main() -> ExitCode {
    maglev_shared::ipc::quiet_iceoryx2_log();
    match maglev_plant_app::commands::run(Cli::parse()) {
        Ok(ending) => ending.exit_code(),
        Err(e) => {
            eprintln!(
                "maglev-plant: error: {}",
                maglev_shared::units::error_message(e.as_ref())
            );
            ExitCode::from(ending::ERROR)
        }
    }
}
