//! The knowledge-transfer services of a run (agent → agents, never through the world): which of them
//! a run opens, an agent's ports on them, and the port counts the world's readiness barrier waits for.
//!
//! | service | payload | senders → receivers |
//! |---|---|---|
//! | `knowledge/augmented`, `knowledge/regular` | one experience | every agent → every agent |
//! | `knowledge/inquiry` | eTL inquiry | every agent → every agent |
//! | `knowledge/answers/agent_<i>` | eTL answer | every other agent → agent i only |
//! | `knowledge/episodes` | slice of ≤ max_steps regular experiences | every agent → every agent |

use super::{
    IoxConfig, Ipc, Pub, PubSub, Size, Sub, agent_name, is_dead, knowledge_size, mw, node_states, open_failure,
    open_pubsub, open_pubsub_of, publisher, service_name, subscriber, version_verifier,
};
use crate::checks::Limits;
use crate::config::{Config, Shared};
use crate::messages::{Answer, AugmentedExperience, Inquiry, Knowledge, KnowledgeKind, RegularExperience};
use crate::transport::TransportError;
use iceoryx2::config::Config as IceConfig;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::time::Duration;

pub const AUGMENTED_SERVICE: &str = "knowledge/augmented";
pub const REGULAR_SERVICE: &str = "knowledge/regular";
pub const INQUIRY_SERVICE: &str = "knowledge/inquiry";
pub const EPISODE_SERVICE: &str = "knowledge/episodes";

/// eTL answers to agent `i` travel on their own service, so nobody else ever sees them.
pub fn answers_service(i: usize) -> String {
    format!("knowledge/answers/agent_{i}")
}

/// Which knowledge services a run opens; every process derives the same from the run configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnowledgeServices {
    pub augmented: bool,
    pub regular: bool,
    /// eTL inquiries and answers.
    pub advice: bool,
    /// Whole episodes, at most `max_episode_len` transitions each.
    pub episodes: bool,
    pub max_episode_len: usize,
}

impl KnowledgeServices {
    /// Both experience services (what a test of the bus needs).
    pub fn experience() -> KnowledgeServices {
        KnowledgeServices { augmented: true, regular: true, advice: false, episodes: false, max_episode_len: 0 }
    }

    /// Exactly the services the run's algorithm uses.
    pub fn of_run(cfg: &Config) -> KnowledgeServices {
        let shared = cfg.transfer().shared;
        KnowledgeServices {
            augmented: shared == Shared::Augmented,
            regular: shared == Shared::Regular,
            advice: cfg.advising(),
            episodes: cfg.episode_sharing(),
            max_episode_len: cfg.max_steps() as usize,
        }
    }
}

/// The one-slice-per-episode service.
fn open_episodes(node: &Node<Ipc>, size: Size, version: u32) -> Result<PubSub<[RegularExperience]>, TransportError> {
    open_pubsub_of!([RegularExperience], node, EPISODE_SERVICE, size, version)
}

/// A many-to-many service and this agent's publisher and subscriber on it.
struct Broadcast<T: Debug + ZeroCopySend + Copy + 'static> {
    publisher: Pub<T>,
    subscriber: Sub<T>,
    _service: PubSub<T>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Broadcast<T> {
    /// Samples from peers, own publications skipped (a subscriber also receives its own node's).
    fn drain_with(&self, name: &str, mut each: impl FnMut(T)) -> Result<(), TransportError> {
        let own = self.publisher.id();
        while let Some(s) = self.subscriber.receive().map_err(|e| mw(format!("receive on {name}: {e:?}")))? {
            if s.header().publisher_id() != own {
                each(*s);
            }
        }
        Ok(())
    }
}

fn broadcast<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<Ipc>,
    name: &str,
    size: Size,
    version: u32,
    timeout: Duration,
) -> Result<Broadcast<T>, TransportError> {
    let service = open_pubsub::<T>(node, name, size, version)?;
    Ok(Broadcast {
        publisher: publisher(&service, name, timeout)?,
        subscriber: subscriber(&service, name, size.buffer)?,
        _service: service,
    })
}

/// One agent's knowledge ports.
pub(super) struct AgentKnowledge {
    id: usize,
    agents: usize,
    limits: Limits,
    icfg: IceConfig,
    augmented: Option<Broadcast<AugmentedExperience>>,
    regular: Option<Broadcast<RegularExperience>>,
    inquiry: Option<Broadcast<Inquiry>>,
    answers_in: Option<(Sub<Answer>, PubSub<Answer>)>,
    /// Publisher on every other agent's answer service (None at this agent's own index).
    answers_out: Vec<Option<(Pub<Answer>, PubSub<Answer>)>>,
    episodes: Option<EpisodePorts>,
}

/// The episode service takes one slice sample per shared episode.
struct EpisodePorts {
    publisher: Pub<[RegularExperience]>,
    subscriber: Sub<[RegularExperience]>,
    _service: PubSub<[RegularExperience]>,
}

