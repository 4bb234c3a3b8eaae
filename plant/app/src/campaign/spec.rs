//! A campaign file (`maglev-plant campaign FILE.toml`, docs/CAMPAIGNS.md): its cases, their
//! controllers and expectations, every one checked before anything runs — an unknown key, a
//! missing expectation, arguments the command refuses, a controller that cannot start, two cases
//! of one name are refused with the case and the key named.

use crate::cli::{Cli, Command};
use crate::margins::dimension::Dimension;
use anyhow::{anyhow, bail, Context, Result};
use clap::Parser;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Who answers the plant in a case's `run` or `margins`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Controller {
    /// maglev-controller, spawned by the plant (in-process for `simulate` and the margins'
    /// search).
    Builtin,
    /// A program the plant starts for the case (`--controller-bin`), with the arguments given
    /// and then maglev-controller's (`--run-id ID …`).
    Command(Vec<String>),
    /// A controller started by someone else, attaching to this run id.
    RunId(String),
}

/// One figure a case's outputs must show.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "key", content = "expected", rename_all = "snake_case")]
pub enum Expectation {
    /// The car never touched nor left the rail (summary.json).
    Flies(bool),
    /// The command's exit status.
    Exit(i32),
    /// report.json → verdict (`run` only).
    Verdict(String),
    /// Every gap within h_z0 ± this (mm), no contact.
    GapBandMm(f64),
    /// The smallest gap at least this (mm).
    GapMinMm(f64),
    /// vehicle.a_v_max at most this (m/s²).
    AVMax(f64),
    /// vehicle.a_l_max at most this (m/s²).
    ALMax(f64),
    /// report.json → loop.deadline_misses at most this (`run` only).
    DeadlineMissesMax(u64),
    /// margins.json: the margin in this dimension at least this (in the dimension's unit).
    MarginMin(Dimension, f64),
}

/// What a case runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Run,
    Simulate,
    Margins,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Run => "run",
            Self::Simulate => "simulate",
            Self::Margins => "margins",
        }
    }
}

/// A case as checked: everything a run of it needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub name: String,
    /// The command line after `maglev-plant`, as written.
    pub args: Vec<String>,
    pub kind: Kind,
    pub controller: Controller,
    pub expect: Vec<Expectation>,
    /// The case is stopped (and is an error) after this long.
    pub timeout_s: f64,
    /// The scenario's nominal gap h_z0 (m), what `gap_band_mm` is measured from.
    pub gap0_m: f64,
    /// The margins' dimensions the case measures.
    pub dimensions: Vec<Dimension>,
}

/// A campaign as checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    pub name: String,
    /// The directory the cases run in (the campaign file's): relative paths in `args` and in a
    /// controller command are from there.
    pub base: PathBuf,
    pub cases: Vec<Case>,
}

/// The longest a case runs unless its file says otherwise (s).
pub const DEFAULT_TIMEOUT_S: f64 = 3600.0;

pub const TOP_KEYS: [&str; 4] = ["name", "controller", "timeout_s", "case"];
pub const CASE_KEYS: [&str; 5] = ["name", "args", "expect", "controller", "timeout_s"];
pub const EXPECT_KEYS: [&str; 8] = [
    "flies",
    "exit",
    "verdict",
    "gap_band_mm",
    "gap_min_mm",
    "a_v_max",
    "a_l_max",
    "deadline_misses_max",
];

/// Reads and checks a campaign file: every case's arguments parsed by this build's own command
/// line and its scenario resolved, before anything runs.
pub fn load(path: &Path) -> Result<Campaign> {
    let text = crate::inputs::read_text(path)?;
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("{} is not a TOML file", path.display()))?;
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    let base = std::path::absolute(parent.unwrap_or(Path::new(".")))
        .context("cannot resolve the campaign file's directory")?;
    parse(&table, &base, &path.display().to_string())
}

