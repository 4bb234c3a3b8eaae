//! Helpers for the viewer's tests: the `maglev-scope` binary, a real Chromium driven over the
//! DevTools protocol, a Foxglove WebSocket client, a ros2msg/CDR decoder that works from the
//! schema text alone, and the run's time history to compare everything with.

use crate::Child;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use tungstenite::{Message, WebSocket};

/// The up-to-date `maglev-scope`, beside the plant (built on first use).
pub fn scope_bin() -> &'static PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let (plant, _) = crate::binaries();
        let dir = plant.parent().expect("profile dir");
        crate::cargo_build(&["-p", "maglev-scope"], dir.parent().expect("target dir"));
        dir.join("maglev-scope")
    })
}

/// A TCP port that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A viewer process with its output in files.
pub struct Viewer {
    pub child: Child,
    pub port: u16,
    pub stderr_path: PathBuf,
}

impl Viewer {
    /// Starts `maglev-scope ARGS --port P` (a free port), output into `dir`.
    pub fn start(dir: &Path, tag: &str, args: &[&str]) -> Viewer {
        let port = free_port();
        let stderr_path = dir.join(format!("scope-{tag}.err"));
        let mut cmd = Command::new(scope_bin());
        cmd.args(args)
            .args(["--port", &port.to_string()])
            .env("IOX2_LOG_LEVEL", "Error")
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.join(format!("scope-{tag}.out"))).unwrap())
            .stderr(std::fs::File::create(&stderr_path).unwrap());
        let child = Child::spawn(&mut cmd, "maglev-scope").expect("maglev-scope starts");
        let v = Viewer {
            child,
            port,
            stderr_path,
        };
        // Serving once it answers.
        let t = Instant::now();
        while http_get(port, "/state.json").is_none() {
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "the viewer never served: {}",
                v.stderr()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        v
    }

    pub fn url(&self) -> String {
        format!("http://127.0.0.1:{}/", self.port)
    }

    pub fn state(&self) -> Value {
        let body = http_get(self.port, "/state.json").expect("state.json");
        serde_json::from_str(&body).expect("state.json is JSON")
    }

    /// Polls state.json until `pred` holds; fails the test after `limit`.
    pub fn wait_for(&self, what: &str, limit: Duration, pred: impl Fn(&Value) -> bool) -> Value {
        let t = Instant::now();
        loop {
            if let Some(s) = http_get(self.port, "/state.json")
                .and_then(|b| serde_json::from_str::<Value>(&b).ok())
            {
                if pred(&s) {
                    return s;
                }
            }
            assert!(
                t.elapsed() < limit,
                "viewer: never {what}; stderr:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(25));
        }
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }
}

/// `GET path` on 127.0.0.1:port: the body, or None if nothing answers.
pub fn http_get(port: u16, path: &str) -> Option<String> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"
    )
    .ok()?;
    let mut text = String::new();
    s.read_to_string(&mut text).ok()?;
    let (head, body) = text.split_once("\r\n\r\n")?;
    head.starts_with("HTTP/1.1 200").then(|| body.to_string())
}

/// A WebSocket client on 127.0.0.1:port with the given subprotocol; returns it and the
/// subprotocol the server chose.
pub fn ws_connect(
    port: u16,
    path: &str,
    protocol: Option<&str>,
) -> (WebSocket<TcpStream>, Option<String>) {
    use tungstenite::client::IntoClientRequest;
    let mut req = format!("ws://127.0.0.1:{port}{path}")
        .into_client_request()
        .unwrap();
    if let Some(p) = protocol {
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", p.parse().unwrap());
    }
    let stream = TcpStream::connect(("127.0.0.1", port)).expect("connects");
    let (ws, resp) = tungstenite::client(req, stream).expect("WebSocket handshake");
    let chosen = resp
        .headers()
        .get("Sec-WebSocket-Protocol")
        .map(|v| v.to_str().unwrap().to_string());
    (ws, chosen)
}

// ---- Chromium over the DevTools protocol ----

/// A headless Chromium (Debian's `chromium`), started at SCHED_IDLE on `cores`, driven over
/// its DevTools WebSocket.
pub struct Browser {
    proc: std::process::Child,
    ws: WebSocket<TcpStream>,
    next: u64,
    _profile: PathBuf,
}

/// A page of the browser.
pub struct Tab {
    pub target: String,
    pub session: String,
}

pub fn chromium_path() -> PathBuf {
    for p in ["/usr/bin/chromium", "/usr/bin/chromium-browser"] {
        if Path::new(p).exists() {
            return PathBuf::from(p);
        }
    }
    panic!("chromium is not installed: apt-get install -y chromium (.ci/run does it)");
}

