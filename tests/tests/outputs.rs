//! A run you can trust with its outputs, its exit status and the machine it ran on: results
//! appear whole or not at all and never replace another run unasked; the exit status is the
//! verdict; nothing is left in /dev/shm or /tmp/iceoryx2, however a run ends.

use maglev_tests::*;
use std::path::Path;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);

/// `maglev-plant run` over 2 spans for `duration` s into `out`, with `extra` flags.
fn run_into(out: &Path, duration: &str, extra: &[&str]) -> std::process::Output {
    let mut cmd = plant();
    cmd.args(["run", "--spans", "2", "--duration", duration, "--quiet"])
        .args(extra)
        .arg("--out")
        .arg(out);
    run_with_watchdog(cmd, LIMIT)
}

#[test]
fn an_out_holding_a_run_is_refused_a_failed_start_touches_nothing_and_overwrite_replaces_it_whole()
{
    let _serial = serial();
    let base = scratch("tx-out");
    let out = base.join("run");
    let o = run_into(&out, "0.3", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = files_of(&out);
    let o = run_into(&out, "0.3", &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--overwrite"), "{}", stderr(&o));
    // A failed start with --overwrite (its controller exits at once) leaves the run alone.
    let o = run_into(
        &out,
        "0.3",
        &["--overwrite", "--controller-bin", "/bin/false"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("exited during start-up"),
        "{}",
        stderr(&o)
    );
    assert!(
        files_of(&out) == before,
        "a refused or failed run touched the earlier one"
    );
    // A file the run did not write, beside its results: the run and more is never replaced.
    std::fs::write(out.join("fault-1-controller_lost.svg"), "<svg/>").unwrap();
    let o = run_into(&out, "0.3", &["--overwrite"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("`fault-1-controller_lost.svg`") && stderr(&o).contains("not replaced"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("fault-1-controller_lost.svg").is_file());
    std::fs::remove_file(out.join("fault-1-controller_lost.svg")).unwrap();
    let o = run_into(&out, "0.3", &["--overwrite"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("report.json").is_file() && out.join("timeseries.csv").is_file());
    assert!(
        files_of(&out) != before,
        "replaced by the new run (its run id and times differ)"
    );
    // Nothing beside it: no partial or replaced directory left.
    let beside: Vec<_> = std::fs::read_dir(&base).unwrap().flatten().collect();
    assert_eq!(beside.len(), 1, "{beside:?}");
    // A directory that is not a run is never replaced.
    let mine = base.join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "mine").unwrap();
    let o = run_into(&mine, "0.3", &["--overwrite"]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn two_plants_into_one_out_never_truncate_each_other() {
    let _serial = serial();
    let base = scratch("tx-two");
    let out = base.join("run");
    let mut first = plant();
    first
        .args([
            "run",
            "--spans",
            "2",
            "--duration",
            "3",
            "--quiet",
            "--no-pin",
        ])
        .arg("--out")
        .arg(&out);
    let first = start(first);
    let started = Instant::now();
    while partial_dir(&out).is_none() {
        assert!(started.elapsed() < LIMIT, "the first run never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The second in lockstep: two loops on two cores disturb each other's timing, and the
    // car of a lockstep run does not feel that.
    let o = run_into(&out, "0.3", &["--no-pin", "--pace", "lockstep"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let second = files_of(&out);
    let (status, err) = finish(first, LIMIT);
    // The first finds the second's results in place: it keeps its own beside them.
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("kept in"), "{err}");
    assert!(
        files_of(&out) == second,
        "the first run touched the second's results"
    );
    let kept = partial_dir(&out).expect("the first run's results are kept");
    let rows = std::fs::read_to_string(kept.join("timeseries.csv")).unwrap();
    assert_eq!(
        rows.lines().count(),
        1 + 3001,
        "the first run's time history is whole"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 301,
        "the second run's time history is whole"
    );
}

#[test]
fn the_exit_status_is_the_verdict() {
    let _serial = serial();
    let base = scratch("verdict");
    let code = |name: &str, duration: &str, extra: &[&str]| {
        let o = run_into(&base.join(name), duration, extra);
        (o.status.code(), stderr(&o))
    };
    // A controller killed for good: the backup law flies the car, but the controller is lost.
    let (c, err) = code("lost", "1", &["--fault", "kill@0.3"]);
    assert_eq!(c, Some(5), "{err}");
    // The report says it too.
    let r = read_json(&base.join("lost/report.json"));
    assert_eq!(r["verdict"], "controller_lost");
    assert_eq!(r["exit_status"], 5);
    // Killed and restarted: recovered, a clean 0.
    let (c, err) = code(
        "restarted",
        "1.5",
        &["--fault", "kill@0.3", "--fault", "restart@0.5"],
    );
    assert_eq!(c, Some(0), "{err}");
    // Power lost: the car lands on its skids (contact outranks the lost controller)...
    let landing = ["--fault", "kill@0.3", "--on-loss", "zero"];
    let (c, err) = code("landed", "1", &landing);
    assert_eq!(c, Some(3), "{err}");
    assert_eq!(
        read_json(&base.join("landed/report.json"))["verdict"],
        "contact"
    );
    // ...unless a landing is what the test is for.
    let (c, err) = code(
        "landing-test",
        "1",
        &[&landing[..], &["--allow-contact"]].concat(),
    );
    assert_eq!(c, Some(5), "{err}");
    // Ctrl-C: 130, with the results of what ran.
    let out = base.join("interrupted");
    let id = run_id("verdict-int");
    let mut cmd = plant();
    cmd.args(["run", "--spans", "2", "--quiet", "--run-id", &id, "--out"])
        .arg(&out);
    let child = start(cmd);
    wait_until_running(&out, LIMIT, Duration::from_millis(300));
    child.signal(libc::SIGINT);
    let (status, err) = finish(child, LIMIT);
    assert_eq!(status.code(), Some(130), "{err}");
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["ended"], "interrupted");
    assert_eq!(r["verdict"], "interrupted");
    // Interrupted, it leaves nothing behind either.
    assert_eq!(leftovers_of(&id), Vec::<String>::new(), "interrupted");
    // Offline: twice the EMS car's mass put on at once; the magnets cannot hold it, it lands
    // (3), and its iteration at the skids does not converge in 2 % of steps (4, once contact
    // is allowed).
    let simulate = |name: &str, extra: &[&str]| {
        let mut cmd = plant();
        cmd.args([
            "simulate",
            "--model",
            "ems",
            "--spans",
            "2",
            "--duration",
            "1",
        ])
        .args(["--payload-kg", "60000", "--quiet"])
        .args(extra)
        .arg("--out")
        .arg(base.join(name));
        let o = run_with_watchdog(cmd, LIMIT);
        (o.status.code(), stderr(&o))
    };
    let (c, err) = simulate("sim-contact", &[]);
    assert_eq!(c, Some(3), "{err}");
    let (c, err) = simulate("sim-unconverged", &["--allow-contact"]);
    assert_eq!(c, Some(4), "{err}");
    assert!(err.contains("did not converge"), "{err}");
    let s = read_json(&base.join("sim-unconverged/summary.json"));
    assert!(
        s["solver"]["unconverged_steps"].as_u64().unwrap() > 1,
        "{s}"
    );
}

#[test]
fn no_run_leaves_a_file_in_dev_shm_or_tmp_iceoryx2() {
    let _serial = serial();
    let base = scratch("leftovers");
    let id = |tag: &str| run_id(&format!("left{tag}"));
    // Completed.
    let done = id("done");
    let o = run_into(&base.join("done"), "0.3", &["--run-id", &done]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(leftovers_of(&done), Vec::<String>::new(), "completed");
    // Failed at start-up.
    let failed = id("failed");
    let o = run_into(
        &base.join("failed"),
        "0.3",
        &["--run-id", &failed, "--controller-bin", "/bin/false"],
    );
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(leftovers_of(&failed), Vec::<String>::new(), "failed start");
    // With an external controller, started by hand.
    let ext = id("ext");
    let mut cmd = plant();
    cmd.args(["run", "--spans", "2", "--duration", "0.5", "--quiet"])
        .args(["--controller", "external", "--run-id", &ext, "--out"])
        .arg(base.join("ext"));
    let plant_run = start(cmd);
    let mut ctl = std::process::Command::new(&binaries().1);
    ctl.args(["--run-id", &ext]).env("IOX2_LOG_LEVEL", "Error");
    let controller = start(ctl);
    let (status, err) = finish(plant_run, LIMIT);
    assert!(status.success(), "{err}");
    let (status, err) = finish(controller, LIMIT);
    assert!(status.success(), "{err}");
    assert_eq!(
        leftovers_of(&ext),
        Vec::<String>::new(),
        "external controller"
    );
    // A SIGKILLed plant and controller leave their files (nothing can stop that; a plant
    // killed alone is cleaned up after by its controller); the next run, whatever its id,
    // removes them once they are old enough to be surely dead (10 s).
    let killed = id("killed");
    let out = base.join("killed");
    let mut cmd = plant();
    cmd.args([
        "run", "--spans", "2", "--quiet", "--run-id", &killed, "--out",
    ])
    .arg(&out);
    let victim = start(cmd);
    // The time history opens before the controller attaches: give it time to.
    wait_until_running(&out, LIMIT, Duration::from_millis(500));
    let controllers: Vec<u32> = processes_with(&format!("--run-id {killed}"))
        .into_iter()
        .filter(|&p| p != victim.pid())
        .collect();
    assert!(!controllers.is_empty());
    for pid in controllers {
        // SAFETY: a pid of a controller this test's plant started, still running.
        unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    }
    victim.signal(libc::SIGKILL);
    let _ = finish(victim, LIMIT);
    assert!(
        !leftovers_of(&killed).is_empty(),
        "a SIGKILLed plant left nothing?"
    );
    std::thread::sleep(Duration::from_secs(11));
    let next = id("next");
    let o = run_into(&base.join("next"), "0.3", &["--run-id", &next]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        leftovers_of(&killed),
        Vec::<String>::new(),
        "the killed run's files"
    );
    assert_eq!(leftovers_of(&next), Vec::<String>::new());
    // Its partial output was swept by the next run into the same --out... and is gone from
    // there once one runs.
    let o = run_into(&out, "0.3", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let partials: Vec<_> = std::fs::read_dir(&base)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".killed.partial-")
        })
        .collect();
    assert!(partials.is_empty(), "{partials:?}");
}
