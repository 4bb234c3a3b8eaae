//! Raw iceoryx2 ping-pong with the loop's own message types and services: `StateSample` one way,
//! `Command` back, created with `maglev_shared::ipc` (same quality of service as the loop) under
//! a run id of its own, zero-copy `loan_uninit → write_payload → send`. The pong side busy-polls
//! or sleeps on the `wake` event, as `maglev-controller --wait spin|event` does.

use crate::harness::{PingEnd, PongEnd, Served};
use anyhow::{anyhow, Context, Result};
use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{Channel, RunId, SHUTDOWN_SEQ};
use maglev_shared::ipc::{self, EventFactory, IpcNode, Pub, PubSubFactory, Sub};
use maglev_shared::ipc::{WakeListener, WakeNotifier};
use maglev_shared::messages::{Command, StateSample};
use std::time::Duration;

fn e<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> anyhow::Error {
    move |err| anyhow!("{what}: {err:?}")
}

/// The ping side: creates the services (as the plant does) before the pong is started.
pub struct IoxPing {
    state_pub: Pub<StateSample>,
    cmd_sub: Sub<Command>,
    notifier: Option<WakeNotifier>,
    _factories: (
        PubSubFactory<StateSample>,
        PubSubFactory<Command>,
        EventFactory,
    ),
    _node: IpcNode,
}

impl IoxPing {
    pub fn create(run: &RunId, event: bool) -> Result<Self> {
        let node = ipc::node(run, "bench-ping")?;
        let state_f = ipc::create_pubsub::<StateSample>(&node, run, Channel::State)?;
        let cmd_f = ipc::create_pubsub::<Command>(&node, run, Channel::Command)?;
        let wake_f = ipc::create_wake(&node, run)?;
        let state_pub = ipc::publisher(&state_f, run, Channel::State)?;
        let cmd_sub = ipc::subscriber(&cmd_f, run, Channel::Command)?;
        let notifier = if event {
            Some(
                wake_f
                    .notifier_builder()
                    .create()
                    .map_err(e("wake notifier"))?,
            )
        } else {
            None
        };
        Ok(Self {
            state_pub,
            cmd_sub,
            notifier,
            _factories: (state_f, cmd_f, wake_f),
            _node: node,
        })
    }
}

impl PingEnd for IoxPing {
    #[inline]
    fn send(&mut self, s: &mut StateSample) -> Result<u64> {
        let slot = self.state_pub.loan_uninit().map_err(e("loan"))?;
        let sent = monotonic_ns();
        s.sent_ns = sent;
        slot.write_payload(*s).send().map_err(e("send"))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(e("notify"))?;
        }
        Ok(sent)
    }

    #[inline]
    fn try_recv(&mut self) -> Result<Option<Command>> {
        Ok(self.cmd_sub.receive().map_err(e("receive"))?.map(|c| *c))
    }
}

/// The pong side: opens the ping's services.
pub struct IoxPong {
    state_sub: Sub<StateSample>,
    cmd_pub: Pub<Command>,
    listener: Option<WakeListener>,
    _node: IpcNode,
}

impl IoxPong {
    pub fn open(run: &RunId, event: bool) -> Result<Self> {
        let node = ipc::node(run, "bench-pong")?;
        let state_f = ipc::open_pubsub::<StateSample>(&node, run, Channel::State)
            .context("the ping side's services")?;
        let cmd_f = ipc::open_pubsub::<Command>(&node, run, Channel::Command)?;
        let state_sub = ipc::subscriber(&state_f, run, Channel::State)?;
        let cmd_pub = ipc::publisher(&cmd_f, run, Channel::Command)?;
        let listener = if event {
            Some(
                ipc::open_wake(&node, run)?
                    .listener_builder()
                    .create()
                    .map_err(e("wake listener"))?,
            )
        } else {
            None
        };
        Ok(Self {
            state_sub,
            cmd_pub,
            listener,
            _node: node,
        })
    }
}

impl PongEnd for IoxPong {
    #[inline]
    fn serve_one(
        &mut self,
        answer: &mut dyn FnMut(&StateSample, u64) -> Command,
    ) -> Result<Served> {
        match self.state_sub.receive().map_err(e("receive"))? {
            Some(sample) => {
                let received = monotonic_ns();
                if sample.seq == SHUTDOWN_SEQ {
                    return Ok(Served::Shutdown);
                }
                let cmd = answer(&sample, received);
                drop(sample);
                ipc::send(&self.cmd_pub, cmd).map_err(|m| anyhow!("send: {m}"))?;
                Ok(Served::Answered)
            }
            None => {
                match &self.listener {
                    Some(l) => {
                        let _ = l.timed_wait(|_| {}, Duration::from_millis(50));
                    }
                    None => std::hint::spin_loop(),
                }
                Ok(Served::Idle)
            }
        }
    }
}

/// Removes the small management segment iceoryx2 leaves per prefix, once no node of the run is
/// left (as the plant does at the end of a run).
pub fn remove_leftovers(run: &RunId) {
    if ipc::alive_nodes(run) > 0 {
        return;
    }
    let prefix = run.prefix();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name.starts_with(&prefix) && name.ends_with("global_mgmt") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}
