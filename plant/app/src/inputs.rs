//! What the app reads for the physics: scenario files and accelerograms. Only regular files are
//! read, and no more of them than a sane input can be: a path to a device or a pipe
//! (`/dev/zero`) is refused instead of read without end.

use maglev_plant::analysis::{self, Instability};
use maglev_plant::excitation::record::{self, Record, RecordError};
use maglev_plant::model::{Model, ModelError};
use maglev_shared::params::ModelKind;
use maglev_shared::scenario::{Scenario, ScenarioError, EMBEDDED_RECORD};
use std::path::{Path, PathBuf};

/// Largest file read as an input (bytes): a 50 Hz record of a day is 40 MB of text.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a regular file: give the path of a file")]
    NotRegular { path: PathBuf },
    #[error("{path} is {bytes} bytes: more than the {MAX_INPUT_BYTES}-byte limit for an input")]
    TooLarge { path: PathBuf, bytes: u64 },
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("in scenario file {path}: {source}")]
    Scenario {
        path: PathBuf,
        #[source]
        source: ScenarioError,
    },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{0}")]
    Unstable(String),
    #[error("the levitation loop cannot be analysed")]
    Analysis(#[from] maglev_controller::eigen::EigenError),
}

/// The text of a regular file of bounded size.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let read = |source| InputError::Read {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(read)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular {
            path: path.to_path_buf(),
        });
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(InputError::TooLarge {
            path: path.to_path_buf(),
            bytes: meta.len(),
        });
    }
    std::fs::read_to_string(path).map_err(read)
}

/// A scenario file.
pub fn scenario_file(path: &Path) -> Result<Scenario, InputError> {
    Scenario::from_toml_str(&read_text(path)?).map_err(|source| InputError::Scenario {
        path: path.to_path_buf(),
        source,
    })
}

/// An accelerogram file: `.AT2` by its extension, CSV otherwise.
pub fn record_file(path: &Path) -> Result<Record, InputError> {
    Ok(record::parse(
        &read_text(path)?,
        &path.display().to_string(),
    )?)
}

/// The model of a scenario, reading the record it names (relative paths from the working
/// directory), refused if its levitation loop is unstable at its period.
pub fn model(scenario: &Scenario) -> Result<Model, InputError> {
    let model = model_unchecked(scenario)?;
    match analysis::instability(&model)? {
        None => Ok(model),
        Some(bad) => Err(InputError::Unstable(unstable_message(&model, &bad))),
    }
}

/// The scenario's model without the stability check: for runs that go past the loop's limits
/// on purpose (`--allow-unstable`, the margins' searches).
pub fn model_unchecked(scenario: &Scenario) -> Result<Model, InputError> {
    Ok(
        if scenario.seismic && scenario.ground_motion != EMBEDDED_RECORD {
            let record = record_file(Path::new(&scenario.ground_motion))?;
            Model::with_record(scenario, &record)?
        } else {
            Model::build(scenario)?
        },
    )
}

fn unstable_message(model: &Model, bad: &Instability) -> String {
    let pole = match bad.pole {
        Some(z) => format!("z = {:.4}{:+.4}i (|z| = {:.4})", z.re, z.im, z.norm()),
        None => "beyond any finite value (the gains overflow the loop)".to_string(),
    };
    let ms = |t: f64| format!("{:.3} ms", t * 1e3);
    let period = ms(model.dt_s);
    let mode = bad.mode.name();
    match (model.scenario.model, bad.longest_period_s) {
        (ModelKind::Paper, Some(limit)) => format!(
            "the sampled {mode} loop is unstable at a period of {period}: pole {pole}; with these gains the longest stable period is {}",
            ms(limit)
        ),
        (ModelKind::Paper, None) => format!(
            "the sampled {mode} loop is unstable at a period of {period}: pole {pole}; these gains are stable at no shorter period either"
        ),
        (ModelKind::Ems, Some(limit)) => format!(
            "no stabilising EMS design at a period of {period}: the per-magnet design leaves the {mode} loop with the pole {pole}; the longest period with a stabilising design is {}",
            ms(limit)
        ),
        (ModelKind::Ems, None) => format!(
            "no stabilising EMS design at a period of {period}: the {mode} loop keeps the pole {pole}"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest_path(rel: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
    }

    #[test]
    fn record_files_are_read_by_extension() {
        let g = record::STANDARD_GRAVITY_M_PER_S2;
        let at2 = record_file(&manifest_path(
            "tests-data/ground-motions/numbers-first-crlf.at2",
        ))
        .expect("fixture parses");
        assert_eq!(at2.dt_s, 0.01);
        assert_eq!(at2.accel_m_per_s2.len(), 7);
        assert!((at2.accel_m_per_s2[6] + 0.07 * g).abs() < 1e-15);
        let csv = record_file(&manifest_path("tests-data/ground-motions/pulse-gal.csv"))
            .expect("fixture parses");
        assert!((csv.dt_s - 0.01).abs() < 1e-15);
        assert_eq!(csv.accel_m_per_s2.len(), 6);
        let missing = manifest_path("tests-data/ground-motions/no-such-file.AT2");
        let e = record_file(&missing).unwrap_err();
        assert!(matches!(e, InputError::Read { .. }));
        assert!(e.to_string().contains("no-such-file.AT2"));
    }

    #[test]
    fn devices_and_directories_are_refused_without_reading() {
        for p in ["/dev/zero", "/tmp"] {
            let e = record_file(Path::new(p)).unwrap_err();
            assert!(matches!(e, InputError::NotRegular { .. }), "{p}: {e}");
        }
    }
}
