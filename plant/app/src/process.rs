//! A child process under supervision: started so that it dies with the thread that started it
//! (`PR_SET_PDEATHSIG`), waited for against a deadline (a watchdog), stopped politely and then
//! killed, and reaped on every path — no orphan, no zombie. The one child-process type of the
//! rig (the controller), the bench and the end-to-end tests.

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::process::{Command, ExitStatus, Output};
use std::time::{Duration, Instant};

/// How long a watchdog gives a process between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(2);

#[derive(Debug, thiserror::Error)]
pub enum ChildError {
    #[error("cannot start {name}")]
    Spawn {
        name: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{name} (pid {pid}) did not finish within {limit_s:.1} s: stopped by the watchdog")]
    Watchdog {
        name: String,
        pid: u32,
        limit_s: f64,
        /// What it said before it was stopped (when its output was captured).
        stderr: String,
    },
}

#[derive(Debug)]
pub struct Child {
    inner: std::process::Child,
    pid: u32,
    name: String,
    exit: Option<ExitStatus>,
    /// A stop signal that reached this process was passed on to the child.
    forwarded: bool,
}

impl Child {
    /// Starts `cmd` on the default scheduler (a child asks for its own real-time policy); the
    /// child gets SIGTERM if the thread that started it ends.
    pub fn spawn(cmd: &mut Command, name: &str) -> Result<Self, ChildError> {
        // SAFETY: prctl and sched_setscheduler are async-signal-safe system calls on the child.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // Fork copies the calling thread's policy: a controller forked from a SCHED_FIFO
                // plant would spin at priority 80 and be throttled by the kernel (measured:
                // 4.5 % of 10 kHz periods lost, docs/LATENCY.md).
                let normal = libc::sched_param { sched_priority: 0 };
                libc::sched_setscheduler(0, libc::SCHED_OTHER, &normal);
                Ok(())
            });
        }
        let inner = cmd.spawn().map_err(|source| ChildError::Spawn {
            name: name.to_string(),
            source,
        })?;
        Ok(Self {
            pid: inner.id(),
            inner,
            name: name.to_string(),
            exit: None,
            forwarded: false,
        })
    }

    pub fn pid(&self) -> u32 {
        self.pid
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The exit status if the process has ended (reaping it).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        if self.exit.is_none() {
            self.exit = self.inner.try_wait().ok().flatten();
        }
        self.exit
    }

    /// Sends `signal` (a no-op once the process has been reaped, so a reused pid is never hit).
    pub fn signal(&self, signal: libc::c_int) {
        if self.exit.is_none() {
            // SAFETY: signalling our own, not yet reaped child by pid.
            unsafe { libc::kill(self.pid as libc::pid_t, signal) };
        }
    }

    /// SIGKILL, then reap.
    pub fn kill(&mut self) -> Option<ExitStatus> {
        if self.exited().is_none() {
            self.signal(libc::SIGKILL);
            self.exit = self.inner.wait().ok();
        }
        self.exit
    }

    /// SIGTERM, up to `grace` to exit, then SIGKILL. Always reaps.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if self.exited().is_none() {
            self.signal(libc::SIGTERM);
            if let Some(s) = self.wait_until(Instant::now() + grace) {
                return Some(s);
            }
        }
        self.kill()
    }

    /// Waits for the process to end until `until`. A stop signal that reached this process
    /// (Ctrl-C, `kill`) is passed on to the child as SIGINT, once, so a child run ends as its
    /// parent does: promptly, its results written.
    fn wait_until(&mut self, until: Instant) -> Option<ExitStatus> {
        loop {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            if !self.forwarded && maglev_shared::rt::stop_requested() {
                self.forwarded = true;
                self.signal(libc::SIGINT);
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Waits up to `limit` for the process to end by itself; past it the watchdog stops it
    /// (SIGTERM, `grace`, SIGKILL) and says so.
    pub fn wait_or_stop(
        &mut self,
        limit: Duration,
        grace: Duration,
    ) -> Result<ExitStatus, ChildError> {
        match self.wait_until(Instant::now() + limit) {
            Some(s) => Ok(s),
            None => {
                self.stop(grace);
                Err(ChildError::Watchdog {
                    name: self.name.clone(),
                    pid: self.pid,
                    limit_s: limit.as_secs_f64(),
                    stderr: String::new(),
                })
            }
        }
    }

    /// Waits up to `limit` and returns what the process wrote to its piped stdout and stderr.
    /// Both pipes are drained while it runs, so a talkative child never blocks on a full pipe.
    pub fn wait_with_output(mut self, limit: Duration) -> Result<Output, ChildError> {
        fn drain<R: Read + Send + 'static>(r: Option<R>) -> std::thread::JoinHandle<Vec<u8>> {
            std::thread::spawn(move || {
                let mut buf = Vec::new();
                if let Some(mut r) = r {
                    let _ = r.read_to_end(&mut buf);
                }
                buf
            })
        }
        let stdout = drain(self.inner.stdout.take());
        let stderr = drain(self.inner.stderr.take());
        let status = self.wait_or_stop(limit, STOP_GRACE);
        let stdout = stdout.join().unwrap_or_default();
        let stderr = stderr.join().unwrap_or_default();
        match status {
            Ok(status) => Ok(Output {
                status,
                stdout,
                stderr,
            }),
            Err(ChildError::Watchdog {
                name, pid, limit_s, ..
            }) => Err(ChildError::Watchdog {
                name,
                pid,
                limit_s,
                stderr: String::from_utf8_lossy(&stderr).into_owned(),
            }),
            Err(e) => Err(e),
        }
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        self.kill();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Stdio;

    #[test]
    fn output_is_collected_and_a_hanging_child_is_stopped_and_reaped() {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "head -c 200000 /dev/zero; echo done >&2"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let out = Child::spawn(&mut cmd, "talker")
            .unwrap()
            .wait_with_output(Duration::from_secs(20))
            .unwrap();
        assert!(out.status.success());
        assert_eq!(out.stdout.len(), 200_000, "a full pipe does not block it");
        assert_eq!(String::from_utf8_lossy(&out.stderr), "done\n");

        let mut sleeper = Child::spawn(Command::new("sleep").arg("30"), "sleeper").unwrap();
        let e = sleeper
            .wait_or_stop(Duration::from_millis(50), Duration::from_millis(200))
            .unwrap_err();
        assert!(e.to_string().contains("stopped by the watchdog"), "{e}");
        let status = sleeper.exited().expect("stopped and reaped");
        assert!(!status.success());
    }
}
