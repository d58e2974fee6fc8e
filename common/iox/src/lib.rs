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
//! | `knowledge/augmented/agent_<j>` (blackboard) | one slot of `AugmentedExperience` | agent j → every other agent (1 → N − 1) | one slot |
//! | `knowledge/regular/agent_<j>` (blackboard) | one slot of `RegularExperience` | agent j → every other agent (1 → N − 1) | one slot |
//!
//! The other knowledge services are in [`knowledge`]. Coordination and knowledge use blackboard slots,
//! not queues ([`slots`] says why; episodes alone are queued); every slot value carries a round's
//! sequence number.
//!
//! Every service has exact `max_publishers`/`max_subscribers` (event: `max_notifiers`/`max_listeners`,
//! blackboard: `max_readers` and its one writer), `max_nodes` = the nodes that open it + 2, no safe
//! overflow, history 0, and publishers with `RetryUntilDelivered` whose retry gives up after the
//! timeout (a full queue of a dead receiver is an error, never a hang). Nodes are `world` and `agent_<i>`. The event service beside each coordination
//! topic is only notified in the `event` and `hybrid` wait modes; the knowledge services have none:
//! knowledge is read at the phase barrier, never waited on.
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
//! it) and it names the run's own iceoryx2 root directory, `<user folder>/<namespace>/`, inside a
//! folder only this user can write (`$S2ES_RUNTIME_DIR`, `$XDG_RUNTIME_DIR/s2es` or `/tmp/s2es-<euid>`,
//! [`IoxConfig::root_dir`]), so two runs never see each other and [`cleanup_namespace`] removes exactly
//! one run's files.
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
use std::time::{Duration, Instant};

use iceoryx2::config::Config as IceConfig;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use s2es_common::checks::{Limits, Rejection};
use s2es_common::config::WaitMode;
use s2es_common::messages::{AgentMsg, Knowledge, KnowledgeKind, PROTOCOL_VERSION, Senders, WorldMsg};
use s2es_common::names::{Tank, agent_name};
use s2es_transport::{
    AgentLink, Bounds, KnowledgeBus, Slots, TankBackend, TransportError, WorldBackend, WorldLink, check_world_msg,
    millis, next_world_msg, own_reply, wait_ready, world_round,
};

/// The machine's floor under an iceoryx2 round, for `s2es bench`.
pub mod barrier;
mod knowledge;
mod namespace;
mod service;
mod slots;
#[cfg(test)]
mod tests;

pub use knowledge::agent_service;
use knowledge::{AgentKnowledge, CountedService, Round};
pub use namespace::{CleanupReport, IoxConfig, MAX_NAMESPACE_LEN, cleanup_namespace, seal_namespace, services};
use service::{
    Events, Ipc, Liveness, Size, create_node, is_dead, listener, make_room_for, middleware, node_states, notifier,
    open_events,
};
pub use service::{NODE_MARGIN, PROTOCOL_ATTRIBUTE};
use slots::{Inbox, Outbox, SlotSpec};
pub use slots::{Slotted, Stamped};

/// Node name of the world process.
pub const WORLD_NODE: &str = s2es_common::names::WORLD;
/// Agents → world: the prefix of every agent's reply service (`coord/replies/agent_<i>`, 1 → 1), and
/// the one event service (N → 1) of the replies.
pub const REPLIES_SERVICE: &str = "coord/replies";

/// Agent `i`'s own reply service. One service per agent, not one N → 1 service: a receive then looks
/// at one queue, not all N, and the world polls only the agents that have not answered yet.
pub fn reply_service(i: usize) -> String {
    format!("{REPLIES_SERVICE}/{}", Tank(i))
}

