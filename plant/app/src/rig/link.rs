//! The plant's end of the link: it creates every iceoryx2 service of the run, admits a
//! controller through the handshake, and then moves one sample out and one command in per period
//! — over iceoryx2, or over UDP ([`super::udp_link`]) for a controller on a network. Telemetry
//! stays on iceoryx2 either way: onlookers are on the plant's machine.

use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{
    Channel, Hello, Refusal, RunId, Welcome, ADMITTED, HANDSHAKE_MAGIC, HELLO, PROTOCOL_VERSION,
    READY, SHUTDOWN_SEQ,
};
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::{self, IpcError, IpcNode, PeerId, Service};
use maglev_shared::layout::LAYOUT_HASH;
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::telemetry::Telemetry;
use std::net::SocketAddr;

use super::udp_link::{UdpEndpoint, UdpError};

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Udp(#[from] UdpError),
}

/// Who sent a message: an iceoryx2 node (whose id is in every sample's header, outside the
/// payload), or a UDP source address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    Node(PeerId),
    Addr(SocketAddr),
}

/// What a UDP link counted ([`super::udp_link::UdpEndpoint`]'s fields).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DatagramCounts {
    pub malformed: u64,
    pub unsent: u64,
    pub foreign: u64,
    pub dropped: u64,
}

/// A command and its sender.
#[derive(Debug, Clone, Copy)]
pub struct Incoming {
    pub value: Command,
    pub sender: Peer,
}

/// A controller's greeting, as the plant received it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Greeting {
    /// The pid the Hello claims.
    pub pid: u64,
    /// The pid of the node that published it (iceoryx2's header; none over UDP).
    pub sender_pid: Option<u32>,
    /// The node or address that sent it: the only one whose commands are obeyed once admitted.
    pub peer: Peer,
    pub layout_hash: u64,
    pub protocol: u32,
}

impl Greeting {
    /// Whether it speaks this plant's layout and protocol.
    pub fn compatible(&self) -> bool {
        self.layout_hash == LAYOUT_HASH && self.protocol == PROTOCOL_VERSION
    }

