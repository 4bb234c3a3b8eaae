//! The controller's end of the link (docs/PROTOCOL.md): attach to a plant's run, receive the
//! setup, then answer every state sample with the command of the [`ControlLaw`], carrying out
//! the fault directives the plant sends. Generic over the iceoryx2 service type, so the same
//! client serves the controller process ([`ipc::Ipc`]) and a whole loop inside one test process
//! ([`ipc::Local`]).

use crate::{ControlLaw, LawError};
use maglev_shared::clock::{monotonic_ns, sleep_until_ns, spin_until_ns};
use maglev_shared::contract::{
    Channel, Hello, Refusal, RunId, Welcome, ADMITTED, HANDSHAKE_MAGIC, HELLO, READY, SHUTDOWN_SEQ,
};
use maglev_shared::faults::{ControllerFaults, FaultDirective, Misbehaviour, Swap};
use maglev_shared::ipc::{self, IpcError, IpcNode, PeerId, Service};
use maglev_shared::layout::LAYOUT_HASH;
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::rt;
use std::time::Duration;

/// How the controller waits for state samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// Busy-poll on its own core: lowest latency, burns the core.
    Spin,
    /// Sleep on the iceoryx2 event the plant notifies after each sample.
    Event,
    /// Sleep until `margin_ns` before the next sample is due (each sample says when:
    /// `StateSample::next_ns`), then busy-poll: the latency of spinning for a fraction of the
    /// core, so that SCHED_FIFO is safe (a task that spins all the time is stopped by the
    /// kernel's RT throttling for 50 ms every second). `None`: a margin from the period.
    Paced { margin_ns: Option<u64> },
}

/// The default margin of [`Wait::Paced`]: wake-ups on SCHED_FIFO with the CPU kept out of deep
/// idle are late by 20–50 µs (p99) here, on the default scheduler by 150–330 µs
/// (docs/LATENCY.md); never more than half the period, so the controller always sleeps some.
pub fn default_margin_ns(period_ns: u64, realtime: bool) -> u64 {
    let margin = if realtime { 50_000 } else { 300_000 };
    margin.min(period_ns / 2)
}

/// When a paced controller sleeps: until `margin` before the next sample is due, never past a
/// reply in flight; past a due sample by a whole period (a plant that stalled or fell behind),
/// it polls every half margin instead of spinning.
#[derive(Debug, Clone, Copy)]
struct Pacer {
    margin_ns: u64,
    period_ns: u64,
    next_ns: u64,
}

impl Pacer {
    /// `None`: spin now.
    fn wake_at(&self, now: u64, reply_due: Option<u64>) -> Option<u64> {
        if self.next_ns == 0 {
            return None;
        }
        let target = self.next_ns.saturating_sub(self.margin_ns);
        let wake = if now < target {
            target
        } else if now > self.next_ns + self.period_ns {
            now + (self.margin_ns / 2).max(1_000)
        } else {
            return None;
        };
        let wake = reply_due.map_or(wake, |d| wake.min(d));
        (wake > now).then_some(wake)
    }
}

/// Where the plant is.
#[derive(Debug, Clone)]
pub enum PlantAt {
    /// Its run's iceoryx2 services, on this machine.
    Run(RunId),
    /// Its UDP listen address ([`crate::udp_client`]).
    Udp(std::net::SocketAddr),
}

#[derive(Debug, Clone)]
pub struct ClientConfig {
    pub plant: PlantAt,
    pub wait: Wait,
    /// This process runs SCHED_FIFO (chooses [`Wait::Paced`]'s default margin).
    pub realtime: bool,
    /// Give up attaching after this long.
    pub connect_timeout: Duration,
    /// While no sample comes for this long, check that the plant's node is still there.
    pub silence: Duration,
    /// The plant's pid, when the plant started this controller: a Welcome from any other
    /// process is ignored (closes the race for the very first message). Over iceoryx2 only.
    pub plant_pid: Option<u32>,
    /// Called with each command just before it is sent, its stamps set: a controller built on
    /// this client may instrument or alter it (the tests' deliberately slow or lying ones do).
    pub before_send: Option<fn(&mut Command)>,
}

