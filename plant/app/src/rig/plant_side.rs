//! Faults carried out by the plant on its side of the link (`--fault-side plant`, the default),
//! so that they work with any controller, one that knows nothing of faults included: a reply is
//! held back (delay, jitter), discarded (drop) or altered (corrupt) after it arrived, and a stall
//! stops the controller's process (SIGSTOP) for its length and resumes it (SIGCONT). The
//! schedule and its seeded draws are the same [`ControllerFaults`] a cooperating controller and
//! the lockstep emulation use, so the three make the same decisions.

use maglev_shared::faults::{ControllerFaults, FaultDirective, Misbehaviour, DIRECTIVE_STALL};

/// A controller process stopped by a stall, and when it is to be resumed.
#[derive(Debug, Clone, Copy)]
struct Stopped {
    pid: u32,
    until_ns: u64,
}

pub struct PlantSide {
    faults: ControllerFaults,
    /// Bits of the stall directives (by id).
    stall_bits: u64,
    stopped: Option<Stopped>,
}

/// What the schedule does in one period: to its reply, and whether a stall began.
#[derive(Debug, Clone, Copy, Default)]
pub struct PeriodFaults {
    /// For the reply (its `acted_by` without the stalls).
    pub reply: Misbehaviour,
    /// The stalls that stopped the controller this period (bits by id).
    pub stalled: u64,
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: a signal to the admitted controller's pid (its Hello's pid, checked against the
    // iceoryx2 header of the Hello); no memory is touched.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

impl PlantSide {
    pub fn new(directives: &[FaultDirective]) -> Self {
        let stall_bits = directives
            .iter()
            .filter(|d| d.kind == DIRECTIVE_STALL && d.id < 64)
            .fold(0, |b, d| b | 1 << d.id);
        Self {
            faults: ControllerFaults::new(directives),
            stall_bits,
            stopped: None,
        }
    }

    /// At the start of period `seq` (wall clock `now_ns`): a stall that has run its length is
    /// resumed, one that begins stops the controller `pid` (if one is attached).
    pub fn period(&mut self, seq: u64, now_ns: u64, pid: Option<u32>) -> PeriodFaults {
        let mut m = self.faults.for_sample(seq);
        if let Some(s) = self.stopped.filter(|s| now_ns >= s.until_ns) {
            signal(s.pid, libc::SIGCONT);
            self.stopped = None;
        }
        let mut stalled = 0;
        if m.stall_ns > 0 {
            if let Some(pid) = pid {
                if self.stopped.is_none() {
                    signal(pid, libc::SIGSTOP);
                }
                let until_ns = now_ns + m.stall_ns;
                let until_ns = self.stopped.map_or(until_ns, |s| s.until_ns.max(until_ns));
                self.stopped = Some(Stopped { pid, until_ns });
                stalled = m.acted_by & self.stall_bits;
            }
        }
        m.acted_by &= !self.stall_bits;
        m.stall_ns = 0;
        PeriodFaults { reply: m, stalled }
    }

    /// Resumes a stopped controller (the run is ending).
    pub fn resume(&mut self) {
        if let Some(s) = self.stopped.take() {
            signal(s.pid, libc::SIGCONT);
        }
    }
}

impl Drop for PlantSide {
    fn drop(&mut self) {
        self.resume();
    }
}
