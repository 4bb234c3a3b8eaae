//! `maglev-bench`: the project's own numbers, measured side by side in one run.

mod step_cost;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use step_cost::Case;

#[derive(Debug, Parser)]
#[command(
    name = "maglev-bench",
    version,
    about = "Benchmarks of the maglev HIL simulator: plant step cost (more to come)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// A reduced set that finishes quickly.
    #[arg(long, global = true)]
    quick: bool,
    /// Also write the results as JSON to FILE.
    #[arg(long, global = true, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Cost of one plant step as K, modes and spans grow, and the loop rate each allows.
    Step,
}

fn step_cases(quick: bool) -> Vec<Case> {
    let mut cases = vec![Case {
        magnets: 16,
        modes: 20,
        spans: 80,
    }];
    let grid: (&[usize], &[usize], &[usize]) = if quick {
        (&[6, 32], &[10, 40], &[10, 400])
    } else {
        (&[6, 16, 32], &[5, 10, 20, 40], &[10, 80, 400])
    };
    for &magnets in grid.0 {
        for &modes in grid.1 {
            for &spans in grid.2 {
                let c = Case {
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

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or(Command::Step);
    let mut json = serde_json::Map::new();
    match command {
        Command::Step => {
            let cases = step_cases(cli.quick);
            let steps = if cli.quick { 3000 } else { 20_000 };
            eprintln!("maglev-bench step: {} cases × {steps} steps", cases.len());
            // Quick: the car just onto the guideway; full: three quarters along (the worst case).
            let late = if cli.quick { 0.0 } else { 0.75 };
            let results = step_cost::measure(&cases, steps, 500, late)?;
            println!(
                "{:>3} {:>5} {:>5} | {:>9} {:>9} {:>9} {:>9} | {:>9} | {:>10}",
                "K",
                "modes",
                "spans",
                "mean µs",
                "p50 µs",
                "p99 µs",
                "max µs",
                "law µs",
                "rate kHz"
            );
            let mut map = serde_json::Map::new();
            for r in &results {
                println!(
                    "{:>3} {:>5} {:>5} | {:>9.2} {:>9.2} {:>9.2} {:>9.1} | {:>9.3} | {:>10.1}",
                    r.case.magnets,
                    r.case.modes,
                    r.case.spans,
                    r.mean_ns / 1e3,
                    r.p50_ns as f64 / 1e3,
                    r.p99_ns as f64 / 1e3,
                    r.max_ns as f64 / 1e3,
                    r.law_mean_ns / 1e3,
                    r.rate_limit_hz / 1e3
                );
                map.insert(r.case.key(), serde_json::to_value(r)?);
            }
            println!(
                "(window from {:.0}% of the crossing; rate: the loop rate at which the step takes half the period)",
                100.0 * results[0].window_start
            );
            json.insert("plant_step_ns".into(), map.into());
        }
    }
    if let Some(path) = cli.json {
        std::fs::write(&path, serde_json::to_string_pretty(&json)? + "\n")?;
        eprintln!("maglev-bench: wrote {}", path.display());
    }
    Ok(())
}
