//! Offline throughput: wall time of a study matrix run in-process (`maglev-plant simulate`)
//! against the same runs in lockstep over IPC (`maglev-plant run --pace lockstep`, plant and
//! controller processes, every command awaited). The two are interleaved run by run.

use crate::bins::{fresh_out, run_logged, Bins};
use crate::report::Table;
use anyhow::Result;
use serde::Serialize;
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Case {
    pub vehicle: &'static str,
    pub speed_kmh: u32,
    /// `none`, `uniform` or `wave100`.
    pub seismic: &'static str,
}

impl Case {
    fn args(&self) -> Vec<String> {
        let mut a = vec![
            "--vehicle".to_string(),
            self.vehicle.into(),
            "--speed-kmh".into(),
            self.speed_kmh.to_string(),
        ];
        match self.seismic {
            "none" => a.push("--no-seismic".into()),
            "uniform" => a.extend(["--wave-speed".into(), "uniform".into()]),
            _ => a.extend(["--wave-speed".into(), "100".into()]),
        }
        a
    }
}

/// The paper's matrix (MG-1 and MG-2 × 40–100 km/h × {none, uniform, 100 m/s}: 42 runs), or a
/// 4-run subset.
pub fn matrix(quick: bool) -> Vec<Case> {
    if quick {
        return vec![
            Case {
                vehicle: "mg1",
                speed_kmh: 100,
                seismic: "wave100",
            },
            Case {
                vehicle: "mg2",
                speed_kmh: 100,
                seismic: "uniform",
            },
            Case {
                vehicle: "mg1",
                speed_kmh: 90,
                seismic: "none",
            },
            Case {
                vehicle: "mg2",
                speed_kmh: 90,
                seismic: "wave100",
            },
        ];
    }
    let mut m = Vec::new();
    for vehicle in ["mg1", "mg2"] {
        for speed_kmh in (40..=100).step_by(10) {
            for seismic in ["none", "uniform", "wave100"] {
                m.push(Case {
                    vehicle,
                    speed_kmh,
                    seismic,
                });
            }
        }
    }
    m
}

#[derive(Debug, Clone, Serialize)]
pub struct Timed {
    pub case: Case,
    pub simulate_s: f64,
    pub lockstep_s: f64,
}

pub struct Throughput {
    pub runs: Vec<Timed>,
}

fn timed(bins: &Bins, args: &[String], dir: &Path, name: &str) -> Result<f64> {
    let log = fresh_out(dir)?;
    let mut cmd = Command::new(&bins.plant);
    cmd.args(args)
        .args(["--no-timeseries", "--quiet", "--out"])
        .arg(dir)
        .env("IOX2_LOG_LEVEL", "Error");
    let t0 = Instant::now();
    run_logged(&mut cmd, name, &log, Duration::from_secs(600))?;
    Ok(t0.elapsed().as_secs_f64())
}

pub fn measure(bins: &Bins, quick: bool, work: &Path) -> Result<Throughput> {
    let cases = matrix(quick);
    let mut runs = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        let base = c.args();
        let sim: Vec<String> = std::iter::once("simulate".to_string())
            .chain(base.iter().cloned())
            .collect();
        let lock: Vec<String> = ["run", "--pace", "lockstep"]
            .iter()
            .map(|s| s.to_string())
            .chain(base.iter().cloned())
            .collect();
        eprintln!(
            "  {}/{}: {} {} km/h seismic {}",
            i + 1,
            cases.len(),
            c.vehicle,
            c.speed_kmh,
            c.seismic
        );
        // Alternate which goes first, so neither always runs on a warmer (or busier) machine.
        let (simulate_s, lockstep_s) = if i % 2 == 0 {
            let s = timed(
                bins,
                &sim,
                &work.join("tp-simulate"),
                "maglev-plant simulate",
            )?;
            (
                s,
                timed(
                    bins,
                    &lock,
                    &work.join("tp-lockstep"),
                    "maglev-plant run --pace lockstep",
                )?,
            )
        } else {
            let l = timed(
                bins,
                &lock,
                &work.join("tp-lockstep"),
                "maglev-plant run --pace lockstep",
            )?;
            (
                timed(
                    bins,
                    &sim,
                    &work.join("tp-simulate"),
                    "maglev-plant simulate",
                )?,
                l,
            )
        };
        runs.push(Timed {
            case: *c,
            simulate_s,
            lockstep_s,
        });
    }
    Ok(Throughput { runs })
}

impl Throughput {
    fn totals(&self) -> (f64, f64) {
        (
            self.runs.iter().map(|r| r.simulate_s).sum(),
            self.runs.iter().map(|r| r.lockstep_s).sum(),
        )
    }

    pub fn table(&self) -> String {
        let (s, l) = self.totals();
        let mut t = Table::new(&[
            "matrix",
            "runs",
            "simulate (in-process) s",
            "lockstep over IPC s",
            "lockstep / simulate",
        ]);
        t.row(vec![
            if self.runs.len() == 42 {
                "paper's matrix".into()
            } else {
                "subset".into()
            },
            self.runs.len().to_string(),
            format!("{s:.1}"),
            format!("{l:.1}"),
            format!("{:.2}", l / s.max(1e-9)),
        ]);
        t.render()
    }

    pub fn json(&self) -> Value {
        let (s, l) = self.totals();
        json!({
            "runs": self.runs.len(),
            "simulate_wall_s": s,
            "lockstep_wall_s": l,
            "lockstep_vs_simulate": l / s.max(1e-9),
            "each": self.runs,
            "commands": ["maglev-plant simulate CASE --no-timeseries --quiet", "maglev-plant run --pace lockstep CASE --no-timeseries --quiet"],
        })
    }
}