impl Browser {
    pub fn launch(dir: &Path, cores: &[usize]) -> Browser {
        let profile = dir.join("chromium-profile");
        let _ = std::fs::remove_dir_all(&profile);
        std::fs::create_dir_all(&profile).unwrap();
        let mut cmd = Command::new(chromium_path());
        // The flags this machine's headless Chromium needs (no sandbox as root, no GPU, no
        // background connections to a network that is not there).
        cmd.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--window-size=1400,1150",
            "--remote-debugging-port=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("about:blank")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("chromium.err")).unwrap());
        let cores = cores.to_vec();
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::setpgid(0, 0);
                let p = libc::sched_param { sched_priority: 0 };
                libc::sched_setscheduler(0, libc::SCHED_IDLE, &p);
                if !cores.is_empty() {
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    for &c in &cores {
                        libc::CPU_SET(c, &mut set);
                    }
                    libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
                }
                Ok(())
            });
        }
        let proc = cmd.spawn().expect("chromium starts");
        let port_file = profile.join("DevToolsActivePort");
        let t = Instant::now();
        let (port, path) = loop {
            if let Ok(text) = std::fs::read_to_string(&port_file) {
                let mut l = text.lines();
                if let (Some(p), Some(path)) = (l.next(), l.next()) {
                    break (p.trim().parse::<u16>().unwrap(), path.trim().to_string());
                }
            }
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "chromium never opened its DevTools port"
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        let (ws, _) = ws_connect(port, &path, None);
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_secs(30)))
            .unwrap();
        Browser {
            proc,
            ws,
            next: 1,
            _profile: profile,
        }
    }

    /// One DevTools call; its result.
    pub fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        let id = self.next;
        self.next += 1;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(s) = session {
            msg["sessionId"] = json!(s);
        }
        self.ws.send(Message::text(msg.to_string())).unwrap();
        loop {
            let m = self.ws.read().expect("DevTools answers");
            let Message::Text(t) = m else { continue };
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if v["id"] == json!(id) {
                assert!(v.get("error").is_none(), "{method}: {}", v["error"]);
                return v["result"].clone();
            }
        }
    }

    pub fn open(&mut self, url: &str) -> Tab {
        let target = self.call(None, "Target.createTarget", json!({"url": "about:blank"}))
            ["targetId"]
            .as_str()
            .unwrap()
            .to_string();
        let session = self.call(
            None,
            "Target.attachToTarget",
            json!({"targetId": target, "flatten": true}),
        )["sessionId"]
            .as_str()
            .unwrap()
            .to_string();
        let tab = Tab { target, session };
        self.call(
            Some(&tab.session),
            "Emulation.setDeviceMetricsOverride",
            json!({"width": 1400, "height": 1150, "deviceScaleFactor": 1, "mobile": false}),
        );
        self.call(Some(&tab.session), "Page.navigate", json!({"url": url}));
        tab
    }

    /// Evaluates a JavaScript expression in the page; its value (JSON).
    pub fn eval(&mut self, tab: &Tab, expr: &str) -> Value {
        let r = self.call(
            Some(&tab.session),
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true}),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expr}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// Polls `expr` until it is true; fails after `limit`.
    pub fn wait_true(&mut self, tab: &Tab, expr: &str, limit: Duration) {
        let t = Instant::now();
        while self.eval(tab, expr) != json!(true) {
            assert!(t.elapsed() < limit, "the page never had {expr}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn screenshot(&mut self, tab: &Tab, path: &Path) {
        use base64::Engine;
        let r = self.call(
            Some(&tab.session),
            "Page.captureScreenshot",
            json!({"format": "png"}),
        );
        let png = base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().unwrap())
            .unwrap();
        std::fs::write(path, png).unwrap();
    }

    pub fn close(&mut self, tab: Tab) {
        self.call(None, "Target.closeTarget", json!({"targetId": tab.target}));
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // The whole process group: Chromium's renderers and helpers too.
        unsafe { libc::kill(-(self.proc.id() as i32), libc::SIGKILL) };
        let _ = self.proc.wait();
    }
}

// ---- ros2msg / CDR, from the schema text alone ----

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Val {
    U(u64),
    I(i64),
    F(f64),
    B(bool),
    S(String),
    A(Vec<Val>),
}

impl Val {
    pub fn f(&self) -> f64 {
        match self {
            Val::F(v) => *v,
            Val::U(v) => *v as f64,
            Val::I(v) => *v as f64,
            other => panic!("{other:?} is not a number"),
        }
    }
    pub fn u(&self) -> u64 {
        match self {
            Val::U(v) => *v,
            other => panic!("{other:?} is not unsigned"),
        }
    }
    pub fn floats(&self) -> Vec<f64> {
        match self {
            Val::A(v) => v.iter().map(Val::f).collect(),
            other => panic!("{other:?} is not an array"),
        }
    }
}

/// A time-history column as a decoded telemetry message holds it: the time is `t_sim_s`, the
/// gap extremes are those of the per-magnet `gap_z_m`.
pub fn message_column(m: &BTreeMap<String, Val>, column: &str) -> f64 {
    let gaps = || m["gap_z_m"].floats().into_iter();
    match column {
        "t_s" => m["t_sim_s"].f(),
        "gap_z_min_m" => gaps().fold(f64::INFINITY, f64::min),
        "gap_z_max_m" => gaps().fold(f64::NEG_INFINITY, f64::max),
        c => m
            .get(c)
            .unwrap_or_else(|| panic!("no field {c} in the message"))
            .f(),
    }
}

