//! The transport interface the drivers run over, and the in-memory transport of the in-process runner.
//!
//! Coordination (world ⇄ agents) is a barrier round: the world hands every agent its message and gets
//! every agent's answer back. Knowledge (agent → agents) is a bus each agent publishes to and drains.
//! A driver sees only these traits, so the in-process runner and the processes run the same code.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::checks::{Limits, Rejection};
use crate::messages::{AgentMsg, Knowledge, KnowledgeKind, WorldMsg};

/// Why a transport operation failed.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// A peer did not answer within the bounded wait; it is named so the user knows which one.
    #[error("{who} did not answer within {waited_ms} ms")]
    Timeout { who: String, waited_ms: u64 },
    /// A peer process is gone (killed or crashed).
    #[error("{who} is dead (its process exited or was killed)")]
    PeerDead { who: String },
    /// A message arrived that the protocol does not allow here.
    #[error("protocol violation: {0}")]
    Protocol(String),
    /// A send reached fewer receivers than are connected; nothing is silently lost.
    #[error("{what} reached {reached} of {expected} receivers")]
    Undelivered { what: String, reached: usize, expected: usize },
    /// A message from another process failed a check ([`crate::checks`]); nothing acted on it.
    #[error("{receiver} rejected {kind} from {sender}: {reason}")]
    Rejected { receiver: String, sender: String, kind: &'static str, reason: Rejection },
    /// The agent handler of the in-process transport failed.
    #[error("{0}")]
    Handler(String),
    /// The transport cannot start as configured (an endpoint it cannot use, a world it cannot reach
    /// at start): a setup mistake, not a failure of a run under way.
    #[error("{0}")]
    Unusable(String),
    /// The underlying middleware failed.
    #[error("transport: {0}")]
    Middleware(String),
    /// This process was asked to stop (SIGTERM) while it waited; it leaves with its records flushed.
    #[error("stopped by a termination signal")]
    Stopped,
}

/// The world's end of coordination.
pub trait WorldLink {
    /// Deliver `msgs[i]` to agent `i`, then wait until every agent has answered; answers in id order.
    fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError>;
}

/// A link chosen at run time (`&mut dyn WorldLink`) drives the same generic code.
impl<T: WorldLink + ?Sized> WorldLink for &mut T {
    fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError> {
        (**self).round(msgs, replies)
    }
}

/// One agent's end of coordination.
pub trait AgentLink {
    /// The next message from the world (bounded wait: a dead world is an error, not a hang).
    fn recv(&mut self) -> Result<WorldMsg, TransportError>;
    /// Answer the world.
    fn reply(&mut self, msg: &AgentMsg) -> Result<(), TransportError>;
    /// After the Stop reply: wait (bounded) until the world no longer needs this end, where a reply
    /// could be lost with its sender's process.
    fn farewell(&mut self) {}
}

/// One agent's view of the knowledge-transfer bus.
pub trait KnowledgeBus {
    /// Publish to every peer; returns how many peers it reached (always all of them, or an error).
    fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError>;
    /// Send to one peer only (an eTL answer goes to its asker, not to everyone).
    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError>;
    /// Move every message of `kind` that peers published since the last drain of that kind into
    /// `out` (own messages excluded). A phase drains only the kind it expects, so messages already
    /// sent for the next phase (an eTL answer while inquiries are read) wait for their own phase.
    /// `from` names the peers the world announced as senders (`WorldMsg::senders`); a transport may
    /// read only their queues, so a message of another peer waits for a phase that announces it.
    fn drain(&mut self, kind: KnowledgeKind, from: u64, out: &mut Vec<Knowledge>) -> Result<(), TransportError>;
}

/// An agent as the in-process transport drives it: one world message in, one answer out.
pub trait AgentHandler {
    fn handle(&mut self, msg: &WorldMsg, bus: &mut dyn KnowledgeBus) -> Result<AgentMsg, String>;
}

