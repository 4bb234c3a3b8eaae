//! The live viewer (`maglev-scope`) against real runs: in a real browser (headless Chromium
//! over the DevTools protocol), as a Foxglove WebSocket server, as an MCAP recorder (read back
//! with the `mcap` crate and with PyPI's `mcap`), and as a passive onlooker that a run never
//! notices (killed, two at once, a browser that leaves and comes back, a viewer that waits for
//! the run), with its bad inputs.

use maglev_shared::clock::monotonic_ns;
use maglev_tests::scope::*;
use maglev_tests::*;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Where the tests keep what they make for people to look at (screenshots).
fn artefacts() -> PathBuf {
    let d = root().join("target/scope-artefacts");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The viewer and the browser stay off the controller's core (1), as `run --scope` does.
const VIEWER_CORES: &str = "0";

fn plant_run(id: &str, out: &Path, seconds: f64, extra: &[&str]) -> Child {
    let mut cmd = plant();
    cmd.args(["run", "--quiet", "--run-id", id, "--duration"])
        .arg(seconds.to_string())
        .arg("--out")
        .arg(out)
        .args(extra);
    start(cmd)
}

fn exit_code(s: std::process::ExitStatus) -> u32 {
    s.code().expect("exited, not killed") as u32
}

/// The page's state as JSON.
fn page(b: &mut Browser, tab: &Tab) -> Value {
    let s = b.eval(
        tab,
        "JSON.stringify({phase: scope.phase, verdict: scope.verdict, latest: scope.latest, \
         seen: scope.firstSeen, buckets: scope.buckets.length, connected: scope.connected, \
         first_seq: scope.firstSeq, lost: scope.lost})",
    );
    serde_json::from_str(s.as_str().unwrap()).unwrap()
}

#[test]
fn the_page_follows_a_real_time_run_in_a_real_browser() {
    let _g = serial();
    let dir = scratch("scope-page");
    let id = run_id("page");
    let out = dir.join("run");
    // The viewer first: it waits for the run, and the page says so.
    let viewer = Viewer::start(
        &dir,
        "a",
        &["--run-id", &id, "--wait", "--cores", VIEWER_CORES],
    );
    viewer.wait_for("waiting", Duration::from_secs(5), |s| {
        s["phase"] == "waiting"
    });
    let mut b = Browser::launch(&dir, &[0]);
    let mut tab = b.open(&viewer.url());
    b.wait_true(
        &tab,
        "window.scope !== undefined && scope.everConnected && scope.phase === 'waiting' && \
         document.getElementById('overlay').textContent.includes('waiting for run')",
        Duration::from_secs(30),
    );
    let plant = plant_run(
        &id,
        &out,
        8.0,
        &["--fault", "stall@3:100ms", "--fault", "delay@5-6:300us"],
    );
    let mut shown: BTreeMap<u64, Value> = BTreeMap::new();
    let mut seen_after_ns: BTreeMap<String, (u64, f64)> = BTreeMap::new();
    let (mut shot, mut reconnected) = (false, false);
    let mut second: Option<Viewer> = None;
    let started = Instant::now();
    loop {
        let s = page(&mut b, &tab);
        let now = monotonic_ns();
        for (key, f) in s["seen"].as_object().unwrap() {
            let kind = f["kind"].as_str().unwrap();
            if !seen_after_ns.contains_key(kind) {
                let begin: u64 = f["begin_mono_ns"].as_str().unwrap().parse().unwrap();
                assert!(begin > 0, "{key}: no start instant");
                seen_after_ns.insert(
                    kind.to_string(),
                    (now.saturating_sub(begin), f["begin_t"].as_f64().unwrap()),
                );
            }
        }
        let t = s["latest"]["t_s"].as_f64().unwrap_or(0.0);
        if let Some(seq) = s["latest"]["seq"].as_u64() {
            shown.entry(seq).or_insert_with(|| s["latest"].clone());
        }
        if t > 1.5 && second.is_none() {
            // A second viewer at once, joining late.
            second = Some(Viewer::start(
                &dir,
                "b",
                &["--run-id", &id, "--cores", VIEWER_CORES],
            ));
        }
        if t > 2.0 && !reconnected {
            // The browser leaves and comes back: the new page gets the whole history.
            let before = s["buckets"].as_u64().unwrap();
            b.close(tab);
            tab = b.open(&viewer.url());
            b.wait_true(
                &tab,
                &format!("scope.connected && scope.buckets.length >= {before} && scope.buckets[0].s0 === 0"),
                Duration::from_secs(10),
            );
            reconnected = true;
        }
        if t > 5.3 && !shot {
            b.screenshot(&tab, &artefacts().join("scope-page.png"));
            shot = true;
        }
        if s["phase"] == "ended" {
            break;
        }
        assert!(started.elapsed() < LIMIT, "the page never said ended");
        std::thread::sleep(Duration::from_millis(40));
    }
    let (status, stderr) = finish(plant, LIMIT);
    let code = exit_code(status);
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["exit_status"], json!(code), "{stderr}");
    // The page says ended, with the verdict the plant exited with.
    let badge = b.eval(&tab, "document.getElementById('state').textContent");
    let badge = badge.as_str().unwrap();
    let verdict = report["verdict"].as_str().unwrap();
    assert!(
        badge.contains("ended")
            && badge.contains(verdict)
            && badge.contains(&format!("exit {code}")),
        "badge {badge:?}, verdict {verdict} {code}"
    );
    assert!(shot && reconnected);

    // The values shown change, and are the run's time history.
    let ts = TimeSeries::read(&out.join("timeseries.csv"));
    assert!(
        shown.len() >= 30,
        "only {} distinct samples shown",
        shown.len()
    );
    let distinct_gaps: std::collections::BTreeSet<u64> = shown
        .values()
        .map(|l| l["gap_z_min_m"].as_f64().unwrap().to_bits())
        .collect();
    assert!(distinct_gaps.len() >= 20, "the gap shown does not change");
    for (seq, l) in &shown {
        assert_equals_row(
            &ts,
            *seq,
            |c| l[c].as_f64().unwrap_or(f64::NAN),
            "page readout",
        );
    }
    // The plots' envelope: each bucket's min/max are those of its periods' rows.
    let buckets = b.eval(&tab, "JSON.stringify(scope.buckets)");
    let buckets: Vec<Value> = serde_json::from_str(buckets.as_str().unwrap()).unwrap();
    assert_eq!(
        buckets[0]["s0"],
        json!(0),
        "the waiting viewer saw the first period"
    );
    let (gmin, gmax, al) = (
        ts.col("gap_z_min_m"),
        ts.col("gap_z_max_m"),
        ts.col("a_l_m_s2"),
    );
    let mut checked = 0;
    for bk in &buckets {
        let (s0, s1) = (bk["s0"].as_u64().unwrap(), bk["s1"].as_u64().unwrap());
        if bk["n"].as_u64().unwrap() != s1 - s0 + 1 {
            continue; // a bucket with periods the viewer lost
        }
        let rows: Vec<&[f64]> = (s0..=s1).map(|s| ts.row_of_period(s)).collect();
        let lo = rows.iter().map(|r| r[gmin]).fold(f64::INFINITY, f64::min);
        let hi = rows
            .iter()
            .map(|r| r[gmax])
            .fold(f64::NEG_INFINITY, f64::max);
        let mags = bk["gap"].as_array().unwrap();
        let shown_lo = mags
            .iter()
            .map(|r| r[0].as_f64().unwrap())
            .fold(f64::INFINITY, f64::min);
        let shown_hi = mags
            .iter()
            .map(|r| r[1].as_f64().unwrap())
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(
            (shown_lo, shown_hi),
            (lo, hi),
            "bucket {s0}–{s1}: gap envelope"
        );
        let al_hi = rows.iter().map(|r| r[al]).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(
            bk["a_l"][1].as_f64().unwrap(),
            al_hi,
            "bucket {s0}–{s1}: a_l"
        );
        checked += 1;
    }
    assert!(
        checked * 10 >= buckets.len() * 9,
        "{checked} of {} buckets complete",
        buckets.len()
    );

    // Each fault appeared within 1 s of its start.
    for kind in ["stall", "delay"] {
        let (after_ns, begin_t) = seen_after_ns
            .get(kind)
            .unwrap_or_else(|| panic!("{kind} never appeared on the page: {seen_after_ns:?}"));
        assert!(
            *after_ns < 1_000_000_000,
            "{kind} (from t = {begin_t} s) appeared {:.0} ms after it began",
            *after_ns as f64 / 1e6
        );
        eprintln!(
            "{kind}: on the page {:.0} ms after it began",
            *after_ns as f64 / 1e6
        );
    }

    // The second viewer, joined late, saw the end too.
    let second = second.unwrap();
    let s2 = second.wait_for("ended", Duration::from_secs(10), |s| s["phase"] == "ended");
    assert_eq!(s2["verdict"], json!(code));
    assert!(s2["first_seq"].as_u64().unwrap() > 0, "it joined late");

    // The same page replays the finished run.
    let replay = Viewer::start(
        &dir,
        "replay",
        &["--replay", out.to_str().unwrap(), "--cores", VIEWER_CORES],
    );
    let rtab = b.open(&replay.url());
    b.wait_true(
        &rtab,
        "scope.phase === 'ended' && scope.meta.mode === 'replay' && scope.buckets.length > 0",
        Duration::from_secs(20),
    );
    let rb = b.eval(
        &rtab,
        "JSON.stringify([scope.verdict, scope.buckets.length, scope.buckets[100]])",
    );
    let rb: Value = serde_json::from_str(rb.as_str().unwrap()).unwrap();
    assert_eq!(rb[0], json!(code));
    let bk = &rb[2];
    let (s0, s1) = (bk["s0"].as_u64().unwrap(), bk["s1"].as_u64().unwrap());
    // A replay's rows are periods s, from t = s·Δt (row s).
    let lo = (s0..=s1)
        .map(|s| ts.rows[s as usize][gmin])
        .fold(f64::INFINITY, f64::min);
    assert_eq!(
        bk["gap"][0][0].as_f64().unwrap(),
        lo,
        "replay bucket {s0}–{s1}"
    );
    let faults = b.eval(&rtab, "scope.faults.map(f => f.kind).join(',')");
    assert!(faults.as_str().unwrap().contains("stall"), "{faults}");
    b.screenshot(&rtab, &artefacts().join("scope-replay.png"));

    drop(b);
    for v in [viewer, second, replay] {
        let mut v = v;
        let s = v.child.stop(Duration::from_secs(5)).expect("stopped");
        assert!(s.success(), "a viewer exited {s:?}: {}", v.stderr());
    }
    assert!(leftovers_of(&id).is_empty(), "{:?}", leftovers_of(&id));
    if std::env::var_os("MAGLEV_UPDATE_SCREENSHOT").is_some() {
        std::fs::copy(
            artefacts().join("scope-page.png"),
            root().join("docs/images/scope-page.png"),
        )
        .unwrap();
    }
}

