//! `maglev-plant margins`: every key written, the paper's margins against the sampled-loop
//! theory and confirmed in real time, shards merged into what one run writes, bad input refused.

use maglev_tests::*;
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(600);

fn margins(out: &Path, args: &[&str]) -> std::process::Output {
    let mut cmd = plant();
    cmd.args(["margins", "--quick", "--quiet", "--out"])
        .arg(out)
        .args(args);
    run_with_watchdog(cmd, LIMIT)
}

fn ok(out: &Path, args: &[&str]) -> Value {
    let o = margins(out, args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    read_json(&out.join("margins.json"))
}

#[test]
fn quick_margins_write_every_key_and_the_real_time_runs_agree() {
    let _serial = serial();
    let out = scratch("margins-ems");
    let m = ok(&out, &["--model", "ems", "--vehicle", "mg1"]);
    assert_eq!(
        (m["model"].as_str(), m["vehicle"].as_str()),
        (Some("ems"), Some("mg1"))
    );
    assert!(m["scenario"].is_object());
    for dim in ["delay_s", "jitter_s", "drop_rate", "stall_s", "period_s"] {
        let d = &m["margins"][dim];
        for key in [
            "predicted",
            "virtual",
            "realtime_survived_at",
            "realtime_failed_at",
            "realtime_agrees",
        ] {
            assert!(d.get(key).is_some(), "margins.{dim}.{key} missing: {d}");
        }
        let v = d["virtual"]
            .as_f64()
            .unwrap_or_else(|| panic!("{dim}: no margin: {d}"));
        assert!(v > 0.0);
        // Measured, never assumed: each real-time run's own result is there.
        let runs = d["realtime"].as_array().unwrap();
        assert_eq!(runs.len(), 2, "{dim}");
        assert!(out
            .join(runs[0]["dir"].as_str().unwrap())
            .join("run/report.json")
            .is_file());
    }
    for dim in ["delay_s", "period_s"] {
        assert!(m["margins"][dim]["predicted"].as_f64().is_some(), "{dim}");
    }
    assert!(m["margins"]["jitter_s"]["predicted"].is_null());
    let svg = std::fs::read_to_string(out.join("margins.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("delay_s"));
    // The EMS's delay and period margins agree with the linearised loop: the delay within 5 %;
    // the period within 10 %, as near its limit the loop is so lightly damped that the rail
    // drives the gap out of the band first (and the mechanics are stepped at that period too).
    for (dim, within) in [("delay_s", 0.05), ("period_s", 0.10)] {
        let d = &m["margins"][dim];
        let (p, v) = (
            d["predicted"].as_f64().unwrap(),
            d["virtual"].as_f64().unwrap(),
        );
        assert!(
            (v / p - 1.0).abs() < within,
            "{dim}: virtual {v} vs predicted {p}"
        );
        assert_eq!(d["realtime_agrees"], true, "{dim}: {d}");
    }
}

#[test]
fn the_papers_margins_match_the_sampled_loop_and_real_time_confirms_the_delay() {
    let _serial = serial();
    let out = scratch("margins-paper");
    // The paper's unregulated gap swings by ±12 mm over the flexible guideway: a wider band.
    let m = ok(
        &out,
        &[
            "--model",
            "paper",
            "--vehicle",
            "mg2",
            "--gap-band-mm",
            "15",
            "--dimensions",
            "delay_s,period_s",
        ],
    );
    let period = &m["margins"]["period_s"];
    let (p, v) = (
        period["predicted"].as_f64().unwrap(),
        period["virtual"].as_f64().unwrap(),
    );
    assert!(
        (p - 1.202e-3).abs() < 1e-5,
        "params' limit is 1.202 ms: {p}"
    );
    assert!(
        (v / p - 1.0).abs() < 0.05,
        "period: virtual {v} vs predicted {p}"
    );
    let delay = &m["margins"]["delay_s"];
    let (p, v) = (
        delay["predicted"].as_f64().unwrap(),
        delay["virtual"].as_f64().unwrap(),
    );
    assert!(
        (v / p - 1.0).abs() < 0.2,
        "delay: virtual {v} vs predicted {p}"
    );
    assert_eq!(delay["realtime_agrees"], true, "{delay}");
    assert!(
        m["margins"].get("jitter_s").is_none(),
        "only the dimensions asked for"
    );
}

#[test]
fn shards_of_the_margins_merge_into_what_one_run_writes() {
    let _serial = serial();
    let args = [
        "--model",
        "ems",
        "--no-realtime",
        "--dimensions",
        "delay_s,drop_rate,stall_s",
    ];
    let whole = scratch("margins-whole");
    ok(&whole, &args);
    let shards: Vec<_> = (0..2)
        .map(|i| {
            let dir = scratch(&format!("margins-shard{i}"));
            let o = margins(&dir, &[&args[..], &["--shard", &format!("{i}/2")]].concat());
            assert!(o.status.success(), "{}", stderr(&o));
            assert!(dir.join(format!("shard-{i}-of-2.json")).is_file());
            assert!(!dir.join("margins.json").exists());
            dir
        })
        .collect();
    let merged = scratch("margins-merged");
    let mut cmd = plant();
    cmd.arg("merge").args(&shards).arg("--out").arg(&merged);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["margins.json", "margins.svg"] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap(),
            "{f} of the merge differs from the unsharded run's"
        );
    }
}

#[test]
fn bad_margins_input_is_refused_with_nothing_written() {
    let _serial = serial();
    for (args, needle) in [
        (&["--dimensions", "latency"][..], "unknown dimension"),
        (&["--gap-band-mm", "0"][..], "outside (0, 20)"),
        (&["--gap-band-mm", "25"][..], "outside (0, 20)"),
        (&["--shard", "2/2"][..], "0 ≤ I < N"),
        (&["--shard", "0/0"][..], "0 ≤ I < N"),
        (&["--vehicle", "moving-force"][..], "controlled car"),
    ] {
        let out = scratch("margins-bad").join("out");
        let o = margins(&out, args);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists(), "{args:?}: something was written");
    }
}

