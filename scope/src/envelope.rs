//! Decimation for the page: every sample folds into a bucket of [`BUCKET_S`] of simulated time
//! that keeps the minimum and maximum of each plotted signal (a min/max envelope: a spike of
//! one period is never averaged away), the counts of misses and the faults active. The page
//! receives buckets, never samples, so what it costs is the same at 100 Hz and at 10 kHz
//! (100 buckets a second), and it merges buckets further down to one per pixel column.
//!
//! Besides the buckets: the latest sample exactly as it came (the readouts), each fault's
//! beginning and end, and the latency legs' p50/p99 over the last second and their histogram
//! over the run.

use hdrhistogram::Histogram;
use maglev_shared::telemetry::{
    FAULT_KINDS, FLAG_FOREIGN, FLAG_LATE_WAKEUP, FLAG_MISSED, FLAG_REJECTED,
};
use serde::Serialize;

/// Simulated time one bucket covers: 1000 buckets in a 10 s window, one per pixel column of a
/// wide plot.
pub const BUCKET_S: f64 = 0.01;

/// The latency legs, in the order of [`Point::legs_us`].
pub const LEGS: [&str; 5] = [
    "wake_late",
    "plant_to_controller",
    "compute",
    "controller_to_plant",
    "round_trip",
];

/// Histogram bin edges (µs): four a decade from 0.1 µs to 100 ms.
pub fn hist_edges_us() -> Vec<f64> {
    (-4..=20).map(|k| 10f64.powf(k as f64 / 4.0)).collect()
}

/// What the page knows of the run besides its samples.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Meta {
    /// `live` or `replay`.
    pub mode: String,
    pub run_id: String,
    /// The directory a replay reads.
    pub source: String,
    pub period_ns: u64,
    pub magnets: u32,
    /// How many gap and voltage series a bucket holds: one per magnet live, one (the envelope
    /// over all magnets) in a replay of timeseries.csv.
    pub series: usize,
    pub gap_z0_m: f64,
    pub gap_band_m: f64,
    pub landing_gap_m: f64,
    pub supply_limit_v: f64,
}

/// Where the run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// No sample yet: the run has not started (or the viewer has just joined).
    Waiting,
    Attaching,
    Running,
    /// The run's last sample came, with its verdict.
    Ended,
    /// The plant's node went away without a last sample (killed): no verdict.
    Gone,
}

/// One sample as the envelope takes it (live telemetry or a row of a finished run).
#[derive(Debug, Clone, Copy)]
pub struct Point<'a> {
    pub seq: u64,
    pub t: f64,
    /// Per series: the lowest and highest gap (m) and voltage (V) the sample holds.
    pub gap_lo: &'a [f64],
    pub gap_hi: &'a [f64],
    pub volt_lo: &'a [f64],
    pub volt_hi: &'a [f64],
    pub a_l: f64,
    pub a_v: f64,
    /// [`LEGS`] in µs, NaN where unknown.
    pub legs_us: [f64; 5],
    pub flags: u32,
    pub faults: u32,
    /// The period's scheduled start (CLOCK_MONOTONIC ns; 0 when unknown).
    pub scheduled_ns: u64,
}

/// Min and max of one signal over a bucket (JSON null while empty).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Range(pub f64, pub f64);

impl Range {
    const EMPTY: Self = Self(f64::INFINITY, f64::NEG_INFINITY);
    fn take(&mut self, lo: f64, hi: f64) {
        if lo.is_finite() {
            self.0 = self.0.min(lo);
        }
        if hi.is_finite() {
            self.1 = self.1.max(hi);
        }
    }
}

/// One bucket of the envelope.
#[derive(Debug, Clone, Serialize)]
pub struct Bucket {
    /// First and last period folded in, and their simulated times.
    pub s0: u64,
    pub s1: u64,
    pub t0: f64,
    pub t1: f64,
    /// Samples folded in.
    pub n: u32,
    pub gap: Vec<Range>,
    pub volt: Vec<Range>,
    pub a_l: Range,
    pub a_v: Range,
    /// Latency legs (µs) in [`LEGS`] order.
    pub legs: [Range; 5],
    pub missed: u32,
    pub late_wakeups: u32,
    pub rejected: u32,
    pub foreign: u32,
    /// Fault kinds active at any sample of the bucket (bits of `FAULT_KINDS`).
    pub faults: u32,
}

impl Bucket {
    fn new(p: &Point) -> Self {
        Self {
            s0: p.seq,
            s1: p.seq,
            t0: p.t,
            t1: p.t,
            n: 0,
            gap: vec![Range::EMPTY; p.gap_lo.len()],
            volt: vec![Range::EMPTY; p.volt_lo.len()],
            a_l: Range::EMPTY,
            a_v: Range::EMPTY,
            legs: [Range::EMPTY; 5],
            missed: 0,
            late_wakeups: 0,
            rejected: 0,
            foreign: 0,
            faults: 0,
        }
    }

