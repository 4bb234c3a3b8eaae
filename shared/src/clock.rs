//! The deadline clock: CLOCK_MONOTONIC in nanoseconds (the same clock in both processes, so
//! timestamps in messages compare directly) and absolute-deadline waiting.
//!
//! iceoryx2's WaitSet and listener timeouts round to milliseconds here (see IPC notes), so they
//! cannot pace a sub-millisecond loop: pacing uses `clock_nanosleep(TIMER_ABSTIME)`, optionally
//! finished by spinning, against an absolute schedule that never drifts.

use std::hint::spin_loop;

/// Now on CLOCK_MONOTONIC (ns).
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we pass; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until `t_ns` on CLOCK_MONOTONIC, resuming after signals (EINTR).
pub fn sleep_until_ns(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: an absolute sleep on a valid timespec; the remainder pointer may be null.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            break;
        }
    }
}

/// Busy-waits until `t_ns`.
#[inline]
pub fn spin_until_ns(t_ns: u64) {
    while monotonic_ns() < t_ns {
        spin_loop();
    }
}

/// How a loop waits for its next period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Waiting {
    /// `clock_nanosleep` to the deadline: cheap, but wakes ~0.1 ms late on a default scheduler.
    Sleep,
    /// Busy-wait: exact, burns its core.
    Spin,
    /// Sleep until `spin_ns` before the deadline, then spin.
    Hybrid { spin_ns: u64 },
}

impl Waiting {
    /// Waits until `t_ns`; returns the time actually woken (ns).
    pub fn until(self, t_ns: u64) -> u64 {
        match self {
            Self::Sleep => sleep_until_ns(t_ns),
            Self::Spin => spin_until_ns(t_ns),
            Self::Hybrid { spin_ns } => {
                if t_ns > spin_ns {
                    let wake = t_ns - spin_ns;
                    if monotonic_ns() < wake {
                        sleep_until_ns(wake);
                    }
                }
                spin_until_ns(t_ns);
            }
        }
        monotonic_ns()
    }
}

/// A fixed-period absolute schedule (`next += period`). When the loop falls more than a whole
/// period behind, the schedule skips ahead instead of bursting to catch up, and the skipped
/// periods are counted.
#[derive(Debug, Clone)]
pub struct Schedule {
    pub period_ns: u64,
    next_ns: u64,
    pub overruns: u64,
}

impl Schedule {
    pub fn starting_at(start_ns: u64, period_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: start_ns,
            overruns: 0,
        }
    }

    /// Start of the current period.
    pub fn current_ns(&self) -> u64 {
        self.next_ns
    }

    /// Moves to the next period; if `now_ns` is already past it by a whole period, re-anchors
    /// there (one overrun counted per skipped period).
    pub fn advance(&mut self, now_ns: u64) {
        self.next_ns += self.period_ns;
        if now_ns > self.next_ns + self.period_ns {
            let behind = (now_ns - self.next_ns) / self.period_ns;
            self.overruns += behind;
            self.next_ns += behind * self.period_ns;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_is_monotonic_and_sleep_reaches_its_deadline() {
        let t0 = monotonic_ns();
        for mode in [
            Waiting::Sleep,
            Waiting::Spin,
            Waiting::Hybrid { spin_ns: 100_000 },
        ] {
            let deadline = monotonic_ns() + 300_000;
            let woke = mode.until(deadline);
            assert!(woke >= deadline, "{mode:?} woke early");
        }
        assert!(monotonic_ns() > t0);
    }

    #[test]
    fn schedule_is_absolute_and_skips_instead_of_bursting() {
        let mut s = Schedule::starting_at(1_000, 100);
        s.advance(1_050);
        assert_eq!(s.current_ns(), 1_100);
        s.advance(1_150);
        assert_eq!((s.current_ns(), s.overruns), (1_200, 0));
        // 1 050 ns late at the start of period 1 300: re-anchor, no burst.
        s.advance(2_350);
        assert_eq!(s.overruns, 10);
        assert!(s.current_ns() <= 2_350 && 2_350 - s.current_ns() <= 100);
    }
}
