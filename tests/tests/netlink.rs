//! A controller on the far end of a real link: three network namespaces this test makes (root,
//! as CI runs) — the plant's, the controller's, and one between them that shapes the link —
//! joined by two veth pairs. The plant listens on its veth (`--controller udp --listen
//! 10.77.1.1:47100`), the built-in controller in its own namespace reaches it through the
//! middle one. The link is shaped there: with `tc netem` where the kernel has it, else (this
//! VM's kernel has no `sch_netem`) with the udp-delay-line helper, a userspace netem of a
//! uniform jitter (tests/src/bin/udp-delay-line.rs); the test prints which.
//!
//! - Shaped as asked (300 µs each way, ±50 µs jitter, 1 % loss each way) the car flies at 1 kHz,
//!   every lost datagram a miss and nothing more.
//! - The delay margin over the link: a run whose round trip is 0.8× the margin `margins`
//!   predicts in simulated time flies, one at 1.25× fails — the two agree within the 10 % the
//!   bracket allows and more.

use maglev_plant_app::ending::Ending;
use maglev_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(180);
/// The scenario: the EMS on MG-2 at 1 kHz (its delay margin ~1.2 ms leaves room for the link).
const SM: [&str; 8] = [
    "--model",
    "ems",
    "--vehicle",
    "mg2",
    "--spans",
    "3",
    "--speed-kmh",
    "100",
];

fn sh(args: &[&str]) -> Result<(), String> {
    let o = Command::new(args[0])
        .args(&args[1..])
        .output()
        .map_err(|e| e.to_string())?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ))
    }
}

/// The three namespaces and their links, removed when dropped.
struct Net {
    plant: String,
    middle: String,
    controller: String,
    /// `tc netem` shapes the link (else the delay line does).
    netem: bool,
}

const PLANT_IP: &str = "10.77.1.1";
const MIDDLE_TO_PLANT: &str = "10.77.1.2";
const MIDDLE_TO_CONTROLLER: &str = "10.77.2.1";
const CONTROLLER_IP: &str = "10.77.2.2";

impl Net {
    fn make() -> Result<Self, String> {
        let tag = std::process::id() % 100_000;
        let n = Self {
            plant: format!("mglv-p{tag}"),
            middle: format!("mglv-m{tag}"),
            controller: format!("mglv-c{tag}"),
            netem: false,
        };
        for ns in [&n.plant, &n.middle, &n.controller] {
            sh(&["ip", "netns", "add", ns])?;
            sh(&["ip", "-n", ns, "link", "set", "lo", "up"])?;
        }
        let pair = |a: &str, ns_a: &str, b: &str, ns_b: &str| {
            sh(&[
                "ip", "link", "add", a, "netns", ns_a, "type", "veth", "peer", "name", b, "netns",
                ns_b,
            ])
        };
        pair("vp", &n.plant, "vmp", &n.middle)?;
        pair("vc", &n.controller, "vmc", &n.middle)?;
        for (ns, dev, ip) in [
            (&n.plant, "vp", PLANT_IP),
            (&n.middle, "vmp", MIDDLE_TO_PLANT),
            (&n.middle, "vmc", MIDDLE_TO_CONTROLLER),
            (&n.controller, "vc", CONTROLLER_IP),
        ] {
            sh(&[
                "ip",
                "-n",
                ns,
                "addr",
                "add",
                &format!("{ip}/24"),
                "dev",
                dev,
            ])?;
            sh(&["ip", "-n", ns, "link", "set", dev, "up"])?;
        }
        let mut n = n;
        n.netem = sh(&[
            "ip", "netns", "exec", &n.middle, "tc", "qdisc", "add", "dev", "vmp", "root", "netem",
            "delay", "0us",
        ])
        .is_ok();
        Ok(n)
    }

    /// The middle's shaping, both ways: netem on its two veths when the kernel has it.
    fn shape(&self, delay_us: f64, jitter_us: f64, loss: f64) {
        if !self.netem {
            return;
        }
        for dev in ["vmp", "vmc"] {
            // netem's jitter without a distribution table is uniform, as the delay line's.
            sh(&[
                "ip",
                "netns",
                "exec",
                &self.middle,
                "tc",
                "qdisc",
                "replace",
                "dev",
                dev,
                "root",
                "netem",
                "delay",
                &format!("{delay_us:.0}us"),
                &format!("{jitter_us:.0}us"),
                "loss",
                &format!("{}%", loss * 100.0),
            ])
            .unwrap();
        }
    }

