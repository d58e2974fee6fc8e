//! The knowledge-transfer services of a run (agent → agents, never through the world): which of them
//! a run opens, an agent's ports on them, and the port counts the world's readiness barrier waits for.
//!
//! Every kind is a row of [`KINDS`] (label, service, route, bytes per packet); [`open_ports`] and
//! [`open_counted`] bind each row to its iceoryx2 payload type, so the rest of this file treats all
//! kinds alike.
//!
//! | service | payload | writer → readers |
//! |---|---|---|
//! | `knowledge/augmented/agent_<j>`, `knowledge/regular/agent_<j>` (blackboard, one slot) | one experience | agent j → every other agent |
//! | `knowledge/inquiry/agent_<j>` (blackboard, one slot) | eTL inquiry | agent j → every other agent |
//! | `knowledge/answers/agent_<j>` (blackboard, a slot per asker) | eTL answer | agent j → the asker i, in slot i |
//! | `knowledge/episodes/agent_<j>` (publish-subscribe) | slice of ≤ max_steps regular experiences | agent j → every other agent (once an episode) |

use std::cell::Cell;
use std::rc::Rc;

use crate::namespace::IoxConfig;
use crate::service::{
    Ipc, Pub, PubSub, Size, Sub, is_dead, knowledge_size, middleware, node_states, open_failure, retry_for,
    service_name, version_verifier,
};
use crate::slots::{Inbox, Outbox, SlotSpec, Slotted, Stamped, Watch};
use iceoryx2::config::Config as IceConfig;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::prelude::*;
use s2es_common::checks::{Limits, Rejection};
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::{
    Answer, AugmentedExperience, Inquiry, KINDS, Knowledge, KnowledgeKind, RegularExperience, Route, Senders,
};
use s2es_common::names::{Tank, agent_name};
use s2es_transport::TransportError;

/// Agent `j`'s own service of a kind, which agent j alone writes.
pub fn agent_service(kind: KnowledgeKind, j: usize) -> String {
    format!("{}/{}", kind.spec().service, Tank(j))
}

/// The round of the world message an agent is handling (its link's sequence number), which its
/// knowledge slots are stamped with.
pub(crate) type Round = Rc<Cell<u64>>;

/// One kind's ports of one agent, whatever the payload type.
trait KindPorts {
    /// Send `k` (of this kind) to its receivers (`to`: the asker, for answers); the number of peers
    /// reached (0 on a failed send).
    fn publish(&self, k: &Knowledge, to: usize) -> usize;
    /// The messages of the peers `from` names, at most one from each; never blocks.
    fn drain(&self, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError>;
}

/// A sized payload of one kind.
trait Payload: Slotted + Default {
    fn wrap(self) -> Knowledge;
    fn unwrap(k: &Knowledge) -> Option<Self>;
}

macro_rules! payload {
    ($t:ty, $variant:ident) => {
        impl Payload for $t {
            fn wrap(self) -> Knowledge {
                Knowledge::$variant(self)
            }
            fn unwrap(k: &Knowledge) -> Option<Self> {
                if let Knowledge::$variant(m) = k { Some(*m) } else { None }
            }
        }
    };
}
payload!(AugmentedExperience, Augmented);
payload!(RegularExperience, Regular);
payload!(Inquiry, Inquiry);
payload!(Answer, Answer);

/// Every sized kind on blackboard slots: agent j writes its own service `<service>/agent_<j>` (one slot
/// for a broadcast, slot i for its answer to asker i), and a peer copies the slot meant for it only
/// when the world announced j as a sender. One write per message and one copy per message read,
/// where a queue per receiver cost a send into N − 1 queues and a receive per queue
/// (docs/architecture.md, "Knowledge on slots", has the measurements); nothing a peer did not
/// announce is touched.
///
/// A value carries the round its sender wrote it in (the sequence number of the world message it was
/// handling). A receiver handling round r takes from each announced sender the value of round r − 1
/// and refuses any other, naming the sender: an older round is a message announced but not written, a
/// newer one a message overwritten before this receiver read it. Lockstep makes both impossible for
/// a sender that keeps the protocol: it writes again only after every receiver answered the round in
/// which it read.
struct SlotPorts<T: Payload> {
    id: usize,
    kind: KnowledgeKind,
    /// A slot per asker (answers), or the one slot every peer reads.
    per_asker: bool,
    outbox: Outbox<T>,
    /// (sender id, the slot of its service this agent reads), in id order.
    peers: Vec<(usize, Inbox<T>)>,
    /// Readers a write must find connected: every other agent.
    receivers: usize,
    round: Round,
}

/// Agent j's slots of a kind: one per asker for answers, one otherwise; read by every other agent.
fn slot_spec<'a>(kind: KnowledgeKind, name: &'a str, cfg: &IoxConfig, version: u32) -> SlotSpec<'a> {
    let keys = if kind.spec().route == Route::ToAsker { cfg.agents } else { 1 };
    let readers = cfg.agents.saturating_sub(1).max(1);
    SlotSpec { name, keys, readers, version, config: cfg.config, timeout: cfg.timeout }
}

