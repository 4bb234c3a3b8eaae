//! The reader of a live run: one iceoryx2 node of the run's prefix with one subscriber on the
//! telemetry channel, and nothing else. It never publishes, never opens another channel, and
//! only takes samples from the plant's own node.
//!
//! It polls every millisecond: the channel's buffer holds 512 samples (51 ms at 10 kHz), so a
//! viewer that is starved of the CPU for longer loses its oldest samples — counted, shown on
//! the page and in the recording — and the loop never knows.

use crate::cdr;
use crate::discover;
use crate::envelope::{Meta, Phase, Point, LEGS};
use crate::hub::{Encoded, Hub};
use anyhow::{bail, Context, Result};
use maglev_shared::contract::{Channel, RunId};
use maglev_shared::ipc::{self, Ipc, PeerId};
use maglev_shared::rt::stop_requested;
use maglev_shared::telemetry::{Telemetry, FAULT_KINDS, RUN_ATTACHING, RUN_ENDED, UNKNOWN_NS};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How often the reader looks for samples.
const POLL: Duration = Duration::from_millis(1);
/// How often it checks that the plant is still alive.
const ALIVE_CHECK: Duration = Duration::from_millis(250);

/// How a live run ended, as far as the viewer saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The run's last sample came, with this verdict.
    Ended(u32),
    /// The plant went away without one.
    Gone,
    /// The viewer was asked to stop.
    Stopped,
}

fn legs_us(t: &Telemetry) -> [f64; 5] {
    let l = t.phases.legs();
    let us = |ns: u64| {
        if ns == UNKNOWN_NS {
            f64::NAN
        } else {
            ns as f64 / 1e3
        }
    };
    let v = [
        us(l.wake_late_ns),
        us(l.plant_to_controller_ns),
        us(l.compute_ns),
        us(l.controller_to_plant_ns),
        us(l.round_trip_ns),
    ];
    debug_assert_eq!(v.len(), LEGS.len());
    v
}

/// The page's readouts of one sample: its values exactly as published.
pub fn latest_json(t: &Telemetry) -> serde_json::Value {
    let n = (t.magnets as usize).min(t.gap_z_m.len());
    let gaps = &t.gap_z_m[..n];
    let faults: Vec<&str> = FAULT_KINDS
        .iter()
        .enumerate()
        .filter(|(i, _)| t.faults_active & (1 << i) != 0)
        .map(|(_, k)| *k)
        .collect();
    let legs = legs_us(t);
    serde_json::json!({
        "seq": t.seq,
        "t_s": t.t_sim_s,
        "gap_z_m": gaps,
        "voltage_v": &t.voltage_v[..n],
        "current_a": &t.current_a[..n],
        "gap_z_min_m": gaps.iter().copied().fold(f64::INFINITY, f64::min),
        "gap_z_max_m": gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        "voltage_mean_v": cdr::mean(&t.voltage_v[..n]),
        "current_mean_a": cdr::mean(&t.current_a[..n]),
        "x_front_m": t.car.x_front_m,
        "a_l_m_s2": t.car.a_l_m_s2,
        "a_v_m_s2": t.car.a_v_m_s2,
        "u_lc_m": t.car.lateral_m,
        "theta_z_rad": t.car.yaw_rad,
        "u_vc_m": t.car.vertical_m,
        "theta_y_rad": t.car.pitch_rad,
        "lateral_force_n": t.car.lateral_force_n,
        "yaw_moment_nm": t.car.yaw_moment_nm,
        "legs_us": legs,
        "flags": t.flags,
        "faults": faults,
        "misses_total": t.misses_total,
        "late_replies_total": t.late_replies_total,
        "rejected_total": t.rejected_total,
        "foreign_total": t.foreign_total,
    })
}

fn meta_of(run: &RunId, t: &Telemetry) -> Meta {
    Meta {
        mode: "live".into(),
        run_id: run.to_string(),
        source: String::new(),
        period_ns: t.period_ns,
        magnets: t.magnets,
        series: (t.magnets as usize).min(t.gap_z_m.len()),
        gap_z0_m: t.gap_z0_m,
        gap_band_m: t.gap_band_m,
        landing_gap_m: t.landing_gap_m,
        supply_limit_v: t.supply_limit_v,
    }
}

