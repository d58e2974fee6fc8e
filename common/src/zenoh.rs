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
//! | `<p>/alive/<role>/v<protocol>` | liveliness token | every process → every process |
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
//! ([`crate::checks`]) as the iceoryx2 transport checks samples. The sender is the one its key names;
//! a message that names another is refused.
//!
//! # Readiness, liveness, version
//!
//! Every process declares its subscribers and publishers first, then its liveliness token
//! `<p>/alive/<role>/v<PROTOCOL_VERSION>`. The world waits (bounded by the timeout of silence) until
//! every agent's token is there, so every subscriber is known to the router before the Hello round. A
//! token of another protocol version is refused at once, naming both versions. A killed process's
//! token goes when its TCP link closes; a host that became unreachable loses its tokens when the
//! Zenoh lease runs out, set to the timeout, so a vanished peer is named within about the timeout.

use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::checks::Limits;
use crate::config::{Config, ZenohSettings};
use crate::messages::{AgentMsg, PROTOCOL_VERSION, WorldMsg};
use crate::transport::{ReplyWait, TransportError, WorldLink, accept_reply, millis, patient};

mod agent;
#[cfg(test)]
mod tests;
mod wire;

pub use agent::{ZenohAgent, ZenohBus, ZenohLink};

/// How often a waiting side looks at its peers' liveliness while nothing arrives.
const LIVENESS_EVERY: Duration = Duration::from_millis(50);
/// An agent waits this many timeouts for its next world message (the world names a silent agent first).
const AGENT_PATIENCE: u32 = 2;
/// Zenoh's lease bounds, ms: a lease is the timeout within these. (Half the timeout declared live
/// but starved processes dead on a machine under a load of 40: a lease is a time bound, not a pid.)
const LEASE_MS: (u64, u64) = (250, 60_000);

/// The role names of the tokens and errors: `world`, `agent_<i>`.
pub const WORLD: &str = "world";

fn agent_name(i: usize) -> String {
    crate::Role::Agent(i).to_string()
}

/// How the Zenoh transport of one run is set up; every process of the run derives the same.
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohConfig {
    /// Key-expression prefix of the run (`transport.zenoh.prefix`, or the one derived from the run folder).
    pub prefix: String,
    pub agents: usize,
    /// The world's endpoint.
    pub listen: String,
    /// What tanks connect to.
    pub connect: String,
    /// Bound on the silence of a peer not known alive, and the Zenoh lease.
    pub timeout: Duration,
    /// A live but silent peer fails the wait after this; `None`: wait as long as it takes.
    pub stall: Option<Duration>,
    pub limits: Limits,
    /// The protocol version this process speaks (always [`PROTOCOL_VERSION`] outside tests).
    pub version: u32,
}

impl ZenohConfig {
    pub fn from_run(cfg: &Config, run_dir: &Path) -> ZenohConfig {
        let z = &cfg.transport.zenoh;
        ZenohConfig {
            prefix: if z.prefix.is_empty() { ZenohSettings::derived_prefix(run_dir) } else { z.prefix.clone() },
            agents: cfg.run.agents as usize,
            listen: z.listen.clone(),
            connect: z.connect_endpoint(),
            timeout: Duration::from_millis(cfg.transport.timeout_ms),
            stall: (cfg.transport.stall_ms > 0).then(|| Duration::from_millis(cfg.transport.stall_ms)),
            limits: Limits::of_run(cfg),
            version: PROTOCOL_VERSION,
        }
    }

    fn checks(&self) -> Limits {
        Limits { agents: self.agents, ..self.limits }
    }

    fn key(&self, rest: &str) -> String {
        format!("{}/{rest}", self.prefix)
    }

    fn lease_ms(&self) -> u64 {
        (self.timeout.as_millis() as u64).clamp(LEASE_MS.0, LEASE_MS.1)
    }
}

fn mw(what: impl std::fmt::Display) -> TransportError {
    TransportError::Middleware(format!("zenoh: {what}"))
}

