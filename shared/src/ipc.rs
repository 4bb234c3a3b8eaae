//! The iceoryx2 side of the contract: one node per process scoped to the run, and each
//! channel's service with the quality of service both sides must agree on. The plant creates
//! every service; the controller opens them. Keeping both here means the two can never disagree.

use crate::contract::{Channel, RunId};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;

pub type Service = ipc::Service;
pub type IpcNode = Node<Service>;
pub type Pub<T> = Publisher<Service, T, ()>;
pub type Sub<T> = Subscriber<Service, T, ()>;
pub type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>;
pub type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Service>;
pub type WakeNotifier = Notifier<Service>;
pub type WakeListener = Listener<Service>;

#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error("cannot create the iceoryx2 node of run {run}: {detail}")]
    Node { run: String, detail: String },
    #[error("cannot create service {service}: {detail} (is run id '{run}' already in use? pick another --run-id)")]
    Create {
        run: String,
        service: String,
        detail: String,
    },
    #[error("cannot open service {service}: {detail}")]
    Open { service: String, detail: String },
    #[error("port on {service}: {detail}")]
    Port { service: String, detail: String },
}

/// Each channel's quality of service. Samples and commands are "latest value" channels: no
/// history, a short buffer that drops the oldest, so a stalled reader never blocks the writer.
#[derive(Debug, Clone, Copy)]
pub struct Qos {
    pub history: usize,
    pub buffer: usize,
    /// A restarted controller may appear before its dead predecessor is cleaned up.
    pub max_publishers: usize,
    pub max_subscribers: usize,
}

pub fn qos(channel: Channel) -> Qos {
    let (history, buffer) = match channel {
        // The controller must answer the newest sample only.
        Channel::State => (0, 1),
        // Keep a few so that a late reply and the current one can both be seen and told apart.
        Channel::Command => (0, 8),
        Channel::Hello | Channel::Welcome => (0, 8),
        // The setup is published once per attach; a history of one lets a late opener read it.
        Channel::Setup => (1, 1),
        Channel::Wake => (0, 1),
        // The whole schedule is sent at once after the setup.
        Channel::Control => (0, 64),
    };
    Qos {
        history,
        buffer,
        max_publishers: 4,
        max_subscribers: 4,
    }
}

/// The process's node, scoped to the run (its own prefix), with iceoryx2's signal handlers off:
/// the binaries handle SIGINT/SIGTERM themselves.
pub fn node(run: &RunId, name: &str) -> Result<IpcNode, IpcError> {
    let err = |detail: String| IpcError::Node {
        run: run.to_string(),
        detail,
    };
    let name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
    NodeBuilder::new()
        .name(&name)
        .config(&run.iceoryx_config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|e| err(format!("{e:?}")))
}

fn service_name(run: &RunId, channel: Channel) -> Result<ServiceName, IpcError> {
    let s = run.service_name(channel);
    ServiceName::new(&s).map_err(|e| IpcError::Open {
        service: s,
        detail: format!("{e:?}"),
    })
}

/// Creates a channel's publish-subscribe service (the plant's side).
pub fn create_pubsub<T: Debug + ZeroCopySend>(
    node: &IpcNode,
    run: &RunId,
    channel: Channel,
) -> Result<PubSubFactory<T>, IpcError> {
    let q = qos(channel);
    node.service_builder(&service_name(run, channel)?)
        .publish_subscribe::<T>()
        .history_size(q.history)
        .subscriber_max_buffer_size(q.buffer)
        .enable_safe_overflow(true)
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .create()
        .map_err(|e| IpcError::Create {
            run: run.to_string(),
            service: run.service_name(channel),
            detail: format!("{e:?}"),
        })
}

/// Opens a channel's publish-subscribe service (the controller's side).
pub fn open_pubsub<T: Debug + ZeroCopySend>(
    node: &IpcNode,
    run: &RunId,
    channel: Channel,
) -> Result<PubSubFactory<T>, IpcError> {
    node.service_builder(&service_name(run, channel)?)
        .publish_subscribe::<T>()
        .open()
        .map_err(|e| IpcError::Open {
            service: run.service_name(channel),
            detail: format!("{e:?}"),
        })
}

pub fn create_wake(node: &IpcNode, run: &RunId) -> Result<EventFactory, IpcError> {
    node.service_builder(&service_name(run, Channel::Wake)?)
        .event()
        .max_notifiers(2)
        .max_listeners(4)
        .create()
        .map_err(|e| IpcError::Create {
            run: run.to_string(),
            service: run.service_name(Channel::Wake),
            detail: format!("{e:?}"),
        })
}

pub fn open_wake(node: &IpcNode, run: &RunId) -> Result<EventFactory, IpcError> {
    node.service_builder(&service_name(run, Channel::Wake)?)
        .event()
        .open()
        .map_err(|e| IpcError::Open {
            service: run.service_name(Channel::Wake),
            detail: format!("{e:?}"),
        })
}

pub fn publisher<T: Debug + ZeroCopySend>(
    f: &PubSubFactory<T>,
    run: &RunId,
    channel: Channel,
) -> Result<Pub<T>, IpcError> {
    f.publisher_builder().create().map_err(|e| IpcError::Port {
        service: run.service_name(channel),
        detail: format!("{e:?}"),
    })
}

pub fn subscriber<T: Debug + ZeroCopySend>(
    f: &PubSubFactory<T>,
    run: &RunId,
    channel: Channel,
) -> Result<Sub<T>, IpcError> {
    f.subscriber_builder().create().map_err(|e| IpcError::Port {
        service: run.service_name(channel),
        detail: format!("{e:?}"),
    })
}

/// Publishes `value` zero-copy: loan a slot in shared memory, write it, send it.
#[inline]
pub fn send<T: Debug + ZeroCopySend + Copy>(p: &Pub<T>, value: T) -> Result<(), String> {
    let slot = p.loan_uninit().map_err(|e| format!("{e:?}"))?;
    slot.write_payload(value)
        .send()
        .map(|_| ())
        .map_err(|e| format!("{e:?}"))
}

/// Counts the run's nodes that iceoryx2 reports dead (a killed peer), cleaning none up.
pub fn dead_nodes(run: &RunId) -> usize {
    let mut dead = 0;
    let _ = IpcNode::list(&run.iceoryx_config(), |state| {
        if let NodeState::Dead(_) = state {
            dead += 1;
        }
        CallbackProgression::Continue
    });
    dead
}

/// Number of the run's nodes that are alive.
pub fn alive_nodes(run: &RunId) -> usize {
    let mut alive = 0;
    let _ = IpcNode::list(&run.iceoryx_config(), |state| {
        if let NodeState::Alive(_) = state {
            alive += 1;
        }
        CallbackProgression::Continue
    });
    alive
}

/// Removes what dead nodes of the run left behind. Slow (milliseconds): never call it in the
/// real-time loop.
pub fn clean_dead_nodes(run: &RunId) -> usize {
    let mut removed = 0;
    let _ = IpcNode::list(&run.iceoryx_config(), |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    removed
}
