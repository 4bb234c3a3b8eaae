//! The 10-minute soak of the fault-injection issue: random delays and drops at 1 kHz for 600 s.
//! Not part of the default suite (it takes ten minutes); run it with
//! `cargo test --release -p maglev-tests --test soak -- --ignored --nocapture`.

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
        "delay@1-599:50us-1500us",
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
    eprintln!(
        "soak: rss after 1 s {base} kB, max {max} kB, end {end} kB; loop {}",
        r["loop"]
    );
    // No growth: the loop allocates nothing after start-up (a few pages of slack).
    assert!(
        max <= base + 1024,
        "resident memory grew from {base} kB to {max} kB"
    );
}
