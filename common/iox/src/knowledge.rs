//! The knowledge-transfer services of a run (agent → agents, never through the world): which of them
//! a run opens, an agent's ports on them, and the port counts the world's readiness barrier waits for.
//!
//! Every kind is a row of [`KINDS`] (label, service, route, bytes per packet); [`open_ports`] and
//! [`open_counted`] bind each row to its iceoryx2 payload type, so the rest of this file treats all
//! kinds alike.
//!
//! | service | payload | senders → receivers |
//! |---|---|---|
//! | `knowledge/augmented/agent_<j>`, `knowledge/regular/agent_<j>` | one experience | agent j → every other agent |
//! | `knowledge/inquiry/agent_<j>` | eTL inquiry | agent j → every other agent |
//! | `knowledge/answers/agent_<i>` | eTL answer | every other agent → agent i only |
//! | `knowledge/episodes/agent_<j>` | slice of ≤ max_steps regular experiences | agent j → every other agent (once an episode) |

use crate::namespace::IoxConfig;
use crate::service::{
    Ipc, Pub, PubSub, Size, Sub, is_dead, knowledge_size, middleware, node_states, open_failure, open_pubsub,
    open_pubsub_of, publisher, retry_for, service_name, subscriber, version_verifier,
};
use iceoryx2::config::Config as IceConfig;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::prelude::*;
use s2es_common::checks::Limits;
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::{
    Answer, AugmentedExperience, Inquiry, KINDS, Knowledge, KnowledgeKind, RegularExperience, Route, Senders,
};
use s2es_common::names::{Tank, agent_name};
use s2es_transport::TransportError;
use std::fmt::Debug;

/// Agent `i`'s own service of a kind: agent i alone publishes (experiences, inquiries) or alone
/// subscribes (answers).
pub fn agent_service(kind: KnowledgeKind, i: usize) -> String {
    format!("{}/{}", kind.spec().service, Tank(i))
}

/// How a kind's services are laid out: one service per agent either way, so that a message is on its
/// sender's own service (broadcasts) or its receiver's (answers).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// `Route::Broadcast`, one service per sender (1 → N − 1).
    PerSender,
    /// `Route::ToAsker`, one service per receiver (N − 1 → 1).
    PerReceiver,
}

fn layout(kind: KnowledgeKind) -> Layout {
    match kind.spec().route {
        Route::ToAsker => Layout::PerReceiver,
        Route::Broadcast => Layout::PerSender,
    }
}

