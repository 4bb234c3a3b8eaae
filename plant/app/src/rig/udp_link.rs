//! The plant's end of the contract over UDP (docs/PROTOCOL.md, "Over UDP"): one non-blocking
//! socket on the listen address. Every datagram is read here and sorted: greetings to the
//! handshake, commands to the loop, anything that is not a well-formed datagram of this layout
//! counted as malformed and dropped. Commands from any address but the admitted controller's
//! (the source address of its Hello) are counted as foreign as they are read.
//!
//! A flood cannot hold the loop: one poll reads at most [`POLL_BUDGET`] datagrams, and the
//! kernel's receive buffer bounds what waits.

use maglev_shared::contract::{Hello, Welcome, HANDSHAKE_MAGIC, HELLO, READY};
use maglev_shared::messages::Command;
use maglev_shared::udp::{self, Buffer, Kind, Wire, MAX_DATAGRAM};
use std::collections::VecDeque;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};

/// Datagrams one poll reads before it gives the loop back.
pub const POLL_BUDGET: usize = 64;
/// Greetings and commands held between polls; the oldest is dropped beyond (a stale command
/// would be discarded anyway, and a greeter says Hello again).
const QUEUE: usize = 16;

/// What a datagram from `from` brought (a value of the moment, never stored as such).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
enum Arrival {
    Hello { hello: Hello, from: SocketAddr },
    Command { cmd: Command, from: SocketAddr },
}

#[derive(Debug, thiserror::Error)]
pub enum UdpError {
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("UDP socket on {addr}: {source}")]
    Socket {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
}

pub struct UdpEndpoint {
    socket: UdpSocket,
    local: SocketAddr,
    /// Where samples go: the controller admitted last.
    peer: Option<SocketAddr>,
    greetings: VecDeque<(Hello, SocketAddr)>,
    commands: VecDeque<(Command, SocketAddr)>,
    /// One byte more than a datagram may have, so that a long one is seen as long.
    buf: [u8; MAX_DATAGRAM + 1],
    out: Buffer,
    /// Datagrams dropped as not this contract's (short, long, another magic, layout or
    /// protocol, an unknown kind, a length that disagrees), and kinds a plant never takes.
    pub malformed: u64,
    /// Datagrams the socket would not take (its send buffer full).
    pub unsent: u64,
    /// Well-formed commands from any address but the admitted controller's.
    pub foreign: u64,
    /// The admitted controller's commands dropped unread because [`QUEUE`] more came after
    /// them before the loop read one (a flood from its own address).
    pub dropped: u64,
}

impl UdpEndpoint {
    pub fn bind(addr: SocketAddr) -> Result<Self, UdpError> {
        let socket = UdpSocket::bind(addr).map_err(|source| UdpError::Bind { addr, source })?;
        let fail = |source| UdpError::Socket { addr, source };
        socket.set_nonblocking(true).map_err(fail)?;
        let local = socket.local_addr().map_err(fail)?;
        Ok(Self {
            socket,
            local,
            peer: None,
            greetings: VecDeque::with_capacity(QUEUE),
            commands: VecDeque::with_capacity(QUEUE),
            buf: [0; MAX_DATAGRAM + 1],
            out: [0; MAX_DATAGRAM],
            malformed: 0,
            unsent: 0,
            foreign: 0,
            dropped: 0,
        })
    }

    /// The address it listens on (the port the kernel chose for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Reads what waits (up to the budget) into the two queues.
    fn pump(&mut self) {
        for _ in 0..POLL_BUDGET {
            let (n, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(r) => r,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                // An ICMP error queued by an earlier send, or an interrupted call: nothing
                // arrived.
                Err(_) => continue,
            };
            match sort(&self.buf[..n], from) {
                Some(Arrival::Hello { hello, from }) => {
                    push(&mut self.greetings, (hello, from));
                }
                // Anyone's but the admitted controller's: counted here, never queued, so that
                // no flood from another address can push the controller's commands out.
                Some(Arrival::Command { from, .. }) if self.peer != Some(from) => {
                    self.foreign += 1;
                }
                Some(Arrival::Command { cmd, from }) => {
                    self.dropped += u64::from(push(&mut self.commands, (cmd, from)));
                }
                None => self.malformed += 1,
            }
        }
    }

    /// The next greeting or "ready", if any, with its sender.
    pub fn next_greeting(&mut self) -> Option<(Hello, SocketAddr)> {
        if self.greetings.is_empty() {
            self.pump();
        }
        self.greetings.pop_front()
    }

    /// The next command, if any, with its sender.
    #[inline]
    pub fn next_command(&mut self) -> Option<(Command, SocketAddr)> {
        if self.commands.is_empty() {
            self.pump();
        }
        self.commands.pop_front()
    }

    /// Sends `msg` to `to`; a datagram the socket will not take is counted, never waited for.
    pub fn send_to<T: Wire>(&mut self, msg: &T, count: u16, to: SocketAddr) {
        let n = udp::encode(msg, count, &mut self.out);
        if self.socket.send_to(&self.out[..n], to).is_err() {
            self.unsent += 1;
        }
    }

    /// Sends `msg` to the admitted controller (nowhere before one is).
    #[inline]
    pub fn send_to_peer<T: Wire>(&mut self, msg: &T) {
        if let Some(to) = self.peer {
            self.send_to(msg, 0, to);
        }
    }

    /// From now on samples go to `peer`.
    pub fn set_peer(&mut self, peer: SocketAddr) {
        self.peer = Some(peer);
    }

    pub fn answer(&mut self, welcome: &Welcome, to: SocketAddr) {
        self.send_to(welcome, 0, to);
    }
}

/// A datagram's message, or `None` if it is not one a plant takes.
fn sort(d: &[u8], from: SocketAddr) -> Option<Arrival> {
    let (kind, _) = udp::header(d).ok()?;
    match kind {
        Kind::Hello => {
            let hello: Hello = udp::decode(d).ok()?;
            (hello.magic == HANDSHAKE_MAGIC && matches!(hello.kind, HELLO | READY))
                .then_some(Arrival::Hello { hello, from })
        }
        Kind::Command => Some(Arrival::Command {
            cmd: udp::decode(d).ok()?,
            from,
        }),
        _ => None,
    }
}

/// Queues `v`; returns whether the oldest was dropped to make room.
fn push<T>(q: &mut VecDeque<T>, v: T) -> bool {
    let full = q.len() == QUEUE;
    if full {
        q.pop_front();
    }
    q.push_back(v);
    full
}
