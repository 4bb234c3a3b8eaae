//! The main job end to end: real plant and controller processes over real iceoryx2 shared
//! memory.

use maglev_tests::*;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(120);

fn short_run(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut cmd = plant();
    cmd.args(["run", "--spans", "3", "--quiet", "--out"])
        .arg(out)
        .args(extra);
    run_with_watchdog(cmd, LIMIT)
}

#[test]
fn a_short_realtime_run_completes_with_a_sane_report() {
    let _serial = serial();
    for (period_us, duration) in [("1000", "2"), ("100", "0.5")] {
        let out = scratch(&format!("rt-{period_us}"));
        let o = short_run(&out, &["--period-us", period_us, "--duration", duration]);
        assert!(o.status.success(), "{}", stderr(&o));
        let r = read_json(&out.join("report.json"));
        let l = &r["loop"];
        let period_ns = period_us.parse::<u64>().unwrap() * 1000;
        let cycles = (duration.parse::<f64>().unwrap() * 1e9 / period_ns as f64).round() as u64;
        assert_eq!(l["period_ns"], period_ns);
        assert_eq!(l["cycles"], cycles);
        for key in ["deadline_misses", "late_wakeups", "late_replies"] {
            assert!(l[key].is_u64(), "loop.{key} missing");
        }
        // The accounting is consistent.
        let misses = l["deadline_misses"].as_u64().unwrap();
        let own = l["misses_excluding_late_wakeups"].as_u64().unwrap();
        assert!(own <= misses && misses <= cycles);
        // The controller really answered (how many periods a shared VM makes it miss is the
        // benchmark's business, not a test's).
        let answered = l["round_trip_ns"]["count"].as_u64().unwrap();
        assert!(answered + misses >= cycles && answered * 10 > cycles, "{l}");
        let rt = &l["round_trip_ns"];
        for key in ["p50", "p90", "p99", "p999", "max", "mean"] {
            assert!(rt.get(key).is_some(), "round_trip_ns.{key} missing");
        }
        let p50 = rt["p50"].as_u64().unwrap();
        assert!(p50 > 0 && p50 < period_ns, "round trip p50 {p50} ns");
        assert!(l["wakeup_late_ns"]["p50"].is_u64());
        // The split adds up to about the round trip (same clock in both processes).
        let split: u64 = [
            "plant_to_controller_ns",
            "controller_compute_ns",
            "controller_to_plant_ns",
        ]
        .iter()
        .map(|k| l[*k]["p50"].as_u64().unwrap())
        .sum();
        assert!(
            split > 0 && split < 4 * p50 + 10_000,
            "split {split} vs p50 {p50}"
        );
        let p = &r["processes"];
        let (plant_pid, ctl_pid) = (
            p["plant_pid"].as_u64().unwrap() as u32,
            p["controller_pid"].as_u64().unwrap() as u32,
        );
        assert_ne!(plant_pid, ctl_pid);
        assert_eq!(p["plant_core"], 0);
        assert_eq!(p["controller_core"], 1);
        assert!(!process_alive(ctl_pid), "the controller outlived the plant");
        // Nothing was injected. A VM that stops the plant for a millisecond makes the loop
        // count a stall nobody injected (10 misses at 10 kHz): that is reported, as it should
        // be, and it must have ended.
        for f in r["faults"].as_array().unwrap() {
            assert!(f["injected"].is_null(), "{f}");
            assert_eq!(f["kind"], "controller_stalled", "{f}");
            assert!(f["recovered_at_s"].is_f64(), "{f}");
        }
        for key in ["a_v_max", "a_l_max", "gap_z_min", "gap_z_max", "contact"] {
            assert!(r["vehicle"].get(key).is_some(), "vehicle.{key} missing");
        }
        assert_eq!(r["vehicle"]["contact"], false);
        assert!(out.join("summary.json").exists() && out.join("timeseries.csv").exists());
        // The interval log is HdrHistogram's format, readable by its tools.
        let log = std::fs::read(out.join("latency.hlog")).unwrap();
        let intervals = hdrhistogram::serialization::interval_log::IntervalLogIterator::new(&log)
            .filter(|e| {
                matches!(
                    e,
                    Ok(hdrhistogram::serialization::interval_log::LogEntry::Interval(_))
                )
            })
            .count();
        assert!(intervals >= 5, "{intervals} histograms in latency.hlog");
    }
}

