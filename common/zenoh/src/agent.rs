//! One tank's ends of the Zenoh transport: its coordination link to the world (`AgentLink`) and its
//! view of the knowledge bus (`KnowledgeBus`), over one client session of the world's router.

use std::time::{Duration, Instant};

use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::sample::Sample;

use crate::presence::{Presence, Seen};
use crate::session::{
    Inbox, WAIT_SLICE, WORLD, ZenohConfig, middleware, open_session, publisher, put, sender_of, subscribe,
};
use crate::wire;
use s2es_common::checks::{Limits, Rejection};
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::{AgentMsg, KINDS, Knowledge, KnowledgeKind, Route, Senders, WorldMsg};
use s2es_common::names::{Tank, agent_name};
use s2es_transport::millis;
use s2es_transport::{
    AgentLink, Bounds, KnowledgeBus, TankBackend, TransportError, check_drained, check_world_msg, next_world_msg,
    own_reply,
};

/// Agent `id`'s coordination end.
pub struct ZenohLink {
    id: usize,
    cfg: ZenohConfig,
    coord: Inbox,
    pub(super) reply: Publisher<'static>,
    presence: Presence,
    frame: Vec<u8>,
}

/// Agent `id`'s view of the knowledge bus.
pub struct ZenohBus {
    id: usize,
    cfg: ZenohConfig,
    /// Every peer's broadcasts (`<p>/knowledge/*/*`) and the answers addressed to this agent.
    broadcasts: Inbox,
    answers: Inbox,
    /// `publishers[kind as usize]` for the broadcast kinds the run uses.
    publishers: Vec<Option<Publisher<'static>>>,
    /// `to_asker[peer]`: this agent's answer publisher to that peer (eTL only).
    to_asker: Vec<Option<Publisher<'static>>>,
    /// Received, not yet drained: `inbox[kind as usize]`.
    inbox: Vec<Vec<Knowledge>>,
    max_episode_len: usize,
    presence: Presence,
    frame: Vec<u8>,
}

/// One agent process's transport: both halves over one session.
pub struct ZenohAgent {
    pub(super) link: ZenohLink,
    bus: ZenohBus,
    _token: LivelinessToken,
    _session: Session,
}

fn answers_key(cfg: &ZenohConfig, asker: usize, from: usize) -> String {
    cfg.key(&format!("{}/{}/{}", KnowledgeKind::Answer.spec().service, agent_name(asker), agent_name(from)))
}

impl ZenohAgent {
    /// Connect to the world and declare every port this tank uses, then its liveliness token (the
    /// world's readiness barrier waits for it). `services`: the knowledge kinds of the run.
    pub fn create(cfg: &ZenohConfig, id: usize, services: KnowledgeServices) -> Result<ZenohAgent, TransportError> {
        let n = cfg.agents;
        if id >= n {
            return Err(middleware(format!("agent id {id} is out of range for {n} agents")));
        }
        let me = agent_name(id);
        let session = open_session(cfg, &me)?;
        let capacity = 8 * n + 16;
        let coord = subscribe(&session, cfg.key(&format!("coord/{me}")), 4)?;
        let reply = publisher(&session, cfg.key(&format!("replies/{me}")))?;
        let broadcasts = subscribe(&session, cfg.key("knowledge/*/*"), capacity)?;
        let answers_in = format!("{}/{me}/*", KnowledgeKind::Answer.spec().service);
        let answers = subscribe(&session, cfg.key(&answers_in), capacity)?;
        let mut publishers = Vec::with_capacity(KINDS.len());
        let mut to_asker = (0..n).map(|_| None).collect::<Vec<_>>();
        for spec in &KINDS {
            let used = services.uses.get(spec.kind as usize).copied().unwrap_or(false);
            publishers.push(match spec.route {
                Route::Broadcast if used => Some(publisher(&session, cfg.key(&format!("{}/{me}", spec.service)))?),
                _ => None,
            });
            if used && spec.route == Route::ToAsker {
                for (peer, slot) in to_asker.iter_mut().enumerate().filter(|(peer, _)| *peer != id) {
                    *slot = Some(publisher(&session, answers_key(cfg, peer, id))?);
                }
            }
        }
        // Each half watches the tokens on its own; the token comes last.
        let link_presence = Presence::watch(&session, cfg, &me)?;
        let bus_presence = Presence::watch(&session, cfg, &me)?;
        let token = Presence::declare(&session, cfg, &me)?;
        let link = ZenohLink { id, cfg: cfg.clone(), coord, reply, presence: link_presence, frame: Vec::new() };
        let bus = ZenohBus {
            id,
            cfg: cfg.clone(),
            broadcasts,
            answers,
            publishers,
            to_asker,
            inbox: vec![Vec::new(); KINDS.len()],
            max_episode_len: services.max_episode_len,
            presence: bus_presence,
            frame: Vec::new(),
        };
        Ok(ZenohAgent { link, bus, _token: token, _session: session })
    }