/// One kind's ports of one agent, whatever the payload type.
trait KindPorts {
    /// Send `k` (of this kind) to its receivers; the number of peers reached (0 on a failed send).
    fn publish(&self, k: &Knowledge, to: usize) -> usize;
    /// The queued messages of peers (of those `from` names, where the layout has a queue per sender);
    /// never blocks.
    fn drain(&self, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError>;
}

/// A sized payload of one kind.
trait Payload: Debug + ZeroCopySend + Copy + 'static {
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

/// `Route::Broadcast` on one service per sender (`<service>/agent_<j>`: agent j publishes, every
/// other agent subscribes). A receive then looks at one connection, not N (on one shared N × N service
/// every receive scans all N publishers' queues: 2.2× the cost of a drain at N = 30, `cargo bench -p
/// s2es-iox --bench iox_ops`), no agent receives its own publications, and the drain reads its peers in id order.
struct Broadcast<T: Payload> {
    id: usize,
    kind: KnowledgeKind,
    publisher: Pub<T>,
    /// (sender id, subscriber on its service), in id order.
    peers: Vec<(usize, Sub<T>)>,
    _services: Vec<PubSub<T>>,
}

impl<T: Payload> Broadcast<T> {
    fn open(
        node: &Node<Ipc>,
        kind: KnowledgeKind,
        cfg: &IoxConfig,
        id: usize,
        version: u32,
    ) -> Result<Self, TransportError> {
        let size = per_sender_size(cfg.agents, cfg.knowledge_per_phase);
        let (mut publisher, mut peers, mut services) = (None, Vec::new(), Vec::new());
        for j in 0..cfg.agents {
            let name = agent_service(kind, j);
            let service = open_pubsub::<T>(node, &name, size, version)?;
            if j == id {
                publisher = Some(self::publisher(&service, &name, cfg.timeout)?);
            } else {
                peers.push((j, subscriber(&service, &name, size.buffer)?));
            }
            services.push(service);
        }
        let publisher = publisher.ok_or_else(|| middleware(format!("agent id {id} is out of range")))?;
        Ok(Broadcast { id, kind, publisher, peers, _services: services })
    }
}

impl<T: Payload> KindPorts for Broadcast<T> {
    fn publish(&self, k: &Knowledge, _: usize) -> usize {
        T::unwrap(k).and_then(|m| self.publisher.send_copy(m).ok()).unwrap_or(0)
    }
    /// One message per announced peer at most: a peer sends one per phase, so a second one, or one
    /// the world did not announce, waits in its queue and is refused at the next drain that reads it
    /// as a message of another step. Unannounced peers cost nothing (late in learning, most of them).
    fn drain(&self, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        let receive = |sub: &Sub<T>| sub.receive().map(|s| s.map(|s| s.wrap())).map_err(|e| format!("{e:?}"));
        drain_own(self.id, self.kind, &self.peers, from, receive, out)
    }
}

/// At most one message from each peer `from` names, read by `receive` on that peer's own service of
/// `kind`: one that names another sender is refused, naming the peer whose service it came on.
fn drain_own<S>(
    id: usize,
    kind: KnowledgeKind,
    peers: &[(usize, S)],
    from: &Senders,
    receive: impl Fn(&S) -> Result<Option<Knowledge>, String>,
    out: &mut Vec<Knowledge>,
) -> Result<(), TransportError> {
    for (j, sub) in peers.iter().filter(|(j, _)| from.contains(*j)) {
        let received = receive(sub).map_err(|e| middleware(format!("receive on {}: {e}", agent_service(kind, *j))))?;
        let Some(k) = received else { continue };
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
    open_pubsub_of!([RegularExperience], node, name, size, version)
}

/// Episodes as experiences go (`Broadcast`), on slices: this agent publishes on its own service and
/// reads each peer's, so an episode comes from the agent whose service it is on.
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
    /// One episode per announced peer at most, as [`Broadcast::drain`] takes experiences.
    fn drain(&self, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        let receive = |sub: &Sub<[RegularExperience]>| {
            sub.receive().map(|s| s.map(|s| Knowledge::Episode(s.to_vec()))).map_err(|e| format!("{e:?}"))
        };
        drain_own(self.id, KnowledgeKind::Episode, &self.peers, from, receive, out)
    }
}

/// `Route::ToAsker`: this agent's own service in, a publisher on every other agent's service out.
struct ToAsker<T: Payload> {
    name: String,
    incoming: (Sub<T>, PubSub<T>),
    /// None at this agent's own index.
    outgoing: Vec<Option<(Pub<T>, PubSub<T>)>>,
}

impl<T: Payload> ToAsker<T> {
    fn open(node: &Node<Ipc>, cfg: &IoxConfig, id: usize, version: u32) -> Result<Self, TransportError> {
        let size = to_asker_size(cfg.agents, cfg.knowledge_per_phase);
        let mut incoming = None;
        let mut outgoing = Vec::with_capacity(cfg.agents);
        for j in 0..cfg.agents {
            let name = agent_service(KnowledgeKind::Answer, j);
            let service = open_pubsub::<T>(node, &name, size, version)?;
            if j == id {
                incoming = Some((subscriber(&service, &name, cfg.knowledge_per_phase)?, service));
                outgoing.push(None);
            } else {
                outgoing.push(Some((publisher(&service, &name, cfg.timeout)?, service)));
            }
        }
        let incoming = incoming.ok_or_else(|| middleware(format!("agent id {id} is out of range")))?;
        Ok(ToAsker { name: agent_service(KnowledgeKind::Answer, id), incoming, outgoing })
    }
}

impl<T: Payload> KindPorts for ToAsker<T> {
    fn publish(&self, k: &Knowledge, to: usize) -> usize {
        match (T::unwrap(k), self.outgoing.get(to)) {
            (Some(m), Some(Some((p, _)))) => p.send_copy(m).unwrap_or(0),
            _ => 0,
        }
    }
    fn drain(&self, _: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        while let Some(s) =
            self.incoming.0.receive().map_err(|e| middleware(format!("receive on {}: {e:?}", self.name)))?
        {
            out.push(s.wrap());
        }
        Ok(())
    }
}

/// A kind's ports, bound to its payload type: the one place that names the types.
fn open_ports(
    kind: KnowledgeKind,
    node: &Node<Ipc>,
    cfg: &IoxConfig,
    id: usize,
    version: u32,
) -> Result<Box<dyn KindPorts>, TransportError> {
    Ok(match kind {
        KnowledgeKind::Augmented => Box::new(Broadcast::<AugmentedExperience>::open(node, kind, cfg, id, version)?),
        KnowledgeKind::Regular => Box::new(Broadcast::<RegularExperience>::open(node, kind, cfg, id, version)?),
        KnowledgeKind::Inquiry => Box::new(Broadcast::<Inquiry>::open(node, kind, cfg, id, version)?),
        KnowledgeKind::Answer => Box::new(ToAsker::<Answer>::open(node, cfg, id, version)?),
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
    ) -> Result<AgentKnowledge, TransportError> {
        let mut ports: Vec<Option<Box<dyn KindPorts>>> = (0..KINDS.len()).map(|_| None).collect();
        for kind in cfg.services.kinds() {
            ports[kind as usize] = Some(open_ports(kind, node, cfg, id, version)?);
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

    /// The queued messages of one kind that `from` announces (broadcasts: at most one per announced
    /// peer; answers: all of them), each checked; never blocks.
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

/// Agent i's answer service: every other agent publishes, agent i subscribes.
fn to_asker_size(agents: usize, per_phase: usize) -> Size {
    Size { receivers: 1, ..knowledge_size(agents, per_phase) }
}

/// Agent j's broadcast service: agent j publishes, every other agent subscribes (at least one
/// subscriber slot, so a run of one agent can open it).
fn per_sender_size(agents: usize, per_phase: usize) -> Size {
    Size { senders: 1, receivers: agents.saturating_sub(1).max(1), ..knowledge_size(agents, per_phase) }
}

/// A knowledge service as the world holds it: only to count its ports.
trait PortCount {
    /// (publishers, subscribers) connected now.
    fn connected(&self) -> (usize, usize);
    /// The node of every connected port.
    fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId));
}

impl<T: Debug + IceoryxSend + ?Sized + 'static> PortCount for PubSub<T> {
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

/// The world's handles on the run's knowledge services, with the ports every one must have.
pub(super) fn open_counted(
    node: &Node<Ipc>,
    s: KnowledgeServices,
    agents: usize,
    per_phase: usize,
    version: u32,
) -> Result<Vec<CountedService>, TransportError> {
    let mut all = Vec::new();
    for kind in s.kinds() {
        let (size, publishers, subscribers) = match layout(kind) {
            Layout::PerSender => (per_sender_size(agents, per_phase), 1, agents - 1),
            Layout::PerReceiver => (to_asker_size(agents, per_phase), agents - 1, 1),
        };
        for name in (0..agents).map(|j| agent_service(kind, j)) {
            let name = name.as_str();
            let service: Box<dyn PortCount> = match kind {
                KnowledgeKind::Augmented => Box::new(open_pubsub::<AugmentedExperience>(node, name, size, version)?),
                KnowledgeKind::Regular => Box::new(open_pubsub::<RegularExperience>(node, name, size, version)?),
                KnowledgeKind::Inquiry => Box::new(open_pubsub::<Inquiry>(node, name, size, version)?),
                KnowledgeKind::Answer => Box::new(open_pubsub::<Answer>(node, name, size, version)?),
                KnowledgeKind::Episode => Box::new(open_episodes(node, name, size, version)?),
            };
            all.push(CountedService { service, publishers, subscribers });
        }
    }
    Ok(all)
}

/// Knowledge ports one agent owns in a run with these services: one port on each agent's service of
/// every kind (N a kind).
pub(super) fn ports_per_agent(s: KnowledgeServices, agents: usize) -> usize {
    s.kinds().count() * agents
}