    fn take(&mut self, p: &Point) {
        self.s1 = p.seq;
        self.t1 = p.t;
        self.n += 1;
        for (r, (&lo, &hi)) in self.gap.iter_mut().zip(p.gap_lo.iter().zip(p.gap_hi)) {
            r.take(lo, hi);
        }
        for (r, (&lo, &hi)) in self.volt.iter_mut().zip(p.volt_lo.iter().zip(p.volt_hi)) {
            r.take(lo, hi);
        }
        self.a_l.take(p.a_l, p.a_l);
        self.a_v.take(p.a_v, p.a_v);
        for (r, &v) in self.legs.iter_mut().zip(&p.legs_us) {
            r.take(v, v);
        }
        self.missed += u32::from(p.flags & FLAG_MISSED != 0);
        self.late_wakeups += u32::from(p.flags & FLAG_LATE_WAKEUP != 0);
        self.rejected += u32::from(p.flags & FLAG_REJECTED != 0);
        self.foreign += u32::from(p.flags & FLAG_FOREIGN != 0);
        self.faults |= p.faults;
    }
}

/// A fault kind's stretch of activity.
#[derive(Debug, Clone, Serialize)]
pub struct FaultSpan {
    pub kind: String,
    pub begin_seq: u64,
    pub begin_t: f64,
    /// The scheduled start of the first period it was active in (CLOCK_MONOTONIC ns, as a
    /// string: JSON numbers lose precision past 2^53).
    pub begin_mono_ns: String,
    pub end_t: Option<f64>,
}

/// The legs' live percentiles and their histogram over the run.
#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    /// Over the last one to two seconds of samples, per leg (µs; null with no sample).
    pub p50_us: [Option<f64>; 5],
    pub p99_us: [Option<f64>; 5],
    /// Over the run: bin edges (µs) and counts per leg.
    pub edges_us: Vec<f64>,
    pub counts: Vec<Vec<u64>>,
}

/// The run's state and its decimated history.
pub struct Envelope {
    pub meta: Meta,
    pub phase: Phase,
    pub verdict: Option<u32>,
    /// The latest sample, as JSON (exact values: shortest round-trip).
    pub latest: Option<serde_json::Value>,
    bucket_periods: u64,
    buckets: Vec<Bucket>,
    open: Option<Bucket>,
    faults: Vec<FaultSpan>,
    active: u32,
    second: Vec<Histogram<u64>>,
    previous: Vec<Histogram<u64>>,
    second_start: Option<u64>,
    run: Vec<Histogram<u64>>,
    /// Samples taken, and periods that never reached the viewer (seq gaps).
    pub received: u64,
    pub lost: u64,
    pub first_seq: Option<u64>,
    last_seq: Option<u64>,
    /// Bumped by every change, so a client knows when there is something new.
    pub version: u64,
    /// Anything the page should say (e.g. a recording that stopped).
    pub notes: Vec<String>,
}

fn histograms() -> Vec<Histogram<u64>> {
    (0..LEGS.len())
        .map(|_| Histogram::new_with_bounds(1, 60_000_000_000, 2).expect("valid bounds"))
        .collect()
}

impl Envelope {
    pub fn new(meta: Meta) -> Self {
        Self {
            meta,
            phase: Phase::Waiting,
            verdict: None,
            latest: None,
            bucket_periods: 1,
            buckets: Vec::new(),
            open: None,
            faults: Vec::new(),
            active: 0,
            second: histograms(),
            previous: histograms(),
            second_start: None,
            run: histograms(),
            received: 0,
            lost: 0,
            first_seq: None,
            last_seq: None,
            version: 0,
            notes: Vec::new(),
        }
    }

    /// Sets the period (and with it how many periods a bucket holds).
    pub fn set_period(&mut self, period_ns: u64) {
        self.meta.period_ns = period_ns;
        self.bucket_periods = ((BUCKET_S * 1e9 / period_ns.max(1) as f64).round() as u64).max(1);
    }

    pub fn bucket_periods(&self) -> u64 {
        self.bucket_periods
    }

    /// Folds one sample in.
    pub fn take(&mut self, p: &Point) {
        self.version += 1;
        self.received += 1;
        if let Some(last) = self.last_seq {
            if p.seq > last + 1 {
                self.lost += p.seq - last - 1;
            }
        } else {
            self.first_seq = Some(p.seq);
        }
        self.last_seq = Some(p.seq);
        let index = p.seq / self.bucket_periods;
        if self
            .open
            .as_ref()
            .is_some_and(|b| b.s0 / self.bucket_periods != index)
        {
            self.buckets.extend(self.open.take());
        }
        self.open.get_or_insert_with(|| Bucket::new(p)).take(p);
        self.track_faults(p);
        self.track_latency(p);
    }

    fn track_faults(&mut self, p: &Point) {
        let begun = p.faults & !self.active;
        let ended = self.active & !p.faults;
        for (i, kind) in FAULT_KINDS.iter().enumerate() {
            if ended & (1 << i) != 0 {
                if let Some(f) = self
                    .faults
                    .iter_mut()
                    .rev()
                    .find(|f| f.kind == *kind && f.end_t.is_none())
                {
                    f.end_t = Some(p.t);
                }
            }
            if begun & (1 << i) != 0 {
                self.faults.push(FaultSpan {
                    kind: (*kind).to_string(),
                    begin_seq: p.seq,
                    begin_t: p.t,
                    begin_mono_ns: p.scheduled_ns.to_string(),
                    end_t: None,
                });
            }
        }
        self.active = p.faults;
    }

