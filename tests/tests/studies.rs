//! `maglev-plant studies --quick`: the paper's studies end to end for both models, with a
//! verdict per claim and model; and the same job list cut into shards and merged back.

use maglev_tests::*;
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

fn studies(out: &Path, extra: &[&str]) {
    let mut cmd = plant();
    cmd.args(["studies", "--quick", "--quiet", "--out"])
        .arg(out)
        .args(extra);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
}

#[test]
fn quick_studies_write_every_figure_and_judge_every_claim_for_both_models() {
    let _serial = serial();
    let out = scratch("studies");
    studies(&out, &["--model", "both"]);
    let s = read_json(&out.join("studies.json"));
    let claims = s["claims"].as_array().unwrap();
    let ids: Vec<String> = claims
        .iter()
        .map(|c| {
            format!(
                "{} {}{}",
                c["model"].as_str().unwrap(),
                c["id"],
                c["part"].as_str().unwrap_or("")
            )
        })
        .collect();
    let expected: Vec<String> = ["paper", "ems"]
        .iter()
        .flat_map(|m| ["1", "2", "3", "4a", "4b", "5"].map(|c| format!("{m} {c}")))
        .collect();
    assert_eq!(ids, expected);
    for c in claims {
        assert!(c["holds"].is_boolean() && c["claim"].is_string());
        assert!(
            c["evidence"].as_object().is_some_and(|e| !e.is_empty()),
            "{c}"
        );
    }
    for zn in s["zn"].as_array().unwrap() {
        assert!(zn["verdict"].as_str().is_some_and(|v| !v.is_empty()));
        assert!(zn["evidence"].as_array().unwrap().len() >= 3);
    }
    for f in [
        "fig5_zn_tuning.svg",
        "fig6_car_acceleration.svg",
        "fig7_girder_acceleration.svg",
        "fig9_al_max_vs_speed.svg",
        "fig10_av_max_vs_speed.svg",
        "fig11_al_max_vs_magnets.svg",
        "fig6_car_acceleration_ems.svg",
        "fig7_girder_acceleration_ems.svg",
        "fig9_al_max_vs_speed_ems.svg",
        "fig10_av_max_vs_speed_ems.svg",
        "fig11_al_max_vs_magnets_ems.svg",
        "histories_ems_mg2.csv",
        "speed_sweep.csv",
        "magnet_sweep.csv",
        "zn_tuning.csv",
    ] {
        let text = std::fs::read_to_string(out.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(text.len() > 200, "{f} is nearly empty");
    }
    // The sweep covers both models, both vehicles and the three excitations at every speed.
    let rows = std::fs::read_to_string(out.join("speed_sweep.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 2 * 2 * 3 * 3);
}

#[test]
fn three_shards_merged_write_exactly_what_one_run_writes() {
    let _serial = serial();
    let whole = scratch("studies-whole");
    studies(&whole, &["--jobs", "2"]);
    let shards: Vec<_> = (0..3)
        .map(|i| {
            let dir = scratch(&format!("studies-shard{i}"));
            studies(&dir, &["--shard", &format!("{i}/3"), "--jobs", "2"]);
            assert!(dir.join(format!("shard-{i}-of-3.json")).is_file());
            dir
        })
        .collect();
    let merged = scratch("studies-merged");
    let mut cmd = plant();
    cmd.arg("merge").args(&shards).arg("--out").arg(&merged);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    // Each is marked a run by the command that wrote it (studies, merge): the rest is equal.
    let marker = |d: &Path| read_json(&d.join(".maglev-run"))["command"].clone();
    assert_eq!(
        (marker(&whole), marker(&merged)),
        ("studies".into(), "merge".into())
    );
    let results = |d: &Path| -> Vec<(String, Vec<u8>)> {
        files_of(d)
            .into_iter()
            .filter(|f| f.0 != ".maglev-run")
            .collect()
    };
    let (a, b) = (results(&whole), results(&merged));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{name} differs between the merge and the unsharded run"
        );
    }
    // Shards missing, or of another plan, are refused with nothing written.
    let partial = scratch("studies-partial");
    let mut cmd = plant();
    cmd.arg("merge")
        .args(&shards[..2])
        .arg("--out")
        .arg(partial.join("out"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("in no shard"), "{}", stderr(&o));
    assert!(!partial.join("out").exists(), "a refused merge wrote");
    let other = scratch("studies-other");
    studies(&other, &["--shard", "2/3", "--model", "ems"]);
    let mut cmd = plant();
    cmd.arg("merge")
        .args([&shards[0], &shards[1], &other])
        .arg("--out")
        .arg(partial.join("out"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("differs"), "{}", stderr(&o));
    // Bad shard specs.
    for bad in ["3/3", "0/0", "x"] {
        let mut cmd = plant();
        cmd.args(["studies", "--quick", "--shard", bad, "--out"])
            .arg(partial.join("bad"));
        let o = run_with_watchdog(cmd, LIMIT);
        assert!(!o.status.success(), "--shard {bad} accepted");
        assert!(!partial.join("bad").exists());
    }
}

#[test]
fn the_committed_results_are_what_the_code_computes() {
    let _serial = serial();
    // The full studies of both models, as docs/RESULTS.md says they were made.
    let out = scratch("studies-full");
    let mut cmd = plant();
    cmd.args(["studies", "--model", "both", "--quiet", "--out"])
        .arg(&out);
    let o = run_with_watchdog(cmd, Duration::from_secs(1200));
    assert!(o.status.success(), "{}", stderr(&o));
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/results");
    let names = |d: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            // Directories of other results, each checked by docs.rs against its own files:
            // `margins`, the module car's studies, the latency evidence runs.
            .filter(|n| !["margins", "modules", "latency"].contains(&n.as_str()))
            // What marks a fresh run as one (docs/results is not replaced by a run, whole).
            .filter(|n| n != ".maglev-run")
            .collect();
        v.sort();
        v
    };
    assert_eq!(
        names(&committed),
        names(&out),
        "docs/results has other files"
    );
    for f in names(&out) {
        assert!(
            std::fs::read(out.join(&f)).unwrap() == std::fs::read(committed.join(&f)).unwrap(),
            "docs/results/{f} is not what the code computes now: rerun \
             `maglev-plant studies --model both --out docs/results` and update docs/RESULTS.md"
        );
    }
}