impl<T: Payload> SlotPorts<T> {
    fn open(
        node: &Node<Ipc>,
        kind: KnowledgeKind,
        cfg: &IoxConfig,
        id: usize,
        version: u32,
        round: &Round,
    ) -> Result<Self, TransportError> {
        let per_asker = kind.spec().route == Route::ToAsker;
        let (mut outbox, mut peers) = (None, Vec::new());
        for j in 0..cfg.agents {
            let name = agent_service(kind, j);
            let place = slot_spec(kind, &name, cfg, version);
            if j == id {
                outbox = Some(Outbox::open(node, place, T::default())?);
            } else {
                peers.push((j, Inbox::open(node, place, if per_asker { id } else { 0 }, T::default())?));
            }
        }
        let outbox = outbox.ok_or_else(|| middleware(format!("agent id {id} is out of range")))?;
        let receivers = cfg.agents - 1;
        Ok(SlotPorts { id, kind, per_asker, outbox, peers, receivers, round: round.clone() })
    }

    /// Sender j's value, if it is the message of the round before this one.
    fn take(&self, j: usize, slot: &Inbox<T>) -> Result<Option<Knowledge>, TransportError> {
        let Stamped { seq, msg } = slot.read();
        let expected = self.round.get().saturating_sub(1);
        let why = match seq {
            // Round 0 is the empty slot's: no message is of it.
            s if s == expected && s > 0 => return Ok(Some(msg.wrap())),
            0 => format!("is 0, expected {expected}: announced, but it has written no message yet"),
            s if s < expected => format!("is {s}, expected {expected}: announced, but its slot holds an older message"),
            s => format!(
                "is {s}, expected {expected}: its message of round {expected} was overwritten before {} read it",
                Tank(self.id)
            ),
        };
        Err(TransportError::Rejected {
            receiver: agent_name(self.id),
            sender: agent_name(j),
            kind: self.kind.label(),
            reason: Rejection { field: "seq".into(), why },
        })
    }
}

impl<T: Payload> KindPorts for SlotPorts<T> {
    fn publish(&self, k: &Knowledge, to: usize) -> usize {
        let key = if self.per_asker { to } else { 0 };
        let written = T::unwrap(k).is_some_and(|m| self.outbox.write(key, self.round.get(), m));
        match (written, self.outbox.readers()) {
            (false, _) => 0,
            (true, r) if self.per_asker => usize::from(r == self.receivers),
            (true, r) => r,
        }
    }
    fn drain(&self, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        drain_own(self.id, &self.peers, from, |j, slot| self.take(j, slot), out)
    }
}