/// Folds a batch of samples into the hub (one lock), encodes them for Foxglove and the
/// recorder if anyone wants them.
fn absorb(hub: &Hub, run: &RunId, batch: &[Telemetry]) {
    let Some(last) = batch.last() else { return };
    hub.with(|e| {
        if e.meta.period_ns == 0 {
            e.meta = meta_of(run, last);
            e.set_period(last.period_ns);
        }
        for t in batch {
            let n = e.meta.series.min(t.gap_z_m.len());
            e.take(&Point {
                seq: t.seq,
                t: t.t_sim_s,
                gap_lo: &t.gap_z_m[..n],
                gap_hi: &t.gap_z_m[..n],
                volt_lo: &t.voltage_v[..n],
                volt_hi: &t.voltage_v[..n],
                a_l: t.car.a_l_m_s2,
                a_v: t.car.a_v_m_s2,
                legs_us: legs_us(t),
                flags: t.flags,
                faults: t.faults_active,
                scheduled_ns: t.phases.scheduled_ns,
            });
        }
        e.latest = Some(latest_json(last));
        e.phase = match last.state {
            RUN_ENDED => Phase::Ended,
            RUN_ATTACHING => Phase::Attaching,
            _ => Phase::Running,
        };
        e.verdict = Some(last.verdict);
        if last.state == RUN_ENDED {
            e.close();
        }
    });
    if hub.wants_encoded() {
        for t in batch {
            hub.fan_out(Arc::new(Encoded {
                seq: t.seq,
                log_time_ns: cdr::log_time_ns(t),
                publish_time_ns: t.phases.sample_sent_ns,
                data: cdr::encode(t),
            }));
        }
    }
}

/// Waits (if asked to) until the run's plant is alive; fails at once otherwise.
pub fn await_plant(run: &RunId, wait: bool) -> Result<Option<(PeerId, u32)>> {
    loop {
        if let Some(p) = discover::plant_of(run) {
            return Ok(Some(p));
        }
        if !wait {
            bail!(
                "no run '{run}' under way; runs under way: {} (start the run first, or pass --wait)",
                discover::describe(&discover::runs_under_way())
            );
        }
        if stop_requested() {
            return Ok(None);
        }
        // Often: the run's first periods come a few ms after its plant appears, and a viewer
        // that waits for the run is there to see them (the telemetry keeps no history).
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Watches the run until it ends, the plant goes away, or a stop is asked for.
pub fn watch(run: &RunId, plant: PeerId, hub: &Hub) -> Result<Outcome> {
    // Declared first so it drops last: the last process of the run out cleans its files.
    let _leftovers = ipc::Leftovers::<Ipc>::new(run);
    let node = ipc::node::<Ipc>(run, "maglev-scope").context("cannot join the run")?;
    // The plant's node is alive a moment before its services exist.
    let started = Instant::now();
    let factory = loop {
        match ipc::open_pubsub::<Ipc, Telemetry>(&node, run, Channel::Telemetry) {
            Ok(f) => break f,
            Err(e) => {
                if discover::plant_of(run).is_none() {
                    hub.with(|e| e.phase = Phase::Gone);
                    return Ok(Outcome::Gone);
                }
                if started.elapsed() > Duration::from_secs(10) || stop_requested() {
                    return Err(e).context("the run has no telemetry channel");
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    };
    let sub = ipc::subscriber(&factory, Channel::Telemetry).with_context(|| {
        format!(
            "cannot read the run's telemetry: it admits {} readers at once",
            ipc::qos(Channel::Telemetry).max_subscribers
        )
    })?;
    let mut batch: Vec<Telemetry> = Vec::with_capacity(ipc::TELEMETRY_BUFFER);
    let mut last_check = Instant::now();
    let mut foreign = 0u64;
    let outcome = loop {
        batch.clear();
        while let Some(r) = ipc::receive(&sub, Channel::Telemetry)? {
            if r.sender == plant {
                batch.push(r.value);
            } else {
                foreign += 1;
            }
            if batch.len() == batch.capacity() {
                absorb(hub, run, &batch);
                batch.clear();
            }
        }
        absorb(hub, run, &batch);
        if let Some(t) = batch.iter().find(|t| t.state == RUN_ENDED) {
            break Outcome::Ended(t.verdict);
        }
        if stop_requested() {
            break Outcome::Stopped;
        }
        if last_check.elapsed() >= ALIVE_CHECK {
            last_check = Instant::now();
            if ipc::node_alive::<Ipc>(run, &plant)? != Some(true) {
                // Whatever it published before it went is still waiting: read it first.
                let mut tail = Vec::new();
                while let Some(r) = ipc::receive(&sub, Channel::Telemetry)? {
                    if r.sender == plant {
                        tail.push(r.value);
                    }
                }
                absorb(hub, run, &tail);
                if let Some(t) = tail.iter().find(|t| t.state == RUN_ENDED) {
                    break Outcome::Ended(t.verdict);
                }
                hub.with(|e| {
                    e.phase = Phase::Gone;
                    e.close();
                });
                break Outcome::Gone;
            }
        }
        std::thread::sleep(POLL);
    };
    if foreign > 0 {
        hub.with(|e| {
            e.notes.push(format!(
                "{foreign} telemetry samples from a node other than the plant's were ignored"
            ))
        });
    }
    drop(sub);
    drop(factory);
    drop(node);
    Ok(outcome)
}