/// Reads Foxglove WebSocket messages until the run-ended status or `limit`.
fn foxglove_session(port: u16, plant_start: impl FnOnce()) -> (Value, Value, Vec<(u64, Vec<u8>)>) {
    let (mut ws, chosen) = ws_connect(port, "/", Some("foxglove.sdk.v1"));
    assert_eq!(chosen.as_deref(), Some("foxglove.sdk.v1"));
    let text = |ws: &mut tungstenite::WebSocket<std::net::TcpStream>| loop {
        if let tungstenite::Message::Text(t) = ws.read().unwrap() {
            return serde_json::from_str::<Value>(t.as_str()).unwrap();
        }
    };
    let info = text(&mut ws);
    let adv = text(&mut ws);
    let channel = adv["channels"][0]["id"].clone();
    ws.send(tungstenite::Message::text(
        json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel}]}).to_string(),
    ))
    .unwrap();
    plant_start();
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let mut frames = Vec::new();
    let t = Instant::now();
    loop {
        match ws.read() {
            Ok(tungstenite::Message::Binary(b)) => {
                assert_eq!(b[0], 0x01, "message data");
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                let stamp = u64::from_le_bytes(b[5..13].try_into().unwrap());
                frames.push((stamp, b[13..].to_vec()));
            }
            Ok(tungstenite::Message::Text(t)) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "status" && v["message"].as_str().unwrap().starts_with("run ended") {
                    break;
                }
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("Foxglove connection: {e}"),
        }
        assert!(t.elapsed() < LIMIT, "no run-ended status");
    }
    (info, adv, frames)
}

