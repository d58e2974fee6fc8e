//! The in-memory transport of a run in one process: the knowledge bus, and world and agents driven
//! round by round in id order.

use std::sync::Arc;

use crate::{
    AgentHandler, KnowledgeBus, TransportError, WorldLink, check_agent_msg, check_drained, check_world_msg, own_reply,
};
use s2es_common::checks::Limits;
use s2es_common::messages::{AgentMsg, Knowledge, KnowledgeKind, Senders, WorldMsg};
use s2es_common::names::{Tank, agent_name};

/// In-memory knowledge bus: one inbox per agent; a drain checks what it hands out, as the iceoryx2
/// transport does. A published message is stored once and shared by its receivers' inboxes (with
/// 30 tanks, copying each message into 29 inboxes took a tenth of a run).
#[derive(Debug)]
pub struct MemoryBus {
    limits: Limits,
    /// Agent i's inbox: each message with the port that published it.
    inboxes: Vec<Vec<(usize, Arc<Knowledge>)>>,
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
                inbox.push((me, Arc::clone(&msg)));
            }
        }
        Ok(self.bus.inboxes.len() - 1)
    }
    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        match self.bus.inboxes.get_mut(peer) {
            Some(inbox) if peer != self.me => {
                inbox.push((self.me, Arc::new(msg.clone())));
                Ok(())
            }
            _ => Err(TransportError::Protocol(format!("{} cannot send to {}", Tank(self.me), Tank(peer)))),
        }
    }
    fn drain(&mut self, kind: KnowledgeKind, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        let (me, limits) = (self.me, self.bus.limits);
        let Some(inbox) = self.bus.inboxes.get_mut(me) else {
            return Err(TransportError::Protocol(format!("{} has no inbox", Tank(me))));
        };
        let before = out.len();
        // A message is filed under the port that published it, as a process backend files it under its
        // sender's own channel; the last receiver of a message takes it, the others a copy.
        for (p, k) in inbox.extract_if(.., |(p, k)| k.kind() == kind && from.contains(*p)) {
            if k.sender() != p {
                return Err(TransportError::not_its_owner(agent_name(me), p, k.kind().label(), "sender", k.sender()));
            }
            out.push(Arc::unwrap_or_clone(k));
        }
        check_drained(&limits, me, &out[before..])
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
                .map_err(|e| TransportError::Handler(format!("{}: {e}", Tank(i))))?;
            check_agent_msg(&limits, &reply)?;
            own_reply(i, &reply)?;
            replies.push(reply);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(sender: u32) -> Knowledge {
        crate::conformance::experience(sender as usize, 0, 0)
    }

    #[test]
    fn memory_bus_delivers_to_every_peer_but_the_sender() {
        let mut bus = MemoryBus::new(Limits::for_agents(3));
        assert_eq!(bus.port(1).publish(&exp(1)).unwrap(), 2);
        let mut got = Vec::new();
        bus.port(1).drain(KnowledgeKind::Augmented, &Senders::EVERY, &mut got).unwrap();
        assert!(got.is_empty());
        bus.port(0).drain(KnowledgeKind::Regular, &Senders::EVERY, &mut got).unwrap();
        assert!(got.is_empty(), "a drain takes only the kind asked for");
        bus.port(0).drain(KnowledgeKind::Augmented, &Senders::EVERY, &mut got).unwrap();
        bus.port(2).drain(KnowledgeKind::Augmented, &Senders::EVERY, &mut got).unwrap();
        assert_eq!(got.iter().map(Knowledge::sender).collect::<Vec<_>>(), vec![1, 1]);
        bus.port(0).drain(KnowledgeKind::Augmented, &Senders::EVERY, &mut got).unwrap();
        assert_eq!(got.len(), 2, "a drain empties the inbox");
        bus.port(2).send_to(0, &exp(2)).unwrap();
        let mut only = Vec::new();
        bus.port(1).drain(KnowledgeKind::Augmented, &Senders::EVERY, &mut only).unwrap();
        assert!(only.is_empty(), "a direct send reaches its addressee only");
        bus.port(0).drain(KnowledgeKind::Augmented, &Senders::EVERY, &mut only).unwrap();
        assert_eq!(only, vec![exp(2)]);
        assert!(bus.port(1).send_to(1, &exp(1)).is_err());
    }
}
