//! The Zenoh (1.x) transport: world ⇄ agents coordination and the agent → agents knowledge bus over
//! TCP, so tanks can live on other hosts (docs/architecture.md, "Zenoh"). The same traits, phases,
//! counts and checks as the iceoryx2 transport; only the medium differs.
//!
//! # Topology and keys (under the run's prefix `<p>`)
//!
//! | key | payload | who puts → who subscribes |
//! |---|---|---|
//! | `<p>/coord/agent_<i>` | [`WorldMsg`] | world → agent i |
//! | `<p>/replies/agent_<i>` | [`AgentMsg`] | agent i → world (`<p>/replies/*`) |
//! | `<p>/knowledge/<kind>/agent_<j>` | one knowledge message of agent j | agent j → every other agent (`<p>/knowledge/*/*`) |
//! | `<p>/knowledge/answers/agent_<i>/agent_<j>` | eTL answer of j to asker i | agent j → agent i only |
//! | `<p>/alive/<role>/v<protocol>/c<config digest>` | liveliness token | every process → every process |
//!
//! The world's session is a Zenoh *router* listening on `transport.zenoh.listen`; every tank is a
//! client that connects to it and to nothing else: multicast and gossip scouting are off,
//! so discovery is the one configured endpoint. Every message of a run therefore passes the world's
//! router, in order per link, with reliable delivery and blocking congestion control: a tank's knowledge
//! put before its reply reaches every peer's queue before the world's next message does, which is the
//! guarantee the drivers' phases rest on (the iceoryx2 transport has it from shared memory). A drain
//! that finds another count than announced still fails loudly in the driver.
//!
//! Payloads travel as [`wire`] frames (little-endian, field by field, with the protocol version);
//! every frame is decoded with its length checked and then checked field by field
//! ([`s2es_common::checks`]) as the iceoryx2 transport checks samples. The sender is the one its key names;
//! a message that names another is refused.
//!
//! # Trust
//!
//! Links are TLS with mutual authentication against the run's own certificate authority, and the
//! router lets each tank publish only on its own keys ([`tls`]); `transport.zenoh.insecure` makes
//! them plain TCP, for debugging.
//!
//! # Readiness, liveness, version
//!
//! Every process declares its subscribers and publishers first, then its liveliness token
//! `<p>/alive/<role>/v<PROTOCOL_VERSION>/c<digest of the run configuration it read>`. The world waits
//! (bounded by the timeout of silence) until every agent's token is there, so every subscriber is known
//! to the router before the Hello round. A token of another protocol version, or of another
//! configuration, is refused at once, naming the process and both versions (digests). A killed process's
//! token goes when its TCP link closes; a host that became unreachable loses its tokens when the
//! Zenoh lease runs out, set to the timeout, so a vanished peer is named within about the timeout.

use std::time::{Duration, Instant};

use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::sample::Sample;

use s2es_common::messages::{AgentMsg, WorldMsg};
use s2es_common::names::agent_name;
use s2es_transport::{Bounds, Slots, TransportError, WorldBackend, WorldLink, millis, wait_ready, world_round};

mod agent;
pub mod pingpong;
mod presence;
mod session;
#[cfg(test)]
mod tests;
pub mod tls;
mod wire;

pub use agent::{ZenohAgent, ZenohBus, ZenohLink};
use presence::{Presence, Seen};
use session::{Inbox, WAIT_SLICE, open_session, publisher, put, sender_of, subscribe};
pub use session::{RUNTIME_ENV, TANK_RUNTIME, WORLD, ZenohConfig, settle_tank_runtime};

// ---------------------------------------------------------------------------------------------------
// The world.

/// The world's end of coordination over Zenoh (`WorldLink`).
pub struct ZenohWorld {
    cfg: ZenohConfig,
    coord: Vec<Publisher<'static>>,
    replies: Inbox,
    presence: Presence,
    slots: Slots,
    /// A reply a pause received, for the next collect.
    pending: Option<Sample>,
    frame: Vec<u8>,
    _token: LivelinessToken,
    _session: Session,
}

