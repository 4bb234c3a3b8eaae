//! The 10-minute soak of the fault-injection issue: random delays and drops at 1 kHz for 600 s.
//! Not part of the default suite (it takes ten minutes); run it with
//! `cargo test --release -p maglev-tests --test soak -- --ignored --nocapture`.
//!
//! The delays (50–800 µs, seeded) mostly fit inside the reply deadline (~970 µs), so the car keeps
//! flying and its solver runs for ten minutes; the longest, with the controller's own time, come
//! late, so the late-reply path runs too, and 1 % of replies are dropped.

use maglev_tests::*;
use std::time::Duration;

#[test]
#[ignore = "takes 10 minutes: cargo test --release -p maglev-tests --test soak -- --ignored"]
fn ten_minutes_of_random_delays_and_drops_lose_no_period_and_no_memory() {
    let _serial = serial();
    let out = scratch("soak");
    let mut cmd = plant();
    cmd.args([
        "run",
        "--duration",
        "600",
        "--timeseries-every",
        "100",
        "--quiet",
    ])
    .args([
        "--fault",
        "delay@1-599:50us-800us",
        "--fault",
        "drop@1-599:0.01",
    ])
    .arg("--out")
    .arg(&out);
    let o = run_with_watchdog(cmd, Duration::from_secs(900));
    assert!(o.status.success(), "{}", stderr(&o));
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["loop"]["cycles"], 600_000, "a period was lost");
    let m = &r["memory"];
    // Growth after the first minute (the first minute touches every shared-memory slot once).
    let base = m["rss_after_first_minute_kb"].as_u64().unwrap();
    let end = m["rss_end_kb"].as_u64().unwrap();
    let max = m["rss_max_kb"].as_u64().unwrap();
    let minutes = per_minute(&m["rss_per_minute_kb"]);
    eprintln!(
        "soak: rss after 1 min {base} kB, per minute {minutes:?} kB, max {max} kB, end {end} kB"
    );
    eprintln!("soak: loop {}", r["loop"]);
    eprintln!("soak: faults {}", r["faults"]);
    assert_eq!(minutes.len(), 10, "one sample per minute");
    // No growth: the loop allocates nothing after start-up; the slack is a few pages for paths
    // first taken late (a rare error message, a first late reply).
    assert!(
        max <= base + 256,
        "resident memory grew from {base} kB to {max} kB (per minute: {minutes:?})"
    );
    // The controller too (one process the whole run: nothing restarts it).
    let c = per_minute(&m["controller_rss_per_minute_kb"]);
    let c_max = m["controller_rss_max_kb"].as_u64().unwrap();
    eprintln!("soak: controller rss per minute {c:?} kB, max {c_max} kB");
    assert!(c[0] > 0, "the controller's memory was not sampled");
    assert!(
        c_max <= c[0] + 256,
        "the controller's resident memory grew from {} kB to {c_max} kB (per minute: {c:?})",
        c[0]
    );
    let fault_kinds: Vec<&str> = r["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["kind"].as_str().unwrap())
        .collect();
    assert_eq!(fault_kinds, ["late_replies", "dropped_replies"]);
    assert!(r["loop"]["late_replies"].as_u64().unwrap() > 0);
}

/// One of `report.json → memory`'s per-minute series (kB).
fn per_minute(v: &serde_json::Value) -> Vec<u64> {
    v.as_array()
        .expect("a per-minute series")
        .iter()
        .map(|x| x.as_u64().expect("kB"))
        .collect()
}
