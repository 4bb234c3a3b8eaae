//! The hostile and careless user's cases (issue 22), each run against the release binaries: the
//! exit status, the message and what is on disk. Edge numbers, bad records, outputs that cannot
//! be put in place, signals at every stage, a stopped controller orphaned, cores that do not
//! exist or are busy.

use maglev_tests::*;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);
/// The small scenario: MG-2 over 4 spans at 100 km/h.
const SM: [&str; 6] = ["--vehicle", "mg2", "--spans", "4", "--speed-kmh", "100"];

fn plant_with(args: &[&str]) -> Output {
    let mut cmd = plant();
    cmd.args(args);
    run_with_watchdog(cmd, LIMIT)
}

/// `args` is refused (exit 1) within `within`, its message naming `needle` once, and `out` (if
/// given) not created.
fn refused_quickly(args: &[&str], needle: &str, out: Option<&Path>, within: Duration) {
    let t = Instant::now();
    let o = plant_with(args);
    let took = t.elapsed();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(took < within, "{args:?}: refused only after {took:?}");
    // One cause, said once.
    let first = err.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    assert_eq!(
        err.matches(first.trim()).count(),
        1,
        "{args:?}: the cause is repeated: {err}"
    );
    if let Some(out) = out {
        assert!(!out.exists(), "{args:?}: {} was written", out.display());
        assert!(partial_dir(out).is_none(), "{args:?}: a partial directory");
    }
}

