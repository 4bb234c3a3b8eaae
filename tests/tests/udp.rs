//! The contract over UDP on loopback (docs/PROTOCOL.md, "Over UDP"): the real plant listening
//! (`run --controller udp --listen`), the built-in controller (`maglev-controller --udp`) and
//! the Python example (`--udp`, the standard library only) as its controllers. In lockstep both
//! reproduce `simulate` byte for byte; a hostile sender beside them (another port, another
//! hash, cut, long, garbage; replays forged with the controller's own address; a flood) changes
//! nothing in the car's time history and everything it sent is counted; a controller whose
//! address changes is admitted again; kill, restart and margins work over UDP; bad input fails
//! clearly and leaves nothing.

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

/// Greets over `s` until admitted (counting refusals), then says "ready" until the setup
/// comes: the law it sets up.
fn attach(
    s: &UdpSocket,
    buf: &mut [u8; MAX_DATAGRAM + 1],
    out: &mut [u8; MAX_DATAGRAM],
    refused: &mut u64,
) -> maglev_controller::ControlLaw {
    use maglev_shared::contract::{Welcome, ADMITTED, READY};
    use maglev_shared::messages::ControllerSetup;
    use maglev_shared::udp::Kind;
    let until = Instant::now() + Duration::from_secs(10);
    let mut admitted = false;
    while Instant::now() < until {
        let kind = if admitted { READY } else { HELLO };
        let n = udp::encode(&Hello::new(kind), 0, out);
        let _ = s.send(&out[..n]);
        let Ok(n) = s.recv(buf) else { continue };
        match udp::header(&buf[..n]) {
            Ok((Kind::Welcome, _)) => {
                let w: Welcome = udp::decode(&buf[..n]).unwrap();
                if w.accepted == ADMITTED {
                    admitted = true;
                } else {
                    *refused += 1;
                }
            }
            Ok((Kind::Setup, _)) if admitted => {
                let setup: ControllerSetup = udp::decode(&buf[..n]).unwrap();
                return maglev_controller::ControlLaw::new(&setup).unwrap();
            }
            _ => {}
        }
    }
    panic!("the roaming controller was never admitted");
}

/// What a test controller's socket brought (a value of the moment, never stored).
#[allow(clippy::large_enum_variant)]
enum Next {
    Sample(maglev_shared::messages::StateSample),
    Shutdown,
    Nothing,
}

fn next_sample(s: &UdpSocket, buf: &mut [u8; MAX_DATAGRAM + 1]) -> Next {
    let Ok(n) = s.recv(buf) else {
        return Next::Nothing;
    };
    if !matches!(
        udp::header(&buf[..n]),
        Ok((maglev_shared::udp::Kind::State, _))
    ) {
        return Next::Nothing;
    }
    let sample: maglev_shared::messages::StateSample = udp::decode(&buf[..n]).unwrap();
    if sample.seq == maglev_shared::contract::SHUTDOWN_SEQ {
        Next::Shutdown
    } else {
        Next::Sample(sample)
    }
}

/// Answers `sample` with the law's command; the datagram's length in `out`.
fn answer(
    s: &UdpSocket,
    law: &mut maglev_controller::ControlLaw,
    sample: &maglev_shared::messages::StateSample,
    cmd: &mut Command,
    out: &mut [u8; MAX_DATAGRAM],
) -> usize {
    law.update(sample, cmd);
    let n = udp::encode(cmd, 0, out);
    let _ = s.send(&out[..n]);
    n
}

