//! A headless browser watching a run's live page, as a user at the bench would: Debian's
//! `chromium` started once the viewer's port answers, killed when dropped. It renders the page
//! (canvas plots fed over the viewer's WebSocket) for as long as the run lasts.

use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A free port on 127.0.0.1 for the viewer (free when asked; the viewer binds it next).
pub fn free_port() -> std::io::Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// The browser binary, if installed.
pub fn find() -> Option<&'static str> {
    ["chromium", "chromium-browser"].into_iter().find(|b| {
        Command::new(b)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

/// A browser that opens `http://127.0.0.1:port/` as soon as the port answers.
pub struct Browser {
    stop: Arc<AtomicBool>,
    child: Arc<Mutex<Option<Child>>>,
    waiter: Option<JoinHandle<()>>,
}

impl Browser {
    pub fn open_when_up(bin: &'static str, port: u16, profile: std::path::PathBuf) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let child = Arc::new(Mutex::new(None));
        let (s, c) = (stop.clone(), child.clone());
        let waiter = std::thread::spawn(move || {
            let t = Instant::now();
            while !s.load(Ordering::Relaxed) && t.elapsed() < Duration::from_secs(60) {
                if TcpStream::connect(("127.0.0.1", port)).is_ok() {
                    let spawned = Command::new(bin)
                        .args(["--headless", "--no-sandbox", "--disable-gpu"])
                        .arg(format!("--user-data-dir={}", profile.display()))
                        .arg(format!("http://127.0.0.1:{port}/"))
                        .stdin(Stdio::null())
                        .stdout(Stdio::null())
                        .stderr(Stdio::null())
                        .spawn();
                    *c.lock().unwrap() = spawned.ok();
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Self {
            stop,
            child,
            waiter: Some(waiter),
        }
    }

    /// Whether the browser was started (the page's port answered).
    pub fn opened(&self) -> bool {
        self.child.lock().unwrap().is_some()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(w) = self.waiter.take() {
            let _ = w.join();
        }
        if let Some(mut c) = self.child.lock().unwrap().take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
