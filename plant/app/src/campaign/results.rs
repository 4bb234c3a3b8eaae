//! A campaign's results: every case with its checks, as campaign.json (all of it),
//! campaign.md (the table) and junit.xml (one testsuite, a testcase per case: a failure names the
//! figure that failed, an error says why the case could not be judged).

use super::spec::{Case, Controller, Kind};
use crate::output::RunDir;
use anyhow::Result;
use serde::{Deserialize, Serialize};

pub const JSON: &str = "campaign.json";
pub const MARKDOWN: &str = "campaign.md";
pub const JUNIT: &str = "junit.xml";

/// One expectation, judged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    pub key: String,
    pub expected: String,
    /// The figure found (null if there was none to judge).
    pub actual: serde_json::Value,
    pub passed: bool,
    pub message: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", content = "why", rename_all = "snake_case")]
pub enum Outcome {
    Passed,
    /// Expectations that did not hold, each with its figure.
    Failed(Vec<String>),
    /// The case could not be judged: it did not start, was stopped by its timeout, or wrote no
    /// figure an expectation needs.
    Error(String),
    /// Not run (the campaign was interrupted).
    Skipped(String),
}

impl Outcome {
    pub fn passed(&self) -> bool {
        matches!(self, Self::Passed)
    }

    pub fn word(&self) -> &'static str {
        match self {
            Self::Passed => "pass",
            Self::Failed(_) => "FAIL",
            Self::Error(_) => "ERROR",
            Self::Skipped(_) => "skipped",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// Its place in the campaign file (0-based).
    pub index: usize,
    pub name: String,
    pub kind: Kind,
    /// The command line after `maglev-plant`, as the file gives it.
    pub args: Vec<String>,
    pub controller: Controller,
    /// Its outputs (the command's `--out`), relative to the campaign's directory.
    pub dir: String,
    /// Its stderr (stdout beside it), relative to the campaign's directory.
    pub logs: String,
    pub exit_status: Option<i32>,
    pub duration_s: f64,
    #[serde(flatten)]
    pub outcome: Outcome,
    pub checks: Vec<Check>,
    /// The last lines the command wrote to stderr.
    pub stderr_tail: String,
}

impl CaseResult {
    pub fn new(index: usize, case: &Case, id: &str, duration_s: f64) -> Self {
        Self {
            index,
            name: case.name.clone(),
            kind: case.kind,
            args: case.args.clone(),
            controller: case.controller.clone(),
            dir: format!("cases/{id}"),
            logs: format!("logs/{id}.stderr"),
            exit_status: None,
            duration_s,
            outcome: Outcome::Passed,
            checks: Vec::new(),
            stderr_tail: String::new(),
        }
    }

    pub fn skipped(index: usize, case: &Case, why: &str) -> Self {
        let mut r = Self::new(index, case, &super::case_dir(index, &case.name), 0.0);
        r.outcome = Outcome::Skipped(why.into());
        r
    }

