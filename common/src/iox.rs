//! The iceoryx2 (0.10) transport: world ⇄ agents coordination and the agent → agents knowledge bus over
//! shared memory between processes (docs/architecture.md, "iceoryx2").
//!
//! # Topology (service names, inside the run's namespace)
//!
//! | service | payload | publishers → subscribers | buffer per connection |
//! |---|---|---|---|
//! | `coord/world` (blackboard + event) | N slots of [`WorldMsg`], agent i's at key i | world → every agent (1 → N) | one slot |
//! | `coord/replies/agent_<i>` (blackboard) | one slot of [`AgentMsg`] | agent i → world (1 → 1) | one slot |
//! | `coord/replies` (event) | — | every agent → world (N → 1) | — |
//! | `knowledge/augmented/agent_<j>` (pub-sub) | [`AugmentedExperience`] | agent j → every other agent (1 → N − 1) | `knowledge_per_phase` |
//! | `knowledge/regular/agent_<j>` (pub-sub) | [`RegularExperience`] | agent j → every other agent (1 → N − 1) | `knowledge_per_phase` |
//!
//! The other knowledge services are in [`knowledge`]. Coordination uses blackboard slots, not queues
//! ([`slots`] says why); every slot value carries the round's sequence number.
//!
//! Every service has exact `max_publishers`/`max_subscribers` (event: `max_notifiers`/`max_listeners`,
//! blackboard: `max_readers` and its one writer), `max_nodes` = the nodes that open it + 2, no safe
//! overflow, history 0, and publishers with `RetryUntilDelivered` whose retry gives up after the
//! timeout (a full queue of a dead receiver is an error, never a hang). Nodes are `world` and `agent_<i>`. The event service beside each coordination
//! topic is only notified in the `event` and `hybrid` wait modes; the knowledge services have none:
//! a knowledge queue is drained at the phase barrier, never waited on.
//!
//! # Use
//!
//! ```ignore
//! let cfg = IoxConfig::from_run(&config, namespace_for(&run_dir)); // the same in every process
//! // world process: waits until every agent's ports are connected
//! let mut world = IoxWorld::create(&cfg)?;          // impl WorldLink
//! // agent process i:
//! let mut agent = IoxAgent::create(&cfg, i)?;       // impl AgentLink + KnowledgeBus
//! let (link, bus) = agent.split();                  // or both halves at once
//! // launcher, once every process of the run has exited:
//! cleanup_namespace(&cfg.namespace);
//! ```
//!
//! # Namespace
//!
//! Each run has its own namespace: it is the iceoryx2 `global.prefix` (every `/dev/shm` name starts with
//! it) and it names the run's own iceoryx2 root directory, `<default root>/<namespace>/`
//! (`/tmp/iceoryx2/<namespace>/`), so two runs never see each other and [`cleanup_namespace`] removes
//! exactly one run's files.
//!
//! # Protocol version
//!
//! Every service carries the attribute `s2es.protocol` = [`PROTOCOL_VERSION`] and every process requires
//! it when it opens the service, so a world and agents built from different protocol versions fail at
//! creation with a [`TransportError::Protocol`] that names both versions. A changed payload layout is
//! refused the same way (iceoryx2 compares type name, size and alignment). The Hello round stays as a
//! second check.
//!
//! # Waiting
//!
//! Every wait is bounded and counts slot values read, never events (0.10 can lose a wake-up). The
//! timeout bounds the silence between two pieces of progress, not a whole round (an agent waiting for
//! its next world message allows twice the timeout, since the world may itself have waited a whole
//! timeout for the slowest agent: the world names the silent agent first). A waiting side checks
//! its peers' liveness (`Node::list`) every 100 ms of silence (looked at between bounded runs of
//! polls, [`POLLS_PER_LOOK`]), so a killed peer is reported as
//! [`TransportError::PeerDead`] well before the timeout; a peer that is alive but silent for the whole
//! timeout is a [`TransportError::Timeout`].

use std::collections::HashMap;
use std::fmt::Debug;
use std::path::{Path as StdPath, PathBuf};
use std::sync::Once;
use std::time::{Duration, Instant};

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

use crate::checks::{Limits, Rejection};
use crate::config::WaitMode;
use crate::messages::{AgentMsg, Knowledge, KnowledgeKind, PROTOCOL_VERSION, WorldMsg};
use crate::transport::{
    AgentLink, KnowledgeBus, ReplyWait, TransportError, WorldLink, accept_reply, check_world_msg, millis, patient,
};

mod knowledge;
mod slots;
#[cfg(test)]
mod tests;

use knowledge::{AgentKnowledge, Counted};
pub use knowledge::{KnowledgeServices, agent_service};
use slots::{Inbox, Outbox, Place};

type Ipc = ipc::Service;
type PubSub<T> = ps_factory::PortFactory<Ipc, T, ()>;
type Events = event_factory::PortFactory<Ipc>;
type Pub<T> = Publisher<Ipc, T, ()>;
type Sub<T> = Subscriber<Ipc, T, ()>;

/// Node name of the world process.
pub const WORLD_NODE: &str = "world";
/// Agents → world: the prefix of every agent's reply service (`coord/replies/agent_<i>`, 1 → 1), and
/// the one event service (N → 1) of the replies.
pub const REPLIES_SERVICE: &str = "coord/replies";

/// Agent `i`'s own reply service. One service per agent, not one N → 1 service: a receive then looks
/// at one queue, not all N, and the world polls only the agents that have not answered yet.
pub fn reply_service(i: usize) -> String {
    format!("{REPLIES_SERVICE}/agent_{i}")
}

