//! `maglev-plant campaign FILE.toml`: a controller's timing tests as a suite a CI runs — each
//! case a `run`, `simulate` or `margins` of this build, run in order as a child process, its
//! outputs kept, its expectations judged from them, the results as JUnit XML, Markdown and JSON,
//! and the exit status non-zero when a case fails (docs/CAMPAIGNS.md).
//!
//! - [`spec`]: the file, checked whole before anything runs;
//! - [`judge`]: one case's outputs against its expectations;
//! - [`results`]: campaign.json, campaign.md, junit.xml.
//!
//! Cases are the tasks of a job list, so `--shard I/N` and `maglev-plant merge` spread them over
//! machines as they do the studies.

pub mod judge;
pub mod results;
pub mod spec;

use crate::ending::{Ending, Interrupted};
use crate::output::RunDir;
use crate::process::{Child, STOP_GRACE};
use crate::shard::{self, Shard, ShardFile};
use anyhow::{Context, Result};
use results::{CaseResult, Outcome};
use spec::{Campaign, Case, Controller};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What the command was asked to do.
#[derive(Debug, Clone)]
pub struct CampaignConfig {
    pub file: PathBuf,
    pub out: PathBuf,
    pub junit: Option<PathBuf>,
    pub shard: Option<Shard>,
    pub overwrite: bool,
    pub progress: bool,
}

/// The name a case's files carry: its index and its name, reduced to a file name.
pub fn case_dir(index: usize, name: &str) -> String {
    let mut slug = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            slug.push(c.to_ascii_lowercase());
        } else if !slug.ends_with('-') {
            slug.push('-');
        }
    }
    let slug: String = slug.trim_matches('-').chars().take(60).collect();
    let slug = slug.trim_end_matches('-');
    format!(
        "{:02}-{}",
        index + 1,
        if slug.is_empty() { "case" } else { slug }
    )
}

/// The whole command. A stop signal ends the case under way (it gets the signal and writes what
/// it has), the cases not run are reported as skipped, and the command ends 130.
pub fn run(cfg: &CampaignConfig) -> Result<Ending> {
    let campaign = spec::load(&cfg.file)?;
    let dir = RunDir::create(&cfg.out, cfg.overwrite, "campaign")?;
    let out = std::path::absolute(dir.partial())?;
    let exe = std::env::current_exe().context("cannot find this maglev-plant binary")?;
    let mine: Vec<usize> = (0..campaign.cases.len())
        .filter(|i| cfg.shard.is_none_or(|s| s.takes(*i)))
        .collect();
    let started = Instant::now();
    let mut results: Vec<(usize, CaseResult)> = Vec::new();
    for (n, &i) in mine.iter().enumerate() {
        let case = &campaign.cases[i];
        let r = if Interrupted::check().is_err() {
            CaseResult::skipped(i, case, "the campaign was interrupted before this case ran")
        } else {
            if cfg.progress {
                eprint!(
                    "campaign: [{}/{}] {} … ",
                    n + 1,
                    mine.len(),
                    maglev_shared::units::quote(&case.name)
                );
            }
            let r = run_case(&exe, &campaign, i, &out)?;
            if cfg.progress {
                eprintln!("{} ({:.1} s)", r.outcome.word(), r.duration_s);
                for m in r.messages() {
                    eprintln!("    {m}");
                }
            }
            r
        };
        results.push((i, r));
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let interrupted = Interrupted::check().is_err();
    let failed = results.iter().any(|(_, r)| !r.outcome.passed());
    let slice: Vec<CaseResult> = results.iter().map(|(_, r)| r.clone()).collect();
    match cfg.shard {
        Some(s) => {
            let file = ShardFile {
                command: "campaign".into(),
                version: env!("CARGO_PKG_VERSION").into(),
                plan: campaign.clone(),
                fingerprint: shard::fingerprint(&campaign.cases),
                shard: [s.index, s.count],
                tasks: campaign.cases.len(),
                results,
            };
            dir.write_json(&s.file_name(), &file)?;
            results::write(&dir, &campaign.name, &slice, elapsed_s, false)?;
        }
        None => results::write(&dir, &campaign.name, &slice, elapsed_s, true)?,
    }
    let at = dir.commit()?;
    if let Some(junit) = &cfg.junit {
        copy_junit(&at, junit)?;
    }
    let summary = results::Counts::of(&slice);
    eprintln!(
        "campaign: {} of {} cases passed, {} failed, {} errors, {} skipped ({:.1} s); results in {}",
        summary.passed,
        summary.tests,
        summary.failures,
        summary.errors,
        summary.skipped,
        elapsed_s,
        at.display()
    );
    Ok(if interrupted {
        Ending::Interrupted
    } else if failed {
        Ending::CasesFailed
    } else {
        Ending::Ok
    })
}

fn copy_junit(at: &Path, to: &Path) -> Result<()> {
    if let Some(parent) = to.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    std::fs::copy(at.join(results::JUNIT), to)
        .with_context(|| format!("cannot write {}", to.display()))?;
    Ok(())
}

/// The command line of case `i` (its outputs in `out/cases/NN-name`), and the controller
/// wrapper it needs, if any.
fn command_line(campaign: &Campaign, i: usize, out: &Path) -> Result<Vec<String>> {
    let case = &campaign.cases[i];
    let name = case_dir(i, &case.name);
    let mut args = case.args.clone();
    match (&case.controller, case.kind) {
        (_, spec::Kind::Simulate) | (Controller::Builtin, _) => {}
        (Controller::Command(words), _) => {
            let wrapper = out.join("controllers").join(format!("{name}.sh"));
            write_wrapper(&wrapper, words, &campaign.base)?;
            args.push("--controller-bin".into());
            args.push(wrapper.display().to_string());
        }
        (Controller::RunId(id), _) => {
            args.extend(["--controller".into(), "external".into()]);
            args.extend(["--run-id".into(), id.clone()]);
        }
    }
    args.push("--out".into());
    args.push(out.join("cases").join(&name).display().to_string());
    Ok(args)
}

/// A shell script the plant starts as its controller: the command, from the campaign's
/// directory, with the plant's arguments (`--run-id ID …`) after it.
fn write_wrapper(path: &Path, words: &[String], base: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let quote = |s: &str| format!("'{}'", s.replace('\'', r"'\''"));
    let line: Vec<String> = words.iter().map(|w| quote(w)).collect();
    let text = format!(
        "#!/bin/sh\n# The controller under test of a maglev-plant campaign case.\ncd {} || exit 1\nexec {} \"$@\"\n",
        quote(&base.display().to_string()),
        line.join(" ")
    );
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))?;
    Ok(())
}

