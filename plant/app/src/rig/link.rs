//! The plant's end of the iceoryx2 channels: it creates every service of the run, admits a
//! controller through the handshake, and then moves one sample out and one command in per period.

use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{
    Channel, Hello, RunId, Welcome, HANDSHAKE_MAGIC, HELLO, LAYOUT_HASH, PROTOCOL_VERSION, READY,
    SHUTDOWN_SEQ,
};
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::{self, IpcError, IpcNode};
use maglev_shared::messages::{Command, ControllerSetup, StateSample};

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("{channel}: {detail}")]
    Transfer {
        channel: &'static str,
        detail: String,
    },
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
type Factories = (
    ipc::PubSubFactory<Hello>,
    ipc::PubSubFactory<Welcome>,
    ipc::PubSubFactory<ControllerSetup>,
    ipc::PubSubFactory<StateSample>,
    ipc::PubSubFactory<Command>,
    ipc::PubSubFactory<FaultDirective>,
    ipc::EventFactory,
);

pub struct PlantLink {
    pub run: RunId,
    _node: IpcNode,
    hello: ipc::Sub<Hello>,
    welcome: ipc::Pub<Welcome>,
    setup: ipc::Pub<ControllerSetup>,
    state: ipc::Pub<StateSample>,
    command: ipc::Sub<Command>,
    control: ipc::Pub<FaultDirective>,
    wake: ipc::WakeNotifier,
    _factories: Factories,
}

fn transfer(channel: &'static str) -> impl Fn(String) -> LinkError {
    move |detail| LinkError::Transfer { channel, detail }
}

impl PlantLink {
    /// Creates the run's node and every service. Fails if the run id is in use by a live run.
    pub fn create(run: RunId) -> Result<Self, LinkError> {
        let node = ipc::node(&run, "maglev-plant")?;
        let hello_f = ipc::create_pubsub::<Hello>(&node, &run, Channel::Hello)?;
        let welcome_f = ipc::create_pubsub::<Welcome>(&node, &run, Channel::Welcome)?;
        let setup_f = ipc::create_pubsub::<ControllerSetup>(&node, &run, Channel::Setup)?;
        let state_f = ipc::create_pubsub::<StateSample>(&node, &run, Channel::State)?;
        let command_f = ipc::create_pubsub::<Command>(&node, &run, Channel::Command)?;
        let control_f = ipc::create_pubsub::<FaultDirective>(&node, &run, Channel::Control)?;
        let wake_f = ipc::create_wake(&node, &run)?;
        let wake = wake_f
            .notifier_builder()
            .create()
            .map_err(|e| transfer("wake")(format!("{e:?}")))?;
        Ok(Self {
            hello: ipc::subscriber(&hello_f, &run, Channel::Hello)?,
            welcome: ipc::publisher(&welcome_f, &run, Channel::Welcome)?,
            setup: ipc::publisher(&setup_f, &run, Channel::Setup)?,
            state: ipc::publisher(&state_f, &run, Channel::State)?,
            command: ipc::subscriber(&command_f, &run, Channel::Command)?,
            control: ipc::publisher(&control_f, &run, Channel::Control)?,
            wake,
            _factories: (
                hello_f, welcome_f, setup_f, state_f, command_f, control_f, wake_f,
            ),
            _node: node,
            run,
        })
    }

    /// Polls the handshake channel, answering greetings: admitted if the layout and protocol
    /// match, told it is refused (with this plant's layout hash) if not. Returns the first
    /// greeting or "ready" found.
    pub fn poll_handshake(&self) -> Result<Option<Handshake>, LinkError> {
        while let Some(h) = self
            .hello
            .receive()
            .map_err(|e| transfer("hello")(format!("{e:?}")))?
        {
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
            ipc::send(&self.welcome, answer).map_err(transfer("welcome"))?;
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
        ipc::send(&self.setup, *setup).map_err(transfer("setup"))?;
        for d in directives {
            ipc::send(&self.control, *d).map_err(transfer("control"))?;
        }
        Ok(())
    }

    /// Publishes the period's sample (zero-copy), stamping its send time, and wakes an
    /// event-waiting controller. Returns the send time (ns).
    #[inline]
    pub fn publish_state(&self, sample: &mut StateSample, notify: bool) -> Result<u64, LinkError> {
        let slot = self
            .state
            .loan_uninit()
            .map_err(|e| transfer("state")(format!("{e:?}")))?;
        let sent = monotonic_ns();
        sample.sent_ns = sent;
        slot.write_payload(*sample)
            .send()
            .map_err(|e| transfer("state")(format!("{e:?}")))?;
        if notify {
            self.wake
                .notify()
                .map_err(|e| transfer("wake")(format!("{e:?}")))?;
        }
        Ok(sent)
    }

    /// Takes the next command waiting, if any (copied out of shared memory).
    #[inline]
    pub fn next_command(&self) -> Result<Option<Command>, LinkError> {
        Ok(self
            .command
            .receive()
            .map_err(|e| transfer("command")(format!("{e:?}")))?
            .map(|c| *c))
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
