//! A run's output directory, written as a transaction: the run writes into a fresh directory
//! beside `--out` (`.NAME.partial-PID`) and [`RunDir::commit`] renames it into place when the
//! run ends — completed, interrupted, landed or faulted, the report saying which. A run that
//! fails before it commits leaves nothing under `--out` (its partial directory is removed as it
//! drops, or by the next run if the process was killed), and never touches an earlier run.
//!
//! An `--out` holding another run is refused unless `--overwrite`, which replaces it whole; a
//! directory with anything else in it is refused always (it is not ours to replace).

use anyhow::{bail, Context, Result};
use maglev_shared::scenario::Scenario;
use serde::Serialize;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Written first into every run directory: what marks a directory as a run's.
const MARKER: &str = "scenario.toml";

pub struct RunDir {
    /// Where the run's files are written while it runs.
    dir: PathBuf,
    /// Where they end up.
    out: PathBuf,
    overwrite: bool,
    committed: bool,
}

/// What `--out` holds now.
enum Existing {
    Nothing,
    EmptyDir,
    Run,
    Other,
}

fn existing(out: &Path) -> Result<Existing> {
    if !out.exists() {
        return Ok(Existing::Nothing);
    }
    if !out.is_dir() {
        return Ok(Existing::Other);
    }
    let mut entries = fs::read_dir(out)
        .with_context(|| format!("cannot read {}", out.display()))?
        .flatten();
    if entries.next().is_none() {
        return Ok(Existing::EmptyDir);
    }
    Ok(if out.join(MARKER).is_file() {
        Existing::Run
    } else {
        Existing::Other
    })
}

/// The folder beside `out` and the `.NAME.<tag>-` that its own partial directories start with.
fn beside(out: &Path, tag: &str) -> Result<(PathBuf, String)> {
    let name = out
        .file_name()
        .with_context(|| format!("--out {} names no directory", out.display()))?
        .to_string_lossy()
        .into_owned();
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((parent, format!(".{name}.{tag}-")))
}

/// `.NAME.<tag>-PID` beside `out`: on the same file system, so the final rename is atomic.
fn sibling(out: &Path, tag: &str, pid: u32) -> Result<PathBuf> {
    let (parent, stem) = beside(out, tag)?;
    Ok(parent.join(format!("{stem}{pid}")))
}

