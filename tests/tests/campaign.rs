//! `maglev-plant campaign`: the example campaign with the Python controller under test, the
//! JUnit XML a CI reads (parsed here by an XML parser, counts and failure messages checked), the
//! exit status, a campaign sharded in two and merged against the unsharded one, and bad campaign
//! files refused before anything runs.

use maglev_tests::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(600);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The campaign's JUnit XML: the suite's counts, and each testcase's name with its failure or
/// error message (None when it passed).
type Counts = Vec<(String, usize)>;
/// Each testcase's name and its failure or error message.
type Cases = Vec<(String, Option<String>)>;

fn junit(path: &Path) -> (Counts, Cases) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("junit.xml parses as XML");
    let suites: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("testsuite"))
        .collect();
    assert_eq!(suites.len(), 1, "one testsuite");
    let s = suites[0];
    let counts = ["tests", "failures", "errors", "skipped"]
        .map(|k| (k.to_string(), s.attribute(k).unwrap().parse().unwrap()))
        .to_vec();
    let cases = s
        .children()
        .filter(|n| n.has_tag_name("testcase"))
        .map(|c| {
            let why = c
                .children()
                .find(|n| n.has_tag_name("failure") || n.has_tag_name("error"))
                .map(|f| f.attribute("message").unwrap_or_default().to_string());
            (c.attribute("name").unwrap().to_string(), why)
        })
        .collect();
    (counts, cases)
}

fn count(counts: &[(String, usize)], key: &str) -> usize {
    counts.iter().find(|(k, _)| k == key).unwrap().1
}

#[test]
fn the_example_campaign_passes_with_the_python_controller_under_test() {
    let _serial = serial();
    let py = python_venv("python-venv", "iceoryx2", &["iceoryx2==0.10.0"]);
    let dir = scratch("campaign-python");
    let junit_path = dir.join("ci/junit.xml");
    let path = format!(
        "{}:{}",
        py.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut cmd = plant();
    cmd.env("PATH", path)
        .arg("campaign")
        .arg(root().join("examples/campaigns/python-controller.toml"))
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--junit")
        .arg(&junit_path);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let (counts, cases) = junit(&junit_path);
    assert_eq!(count(&counts, "tests"), 4);
    assert_eq!(count(&counts, "failures") + count(&counts, "errors"), 0);
    assert!(cases.iter().all(|(_, why)| why.is_none()), "{cases:?}");
    // The controller that answered was the Python one, started through its wrapper.
    let r = read_json(&dir.join("out/campaign.json"));
    let first = &r["cases"][0];
    assert_eq!(
        first["dir"],
        "cases/01-lockstep-the-ems-car-flies-within-5-mm"
    );
    let report = read_json(
        &dir.join("out")
            .join(first["dir"].as_str().unwrap())
            .join("report.json"),
    );
    assert_eq!(report["loop"]["cycles"], 1000);
    let wrapper = std::fs::read_to_string(
        dir.join("out/controllers/01-lockstep-the-ems-car-flies-within-5-mm.sh"),
    )
    .unwrap();
    assert!(wrapper.contains("'../python/controller.py'"), "{wrapper}");
    let landed = &r["cases"][2];
    assert_eq!(landed["exit_status"], 3, "{landed}");
    assert_eq!(landed["checks"][0]["passed"], true);
}

const MIXED: &str = r#"
name = "mixed"

[[case]]
name = "flies offline"
args = ["simulate", "--model", "ems", "--spans", "3", "--duration", "1"]
expect = { flies = true, exit = 0, gap_band_mm = 5 }

[[case]]
name = "lands when the controller is killed under --on-loss zero"
args = ["run", "--model", "ems", "--spans", "3", "--duration", "1", "--fault", "kill@0.4", "--on-loss", "zero", "--quiet"]
expect = { flies = false }

[[case]]
name = "a wrong expectation"
args = ["simulate", "--model", "ems", "--spans", "3", "--duration", "1"]
expect = { a_v_max = 0.001, flies = true }
"#;

fn campaign(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut cmd = plant();
    cmd.arg("campaign")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra);
    run_with_watchdog(cmd, LIMIT)
}

/// Each case's outcome and its checks' keys, verdicts and (for the offline cases, which are
/// deterministic) figures.
fn outcomes(r: &serde_json::Value) -> Vec<String> {
    r["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let offline = c["kind"] == "simulate";
            let checks: Vec<String> = c["checks"]
                .as_array()
                .unwrap()
                .iter()
                .map(|k| {
                    let figure = if offline {
                        k["actual"].to_string()
                    } else {
                        String::new()
                    };
                    format!("{}={}{figure}", k["key"], k["passed"])
                })
                .collect();
            // A real-time run's figures and exit status are its own (a landing after a kill at
            // a wall-clock moment is judged `contact` or, bouncing off its skids at over 10 g,
            // `unsurvivable`, as the millisecond falls): compared for the offline cases only.
            let exit = if offline {
                c["exit_status"].to_string()
            } else {
                String::new()
            };
            format!("{} {} {exit} {}", c["name"], c["outcome"], checks.join(","))
        })
        .collect()
}