#[test]
fn foxglove_clients_and_the_recording_get_every_period() {
    let _g = serial();
    let dir = scratch("scope-foxglove");
    let id = run_id("fox");
    let out = dir.join("run");
    let mcap_path = dir.join("rec.mcap");
    let viewer = Viewer::start(
        &dir,
        "fox",
        &[
            "--run-id",
            &id,
            "--wait",
            "--record",
            mcap_path.to_str().unwrap(),
            "--cores",
            VIEWER_CORES,
        ],
    );
    viewer.wait_for("waiting", Duration::from_secs(5), |s| {
        s["phase"] == "waiting"
    });
    // The older subprotocol name is served too.
    let (_old, chosen) = ws_connect(viewer.port, "/", Some("foxglove.websocket.v1"));
    assert_eq!(chosen.as_deref(), Some("foxglove.websocket.v1"));
    let mut plant = None;
    let (info, adv, frames) = foxglove_session(viewer.port, || {
        plant = Some(plant_run(&id, &out, 4.0, &[]));
    });
    let (status, stderr) = finish(plant.unwrap(), LIMIT);
    let code = exit_code(status);
    assert_eq!(info["op"], "serverInfo");
    assert!(info["name"].as_str().unwrap().contains("maglev-scope"));
    let ch = &adv["channels"][0];
    assert_eq!(adv["op"], "advertise");
    assert_eq!(
        (
            ch["topic"].as_str(),
            ch["encoding"].as_str(),
            ch["schemaEncoding"].as_str()
        ),
        (Some("/maglev/telemetry"), Some("cdr"), Some("ros2msg"))
    );
    let schema = ch["schema"].as_str().unwrap();

    // Every period, decoded from the advertised schema alone, equals the time history.
    let ts = TimeSeries::read(&out.join("timeseries.csv"));
    let periods = ts.rows.len() as u64 - 1;
    let decoded: Vec<BTreeMap<String, Val>> = frames
        .iter()
        .map(|(stamp, d)| {
            let m = decode_cdr(schema, d);
            assert_eq!(
                *stamp,
                (m["t_sim_s"].f() * 1e9).round() as u64,
                "stamp = t_sim"
            );
            m
        })
        .collect();
    let seqs: Vec<u64> = decoded.iter().map(|m| m["seq"].u()).collect();
    let running: Vec<u64> = decoded
        .iter()
        .filter(|m| m["state"].u() != 2)
        .map(|m| m["seq"].u())
        .collect();
    assert_eq!(running, (0..periods).collect::<Vec<_>>(), "{stderr}");
    let last = decoded.last().unwrap();
    assert_eq!((last["state"].u(), last["verdict"].u()), (2, code as u64));
    for m in &decoded {
        let seq = m["seq"].u();
        assert_equals_row(&ts, seq, |c| message_column(m, c), "Foxglove message");
        let gaps = m["gap_z_m"].floats();
        assert_eq!(gaps.len() as u64, m["gap_z_m"].floats().len() as u64);
        assert_eq!(
            gaps.iter().copied().fold(f64::INFINITY, f64::min),
            m["gap_z_min_m"].f()
        );
    }
    assert!(seqs.len() as u64 > periods);
    // The shipped layout plots only fields the schema has.
    let layout: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("scope/foxglove-layout.json")).unwrap(),
    )
    .unwrap();
    let mut paths = 0;
    for panel in layout["configById"].as_object().unwrap().values() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let v = p["value"].as_str().unwrap();
            let field = v
                .strip_prefix("/maglev/telemetry.")
                .unwrap_or_else(|| panic!("{v}: not the telemetry topic"));
            let field = field.split('[').next().unwrap();
            assert!(
                last.contains_key(field),
                "layout path {v}: no field {field}"
            );
            paths += 1;
        }
    }
    assert!(paths >= 10);

    // The recording: every period, read back with the mcap crate.
    let mut viewer = viewer;
    assert!(viewer.child.stop(Duration::from_secs(5)).unwrap().success());
    let bytes = std::fs::read(&mcap_path).expect("the recording is in place");
    let mut recorded = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.expect("a valid MCAP");
        assert_eq!(m.channel.topic, "/maglev/telemetry");
        assert_eq!(m.channel.message_encoding, "cdr");
        let s = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (s.name.as_str(), s.encoding.as_str()),
            ("maglev_msgs/msg/Telemetry", "ros2msg")
        );
        let d = decode_cdr(std::str::from_utf8(&s.data).unwrap(), &m.data);
        assert_eq!(m.log_time, (d["t_sim_s"].f() * 1e9).round() as u64);
        recorded.push(d);
    }
    let rec_running: Vec<u64> = recorded
        .iter()
        .filter(|m| m["state"].u() != 2)
        .map(|m| m["seq"].u())
        .collect();
    assert_eq!(
        rec_running,
        (0..periods).collect::<Vec<_>>(),
        "every period recorded once"
    );
    for m in &recorded {
        assert_equals_row(&ts, m["seq"].u(), |c| message_column(m, c), "MCAP message");
    }
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(!summary.chunk_indexes.is_empty(), "indexed chunks");
    // And with PyPI's mcap and its ROS 2 decoder (another implementation of the schema).
    let py = python_mcap();
    let o = Command::new(py)
        .arg("-c")
        .arg(PY_READ)
        .arg(&mcap_path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), recorded.len());
    for r in &rows {
        let seq = r[0].as_u64().unwrap();
        let row = ts.row_of_period(seq);
        assert_eq!(r[1].as_f64().unwrap(), row[ts.col("t_s")]);
        assert_eq!(r[2].as_f64().unwrap(), row[ts.col("gap_z_min_m")]);
        assert_eq!(r[3].as_f64().unwrap(), row[ts.col("u_vc_m")]);
    }
    assert!(leftovers_of(&id).is_empty());
}

