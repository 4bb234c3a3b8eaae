//! The controller's end of the contract over UDP (docs/PROTOCOL.md, "Over UDP"): a socket
//! connected to the plant's listen address, so that the kernel delivers datagrams from that
//! address only; the same handshake as over iceoryx2 (Hello until a Welcome, then "ready"),
//! the fault directives and the setup, then one sample in and one command out per period.
//!
//! A datagram may be lost: the Hello is repeated until a Welcome comes, "ready" until the setup
//! and every directive it counts have come. Samples queue in the socket while the controller is
//! busy; it answers the newest only, as over iceoryx2 (a buffer of one).

use crate::client::{serve, ClientConfig, ClientError, Foreign, Outcome, PlantPort};
use crate::ControlLaw;
use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{Hello, Refusal, Welcome, ADMITTED, HANDSHAKE_MAGIC, HELLO, READY};
use maglev_shared::faults::{ControllerFaults, FaultDirective};
use maglev_shared::layout::LAYOUT_HASH;
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::rt;
use maglev_shared::udp::{self, Buffer, DatagramHeader, Kind, Wire, MAX_DATAGRAM};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

/// How often the Hello and "ready" are repeated while unanswered.
const RETRY: Duration = Duration::from_millis(20);
/// Datagrams one read takes before it answers what it has.
const READ_BUDGET: usize = 64;

/// The plant over UDP.
pub(crate) struct UdpPort {
    socket: UdpSocket,
    plant: SocketAddr,
    buf: [u8; MAX_DATAGRAM + 1],
    out: Buffer,
    /// The directives of the handshake, handed over once.
    directives: Vec<FaultDirective>,
    sample: StateSample,
}

impl UdpPort {
    fn connect(plant: SocketAddr) -> Result<Self, ClientError> {
        let fail = |source| ClientError::Udp {
            addr: plant,
            source,
        };
        let any: SocketAddr = if plant.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(any).map_err(fail)?;
        // Connected: the kernel drops datagrams from any other address.
        socket.connect(plant).map_err(fail)?;
        socket.set_nonblocking(true).map_err(fail)?;
        Ok(Self {
            socket,
            plant,
            buf: [0; MAX_DATAGRAM + 1],
            out: [0; MAX_DATAGRAM],
            directives: Vec::new(),
            sample: StateSample::default(),
        })
    }

    fn send_msg<T: Wire>(&mut self, msg: &T) -> Result<(), ClientError> {
        let n = udp::encode(msg, 0, &mut self.out);
        match self.socket.send(&self.out[..n]) {
            // A full send buffer, or the plant not (yet) listening (ICMP port unreachable on a
            // connected socket): the datagram is lost, as on any network.
            Ok(_) => Ok(()),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::ConnectionRefused
                ) =>
            {
                Ok(())
            }
            Err(source) => Err(ClientError::Udp {
                addr: self.plant,
                source,
            }),
        }
    }

    /// The next well-formed datagram waiting, if any: its kind, header and length in `buf`.
    fn recv(&mut self) -> Option<(Kind, DatagramHeader, usize)> {
        loop {
            match self.socket.recv(&mut self.buf) {
                Ok(n) => match udp::header(&self.buf[..n]) {
                    Ok((kind, h)) => return Some((kind, h, n)),
                    Err(_) => continue,
                },
                Err(e) if e.kind() == ErrorKind::WouldBlock => return None,
                // An ICMP error from an earlier send: nothing arrived.
                Err(_) => continue,
            }
        }
    }

    fn decode<T: Wire>(&self, n: usize) -> Option<T> {
        udp::decode(&self.buf[..n]).ok()
    }

    /// Waits up to `timeout` for a datagram to be readable.
    fn readable(&self, timeout: Duration) {
        let mut fd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().clamp(0, i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd for the duration of the call.
        unsafe { libc::poll(&mut fd, 1, ms) };
    }
}

