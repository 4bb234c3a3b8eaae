//! UNIX-domain-socket ping-pong (a stream socket with fixed-size frames: 1384-byte samples one
//! way, 304-byte commands back — the bytes of the same `#[repr(C)]` messages). The ping side
//! always spins on a non-blocking socket (as the plant spins for its command); the pong side
//! spins non-blocking (`busy`) or sleeps in a blocking `read` (`blocking`).

use crate::harness::{bytes_of, from_bytes, PingEnd, PongEnd, Served};
use anyhow::{bail, Context, Result};
use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::SHUTDOWN_SEQ;
use maglev_shared::messages::{Command, StateSample};
use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

const SAMPLE: usize = std::mem::size_of::<StateSample>();
const COMMAND: usize = std::mem::size_of::<Command>();

/// Writes all of `b`, spinning while a non-blocking socket is full.
fn write_frame(s: &mut UnixStream, mut b: &[u8]) -> Result<()> {
    while !b.is_empty() {
        match s.write(b) {
            Ok(0) => bail!("socket closed by the peer"),
            Ok(n) => b = &b[n..],
            Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => {
                std::hint::spin_loop()
            }
            Err(e) => return Err(e).context("socket write"),
        }
    }
    Ok(())
}

/// Reads what is there into `buf[*have..]`; true once the frame is complete. `Ok(None)`: the
/// peer closed the socket.
fn read_frame(s: &mut UnixStream, buf: &mut [u8], have: &mut usize) -> Result<Option<bool>> {
    match s.read(&mut buf[*have..]) {
        Ok(0) => Ok(None),
        Ok(n) => {
            *have += n;
            Ok(Some(*have == buf.len()))
        }
        Err(e)
            if matches!(
                e.kind(),
                ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
            ) =>
        {
            Ok(Some(false))
        }
        Err(e) => Err(e).context("socket read"),
    }
}

pub struct UdsPing {
    stream: UnixStream,
    buf: [u8; COMMAND],
    have: usize,
}

impl UdsPing {
    pub fn new(stream: UnixStream) -> Result<Self> {
        stream.set_nonblocking(true)?;
        Ok(Self {
            stream,
            buf: [0; COMMAND],
            have: 0,
        })
    }
}

impl PingEnd for UdsPing {
    #[inline]
    fn send(&mut self, s: &mut StateSample) -> Result<u64> {
        let sent = monotonic_ns();
        s.sent_ns = sent;
        write_frame(&mut self.stream, bytes_of(s))?;
        Ok(sent)
    }

    #[inline]
    fn try_recv(&mut self) -> Result<Option<Command>> {
        match read_frame(&mut self.stream, &mut self.buf, &mut self.have)? {
            None => bail!("the pong side closed its socket"),
            Some(true) => {
                self.have = 0;
                Ok(Some(from_bytes(&self.buf)))
            }
            Some(false) => Ok(None),
        }
    }
}

pub struct UdsPong {
    stream: UnixStream,
    buf: Box<[u8; SAMPLE]>,
    have: usize,
}

impl UdsPong {
    /// Connects to the ping side's socket; `busy`: non-blocking and spinning, else blocking reads
    /// (with a 50 ms timeout so the pong's own watchdog still runs).
    pub fn connect(path: &Path, busy: bool) -> Result<Self> {
        let stream = UnixStream::connect(path)
            .with_context(|| format!("cannot connect to {}", path.display()))?;
        if busy {
            stream.set_nonblocking(true)?;
        } else {
            stream.set_read_timeout(Some(Duration::from_millis(50)))?;
        }
        Ok(Self {
            stream,
            buf: Box::new([0; SAMPLE]),
            have: 0,
        })
    }
}

impl PongEnd for UdsPong {
    #[inline]
    fn serve_one(
        &mut self,
        answer: &mut dyn FnMut(&StateSample, u64) -> Command,
    ) -> Result<Served> {
        match read_frame(&mut self.stream, &mut self.buf[..], &mut self.have)? {
            None => Ok(Served::Shutdown),
            Some(false) => {
                std::hint::spin_loop();
                Ok(Served::Idle)
            }
            Some(true) => {
                let received = monotonic_ns();
                self.have = 0;
                let s: StateSample = from_bytes(&self.buf[..]);
                if s.seq == SHUTDOWN_SEQ {
                    return Ok(Served::Shutdown);
                }
                let cmd = answer(&s, received);
                write_frame(&mut self.stream, bytes_of(&cmd))?;
                Ok(Served::Answered)
            }
        }
    }
}