const PY_READ: &str = r#"
import json, sys
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, m in reader.iter_decoded_messages(topics=["/maglev/telemetry"]):
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        assert min(m.gap_z_m) == m.gap_z_min_m
        print(json.dumps([m.seq, m.t_sim_s, m.gap_z_min_m, m.u_vc_m]))
"#;

/// A virtual environment with PyPI's mcap and mcap-ros2-support (made on first use).
fn python_mcap() -> PathBuf {
    python_venv(
        "python-venv-mcap",
        "mcap, mcap_ros2.decoder",
        &["mcap==1.6.0", "mcap-ros2-support==0.6.0"],
    )
}

#[test]
fn a_killed_viewer_leaves_the_run_untouched() {
    let _g = serial();
    let dir = scratch("scope-kill");
    let id = run_id("kill");
    let out = dir.join("run");
    let mut doomed = Viewer::start(
        &dir,
        "doomed",
        &["--run-id", &id, "--wait", "--cores", VIEWER_CORES],
    );
    let mut other = Viewer::start(
        &dir,
        "other",
        &["--run-id", &id, "--wait", "--cores", VIEWER_CORES],
    );
    let plant = plant_run(&id, &out, 5.0, &[]);
    doomed.wait_for("running", Duration::from_secs(30), |s| {
        s["latest"]["t_s"].as_f64().is_some_and(|t| t > 1.5)
    });
    doomed.child.kill();
    let (status, stderr) = finish(plant, LIMIT);
    assert!(
        status.success(),
        "the run failed with a viewer killed: {stderr}"
    );
    let report = read_json(&out.join("report.json"));
    assert_eq!(report["loop"]["telemetry_failed"], json!(0));
    let s = other.wait_for("ended", Duration::from_secs(10), |s| s["phase"] == "ended");
    assert_eq!(
        (s["verdict"].clone(), s["first_seq"].clone()),
        (json!(0), json!(0))
    );
    assert!(other.child.stop(Duration::from_secs(5)).unwrap().success());
    assert!(leftovers_of(&id).is_empty(), "{:?}", leftovers_of(&id));
}