/// A Zenoh session: the world's router, or a tank's client. A setting Zenoh refuses, an
/// endpoint it cannot listen on and a world it cannot reach within the timeout are all
/// [`TransportError::Unusable`]: nothing ran yet.
fn open_session(cfg: &ZenohConfig, world: bool) -> Result<Session, TransportError> {
    let mut z = zenoh::Config::default();
    let mode = if world { "router" } else { "client" };
    let (listen, connect) =
        if world { (vec![cfg.listen.clone()], vec![]) } else { (vec![], vec![cfg.connect.clone()]) };
    let json = |v: &Vec<String>| serde_json::to_string(v).unwrap_or_default();
    let settings = [
        ("mode", format!("{mode:?}")),
        ("listen/endpoints", json(&listen)),
        ("connect/endpoints", json(&connect)),
        ("connect/timeout_ms", cfg.timeout.as_millis().to_string()),
        ("connect/exit_on_failure", "true".into()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("transport/link/tx/lease", cfg.lease_ms().to_string()),
        ("transport/link/tx/keep_alive", "4".into()),
    ];
    for (key, value) in settings {
        z.insert_json5(key, &value).map_err(|e| TransportError::Unusable(format!("zenoh {key} = {value}: {e}")))?;
    }
    zenoh::open(z).wait().map_err(|e| {
        let what = if world {
            format!("the world cannot listen on {}", cfg.listen)
        } else {
            format!("cannot reach the world at {} within {} ms", cfg.connect, cfg.timeout.as_millis())
        };
        TransportError::Unusable(format!("{what}: {}", one_line(&e.to_string())))
    })
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

type Inbox = Subscriber<FifoChannelHandler<Sample>>;

fn subscribe(session: &Session, key: String, capacity: usize) -> Result<Inbox, TransportError> {
    session
        .declare_subscriber(key.clone())
        .with(FifoChannel::new(capacity))
        .wait()
        .map_err(|e| mw(format!("cannot subscribe to {key}: {e}")))
}

/// Reliable (the default), blocking instead of dropping on congestion, sent at once, and to other
/// processes only (an agent's own subscriber matches its own broadcast key).
fn publisher(session: &Session, key: String) -> Result<Publisher<'static>, TransportError> {
    session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Block)
        .express(true)
        .allowed_destination(Locality::Remote)
        .wait()
        .map_err(|e| mw(format!("cannot publish on {key}: {e}")))
}

fn put(p: &Publisher<'_>, frame: &[u8]) -> Result<(), TransportError> {
    p.put(frame.to_vec()).wait().map_err(|e| mw(format!("put on {}: {e}", p.key_expr())))
}

/// The agent id a key's last chunk names (`agent_<j>`), if it is one of the run's.
fn sender_of(key: &str, agents: usize) -> Option<usize> {
    let id = key.rsplit('/').next()?.strip_prefix("agent_")?;
    id.parse::<usize>().ok().filter(|&j| j < agents && id == j.to_string())
}

/// What the liveliness tokens of a run say about a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    Alive(u32),
    /// Its token was there and went: the process exited, was killed, or its host is unreachable.
    Gone,
}

/// Every process's liveliness token of the run, as this process has seen them.
struct Presence {
    sub: Inbox,
    prefix: String,
    seen: HashMap<String, Seen>,
    me: String,
    version: u32,
}

impl Presence {
    /// Watch every token of the run, those already there included.
    fn watch(session: &Session, cfg: &ZenohConfig, me: &str) -> Result<Presence, TransportError> {
        let prefix = cfg.key("alive");
        let sub = session
            .liveliness()
            .declare_subscriber(format!("{prefix}/**"))
            .history(true)
            .with(FifoChannel::new(4 * cfg.agents + 16))
            .wait()
            .map_err(|e| mw(format!("cannot watch {prefix}: {e}")))?;
        Ok(Presence { sub, prefix, seen: HashMap::new(), me: me.to_string(), version: cfg.version })
    }

    /// This process's own token; declared after everything else it declared, so a peer that sees
    /// it is known to the router with all of its ports.
    fn declare(session: &Session, cfg: &ZenohConfig, me: &str) -> Result<LivelinessToken, TransportError> {
        session
            .liveliness()
            .declare_token(cfg.key(&format!("alive/{me}/v{}", cfg.version)))
            .wait()
            .map_err(|e| mw(format!("cannot declare {me}'s token: {e}")))
    }

    fn note(&mut self, s: &Sample) {
        let key = s.key_expr().as_str();
        let Some((role, v)) = key.strip_prefix(&self.prefix).and_then(|r| r.trim_start_matches('/').split_once("/v"))
        else {
            return;
        };
        let Ok(version) = v.parse::<u32>() else { return };
        let state = match s.kind() {
            SampleKind::Put if self.seen.get(role) != Some(&Seen::Gone) => Seen::Alive(version),
            _ => Seen::Gone,
        };
        self.seen.insert(role.to_string(), state);
    }

