//! One raw ping-pong measurement: the bench re-executes itself as the pong side (the hidden
//! `pong` subcommand, pinned to core 1) while a thread of its own, pinned to core 0, pings
//! through the shared [`harness`](crate::harness).

use crate::bins::{Bins, Child};
use crate::harness::{self, Counts, Pace, PingEnd};
use crate::pingpong::{IoxPing, IoxPong};
use crate::socket::{UdsPing, UdsPong};
use crate::udp::{UdpPing, UdpPong};
use anyhow::{anyhow, bail, Context, Result};
use hdrhistogram::Histogram;
use maglev_shared::contract::RunId;
use maglev_shared::ipc::{self, Ipc};
use maglev_shared::rt::{self, RtOutcome};
use std::os::unix::net::UnixListener;
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

pub const PING_CORE: usize = 0;
pub const PONG_CORE: usize = 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    Iox,
    Uds,
    Udp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PongWait {
    /// Spin on the receive (iceoryx2) or on a non-blocking socket.
    Busy,
    /// Sleep on the iceoryx2 `wake` event the ping notifies.
    Event,
    /// A blocking socket read.
    Blocking,
}

/// The pong side's arguments (hidden subcommand).
#[derive(Debug, clap::Args)]
pub struct PongArgs {
    #[arg(long, value_enum)]
    pub transport: Transport,
    #[arg(long, value_enum)]
    pub wait: PongWait,
    #[arg(long)]
    pub run_id: Option<String>,
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// UDP: the ping's address.
    #[arg(long)]
    pub peer: Option<std::net::SocketAddr>,
    #[arg(long, default_value_t = PONG_CORE)]
    pub core: usize,
    /// The pong's own watchdog: exit after this long whatever happens (s).
    #[arg(long, default_value_t = 120)]
    pub max_s: u64,
}

/// The pong process.
pub fn pong_main(a: &PongArgs) -> Result<()> {
    crate::bins::die_with_parent();
    let mut out = RtOutcome::default();
    rt::pin_to_core(a.core, &mut out);
    for r in &out.refusals {
        eprintln!("maglev-bench pong: {r}");
    }
    let max_ns = a.max_s * 1_000_000_000;
    match a.transport {
        Transport::Iox => {
            let run = RunId::new(a.run_id.as_deref().context("--run-id")?)?;
            let mut p = IoxPong::open(&run, a.wait == PongWait::Event)?;
            harness::pong_loop(&mut p, max_ns)
        }
        Transport::Uds => {
            let path = a.socket.as_deref().context("--socket")?;
            let mut p = UdsPong::connect(path, a.wait == PongWait::Busy)?;
            harness::pong_loop(&mut p, max_ns)
        }
        Transport::Udp => {
            let peer = a.peer.context("--peer")?;
            let mut p = UdpPong::connect(peer, a.wait == PongWait::Busy)?;
            harness::pong_loop(&mut p, max_ns)
        }
    }
}

/// One raw variant.
#[derive(Debug, Clone, Copy)]
pub struct RawSpec {
    pub transport: Transport,
    pub wait: PongWait,
    pub pace: Pace,
}

static PAIR: AtomicU32 = AtomicU32::new(0);

fn pong_command(bins: &Bins, spec: &RawSpec, max_s: u64) -> Command {
    let mut c = Command::new(&bins.bench);
    c.arg("pong")
        .arg("--transport")
        .arg(match spec.transport {
            Transport::Iox => "iox",
            Transport::Uds => "uds",
            Transport::Udp => "udp",
        })
        .arg("--wait")
        .arg(match spec.wait {
            PongWait::Busy => "busy",
            PongWait::Event => "event",
            PongWait::Blocking => "blocking",
        })
        .arg("--core")
        .arg(PONG_CORE.to_string())
        .arg("--max-s")
        .arg(max_s.to_string())
        .env("IOX2_LOG_LEVEL", "Error")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null());
    c
}