impl PlantPort for UdpPort {
    #[inline]
    fn next_sample<R>(
        &mut self,
        _foreign: &mut Foreign,
        f: impl FnOnce(&StateSample) -> R,
    ) -> Result<Option<R>, ClientError> {
        let mut newest: Option<StateSample> = None;
        for _ in 0..READ_BUDGET {
            let Some((kind, _, n)) = self.recv() else {
                break;
            };
            if kind != Kind::State {
                // A setup or directive sent again for a "ready" that crossed it: had already.
                continue;
            }
            let Some(s) = self.decode::<StateSample>(n) else {
                continue;
            };
            // The newest only, but never past the end of the run.
            if newest.is_none_or(|o| o.seq != maglev_shared::contract::SHUTDOWN_SEQ) {
                newest = Some(s);
            }
            // A sample whose period has not ended yet is the newest there is: answered at once,
            // without a read more to find out. One read after its period's end (this
            // controller fell behind) looks for a newer one; in lockstep (no schedule) there
            // is never more than one.
            if s.next_ns == 0 || monotonic_ns() < s.next_ns {
                break;
            }
        }
        Ok(newest.map(|s| {
            self.sample = s;
            f(&self.sample)
        }))
    }

    #[inline]
    fn send(&mut self, cmd: &Command) -> Result<(), ClientError> {
        self.send_msg(cmd)
    }

    fn poll_faults(
        &mut self,
        faults: &mut ControllerFaults,
        _foreign: &mut Foreign,
    ) -> Result<(), ClientError> {
        for d in self.directives.drain(..) {
            faults.add(d);
        }
        Ok(())
    }

    fn wait_event(&mut self, ns: u64) {
        self.readable(Duration::from_nanos(ns));
    }

    fn plant_gone(&self) -> bool {
        // Nothing on a network says a peer is gone but its silence.
        true
    }
}

/// Attaches to the plant at `plant` over UDP and serves it until it ends the run.
pub fn run(cfg: &ClientConfig, plant: SocketAddr) -> Result<Outcome, ClientError> {
    let deadline = monotonic_ns() + cfg.connect_timeout.as_nanos() as u64;
    let no_answer = || ClientError::NoUdpAnswer {
        addr: plant,
        waited_s: cfg.connect_timeout.as_secs_f64(),
    };
    let mut port = UdpPort::connect(plant)?;
    let pid = u64::from(std::process::id());
    // Hello until the Welcome addressed to this process comes.
    let welcome: Welcome = 'hello: loop {
        port.send_msg(&Hello::new(HELLO))?;
        let until = monotonic_ns() + RETRY.as_nanos() as u64;
        while monotonic_ns() < until {
            port.readable(RETRY);
            while let Some((kind, _, n)) = port.recv() {
                if kind == Kind::Welcome {
                    if let Some(w) = port.decode::<Welcome>(n) {
                        if w.magic == HANDSHAKE_MAGIC && w.controller_pid == pid {
                            break 'hello w;
                        }
                    }
                }
            }
        }
        if monotonic_ns() > deadline || rt::stop_requested() {
            return Err(no_answer());
        }
    };
    if welcome.accepted != ADMITTED {
        return Ok(Outcome::Refused {
            ours: LAYOUT_HASH,
            plant: welcome.layout_hash,
            reason: Refusal::from_code(welcome.accepted),
        });
    }
    // "Ready" until the setup comes with every directive it counts.
    let setup: ControllerSetup = 'ready: loop {
        port.send_msg(&Hello::new(READY))?;
        let until = monotonic_ns() + RETRY.as_nanos() as u64;
        while monotonic_ns() < until {
            port.readable(RETRY);
            while let Some((kind, header, n)) = port.recv() {
                match kind {
                    Kind::Directive => {
                        if let Some(d) = port.decode::<FaultDirective>(n) {
                            if !port.directives.iter().any(|x| x.id == d.id) {
                                port.directives.push(d);
                            }
                        }
                    }
                    Kind::Setup => {
                        let count = usize::from(header.count);
                        if let Some(s) = port.decode::<ControllerSetup>(n) {
                            if port.directives.len() >= count {
                                break 'ready s;
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        if monotonic_ns() > deadline || rt::stop_requested() {
            return Err(ClientError::NoSetup);
        }
    };
    let mut law = ControlLaw::new(&setup).map_err(ClientError::Setup)?;
    let mut foreign = Foreign::default();
    serve(
        cfg,
        &mut port,
        &mut law,
        &mut ControllerFaults::default(),
        &mut foreign,
    )
}