#[test]
fn maglev_plant_run_scope_starts_the_viewer_beside_the_run() {
    let _g = serial();
    let dir = scratch("scope-flag");
    let id = run_id("flag");
    let out = dir.join("run");
    let _ = scope_bin();
    let port = free_port();
    let plant = plant_run(
        &id,
        &out,
        4.0,
        &["--scope", "--scope-port", &port.to_string()],
    );
    let t = Instant::now();
    let state = loop {
        if let Some(s) = http_get(port, "/state.json") {
            let v: Value = serde_json::from_str(&s).unwrap();
            if v["phase"] == "running" {
                break v;
            }
        }
        assert!(t.elapsed() < LIMIT, "the viewer never showed the run");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(state["meta"]["run_id"], json!(id));
    let viewer_pids = processes_with(&format!("maglev-scope --run-id {id}"));
    assert_eq!(viewer_pids.len(), 1);
    // Its cores: every one but the controller's (1).
    let status = std::fs::read_to_string(format!("/proc/{}/status", viewer_pids[0])).unwrap();
    let allowed = status
        .lines()
        .find(|l| l.starts_with("Cpus_allowed_list"))
        .unwrap()
        .to_string();
    let sched = std::fs::read_to_string(format!("/proc/{}/sched", viewer_pids[0])).unwrap();
    let (status_code, stderr) = finish(plant, LIMIT);
    assert!(status_code.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("http://127.0.0.1:{port}/")),
        "no URL printed: {stderr}"
    );
    assert!(
        !allowed.ends_with("\t1") && !allowed.contains("0-1"),
        "{allowed}"
    );
    let policy = sched
        .lines()
        .find(|l| l.starts_with("policy"))
        .unwrap()
        .split(':')
        .nth(1)
        .unwrap()
        .trim()
        .to_string();
    assert_eq!(policy, "5", "SCHED_IDLE (5): {sched}");
    assert!(
        !process_alive(viewer_pids[0]),
        "the viewer outlived the run"
    );
    assert!(leftovers_of(&id).is_empty());
}

