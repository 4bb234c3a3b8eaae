//! The `maglev-plant` command line: outputs of a good run, and bad input refused cleanly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn plant() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_maglev-plant"));
    c.env("IOX2_LOG_LEVEL", "Error");
    c
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    plant().args(args).output().expect("maglev-plant runs")
}

/// A bad input: non-zero exit, a message that names the problem, and nothing written: the
/// directory's earlier summary.json (a marker `{}`) is neither replaced nor removed.
fn refused(args: &[&str], out: &Path, expect_in_message: &str) {
    let mut all = vec!["simulate", "--out", out.to_str().unwrap(), "--quiet"];
    all.extend_from_slice(args);
    let o = run(&all);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert!(
        stderr.contains(expect_in_message),
        "{args:?}: message does not mention '{expect_in_message}': {stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "{}",
        "{args:?} touched summary.json"
    );
    assert!(
        !out.join("timeseries.csv").exists(),
        "{args:?} left a timeseries.csv"
    );
}

#[test]
fn a_short_run_writes_its_outputs_and_can_be_repeated_from_its_scenario() {
    let out = scratch("good");
    let o = run(&[
        "simulate",
        "--out",
        out.to_str().unwrap(),
        "--spans",
        "3",
        "--duration",
        "1.5",
        "--record-spans",
        "1,3",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in ["a_v_max", "a_l_max", "gap_z_min", "gap_z_max", "contact"] {
        assert!(
            summary["vehicle"].get(key).is_some(),
            "summary lacks vehicle.{key}"
        );
    }
    for key in [
        "uz_mid_max",
        "az_mid_max",
        "uy_mid_max",
        "uy_rel_mid_max",
        "ay_mid_max",
    ] {
        assert!(
            summary["spans"]["1"].get(key).is_some(),
            "summary lacks spans.1.{key}"
        );
    }
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("t_s,") && header.contains("span3_uy_rel_mid_m"));
    assert_eq!(csv.lines().count(), 1 + 1501, "a row per step plus t = 0");
    assert!(!out.join("timeseries.csv.partial").exists());

    // The written scenario repeats the run exactly.
    let again = scratch("again");
    let o = run(&[
        "simulate",
        "--scenario",
        out.join("scenario.toml").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("summary.json")).unwrap(),
        std::fs::read(again.join("summary.json")).unwrap()
    );
    assert_eq!(
        std::fs::read(out.join("timeseries.csv")).unwrap(),
        std::fs::read(again.join("timeseries.csv")).unwrap()
    );
}

#[test]
fn bad_input_is_refused_with_a_message_that_names_it() {
    let out = scratch("bad");
    // An earlier run's results: bad input must leave them alone.
    std::fs::write(out.join("summary.json"), "{}").unwrap();
    refused(&["--vehicle", "mg3"], &out, "mg3");
    refused(&["--magnets", "0"], &out, "K = 0");
    refused(&["--magnets", "33"], &out, "K = 33");
    refused(&["--speed-kmh", "0"], &out, "speed_kmh");
    refused(&["--speed-kmh", "-10"], &out, "speed_kmh");
    refused(&["--dt", "0"], &out, "dt_s");
    refused(&["--dt", "-0.001"], &out, "dt_s");
    refused(&["--pga-gal", "-1"], &out, "PGA");
    refused(&["--wave-speed", "fast"], &out, "fast");
    refused(&["--command-timing", "sometimes"], &out, "sometimes");
    refused(&["--command-delay-us=-5"], &out, "command-delay-us");
    refused(&["--fault", "kill@1"], &out, "real controller process");
    refused(
        &["--fault", "jitter@1-2"],
        &out,
        "jitter needs an amplitude",
    );
    refused(
        &["--ground-motion", "/nonexistent/record.AT2"],
        &out,
        "/nonexistent/record.AT2",
    );
    let bad = out.join("bad.AT2");
    std::fs::write(
        &bad,
        "PEER\nx\nACCELERATION IN G\nNPTS= 3, DT= 0.01 SEC\n0.1 zz 0.3\n",
    )
    .unwrap();
    refused(&["--ground-motion", bad.to_str().unwrap()], &out, "bad.AT2");
    let scen = out.join("s.toml");
    std::fs::write(&scen, "speed = 3\n").unwrap();
    refused(&["--scenario", scen.to_str().unwrap()], &out, "speed");
}

#[test]
fn params_prints_the_derived_parameters() {
    let o = run(&["params", "--vehicle", "mg1", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let get = |k: &str| p[k].as_f64().unwrap_or_else(|| panic!("params lacks {k}"));
    assert_eq!(get("M0"), 21_000.0);
    assert!((get("Psi0") / 1.5e6 - 1.0).abs() < 1e-3);
    assert!((get("f_v1") - 5.0).abs() < 0.01);
    assert!((get("f_L1") - 49.67).abs() < 0.05);
    assert!((get("gamma_z0") - 1250.0).abs() < 1e-9);
    for k in ["kappa0", "Gamma0", "Upsilon0"] {
        assert!(get(k) > 0.0);
    }
    let o = run(&["params", "--vehicle", "mg1"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("Psi0"));
}

#[test]
fn contract_json_gives_what_a_client_is_generated_from() {
    let o = run(&["contract", "--json", "--run-id", "lab1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        c["layout_hash"],
        format!("{:016x}", maglev_shared::layout::LAYOUT_HASH)
    );
    assert_eq!(
        c["protocol_version"],
        maglev_shared::contract::PROTOCOL_VERSION
    );
    assert_eq!(c["iceoryx2_prefix"], "mglv_lab1_");
    let services = c["services"].as_array().unwrap();
    let command = services.iter().find(|s| s["channel"] == "command").unwrap();
    assert_eq!(command["service"], "maglev/lab1/command");
    assert_eq!(command["subscriber_buffer"], 8);
    let layouts = c["layouts"].as_array().unwrap();
    let sample = layouts.iter().find(|l| l["name"] == "StateSample").unwrap();
    assert_eq!(sample["type_name"], "maglev::StateSample");
    let car = sample["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "car")
        .unwrap();
    assert_eq!(
        (car["offset"].as_u64(), car["type"].as_str()),
        (Some(40), Some("CarSample"))
    );
    assert_eq!(
        layouts.len(),
        12,
        "Hello, Welcome, MagnetSample, CarSample, StateSample, Command, ControllerSetup, FaultDirective, DatagramHeader, PeriodPhases, CarTelemetry, Telemetry"
    );
    // Over UDP: every kind of datagram, each under 1 400 bytes with 16 magnets.
    let datagrams = c["datagrams"].as_array().unwrap();
    assert_eq!(datagrams.len(), 6);
    let state = datagrams.iter().find(|d| d["kind"] == "UDP_STATE").unwrap();
    assert_eq!(state["payload"], "StateSample");
    assert_eq!(state["length_16"], 24 + 104 + 16 * 40);
    assert!(datagrams
        .iter()
        .all(|d| d["length_max"].as_u64().unwrap() < 1400));
}