/// One timed event wait in the `event` and `hybrid` modes; a lost wake-up costs at most this.
const EVENT_SLICE: Duration = Duration::from_millis(2);
/// How long `hybrid` yield-polls before it falls back to timed event waits.
const HYBRID_SPIN: Duration = Duration::from_micros(50);
/// Polls of the slots between two looks at the clock and the peers' liveness (and, in the world, at
/// every slot it waits on): a look costs clock reads and slot reads, a poll one load per slot.
const POLLS_PER_LOOK: u32 = 64;
/// The same in `hybrid`, which must read the clock to stop polling after [`HYBRID_SPIN`].
const HYBRID_POLLS: u32 = 8;
/// How often a tank waiting for the world to leave looks at the world's liveness.
const FAREWELL_LOOK: Duration = Duration::from_millis(100);
/// Poll period of an agent waiting for the world to leave (shutdown only).
const FAREWELL_POLL: Duration = Duration::from_millis(1);
/// Poll period of the readiness barrier (setup only).
const BARRIER_POLL: Duration = Duration::from_micros(200);

/// World → agents: a blackboard of N slots, agent i's message at key i, with its event service. The
/// world writes every slot of a round and the agents each read their own: no queue, no send per agent.
pub const COORD_SERVICE: &str = "coord/world";

/// The event services beside the slots (buffer unused).
fn coord_size(n: usize) -> Size {
    Size { senders: 1, receivers: n, nodes: n + 1 + NODE_MARGIN, buffer: 0 }
}

fn replies_size(n: usize) -> Size {
    Size { senders: n, receivers: 1, nodes: n + 1 + NODE_MARGIN, buffer: 0 }
}

/// The world's slots: one per agent, each read by its agent.
fn coord_slots(cfg: &IoxConfig, version: u32) -> SlotSpec<'static> {
    SlotSpec {
        name: COORD_SERVICE,
        keys: cfg.agents,
        readers: cfg.agents,
        version,
        config: cfg.config,
        timeout: cfg.timeout,
    }
}

/// Agent i's reply slot, read by the world.
fn reply_slots<'a>(name: &'a str, cfg: &IoxConfig, version: u32) -> SlotSpec<'a> {
    SlotSpec { name, keys: 1, readers: 1, version, config: cfg.config, timeout: cfg.timeout }
}

/// What a slot holds before its first write (its round, 0, marks it empty).
fn no_world_msg() -> WorldMsg {
    WorldMsg::new(s2es_common::messages::Phase::Probe, 0, 0)
}