fn with_sm<'a>(head: &[&'a str], tail: &[&'a str]) -> Vec<&'a str> {
    let mut v: Vec<&str> = head.to_vec();
    v.extend_from_slice(&SM);
    v.extend_from_slice(tail);
    v
}

// ---- 1. Numbers the mathematics cannot take, iterations without end ----

#[test]
fn coil_constants_the_analysis_cannot_resolve_are_refused_at_once() {
    for g in ["1e30", "1e20", "1.8e19", "5e-324"] {
        refused_quickly(
            &["params", "--gamma0", g],
            "outside 1e-9..=1000 H·m",
            None,
            Duration::from_secs(10),
        );
    }
    let out = scratch("gamma-sim").join("out");
    let o = out.to_str().unwrap();
    for cmd in ["simulate", "run"] {
        refused_quickly(
            &with_sm(
                &[cmd],
                &["--duration", "1", "--gamma0", "1e-300", "--out", o],
            ),
            "gamma0_hm = 1e-300",
            Some(&out),
            Duration::from_secs(10),
        );
    }
}

#[test]
fn inputs_past_what_the_model_means_are_refused() {
    let dir = scratch("bounds");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    for (extra, needle) in [
        (&["--payload-kg", "1e308"][..], "payload_kg = 1e308"),
        (&["--dt", "1e-9"][..], "dt_s"),
    ] {
        let mut args = with_sm(&["simulate"], &["--duration", "1", "--out", o]);
        args.extend_from_slice(extra);
        refused_quickly(&args, needle, Some(&out), Duration::from_secs(10));
    }
    // A sampling of every 0th step is no sampling: clap refuses it (2), as any bad flag.
    let r = plant_with(&with_sm(
        &["simulate"],
        &["--duration", "1", "--timeseries-every", "0", "--out", o],
    ));
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(stderr(&r).contains("--timeseries-every"), "{}", stderr(&r));
    assert!(!out.exists());
    // A command delay below the clock's resolution changed the physics (5e-324 s made the car
    // touch where 0 and 1e-300 did not): it is refused, 0 is not.
    let scen = dir.join("tiny-delay.toml");
    std::fs::write(&scen, "command_delay_s = 5e-324\n").unwrap();
    let mut args = with_sm(
        &["simulate"],
        &["--duration", "1", "--out", o, "--scenario"],
    );
    args.push(scen.to_str().unwrap());
    refused_quickly(
        &args,
        "command_delay_s",
        Some(&out),
        Duration::from_secs(10),
    );
}

#[test]
fn a_margin_bisection_ends_at_its_brackets_resolution() {
    let out = scratch("tolerance").join("out");
    let t = Instant::now();
    let o = plant_with(&with_sm(
        &[
            "margins",
            "--quick",
            "--no-realtime",
            "--dimensions",
            "delay_s",
        ],
        &[
            "--duration",
            "0.3",
            "--tolerance",
            "1e-16",
            "--out",
            out.to_str().unwrap(),
        ],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("margins.json").is_file());
    eprintln!("tolerance 1e-16: {:?}", t.elapsed());
    for bad in ["0", "1", "-0.1", "NaN"] {
        let out = scratch("tolerance-bad").join("out");
        let flag = format!("--tolerance={bad}");
        refused_quickly(
            &["margins", &flag, "--out", out.to_str().unwrap()],
            "--tolerance",
            Some(&out),
            Duration::from_secs(10),
        );
    }
}

// ---- 2. Faults that cannot act ----

#[test]
fn lockstep_refuses_kill_and_restart_up_front() {
    for fault in ["kill@0.3", "restart@0.5"] {
        let out = scratch("lockstep-kill").join("out");
        refused_quickly(
            &with_sm(
                &["run"],
                &[
                    "--duration",
                    "1",
                    "--pace",
                    "lockstep",
                    "--fault",
                    fault,
                    "--out",
                    out.to_str().unwrap(),
                ],
            ),
            "needs --pace realtime",
            Some(&out),
            Duration::from_secs(10),
        );
    }
}

#[test]
fn a_restart_of_a_controller_the_plant_did_not_start_is_refused() {
    let out = scratch("external-restart").join("out");
    refused_quickly(
        &with_sm(
            &["run"],
            &[
                "--duration",
                "1",
                "--controller",
                "external",
                "--fault",
                "kill@0.3",
                "--fault",
                "restart@0.5",
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        "restart",
        Some(&out),
        Duration::from_secs(10),
    );
}

// ---- 3. Nothing lost ----

/// Runs a short `simulate` into `out` (relative to `cwd`).
fn simulate_into(cwd: &Path, out: &str, extra: &[&str]) -> Output {
    let mut cmd = plant();
    cmd.current_dir(cwd)
        .args(with_sm(
            &["simulate"],
            &["--duration", "0.2", "--quiet", "--out", out],
        ))
        .args(extra);
    run_with_watchdog(cmd, LIMIT)
}

/// The kept directory an error names ("they are kept in DIR"), with the results in it.
fn kept_results(cwd: &Path, err: &str) -> std::path::PathBuf {
    let at = err
        .find("kept in ")
        .unwrap_or_else(|| panic!("no 'kept in' in: {err}"));
    let rest = &err[at + "kept in ".len()..];
    let dir = rest
        .split(|c: char| c == ':' || c.is_whitespace())
        .next()
        .unwrap();
    let dir = cwd.join(dir.trim_end_matches([';', ',']));
    for f in [
        "summary.json",
        "timeseries.csv",
        "scenario.toml",
        ".maglev-kept",
    ] {
        assert!(
            dir.join(f).is_file(),
            "{f} not kept in {}: {err}",
            dir.display()
        );
    }
    dir
}

#[test]
fn results_that_cannot_be_put_in_place_are_kept_and_named() {
    let dir = scratch("kept");
    // A mount point: the rename onto it fails (EBUSY) after the run.
    let mp = dir.join("mp");
    std::fs::create_dir(&mp).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&mp)
        .status()
        .is_ok_and(|s| s.success());
    if mounted {
        let o = simulate_into(&dir, "mp", &[]);
        let _ = Command::new("umount").arg(&mp).status();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("could not be put in place at mp"));
        kept_results(&dir, &stderr(&o));
    } else {
        eprintln!("(no mount: not root; the mount-point case is skipped)");
    }
    // An immutable empty directory: it cannot be replaced.
    let imm = dir.join("imm");
    std::fs::create_dir(&imm).unwrap();
    let immutable = Command::new("chattr")
        .arg("+i")
        .arg(&imm)
        .status()
        .is_ok_and(|s| s.success());
    if immutable {
        let o = simulate_into(&dir, "imm", &[]);
        let _ = Command::new("chattr").arg("-i").arg(&imm).status();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        kept_results(&dir, &stderr(&o));
    } else {
        eprintln!("(no chattr +i here: the immutable case is skipped)");
    }
    // A dangling symbolic link: refused before anything runs (a rename would replace the link).
    std::os::unix::fs::symlink(dir.join("nowhere/x"), dir.join("dangling")).unwrap();
    let o = simulate_into(&dir, "dangling", &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("symbolic link"), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(dir.join("dangling"))
        .unwrap()
        .is_symlink());
}

#[test]
fn overwrite_replaces_only_a_run_directory() {
    let dir = scratch("overwrite-mine");
    let mine = dir.join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("scenario.toml"), "speed_kmh = 100\n").unwrap();
    let o = simulate_into(&dir, "mine", &["--overwrite"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not a run directory"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(mine.join("scenario.toml")).unwrap(),
        "speed_kmh = 100\n",
        "the user's file is untouched"
    );
    // A run's directory is replaced whole.
    let o = simulate_into(&dir, "run", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("run/.maglev-run").is_file(), "a run is marked");
    let o = simulate_into(&dir, "run", &["--overwrite"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A user's file put into a run directory makes it theirs.
    std::fs::write(dir.join("run/notes.txt"), "mine").unwrap();
    let o = simulate_into(&dir, "run", &["--overwrite"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(dir.join("run/notes.txt").is_file());
}

#[test]
fn studies_and_margins_never_write_into_an_existing_directory() {
    let dir = scratch("existing");
    let out = dir.join("taken");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    for args in [
        &["studies", "--quick", "--jobs", "1"][..],
        &[
            "margins",
            "--quick",
            "--no-realtime",
            "--dimensions",
            "delay_s",
        ][..],
    ] {
        let mut a = args.to_vec();
        a.extend(["--out", out.to_str().unwrap()]);
        let o = plant_with(&a);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let names: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, ["keep.txt"], "{args:?} wrote into it");
    }
}

// ---- 3b. Signals and closed streams: 130 (or the verdict) with the results written ----

/// Runs `cmd` with its stderr a pipe closed before it writes (as `… 2>&1 | head -c 20` leaves it
/// once head is gone): its exit status.
fn with_stderr_closed(mut cmd: Command) -> Option<i32> {
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    let mut child = cmd.spawn().unwrap();
    drop(child.stderr.take());
    let started = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s.code();
        }
        if started.elapsed() > LIMIT {
            let _ = child.kill();
            panic!("still running after {LIMIT:?} with its stderr closed");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_closed_stderr_drops_messages_not_the_results() {
    let _serial = serial();
    let dir = scratch("closed-stderr");
    for command in ["simulate", "run"] {
        let out = dir.join(command);
        let mut cmd = plant();
        // Not --quiet: both write progress to stderr.
        cmd.args(with_sm(&[command], &["--duration", "0.5", "--out"]))
            .arg(&out);
        assert_eq!(with_stderr_closed(cmd), Some(0), "{command}");
        assert!(out.join("summary.json").is_file(), "{command}: no results");
    }
}

#[test]
fn every_stop_signal_ends_a_run_with_130_and_its_results() {
    let _serial = serial();
    let dir = scratch("signals");
    for (signal, name) in [
        (libc::SIGHUP, "hup"),
        (libc::SIGQUIT, "quit"),
        (libc::SIGUSR1, "usr1"),
        (libc::SIGTERM, "term"),
    ] {
        let out = dir.join(name);
        let id = run_id(&format!("sig-{name}"));
        let mut cmd = plant();
        cmd.args(with_sm(
            &["run"],
            &["--duration", "30", "--quiet", "--run-id", &id, "--out"],
        ))
        .arg(&out);
        let child = start(cmd);
        wait_until_running(&out, LIMIT, Duration::from_millis(300));
        child.signal(signal);
        let (status, err) = finish(child, LIMIT);
        assert_eq!(status.code(), Some(130), "{name}: {err}");
        assert_eq!(read_json(&out.join("report.json"))["ended"], "interrupted");
        assert!(
            partial_dir(&out).is_none(),
            "{name}: partial directory left"
        );
        assert_eq!(leftovers_of(&id), Vec::<String>::new(), "{name}");
        assert!(
            processes_with(&id).is_empty(),
            "{name}: a process of the run lives on"
        );
    }
}

#[test]
fn ctrl_c_while_waiting_for_an_external_controller_is_130() {
    let _serial = serial();
    let out = scratch("wait-int").join("out");
    let id = run_id("wait-int");
    let mut cmd = plant();
    cmd.args(with_sm(
        &["run"],
        &[
            "--duration",
            "1",
            "--controller",
            "external",
            "--connect-timeout-s",
            "30",
            "--run-id",
            &id,
            "--out",
        ],
    ))
    .arg(&out);
    let child = start(cmd);
    std::thread::sleep(Duration::from_millis(800));
    let t = Instant::now();
    child.signal(libc::SIGINT);
    let (status, err) = finish(child, LIMIT);
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t.elapsed()
    );
    assert!(!err.contains("no controller attached"), "{err}");
    assert!(
        !out.exists() && partial_dir(&out).is_none(),
        "nothing ran, nothing kept"
    );
    assert_eq!(leftovers_of(&id), Vec::<String>::new());
}

#[test]
fn offline_commands_stop_on_ctrl_c_with_130_and_what_they_have() {
    let _serial = serial();
    let dir = scratch("offline-int");
    for (name, args, settle) in [
        (
            "simulate",
            with_sm(&["simulate"], &["--duration", "600", "--quiet"]),
            Duration::from_millis(700),
        ),
        (
            "studies",
            vec!["studies", "--quick", "--quiet", "--jobs", "1"],
            Duration::from_millis(1500),
        ),
        (
            "margins",
            // The full set offline: about 2 s on this kind of machine.
            vec!["margins", "--no-realtime", "--quiet"],
            Duration::from_millis(600),
        ),
    ] {
        let out = dir.join(name);
        let mut cmd = plant();
        cmd.args(&args).arg("--out").arg(&out);
        let child = start(cmd);
        std::thread::sleep(settle);
        child.signal(libc::SIGINT);
        let (status, err) = finish(child, LIMIT);
        assert_eq!(status.code(), Some(130), "{name}: {err}");
        assert!(out.is_dir(), "{name}: no results: {err}");
        assert!(
            partial_dir(&out).is_none(),
            "{name}: partial directory left"
        );
    }
}

// ---- 4. Verdicts ----

#[test]
fn a_car_fallen_off_its_rail_is_its_own_verdict() {
    // A whole period of delay from the start: the paper's car swings out of control at 30 g
    // and its magnets fall 25 cm away from the rail: a car off its rail (7), which comes before
    // its unsurvivable acceleration (8), both in the summary.
    let out = scratch("left-rail").join("out");
    let o = plant_with(&with_sm(
        &["simulate"],
        &[
            "--duration",
            "0.5",
            "--quiet",
            "--allow-contact",
            "--fault",
            "delay@1e-3-0.5:1ms",
            "--out",
            out.to_str().unwrap(),
        ],
    ));
    assert_eq!(o.status.code(), Some(7), "{}", stderr(&o));
    let v = &read_json(&out.join("summary.json"))["vehicle"];
    let at = v["left_rail_at_s"].as_f64().unwrap();
    assert!(at > v["unsurvivable_at_s"].as_f64().unwrap(), "{v}");
    // Past 5 h_z0 (h_z0 = 20 mm), above 10 g.
    assert!(v["gap_z_max"].as_f64().unwrap() > 0.1, "{v}");
    assert!(v["a_v_max"].as_f64().unwrap() > 98.0, "{v}");
}

// ---- 5. Processes ----

/// The single-letter state of a process (`T` stopped), None once gone.
fn state_of(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

#[test]
fn a_stopped_controller_dies_with_its_killed_plant_and_cleans_up() {
    let _serial = serial();
    let out = scratch("orphan").join("out");
    let id = run_id("orphan");
    let mut cmd = plant();
    // A plant-side stall: the plant SIGSTOPs its controller at 0.3 s for a minute.
    cmd.args(with_sm(
        &["run"],
        &[
            "--duration",
            "30",
            "--quiet",
            "--fault",
            "stall@0.3:60s",
            "--run-id",
            &id,
            "--out",
        ],
    ))
    .arg(&out);
    let plant = start(cmd);
    let needle = format!("maglev-controller --run-id {id}");
    let started = Instant::now();
    let controller = loop {
        let stopped = processes_with(&needle)
            .into_iter()
            .find(|&p| state_of(p) == Some('T'));
        if let Some(p) = stopped {
            break p;
        }
        assert!(
            started.elapsed() < LIMIT,
            "the controller was never stopped"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    plant.signal(libc::SIGKILL);
    let _ = finish(plant, LIMIT);
    let gone = Instant::now();
    while process_alive(controller) {
        assert!(
            gone.elapsed() < Duration::from_secs(10),
            "the stopped controller outlived its plant"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The kernel continued it (its process group orphaned) and it ended cleanly: it found its
    // plant gone and cleaned the run's files, the dead plant's too.
    let clean = Instant::now();
    while !leftovers_of(&id).is_empty() {
        assert!(
            clean.elapsed() < Duration::from_secs(10),
            "left behind: {:?}",
            leftovers_of(&id)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

// ---- 6. The machine ----

#[test]
fn a_core_that_does_not_exist_is_refused() {
    let out = scratch("no-core").join("out");
    for flag in ["--controller-core", "--plant-core"] {
        refused_quickly(
            &with_sm(
                &["run"],
                &[
                    "--duration",
                    "1",
                    flag,
                    "99999",
                    "--out",
                    out.to_str().unwrap(),
                ],
            ),
            &format!("{flag} 99999: this machine has"),
            Some(&out),
            Duration::from_secs(10),
        );
    }
}

#[test]
fn another_run_on_the_cores_is_said_before_the_run() {
    let _serial = serial();
    let dir = scratch("two-runs");
    let mut first = plant();
    first
        .args(with_sm(&["run"], &["--duration", "30", "--quiet", "--out"]))
        .arg(dir.join("first"));
    let first = start(first);
    wait_until_running(&dir.join("first"), LIMIT, Duration::from_millis(300));
    let second = dir.join("second");
    let o = plant_with(&with_sm(
        &["run"],
        &[
            "--duration",
            "0.3",
            "--quiet",
            "--out",
            second.to_str().unwrap(),
        ],
    ));
    first.signal(libc::SIGINT);
    let (status, _) = finish(first, LIMIT);
    assert_eq!(status.code(), Some(130));
    let err = stderr(&o);
    // Whatever the second car did, it was told why.
    assert!(o.status.code().is_some_and(|c| c != 1 && c != 2), "{err}");
    assert!(
        err.contains("other runs or benchmarks are going on"),
        "{err}"
    );
    let said = read_json(&second.join("report.json"))["processes"]["busy_before"].clone();
    assert!(
        said.as_array().is_some_and(|a| !a.is_empty()),
        "report.json keeps it: {said}"
    );
}

// ---- 7. Messages ----

#[test]
fn bad_records_are_named_not_echoed() {
    let dir = scratch("records");
    let big = dir.join("big.AT2");
    let mut text = String::from("PEER\nx\nACCELERATION IN G\nNPTS= 3, DT= 0.01 SEC\n0.1 ");
    text.push_str(&"z".repeat(50_000_000));
    text.push_str(" 0.3\n");
    std::fs::write(&big, text).unwrap();
    let nul = dir.join("nul.AT2");
    std::fs::write(&nul, vec![0u8; 20_000_000]).unwrap();
    for (file, needle) in [(&big, "50000000 bytes in all"), (&nul, "header lines")] {
        let out = dir.join("out");
        let args = with_sm(
            &["simulate"],
            &[
                "--duration",
                "0.2",
                "--ground-motion",
                file.to_str().unwrap(),
                "--out",
            ],
        );
        let mut a = args.clone();
        a.push(out.to_str().unwrap());
        let o = plant_with(&a);
        assert_eq!(o.status.code(), Some(1));
        let err = stderr(&o);
        assert!(err.len() < 2000, "{} bytes of message", err.len());
        assert!(err.contains(needle), "{err}");
        assert!(!err.contains('\0'), "NULs echoed");
    }
}

#[test]
fn fault_windows_split_at_the_right_dash_and_name_the_right_cause() {
    let out = scratch("dash").join("out");
    // 1e-3 is a number with an exponent, not "1e" and "-3".
    let o = plant_with(&with_sm(
        &["simulate"],
        &[
            "--duration",
            "0.01",
            "--quiet",
            "--fault",
            "delay@1e-3-0.5:1ms",
            "--out",
            out.to_str().unwrap(),
        ],
    ));
    assert!(
        o.status.code().is_some_and(|c| c != 1 && c != 2),
        "{}",
        stderr(&o)
    );
    let out = scratch("dash-neg").join("out");
    refused_quickly(
        &with_sm(
            &["simulate"],
            &["--fault", "delay@0-1:-1ms", "--out", out.to_str().unwrap()],
        ),
        "`-1ms` is negative",
        Some(&out),
        Duration::from_secs(10),
    );
}

#[test]
fn iceoryx2_is_quiet_unless_asked() {
    let _serial = serial();
    let out = scratch("iox-quiet").join("out");
    let mut cmd = plant();
    cmd.env_remove("IOX2_LOG_LEVEL")
        .args(with_sm(
            &["run"],
            &["--duration", "0.3", "--quiet", "--out"],
        ))
        .arg(&out);
    let o = run_with_watchdog(cmd, LIMIT);
    let err = stderr(&o);
    for tag in ["[W]", "[I]", "[D]", "[T]"] {
        assert!(!err.contains(tag), "iceoryx2's log leaked: {err}");
    }
    // Asked, it speaks (the controller's and the plant's node creation at debug level).
    let out = scratch("iox-loud").join("out");
    let mut cmd = plant();
    cmd.env("IOX2_LOG_LEVEL", "Debug")
        .args(with_sm(
            &["run"],
            &["--duration", "0.3", "--quiet", "--out"],
        ))
        .arg(&out);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(stderr(&o).contains("[D]"), "{}", stderr(&o));
}

#[test]
fn an_out_name_as_long_as_the_file_system_takes_works() {
    let dir = scratch("long-name");
    let name = "a".repeat(255);
    let o = simulate_into(&dir, &name, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join(&name).join("summary.json").is_file());
}

// ---- 10. Margins with every default ----

#[test]
fn margins_with_every_default_work_for_both_models() {
    for model in ["paper", "ems"] {
        let out = scratch(&format!("margins-default-{model}")).join("out");
        let o = plant_with(&[
            "margins",
            "--model",
            model,
            "--quick",
            "--no-realtime",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        let m = read_json(&out.join("margins.json"));
        assert!(!stderr(&o).contains("already leaves the band"));
        assert!(m.is_object(), "{model}");
    }
}

#[test]
fn rapid_kill_and_restart_schedules_neither_hang_nor_leave_files() {
    let _serial = serial();
    let out = scratch("rapid-restarts").join("out");
    let id = run_id("rapid");
    let mut cmd = plant();
    cmd.args(with_sm(
        &["run"],
        &["--duration", "2.5", "--quiet", "--run-id", &id, "--out"],
    ))
    .arg(&out);
    // 50 kills, each 20 ms after a restart: many replacements die while they create their
    // node, which once left iceoryx2's cleanup waiting on an unsized segment for good.
    for i in 0..50 {
        let t = 0.2 + 0.04 * f64::from(i);
        cmd.args(["--fault", &format!("kill@{t:.2}")])
            .args(["--fault", &format!("restart@{:.2}", t + 0.02)]);
    }
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(
        o.status.code().is_some_and(|c| c != 1 && c != 2),
        "{}",
        stderr(&o)
    );
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["faults"].as_array().unwrap().len(), 100);
    assert_eq!(leftovers_of(&id), Vec::<String>::new(), "files left");
    assert!(processes_with(&id).is_empty(), "a controller lives on");
}

#[test]
fn only_faults_sent_to_the_controller_are_capped() {
    let _serial = serial();
    let dir = scratch("fault-cap");
    // 70 windows after the run's end: carried out by the plant (the default), no cap.
    let faults: Vec<String> = (0..70)
        .map(|i| format!("corrupt@{}-{}.5", 10 + i, 10 + i))
        .collect();
    let run = |side: &str, out: &Path| {
        let mut cmd = plant();
        cmd.args(with_sm(
            &["run"],
            &["--duration", "0.3", "--quiet", "--fault-side", side],
        ))
        .arg("--out")
        .arg(out);
        for f in &faults {
            cmd.args(["--fault", f]);
        }
        run_with_watchdog(cmd, LIMIT)
    };
    let o = run("plant", &dir.join("plant"));
    assert!(
        o.status.code().is_some_and(|c| c != 1 && c != 2),
        "{}",
        stderr(&o)
    );
    let out = dir.join("controller");
    let o = run("controller", &out);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("at most 64"), "{}", stderr(&o));
    assert!(!out.exists());
}

// ---- 8. Trust ----

#[test]
fn an_external_run_bound_by_admit_pid_refuses_the_first_greeter() {
    let _serial = serial();
    let out = scratch("admit-pid").join("out");
    let id = run_id("admit");
    let (_, controller) = binaries();
    // The real controller's pid is known before it greets: a shell that sleeps, then execs it
    // (exec keeps the pid).
    let mut real = Command::new("sh");
    real.arg("-c")
        .arg(format!(
            "sleep 1; exec {} --run-id {id} --connect-timeout-s 30",
            controller.display()
        ))
        .env("IOX2_LOG_LEVEL", "Error");
    let real = start(real);
    let real_pid = real.pid().to_string();
    let mut cmd = plant();
    cmd.args(with_sm(
        &["run"],
        &[
            "--duration",
            "0.5",
            "--quiet",
            "--controller",
            "external",
            "--admit-pid",
            &real_pid,
            "--run-id",
            &id,
            "--out",
        ],
    ))
    .arg(&out);
    let plant = start(cmd);
    let plant_pid = plant.pid();
    std::thread::sleep(Duration::from_millis(300));
    // A rogue of the same user greets first.
    let mut rogue = Command::new(controller);
    rogue
        .args(["--run-id", &id, "--connect-timeout-s", "30"])
        .env("IOX2_LOG_LEVEL", "Error");
    let rogue = start(rogue);
    let (rogue_status, rogue_err) = finish(rogue, LIMIT);
    let (status, err) = finish(plant, LIMIT);
    let (real_status, real_err) = finish(real, LIMIT);
    assert_eq!(rogue_status.code(), Some(3), "the rogue: {rogue_err}");
    assert!(rogue_err.contains("admits one process only"), "{rogue_err}");
    assert!(status.success(), "{err}");
    // What a hand-started controller needs to authenticate its Welcome, printed.
    assert!(err.contains(&format!("--plant-pid {plant_pid}")), "{err}");
    assert!(real_status.success(), "the real controller: {real_err}");
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["processes"]["controller_pid"].to_string(), real_pid);
}

#[test]
fn every_shared_memory_file_of_a_run_is_the_users_own() {
    use std::os::unix::fs::PermissionsExt;
    let _serial = serial();
    let out = scratch("modes").join("out");
    let id = run_id("modes");
    let mut cmd = plant();
    cmd.args(with_sm(
        &["run"],
        &["--duration", "30", "--quiet", "--run-id", &id, "--out"],
    ))
    .arg(&out);
    let plant = start(cmd);
    wait_until_running(&out, LIMIT, Duration::from_millis(300));
    let files = shm_files_of(&id);
    let modes: Vec<(String, u32)> = files
        .iter()
        .filter_map(|f| {
            let m = std::fs::metadata(Path::new("/dev/shm").join(f)).ok()?;
            Some((f.clone(), m.permissions().mode() & 0o777))
        })
        .collect();
    plant.signal(libc::SIGINT);
    let _ = finish(plant, LIMIT);
    assert!(
        modes.iter().any(|(f, _)| f.ends_with("global_mgmt")),
        "{modes:?}"
    );
    for (f, mode) in &modes {
        assert_eq!(mode & 0o077, 0, "{f} is {mode:o}: others may open it");
    }
}