    /// Whether the pid it claims is its sender's. Over UDP nothing can say: the pid is a
    /// claim, used for nothing but the report (never signalled).
    pub fn honest(&self) -> bool {
        match self.peer {
            Peer::Node(_) => self.sender_pid.map(u64::from) == Some(self.pid),
            Peer::Addr(_) => true,
        }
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
    Ready { pid: u64, peer: Peer },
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

/// The controller's channels over shared memory.
struct ShmPorts<S: Service> {
    hello: ipc::Sub<S, Hello>,
    welcome: ipc::Pub<S, Welcome>,
    setup: ipc::Pub<S, ControllerSetup>,
    state: ipc::Pub<S, StateSample>,
    command: ipc::Sub<S, Command>,
    control: ipc::Pub<S, FaultDirective>,
    wake: ipc::WakeNotifier<S>,
}

/// The way to the controller.
enum Transport<S: Service> {
    Shm(ShmPorts<S>),
    // Boxed: its buffers are kilobytes, the iceoryx2 ports a few pointers.
    Udp(Box<UdpEndpoint>),
}

pub struct PlantLink<S: Service> {
    pub run: RunId,
    _node: IpcNode<S>,
    to_controller: Transport<S>,
    telemetry: ipc::Pub<S, Telemetry>,
    _factories: Factories<S>,
    /// Last, so it drops after the node and every port: a run leaves nothing, whichever way
    /// it ends.
    _leftovers: ipc::Leftovers<S>,
}

impl<S: Service> PlantLink<S> {
    /// Creates the run's node and every service, and with `udp` the socket the controller is
    /// reached on instead of the iceoryx2 data channels. Fails if the run id is in use by a
    /// live run, or the address cannot be listened on.
    pub fn create(run: RunId, udp: Option<SocketAddr>) -> Result<Self, LinkError> {
        // The socket first: an address in use fails before any file of the run exists.
        let endpoint = udp.map(UdpEndpoint::bind).transpose()?;
        let node = ipc::node::<S>(&run, "maglev-plant")?;
        let hello_f = ipc::create_pubsub::<S, Hello>(&node, &run, Channel::Hello)?;
        let welcome_f = ipc::create_pubsub::<S, Welcome>(&node, &run, Channel::Welcome)?;
        let setup_f = ipc::create_pubsub::<S, ControllerSetup>(&node, &run, Channel::Setup)?;
        let state_f = ipc::create_pubsub::<S, StateSample>(&node, &run, Channel::State)?;
        let command_f = ipc::create_pubsub::<S, Command>(&node, &run, Channel::Command)?;
        let control_f = ipc::create_pubsub::<S, FaultDirective>(&node, &run, Channel::Control)?;
        let telemetry_f = ipc::create_pubsub::<S, Telemetry>(&node, &run, Channel::Telemetry)?;
        let wake_f = ipc::create_wake(&node, &run)?;
        let to_controller = match endpoint {
            Some(e) => Transport::Udp(Box::new(e)),
            None => Transport::Shm(ShmPorts {
                hello: ipc::subscriber(&hello_f, Channel::Hello)?,
                welcome: ipc::publisher(&welcome_f, Channel::Welcome)?,
                setup: ipc::publisher(&setup_f, Channel::Setup)?,
                state: ipc::publisher(&state_f, Channel::State)?,
                command: ipc::subscriber(&command_f, Channel::Command)?,
                control: ipc::publisher(&control_f, Channel::Control)?,
                wake: ipc::notifier(&wake_f)?,
            }),
        };
        Ok(Self {
            telemetry: ipc::publisher(&telemetry_f, Channel::Telemetry)?,
            to_controller,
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

    /// The UDP address the plant listens on, for a link over UDP.
    pub fn udp_addr(&self) -> Option<SocketAddr> {
        match &self.to_controller {
            Transport::Udp(e) => Some(e.local_addr()),
            Transport::Shm(_) => None,
        }
    }

    /// What the UDP endpoint counted so far; zero over iceoryx2 (where the rig counts
    /// foreign commands itself).
    pub fn datagram_counts(&self) -> DatagramCounts {
        match &self.to_controller {
            Transport::Udp(e) => DatagramCounts {
                malformed: e.malformed,
                unsent: e.unsent,
                foreign: e.foreign,
                dropped: e.dropped,
            },
            Transport::Shm(_) => DatagramCounts::default(),
        }
    }

    /// The next greeting or "ready", if any (malformed ones skipped).
    pub fn poll_handshake(&mut self) -> Result<Option<Handshake>, LinkError> {
        match &mut self.to_controller {
            Transport::Shm(p) => {
                while let Some(r) = ipc::receive(&p.hello, Channel::Hello)? {
                    if let Some(h) = handshake(&r.value, Peer::Node(r.sender), r.sender_pid) {
                        return Ok(Some(h));
                    }
                }
                Ok(None)
            }
            Transport::Udp(e) => Ok(e
                .next_greeting()
                .and_then(|(h, from)| handshake(&h, Peer::Addr(from), None))),
        }
    }

    /// Answers a greeting: admitted, or refused with the reason's code.
    pub fn answer(
        &mut self,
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
        match (&mut self.to_controller, greeting.peer) {
            (Transport::Shm(p), _) => ipc::send(&p.welcome, Channel::Welcome, answer)?,
            (Transport::Udp(e), Peer::Addr(to)) => e.answer(&answer, to),
            (Transport::Udp(_), Peer::Node(_)) => {}
        }
        Ok(())
    }

    /// Sends an admitted controller (`to`) its setup and the fault directives it must carry
    /// out; from now on the samples go to it.
    pub fn send_setup(
        &mut self,
        to: Peer,
        setup: &ControllerSetup,
        directives: &[FaultDirective],
    ) -> Result<(), LinkError> {
        // The schedule first, the setup last: a controller that has the setup has every
        // directive too (it reads them once, before its first sample).
        match (&mut self.to_controller, to) {
            (Transport::Shm(p), _) => {
                for d in directives {
                    ipc::send(&p.control, Channel::Control, *d)?;
                }
                ipc::send(&p.setup, Channel::Setup, *setup)?;
            }
            (Transport::Udp(e), Peer::Addr(to)) => {
                e.set_peer(to);
                for d in directives {
                    e.send_to(d, 0, to);
                }
                // The count lets a controller that lost a directive on the way ask again.
                e.send_to(setup, directives.len() as u16, to);
            }
            (Transport::Udp(_), Peer::Node(_)) => {}
        }
        Ok(())
    }

    /// Publishes the period's sample (zero-copy over iceoryx2), stamping its send time, and
    /// wakes an event-waiting controller. Returns the send time (ns).
    #[inline]
    pub fn publish_state(
        &mut self,
        sample: &mut StateSample,
        notify: bool,
    ) -> Result<u64, LinkError> {
        let p = match &mut self.to_controller {
            Transport::Shm(p) => p,
            Transport::Udp(e) => {
                let sent = monotonic_ns();
                sample.sent_ns = sent;
                e.send_to_peer(sample);
                return Ok(sent);
            }
        };
        let channel = Channel::State;
        let slot = p
            .state
            .loan_uninit()
            .map_err(|source| IpcError::Loan { channel, source })?;
        let sent = monotonic_ns();
        sample.sent_ns = sent;
        slot.write_payload(*sample)
            .send()
            .map_err(|source| IpcError::Send { channel, source })?;
        if notify {
            p.wake.notify().map_err(IpcError::Notify)?;
        }
        Ok(sent)
    }

    /// Takes the next command waiting, if any (copied out of shared memory), with its sender.
    #[inline]
    pub fn next_command(&mut self) -> Result<Option<Incoming>, LinkError> {
        Ok(match &mut self.to_controller {
            Transport::Shm(p) => ipc::receive(&p.command, Channel::Command)?.map(|r| Incoming {
                value: r.value,
                sender: Peer::Node(r.sender),
            }),
            Transport::Udp(e) => e.next_command().map(|(value, from)| Incoming {
                value,
                sender: Peer::Addr(from),
            }),
        })
    }

    /// Publishes a telemetry sample for onlookers. Never waits and never fails the run: a
    /// sample that cannot be loaned (a reader holding every sample lent to it) is not sent,
    /// and `false` says so.
    #[inline]
    pub fn publish_telemetry(&self, t: &Telemetry) -> bool {
        ipc::send(&self.telemetry, Channel::Telemetry, *t).is_ok()
    }

    /// Tells the controller the run is over (three times over UDP, where one may be lost).
    pub fn send_shutdown(&mut self) {
        let tries = match self.to_controller {
            Transport::Shm(_) => 1,
            Transport::Udp(_) => 3,
        };
        for _ in 0..tries {
            let mut s = StateSample {
                seq: SHUTDOWN_SEQ,
                ..StateSample::default()
            };
            let _ = self.publish_state(&mut s, true);
        }
    }
}

/// A handshake message, if it is one.
fn handshake(h: &Hello, peer: Peer, sender_pid: Option<u32>) -> Option<Handshake> {
    if h.magic != HANDSHAKE_MAGIC {
        return None;
    }
    match h.kind {
        READY => Some(Handshake::Ready { pid: h.pid, peer }),
        HELLO => Some(Handshake::Greeting(Greeting {
            pid: h.pid,
            sender_pid,
            peer,
            layout_hash: h.layout_hash,
            protocol: h.protocol,
        })),
        _ => None,
    }
}
