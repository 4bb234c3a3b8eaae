//! The plant's end of the iceoryx2 channels: it creates every service of the run, admits a
//! controller through the handshake, and then moves one sample out and one command in per period.

use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{
    Channel, Hello, RunId, Welcome, HANDSHAKE_MAGIC, HELLO, LAYOUT_HASH, PROTOCOL_VERSION, READY,
    SHUTDOWN_SEQ,
};
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::{self, IpcError, IpcNode, Received, Service};
use maglev_shared::messages::{Command, ControllerSetup, StateSample};

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("refused a controller (pid {pid}) built against message layout {theirs:016x} (protocol {protocol}); this plant uses layout {LAYOUT_HASH:016x} (protocol {PROTOCOL_VERSION}): rebuild both from the same source")]
    LayoutMismatch {
        pid: u64,
        theirs: u64,
        protocol: u32,
    },
}

/// A controller's greeting, and whether it was admitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Greeting {
    pub pid: u64,
    pub accepted: bool,
    pub layout_hash: u64,
    pub protocol: u32,
}

/// What the handshake channel brought.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handshake {
    /// A controller asks to be admitted (and has been answered).
    Greeting(Greeting),
    /// An admitted controller's data ports exist.
    Ready(u64),
}

impl Greeting {
    /// The error that explains a refusal.
    pub fn refusal(&self) -> LinkError {
        LinkError::LayoutMismatch {
            pid: self.pid,
            theirs: self.layout_hash,
            protocol: self.protocol,
        }
    }
}

/// The run's service factories: held so the services live as long as the link.
type Factories<S> = (
    ipc::PubSubFactory<S, Hello>,
    ipc::PubSubFactory<S, Welcome>,
    ipc::PubSubFactory<S, ControllerSetup>,
    ipc::PubSubFactory<S, StateSample>,
    ipc::PubSubFactory<S, Command>,
    ipc::PubSubFactory<S, FaultDirective>,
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
        let wake_f = ipc::create_wake(&node, &run)?;
        let wake = ipc::notifier(&wake_f)?;
        Ok(Self {
            hello: ipc::subscriber(&hello_f, Channel::Hello)?,
            welcome: ipc::publisher(&welcome_f, Channel::Welcome)?,
            setup: ipc::publisher(&setup_f, Channel::Setup)?,
            state: ipc::publisher(&state_f, Channel::State)?,
            command: ipc::subscriber(&command_f, Channel::Command)?,
            control: ipc::publisher(&control_f, Channel::Control)?,
            wake,
            _factories: (
                hello_f, welcome_f, setup_f, state_f, command_f, control_f, wake_f,
            ),
            _node: node,
            _leftovers: ipc::Leftovers::new(&run),
            run,
        })
    }

    /// Polls the handshake channel, answering greetings: admitted if the layout and protocol
    /// match, told it is refused (with this plant's layout hash) if not. Returns the first
    /// greeting or "ready" found.
    pub fn poll_handshake(&self) -> Result<Option<Handshake>, LinkError> {
        while let Some(Received { value: h, .. }) = ipc::receive(&self.hello, Channel::Hello)? {
            if h.magic != HANDSHAKE_MAGIC {
                continue;
            }
            if h.kind == READY {
                return Ok(Some(Handshake::Ready(h.pid)));
            }
            if h.kind != HELLO {
                continue;
            }
            let accepted = h.layout_hash == LAYOUT_HASH && h.protocol == PROTOCOL_VERSION;
            let answer = Welcome {
                magic: HANDSHAKE_MAGIC,
                layout_hash: LAYOUT_HASH,
                protocol: PROTOCOL_VERSION,
                accepted: u32::from(accepted),
                controller_pid: h.pid,
            };
            ipc::send(&self.welcome, Channel::Welcome, answer)?;
            return Ok(Some(Handshake::Greeting(Greeting {
                pid: h.pid,
                accepted,
                layout_hash: h.layout_hash,
                protocol: h.protocol,
            })));
        }
        Ok(None)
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

    /// Takes the next command waiting, if any (copied out of shared memory), with the pid of
    /// the process that sent it.
    #[inline]
    pub fn next_command(&self) -> Result<Option<Received<Command>>, LinkError> {
        Ok(ipc::receive(&self.command, Channel::Command)?)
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