impl TransportError {
    /// Knowledge `k` that agent `receiver` refuses.
    pub fn rejected_knowledge(receiver: usize, k: &Knowledge, reason: Rejection) -> TransportError {
        TransportError::Rejected {
            receiver: crate::Role::Agent(receiver).to_string(),
            sender: crate::Role::Agent(k.sender()).to_string(),
            kind: k.kind().label(),
            reason,
        }
    }
}

impl TransportError {
    /// A message on agent `owner`'s own channel whose `field` names `named`, not its owner.
    pub fn not_its_owner(
        receiver: String,
        owner: usize,
        kind: &'static str,
        field: &str,
        named: impl std::fmt::Display,
    ) -> TransportError {
        let sender = crate::Role::Agent(owner).to_string();
        let why = format!("is {named} on {sender}'s own service");
        TransportError::Rejected { receiver, sender, kind, reason: Rejection { field: field.into(), why } }
    }
}

/// Check a world message as agent `receiver` gets it.
pub fn check_world_msg(limits: &Limits, receiver: usize, m: &WorldMsg) -> Result<(), TransportError> {
    limits.world_msg(m).map_err(|reason| TransportError::Rejected {
        receiver: crate::Role::Agent(receiver).to_string(),
        sender: crate::Role::World.to_string(),
        kind: "a world message",
        reason,
    })
}

/// Check a reply as the world gets it.
pub fn check_agent_msg(limits: &Limits, m: &AgentMsg) -> Result<(), TransportError> {
    limits.agent_msg(m).map_err(|reason| TransportError::Rejected {
        receiver: crate::Role::World.to_string(),
        sender: crate::Role::Agent(m.agent as usize).to_string(),
        kind: "a reply",
        reason,
    })
}

/// Agent `from`'s reply, as the world gets it on `from`'s own channel (its iceoryx2 service or
/// Zenoh key), into its slot of the round: a reply naming another agent, failing a check,
/// answering another message than the round's, or coming twice is refused.
pub fn accept_reply(
    limits: &Limits,
    from: usize,
    msgs: &[WorldMsg],
    slots: &mut [Option<AgentMsg>],
    r: &AgentMsg,
) -> Result<(), TransportError> {
    let world = crate::Role::World.to_string();
    if r.agent as usize != from {
        return Err(TransportError::not_its_owner(world, from, "a reply", "agent", r.agent));
    }
    check_agent_msg(limits, r)?;
    let Some(sent) = msgs.get(from) else {
        return Err(TransportError::Protocol(format!(
            "a reply from agent_{from}, but the run has {} agents",
            msgs.len()
        )));
    };
    if (r.episode, r.step, r.phase) != (sent.episode, sent.step, sent.phase) {
        return Err(TransportError::Protocol(format!(
            "agent_{from} answered episode {} step {} phase {} to a message of episode {} step {} phase {}",
            r.episode, r.step, r.phase, sent.episode, sent.step, sent.phase
        )));
    }
    match slots.get_mut(from) {
        Some(slot @ None) => *slot = Some(*r),
        Some(Some(_)) => return Err(TransportError::Protocol(format!("agent_{from} answered twice in one round"))),
        None => return Err(TransportError::Protocol(format!("a reply from agent_{from} has no slot"))),
    }
    Ok(())
}

/// In-memory knowledge bus: one inbox per agent; a drain checks what it hands out, as the iceoryx2
/// transport does. A published message is stored once and shared by its receivers' inboxes (with
/// 30 tanks, copying each message into 29 inboxes took a tenth of a run).
#[derive(Debug)]
pub struct MemoryBus {
    limits: Limits,
    inboxes: Vec<Vec<Arc<Knowledge>>>,
}

impl MemoryBus {
    pub fn new(limits: Limits) -> MemoryBus {
        MemoryBus { limits, inboxes: vec![Vec::new(); limits.agents] }
    }
    /// The bus as agent `me` sees it.
    pub fn port(&mut self, me: usize) -> MemoryPort<'_> {
        MemoryPort { bus: self, me }
    }
}

