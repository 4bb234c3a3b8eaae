//! The Foxglove WebSocket protocol (github.com/foxglove/ws-protocol, docs/spec.md), the part
//! a viewer of one live channel needs: `serverInfo` and `advertise` on connection, `subscribe`
//! and `unsubscribe` from the client, binary message data (opcode 1: subscription id, a time
//! stamp, the CDR message), and `status` messages for the run's state. No client publishing,
//! parameters or services are offered (so nothing a client sends can reach the run).
//!
//! Subprotocols: `foxglove.sdk.v1` (current Foxglove and Lichtblick) and the older
//! `foxglove.websocket.v1`, the same messages under both names.

use crate::cdr;
use crate::envelope::Phase;
use crate::hub::{Hub, Outlet, OUTLET_DEPTH};
use serde_json::json;
use std::net::TcpStream;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::Duration;
use tungstenite::{Message, WebSocket};

/// The subprotocols served, newest first.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// The one channel's id.
pub const CHANNEL_ID: u64 = 1;

/// The first subprotocol of ours that the client offers.
pub fn chosen(offered: &str) -> Option<&'static str> {
    let offered: Vec<&str> = offered.split(',').map(str::trim).collect();
    SUBPROTOCOLS.into_iter().find(|p| offered.contains(p))
}

fn server_info(hub: &Hub) -> String {
    let (run_id, period_ns, magnets) =
        hub.with(|e| (e.meta.run_id.clone(), e.meta.period_ns, e.meta.magnets));
    json!({
        "op": "serverInfo",
        "name": format!("maglev-scope {} (run {run_id})", env!("CARGO_PKG_VERSION")),
        "capabilities": [],
        "metadata": {
            "run_id": run_id,
            "period_ns": period_ns.to_string(),
            "magnets": magnets.to_string(),
        },
        "sessionId": format!("{}-{}", std::process::id(), maglev_shared::clock::monotonic_ns()),
    })
    .to_string()
}

fn advertise() -> String {
    json!({
        "op": "advertise",
        "channels": [{
            "id": CHANNEL_ID,
            "topic": cdr::TOPIC,
            "encoding": "cdr",
            "schemaName": cdr::SCHEMA_NAME,
            "schema": cdr::schema(),
            "schemaEncoding": "ros2msg",
        }],
    })
    .to_string()
}

fn status(level: u8, message: &str) -> Message {
    Message::text(json!({"op": "status", "level": level, "message": message}).to_string())
}

/// One message-data frame.
pub fn message_data(subscription: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(0x01);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&log_time_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

struct Subscription {
    id: u32,
    rx: Receiver<Arc<crate::hub::Encoded>>,
    dropped: Arc<AtomicU64>,
    reported: u64,
}

/// Serves one Foxglove client until it goes away.
pub fn serve(mut ws: WebSocket<TcpStream>, hub: &Hub) {
    let _ = ws
        .get_mut()
        .set_read_timeout(Some(Duration::from_millis(5)));
    if ws.send(Message::text(server_info(hub))).is_err() {
        return;
    }
    if hub.live {
        if ws.send(Message::text(advertise())).is_err() {
            return;
        }
    } else {
        let _ = ws.send(status(
            1,
            "a replay has no live channel: open the page instead",
        ));
    }
    let mut sub: Option<Subscription> = None;
    let mut said_phase = None;
    loop {
        match ws.read() {
            Ok(Message::Text(t)) => {
                if let Some(reply) = on_request(t.as_str(), &mut sub, hub) {
                    if ws.send(reply).is_err() {
                        return;
                    }
                }
            }
            Ok(Message::Close(_)) => return,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
        let phase = hub.with(|e| (e.phase, e.verdict));
        if said_phase != Some(phase) {
            said_phase = Some(phase);
            let text = match phase {
                (Phase::Ended, Some(v)) => {
                    Some(format!("run ended: {} (exit {v})", crate::verdict::name(v)))
                }
                (Phase::Gone, _) => Some("the plant went away without a verdict".into()),
                _ => None,
            };
            if let Some(t) = text {
                // Every period queued before the end goes out before the word that it ended.
                if let Some(s) = sub.as_mut() {
                    if !forward(&mut ws, s, true) {
                        return;
                    }
                }
                if ws.send(status(0, &t)).is_err() {
                    return;
                }
            }
        }
        if let Some(s) = sub.as_mut() {
            if !forward(&mut ws, s, false) {
                return;
            }
        }
    }
}

/// Sends what is queued for the subscription (up to a few ms' worth, or all of it with
/// `drain`); false once the connection is gone.
fn forward(ws: &mut WebSocket<TcpStream>, s: &mut Subscription, drain: bool) -> bool {
    let mut sent = 0;
    loop {
        let wait = if sent == 0 && !drain { 5 } else { 0 };
        let m = match s.rx.recv_timeout(Duration::from_millis(wait)) {
            Ok(m) => m,
            Err(RecvTimeoutError::Timeout) => break,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        if ws
            .write(Message::binary(message_data(s.id, m.log_time_ns, &m.data)))
            .is_err()
        {
            return false;
        }
        sent += 1;
        if sent >= 2_000 && !drain {
            break;
        }
    }
    let dropped = s.dropped.load(Ordering::Relaxed);
    if dropped > s.reported {
        s.reported = dropped;
        let _ = ws.write(status(
            1,
            &format!("{dropped} messages dropped so far: this client reads slower than the run publishes"),
        ));
    }
    ws.flush().is_ok()
}

/// Handles a JSON request; returns a status to send back, if any.
fn on_request(text: &str, sub: &mut Option<Subscription>, hub: &Hub) -> Option<Message> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return Some(status(2, "not JSON"));
    };
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                let (Some(id), Some(channel)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                    return Some(status(
                        2,
                        "subscribe: each subscription needs id and channelId",
                    ));
                };
                if channel != CHANNEL_ID || !hub.live {
                    return Some(status(2, &format!("no channel {channel}")));
                }
                let (tx, rx) = sync_channel(OUTLET_DEPTH);
                let dropped = Arc::new(AtomicU64::new(0));
                hub.add_outlet(Outlet {
                    tx,
                    dropped: dropped.clone(),
                });
                *sub = Some(Subscription {
                    id: id as u32,
                    rx,
                    dropped,
                    reported: 0,
                });
            }
            None
        }
        Some("unsubscribe") => {
            let ids: Vec<u64> = v["subscriptionIds"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|i| i.as_u64())
                .collect();
            if sub.as_ref().is_some_and(|s| ids.contains(&u64::from(s.id))) {
                *sub = None;
            }
            None
        }
        Some(op) => Some(status(1, &format!("'{op}' is not offered by this server"))),
        None => Some(status(2, "a request needs an op")),
    }
}