/// At most one message from each peer `from` names, read by `receive` on that peer's own service: one that names another sender is refused, naming the peer whose service it came on.
fn drain_own<S>(
    id: usize,
    peers: &[(usize, S)],
    from: &Senders,
    receive: impl Fn(usize, &S) -> Result<Option<Knowledge>, TransportError>,
    out: &mut Vec<Knowledge>,
) -> Result<(), TransportError> {
    for (j, port) in peers.iter().filter(|(j, _)| from.contains(*j)) {
        let Some(k) = receive(*j, port)? else { continue };
        if k.sender() != *j {
            return Err(TransportError::not_its_owner(agent_name(id), *j, k.kind().label(), "sender", k.sender()));
        }
        out.push(k);
    }
    Ok(())
}

/// Agent j's episode service, of one slice sample per shared episode.
fn open_episodes(
    node: &Node<Ipc>,
    name: &str,
    size: Size,
    version: u32,
) -> Result<PubSub<[RegularExperience]>, TransportError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[RegularExperience]>()
        .max_publishers(size.senders)
        .max_subscribers(size.receivers)
        .max_nodes(size.nodes)
        .subscriber_max_buffer_size(size.buffer)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        // Never overwrite a queued sample: a full queue makes the sender retry (then fail), not lose.
        .enable_safe_overflow(false)
        .open_or_create_with_attributes(&version_verifier(version)?)
        .map_err(|e| open_failure(node, name, version, "[RegularExperience]", e))
}

/// Episodes on publish-subscribe, as slices: this agent publishes on its own service and reads each
/// peer's, so an episode comes from the agent whose service it is on. Not on slots: a blackboard value
/// has one type of one size, and an episode's length is the run's `max_steps` at most; it travels once
/// an episode, not once a step, so its queue costs little.
struct EpisodePorts {
    id: usize,
    publisher: Pub<[RegularExperience]>,
    /// (sender id, subscriber on its service), in id order.
    peers: Vec<(usize, Sub<[RegularExperience]>)>,
    _services: Vec<PubSub<[RegularExperience]>>,
}

impl EpisodePorts {
    fn open(node: &Node<Ipc>, cfg: &IoxConfig, id: usize, version: u32) -> Result<Self, TransportError> {
        let size = per_sender_size(cfg.agents, cfg.knowledge_per_phase);
        let (mut publisher, mut peers, mut services) = (None, Vec::new(), Vec::new());
        for j in 0..cfg.agents {
            let name = agent_service(KnowledgeKind::Episode, j);
            let service = open_episodes(node, &name, size, version)?;
            if j == id {
                let p = service
                    .publisher_builder()
                    .initial_max_slice_len(cfg.services.max_episode_len.max(1))
                    .max_loaned_samples(1)
                    .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                    .set_backpressure_handler(retry_for(cfg.timeout))
                    .create()
                    .map_err(|e| middleware(format!("cannot create a publisher on {name}: {e:?}")))?;
                publisher = Some(p);
            } else {
                let sub = service
                    .subscriber_builder()
                    .buffer_size(size.buffer)
                    .create()
                    .map_err(|e| middleware(format!("cannot create a subscriber on {name}: {e:?}")))?;
                peers.push((j, sub));
            }
            services.push(service);
        }
        let publisher = publisher.ok_or_else(|| middleware(format!("agent id {id} is out of range")))?;
        Ok(EpisodePorts { id, publisher, peers, _services: services })
    }
}

impl KindPorts for EpisodePorts {
    fn publish(&self, k: &Knowledge, _: usize) -> usize {
        let Knowledge::Episode(e) = k else { return 0 };
        let reached = self.publisher.loan_slice_uninit(e.len()).ok().and_then(|s| s.write_from_slice(e).send().ok());
        reached.unwrap_or(0)
    }
    /// One episode per announced peer at most, as [`SlotPorts::drain`] takes experiences: a second
    /// one, or one the world did not announce, waits in its queue and is refused at the next drain
    /// that reads it, as a message of another episode.
    fn drain(&self, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        let receive = |j: usize, sub: &Sub<[RegularExperience]>| {
            sub.receive()
                .map(|s| s.map(|s| Knowledge::Episode(s.to_vec())))
                .map_err(|e| middleware(format!("receive on {}: {e:?}", agent_service(KnowledgeKind::Episode, j))))
        };
        drain_own(self.id, &self.peers, from, receive, out)
    }
}

