//! Loop latency measured while the loop runs, in HdrHistograms (ns).
//!
//! The real-time thread only records into preallocated histograms. Once a second it hands the
//! interval's histograms to a writer thread, which appends them to an HdrHistogram interval log
//! (readable by HdrHistogram's own tools) and returns them for reuse, so nothing is allocated or
//! serialised on the real-time path.

use crate::hlog::ReusedDeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Duration;

/// What is measured each period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// State sent → matching command received, both by the plant's clock.
    RoundTrip = 0,
    /// State sent by the plant → received by the controller.
    PlantToController = 1,
    /// Controller received → controller sent (the control law and the loan/send).
    ControllerCompute = 2,
    /// Command sent by the controller → received by the plant.
    ControllerToPlant = 3,
    /// How late the plant woke for its period.
    WakeupLate = 4,
}

pub const METRICS: [Metric; 5] = [
    Metric::RoundTrip,
    Metric::PlantToController,
    Metric::ControllerCompute,
    Metric::ControllerToPlant,
    Metric::WakeupLate,
];

impl Metric {
    pub fn tag(self) -> &'static str {
        match self {
            Self::RoundTrip => "round_trip",
            Self::PlantToController => "plant_to_controller",
            Self::ControllerCompute => "controller_compute",
            Self::ControllerToPlant => "controller_to_plant",
            Self::WakeupLate => "wakeup_late",
        }
    }
}

/// Largest value tracked (ns): longer values saturate here.
const HIGHEST_NS: u64 = 10_000_000_000;

/// One histogram per [`Metric`].
#[derive(Debug, Clone)]
pub struct Histograms(Vec<Histogram<u64>>);

impl Default for Histograms {
    fn default() -> Self {
        Self::new()
    }
}

impl Histograms {
    pub fn new() -> Self {
        Self(
            METRICS
                .iter()
                .map(|_| Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("valid bounds"))
                .collect(),
        )
    }

    #[inline]
    pub fn record(&mut self, metric: Metric, ns: u64) {
        self.0[metric as usize].saturating_record(ns.clamp(1, HIGHEST_NS));
    }

    pub fn get(&self, metric: Metric) -> &Histogram<u64> {
        &self.0[metric as usize]
    }

    pub fn reset(&mut self) {
        for h in &mut self.0 {
            h.reset();
        }
    }

    pub fn percentiles(&self, metric: Metric) -> Percentiles {
        Percentiles::of(self.get(metric))
    }
}

/// The summary figures of `report.json` (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub count: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
    pub mean: f64,
}

impl Percentiles {
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            count: h.len(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            p9999: h.value_at_quantile(0.9999),
            max: h.max(),
            mean: h.mean(),
        }
    }
}

/// One interval handed to the writer: its start and length, its histograms, and whatever the
/// loop wants reported with it (counters for a status line).
type Interval<C> = (Duration, Duration, Box<Histograms>, C);

/// Called by the writer thread for each finished interval (e.g. to print a status line), so the
/// real-time thread never computes percentiles or formats text.
pub type OnInterval<C> = Box<dyn FnMut(&Histograms, &C) + Send>;

/// Records every period into whole-run and per-second histograms and streams the latter to an
/// interval log.
pub struct LatencyRecorder<C: Copy + Send + 'static = ()> {
    total: Histograms,
    interval: Box<Histograms>,
    interval_start_ns: u64,
    log_start_ns: u64,
    to_writer: Option<SyncSender<Interval<C>>>,
    spares: Option<Receiver<Box<Histograms>>>,
    writer: Option<JoinHandle<std::io::Result<()>>>,
}

/// Interval length of the log.
const INTERVAL_NS: u64 = 1_000_000_000;
/// Spare interval sets in circulation: the writer may lag this many seconds behind.
const SPARES: usize = 4;

