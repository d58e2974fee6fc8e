//! The building blocks of every iceoryx2 port of a run: nodes, named services with the protocol
//! version as an attribute, sized pub-sub and event services, publishers that retry within the
//! timeout, and what `Node::list` says about a node's liveness.

use std::collections::HashMap;
use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::config::Config as IceConfig;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue, AttributeVerifier};
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError};
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe as ps_factory};
use s2es_transport::TransportError;

pub(crate) type Ipc = ipc::Service;
pub(crate) type PubSub<T> = ps_factory::PortFactory<Ipc, T, ()>;
pub(crate) type Events = event_factory::PortFactory<Ipc>;
pub(crate) type Pub<T> = Publisher<Ipc, T, ()>;
pub(crate) type Sub<T> = Subscriber<Ipc, T, ()>;

/// The service attribute that carries [`PROTOCOL_VERSION`].
pub const PROTOCOL_ATTRIBUTE: &str = "s2es.protocol";
/// Nodes beyond those that use a service (a monitor or CLI).
pub const NODE_MARGIN: usize = 2;

pub(crate) fn middleware(what: impl Into<String>) -> TransportError {
    TransportError::Middleware(what.into())
}

// ---------------------------------------------------------------------------------------------------
// Building blocks: nodes, services, ports.

pub(crate) fn create_node(cfg: &IceConfig, name: &str) -> Result<Node<Ipc>, TransportError> {
    let node_name = NodeName::new(name).map_err(|e| middleware(format!("node name {name}: {e:?}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| middleware(format!("cannot create iceoryx2 node {name}: {e:?}")))
}

/// Open files iceoryx2 may hold for one service a process opens (its static config while opening,
/// its dynamic config and data segments after: a tank of a 128-tank eTL run, 260 services, failed at a
/// limit of 1024 and held ~600 once running).
const FILES_PER_SERVICE: u64 = 4;
/// Everything else a process has open (its records, logs, the standard streams).
const OTHER_FILES: u64 = 64;

/// Make room for the files a process of `services` iceoryx2 services holds: raise the soft limit of
/// open files towards the hard one (the default soft limit, often 1024, is far below what a run of
/// 100 tanks needs), or say plainly that the run does not fit, naming the limit, instead of the
/// middleware's `InternalFailure` halfway through opening.
pub(crate) fn make_room_for(services: usize) -> Result<(), TransportError> {
    let need = services as u64 * FILES_PER_SERVICE + OTHER_FILES;
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit and setrlimit read and write the one struct passed.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) } != 0 || limit.rlim_cur >= need {
        return Ok(());
    }
    // All the way up: the estimate is one, and a soft limit protects nothing a hard one does not.
    let raised = libc::rlimit { rlim_cur: limit.rlim_max, rlim_max: limit.rlim_max };
    // SAFETY: as above.
    if raised.rlim_cur < need || unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } != 0 {
        return Err(TransportError::Unusable(format!(
            "this process opens {services} iceoryx2 services and needs about {need} open files, but the limit is {} \
             (`ulimit -Hn`): raise it, or run fewer tanks",
            limit.rlim_max
        )));
    }
    Ok(())
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(|e| middleware(format!("service name {name}: {e:?}")))
}

pub(crate) fn version_verifier(version: u32) -> Result<AttributeVerifier, TransportError> {
    let key = AttributeKey::try_from(PROTOCOL_ATTRIBUTE).map_err(|e| middleware(format!("{e:?}")))?;
    let value = AttributeValue::try_from(version.to_string().as_str()).map_err(|e| middleware(format!("{e:?}")))?;
    AttributeVerifier::new().require(&key, &value).map_err(|e| middleware(format!("{e:?}")))
}

/// The protocol version an existing service was created with, if it has one.
pub(crate) fn service_version(cfg: &IceConfig, name: &str, pattern: MessagingPattern) -> Option<String> {
    attribute_of(cfg, name, pattern, PROTOCOL_ATTRIBUTE)
}

/// Attribute `key` of an existing service, as text.
fn attribute_of(cfg: &IceConfig, name: &str, pattern: MessagingPattern, key: &str) -> Option<String> {
    let details = <Ipc as iceoryx2::service::Service>::details(&service_name(name).ok()?, cfg, pattern).ok()??;
    details
        .static_details
        .attributes()
        .iter()
        .find(|a| a.key().as_bytes() == key.as_bytes())
        .map(|a| a.value().to_string())
}

/// Attribute `key` of the blackboard `name`, as text.
pub(crate) fn attribute(node: &Node<Ipc>, name: &str, key: &str) -> Option<String> {
    attribute_of(node.config(), name, MessagingPattern::Blackboard, key)
}