/// Runs the ping side against a fresh pong for `duration`, recording into `hist`.
fn drive<P: PingEnd>(
    ping: &mut P,
    child: &mut Child,
    spec: &RawSpec,
    duration: Duration,
    hist: &mut Histogram<u64>,
) -> Result<Counts> {
    let mut alive = || match child.exited() {
        Some(s) => Err(anyhow!("the pong process exited early ({s})")),
        None => Ok(()),
    };
    harness::connect(ping, 10_000_000_000, &mut alive)?;
    let counts = harness::ping(
        ping,
        spec.pace,
        duration.as_nanos() as u64,
        1_000_000_000,
        hist,
    )?;
    harness::shutdown(ping);
    let status = child.wait_or_stop(
        Duration::from_secs(5),
        maglev_plant_app::process::STOP_GRACE,
    )?;
    if !status.success() {
        bail!("the pong process failed ({status})");
    }
    Ok(counts)
}

fn measure_pinned(
    bins: &Bins,
    spec: &RawSpec,
    duration: Duration,
    hist: &mut Histogram<u64>,
) -> Result<Counts> {
    let mut out = RtOutcome::default();
    rt::pin_to_core(PING_CORE, &mut out);
    if let Some(r) = out.refusals.first() {
        eprintln!("maglev-bench: {r}");
    }
    let n = PAIR.fetch_add(1, Ordering::Relaxed);
    let max_s = duration.as_secs() + 30;
    match spec.transport {
        Transport::Iox => {
            let run = RunId::new(&format!("mb{}-{n}", std::process::id()))?;
            // Before the ping and the child, so it drops after both, on every path.
            let _leftovers = ipc::Leftovers::<Ipc>::new(&run);
            let mut ping = IoxPing::create(&run, spec.wait == PongWait::Event)?;
            let mut cmd = pong_command(bins, spec, max_s);
            cmd.arg("--run-id").arg(run.as_str());
            let mut child = Child::spawn(&mut cmd, "maglev-bench pong")?;
            drive(&mut ping, &mut child, spec, duration, hist)
        }
        Transport::Uds => {
            let path =
                std::env::temp_dir().join(format!("maglev-bench-{}-{n}.sock", std::process::id()));
            let _ = std::fs::remove_file(&path);
            let listener = UnixListener::bind(&path)
                .with_context(|| format!("cannot bind {}", path.display()))?;
            listener.set_nonblocking(true)?;
            let mut cmd = pong_command(bins, spec, max_s);
            cmd.arg("--socket").arg(&path);
            let mut child = Child::spawn(&mut cmd, "maglev-bench pong")?;
            let until = Instant::now() + Duration::from_secs(10);
            let stream = loop {
                match listener.accept() {
                    Ok((s, _)) => break s,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        if let Some(s) = child.exited() {
                            bail!("the pong process exited before connecting ({s})");
                        }
                        if Instant::now() > until {
                            bail!("the pong process did not connect within 10 s");
                        }
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    Err(e) => return Err(e).context("accept"),
                }
            };
            let _ = std::fs::remove_file(&path);
            let mut ping = UdsPing::new(stream)?;
            drive(&mut ping, &mut child, spec, duration, hist)
        }
        Transport::Udp => {
            let mut ping = UdpPing::bind()?;
            let mut cmd = pong_command(bins, spec, max_s);
            cmd.arg("--peer").arg(ping.local_addr()?.to_string());
            let mut child = Child::spawn(&mut cmd, "maglev-bench pong")?;
            drive(&mut ping, &mut child, spec, duration, hist)
        }
    }
}

/// Measures one raw variant on a thread pinned to the ping core (the bench's main thread stays
/// unpinned, so the processes it starts later are not confined by inheritance).
pub fn measure(
    bins: &Bins,
    spec: &RawSpec,
    duration: Duration,
    hist: &mut Histogram<u64>,
) -> Result<Counts> {
    std::thread::scope(|s| {
        s.spawn(|| measure_pinned(bins, spec, duration, hist))
            .join()
            .map_err(|_| anyhow!("the ping thread panicked"))?
    })
}
