//! Runs of `maglev-plant run` as child processes: the real-time confirmations of a margin (and,
//! for a controller outside this binary, every probe of the search, in lockstep). Each run is a
//! real plant and controller over iceoryx2; its directory is kept for inspection.

use super::search::{Band, Probe};
use crate::ending::Ending;
use crate::process::Child;
use anyhow::{bail, Context, Result};
use maglev_shared::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Who answers the plant in the child runs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Controller {
    /// `maglev-controller`, spawned by each run (the search runs in this process).
    Builtin,
    /// The same, reached over UDP on loopback in the real-time runs (`--transport udp`).
    BuiltinUdp,
    /// A program of the user's, spawned by each run with `--run-id ID` like `maglev-controller`.
    Bin(PathBuf),
    /// A controller the user starts, attaching to run id `run_id` (once per run: in a loop).
    External { run_id: String },
}

/// How a run is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    Realtime,
    Lockstep,
}

/// What a child run did: the car's verdict, and how often the machine itself made the plant
/// fall a whole period behind (`loop.overruns`; 0 in lockstep).
pub struct Ran {
    pub probe: Probe,
    pub overruns: u64,
}

/// Runs `scenario` as `maglev-plant run` in `dir` and reads what the car did.
pub fn run(
    scenario: &Scenario,
    pace: Pace,
    controller: &Controller,
    band: &Band,
    value: f64,
    dir: &Path,
) -> Result<Ran> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let input = dir.join("scenario-in.toml");
    std::fs::write(&input, scenario.to_toml_string())
        .with_context(|| format!("cannot write {}", input.display()))?;
    let out = dir.join("run");
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("run")
        .arg("--scenario")
        .arg(&input)
        .args([
            "--on-loss",
            "hold",
            "--allow-unstable",
            // The car touching is what is measured, not a failure of the run.
            "--allow-contact",
            "--overwrite",
            "--quiet",
            "--no-timeseries",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    if pace == Pace::Lockstep {
        cmd.args(["--pace", "lockstep"]);
    }
    match controller {
        Controller::Builtin => {}
        Controller::BuiltinUdp => {
            cmd.args(["--transport", "udp"]);
        }
        Controller::Bin(b) => {
            cmd.arg("--controller-bin").arg(b);
        }
        Controller::External { run_id } => {
            cmd.args(["--controller", "external", "--run-id", run_id]);
            cmd.args(["--connect-timeout-s", "120"]);
        }
    }
    let simulated = scenario.duration_s.unwrap_or(60.0);
    let limit = Duration::from_secs_f64(3.0 * simulated + 180.0);
    let o = Child::spawn(&mut cmd, "maglev-plant run")?.wait_with_output(limit)?;
    // Its verdict is data: every ending of a crossing wrote its report (the car's extremes are
    // what is judged, and a car lost to the numbers, off its rail or past 10 g failed whatever
    // they say); only an error or an interruption is a failure of the confirmation.
    let verdict = o.status.code();
    if verdict == Some(i32::from(Ending::Interrupted.code())) {
        crate::ending::Interrupted::check()?;
        bail!("the run in {} was interrupted from outside", out.display());
    }
    let ending = Ending::run_verdicts().find(|e| verdict == Some(i32::from(e.code())));
    let Some(ending) = ending else {
        bail!(
            "the run in {} failed ({}): {}",
            out.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    };
    let path = out.join("report.json");
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?,
    )
    .with_context(|| format!("{} is not JSON", path.display()))?;
    let v = &report["vehicle"];
    let num = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let (lo, hi) = (num("gap_z_min"), num("gap_z_max"));
    let contact = v["contact"].as_bool().unwrap_or(true);
    let lost = matches!(
        ending,
        Ending::NonFinite | Ending::LeftRail | Ending::Unsurvivable
    );
    let survived = band.within(lo, hi, contact) && lo.is_finite() && !lost;
    Ok(Ran {
        probe: Probe {
            value,
            survived,
            gap_min_m: lo,
            gap_max_m: hi,
            contact,
            failed_at_s: (!survived)
                .then(|| {
                    [
                        "first_contact_s",
                        "non_finite_at_s",
                        "left_rail_at_s",
                        "unsurvivable_at_s",
                    ]
                    .iter()
                    .filter_map(|k| v[*k].as_f64())
                    .reduce(f64::min)
                })
                .flatten(),
        },
        overruns: report["loop"]["overruns"].as_u64().unwrap_or(0),
    })
}

/// One real-time confirmation: the value, the factor of the margin it is, and what happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confirmation {
    pub factor: f64,
    pub probe: Probe,
    /// The run's directory (relative to the margins' output).
    pub dir: String,
    /// Periods the plant fell behind its schedule: the machine's doing, not the controller's.
    #[serde(default)]
    pub overruns: u64,
    /// Earlier attempts at a run that must survive, which failed while the machine stalled the
    /// plant (overruns): kept, and run again (at most [`MAX_ATTEMPTS`] in all).
    #[serde(default)]
    pub discarded: Vec<Confirmation>,
}

/// Attempts at a must-survive confirmation that the machine disturbed.
pub const MAX_ATTEMPTS: usize = 3;

/// The directory of a child run.
pub fn dir_of(out: &Path, kind: &str, key: &str, tag: &str) -> PathBuf {
    out.join(kind).join(format!("{key}-{tag}"))
}