/// Checks a campaign's table (`file` names it in messages).
pub fn parse(table: &toml::Table, base: &Path, file: &str) -> Result<Campaign> {
    unknown_keys(table, &TOP_KEYS, &format!("{file}: key"))?;
    let name = match table.get("name") {
        None => Path::new(file)
            .file_stem()
            .map_or("campaign".into(), |s| s.to_string_lossy().into_owned()),
        Some(v) => string(v).ok_or_else(|| anyhow!("{file}: `name` must be a string"))?,
    };
    let controller = match table.get("controller") {
        None => Controller::Builtin,
        Some(v) => controller(v, base).with_context(|| format!("{file}: `controller`"))?,
    };
    let timeout_s = match table.get("timeout_s") {
        None => DEFAULT_TIMEOUT_S,
        Some(v) => timeout(v).with_context(|| format!("{file}: `timeout_s`"))?,
    };
    let cases = match table.get("case") {
        Some(toml::Value::Array(a)) if !a.is_empty() => a,
        Some(_) => bail!("{file}: `case` must be an array of tables: [[case]]"),
        None => bail!("{file}: no case: add at least one [[case]] with name, args and expect"),
    };
    let mut out: Vec<Case> = Vec::new();
    for (i, v) in cases.iter().enumerate() {
        let t = v
            .as_table()
            .ok_or_else(|| anyhow!("{file}: case {} is not a table", i + 1))?;
        let label = match t.get("name").and_then(string) {
            Some(n) => format!(
                "{file}: case {} ({})",
                i + 1,
                maglev_shared::units::quote(&n)
            ),
            None => format!("{file}: case {}", i + 1),
        };
        let case = parse_case(t, &controller, timeout_s, base).with_context(|| label.clone())?;
        if let Some(j) = out.iter().position(|c| c.name == case.name) {
            bail!(
                "{label}: the name is case {}'s too: every case needs a name of its own",
                j + 1
            );
        }
        out.push(case);
    }
    Ok(Campaign {
        name,
        base: base.to_path_buf(),
        cases: out,
    })
}

fn string(v: &toml::Value) -> Option<String> {
    v.as_str().map(str::to_string)
}

fn unknown_keys(t: &toml::Table, known: &[&str], what: &str) -> Result<()> {
    match t.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => bail!(
            "{what} {} is unknown (known: {})",
            maglev_shared::units::quote(k),
            known.join(", ")
        ),
        None => Ok(()),
    }
}

fn timeout(v: &toml::Value) -> Result<f64> {
    match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
        Some(s) if s.is_finite() && s > 0.0 && s <= 86_400.0 => Ok(s),
        _ => bail!("must be a number of seconds in (0, 86400]"),
    }
}

fn controller(v: &toml::Value, base: &Path) -> Result<Controller> {
    match v {
        toml::Value::String(s) if s == "builtin" => Ok(Controller::Builtin),
        toml::Value::Table(t) => {
            unknown_keys(t, &["command", "run_id"], "key")?;
            match (t.get("command"), t.get("run_id")) {
                (Some(c), None) => {
                    let words: Vec<String> = c
                        .as_array()
                        .map(|a| a.iter().filter_map(string).collect())
                        .filter(|w: &Vec<String>| !w.is_empty())
                        .ok_or_else(|| {
                            anyhow!("`command` must be a non-empty array of strings: [\"python3\", \"controller.py\"]")
                        })?;
                    if words.len() != c.as_array().map_or(0, Vec::len) {
                        bail!("`command` must hold strings only");
                    }
                    executable(&words[0], base)?;
                    Ok(Controller::Command(words))
                }
                (None, Some(id)) => {
                    let id = string(id).ok_or_else(|| anyhow!("`run_id` must be a string"))?;
                    maglev_shared::contract::RunId::new(&id)?;
                    Ok(Controller::RunId(id))
                }
                _ => bail!("give one of `command` or `run_id`"),
            }
        }
        _ => bail!(
            "must be \"builtin\", {{ command = [\"PROGRAM\", \"ARG\", …] }} or {{ run_id = \"ID\" }}"
        ),
    }
}

/// The program a controller command starts must exist and be executable: found from `base`
/// when it names a path, on PATH otherwise.
fn executable(program: &str, base: &Path) -> Result<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let runnable = |p: &Path| {
        p.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    let found = if program.contains('/') {
        Some(base.join(program)).filter(|p| runnable(p))
    } else {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(program))
                .find(|p| runnable(p))
        })
    };
    found.ok_or_else(|| {
        anyhow!(
            "the controller command cannot start: {} is {}",
            maglev_shared::units::quote(program),
            if program.contains('/') {
                format!("not an executable file (from {})", base.display())
            } else {
                "not an executable on PATH".to_string()
            }
        )
    })
}

