//! A controller for the tests: the built-in client and law, with a deliberate flaw — it
//! busy-waits before each reply (a controller that computes long) or lies about its stamps (one
//! of an older protocol, or a liar). Never shipped: the plant's tests run it as an outside
//! controller (`maglev-plant run --controller external`).

use clap::{Parser, ValueEnum};
use maglev_controller::client::{self, ClientConfig, Outcome};
use maglev_shared::clock::{monotonic_ns, spin_until_ns};
use maglev_shared::contract::RunId;
use maglev_shared::ipc::Ipc;
use maglev_shared::messages::Command;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Stamps {
    /// True stamps.
    Honest,
    /// Both stamps 0 (a controller that does not stamp).
    Zero,
    /// Both stamps a second in the future.
    Future,
    /// Sent before received.
    Reversed,
}

#[derive(Debug, Parser)]
struct Cli {
    #[arg(long)]
    run_id: String,
    /// Busy-wait this long before each reply (µs).
    #[arg(long, default_value_t = 0)]
    compute_us: u64,
    #[arg(long, value_enum, default_value_t = Stamps::Honest)]
    stamps: Stamps,
    #[arg(long)]
    core: Option<usize>,
    /// SCHED_FIFO 80 with the CPU kept out of deep idle, waiting paced (as `maglev-plant run
    /// --rt` starts its own controller): the tests then hold on a busy machine.
    #[arg(long)]
    rt: bool,
}

static COMPUTE_NS: AtomicU64 = AtomicU64::new(0);
static STAMPS: AtomicU8 = AtomicU8::new(0);

fn flaw(cmd: &mut Command) {
    let extra = COMPUTE_NS.load(Ordering::Relaxed);
    if extra > 0 {
        spin_until_ns(cmd.received_ns + extra);
        cmd.sent_ns = monotonic_ns();
    }
    match STAMPS.load(Ordering::Relaxed) {
        1 => (cmd.received_ns, cmd.sent_ns) = (0, 0),
        2 => {
            (cmd.received_ns, cmd.sent_ns) =
                (cmd.received_ns + 1_000_000_000, cmd.sent_ns + 1_000_000_000)
        }
        3 => (cmd.received_ns, cmd.sent_ns) = (cmd.sent_ns, cmd.received_ns.saturating_sub(1)),
        _ => {}
    }
}

fn main() {
    maglev_shared::ipc::quiet_iceoryx2_log();
    let cli = Cli::parse();
    maglev_shared::rt::install_stop_handler();
    let mut rt = maglev_shared::rt::RtOutcome::default();
    if let Some(c) = cli.core {
        maglev_shared::rt::pin_to_core(c, &mut rt);
    }
    let _dma = cli
        .rt
        .then(|| maglev_shared::rt::request_realtime(80, true, &mut rt))
        .flatten();
    COMPUTE_NS.store(cli.compute_us * 1_000, Ordering::Relaxed);
    STAMPS.store(cli.stamps as u8, Ordering::Relaxed);
    let cfg = ClientConfig {
        plant: client::PlantAt::Run(RunId::new(&cli.run_id).expect("a run id")),
        wait: if rt.sched_fifo {
            client::Wait::Paced { margin_ns: None }
        } else {
            client::Wait::Spin
        },
        realtime: rt.sched_fifo,
        connect_timeout: Duration::from_secs(20),
        silence: Duration::from_secs(1),
        plant_pid: None,
        before_send: Some(flaw),
    };
    match client::run::<Ipc>(&cfg) {
        Ok(Outcome::Ended | Outcome::PlantGone) => {}
        other => {
            eprintln!("test-controller: {other:?}");
            std::process::exit(1);
        }
    }
}
