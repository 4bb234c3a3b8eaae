//! The maglev plant as an application: the `maglev-plant` command and everything around the
//! physics library (`maglev_plant`) that a user runs.
//!
//! - [`cli`]: the flags of every command, checked as they are parsed;
//! - [`commands`]: `simulate`, `run`, `params` (and [`studies`]);
//! - [`inputs`]: scenario and record files, read with bounds;
//! - [`rig`]: the real-time loop around the physics — the iceoryx2 link, the controller's
//!   process, deadlines, faults, degraded modes, latency;
//! - [`output`]: the output directory, the time history, the fault plots;
//! - [`plot`]: dependency-free SVG charts;
//! - [`process`]: the supervised child process (the controller, the bench's and the tests'
//!   processes);
//! - [`studies`]: the paper's numerical studies;
//! - [`margins`]: a controller's timing margins, predicted, found in simulated time and
//!   confirmed in real time.

// A closed stdout or stderr drops a message instead of panicking (maglev_shared::rt).
macro_rules! eprintln { ($($t:tt)*) => { maglev_shared::lossy_eprintln!($($t)*) } }
macro_rules! eprint { ($($t:tt)*) => { maglev_shared::lossy_eprint!($($t)*) } }
macro_rules! println { ($($t:tt)*) => { maglev_shared::lossy_println!($($t)*) } }
macro_rules! print { ($($t:tt)*) => { maglev_shared::lossy_print!($($t)*) } }

pub mod campaign;
pub mod cli;
pub mod commands;
pub mod ending;
pub mod inputs;
pub mod margins;
pub mod module_params;
pub mod output;
pub mod parallel;
pub mod plot;
pub mod process;
pub mod rig;
pub mod shard;
pub mod studies;