fn no_reply() -> AgentMsg {
    AgentMsg::reply_to(0, &no_world_msg())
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
fn pause<T: Slotted>(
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
            listener.timed_wait(|_| {}, EVENT_SLICE).map_err(|e| middleware(format!("event wait failed: {e:?}")))?;
            Ok(false)
        }
    }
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
    knowledge: Vec<CountedService>,
    slots: Slots,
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
        // The coordination blackboard and its event, N reply slots and their event, the knowledge.
        make_room_for(2 + n + 1 + knowledge::services(cfg.services, n))?;
        let node = create_node(&icfg, WORLD_NODE)?;
        let outbox = Outbox::open(&node, coord_slots(cfg, version), no_world_msg())?;
        let events = open_events(&node, COORD_SERVICE, coord_size(n), version)?;
        let coord = CoordOut { outbox, notifier: notifier(&events, COORD_SERVICE)?, events };
        let mut replies = Vec::with_capacity(n);
        for i in 0..n {
            let name = reply_service(i);
            replies.push(Inbox::open(&node, reply_slots(&name, cfg, version), 0, no_reply())?);
        }
        let replies_events = open_events(&node, REPLIES_SERVICE, replies_size(n), version)?;
        let mut world = IoxWorld {
            replies_listener: listener(&replies_events, REPLIES_SERVICE)?,
            knowledge: knowledge::open_counted(&node, cfg, version)?,
            cfg: cfg.clone(),
            coord,
            seq: 0,
            replies,
            replies_events,
            slots: Slots::new(n),
            node,
        };
        wait_ready(&mut world)?;
        Ok(world)
    }

    /// Ports connected so far, and whether every one that must be is connected.
    fn port_counts(&self) -> (usize, bool) {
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

    // Dead nodes are not cleaned while the world waits for readiness: a node still being created can
    // look dead for a moment, and removing it would break a live agent. Stale nodes of a crashed
    // earlier run are removed before any process of the run starts (`cleanup_namespace`).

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
        // Every agent has 2 coordination-in and 2 reply ports, and a port on every knowledge service.
        let ports = 4 + knowledge::services(self.cfg.services, self.cfg.agents);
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
    fn read_replies(&mut self, msgs: &[WorldMsg], moved_only: bool) -> Result<usize, TransportError> {
        let mut got = 0;
        for i in 0..self.cfg.agents {
            if !self.slots.open(i) || (moved_only && !self.replies[i].moved()) {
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
            self.slots.accept(&self.cfg.checks(), i, msgs, &r)?;
            got += 1;
        }
        Ok(got)
    }

    /// Start the next round: every agent's message into its slot. A dead agent never reads it; the
    /// wait for its reply finds it dead.
    fn write_round(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError> {
        self.seq += 1;
        let c = &self.coord;
        for (i, m) in msgs.iter().enumerate() {
            c.outbox.write(i, self.seq, *m);
        }
        if notifies(self.cfg.wait) {
            c.notifier.notify().map_err(|e| middleware(format!("notify the agents: {e:?}")))?;
        }
        Ok(())
    }
}

impl WorldBackend for IoxWorld {
    fn agents(&self) -> usize {
        self.cfg.agents
    }
    fn bounds(&self) -> Bounds {
        self.cfg.bounds()
    }
    fn slots(&self) -> &Slots {
        &self.slots
    }
    fn slots_mut(&mut self) -> &mut Slots {
        &mut self.slots
    }
    fn connected(&mut self) -> Result<(usize, bool), TransportError> {
        Ok(self.port_counts())
    }
    fn not_ready(&mut self, waited: Duration) -> TransportError {
        self.barrier_failure(waited)
    }
    fn pause_ready(&mut self) {
        std::thread::sleep(BARRIER_POLL);
    }
    fn deliver(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError> {
        self.write_round(msgs)
    }
    fn collect(&mut self, msgs: &[WorldMsg], moved_only: bool) -> Result<usize, TransportError> {
        self.read_replies(msgs, moved_only)
    }
    fn first_dead(&mut self, missing: &[usize]) -> Option<usize> {
        let (states, _) = node_states(self.node.config())?;
        missing.iter().copied().find(|&i| is_dead(&states, &agent_name(i), true))
    }
    fn all_alive(&mut self, missing: &[usize]) -> bool {
        let Some((states, _)) = node_states(self.node.config()) else { return false };
        missing.iter().all(|&i| states.get(&agent_name(i)) == Some(&Liveness::Alive))
    }
    fn pause(&mut self, quiet_since: Instant) -> Result<bool, TransportError> {
        let slots = &self.slots;
        pause(self.cfg.wait, &self.replies_listener, quiet_since, &self.replies, |i| slots.open(i))
    }
}

impl WorldLink for IoxWorld {
    fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError> {
        world_round(self, msgs, replies)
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
    /// The round of the last world message; its reply carries it, and so does the knowledge this
    /// agent writes while handling it (shared with its bus).
    seq: Round,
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
            return Err(middleware(format!("agent id {id} is out of range for {n} agents")));
        }
        // The coordination blackboard and its event, its reply slot and the replies' event, the knowledge.
        make_room_for(4 + knowledge::services(cfg.services, n))?;
        let node = create_node(&icfg, &agent_name(id))?;
        let coord_events = open_events(&node, COORD_SERVICE, coord_size(n), version)?;
        let replies_events = open_events(&node, REPLIES_SERVICE, replies_size(n), version)?;
        let reply_name = reply_service(id);
        let round = Round::default();
        let link = IoxLink {
            id,
            wait: cfg.wait,
            timeout: cfg.timeout,
            stall: cfg.stall,
            limits: cfg.checks(),
            icfg: icfg.clone(),
            inbox: Inbox::open(&node, coord_slots(cfg, version), id, no_world_msg())?,
            listener: listener(&coord_events, COORD_SERVICE)?,
            outbox: Outbox::open(&node, reply_slots(&reply_name, cfg, version), no_reply())?,
            reply_notifier: notifier(&replies_events, REPLIES_SERVICE)?,
            seq: round.clone(),
            _coord_events: coord_events,
            _replies_events: replies_events,
            world_seen: false,
        };
        let ports = AgentKnowledge::open(&node, &icfg, cfg, id, version, &round)?;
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
    fn drain(&mut self, kind: KnowledgeKind, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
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
}

impl TankBackend for IoxLink {
    fn bounds(&self) -> Bounds {
        Bounds { timeout: self.timeout, stall: self.stall }
    }
    fn poll(&mut self) -> Result<Option<WorldMsg>, TransportError> {
        let next = self.seq.get() + 1;
        match self.inbox.take(next) {
            Ok(Some(msg)) => {
                self.seq.set(next);
                self.world_seen = true;
                check_world_msg(&self.limits, self.id, &msg)?;
                Ok(Some(msg))
            }
            Ok(None) => Ok(None),
            Err(seq) => Err(TransportError::Rejected {
                receiver: agent_name(self.id),
                sender: WORLD_NODE.into(),
                kind: "a world message",
                reason: Rejection { field: "seq".into(), why: format!("is {seq}, expected {next}") },
            }),
        }
    }
    fn look_at_world(&mut self) -> Result<(), TransportError> {
        match self.world_dead() {
            true => Err(TransportError::PeerDead { who: WORLD_NODE.into() }),
            false => Ok(()),
        }
    }
    fn world_alive(&mut self) -> bool {
        node_states(&self.icfg).is_some_and(|(states, _)| states.get(WORLD_NODE) == Some(&Liveness::Alive))
    }
    fn world_failure(&mut self, waited: Duration) -> TransportError {
        if self.world_dead() {
            TransportError::PeerDead { who: WORLD_NODE.into() }
        } else {
            TransportError::Timeout { who: WORLD_NODE.into(), waited_ms: millis(waited) }
        }
    }
    fn pause(&mut self, quiet_since: Instant) -> Result<Option<WorldMsg>, TransportError> {
        pause(self.wait, &self.listener, quiet_since, std::slice::from_ref(&self.inbox), |_| true)?;
        Ok(None)
    }
}

impl AgentLink for IoxLink {
    fn recv(&mut self) -> Result<WorldMsg, TransportError> {
        next_world_msg(self)
    }

    /// Stay until the world has left (its writer of the coordination slots is gone), it is dead, or the
    /// timeout passed: the world reads the Stop reply after the tank sent it, and a tank that is
    /// still there when the world reads it keeps every port that the world's read involves.
    fn farewell(&mut self) {
        let start = Instant::now();
        let mut last_check = start;
        while self.inbox.writers() > 0 && start.elapsed() < self.timeout {
            if last_check.elapsed() >= FAREWELL_LOOK {
                if self.world_dead() {
                    return;
                }
                last_check = Instant::now();
            }
            std::thread::sleep(FAREWELL_POLL);
        }
    }

    fn reply(&mut self, msg: &AgentMsg) -> Result<(), TransportError> {
        own_reply(self.id, msg)?;
        // A dead world never reads it; the wait for its next message finds it dead.
        self.outbox.write(0, self.seq.get(), *msg);
        if notifies(self.wait) {
            self.reply_notifier.notify().map_err(|e| middleware(format!("notify the world: {e:?}")))?;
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
    fn drain(&mut self, kind: KnowledgeKind, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        self.ports.drain(kind, from, out)
    }
}