/// Runs `run --pace lockstep` and `simulate` with the same flags; both outputs must be equal.
fn lockstep_and_simulate(tag: &str, args: &[&str]) -> serde_json::Value {
    let out = scratch(&format!("lockstep-{tag}"));
    let sim = scratch(&format!("lockstep-sim-{tag}"));
    let mut cmd = plant();
    cmd.arg("run")
        .args(args)
        .args([
            "--pace",
            "lockstep",
            "--on-loss",
            "hold",
            "--quiet",
            "--out",
        ])
        .arg(&out);
    let lockstep = run_with_watchdog(cmd, LIMIT);
    let mut cmd = plant();
    cmd.arg("simulate")
        .args(args)
        .args(["--quiet", "--out"])
        .arg(&sim);
    let o = run_with_watchdog(cmd, LIMIT);
    // The same verdict from both: 0, or where the faults make the car touch 3 (or 4, its
    // iteration unconverged at the rail, or 7, the paper's car sunk through it), never an error.
    assert!(
        matches!(o.status.code(), Some(0 | 3 | 4 | 7)),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        lockstep.status.code(),
        o.status.code(),
        "{}",
        stderr(&lockstep)
    );
    for f in ["timeseries.csv", "summary.json"] {
        let (a, b) = (
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(sim.join(f)).unwrap(),
        );
        assert!(a.len() > 1000, "{f} is nearly empty");
        assert!(
            a == b,
            "{tag}: {f} of the lockstep run differs from simulate"
        );
    }
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["loop"]["pace"], "lockstep");
    r
}

#[test]
fn lockstep_equals_simulate_bit_for_bit() {
    let _serial = serial();
    let args = [
        "--spans",
        "6",
        "--vehicle",
        "mg1",
        "--seed",
        "7",
        "--record-spans",
        "1,6",
    ];
    let r = lockstep_and_simulate("plain", &args);
    assert_eq!(r["loop"]["deadline_misses"], 0);
    // An emulated delay of one and a half periods, jitter, drops and a stall: the same run
    // in both, from the seed.
    let faults = [
        "--command-delay-us",
        "1500",
        "--fault",
        "jitter@0.5-1.5:800us",
        "--fault",
        "drop@1-1.5:0.2",
        "--fault",
        "stall@2:30ms",
    ];
    let r = lockstep_and_simulate("faults", &[&args[..], &faults[..]].concat());
    let l = &r["loop"];
    assert!(l["late_applied"].as_u64().unwrap() > 1000, "{l}");
    assert!(l["deadline_misses"].as_u64().unwrap() >= 30 + 50, "{l}");
    // Repetition, wrong sequence, insertion and an overrun: emulated the same in both.
    let r = lockstep_and_simulate("sequence", &[&args[..], &SEQUENCE_FAULTS[..]].concat());
    let l = &r["loop"];
    assert!(l["duplicate_commands"].as_u64().unwrap() > 20, "{l}");
    assert_eq!(l["out_of_order_commands"], 50, "{l}");
}

#[test]
fn a_controller_built_against_another_layout_is_refused() {
    let _serial = serial();
    let alt = alt_layout_controller();
    let out = scratch("alt-layout");
    let id = run_id("alt-layout");
    let mut cmd = plant();
    cmd.args(["run", "--spans", "2", "--duration", "1", "--quiet"])
        .args(["--run-id", &id, "--out"])
        .arg(&out)
        .arg("--controller-bin")
        .arg(alt);
    let o = run_with_watchdog(cmd, LIMIT);
    let err = stderr(&o);
    assert!(!o.status.success(), "a mismatched controller was accepted");
    assert!(err.contains("layout"), "{err}");
    // Both sides say so: the plant names both hashes, the controller says it was refused.
    assert!(err.contains("refused a controller"), "{err}");
    assert!(
        err.contains("maglev-controller: refused by the plant"),
        "{err}"
    );
    assert!(!out.join("report.json").exists());
    assert_eq!(
        leftovers_of(&id),
        Vec::<String>::new(),
        "a refusal left files"
    );
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let _serial = serial();
    // Two lockstep runs with different scenarios at the same time; each must equal its own
    // offline result (cross-talk would mix their commands).
    let mut runs = Vec::new();
    for seed in ["11", "12"] {
        let out = scratch(&format!("twin-{seed}"));
        let mut cmd = plant();
        cmd.args([
            "run", "--spans", "3", "--seed", seed, "--pace", "lockstep", "--no-pin", "--quiet",
        ])
        .args(["--run-id", &run_id(&format!("twin{seed}")), "--out"])
        .arg(&out);
        runs.push((seed, out, start(cmd)));
    }
    for (seed, out, child) in runs {
        let (status, err) = finish(child, LIMIT);
        assert!(status.success(), "run {seed}: {err}");
        let sim = scratch(&format!("twin-sim-{seed}"));
        let mut cmd = plant();
        cmd.args([
            "simulate", "--spans", "3", "--seed", seed, "--quiet", "--out",
        ])
        .arg(&sim);
        assert!(run_with_watchdog(cmd, LIMIT).status.success());
        assert!(
            std::fs::read(out.join("timeseries.csv")).unwrap()
                == std::fs::read(sim.join("timeseries.csv")).unwrap(),
            "run {seed} was disturbed by the other"
        );
    }
}