/// A controller over UDP from the codec and the law alone, whose address changes after
/// `switch_after` answers (a NAT rebinding, a board whose stack restarted): from then on it
/// sends from another port — the command it would have sent next first — and greets until
/// the plant admits it there. Returns the greetings the plant refused.
fn roaming_controller(plant: SocketAddr, switch_after: u64) -> u64 {
    let open = || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.connect(plant).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(2))).unwrap();
        s
    };
    let mut buf = [0u8; MAX_DATAGRAM + 1];
    let mut out = [0u8; MAX_DATAGRAM];
    let mut refused = 0;
    let mut sock = open();
    let mut law = attach(&sock, &mut buf, &mut out, &mut refused);
    let mut cmd = Command::default();
    let (mut answered, mut switched) = (0u64, false);
    let until = Instant::now() + Duration::from_secs(30);
    while Instant::now() < until {
        let s = match next_sample(&sock, &mut buf) {
            Next::Sample(s) => s,
            Next::Nothing => continue,
            Next::Shutdown => break,
        };
        answer(&sock, &mut law, &s, &mut cmd, &mut out);
        answered += 1;
        if answered == switch_after && !switched {
            switched = true;
            sock = open();
            cmd.answers_seq += 1;
            let n = udp::encode(&cmd, 0, &mut out);
            sock.send(&out[..n]).unwrap();
            law = attach(&sock, &mut buf, &mut out, &mut refused);
        }
    }
    refused
}

#[test]
fn a_controller_whose_address_changes_mid_run_is_counted_then_admitted_again() {
    let _serial = serial();
    let dir = scratch("udp-roaming");
    let addr = free_port();
    let p = plant_udp(
        addr,
        &dir.join("run"),
        &["--model", "ems", "--spans", "3", "--duration", "2"],
    );
    let refused = std::thread::spawn(move || roaming_controller(addr, 500))
        .join()
        .unwrap();
    let (status, err) = finish(p, LIMIT);
    assert!(status.success(), "plant: {err}");
    let l = read_json(&dir.join("run/report.json"))["loop"].clone();
    // The old address's last word and the new one's first are both counted, and the new
    // address is admitted once the old one has been silent for --lost-after periods.
    assert!(l["foreign_commands"].as_u64().unwrap() >= 1, "{l}");
    assert_eq!(l["refused_greetings"], refused, "{l}");
    assert_eq!(l["controller_restarts"], 1, "{l}");
    let misses = l["deadline_misses"].as_u64().unwrap();
    assert!((10..=200).contains(&misses), "{l}");
    assert!(err.contains("refused") || refused == 0, "{err}");
}

#[test]
fn a_flood_from_another_address_does_not_stall_the_loop() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let _serial = serial();
    let dir = scratch("udp-flood");
    let addr = free_port();
    let mut cmd = plant();
    cmd.arg("run")
        .args([
            "--model",
            "ems",
            "--spans",
            "3",
            "--duration",
            "3",
            "--quiet",
        ])
        .args(["--transport", "udp", "--listen", &addr.to_string()])
        .arg("--out")
        .arg(dir.join("run"));
    let p = start(cmd);
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // 50 datagrams a millisecond (fifty times the controller's rate), half of them well-formed
    // commands, from 0.5 s on, until the run is over.
    let flood = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(500));
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut buf = [0u8; MAX_DATAGRAM];
        let c = Command {
            magnets: 16,
            ..Command::default()
        };
        let n = udp::encode(&c, 0, &mut buf);
        let (mut sent, until) = (0u64, Instant::now() + Duration::from_secs(2));
        while !flag.load(Ordering::Relaxed) && Instant::now() < until {
            for i in 0..50 {
                let d = if i % 2 == 0 { &buf[..n] } else { &buf[..n - 3] };
                sent += u64::from(s.send_to(d, addr).is_ok());
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        sent
    });
    let (status, err) = finish(p, LIMIT);
    stop.store(true, Ordering::Relaxed);
    let sent = flood.join().unwrap();
    assert!(status.success(), "{err}");
    let l = read_json(&dir.join("run/report.json"))["loop"].clone();
    assert_eq!(l["cycles"], 3000, "{l}");
    // The loop kept its periods: few misses (a loaded machine's own, not the flood's).
    assert!(l["deadline_misses"].as_u64().unwrap() < 150, "{l}");
    let counted =
        l["foreign_commands"].as_u64().unwrap() + l["malformed_datagrams"].as_u64().unwrap();
    // What the kernel delivered was all counted (it may drop some of a flood itself).
    assert!(
        counted * 10 >= sent * 9 && counted <= sent,
        "{counted} of {sent}: {l}"
    );
    assert!(sent > 20_000, "{sent}");
}