impl<C: Copy + Send + 'static> LatencyRecorder<C> {
    /// `log`: where to write the interval log; `on_interval`: called off the real-time thread for
    /// each interval. With neither, only totals are kept. `start_ns`: the loop's start.
    pub fn new(
        log: Option<&Path>,
        on_interval: Option<OnInterval<C>>,
        start_ns: u64,
    ) -> std::io::Result<Self> {
        let mut rec = Self {
            total: Histograms::new(),
            interval: Box::new(Histograms::new()),
            interval_start_ns: start_ns,
            log_start_ns: start_ns,
            to_writer: None,
            spares: None,
            writer: None,
        };
        if log.is_some() || on_interval.is_some() {
            let file = log.map(std::fs::File::create).transpose()?;
            let (to_writer, from_loop) = sync_channel::<Interval<C>>(SPARES + 1);
            let (to_loop, spares) = sync_channel::<Box<Histograms>>(SPARES + 1);
            for _ in 0..SPARES {
                to_loop
                    .send(Box::new(Histograms::new()))
                    .expect("fresh channel");
            }
            let handle = std::thread::Builder::new()
                .name("latency-log".into())
                .spawn(move || write_log(file, on_interval, from_loop, to_loop))?;
            rec.to_writer = Some(to_writer);
            rec.spares = Some(spares);
            rec.writer = Some(handle);
        }
        Ok(rec)
    }

    #[inline]
    pub fn record(&mut self, metric: Metric, ns: u64) {
        self.total.record(metric, ns);
        self.interval.record(metric, ns);
    }

    /// Hands the interval to the writer once a second, with `counters`. Cheap when it is not
    /// time yet; never blocks (without a spare, the interval simply goes on).
    pub fn tick(&mut self, now_ns: u64, counters: C) {
        if now_ns < self.interval_start_ns + INTERVAL_NS {
            return;
        }
        if let (Some(tx), Some(spares)) = (&self.to_writer, &self.spares) {
            if let Ok(spare) = spares.try_recv() {
                let full = std::mem::replace(&mut self.interval, spare);
                let start = Duration::from_nanos(self.interval_start_ns - self.log_start_ns);
                let length = Duration::from_nanos(now_ns - self.interval_start_ns);
                let _ = tx.try_send((start, length, full, counters));
                self.interval_start_ns = now_ns;
            }
        } else {
            self.interval.reset();
            self.interval_start_ns = now_ns;
        }
    }

    pub fn totals(&self) -> &Histograms {
        &self.total
    }

    /// Flushes the last interval and closes the log.
    pub fn finish(mut self, now_ns: u64, counters: C) -> std::io::Result<Histograms> {
        if let Some(tx) = self.to_writer.take() {
            let start = Duration::from_nanos(self.interval_start_ns - self.log_start_ns);
            let length = Duration::from_nanos(now_ns.saturating_sub(self.interval_start_ns));
            // Moved, not swapped for a fresh set: a fresh set would be a megabyte of new
            // histograms allocated at the very end of the run.
            let _ = tx.send((start, length, self.interval, counters));
        }
        if let Some(h) = self.writer.take() {
            h.join().expect("latency log writer panicked")?;
        }
        Ok(self.total)
    }
}

fn write_log<C>(
    mut file: Option<std::fs::File>,
    mut on_interval: Option<OnInterval<C>>,
    intervals: Receiver<Interval<C>>,
    spares: SyncSender<Box<Histograms>>,
) -> std::io::Result<()> {
    crate::rt::lower_this_thread();
    // One log writer and one serializer for the whole run: their buffers reach their size in the
    // first intervals and are reused after that. The file is unbuffered, so every interval is
    // on disk (for `tail -f`, or a plant that is killed) as soon as it is written.
    let mut serializer = ReusedDeflateSerializer::default();
    let mut log = match file.as_mut() {
        Some(f) => Some(
            IntervalLogWriterBuilder::new()
                .add_comment("maglev-hil loop latency, values in nanoseconds")
                .add_comment(
                    "tags: round_trip plant_to_controller controller_compute controller_to_plant wakeup_late",
                )
                .with_start_time(std::time::SystemTime::now())
                .begin_log_with(f, &mut serializer)?,
        ),
        None => None,
    };
    for (start, length, mut h, counters) in intervals {
        if let Some(log) = log.as_mut() {
            for m in METRICS {
                log.write_histogram(h.get(m), start, length, Tag::new(m.tag()))
                    .map_err(|e| std::io::Error::other(format!("{e:?}")))?;
            }
        }
        if let Some(cb) = on_interval.as_mut() {
            cb(&h, &counters);
        }
        h.reset();
        let _ = spares.try_send(h);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};

    #[test]
    fn records_totals_and_writes_a_readable_interval_log() {
        let dir = std::env::temp_dir().join(format!("maglev-lat-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("latency.hlog");
        let mut rec = LatencyRecorder::<()>::new(Some(&path), None, 0).unwrap();
        for s in 0..3u64 {
            for i in 0..1000u64 {
                rec.record(Metric::RoundTrip, 1000 + i);
                rec.record(Metric::WakeupLate, 50);
            }
            rec.tick((s + 1) * INTERVAL_NS, ());
        }
        let totals = rec.finish(3 * INTERVAL_NS + 10, ()).unwrap();
        let p = totals.percentiles(Metric::RoundTrip);
        assert_eq!(p.count, 3000);
        assert!((1499..=1501).contains(&p.p50), "{p:?}");
        let text = std::fs::read(&path).unwrap();
        let mut tagged = 0;
        for entry in IntervalLogIterator::new(&text) {
            if let Ok(LogEntry::Interval(h)) = entry {
                if h.tag().map(|t| t.as_str()) == Some("round_trip") {
                    tagged += 1;
                }
            }
        }
        assert!(tagged >= 3, "{tagged} round-trip intervals in the log");
    }
}