#[test]
fn a_real_delay_and_its_emulation_agree_on_the_car() {
    let _serial = serial();
    // 600 µs at a 1 ms period: the paper's MG-2 near its delay margin (0.70 ms predicted), so the
    // delay shapes the response. Real: the controller holds every reply back; emulated: the plant
    // delays each in simulated time.
    // The alignment irregularity on, so that a_l,max is the rail's and not the noise floor of
    // a lateral loop with nothing to do (0.007 m/s², which the machine's jitter moves by 8 %).
    let base = [
        "--spans",
        "3",
        "--duration",
        "3",
        "--lateral-irregularity",
        "--quiet",
    ];
    // Near the margin a machine that stalls the plant (overruns: whole periods lost) pushes the
    // loop past it, and the car then says nothing about the delay: such a run is repeated (up
    // to three times; each attempt printed), never counted.
    let real = scratch("delay-real");
    let mut attempts = Vec::new();
    loop {
        let _ = std::fs::remove_dir_all(&real);
        let mut cmd = plant();
        cmd.arg("run")
            .args(base)
            .args(["--fault", "delay@0-3:600us", "--out"])
            .arg(&real);
        let o = run_with_watchdog(cmd, LIMIT);
        let overruns = read_json(&real.join("report.json"))["loop"]["overruns"]
            .as_u64()
            .unwrap();
        attempts.push(overruns);
        if overruns <= 30 {
            assert!(o.status.success(), "{}", stderr(&o));
            break;
        }
        assert!(
            attempts.len() < 3,
            "the machine stalled the plant in every attempt (overruns {attempts:?} of 3000 periods)"
        );
    }
    eprintln!("real-time attempts, overruns each: {attempts:?}");
    let emulated = scratch("delay-emulated");
    let mut cmd = plant();
    cmd.arg("run")
        .args(base)
        .args(["--pace", "lockstep", "--command-delay-us", "600", "--out"])
        .arg(&emulated);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let (r, e) = (
        read_json(&real.join("report.json")),
        read_json(&emulated.join("report.json")),
    );
    let rt = &r["loop"]["round_trip_ns"];
    eprintln!(
        "real round trip with the 600 µs delay: p50 {} µs, p99 {} µs, max {} µs; late replies {}",
        rt["p50"].as_f64().unwrap() / 1e3,
        rt["p99"].as_f64().unwrap() / 1e3,
        rt["max"].as_f64().unwrap() / 1e3,
        r["loop"]["late_replies"]
    );
    assert_eq!(r["vehicle"]["contact"], false);
    let gap0 = 0.020;
    for (key, excursion) in [
        ("a_v_max", false),
        ("a_l_max", false),
        ("gap_z_min", true),
        ("gap_z_max", true),
    ] {
        let (a, b) = (
            r["vehicle"][key].as_f64().unwrap(),
            e["vehicle"][key].as_f64().unwrap(),
        );
        // Gaps are compared by their excursion from nominal.
        let (a, b) = if excursion {
            ((a - gap0).abs(), (b - gap0).abs())
        } else {
            (a, b)
        };
        let err = (a - b).abs() / b;
        eprintln!("{key}: real {a:.6} emulated {b:.6} ({:.2} %)", err * 100.0);
        assert!(err < 0.05, "{key}: real {a} vs emulated {b}");
    }
}