/// How a client's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The plant ended the run (or this process was asked to stop).
    Ended,
    /// The plant went away without ending the run.
    PlantGone,
    /// The plant refused this controller, for `reason` (its layout hash, when that is why).
    Refused {
        ours: u64,
        plant: u64,
        reason: Option<Refusal>,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("UDP link to the plant at {addr}: {source}")]
    Udp {
        addr: std::net::SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("no plant answered at {addr} within {waited_s} s (is `maglev-plant run --controller udp --listen {addr}` running, and the address reachable?)")]
    NoUdpAnswer {
        addr: std::net::SocketAddr,
        waited_s: f64,
    },
    #[error("no plant serves run {run} (waited {waited_s} s)")]
    NoPlant {
        run: String,
        waited_s: f64,
        #[source]
        source: IpcError,
    },
    #[error("no plant answered on run {run} within {waited_s} s")]
    NoAnswer { run: String, waited_s: f64 },
    #[error("the plant admitted this controller but sent no setup")]
    NoSetup,
    #[error("the plant's setup")]
    Setup(#[source] LawError),
}

/// Attaches to the plant and serves it until the plant ends the run. `S` is the iceoryx2
/// service type of a plant on this machine (unused over UDP).
pub fn run<S: Service>(cfg: &ClientConfig) -> Result<Outcome, ClientError> {
    match &cfg.plant {
        PlantAt::Run(run) => run_shm::<S>(cfg, run),
        PlantAt::Udp(addr) => crate::udp_client::run(cfg, *addr),
    }
}

