//! `maglev-controller`: the onboard magnet electronics, as a process. It attaches to a plant's
//! run over iceoryx2 (docs/PROTOCOL.md), then answers every state sample with a command computed
//! by the same control law the offline run uses.

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use maglev_controller::ControlLaw;
use maglev_shared::clock::monotonic_ns;
use maglev_shared::contract::{
    Channel, Hello, RunId, Welcome, HANDSHAKE_MAGIC, HELLO, LAYOUT_HASH, READY, SHUTDOWN_SEQ,
};
use maglev_shared::faults::{
    FaultDirective, DIRECTIVE_CORRUPT, DIRECTIVE_DELAY, DIRECTIVE_DROP, DIRECTIVE_STALL,
};
use maglev_shared::ipc::{self, IpcNode};
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::rng::SplitMix64;
use maglev_shared::rt::{self, RtOutcome};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Wait {
    /// Busy-poll for samples on its own core: lowest latency, burns the core.
    Spin,
    /// Sleep on an iceoryx2 event the plant notifies after each sample.
    Event,
}

#[derive(Debug, Parser)]
#[command(
    name = "maglev-controller",
    version,
    about = "Per-magnet PI + LQR controller process for the maglev HIL plant",
    long_about = "Per-magnet PI + LQR controller process for the maglev HIL plant.\n\n\
        Normally started by `maglev-plant run`. To start one by hand, give the run id the plant \
        printed (`maglev-plant run --controller external --run-id ID`). It attaches, receives its \
        parameters from the plant, answers each state sample with coil voltages and the lateral \
        force, and exits when the plant ends the run or disappears."
)]
struct Cli {
    /// The plant's run id.
    #[arg(long)]
    run_id: String,
    /// Pin to this core.
    #[arg(long)]
    core: Option<usize>,
    /// How to wait for state samples.
    #[arg(long, value_enum, default_value_t = Wait::Spin)]
    wait: Wait,
    /// Ask for SCHED_FIFO and locked memory (reports plainly if refused).
    #[arg(long)]
    rt: bool,
    /// SCHED_FIFO priority with --rt.
    #[arg(long, default_value_t = 80)]
    rt_priority: i32,
    /// With --rt, also hold /dev/cpu_dma_latency at 0.
    #[arg(long)]
    dma_latency: bool,
    /// Give up attaching after this long (s).
    #[arg(long, default_value_t = 10.0)]
    connect_timeout_s: f64,
    /// Exit if no sample arrives for this long while the plant's node is gone (s).
    #[arg(long, default_value_t = 1.0)]
    silence_s: f64,
}

/// Exit codes: 0 run ended, 1 error, 3 refused by the plant (layout mismatch).
const EXIT_REFUSED: u8 = 3;