/// A kind's ports, bound to its payload type: the one place that names the types.
fn open_ports(
    kind: KnowledgeKind,
    node: &Node<Ipc>,
    cfg: &IoxConfig,
    id: usize,
    version: u32,
    round: &Round,
) -> Result<Box<dyn KindPorts>, TransportError> {
    Ok(match kind {
        KnowledgeKind::Augmented => {
            Box::new(SlotPorts::<AugmentedExperience>::open(node, kind, cfg, id, version, round)?)
        }
        KnowledgeKind::Regular => Box::new(SlotPorts::<RegularExperience>::open(node, kind, cfg, id, version, round)?),
        KnowledgeKind::Inquiry => Box::new(SlotPorts::<Inquiry>::open(node, kind, cfg, id, version, round)?),
        KnowledgeKind::Answer => Box::new(SlotPorts::<Answer>::open(node, kind, cfg, id, version, round)?),
        KnowledgeKind::Episode => Box::new(EpisodePorts::open(node, cfg, id, version)?),
    })
}

/// One agent's knowledge ports.
pub(super) struct AgentKnowledge {
    id: usize,
    agents: usize,
    limits: Limits,
    icfg: IceConfig,
    /// `ports[kind as usize]`, for the kinds the run uses.
    ports: Vec<Option<Box<dyn KindPorts>>>,
}

impl AgentKnowledge {
    pub(super) fn open(
        node: &Node<Ipc>,
        icfg: &IceConfig,
        cfg: &IoxConfig,
        id: usize,
        version: u32,
        round: &Round,
    ) -> Result<AgentKnowledge, TransportError> {
        let mut ports: Vec<Option<Box<dyn KindPorts>>> = (0..KINDS.len()).map(|_| None).collect();
        for kind in cfg.services.kinds() {
            ports[kind as usize] = Some(open_ports(kind, node, cfg, id, version, round)?);
        }
        Ok(AgentKnowledge { id, agents: cfg.agents, limits: cfg.checks(), icfg: icfg.clone(), ports })
    }

    fn ports(&self, kind: KnowledgeKind) -> Result<&dyn KindPorts, TransportError> {
        self.ports.get(kind as usize).and_then(|p| p.as_deref()).ok_or_else(|| {
            TransportError::Protocol(format!("{}: this run has no {} service", agent_name(self.id), kind.label()))
        })
    }

    fn undelivered(&self, what: &str, reached: usize, expected: usize) -> TransportError {
        if let Some((states, _)) = node_states(&self.icfg)
            && let Some(dead) =
                (0..self.agents).filter(|&j| j != self.id).find(|&j| is_dead(&states, &agent_name(j), true))
        {
            return TransportError::PeerDead { who: agent_name(dead) };
        }
        TransportError::Undelivered { what: format!("{}'s {what}", agent_name(self.id)), reached, expected }
    }

    /// Publish to every peer. Whom a message names as its sender is for its receivers to check.
    pub(super) fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        let spec = msg.kind().spec();
        if spec.route != Route::Broadcast {
            return Err(TransportError::Protocol(format!("{} goes to one peer only (send_to)", spec.label)));
        }
        let reached = self.ports(spec.kind)?.publish(msg, 0);
        if reached != self.agents - 1 {
            return Err(self.undelivered(spec.label, reached, self.agents - 1));
        }
        Ok(reached)
    }

    /// Send to the one peer that asked.
    pub(super) fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        let spec = msg.kind().spec();
        let asker = match msg {
            Knowledge::Answer(a) => a.asker as usize,
            _ => usize::MAX,
        };
        if spec.route != Route::ToAsker || asker != peer || peer == self.id {
            return Err(TransportError::Protocol(format!(
                "{} cannot send {} to {}",
                Tank(self.id),
                spec.label,
                Tank(peer)
            )));
        }
        let reached = self.ports(spec.kind)?.publish(msg, peer);
        if reached != 1 {
            return Err(self.undelivered(&format!("{} to {}", spec.label, Tank(peer)), reached, 1));
        }
        Ok(())
    }

    /// The messages of one kind that `from` announces, at most one per announced peer, each checked;
    /// never blocks.
    pub(super) fn drain(
        &mut self,
        kind: KnowledgeKind,
        from: &Senders,
        out: &mut Vec<Knowledge>,
    ) -> Result<(), TransportError> {
        let before = out.len();
        self.ports(kind)?.drain(from, out)?;
        s2es_transport::check_drained(&self.limits, self.id, &out[before..])
    }
}