fn parse_case(
    t: &toml::Table,
    controller_default: &Controller,
    timeout_default: f64,
    base: &Path,
) -> Result<Case> {
    unknown_keys(t, &CASE_KEYS, "key")?;
    let name = match t.get("name") {
        Some(v) => string(v)
            .filter(|n| !n.trim().is_empty())
            .ok_or_else(|| anyhow!("`name` must be a non-empty string"))?,
        None => bail!("`name` is missing"),
    };
    let args: Vec<String> = match t.get("args").and_then(|v| v.as_array()) {
        Some(a) => a
            .iter()
            .map(|v| string(v).ok_or_else(|| anyhow!("`args` must hold strings only")))
            .collect::<Result<_>>()?,
        None => bail!("`args` is missing: the command line after maglev-plant, e.g. [\"run\", \"--duration\", \"2\"]"),
    };
    let controller = match t.get("controller") {
        Some(v) => controller(v, base).context("`controller`")?,
        None => controller_default.clone(),
    };
    let timeout_s = match t.get("timeout_s") {
        Some(v) => timeout(v).context("`timeout_s`")?,
        None => timeout_default,
    };
    let checked = check_args(&args, &controller, t.get("controller").is_some(), base)?;
    let expect = match t.get("expect") {
        Some(toml::Value::Table(e)) if !e.is_empty() => expectations(e, checked.kind, &checked)?,
        Some(toml::Value::Table(_)) => bail!(
            "`expect` is empty: say what the case must show, e.g. expect = {{ flies = true }}"
        ),
        Some(_) => bail!("`expect` must be a table, e.g. expect = {{ flies = true }}"),
        None => bail!(
            "`expect` is missing: say what the case must show, e.g. expect = {{ flies = true }}"
        ),
    };
    Ok(Case {
        name,
        args,
        kind: checked.kind,
        controller: checked.controller,
        expect,
        timeout_s,
        gap0_m: checked.gap0_m,
        dimensions: checked.dimensions,
    })
}

/// What the arguments of a case turn out to be.
struct Checked {
    kind: Kind,
    controller: Controller,
    gap0_m: f64,
    dimensions: Vec<Dimension>,
}

/// Flags a campaign sets itself.
const OWN_FLAGS: [&str; 2] = ["--out", "--overwrite"];
/// Flags that name a controller: not beside a campaign's own controller.
const CONTROLLER_FLAGS: [&str; 3] = ["--controller", "--controller-bin", "--run-id"];

fn flag_given(args: &[String], flag: &str) -> bool {
    args.iter()
        .any(|a| a == flag || a.starts_with(&format!("{flag}=")))
}

/// Parses the arguments with this build's command line (as `maglev-plant` itself would, with an
/// `--out` of the campaign's) and resolves the scenario, so that a case the command would refuse
/// is refused before anything runs.
fn check_args(
    args: &[String],
    controller: &Controller,
    controller_on_case: bool,
    base: &Path,
) -> Result<Checked> {
    if let Some(f) = OWN_FLAGS.iter().find(|f| flag_given(args, f)) {
        bail!("`args` gives {f}: the campaign puts every case's outputs under its own --out");
    }
    let given = CONTROLLER_FLAGS.iter().find(|f| flag_given(args, f));
    if let (Some(f), false) = (given, *controller == Controller::Builtin) {
        bail!("`args` gives {f} and the case has a `controller` too: name the controller once");
    }
    let line = std::iter::once("maglev-plant".to_string())
        .chain(args.iter().cloned())
        .chain(["--out".into(), "/nonexistent/campaign-check".into()]);
    let cli = Cli::try_parse_from(line).map_err(|e| {
        let text = e.render().to_string();
        let first = text
            .lines()
            .next()
            .unwrap_or("")
            .trim_start_matches("error: ");
        anyhow!("`args`: maglev-plant refuses them: {first}")
    })?;
    // Relative paths (a scenario, a record) are the campaign directory's.
    let here = std::env::current_dir()?;
    std::env::set_current_dir(base).with_context(|| format!("cannot enter {}", base.display()))?;
    let resolved = resolve(cli, controller, controller_on_case);
    std::env::set_current_dir(here)?;
    resolved.context("`args`: maglev-plant refuses them")
}

