//! Only the admitted controller is obeyed: a rogue process on the same run — written here,
//! with the same contract — pre-empts and races the controller's commands, publishes bogus
//! setups and greets the plant with a wrong layout, a false pid and a right hash mid-run. The car
//! must not feel any of it (lockstep = simulate, bit for bit), and the report must count it.

use maglev_shared::contract::{Channel, Hello, RunId, HELLO, SHUTDOWN_SEQ};
use maglev_shared::ipc::{self, Ipc};
use maglev_shared::layout::LAYOUT_HASH;
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_tests::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);

/// What the rogue did.
#[derive(Debug, Default)]
struct Mischief {
    commands: u64,
    setups: u64,
    hellos: u64,
}

/// Opens a service of the run, retrying while the plant creates it.
fn open<T: std::fmt::Debug + ipc::ZeroCopySend>(
    node: &ipc::IpcNode<Ipc>,
    run: &RunId,
    channel: Channel,
) -> ipc::PubSubFactory<Ipc, T> {
    let started = Instant::now();
    loop {
        match ipc::open_pubsub::<Ipc, T>(node, run, channel) {
            Ok(f) => return f,
            Err(e) if started.elapsed() > Duration::from_secs(30) => panic!("{e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

/// A rogue on run `id` until `stop`: for every sample n it publishes a 250 V command for n + 1
/// (pre-empting the controller) and one for n (racing it), a bogus setup every 20 samples, and
/// three bad greetings — a wrong layout, a pid not its own, and (once the run is under way) a
/// right-hash Hello of its own.
fn rogue(id: String, stop: Arc<AtomicBool>) -> Mischief {
    let run = RunId::new(&id).unwrap();
    // Before the node: a rogue leaves nothing behind either.
    let _leftovers = ipc::Leftovers::<Ipc>::new(&run);
    let node = ipc::node::<Ipc>(&run, "rogue").unwrap();
    let hello_service = open::<Hello>(&node, &run, Channel::Hello);
    let hello = ipc::publisher(&hello_service, Channel::Hello).unwrap();
    let state = ipc::subscriber(
        &open::<StateSample>(&node, &run, Channel::State),
        Channel::State,
    )
    .unwrap();
    let command = ipc::publisher(
        &open::<Command>(&node, &run, Channel::Command),
        Channel::Command,
    )
    .unwrap();
    let setup = ipc::publisher(
        &open::<ControllerSetup>(&node, &run, Channel::Setup),
        Channel::Setup,
    )
    .unwrap();
    let mut m = Mischief::default();
    let bogus = ControllerSetup {
        magnets: 2,
        ..ControllerSetup::default()
    };
    // The plant's subscribers are created right after its services: wait for its Hello one.
    let started = Instant::now();
    while ipc::subscriber_count(&hello_service) == 0 {
        assert!(
            started.elapsed() < LIMIT,
            "the plant never subscribed to hello"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut wrong_layout = Hello::new(HELLO);
    wrong_layout.layout_hash = LAYOUT_HASH ^ 1;
    let mut false_pid = Hello::new(HELLO);
    false_pid.pid = 1;
    for h in [wrong_layout, false_pid] {
        ipc::send(&hello, Channel::Hello, h).unwrap();
        m.hellos += 1;
    }
    let mut last = None;
    let mut next_setup = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        // While the controller attaches, a bogus setup every 2 ms for it to find.
        if last.is_none() && Instant::now() >= next_setup {
            ipc::send(&setup, Channel::Setup, bogus).unwrap();
            m.setups += 1;
            next_setup += Duration::from_millis(2);
        }
        let Some(s) = ipc::receive(&state, Channel::State).unwrap() else {
            // Polling, not spinning: on 2 cores a third spinning process would starve the loop.
            std::thread::sleep(Duration::from_micros(20));
            continue;
        };
        let n = s.value.seq;
        if n == SHUTDOWN_SEQ || last == Some(n) {
            continue;
        }
        last = Some(n);
        for answers in [n + 1, n] {
            let mut c = Command {
                answers_seq: answers,
                magnets: s.value.magnets,
                lateral_force_n: 1.0e5,
                ..Command::default()
            };
            c.voltage_v.fill(250.0);
            ipc::send(&command, Channel::Command, c).unwrap();
            m.commands += 1;
        }
        if n % 20 == 0 {
            ipc::send(&setup, Channel::Setup, bogus).unwrap();
            m.setups += 1;
        }
        if n >= 300 && m.hellos == 2 {
            // Mid-run, a right-hash Hello of its own: refused, never a restart.
            ipc::send(&hello, Channel::Hello, Hello::new(HELLO)).unwrap();
            m.hellos += 1;
        }
    }
    m
}

/// Runs the plant with `args` beside a rogue; the rogue's account and the plant's output.
fn run_beside_a_rogue(tag: &str, args: &[&str]) -> (Mischief, std::path::PathBuf, String) {
    let out = scratch(&format!("rogue-{tag}"));
    let id = run_id(&format!("rogue{tag}"));
    let stop = Arc::new(AtomicBool::new(false));
    let rogue = {
        let (id, stop) = (id.clone(), stop.clone());
        std::thread::spawn(move || rogue(id, stop))
    };
    let mut cmd = plant();
    cmd.arg("run")
        .args(args)
        .args(["--quiet", "--run-id", &id, "--out"])
        .arg(&out);
    let o = run_with_watchdog(cmd, LIMIT);
    stop.store(true, Ordering::Relaxed);
    let m = rogue.join().unwrap();
    assert_eq!(leftovers_of(&id), Vec::<String>::new());
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    (m, out, err)
}

#[test]
fn a_rogue_publisher_is_never_obeyed_and_is_counted() {
    let _serial = serial();
    // Lockstep runs as fast as the controller answers: faster than the rogue polls (it sleeps
    // between polls so as not to starve the loop on 2 cores), which sees one sample in ten or so.
    // 10 s of periods give it enough to race.
    let args = [
        "--spans",
        "3",
        "--duration",
        "10",
        "--pace",
        "lockstep",
        "--on-loss",
        "hold",
    ];
    let (m, out, err) = run_beside_a_rogue("lockstep", &args);
    assert!(m.commands > 1000 && m.setups > 20 && m.hellos == 3, "{m:?}");
    // The car felt none of it: the same time history as the offline run, bit for bit.
    let sim = scratch("rogue-sim");
    let mut cmd = plant();
    cmd.arg("simulate")
        .args(["--spans", "3", "--duration", "10", "--quiet", "--out"])
        .arg(&sim);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["timeseries.csv", "summary.json"] {
        assert!(
            std::fs::read(out.join(f)).unwrap() == std::fs::read(sim.join(f)).unwrap(),
            "{f}: the rogue reached the car"
        );
    }
    let r = read_json(&out.join("report.json"));
    let l = &r["loop"];
    // Counted as foreign (some may be overwritten in the plant's queue: never more than sent),
    // and none of it charged to the real controller.
    let foreign = l["foreign_commands"].as_u64().unwrap();
    assert!(foreign > m.commands / 2 && foreign <= m.commands, "{l}");
    assert_eq!(l["rejected_commands"], 0, "{l}");
    assert_eq!(l["premature_commands"], 0, "{l}");
    assert_eq!(l["deadline_misses"], 0, "{l}");
    assert_eq!(l["late_replies"], 0, "{l}");
    assert_eq!(l["controller_restarts"], 0, "{l}");
    assert_eq!(l["refused_greetings"], 3, "{l}\n{err}");
    assert_eq!(r["ended"], "completed");
    assert_eq!(r["faults"].as_array().unwrap().len(), 0, "{}", r["faults"]);
    // Each refusal is said, with its reason; the controller says what it ignored.
    for reason in ["layout", "claims a pid", "admits one process only"] {
        assert!(err.contains(reason), "no refusal for '{reason}':\n{err}");
    }
    assert!(
        err.contains("ignored messages from processes other than the plant"),
        "{err}"
    );
}

#[test]
fn in_real_time_a_rogue_that_pre_empts_the_controller_does_not_fly_the_car() {
    let _serial = serial();
    let (m, out, _) = run_beside_a_rogue("realtime", &["--spans", "3", "--duration", "2"]);
    let r = read_json(&out.join("report.json"));
    let l = &r["loop"];
    assert!(m.commands > 2000, "{m:?}");
    assert!(
        l["foreign_commands"].as_u64().unwrap() > m.commands / 2,
        "{l}"
    );
    assert_eq!(l["rejected_commands"], 0, "{l}");
    assert_eq!(l["controller_restarts"], 0, "{l}");
    // The controller answered (the rogue is a third busy process on two cores, so the machine
    // may steal a few periods: under 5 %, where a rogue that blocked it would cost them all) and
    // the car flew as the controller flew it: no contact, the gap open and within its band.
    let cycles = l["cycles"].as_u64().unwrap();
    assert!(
        l["misses_excluding_late_wakeups"].as_u64().unwrap() < cycles / 20,
        "{l}"
    );
    let s = read_json(&out.join("summary.json"));
    let v = &s["vehicle"];
    assert_eq!(v["contact"], false, "{v}");
    let (lo, hi) = (
        v["gap_z_min"].as_f64().unwrap(),
        v["gap_z_max"].as_f64().unwrap(),
    );
    assert!(lo > 0.0 && hi < 0.05, "{v}");
}

/// Holds every free publisher slot of run `id`'s command channel until `stop`; `greedy`: keeps
/// grabbing any slot that frees. Returns how many it held at most.
fn hog(id: String, greedy: bool, ready: Arc<AtomicBool>, stop: Arc<AtomicBool>) -> usize {
    let run = RunId::new(&id).unwrap();
    let _leftovers = ipc::Leftovers::<Ipc>::new(&run);
    let node = ipc::node::<Ipc>(&run, "hog").unwrap();
    let f = open::<Command>(&node, &run, Channel::Command);
    // Once the controller has its publisher: it is to keep its slot, and have no other.
    let started = Instant::now();
    while ipc::publisher_count(&f) == 0 {
        assert!(started.elapsed() < LIMIT, "the controller never attached");
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut held = Vec::new();
    while let Ok(p) = ipc::publisher(&f, Channel::Command) {
        held.push(p);
    }
    ready.store(true, Ordering::Relaxed);
    let most = held.len();
    while !stop.load(Ordering::Relaxed) {
        if greedy {
            if let Ok(p) = ipc::publisher(&f, Channel::Command) {
                held.push(p);
            }
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    most.max(held.len())
}

/// A 2.5 s run, its controller killed at 1 s and restarted at 1.3 s, while a hog holds every
/// other slot of the command channel: (exit code, report, hog's slots, stderr).
fn restart_beside_a_hog(
    tag: &str,
    greedy: bool,
) -> (Option<i32>, serde_json::Value, usize, String) {
    let out = scratch(&format!("hog-{tag}"));
    let id = run_id(&format!("hog{tag}"));
    let mut cmd = plant();
    cmd.args(["run", "--spans", "2", "--duration", "2.5", "--quiet"])
        .args([
            "--fault",
            "kill@1",
            "--fault",
            "restart@1.3",
            "--run-id",
            &id,
            "--out",
        ])
        .arg(&out);
    let child = start(cmd);
    let started = Instant::now();
    let (ready, stop) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicBool::new(false)),
    );
    let hogging = {
        let (id, ready, stop) = (id.clone(), ready.clone(), stop.clone());
        std::thread::spawn(move || hog(id, greedy, ready, stop))
    };
    while !ready.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(
        started.elapsed() < Duration::from_millis(900),
        "too late to hog before the kill"
    );
    let (status, err) = finish(child, LIMIT);
    stop.store(true, Ordering::Relaxed);
    let held = hogging.join().unwrap();
    assert_eq!(leftovers_of(&id), Vec::<String>::new());
    assert!(out.join("report.json").is_file(), "{status}: {err}");
    (
        status.code(),
        read_json(&out.join("report.json")),
        held,
        err,
    )
}

#[test]
fn a_restart_finds_a_free_slot_while_a_rogue_holds_every_other() {
    let _serial = serial();
    let (code, r, held, err) = restart_beside_a_hog("free", false);
    // Every slot but the controller's was the hog's.
    assert_eq!(held, ipc::MAX_PORTS - 1, "{err}");
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(r["loop"]["controller_restarts"], 1, "{}", r["loop"]);
    let restart = fault_record(&r, "restart@1.3");
    assert_eq!(restart["kind"], "controller_restart", "{restart}");
}

#[test]
fn a_restart_blocked_by_a_rogue_is_reported_as_blocked() {
    let _serial = serial();
    let (code, r, _, err) = restart_beside_a_hog("greedy", true);
    let restart = fault_record(&r, "restart@1.3");
    assert_eq!(restart["kind"], "restart_failed", "{restart}\n{err}");
    assert!(err.contains("exited before it attached"), "{err}");
    assert_eq!(r["loop"]["controller_restarts"], 0);
    // Never recovered: the verdict says so.
    assert_eq!(code, Some(5), "{err}");
}
