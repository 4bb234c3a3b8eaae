//! Raw iceoryx2 ping-pong with the loop's own message types and services: `StateSample` one way,
//! `Command` back, created with `maglev_shared::ipc` (same quality of service as the loop) under
//! a run id of its own, zero-copy `loan_uninit → write_payload → send`. The pong side busy-polls
//! or sleeps on the `wake` event, as `maglev-controller --wait spin|event` does.

use crate::harness::{PingEnd, PongEnd, Served};
use anyhow::{Context, Result};
use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{Channel, RunId, SHUTDOWN_SEQ};
use maglev_shared::ipc::{self, Ipc, IpcError};
use maglev_shared::messages::{Command, StateSample};
use std::time::Duration;

type Pub<T> = ipc::Pub<Ipc, T>;
type Sub<T> = ipc::Sub<Ipc, T>;
type PubSubFactory<T> = ipc::PubSubFactory<Ipc, T>;

/// The ping side: creates the services (as the plant does) before the pong is started.
pub struct IoxPing {
    state_pub: Pub<StateSample>,
    cmd_sub: Sub<Command>,
    notifier: Option<ipc::WakeNotifier<Ipc>>,
    _factories: (
        PubSubFactory<StateSample>,
        PubSubFactory<Command>,
        ipc::EventFactory<Ipc>,
    ),
    _node: ipc::IpcNode<Ipc>,
}

impl IoxPing {
    pub fn create(run: &RunId, event: bool) -> Result<Self> {
        let node = ipc::node::<Ipc>(run, "bench-ping")?;
        let state_f = ipc::create_pubsub::<Ipc, StateSample>(&node, run, Channel::State)?;
        let cmd_f = ipc::create_pubsub::<Ipc, Command>(&node, run, Channel::Command)?;
        let wake_f = ipc::create_wake(&node, run)?;
        let state_pub = ipc::publisher(&state_f, Channel::State)?;
        let cmd_sub = ipc::subscriber(&cmd_f, Channel::Command)?;
        let notifier = if event {
            Some(ipc::notifier(&wake_f)?)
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
        let channel = Channel::State;
        let slot = self
            .state_pub
            .loan_uninit()
            .map_err(|source| IpcError::Loan { channel, source })?;
        let sent = monotonic_ns();
        s.sent_ns = sent;
        slot.write_payload(*s)
            .send()
            .map_err(|source| IpcError::Send { channel, source })?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(IpcError::Notify)?;
        }
        Ok(sent)
    }

    #[inline]
    fn try_recv(&mut self) -> Result<Option<Command>> {
        Ok(ipc::receive(&self.cmd_sub, Channel::Command)?.map(|c| c.value))
    }
}

/// The pong side: opens the ping's services.
pub struct IoxPong {
    state_sub: Sub<StateSample>,
    cmd_pub: Pub<Command>,
    listener: Option<ipc::WakeListener<Ipc>>,
    _node: ipc::IpcNode<Ipc>,
}

impl IoxPong {
    pub fn open(run: &RunId, event: bool) -> Result<Self> {
        let node = ipc::node::<Ipc>(run, "bench-pong")?;
        let state_f = ipc::open_pubsub::<Ipc, StateSample>(&node, run, Channel::State)
            .context("the ping side's services")?;
        let cmd_f = ipc::open_pubsub::<Ipc, Command>(&node, run, Channel::Command)?;
        let state_sub = ipc::subscriber(&state_f, Channel::State)?;
        let cmd_pub = ipc::publisher(&cmd_f, Channel::Command)?;
        let listener = if event {
            Some(ipc::listener(&ipc::open_wake(&node, run)?)?)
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
        let channel = Channel::State;
        match self
            .state_sub
            .receive()
            .map_err(|source| IpcError::Receive { channel, source })?
        {
            Some(sample) => {
                let received = monotonic_ns();
                if sample.seq == SHUTDOWN_SEQ {
                    return Ok(Served::Shutdown);
                }
                let cmd = answer(&sample, received);
                drop(sample);
                ipc::send(&self.cmd_pub, Channel::Command, cmd)?;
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