fn run_shm<S: Service>(cfg: &ClientConfig, run: &RunId) -> Result<Outcome, ClientError> {
    // Before the node, so it drops after it and every port: the last one out cleans up.
    let _leftovers = ipc::Leftovers::<S>::new(run);
    let node = ipc::node::<S>(run, "maglev-controller")?;
    let deadline = monotonic_ns() + cfg.connect_timeout.as_nanos() as u64;

    // Handshake on the fixed-layout channels.
    let hello_pub = ipc::publisher(
        &retry_open::<S, Hello>(&node, run, cfg, Channel::Hello, deadline)?,
        Channel::Hello,
    )?;
    let welcome_sub = ipc::subscriber(
        &retry_open::<S, Welcome>(&node, run, cfg, Channel::Welcome, deadline)?,
        Channel::Welcome,
    )?;
    // The Welcome addressed to this process, from the plant (its node is then the only one
    // whose setup, samples and directives this controller obeys).
    let (welcome, plant) = loop {
        ipc::send(&hello_pub, Channel::Hello, Hello::new(HELLO))?;
        let mut answer = None;
        for _ in 0..10 {
            if let Some(w) = ipc::receive(&welcome_sub, Channel::Welcome)? {
                let from_plant = cfg.plant_pid.is_none_or(|p| w.sender_pid == Some(p));
                if w.value.magic == HANDSHAKE_MAGIC
                    && w.value.controller_pid == std::process::id() as u64
                    && from_plant
                {
                    answer = Some((w.value, w.sender));
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        if let Some(w) = answer {
            break w;
        }
        if monotonic_ns() > deadline || rt::stop_requested() {
            return Err(ClientError::NoAnswer {
                run: run.to_string(),
                waited_s: cfg.connect_timeout.as_secs_f64(),
            });
        }
    };
    if welcome.accepted != ADMITTED {
        return Ok(Outcome::Refused {
            ours: LAYOUT_HASH,
            plant: welcome.layout_hash,
            reason: Refusal::from_code(welcome.accepted),
        });
    }

    // Admitted: open the data channels, then say so.
    let open = |channel| ipc::open_pubsub::<S, _>(&node, run, channel);
    let setup_sub = ipc::subscriber(&open(Channel::Setup)?, Channel::Setup)?;
    let ports = Ports {
        state: ipc::subscriber(
            &ipc::open_pubsub::<S, StateSample>(&node, run, Channel::State)?,
            Channel::State,
        )?,
        command: ipc::publisher(
            &ipc::open_pubsub::<S, Command>(&node, run, Channel::Command)?,
            Channel::Command,
        )?,
        control: ipc::subscriber(
            &ipc::open_pubsub::<S, FaultDirective>(&node, run, Channel::Control)?,
            Channel::Control,
        )?,
        wake: match cfg.wait {
            Wait::Event => Some(ipc::listener(&ipc::open_wake(&node, run)?)?),
            Wait::Spin | Wait::Paced { .. } => None,
        },
    };
    ipc::send(&hello_pub, Channel::Hello, Hello::new(READY))?;
    let mut foreign = Foreign::default();
    let setup: ControllerSetup = loop {
        // Everything waiting, whatever the order it comes in: the plant's setup is taken, every
        // other is counted (a foreign one queued behind the plant's is not left unread).
        let mut from_plant = None;
        while let Some(s) = ipc::receive(&setup_sub, Channel::Setup)? {
            if s.sender == plant {
                from_plant = Some(s.value);
            } else {
                foreign.setups += 1;
            }
        }
        if let Some(s) = from_plant {
            break s;
        }
        if monotonic_ns() > deadline || rt::stop_requested() {
            return Err(ClientError::NoSetup);
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    let mut law = ControlLaw::new(&setup).map_err(ClientError::Setup)?;
    let mut port = ShmPort {
        ports,
        plant,
        run: run.clone(),
    };
    let outcome = serve(
        cfg,
        &mut port,
        &mut law,
        &mut ControllerFaults::default(),
        &mut foreign,
    );
    foreign.say();
    outcome
}

/// Messages from nodes other than the plant that welcomed this controller: ignored, counted.
#[derive(Debug, Default)]
pub(crate) struct Foreign {
    pub setups: u64,
    pub samples: u64,
    pub directives: u64,
}

impl Foreign {
    pub(crate) fn say(&self) {
        if self.setups + self.samples + self.directives > 0 {
            eprintln!(
                "maglev-controller: ignored messages from processes other than the plant: {} setup(s), {} sample(s), {} fault directive(s)",
                self.setups, self.samples, self.directives
            );
        }
    }
}

/// Opens a channel, retrying until `deadline` while the plant is still creating it.
fn retry_open<S: Service, T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    node: &IpcNode<S>,
    run: &RunId,
    cfg: &ClientConfig,
    channel: Channel,
    deadline: u64,
) -> Result<ipc::PubSubFactory<S, T>, ClientError> {
    loop {
        match ipc::open_pubsub::<S, T>(node, run, channel) {
            Ok(f) => return Ok(f),
            Err(source) if monotonic_ns() > deadline || rt::stop_requested() => {
                return Err(ClientError::NoPlant {
                    run: run.to_string(),
                    waited_s: cfg.connect_timeout.as_secs_f64(),
                    source,
                })
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

/// The controller's end of a link to the plant, as the serving loop uses it: over iceoryx2
/// ([`ShmPort`]) or over UDP ([`crate::udp_client::UdpPort`]).
pub(crate) trait PlantPort {
    /// Hands the newest sample from the plant to `f` (in place where the link allows), if one
    /// waits; messages from anyone else are counted in `foreign`.
    fn next_sample<R>(
        &mut self,
        foreign: &mut Foreign,
        f: impl FnOnce(&StateSample) -> R,
    ) -> Result<Option<R>, ClientError>;
    /// Sends a command to the plant.
    fn send(&mut self, cmd: &Command) -> Result<(), ClientError>;
    /// Adds the fault directives the plant sent since the last call.
    fn poll_faults(
        &mut self,
        faults: &mut ControllerFaults,
        foreign: &mut Foreign,
    ) -> Result<(), ClientError>;
    /// With `--wait event`: sleeps up to `ns` or until the plant says a sample waits.
    fn wait_event(&mut self, ns: u64);
    /// Called after a silence: whether the plant is gone.
    fn plant_gone(&self) -> bool;
}

/// The controller's channels over iceoryx2.
struct Ports<S: Service> {
    state: ipc::Sub<S, StateSample>,
    command: ipc::Pub<S, Command>,
    control: ipc::Sub<S, FaultDirective>,
    wake: Option<ipc::WakeListener<S>>,
}

/// The plant over iceoryx2: its channels, and the node that welcomed this controller (the only
/// one obeyed).
struct ShmPort<S: Service> {
    ports: Ports<S>,
    plant: PeerId,
    run: RunId,
}

impl<S: Service> PlantPort for ShmPort<S> {
    #[inline]
    fn next_sample<R>(
        &mut self,
        foreign: &mut Foreign,
        f: impl FnOnce(&StateSample) -> R,
    ) -> Result<Option<R>, ClientError> {
        let sample = self
            .ports
            .state
            .receive()
            .map_err(|source| IpcError::Receive {
                channel: Channel::State,
                source,
            })?;
        Ok(match sample {
            Some(s) if ipc::sender(&s) != self.plant => {
                foreign.samples += 1;
                None
            }
            // Read in place, in shared memory; released when `f` is done.
            Some(s) => Some(f(&s)),
            None => None,
        })
    }

    #[inline]
    fn send(&mut self, cmd: &Command) -> Result<(), ClientError> {
        Ok(ipc::send(&self.ports.command, Channel::Command, *cmd)?)
    }

    fn poll_faults(
        &mut self,
        faults: &mut ControllerFaults,
        foreign: &mut Foreign,
    ) -> Result<(), ClientError> {
        while let Some(d) = ipc::receive(&self.ports.control, Channel::Control)? {
            if d.sender == self.plant {
                faults.add(d.value);
            } else {
                foreign.directives += 1;
            }
        }
        Ok(())
    }

    fn wait_event(&mut self, ns: u64) {
        if let Some(l) = &self.ports.wake {
            let _ = l.timed_wait(|_| {}, Duration::from_nanos(ns));
        }
    }

    fn plant_gone(&self) -> bool {
        // Its own node: onlookers such as a viewer are nodes of the run too.
        matches!(
            ipc::node_alive::<S>(&self.run, &self.plant),
            Ok(Some(false) | None)
        )
    }
}

/// Replies a delay directive holds back, each sent when due: a transport delay, so the
/// controller goes on answering the samples in between (and under jitter a reply may overtake
/// an earlier one, as on a real link).
#[derive(Default)]
struct InFlight {
    /// (due, reply), sorted by due time.
    replies: Vec<(u64, Command)>,
}

impl InFlight {
    fn hold(&mut self, due_ns: u64, cmd: Command) {
        let at = self.replies.partition_point(|(d, _)| *d <= due_ns);
        self.replies.insert(at, (due_ns, cmd));
    }

    /// Sends every reply due by now.
    fn send_due(&mut self, port: &mut impl PlantPort) -> Result<(), ClientError> {
        while let Some(&(due, mut cmd)) = self.replies.first() {
            if monotonic_ns() < due {
                break;
            }
            self.replies.remove(0);
            cmd.sent_ns = monotonic_ns();
            port.send(&cmd)?;
        }
        Ok(())
    }

    fn next_due(&self) -> Option<u64> {
        self.replies.first().map(|(d, _)| *d)
    }
}

/// Waits `ns` from `from_ns`: sleeps the long part, spins the last 200 µs.
fn wait_from(from_ns: u64, ns: u64) {
    let until = from_ns + ns;
    if ns > 300_000 {
        std::thread::sleep(Duration::from_nanos(
            until.saturating_sub(monotonic_ns() + 200_000),
        ));
    }
    spin_until_ns(until);
}

/// What a sample asked of the loop, read while the sample is in hand.
struct Read {
    seq: u64,
    next_ns: u64,
    received: u64,
    m: Misbehaviour,
}

/// The loop: each sample in, one command out (unless a fault directive says otherwise).
pub(crate) fn serve(
    cfg: &ClientConfig,
    port: &mut impl PlantPort,
    law: &mut ControlLaw,
    faults: &mut ControllerFaults,
    foreign: &mut Foreign,
) -> Result<Outcome, ClientError> {
    let silence_ns = cfg.silence.as_nanos() as u64;
    let period_ns = (law.period_s() * 1e9) as u64;
    let mut pacer = match cfg.wait {
        Wait::Paced { margin_ns } => Some(Pacer {
            margin_ns: margin_ns
                .unwrap_or_else(|| default_margin_ns(period_ns, cfg.realtime))
                .min(period_ns),
            period_ns,
            next_ns: 0,
        }),
        _ => None,
    };
    let mut cmd = Command::default();
    let mut last_seen = monotonic_ns();
    let mut in_flight = InFlight::default();
    let mut last_sent: Option<Command> = None;
    let mut held: Option<Command> = None;
    port.poll_faults(faults, foreign)?;
    while !rt::stop_requested() {
        in_flight.send_due(port)?;
        let read = port.next_sample(foreign, |sample| {
            let received = monotonic_ns();
            let m = if sample.seq == SHUTDOWN_SEQ {
                Misbehaviour::default()
            } else {
                faults.for_sample(sample.seq)
            };
            // A stall reads nothing of the sample: it stops answering for the whole duration.
            if sample.seq != SHUTDOWN_SEQ && m.stall_ns == 0 {
                law.update(sample, &mut cmd);
            }
            Read {
                seq: sample.seq,
                next_ns: sample.next_ns,
                received,
                m,
            }
        })?;
        match read {
            Some(r) => {
                let Read {
                    seq,
                    next_ns,
                    received,
                    m,
                } = r;
                if seq == SHUTDOWN_SEQ {
                    return Ok(Outcome::Ended);
                }
                last_seen = received;
                if let Some(p) = pacer.as_mut() {
                    p.next_ns = next_ns;
                }
                if m.stall_ns > 0 {
                    wait_from(received, m.stall_ns);
                    last_seen = monotonic_ns();
                    continue;
                }
                if m.overrun_ns > 0 {
                    // The compute stretched: busy, reading nothing, until it is done.
                    spin_until_ns(monotonic_ns() + m.overrun_ns);
                }
                if m.corrupt {
                    let bad = if seq % 2 == 0 { f64::NAN } else { 1.0e6 };
                    cmd.voltage_v[..cmd.magnets as usize].fill(bad);
                }
                if m.drop {
                    continue;
                }
                cmd.received_ns = received;
                if m.delay_ns > 0 {
                    in_flight.hold(received + m.delay_ns, cmd);
                    in_flight.send_due(port)?;
                    continue;
                }
                if m.swap == Swap::First {
                    // Held back until the next reply has gone (a wrong sequence).
                    held = Some(cmd);
                    continue;
                }
                cmd.sent_ns = monotonic_ns();
                if let Some(f) = cfg.before_send {
                    f(&mut cmd);
                }
                // A repetition sends the last reply again, as it was, in place of this one.
                let out = match (m.repeat, last_sent) {
                    (true, Some(last)) => last,
                    (true, None) => continue,
                    (false, _) => cmd,
                };
                port.send(&out)?;
                last_sent = Some(out);
                if let Some(mut h) = held.take() {
                    h.sent_ns = monotonic_ns();
                    port.send(&h)?;
                    last_sent = Some(h);
                }
                if m.insert {
                    port.send(&cmd.stale())?;
                }
            }
            None => {
                if cfg.wait == Wait::Event {
                    // Sleeping on the plant's word, but never past a reply in flight.
                    let wait = in_flight
                        .next_due()
                        .map_or(50_000_000, |d| d.saturating_sub(monotonic_ns()))
                        .min(50_000_000);
                    if wait > 0 {
                        port.wait_event(wait);
                    }
                } else {
                    match pacer.and_then(|p| p.wake_at(monotonic_ns(), in_flight.next_due())) {
                        Some(t) => sleep_until_ns(t),
                        None => std::hint::spin_loop(),
                    }
                }
                let now = monotonic_ns();
                if now > last_seen + silence_ns {
                    // Quiet for a while: is the plant still there?
                    if port.plant_gone() {
                        return Ok(Outcome::PlantGone);
                    }
                    port.poll_faults(faults, foreign)?;
                    last_seen = now;
                }
            }
        }
    }
    Ok(Outcome::Ended)
}