/// Removes partial directories beside `out` left by runs whose process is gone (kill -9).
fn sweep_stale(out: &Path) {
    let Ok((parent, stem)) = beside(out, "partial") else {
        return;
    };
    let Ok(entries) = fs::read_dir(&parent) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix(&stem).and_then(|p| p.parse::<i32>().ok()) else {
            continue;
        };
        // SAFETY: signal 0 only asks whether the process exists.
        let alive = unsafe { libc::kill(pid, 0) } == 0
            || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
        if !alive {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

impl RunDir {
    /// Checks `out` and opens a fresh partial directory beside it. Nothing under `out` changes
    /// until [`Self::commit`].
    pub fn create(out: &Path, overwrite: bool) -> Result<Self> {
        match existing(out)? {
            Existing::Nothing | Existing::EmptyDir => {}
            Existing::Run if overwrite => {}
            Existing::Run => bail!(
                "{} holds another run's results: pick another --out, or pass --overwrite to replace it whole",
                out.display()
            ),
            Existing::Other => bail!(
                "{} exists and is not a run directory (no {MARKER}): pick another --out (it is not replaced, even with --overwrite)",
                out.display()
            ),
        }
        if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        sweep_stale(out);
        let dir = sibling(out, "partial", std::process::id())?;
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Self {
            dir,
            out: out.to_path_buf(),
            overwrite,
            committed: false,
        })
    }

    /// A file of the run, while it runs.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// The directory the run writes into while it runs.
    pub fn partial(&self) -> &Path {
        &self.dir
    }

    /// Where the run's files end up.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// The effective scenario, so the run can be repeated with `--scenario DIR/scenario.toml`.
    pub fn write_scenario(&self, s: &Scenario) -> Result<()> {
        self.write_file(MARKER, s.to_toml_string().as_bytes())
    }

    /// A buffered writer of a new file `name` in the run.
    pub fn writer(&self, name: &str) -> Result<BufWriter<File>> {
        let p = self.path(name);
        let f = File::create(&p).with_context(|| format!("cannot create {}", p.display()))?;
        Ok(BufWriter::new(f))
    }

    pub fn timeseries_writer(&self) -> Result<BufWriter<File>> {
        let p = self.path("timeseries.csv.partial");
        let f = File::create(&p).with_context(|| format!("cannot create {}", p.display()))?;
        // The writer thread formats its rows into it, one line at a time.
        Ok(BufWriter::with_capacity(64 << 10, f))
    }

    pub fn finish_timeseries(&self, mut w: BufWriter<File>) -> Result<()> {
        w.flush().context("cannot write timeseries.csv")?;
        fs::rename(
            self.path("timeseries.csv.partial"),
            self.path("timeseries.csv"),
        )
        .context("cannot rename timeseries.csv.partial")?;
        Ok(())
    }

    pub fn write_json<T: Serialize>(&self, name: &str, value: &T) -> Result<()> {
        let mut text = serde_json::to_string_pretty(value)?;
        text.push('\n');
        self.write_file(name, text.as_bytes())
    }

    pub fn write_summary(&self, s: &maglev_shared::report::Summary) -> Result<()> {
        self.write_json("summary.json", s)
    }

    fn write_file(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.path(name);
        fs::write(&p, bytes).with_context(|| format!("cannot write {}", p.display()))
    }

    /// Puts the finished run in place: renamed onto `out` (an earlier run there, with
    /// `--overwrite`, is moved aside first and removed after).
    pub fn commit(mut self) -> Result<PathBuf> {
        let old = match existing(&self.out)? {
            Existing::Nothing => None,
            Existing::EmptyDir => {
                fs::remove_dir(&self.out)
                    .with_context(|| format!("cannot replace {}", self.out.display()))?;
                None
            }
            Existing::Run if self.overwrite => {
                let aside = sibling(&self.out, "replaced", std::process::id())?;
                let _ = fs::remove_dir_all(&aside);
                fs::rename(&self.out, &aside)
                    .with_context(|| format!("cannot move {} aside", self.out.display()))?;
                Some(aside)
            }
            // Another run landed there while this one ran: keep this one's results beside it.
            Existing::Run | Existing::Other => {
                self.committed = true;
                bail!(
                    "{} was filled by another run while this one ran; this run's results are kept in {}",
                    self.out.display(),
                    self.dir.display()
                )
            }
        };
        fs::rename(&self.dir, &self.out).with_context(|| {
            format!(
                "cannot rename {} to {}",
                self.dir.display(),
                self.out.display()
            )
        })?;
        self.committed = true;
        if let Some(aside) = old {
            fs::remove_dir_all(&aside)
                .with_context(|| format!("cannot remove the replaced run {}", aside.display()))?;
        }
        Ok(self.out.clone())
    }
}

impl Drop for RunDir {
    /// A run that never committed leaves nothing behind.
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rundir-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_run_appears_whole_or_not_at_all_and_never_replaces_another_unasked() {
        let base = scratch("tx");
        let out = base.join("run");
        {
            let d = RunDir::create(&out, false).unwrap();
            d.write_scenario(&Scenario::default()).unwrap();
            assert!(!out.exists(), "nothing under --out before the commit");
            // Dropped without a commit: a failed start.
        }
        assert!(!out.exists());
        assert_eq!(
            fs::read_dir(&base).unwrap().count(),
            0,
            "nothing left beside"
        );
        let d = RunDir::create(&out, false).unwrap();
        d.write_scenario(&Scenario::default()).unwrap();
        d.write_json("summary.json", &1).unwrap();
        d.commit().unwrap();
        assert!(out.join("summary.json").is_file());
        let e = RunDir::create(&out, false).err().unwrap().to_string();
        assert!(e.contains("--overwrite"), "{e}");
        let d = RunDir::create(&out, true).unwrap();
        d.write_scenario(&Scenario::default()).unwrap();
        d.commit().unwrap();
        assert!(
            !out.join("summary.json").exists(),
            "--overwrite replaces the run whole"
        );
        let other = base.join("mine");
        fs::create_dir(&other).unwrap();
        fs::write(other.join("notes.txt"), "x").unwrap();
        assert!(RunDir::create(&other, true).is_err());
        assert!(other.join("notes.txt").is_file());
        assert_eq!(fs::read_dir(&base).unwrap().count(), 2, "no partials left");
        let _ = fs::remove_dir_all(&base);
    }

    #[test]
    fn a_killed_runs_partial_directory_is_swept_by_the_next() {
        let base = scratch("sweep");
        let out = base.join("run");
        // A pid that cannot be alive (above the kernel's pid_max).
        let stale = sibling(&out, "partial", 99_999_999).unwrap();
        fs::create_dir(&stale).unwrap();
        let d = RunDir::create(&out, false).unwrap();
        assert!(!stale.exists());
        drop(d);
        let _ = fs::remove_dir_all(&base);
    }
}
