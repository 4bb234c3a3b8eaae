//! Command-line interface: the flags of every command, each checked as it is parsed, and the
//! scenario they resolve to. The work itself is in [`crate::commands`].

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use maglev_shared::params::{CarKind, GainSet, LateralReference, ModelKind};
use maglev_shared::scenario::{CommandTiming, Scenario, VehicleKind, WaveSpeed};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "maglev-plant",
    version,
    about = "Maglev vehicle on a multi-span guideway under seismic wave passage: the plant",
    long_about = "Maglev vehicle on a multi-span guideway under seismic wave passage.\n\n\
        `simulate` runs a whole crossing offline, plant and control law in one process, as fast \
        as the machine allows. `params` prints the parameters derived from the paper's tables.\n\n\
        Defaults reproduce the paper's study: MG-2 at 100 km/h over 80 spans of 20 m, 20 modes \
        each way, the embedded Chi-Chi record scaled to 10.8 gal, wave speed 100 m/s."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a crossing offline (plant and controller in-process).
    Simulate(Box<SimulateArgs>),
    /// The real-time run: plant and controller processes over iceoryx2, fixed period, deadlines,
    /// latency measured live.
    Run(Box<RunArgs>),
    /// Print the parameters derived from Tables 1–3 (κ0, Γ0, Ψ0, Υ0, γ_z0, f_v1, f_L1, M0, …).
    Params(ParamsArgs),
    /// The paper's studies (Z-N tuning, time histories, speed and magnet sweeps, claims), in
    /// parallel, with CSV, SVG plots and studies.json.
    Studies(StudiesArgs),
    /// A controller's timing margins — delay, jitter (random and worst-case), drop rate, stall,
    /// period — predicted,
    /// found by bisection in simulated time, and confirmed by real-time runs at 0.8× and 1.25×.
    Margins(Box<MarginsArgs>),
    /// Timing tests as a suite: the cases of a campaign file (runs, simulations, margins, each
    /// with its expectations) run in order, judged from their outputs, the results as JUnit XML,
    /// Markdown and JSON; exit 9 if a case failed (docs/CAMPAIGNS.md).
    Campaign(CampaignArgs),
    /// Join the shard files of `studies`, `margins` or `campaign --shard I/N` runs into the
    /// files one unsharded run writes.
    Merge(MergeArgs),
    /// The plant ↔ controller contract as this plant sees it: protocol version, layout hash,
    /// the services of a run with their QoS, and every message's layout with field offsets —
    /// for generating or checking a client in any language (docs/PROTOCOL.md embeds it).
    Contract(ContractArgs),
}

#[derive(Debug, clap::Args)]
pub struct ContractArgs {
    /// JSON instead of Markdown.
    #[arg(long)]
    pub json: bool,
    /// The run id whose service names to show.
    #[arg(long, value_name = "ID", default_value = "RUN-ID")]
    pub run_id: String,
}