/// The worst case of jitter (docs/MODEL.md §8.4): for the paper's MG-2 below the constant-delay
/// margin and the random-jitter margin, predicted and found; the worst pattern at 1.1× the
/// predicted margin leaves the band in simulated and in real time, at 0.9× it does not; for the
/// EMS the worst pattern found is the constant delay itself.
#[test]
fn the_worst_case_jitter_is_below_the_constant_delay_and_its_pattern_fails_just_past_it() {
    let _serial = serial();
    let out = scratch("margins-worst-jitter");
    let m = ok(
        &out,
        &[
            "--model",
            "paper",
            "--spans",
            "3",
            "--no-realtime",
            "--dimensions",
            "delay_s,jitter_s,jitter_worst_s",
        ],
    );
    let get = |d: &str, k: &str| m["margins"][d][k].as_f64().unwrap();
    let worst = get("jitter_worst_s", "predicted");
    assert!(worst < get("delay_s", "predicted"), "{m}");
    let found = get("jitter_worst_s", "virtual");
    assert!(
        found < get("delay_s", "virtual") && found < get("jitter_s", "virtual"),
        "{m}"
    );
    assert!(
        (found / worst - 1.0).abs() < 0.1,
        "virtual {found} vs predicted {worst}"
    );
    assert_eq!(m["margins"]["jitter_s"]["case"], "random");
    let pattern = m["margins"]["jitter_worst_s"]["pattern"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(
        pattern, "1,0",
        "the paper's loop is worst under alternating delays"
    );
    // The band the margins judge by: 20 ± 15 mm.
    let (lo, hi) = (0.005, 0.035);
    for (factor, fails) in [(1.1, true), (0.9, false)] {
        let fault = format!("jitter@0-3:{:.1}us:{pattern}", worst * factor * 1e6);
        for cmd_name in ["simulate", "run"] {
            let dir = out.join(format!("{cmd_name}-{factor}"));
            let mut cmd = plant();
            cmd.args([cmd_name, "--spans", "3", "--duration", "3", "--quiet"])
                .args(["--fault", &fault]);
            if cmd_name == "run" {
                cmd.args(["--on-loss", "hold", "--allow-contact"]);
            }
            cmd.arg("--out").arg(&dir);
            let o = run_with_watchdog(cmd, LIMIT);
            assert!(
                matches!(o.status.code(), Some(0 | 3 | 4 | 7)),
                "{}",
                stderr(&o)
            );
            let v = &read_json(&dir.join("summary.json"))["vehicle"];
            let (a, b) = (
                v["gap_z_min"].as_f64().unwrap(),
                v["gap_z_max"].as_f64().unwrap(),
            );
            let left = a < lo || b > hi || v["contact"] == true;
            assert_eq!(
                left, fails,
                "{cmd_name} at {factor}× ({fault}): gap {a}–{b}"
            );
        }
    }
    // The EMS: no switching pattern is worse than the constant delay.
    let o = plant()
        .args(["params", "--model", "ems", "--json"])
        .output()
        .unwrap();
    let p: Value = serde_json::from_slice(&o.stdout).unwrap();
    let (w, d) = (
        p["jitter_worst_margin_s"].as_f64().unwrap(),
        p["delay_margin_s"].as_f64().unwrap(),
    );
    assert!(w <= d && w > 0.99 * d, "EMS: worst {w} vs delay {d}");
}
