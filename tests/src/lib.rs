//! Helpers for end-to-end tests: build the real binaries once, run them with a watchdog, and
//! read what they wrote.

pub use maglev_plant_app::process::Child;
pub mod scope;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

/// The profile directory the tests run from (`target/release` or `target/debug`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    // target/<profile>/deps/<test binary>
    exe.parent()
        .and_then(Path::parent)
        .expect("test binary under target/<profile>/deps")
        .to_path_buf()
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

fn cargo_build(extra: &[&str], target_dir: &Path) {
    let release = profile_dir().file_name().is_some_and(|n| n == "release");
    let mut cmd = Command::new(env!("CARGO"));
    cmd.arg("build").current_dir(workspace_root());
    if release {
        cmd.arg("--release");
    }
    cmd.arg("--target-dir").arg(target_dir).args(extra);
    let out = cmd.output().expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo build {extra:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Paths of the up-to-date `maglev-plant` and `maglev-controller` (built on first use).
pub fn binaries() -> &'static (PathBuf, PathBuf) {
    static BINS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    BINS.get_or_init(|| {
        let dir = profile_dir();
        let target = dir.parent().expect("target dir").to_path_buf();
        cargo_build(
            &["-p", "maglev-plant-app", "-p", "maglev-controller"],
            &target,
        );
        (dir.join("maglev-plant"), dir.join("maglev-controller"))
    })
}

/// A `maglev-controller` built against another message layout (feature `alt-layout`), in a
/// target directory of its own.
pub fn alt_layout_controller() -> &'static PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let dir = profile_dir();
        let target = dir.parent().expect("target dir").join("alt-layout");
        cargo_build(
            &[
                "-p",
                "maglev-controller",
                "--features",
                "maglev-shared/alt-layout",
            ],
            &target,
        );
        target
            .join(dir.file_name().expect("profile name"))
            .join("maglev-controller")
    })
}

/// Tests that start real-time processes take this lock: on 2 cores, two of them at once would
/// measure each other, not the loop. (cargo runs test binaries one after another.)
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

pub fn plant() -> Command {
    let mut c = Command::new(&binaries().0);
    c.env("IOX2_LOG_LEVEL", "Error");
    c
}

/// Runs a command to completion under a watchdog: these tests start real processes and must
/// never hang CI. A process that outlives `limit` is stopped and the test fails with its stderr.
pub fn run_with_watchdog(cmd: Command, limit: Duration) -> Output {
    collect(start(cmd), limit)
}

/// Starts a command in the background with piped output.
pub fn start(mut cmd: Command) -> Child {
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    let name = format!("{:?}", cmd.get_program());
    Child::spawn(&mut cmd, &name).expect("spawns")
}

/// Waits for a background child: its exit status and stderr. Fails the test if the watchdog had
/// to stop it after `limit`.
pub fn finish(child: Child, limit: Duration) -> (ExitStatus, String) {
    let out = collect(child, limit);
    (out.status, stderr(&out))
}

fn collect(child: Child, limit: Duration) -> Output {
    match child.wait_with_output(limit) {
        Ok(out) => out,
        Err(maglev_plant_app::process::ChildError::Watchdog {
            name,
            limit_s,
            stderr,
            ..
        }) => panic!("watchdog: {name} killed after {limit_s} s; stderr:\n{stderr}"),
        Err(e) => panic!("{e}"),
    }
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// True if a process with this pid exists (and is not a zombie).
pub fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// Pids of processes whose command line contains `needle`.
pub fn processes_with(needle: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/proc") {
        for e in entries.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            if pid == std::process::id() {
                continue;
            }
            if let Ok(cmdline) = std::fs::read(format!("/proc/{pid}/cmdline")) {
                // Arguments are NUL-separated: joined with spaces, "--run-id X" matches.
                let line = String::from_utf8_lossy(&cmdline).replace('\0', " ");
                if line.contains(needle) && process_alive(pid) {
                    pids.push(pid);
                }
            }
        }
    }
    pids
}

/// The iceoryx2 files run `id` still has in /dev/shm: none once it has ended, however it ended.
pub fn shm_files_of(id: &str) -> Vec<String> {
    let prefix = format!("mglv_{id}_");
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// Every file run `id` still has in /dev/shm and under /tmp/iceoryx2 (node folders included):
/// none once it has ended, however it ended.
pub fn leftovers_of(id: &str) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, found: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, prefix, found);
            } else if e.file_name().to_string_lossy().starts_with(prefix) {
                found.push(p.display().to_string());
            }
        }
    }
    let mut found = shm_files_of(id);
    walk(
        Path::new("/tmp/iceoryx2"),
        &format!("mglv_{id}_"),
        &mut found,
    );
    found
}

/// The directory a run writes into while it runs (`.NAME.partial-PID` beside `out`), if any.
pub fn partial_dir(out: &Path) -> Option<PathBuf> {
    let name = out.file_name()?.to_string_lossy().into_owned();
    let stem = format!(".{name}.partial-");
    std::fs::read_dir(out.parent()?)
        .ok()?
        .flatten()
        .find(|e| e.file_name().to_string_lossy().starts_with(&stem))
        .map(|e| e.path())
}

/// Every file of a directory, by name, with its contents.
pub fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// The timeline entry of `report.json` for the fault `injected` (as the plant writes it).
pub fn fault_record<'a>(report: &'a serde_json::Value, injected: &str) -> &'a serde_json::Value {
    report["faults"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["injected"] == injected)
        .unwrap_or_else(|| panic!("no timeline entry for {injected}: {}", report["faults"]))
}

/// Waits until the run writing to `out` has opened its time history (in its partial
/// directory), then `settle` more for its controller to attach; fails the test after `limit`.
pub fn wait_until_running(out: &Path, limit: Duration, settle: Duration) {
    let started = std::time::Instant::now();
    while !partial_dir(out).is_some_and(|d| d.join("timeseries.csv.partial").exists()) {
        assert!(started.elapsed() < limit, "the run never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(settle);
}

/// A unique run id for a test.
pub fn run_id(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id() % 100_000)
}

/// The python of a virtual environment `target/NAME` in which `import` succeeds, made with
/// `packages` from PyPI on first use (the Python tests' clients and readers).
pub fn python_venv(name: &str, import: &str, packages: &[&str]) -> PathBuf {
    let venv = workspace_root().join("target").join(name);
    let py = venv.join("bin/python");
    let ready = |py: &Path| {
        Command::new(py)
            .args(["-c", &format!("import {import}")])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !ready(&py) {
        let o = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .output()
            .expect("python3 runs");
        assert!(
            o.status.success(),
            "python3 -m venv: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let o = Command::new(&py)
            .args(["-m", "pip", "install", "--quiet"])
            .args(packages)
            .output()
            .expect("pip runs");
        assert!(
            o.status.success(),
            "pip install {packages:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    assert!(ready(&py), "`import {import}` fails in {}", venv.display());
    py
}

/// The faults of ISO 26262-6 Annex D the rig adds, as flags: a repetition, a reordered window, ~60
/// insertions and an overrun of 2.5 periods, over a 2 s run.
pub const SEQUENCE_FAULTS: [&str; 8] = [
    "--fault",
    "repeat@0.5-0.52",
    "--fault",
    "reorder@0.8-0.9",
    "--fault",
    "insert@1.1-1.3:300",
    "--fault",
    "overrun@1.5-1.6:2500us",
];
