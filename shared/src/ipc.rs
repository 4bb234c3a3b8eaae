//! The iceoryx2 side of the contract: one node per process scoped to the run, and each
//! channel's service with the quality of service both sides must agree on. The plant creates
//! every service; the controller opens them. Keeping both here means the two can never disagree.
//!
//! Everything is generic over the iceoryx2 service type `S`: [`Ipc`] between processes (every
//! real run), [`Local`] inside one process (tests that run a whole loop in one process).
//! Errors keep iceoryx2's own error as their source.

use crate::contract::{Channel, RunId};
use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::{Listener, ListenerCreateError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError,
};
use iceoryx2::service::header::payload_header::PayloadHeader;
use iceoryx2::service::service_name::ServiceNameError;
use std::fmt::Debug;

pub use iceoryx2::prelude::ZeroCopySend;
pub use iceoryx2::service::Service;
/// Between processes: every real run.
pub type Ipc = iceoryx2::service::ipc::Service;
/// Within one process: a whole loop in one test.
pub type Local = iceoryx2::service::local::Service;

pub type IpcNode<S> = Node<S>;
pub type Pub<S, T> = Publisher<S, T, ()>;
pub type Sub<S, T> = Subscriber<S, T, ()>;
pub type PubSubFactory<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
pub type EventFactory<S> = iceoryx2::service::port_factory::event::PortFactory<S>;
pub type WakeNotifier<S> = Notifier<S>;
pub type WakeListener<S> = Listener<S>;

/// What went wrong with the shared-memory transport, with iceoryx2's error as the source.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error("cannot create the iceoryx2 node of run {run}")]
    Node {
        run: String,
        #[source]
        source: NodeCreationFailure,
    },
    #[error("'{name}' is not a valid iceoryx2 service name")]
    ServiceName {
        name: String,
        #[source]
        source: ServiceNameError,
    },
    #[error("'{name}' is not a valid iceoryx2 node name")]
    NodeName {
        name: String,
        #[source]
        source: iceoryx2::prelude::SemanticStringError,
    },
    #[error(
        "cannot create service {service} (is run id '{run}' already in use? pick another --run-id)"
    )]
    CreatePubSub {
        run: String,
        service: String,
        #[source]
        source: PublishSubscribeCreateError,
    },
    #[error(
        "cannot create service {service} (is run id '{run}' already in use? pick another --run-id)"
    )]
    CreateEvent {
        run: String,
        service: String,
        #[source]
        source: EventCreateError,
    },
    #[error("cannot open service {service}")]
    OpenPubSub {
        service: String,
        #[source]
        source: PublishSubscribeOpenError,
    },
    #[error("cannot open service {service}")]
    OpenEvent {
        service: String,
        #[source]
        source: EventOpenError,
    },
    #[error("cannot create a publisher on {channel:?}")]
    Publisher {
        channel: Channel,
        #[source]
        source: PublisherCreateError,
    },
    #[error("cannot create a subscriber on {channel:?}")]
    Subscriber {
        channel: Channel,
        #[source]
        source: SubscriberCreateError,
    },
    #[error("cannot create the wake notifier")]
    Notifier(#[source] NotifierCreateError),
    #[error("cannot create the wake listener")]
    Listener(#[source] ListenerCreateError),
    #[error("cannot loan a sample on {channel:?}")]
    Loan {
        channel: Channel,
        #[source]
        source: LoanError,
    },
    #[error("cannot send on {channel:?}")]
    Send {
        channel: Channel,
        #[source]
        source: SendError,
    },
    #[error("cannot receive on {channel:?}")]
    Receive {
        channel: Channel,
        #[source]
        source: ReceiveError,
    },
    #[error("cannot notify the wake event")]
    Notify(#[source] NotifierNotifyError),
    #[error("cannot list the nodes of run {run}")]
    List {
        run: String,
        #[source]
        source: NodeListFailure,
    },
}

/// Each channel's quality of service. Samples and commands are "latest value" channels: no
/// history, a short buffer that drops the oldest, so a stalled reader never blocks the writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub history: usize,
    pub buffer: usize,
    /// A restarted controller may appear before its dead predecessor is cleaned up.
    pub max_publishers: usize,
    pub max_subscribers: usize,
}

/// Ports per channel and side: the plant, its controller, a restarted controller before its
/// dead predecessor is cleaned up, and room for onlookers (a monitor, a test's rogue). The dead
/// peer's ports are cleaned before a restart, so only live processes can hold them.
pub const MAX_PORTS: usize = 16;

/// Telemetry samples each reader's buffer holds before the oldest is overwritten.
pub const TELEMETRY_BUFFER: usize = 512;
/// Readers the telemetry channel admits at once (viewers, recorders).
pub const TELEMETRY_READERS: usize = 8;

pub fn qos(channel: Channel) -> Qos {
    let (history, buffer) = match channel {
        // The controller must answer the newest sample only.
        Channel::State => (0, 1),
        // Keep a few so that a late reply and the current one can both be seen and told apart.
        Channel::Command => (0, 8),
        Channel::Hello | Channel::Welcome => (0, 8),
        // The setup is published once per attach; a history of one lets a late opener read it,
        // and a buffer of 8 keeps it from being overwritten by a few foreign ones (ignored).
        Channel::Setup => (1, 8),
        Channel::Wake => (0, 1),
        // The whole schedule is sent at once, just before the setup.
        Channel::Control => (0, 64),
        // 51 ms at 10 kHz: a viewer that reads every few milliseconds loses nothing, one that
        // falls further behind loses its oldest samples, and the plant never waits.
        Channel::Telemetry => (0, TELEMETRY_BUFFER),
    };
    let (max_publishers, max_subscribers) = match channel {
        // The plant alone publishes it; a few onlookers at once (each buffer is shared memory).
        Channel::Telemetry => (1, TELEMETRY_READERS),
        _ => (MAX_PORTS, MAX_PORTS),
    };
    Qos {
        history,
        buffer,
        max_publishers,
        max_subscribers,
    }
}

/// iceoryx2's own log at errors only unless `IOX2_LOG_LEVEL` asks for more: its warnings (no
/// config file loaded, …) are not this program's and read like failures of the run. Called first
/// thing by every binary of the rig.
pub fn quiet_iceoryx2_log() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
}

