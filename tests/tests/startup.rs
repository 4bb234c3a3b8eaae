//! Start-up failures: a controller that never starts or exits at once, a run id in use, stale
//! shared memory from a killed run. Each gives a clear message and a clean exit, or a clean start.

use maglev_tests::*;
use std::os::unix::fs::PermissionsExt;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(60);

/// A 1 s real-time run over 2 spans with run id `id`, to completion.
fn short_run(id: &str, out: &std::path::Path) -> std::process::Output {
    let mut cmd = plant();
    cmd.args([
        "run",
        "--spans",
        "2",
        "--duration",
        "1",
        "--quiet",
        "--run-id",
        id,
        "--out",
    ])
    .arg(out);
    run_with_watchdog(cmd, LIMIT)
}

/// Starts a 4-span real-time run with run id `id` and returns once its loop is under way.
fn start_long_run(id: &str, out: &std::path::Path) -> Child {
    let mut cmd = plant();
    cmd.args(["run", "--spans", "4", "--quiet", "--run-id", id, "--out"])
        .arg(out);
    let child = start(cmd);
    wait_until_running(out, LIMIT, Duration::from_millis(300));
    child
}

fn script(dir: &std::path::Path, name: &str, body: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

#[test]
fn a_controller_that_never_attaches_times_out_cleanly_and_is_not_orphaned() {
    let _serial = serial();
    let dir = scratch("never");
    let id = run_id("never");
    let bin = script(&dir, "silent-controller-never", "exec sleep 300");
    let mut cmd = plant();
    cmd.args([
        "run",
        "--spans",
        "2",
        "--duration",
        "1",
        "--quiet",
        "--connect-timeout-s",
        "1",
        "--run-id",
        &id,
    ])
    .arg("--out")
    .arg(dir.join("out"))
    .arg("--controller-bin")
    .arg(&bin);
    let started = Instant::now();
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("no controller attached"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(200));
    assert!(processes_with("sleep 300").iter().all(|&p| {
        // Only ours would be a child of that script; it must be gone.
        !std::fs::read_to_string(format!("/proc/{p}/status"))
            .unwrap_or_default()
            .contains("silent-controller")
    }));
    assert!(
        processes_with("silent-controller-never").is_empty(),
        "orphan controller left"
    );
    assert!(!dir.join("out/report.json").exists());
    assert_eq!(
        leftovers_of(&id),
        Vec::<String>::new(),
        "a failed start left files"
    );
}

#[test]
fn a_controller_that_exits_at_once_is_reported() {
    let _serial = serial();
    let dir = scratch("exits");
    let bin = script(
        &dir,
        "failing-controller",
        "echo 'cannot start' >&2; exit 7",
    );
    let mut cmd = plant();
    let id = run_id("exits");
    cmd.args(["run", "--spans", "2", "--duration", "1", "--quiet"])
        .args(["--run-id", &id, "--out"])
        .arg(dir.join("out"))
        .arg("--controller-bin")
        .arg(&bin);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("exited during start-up") && err.contains('7'),
        "{err}"
    );
    assert_eq!(
        leftovers_of(&id),
        Vec::<String>::new(),
        "a failed start left files"
    );
}

#[test]
fn a_run_id_in_use_is_refused_and_ctrl_c_still_writes_the_report() {
    let _serial = serial();
    let dir = scratch("inuse");
    let id = run_id("inuse");
    let first = start_long_run(&id, &dir.join("first"));
    let o = short_run(&id, &dir.join("second"));
    assert!(
        !o.status.success(),
        "a second run with the same id was accepted"
    );
    let err = stderr(&o);
    assert!(err.contains("already in use"), "{err}");
    // Ctrl-C on the first: both processes end, the report of what ran is written, and the
    // exit status says it was interrupted.
    first.signal(libc::SIGINT);
    let (status, err) = finish(first, LIMIT);
    assert_eq!(status.code(), Some(130), "{err}");
    let r = read_json(&dir.join("first/report.json"));
    assert_eq!(r["ended"], "interrupted");
    assert!(r["loop"]["cycles"].as_u64().unwrap() > 100);
    let ctl = r["processes"]["controller_pid"].as_u64().unwrap() as u32;
    assert!(
        !process_alive(ctl),
        "the controller outlived an interrupted plant"
    );
}

#[test]
fn a_run_after_a_killed_run_starts_cleanly() {
    let _serial = serial();
    let dir = scratch("stale");
    let id = run_id("stale");
    let victim = start_long_run(&id, &dir.join("killed"));
    victim.signal(libc::SIGKILL);
    let _ = finish(victim, LIMIT);
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        processes_with(&format!("--run-id {id}")).is_empty() && processes_with(&id).is_empty(),
        "the controller of a killed plant is still running"
    );
    // Same run id again: its stale shared memory must not block the new run.
    let o = short_run(&id, &dir.join("again"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        read_json(&dir.join("again/report.json"))["ended"],
        "completed"
    );
}