impl AgentKnowledge {
    pub(super) fn open(
        node: &Node<Ipc>,
        icfg: &IceConfig,
        cfg: &IoxConfig,
        id: usize,
        version: u32,
    ) -> Result<AgentKnowledge, TransportError> {
        let (s, agents, per_phase, timeout) = (cfg.services, cfg.agents, cfg.knowledge_per_phase, cfg.timeout);
        let size = knowledge_size(agents, per_phase);
        let mut k = AgentKnowledge {
            id,
            agents,
            limits: cfg.checks(),
            icfg: icfg.clone(),
            augmented: s.augmented.then(|| broadcast(node, AUGMENTED_SERVICE, size, version, timeout)).transpose()?,
            regular: s.regular.then(|| broadcast(node, REGULAR_SERVICE, size, version, timeout)).transpose()?,
            inquiry: s.advice.then(|| broadcast(node, INQUIRY_SERVICE, size, version, timeout)).transpose()?,
            answers_in: None,
            answers_out: Vec::new(),
            episodes: None,
        };
        if s.advice {
            for j in 0..agents {
                let name = answers_service(j);
                let service = open_pubsub::<Answer>(node, &name, answers_size(agents, per_phase), version)?;
                if j == id {
                    k.answers_in = Some((subscriber(&service, &name, per_phase)?, service));
                    k.answers_out.push(None);
                } else {
                    k.answers_out.push(Some((publisher(&service, &name, timeout)?, service)));
                }
            }
        }
        if s.episodes {
            let service = open_episodes(node, size, version)?;
            let publisher = service
                .publisher_builder()
                .initial_max_slice_len(s.max_episode_len.max(1))
                .max_loaned_samples(1)
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(super::retry_for(timeout))
                .create()
                .map_err(|e| mw(format!("cannot create a publisher on {EPISODE_SERVICE}: {e:?}")))?;
            let subscriber = service
                .subscriber_builder()
                .buffer_size(size.buffer)
                .create()
                .map_err(|e| mw(format!("cannot create a subscriber on {EPISODE_SERVICE}: {e:?}")))?;
            k.episodes = Some(EpisodePorts { publisher, subscriber, _service: service });
        }
        Ok(k)
    }

    fn missing(&self, what: &str) -> TransportError {
        TransportError::Protocol(format!("{}: this run has no {what} service", agent_name(self.id)))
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

    /// Publish to every peer; `send` also reaches this agent's own subscriber, so N receivers means
    /// all N − 1 peers.
    /// Whom a message names as its sender is for its receivers to check ([`crate::checks`]).
    pub(super) fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        let (what, sent) = match msg {
            Knowledge::Augmented(m) => {
                let b = self.augmented.as_ref().ok_or_else(|| self.missing("augmented experience"))?;
                ("augmented experience", b.publisher.send_copy(*m).ok())
            }
            Knowledge::Regular(m) => {
                let b = self.regular.as_ref().ok_or_else(|| self.missing("regular experience"))?;
                ("regular experience", b.publisher.send_copy(*m).ok())
            }
            Knowledge::Inquiry(m) => {
                let b = self.inquiry.as_ref().ok_or_else(|| self.missing("inquiry"))?;
                ("inquiry", b.publisher.send_copy(*m).ok())
            }
            Knowledge::Episode(e) => {
                let b = self.episodes.as_ref().ok_or_else(|| self.missing("episode"))?;
                let sent = b.publisher.loan_slice_uninit(e.len()).ok().and_then(|s| s.write_from_slice(e).send().ok());
                ("episode", sent)
            }
            Knowledge::Answer(_) => {
                return Err(TransportError::Protocol("an answer goes to its asker only (send_to)".into()));
            }
        };
        let reached = sent.unwrap_or(0);
        if reached != self.agents {
            return Err(self.undelivered(what, reached.saturating_sub(1), self.agents - 1));
        }
        Ok(reached - 1)
    }

