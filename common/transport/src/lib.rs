//! The transport interface the drivers run over, and the in-memory transport of the in-process runner.
//!
//! Coordination (world ⇄ agents) is a barrier round: the world hands every agent its message and gets
//! every agent's answer back. Knowledge (agent → agents) is a bus each agent publishes to and drains.
//! A driver sees only these traits, so the in-process runner and the processes run the same code.

use s2es_common::checks::{Limits, Rejection};
use s2es_common::failure::{Failure, What};
use s2es_common::messages::{AgentMsg, Knowledge, KnowledgeKind, Senders, WorldMsg};
use s2es_common::names::Tank;

#[cfg(any(test, feature = "conformance"))]
pub mod conformance;
mod memory;
mod waits;

pub use memory::{InProcess, MemoryBus, MemoryPort};
pub use waits::{
    AGENT_PATIENCE, Bounds, LIVENESS_EVERY, Slots, TankBackend, WorldBackend, millis, next_world_msg, wait_ready,
    world_round,
};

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
    /// A message from another process failed a check ([`s2es_common::checks`]); nothing acted on it.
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

impl TransportError {
    /// The cause as a record, as `me` saw it: a dead or silent peer is named by `me`, the one that
    /// lost it; a rejected message names its sender.
    pub fn failure(&self, me: &str) -> Failure {
        let (who, what) = match self {
            TransportError::Timeout { who, waited_ms } => (who.as_str(), What::Stalled { waited_ms: *waited_ms }),
            TransportError::PeerDead { who } => (who.as_str(), What::Dead),
            TransportError::Protocol(_) => (me, What::Protocol),
            TransportError::Rejected { sender, kind, .. } => {
                (sender.as_str(), What::Rejected { message_kind: kind.to_string() })
            }
            TransportError::Undelivered { .. }
            | TransportError::Handler(_)
            | TransportError::Unusable(_)
            | TransportError::Middleware(_) => (me, What::Transport),
            TransportError::Stopped => (me, What::Stopped),
        };
        Failure::new(who, what, self, me)
    }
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
    fn drain(&mut self, kind: KnowledgeKind, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError>;
}

/// An agent as the in-process transport drives it: one world message in, one answer out.
pub trait AgentHandler {
    fn handle(&mut self, msg: &WorldMsg, bus: &mut dyn KnowledgeBus) -> Result<AgentMsg, String>;
}

impl TransportError {
    /// Knowledge `k` that agent `receiver` refuses.
    pub fn rejected_knowledge(receiver: usize, k: &Knowledge, reason: Rejection) -> TransportError {
        TransportError::Rejected {
            receiver: s2es_common::Role::Agent(receiver).to_string(),
            sender: s2es_common::Role::Agent(k.sender()).to_string(),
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
        let sender = s2es_common::Role::Agent(owner).to_string();
        let why = format!("is {named} on {sender}'s own service");
        TransportError::Rejected { receiver, sender, kind, reason: Rejection { field: field.into(), why } }
    }
}

/// Check a world message as agent `receiver` gets it.
pub fn check_world_msg(limits: &Limits, receiver: usize, m: &WorldMsg) -> Result<(), TransportError> {
    limits.world_msg(m).map_err(|reason| TransportError::Rejected {
        receiver: s2es_common::Role::Agent(receiver).to_string(),
        sender: s2es_common::Role::World.to_string(),
        kind: "a world message",
        reason,
    })
}

/// Check a reply as the world gets it.
pub fn check_agent_msg(limits: &Limits, m: &AgentMsg) -> Result<(), TransportError> {
    limits.agent_msg(m).map_err(|reason| TransportError::Rejected {
        receiver: s2es_common::Role::World.to_string(),
        sender: s2es_common::Role::Agent(m.agent as usize).to_string(),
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
    let world = s2es_common::Role::World.to_string();
    if r.agent as usize != from {
        return Err(TransportError::not_its_owner(world, from, "a reply", "agent", r.agent));
    }
    check_agent_msg(limits, r)?;
    let Some(sent) = msgs.get(from) else {
        return Err(TransportError::Protocol(format!(
            "a reply from {}, but the run has {} agents",
            Tank(from),
            msgs.len()
        )));
    };
    if (r.episode, r.step, r.phase) != (sent.episode, sent.step, sent.phase) {
        return Err(TransportError::Protocol(format!(
            "{} answered episode {} step {} phase {} to a message of episode {} step {} phase {}",
            Tank(from),
            r.episode,
            r.step,
            r.phase,
            sent.episode,
            sent.step,
            sent.phase
        )));
    }
    match slots.get_mut(from) {
        Some(slot @ None) => *slot = Some(*r),
        Some(Some(_)) => return Err(TransportError::Protocol(format!("{} answered twice in one round", Tank(from)))),
        None => return Err(TransportError::Protocol(format!("a reply from {} has no slot", Tank(from)))),
    }
    Ok(())
}

/// A reply tank `me` is about to send (or its in-process handler returned): one in another's name is
/// refused before it leaves.
pub fn own_reply(me: usize, msg: &AgentMsg) -> Result<(), TransportError> {
    if msg.agent as usize != me {
        return Err(TransportError::Protocol(format!(
            "{} replies in the name of {}",
            Tank(me),
            Tank(msg.agent as usize)
        )));
    }
    Ok(())
}

/// Knowledge tank `me` drained, checked before anything acts on it (a message that names `me` as its
/// sender is a peer's lie: no tank receives its own publications).
pub fn check_drained(limits: &Limits, me: usize, drained: &[Knowledge]) -> Result<(), TransportError> {
    for k in drained {
        limits.knowledge(k, me).map_err(|r| TransportError::rejected_knowledge(me, k, r))?;
    }
    Ok(())
}