    fn exec(&self, ns: &str, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(program);
        c
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        for ns in [&self.plant, &self.middle, &self.controller] {
            let _ = sh(&["ip", "netns", "del", ns]);
        }
    }
}

fn delay_line() -> PathBuf {
    binaries().0.with_file_name("udp-delay-line")
}

/// One real-time run over the link, the middle delaying each way by `delay_us` (± `jitter_us`,
/// dropping `loss`): its report.
fn run_over_link(
    net: &Net,
    tag: &str,
    duration_s: &str,
    (delay_us, jitter_us, loss): (f64, f64, f64),
) -> serde_json::Value {
    let dir = scratch(&format!("netlink-{tag}"));
    net.shape(delay_us, jitter_us, loss);
    let (d, j, l) = if net.netem {
        (0.0, 0.0, 0.0)
    } else {
        (delay_us, jitter_us, loss)
    };
    let mut line = net.exec(&net.middle, &delay_line());
    line.args(["--listen", &format!("{MIDDLE_TO_CONTROLLER}:47100")])
        .args(["--plant", &format!("{PLANT_IP}:47100")])
        .args(["--via", &format!("{MIDDLE_TO_PLANT}:0")])
        .args(["--delay-us", &d.to_string(), "--jitter-us", &j.to_string()])
        .args(["--loss", &l.to_string(), "--rt", "--max-s", "100"]);
    let line = start(line);
    let mut p = net.exec(&net.plant, &binaries().0);
    p.arg("run")
        .args(SM)
        .args(["--duration", duration_s, "--quiet", "--controller", "udp"])
        .args(["--listen", &format!("{PLANT_IP}:47100")])
        .args(["--on-loss", "hold", "--allow-unstable", "--allow-contact"])
        .arg("--out")
        .arg(dir.join("run"));
    let p = start(p);
    std::thread::sleep(Duration::from_millis(200));
    let mut c = net.exec(&net.controller, &binaries().1);
    c.args(["--udp", &format!("{MIDDLE_TO_CONTROLLER}:47100")]);
    let c = start(c);
    let (status, err) = finish(p, LIMIT);
    let (_, cerr) = finish(c, LIMIT);
    // SAFETY: a signal to the delay line this test started.
    unsafe { libc::kill(line.pid() as i32, libc::SIGTERM) };
    let (_, lerr) = finish(line, LIMIT);
    eprintln!("{tag}: {}", lerr.trim());
    // Any verdict on the car is a result (a failing car touches, or leaves the solver behind).
    let verdict = Ending::run_verdicts()
        .filter(|e| *e != Ending::Interrupted)
        .any(|e| status.code() == Some(i32::from(e.code())));
    assert!(verdict, "{tag}: plant {status}: {err}\ncontroller: {cerr}");
    read_json(&dir.join("run/report.json"))
}

/// The constant-delay margin `margins` finds in simulated time (s), and its criterion.
fn virtual_margin() -> (f64, Criterion) {
    let dir = scratch("netlink-margins");
    let mut cmd = plant();
    cmd.arg("margins")
        .args(SM)
        .args([
            "--duration",
            "2",
            "--quick",
            "--no-realtime",
            "--dimensions",
            "delay_s",
        ])
        .args(["--quiet", "--out"])
        .arg(dir.join("m"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = read_json(&dir.join("m/margins.json"));
    let c = &m["criterion"];
    let criterion = Criterion {
        gap0_m: c["gap0_m"].as_f64().unwrap(),
        band_m: c["band_m"].as_f64().unwrap(),
    };
    let d = &m["margins"]["delay_s"];
    (
        d["virtual"].as_f64().unwrap_or_else(|| panic!("{d}")),
        criterion,
    )
}

/// What `margins` calls surviving: no magnet touched, every gap within gap0 ± band.
#[derive(Debug, Clone, Copy)]
struct Criterion {
    gap0_m: f64,
    band_m: f64,
}

impl Criterion {
    fn survived(&self, r: &serde_json::Value) -> bool {
        let v = &r["vehicle"];
        let (lo, hi) = (
            v["gap_z_min"].as_f64().unwrap_or(f64::NAN),
            v["gap_z_max"].as_f64().unwrap_or(f64::NAN),
        );
        v["contact"] == false && lo >= self.gap0_m - self.band_m && hi <= self.gap0_m + self.band_m
    }
}

/// The median round trip of a run (s): its in-time replies' from the report, or, when most
/// replies came after their deadline (a link slower than the deadline), theirs from misses.csv.
fn median_round_trip_s(tag: &str, r: &serde_json::Value) -> f64 {
    let l = &r["loop"];
    if l["late_replies"].as_u64().unwrap() * 2 < l["cycles"].as_u64().unwrap() {
        return l["round_trip_ns"]["p50"].as_f64().unwrap() / 1e9;
    }
    let csv = std::fs::read_to_string(
        std::env::temp_dir()
            .join(format!("maglev-e2e-{}-netlink-{tag}", std::process::id()))
            .join("run/misses.csv"),
    )
    .unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (reply, rt) = (col("reply"), col("round_trip_us"));
    let mut v: Vec<f64> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[reply] == "late")
        .filter_map(|f| f[rt].parse::<f64>().ok())
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2] * 1e-6
}