fn main() -> ExitCode {
    let cli = Cli::parse();
    rt::install_stop_handler();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("maglev-controller: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    let run = RunId::new(&cli.run_id)?;
    let mut rt_outcome = RtOutcome::default();
    if let Some(core) = cli.core {
        rt::pin_to_core(core, &mut rt_outcome);
    }
    let _dma = if cli.rt {
        rt::request_realtime(cli.rt_priority, cli.dma_latency, &mut rt_outcome)
    } else {
        None
    };
    for r in &rt_outcome.refusals {
        eprintln!("maglev-controller: {r}");
    }
    let node = ipc::node(&run, "maglev-controller")?;
    let deadline = monotonic_ns() + (cli.connect_timeout_s * 1e9) as u64;

    // Handshake on the fixed-layout channels.
    let hello_pub = ipc::publisher(
        &retry_open::<Hello>(&node, &run, Channel::Hello, deadline)?,
        &run,
        Channel::Hello,
    )?;
    let welcome_sub = ipc::subscriber(
        &retry_open::<Welcome>(&node, &run, Channel::Welcome, deadline)?,
        &run,
        Channel::Welcome,
    )?;
    let welcome = loop {
        ipc::send(&hello_pub, Hello::new(HELLO)).map_err(anyhow::Error::msg)?;
        let mut answer = None;
        for _ in 0..10 {
            if let Some(w) = welcome_sub.receive().context("welcome channel")? {
                if w.magic == HANDSHAKE_MAGIC && w.controller_pid == std::process::id() as u64 {
                    answer = Some(*w);
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        if let Some(w) = answer {
            break w;
        }
        if monotonic_ns() > deadline || rt::stop_requested() {
            bail!(
                "no plant answered on run {run} within {} s",
                cli.connect_timeout_s
            );
        }
    };
    if welcome.accepted == 0 {
        eprintln!(
            "maglev-controller: refused by the plant: this controller was built against message layout {:016x}, the plant uses {:016x}; rebuild both from the same source",
            LAYOUT_HASH, welcome.layout_hash
        );
        return Ok(ExitCode::from(EXIT_REFUSED));
    }

    // Admitted: open the data channels, then say so.
    let setup_sub = ipc::subscriber(
        &ipc::open_pubsub::<ControllerSetup>(&node, &run, Channel::Setup)?,
        &run,
        Channel::Setup,
    )?;
    let state_sub = ipc::subscriber(
        &ipc::open_pubsub::<StateSample>(&node, &run, Channel::State)?,
        &run,
        Channel::State,
    )?;
    let cmd_pub = ipc::publisher(
        &ipc::open_pubsub::<Command>(&node, &run, Channel::Command)?,
        &run,
        Channel::Command,
    )?;
    let control_sub = ipc::subscriber(
        &ipc::open_pubsub::<FaultDirective>(&node, &run, Channel::Control)?,
        &run,
        Channel::Control,
    )?;
    let wake = match cli.wait {
        Wait::Event => Some(
            ipc::open_wake(&node, &run)?
                .listener_builder()
                .create()
                .map_err(|e| anyhow::anyhow!("wake listener: {e:?}"))?,
        ),
        Wait::Spin => None,
    };
    ipc::send(&hello_pub, Hello::new(READY)).map_err(anyhow::Error::msg)?;
    let setup = loop {
        if let Some(s) = setup_sub.receive().context("setup channel")? {
            break *s;
        }
        if monotonic_ns() > deadline || rt::stop_requested() {
            bail!("the plant admitted this controller but sent no setup");
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    let mut law = ControlLaw::new(&setup).context("the plant's setup")?;
    let mut cmd = Command::default();
    let mut faults = Faults::default();
    serve(
        &run,
        &cli,
        Ports {
            state: &state_sub,
            command: &cmd_pub,
            control: &control_sub,
            wake: wake.as_ref(),
        },
        &mut law,
        &mut faults,
        &mut cmd,
    )?;
    Ok(ExitCode::SUCCESS)
}

/// Opens a channel, retrying until `deadline` while the plant is still creating it.
fn retry_open<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    node: &IpcNode,
    run: &RunId,
    channel: Channel,
    deadline: u64,
) -> Result<ipc::PubSubFactory<T>> {
    loop {
        match ipc::open_pubsub::<T>(node, run, channel) {
            Ok(f) => return Ok(f),
            Err(e) if monotonic_ns() > deadline || rt::stop_requested() => {
                return Err(e).context(format!("no plant serves run {run}"))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

/// The faults the plant asked this controller to carry out (by sample number).
#[derive(Default)]
struct Faults {
    directives: Vec<FaultDirective>,
    /// Stall directives already carried out (a stall happens once).
    stalled: Vec<u32>,
}

/// What the directives say about one sample.
#[derive(Default)]
struct Misbehaviour {
    stall_ns: u64,
    delay_ns: u64,
    drop: bool,
    corrupt: bool,
}

/// A draw for (directive, sample) that does not depend on which samples this process saw.
fn draw(d: &FaultDirective, seq: u64) -> f64 {
    SplitMix64::new(
        d.seed ^ (d.id as u64).rotate_left(32) ^ seq.wrapping_mul(0x9E37_79B9_7F4A_7C15),
    )
    .next_f64()
}

impl Faults {
    fn poll(&mut self, control: &ipc::Sub<FaultDirective>) -> Result<()> {
        while let Some(d) = control.receive().context("control channel")? {
            if !self.directives.iter().any(|x| x.id == d.id) {
                self.directives.push(*d);
            }
        }
        Ok(())
    }

    fn for_sample(&mut self, seq: u64) -> Misbehaviour {
        let mut m = Misbehaviour::default();
        for d in self.directives.iter().filter(|d| d.covers(seq)) {
            match d.kind {
                DIRECTIVE_STALL if !self.stalled.contains(&d.id) => {
                    self.stalled.push(d.id);
                    m.stall_ns = m.stall_ns.max(d.stall_ns);
                }
                DIRECTIVE_DELAY => {
                    let span = d.delay_max_ns - d.delay_min_ns;
                    m.delay_ns = d.delay_min_ns + (draw(d, seq) * span as f64) as u64;
                }
                DIRECTIVE_DROP => m.drop |= draw(d, seq) < d.probability,
                DIRECTIVE_CORRUPT => m.corrupt = true,
                _ => {}
            }
        }
        m
    }
}

struct Ports<'a> {
    state: &'a ipc::Sub<StateSample>,
    command: &'a ipc::Pub<Command>,
    control: &'a ipc::Sub<FaultDirective>,
    wake: Option<&'a ipc::WakeListener>,
}

/// Waits `ns` from `from_ns`: sleeps the long part, spins the last 200 µs.
fn wait_from(from_ns: u64, ns: u64) {
    let until = from_ns + ns;
    if ns > 300_000 {
        std::thread::sleep(Duration::from_nanos(
            until.saturating_sub(monotonic_ns() + 200_000),
        ));
    }
    maglev_shared::clock::spin_until_ns(until);
}

/// The loop: each sample in, one command out (unless a fault directive says otherwise).
fn serve(
    run: &RunId,
    cli: &Cli,
    ports: Ports,
    law: &mut ControlLaw,
    faults: &mut Faults,
    cmd: &mut Command,
) -> Result<()> {
    let silence_ns = (cli.silence_s * 1e9) as u64;
    let mut last_seen = monotonic_ns();
    faults.poll(ports.control)?;
    while !rt::stop_requested() {
        match ports.state.receive().context("state channel")? {
            Some(sample) => {
                let received = monotonic_ns();
                if sample.seq == SHUTDOWN_SEQ {
                    return Ok(());
                }
                last_seen = received;
                let m = faults.for_sample(sample.seq);
                if m.stall_ns > 0 {
                    // A stall: stop answering (and reading) for the whole duration.
                    drop(sample);
                    wait_from(received, m.stall_ns);
                    last_seen = monotonic_ns();
                    continue;
                }
                law.update(&sample, cmd);
                if m.corrupt {
                    let bad = if sample.seq % 2 == 0 { f64::NAN } else { 1.0e6 };
                    cmd.voltage_v[..cmd.magnets as usize].fill(bad);
                }
                drop(sample);
                if m.drop {
                    continue;
                }
                if m.delay_ns > 0 {
                    wait_from(received, m.delay_ns);
                }
                cmd.received_ns = received;
                cmd.sent_ns = monotonic_ns();
                ipc::send(ports.command, *cmd).map_err(anyhow::Error::msg)?;
            }
            None => {
                match ports.wake {
                    Some(l) => {
                        let _ = l.timed_wait(|_| {}, Duration::from_millis(50));
                    }
                    None => std::hint::spin_loop(),
                }
                let now = monotonic_ns();
                if now > last_seen + silence_ns {
                    // Quiet for a while: is the plant still there? (Its node is the only other
                    // one of the run; a dead or missing plant ends this process.)
                    if ipc::alive_nodes(run) <= 1 {
                        eprintln!("maglev-controller: the plant of run {run} is gone; exiting");
                        return Ok(());
                    }
                    faults.poll(ports.control)?;
                    last_seen = now;
                }
            }
        }
    }
    Ok(())
}
