//! The agent driver: one tank running the phases of a time step (architecture.md) over the transport
//! traits, with its own traffic log. The same code serves the in-process runner and the agent process.

use crate::learner::{Decision, Experience, Learner, Target};
use s2es_common::config::Shared;
use s2es_common::records::{CsvWriter, RecordError, TrafficRow, files};
use s2es_common::transport::{AgentHandler, AgentLink, KnowledgeBus, TransportError};
use s2es_common::{
    AgentMsg, AugmentedExperience, Config, Knowledge, NO_ACTION, Observation, PROTOCOL_VERSION, Phase,
    RegularExperience, Role, WorldMsg,
};
use std::path::Path;

/// Why an agent stopped.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("{0}")]
    Transport(#[from] TransportError),
    #[error("{0}")]
    Record(#[from] RecordError),
    #[error("{who}: {what}")]
    Protocol { who: String, what: String },
    /// Fewer (or more) peer experiences than the world announced: never learn from a partial batch.
    #[error("{who}: episode {episode} step {step}: expected {expected} knowledge messages from peers, drained {got}")]
    Shortfall { who: String, episode: u32, step: u32, expected: u32, got: usize },
}

pub struct AgentDriver {
    me: usize,
    learner: Learner,
    shared: Shared,
    /// The observation acted on and its decision, until the outcome completes the transition.
    pending: Option<(Observation, Decision)>,
    /// The observation to act on once this step's learning is done.
    next: Option<(Observation, u8)>,
    /// This step's own experience, waiting for the learn phase.
    own: Option<Experience>,
    sent_this_phase: u32,
    episode_over: bool,
    inbox: Vec<Knowledge>,
    batch: Vec<(usize, Experience)>,
    sorted: Vec<Experience>,
    row: TrafficRow,
    log: CsvWriter,
}

impl AgentDriver {
    /// Tank `me`, writing `traffic/agent_<me>.csv` under `run_dir`.
    pub fn new(cfg: &Config, me: usize, run_dir: &Path) -> Result<AgentDriver, AgentError> {
        let log = CsvWriter::create(&run_dir.join(files::traffic(me)), &TrafficRow::header())?;
        let learner = Learner::new(cfg, me);
        Ok(AgentDriver {
            me,
            shared: learner.transfer().shared,
            learner,
            pending: None,
            next: None,
            own: None,
            sent_this_phase: 0,
            episode_over: false,
            inbox: Vec::new(),
            batch: Vec::new(),
            sorted: Vec::new(),
            row: TrafficRow::default(),
            log,
        })
    }

    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    fn who(&self) -> String {
        Role::Agent(self.me).to_string()
    }

    /// Handle one world message: the whole behaviour of a tank in one phase.
    pub fn on_message<B: KnowledgeBus + ?Sized>(&mut self, msg: &WorldMsg, bus: &mut B) -> Result<AgentMsg, AgentError> {
        self.row.coord_received += 1;
        self.row.coord_bytes_received += size_of::<WorldMsg>() as u64;
        let mut reply = AgentMsg::reply_to(self.me, msg);
        let phase = msg.phase().ok_or_else(|| self.protocol(format!("unknown phase {}", msg.phase)))?;
        let mut close = false;
        match phase {
            Phase::Hello => reply.version = PROTOCOL_VERSION,
            Phase::Act => {
                self.row.episode = msg.episode;
                self.episode_over = false;
                self.next = (msg.active != 0).then_some((msg.obs, msg.valid));
                reply.action = self.act(msg.episode);
            }
            Phase::Outcome => {
                let decision = self.outcome(msg);
                if self.shared == Shared::Nothing {
                    self.learn_own_only();
                    (reply.action, close) = self.act_or_close(msg.episode);
                } else {
                    self.sent_this_phase = match decision {
                        Some(d) => self.share(msg, d, bus)?,
                        None => 0,
                    };
                    reply.communications = self.sent_this_phase;
                    reply.packets = self.sent_this_phase;
                }
            }
            Phase::Learn => {
                self.learn_with_peers(msg, bus)?;
                (reply.action, close) = self.act_or_close(msg.episode);
            }
            Phase::Stop => self.log.flush()?,
        }
        self.row.coord_sent += 1;
        self.row.coord_bytes_sent += size_of::<AgentMsg>() as u64;
        if close {
            self.log.row(&self.row.csv())?;
            self.row = TrafficRow::default();
        }
        Ok(reply)
    }

    fn protocol(&self, what: String) -> AgentError {
        AgentError::Protocol { who: self.who(), what }
    }

    fn act(&mut self, episode: u32) -> u8 {
        match self.next.take() {
            Some((obs, valid)) => {
                let d = self.learner.decide(&obs, valid, episode);
                self.pending = Some((obs, d));
                d.action
            }
            None => NO_ACTION,
        }
    }

    /// After learning: act on the next observation, or close the episode's traffic row.
    fn act_or_close(&mut self, episode: u32) -> (u8, bool) {
        if self.episode_over { (NO_ACTION, true) } else { (self.act(episode), false) }
    }

    /// Complete the pending transition with the world's outcome; returns the decision it was made from.
    fn outcome(&mut self, msg: &WorldMsg) -> Option<Decision> {
        self.episode_over = msg.episode_over != 0;
        self.next = (msg.active != 0).then_some((msg.obs, msg.valid));
        let (obs, d) = self.pending.take()?;
        let e = self.learner.own_experience(&d, &obs, msg.reward, (&msg.obs, msg.valid), msg.terminated != 0, msg.truncated != 0);
        self.own = Some(if self.shared == Shared::Augmented {
            // Augmented: own y is fixed now, exactly what peers receive.
            Experience { target: Target::Fixed(self.learner.target(&e.target)), ..e }
        } else {
            e
        });
        Some(d)
    }

    /// The share phase: publish this step's experience if the trigger fires; returns sends made.
    fn share<B: KnowledgeBus + ?Sized>(&mut self, msg: &WorldMsg, decision: Decision, bus: &mut B) -> Result<u32, AgentError> {
        let own = self.own.expect("an outcome with a decision forms an experience");
        if !self.learner.should_share(&decision, msg.episode) {
            return Ok(0);
        }
        let knowledge = match (self.shared, own.target) {
            (Shared::Augmented, Target::Fixed(y)) => Knowledge::Augmented(AugmentedExperience {
                sender: self.me as u32,
                episode: msg.episode,
                step: msg.step,
                y,
                q: decision.q[decision.action as usize],
                has_q: 1,
                action: own.action,
                _pad: [0; 2],
                obs: own.obs,
            }),
            (Shared::Regular, Target::Bootstrap { reward, next_obs, next_valid, terminal }) => {
                Knowledge::Regular(RegularExperience {
                    sender: self.me as u32,
                    episode: msg.episode,
                    step: msg.step,
                    reward,
                    action: own.action,
                    next_valid,
                    terminal: terminal as u8,
                    _pad: 0,
                    obs: own.obs,
                    next_obs,
                })
            }
            _ => unreachable!("own experiences take the form of what is shared"),
        };
        let reached = bus.publish(&knowledge)?;
        let c = self.row.kind_mut(knowledge.kind());
        c.sent += 1;
        c.packets += knowledge.packets() as u64;
        c.deliveries += reached as u64;
        c.bytes_sent += knowledge.bytes() as u64;
        Ok(1)
    }

    fn learn_own_only(&mut self) {
        let own = self.own.take();
        self.learner.learn(own.as_slice());
    }

    /// The learn phase: drain every peer's experience of this step, check the count the world
    /// announced, order the batch by sender id and take one learning step.
    fn learn_with_peers<B: KnowledgeBus + ?Sized>(&mut self, msg: &WorldMsg, bus: &mut B) -> Result<(), AgentError> {
        self.inbox.clear();
        bus.drain(&mut self.inbox)?;
        let expected = msg.knowledge.saturating_sub(std::mem::take(&mut self.sent_this_phase));
        if self.inbox.len() != expected as usize {
            return Err(AgentError::Shortfall {
                who: self.who(),
                episode: msg.episode,
                step: msg.step,
                expected,
                got: self.inbox.len(),
            });
        }
        self.batch.clear();
        self.batch.extend(self.own.take().map(|e| (self.me, e)));
        for k in &self.inbox {
            let (episode, step) = match k {
                Knowledge::Augmented(m) => (m.episode, m.step),
                Knowledge::Regular(m) => (m.episode, m.step),
            };
            if (episode, step) != (msg.episode, msg.step) {
                return Err(self.protocol(format!(
                    "received agent_{}'s experience of episode {episode} step {step} during episode {} step {}",
                    k.sender(),
                    msg.episode,
                    msg.step
                )));
            }
            let c = self.row.kind_mut(k.kind());
            c.received += 1;
            c.bytes_received += k.bytes() as u64;
            self.batch.push((k.sender(), Experience::from_knowledge(k)));
        }
        // Sender order makes the batch, and so the result, independent of arrival order.
        self.batch.sort_by_key(|(sender, _)| *sender);
        for k in &self.inbox {
            if let Knowledge::Augmented(m) = k {
                if m.has_q != 0 {
                    self.learner.note_peer_q(k.sender(), m.q);
                }
            }
        }
        self.sorted.clear();
        self.sorted.extend(self.batch.iter().map(|(_, e)| *e));
        self.learner.learn(&self.sorted);
        Ok(())
    }
}

impl AgentHandler for AgentDriver {
    fn handle(&mut self, msg: &WorldMsg, bus: &mut dyn KnowledgeBus) -> Result<AgentMsg, String> {
        self.on_message(msg, bus).map_err(|e| e.to_string())
    }
}

/// The agent process's loop: answer the world until it says stop.
pub fn serve<L: AgentLink, B: KnowledgeBus>(driver: &mut AgentDriver, link: &mut L, bus: &mut B) -> Result<(), AgentError> {
    loop {
        let msg = link.recv()?;
        let reply = driver.on_message(&msg, bus)?;
        link.reply(&reply)?;
        if msg.phase() == Some(Phase::Stop) {
            return Ok(());
        }
    }
}
