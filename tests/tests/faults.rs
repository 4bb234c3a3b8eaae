//! Fault injection with real processes and real signals: each fault kind's detection, counts and
//! timeline in report.json, degraded operation, and nothing lost.

use maglev_tests::*;
use serde_json::Value;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(120);

/// A 2 s run over 3 spans at 1 kHz with the given faults and extra flags, which must end with
/// one of the exit statuses `codes` (the verdict: 0 flying, 3 contact, 4 unconverged, 5
/// controller lost for good). A delay or drop past the paper's margins may make the car touch:
/// those runs allow contact (they are about the counts), and touching may leave a few steps
/// unconverged (4) or sink the paper's car (it has no skids) through its rail (7).
fn run_faults(
    name: &str,
    faults: &[&str],
    extra: &[&str],
    codes: &[i32],
) -> (Value, std::path::PathBuf) {
    let out = scratch(name);
    let mut cmd = plant();
    cmd.args(["run", "--spans", "3", "--duration", "2", "--quiet", "--out"])
        .arg(&out)
        .args(extra);
    for f in faults {
        cmd.args(["--fault", f]);
    }
    let o = run_with_watchdog(cmd, LIMIT);
    let code = o.status.code().unwrap_or(-1);
    assert!(codes.contains(&code), "{name}: exit {code}: {}", stderr(&o));
    let r = read_json(&out.join("report.json"));
    // Nothing lost: every period ran and is in the time history, whatever the controller did.
    assert_eq!(r["loop"]["cycles"], 2000, "{name}");
    assert_eq!(r["ended"], "completed");
    let rows = std::fs::read_to_string(out.join("timeseries.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(
        rows,
        1 + 2001,
        "{name}: a row per period plus t = 0 and the header"
    );
    // No orphan: the controller(s) ended with the plant.
    let id = r["run_id"].as_str().unwrap().to_string();
    assert!(
        processes_with(&id).is_empty(),
        "{name}: a process of run {id} outlived the plant"
    );
    // No stale iceoryx2 files of the run.
    let left = leftovers_of(&id);
    assert!(left.is_empty(), "{name}: stale shared memory {left:?}");
    (r, out)
}

#[test]
fn a_killed_controller_is_detected_within_two_periods_and_the_backup_law_takes_over() {
    let _serial = serial();
    let (r, out) = run_faults("kill", &["kill@1"], &[], &[5]);
    let f = fault_record(&r, "kill@1");
    assert_eq!(f["kind"], "controller_lost");
    assert!(f["detection_periods"].as_u64().unwrap() <= 2, "{f}");
    assert!(
        f["detection_latency_ns"].as_u64().unwrap() <= 5_000_000,
        "{f}"
    );
    assert_eq!(f["recovered_at_s"], Value::Null, "nobody restarted it");
    let l = &r["loop"];
    // Held for 20 ms, then the plant-side backup law for the rest of the run.
    assert!(l["held_periods"].as_u64().unwrap() >= 19);
    assert!(l["backup_periods"].as_u64().unwrap() > 900);
    assert_eq!(
        r["vehicle"]["contact"], false,
        "the backup law lost the car"
    );
    // A plot of gap and voltage around the fault.
    let svg = std::fs::read_to_string(out.join("fault-1-controller_lost.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("kill@1"));
}

#[test]
fn a_restarted_controller_attaches_mid_run_and_takes_control_back() {
    let _serial = serial();
    let (r, _) = run_faults("restart", &["kill@0.8", "restart@1.2"], &[], &[0]);
    let kill = fault_record(&r, "kill@0.8");
    let restart = fault_record(&r, "restart@1.2");
    assert_eq!(restart["kind"], "controller_restart");
    assert_eq!(r["loop"]["controller_restarts"], 1);
    // Recovered on the new controller's first valid command, soon after its start.
    let recovered = kill["recovered_at_s"].as_f64().expect("the kill recovered");
    assert!((1.2..1.5).contains(&recovered), "{kill}");
    assert!(
        restart["detection_latency_ns"].as_u64().unwrap() < 500_000_000,
        "{restart}"
    );
    eprintln!(
        "restart: first applied command {} ms after the new process started",
        restart["detection_latency_ns"].as_u64().unwrap() as f64 / 1e6
    );
}

#[test]
fn a_stalled_controller_is_caught_by_the_deadlines_alone() {
    let _serial = serial();
    // Stopped by the plant (SIGSTOP … SIGCONT: any controller), or stalling on a directive.
    for side in ["plant", "controller"] {
        let (r, _) = run_faults(
            &format!("stall-{side}"),
            &["stall@1:100ms"],
            &["--fault-side", side],
            &[0],
        );
        let f = fault_record(&r, "stall@1:100000us");
        assert_eq!(f["kind"], "controller_stalled", "{side}");
        assert_eq!(
            (f["side"].as_str(), f["acted"].as_bool()),
            (Some(side), Some(true))
        );
        assert!(f["detection_periods"].as_u64().unwrap() <= 2, "{f}");
        // About 100 periods unanswered (100 ms of wall clock: fewer if the machine made the
        // loop skip periods), then control back.
        let events = f["events"].as_u64().unwrap();
        assert!((40..=200).contains(&events), "{f}");
        let recovered = f["recovered_at_s"].as_f64().unwrap();
        assert!((1.03..1.5).contains(&recovered), "{f}");
        assert_eq!(
            r["loop"]["controller_restarts"], 0,
            "the same process came back"
        );
    }
}

#[test]
fn a_fault_that_never_acted_says_so_and_is_not_credited_with_misses() {
    let _serial = serial();
    // A drop of probability 1e-4 over ten periods: the seed's draws drop nothing, so whatever
    // the machine misses meanwhile is not the fault's.
    let (r, _) = run_faults("never-acted", &["drop@1-1.01:0.0001"], &[], &[0]);
    let f = fault_record(&r, "drop@1-1.01:0.0001");
    assert_eq!(f["acted"], false, "{f}");
    assert_eq!(f["events"], 0, "{f}");
    assert_eq!(f["kind"], "undetected", "{f}");
    assert_eq!(f["side"], "plant");
}

#[test]
fn late_replies_act_when_they_arrive_or_are_discarded_under_period_start() {
    let _serial = serial();
    // 1.5 ms at a 1 ms period: every reply in the window misses its deadline.
    let (r, _) = run_faults(
        "delay",
        &["delay@1-1.2:1500us"],
        &["--allow-contact"],
        &[0, 4, 7],
    );
    let f = fault_record(&r, "delay@1-1.2:1500us");
    assert_eq!(f["kind"], "late_replies");
    let l = &r["loop"];
    assert!(l["late_replies"].as_u64().unwrap() >= 100, "{l}");
    assert!(l["deadline_misses"].as_u64().unwrap() >= 190, "{l}");
    assert!(f["recovered_at_s"].as_f64().unwrap() >= 1.2);
    // `arrival` (the default): they act on arrival, none older than one applied.
    assert_eq!(l["command_timing"], "arrival");
    assert!(l["late_applied"].as_u64().unwrap() >= 100, "{l}");
    assert_eq!(
        l["late_applied"].as_u64().unwrap() + l["late_discarded"].as_u64().unwrap(),
        l["late_replies"].as_u64().unwrap(),
        "{l}"
    );
    // A slow controller is not a lost one: no fallback to the backup law.
    assert_eq!(l["backup_periods"], 0, "{l}");
    // `period-start`: today's semantics, every late reply discarded.
    let (r, _) = run_faults(
        "delay-period-start",
        &["delay@1-1.2:1500us"],
        &["--command-timing", "period-start", "--allow-contact"],
        &[0, 4, 7],
    );
    let l = &r["loop"];
    assert_eq!(l["command_timing"], "period-start");
    assert_eq!(l["late_applied"], 0, "{l}");
    assert_eq!(l["late_discarded"], l["late_replies"], "{l}");
    // A delay well inside the deadline is absorbed: no systematic misses in its 200 periods
    // (a loaded machine may still cause a few of its own).
    let (r, _) = run_faults("small-delay", &["delay@1-1.2:100us-300us"], &[], &[0]);
    let f = fault_record(&r, "delay@1-1.2:100us-300us");
    // The plant held back every reply of the window that came (it knows each: a period the
    // machine made the controller miss has none to hold back); few came in late.
    assert!((180..=200).contains(&f["events"].as_u64().unwrap()), "{f}");
    assert!(
        r["loop"]["late_replies"].as_u64().unwrap() < 50,
        "{}",
        r["loop"]
    );
}

#[test]
fn dropped_replies_are_misses_of_about_the_asked_probability() {
    let _serial = serial();
    let (r, _) = run_faults(
        "drop",
        &["drop@1-1.5:0.5"],
        &["--allow-contact"],
        &[0, 4, 7],
    );
    let f = fault_record(&r, "drop@1-1.5:0.5");
    assert_eq!(f["kind"], "dropped_replies");
    let events = f["events"].as_u64().unwrap();
    assert!(
        (180..=320).contains(&events),
        "{events} drops of 500 at p = 0.5"
    );
}

#[test]
fn corrupt_commands_are_rejected_and_the_car_is_unharmed() {
    let _serial = serial();
    let (r, _) = run_faults("corrupt", &["corrupt@1-1.1"], &[], &[0]);
    let f = fault_record(&r, "corrupt@1-1.1");
    assert_eq!(f["kind"], "rejected_commands");
    let rejected = r["loop"]["rejected_commands"].as_u64().unwrap();
    // Every reply of the window is rejected (unless the machine made it late instead).
    assert!((50..=101).contains(&rejected), "{rejected} rejected of 100");
    assert_eq!(f["detection_periods"], 0);
    assert_eq!(r["vehicle"]["contact"], false);
    assert!(r["vehicle"]["gap_z_min"].as_f64().unwrap() > 0.005);
}

#[test]
fn with_zero_voltage_on_loss_the_car_drops_onto_its_skids() {
    let _serial = serial();
    let (r, _) = run_faults("zero", &["kill@1"], &["--on-loss", "zero"], &[3]);
    let f = fault_record(&r, "kill@1");
    assert_eq!(f["kind"], "controller_lost");
    assert_eq!(f["contact"], true, "{f}");
    let first = r["vehicle"]["first_contact_s"].as_f64().unwrap();
    // Free fall through 20 mm takes 64 ms, plus the coil's decay: well under 0.2 s.
    assert!((1.03..1.2).contains(&first), "contact at {first} s");
    assert!(r["loop"]["zero_periods"].as_u64().unwrap() > 900);
}

#[test]
fn faults_can_come_from_the_scenario_file() {
    let _serial = serial();
    let dir = scratch("scenario-faults-input");
    let file = dir.join("s.toml");
    std::fs::write(&file, "faults = [\"corrupt@0.5-0.6\"]\n").unwrap();
    let (r, out) = run_faults(
        "scenario-faults",
        &["kill@1.5"],
        &["--scenario", file.to_str().unwrap()],
        &[5],
    );
    assert_eq!(r["faults"].as_array().unwrap().len(), 2);
    let written = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(
        written.contains("corrupt@0.5-0.6") && written.contains("kill@1.5"),
        "{written}"
    );
    // A bad fault spec is refused before anything runs.
    let mut cmd = plant();
    cmd.args(["run", "--fault", "explode@1", "--out"])
        .arg(dir.join("bad"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("unknown fault kind"), "{}", stderr(&o));
}

/// The communication faults of ISO 26262-6 Annex D the rig adds (repetition, wrong sequence,
/// insertion, an execution-time overrun), carried out by the plant and by the built-in
/// controller: each detected as what it is, each in its timeline, the car (the EMS on hold)
/// flying through them.
#[test]
fn repetition_reordering_insertion_and_overrun_are_detected_on_either_side() {
    let _serial = serial();
    let faults = [
        "repeat@0.5-0.52",
        "reorder@0.8-0.9",
        "insert@1.1-1.3:300",
        "overrun@1.5-1.6:1500us",
    ];
    for side in ["plant", "controller"] {
        let (r, _) = run_faults(
            &format!("sequence-faults-{side}"),
            &faults,
            &["--model", "ems", "--on-loss", "hold", "--fault-side", side],
            &[0],
        );
        let l = &r["loop"];
        // 20 repeated replies, ~60 inserted ones: each a duplicate, never applied.
        let dups = l["duplicate_commands"].as_u64().unwrap();
        assert!((60..=110).contains(&dups), "{side}: {l}");
        // 50 pairs swapped: the first of each arrives after the second.
        assert_eq!(l["out_of_order_commands"], 50, "{side}: {l}");
        let kinds: Vec<(&str, &str)> = faults
            .iter()
            .map(|f| {
                let e = fault_record(&r, f);
                assert_eq!(e["acted"], true, "{side} {f}: {e}");
                assert_eq!(e["side"], side, "{side} {f}: {e}");
                (*f, e["kind"].as_str().unwrap())
            })
            .collect();
        assert_eq!(
            kinds.iter().map(|k| k.1).collect::<Vec<_>>(),
            [
                "duplicate_commands",
                "out_of_order_replies",
                "duplicate_commands",
                "deadline_misses"
            ],
            "{side}: {kinds:?}"
        );
    }
}

/// An inserted command is never obeyed: the car's whole time history with insertions is the
/// one without, bit for bit (in simulated time, where a run is repeatable).
#[test]
fn inserted_commands_change_nothing_in_the_cars_motion() {
    let dir = scratch("insert-nothing");
    let args = [
        "--model",
        "ems",
        "--spans",
        "3",
        "--duration",
        "1",
        "--quiet",
    ];
    for (name, extra) in [
        ("with", &["--fault", "insert@0-1:1000"][..]),
        ("without", &[][..]),
    ] {
        let mut cmd = plant();
        cmd.arg("simulate")
            .args(args)
            .args(extra)
            .arg("--out")
            .arg(dir.join(name));
        let o = run_with_watchdog(cmd, LIMIT);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let ts = |n: &str| std::fs::read(dir.join(n).join("timeseries.csv")).unwrap();
    assert!(ts("with") == ts("without"), "an inserted command acted");
}