/// Agent `me`'s view of a [`MemoryBus`].
pub struct MemoryPort<'a> {
    bus: &'a mut MemoryBus,
    me: usize,
}

impl KnowledgeBus for MemoryPort<'_> {
    fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        let (me, msg) = (self.me, Arc::new(msg.clone()));
        for (i, inbox) in self.bus.inboxes.iter_mut().enumerate() {
            if i != me {
                inbox.push(Arc::clone(&msg));
            }
        }
        Ok(self.bus.inboxes.len() - 1)
    }
    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        match self.bus.inboxes.get_mut(peer) {
            Some(inbox) if peer != self.me => {
                inbox.push(Arc::new(msg.clone()));
                Ok(())
            }
            _ => Err(TransportError::Protocol(format!("agent_{} cannot send to agent_{peer}", self.me))),
        }
    }
    fn drain(&mut self, kind: KnowledgeKind, from: u64, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        let (me, limits) = (self.me, self.bus.limits);
        let Some(inbox) = self.bus.inboxes.get_mut(me) else {
            return Err(TransportError::Protocol(format!("agent_{me} has no inbox")));
        };
        let before = out.len();
        // The last receiver of a message takes it, the others a copy.
        out.extend(
            inbox
                .extract_if(.., |k| k.kind() == kind && crate::messages::names(from, k.sender()))
                .map(Arc::unwrap_or_clone),
        );
        for k in &out[before..] {
            limits.knowledge(k, me).map_err(|r| TransportError::rejected_knowledge(me, k, r))?;
        }
        Ok(())
    }
}

/// World and agents in one process: a round calls every agent's handler in id order. Sequential and
/// therefore deterministic; the barrier is implicit because each phase finishes before the next starts.
/// Every message is checked as a process would check it.
pub struct InProcess<H> {
    pub agents: Vec<H>,
    bus: MemoryBus,
}

impl<H: AgentHandler> InProcess<H> {
    /// `limits.agents` must be `agents.len()`.
    pub fn new(agents: Vec<H>, limits: Limits) -> InProcess<H> {
        let bus = MemoryBus::new(Limits { agents: agents.len(), ..limits });
        InProcess { agents, bus }
    }
}

impl<H: AgentHandler> WorldLink for InProcess<H> {
    fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError> {
        replies.clear();
        if msgs.len() != self.agents.len() {
            return Err(TransportError::Protocol(format!(
                "a round of {} messages for {} agents",
                msgs.len(),
                self.agents.len()
            )));
        }
        let limits = self.bus.limits;
        for (i, (agent, msg)) in self.agents.iter_mut().zip(msgs).enumerate() {
            check_world_msg(&limits, i, msg)?;
            let reply = agent
                .handle(msg, &mut self.bus.port(i))
                .map_err(|e| TransportError::Handler(format!("agent_{i}: {e}")))?;
            check_agent_msg(&limits, &reply)?;
            if reply.agent as usize != i {
                return Err(TransportError::Protocol(format!(
                    "agent_{i} replies in the name of agent_{}",
                    reply.agent
                )));
            }
            replies.push(reply);
        }
        Ok(())
    }
}

/// Whether a live peer silent for `quiet` is still waited for.
pub(crate) fn patient(stall: Option<Duration>, quiet: Duration) -> bool {
    stall.is_none_or(|s| quiet < s)
}

pub(crate) fn millis(d: Duration) -> u64 {
    d.as_millis().min(u64::MAX as u128) as u64
}

/// The world's clock while it waits for a round's replies, the same for every transport: when the last
/// reply came, when the agents were last looked at, when a silent but live one was last warned about.
pub(crate) struct ReplyWait {
    timeout: Duration,
    stall: Option<Duration>,
    /// How often silence makes the world look at its agents' liveness.
    every: Duration,
    last_progress: Instant,
    last_check: Instant,
    warned: Instant,
}