    /// What to say under the case's line: why it did not pass.
    pub fn messages(&self) -> Vec<String> {
        match &self.outcome {
            Outcome::Passed => Vec::new(),
            Outcome::Failed(m) => m.clone(),
            Outcome::Error(e) | Outcome::Skipped(e) => vec![e.clone()],
        }
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub tests: usize,
    pub passed: usize,
    pub failures: usize,
    pub errors: usize,
    pub skipped: usize,
}

impl Counts {
    pub fn of(cases: &[CaseResult]) -> Self {
        let mut c = Self {
            tests: cases.len(),
            ..Self::default()
        };
        for r in cases {
            match r.outcome {
                Outcome::Passed => c.passed += 1,
                Outcome::Failed(_) => c.failures += 1,
                Outcome::Error(_) => c.errors += 1,
                Outcome::Skipped(_) => c.skipped += 1,
            }
        }
        c
    }
}

/// Writes junit.xml and campaign.md, and campaign.json if `json` (a shard's slice is in its
/// shard file instead).
pub fn write(
    dir: &RunDir,
    name: &str,
    cases: &[CaseResult],
    elapsed_s: f64,
    json: bool,
) -> Result<()> {
    let counts = Counts::of(cases);
    if json {
        dir.write_json(
            JSON,
            &serde_json::json!({
                "campaign": name,
                "version": env!("CARGO_PKG_VERSION"),
                "counts": counts,
                "elapsed_s": elapsed_s,
                "cases": cases,
            }),
        )?;
    }
    std::fs::write(dir.path(MARKDOWN), markdown(name, cases, &counts))?;
    std::fs::write(dir.path(JUNIT), junit(name, cases, &counts, elapsed_s))?;
    Ok(())
}

fn markdown(name: &str, cases: &[CaseResult], counts: &Counts) -> String {
    let mut s = format!(
        "# Campaign {name}\n\n{} of {} cases passed ({} failed, {} errors, {} skipped).\n\n\
         | # | case | command | result | exit | time (s) | why |\n|---|---|---|---|---|---|---|\n",
        counts.passed, counts.tests, counts.failures, counts.errors, counts.skipped
    );
    let cell = |t: &str| t.replace('|', "\\|").replace('\n', " ");
    for r in cases {
        s += &format!(
            "| {} | {} | `{}` | {} | {} | {:.1} | {} |\n",
            r.index + 1,
            cell(&r.name),
            cell(&r.args.join(" ")),
            r.outcome.word(),
            r.exit_status.map_or("–".into(), |c| c.to_string()),
            r.duration_s,
            cell(&r.messages().join("; "))
        );
    }
    s
}

/// XML text and attribute escaping.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            // XML 1.0 allows no other control characters, even escaped.
            '\t' | '\n' | '\r' => o.push(c),
            c if (c as u32) < 0x20 => o.push('\u{FFFD}'),
            c => o.push(c),
        }
    }
    o
}

fn junit(name: &str, cases: &[CaseResult], counts: &Counts, elapsed_s: f64) -> String {
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let head = format!(
        "name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"{}\" skipped=\"{}\" time=\"{:.3}\"",
        esc(name),
        counts.tests,
        counts.failures,
        counts.errors,
        counts.skipped,
        elapsed_s
    );
    x += &format!("<testsuites {head}>\n  <testsuite {head}>\n");
    for r in cases {
        x += &format!(
            "    <testcase name=\"{}\" classname=\"campaign.{}\" time=\"{:.3}\">\n",
            esc(&r.name),
            esc(name),
            r.duration_s
        );
        match &r.outcome {
            Outcome::Passed => {}
            Outcome::Failed(m) => {
                x += &format!(
                    "      <failure type=\"expectation\" message=\"{}\">{}</failure>\n",
                    esc(&m.join("; ")),
                    esc(&m.join("\n"))
                )
            }
            Outcome::Error(e) => {
                x += &format!(
                    "      <error type=\"case\" message=\"{}\">{}</error>\n",
                    esc(e),
                    esc(&r.stderr_tail)
                )
            }
            Outcome::Skipped(why) => x += &format!("      <skipped message=\"{}\"/>\n", esc(why)),
        }
        let passed: Vec<&str> = r
            .checks
            .iter()
            .filter(|c| c.passed)
            .map(|c| c.message.as_str())
            .collect();
        x += &format!(
            "      <system-out>maglev-plant {}\noutputs: {}\nlogs: {}\n{}</system-out>\n    </testcase>\n",
            esc(&r.args.join(" ")),
            esc(&r.dir),
            esc(&r.logs),
            esc(&passed.join("\n"))
        );
    }
    x += "  </testsuite>\n</testsuites>\n";
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escapes_markup_and_drops_control_characters() {
        assert_eq!(
            esc("a<b & \"c\"\u{1}"),
            "a&lt;b &amp; &quot;c&quot;\u{FFFD}"
        );
    }
}
