//! The contract over UDP on loopback (docs/PROTOCOL.md, "Over UDP"): the real plant listening
//! (`run --controller udp --listen`), the built-in controller (`maglev-controller --udp`) and
//! the Python example (`--udp`, the standard library only) as its controllers. In lockstep both
//! reproduce `simulate` byte for byte; a hostile sender beside them changes nothing in the car's
//! time history and everything it sent is counted; bad input fails clearly and leaves nothing.

use maglev_shared::contract::{Hello, HELLO};
use maglev_shared::messages::Command;
use maglev_shared::udp::{self, MAX_DATAGRAM};
use maglev_tests::*;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);
const SM: [&str; 6] = ["--model", "ems", "--spans", "3", "--duration", "1"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A loopback port free a moment ago.
fn free_port() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
}

fn controller_udp(addr: SocketAddr) -> std::process::Command {
    let mut c = std::process::Command::new(&binaries().1);
    c.args(["--udp", &addr.to_string()]);
    c
}

fn python_udp(addr: SocketAddr) -> std::process::Command {
    let mut c = std::process::Command::new("python3");
    c.arg(root().join("examples/python/controller.py"))
        .args(["--udp", &addr.to_string()]);
    c
}

/// A UDP run of the plant in the background, listening on `addr`.
fn plant_udp(addr: SocketAddr, out: &Path, args: &[&str]) -> Child {
    let mut cmd = plant();
    cmd.arg("run")
        .args(args)
        .args([
            "--quiet",
            "--controller",
            "udp",
            "--listen",
            &addr.to_string(),
        ])
        .arg("--out")
        .arg(out);
    start(cmd)
}

fn simulate(out: &Path, args: &[&str]) {
    let mut cmd = plant();
    cmd.arg("simulate")
        .args(args)
        .arg("--quiet")
        .arg("--out")
        .arg(out);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn timeseries(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("timeseries.csv")).unwrap()
}

/// Lockstep over UDP with `controller` against `simulate`: the time histories byte for byte.
fn lockstep_matches(tag: &str, controller: fn(SocketAddr) -> std::process::Command) {
    let dir = scratch(&format!("udp-{tag}"));
    let addr = free_port();
    let args = [&SM[..], &["--pace", "lockstep"]].concat();
    let p = plant_udp(addr, &dir.join("udp"), &args);
    let c = start(controller(addr));
    let (status, err) = finish(p, LIMIT);
    assert!(status.success(), "{tag}: plant: {err}");
    let (status, err) = finish(c, LIMIT);
    assert!(status.success(), "{tag}: controller: {err}");
    simulate(&dir.join("sim"), &SM);
    assert!(
        timeseries(&dir.join("udp")) == timeseries(&dir.join("sim")),
        "{tag}: the time histories differ"
    );
    let r = read_json(&dir.join("udp/report.json"));
    let l = &r["loop"];
    assert_eq!(l["transport"], "udp", "{l}");
    assert_eq!(l["cycles"], 1000, "{l}");
    for k in [
        "malformed_datagrams",
        "foreign_commands",
        "rejected_commands",
        "deadline_misses",
    ] {
        assert_eq!(l[k], 0, "{tag} {k}: {l}");
    }
    // The round trip's legs are measured as over iceoryx2 (one clock on loopback).
    assert!(l["round_trip_ns"]["count"].as_u64().unwrap() >= 999, "{l}");
    assert!(
        l["controller_compute_ns"]["p50"].as_f64().unwrap() > 0.0,
        "{l}"
    );
}

#[test]
fn lockstep_over_udp_reproduces_simulate_with_the_builtin_and_the_python_controller() {
    let _serial = serial();
    lockstep_matches("builtin", controller_udp);
    lockstep_matches("python", python_udp);
}

