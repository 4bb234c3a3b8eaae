//! The rig's time source. The loop reads the time and waits for each period only through a
//! [`Clock`], so a whole loop can run against another clock in a test.

use maglev_shared::clock::{monotonic_ns, Waiting};

pub trait Clock {
    /// Now (ns, CLOCK_MONOTONIC or the clock's own epoch).
    fn now_ns(&self) -> u64;
    /// Waits until `t_ns`; returns the time it woke.
    fn wait_until(&self, t_ns: u64) -> u64;
}

/// CLOCK_MONOTONIC, the clock both processes stamp their messages with, waited on as asked.
#[derive(Debug, Clone, Copy)]
pub struct WallClock(pub Waiting);

impl Clock for WallClock {
    #[inline]
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }

    fn wait_until(&self, t_ns: u64) -> u64 {
        self.0.until(t_ns)
    }
}