#[test]
fn a_failing_case_fails_the_campaign_in_junit_and_a_sharded_campaign_merges_to_the_same() {
    let _serial = serial();
    let dir = scratch("campaign-mixed");
    let file = dir.join("mixed.toml");
    std::fs::write(&file, MIXED).unwrap();
    let o = campaign(&file, &dir.join("all"), &["--quiet"]);
    assert_eq!(o.status.code(), Some(9), "{}", stderr(&o));
    let (counts, cases) = junit(&dir.join("all/junit.xml"));
    assert_eq!(
        [
            count(&counts, "tests"),
            count(&counts, "failures"),
            count(&counts, "errors")
        ],
        [3, 1, 0]
    );
    assert_eq!(cases[0], ("flies offline".into(), None));
    assert!(cases[1].1.is_none(), "the landing was expected: {cases:?}");
    let why = cases[2].1.as_deref().unwrap();
    assert!(why.contains("a_v_max: expected ≤ 0.001 m/s², got"), "{why}");
    assert!(!why.contains("flies"), "only the figure that failed: {why}");
    let all = read_json(&dir.join("all/campaign.json"));
    assert_eq!(all["counts"]["passed"], 2);
    // The landing's outputs are kept and say what happened.
    let lost = read_json(
        &dir.join("all")
            .join(all["cases"][1]["dir"].as_str().unwrap())
            .join("summary.json"),
    );
    assert_eq!(lost["vehicle"]["contact"], true);

    // Sharded in two and merged: the same cases, outcomes and figures.
    for i in 0..2 {
        let o = campaign(
            &file,
            &dir.join(format!("shard-{i}")),
            &["--quiet", "--shard", &format!("{i}/2")],
        );
        // Shard 0 holds cases 1 and 3 (3 fails), shard 1 holds case 2 (it passes).
        let expected = if i == 0 { 9 } else { 0 };
        assert_eq!(o.status.code(), Some(expected), "shard {i}: {}", stderr(&o));
        assert!(dir.join(format!("shard-{i}/shard-{i}-of-2.json")).exists());
    }
    let mut cmd = plant();
    cmd.arg("merge")
        .arg(dir.join("shard-1"))
        .arg(dir.join("shard-0"))
        .arg("--out")
        .arg(dir.join("merged"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert_eq!(o.status.code(), Some(9), "{}", stderr(&o));
    let merged = read_json(&dir.join("merged/campaign.json"));
    assert_eq!(outcomes(&merged), outcomes(&all));
    assert_eq!(merged["counts"], all["counts"]);
    let (merged_counts, merged_cases) = junit(&dir.join("merged/junit.xml"));
    assert_eq!(merged_counts, counts);
    assert_eq!(merged_cases, cases);
    // Each merged case names its files in its shard's directory.
    let landing = merged["cases"][1]["dir"].as_str().unwrap();
    assert!(
        Path::new(landing).join("summary.json").exists(),
        "{landing}"
    );
}

#[test]
fn a_bad_campaign_is_refused_naming_the_case_and_the_key_before_anything_runs() {
    let dir = scratch("campaign-bad");
    let case = |body: &str| {
        format!("[[case]]\nname = \"first\"\nargs = [\"simulate\", \"--spans\", \"3\", \"--duration\", \"0.1\"]\nexpect = {{ flies = true }}\n\n[[case]]\n{body}\n")
    };
    for (n, (body, needle)) in [
        (
            "name = \"b\"\nargs = [\"simulate\"]\nexpect = { flies = true }\ncolour = \"red\"",
            "case 2 (`b`): key `colour` is unknown",
        ),
        (
            "name = \"b\"\nargs = [\"simulate\"]",
            "case 2 (`b`): `expect` is missing",
        ),
        (
            "name = \"b\"\nargs = [\"simulate\"]\nexpect = { fly = true }",
            "case 2 (`b`): `expect.fly` is unknown",
        ),
        (
            "name = \"b\"\nargs = [\"simulate\", \"--speeed\", \"3\"]\nexpect = { flies = true }",
            "case 2 (`b`): `args`: maglev-plant refuses them: unexpected argument '--speeed'",
        ),
        (
            "name = \"b\"\nargs = [\"simulate\", \"--gamma0\", \"1e30\"]\nexpect = { flies = true }",
            "case 2 (`b`): `args`: maglev-plant refuses them: gamma0_hm = 1e30",
        ),
        (
            "name = \"b\"\nargs = [\"run\"]\ncontroller = { command = [\"./no-such-controller\"] }\nexpect = { flies = true }",
            "case 2 (`b`): `controller`: the controller command cannot start: `./no-such-controller`",
        ),
        (
            "name = \"first\"\nargs = [\"simulate\"]\nexpect = { flies = true }",
            "case 2 (`first`): the name is case 1's too",
        ),
        (
            "name = \"b\"\nargs = [\"margins\", \"--dimensions\", \"delay_s\"]\nexpect = { flies = true }",
            "case 2 (`b`): `expect.flies` applies to run and simulate cases",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = dir.join(format!("bad-{n}.toml"));
        std::fs::write(&file, case(body)).unwrap();
        let out = dir.join(format!("out-{n}"));
        let o = campaign(&file, &out, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{body}: {e}");
        assert!(e.contains(needle), "{body}: {e}");
        assert!(!out.exists(), "{body}: nothing is written");
        assert!(partial_dir(&out).is_none(), "{body}: nothing is left");
    }
}