/// The service attribute that carries [`PROTOCOL_VERSION`].
pub const PROTOCOL_ATTRIBUTE: &str = "s2es.protocol";
/// Nodes beyond those that use a service (a monitor or CLI).
pub const NODE_MARGIN: usize = 2;
/// Longest namespace: it appears twice in the path of every event socket
/// (`/tmp/iceoryx2/<ns>/<ns><up to 39 digits>.event`), which must stay below 108 bytes.
pub const MAX_NAMESPACE_LEN: usize = 20;

/// Default for [`IoxConfig::knowledge_per_phase`]: every algorithm publishes at most one experience per
/// agent per phase; the rest is margin.
pub const DEFAULT_KNOWLEDGE_PER_PHASE: usize = 4;

/// One timed event wait in the `event` and `hybrid` modes; a lost wake-up costs at most this.
const EVENT_SLICE: Duration = Duration::from_millis(2);
/// How long `hybrid` yield-polls before it falls back to timed event waits.
const HYBRID_SPIN: Duration = Duration::from_micros(50);
/// Polls of the slots between two looks at the clock and the peers' liveness (and, in the world, at
/// every slot it waits on): a look costs clock reads and slot reads, a poll one load per slot.
const POLLS_PER_LOOK: u32 = 64;
/// The same in `hybrid`, which must read the clock to stop polling after [`HYBRID_SPIN`].
const HYBRID_POLLS: u32 = 8;
/// How often a waiting side checks whether its peers are still alive while nothing arrives.
const LIVENESS_EVERY: Duration = Duration::from_millis(100);
/// An agent waits this many timeouts for its next world message: the world itself may have waited a
/// whole timeout for the slowest agent before it sends, and it is the world that should report a
/// silent agent, not every agent that the world is silent.
const AGENT_PATIENCE: u32 = 2;
/// Poll period of an agent waiting for the world to leave (shutdown only).
const FAREWELL_POLL: Duration = Duration::from_millis(1);
/// Poll period of the readiness barrier (setup only).
const BARRIER_POLL: Duration = Duration::from_micros(200);

/// Node name of agent `i`: `agent_<i>`.
pub fn agent_name(i: usize) -> String {
    format!("agent_{i}")
}

/// World → agents: one sample per round holding every agent's message (pub-sub and its event
/// service). One send a round instead of N: the world's part of a round no longer grows with N sends.
pub const COORD_SERVICE: &str = "coord/world";

/// How the iceoryx2 transport of one run is set up; every process of the run must agree on it.
#[derive(Debug, Clone, PartialEq)]
pub struct IoxConfig {
    /// iceoryx2 namespace of the run, e.g. `s2es_<hash>_` ([`namespace_for`]).
    pub namespace: String,
    /// Number of agents N.
    pub agents: usize,
    /// How a process waits for the next message.
    pub wait: WaitMode,
    /// Bound on the silence of a peer before it is reported (`Timeout`, or `PeerDead` when it is gone).
    pub timeout: Duration,
    /// Most knowledge messages one publisher can put in one subscriber's queue within one phase; the
    /// knowledge queues hold exactly this many per connection.
    pub knowledge_per_phase: usize,
    /// The knowledge services the run opens (only those its algorithm uses).
    pub services: KnowledgeServices,
    /// A peer that is alive but silent this long fails the wait; `None`: wait for a live peer as long
    /// as it takes (a tank paused in a debugger, an overloaded machine). Dead peers are named at once.
    pub stall: Option<Duration>,
    /// What a received message may say ([`crate::checks`]); its `agents` is always taken from `agents`.
    pub limits: Limits,
}

impl IoxConfig {
    /// Yield waits, a 5 s timeout and [`DEFAULT_KNOWLEDGE_PER_PHASE`].
    pub fn new(namespace: impl Into<String>, agents: usize) -> IoxConfig {
        IoxConfig {
            namespace: namespace.into(),
            agents,
            wait: WaitMode::Yield,
            timeout: Duration::from_secs(5),
            knowledge_per_phase: DEFAULT_KNOWLEDGE_PER_PHASE,
            services: KnowledgeServices::experience(),
            stall: None,
            limits: Limits::for_agents(agents),
        }
    }

    /// The transport settings of a run configuration (`run.agents`, `transport.wait`, `transport.timeout_ms`).
    pub fn from_run(config: &crate::config::Config, namespace: impl Into<String>) -> IoxConfig {
        IoxConfig {
            wait: config.transport.wait,
            timeout: Duration::from_millis(config.transport.timeout_ms),
            services: KnowledgeServices::of_run(config),
            stall: (config.transport.stall_ms > 0).then(|| Duration::from_millis(config.transport.stall_ms)),
            limits: Limits::of_run(config),
            ..IoxConfig::new(namespace, config.run.agents as usize)
        }
    }

    /// The namespace's own iceoryx2 root directory (`/tmp/iceoryx2/<namespace>/`).
    pub fn root_dir(&self) -> PathBuf {
        root_dir_of(&self.namespace)
    }

    fn validate(&self) -> Result<(), TransportError> {
        check_namespace(&self.namespace)?;
        let bad = |what: &str| Err(TransportError::Middleware(format!("invalid iceoryx2 configuration: {what}")));
        if self.agents == 0 {
            return bad("agents must be at least 1");
        }
        if self.knowledge_per_phase == 0 {
            return bad("knowledge_per_phase must be at least 1");
        }
        if self.timeout.is_zero() {
            return bad("timeout must be positive");
        }
        Ok(())
    }

    /// The checks of received messages, for this many agents.
    fn checks(&self) -> Limits {
        Limits { agents: self.agents, ..self.limits }
    }