/// The process's node, scoped to the run (its own prefix), with iceoryx2's signal handlers off:
/// the binaries handle SIGINT/SIGTERM themselves.
pub fn node<S: Service>(run: &RunId, name: &str) -> Result<IpcNode<S>, IpcError> {
    let node_name = NodeName::new(name).map_err(|source| IpcError::NodeName {
        name: name.to_string(),
        source,
    })?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&run.iceoryx_config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|source| IpcError::Node {
            run: run.to_string(),
            source,
        })?;
    owner_only_management_segment(run);
    Ok(node)
}

/// iceoryx2 creates its small management segment of a prefix (`…global_mgmt` in /dev/shm)
/// readable and writable by everyone; like every other file of the run it is the user's own.
fn owner_only_management_segment(run: &RunId) {
    use std::os::unix::fs::PermissionsExt;
    for e in segments_of(run) {
        if e.file_name().to_string_lossy().ends_with("global_mgmt") {
            let _ = std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

fn service_name(run: &RunId, channel: Channel) -> Result<ServiceName, IpcError> {
    let name = run.service_name(channel);
    ServiceName::new(&name).map_err(|source| IpcError::ServiceName { name, source })
}

/// Creates a channel's publish-subscribe service (the plant's side).
pub fn create_pubsub<S: Service, T: Debug + ZeroCopySend>(
    node: &IpcNode<S>,
    run: &RunId,
    channel: Channel,
) -> Result<PubSubFactory<S, T>, IpcError> {
    let q = qos(channel);
    node.service_builder(&service_name(run, channel)?)
        .publish_subscribe::<T>()
        .history_size(q.history)
        .subscriber_max_buffer_size(q.buffer)
        .enable_safe_overflow(true)
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .create()
        .map_err(|source| IpcError::CreatePubSub {
            run: run.to_string(),
            service: run.service_name(channel),
            source,
        })
}

/// Opens a channel's publish-subscribe service (the controller's side).
pub fn open_pubsub<S: Service, T: Debug + ZeroCopySend>(
    node: &IpcNode<S>,
    run: &RunId,
    channel: Channel,
) -> Result<PubSubFactory<S, T>, IpcError> {
    node.service_builder(&service_name(run, channel)?)
        .publish_subscribe::<T>()
        .open()
        .map_err(|source| IpcError::OpenPubSub {
            service: run.service_name(channel),
            source,
        })
}

pub fn create_wake<S: Service>(
    node: &IpcNode<S>,
    run: &RunId,
) -> Result<EventFactory<S>, IpcError> {
    node.service_builder(&service_name(run, Channel::Wake)?)
        .event()
        .max_notifiers(MAX_PORTS)
        .max_listeners(MAX_PORTS)
        .create()
        .map_err(|source| IpcError::CreateEvent {
            run: run.to_string(),
            service: run.service_name(Channel::Wake),
            source,
        })
}

pub fn open_wake<S: Service>(node: &IpcNode<S>, run: &RunId) -> Result<EventFactory<S>, IpcError> {
    node.service_builder(&service_name(run, Channel::Wake)?)
        .event()
        .open()
        .map_err(|source| IpcError::OpenEvent {
            service: run.service_name(Channel::Wake),
            source,
        })
}

pub fn notifier<S: Service>(f: &EventFactory<S>) -> Result<WakeNotifier<S>, IpcError> {
    f.notifier_builder().create().map_err(IpcError::Notifier)
}

pub fn listener<S: Service>(f: &EventFactory<S>) -> Result<WakeListener<S>, IpcError> {
    f.listener_builder().create().map_err(IpcError::Listener)
}

pub fn publisher<S: Service, T: Debug + ZeroCopySend>(
    f: &PubSubFactory<S, T>,
    channel: Channel,
) -> Result<Pub<S, T>, IpcError> {
    f.publisher_builder()
        .create()
        .map_err(|source| IpcError::Publisher { channel, source })
}

pub fn subscriber<S: Service, T: Debug + ZeroCopySend>(
    f: &PubSubFactory<S, T>,
    channel: Channel,
) -> Result<Sub<S, T>, IpcError> {
    f.subscriber_builder()
        .create()
        .map_err(|source| IpcError::Subscriber { channel, source })
}

/// Publishes `value` zero-copy: loan a slot in shared memory, write it, send it.
#[inline]
pub fn send<S: Service, T: Debug + ZeroCopySend + Copy>(
    p: &Pub<S, T>,
    channel: Channel,
    value: T,
) -> Result<(), IpcError> {
    let slot = p
        .loan_uninit()
        .map_err(|source| IpcError::Loan { channel, source })?;
    slot.write_payload(value)
        .send()
        .map(|_| ())
        .map_err(|source| IpcError::Send { channel, source })
}

/// Who published a message: the iceoryx2 node it came from. iceoryx2 writes the node's id into
/// every sample's header, outside the payload, so a publisher cannot choose it through the API;
/// the plant learns its controller's id from the Hello that admitted it, before any command.
pub type PeerId = iceoryx2::identifiers::UniqueNodeId;

/// This process's identity on the run: the id its messages carry.
pub fn peer_id<S: Service>(node: &IpcNode<S>) -> PeerId {
    *node.id()
}

/// A message, the node that published it, and that node's pid (from iceoryx2's header, which a
/// publisher cannot choose), or `None` if that pid cannot be read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received<T> {
    pub value: T,
    pub sender: PeerId,
    pub sender_pid: Option<u32>,
}

/// How many publishers a channel has now (every process's).
pub fn publisher_count<S: Service, T: Debug + ZeroCopySend>(f: &PubSubFactory<S, T>) -> usize {
    use iceoryx2::service::port_factory::PortFactory;
    f.dynamic_config().number_of_publishers()
}

/// How many subscribers a channel has now (every process's).
pub fn subscriber_count<S: Service, T: Debug + ZeroCopySend>(f: &PubSubFactory<S, T>) -> usize {
    use iceoryx2::service::port_factory::PortFactory;
    f.dynamic_config().number_of_subscribers()
}

/// A sample still in shared memory (read in place).
pub type Sample<S, T> = iceoryx2::sample::Sample<S, T, ()>;

/// The node that published a sample still in shared memory.
#[inline]
pub fn sender<S: Service, T: Debug + ZeroCopySend>(sample: &Sample<S, T>) -> PeerId {
    sample.header().node_id()
}

/// Takes the next message waiting, if any (copied out of shared memory), with its sender's pid.
#[inline]
pub fn receive<S: Service, T: Debug + ZeroCopySend + Copy>(
    s: &Sub<S, T>,
    channel: Channel,
) -> Result<Option<Received<T>>, IpcError> {
    let sample = s
        .receive()
        .map_err(|source| IpcError::Receive { channel, source })?;
    Ok(sample.map(|m| Received {
        value: *m,
        sender: m.header().node_id(),
        sender_pid: m
            .header()
            .node_id()
            .pid::<S>()
            .ok()
            .map(|p| p.value() as u32),
    }))
}

/// Counts the run's nodes in each state: (alive, dead).
pub fn node_states<S: Service>(run: &RunId) -> Result<(usize, usize), IpcError> {
    let (mut alive, mut dead) = (0, 0);
    IpcNode::<S>::list(&run.iceoryx_config(), |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(_) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|source| IpcError::List {
        run: run.to_string(),
        source,
    })?;
    Ok((alive, dead))
}

/// Whether the node `peer` of the run is alive (`Some(true)`), dead (`Some(false)`: its
/// process is gone, its files not yet cleaned) or not listed at all (`None`: gone and cleaned).
/// Onlookers (a viewer) are nodes of the run too, so a peer is checked by its id, never by
/// counting nodes.
pub fn node_alive<S: Service>(run: &RunId, peer: &PeerId) -> Result<Option<bool>, IpcError> {
    use iceoryx2::node::NodeView;
    let mut found = None;
    IpcNode::<S>::list(&run.iceoryx_config(), |state| {
        match &state {
            NodeState::Alive(v) if v.id() == peer => found = Some(true),
            NodeState::Dead(v) if v.id() == peer => found = Some(false),
            _ => {}
        }
        if found.is_some() {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    })
    .map_err(|source| IpcError::List {
        run: run.to_string(),
        source,
    })?;
    Ok(found)
}

/// Counts the run's nodes that iceoryx2 reports dead (a killed peer), cleaning none up. A node
/// list that cannot be read counts as none dead.
pub fn dead_nodes<S: Service>(run: &RunId) -> usize {
    node_states::<S>(run).map_or(0, |(_, dead)| dead)
}

/// Number of the run's nodes that are alive (none if the list cannot be read).
pub fn alive_nodes<S: Service>(run: &RunId) -> usize {
    node_states::<S>(run).map_or(0, |(alive, _)| alive)
}

/// Removes what dead nodes of the run left behind. Slow (milliseconds): never call it in the
/// real-time loop.
pub fn clean_dead_nodes<S: Service>(run: &RunId) -> usize {
    let done = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        // iceoryx2 0.10 opens a dead port's shared memory in a loop that, for a segment never
        // given a size (its creator killed between creating and sizing it: a controller killed
        // while it starts), never times out. Removing such a segment ends that loop.
        let unsticker = scope.spawn(|| {
            while !done.load(std::sync::atomic::Ordering::Acquire) {
                std::thread::park_timeout(ABANDONED_AFTER / 2);
                remove_abandoned_segments(run);
            }
        });
        let mut removed = 0;
        let _ = IpcNode::<S>::list(&run.iceoryx_config(), |state| {
            if let NodeState::Dead(view) = state {
                if view.try_remove_stale_resources().is_ok() {
                    removed += 1;
                }
            }
            CallbackProgression::Continue
        });
        done.store(true, std::sync::atomic::Ordering::Release);
        unsticker.thread().unpark();
        removed
    })
}

/// How old an unsized shared-memory segment must be to be abandoned: its creator sizes it
/// microseconds after creating it, unless it died in between.
const ABANDONED_AFTER: std::time::Duration = std::time::Duration::from_millis(500);

/// Removes the run's shared-memory segments in /dev/shm that have no size and are older than
/// [`ABANDONED_AFTER`]; returns how many.
fn remove_abandoned_segments(run: &RunId) -> usize {
    let mut removed = 0;
    for e in segments_of(run) {
        let abandoned = e.metadata().is_ok_and(|m| {
            m.len() == 0
                && m.modified()
                    .is_ok_and(|t| t.elapsed().is_ok_and(|age| age >= ABANDONED_AFTER))
        });
        if abandoned && std::fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Cleans a run's iceoryx2 files when dropped, on every path out (errors and refusals too):
/// dead peers' resources, then the run's management segment once no node of the run is alive.
/// It must drop after the node and every port: declare it before the node as a local, or as
/// the last field of a struct (fields drop in declaration order).
pub struct Leftovers<S: Service> {
    run: RunId,
    _service: std::marker::PhantomData<S>,
}

impl<S: Service> Leftovers<S> {
    pub fn new(run: &RunId) -> Self {
        Self {
            run: run.clone(),
            _service: std::marker::PhantomData,
        }
    }
}

impl<S: Service> Drop for Leftovers<S> {
    fn drop(&mut self) {
        clean_dead_nodes::<S>(&self.run);
        remove_leftovers::<S>(&self.run);
    }
}

/// Removes every file the run still has — the small management segment in /dev/shm that
/// iceoryx2 keeps per prefix, and what iceoryx2 cannot clean: a controller killed while it was
/// creating its node (rapid kill/restart schedules) leaves a node listed as undefined, never
/// dead — once no node of the run is alive. The one cleaner of a run's leftovers.
pub fn remove_leftovers<S: Service>(run: &RunId) {
    if alive_nodes::<S>(run) > 0 {
        return;
    }
    remove_paths(
        project_files()
            .into_iter()
            .filter(|(r, _)| r == run.as_str())
            .map(|(_, p)| p),
    );
}

/// The run's files in /dev/shm (its iceoryx2 prefix).
fn segments_of(run: &RunId) -> impl Iterator<Item = std::fs::DirEntry> {
    let prefix = run.prefix();
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(move |e| e.file_name().to_string_lossy().starts_with(&prefix))
}

/// Removes files and node folders.
fn remove_paths<P: AsRef<std::path::Path>>(paths: impl IntoIterator<Item = P>) {
    for p in paths {
        let p = p.as_ref();
        if p.is_dir() {
            let _ = std::fs::remove_dir_all(p);
        } else {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Where iceoryx2 keeps its files besides /dev/shm (its default root).
const ICEORYX_ROOT: &str = "/tmp/iceoryx2";

/// How old a file must be before a sweep may judge its run dead: a run that is starting now has
/// files before its node shows as alive.
const SWEEP_MIN_AGE: std::time::Duration = std::time::Duration::from_secs(10);

/// The run id of an iceoryx2 file name of this project (`mglv_<id>_…`).
fn run_of_file(name: &str) -> Option<&str> {
    name.strip_prefix("mglv_")?.split('_').next()
}

/// Every file and node folder this project's runs have under /dev/shm and /tmp/iceoryx2, with
/// the run each belongs to (a node folder: the run of the files in it).
fn project_files() -> Vec<(String, std::path::PathBuf)> {
    let mut found = Vec::new();
    let scan = |dir: &std::path::Path, found: &mut Vec<(String, std::path::PathBuf)>| {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(run) = run_of_file(&name) {
                found.push((run.to_string(), e.path()));
            }
        }
    };
    scan(std::path::Path::new("/dev/shm"), &mut found);
    let root = std::path::Path::new(ICEORYX_ROOT);
    scan(&root.join("services"), &mut found);
    scan(&root.join("nodes"), &mut found);
    for e in std::fs::read_dir(root.join("nodes"))
        .into_iter()
        .flatten()
        .flatten()
    {
        if e.path().is_dir() {
            let mut inner = Vec::new();
            scan(&e.path(), &mut inner);
            if let Some((run, _)) = inner.first() {
                found.push((run.clone(), e.path()));
            }
        }
    }
    found
}

/// The ids of the runs that have iceoryx2 files on this machine (under way, or left behind),
/// sorted: how an onlooker finds the runs it could watch.
pub fn run_ids_on_machine() -> Vec<String> {
    let mut ids: Vec<String> = project_files().into_iter().map(|(run, _)| run).collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// Removes what runs of this project left behind when every one of their processes died
/// (a SIGKILLed plant and its controller): their dead nodes' resources through iceoryx2 first,
/// then any file of theirs that is left. Runs with a living node, and files younger than
/// [`SWEEP_MIN_AGE`], are never touched. Returns the runs swept. Slow (milliseconds a run):
/// at start-up only. (Inter-process only: a process-local service sees no other process.)
pub fn sweep_dead_runs() -> Vec<String> {
    let files = project_files();
    let old_enough = |p: &std::path::Path| {
        std::fs::symlink_metadata(p)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t.elapsed().is_ok_and(|age| age >= SWEEP_MIN_AGE))
    };
    let mut runs: Vec<&str> = files.iter().map(|(r, _)| r.as_str()).collect();
    runs.sort_unstable();
    runs.dedup();
    let mut swept = Vec::new();
    for id in runs {
        let Ok(run) = RunId::new(id) else { continue };
        let mine: Vec<&std::path::PathBuf> = files
            .iter()
            .filter(|(r, _)| r == id)
            .map(|(_, p)| p)
            .collect();
        if !mine.iter().all(|p| old_enough(p)) {
            continue;
        }
        // A list that cannot be read says nothing: leave the run alone.
        match node_states::<Ipc>(&run) {
            Ok((0, _)) => {}
            _ => continue,
        }
        clean_dead_nodes::<Ipc>(&run);
        remove_paths(mine);
        swept.push(id.to_string());
    }
    swept
}