/// Decodes one CDR (XCDR1, little-endian) message of a flat ros2msg schema: fields of
/// primitive types, strings and unbounded arrays of them.
pub fn decode_cdr(schema: &str, data: &[u8]) -> BTreeMap<String, Val> {
    assert_eq!(&data[..2], &[0x00, 0x01], "CDR little-endian encapsulation");
    let body = &data[4..];
    let mut at = 0usize;
    let mut out = BTreeMap::new();
    fn align(at: &mut usize, n: usize) {
        *at = at.div_ceil(n) * n;
    }
    fn one(ty: &str, body: &[u8], at: &mut usize) -> Val {
        let take = |at: &mut usize, n: usize| {
            align(at, n);
            let s = &body[*at..*at + n];
            *at += n;
            s
        };
        match ty {
            "bool" => Val::B(take(at, 1)[0] != 0),
            "uint8" | "byte" | "char" => Val::U(take(at, 1)[0] as u64),
            "uint32" => Val::U(u32::from_le_bytes(take(at, 4).try_into().unwrap()) as u64),
            "int32" => Val::I(i32::from_le_bytes(take(at, 4).try_into().unwrap()) as i64),
            "uint64" => Val::U(u64::from_le_bytes(take(at, 8).try_into().unwrap())),
            "int64" => Val::I(i64::from_le_bytes(take(at, 8).try_into().unwrap())),
            "float32" => Val::F(f32::from_le_bytes(take(at, 4).try_into().unwrap()) as f64),
            "float64" => Val::F(f64::from_le_bytes(take(at, 8).try_into().unwrap())),
            "string" => {
                let n = u32::from_le_bytes(take(at, 4).try_into().unwrap()) as usize;
                let s = &body[*at..*at + n];
                *at += n;
                assert_eq!(s.last(), Some(&0), "a CDR string ends with NUL");
                Val::S(String::from_utf8(s[..n - 1].to_vec()).unwrap())
            }
            other => panic!("type {other} is not in this decoder"),
        }
    }
    for line in schema.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() || line.contains('=') {
            continue;
        }
        let mut w = line.split_whitespace();
        let (ty, name) = (w.next().unwrap(), w.next().unwrap());
        let v = if let Some(elem) = ty.strip_suffix("[]") {
            align(&mut at, 4);
            let n = u32::from_le_bytes(body[at..at + 4].try_into().unwrap()) as usize;
            at += 4;
            Val::A((0..n).map(|_| one(elem, body, &mut at)).collect())
        } else {
            one(ty, body, &mut at)
        };
        out.insert(name.to_string(), v);
    }
    assert_eq!(at, body.len(), "the schema accounts for every byte");
    out
}

// ---- the run's time history ----

/// timeseries.csv: column names and rows (row i is the state at t = i·Δt).
pub struct TimeSeries {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl TimeSeries {
    pub fn read(path: &Path) -> TimeSeries {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let columns = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|w| w.parse::<f64>().unwrap()).collect())
            .collect();
        TimeSeries { columns, rows }
    }

    pub fn col(&self, name: &str) -> usize {
        self.columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("timeseries.csv has no column {name}"))
    }

    /// The row that period `seq` ends at (t = (seq + 1)·Δt).
    pub fn row_of_period(&self, seq: u64) -> &[f64] {
        &self.rows[seq as usize + 1]
    }
}

/// The car columns a telemetry sample carries under the same names: compared exactly (the
/// time history writes shortest round-trip numbers), the means to 1e-12 relative (summed in
/// the same order, but a formatter may differ in the last bit).
pub const SAME_COLUMNS: [&str; 14] = [
    "t_s",
    "x_front_m",
    "u_lc_m",
    "theta_z_rad",
    "u_vc_m",
    "theta_y_rad",
    "a_l_m_s2",
    "a_v_m_s2",
    "gap_z_min_m",
    "gap_z_max_m",
    "lateral_force_n",
    "yaw_moment_nm",
    "voltage_mean_v",
    "current_mean_a",
];

/// Checks a sample's values (by column name) against its period's row.
pub fn assert_equals_row(ts: &TimeSeries, seq: u64, value: impl Fn(&str) -> f64, what: &str) {
    let row = ts.row_of_period(seq);
    for c in SAME_COLUMNS {
        let (a, b) = (value(c), row[ts.col(c)]);
        let same = if c.ends_with("_mean_v") || c.ends_with("_mean_a") {
            (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
        } else {
            a == b || (a.is_nan() && b.is_nan())
        };
        assert!(
            same,
            "{what}: period {seq}, {c}: {a:?} shown, {b:?} in timeseries.csv"
        );
    }
}