    pub(super) fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        let Knowledge::Answer(a) = msg else {
            return Err(TransportError::Protocol("only answers are sent to one peer".into()));
        };
        if a.sender as usize != self.id || a.asker as usize != peer {
            return Err(TransportError::Protocol(format!(
                "{} sends agent_{}'s answer for agent_{} to agent_{peer}",
                agent_name(self.id),
                a.sender,
                a.asker
            )));
        }
        let Some(Some((publisher, _))) = self.answers_out.get(peer) else {
            return Err(self.missing(&format!("answer service to agent_{peer}")));
        };
        let reached = publisher.send_copy(*a).unwrap_or(0);
        if reached != 1 {
            return Err(self.undelivered(&format!("answer to agent_{peer}"), reached, 1));
        }
        Ok(())
    }

    /// Everything queued of one kind, own publications skipped; never blocks.
    pub(super) fn drain(&mut self, kind: KnowledgeKind, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        let before = out.len();
        match kind {
            KnowledgeKind::Augmented => {
                let b = self.augmented.as_ref().ok_or_else(|| self.missing("augmented experience"))?;
                b.drain_with(AUGMENTED_SERVICE, |m| out.push(Knowledge::Augmented(m)))?;
            }
            KnowledgeKind::Regular => {
                let b = self.regular.as_ref().ok_or_else(|| self.missing("regular experience"))?;
                b.drain_with(REGULAR_SERVICE, |m| out.push(Knowledge::Regular(m)))?;
            }
            KnowledgeKind::Inquiry => {
                let b = self.inquiry.as_ref().ok_or_else(|| self.missing("inquiry"))?;
                b.drain_with(INQUIRY_SERVICE, |m| out.push(Knowledge::Inquiry(m)))?;
            }
            KnowledgeKind::Episode => {
                let e = self.episodes.as_ref().ok_or_else(|| self.missing("episode"))?;
                let own = e.publisher.id();
                while let Some(s) =
                    e.subscriber.receive().map_err(|e| mw(format!("receive on {EPISODE_SERVICE}: {e:?}")))?
                {
                    if s.header().publisher_id() != own {
                        out.push(Knowledge::Episode(s.to_vec()));
                    }
                }
            }
            KnowledgeKind::Answer => {
                let (sub, _) = self.answers_in.as_ref().ok_or_else(|| self.missing("answer"))?;
                let name = answers_service(self.id);
                while let Some(s) = sub.receive().map_err(|e| mw(format!("receive on {name}: {e:?}")))? {
                    out.push(Knowledge::Answer(*s));
                }
            }
        }
        // Own publications were skipped by publisher id, so one that names this agent is a peer's lie.
        for k in &out[before..] {
            self.limits.knowledge(k, self.id).map_err(|r| TransportError::rejected_knowledge(self.id, k, r))?;
        }
        Ok(())
    }
}

/// Agent i's answer service: every other agent publishes, agent i subscribes.
fn answers_size(agents: usize, per_phase: usize) -> Size {
    Size { receivers: 1, ..knowledge_size(agents, per_phase) }
}

/// A knowledge service as the world holds it: only to count its ports.
enum AnyService {
    Augmented(PubSub<AugmentedExperience>),
    Regular(PubSub<RegularExperience>),
    Inquiry(PubSub<Inquiry>),
    Answer(PubSub<Answer>),
    Episodes(PubSub<[RegularExperience]>),
}

/// Run `$body` with `$s` bound to the port factory, whatever its payload.
macro_rules! each {
    ($any:expr, $s:ident => $body:expr) => {
        match $any {
            AnyService::Augmented($s) => $body,
            AnyService::Regular($s) => $body,
            AnyService::Inquiry($s) => $body,
            AnyService::Answer($s) => $body,
            AnyService::Episodes($s) => $body,
        }
    };
}

/// A knowledge service of the run and the ports it must have once every agent is connected.
pub(super) struct Counted {
    service: AnyService,
    pub publishers: usize,
    pub subscribers: usize,
}

impl Counted {
    /// (publishers, subscribers) connected now.
    pub fn connected(&self) -> (usize, usize) {
        each!(&self.service, s => (s.dynamic_config().number_of_publishers(), s.dynamic_config().number_of_subscribers()))
    }

    /// The node of every connected port.
    pub fn port_nodes(&self, note: &mut dyn FnMut(&UniqueNodeId)) {
        each!(&self.service, s => {
            s.dynamic_config().list_publishers(|d| {
                note(&d.node_id);
                CallbackProgression::Continue
            });
            s.dynamic_config().list_subscribers(|d| {
                note(&d.node_id);
                CallbackProgression::Continue
            });
        })
    }
}

/// The world's handles on the run's knowledge services, with the ports every one must have.
pub(super) fn open_counted(
    node: &Node<Ipc>,
    s: KnowledgeServices,
    agents: usize,
    per_phase: usize,
    version: u32,
) -> Result<Vec<Counted>, TransportError> {
    let size = knowledge_size(agents, per_phase);
    let mut all = Vec::new();
    let every = |service| Counted { service, publishers: agents, subscribers: agents };
    if s.augmented {
        all.push(every(AnyService::Augmented(open_pubsub(node, AUGMENTED_SERVICE, size, version)?)));
    }
    if s.regular {
        all.push(every(AnyService::Regular(open_pubsub(node, REGULAR_SERVICE, size, version)?)));
    }
    if s.advice {
        all.push(every(AnyService::Inquiry(open_pubsub(node, INQUIRY_SERVICE, size, version)?)));
        for j in 0..agents {
            let service = open_pubsub(node, &answers_service(j), answers_size(agents, per_phase), version)?;
            all.push(Counted { service: AnyService::Answer(service), publishers: agents - 1, subscribers: 1 });
        }
    }
    if s.episodes {
        all.push(every(AnyService::Episodes(open_episodes(node, size, version)?)));
    }
    Ok(all)
}

/// Knowledge ports one agent owns in a run with these services.
pub(super) fn ports_per_agent(s: KnowledgeServices, agents: usize) -> usize {
    2 * (s.augmented as usize + s.regular as usize + s.advice as usize + s.episodes as usize)
        + if s.advice { agents } else { 0 }
}
