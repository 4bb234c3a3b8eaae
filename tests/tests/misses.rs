//! Every missed period explained: each cause injected on purpose — a plant-side delay, a
//! controller stall, a period below the plant's own work, a controller that computes long — is
//! found attributed to it in `report.json → loop.misses_by_cause` and `misses.csv`, every miss
//! once; and a controller whose stamps are absent, zero or impossible gets unknown legs, counted,
//! never a panic or a negative duration.

use maglev_tests::*;
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(120);

/// The paper's car, contact allowed, may fly (0), go unconverged (4), lose its controller (5) or
/// sink through its rail once it has touched (7): each a crossing whose periods are explained.
fn crossed(code: Option<i32>) -> bool {
    matches!(code, Some(0 | 4 | 5 | 7))
}

/// `misses.csv` as (period, t_s, cause, row) with the header checked.
fn misses_csv(out: &Path) -> Vec<(u64, f64, String, String)> {
    let text = std::fs::read_to_string(out.join("misses.csv")).expect("misses.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("period,t_s,cause,reply,wake_late_us,plant_work_us,plant_to_controller_us,controller_compute_us,controller_to_plant_us,round_trip_us,reply_after_us")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 11, "{l}");
            for v in &f[4..] {
                // A leg is a duration or unknown (empty): never negative.
                assert!(
                    v.is_empty() || v.parse::<f64>().is_ok_and(|x| x >= 0.0),
                    "{l}"
                );
            }
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[2].to_string(),
                l.to_string(),
            )
        })
        .collect()
}

/// The report's causes, checked to account for every miss, each once, and to agree with
/// misses.csv row by row.
fn causes(out: &Path) -> (Value, Vec<(u64, f64, String, String)>) {
    let r = read_json(&out.join("report.json"));
    let l = &r["loop"];
    let by = l["misses_by_cause"].as_object().expect("misses_by_cause");
    let sum: u64 = by.values().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(sum, l["deadline_misses"].as_u64().unwrap(), "{l}");
    let rows = misses_csv(out);
    assert_eq!(rows.len() as u64, sum, "a row per miss");
    for (cause, n) in by {
        let in_csv = rows.iter().filter(|r| &r.2 == cause).count() as u64;
        assert_eq!(in_csv, n.as_u64().unwrap(), "{cause}");
    }
    let mut periods: Vec<u64> = rows.iter().map(|r| r.0).collect();
    periods.dedup();
    assert_eq!(periods.len(), rows.len(), "each period once, in order");
    (r, rows)
}

fn run(name: &str, args: &[&str]) -> (Value, Vec<(u64, f64, String, String)>) {
    let out = scratch(name);
    let mut cmd = plant();
    // Real-time scheduling (paced controller) so that the injected cause, not a busy machine's,
    // is what the run shows; without root it runs on the default scheduler all the same.
    cmd.args([
        "run",
        "--spans",
        "3",
        "--quiet",
        "--allow-contact",
        "--rt",
        "--dma-latency",
    ])
    .arg("--out")
    .arg(&out)
    .args(args);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(crossed(o.status.code()), "{name}: {}", stderr(&o));
    causes(&out)
}

/// Of the rows within [from, to) s, the share attributed to `cause`.
fn share(rows: &[(u64, f64, String, String)], from: f64, to: f64, cause: &str) -> (usize, f64) {
    let inside: Vec<_> = rows.iter().filter(|r| r.1 >= from && r.1 < to).collect();
    let hit = inside.iter().filter(|r| r.2 == cause).count();
    (inside.len(), hit as f64 / inside.len().max(1) as f64)
}

#[test]
fn a_plant_side_delay_and_a_stall_are_the_faults_doing() {
    let _serial = serial();
    // Every reply in [0.5, 1.0) held back 2 ms by the plant: 500 misses, the fault's — but for
    // a period or two in which this shared VM kept the controller from answering at all
    // (`no_reply`: measured once, 4 of 500), which are the machine's and named as such.
    let (_, rows) = run(
        "delay",
        &["--duration", "1.5", "--fault", "delay@0.5-1.0:2ms"],
    );
    let (n, s) = share(&rows, 0.5, 1.0, "controller_fault");
    let (_, machine) = share(&rows, 0.5, 1.0, "no_reply");
    assert!(
        n >= 450 && s >= 0.98 && s + machine == 1.0,
        "{n} misses in the window, {s} the fault's, {machine} without any reply"
    );
    // The controller stopped (SIGSTOP) for 200 ms: its misses are the fault's.
    let (_, rows) = run(
        "stall",
        &["--duration", "1.5", "--fault", "stall@0.5:200ms"],
    );
    let (n, s) = share(&rows, 0.5, 0.7, "controller_fault");
    assert!(
        n >= 150 && s == 1.0,
        "{n} misses in the stall, {s} the fault's"
    );
}

