//! Plain CSV tables: a header line and one line a row.

use anyhow::{Context, Result};
use std::path::Path;

/// Writes `header` and `rows` (each without its newline) to `path`.
pub fn write_csv(path: &Path, header: &str, rows: impl Iterator<Item = String>) -> Result<()> {
    let mut text = String::from(header);
    text.push('\n');
    for r in rows {
        text.push_str(&r);
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}
