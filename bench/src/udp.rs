//! UDP ping-pong on loopback: the same messages as the rig's contract over UDP, encoded and
//! decoded by its codec (`maglev_shared::udp`: header, then the message cut after its 16
//! magnets), so that it measures what `maglev-plant run --transport udp` pays for the carriage
//! and nothing else. Both ends are connected sockets; the ping spins on a non-blocking one (as
//! the plant does), the pong spins (`busy`) or sleeps in a blocking read (`blocking`).

use crate::harness::{PingEnd, PongEnd, Served};
use anyhow::{Context, Result};
use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::SHUTDOWN_SEQ;
use maglev_shared::messages::{Command, MagnetSample, StateSample};
use maglev_shared::udp::{self, Buffer, Kind, Wire, MAX_DATAGRAM};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

/// The pong's first datagram: "here I am" (its address is the ping's peer from then on).
const HERE: &[u8] = b"pong";

fn encode_send<T: Wire>(s: &UdpSocket, msg: &T, out: &mut Buffer) -> Result<()> {
    let n = udp::encode(msg, 0, out);
    match s.send(&out[..n]) {
        Ok(_) => Ok(()),
        Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(()),
        Err(e) => Err(e).context("udp send"),
    }
}

/// The next datagram of kind `kind`, if one is there.
fn recv_msg<T: Wire>(s: &UdpSocket, kind: Kind, buf: &mut [u8]) -> Result<Option<T>> {
    match s.recv(buf) {
        Ok(n) => Ok(match udp::header(&buf[..n]) {
            Ok((k, _)) if k == kind => udp::decode(&buf[..n]).ok(),
            _ => None,
        }),
        Err(e)
            if matches!(
                e.kind(),
                ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
            ) =>
        {
            Ok(None)
        }
        Err(e) => Err(e).context("udp recv"),
    }
}

pub struct UdpPing {
    socket: UdpSocket,
    peer: bool,
    buf: [u8; MAX_DATAGRAM + 1],
    out: Buffer,
}

impl UdpPing {
    /// A socket on loopback for the pong to find (its address is passed to the pong).
    pub fn bind() -> Result<Self> {
        let socket = UdpSocket::bind("127.0.0.1:0").context("udp bind")?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            peer: false,
            buf: [0; MAX_DATAGRAM + 1],
            out: [0; MAX_DATAGRAM],
        })
    }

    pub fn local_addr(&self) -> Result<SocketAddr> {
        Ok(self.socket.local_addr()?)
    }

    /// Learns the pong's address from its first datagram.
    fn find_peer(&mut self) -> Result<()> {
        if let Ok((n, from)) = self.socket.recv_from(&mut self.buf) {
            if &self.buf[..n] == HERE {
                self.socket.connect(from)?;
                self.peer = true;
            }
        }
        Ok(())
    }
}

impl PingEnd for UdpPing {
    #[inline]
    fn send(&mut self, s: &mut StateSample) -> Result<u64> {
        if !self.peer {
            self.find_peer()?;
        }
        // The slots past `magnets` do not travel: zero on both ends, so the reply checks out.
        let k = (s.magnets as usize).min(s.magnet.len());
        s.magnet[k..].fill(MagnetSample::default());
        let sent = monotonic_ns();
        s.sent_ns = sent;
        if self.peer {
            encode_send(&self.socket, s, &mut self.out)?;
        }
        Ok(sent)
    }

    #[inline]
    fn try_recv(&mut self) -> Result<Option<Command>> {
        if !self.peer {
            return Ok(None);
        }
        recv_msg(&self.socket, Kind::Command, &mut self.buf)
    }
}

pub struct UdpPong {
    socket: UdpSocket,
    /// A sample came: the ping knows this address.
    heard: bool,
    buf: [u8; MAX_DATAGRAM + 1],
    out: Buffer,
}

impl UdpPong {
    /// Connects to the ping at `ping` and says so; `busy`: non-blocking and spinning, else
    /// blocking reads (with a 50 ms timeout so the pong's own watchdog still runs).
    pub fn connect(ping: SocketAddr, busy: bool) -> Result<Self> {
        let socket = UdpSocket::bind("127.0.0.1:0").context("udp bind")?;
        socket.connect(ping)?;
        if busy {
            socket.set_nonblocking(true)?;
        } else {
            socket.set_read_timeout(Some(Duration::from_millis(50)))?;
        }
        socket.send(HERE)?;
        Ok(Self {
            socket,
            heard: false,
            buf: [0; MAX_DATAGRAM + 1],
            out: [0; MAX_DATAGRAM],
        })
    }
}

impl PongEnd for UdpPong {
    #[inline]
    fn serve_one(
        &mut self,
        answer: &mut dyn FnMut(&StateSample, u64) -> Command,
    ) -> Result<Served> {
        let Some(s) = recv_msg::<StateSample>(&self.socket, Kind::State, &mut self.buf)? else {
            if !self.heard {
                // Said again until the ping has it (a datagram may be lost even here).
                let _ = self.socket.send(HERE);
            }
            std::hint::spin_loop();
            return Ok(Served::Idle);
        };
        let received = monotonic_ns();
        self.heard = true;
        if s.seq == SHUTDOWN_SEQ {
            return Ok(Served::Shutdown);
        }
        let cmd = answer(&s, received);
        encode_send(&self.socket, &cmd, &mut self.out)?;
        Ok(Served::Answered)
    }
}
