//! The figures the documents quote from runs, for the tests that compute them.
//!
//! docs/MODEL.md quotes a run's figures between `<!-- BEGIN name -->` and `<!-- END name -->`
//! lines: either a block that one test renders whole, or a verification table whose "measured"
//! cells the tests named in its rows render one by one. Each test compares its rendering with
//! the document, so the two cannot drift apart. Test support only: no program uses it.

/// docs/MODEL.md as it is now (read at each call, so editing it needs no rebuild).
pub fn model_md() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/MODEL.md");
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The text of `doc` between the line `<!-- BEGIN name -->` and `<!-- END name -->`.
pub fn block<'a>(doc: &'a str, name: &str) -> Option<&'a str> {
    let begin = format!("<!-- BEGIN {name} -->\n");
    let start = doc.find(&begin)? + begin.len();
    let len = doc[start..].find(&format!("<!-- END {name} -->"))?;
    Some(&doc[start..start + len])
}

/// Panics unless the table in MODEL.md's block `name` has exactly one row whose first cell is
/// `check`, and that row's "measured" cell is `measured`, the figures as the test that computes
/// them renders them. The message gives both, so a stale figure is replaced by pasting.
#[track_caller]
pub fn assert_measured(name: &str, check: &str, measured: &str) {
    let doc = model_md();
    let table = block(&doc, name).unwrap_or_else(|| panic!("docs/MODEL.md has no block {name}"));
    let mut rows = table.lines().filter(|l| l.starts_with('|')).map(cells);
    let column = rows
        .next()
        .and_then(|header| header.iter().position(|c| c == "measured"))
        .unwrap_or_else(|| panic!("docs/MODEL.md block {name}: no \"measured\" column"));
    let found: Vec<Vec<String>> = rows
        .filter(|r| r.first().is_some_and(|c| c == check))
        .collect();
    assert!(
        found.len() == 1,
        "docs/MODEL.md block {name}: {} rows whose check is {check:?}",
        found.len()
    );
    let quoted = found[0].get(column).map_or("", String::as_str);
    assert!(
        quoted == measured,
        "docs/MODEL.md block {name}, row {check:?}: the document quotes\n  {quoted}\n\
         the code computes\n  {measured}"
    );
}

/// The cells of a Markdown table row, split at the pipes that are not escaped (`\|`).
fn cells(row: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut escaped = false;
    for c in row.trim().chars() {
        if c == '|' && !escaped {
            out.push(String::new());
        } else {
            out.last_mut().expect("one cell at least").push(c);
        }
        escaped = c == '\\';
    }
    // The text before the leading pipe and after the trailing one are not cells.
    out.pop();
    out.remove(0);
    out.iter().map(|c| c.trim().to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_and_cells() {
        let doc = "x\n<!-- BEGIN t -->\n| a | b |\n<!-- END t -->\n";
        assert_eq!(block(doc, "t"), Some("| a | b |\n"));
        assert_eq!(block(doc, "u"), None);
        assert_eq!(cells("| max \\|h\\| | 1e-3 |"), ["max \\|h\\|", "1e-3"]);
        assert_eq!(cells("| empty | | x |"), ["empty", "", "x"]);
    }
}