    fn iceoryx(&self) -> Result<IceConfig, TransportError> {
        self.validate()?;
        let mut cfg = iceoryx_config(&self.namespace)?;
        // iceoryx2 waits 1 s by default for another process to finish creating a service or port;
        // a run opens ~N services per process at once, and on a loaded machine a creator can be off
        // the CPU for longer. The run's own bound applies instead.
        cfg.global.creation_timeout = cfg.global.creation_timeout.max(self.timeout);
        Ok(cfg)
    }
}

fn check_namespace(ns: &str) -> Result<(), TransportError> {
    let ok = !ns.is_empty()
        && ns.len() <= MAX_NAMESPACE_LEN
        && ns.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        && !ns.starts_with('-');
    if ok {
        Ok(())
    } else {
        Err(TransportError::Middleware(format!(
            "invalid iceoryx2 namespace {ns:?}: 1 to {MAX_NAMESPACE_LEN} characters of [A-Za-z0-9_-]"
        )))
    }
}

/// A namespace's iceoryx2 root: `<tmp>/s2es-<euid>/<namespace>`, inside a folder only this user
/// can write (see [`private_user_dir`]), so another user can neither block nor touch its runs.
fn root_dir_of(namespace: &str) -> PathBuf {
    user_dir().join(namespace)
}

/// `<tmp>/s2es-<euid>`, where `<tmp>` holds iceoryx2's default root (`/tmp`).
fn user_dir() -> PathBuf {
    let default = PathBuf::from(IceConfig::default().global.root_path().to_string());
    let tmp = default.parent().map(StdPath::to_path_buf).unwrap_or_else(std::env::temp_dir);
    // SAFETY: geteuid has no preconditions.
    tmp.join(format!("s2es-{}", unsafe { libc::geteuid() }))
}

/// Create [`user_dir`] mode 0700, or accept it only if it is a real folder of this user that no
/// one else can write: a folder planted by another user would let them reach into this user's runs.
fn private_user_dir() -> Result<PathBuf, TransportError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    let dir = user_dir();
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    let meta = std::fs::symlink_metadata(&dir).map_err(|e| mw(format!("iceoryx2 folder {}: {e}", dir.display())))?;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    if !meta.is_dir() || meta.uid() != me || meta.mode() & 0o022 != 0 {
        return Err(mw(format!(
            "{} is not a private folder of uid {me} (owner uid {}, mode {:o}); remove it or fix it with chmod 700",
            dir.display(),
            meta.uid(),
            meta.mode() & 0o7777
        )));
    }
    Ok(dir)
}

/// The iceoryx2 configuration of a namespace: defaults (no config file lookup), the namespace as the
/// prefix, and the namespace's own root directory.
fn iceoryx_config(namespace: &str) -> Result<IceConfig, TransportError> {
    quiet_logs();
    let mut cfg = IceConfig::default();
    // No automatic cleanup of "dead" nodes while a run is under way: a node in the middle of its
    // creation can look dead to another process, which would then remove a live peer's resources.
    // The launcher cleans the namespace before the run starts and after every process has exited.
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    cfg.global.service.cleanup_dead_nodes_on_open = false;
    cfg.global.prefix =
        FileName::new(namespace.as_bytes()).map_err(|e| mw(format!("namespace {namespace:?}: {e:?}")))?;
    let mut root = private_user_dir()?.join(namespace).to_string_lossy().into_owned();
    root.push('/');
    let root = Path::new(root.as_bytes()).map_err(|e| mw(format!("iceoryx2 root {root:?}: {e:?}")))?;
    cfg.global.set_root_path(&root);
    Ok(cfg)
}

/// Keep iceoryx2 quiet on the console: errors only, unless `IOX2_LOG_LEVEL` says otherwise.
fn quiet_logs() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Error));
}

/// A short namespace that is stable for a run folder: `s2es_<12 hex digits of FNV-1a>_` of the canonical
/// absolute path, so a world and agents started by hand with the same run folder agree. Call it once
/// the folder exists (a missing folder hashes its absolute, uncanonicalized path).
pub fn namespace_for(run_dir: &StdPath) -> String {
    let path = std::fs::canonicalize(run_dir)
        .or_else(|_| std::path::absolute(run_dir))
        .unwrap_or_else(|_| run_dir.to_path_buf());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in path.as_os_str().as_encoded_bytes() {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("s2es_{:012x}_", h >> 16)
}

/// What [`cleanup_namespace`] found and removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources were removed.
    pub dead_nodes: usize,
    /// Nodes still alive; when there are any, no file is removed (they are in use).
    pub alive_nodes: usize,
    /// Files and directories removed from `/dev/shm` and the namespace's root directory.
    pub removed: usize,
}

/// Remove everything a run left in its namespace: the stale resources of its dead nodes
/// (`Node::list` + `try_remove_stale_resources`), then `/dev/shm/<namespace>*` (one node counter file
/// stays there by design otherwise) and the namespace's iceoryx2 root directory. Call it after every
/// process of the run has exited: while a node of the namespace is alive, only dead nodes are cleaned.
pub fn cleanup_namespace(namespace: &str) -> CleanupReport {
    let mut report = CleanupReport::default();
    if check_namespace(namespace).is_err() {
        return report;
    }
    if let Ok(cfg) = iceoryx_config(namespace)
        && root_dir_of(namespace).exists()
    {
        let _ = Node::<Ipc>::list(&cfg, |state| {
            match state {
                NodeState::Alive(_) => report.alive_nodes += 1,
                NodeState::Dead(view) => {
                    if view.try_remove_stale_resources().is_ok() {
                        report.dead_nodes += 1;
                    }
                }
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        });
    }
    if report.alive_nodes > 0 {
        tracing::warn!(namespace, alive = report.alive_nodes, "iceoryx2 namespace still in use; files kept");
        return report;
    }
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            // Only this user's files: another user's run may share the prefix, never its files.
            let mine = entry.metadata().is_ok_and(|m| std::os::unix::fs::MetadataExt::uid(&m) == me);
            if mine
                && entry.file_name().as_encoded_bytes().starts_with(namespace.as_bytes())
                && std::fs::remove_file(entry.path()).is_ok()
            {
                report.removed += 1;
            }
        }
    }
    let root = root_dir_of(namespace);
    if root.exists() && std::fs::remove_dir_all(&root).is_ok() {
        report.removed += 1;
    }
    report
}

