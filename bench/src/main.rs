//! `maglev-bench`: the project's own numbers, measured side by side in one run.
//!
//! - `latency`: round trip of the loop (`maglev-plant run`, physics off/on, busy/event
//!   controller) against raw iceoryx2 and UNIX-socket ping-pongs of the same messages, same
//!   cores, same rate, interleaved round by round;
//! - `pacing`: the loop's period adherence at 1–20 kHz, beside cyclictest when installed;
//! - `physics`: what the physics costs a 10 kHz loop under `--rt` (deadline misses with and
//!   without it, and with the live viewer and a browser on its page, interleaved), beside
//!   cyclictest at 100 µs when installed;
//! - `step`: plant step cost as the model grows, with an SVG plot;
//! - `throughput`: a study matrix in-process vs in lockstep over IPC;
//! - `all` (the default): everything above.

// A closed stdout or stderr drops a message instead of panicking (maglev_shared::rt).
macro_rules! eprintln { ($($t:tt)*) => { maglev_shared::lossy_eprintln!($($t)*) } }
macro_rules! println { ($($t:tt)*) => { maglev_shared::lossy_println!($($t)*) } }

mod bins;
mod browser;
mod harness;
mod loop_runs;
mod pacing;
mod physics_cost;
mod pingpong;
mod plots;
mod raw;
mod report;
mod round_trip;
mod socket;
mod step_cost;
mod throughput;
mod udp;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use maglev_shared::params::{CarKind, ModelKind};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;
use step_cost::Case;

#[derive(Debug, Parser)]
#[command(
    name = "maglev-bench",
    version,
    about = "Benchmarks of the maglev HIL simulator: loop round trip against raw iceoryx2 and \
             UNIX sockets, period adherence, plant step cost, offline throughput"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// A reduced set that finishes quickly (under two minutes for `all`).
    #[arg(long, global = true)]
    quick: bool,
    /// Also write the results as JSON to FILE (and the tables as Markdown beside it, FILE.md).
    #[arg(long, global = true, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Where the SVG plots go. [default: beside --json FILE; without either, none is written,
    /// so a run never touches bench-results/ unless asked to]
    #[arg(long, global = true, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Interleaved rounds of the latency and pacing runs. [default: 5 latency, 2 pacing; quick 2, 1]
    #[arg(long, global = true)]
    rounds: Option<usize>,
    /// Seconds per variant per round. [default: 3; quick 1]
    #[arg(long, global = true)]
    seconds: Option<f64>,
}

/// Where the plots go: `--plots`, or beside `--json FILE`, or nowhere.
fn plot_dir(cli: &Cli) -> Option<PathBuf> {
    cli.plots.clone().or_else(|| {
        cli.json
            .as_ref()
            .map(|j| j.parent().map_or_else(PathBuf::new, Path::to_path_buf))
    })
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Cost of one plant step as K, modes and spans grow, and the loop rate each allows.
    Step,
    /// Round trip: the loop vs raw iceoryx2 vs UNIX sockets, interleaved.
    Latency,
    /// Period adherence at 1, 5, 10 and 20 kHz (and cyclictest, if installed).
    Pacing,
    /// What the physics costs a 10 kHz loop: `--rt` runs with physics on and off, interleaved,
    /// and cyclictest at 100 µs (SCHED_FIFO 80) if installed.
    Physics,
    /// Wall time of a study matrix: in-process simulate vs lockstep over IPC.
    Throughput,
    /// Everything (the default).
    All,
    /// The pong side of a raw ping-pong (started by the bench itself).
    #[command(hide = true)]
    Pong(raw::PongArgs),
}

fn step_cases(quick: bool) -> Vec<Case> {
    // The headline case of each model first, side by side.
    let mut cases = vec![
        Case {
            model: ModelKind::Paper,
            car: CarKind::Rigid,
            magnets: 16,
            modes: 20,
            spans: 80,
        },
        Case {
            model: ModelKind::Ems,
            car: CarKind::Rigid,
            magnets: 16,
            modes: 20,
            spans: 80,
        },
        // The module car (docs/MODEL.md §10): its own target.
        Case {
            model: ModelKind::Ems,
            car: CarKind::Modules,
            magnets: 16,
            modes: 20,
            spans: 80,
        },
    ];
    let grid: (&[usize], &[usize], &[usize]) = if quick {
        (&[6, 32], &[10, 40], &[10, 400])
    } else {
        (&[6, 16, 32], &[5, 10, 20, 40], &[10, 80, 400])
    };
    for &magnets in grid.0 {
        for &modes in grid.1 {
            for &spans in grid.2 {
                let c = Case {
                    model: ModelKind::Paper,
                    car: CarKind::Rigid,
                    magnets,
                    modes,
                    spans,
                };
                if !cases.contains(&c) {
                    cases.push(c);
                }
            }
        }
    }
    cases
}