/// Agent j's episode service: agent j publishes, every other agent subscribes (at least one
/// subscriber slot, so a run of one agent can open it).
fn per_sender_size(agents: usize, per_phase: usize) -> Size {
    Size { senders: 1, receivers: agents.saturating_sub(1).max(1), ..knowledge_size(agents, per_phase) }
}

/// A knowledge service as the world holds it: only to count its ports.
trait PortCount {
    /// (writers or publishers, readers or subscribers) connected now.
    fn connected(&self) -> (usize, usize);
    /// The node of every connected port.
    fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId));
}

impl PortCount for PubSub<[RegularExperience]> {
    fn connected(&self) -> (usize, usize) {
        (self.dynamic_config().number_of_publishers(), self.dynamic_config().number_of_subscribers())
    }
    fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId)) {
        self.dynamic_config().list_publishers(|d| {
            note(&d.node_id);
            CallbackProgression::Continue
        });
        self.dynamic_config().list_subscribers(|d| {
            note(&d.node_id);
            CallbackProgression::Continue
        });
    }
}

impl PortCount for Watch {
    fn connected(&self) -> (usize, usize) {
        Watch::connected(self)
    }
    fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId)) {
        Watch::port_nodes(self, note)
    }
}

/// A knowledge service of the run and the ports it must have once every agent is connected.
pub(super) struct CountedService {
    service: Box<dyn PortCount>,
    pub publishers: usize,
    pub subscribers: usize,
}

impl CountedService {
    pub fn connected(&self) -> (usize, usize) {
        self.service.connected()
    }

    pub fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId)) {
        self.service.port_nodes(note)
    }
}

/// The world's handles on the run's knowledge services, with the ports every one must have: agent j's
/// writer or publisher, and every other agent's reader or subscriber.
pub(super) fn open_counted(
    node: &Node<Ipc>,
    cfg: &IoxConfig,
    version: u32,
) -> Result<Vec<CountedService>, TransportError> {
    let agents = cfg.agents;
    let mut all = Vec::new();
    for kind in cfg.services.kinds() {
        for name in (0..agents).map(|j| agent_service(kind, j)) {
            let place = slot_spec(kind, &name, cfg, version);
            let service: Box<dyn PortCount> = match kind {
                KnowledgeKind::Augmented => Box::new(Watch::open(node, place, AugmentedExperience::default())?),
                KnowledgeKind::Regular => Box::new(Watch::open(node, place, RegularExperience::default())?),
                KnowledgeKind::Inquiry => Box::new(Watch::open(node, place, Inquiry::default())?),
                KnowledgeKind::Answer => Box::new(Watch::open(node, place, Answer::default())?),
                KnowledgeKind::Episode => {
                    Box::new(open_episodes(node, &name, per_sender_size(agents, cfg.knowledge_per_phase), version)?)
                }
            };
            all.push(CountedService { service, publishers: 1, subscribers: agents - 1 });
        }
    }
    Ok(all)
}

/// The knowledge services of a run with these kinds, N a kind; every process opens all of them, and a
/// tank holds one port on each.
pub(super) fn services(s: KnowledgeServices, agents: usize) -> usize {
    s.kinds().count() * agents
}
