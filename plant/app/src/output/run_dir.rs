//! A command's output directory, written as a transaction: the command writes into a fresh
//! directory beside `--out` (`.NAME.partial-PID`) and [`RunDir::commit`] renames it into place
//! when it ends — completed, interrupted, landed or faulted, the report saying which. A command
//! that fails before it commits leaves nothing under `--out` (its partial directory is removed as
//! it drops, or by the next command if the process was killed), and never touches an earlier
//! run. `run`, `simulate`, `studies`, `margins` and `merge` all write this way.
//!
//! What marks a run: [`MARKER`] (`.maglev-run`), written last, names the command and every entry
//! the run put in its directory. An `--out` holding a run is refused unless `--overwrite`, which
//! replaces it whole — and only if it holds that run and nothing else: a directory with any
//! entry the marker does not list (a user's notes beside the results), or no marker at all, is
//! never replaced. `--out` may not be a symbolic link (a rename would not follow it).
//!
//! Nothing is lost: if the results cannot be put in place at the end (the rename refused: `--out`
//! made a symbolic link meanwhile, an immutable directory, a mount point), they stay in the
//! partial directory, marked kept ([`KEPT`]) so that no later sweep removes it, and the error
//! says where.

use anyhow::{bail, Context, Result};
use maglev_shared::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Written last into every finished run's directory: the command and the entries it wrote.
pub const MARKER: &str = ".maglev-run";
/// Written into a partial directory whose results could not be put in place: kept for good.
pub const KEPT: &str = ".maglev-kept";
/// The longest name of `--out` kept whole in the partial directory's name (bytes): longer ones
/// are cut and given a hash, so that `.NAME.partial-PID` stays within the 255 bytes of a name.
const LONGEST_STEM: usize = 200;

/// The content of [`MARKER`].
#[derive(Debug, Serialize, Deserialize)]
struct Marker {
    /// The command that wrote the run (`run`, `simulate`, `studies`, `margins`, `merge`).
    command: String,
    version: String,
    /// Every entry of the directory the run wrote, by name (the marker itself aside).
    entries: Vec<String>,
}

pub struct RunDir {
    /// Where the run's files are written while it runs.
    dir: PathBuf,
    /// Where they end up.
    out: PathBuf,
    command: String,
    overwrite: bool,
    committed: bool,
}

/// What `--out` holds now.
enum Existing {
    Nothing,
    EmptyDir,
    /// A run and nothing else.
    Run,
    /// A run with entries it did not write: what they are.
    RunAndMore(Vec<String>),
    Other,
}

fn existing(out: &Path) -> Result<Existing> {
    match fs::symlink_metadata(out) {
        Err(_) => return Ok(Existing::Nothing),
        Ok(m) if !m.is_dir() => return Ok(Existing::Other),
        Ok(_) => {}
    }
    let names: Vec<String> = fs::read_dir(out)
        .with_context(|| format!("cannot read {}", out.display()))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(Existing::EmptyDir);
    }
    let marker: Option<Marker> = fs::read_to_string(out.join(MARKER))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let Some(marker) = marker else {
        return Ok(Existing::Other);
    };
    let more: Vec<String> = names
        .into_iter()
        .filter(|n| n != MARKER && !marker.entries.contains(n))
        .collect();
    Ok(if more.is_empty() {
        Existing::Run
    } else {
        Existing::RunAndMore(more)
    })
}

/// FNV-1a of a name, for the stems of long ones.
fn short_hash(s: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{:08x}", h as u32)
}

/// The folder beside `out` and the `.NAME.<tag>-` that its own partial directories start with
/// (a name too long for that cut, with a hash of the whole).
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
    let stem = if name.len() <= LONGEST_STEM {
        name
    } else {
        let mut cut = LONGEST_STEM;
        while !name.is_char_boundary(cut) {
            cut -= 1;
        }
        format!("{}~{}", &name[..cut], short_hash(&name))
    };
    Ok((parent, format!(".{stem}.{tag}-")))
}

/// `.NAME.<tag>-PID` beside `out`: on the same file system, so the final rename is atomic.
fn sibling(out: &Path, tag: &str, pid: u32) -> Result<PathBuf> {
    let (parent, stem) = beside(out, tag)?;
    Ok(parent.join(format!("{stem}{pid}")))
}

