//! Where maglev-bench writes: its JSON, the Markdown tables beside it, and the plot beside it
//! too — never into bench-results/ unless asked.

use std::process::Command;

#[test]
fn json_elsewhere_puts_everything_beside_it_and_leaves_bench_results_alone() {
    let dir = std::env::temp_dir().join(format!("bench-out-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let committed = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench-results");
    let before = std::fs::metadata(committed.join("step_cost.svg"))
        .and_then(|m| m.modified())
        .ok();
    let o = Command::new(env!("CARGO_BIN_EXE_maglev-bench"))
        .args(["step", "--quick", "--json"])
        .arg(dir.join("x.json"))
        .current_dir(committed.parent().unwrap())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["x.json", "x.md", "step_cost.svg"] {
        assert!(dir.join(f).is_file(), "{f} not beside the JSON");
    }
    let after = std::fs::metadata(committed.join("step_cost.svg"))
        .and_then(|m| m.modified())
        .ok();
    assert_eq!(before, after, "bench-results/step_cost.svg was rewritten");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("x.json")).unwrap()).unwrap();
    assert!(json["plots"]["step_cost"]
        .as_str()
        .unwrap()
        .ends_with("step_cost.svg"));
    // The whole per-period work beside the bare step, for both models at MG-2/20 modes/80 spans.
    for key in ["paper/16/20/80", "ems/16/20/80"] {
        let w = &json["plant_period_work_ns"][key];
        for f in ["p50_ns", "p99_ns", "mean_ns"] {
            assert!(w[f].as_f64().is_some_and(|v| v > 0.0), "{key} {f}: {w}");
        }
        let step = &json["plant_step_ns"][key.trim_start_matches("paper/")];
        assert!(step["p50_ns"].as_f64().is_some(), "{key}: {step}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The 10 kHz comparison runs the real loop both ways and reports the ratio the issue names.
#[test]
fn physics_reports_the_10khz_misses_ratio_from_real_runs() {
    // The bench runs the binaries beside it: have them built (and current), the viewer too (its
    // third variant runs `--scope`).
    maglev_tests::binaries();
    maglev_tests::scope::scope_bin();
    let dir = std::env::temp_dir().join(format!("bench-physics-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = Command::new(env!("CARGO_BIN_EXE_maglev-bench"))
        .args([
            "physics",
            "--quick",
            "--rounds",
            "1",
            "--seconds",
            "0.5",
            "--json",
        ])
        .arg(dir.join("p.json"))
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("p.json")).unwrap()).unwrap();
    let ratio = &json["ratios"]["misses_10khz_physics_on_vs_off"];
    assert!(
        ratio.as_f64().is_some_and(|r| r >= 0.0) || ratio == "inf",
        "{ratio}"
    );
    // The viewer's variant ran too, and the telemetry's cost is reported from the loop.
    let scope = &json["ratios"]["misses_10khz_scope_on_vs_off"];
    assert!(
        scope.as_f64().is_some_and(|r| r >= 0.0) || scope == "inf",
        "{scope}"
    );
    let publish = &json["telemetry_publish_ns"];
    assert!(
        publish["p50_ns"].as_u64().is_some_and(|n| n > 0)
            && publish["p99_ns"].as_u64() >= publish["p50_ns"].as_u64(),
        "{publish}"
    );
    let p = &json["physics_10khz"];
    for side in ["physics_on", "physics_off", "physics_on_viewer"] {
        let cycles = p[side]["cycles"].as_u64().unwrap();
        assert!((4000..=5000).contains(&cycles), "{side}: {cycles} cycles");
    }
    // The physics did run in one and not in the other.
    let step = |side: &str| p[side]["plant_step_p50_ns"].as_u64().unwrap();
    assert!(step("physics_on") > 10 * step("physics_off").max(1), "{p}");
    let _ = std::fs::remove_dir_all(&dir);
}