/// What a hostile sender on another port of the same host sends: well-formed commands for the
/// samples under way (spoofed source port: the plant's rule is the Hello's address and port),
/// the same with another layout hash, cut, long, garbage, and a greeting of its own.
fn hostile(plant: SocketAddr, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> (u64, u64) {
    use std::sync::atomic::Ordering;
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut buf = [0u8; MAX_DATAGRAM];
    let (mut commands, mut malformed) = (0u64, 0u64);
    let mut seq = 0u64;
    let started = Instant::now();
    while !stop.load(Ordering::Relaxed) && started.elapsed() < Duration::from_secs(30) {
        let mut c = Command {
            answers_seq: seq,
            magnets: 16,
            ..Command::default()
        };
        c.voltage_v[..16].fill(250.0);
        let n = udp::encode(&c, 0, &mut buf);
        if s.send_to(&buf[..n], plant).is_ok() {
            commands += 1;
        }
        let mut other = buf;
        other[8] ^= 0x5a; // another layout hash
        let long = [0x4du8; MAX_DATAGRAM + 40];
        for bad in [
            &other[..n],
            &buf[..n - 8],
            &buf[..7],
            &long[..],
            &[0u8; 64][..],
        ] {
            if s.send_to(bad, plant).is_ok() {
                malformed += 1;
            }
        }
        seq += 7;
        std::thread::sleep(Duration::from_micros(500));
    }
    // A greeting of its own, while the controller is admitted: refused, the run goes on.
    let n = udp::encode(&Hello::new(HELLO), 0, &mut buf);
    s.send_to(&buf[..n], plant).unwrap();
    (commands, malformed)
}

#[test]
fn a_hostile_sender_changes_nothing_in_the_cars_motion_and_everything_it_sent_is_counted() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let _serial = serial();
    let dir = scratch("udp-hostile");
    let addr = free_port();
    let args = [
        "--model",
        "ems",
        "--spans",
        "3",
        // 100 s of simulated time: about 2.5 s of lockstep here, so the sender's 0.8 s fall
        // inside the run however loaded the machine.
        "--duration",
        "100",
        "--pace",
        "lockstep",
    ];
    let p = plant_udp(addr, &dir.join("udp"), &args);
    let c = start(controller_udp(addr));
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // Once the run is under way (its controller's first commands), until it has ended.
    std::thread::sleep(Duration::from_millis(300));
    let sender = std::thread::spawn(move || hostile(addr, flag));
    std::thread::sleep(Duration::from_millis(800));
    stop.store(true, Ordering::Relaxed);
    let (commands, malformed) = sender.join().unwrap();
    let (status, err) = finish(p, LIMIT);
    assert!(status.success(), "plant: {err}");
    let _ = finish(c, LIMIT);
    simulate(&dir.join("sim"), &args[..6]);
    assert!(
        timeseries(&dir.join("udp")) == timeseries(&dir.join("sim")),
        "the hostile sender changed the car's motion"
    );
    let l = read_json(&dir.join("udp/report.json"))["loop"].clone();
    assert!(commands > 50 && malformed > 250, "{commands} {malformed}");
    assert_eq!(l["foreign_commands"], commands, "{l}");
    assert_eq!(l["malformed_datagrams"], malformed, "{l}");
    assert_eq!(l["refused_greetings"], 1, "{l}");
    assert_eq!(l["rejected_commands"], 0, "{l}");
}

#[test]
fn bad_addresses_a_port_in_use_and_a_silent_controller_fail_clearly_and_leave_nothing() {
    let _serial = serial();
    let dir = scratch("udp-bad");
    // An address that does not parse.
    let o = run_with_watchdog(
        {
            let mut c = plant();
            c.args(["run", "--controller", "udp", "--listen", "localhost:nope"]);
            c
        },
        LIMIT,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--listen"), "{}", stderr(&o));
    // --listen without --controller udp.
    let mut c = plant();
    c.args(["run", "--listen", "127.0.0.1:0", "--out"])
        .arg(dir.join("nolisten"));
    let o = run_with_watchdog(c, LIMIT);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("needs --controller udp"),
        "{}",
        stderr(&o)
    );
    // A port in use.
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let id = run_id("udp-taken");
    let mut c = plant();
    c.args(["run", "--controller", "udp", "--run-id", &id, "--listen"])
        .arg(taken.local_addr().unwrap().to_string())
        .arg("--out")
        .arg(dir.join("taken"));
    let o = run_with_watchdog(c, LIMIT);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("cannot listen on") && e.contains("in use"),
        "{e}"
    );
    assert!(leftovers_of(&id).is_empty(), "{:?}", leftovers_of(&id));
    assert!(!dir.join("taken").exists());
    // A controller that never says Hello: the connect timeout, named.
    let id = run_id("udp-silent");
    let mut c = plant();
    c.args(["run", "--controller", "udp", "--run-id", &id, "--listen"])
        .arg(free_port().to_string())
        .args(["--connect-timeout-s", "1", "--out"])
        .arg(dir.join("silent"));
    let o = run_with_watchdog(c, LIMIT);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no controller attached"),
        "{}",
        stderr(&o)
    );
    assert!(leftovers_of(&id).is_empty(), "{:?}", leftovers_of(&id));
    // Faults on a process the plant cannot reach are refused up front.
    let mut c = plant();
    c.args(["run", "--controller", "udp", "--fault", "kill@0.5", "--out"])
        .arg(dir.join("kill"));
    let o = run_with_watchdog(c, LIMIT);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot signal"), "{}", stderr(&o));
    // A controller with no plant: it says where it looked.
    let mut c = controller_udp(free_port());
    c.args(["--connect-timeout-s", "0.5"]);
    let o = run_with_watchdog(c, LIMIT);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no plant answered at"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_plants_own_controller_over_udp_flies_in_real_time_and_survives_a_kill_and_a_restart() {
    let _serial = serial();
    let dir = scratch("udp-restart");
    let mut cmd = plant();
    cmd.arg("run")
        .args([
            "--model",
            "ems",
            "--spans",
            "3",
            "--duration",
            "2",
            "--quiet",
        ])
        .args([
            "--transport",
            "udp",
            "--fault",
            "kill@0.5",
            "--fault",
            "restart@1",
        ])
        .arg("--out")
        .arg(dir.join("run"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = read_json(&dir.join("run/report.json"));
    let l = &r["loop"];
    assert_eq!(l["transport"], "udp", "{l}");
    assert_eq!(l["controller_restarts"], 1, "{l}");
    assert_eq!(l["foreign_commands"], 0, "{l}");
    let kill = fault_record(&r, "kill@0.5");
    assert_eq!(kill["kind"], "controller_lost", "{kill}");
    let restart = fault_record(&r, "restart@1");
    assert_eq!(restart["kind"], "controller_restart", "{restart}");
    // Back within a few periods: no iceoryx2 ports of the dead one to wait for.
    let back = restart["recovered_at_s"].as_f64().unwrap();
    assert!((1.0..1.1).contains(&back), "{restart}");
}