/// A scratch directory for run outputs, removed at the end whatever happens.
struct Work(PathBuf);

impl Drop for Work {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Everything gathered, for the JSON, the Markdown and the targets.
#[derive(Default)]
struct Out {
    json: Map<String, Value>,
    md: String,
    targets: Vec<(String, String, String, bool)>,
}

impl Out {
    fn section(&mut self, title: &str, body: &str) {
        println!("\n## {title}\n\n{body}");
        self.md += &format!("\n### {title}\n\n{body}");
    }

    fn target(&mut self, what: &str, goal: &str, measured: String, met: bool) {
        self.targets.push((what.into(), goal.into(), measured, met));
    }
}

fn step(cli: &Cli, out: &mut Out) -> Result<()> {
    let cases = step_cases(cli.quick);
    let steps = if cli.quick { 3000 } else { 20_000 };
    eprintln!("maglev-bench step: {} cases × {steps} steps", cases.len());
    // The three MG-2 cases of the targets (first) three quarters along the crossing, where most
    // spans have been passed (the worst case); the rest of the grid there too, but in --quick
    // with the car just onto the guideway (its long guideways would take minutes to reach).
    let (targets, grid) = cases.split_at(3);
    let mut results = step_cost::measure(targets, steps, 500, 0.75)?;
    let late = if cli.quick { 0.0 } else { 0.75 };
    results.extend(step_cost::measure(grid, steps, 500, late)?);
    let mut t = report::Table::new(&[
        "model",
        "K",
        "modes",
        "spans",
        "mean µs",
        "p50 µs",
        "p99 µs",
        "max µs",
        "law µs",
        "rate kHz",
        "period work p50 µs",
        "p99 µs",
    ]);
    let mut map = Map::new();
    let mut work = Map::new();
    for r in &results {
        t.row(vec![
            r.case.name().to_string(),
            r.case.magnets.to_string(),
            r.case.modes.to_string(),
            r.case.spans.to_string(),
            format!("{:.2}", r.mean_ns / 1e3),
            format!("{:.2}", r.p50_ns as f64 / 1e3),
            format!("{:.2}", r.p99_ns as f64 / 1e3),
            format!("{:.1}", r.max_ns as f64 / 1e3),
            format!("{:.3}", r.law_mean_ns / 1e3),
            format!("{:.1}", r.rate_limit_hz / 1e3),
            format!("{:.2}", r.period_work.p50_ns as f64 / 1e3),
            format!("{:.2}", r.period_work.p99_ns as f64 / 1e3),
        ]);
        map.insert(r.case.key(), serde_json::to_value(r)?);
        let key = format!(
            "{}/{}/{}/{}",
            r.case.name(),
            r.case.magnets,
            r.case.modes,
            r.case.spans
        );
        work.insert(key, serde_json::to_value(r.period_work)?);
    }
    let paper: Vec<_> = results
        .iter()
        .filter(|r| r.case.model == ModelKind::Paper && r.case.car == CarKind::Rigid)
        .cloned()
        .collect();
    let fits = plots::fits(&paper);
    let mut ft = report::Table::new(&[
        "K",
        "ns per mode·span",
        "intercept µs",
        "R²",
        "max deviation",
    ]);
    for (k, f) in &fits {
        ft.row(vec![
            k.to_string(),
            format!("{:.2}", f.ns_per_mode_span),
            format!("{:.2}", f.intercept_ns / 1e3),
            format!("{:.3}", f.r2),
            format!("{:.0} %", 100.0 * f.max_rel_dev),
        ]);
    }
    let svg = match plot_dir(cli) {
        Some(dir) => {
            std::fs::create_dir_all(&dir)?;
            let svg = dir.join("step_cost.svg");
            plots::step_cost_svg(&paper, &svg)
                .with_context(|| format!("cannot write {}", svg.display()))?;
            Some(svg.display().to_string())
        }
        None => {
            eprintln!("maglev-bench: no plot written (give --json FILE or --plots DIR)");
            None
        }
    };
    out.section(
        "Plant step cost",
        &format!(
            "{}\n(window from {:.0} % of the crossing for the first three, {:.0} % for the others; {steps} steps per case; rate: the loop rate at which the step takes half the period; period work: the step, the observation and the time-history row copied into the spool, as the loop does them; plot: {})\n\nLinear fit of the mean against modes × spans, per K:\n\n{}",
            t.render(),
            100.0 * results[0].window_start,
            100.0 * results[3].window_start,
            svg.as_deref().unwrap_or("none written"),
            ft.render()
        ),
    );
    let mg2 = &results[0];
    out.target(
        "plant step, MG-2 (K 16), 80 spans, 20 modes",
        "mean ≤ 20 µs",
        format!(
            "mean {:.1} µs, p99 {:.1} µs",
            mg2.mean_ns / 1e3,
            mg2.p99_ns as f64 / 1e3
        ),
        mg2.mean_ns <= 20_000.0,
    );
    for r in &results[..2] {
        let w = &r.period_work;
        out.target(
            &format!(
                "plant per-period work (step, observation, row), {} MG-2, 80 spans, 20 modes",
                r.case.model.name()
            ),
            "p50 ≤ 5 µs, p99 ≤ 15 µs",
            format!(
                "p50 {:.2} µs, p99 {:.2} µs",
                w.p50_ns as f64 / 1e3,
                w.p99_ns as f64 / 1e3
            ),
            w.p50_ns <= 5_000 && w.p99_ns <= 15_000,
        );
    }
    let modules = &results[2].period_work;
    out.target(
        "plant per-period work (step, observation, row), ems-modules MG-2 (4 modules), 80 spans, 20 modes",
        "p50 ≤ 6 µs, p99 ≤ 15 µs",
        format!(
            "p50 {:.2} µs, p99 {:.2} µs",
            modules.p50_ns as f64 / 1e3,
            modules.p99_ns as f64 / 1e3
        ),
        modules.p50_ns <= 6_000 && modules.p99_ns <= 15_000,
    );
    let ems = &results[1];
    let ratio = ems.mean_ns / mg2.mean_ns;
    out.target(
        "EMS step vs the paper's, MG-2, 80 spans, 20 modes",
        "≤ 1.2×",
        format!(
            "{ratio:.2}× (mean {:.1} vs {:.1} µs, interleaved)",
            ems.mean_ns / 1e3,
            mg2.mean_ns / 1e3
        ),
        ratio <= 1.2,
    );
    out.json
        .insert("ratios_step_ems_vs_paper".into(), json!(ratio));
    let worst = fits.values().map(|f| f.r2).fold(1.0, f64::min);
    let dev = fits.values().map(|f| f.max_rel_dev).fold(0.0, f64::max);
    out.target(
        "step cost linear in modes × spans",
        "R² ≥ 0.98 for every K",
        format!(
            "lowest R² {worst:.3}; largest deviation from the fit {:.0} %",
            100.0 * dev
        ),
        worst >= 0.98,
    );
    out.json.insert("plant_step_ns".into(), map.into());
    out.json.insert("plant_period_work_ns".into(), work.into());
    out.json
        .insert("step_linearity".into(), serde_json::to_value(&fits)?);
    out.json.insert("plots".into(), json!({ "step_cost": svg }));
    Ok(())
}

fn latency(cli: &Cli, bins: &bins::Bins, work: &Path, out: &mut Out) -> Result<()> {
    let rounds = cli.rounds.unwrap_or(if cli.quick { 2 } else { 5 });
    let seconds = cli.seconds.unwrap_or(if cli.quick { 1.0 } else { 3.0 });
    let n = round_trip::variants().len();
    eprintln!("maglev-bench latency: {rounds} rounds × {n} variants × ≤ {seconds} s, interleaved");
    let rt = round_trip::measure(bins, rounds, seconds, work)?;
    out.section(
        "Round trip",
        &format!(
            "{}\n1 kHz, {rounds} interleaved rounds × {seconds} s per variant (back to back: half that), merged; plant/ping on core 0, controller/pong on core 1; {} B sample out, {} B command back (over UDP: the contract's datagrams, {} B and {} B with 16 magnets).\n\n{}\nThe loop variants' misses by cause (report.json → loop.misses_by_cause):\n\n{}",
            rt.table(),
            std::mem::size_of::<maglev_shared::messages::StateSample>(),
            std::mem::size_of::<maglev_shared::messages::Command>(),
            maglev_shared::udp::datagram_len(maglev_shared::udp::Kind::State, 16),
            maglev_shared::udp::datagram_len(maglev_shared::udp::Kind::Command, 16),
            rt.ratio_table(),
            rt.cause_table()
        ),
    );
    let (rtj, ratios, setup) = rt.json();
    let r = |k: &str| ratios[k].as_f64().unwrap_or(f64::NAN);
    let (p50, p99) = (r("loop_vs_raw_p50"), r("loop_vs_raw_p99"));
    out.target(
        "loop (physics off) vs raw iceoryx2, p50",
        "≤ 1.2×",
        format!("{p50:.2}×"),
        p50 <= 1.2,
    );
    out.target(
        "loop (physics off) vs raw iceoryx2, p99",
        "≤ 1.5×",
        format!("{p99:.2}×"),
        p99 <= 1.5,
    );
    let udp_p99 = r("loop_udp_vs_raw_udp_p99");
    out.target(
        "loop over UDP (physics off) vs raw UDP ping-pong, p99",
        "≤ 1.5×",
        format!("{udp_p99:.2}×"),
        udp_p99 <= 1.5,
    );
    let worst_round = rt.round_max("loop_vs_raw_p99").unwrap_or(f64::NAN);
    out.target(
        "loop (physics off) vs raw iceoryx2, p99, worst round",
        "≤ 3×",
        format!("{worst_round:.2}×"),
        worst_round <= 3.0,
    );
    out.json.insert("round_trip".into(), rtj);
    // Beside any ratio another section put there.
    let all = out.json.entry("ratios").or_insert_with(|| json!({}));
    if let (Some(all), Value::Object(these)) = (all.as_object_mut(), ratios) {
        all.extend(these);
    }
    out.json.insert("round_trip_setup".into(), setup);
    Ok(())
}

fn pacing(cli: &Cli, bins: &bins::Bins, work: &Path, out: &mut Out) -> Result<()> {
    let rounds = cli.rounds.unwrap_or(if cli.quick { 1 } else { 2 });
    let seconds = cli.seconds.unwrap_or(if cli.quick { 1.0 } else { 3.0 });
    let cyc = if cli.quick { 2 } else { 5 };
    eprintln!("maglev-bench pacing: {rounds} rounds × 4 rates × {seconds} s");
    let p = pacing::measure(bins, rounds, seconds, cyc, work)?;
    let note = match &p.cyclictest {
        Ok(bin) => format!(
            "cyclictest: {} (`-m -a 0 -t 1 -i P -D {cyc} -q -h 10000 --laptop`: default scheduler, no `/dev/cpu_dma_latency`, sleeping wake-ups — compare with the `sleep` row)",
            bin.display()
        ),
        Err(why) => why.clone(),
    };
    out.section(
        "Period adherence",
        &format!(
            "{}\n`maglev-plant run --no-physics --period-us P`, {rounds} rounds × {seconds} s per rate, default scheduler, plant waiting hybrid (its default: sleep, then spin the last 200 µs) or sleep (`--waiting sleep`, clock_nanosleep alone). {note}\n",
            p.table()
        ),
    );
    out.json.insert("pacing".into(), p.json());
    Ok(())
}

fn physics(cli: &Cli, bins: &bins::Bins, work: &Path, out: &mut Out) -> Result<()> {
    let rounds = cli.rounds.unwrap_or(2);
    let seconds = cli.seconds.unwrap_or(if cli.quick { 2.0 } else { 10.0 });
    eprintln!("maglev-bench physics: {rounds} rounds × 3 variants × {seconds} s at 10 kHz, --rt");
    let p = physics_cost::measure(bins, rounds, seconds, work)?;
    out.section(
        "What the physics costs a 10 kHz loop",
        &format!(
            "{}`maglev-plant run --period-us 100 --rt --dma-latency`, default scenario (MG-2, 80 spans, 20 modes), physics on, `--no-physics`, and physics on with `--scope` (the viewer, SCHED_IDLE on every core but the controller's) and a headless browser on its page, {rounds} interleaved rounds × {seconds} s each.\n",
            p.table()
        ),
    );
    let ratio = p.ratio();
    out.target(
        "10 kHz deadline misses, physics on vs off (--rt)",
        "≤ 1.2×",
        format!("{ratio:.2}×"),
        ratio <= 1.2,
    );
    let ratios = out
        .json
        .entry("ratios")
        .or_insert_with(|| json!({}))
        .as_object_mut()
        .context("ratios is an object")?;
    ratios.insert("misses_10khz_physics_on_vs_off".into(), ratio_json(ratio));
    if let Some(f) = p.cyclictest_late_fraction() {
        ratios.insert(
            "cyclictest_100us_later_than_period_fraction".into(),
            json!(f),
        );
    }
    let vs = p.vs_cyclictest();
    if let Some(r) = vs {
        ratios.insert("misses_10khz_vs_cyclictest".into(), ratio_json(r));
    }
    out.target(
        "10 kHz deadline misses (--rt, physics on) vs cyclictest's wake-ups later than a period",
        "≤ 2×",
        vs.map_or("cyclictest not installed".into(), |r| format!("{r:.2}×")),
        vs.is_some_and(|r| r <= 2.0),
    );
    let scope = p.scope_ratio();
    out.target(
        "10 kHz deadline misses (--rt, physics on) with the viewer and a browser vs without",
        "≤ 1.1×",
        format!("{scope:.2}×"),
        scope <= 1.1,
    );
    let ratios = out
        .json
        .get_mut("ratios")
        .and_then(Value::as_object_mut)
        .context("ratios is an object")?;
    ratios.insert("misses_10khz_scope_on_vs_off".into(), ratio_json(scope));
    // What telemetry costs the loop, from the 10 kHz runs with the physics (the largest of
    // their rounds' percentiles).
    let (p50, p99) = (p.on.telemetry_publish_p50_ns, p.on.telemetry_publish_p99_ns);
    out.target(
        "telemetry publishing per period, p50 (10 kHz --rt runs)",
        "≤ 1 µs",
        format!("{:.2} µs", p50 as f64 / 1e3),
        p50 <= 1_000,
    );
    out.json.insert(
        "telemetry_publish_ns".into(),
        json!({"p50_ns": p50, "p99_ns": p99}),
    );
    out.json.insert("physics_10khz".into(), p.json());
    Ok(())
}

/// The plant's per-period work inside the real 1 kHz loop (the latency part's physics-on
/// runs, the first seconds of the default crossing) against the same work back to back over
/// the same stretch of the crossing, in one bench run (so that a difference is the loop's, not
/// the crossing's; docs/LATENCY.md item 6).
fn step_in_loop(out: &mut Out) -> Result<()> {
    let j = &out.json;
    let in_loop = &j["round_trip"]["loop_physics_on"]["loop"];
    let Some(p50) = in_loop["plant_step_p50_ns"].as_u64() else {
        return Ok(());
    };
    let case = Case {
        model: ModelKind::Paper,
        car: CarKind::Rigid,
        magnets: 16,
        modes: 20,
        spans: 80,
    };
    // From 2 s (the shortest warm-up) for 3 s: the loop runs cover 0–3 s of the crossing.
    let same = step_cost::measure(&[case], 3000, 500, 0.0)?;
    let b2b = same[0].period_work.p50_ns;
    let over = in_loop["plant_steps_over_200us"].as_u64().unwrap_or(0);
    let preempted = in_loop["loop_thread_involuntary_switches"]
        .as_u64()
        .unwrap_or(0);
    let ratio = p50 as f64 / b2b.max(1) as f64;
    out.target(
        "plant step p50 inside the 1 kHz loop vs back to back over the same stretch (MG-2, 80 spans, 20 modes)",
        "≤ 2×",
        format!(
            "{ratio:.2}× ({:.2} vs {:.2} µs)",
            p50 as f64 / 1e3,
            b2b as f64 / 1e3
        ),
        ratio <= 2.0,
    );
    out.target(
        "plant steps over 200 µs inside the 1 kHz loop",
        "none",
        format!("{over} (the loop thread was preempted {preempted} times)"),
        over == 0,
    );
    if let Some(r) = out.json.get_mut("ratios").and_then(Value::as_object_mut) {
        r.insert(
            "plant_step_in_loop_vs_back_to_back_p50".into(),
            json!(ratio),
        );
    }
    out.json.insert(
        "plant_period_work_start_of_crossing_ns".into(),
        json!({"p50_ns": b2b, "p99_ns": same[0].period_work.p99_ns, "in_loop_p50_ns": p50}),
    );
    Ok(())
}

/// A ratio for the JSON: a number, or "inf" where only the numerator was non-zero.
fn ratio_json(r: f64) -> Value {
    if r.is_finite() {
        json!(r)
    } else {
        json!("inf")
    }
}

fn throughput(cli: &Cli, bins: &bins::Bins, work: &Path, out: &mut Out) -> Result<()> {
    let n = throughput::matrix(cli.quick).len();
    eprintln!("maglev-bench throughput: {n} cases × (simulate, lockstep)");
    let t = throughput::measure(bins, cli.quick, work)?;
    out.section(
        "Offline throughput",
        &format!(
            "{}\nMG-1 and MG-2 × {} × {{no seismic, uniform, wave 100 m/s}}, whole crossings, interleaved run by run.\n",
            t.table(),
            if cli.quick { "a 4-run subset" } else { "40–100 km/h" }
        ),
    );
    out.json.insert("throughput".into(), t.json());
    Ok(())
}

fn main() -> Result<()> {
    maglev_shared::ipc::quiet_iceoryx2_log();
    let cli = Cli::parse();
    if let Some(Cmd::Pong(a)) = &cli.command {
        return raw::pong_main(a);
    }
    let started = Instant::now();
    let mut machine = report::Machine::now();
    let load = report::load1();
    if load >= 0.5 {
        eprintln!(
            "maglev-bench: WARNING: the 1-minute load average is {load:.2} (≥ 0.5): another job is using the CPUs and the numbers will be noisy"
        );
    }
    let command = cli.command.as_ref().unwrap_or(&Cmd::All);
    let needs_bins = !matches!(command, Cmd::Step);
    let bins = if needs_bins {
        Some(bins::Bins::locate()?)
    } else {
        None
    };
    let work = Work(std::env::temp_dir().join(format!("maglev-bench-{}", std::process::id())));
    std::fs::create_dir_all(&work.0)?;
    let mut out = Out::default();
    match command {
        Cmd::Step => step(&cli, &mut out)?,
        Cmd::Latency => latency(&cli, bins.as_ref().expect("located"), &work.0, &mut out)?,
        Cmd::Pacing => pacing(&cli, bins.as_ref().expect("located"), &work.0, &mut out)?,
        Cmd::Physics => physics(&cli, bins.as_ref().expect("located"), &work.0, &mut out)?,
        Cmd::Throughput => throughput(&cli, bins.as_ref().expect("located"), &work.0, &mut out)?,
        Cmd::All => {
            let b = bins.as_ref().expect("located");
            latency(&cli, b, &work.0, &mut out)?;
            pacing(&cli, b, &work.0, &mut out)?;
            physics(&cli, b, &work.0, &mut out)?;
            step(&cli, &mut out)?;
            step_in_loop(&mut out)?;
            throughput(&cli, b, &work.0, &mut out)?;
        }
        Cmd::Pong(_) => unreachable!("handled above"),
    }
    if !out.targets.is_empty() {
        let mut t = report::Table::new(&["target", "goal", "measured", "verdict"]);
        for (what, goal, measured, met) in &out.targets {
            t.row(vec![
                what.clone(),
                goal.clone(),
                measured.clone(),
                if *met {
                    "met".into()
                } else {
                    "**missed**".into()
                },
            ]);
        }
        out.section("Targets", &t.render());
        out.json.insert(
            "targets".into(),
            out.targets
                .iter()
                .map(|(w, g, m, ok)| json!({"target": w, "goal": g, "measured": m, "met": ok}))
                .collect::<Vec<_>>()
                .into(),
        );
    }
    machine.loadavg_end = report::loadavg();
    let elapsed = started.elapsed().as_secs_f64();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let tail = format!(
        "\n{} — {} vCPUs, kernel {}, {}; load average {} at the start, {} at the end; {elapsed:.0} s in all (`maglev-bench {}`).\n",
        machine.date,
        machine.nproc,
        machine.kernel,
        machine.cpu_model,
        machine.loadavg_start,
        machine.loadavg_end,
        args.join(" ")
    );
    println!("{tail}");
    out.md += &tail;
    out.json
        .insert("machine".into(), serde_json::to_value(&machine)?);
    out.json.insert(
        "run".into(),
        json!({"args": args, "quick": cli.quick, "elapsed_s": elapsed, "load_warning": load >= 0.5}),
    );
    if let Some(path) = &cli.json {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&out.json)? + "\n")?;
        let md = path.with_extension("md");
        std::fs::write(&md, &out.md)?;
        eprintln!(
            "maglev-bench: wrote {} and {}",
            path.display(),
            md.display()
        );
    }
    Ok(())
}
