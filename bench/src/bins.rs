//! The processes the bench runs: the real binaries beside it, each a supervised
//! [`Child`] (waited for against a deadline, stopped and killed when it overstays, reaped on every
//! path), so no orphan or zombie is left.

use anyhow::{bail, Context, Result};
pub use maglev_plant_app::process::Child;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The sibling binaries in target/release.
pub struct Bins {
    pub plant: PathBuf,
    pub controller: PathBuf,
    pub bench: PathBuf,
}

pub const BUILD_HINT: &str =
    "cargo build --release -p maglev-bench -p maglev-plant-app -p maglev-controller -p maglev-scope";

impl Bins {
    /// `maglev-plant` and `maglev-controller` beside this binary, and `maglev-scope` (the plant's
    /// `--scope` starts it for the viewer's variant); a clear error if one is missing.
    pub fn locate() -> Result<Self> {
        let bench = std::env::current_exe().context("cannot find this binary's path")?;
        let dir = bench
            .parent()
            .context("this binary has no parent directory")?
            .to_path_buf();
        let bins = Self {
            plant: dir.join("maglev-plant"),
            controller: dir.join("maglev-controller"),
            bench,
        };
        for b in [&bins.plant, &bins.controller, &dir.join("maglev-scope")] {
            if !b.is_file() {
                bail!(
                    "{} is missing: the bench runs the real binaries beside it; build them with `{BUILD_HINT}`",
                    b.display()
                );
            }
        }
        Ok(bins)
    }
}

/// Clears `dir` for a plant run's `--out` (the plant takes only an empty or absent directory)
/// and returns where the run's stderr goes: beside it, `DIR.stderr.log`.
pub fn fresh_out(dir: &Path) -> std::io::Result<PathBuf> {
    let _ = std::fs::remove_dir_all(dir);
    if let Some(parent) = dir.parent() {
        std::fs::create_dir_all(parent)?;
    }
    Ok(dir.with_extension("stderr.log"))
}

/// Runs `cmd` to completion under a watchdog, its stderr into `log`; fails with the log's tail
/// if it exits unsuccessfully.
pub fn run_logged(cmd: &mut Command, name: &str, log: &Path, timeout: Duration) -> Result<()> {
    run_logged_accepting(cmd, name, log, timeout, &[]).map(|_| ())
}

/// [`run_logged`], with the exit statuses in `verdicts` taken as results (a run's verdict, its
/// report written), not failures; the status is returned.
pub fn run_logged_accepting(
    cmd: &mut Command,
    name: &str,
    log: &Path,
    timeout: Duration,
    verdicts: &[i32],
) -> Result<i32> {
    let file =
        std::fs::File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    cmd.stdout(std::process::Stdio::null())
        .stderr(file)
        .stdin(std::process::Stdio::null());
    let mut child = Child::spawn(cmd, name)?;
    let status = child.wait_or_stop(timeout, maglev_plant_app::process::STOP_GRACE)?;
    if let Some(code) = status.code().filter(|c| *c == 0 || verdicts.contains(c)) {
        return Ok(code);
    }
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let tail: Vec<&str> = text.lines().rev().take(8).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    bail!("{name} failed ({status}):\n{}", tail.join("\n"));
}

/// Sets `PR_SET_PDEATHSIG` so that this process dies with its parent (for the pong side).
pub fn die_with_parent() {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number; no pointers involved.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) };
    // SAFETY: getppid has no preconditions.
    if unsafe { libc::getppid() } == 1 {
        std::process::exit(3);
    }
}
