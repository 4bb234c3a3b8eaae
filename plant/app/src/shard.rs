//! Work beyond one machine: a job list cut into N deterministic slices (`--shard I/N`), each
//! slice's results in a file of their own, and the merge that joins the files back into
//! exactly what one unsharded run writes (`maglev-plant merge DIR...`).
//!
//! A slice is every task whose index is I modulo N. A shard file records what produced it —
//! the command (`studies`, `margins`), the build's version, the plan (its settings) and a
//! fingerprint of the whole task list — and a merge refuses files that differ in any of them,
//! or that leave a task out or hold one twice.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The I-th of N slices (0 ≤ I < N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    #[error("--shard '{0}': expected I/N with 0 ≤ I < N, N ≥ 1 (e.g. 0/4)")]
    Spec(String),
    #[error("{dir}: no shard file (shard-I-of-N.json) in it")]
    NoShard { dir: PathBuf },
    #[error("cannot read {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a shard file")]
    Parse {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{path}: {what} differs from {first}'s ({theirs} vs {ours}): shards of different runs cannot be merged")]
    Mismatch {
        path: PathBuf,
        first: PathBuf,
        what: &'static str,
        theirs: String,
        ours: String,
    },
    #[error("task {index} is in both {a} and {b}")]
    Twice {
        index: usize,
        a: PathBuf,
        b: PathBuf,
    },
    #[error(
        "tasks {missing:?} are in no shard given ({have} of {total} present): merge every shard"
    )]
    Missing {
        missing: Vec<usize>,
        have: usize,
        total: usize,
    },
}

impl std::str::FromStr for Shard {
    type Err = ShardError;
    fn from_str(s: &str) -> Result<Self, ShardError> {
        let bad = || ShardError::Spec(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    pub fn takes(&self, task: usize) -> bool {
        task % self.count == self.index
    }

    pub fn file_name(&self) -> String {
        format!("shard-{}-of-{}.json", self.index, self.count)
    }
}

/// One slice's results, with what produced them.
#[derive(Debug, Serialize, Deserialize)]
pub struct ShardFile<P, R> {
    pub command: String,
    pub version: String,
    pub plan: P,
    /// FNV-1a of the task list's JSON: the same plan gives the same tasks.
    pub fingerprint: String,
    pub shard: [usize; 2],
    pub tasks: usize,
    pub results: Vec<(usize, R)>,
}

/// A fingerprint of a task list.
pub fn fingerprint<T: Serialize>(tasks: &[T]) -> String {
    let text = serde_json::to_string(tasks).expect("tasks serialise");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The shard file in `dir`.
fn find(dir: &Path) -> Result<PathBuf, ShardError> {
    let no = || ShardError::NoShard {
        dir: dir.to_path_buf(),
    };
    let entries = std::fs::read_dir(dir).map_err(|_| no())?;
    entries
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json"))
        })
        .ok_or_else(no)
}

/// The command (`studies`, `margins`) whose shard file the first of `dirs` holds.
pub fn command_of(dirs: &[PathBuf]) -> Result<String, ShardError> {
    let dir = dirs.first().ok_or(ShardError::Missing {
        missing: Vec::new(),
        have: 0,
        total: 0,
    })?;
    let path = find(dir)?;
    let text = std::fs::read_to_string(&path).map_err(|source| ShardError::Read {
        path: path.clone(),
        source,
    })?;
    #[derive(Deserialize)]
    struct Head {
        command: String,
    }
    let head: Head =
        serde_json::from_str(&text).map_err(|source| ShardError::Parse { path, source })?;
    Ok(head.command)
}

/// Reads the shard file of each directory, checks they belong to one run and cover every task
/// once, and returns the plan and the results in task order.
pub fn gather<P, R>(command: &str, dirs: &[PathBuf]) -> Result<(P, Vec<R>), ShardError>
where
    P: DeserializeOwned + Serialize,
    R: DeserializeOwned,
{
    let mut files: Vec<(PathBuf, ShardFile<P, R>)> = Vec::new();
    for dir in dirs {
        let path = find(dir)?;
        let text = std::fs::read_to_string(&path).map_err(|source| ShardError::Read {
            path: path.clone(),
            source,
        })?;
        let file: ShardFile<P, R> =
            serde_json::from_str(&text).map_err(|source| ShardError::Parse {
                path: path.clone(),
                source,
            })?;
        files.push((path, file));
    }
    let (first_path, first) = files.first().ok_or(ShardError::Missing {
        missing: Vec::new(),
        have: 0,
        total: 0,
    })?;
    let plan_of = |f: &ShardFile<P, R>| serde_json::to_string(&f.plan).unwrap_or_default();
    for (path, f) in &files {
        for (what, theirs, ours) in [
            ("the command", f.command.clone(), command.to_string()),
            ("the version", f.version.clone(), first.version.clone()),
            ("the plan", plan_of(f), plan_of(first)),
            (
                "the task list",
                f.fingerprint.clone(),
                first.fingerprint.clone(),
            ),
            (
                "the shard count",
                f.shard[1].to_string(),
                first.shard[1].to_string(),
            ),
        ] {
            if theirs != ours {
                return Err(ShardError::Mismatch {
                    path: path.clone(),
                    first: first_path.clone(),
                    what,
                    theirs,
                    ours,
                });
            }
        }
    }
    let total = first.tasks;
    let mut slots: Vec<Option<(R, usize)>> = (0..total).map(|_| None).collect();
    let mut plan = None;
    for (n, (path, f)) in files.into_iter().enumerate() {
        plan.get_or_insert(f.plan);
        for (index, r) in f.results {
            match slots.get_mut(index) {
                Some(slot @ None) => *slot = Some((r, n)),
                Some(Some((_, m))) => {
                    return Err(ShardError::Twice {
                        index,
                        a: dirs[*m].clone(),
                        b: path,
                    })
                }
                None => {
                    return Err(ShardError::Missing {
                        missing: vec![index],
                        have: 0,
                        total,
                    })
                }
            }
        }
    }
    let missing: Vec<usize> = (0..total).filter(|&i| slots[i].is_none()).collect();
    if !missing.is_empty() {
        return Err(ShardError::Missing {
            have: total - missing.len(),
            missing,
            total,
        });
    }
    Ok((
        plan.expect("at least one file"),
        slots.into_iter().map(|s| s.expect("checked").0).collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_specs_are_checked() {
        assert_eq!(
            "1/4".parse::<Shard>().unwrap(),
            Shard { index: 1, count: 4 }
        );
        for bad in ["4/4", "0/0", "1", "a/b", "-1/3", "2/1"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let s = Shard { index: 1, count: 3 };
        assert_eq!(
            (0..9).filter(|&i| s.takes(i)).collect::<Vec<_>>(),
            [1, 4, 7]
        );
    }
}
