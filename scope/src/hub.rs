//! What the reader shares with the clients: the envelope behind a lock (held for a batch of
//! samples at a time, and by a client only to copy out what is new), and a bounded queue per
//! Foxglove client and for the recorder, which drop and count rather than wait.

use crate::envelope::{Bucket, Envelope, FaultSpan, Latency, Meta, Phase};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};

/// One sample encoded for Foxglove and MCAP (CDR), with its stamps.
#[derive(Debug)]
pub struct Encoded {
    pub seq: u64,
    /// Simulated time (ns): the time axis of every tool.
    pub log_time_ns: u64,
    /// When the plant published it (CLOCK_MONOTONIC ns).
    pub publish_time_ns: u64,
    pub data: Vec<u8>,
}

/// A Foxglove client's queue: samples its connection thread sends on.
pub struct Outlet {
    pub tx: SyncSender<Arc<Encoded>>,
    /// Samples this client missed because it read too slowly.
    pub dropped: Arc<AtomicU64>,
}

/// Samples a Foxglove client's queue holds (two seconds at 10 kHz).
pub const OUTLET_DEPTH: usize = 20_000;

pub struct Hub {
    env: Mutex<Envelope>,
    outlets: Mutex<Vec<Outlet>>,
    recorder: Mutex<Option<Outlet>>,
    /// Whether anyone wants encoded samples (a Foxglove client or the recorder).
    wanted: AtomicBool,
    /// Whether live Foxglove data is served (not in a replay).
    pub live: bool,
}

/// What a page client receives: everything new since its last frame.
/// (Copied out under the lock, serialised after it: a new client's whole history must not
/// hold the reader up.)
#[derive(Serialize)]
pub struct Frame {
    pub meta: Meta,
    pub phase: Phase,
    pub verdict: Option<u32>,
    pub verdict_name: Option<String>,
    pub latest: Option<serde_json::Value>,
    /// True in a client's first frame: `buckets` is the whole history.
    pub reset: bool,
    pub buckets: Vec<Bucket>,
    pub bucket_periods: u64,
    pub faults: Vec<FaultSpan>,
    pub latency: Latency,
    pub received: u64,
    pub lost: u64,
    pub first_seq: Option<u64>,
    pub notes: Vec<String>,
}

/// A page client's place in the history.
#[derive(Debug, Default, Clone, Copy)]
pub struct Cursor {
    pub sent_buckets: usize,
    pub version: Option<u64>,
}

impl Hub {
    pub fn new(meta: Meta, live: bool) -> Arc<Self> {
        Self::with_envelope(Envelope::new(meta), live)
    }

    pub fn with_envelope(env: Envelope, live: bool) -> Arc<Self> {
        Arc::new(Self {
            env: Mutex::new(env),
            outlets: Mutex::new(Vec::new()),
            recorder: Mutex::new(None),
            wanted: AtomicBool::new(false),
            live,
        })
    }

    /// Runs `f` on the envelope (the reader's side).
    pub fn with<R>(&self, f: impl FnOnce(&mut Envelope) -> R) -> R {
        let mut e = self.env.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut e)
    }

    /// The next frame for a page client, as JSON, or None if nothing changed.
    pub fn frame(&self, cursor: &mut Cursor) -> Option<String> {
        let frame = {
            let e = self.env.lock().unwrap_or_else(|e| e.into_inner());
            if cursor.version == Some(e.version) {
                return None;
            }
            let reset = cursor.version.is_none();
            let from = if reset { 0 } else { cursor.sent_buckets };
            let buckets = e.buckets_from(from).to_vec();
            cursor.sent_buckets = from + buckets.len();
            cursor.version = Some(e.version);
            Frame {
                meta: e.meta.clone(),
                phase: e.phase,
                verdict: e.verdict,
                verdict_name: e.verdict.map(crate::verdict::name),
                latest: e.latest.clone(),
                reset,
                buckets,
                bucket_periods: e.bucket_periods(),
                faults: e.faults().to_vec(),
                latency: e.latency(),
                received: e.received,
                lost: e.lost,
                first_seq: e.first_seq,
                notes: e.notes.clone(),
            }
        };
        Some(serde_json::to_string(&frame).expect("a frame serialises"))
    }

    /// The run's state for scripts (`GET /state.json`): the frame without its history.
    pub fn state_json(&self) -> String {
        let e = self.env.lock().unwrap_or_else(|e| e.into_inner());
        serde_json::json!({
            "meta": &e.meta,
            "phase": e.phase,
            "verdict": e.verdict,
            "verdict_name": e.verdict.map(crate::verdict::name),
            "latest": &e.latest,
            "faults": e.faults(),
            "received": e.received,
            "lost": e.lost,
            "first_seq": e.first_seq,
            "buckets": e.buckets_from(0).len(),
            "foxglove_clients": self.outlets.lock().map_or(0, |o| o.len()),
            "notes": &e.notes,
        })
        .to_string()
    }

    pub fn add_outlet(&self, o: Outlet) {
        self.outlets
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(o);
        self.wanted.store(true, Ordering::Relaxed);
    }

    pub fn set_recorder(&self, o: Option<Outlet>) {
        let some = o.is_some();
        *self.recorder.lock().unwrap_or_else(|e| e.into_inner()) = o;
        if some {
            self.wanted.store(true, Ordering::Relaxed);
        }
    }

    /// Whether the reader should encode samples at all.
    pub fn wants_encoded(&self) -> bool {
        self.wanted.load(Ordering::Relaxed)
    }

    /// Hands one encoded sample to every Foxglove client and the recorder. A full queue drops
    /// the sample for that client only (counted); a closed one is removed.
    pub fn fan_out(&self, s: Arc<Encoded>) {
        let offer = |o: &Outlet| match o.tx.try_send(s.clone()) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                o.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        };
        let mut outlets = self.outlets.lock().unwrap_or_else(|e| e.into_inner());
        outlets.retain(offer);
        let mut rec = self.recorder.lock().unwrap_or_else(|e| e.into_inner());
        if rec.as_ref().is_some_and(|o| !offer(o)) {
            *rec = None;
        }
        self.wanted
            .store(!outlets.is_empty() || rec.is_some(), Ordering::Relaxed);
    }

    /// Closes every queue: clients and the recorder see the end of the data.
    pub fn close_outlets(&self) {
        self.outlets
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
        *self.recorder.lock().unwrap_or_else(|e| e.into_inner()) = None;
        self.wanted.store(false, Ordering::Relaxed);
    }
}