#[test]
fn bad_input_is_refused_with_nothing_touched() {
    let _g = serial();
    let dir = scratch("scope-bad");
    let scope = |args: &[&str]| {
        let mut c = Command::new(scope_bin());
        c.args(args).env("IOX2_LOG_LEVEL", "Error");
        let o = run_with_watchdog(c, Duration::from_secs(20));
        (o.status.code(), stderr(&o))
    };
    // No run under way.
    let (code, err) = scope(&["--port", "0"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("no run under way"), "{err}");
    let id = run_id("bad");
    let out = dir.join("run");
    let plant = plant_run(&id, &out, 4.0, &[]);
    let t = Instant::now();
    while !maglev_scope::discover::runs_under_way()
        .iter()
        .any(|r| r.id.as_str() == id)
    {
        assert!(t.elapsed() < Duration::from_secs(20));
        std::thread::sleep(Duration::from_millis(50));
    }
    // An unknown run id: the error lists the runs under way.
    let (code, err) = scope(&["--run-id", "nosuchrun", "--port", "0"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("no run 'nosuchrun' under way") && err.contains(&id),
        "{err}"
    );
    // A port in use.
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port().to_string();
    let (code, err) = scope(&["--run-id", &id, "--port", &port]);
    assert_eq!(code, Some(1));
    assert!(err.contains("is in use"), "{err}");
    // A non-loopback address without --allow-remote.
    let (code, err) = scope(&["--run-id", &id, "--bind", "0.0.0.0", "--port", "0"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--allow-remote"), "{err}");
    // A recording that exists is refused, untouched.
    let existing = dir.join("old.mcap");
    std::fs::write(&existing, b"keep me").unwrap();
    let (code, err) = scope(&[
        "--run-id",
        &id,
        "--record",
        existing.to_str().unwrap(),
        "--port",
        "0",
    ]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("exists") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(std::fs::read(&existing).unwrap(), b"keep me");
    // An invalid run id.
    let (code, err) = scope(&["--run-id", "a/b", "--port", "0"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("invalid"), "{err}");
    // The one run under way is found without --run-id (watched, then the run ends).
    let mut c = Command::new(scope_bin());
    c.args(["--port", "0", "--linger-s", "0", "--cores", VIEWER_CORES])
        .env("IOX2_LOG_LEVEL", "Error");
    let o = run_with_watchdog(c, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("watching run {id}")),
        "{}",
        stderr(&o)
    );
    let (status, err) = finish(plant, LIMIT);
    assert!(status.success(), "the run was affected: {err}");
    assert!(leftovers_of(&id).is_empty());
}

/// A recording whose disk fills up ends cleanly: the viewer says so, the file is a valid MCAP
/// of every period up to where it stopped, and the run goes on untouched. (A small tmpfs
/// mounted by the test: needs root, as CI is.)
#[test]
fn a_disk_that_fills_ends_the_recording_cleanly() {
    let _g = serial();
    let dir = scratch("scope-full");
    let mnt = dir.join("small");
    std::fs::create_dir_all(&mnt).unwrap();
    let o = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=2m", "tmpfs"])
        .arg(&mnt)
        .output()
        .expect("mount runs");
    assert!(
        o.status.success(),
        "cannot mount a small tmpfs (this test needs root): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _unmount = Unmount(mnt.clone());
    let id = run_id("full");
    let out = dir.join("run");
    let rec = mnt.join("rec.mcap");
    let mut viewer = Viewer::start(
        &dir,
        "full",
        &[
            "--run-id",
            &id,
            "--wait",
            "--record",
            rec.to_str().unwrap(),
            "--cores",
            VIEWER_CORES,
        ],
    );
    let plant = plant_run(&id, &out, 5.0, &[]);
    let (status, err) = finish(plant, LIMIT);
    assert!(status.success(), "the run was affected: {err}");
    // The note comes once the recorder has closed the file, a moment after the run ended.
    let s = viewer.wait_for("ended, recording closed", Duration::from_secs(10), |s| {
        s["phase"] == "ended" && s["notes"].as_array().is_some_and(|n| !n.is_empty())
    });
    let notes = s["notes"].to_string();
    assert!(notes.contains("stopped early"), "{notes}");
    assert!(viewer.child.stop(Duration::from_secs(5)).unwrap().success());
    assert!(
        viewer.stderr().contains("No space left"),
        "{}",
        viewer.stderr()
    );
    let bytes = std::fs::read(&rec).unwrap();
    let seqs: Vec<u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.expect("a valid MCAP up to where it stopped");
            let s = m.channel.schema.as_ref().unwrap();
            decode_cdr(std::str::from_utf8(&s.data).unwrap(), &m.data)["seq"].u()
        })
        .collect();
    assert!(seqs.len() > 500, "only {} periods kept", seqs.len());
    assert_eq!(
        seqs,
        (0..seqs.len() as u64).collect::<Vec<_>>(),
        "from the first, none missing"
    );
    assert!(leftovers_of(&id).is_empty());
}

#[test]
fn the_viewers_verdict_names_are_the_plants() {
    let plant: Vec<(u32, String)> = maglev_plant_app::ending::Ending::run_verdicts()
        .map(|e| (u32::from(e.code()), e.name().to_string()))
        .collect();
    let scope: Vec<(u32, String)> = maglev_scope::verdict::VERDICTS
        .iter()
        .map(|(c, n)| (*c, n.to_string()))
        .collect();
    assert_eq!(scope, plant);
}