/// Sends `payload` to `to` as a UDP datagram whose source port is `from_port` on this host,
/// through a raw socket (root): a datagram forged to come from the admitted controller.
fn send_spoofed(from_port: u16, to: SocketAddr, payload: &[u8]) {
    let SocketAddr::V4(to) = to else {
        panic!("IPv4 only")
    };
    // SAFETY: a raw socket of this test's, closed below.
    let fd = unsafe { libc::socket(libc::AF_INET, libc::SOCK_RAW, libc::IPPROTO_UDP) };
    assert!(fd >= 0, "a raw socket needs root");
    let mut pkt = Vec::with_capacity(8 + payload.len());
    pkt.extend(from_port.to_be_bytes());
    pkt.extend(to.port().to_be_bytes());
    pkt.extend(((8 + payload.len()) as u16).to_be_bytes());
    pkt.extend([0, 0]); // no checksum (IPv4 allows it)
    pkt.extend(payload);
    let addr = libc::sockaddr_in {
        sin_family: libc::AF_INET as libc::sa_family_t,
        sin_port: 0,
        sin_addr: libc::in_addr {
            s_addr: u32::from_ne_bytes(to.ip().octets()),
        },
        sin_zero: [0; 8],
    };
    // SAFETY: a valid buffer and address for the duration of the call.
    let n = unsafe {
        libc::sendto(
            fd,
            pkt.as_ptr().cast(),
            pkt.len(),
            0,
            (&addr as *const libc::sockaddr_in).cast(),
            std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t,
        )
    };
    // SAFETY: the socket opened above.
    unsafe { libc::close(fd) };
    assert_eq!(n as usize, pkt.len(), "{}", std::io::Error::last_os_error());
}

#[test]
fn commands_replayed_from_the_controllers_own_address_are_counted_and_never_obeyed() {
    let _serial = serial();
    let dir = scratch("udp-replay");
    let addr = free_port();
    let p = plant_udp(
        addr,
        &dir.join("udp"),
        &[&SM[..], &["--pace", "lockstep"]].concat(),
    );
    // The controller: the law over the codec; after every 50th answer the datagram it sent five
    // samples before is sent again, forged with its own source port (a replay on the path).
    let replays = std::thread::spawn(move || {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.connect(addr).unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(2)))
            .unwrap();
        let port = sock.local_addr().unwrap().port();
        let (mut buf, mut out) = ([0u8; MAX_DATAGRAM + 1], [0u8; MAX_DATAGRAM]);
        let mut refused = 0;
        let mut law = attach(&sock, &mut buf, &mut out, &mut refused);
        let mut cmd = Command::default();
        let mut sent: Vec<Vec<u8>> = Vec::new();
        let mut replays = 0u64;
        let until = Instant::now() + Duration::from_secs(60);
        while Instant::now() < until {
            let s = match next_sample(&sock, &mut buf) {
                Next::Sample(s) => s,
                Next::Nothing => continue,
                Next::Shutdown => break,
            };
            let n = answer(&sock, &mut law, &s, &mut cmd, &mut out);
            sent.push(out[..n].to_vec());
            // Not after the last answer: the plant reads no more once it has it.
            if sent.len().is_multiple_of(50) && sent.len() < 1000 {
                send_spoofed(port, addr, &sent[sent.len() - 6]);
                replays += 1;
            }
        }
        replays
    });
    let (status, err) = finish(p, LIMIT);
    let replays = replays.join().unwrap();
    assert!(status.success(), "{err}");
    simulate(&dir.join("sim"), &SM);
    assert!(
        timeseries(&dir.join("udp")) == timeseries(&dir.join("sim")),
        "a replayed command changed the car's motion"
    );
    let l = read_json(&dir.join("udp/report.json"))["loop"].clone();
    assert_eq!(replays, 19, "{l}");
    assert_eq!(l["duplicate_commands"], replays, "{l}");
    assert_eq!(l["foreign_commands"], 0, "{l}");
}