#[test]
fn a_period_below_the_plants_own_work_is_the_plants_overrun() {
    let _serial = serial();
    // 3 µs periods for a step of ~3 µs (3 spans) before its bookkeeping and the round trip:
    // the plant cannot keep its schedule.
    let (r, rows) = run(
        "overrun",
        &["--duration", "0.03", "--period-us", "3", "--allow-overrun"],
    );
    let l = &r["loop"];
    assert!(l["deadline_misses"].as_u64().unwrap() > 100, "{l}");
    let (n, s) = share(&rows, 0.0, 1.0, "plant_overran");
    assert!(s > 0.5, "{n} misses, {s} of them the plant's overrun: {l}");
}

/// Runs the plant with the tests' flawed controller attached by hand.
fn run_external(
    name: &str,
    controller: &[&str],
    extra: &[&str],
) -> (Value, Vec<(u64, f64, String, String)>) {
    let out = scratch(name);
    let id = run_id(name);
    let mut cmd = plant();
    cmd.args([
        "run",
        "--spans",
        "3",
        "--quiet",
        "--allow-contact",
        "--duration",
        "1",
    ])
    .args(["--rt", "--dma-latency"])
    .args(["--controller", "external", "--run-id", &id, "--out"])
    .arg(&out)
    .args(extra);
    let plant = start(cmd);
    let mut c = Command::new(env!("CARGO_BIN_EXE_test-controller"));
    c.args(["--run-id", &id, "--core", "1", "--rt"])
        .args(controller)
        .env("IOX2_LOG_LEVEL", "Error");
    let ctl = start(c);
    let (status, err) = finish(plant, LIMIT);
    let (cstatus, cerr) = finish(ctl, LIMIT);
    assert!(crossed(status.code()), "{name}: {err}");
    assert!(cstatus.success(), "{name}: the test controller: {cerr}");
    assert!(leftovers_of(&id).is_empty());
    causes(&out)
}

#[test]
fn a_controller_that_computes_long_is_blamed_for_it() {
    let _serial = serial();
    // 700 µs of compute against a 500 µs deadline at 1 kHz: every reply is late, and says so
    // in its own stamps (the controller still sleeps 30 % of each period, never throttled).
    let (r, rows) = run_external("slow", &["--compute-us", "700"], &["--deadline-us", "500"]);
    let l = &r["loop"];
    assert!(l["deadline_misses"].as_u64().unwrap() > 900, "{l}");
    let (n, s) = share(&rows, 0.0, 2.0, "controller_compute");
    assert!(
        s > 0.9,
        "{n} misses, {s} of them the controller's compute: {l}"
    );
    let late = rows.iter().find(|r| r.2 == "controller_compute").unwrap();
    assert!(late.3.contains(",late,"), "{}", late.3);
}

#[test]
fn stamps_that_are_absent_in_the_future_or_reversed_are_unknown_legs_counted() {
    let _serial = serial();
    for stamps in ["zero", "future", "reversed"] {
        let (r, _) = run_external(&format!("stamps-{stamps}"), &["--stamps", stamps], &[]);
        let l = &r["loop"];
        let answered = l["round_trip_ns"]["count"].as_u64().unwrap();
        assert!(answered > 900, "{stamps}: {l}");
        // Every answered command's stamps were distrusted, and no leg was made up from them.
        assert_eq!(
            l["unknown_stamps"].as_u64().unwrap(),
            answered,
            "{stamps}: {l}"
        );
        for leg in [
            "plant_to_controller_ns",
            "controller_compute_ns",
            "controller_to_plant_ns",
        ] {
            assert_eq!(l[leg]["count"], 0, "{stamps}: {leg}: {l}");
        }
        // The commands themselves were valid: the car flew on them.
        assert_eq!(r["vehicle"]["contact"], false, "{stamps}");
    }
}
