//! `maglev-plant run --scope`: the live viewer (`maglev-scope`) started beside the run, as a
//! process of its own that only reads the run's telemetry. It is given every core but the
//! controller's and runs under SCHED_IDLE (it sets that itself), so it never takes time from
//! the loop; it is stopped (SIGTERM) when the command returns, and dies with the plant.

use crate::cli::RunArgs;
use crate::process::Child;
use anyhow::{bail, Context, Result};
use maglev_shared::contract::RunId;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// The `maglev-scope` built beside this binary.
pub fn sibling_binary() -> Result<PathBuf> {
    let bin = std::env::current_exe()
        .context("cannot locate maglev-plant")?
        .with_file_name("maglev-scope");
    if !bin.is_file() {
        bail!(
            "--scope: {} not found: build it with `cargo build --release -p maglev-scope` (or \
             `cargo build --release` for all)",
            bin.display()
        );
    }
    Ok(bin)
}

/// The viewer, stopped when dropped.
pub struct Viewer(Child);

impl Drop for Viewer {
    fn drop(&mut self) {
        self.0.stop(std::time::Duration::from_secs(2));
    }
}

/// Starts the viewer for `run` and prints its URL.
pub fn start(bin: &PathBuf, args: &RunArgs, run: &RunId) -> Result<Viewer> {
    let mut cmd = Command::new(bin);
    cmd.args(["--run-id", run.as_str(), "--wait", "--quiet"])
        .args(["--port", &args.scope_port.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let others: Vec<String> = (0..cores)
        .filter(|&c| args.no_pin || c != args.controller_core)
        .map(|c| c.to_string())
        .collect();
    if !others.is_empty() && others.len() < cores {
        cmd.args(["--cores", &others.join(",")]);
    }
    let child = Child::spawn(&mut cmd, "maglev-scope")?;
    // Even with --quiet: the URL is what --scope is asked for.
    eprintln!(
        "maglev-plant: watch it live at http://127.0.0.1:{}/ (maglev-scope, pid {}; Foxglove: ws://127.0.0.1:{})",
        args.scope_port,
        child.pid(),
        args.scope_port
    );
    Ok(Viewer(child))
}