/// Removes partial directories beside `out` left by runs whose process is gone (kill -9), but
/// never one marked [`KEPT`].
fn sweep_stale(out: &Path) {
    let Ok((parent, stem)) = beside(out, "partial") else {
        return;
    };
    let Ok(entries) = fs::read_dir(&parent) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let pid = name
            .strip_prefix(&stem)
            .map(|p| p.split('.').next().unwrap_or(p))
            .and_then(|p| p.parse::<i32>().ok());
        let Some(pid) = pid else {
            continue;
        };
        // SAFETY: signal 0 only asks whether the process exists.
        let alive = unsafe { libc::kill(pid, 0) } == 0
            || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
        if !alive && !e.path().join(KEPT).exists() {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

fn refuse_symlink(out: &Path) -> Result<()> {
    if fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink()) {
        bail!(
            "--out {} is a symbolic link{}: give the directory's own path (the results are \
             renamed into place, and a rename does not follow a link)",
            out.display(),
            match fs::read_link(out) {
                Ok(to) if to.exists() => format!(" to {}", to.display()),
                Ok(to) => format!(" to {}, which does not exist", to.display()),
                Err(_) => String::new(),
            }
        );
    }
    Ok(())
}

impl RunDir {
    /// Checks `out` and opens a fresh partial directory beside it for `command`'s results.
    /// Nothing under `out` changes until [`Self::commit`].
    pub fn create(out: &Path, overwrite: bool, command: &str) -> Result<Self> {
        refuse_symlink(out)?;
        match existing(out)? {
            Existing::Nothing | Existing::EmptyDir => {}
            Existing::Run if overwrite => {}
            Existing::Run => bail!(
                "{} holds another run's results: pick another --out, or pass --overwrite to replace it whole",
                out.display()
            ),
            Existing::RunAndMore(more) => bail!(
                "{} holds a run and more that the run did not write ({}): it is not replaced, \
                 even with --overwrite (move those out, or pick another --out)",
                out.display(),
                list(&more)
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
        // A partial directory of this pid left by a dead process is swept, unless kept: then
        // this one takes the next free `.N`.
        let first = sibling(out, "partial", std::process::id())?;
        let mut dir = first.clone();
        for n in 1.. {
            if !dir.join(KEPT).exists() {
                break;
            }
            dir = PathBuf::from(format!("{}.{n}", first.display()));
        }
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Self {
            dir,
            out: out.to_path_buf(),
            command: command.to_string(),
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
        self.write_file("scenario.toml", s.to_toml_string().as_bytes())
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

    /// The marker, listing what the partial directory holds now.
    fn write_marker(&self) -> Result<()> {
        let mut entries: Vec<String> = fs::read_dir(&self.dir)
            .with_context(|| format!("cannot read {}", self.dir.display()))?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != MARKER)
            .collect();
        entries.sort();
        self.write_json(
            MARKER,
            &Marker {
                command: self.command.clone(),
                version: env!("CARGO_PKG_VERSION").into(),
                entries,
            },
        )
    }

    /// The results stay where they are, marked kept: the error says where and why.
    fn keep(&mut self, why: anyhow::Error) -> anyhow::Error {
        self.committed = true;
        let _ = fs::write(self.dir.join(KEPT), format!("{why:#}\n"));
        why.context(format!(
            "the results could not be put in place at {}; they are kept in {}",
            self.out.display(),
            self.dir.display()
        ))
    }

    /// Puts the finished run in place: renamed onto `out` (an earlier run there, with
    /// `--overwrite`, is moved aside first and removed after). If that cannot be done the
    /// results stay in the partial directory and the error says where.
    pub fn commit(mut self) -> Result<PathBuf> {
        if let Err(e) = self.write_marker() {
            return Err(self.keep(e));
        }
        match self.put_in_place() {
            Ok(old) => {
                self.committed = true;
                if let Some(aside) = old {
                    fs::remove_dir_all(&aside).with_context(|| {
                        format!("cannot remove the replaced run {}", aside.display())
                    })?;
                }
                Ok(self.out.clone())
            }
            Err(e) => Err(self.keep(e)),
        }
    }

    /// The renames of [`Self::commit`]; the run moved aside, if one was replaced.
    fn put_in_place(&self) -> Result<Option<PathBuf>> {
        refuse_symlink(&self.out)?;
        let old = match existing(&self.out)? {
            Existing::Nothing => None,
            Existing::EmptyDir => {
                fs::remove_dir(&self.out)
                    .with_context(|| format!("cannot replace the empty {}", self.out.display()))?;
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
            Existing::Run | Existing::RunAndMore(_) | Existing::Other => bail!(
                "{} was filled by another run (or by hand) while this one ran",
                self.out.display()
            ),
        };
        if let Err(e) = fs::rename(&self.dir, &self.out) {
            // Put the replaced run back where it was.
            if let Some(aside) = &old {
                let _ = fs::rename(aside, &self.out);
            }
            return Err(e).with_context(|| {
                format!(
                    "cannot rename {} to {}",
                    self.dir.display(),
                    self.out.display()
                )
            });
        }
        Ok(old)
    }
}

/// A few names of a list, for a message.
fn list(names: &[String]) -> String {
    let shown: Vec<String> = names
        .iter()
        .take(5)
        .map(|n| maglev_shared::units::quote(n))
        .collect();
    match names.len() {
        n if n > 5 => format!("{} and {} more", shown.join(", "), n - 5),
        _ => shown.join(", "),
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
            let d = RunDir::create(&out, false, "simulate").unwrap();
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
        let d = RunDir::create(&out, false, "simulate").unwrap();
        d.write_scenario(&Scenario::default()).unwrap();
        d.write_json("summary.json", &1).unwrap();
        d.commit().unwrap();
        assert!(out.join("summary.json").is_file());
        let e = RunDir::create(&out, false, "simulate")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("--overwrite"), "{e}");
        let d = RunDir::create(&out, true, "simulate").unwrap();
        d.write_scenario(&Scenario::default()).unwrap();
        d.commit().unwrap();
        assert!(
            !out.join("summary.json").exists(),
            "--overwrite replaces the run whole"
        );
        let other = base.join("mine");
        fs::create_dir(&other).unwrap();
        fs::write(other.join("notes.txt"), "x").unwrap();
        assert!(RunDir::create(&other, true, "simulate").is_err());
        assert!(other.join("notes.txt").is_file());
        assert_eq!(fs::read_dir(&base).unwrap().count(), 2, "no partials left");
        assert!(out.join(MARKER).is_file(), "a committed run is marked");
        // A run with something of the user's beside it is a run and more: never replaced.
        fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = RunDir::create(&out, true, "simulate")
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("`notes.txt`") && e.contains("not replaced"),
            "{e}"
        );
        assert!(out.join("notes.txt").is_file());
        // A directory with only a scenario.toml (no marker) is not a run.
        let lone = base.join("lone");
        fs::create_dir(&lone).unwrap();
        fs::write(lone.join("scenario.toml"), "").unwrap();
        let e = RunDir::create(&lone, true, "simulate")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("not a run directory"), "{e}");
        let _ = fs::remove_dir_all(&base);
    }

    #[test]
    fn results_that_cannot_be_put_in_place_are_kept_and_said_where() {
        let base = scratch("kept");
        let out = base.join("run");
        let d = RunDir::create(&out, false, "simulate").unwrap();
        d.write_json("summary.json", &1).unwrap();
        let partial = d.partial().to_path_buf();
        // Something not a run takes --out while the run runs.
        fs::write(&out, "a file").unwrap();
        let e = format!("{:#}", d.commit().unwrap_err());
        assert!(e.contains(&format!("kept in {}", partial.display())), "{e}");
        assert!(partial.join("summary.json").is_file() && partial.join(KEPT).is_file());
        // A later run does not sweep it away, whatever became of the process.
        drop(RunDir::create(&base.join("other"), false, "simulate").unwrap());
        fs::remove_file(&out).unwrap();
        drop(RunDir::create(&out, false, "simulate").unwrap());
        assert!(partial.join("summary.json").is_file());
        let _ = fs::remove_dir_all(&base);
    }

    #[test]
    fn a_long_out_name_gets_a_partial_directory_within_the_name_limit() {
        let base = scratch("long");
        for n in [200, 241, 255] {
            let out = base.join("x".repeat(n));
            let d = RunDir::create(&out, false, "simulate").unwrap();
            assert!(d.partial().file_name().unwrap().len() <= 255);
            d.write_json("summary.json", &1).unwrap();
            d.commit().unwrap();
            assert!(out.join("summary.json").is_file(), "{n}");
        }
        let _ = fs::remove_dir_all(&base);
    }

    #[test]
    fn a_symbolic_link_is_no_out() {
        let base = scratch("link");
        let out = base.join("run");
        std::os::unix::fs::symlink(base.join("nowhere"), &out).unwrap();
        let e = RunDir::create(&out, true, "simulate")
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("symbolic link") && e.contains("does not exist"),
            "{e}"
        );
        let _ = fs::remove_dir_all(&base);
    }

    #[test]
    fn a_killed_runs_partial_directory_is_swept_by_the_next() {
        let base = scratch("sweep");
        let out = base.join("run");
        // A pid that cannot be alive (above the kernel's pid_max).
        let stale = sibling(&out, "partial", 99_999_999).unwrap();
        fs::create_dir(&stale).unwrap();
        let d = RunDir::create(&out, false, "simulate").unwrap();
        assert!(!stale.exists());
        drop(d);
        let _ = fs::remove_dir_all(&base);
    }
}
