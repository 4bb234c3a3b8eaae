//! The controller as a child process ([`crate::process::Child`]: tied to the plant's life,
//! stopped politely or killed, always reaped), started and cleaned up after from a thread of its
//! own so that neither fork/exec nor iceoryx2's cleanup runs on the real-time thread.

use crate::process::{Child, ChildError};
use maglev_shared::contract::RunId;
use maglev_shared::ipc::PeerId;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, Mutex};

#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    #[error("controller binary {0} not found: build it with `cargo build --release -p maglev-controller` (or `cargo build --release` for all), or pass --controller-bin PATH")]
    NotFound(PathBuf),
    #[error("cannot start the controller {path}")]
    Spawn {
        path: PathBuf,
        #[source]
        source: ChildError,
    },
}

/// How to start a controller.
#[derive(Debug, Clone)]
pub struct ControllerSpec {
    pub bin: PathBuf,
    pub args: Vec<String>,
}

impl ControllerSpec {
    /// The same controller told to reach the plant over UDP at `plant` instead of the run's
    /// iceoryx2 services (`--udp` in place of `--run-id`; `--plant-pid` is iceoryx2's only).
    pub fn over_udp(&self, plant: std::net::SocketAddr) -> Self {
        let mut args = Vec::with_capacity(self.args.len());
        let mut it = self.args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--run-id" => {
                    it.next();
                    args.extend(["--udp".to_string(), plant.to_string()]);
                }
                "--plant-pid" => {
                    it.next();
                }
                _ => args.push(a.clone()),
            }
        }
        Self {
            bin: self.bin.clone(),
            args,
        }
    }

    /// The `maglev-controller` built beside this binary.
    pub fn sibling_binary() -> PathBuf {
        std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(|d| d.join("maglev-controller")))
            .unwrap_or_else(|| PathBuf::from("maglev-controller"))
    }
}

/// The controller's process: a supervised child.
pub type ControllerProcess = Child;

/// Starts the controller of `spec` (its stdin closed), tied to the calling thread's life.
pub fn spawn_controller(spec: &ControllerSpec) -> Result<ControllerProcess, SupervisorError> {
    if !Path::new(&spec.bin).exists() {
        return Err(SupervisorError::NotFound(spec.bin.clone()));
    }
    let mut cmd = Command::new(&spec.bin);
    cmd.args(&spec.args).stdin(Stdio::null());
    // A process group of its own: when the plant dies (even by SIGKILL) while the controller is
    // stopped (a plant-side stall is SIGSTOP), the kernel finds the group orphaned with a
    // stopped member and sends it SIGHUP and SIGCONT, so the pending death signal is delivered
    // and it ends cleanly rather than sleep for good. (The plant stops it on a terminal's Ctrl-C.)
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    Child::spawn(&mut cmd, "maglev-controller").map_err(|source| SupervisorError::Spawn {
        path: spec.bin.clone(),
        source,
    })
}

enum Request {
    Spawn(ControllerSpec),
    /// Start a controller in place of a killed one: its dead node's ports are freed first, so
    /// the new one finds a slot on every channel.
    Respawn(ControllerSpec, maglev_shared::contract::RunId),
    /// Remove what dead nodes of the run left behind (milliseconds of work).
    Clean(maglev_shared::contract::RunId),
}

type Spawned = Result<(ControllerProcess, u64), SupervisorError>;

/// Whether a hand-started controller's node is still alive, looked up by the supervisor thread
/// when the loop asks: iceoryx2's node list is a directory scan that allocates, so it never runs
/// on the real-time thread. The loop asks without blocking or allocating and reads the last
/// answer ([`Self::gone`]), which comes a few milliseconds later.
#[derive(Default)]
pub struct PeerWatch {
    asked: AtomicBool,
    gone: AtomicBool,
    peer: Mutex<Option<PeerId>>,
}

impl PeerWatch {
    /// Asks for `peer`'s liveness to be looked up; a new peer clears the last answer.
    pub fn ask(&self, peer: PeerId) {
        let mut p = self.peer.lock().unwrap_or_else(|e| e.into_inner());
        if *p != Some(peer) {
            *p = Some(peer);
            self.gone.store(false, Ordering::Relaxed);
        }
        self.asked.store(true, Ordering::Release);
    }

    /// The last answer: the peer asked about was seen dead or missing.
    pub fn gone(&self) -> bool {
        self.gone.load(Ordering::Acquire)
    }

    /// Looks the peer up if asked (on the supervisor thread).
    fn answer(&self, alive: impl Fn(&PeerId) -> Option<bool>) {
        if !self.asked.swap(false, Ordering::AcqRel) {
            return;
        }
        let peer = *self.peer.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = peer {
            self.gone.store(alive(&p) != Some(true), Ordering::Release);
        }
    }
}

/// How often the supervisor thread looks whether the loop asked about the peer.
const WATCH_EVERY: std::time::Duration = std::time::Duration::from_millis(10);

