//! One case's outputs against its expectations: each expectation a check with the figure it
//! found, read from the files the command wrote (summary.json, report.json, margins.json) —
//! never from what it printed.

use super::results::{Check, Outcome};
use super::spec::{Case, Expectation, Kind};
use serde_json::Value;
use std::path::Path;

/// The outcome of a case that exited with `code` and wrote `dir`; each check into `checks`.
pub fn judge(case: &Case, code: Option<i32>, dir: &Path, checks: &mut Vec<Check>) -> Outcome {
    let mut files = Files::new(dir);
    for x in &case.expect {
        checks.push(check(x, case, code, &mut files));
    }
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| !c.passed)
        .map(|c| c.message.clone())
        .collect();
    // A check that found no figure to judge (a file not written, a key absent) is the run's
    // fault, not the expectation's: an error, as JUnit tells them apart.
    if failed.is_empty() {
        Outcome::Passed
    } else if checks.iter().any(|c| !c.passed && c.actual.is_null()) {
        Outcome::Error(failed.join("; "))
    } else {
        Outcome::Failed(failed)
    }
}

/// The case's output files, each read once.
struct Files<'a> {
    dir: &'a Path,
    read: Vec<(&'static str, Result<Value, String>)>,
}

impl<'a> Files<'a> {
    fn new(dir: &'a Path) -> Self {
        Self {
            dir,
            read: Vec::new(),
        }
    }

    fn get(&mut self, name: &'static str) -> Result<&Value, String> {
        if !self.read.iter().any(|(n, _)| *n == name) {
            let path = self.dir.join(name);
            let v = std::fs::read_to_string(&path)
                .map_err(|e| format!("{} not written ({e})", path.display()))
                .and_then(|t| {
                    serde_json::from_str(&t)
                        .map_err(|e| format!("{} is not JSON ({e})", path.display()))
                });
            self.read.push((name, v));
        }
        let (_, v) = self.read.iter().find(|(n, _)| *n == name).expect("read");
        v.as_ref().map_err(Clone::clone)
    }

    /// A figure at `path` (dot-separated) of file `name`.
    fn figure(&mut self, name: &'static str, path: &str) -> Result<Value, String> {
        let v = self.get(name)?;
        let found = path.split('.').try_fold(v, |v, k| v.get(k));
        found
            .cloned()
            .ok_or_else(|| format!("{name} has no {path}"))
    }
}

fn check(x: &Expectation, case: &Case, code: Option<i32>, files: &mut Files) -> Check {
    let (key, expected) = describe(x);
    let found = measure(x, case, code, files);
    let (passed, actual, message) = match found {
        Ok((passed, actual, said)) => {
            let message = if passed {
                format!("{key}: {said}")
            } else {
                format!("{key}: expected {expected}, got {said}")
            };
            (passed, actual, message)
        }
        Err(why) => (
            false,
            Value::Null,
            format!("{key}: expected {expected}, but {why}"),
        ),
    };
    Check {
        key,
        expected,
        actual,
        passed,
        message,
    }
}

/// The key and the expected value, as the file says them.
fn describe(x: &Expectation) -> (String, String) {
    match x {
        Expectation::Flies(b) => ("flies".into(), b.to_string()),
        Expectation::Exit(c) => ("exit".into(), c.to_string()),
        Expectation::Verdict(v) => ("verdict".into(), format!("\"{v}\"")),
        Expectation::GapBandMm(mm) => ("gap_band_mm".into(), format!("within h_z0 ± {mm} mm")),
        Expectation::GapMinMm(mm) => ("gap_min_mm".into(), format!("≥ {mm} mm")),
        Expectation::AVMax(a) => ("a_v_max".into(), format!("≤ {a} m/s²")),
        Expectation::ALMax(a) => ("a_l_max".into(), format!("≤ {a} m/s²")),
        Expectation::DeadlineMissesMax(n) => ("deadline_misses_max".into(), format!("≤ {n}")),
        Expectation::MarginMin(d, x) => (
            format!("margin_{}_min", d.key()),
            format!("≥ {}", d.show(*x)),
        ),
    }
}

fn num(v: &Value) -> Result<f64, String> {
    v.as_f64()
        .ok_or_else(|| "the figure is not a number".to_string())
}

