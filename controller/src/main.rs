//! `maglev-controller`: the onboard magnet electronics, as a process. It attaches to a plant's
//! run over iceoryx2 (docs/PROTOCOL.md), then answers every state sample with a command computed
//! by the same control law the offline run uses.

// A closed stdout or stderr drops a message instead of panicking (maglev_shared::rt).
macro_rules! eprintln { ($($t:tt)*) => { maglev_shared::lossy_eprintln!($($t)*) } }

use anyhow::{bail, Result};
use clap::{Parser, ValueEnum};
use maglev_controller::client::{self, ClientConfig, Outcome, PlantAt};
use maglev_shared::contract::{Refusal, RunId};
use maglev_shared::ipc::Ipc;
use maglev_shared::rt::{self, RtOutcome};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Wait {
    /// Busy-poll for samples on its own core: lowest latency, burns the core.
    Spin,
    /// Sleep on an iceoryx2 event the plant notifies after each sample.
    Event,
    /// Sleep until shortly before each sample is due (the plant says when), then busy-poll:
    /// spin latency for a fraction of the core, so SCHED_FIFO (--rt) is never throttled.
    Paced,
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
    /// The plant's run id (a plant on this machine, over iceoryx2).
    #[arg(long, required_unless_present = "udp", conflicts_with = "udp")]
    run_id: Option<String>,
    /// Reach the plant over UDP at this address instead (`maglev-plant run --controller udp
    /// --listen ADDR:PORT`; docs/PROTOCOL.md, "Over UDP"). Exits when the plant has been
    /// silent for --silence-s.
    #[arg(long, value_name = "ADDR:PORT")]
    udp: Option<std::net::SocketAddr>,
    /// Pin to this core.
    #[arg(long)]
    core: Option<usize>,
    /// How to wait for state samples.
    #[arg(long, value_enum, default_value_t = Wait::Spin)]
    wait: Wait,
    /// Ask for SCHED_FIFO and locked memory (reports plainly if refused).
    #[arg(long)]
    rt: bool,
    /// With --wait paced: wake this long before each sample is due (µs). [default: 50 with
    /// --rt, 300 without; at most half the period]
    #[arg(long = "spin-us", value_name = "MICROSECONDS", value_parser = maglev_shared::units::parse_micros)]
    spin_ns: Option<u64>,
    /// SCHED_FIFO priority with --rt.
    #[arg(long, default_value_t = 80)]
    rt_priority: i32,
    /// With --rt, also hold /dev/cpu_dma_latency at 0.
    #[arg(long)]
    dma_latency: bool,
    /// Give up attaching after this long (s).
    #[arg(long, default_value = "10", value_parser = maglev_shared::units::parse_seconds)]
    connect_timeout_s: Duration,
    /// Obey only the plant with this pid (the plant passes its own when it starts the
    /// controller); without it, the plant that welcomes this controller first.
    #[arg(long)]
    plant_pid: Option<u32>,
    /// Send zero stamps (`received_ns`, `sent_ns`): for a controller on another host, whose
    /// clock is not the plant's (the plant then records the round trip only).
    #[arg(long)]
    no_stamps: bool,
    /// Exit if no sample arrives for this long while the plant's node is gone (s); over UDP,
    /// if none arrives for this long.
    #[arg(long, default_value = "1", value_parser = maglev_shared::units::parse_seconds)]
    silence_s: Duration,
}

/// The stamps of a controller whose clock is not the plant's: none.
fn zero_stamps(c: &mut maglev_shared::messages::Command) {
    (c.received_ns, c.sent_ns) = (0, 0);
}

/// Exit codes: 0 run ended, 1 error, 3 refused by the plant.
const EXIT_REFUSED: u8 = 3;

fn main() -> ExitCode {
    maglev_shared::ipc::quiet_iceoryx2_log();
    let cli = Cli::parse();
    rt::install_stop_handler();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!(
                "maglev-controller: error: {}",
                maglev_shared::units::error_message(e.as_ref())
            );
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    let plant = match (&cli.run_id, cli.udp) {
        (_, Some(addr)) => PlantAt::Udp(addr),
        (Some(id), None) => PlantAt::Run(RunId::new(id)?),
        (None, None) => bail!("give --run-id ID or --udp ADDR:PORT"),
    };
    let mut rt_outcome = RtOutcome::default();
    if let Some(core) = cli.core {
        let online = rt::online_cores();
        if core >= online {
            bail!(
                "--core {core}: this machine has {online} online cores (0 to {})",
                online - 1
            );
        }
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
    let cfg = ClientConfig {
        plant: plant.clone(),
        wait: match cli.wait {
            Wait::Spin => client::Wait::Spin,
            Wait::Event => client::Wait::Event,
            Wait::Paced => client::Wait::Paced {
                margin_ns: cli.spin_ns,
            },
        },
        realtime: rt_outcome.sched_fifo,
        before_send: cli
            .no_stamps
            .then_some(zero_stamps as fn(&mut maglev_shared::messages::Command)),
        connect_timeout: cli.connect_timeout_s,
        silence: cli.silence_s,
        plant_pid: cli.plant_pid,
    };
    match client::run::<Ipc>(&cfg)? {
        Outcome::Ended => Ok(ExitCode::SUCCESS),
        Outcome::PlantGone => {
            let plant = match &plant {
                PlantAt::Run(run) => format!("the plant of run {run} is gone"),
                PlantAt::Udp(a) => {
                    format!("the plant at {a} has been silent for {:?}", cli.silence_s)
                }
            };
            eprintln!("maglev-controller: {plant}; exiting");
            Ok(ExitCode::SUCCESS)
        }
        Outcome::Refused {
            ours,
            plant,
            reason,
        } => {
            match reason {
                Some(Refusal::Layout) | None => eprintln!(
                    "maglev-controller: refused by the plant: this controller was built against message layout {ours:016x}, the plant uses {plant:016x}; rebuild both from the same source"
                ),
                Some(r) => eprintln!("maglev-controller: refused by the plant: {}", r.reason()),
            }
            Ok(ExitCode::from(EXIT_REFUSED))
        }
    }
}