/// A thread that starts controllers and cleans up after dead ones, so neither fork/exec nor
/// iceoryx2's stale-resource cleanup runs on the real-time thread. Children are started from
/// this thread, which lives as long as the run: PR_SET_PDEATHSIG fires when the thread that
/// forked exits.
pub struct SupervisorThread {
    requests: std::sync::mpsc::Sender<Request>,
    replies: std::sync::mpsc::Receiver<Spawned>,
    watch: Arc<PeerWatch>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl SupervisorThread {
    /// Starts the thread; it cleans dead nodes of iceoryx2 service type `S` and watches the
    /// peers of `run`.
    pub fn start<S: maglev_shared::ipc::Service>(run: &RunId) -> std::io::Result<Self> {
        let clean: fn(&maglev_shared::contract::RunId) -> usize =
            maglev_shared::ipc::clean_dead_nodes::<S>;
        let dead: fn(&maglev_shared::contract::RunId) -> usize =
            maglev_shared::ipc::dead_nodes::<S>;
        let (requests, incoming) = std::sync::mpsc::channel::<Request>();
        let (reply, replies) = std::sync::mpsc::channel::<Spawned>();
        let watch = Arc::new(PeerWatch::default());
        let watched = (Arc::clone(&watch), run.clone());
        let handle = std::thread::Builder::new()
            .name("supervisor".into())
            .spawn(move || {
                // Off the plant's real-time policy: its work (fork, cleanup) has no deadline.
                maglev_shared::rt::normal_this_thread();
                let (watch, run) = watched;
                // A node list that cannot be read says nothing: the peer counts as alive.
                let alive =
                    |p: &PeerId| maglev_shared::ipc::node_alive::<S>(&run, p).unwrap_or(Some(true));
                loop {
                    let r = match incoming.recv_timeout(WATCH_EVERY) {
                        Ok(r) => r,
                        Err(RecvTimeoutError::Timeout) => {
                            watch.answer(alive);
                            continue;
                        }
                        Err(RecvTimeoutError::Disconnected) => break,
                    };
                    match r {
                        Request::Spawn(spec) => {
                            let spawned = spawn_controller(&spec)
                                .map(|c| (c, maglev_shared::clock::monotonic_ns()));
                            if reply.send(spawned).is_err() {
                                break;
                            }
                        }
                        Request::Respawn(spec, run) => {
                            free_dead_ports(&run, dead, clean);
                            let spawned = spawn_controller(&spec)
                                .map(|c| (c, maglev_shared::clock::monotonic_ns()));
                            if reply.send(spawned).is_err() {
                                break;
                            }
                        }
                        Request::Clean(run) => {
                            clean(&run);
                        }
                    }
                }
            })?;
        Ok(Self {
            requests,
            replies,
            watch,
            handle: Some(handle),
        })
    }

    /// Starts a controller and waits for it to be running; returns it and its start time (ns).
    pub fn spawn(&self, spec: &ControllerSpec) -> Spawned {
        self.request_spawn(spec);
        self.replies
            .recv()
            .expect("the supervisor thread answers every request")
    }

    /// Asks for a controller to be started; collect it with [`Self::poll_spawned`].
    pub fn request_spawn(&self, spec: &ControllerSpec) {
        let _ = self.requests.send(Request::Spawn(spec.clone()));
    }

    /// Asks for a controller to be started in place of a killed one (its ports freed first);
    /// collect it with [`Self::poll_spawned`].
    pub fn request_respawn(&self, spec: &ControllerSpec, run: &maglev_shared::contract::RunId) {
        let _ = self
            .requests
            .send(Request::Respawn(spec.clone(), run.clone()));
    }

    pub fn poll_spawned(&self) -> Option<Spawned> {
        self.replies.try_recv().ok()
    }

    /// The hand-started controller's liveness, answered off the loop thread.
    pub fn peer_watch(&self) -> &PeerWatch {
        &self.watch
    }

    pub fn request_cleanup(&self, run: &maglev_shared::contract::RunId) {
        let _ = self.requests.send(Request::Clean(run.clone()));
    }
}

/// How long a killed controller may take to be seen dead before its replacement starts anyway.
const DEATH_WAIT: std::time::Duration = std::time::Duration::from_millis(200);

/// Waits (briefly) until a killed peer's node shows as dead, then removes what it held.
fn free_dead_ports(
    run: &maglev_shared::contract::RunId,
    dead: fn(&maglev_shared::contract::RunId) -> usize,
    clean: fn(&maglev_shared::contract::RunId) -> usize,
) {
    let until = std::time::Instant::now() + DEATH_WAIT;
    while dead(run) == 0 && std::time::Instant::now() < until {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    clean(run);
}

impl Drop for SupervisorThread {
    fn drop(&mut self) {
        // Closing the channel ends the thread.
        let (dead, _) = std::sync::mpsc::channel();
        self.requests = dead;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