impl ZenohWorld {
    /// Listen, declare every port, and wait until every agent's token is there (bounded by the
    /// timeout of silence: each agent that arrives restarts it).
    pub fn create(cfg: &ZenohConfig) -> Result<ZenohWorld, TransportError> {
        let n = cfg.agents;
        let session = open_session(cfg, WORLD)?;
        let replies = subscribe(&session, cfg.key("replies/*"), 2 * n + 8)?;
        let coord = (0..n)
            .map(|i| publisher(&session, cfg.key(&format!("coord/{}", agent_name(i)))))
            .collect::<Result<Vec<_>, _>>()?;
        let presence = Presence::watch(&session, cfg, WORLD)?;
        let token = Presence::declare(&session, cfg, WORLD)?;
        let mut world = ZenohWorld {
            cfg: cfg.clone(),
            coord,
            replies,
            presence,
            slots: Slots::new(n),
            pending: None,
            frame: Vec::new(),
            _token: token,
            _session: session,
        };
        wait_ready(&mut world)?;
        Ok(world)
    }

    fn state(&self, i: usize) -> Option<Seen> {
        self.presence.state(&agent_name(i))
    }

    fn alive(&self, among: impl Iterator<Item = usize>) -> impl Iterator<Item = usize> {
        among.filter(|&i| matches!(self.state(i), Some(Seen::Alive(_))))
    }

    fn put_round(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError> {
        for (m, p) in msgs.iter().zip(&self.coord) {
            wire::encode_world(m, self.cfg.version, &mut self.frame);
            put(p, &self.frame)?;
        }
        Ok(())
    }

    /// A reply, from the key of the agent it names.
    fn accept(&mut self, msgs: &[WorldMsg], s: &Sample) -> Result<(), TransportError> {
        let key = s.key_expr().as_str();
        let Some(from) = sender_of(key, self.cfg.agents) else {
            return Err(TransportError::Protocol(format!("the world got a reply on {key}, not a tank's key")));
        };
        let r = wire::decode_reply(&s.payload().to_bytes(), self.cfg.version).map_err(|reason| {
            TransportError::Rejected { receiver: WORLD.into(), sender: agent_name(from), kind: "a reply", reason }
        })?;
        self.slots.accept(&self.cfg.checks(), from, msgs, &r)
    }
}

impl WorldBackend for ZenohWorld {
    fn agents(&self) -> usize {
        self.cfg.agents
    }
    fn bounds(&self) -> Bounds {
        Bounds { timeout: self.cfg.timeout, stall: self.cfg.stall }
    }
    fn slots(&self) -> &Slots {
        &self.slots
    }
    fn slots_mut(&mut self) -> &mut Slots {
        &mut self.slots
    }
    /// Every agent's token is there, of this protocol version.
    fn connected(&mut self) -> Result<(usize, bool), TransportError> {
        self.presence.update();
        for i in 0..self.cfg.agents {
            self.presence.check(&agent_name(i))?;
        }
        let alive = self.alive(0..self.cfg.agents).count();
        Ok((alive, alive == self.cfg.agents))
    }
    fn not_ready(&mut self, waited: Duration) -> TransportError {
        let missing = (0..self.cfg.agents).find(|&i| self.state(i).is_none()).unwrap_or(0);
        TransportError::Timeout { who: agent_name(missing), waited_ms: millis(waited) }
    }
    fn pause_ready(&mut self) {
        self.presence.wait(WAIT_SLICE);
    }
    fn deliver(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError> {
        self.put_round(msgs)
    }
    fn collect(&mut self, msgs: &[WorldMsg], _moved_only: bool) -> Result<usize, TransportError> {
        let mut got = 0;
        if let Some(s) = self.pending.take() {
            self.accept(msgs, &s)?;
            got += 1;
        }
        while let Ok(Some(s)) = self.replies.try_recv() {
            self.accept(msgs, &s)?;
            got += 1;
        }
        Ok(got)
    }
    fn first_dead(&mut self, missing: &[usize]) -> Option<usize> {
        self.presence.update();
        missing.iter().copied().find(|&i| self.state(i) == Some(Seen::Gone))
    }
    fn all_alive(&mut self, missing: &[usize]) -> bool {
        self.alive(missing.iter().copied()).count() == missing.len()
    }
    fn pause(&mut self, _quiet_since: Instant) -> Result<bool, TransportError> {
        if let Ok(Some(s)) = self.replies.recv_timeout(WAIT_SLICE) {
            self.pending = Some(s);
        }
        Ok(false)
    }
}

impl WorldLink for ZenohWorld {
    fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError> {
        world_round(self, msgs, replies)
    }
}