/// Whether the expectation holds, the figure found (JSON) and how to say it.
fn measure(
    x: &Expectation,
    case: &Case,
    code: Option<i32>,
    files: &mut Files,
) -> Result<(bool, Value, String), String> {
    const SUMMARY: &str = "summary.json";
    const REPORT: &str = "report.json";
    let mm = |m: f64| format!("{:.3} mm", m * 1e3);
    Ok(match x {
        Expectation::Exit(want) => match code {
            Some(c) => (c == *want, c.into(), format!("exit status {c}")),
            None => return Err("it was ended by a signal".into()),
        },
        Expectation::Flies(want) => {
            let v = files.figure(SUMMARY, "vehicle")?;
            let at = |k: &str| v.get(k).and_then(Value::as_f64);
            let (flew, said) = if let Some(t) = at("non_finite_at_s") {
                (false, format!("the state stopped being finite at {t} s"))
            } else if let Some(t) = at("left_rail_at_s") {
                (false, format!("a magnet left the rail at {t} s"))
            } else if let Some(t) = at("first_contact_s") {
                (false, format!("the car touched at {t} s"))
            } else if v.get("contact").and_then(Value::as_bool) == Some(true) {
                (false, "the car touched".to_string())
            } else if let Some(t) = at("unsurvivable_at_s") {
                (false, format!("an acceleration above 10 g at {t} s"))
            } else {
                (true, "the car flew".to_string())
            };
            (flew == *want, flew.into(), said)
        }
        Expectation::Verdict(want) => {
            let v = files.figure(REPORT, "verdict")?;
            let got = v.as_str().unwrap_or_default().to_string();
            (got == *want, v, format!("\"{got}\""))
        }
        Expectation::GapBandMm(band) => {
            let lo = num(&files.figure(SUMMARY, "vehicle.gap_z_min")?)?;
            let hi = num(&files.figure(SUMMARY, "vehicle.gap_z_max")?)?;
            let contact = files.figure(SUMMARY, "vehicle.contact")?.as_bool() == Some(true);
            let b = band * 1e-3;
            let ok = !contact && lo >= case.gap0_m - b && hi <= case.gap0_m + b;
            (
                ok,
                serde_json::json!([lo, hi]),
                format!(
                    "gap {}–{} against {}–{}{}",
                    mm(lo),
                    mm(hi),
                    mm(case.gap0_m - b),
                    mm(case.gap0_m + b),
                    if contact { ", contact" } else { "" }
                ),
            )
        }
        Expectation::GapMinMm(min) => {
            let lo = num(&files.figure(SUMMARY, "vehicle.gap_z_min")?)?;
            (
                lo >= min * 1e-3,
                lo.into(),
                format!("smallest gap {}", mm(lo)),
            )
        }
        Expectation::AVMax(max) | Expectation::ALMax(max) => {
            let key = match x {
                Expectation::AVMax(_) => "vehicle.a_v_max",
                _ => "vehicle.a_l_max",
            };
            let a = num(&files.figure(SUMMARY, key)?)?;
            (a <= *max, a.into(), format!("{a:.4} m/s²"))
        }
        Expectation::DeadlineMissesMax(max) => {
            let n = files
                .figure(REPORT, "loop.deadline_misses")?
                .as_u64()
                .ok_or("loop.deadline_misses is not a count")?;
            (n <= *max, n.into(), format!("{n} deadline misses"))
        }
        Expectation::MarginMin(d, min) => {
            debug_assert_eq!(case.kind, Kind::Margins);
            let m = files.figure("margins.json", &format!("margins.{}", d.key()))?;
            // The margin found; if nothing failed, the largest value tried survived: at least that.
            let (value, said) = match m.get("virtual").and_then(Value::as_f64) {
                Some(v) => (v, format!("margin {}", d.show(v))),
                None => {
                    let s = m
                        .get("virtual_survived")
                        .and_then(Value::as_f64)
                        .ok_or("margins.json has neither virtual nor virtual_survived")?;
                    (s, format!("no failure up to {}", d.show(s)))
                }
            };
            (value >= *min, value.into(), said)
        }
    })
}
