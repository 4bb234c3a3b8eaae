//! The plant's end of the iceoryx2 channels: it creates every service of the run, admits a
//! controller through the handshake, and then moves one sample out and one command in per period.

use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{
    Channel, Hello, Refusal, RunId, Welcome, ADMITTED, HANDSHAKE_MAGIC, HELLO, PROTOCOL_VERSION,
    READY, SHUTDOWN_SEQ,
};
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::{self, IpcError, IpcNode, PeerId, Received, Service};
use maglev_shared::layout::LAYOUT_HASH;
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::telemetry::Telemetry;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// A controller's greeting, as the plant received it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Greeting {
    /// The pid the Hello claims.
    pub pid: u64,
    /// The pid of the node that published it (iceoryx2's header).
    pub sender_pid: Option<u32>,
    /// The node that published it: the only node whose commands are obeyed once admitted.
    pub peer: PeerId,
    pub layout_hash: u64,
    pub protocol: u32,
}

impl Greeting {
    /// Whether it speaks this plant's layout and protocol.
    pub fn compatible(&self) -> bool {
        self.layout_hash == LAYOUT_HASH && self.protocol == PROTOCOL_VERSION
    }

    /// Whether the pid it claims is its sender's.
    pub fn honest(&self) -> bool {
        self.sender_pid.map(u64::from) == Some(self.pid)
    }

    /// What the terminal says about a refusal.
    pub fn refused_because(&self, why: Refusal) -> String {
        let detail = match why {
            Refusal::Layout => format!(
                " (its layout {:016x}, protocol {}; this plant's {LAYOUT_HASH:016x}, protocol {PROTOCOL_VERSION}: rebuild both from the same source)",
                self.layout_hash, self.protocol
            ),
            _ => String::new(),
        };
        format!(
            "refused a controller (pid {}): {}{detail}; the run goes on",
            self.pid,
            why.reason()
        )
    }
}

/// What the handshake channel brought.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handshake {
    /// A controller asks to be admitted (not yet answered: see [`PlantLink::answer`]).
    Greeting(Greeting),
    /// A controller says its data ports exist.
    Ready { pid: u64, peer: PeerId },
}

/// The run's service factories: held so the services live as long as the link.
type Factories<S> = (
    ipc::PubSubFactory<S, Hello>,
    ipc::PubSubFactory<S, Welcome>,
    ipc::PubSubFactory<S, ControllerSetup>,
    ipc::PubSubFactory<S, StateSample>,
    ipc::PubSubFactory<S, Command>,
    ipc::PubSubFactory<S, FaultDirective>,
    ipc::PubSubFactory<S, Telemetry>,
    ipc::EventFactory<S>,
);

pub struct PlantLink<S: Service> {
    pub run: RunId,
    _node: IpcNode<S>,
    hello: ipc::Sub<S, Hello>,
    welcome: ipc::Pub<S, Welcome>,
    setup: ipc::Pub<S, ControllerSetup>,
    state: ipc::Pub<S, StateSample>,
    command: ipc::Sub<S, Command>,
    control: ipc::Pub<S, FaultDirective>,
    telemetry: ipc::Pub<S, Telemetry>,
    wake: ipc::WakeNotifier<S>,
    _factories: Factories<S>,
    /// Last, so it drops after the node and every port: a run leaves nothing, whichever way
    /// it ends.
    _leftovers: ipc::Leftovers<S>,
}

impl<S: Service> PlantLink<S> {
    /// Creates the run's node and every service. Fails if the run id is in use by a live run.
    pub fn create(run: RunId) -> Result<Self, LinkError> {
        let node = ipc::node::<S>(&run, "maglev-plant")?;
        let hello_f = ipc::create_pubsub::<S, Hello>(&node, &run, Channel::Hello)?;
        let welcome_f = ipc::create_pubsub::<S, Welcome>(&node, &run, Channel::Welcome)?;
        let setup_f = ipc::create_pubsub::<S, ControllerSetup>(&node, &run, Channel::Setup)?;
        let state_f = ipc::create_pubsub::<S, StateSample>(&node, &run, Channel::State)?;
        let command_f = ipc::create_pubsub::<S, Command>(&node, &run, Channel::Command)?;
        let control_f = ipc::create_pubsub::<S, FaultDirective>(&node, &run, Channel::Control)?;
        let telemetry_f = ipc::create_pubsub::<S, Telemetry>(&node, &run, Channel::Telemetry)?;
        let wake_f = ipc::create_wake(&node, &run)?;
        let wake = ipc::notifier(&wake_f)?;
        Ok(Self {
            hello: ipc::subscriber(&hello_f, Channel::Hello)?,
            welcome: ipc::publisher(&welcome_f, Channel::Welcome)?,
            setup: ipc::publisher(&setup_f, Channel::Setup)?,
            state: ipc::publisher(&state_f, Channel::State)?,
            command: ipc::subscriber(&command_f, Channel::Command)?,
            control: ipc::publisher(&control_f, Channel::Control)?,
            telemetry: ipc::publisher(&telemetry_f, Channel::Telemetry)?,
            wake,
            _factories: (
                hello_f,
                welcome_f,
                setup_f,
                state_f,
                command_f,
                control_f,
                telemetry_f,
                wake_f,
            ),
            _node: node,
            _leftovers: ipc::Leftovers::new(&run),
            run,
        })
    }