fn resolve(cli: Cli, controller: &Controller, controller_on_case: bool) -> Result<Checked> {
    let (kind, scenario, unstable_allowed, dimensions) = match cli.command {
        Command::Run(a) => (
            Kind::Run,
            a.scenario.resolve()?,
            a.allow_unstable,
            Vec::new(),
        ),
        Command::Simulate(a) => (
            Kind::Simulate,
            a.scenario.resolve()?,
            a.allow_unstable,
            Vec::new(),
        ),
        Command::Margins(a) => (
            Kind::Margins,
            a.scenario.resolve()?,
            true,
            a.dimensions.unwrap_or_else(|| Dimension::ALL.to_vec()),
        ),
        _ => bail!("a case runs `run`, `simulate` or `margins`"),
    };
    let model = if unstable_allowed {
        crate::inputs::model_unchecked(&scenario)?
    } else {
        crate::inputs::model(&scenario)?
    };
    let controller = match (kind, controller) {
        (Kind::Simulate, Controller::Builtin) => Controller::Builtin,
        // The campaign's controller is for the cases that talk to one; `simulate` closes the
        // loop in-process with the built-in law.
        (Kind::Simulate, _) if !controller_on_case => Controller::Builtin,
        (Kind::Simulate, _) => bail!(
            "`controller`: simulate runs the built-in law in-process; use `run` (or `run --pace lockstep`) to test another controller"
        ),
        (_, c) => c.clone(),
    };
    Ok(Checked {
        kind,
        controller,
        gap0_m: model.vehicle.gap_z0_m,
        dimensions,
    })
}

fn expectations(e: &toml::Table, kind: Kind, checked: &Checked) -> Result<Vec<Expectation>> {
    let mut out = Vec::new();
    for (key, v) in e {
        let num = || {
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite())
                .ok_or_else(|| anyhow!("`expect.{key}` must be a finite number"))
        };
        let only = |kinds: &[Kind]| -> Result<()> {
            if kinds.contains(&kind) {
                Ok(())
            } else {
                let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
                bail!(
                    "`expect.{key}` applies to {} cases, and this one is `{}`",
                    names.join(" and "),
                    kind.name()
                )
            }
        };
        let crossing = [Kind::Run, Kind::Simulate];
        let x = match key.as_str() {
            "flies" => {
                only(&crossing)?;
                Expectation::Flies(
                    v.as_bool()
                        .ok_or_else(|| anyhow!("`expect.flies` must be true or false"))?,
                )
            }
            "exit" => Expectation::Exit(
                v.as_integer()
                    .filter(|c| (0..=255).contains(c))
                    .ok_or_else(|| anyhow!("`expect.exit` must be an exit status, 0–255"))?
                    as i32,
            ),
            "verdict" => {
                only(&[Kind::Run])?;
                let names: Vec<&str> = crate::ending::Ending::run_verdicts().map(|e| e.name()).collect();
                let s = string(v)
                    .filter(|s| names.contains(&s.as_str()))
                    .ok_or_else(|| anyhow!("`expect.verdict` must be one of {}", names.join(", ")))?;
                Expectation::Verdict(s)
            }
            "gap_band_mm" => {
                only(&crossing)?;
                Expectation::GapBandMm(positive(key, num()?)?)
            }
            "gap_min_mm" => {
                only(&crossing)?;
                Expectation::GapMinMm(num()?)
            }
            "a_v_max" => {
                only(&crossing)?;
                Expectation::AVMax(positive(key, num()?)?)
            }
            "a_l_max" => {
                only(&crossing)?;
                Expectation::ALMax(positive(key, num()?)?)
            }
            "deadline_misses_max" => {
                only(&[Kind::Run])?;
                Expectation::DeadlineMissesMax(
                    v.as_integer()
                        .filter(|n| *n >= 0)
                        .ok_or_else(|| anyhow!("`expect.{key}` must be a count, ≥ 0"))?
                        as u64,
                )
            }
            k => match k
                .strip_prefix("margin_")
                .and_then(|d| d.strip_suffix("_min"))
                .map(Dimension::parse)
            {
                Some(Ok(d)) => {
                    only(&[Kind::Margins])?;
                    if !checked.dimensions.contains(&d) {
                        bail!(
                            "`expect.{key}`: the case's --dimensions do not measure {}",
                            d.key()
                        );
                    }
                    Expectation::MarginMin(d, num()?)
                }
                _ => bail!(
                    "`expect.{k}` is unknown (known: {}, margin_<dimension>_min with a dimension of {})",
                    EXPECT_KEYS.join(", "),
                    Dimension::ALL.map(|d| d.key()).join(", ")
                ),
            },
        };
        out.push(x);
    }
    Ok(out)
}

fn positive(key: &str, x: f64) -> Result<f64> {
    if x > 0.0 {
        Ok(x)
    } else {
        bail!("`expect.{key}` must be above 0")
    }
}