/// Make this user's `/dev/shm` files of the namespace owner-only. iceoryx2 creates the node counter
/// (`*.global_mgmt`) readable and writable by everyone on purpose; a run's processes are one user,
/// so nobody else needs it. Call it once this process's node exists.
pub fn seal_namespace(namespace: &str) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    let Ok(entries) = std::fs::read_dir("/dev/shm") else { return };
    for entry in entries.flatten() {
        let Ok(meta) = entry.metadata() else { continue };
        if entry.file_name().as_encoded_bytes().starts_with(namespace.as_bytes())
            && meta.uid() == me
            && meta.mode() & 0o077 != 0
        {
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

fn mw(what: impl Into<String>) -> TransportError {
    TransportError::Middleware(what.into())
}

// ---------------------------------------------------------------------------------------------------
// Building blocks: nodes, services, ports.

fn create_node(cfg: &IceConfig, name: &str) -> Result<Node<Ipc>, TransportError> {
    let node_name = NodeName::new(name).map_err(|e| mw(format!("node name {name}: {e:?}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| mw(format!("cannot create iceoryx2 node {name}: {e:?}")))
}

fn service_name(name: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(name).map_err(|e| mw(format!("service name {name}: {e:?}")))
}

fn version_verifier(version: u32) -> Result<AttributeVerifier, TransportError> {
    let key = AttributeKey::try_from(PROTOCOL_ATTRIBUTE).map_err(|e| mw(format!("{e:?}")))?;
    let value = AttributeValue::try_from(version.to_string().as_str()).map_err(|e| mw(format!("{e:?}")))?;
    AttributeVerifier::new().require(&key, &value).map_err(|e| mw(format!("{e:?}")))
}

/// The protocol version an existing service was created with, if it has one.
fn service_version(cfg: &IceConfig, name: &str, pattern: MessagingPattern) -> Option<String> {
    let details = <Ipc as iceoryx2::service::Service>::details(&service_name(name).ok()?, cfg, pattern).ok()??;
    details
        .static_details
        .attributes()
        .iter()
        .find(|a| a.key().as_bytes() == PROTOCOL_ATTRIBUTE.as_bytes())
        .map(|a| a.value().to_string())
}

fn version_mismatch(cfg: &IceConfig, name: &str, pattern: MessagingPattern, mine: u32) -> TransportError {
    let theirs = service_version(cfg, name, pattern).unwrap_or_else(|| "none".into());
    TransportError::Protocol(format!(
        "protocol version mismatch on service {name}: this process speaks protocol {mine}, the run's other \
         processes created it with protocol {theirs} (world and agents come from different builds)"
    ))
}

/// Sizes of one service.
#[derive(Clone, Copy)]
struct Size {
    senders: usize,
    receivers: usize,
    nodes: usize,
    buffer: usize,
}

/// The builder chain of every pub-sub service, for a sized payload or a slice (iceoryx2 builds the two
/// through separate impls, so one generic function cannot serve both).
macro_rules! open_pubsub_of {
    ($payload:ty, $node:expr, $name:expr, $size:expr, $version:expr) => {{
        let (node, name, size, version): (&Node<Ipc>, &str, Size, u32) = ($node, $name, $size, $version);
        node.service_builder(&service_name(name)?)
            .publish_subscribe::<$payload>()
            .max_publishers(size.senders)
            .max_subscribers(size.receivers)
            .max_nodes(size.nodes)
            .subscriber_max_buffer_size(size.buffer)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            // Never overwrite a queued sample: a full queue makes the sender retry (then fail), not lose.
            .enable_safe_overflow(false)
            .open_or_create_with_attributes(&version_verifier(version)?)
            .map_err(|e| open_failure(node, name, version, std::any::type_name::<$payload>(), e))
    }};
}
pub(crate) use open_pubsub_of;

fn open_failure(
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
        e => mw(format!("cannot open service {name}: {e:?}")),
    }
}

fn open_pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
    size: Size,
    version: u32,
) -> Result<PubSub<T>, TransportError> {
    open_pubsub_of!(T, node, name, size, version)
}

fn open_events(node: &Node<Ipc>, name: &str, size: Size, version: u32) -> Result<Events, TransportError> {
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
            e => mw(format!("cannot open event service {name}: {e:?}")),
        })
}

fn publisher<T: Debug + ZeroCopySend>(
    service: &PubSub<T>,
    name: &str,
    timeout: Duration,
) -> Result<Pub<T>, TransportError> {
    service
        .publisher_builder()
        .max_loaned_samples(1)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(retry_for(timeout))
        .create()
        .map_err(|e| mw(format!("cannot create a publisher on {name}: {e:?}")))
}

/// Retry until delivered, but not forever: a receiver that is dead with a full queue fails the send.
fn retry_for(timeout: Duration) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send + 'static {
    move |info: &BackpressureInfo| {
        if info.elapsed_time >= timeout { BackpressureAction::DiscardDataAndFail } else { BackpressureAction::Retry }
    }
}