pub(crate) fn version_mismatch(cfg: &IceConfig, name: &str, pattern: MessagingPattern, mine: u32) -> TransportError {
    let theirs = service_version(cfg, name, pattern).unwrap_or_else(|| "none".into());
    TransportError::Protocol(format!(
        "protocol version mismatch on service {name}: this process speaks protocol {mine}, the run's other \
         processes created it with protocol {theirs} (world and agents come from different builds)"
    ))
}

/// Sizes of one service.
#[derive(Clone, Copy)]
pub(crate) struct Size {
    pub(crate) senders: usize,
    pub(crate) receivers: usize,
    pub(crate) nodes: usize,
    pub(crate) buffer: usize,
}

pub(crate) fn open_failure(
    node: &Node<Ipc>,
    name: &str,
    version: u32,
    payload: &str,
    e: PublishSubscribeOpenOrCreateError,
) -> TransportError {
    match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::IncompatibleAttributes,
        ) => version_mismatch(node.config(), name, MessagingPattern::PublishSubscribe, version),
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(PublishSubscribeOpenError::IncompatibleTypes) => {
            TransportError::Protocol(format!(
                "service {name} carries another payload layout than {payload} of this build (world and agents \
                 come from different builds)"
            ))
        }
        e => middleware(format!("cannot open service {name}: {e:?}")),
    }
}

pub(crate) fn open_events(node: &Node<Ipc>, name: &str, size: Size, version: u32) -> Result<Events, TransportError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(size.senders)
        .max_listeners(size.receivers)
        .max_nodes(size.nodes)
        .open_or_create_with_attributes(&version_verifier(version)?)
        .map_err(|e| match e {
            EventOpenOrCreateError::EventOpenError(EventOpenError::IncompatibleAttributes) => {
                version_mismatch(node.config(), name, MessagingPattern::Event, version)
            }
            e => middleware(format!("cannot open event service {name}: {e:?}")),
        })
}

/// Retry until delivered, but not forever: a receiver that is dead with a full queue fails the send.
pub(crate) fn retry_for(timeout: Duration) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send + 'static {
    move |info: &BackpressureInfo| {
        if info.elapsed_time >= timeout { BackpressureAction::DiscardDataAndFail } else { BackpressureAction::Retry }
    }
}

pub(crate) fn notifier(service: &Events, name: &str) -> Result<Notifier<Ipc>, TransportError> {
    service.notifier_builder().create().map_err(|e| middleware(format!("cannot create a notifier on {name}: {e:?}")))
}

pub(crate) fn listener(service: &Events, name: &str) -> Result<Listener<Ipc>, TransportError> {
    service.listener_builder().create().map_err(|e| middleware(format!("cannot create a listener on {name}: {e:?}")))
}

/// The world opens the knowledge services too (to count their ports), hence N + 1 nodes.
pub(crate) fn knowledge_size(n: usize, per_phase: usize) -> Size {
    Size { senders: n, receivers: n, nodes: n + 1 + NODE_MARGIN, buffer: per_phase }
}

/// What `Node::list` says about a named node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Liveness {
    Dead,
    /// Inaccessible or undefined (for instance while it is being created or cleaned up).
    Unknown,
    Alive,
}

/// The liveness of every named node of the namespace (alive wins when a name appears twice), and the
/// node ids of the alive ones.
pub(crate) fn node_states(cfg: &IceConfig) -> Option<(HashMap<String, Liveness>, HashMap<UniqueNodeId, String>)> {
    let mut by_name: HashMap<String, Liveness> = HashMap::new();
    let mut ids = HashMap::new();
    let mut unnamed_unknown = false;
    let listed = Node::<Ipc>::list(cfg, |state| {
        let (details, liveness, id) = match &state {
            NodeState::Alive(v) => (v.details().clone(), Liveness::Alive, Some(*v.id())),
            NodeState::Dead(v) => (v.details().clone(), Liveness::Dead, None),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, Liveness::Unknown, None),
        };
        match details {
            Some(d) => {
                let name = d.name().as_str().to_string();
                if let Some(id) = id {
                    ids.insert(id, name.clone());
                }
                let e = by_name.entry(name).or_insert(liveness);
                *e = (*e).max(liveness);
            }
            None if liveness == Liveness::Unknown => unnamed_unknown = true,
            None => {}
        }
        CallbackProgression::Continue
    });
    // A node whose details cannot be read could be anyone: then nobody is declared dead.
    if listed.is_err() || unnamed_unknown {
        return None;
    }
    Some((by_name, ids))
}

/// Is the named peer gone? Only a peer that was `known` (connected) can be: a node that is still
/// being created can be listed dead, or not at all, for a moment, so before it connected neither
/// verdict counts; afterwards a node listed dead, or no longer listed, has exited.
pub(crate) fn is_dead(states: &HashMap<String, Liveness>, name: &str, known: bool) -> bool {
    known && !matches!(states.get(name), Some(Liveness::Alive | Liveness::Unknown))
}
