//! Child processes with a watchdog: every process the bench starts is waited for against a
//! deadline, asked to stop (SIGTERM) and then killed (SIGKILL) when it overstays, and reaped on
//! every path (including early returns and panics, through `Drop`), so no orphan or zombie is left.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

/// The sibling binaries in target/release.
pub struct Bins {
    pub plant: PathBuf,
    pub controller: PathBuf,
    pub bench: PathBuf,
}

pub const BUILD_HINT: &str =
    "cargo build --release -p maglev-bench -p maglev-plant-app -p maglev-controller";

impl Bins {
    /// `maglev-plant` and `maglev-controller` beside this binary; a clear error if missing.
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
        for b in [&bins.plant, &bins.controller] {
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

/// A running child; killed and reaped when dropped unless it was waited for.
pub struct Child {
    inner: std::process::Child,
    name: String,
    reaped: bool,
}

impl Child {
    /// Starts `cmd`; the child gets SIGTERM if the thread that started it dies (the bench
    /// killed), so nothing outlives the bench.
    pub fn spawn(cmd: &mut Command, name: &str) -> Result<Self> {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong);
                Ok(())
            });
        }
        let inner = cmd
            .spawn()
            .with_context(|| format!("cannot start {name} ({:?})", cmd.get_program()))?;
        Ok(Self {
            inner,
            name: name.to_string(),
            reaped: false,
        })
    }

    pub fn pid(&self) -> u32 {
        self.inner.id()
    }

    /// Exit status if the child has already exited (reaps it).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        match self.inner.try_wait() {
            Ok(Some(s)) => {
                self.reaped = true;
                Some(s)
            }
            _ => None,
        }
    }

    /// Waits until `timeout`; then SIGTERM, a grace period, SIGKILL. Always reaps.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Result<ExitStatus> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(s) = self.exited() {
                return Ok(s);
            }
            if Instant::now() >= until {
                self.stop(Duration::from_secs(2));
                bail!(
                    "{} (pid {}) did not finish within {:.0} s: stopped by the watchdog",
                    self.name,
                    self.pid(),
                    timeout.as_secs_f64()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// SIGTERM, up to `grace` to exit, then SIGKILL; reaps.
    pub fn stop(&mut self, grace: Duration) {
        if self.reaped {
            return;
        }
        // SAFETY: signalling our own, not yet reaped child by pid (it cannot have been reused).
        unsafe { libc::kill(self.inner.id() as libc::pid_t, libc::SIGTERM) };
        let until = Instant::now() + grace;
        while Instant::now() < until {
            if self.exited().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.inner.kill();
        let _ = self.inner.wait();
        self.reaped = true;
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if !self.reaped {
            let _ = self.inner.kill();
            let _ = self.inner.wait();
        }
    }
}

/// Runs `cmd` to completion under a watchdog, its stderr into `log`; fails with the log's tail
/// if it exits unsuccessfully.
pub fn run_logged(cmd: &mut Command, name: &str, log: &Path, timeout: Duration) -> Result<()> {
    let file =
        std::fs::File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    cmd.stdout(std::process::Stdio::null())
        .stderr(file)
        .stdin(std::process::Stdio::null());
    let mut child = Child::spawn(cmd, name)?;
    let status = child.wait_timeout(timeout)?;
    if !status.success() {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(8).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        bail!("{name} failed ({status}):\n{}", tail.join("\n"));
    }
    Ok(())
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