/// The settings of a run. Each flag overrides the same key of `--scenario FILE`.
#[derive(Debug, Clone, Default, Args)]
pub struct ScenarioArgs {
    /// A scenario file (TOML) holding these settings; flags given here override it.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// Which magnet: paper (the paper's model as printed) or ems (a physical attractive
    /// electromagnetic suspension with a gap-regulating controller; docs/MODEL.md §7).
    /// [default: paper]
    #[arg(long, value_parser = parse_model)]
    pub model: Option<ModelKind>,
    /// Vehicle model: mg1, mg2 (full interaction), moving-force (K constant forces p0/K), none.
    #[arg(long, value_parser = parse_vehicle)]
    pub vehicle: Option<VehicleKind>,
    /// How the car carries its magnets: rigid (the paper's 4-DOF car) or modules (HSST-type
    /// levitation modules under a body on air springs, with --model ems; docs/MODEL.md §10).
    /// [default: rigid]
    #[arg(long, value_parser = parse_car)]
    pub car: Option<CarKind>,
    /// Number of magnets K (1..=32); default: the preset's (6 for mg1, 16 for mg2, 1 otherwise).
    #[arg(long, value_name = "K")]
    pub magnets: Option<usize>,
    /// Vehicle speed (km/h).
    #[arg(long, value_name = "KM_PER_H", allow_negative_numbers = true)]
    pub speed_kmh: Option<f64>,
    /// Number of spans N.
    #[arg(long, value_name = "N")]
    pub spans: Option<usize>,
    /// Modes per span in each direction.
    #[arg(long, value_name = "N")]
    pub modes: Option<usize>,
    /// Integration step = control period (s). [default: 0.001]
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Simulated duration (s). [default: (N·L + l)/v, until the car has left the last span]
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Ground-motion record: a PEER .AT2 file or a CSV (time_s, accel). [default: the embedded
    /// Chi-Chi CHY101-N record]
    #[arg(long, value_name = "FILE")]
    pub ground_motion: Option<String>,
    /// Peak ground acceleration the record is scaled to (gal = cm/s²). [default: 10.8]
    #[arg(long, value_name = "GAL", allow_negative_numbers = true)]
    pub pga_gal: Option<f64>,
    /// Apparent wave speed along the guideway (m/s), or `uniform` for all supports in phase.
    /// [default: 100]
    #[arg(long, value_name = "M_PER_S|uniform", value_parser = parse_wave_speed)]
    pub wave_speed: Option<WaveSpeed>,
    /// No seismic input.
    #[arg(long)]
    pub no_seismic: bool,
    /// A perfectly smooth rail (both profiles off).
    #[arg(long)]
    pub no_irregularity: bool,
    /// Add the lateral (alignment) irregularity (on by default with --model ems).
    #[arg(long, conflicts_with = "no_lateral_irregularity")]
    pub lateral_irregularity: bool,
    /// No lateral (alignment) irregularity, also with --model ems.
    #[arg(long)]
    pub no_lateral_irregularity: bool,
    /// Seed of the rail irregularity. [default: 1]
    #[arg(long)]
    pub seed: Option<u64>,
    /// Spans (1-based, comma-separated) whose midspan histories go into timeseries.csv.
    /// [default: 1]
    #[arg(long, value_name = "J,J,…", value_delimiter = ',')]
    pub record_spans: Option<Vec<usize>>,
    /// PI gain set: paper (Table 3 as printed) or zn-rule (Z-N rule on Table 3's K_cr, T_cr).
    #[arg(long, value_parser = parse_gains)]
    pub gains: Option<GainSet>,
    /// Override K_p (V per A/m).
    #[arg(long, allow_negative_numbers = true)]
    pub kp: Option<f64>,
    /// Override K_i (V per A/m per s).
    #[arg(long, allow_negative_numbers = true)]
    pub ki: Option<f64>,
    /// Γ0 of the coil circuit, Eq. 30 (H·m). [default: 8e-5, see docs/MODEL.md]
    #[arg(long, value_name = "H_M", allow_negative_numbers = true)]
    pub gamma0: Option<f64>,
    /// What the lateral LQR feeds back: guideway (offset from the rail, the default) or absolute.
    #[arg(long, value_parser = parse_lateral_reference)]
    pub lateral_reference: Option<LateralReference>,
    /// A payload added at the car's midpoint at --payload-at-s (kg; heave only): a step load.
    #[arg(long, value_name = "KG", allow_negative_numbers = true)]
    pub payload_kg: Option<f64>,
    /// When the payload is added (s of simulated time). [default: 0]
    #[arg(long, value_name = "SECONDS")]
    pub payload_at_s: Option<f64>,
    /// Treat the guideway as rigid (the supports still move).
    #[arg(long)]
    pub rigid_guideway: bool,
    /// When a command takes effect in simulated time: arrival (at the instant it arrived,
    /// counted from its period's start; late replies act when they arrive unless superseded),
    /// period-start (from its period's start, zero effective latency; late replies discarded)
    /// or next-period (a fixed one-period delay). [default: arrival]
    #[arg(long, value_name = "MODE", value_parser = parse_command_timing)]
    pub command_timing: Option<CommandTiming>,
    /// An emulated fixed transport delay of every command (µs), in `simulate` and
    /// `run --pace lockstep` (a real-time run has the machine's own; add one with --fault delay@…).
    #[arg(long = "command-delay-us", value_name = "MICROSECONDS", value_parser = maglev_shared::units::parse_micros)]
    pub command_delay_ns: Option<u64>,
    /// Inject a fault (repeatable; added to the scenario's `faults`): kill@T, restart@T,
    /// stall@T:D, delay@T1-T2:X or delay@T1-T2:X-Y (seeded random), jitter@T1-T2:J (uniform in
    /// [0, J], seeded), drop@T1-T2:P, corrupt@T1-T2. T in s of simulated time; D, X, Y, J with
    /// a unit (1500us, 2ms, 0.5s). A real-time run carries them out for real; lockstep and
    /// `simulate` in simulated time, from the seed (kill and restart need `run`).
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<String>,
}

fn parse_vehicle(s: &str) -> Result<VehicleKind, String> {
    s.parse()
        .map_err(|e: maglev_shared::scenario::ScenarioError| e.to_string())
}

fn parse_command_timing(s: &str) -> Result<CommandTiming, String> {
    s.parse()
        .map_err(|e: maglev_shared::scenario::ScenarioError| e.to_string())
}

fn parse_model(s: &str) -> Result<ModelKind, String> {
    s.parse()
}

fn parse_car(s: &str) -> Result<CarKind, String> {
    s.parse()
}

fn parse_wave_speed(s: &str) -> Result<WaveSpeed, String> {
    s.parse()
        .map_err(|e: maglev_shared::scenario::ScenarioError| e.to_string())
}

fn parse_gains(s: &str) -> Result<GainSet, String> {
    match s {
        "paper" => Ok(GainSet::Paper),
        "zn-rule" => Ok(GainSet::ZnRule),
        _ => Err(format!("unknown gain set '{s}': expected paper or zn-rule")),
    }
}

fn parse_lateral_reference(s: &str) -> Result<LateralReference, String> {
    match s {
        "guideway" => Ok(LateralReference::Guideway),
        "absolute" => Ok(LateralReference::Absolute),
        _ => Err(format!(
            "unknown lateral reference '{s}': expected guideway or absolute"
        )),
    }
}

impl ScenarioArgs {
    /// The scenario file (if any) with the flags applied over it, validated.
    pub fn resolve(&self) -> Result<Scenario> {
        let mut s = match &self.scenario {
            Some(path) => crate::inputs::scenario_file(path)?,
            None => Scenario::default(),
        };
        macro_rules! set {
            ($field:ident, $value:expr) => {
                if let Some(v) = $value {
                    s.$field = v;
                }
            };
        }
        set!(model, self.model);
        set!(vehicle, self.vehicle);
        set!(car, self.car);
        if self.magnets.is_some() {
            s.magnets = self.magnets;
        }
        set!(speed_kmh, self.speed_kmh);
        set!(spans, self.spans);
        set!(modes, self.modes);
        set!(dt_s, self.dt);
        if self.duration.is_some() {
            s.duration_s = self.duration;
        }
        set!(ground_motion, self.ground_motion.clone());
        set!(pga_gal, self.pga_gal);
        set!(wave_speed, self.wave_speed);
        s.seismic &= !self.no_seismic;
        s.irregularity &= !self.no_irregularity;
        if self.lateral_irregularity {
            s.lateral_irregularity = Some(true);
        }
        if self.no_lateral_irregularity {
            s.lateral_irregularity = Some(false);
        }
        set!(seed, self.seed);
        set!(record_spans, self.record_spans.clone());
        set!(gains, self.gains);
        if self.kp.is_some() {
            s.kp = self.kp;
        }
        if self.ki.is_some() {
            s.ki = self.ki;
        }
        if self.gamma0.is_some() {
            s.gamma0_hm = self.gamma0;
        }
        set!(lateral_reference, self.lateral_reference);
        set!(payload_kg, self.payload_kg);
        set!(payload_at_s, self.payload_at_s);
        s.rigid_guideway |= self.rigid_guideway;
        set!(command_timing, self.command_timing);
        if let Some(ns) = self.command_delay_ns {
            s.command_delay_s = ns as f64 * 1e-9;
        }
        s.faults.extend(self.faults.iter().cloned());
        s.validate()?;
        Ok(s)
    }
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory: scenario.toml, timeseries.csv, summary.json.
    #[arg(long, value_name = "DIR", default_value = "runs/simulate")]
    pub out: PathBuf,
    /// Run even if the linearised levitation loop is unstable at this period (to watch a
    /// controller fail; refused otherwise, naming the pole).
    #[arg(long)]
    pub allow_unstable: bool,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// What a run writes and shows, for `simulate` and `run` alike.
#[derive(Debug, Clone, Args)]
pub struct OutputArgs {
    /// Write every N-th step to timeseries.csv (N ≥ 1).
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = clap::value_parser!(u64).range(1..))]
    pub timeseries_every: u64,
    /// Do not write timeseries.csv.
    #[arg(long)]
    pub no_timeseries: bool,
    /// No progress or status line.
    #[arg(long)]
    pub quiet: bool,
    /// Replace a run already in --out, whole (without it, such an --out is refused).
    #[arg(long)]
    pub overwrite: bool,
    /// Exit 0 when the car touches (a landing test); without it contact exits 3.
    #[arg(long)]
    pub allow_contact: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PaceArg {
    /// Fixed period on the wall clock, with deadlines.
    Realtime,
    /// Every command awaited, no sleeping: as fast as possible, bit-identical to `simulate`.
    Lockstep,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WaitingArg {
    /// clock_nanosleep to each period start.
    Sleep,
    /// Busy-wait to each period start.
    Spin,
    /// Sleep, then spin the last --spin-us.
    Hybrid,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// Start maglev-controller as a child process, pinned to --controller-core.
    Spawn,
    /// Wait for a controller started by hand with the printed run id.
    External,
    /// Wait for a controller over UDP on --listen (another machine, a board, or
    /// `maglev-controller --udp ADDR:PORT`; docs/PROTOCOL.md, "Over UDP").
    Udp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TransportArg {
    /// Zero-copy shared memory: a controller on this machine.
    Iceoryx2,
    /// Datagrams (docs/PROTOCOL.md, "Over UDP"): the plant starts its controller with `--udp`.
    Udp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerWaitArg {
    /// The controller busy-polls for samples.
    Spin,
    /// The controller sleeps on an iceoryx2 event the plant notifies.
    Event,
    /// The controller sleeps until shortly before each sample is due, then busy-polls.
    Paced,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory: scenario.toml, timeseries.csv, summary.json, report.json, latency.hlog.
    #[arg(long, value_name = "DIR", default_value = "runs/run")]
    pub out: PathBuf,
    /// Run even if the linearised levitation loop is unstable at this period (to watch a
    /// controller fail, as the margins' confirmations do; refused otherwise, naming the pole).
    #[arg(long)]
    pub allow_unstable: bool,
    /// Control period (µs); the integration step equals it. [default: the scenario's dt, 1000]
    #[arg(long = "period-us", value_name = "MICROSECONDS", value_parser = maglev_shared::units::parse_micros)]
    pub period_ns: Option<u64>,
    /// Reply deadline from each period's start (µs). [default: the period minus the plant's own
    /// step budget, measured at start-up]
    #[arg(long = "deadline-us", value_name = "MICROSECONDS", value_parser = maglev_shared::units::parse_micros)]
    pub deadline_ns: Option<u64>,
    /// realtime (wall-clock period) or lockstep (as fast as possible, every command awaited).
    #[arg(long, value_enum, default_value_t = PaceArg::Realtime)]
    pub pace: PaceArg,
    /// How the plant waits for each period.
    #[arg(long, value_enum, default_value_t = WaitingArg::Hybrid)]
    pub waiting: WaitingArg,
    /// With --waiting hybrid: spin this long before each period (µs). [default: 200; with --rt
    /// at most half the period, so that a SCHED_FIFO plant sleeps part of every period and the
    /// kernel's RT throttling never stops it]
    #[arg(long = "spin-us", value_name = "MICROSECONDS", value_parser = maglev_shared::units::parse_micros)]
    pub spin_ns: Option<u64>,
    /// Who starts the controller.
    #[arg(long, value_enum, default_value_t = ControllerArg::Spawn)]
    pub controller: ControllerArg,
    /// How the controller the plant starts is reached (`--controller udp` is always UDP).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// With --controller udp (or --transport udp): the address and port to listen on.
    /// Loopback unless another address is given (0.0.0.0 listens on every interface); port 0
    /// takes a free one (printed). [default: 127.0.0.1:47100; with --transport udp
    /// 127.0.0.1:0]
    #[arg(long, value_name = "ADDR:PORT")]
    pub listen: Option<std::net::SocketAddr>,
    /// With --controller external: admit only the controller whose process has this pid; a
    /// Hello from any other process is refused (code 3). Without it the first process of this
    /// user to greet is admitted (docs/PROTOCOL.md, "What this does not stop").
    #[arg(long, value_name = "PID")]
    pub admit_pid: Option<u32>,
    /// The controller binary to spawn. [default: maglev-controller beside this binary]
    #[arg(long, value_name = "PATH")]
    pub controller_bin: Option<PathBuf>,
    /// How the spawned controller waits for samples. [default: spin; paced with --rt, so that
    /// the controller runs SCHED_FIFO too without being throttled]
    #[arg(long, value_enum)]
    pub controller_wait: Option<ControllerWaitArg>,
    /// Run id: names the services and the iceoryx2 files. [default: generated]
    #[arg(long)]
    pub run_id: Option<String>,
    /// Start the live viewer (maglev-scope, found beside this binary) beside the run and print
    /// its URL. It only reads the run's telemetry, at the lowest priority, never on the
    /// controller's core; it stops when the run's outputs are written.
    #[arg(long)]
    pub scope: bool,
    /// Port of the viewer started by --scope (on 127.0.0.1).
    #[arg(long, value_name = "PORT", default_value_t = 8765, requires = "scope")]
    pub scope_port: u16,
    /// Core for the plant.
    #[arg(long, default_value_t = 0)]
    pub plant_core: usize,
    /// Core for the spawned controller.
    #[arg(long, default_value_t = 1)]
    pub controller_core: usize,
    /// Do not pin either process.
    #[arg(long)]
    pub no_pin: bool,
    /// Ask for SCHED_FIFO and locked memory (reports plainly if refused): for the plant, and for
    /// the controller unless it spins (`--controller-wait paced`, the default with --rt, or
    /// `event`: a spinning SCHED_FIFO controller would be stopped by the kernel's RT throttling
    /// 50 ms every second; docs/LATENCY.md).
    #[arg(long)]
    pub rt: bool,
    /// SCHED_FIFO priority with --rt.
    #[arg(long, default_value_t = 80)]
    pub rt_priority: i32,
    /// With --rt, also hold /dev/cpu_dma_latency at 0 (root only).
    #[arg(long)]
    pub dma_latency: bool,
    /// How long a controller may take to attach (s).
    #[arg(long, value_name = "SECONDS", default_value = "10", value_parser = maglev_shared::units::parse_seconds)]
    pub connect_timeout_s: std::time::Duration,
    /// Lockstep: how long one command may take before the controller counts as lost (s).
    #[arg(long, value_name = "SECONDS", default_value = "10", value_parser = maglev_shared::units::parse_seconds)]
    pub lockstep_timeout_s: std::time::Duration,
    /// Consecutive misses after which a living controller counts as stalled.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub lost_after: u64,
    /// What the plant does when the controller stops answering: hold the last command for
    /// --hold-ms, then the plant-side backup law (hold-then-backup) or zero voltage
    /// (hold-then-zero); or zero voltage at once on detection (zero, a power loss); or hold the
    /// last command for good (hold: no fallback, as in `simulate` and `margins`).
    #[arg(long, value_enum, default_value_t = OnLossArg::HoldThenBackup)]
    pub on_loss: OnLossArg,
    /// How long the last command is held before the degraded mode takes over (ms).
    #[arg(long = "hold-ms", value_name = "MS", default_value = "20", value_parser = maglev_shared::units::parse_millis)]
    pub hold: std::time::Duration,
    /// Do not step the physics: the loop's transport alone, same messages (for benchmarks).
    #[arg(long)]
    pub no_physics: bool,
    /// Who carries out delay, jitter, drop, corrupt and stall in real time: the plant, on its
    /// side of the link (any controller: replies held back, dropped or altered after they
    /// arrive, the process stopped with SIGSTOP and resumed with SIGCONT), or the controller,
    /// told by fault directives (the built-in one; cooperative).
    #[arg(long, value_enum, default_value_t = FaultSideArg::Plant)]
    pub fault_side: FaultSideArg,
    /// Run even if the period, or the time after the deadline, cannot hold the plant's own
    /// work per period as measured at start-up (refused otherwise, with the figure).
    #[arg(long)]
    pub allow_overrun: bool,
    #[command(flatten)]
    pub output: OutputArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FaultSideArg {
    Plant,
    Controller,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnLossArg {
    HoldThenBackup,
    HoldThenZero,
    Zero,
    /// Hold the last command however long the controller is gone (no fallback).
    Hold,
}

/// Which models a study runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelsArg {
    Paper,
    Ems,
    Both,
}

impl ModelsArg {
    pub fn models(self) -> Vec<ModelKind> {
        match self {
            Self::Paper => vec![ModelKind::Paper],
            Self::Ems => vec![ModelKind::Ems],
            Self::Both => vec![ModelKind::Paper, ModelKind::Ems],
        }
    }
}

fn parse_shard(s: &str) -> Result<crate::shard::Shard, String> {
    s.parse()
        .map_err(|e: crate::shard::ShardError| e.to_string())
}

#[derive(Debug, Args)]
pub struct StudiesArgs {
    /// Output directory: CSV files, SVG plots, studies.json (with --shard: the shard's file).
    #[arg(long, value_name = "DIR", default_value = "runs/studies")]
    pub out: PathBuf,
    /// The model(s) studied: paper, ems, or both (claims judged per model).
    #[arg(long, value_enum, default_value_t = ModelsArg::Paper)]
    pub model: ModelsArg,
    /// The car of the EMS studies: rigid or modules (docs/MODEL.md §10; the paper's model flies
    /// only the rigid car).
    #[arg(long, value_parser = parse_car, default_value = "rigid")]
    pub car: CarKind,
    /// Run only the I-th of N deterministic slices of the task list (0 ≤ I < N), writing its
    /// results to DIR/shard-I-of-N.json; `maglev-plant merge` joins the slices.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<crate::shard::Shard>,
    /// A reduced set (3 speeds, 3 magnet counts, shorter histories) that runs in under a minute.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads. [default: the machine's cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Replace a run already in --out, whole (without it, such an --out is refused; a
    /// directory holding anything else is never replaced).
    #[arg(long)]
    pub overwrite: bool,
}

/// Who answers the plant in the margins' runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MarginsControllerArg {
    /// maglev-controller (or --controller-bin PATH), spawned by each run.
    Builtin,
    /// One you start yourself, attaching to --run-id for every run (start it in a loop).
    External,
}

fn parse_dimension(s: &str) -> Result<crate::margins::dimension::Dimension, String> {
    crate::margins::dimension::Dimension::parse(s)
}

#[derive(Debug, Args)]
pub struct MarginsArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory: margins.json, margins.svg, and every child run's directory.
    #[arg(long, value_name = "DIR", default_value = "runs/margins")]
    pub out: PathBuf,
    /// The dimensions to measure (comma-separated): delay_s, jitter_s (random), jitter_worst_s
    /// (the worst switching pattern, docs/MODEL.md §8.4), drop_rate, stall_s, period_s.
    /// [default: all]
    #[arg(long, value_name = "D,D,…", value_delimiter = ',', value_parser = parse_dimension)]
    pub dimensions: Option<Vec<crate::margins::dimension::Dimension>>,
    /// A run fails when a magnet touches or a gap leaves h_z0 ± this band (mm).
    /// [default: the model's: 15 for paper (its gap is unregulated), 50 % of h_z0 for ems]
    #[arg(long, value_name = "MM")]
    pub gap_band_mm: Option<f64>,
    /// The bisection's relative tolerance.
    #[arg(long, default_value_t = 0.02)]
    pub tolerance: f64,
    /// Shorter runs (3 s of simulated time instead of 10) for a first look.
    #[arg(long)]
    pub quick: bool,
    /// Who answers the plant: the built-in law (searched in this process, confirmed with
    /// maglev-controller), or an external controller on --run-id.
    #[arg(long, value_enum, default_value_t = MarginsControllerArg::Builtin)]
    pub controller: MarginsControllerArg,
    /// How the real-time confirmations reach the built-in controller (`udp`: over UDP on
    /// loopback, `run --transport udp`; the search in simulated time is the same either way).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// A controller program to spawn in every run instead of maglev-controller (it gets
    /// --run-id ID like maglev-controller); the search then runs in lockstep with it.
    #[arg(long, value_name = "PATH", conflicts_with = "controller")]
    pub controller_bin: Option<PathBuf>,
    /// The run id an external controller attaches to.
    #[arg(long, default_value = "margins")]
    pub run_id: String,
    /// Skip the real-time confirmations (margins.json then has null realtime keys).
    #[arg(long)]
    pub no_realtime: bool,
    /// Run only the I-th of N slices of the dimensions; `maglev-plant merge` joins them.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<crate::shard::Shard>,
    /// Worker threads for the search. [default: the machine's cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Replace a run already in --out, whole (without it, such an --out is refused; a
    /// directory holding anything else is never replaced).
    #[arg(long)]
    pub overwrite: bool,
}

#[derive(Debug, Args)]
pub struct CampaignArgs {
    /// The campaign file: `[[case]]` tables with `name`, `args` (the command line after
    /// maglev-plant) and `expect`; an optional `controller` under test (docs/CAMPAIGNS.md).
    #[arg(value_name = "FILE.toml")]
    pub file: PathBuf,
    /// Output directory: every case's outputs (cases/), its logs (logs/), campaign.json,
    /// campaign.md, junit.xml.
    #[arg(long, value_name = "DIR", default_value = "runs/campaign")]
    pub out: PathBuf,
    /// Also write the JUnit XML here (for a CI that looks for it in one place).
    #[arg(long, value_name = "FILE.xml")]
    pub junit: Option<PathBuf>,
    /// Run only the I-th of N slices of the cases (0 ≤ I < N), every case whose index is I
    /// modulo N; `maglev-plant merge` joins the slices.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<crate::shard::Shard>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Replace a campaign already in --out, whole (without it, such an --out is refused; a
    /// directory holding anything else is never replaced).
    #[arg(long)]
    pub overwrite: bool,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard runs' output directories (each holding a shard-I-of-N.json).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where the merged results go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Replace a run already in --out, whole (without it, such an --out is refused; a
    /// directory holding anything else is never replaced).
    #[arg(long)]
    pub overwrite: bool,
}

#[derive(Debug, Args)]
pub struct ParamsArgs {
    /// paper or ems.
    #[arg(long, value_parser = parse_model)]
    pub model: Option<ModelKind>,
    /// mg1 or mg2.
    #[arg(long, value_parser = parse_vehicle, default_value = "mg2")]
    pub vehicle: VehicleKind,
    /// rigid or modules (with --model ems): the module car adds its body's and modules' modes.
    #[arg(long, value_parser = parse_car, default_value = "rigid")]
    pub car: CarKind,
    /// Number of magnets K.
    #[arg(long)]
    pub magnets: Option<usize>,
    /// Γ0 (H·m).
    #[arg(long, allow_negative_numbers = true)]
    pub gamma0: Option<f64>,
    /// PI gain set: paper or zn-rule.
    #[arg(long, value_parser = parse_gains)]
    pub gains: Option<GainSet>,
    /// Control period for the sampled-loop poles (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 0.001)]
    pub dt: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
