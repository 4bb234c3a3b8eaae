//! A run's output directory. Results appear under their final names only once complete: the
//! time history is written as `timeseries.csv.partial` and renamed at the end, `summary.json`
//! is written last, and results of an earlier run in the same directory are removed first, so a
//! failed run never leaves files that look like a finished one.

use anyhow::{Context, Result};
use maglev_shared::scenario::Scenario;
use serde::Serialize;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Files a run may produce; removed at the start of a new run in the same directory.
const RESULT_FILES: &[&str] = &[
    "timeseries.csv",
    "timeseries.csv.partial",
    "summary.json",
    "report.json",
];

pub struct RunDir {
    dir: PathBuf,
}

impl RunDir {
    pub fn create(dir: &Path) -> Result<Self> {
        fs::create_dir_all(dir)
            .with_context(|| format!("cannot create output directory {}", dir.display()))?;
        for name in RESULT_FILES {
            let p = dir.join(name);
            if p.exists() {
                fs::remove_file(&p)
                    .with_context(|| format!("cannot remove the earlier {}", p.display()))?;
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// The effective scenario, so the run can be repeated with `--scenario DIR/scenario.toml`.
    pub fn write_scenario(&self, s: &Scenario) -> Result<()> {
        self.write_atomic("scenario.toml", s.to_toml_string().as_bytes())
    }

    pub fn timeseries_writer(&self) -> Result<BufWriter<File>> {
        let p = self.path("timeseries.csv.partial");
        let f = File::create(&p).with_context(|| format!("cannot create {}", p.display()))?;
        // 64 kB: the real-time run hands it 64 kB chunks, which then go straight to the file.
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
        self.write_atomic(name, text.as_bytes())
    }

    pub fn write_summary(&self, s: &maglev_shared::report::Summary) -> Result<()> {
        self.write_json("summary.json", s)
    }

    fn write_atomic(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let tmp = self.path(&format!("{name}.partial"));
        fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
        fs::rename(&tmp, self.path(name))
            .with_context(|| format!("cannot rename {}", tmp.display()))?;
        Ok(())
    }
}