#[test]
fn over_a_shaped_link_the_car_flies_and_the_delay_margin_is_the_virtual_one() {
    let _serial = serial();
    let net = match Net::make() {
        Ok(n) => n,
        Err(e) => panic!("cannot make the namespaces (this test needs root and iproute2): {e}"),
    };
    eprintln!(
        "shaping with {}",
        if net.netem {
            "tc netem"
        } else {
            "udp-delay-line (no sch_netem in this kernel)"
        }
    );
    // 300 µs each way, ±50 µs, 1 % loss each way.
    let r = run_over_link(&net, "shaped", "3", (300.0, 50.0, 0.01));
    let l = &r["loop"];
    assert_eq!(r["vehicle"]["contact"], false, "{}", r["vehicle"]);
    assert_eq!(l["transport"], "udp");
    assert_eq!(l["malformed_datagrams"], 0, "{l}");
    let misses = l["deadline_misses"].as_u64().unwrap();
    // About 2 % of the periods lose a datagram one way or the other.
    assert!((10..=200).contains(&misses), "{l}");
    let rt_p50 = l["round_trip_ns"]["p50"].as_f64().unwrap();
    assert!(
        (600e3..900e3).contains(&rt_p50),
        "round trip p50 {rt_p50} ns: {l}"
    );

    // The margin: the link's own round trip measured unshaped, then the delay each way that
    // makes the round trip 0.8× and 1.25× the virtual margin.
    let (margin_s, criterion) = virtual_margin();
    let flies = |r: &serde_json::Value| criterion.survived(r);
    let base = run_over_link(&net, "unshaped", "1", (0.0, 0.0, 0.0));
    let base_ns = base["loop"]["round_trip_ns"]["p50"].as_f64().unwrap();
    eprintln!(
        "virtual margin {:.3} ms; the link's own round trip {:.1} µs",
        margin_s * 1e3,
        base_ns / 1e3
    );
    let each_way = |k: f64| ((k * margin_s * 1e9 - base_ns) / 2.0 / 1e3).max(0.0);
    let inside = run_over_link(&net, "0.8x", "4", (each_way(0.8), 0.0, 0.0));
    let outside = run_over_link(&net, "1.25x", "4", (each_way(1.25), 0.0, 0.0));
    let rt = |tag: &str, r: &serde_json::Value| median_round_trip_s(tag, r);
    eprintln!(
        "0.8×: round trip {:.3} ms, flies {}; 1.25×: round trip {:.3} ms, flies {}",
        rt("0.8x", &inside) * 1e3,
        flies(&inside),
        rt("1.25x", &outside) * 1e3,
        flies(&outside)
    );
    assert!(flies(&inside), "0.8× the margin: {}", inside["vehicle"]);
    assert!(!flies(&outside), "1.25× the margin: {}", outside["vehicle"]);
    // The round trips the runs measured are the ones asked (the bracket is what was tested).
    let (a, b) = (rt("0.8x", &inside), rt("1.25x", &outside));
    assert!((a / (0.8 * margin_s) - 1.0).abs() < 0.05, "{a}");
    assert!((b / (1.25 * margin_s) - 1.0).abs() < 0.05, "{b}");
}