/// Runs case `i` as a child `maglev-plant`, its output and errors into files beside its
/// directory, and judges it.
fn run_case(exe: &Path, campaign: &Campaign, i: usize, out: &Path) -> Result<CaseResult> {
    let case: &Case = &campaign.cases[i];
    let name = case_dir(i, &case.name);
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let args = command_line(campaign, i, out)?;
    let log = |ext: &str| -> Result<File> {
        let p = logs.join(format!("{name}.{ext}"));
        File::create(&p).with_context(|| format!("cannot create {}", p.display()))
    };
    let mut cmd = std::process::Command::new(exe);
    cmd.args(&args)
        .current_dir(&campaign.base)
        .stdin(std::process::Stdio::null())
        .stdout(log("stdout")?)
        .stderr(log("stderr")?);
    let started = Instant::now();
    let status = Child::spawn(&mut cmd, &format!("case {}", case.name))
        .and_then(|mut c| c.wait_or_stop(Duration::from_secs_f64(case.timeout_s), STOP_GRACE));
    let duration_s = started.elapsed().as_secs_f64();
    let stderr_tail = tail(&logs.join(format!("{name}.stderr")));
    let mut r = CaseResult::new(i, case, &name, duration_s);
    r.stderr_tail = stderr_tail;
    match status {
        Ok(s) => {
            r.exit_status = s.code();
            let dir = out.join("cases").join(&name);
            r.outcome = judge::judge(case, s.code(), &dir, &mut r.checks);
        }
        Err(e) => r.outcome = Outcome::Error(format!("{e}")),
    }
    Ok(r)
}

/// The last lines of a log, for the report of a case that failed.
fn tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(20)..].join("\n")
}

/// `maglev-plant merge` of campaign shards: the results of every case, in the campaign's order,
/// written as one unsharded campaign writes them (each case's directory named in its shard's).
pub fn merge(dirs: &[PathBuf], out: &Path, overwrite: bool) -> Result<Ending> {
    let (campaign, mut cases): (Campaign, Vec<CaseResult>) = shard::gather("campaign", dirs)?;
    let dir = RunDir::create(out, overwrite, "merge")?;
    // Each case's files stay in its shard's directory: named from there.
    for c in &mut cases {
        if let Some(d) = dirs.iter().find(|d| d.join(&c.logs).exists()) {
            c.dir = d.join(&c.dir).display().to_string();
            c.logs = d.join(&c.logs).display().to_string();
        }
    }
    let elapsed_s = cases.iter().map(|c| c.duration_s).sum();
    results::write(&dir, &campaign.name, &cases, elapsed_s, true)?;
    dir.commit()?;
    Ok(if cases.iter().all(|c| c.outcome.passed()) {
        Ending::Ok
    } else {
        Ending::CasesFailed
    })
}