fn subscriber<T: Debug + ZeroCopySend>(
    service: &PubSub<T>,
    name: &str,
    buffer: usize,
) -> Result<Sub<T>, TransportError> {
    service
        .subscriber_builder()
        .buffer_size(buffer)
        .history_request(0)
        .create()
        .map_err(|e| mw(format!("cannot create a subscriber on {name}: {e:?}")))
}

fn notifier(service: &Events, name: &str) -> Result<Notifier<Ipc>, TransportError> {
    service.notifier_builder().create().map_err(|e| mw(format!("cannot create a notifier on {name}: {e:?}")))
}

fn listener(service: &Events, name: &str) -> Result<Listener<Ipc>, TransportError> {
    service.listener_builder().create().map_err(|e| mw(format!("cannot create a listener on {name}: {e:?}")))
}

/// The event services beside the slots (buffer unused).
fn coord_size(n: usize) -> Size {
    Size { senders: 1, receivers: n, nodes: n + 1 + NODE_MARGIN, buffer: 0 }
}

fn replies_size(n: usize) -> Size {
    Size { senders: n, receivers: 1, nodes: n + 1 + NODE_MARGIN, buffer: 0 }
}

/// The world's slots: one per agent, each read by its agent.
fn coord_place(cfg: &IoxConfig, version: u32) -> Place<'static> {
    Place { name: COORD_SERVICE, keys: cfg.agents, readers: cfg.agents, version, timeout: cfg.timeout }
}

/// Agent i's reply slot, read by the world.
fn reply_place<'a>(name: &'a str, cfg: &IoxConfig, version: u32) -> Place<'a> {
    Place { name, keys: 1, readers: 1, version, timeout: cfg.timeout }
}

/// What a slot holds before its first write (its round, 0, marks it empty).
fn no_world_msg() -> WorldMsg {
    WorldMsg::new(crate::messages::Phase::Probe, 0, 0)
}

fn no_reply() -> AgentMsg {
    AgentMsg::reply_to(0, &no_world_msg())
}
/// The world opens the knowledge services too (to count their ports), hence N + 1 nodes.
fn knowledge_size(n: usize, per_phase: usize) -> Size {
    Size { senders: n, receivers: n, nodes: n + 1 + NODE_MARGIN, buffer: per_phase }
}

fn notifies(mode: WaitMode) -> bool {
    matches!(mode, WaitMode::Event | WaitMode::Hybrid)
}

/// How `mode` pauses between two polls of a polling wait, or None if it wants an event wait now.
/// Shared with the bench's plain barrier, so the floor waits exactly as the transport does.
pub fn poll_pause(mode: WaitMode, quiet_since: Instant) -> Option<fn()> {
    match mode {
        WaitMode::Spin => Some(std::hint::spin_loop),
        WaitMode::Yield => Some(std::thread::yield_now),
        WaitMode::Hybrid if quiet_since.elapsed() < HYBRID_SPIN => Some(std::thread::yield_now),
        WaitMode::Event | WaitMode::Hybrid => None,
    }
}

/// Wait until one of the slots `want` selects was written, as `mode` waits: poll them (a bounded number
/// of polls) or wait once for an event. True if a polled slot moved: then only moved slots are worth a
/// read; otherwise the caller reads every slot it waits on. The caller checks its clock and its peers
/// after each call; `quiet_since` is when the last progress (or the wait) started.
fn pause<T: ZeroCopySend + Copy + Debug + 'static>(
    mode: WaitMode,
    listener: &Listener<Ipc>,
    quiet_since: Instant,
    inboxes: &[Inbox<T>],
    want: impl Fn(usize) -> bool,
) -> Result<bool, TransportError> {
    match poll_pause(mode, quiet_since) {
        // Hybrid reads the clock between looks to know when to stop polling: fewer polls per look.
        Some(p) => {
            Ok(slots::wait_any(inboxes, want, if mode == WaitMode::Hybrid { HYBRID_POLLS } else { POLLS_PER_LOOK }, p))
        }
        None => {
            listener.timed_wait(|_| {}, EVENT_SLICE).map_err(|e| mw(format!("event wait failed: {e:?}")))?;
            Ok(false)
        }
    }
}

/// What `Node::list` says about a named node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Liveness {
    Dead,
    /// Inaccessible or undefined (for instance while it is being created or cleaned up).
    Unknown,
    Alive,
}

