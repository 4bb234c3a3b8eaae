//! The contract between the maglev plant and controller processes.
//!
//! - [`params`]: the paper's tables and what it derives from them;
//! - [`scenario`]: a run's settings (`--scenario FILE.toml`, `DIR/scenario.toml`);
//! - [`messages`]: the fixed-layout samples and commands exchanged once per period;
//! - [`report`]: what a run writes (`summary.json`).
//!
//! No physics, no control law, no process management lives here.

pub mod messages;
pub mod params;
pub mod report;
pub mod scenario;