impl ReplyWait {
    pub(crate) fn new(timeout: Duration, stall: Option<Duration>, every: Duration) -> ReplyWait {
        let now = Instant::now();
        ReplyWait { timeout, stall, every, last_progress: now, last_check: now, warned: now - timeout }
    }

    /// A reply came.
    pub(crate) fn progress(&mut self) {
        self.last_progress = Instant::now();
    }

    /// When the last reply came (or the wait started).
    pub(crate) fn since(&self) -> Instant {
        self.last_progress
    }

    /// Whether to look at the agents' liveness now; Some(true) when the silence also reached a bound
    /// (the timeout, or a stall bound shorter than it), so [`ReplyWait::overdue`] must decide.
    pub(crate) fn look(&mut self) -> Option<bool> {
        let quiet = self.last_progress.elapsed();
        let due = quiet >= self.timeout || !patient(self.stall, quiet);
        if !due && self.last_check.elapsed() < self.every {
            return None;
        }
        self.last_check = Instant::now();
        Some(due)
    }

    /// After a look that found no dead agent: a timeout naming `first` (the first agent still
    /// missing) past the stall bound, or past the timeout unless every missing agent is alive (then
    /// the world warns, once a timeout, and waits on).
    pub(crate) fn overdue(&mut self, first: usize, all_alive: impl FnOnce() -> bool) -> Result<(), TransportError> {
        let quiet = self.last_progress.elapsed();
        let who = crate::Role::Agent(first).to_string();
        let waited_ms = millis(quiet);
        if !patient(self.stall, quiet) || (quiet >= self.timeout && !all_alive()) {
            return Err(TransportError::Timeout { who, waited_ms });
        }
        if self.warned.elapsed() >= self.timeout {
            tracing::warn!("{who} silent for {waited_ms} ms but alive; still waiting");
            self.warned = Instant::now();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{AugmentedExperience, EVERY_SENDER, OBS_LEN};

    fn exp(sender: u32) -> Knowledge {
        Knowledge::Augmented(AugmentedExperience {
            sender,
            episode: 0,
            step: 0,
            y: 0.5,
            q: 0.0,
            action: 2,
            has_q: 0,
            _pad: [0; 2],
            obs: [0.0; OBS_LEN],
        })
    }

    #[test]
    fn memory_bus_delivers_to_every_peer_but_the_sender() {
        let mut bus = MemoryBus::new(Limits::for_agents(3));
        assert_eq!(bus.port(1).publish(&exp(1)).unwrap(), 2);
        let mut got = Vec::new();
        bus.port(1).drain(KnowledgeKind::Augmented, EVERY_SENDER, &mut got).unwrap();
        assert!(got.is_empty());
        bus.port(0).drain(KnowledgeKind::Regular, EVERY_SENDER, &mut got).unwrap();
        assert!(got.is_empty(), "a drain takes only the kind asked for");
        bus.port(0).drain(KnowledgeKind::Augmented, EVERY_SENDER, &mut got).unwrap();
        bus.port(2).drain(KnowledgeKind::Augmented, EVERY_SENDER, &mut got).unwrap();
        assert_eq!(got.iter().map(Knowledge::sender).collect::<Vec<_>>(), vec![1, 1]);
        bus.port(0).drain(KnowledgeKind::Augmented, EVERY_SENDER, &mut got).unwrap();
        assert_eq!(got.len(), 2, "a drain empties the inbox");
        bus.port(2).send_to(0, &exp(2)).unwrap();
        let mut only = Vec::new();
        bus.port(1).drain(KnowledgeKind::Augmented, EVERY_SENDER, &mut only).unwrap();
        assert!(only.is_empty(), "a direct send reaches its addressee only");
        bus.port(0).drain(KnowledgeKind::Augmented, EVERY_SENDER, &mut only).unwrap();
        assert_eq!(only, vec![exp(2)]);
        assert!(bus.port(1).send_to(1, &exp(1)).is_err());
    }
}