/// The liveness of every named node of the namespace (alive wins when a name appears twice), and the
/// node ids of the alive ones.
fn node_states(cfg: &IceConfig) -> Option<(HashMap<String, Liveness>, HashMap<UniqueNodeId, String>)> {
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
fn is_dead(states: &HashMap<String, Liveness>, name: &str, known: bool) -> bool {
    known && !matches!(states.get(name), Some(Liveness::Alive | Liveness::Unknown))
}

// ---------------------------------------------------------------------------------------------------
// The world.

struct CoordOut {
    outbox: Outbox<WorldMsg>,
    notifier: Notifier<Ipc>,
    events: Events,
}

/// The world's end: the writer of the `coord/world` slots and a reader of every agent's reply slot.
pub struct IoxWorld {
    cfg: IoxConfig,
    coord: CoordOut,
    /// The round under way, from 1: every slot value of the round carries it.
    seq: u64,
    /// Agent i's reply slot at index i.
    replies: Vec<Inbox<AgentMsg>>,
    replies_listener: Listener<Ipc>,
    replies_events: Events,
    knowledge: Vec<Counted>,
    slots: Vec<Option<AgentMsg>>,
    node: Node<Ipc>,
}

impl IoxWorld {
    /// Build the world node and every service, then wait until every agent's ports are connected
    /// (after cleaning dead nodes): its coordination subscriber and listener, its reply publisher and
    /// notifier, and its knowledge publishers and subscribers. The wait ends with an error when nothing
    /// connects for `timeout`.
    pub fn create(cfg: &IoxConfig) -> Result<IoxWorld, TransportError> {
        IoxWorld::create_with_version(cfg, PROTOCOL_VERSION)
    }

    pub(crate) fn create_with_version(cfg: &IoxConfig, version: u32) -> Result<IoxWorld, TransportError> {
        let icfg = cfg.iceoryx()?;
        let n = cfg.agents;
        let node = create_node(&icfg, WORLD_NODE)?;
        let outbox = Outbox::open(&node, coord_place(cfg, version), no_world_msg())?;
        let events = open_events(&node, COORD_SERVICE, coord_size(n), version)?;
        let coord = CoordOut { outbox, notifier: notifier(&events, COORD_SERVICE)?, events };
        let mut replies = Vec::with_capacity(n);
        for i in 0..n {
            let name = reply_service(i);
            replies.push(Inbox::open(&node, reply_place(&name, cfg, version), 0, no_reply())?);
        }
        let replies_events = open_events(&node, REPLIES_SERVICE, replies_size(n), version)?;
        let world = IoxWorld {
            replies_listener: listener(&replies_events, REPLIES_SERVICE)?,
            knowledge: knowledge::open_counted(&node, cfg.services, n, cfg.knowledge_per_phase, version)?,
            cfg: cfg.clone(),
            coord,
            seq: 0,
            replies,
            replies_events,
            slots: vec![None; n],
            node,
        };
        world.barrier()?;
        Ok(world)
    }

    /// Ports connected so far, and whether every one that must be is connected.
    fn connected(&self) -> (usize, bool) {
        let n = self.cfg.agents;
        let mut have = 0;
        let mut ready = true;
        let mut count = |got: usize, want: usize| {
            have += got.min(want);
            ready &= got == want;
        };
        count(self.coord.outbox.readers(), n);
        count(self.coord.events.dynamic_config().number_of_listeners(), n);
        for inbox in &self.replies {
            count(inbox.writers(), 1);
        }
        count(self.replies_events.dynamic_config().number_of_notifiers(), n);
        for k in &self.knowledge {
            let (publishers, subscribers) = k.connected();
            count(publishers, k.publishers);
            count(subscribers, k.subscribers);
        }
        (have, ready)
    }

    /// Wait until every agent's ports are connected; the timeout bounds the time without progress.
    /// Dead nodes are not cleaned here: a node still being created can look dead for a moment, and
    /// removing it would break a live agent. Stale nodes of a crashed earlier run are removed before
    /// any process of the run starts (`cleanup_namespace`).
    fn barrier(&self) -> Result<(), TransportError> {
        let mut last_progress = Instant::now();
        let mut best = 0;
        loop {
            let (have, ready) = self.connected();
            if ready {
                return Ok(());
            }
            if have > best {
                best = have;
                last_progress = Instant::now();
            }
            if last_progress.elapsed() >= self.cfg.timeout {
                return Err(self.barrier_failure(last_progress.elapsed()));
            }
            std::thread::sleep(BARRIER_POLL);
        }
    }

    /// Name the first agent that is not fully connected: dead, or silent.
    fn barrier_failure(&self, waited: Duration) -> TransportError {
        let Some((states, ids)) = node_states(self.node.config()) else {
            return TransportError::Timeout { who: "an agent".into(), waited_ms: millis(waited) };
        };
        let mut connected: HashMap<String, usize> = HashMap::new();
        let mut note = |id: &UniqueNodeId| {
            if let Some(name) = ids.get(id) {
                *connected.entry(name.clone()).or_default() += 1;
            }
        };
        self.coord.outbox.reader_nodes(&mut note);
        self.coord.events.dynamic_config().list_listeners(|d| {
            note(&d.node_id);
            CallbackProgression::Continue
        });
        for inbox in &self.replies {
            inbox.writer_nodes(&mut note);
        }
        self.replies_events.dynamic_config().list_notifiers(|d| {
            note(&d.node_id);
            CallbackProgression::Continue
        });
        for k in &self.knowledge {
            k.port_nodes(&mut note);
        }
        // Every agent has 2 coordination-in and 2 reply ports, and its knowledge ports.
        let ports = 4 + knowledge::ports_per_agent(self.cfg.services, self.cfg.agents);
        let missing: Vec<usize> =
            (0..self.cfg.agents).filter(|&i| connected.get(&agent_name(i)).copied().unwrap_or(0) < ports).collect();
        // After a whole timeout a node listed dead is no longer one in the middle of its creation.
        if let Some(&dead) = missing.iter().find(|&&i| states.get(&agent_name(i)) == Some(&Liveness::Dead)) {
            return TransportError::PeerDead { who: agent_name(dead) };
        }
        let who = missing.first().map(|&i| agent_name(i)).unwrap_or_else(|| "an agent".into());
        TransportError::Timeout { who, waited_ms: millis(waited) }
    }

    /// Read the replies of the agents that have not answered (with `moved_only`, only the slots
    /// written since their last read); how many came. A slot carrying another round is refused.
    fn collect(&mut self, msgs: &[WorldMsg], moved_only: bool) -> Result<usize, TransportError> {
        let mut got = 0;
        for i in 0..self.cfg.agents {
            if self.slots[i].is_some() || (moved_only && !self.replies[i].moved()) {
                continue;
            }
            let r = match self.replies[i].take(self.seq) {
                Ok(Some(r)) => r,
                Ok(None) => continue,
                Err(seq) => {
                    let why = format!("is {seq} in round {}", self.seq);
                    return Err(TransportError::Rejected {
                        receiver: WORLD_NODE.into(),
                        sender: agent_name(i),
                        kind: "a reply",
                        reason: Rejection { field: "seq".into(), why },
                    });
                }
            };
            accept_reply(&self.cfg.checks(), i, msgs, &mut self.slots, &r)?;
            got += 1;
        }
        Ok(got)
    }

    /// The first dead agent among those that have not answered, if any.
    fn dead_among(&self, missing: impl Iterator<Item = usize>) -> Option<TransportError> {
        let (states, _) = node_states(self.node.config())?;
        let mut missing = missing;
        missing
            .find(|&i| is_dead(&states, &agent_name(i), true))
            .map(|i| TransportError::PeerDead { who: agent_name(i) })
    }

    /// Every agent among `missing` is listed alive (an overloaded or paused process, not a dead one).
    fn all_alive(&self, missing: impl Iterator<Item = usize>) -> bool {
        let Some((states, _)) = node_states(self.node.config()) else { return false };
        let mut missing = missing;
        missing.all(|i| states.get(&agent_name(i)) == Some(&Liveness::Alive))
    }

    fn missing(&self) -> impl Iterator<Item = usize> + '_ {
        self.slots.iter().enumerate().filter(|(_, s)| s.is_none()).map(|(i, _)| i)
    }

    /// Start the next round: every agent's message into its slot. A dead agent never reads it; the
    /// wait for its reply finds it dead.
    fn deliver(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError> {
        self.seq += 1;
        let c = &self.coord;
        for (i, m) in msgs.iter().enumerate() {
            c.outbox.write(i, self.seq, *m);
        }
        if notifies(self.cfg.wait) {
            c.notifier.notify().map_err(|e| mw(format!("notify the agents: {e:?}")))?;
        }
        Ok(())
    }
}

impl WorldLink for IoxWorld {
    fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError> {
        let n = self.cfg.agents;
        if msgs.len() != n {
            return Err(TransportError::Protocol(format!("a round of {} messages for {n} agents", msgs.len())));
        }
        replies.clear();
        self.slots.iter_mut().for_each(|s| *s = None);
        self.deliver(msgs)?;
        let mut got = 0;
        let mut wait = ReplyWait::new(self.cfg.timeout, self.cfg.stall, LIVENESS_EVERY);
        // No agent can have answered a message just written: the first look is at moved slots only.
        let mut moved_only = true;
        loop {
            let new = self.collect(msgs, moved_only)?;
            if new > 0 {
                got += new;
                wait.progress();
            }
            if got == n {
                break;
            }
            if let Some(due) = wait.look() {
                if let Some(dead) = self.dead_among(self.missing()) {
                    return Err(dead);
                }
                if due {
                    wait.overdue(self.missing().next().unwrap_or(0), || self.all_alive(self.missing()))?;
                }
            }
            let slots = &self.slots;
            moved_only =
                pause(self.cfg.wait, &self.replies_listener, wait.since(), &self.replies, |i| slots[i].is_none())?;
        }
        // `got == n` replies, each read from an empty slot's service: every slot is filled.
        replies.extend(self.slots.iter().flatten());
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------------
// An agent.

/// Agent `id`'s coordination end (`AgentLink`).
pub struct IoxLink {
    id: usize,
    wait: WaitMode,
    timeout: Duration,
    stall: Option<Duration>,
    limits: Limits,
    icfg: IceConfig,
    /// This agent's slot of `coord/world`.
    inbox: Inbox<WorldMsg>,
    listener: Listener<Ipc>,
    /// This agent's reply slot.
    outbox: Outbox<AgentMsg>,
    reply_notifier: Notifier<Ipc>,
    /// The round of the last world message; its reply carries it.
    seq: u64,
    _coord_events: Events,
    _replies_events: Events,
    /// The world was seen connected; afterwards, a world that is no longer listed is dead.
    world_seen: bool,
}

/// Agent `id`'s view of the knowledge bus (`KnowledgeBus`).
pub struct IoxBus {
    ports: AgentKnowledge,
}

/// One agent process's transport: both its [`IoxLink`] and its [`IoxBus`], over one node. It implements
/// `AgentLink` and `KnowledgeBus` itself; [`IoxAgent::split`] gives both halves at once to a driver that
/// takes them as two arguments.
pub struct IoxAgent {
    link: IoxLink,
    bus: IoxBus,
    _node: Node<Ipc>,
}

impl IoxAgent {
    /// Build node `agent_<id>` and every port it uses (nothing is waited for: the world's readiness
    /// barrier waits for these ports). Publish knowledge only after the first world message, which the
    /// world sends once every agent's subscribers exist.
    pub fn create(cfg: &IoxConfig, id: usize) -> Result<IoxAgent, TransportError> {
        IoxAgent::create_with_version(cfg, id, PROTOCOL_VERSION)
    }

    pub(crate) fn create_with_version(cfg: &IoxConfig, id: usize, version: u32) -> Result<IoxAgent, TransportError> {
        let icfg = cfg.iceoryx()?;
        let n = cfg.agents;
        if id >= n {
            return Err(mw(format!("agent id {id} is out of range for {n} agents")));
        }
        let node = create_node(&icfg, &agent_name(id))?;
        let coord_events = open_events(&node, COORD_SERVICE, coord_size(n), version)?;
        let replies_events = open_events(&node, REPLIES_SERVICE, replies_size(n), version)?;
        let reply_name = reply_service(id);
        let link = IoxLink {
            id,
            wait: cfg.wait,
            timeout: cfg.timeout,
            stall: cfg.stall,
            limits: cfg.checks(),
            icfg: icfg.clone(),
            inbox: Inbox::open(&node, coord_place(cfg, version), id, no_world_msg())?,
            listener: listener(&coord_events, COORD_SERVICE)?,
            outbox: Outbox::open(&node, reply_place(&reply_name, cfg, version), no_reply())?,
            reply_notifier: notifier(&replies_events, REPLIES_SERVICE)?,
            seq: 0,
            _coord_events: coord_events,
            _replies_events: replies_events,
            world_seen: false,
        };
        let ports = AgentKnowledge::open(&node, &icfg, cfg, id, version)?;
        let bus = IoxBus { ports };
        Ok(IoxAgent { link, bus, _node: node })
    }

    /// Both halves at once, for a driver that takes an `AgentLink` and a `KnowledgeBus` separately.
    pub fn split(&mut self) -> (&mut IoxLink, &mut IoxBus) {
        (&mut self.link, &mut self.bus)
    }
}

impl AgentLink for IoxAgent {
    fn recv(&mut self) -> Result<WorldMsg, TransportError> {
        self.link.recv()
    }
    fn reply(&mut self, msg: &AgentMsg) -> Result<(), TransportError> {
        self.link.reply(msg)
    }
    fn farewell(&mut self) {
        self.link.farewell()
    }
}

impl KnowledgeBus for IoxAgent {
    fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        self.bus.publish(msg)
    }
    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        self.bus.send_to(peer, msg)
    }
    fn drain(&mut self, kind: KnowledgeKind, from: u64, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        self.bus.drain(kind, from, out)
    }
}

impl IoxLink {
    /// The world as the liveness check sees it: dead (or gone after it was seen), or not.
    fn world_dead(&mut self) -> bool {
        if self.inbox.writers() > 0 {
            self.world_seen = true;
        }
        match node_states(&self.icfg) {
            Some((states, _)) => is_dead(&states, WORLD_NODE, self.world_seen),
            None => false,
        }
    }

    fn world_alive(&self) -> bool {
        node_states(&self.icfg).is_some_and(|(states, _)| states.get(WORLD_NODE) == Some(&Liveness::Alive))
    }

    fn world_failure(&mut self, waited: Duration) -> TransportError {
        if self.world_dead() {
            TransportError::PeerDead { who: WORLD_NODE.into() }
        } else {
            TransportError::Timeout { who: WORLD_NODE.into(), waited_ms: millis(waited) }
        }
    }
}

impl AgentLink for IoxLink {
    fn recv(&mut self) -> Result<WorldMsg, TransportError> {
        let start = Instant::now();
        let mut last_check = start;
        let mut warned = start;
        loop {
            match self.inbox.take(self.seq + 1) {
                Ok(Some(msg)) => {
                    self.seq += 1;
                    self.world_seen = true;
                    check_world_msg(&self.limits, self.id, &msg)?;
                    return Ok(msg);
                }
                Ok(None) => {}
                Err(seq) => {
                    return Err(TransportError::Rejected {
                        receiver: agent_name(self.id),
                        sender: WORLD_NODE.into(),
                        kind: "a world message",
                        reason: Rejection { field: "seq".into(), why: format!("is {seq}, expected {}", self.seq + 1) },
                    });
                }
            }
            if crate::signals::stop_requested() {
                return Err(TransportError::Stopped);
            }
            let quiet = start.elapsed();
            // The world names a stalled agent first, so the agents allow it more of both bounds.
            let stall = self.stall.map(|s| s * AGENT_PATIENCE);
            if quiet >= self.timeout * AGENT_PATIENCE || !patient(stall, quiet) {
                if !patient(stall, quiet) || !self.world_alive() {
                    return Err(self.world_failure(quiet));
                }
                if warned.elapsed() >= self.timeout {
                    tracing::warn!("the world is silent for {} ms but alive; still waiting", millis(quiet));
                    warned = Instant::now();
                }
            }
            if last_check.elapsed() >= LIVENESS_EVERY {
                if self.world_dead() {
                    return Err(TransportError::PeerDead { who: WORLD_NODE.into() });
                }
                last_check = Instant::now();
            }
            pause(self.wait, &self.listener, start, std::slice::from_ref(&self.inbox), |_| true)?;
        }
    }

    /// Stay until the world has left (its writer of the coordination slots is gone), it is dead, or the
    /// timeout passed: the world reads the Stop reply after the tank sent it, and a tank that is
    /// still there when the world reads it keeps every port that the world's read involves.
    fn farewell(&mut self) {
        let start = Instant::now();
        let mut last_check = start;
        while self.inbox.writers() > 0 && start.elapsed() < self.timeout {
            if last_check.elapsed() >= LIVENESS_EVERY {
                if self.world_dead() {
                    return;
                }
                last_check = Instant::now();
            }
            std::thread::sleep(FAREWELL_POLL);
        }
    }

    fn reply(&mut self, msg: &AgentMsg) -> Result<(), TransportError> {
        if msg.agent as usize != self.id {
            return Err(TransportError::Protocol(format!(
                "agent_{} replies in the name of agent_{}",
                self.id, msg.agent
            )));
        }
        // A dead world never reads it; the wait for its next message finds it dead.
        self.outbox.write(0, self.seq, *msg);
        if notifies(self.wait) {
            self.reply_notifier.notify().map_err(|e| mw(format!("notify the world: {e:?}")))?;
        }
        Ok(())
    }
}

impl KnowledgeBus for IoxBus {
    fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        self.ports.publish(msg)
    }
    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        self.ports.send_to(peer, msg)
    }
    fn drain(&mut self, kind: KnowledgeKind, from: u64, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        self.ports.drain(kind, from, out)
    }
}