    /// The next greeting or "ready" on the handshake channel, if any (malformed ones skipped).
    pub fn poll_handshake(&self) -> Result<Option<Handshake>, LinkError> {
        while let Some(r) = ipc::receive(&self.hello, Channel::Hello)? {
            let h = r.value;
            if h.magic != HANDSHAKE_MAGIC {
                continue;
            }
            match h.kind {
                READY => {
                    return Ok(Some(Handshake::Ready {
                        pid: h.pid,
                        peer: r.sender,
                    }))
                }
                HELLO => {
                    return Ok(Some(Handshake::Greeting(Greeting {
                        pid: h.pid,
                        sender_pid: r.sender_pid,
                        peer: r.sender,
                        layout_hash: h.layout_hash,
                        protocol: h.protocol,
                    })))
                }
                _ => continue,
            }
        }
        Ok(None)
    }

    /// Answers a greeting: admitted, or refused with the reason's code.
    pub fn answer(
        &self,
        greeting: &Greeting,
        verdict: Result<(), Refusal>,
    ) -> Result<(), LinkError> {
        let answer = Welcome {
            magic: HANDSHAKE_MAGIC,
            layout_hash: LAYOUT_HASH,
            protocol: PROTOCOL_VERSION,
            accepted: verdict.map_or_else(Refusal::code, |()| ADMITTED),
            controller_pid: greeting.pid,
        };
        ipc::send(&self.welcome, Channel::Welcome, answer)?;
        Ok(())
    }

    /// Sends an admitted controller its setup and the fault directives it must carry out.
    pub fn send_setup(
        &self,
        setup: &ControllerSetup,
        directives: &[FaultDirective],
    ) -> Result<(), LinkError> {
        // The schedule first, the setup last: a controller that has the setup has every
        // directive too (it reads them once, before its first sample).
        for d in directives {
            ipc::send(&self.control, Channel::Control, *d)?;
        }
        ipc::send(&self.setup, Channel::Setup, *setup)?;
        Ok(())
    }

    /// Publishes the period's sample (zero-copy), stamping its send time, and wakes an
    /// event-waiting controller. Returns the send time (ns).
    #[inline]
    pub fn publish_state(&self, sample: &mut StateSample, notify: bool) -> Result<u64, LinkError> {
        let channel = Channel::State;
        let slot = self
            .state
            .loan_uninit()
            .map_err(|source| IpcError::Loan { channel, source })?;
        let sent = monotonic_ns();
        sample.sent_ns = sent;
        slot.write_payload(*sample)
            .send()
            .map_err(|source| IpcError::Send { channel, source })?;
        if notify {
            self.wake.notify().map_err(IpcError::Notify)?;
        }
        Ok(sent)
    }

    /// Takes the next command waiting, if any (copied out of shared memory), with the node
    /// that sent it.
    #[inline]
    pub fn next_command(&self) -> Result<Option<Received<Command>>, LinkError> {
        Ok(ipc::receive(&self.command, Channel::Command)?)
    }

    /// Publishes a telemetry sample for onlookers. Never waits and never fails the run: a
    /// sample that cannot be loaned (a reader holding every sample lent to it) is not sent,
    /// and `false` says so.
    #[inline]
    pub fn publish_telemetry(&self, t: &Telemetry) -> bool {
        ipc::send(&self.telemetry, Channel::Telemetry, *t).is_ok()
    }

    /// Tells the controller the run is over.
    pub fn send_shutdown(&self) {
        let mut s = StateSample {
            seq: SHUTDOWN_SEQ,
            ..StateSample::default()
        };
        let _ = self.publish_state(&mut s, true);
    }
}
