//! What the loop shows and samples once a second, off the real-time thread: the status line
//! and the resident memory of both processes.

use super::misses::CauseCounts;
use maglev_shared::latency::{Histograms, Metric, OnInterval};
use maglev_shared::report::MemoryReport;
use maglev_shared::telemetry::MissCause;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

/// Counters handed with each latency interval to the status printer.
#[derive(Debug, Clone, Copy, Default)]
pub struct Status {
    pub t_sim_s: f64,
    pub cycles: u64,
    pub misses: u64,
    pub late_replies: u64,
    pub foreign_commands: u64,
    pub gap_min_m: f64,
}

/// Resident memory of this process (kB).
pub fn rss_kb() -> u64 {
    rss_kb_of("/proc/self/statm").unwrap_or(0)
}

/// Resident memory (kB) from a `/proc/<pid>/statm`; None if the process is gone.
fn rss_kb_of(statm: &str) -> Option<u64> {
    std::fs::read_to_string(statm)
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map(|pages| pages * 4)
}

/// The once-a-second status line; `causes`: the misses attributed so far, by cause (a miss
/// waits for its late reply before it is judged, so these may trail `misses` a little).
pub fn status_line(h: &Histograms, s: &Status, causes: &[u64]) -> String {
    let rt = h.percentiles(Metric::RoundTrip);
    let by_cause: Vec<String> = MissCause::ALL
        .iter()
        .zip(causes)
        .filter(|(_, &n)| n > 0)
        .map(|(c, n)| format!("{} {n}", c.short()))
        .collect();
    let by_cause = if by_cause.is_empty() {
        String::new()
    } else {
        format!(" ({})", by_cause.join(", "))
    };
    format!(
        "t = {:7.2} s  cycles {:>8}  round trip p50 {:>6.1} p99 {:>7.1} max {:>8.1} µs  misses {:>5}{by_cause}  late {:>4}  foreign {:>4}  gap_min {:6.2} mm",
        s.t_sim_s,
        s.cycles,
        rt.p50 as f64 / 1e3,
        rt.p99 as f64 / 1e3,
        rt.max as f64 / 1e3,
        s.misses,
        s.late_replies,
        s.foreign_commands,
        s.gap_min_m * 1e3
    )
}

/// Samples memory each interval and prints the status line, on the latency log's thread.
pub struct Monitor {
    memory: Arc<Mutex<MemoryReport>>,
    /// The controller of the moment (a restart changes it), for its memory in the same samples.
    controller: Arc<AtomicU32>,
    causes: CauseCounts,
}

impl Monitor {
    pub fn new(rss_start_kb: u64, controller_pid: u32, causes: CauseCounts) -> Self {
        Self {
            memory: Arc::new(Mutex::new(MemoryReport {
                rss_start_kb,
                rss_max_kb: rss_start_kb,
                ..MemoryReport::default()
            })),
            controller: Arc::new(AtomicU32::new(controller_pid)),
            causes,
        }
    }

    /// The callback for [`maglev_shared::latency::LatencyRecorder`].
    pub fn on_interval(&self, print_status: bool) -> OnInterval<Status> {
        let memory = self.memory.clone();
        let controller = self.controller.clone();
        let causes = self.causes.clone();
        let mut intervals = 0u32;
        Box::new(move |h: &Histograms, s: &Status| {
            intervals += 1;
            if let Ok(mut m) = memory.lock() {
                let pid = controller.load(Ordering::Relaxed);
                m.sample(
                    rss_kb(),
                    rss_kb_of(&format!("/proc/{pid}/statm")),
                    intervals,
                );
            }
            if print_status {
                let counts: Vec<u64> = causes.iter().map(|c| c.load(Ordering::Relaxed)).collect();
                eprintln!("{}", status_line(h, s, &counts));
            }
        })
    }

    pub fn set_controller(&self, pid: u32) {
        self.controller.store(pid, Ordering::Relaxed);
    }

    /// The samples so far, with the resident memory now as the end.
    pub fn memory(&self) -> MemoryReport {
        MemoryReport {
            rss_end_kb: rss_kb(),
            ..self.memory.lock().map(|m| m.clone()).unwrap_or_default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resident_memory_is_read_for_this_process_and_none_for_a_missing_one() {
        assert!(rss_kb() > 0);
        assert_eq!(rss_kb_of("/proc/0/statm"), None);
    }
}
