//! `maglev-plant studies --quick`: the paper's studies end to end, with a verdict per claim.

use maglev_tests::*;
use std::time::Duration;

#[test]
fn quick_studies_write_every_figure_and_judge_every_claim() {
    let _serial = serial();
    let out = scratch("studies");
    let mut cmd = plant();
    cmd.args(["studies", "--quick", "--quiet", "--out"])
        .arg(&out);
    let o = run_with_watchdog(cmd, Duration::from_secs(300));
    assert!(o.status.success(), "{}", stderr(&o));
    let s = read_json(&out.join("studies.json"));
    let claims = s["claims"].as_array().unwrap();
    assert_eq!(claims.len(), 5);
    for (i, c) in claims.iter().enumerate() {
        assert_eq!(c["id"], i as u64 + 1);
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
        "speed_sweep.csv",
        "magnet_sweep.csv",
        "zn_tuning.csv",
    ] {
        let text = std::fs::read_to_string(out.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(text.len() > 200, "{f} is nearly empty");
    }
    // The sweep covers both vehicles and the three excitations at every speed.
    let rows = std::fs::read_to_string(out.join("speed_sweep.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 2 * 3 * 3);
}
