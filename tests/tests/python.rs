//! A controller in another language, from the documents alone: examples/python/controller.py on
//! PyPI's iceoryx2 0.10.0 binding, in a virtual environment this test makes (and reuses), run
//! by the real plant as its controller. In lockstep it must reproduce `simulate` (within 1e-9
//! relative on every summary figure; it does bit for bit), for both models; in real time at
//! 1 kHz it must keep the car flying for 5 s.

use maglev_tests::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(300);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The virtual environment's python, with iceoryx2 0.10.0 installed (made on first use).
fn python() -> &'static PathBuf {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| python_venv("python-venv", "iceoryx2", &["iceoryx2==0.10.0"]))
}

/// A wrapper the plant starts as its controller (`--controller-bin`), passing its flags on,
/// with the plant's contract to check the example's layouts against.
fn controller_bin(dir: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let contract = dir.join("contract.json");
    let o = plant().args(["contract", "--json"]).output().unwrap();
    assert!(o.status.success());
    std::fs::write(&contract, &o.stdout).unwrap();
    let script = root().join("examples/python/controller.py");
    let bin = dir.join("py-controller");
    std::fs::write(
        &bin,
        format!(
            "#!/bin/sh\nexec {} {} --contract {} \"$@\"\n",
            python().display(),
            script.display(),
            contract.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

fn figures(v: &serde_json::Value, path: String, out: &mut Vec<(String, f64)>) {
    match v {
        serde_json::Value::Number(n) => out.push((path, n.as_f64().unwrap())),
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                figures(x, format!("{path}.{k}"), out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                figures(x, format!("{path}[{i}]"), out);
            }
        }
        _ => {}
    }
}

/// The Python controller in lockstep and `simulate` with the same flags: every summary figure
/// the same (within 1e-9 relative; it is bit for bit), the time history byte for byte.
fn lockstep_matches_simulate(tag: &str, args: &[&str]) -> serde_json::Value {
    let dir = scratch(&format!("python-{tag}"));
    let bin = controller_bin(&dir);
    let mut cmd = plant();
    cmd.arg("run")
        .args(args)
        .args(["--quiet", "--pace", "lockstep", "--controller-bin"])
        .arg(&bin)
        .arg("--out")
        .arg(dir.join("lockstep"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{tag}: {}", stderr(&o));
    let mut cmd = plant();
    cmd.arg("simulate")
        .args(args)
        .arg("--quiet")
        .arg("--out")
        .arg(dir.join("sim"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let (mut a, mut b) = (Vec::new(), Vec::new());
    figures(
        &read_json(&dir.join("lockstep/summary.json")),
        String::new(),
        &mut a,
    );
    figures(
        &read_json(&dir.join("sim/summary.json")),
        String::new(),
        &mut b,
    );
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 20, "{a:?}");
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        let rel = (x - y).abs() / y.abs().max(1e-300);
        assert!(x == y || rel <= 1e-9, "{tag} {name}: {x} vs {y}");
    }
    let ts = |d: &str| std::fs::read(dir.join(d).join("timeseries.csv")).unwrap();
    assert!(
        ts("lockstep") == ts("sim"),
        "{tag}: the time histories differ"
    );
    let r = read_json(&dir.join("lockstep/report.json"));
    assert_eq!(r["loop"]["rejected_commands"], 0);
    r
}

#[test]
fn the_python_controller_reproduces_simulate_in_lockstep_for_both_models() {
    let _serial = serial();
    // Both models, and the EMS on the module car (its integrals per module: `groups`).
    for (model, car) in [("paper", "rigid"), ("ems", "rigid"), ("ems", "modules")] {
        let args = [
            "--model",
            model,
            "--car",
            car,
            "--spans",
            "3",
            "--duration",
            "1",
        ];
        let r = lockstep_matches_simulate(&format!("{model}-{car}"), &args);
        assert_eq!(r["loop"]["cycles"], 1000);
    }
}

/// Repetition, wrong sequence, insertion and an overrun, with a controller that knows nothing
/// of faults: the plant's emulation does them, the same as in `simulate`.
#[test]
fn the_python_controller_under_the_sequence_faults_reproduces_simulate_in_lockstep() {
    let _serial = serial();
    let args = ["--model", "ems", "--spans", "3", "--duration", "2"];
    let r = lockstep_matches_simulate("sequence-faults", &[&args[..], &SEQUENCE_FAULTS].concat());
    let l = &r["loop"];
    assert!(l["duplicate_commands"].as_u64().unwrap() > 20, "{l}");
    assert_eq!(l["out_of_order_commands"], 50, "{l}");
}

#[test]
fn the_python_controller_flies_the_car_at_1_khz_in_real_time() {
    let _serial = serial();
    let dir = scratch("python-realtime");
    let bin = controller_bin(&dir);
    let mut cmd = plant();
    cmd.args([
        "run",
        "--spans",
        "3",
        "--duration",
        "5",
        "--quiet",
        "--controller-bin",
    ])
    .arg(&bin)
    .arg("--out")
    .arg(dir.join("run"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = read_json(&dir.join("run/report.json"));
    let l = &r["loop"];
    assert_eq!(l["cycles"], 5000);
    assert_eq!(r["vehicle"]["contact"], false);
    // It answers (Python computes in tens of µs; the machine may steal a few periods).
    assert!(l["round_trip_ns"]["count"].as_u64().unwrap() > 4500, "{l}");
    assert_eq!(l["rejected_commands"], 0);
    eprintln!(
        "python controller at 1 kHz: compute p50 {} ns, p99 {} ns; round trip p99 {} ns; misses {}",
        l["controller_compute_ns"]["p50"],
        l["controller_compute_ns"]["p99"],
        l["round_trip_ns"]["p99"],
        l["deadline_misses"]
    );
}