    /// Both halves at once, for a driver that takes an `AgentLink` and a `KnowledgeBus` separately.
    pub fn split(&mut self) -> (&mut ZenohLink, &mut ZenohBus) {
        (&mut self.link, &mut self.bus)
    }
}

impl ZenohLink {
    fn take(&mut self, s: &Sample) -> Result<WorldMsg, TransportError> {
        let rejected = |reason: Rejection| TransportError::Rejected {
            receiver: agent_name(self.id),
            sender: WORLD.into(),
            kind: "a world message",
            reason,
        };
        let msg = wire::decode_world(&s.payload().to_bytes(), self.cfg.version).map_err(rejected)?;
        check_world_msg(&self.cfg.checks(), self.id, &msg)?;
        Ok(msg)
    }
}

impl TankBackend for ZenohLink {
    fn bounds(&self) -> Bounds {
        Bounds { timeout: self.cfg.timeout, stall: self.cfg.stall }
    }
    fn poll(&mut self) -> Result<Option<WorldMsg>, TransportError> {
        match self.coord.try_recv() {
            Ok(Some(s)) => self.take(&s).map(Some),
            _ => Ok(None),
        }
    }
    fn look_at_world(&mut self) -> Result<(), TransportError> {
        self.presence.update();
        self.presence.check(WORLD)
    }
    fn world_alive(&mut self) -> bool {
        matches!(self.presence.state(WORLD), Some(Seen::Alive(_)))
    }
    fn world_failure(&mut self, waited: Duration) -> TransportError {
        self.presence.update();
        match self.presence.state(WORLD) {
            Some(Seen::Gone) => TransportError::PeerDead { who: WORLD.into() },
            _ => TransportError::Timeout { who: WORLD.into(), waited_ms: millis(waited) },
        }
    }
    fn pause(&mut self, _quiet_since: Instant) -> Result<Option<WorldMsg>, TransportError> {
        match self.coord.recv_timeout(WAIT_SLICE) {
            Ok(Some(s)) => self.take(&s).map(Some),
            _ => Ok(None),
        }
    }
}

impl AgentLink for ZenohLink {
    fn recv(&mut self) -> Result<WorldMsg, TransportError> {
        next_world_msg(self)
    }

    fn reply(&mut self, msg: &AgentMsg) -> Result<(), TransportError> {
        own_reply(self.id, msg)?;
        wire::encode_reply(msg, self.cfg.version, &mut self.frame);
        put(&self.reply, &self.frame).map_err(|e| {
            self.presence.update();
            self.presence.check(WORLD).err().unwrap_or(e)
        })
    }
}

impl ZenohBus {
    fn limits(&self) -> Limits {
        self.cfg.checks()
    }

