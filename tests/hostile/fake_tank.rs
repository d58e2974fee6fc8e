//! `fake-tank`: a hostile tank for the end-to-end tests. It joins a prepared run as tank `--id` and
//! behaves exactly like a real tank (the real driver over the real transport), except that it sets one
//! field of the first message of one kind it sends: `--corrupt KIND.FIELD=VALUE`, KIND one of
//! `augmented`, `regular`, `inquiry`, `answer`, `episode`, `reply`; e.g. `augmented.y=NaN`,
//! `reply.action=9`. Not part of the product: it exists to show that receivers refuse such messages.

use s2es_agent::driver::{AgentDriver, serve};
use s2es_common::config::build::from_run_dir;
use s2es_common::names::namespace_for;
use s2es_common::{AgentMsg, Knowledge, KnowledgeKind, Senders, WorldMsg};
use s2es_iox::{IoxAgent, IoxConfig};
use s2es_transport::{AgentLink, KnowledgeBus, TransportError};
use std::path::PathBuf;

/// One field to overwrite, once.
#[derive(Clone)]
struct Corruption {
    kind: String,
    field: String,
    value: String,
    done: bool,
}

impl Corruption {
    fn parse(spec: &str) -> Result<Corruption, String> {
        let (target, value) = spec.split_once('=').ok_or("expected KIND.FIELD=VALUE")?;
        let (kind, field) = target.split_once('.').ok_or("expected KIND.FIELD=VALUE")?;
        Ok(Corruption { kind: kind.into(), field: field.into(), value: value.into(), done: false })
    }

    fn f32(&self) -> f32 {
        self.value.parse().unwrap_or_else(|_| panic!("{}: not a number", self.value))
    }
    fn int(&self) -> u64 {
        self.value.parse().unwrap_or_else(|_| panic!("{}: not an integer", self.value))
    }

    /// Whether this corruption is still to be applied to a message of `kind`.
    fn due(&self, kind: &str) -> bool {
        !self.done && self.kind == kind
    }

    fn knowledge(&mut self, k: &Knowledge) -> Knowledge {
        let kind = match k.kind() {
            KnowledgeKind::Augmented => "augmented",
            KnowledgeKind::Regular => "regular",
            KnowledgeKind::Inquiry => "inquiry",
            KnowledgeKind::Answer => "answer",
            KnowledgeKind::Episode => "episode",
        };
        if !self.due(kind) {
            return k.clone();
        }
        self.done = true;
        let mut k = k.clone();
        let (f, i) = (self.f32(), || self.int());
        match (&mut k, self.field.as_str()) {
            (Knowledge::Augmented(m), "sender") => m.sender = i() as u32,
            (Knowledge::Augmented(m), "y") => m.y = f,
            (Knowledge::Augmented(m), "q") => m.q = f,
            (Knowledge::Augmented(m), "action") => m.action = i() as u8,
            (Knowledge::Augmented(m), "obs") => m.obs[3] = f,
            (Knowledge::Regular(m), "sender") => m.sender = i() as u32,
            (Knowledge::Regular(m), "reward") => m.reward = f,
            (Knowledge::Regular(m), "action") => m.action = i() as u8,
            (Knowledge::Regular(m), "next_obs") => m.next_obs[0] = f,
            (Knowledge::Inquiry(m), "valid") => m.valid = i() as u8,
            (Knowledge::Inquiry(m), "obs") => m.obs[0] = f,
            (Knowledge::Answer(m), "action") => m.action = i() as u8,
            (Knowledge::Answer(m), "q") => m.q = f,
            (Knowledge::Episode(e), "reward") => e[0].reward = f,
            (Knowledge::Episode(e), "sender") => e.iter_mut().for_each(|m| m.sender = i() as u32),
            _ => panic!("fake-tank cannot corrupt {}.{}", self.kind, self.field),
        }
        k
    }
}

/// The real bus, with one message corrupted on its way out.
struct HostileBus<'a, B> {
    inner: &'a mut B,
    corrupt: Corruption,
}

impl<B: KnowledgeBus> KnowledgeBus for HostileBus<'_, B> {
    fn publish(&mut self, msg: &Knowledge) -> Result<usize, TransportError> {
        let msg = self.corrupt.knowledge(msg);
        self.inner.publish(&msg)
    }
    fn send_to(&mut self, peer: usize, msg: &Knowledge) -> Result<(), TransportError> {
        let msg = self.corrupt.knowledge(msg);
        self.inner.send_to(peer, &msg)
    }
    fn drain(&mut self, kind: KnowledgeKind, from: &Senders, out: &mut Vec<Knowledge>) -> Result<(), TransportError> {
        self.inner.drain(kind, from, out)
    }
}

/// The real link, with one reply that acts corrupted.
struct HostileLink<'a, L> {
    inner: &'a mut L,
    corrupt: Corruption,
}

impl<L: AgentLink> AgentLink for HostileLink<'_, L> {
    fn recv(&mut self) -> Result<WorldMsg, TransportError> {
        self.inner.recv()
    }
    fn reply(&mut self, msg: &AgentMsg) -> Result<(), TransportError> {
        let mut msg = *msg;
        // The first reply that carries an action.
        if self.corrupt.due("reply") && msg.action != s2es_common::NO_ACTION {
            self.corrupt.done = true;
            match self.corrupt.field.as_str() {
                "action" => msg.action = self.corrupt.int() as u8,
                "communications" => msg.communications = self.corrupt.int() as u32,
                other => panic!("fake-tank cannot corrupt reply.{other}"),
            }
        }
        self.inner.reply(&msg)
    }
    fn farewell(&mut self) {
        self.inner.farewell()
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut run, mut id, mut corrupt) = (None, None, None);
    while let Some(flag) = args.next() {
        let value = args.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--run" => run = Some(PathBuf::from(value)),
            "--id" => id = Some(value.parse::<usize>().expect("--id is a number")),
            "--corrupt" => corrupt = Some(Corruption::parse(&value).expect("--corrupt KIND.FIELD=VALUE")),
            other => panic!("unknown flag {other}"),
        }
    }
    let (run, id, corrupt) = (run.expect("--run"), id.expect("--id"), corrupt.expect("--corrupt"));
    let cfg = from_run_dir(&run).expect("the run folder's config.toml");
    let mut iox = IoxAgent::create(&IoxConfig::from_run(&cfg, namespace_for(&run)), id).expect("joins the run");
    let mut driver = AgentDriver::new(&cfg, id, &run).expect("a driver");
    let (link, bus) = iox.split();
    let mut link = HostileLink { inner: link, corrupt: corrupt.clone() };
    let mut bus = HostileBus { inner: bus, corrupt };
    // The run is expected to stop: a peer or the world refuses what this tank sent.
    if let Err(e) = serve(&mut driver, &mut link, &mut bus) {
        eprintln!("fake-tank {id}: stopped: {e}");
    }
}