    /// Take in every change so far.
    fn update(&mut self) {
        while let Ok(Some(s)) = self.sub.try_recv() {
            self.note(&s);
        }
    }

    /// Wait up to `d` for a change, then take in every change.
    fn wait(&mut self, d: Duration) {
        if let Ok(Some(s)) = self.sub.recv_timeout(d) {
            self.note(&s);
        }
        self.update();
    }

    fn state(&self, role: &str) -> Option<Seen> {
        self.seen.get(role).copied()
    }

    /// A role that speaks another protocol version is refused, naming both versions.
    fn check(&self, role: &str) -> Result<(), TransportError> {
        match self.state(role) {
            Some(Seen::Alive(v)) if v != self.version => Err(TransportError::Protocol(format!(
                "{role} speaks protocol {v}, {} speaks protocol {}",
                self.me, self.version
            ))),
            Some(Seen::Gone) => Err(TransportError::PeerDead { who: role.to_string() }),
            _ => Ok(()),
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// The world.

/// The world's end of coordination over Zenoh (`WorldLink`).
pub struct ZenohWorld {
    cfg: ZenohConfig,
    coord: Vec<Publisher<'static>>,
    replies: Inbox,
    presence: Presence,
    slots: Vec<Option<AgentMsg>>,
    frame: Vec<u8>,
    _token: LivelinessToken,
    _session: Session,
}

impl ZenohWorld {
    /// Listen, declare every port, and wait until every agent's token is there (bounded by the
    /// timeout of silence: each agent that arrives restarts it).
    pub fn create(cfg: &ZenohConfig) -> Result<ZenohWorld, TransportError> {
        let n = cfg.agents;
        let session = open_session(cfg, true)?;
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
            slots: vec![None; n],
            frame: Vec::new(),
            _token: token,
            _session: session,
        };
        world.wait_ready()?;
        Ok(world)
    }

    fn wait_ready(&mut self) -> Result<(), TransportError> {
        let mut last_progress = Instant::now();
        let mut alive = 0;
        loop {
            self.presence.update();
            for i in 0..self.cfg.agents {
                self.presence.check(&agent_name(i))?;
            }
            let now = self.alive(0..self.cfg.agents).count();
            if now == self.cfg.agents {
                return Ok(());
            }
            if now > alive {
                alive = now;
                last_progress = Instant::now();
            }
            let quiet = last_progress.elapsed();
            if quiet >= self.cfg.timeout {
                let missing = (0..self.cfg.agents).find(|&i| self.state(i).is_none()).unwrap_or(0);
                return Err(TransportError::Timeout { who: agent_name(missing), waited_ms: millis(quiet) });
            }
            self.presence.wait(LIVENESS_EVERY);
        }
    }

    fn state(&self, i: usize) -> Option<Seen> {
        self.presence.state(&agent_name(i))
    }

    fn alive(&self, among: impl Iterator<Item = usize>) -> impl Iterator<Item = usize> {
        among.filter(|&i| matches!(self.state(i), Some(Seen::Alive(_))))
    }

    fn missing(&self) -> impl Iterator<Item = usize> + '_ {
        self.slots.iter().enumerate().filter(|(_, s)| s.is_none()).map(|(i, _)| i)
    }

    /// The first gone agent among those that have not answered, if any.
    fn dead_among_missing(&mut self) -> Option<TransportError> {
        self.presence.update();
        let dead = self.missing().find(|&i| self.state(i) == Some(Seen::Gone))?;
        Some(TransportError::PeerDead { who: agent_name(dead) })
    }

    fn deliver(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError> {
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
        accept_reply(&self.cfg.checks(), from, msgs, &mut self.slots, &r)
    }
}

impl WorldLink for ZenohWorld {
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
        loop {
            while let Ok(Some(s)) = self.replies.try_recv() {
                self.accept(msgs, &s)?;
                got += 1;
                wait.progress();
            }
            if got == n {
                break;
            }
            if let Some(due) = wait.look() {
                if let Some(dead) = self.dead_among_missing() {
                    return Err(dead);
                }
                if due {
                    let all_alive = || self.alive(self.missing()).count() == self.missing().count();
                    wait.overdue(self.missing().next().unwrap_or(0), all_alive)?;
                }
            }
            if let Ok(Some(s)) = self.replies.recv_timeout(LIVENESS_EVERY) {
                self.accept(msgs, &s)?;
                got += 1;
                wait.progress();
            }
        }
        replies.extend(self.slots.iter().flatten());
        Ok(())
    }
}