#[test]
fn margins_confirm_the_delay_margin_in_real_time_over_udp() {
    let _serial = serial();
    let dir = scratch("udp-margins");
    let mut cmd = plant();
    cmd.args(["margins", "--quick", "--quiet", "--dimensions", "delay_s"])
        .args([
            "--model",
            "ems",
            "--spans",
            "3",
            "--transport",
            "udp",
            "--out",
        ])
        .arg(dir.join("m"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = read_json(&dir.join("m/margins.json"));
    assert_eq!(m["controller"], "builtin_udp", "{}", m["controller"]);
    let d = &m["margins"]["delay_s"];
    let runs = d["realtime"].as_array().unwrap();
    assert_eq!(runs.len(), 2, "{d}");
    // Each confirmation ran over UDP, and they agree with the margin found in simulated time.
    for r in runs {
        let report = read_json(
            &dir.join("m")
                .join(r["dir"].as_str().unwrap())
                .join("run/report.json"),
        );
        assert_eq!(report["loop"]["transport"], "udp", "{r}");
    }
    assert_eq!(d["realtime_agrees"], true, "{d}");
    // Refused where it would mean nothing: a program of the user's speaks iceoryx2 to margins.
    let mut cmd = plant();
    cmd.args([
        "margins",
        "--quick",
        "--transport",
        "udp",
        "--controller",
        "external",
    ])
    .arg("--out")
    .arg(dir.join("refused"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--transport udp"), "{}", stderr(&o));
}

#[test]
fn the_faults_act_over_udp_as_over_iceoryx2() {
    let _serial = serial();
    // In lockstep the plant emulates them in simulated time: the same files as `simulate`.
    let dir = scratch("udp-faults");
    let args = [
        &["--model", "ems", "--spans", "3", "--duration", "2"][..],
        &SEQUENCE_FAULTS,
    ]
    .concat();
    let addr = free_port();
    let p = plant_udp(
        addr,
        &dir.join("udp"),
        &[&args[..], &["--pace", "lockstep"]].concat(),
    );
    let c = start(controller_udp(addr));
    let (status, err) = finish(p, LIMIT);
    assert!(status.success(), "{err}");
    let _ = finish(c, LIMIT);
    simulate(&dir.join("sim"), &args);
    assert!(
        timeseries(&dir.join("udp")) == timeseries(&dir.join("sim")),
        "the faults acted otherwise over UDP"
    );
    // In real time the plant holds the replies of a UDP controller back on its side of the link.
    let addr = free_port();
    let p = plant_udp(
        addr,
        &dir.join("delay"),
        &[
            "--model",
            "ems",
            "--spans",
            "3",
            "--duration",
            "2",
            "--allow-contact",
            "--fault",
            "delay@1-1.2:1500us",
        ],
    );
    let c = start(controller_udp(addr));
    let (status, err) = finish(p, LIMIT);
    assert!(status.success(), "{err}");
    let _ = finish(c, LIMIT);
    let r = read_json(&dir.join("delay/report.json"));
    let f = fault_record(&r, "delay@1-1.2:1500us");
    assert_eq!(f["kind"], "late_replies", "{f}");
    assert_eq!(f["side"], "plant", "{f}");
    let l = &r["loop"];
    assert!(l["late_replies"].as_u64().unwrap() >= 150, "{l}");
    assert_eq!(l["backup_periods"], 0, "{l}");
}