    /// A peer whose token went is named; a send to it would be lost.
    fn gone_peer(&mut self, among: impl Iterator<Item = usize>) -> Result<(), TransportError> {
        self.presence.update();
        let mut among = among;
        match among.find(|&j| self.presence.state(&agent_name(j)) == Some(Seen::Gone)) {
            Some(j) => Err(TransportError::PeerDead { who: agent_name(j) }),
            None => Ok(()),
        }
    }

    /// Decode one received sample into its kind's inbox; its sender is the one its key names.
    fn file(&mut self, s: &Sample) -> Result<(), TransportError> {
        let me = agent_name(self.id);
        let key = s.key_expr().as_str();
        let rest = key.strip_prefix(&self.cfg.prefix).unwrap_or(key).trim_start_matches('/');
        let service = rest.rsplit_once('/').map_or(rest, |(head, _)| head);
        let spec = KINDS.iter().find(|k| match k.route {
            Route::Broadcast => k.service == service,
            Route::ToAsker => format!("{}/{me}", k.service) == service,
        });
        let (Some(spec), Some(from)) = (spec, sender_of(key, self.cfg.agents)) else {
            return Err(TransportError::Protocol(format!("{me} got a message on {key}, not a knowledge key")));
        };
        let rejected = |reason: Rejection| TransportError::Rejected {
            receiver: me.clone(),
            sender: agent_name(from),
            kind: spec.label,
            reason,
        };
        let k = wire::decode_knowledge(&s.payload().to_bytes(), spec.kind, self.cfg.version, self.max_episode_len)
            .map_err(rejected)?;
        if k.sender() != from {
            return Err(TransportError::not_its_owner(me.clone(), from, spec.label, "sender", k.sender()));
        }
        match self.inbox.get_mut(spec.kind as usize) {
            Some(inbox) => inbox.push(k),
            None => return Err(TransportError::Protocol(format!("{me} has no inbox for {}", spec.label))),
        }
        Ok(())
    }
}

impl KnowledgeBus for ZenohBus {
    /// Put once; the router delivers it to every peer's subscriber. Reaches all N − 1 peers unless
    /// one is gone (then it is named).
    fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        let spec = msg.kind().spec();
        let Some(Some(p)) = self.publishers.get(spec.kind as usize) else {
            return Err(TransportError::Protocol(format!(
                "{}: this run has no {} service, or it goes to one peer only",
                agent_name(self.id),
                spec.label
            )));
        };
        wire::encode_knowledge(msg, self.cfg.version, &mut self.frame);
        put(p, &self.frame)?;
        let (me, n) = (self.id, self.cfg.agents);
        self.gone_peer((0..n).filter(|&j| j != me))?;
        Ok(n - 1)
    }

    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        let asker = match msg {
            Knowledge::Answer(a) => a.asker as usize,
            _ => usize::MAX,
        };
        let Some(Some(p)) = self.to_asker.get(peer).filter(|_| asker == peer) else {
            return Err(TransportError::Protocol(format!(
                "{} cannot send {} to {}",
                Tank(self.id),
                msg.kind().label(),
                Tank(peer)
            )));
        };
        wire::encode_knowledge(msg, self.cfg.version, &mut self.frame);
        put(p, &self.frame)?;
        self.gone_peer(std::iter::once(peer))
    }

    /// Everything received so far of `kind`, each message checked; never blocks. What the world
    /// announced was put before the world's message that opened this phase, so it is here.
    /// Only the senders `from` names are taken; another peer's message waits for its own phase.
    fn drain(&mut self, kind: KnowledgeKind, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        while let Ok(Some(s)) = self.broadcasts.try_recv() {
            self.file(&s)?;
        }
        while let Ok(Some(s)) = self.answers.try_recv() {
            self.file(&s)?;
        }
        let before = out.len();
        if let Some(inbox) = self.inbox.get_mut(kind as usize) {
            out.extend(inbox.extract_if(.., |k| from.contains(k.sender())));
        }
        check_drained(&self.limits(), self.id, &out[before..])
    }
}