    fn track_latency(&mut self, p: &Point) {
        let per_second = (1e9 / self.meta.period_ns.max(1) as f64).round().max(1.0) as u64;
        let start = *self.second_start.get_or_insert(p.seq);
        if p.seq >= start + per_second {
            std::mem::swap(&mut self.previous, &mut self.second);
            self.second.iter_mut().for_each(Histogram::reset);
            self.second_start = Some(p.seq);
        }
        for (i, &us) in p.legs_us.iter().enumerate() {
            if us.is_finite() && us >= 0.0 {
                let ns = ((us * 1e3).round() as u64).clamp(1, 60_000_000_000);
                let _ = self.second[i].record(ns);
                let _ = self.run[i].record(ns);
            }
        }
    }

    /// Closes the open bucket (the run ended).
    pub fn close(&mut self) {
        self.buckets.extend(self.open.take());
        self.version += 1;
    }

    /// Closed buckets from `from` on.
    pub fn buckets_from(&self, from: usize) -> &[Bucket] {
        &self.buckets[from.min(self.buckets.len())..]
    }

    pub fn faults(&self) -> &[FaultSpan] {
        &self.faults
    }

    pub fn latency(&self) -> Latency {
        let mut p50 = [None; 5];
        let mut p99 = [None; 5];
        for i in 0..LEGS.len() {
            let mut h = self.previous[i].clone();
            let _ = h.add(&self.second[i]);
            if !h.is_empty() {
                p50[i] = Some(h.value_at_quantile(0.5) as f64 / 1e3);
                p99[i] = Some(h.value_at_quantile(0.99) as f64 / 1e3);
            }
        }
        let edges = hist_edges_us();
        let counts = self
            .run
            .iter()
            .map(|h| {
                let mut c = vec![0u64; edges.len() - 1];
                for v in h.iter_recorded() {
                    let us = v.value_iterated_to() as f64 / 1e3;
                    let bin = edges.partition_point(|&e| e <= us).saturating_sub(1);
                    let last = c.len() - 1;
                    c[bin.min(last)] += v.count_at_value();
                }
                c
            })
            .collect();
        Latency {
            p50_us: p50,
            p99_us: p99,
            edges_us: edges,
            counts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(seq: u64, gap: &[f64]) -> Point<'_> {
        Point {
            seq,
            t: seq as f64 * 1e-3,
            gap_lo: gap,
            gap_hi: gap,
            volt_lo: gap,
            volt_hi: gap,
            a_l: seq as f64,
            a_v: 0.0,
            legs_us: [1.0, f64::NAN, 2.0, 3.0, 10.0],
            flags: if seq == 3 { FLAG_MISSED } else { 0 },
            faults: if (5..15).contains(&seq) { 1 << 2 } else { 0 },
            scheduled_ns: 1000 + seq,
        }
    }

    #[test]
    fn buckets_keep_the_extremes_of_their_periods() {
        let mut e = Envelope::new(Meta::default());
        e.set_period(1_000_000);
        assert_eq!(e.bucket_periods(), 10);
        for s in 0..25 {
            let g = [s as f64, -(s as f64)];
            e.take(&point(s, &g));
        }
        e.close();
        let b = e.buckets_from(0);
        assert_eq!(b.len(), 3);
        assert_eq!((b[0].s0, b[0].s1, b[0].n), (0, 9, 10));
        assert_eq!((b[1].gap[0].0, b[1].gap[0].1), (10.0, 19.0));
        assert_eq!((b[1].gap[1].0, b[1].gap[1].1), (-19.0, -10.0));
        assert_eq!(b[0].missed, 1);
        assert_eq!(b[0].legs[1].0, f64::INFINITY, "unknown legs stay empty");
        let f = e.faults();
        assert_eq!(f.len(), 1);
        assert_eq!(
            (f[0].kind.as_str(), f[0].begin_seq, f[0].end_t),
            ("stall", 5, Some(0.015))
        );
        assert_eq!(f[0].begin_mono_ns, "1005");
    }

    #[test]
    fn gaps_in_the_sequence_count_as_lost() {
        let mut e = Envelope::new(Meta::default());
        e.set_period(1_000_000);
        e.take(&point(7, &[0.0]));
        e.take(&point(8, &[0.0]));
        e.take(&point(12, &[0.0]));
        assert_eq!((e.first_seq, e.lost, e.received), (Some(7), 3, 3));
    }

    #[test]
    fn latency_percentiles_come_from_the_legs() {
        let mut e = Envelope::new(Meta::default());
        e.set_period(1_000_000);
        for s in 0..100 {
            e.take(&point(s, &[0.0]));
        }
        let l = e.latency();
        assert!((l.p50_us[4].unwrap() - 10.0).abs() < 0.1);
        assert_eq!(l.p50_us[1], None);
        assert_eq!(l.counts[4].iter().sum::<u64>(), 100);
    }
}
