//! The agent driver: one tank running the phases of a time step (docs/architecture.md) over the
//! transport traits, with its own traffic log. The same code serves the in-process runner and the agent
//! process.
//!
//! The driver is a state machine: each [`State`] accepts the phases listed in its handler and returns
//! the next state; any other phase is a protocol error naming the state. A tank's life within an
//! episode is `Idle → (Asked →) Acted → (Shared →) Acted … → (Ended →) Idle`, one time step per lap.

use crate::checkpoint::{checkpoint_dir, encode_network};
use crate::learner::{Decision, Experience, Learner, Target};
use s2es_common::bounded;
use s2es_common::config::{EtlConfig, Shared};
use s2es_common::csvfile::CsvWriter;
use s2es_common::failure::{Failure, What};
use s2es_common::files;
use s2es_common::names::Tank;
use s2es_common::profile::{Activity, Profile};
use s2es_common::records::{RecordError, TrafficRow};
use s2es_common::schedule::Schedule;
use s2es_common::{
    AgentMsg, Answer, AugmentedExperience, Config, EndKind, Inquiry, Knowledge, KnowledgeKind, Observation,
    PROTOCOL_VERSION, Phase, RegularExperience, Role, WorldMsg, is_valid,
};
use s2es_transport::{AgentHandler, AgentLink, KnowledgeBus, TransportError};
use std::path::{Path, PathBuf};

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

impl AgentError {
    /// The cause as a record, as tank `me` saw it.
    pub fn failure(&self, me: &str) -> Failure {
        let (who, what) = match self {
            AgentError::Transport(e) => return e.failure(me),
            AgentError::Record(_) => (me, What::Io),
            AgentError::Protocol { who, .. } | AgentError::Shortfall { who, .. } => (who.as_str(), What::Protocol),
        };
        Failure::new(who, what, self, me)
    }
}

/// Where a tank is between two world messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum State {
    /// Started, before the handshake: accepts Hello.
    New,
    /// Between episodes (or before the first): accepts Probe, Start, Stop.
    Idle,
    /// Acted on the observation with this decision (None: off the field, or advised to wait) and
    /// waits for the step's outcome; with advice, the step's Advise and Decide rounds come first.
    Acted(Option<(Observation, Decision)>),
    /// eTL: asked its peers about this observation (valid mask beside it); acts in the Decide round.
    Asked { obs: Observation, valid: u8 },
    /// Published this step's experience (or not) and waits to learn from its peers'.
    Shared(Sharing),
    /// Episode sharing: the episode is over and was shared (`sent` = 1) or not; waits for the peers'.
    Ended { sent: u32 },
    /// Told to stop: accepts nothing.
    Stopped,
}

/// What a tank holds between sharing its experience and learning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sharing {
    own: Option<Experience>,
    /// Experiences this tank published in the share phase (0 or 1).
    sent: u32,
    /// The observation to act on after learning (None: off the field).
    next: Option<(Observation, u8)>,
    episode_over: bool,
}

impl State {
    /// Within an episode: a round that leaves it for Idle closes the episode's traffic row.
    fn in_episode(&self) -> bool {
        !matches!(self, State::New | State::Idle | State::Stopped)
    }

    fn name(&self) -> &'static str {
        match self {
            State::New => "new",
            State::Idle => "idle",
            State::Acted(_) => "acted",
            State::Asked { .. } => "asked",
            State::Shared(_) => "shared",
            State::Ended { .. } => "ended",
            State::Stopped => "stopped",
        }
    }
}

pub struct AgentDriver {
    me: usize,
    learner: Learner,
    shared: Shared,
    /// eTL settings, when the run advises.
    advice: Option<EtlConfig>,
    /// The phases of a step, as the world runs them.
    schedule: Schedule,
    state: State,
    /// (episode, step) of the step under way: the world's messages must name it.
    at: (u32, u32),
    /// Episode sharing: this episode's own transitions, and whether the tank reached the target.
    episode_log: Vec<RegularExperience>,
    succeeded: bool,
    inbox: Vec<Knowledge>,
    sorted: Vec<Experience>,
    row: TrafficRow,
    log: CsvWriter<TrafficRow>,
    /// This tank's checkpoint folder and the episodes after which it saves its network.
    checkpoints: (PathBuf, Vec<u32>),
    /// `records.shares`: the experiences this tank shared, by the end of their transition; written
    /// to `logs/agent_<me>.shares.json` when it is told to stop.
    shares: Option<(PathBuf, Shares)>,
    pub profile: Profile,
}

/// Experiences a tank shared, by how the shared transition ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Shares {
    pub shared: u64,
    /// Reached the target.
    pub success: u64,
    pub mine: u64,
    pub collision: u64,
    /// Cut by the step limit (truncated, not terminal).
    pub timeout: u64,
}

impl AgentDriver {
    /// Tank `me`, writing `traffic/agent_<me>.csv` (or `.csv.gz`, `records.traffic`) under `run_dir`.
    pub fn new(cfg: &Config, me: usize, run_dir: &Path) -> Result<AgentDriver, AgentError> {
        let log = CsvWriter::create_as(&run_dir.join(files::traffic(me)), cfg.records.traffic)?;
        let learner = Learner::new(cfg, me);
        Ok(AgentDriver {
            me,
            shared: learner.transfer().shared,
            learner,
            advice: cfg.advising().then(|| cfg.etl.clone()),
            schedule: Schedule::of(cfg),
            state: State::New,
            at: (0, 0),
            episode_log: Vec::new(),
            succeeded: false,
            inbox: Vec::new(),
            sorted: Vec::new(),
            row: TrafficRow::default(),
            log,
            checkpoints: (checkpoint_dir(run_dir, me), cfg.checkpoint_episodes()),
            shares: cfg
                .records
                .shares
                .then(|| (run_dir.join(files::shares(&Role::Agent(me).to_string())), Shares::default())),
            profile: Profile::new(cfg.transport.profile),
        })
    }

    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// The episode under way (the last one the world named).
    pub fn episode(&self) -> u32 {
        self.at.0
    }

    fn who(&self) -> String {
        Role::Agent(self.me).to_string()
    }

    /// Handle one world message: the whole behaviour of a tank in one phase, every phase through the
    /// one table of [`AgentDriver::handle`].
    pub fn on_message<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        bus: &mut B,
    ) -> Result<AgentMsg, AgentError> {
        let mut reply = AgentMsg::reply_to(self.me, msg);
        let phase = msg.phase().ok_or_else(|| self.protocol(format!("unknown phase {}", msg.phase)))?;
        // On an error the tank stays stopped: the run is over.
        let state = std::mem::replace(&mut self.state, State::Stopped);
        let closes = state.in_episode();
        let mut next = self.handle(&state, phase, msg, bus, &mut reply)?;
        if phase == Phase::Probe {
            // Timing only: counted nowhere.
            self.state = next;
            return Ok(reply);
        }
        let close = closes && next == State::Idle;
        self.row.coord_received += 1;
        self.row.coord_bytes_received += size_of::<WorldMsg>() as u64;
        self.row.coord_sent += 1;
        self.row.coord_bytes_sent += size_of::<AgentMsg>() as u64;
        if close {
            let t = self.profile.start();
            self.save_checkpoint(self.row.episode + 1)?;
            self.log.row(&self.row)?;
            self.row = TrafficRow::default();
            self.profile.stop(Activity::Records, t);
        }
        if msg.starts_next != 0 {
            // The closing round starts the next episode too: Idle's Start on the same message (any
            // other state refuses it: the episode is not over).
            let start = WorldMsg { episode: msg.episode + 1, ..*msg };
            next = self.handle(&next, Phase::Start, &start, bus, &mut reply)?;
        }
        self.state = next;
        Ok(reply)
    }

    /// The state's handler of `phase`; a phase the state does not accept is a protocol error.
    fn handle<B: KnowledgeBus + ?Sized>(
        &mut self,
        state: &State,
        phase: Phase,
        msg: &WorldMsg,
        bus: &mut B,
        reply: &mut AgentMsg,
    ) -> Result<State, AgentError> {
        if !matches!(phase, Phase::Hello | Phase::Start | Phase::Probe | Phase::Stop) {
            self.check_stamp(state, msg)?;
        }
        match (state, phase) {
            (State::Stopped, _) => Err(self.refused(state, phase)),
            (_, Phase::Stop) => {
                self.log.flush()?;
                if let Some((path, shares)) = &self.shares {
                    let json = serde_json::to_string(shares).expect("counts serialize");
                    bounded::write_file(path, json).map_err(|source| RecordError { path: path.clone(), source })?;
                }
                Ok(State::Stopped)
            }
            (State::New, Phase::Hello) => {
                reply.version = PROTOCOL_VERSION;
                self.save_checkpoint(0)?;
                Ok(State::Idle)
            }
            (State::Idle, Phase::Probe) => Ok(State::Idle),
            (State::Idle, Phase::Start) => self.start(msg.episode, msg, bus, reply),
            (State::Acted(pending), Phase::Outcome) => self.outcome(pending.as_ref(), msg, bus, reply),
            (State::Acted(_) | State::Asked { .. }, Phase::Advise) => {
                self.answer(msg, own_sends(state), bus, reply)?;
                Ok(*state)
            }
            (State::Acted(_), Phase::Decide) => {
                // Nobody answers a tank that did not ask: the world must announce none.
                self.drain_checked(msg, KnowledgeKind::Answer, msg.knowledge, Some(msg.step), bus)?;
                Ok(*state)
            }
            (State::Asked { obs, valid }, Phase::Decide) => {
                let d = self.decide_with_advice(msg, *obs, *valid, bus)?;
                reply.action = d.action;
                Ok(State::Acted(Some((*obs, d))))
            }
            (State::Shared(s), Phase::Learn) => {
                self.learn_with_peers(msg, s, bus)?;
                self.ready(msg.episode, msg.step + 1, s.next, s.episode_over, bus, reply)
            }
            (State::Ended { sent }, Phase::EpisodeEnd) => {
                self.replay_episodes(msg, *sent, bus)?;
                Ok(State::Idle)
            }
            _ => Err(self.refused(state, phase)),
        }
    }

    fn refused(&self, state: &State, phase: Phase) -> AgentError {
        self.protocol(format!("a {phase:?} message while {}", state.name()))
    }

    /// A message of the step under way names its episode and step (an episode's end, its episode).
    fn check_stamp(&self, state: &State, msg: &WorldMsg) -> Result<(), AgentError> {
        let ok = match state {
            State::Ended { .. } => msg.episode == self.at.0,
            _ => (msg.episode, msg.step) == self.at,
        };
        if ok {
            Ok(())
        } else {
            Err(self.protocol(format!(
                "a message of episode {} step {} during episode {} step {}",
                msg.episode, msg.step, self.at.0, self.at.1
            )))
        }
    }

    /// Save the network as it is after `episodes` episodes, if that is a checkpoint (written aside
    /// and renamed, so a checkpoint file is never half written).
    fn save_checkpoint(&self, episodes: u32) -> Result<(), RecordError> {
        let (dir, at) = &self.checkpoints;
        if at.binary_search(&episodes).is_err() {
            return Ok(());
        }
        let path = dir.join(format!("episode_{episodes}.bin"));
        let tmp = dir.join(format!(".episode_{episodes}.bin.tmp"));
        std::fs::create_dir_all(dir)
            .and_then(|_| bounded::write_file(&tmp, encode_network(self.learner.network())))
            .and_then(|_| std::fs::rename(&tmp, &path))
            .map_err(|source| RecordError { path, source })
    }

    fn protocol(&self, what: String) -> AgentError {
        AgentError::Protocol { who: self.who(), what }
    }

    /// Episode `episode` starts with `msg`'s first observation: act on it (or ask first).
    fn start<B: KnowledgeBus + ?Sized>(
        &mut self,
        episode: u32,
        msg: &WorldMsg,
        bus: &mut B,
        reply: &mut AgentMsg,
    ) -> Result<State, AgentError> {
        if episode == 0 {
            // The split is of the episodes: what came before (handshake, probe rounds) is start-up.
            self.profile = Profile::new(self.profile.is_on());
        }
        self.row.episode = episode;
        self.succeeded = false;
        self.episode_log.clear();
        let first = (msg.first_active != 0).then_some((msg.first_obs, msg.first_valid));
        self.ready(episode, 0, first, false, bus, reply)
    }

    /// The tank is ready for step `step`: act on `next`, or ask for advice first (eTL), or, once the
    /// episode is over, share it (episode sharing) or close it.
    fn ready<B: KnowledgeBus + ?Sized>(
        &mut self,
        episode: u32,
        step: u32,
        next: Option<(Observation, u8)>,
        episode_over: bool,
        bus: &mut B,
        reply: &mut AgentMsg,
    ) -> Result<State, AgentError> {
        if episode_over {
            if !self.schedule.episode_sharing {
                return Ok(State::Idle);
            }
            let mut sent = 0;
            if self.succeeded {
                let episode = Knowledge::Episode(std::mem::take(&mut self.episode_log));
                self.publish(&episode, bus)?;
                reply.communications = 1;
                reply.packets = episode.packets();
                sent = 1;
            }
            // The row closes once the shared episodes are replayed.
            return Ok(State::Ended { sent });
        }
        self.at = (episode, step);
        let Some((obs, valid)) = next else { return Ok(State::Acted(None)) };
        if let Some(p_ask) = self.advice.as_ref().map(|a| a.p_ask)
            && self.learner.chance(p_ask)
        {
            let inquiry =
                Knowledge::Inquiry(Inquiry { sender: self.me as u32, episode, step, valid, _pad: [0; 3], obs });
            self.publish(&inquiry, bus)?;
            reply.communications = 1;
            reply.packets = 1;
            return Ok(State::Asked { obs, valid });
        }
        let t = self.profile.start();
        let d = self.learner.decide(&obs, valid, episode);
        self.profile.stop(Activity::Act, t);
        reply.action = d.action;
        Ok(State::Acted(Some((obs, d))))
    }

    /// Publish to every peer and count it.
    fn publish<B: KnowledgeBus + ?Sized>(&mut self, k: &Knowledge, bus: &mut B) -> Result<(), AgentError> {
        let t = self.profile.start();
        let reached = bus.publish(k)?;
        self.profile.stop(Activity::Publish, t);
        self.count_sent(k, reached);
        Ok(())
    }

    fn count_sent(&mut self, k: &Knowledge, reached: usize) {
        let c = self.row.kind_mut(k.kind());
        c.sent += 1;
        c.packets += k.packets() as u64;
        c.deliveries += reached as u64;
        c.bytes_sent += k.bytes() as u64;
    }

    /// The peers' messages the world announced: `announced` in all, `own` of them this tank's.
    fn peers_announced(&self, msg: &WorldMsg, own: u32) -> Result<u32, AgentError> {
        if msg.senders.contains(self.me) != (own > 0) {
            return Err(
                self.protocol(format!("the world announced the senders {}, but this tank sent {own}", msg.senders))
            );
        }
        msg.knowledge.checked_sub(own).ok_or_else(|| {
            self.protocol(format!("the world announced {} messages, but this tank alone sent {own}", msg.knowledge))
        })
    }

    /// Drain the bus's `kind` messages into `inbox` and check it holds exactly `expected` of them,
    /// all of `msg`'s episode (and of `step`, unless None), counting what was received.
    fn drain_checked<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        kind: KnowledgeKind,
        expected: u32,
        step: Option<u32>,
        bus: &mut B,
    ) -> Result<(), AgentError> {
        self.inbox.clear();
        let t = self.profile.start();
        // Only the peers the world announced; this tank's own messages never come back.
        bus.drain(kind, &msg.senders.without(self.me), &mut self.inbox)?;
        self.profile.stop(Activity::Drain, t);
        if self.inbox.len() != expected as usize {
            return Err(AgentError::Shortfall {
                who: self.who(),
                episode: msg.episode,
                step: msg.step,
                expected,
                got: self.inbox.len(),
            });
        }
        for k in &self.inbox {
            let (episode, at) = k.stamp();
            if k.kind() != kind || episode != msg.episode || step.is_some_and(|s| s != at) {
                return Err(self.protocol(format!(
                    "received {}'s {} of episode {episode} step {at} during episode {} step {}",
                    Tank(k.sender() as usize),
                    k.kind().label(),
                    msg.episode,
                    msg.step
                )));
            }
            let c = self.row.kind_mut(k.kind());
            c.received += 1;
            c.bytes_received += k.bytes() as u64;
        }
        // Sender order makes what follows independent of arrival order.
        self.inbox.sort_by_key(Knowledge::sender);
        if let Some(w) = self.inbox.windows(2).find(|w| w[0].sender() == w[1].sender()) {
            return Err(self.protocol(format!("{} sent two messages in one phase", Tank(w[0].sender() as usize))));
        }
        Ok(())
    }

    /// The outcome of the step the tank acted in: complete its transition, then learn at once (no
    /// sharing) or publish it if the trigger fires.
    fn outcome<B: KnowledgeBus + ?Sized>(
        &mut self,
        pending: Option<&(Observation, Decision)>,
        msg: &WorldMsg,
        bus: &mut B,
        reply: &mut AgentMsg,
    ) -> Result<State, AgentError> {
        let next = (msg.active != 0).then_some((msg.obs, msg.valid));
        let episode_over = msg.episode_over != 0;
        let own = pending.map(|(obs, d)| (self.own_experience(msg, obs, d), *d));
        if self.shared == Shared::Nothing {
            let t = self.profile.start();
            self.learner.learn(own.as_ref().map(|(e, _)| *e).as_slice());
            self.profile.stop(Activity::Learn, t);
            return self.ready(msg.episode, msg.step + 1, next, episode_over, bus, reply);
        }
        let sent = match own {
            Some((e, d)) => self.share(msg, e, d, bus)?,
            None => 0,
        };
        reply.communications = sent;
        reply.packets = sent;
        Ok(State::Shared(Sharing { own: own.map(|(e, _)| e), sent, next, episode_over }))
    }

    /// This tank's experience of the step: its transition, with y fixed now when shared augmented
    /// (exactly what peers receive); logged for episode sharing.
    fn own_experience(&mut self, msg: &WorldMsg, obs: &Observation, d: &Decision) -> Experience {
        let e = self.learner.own_experience(
            d,
            obs,
            msg.reward,
            (&msg.obs, msg.valid),
            msg.terminated != 0,
            msg.truncated != 0,
        );
        if self.schedule.episode_sharing {
            self.succeeded |= msg.end == EndKind::Success as u8;
            self.episode_log.push(self.regular(msg, &e));
        }
        if self.shared == Shared::Augmented {
            Experience { target: Target::Fixed(self.learner.target(&e.target)), ..e }
        } else {
            e
        }
    }

    /// This tank's transition of `msg`'s step as regular experience.
    fn regular(&self, msg: &WorldMsg, own: &Experience) -> RegularExperience {
        let Target::Bootstrap { reward, next_obs, next_valid, terminal } = own.target else {
            unreachable!("own transitions bootstrap until they are shared as augmented experience")
        };
        RegularExperience {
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
        }
    }

    /// The share phase: publish this step's experience if the trigger fires; returns sends made.
    fn share<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        own: Experience,
        decision: Decision,
        bus: &mut B,
    ) -> Result<u32, AgentError> {
        let t = self.profile.start();
        let fires = self.learner.should_share(&decision, &own, msg.episode);
        self.profile.stop(Activity::Act, t);
        if !fires {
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
            (Shared::Regular, _) => Knowledge::Regular(self.regular(msg, &own)),
            _ => unreachable!("own experiences take the form of what is shared"),
        };
        self.publish(&knowledge, bus)?;
        if let Some((_, c)) = &mut self.shares {
            c.shared += 1;
            match EndKind::from_u8(msg.end) {
                Some(EndKind::Success) => c.success += 1,
                Some(EndKind::Mine) => c.mine += 1,
                Some(EndKind::Collision) => c.collision += 1,
                Some(EndKind::Timeout) => c.timeout += 1,
                _ => {}
            }
        }
        Ok(1)
    }

    /// The learn phase: drain every peer's experience of this step, check the count the world
    /// announced, order the batch by sender id and take one learning step.
    fn learn_with_peers<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        s: &Sharing,
        bus: &mut B,
    ) -> Result<(), AgentError> {
        let expected = self.peers_announced(msg, s.sent)?;
        let kind = if self.shared == Shared::Regular { KnowledgeKind::Regular } else { KnowledgeKind::Augmented };
        self.drain_checked(msg, kind, expected, Some(msg.step), bus)?;
        // The inbox is in sender order already; this tank's own experience takes its place among them.
        self.sorted.clear();
        let mut own = s.own;
        for k in &self.inbox {
            if k.sender() > self.me
                && let Some(e) = own.take()
            {
                self.sorted.push(e);
            }
            if let Knowledge::Augmented(m) = k
                && m.has_q != 0
            {
                self.learner.note_peer_q(k.sender(), m.q);
            }
            if let Some(e) = Experience::from_knowledge(k) {
                self.sorted.push(e);
            }
        }
        self.sorted.extend(own);
        let t = self.profile.start();
        self.learner.learn(&self.sorted);
        self.profile.stop(Activity::Learn, t);
        Ok(())
    }

    /// eTL advise phase: answer each inquiry with probability p_ans, to its asker only.
    fn answer<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        own: u32,
        bus: &mut B,
        reply: &mut AgentMsg,
    ) -> Result<(), AgentError> {
        let p_ans =
            self.advice.as_ref().ok_or_else(|| self.protocol("an advise phase in a run without advice".into()))?.p_ans;
        let expected = self.peers_announced(msg, own)?;
        self.drain_checked(msg, KnowledgeKind::Inquiry, expected, Some(msg.step), bus)?;
        for k in std::mem::take(&mut self.inbox) {
            let Knowledge::Inquiry(q) = k else { continue };
            if !self.learner.chance(p_ans) {
                continue;
            }
            let t = self.profile.start();
            let advice = self.learner.advise(&q.obs, q.valid);
            self.profile.stop(Activity::Act, t);
            let Some((action, value)) = advice else {
                return Err(self.protocol(format!("{}'s inquiry allows no action", Tank(q.sender as usize))));
            };
            self.row.forward_passes_for_others += 1;
            let answer = Knowledge::Answer(Answer {
                sender: self.me as u32,
                asker: q.sender,
                episode: q.episode,
                step: q.step,
                q: value,
                action,
                _pad: [0; 3],
            });
            let t = self.profile.start();
            bus.send_to(q.sender as usize, &answer)?;
            self.profile.stop(Activity::Publish, t);
            self.count_sent(&answer, 1);
            reply.communications += 1;
            reply.packets += 1;
            reply.answered = reply.answered.with(q.sender as usize);
        }
        Ok(())
    }

    /// eTL decide phase: the asker reads its answers and acts on `obs`.
    fn decide_with_advice<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        obs: Observation,
        valid: u8,
        bus: &mut B,
    ) -> Result<Decision, AgentError> {
        self.drain_checked(msg, KnowledgeKind::Answer, msg.knowledge, Some(msg.step), bus)?;
        let mut best: Option<(u8, f32)> = None;
        // The most confident advisor; on a tie the lowest id (the inbox is in sender order).
        for k in &self.inbox {
            let Knowledge::Answer(a) = k else { continue };
            if !is_valid(valid, a.action as usize) {
                return Err(TransportError::rejected_knowledge(
                    self.me,
                    k,
                    s2es_common::checks::Rejection {
                        field: "action".into(),
                        why: format!("is {}, not valid where this tank asked (mask {valid:#07b})", a.action),
                    },
                )
                .into());
            }
            if best.is_none_or(|b| b.1 < a.q) {
                best = Some((a.action, a.q));
            }
        }
        let kappa = self.advice.as_ref().map_or(1.0, |a| a.kappa);
        let t = self.profile.start();
        let d = self.learner.decide_advised(&obs, valid, msg.episode, best, kappa);
        self.profile.stop(Activity::Act, t);
        Ok(d)
    }

    /// Episode sharing: replay every shared episode of this episode, in sender then step order, one
    /// SGD step per transition with targets from this tank's own network.
    fn replay_episodes<B: KnowledgeBus + ?Sized>(
        &mut self,
        msg: &WorldMsg,
        own: u32,
        bus: &mut B,
    ) -> Result<(), AgentError> {
        let expected = self.peers_announced(msg, own)?;
        self.drain_checked(msg, KnowledgeKind::Episode, expected, None, bus)?;
        let timer = self.profile.start();
        for k in std::mem::take(&mut self.inbox) {
            let Knowledge::Episode(transitions) = k else { continue };
            for t in &transitions {
                self.learner.learn(&[Experience::from_regular(t)]);
            }
        }
        self.profile.stop(Activity::Learn, timer);
        Ok(())
    }
}

/// Knowledge this tank published in the phase that `state` came out of, which the world's count of
/// that phase includes.
fn own_sends(state: &State) -> u32 {
    match state {
        State::Asked { .. } => 1,
        State::Shared(s) => s.sent,
        State::Ended { sent } => *sent,
        _ => 0,
    }
}

impl AgentHandler for AgentDriver {
    fn handle(&mut self, msg: &WorldMsg, bus: &mut dyn KnowledgeBus) -> Result<AgentMsg, String> {
        self.on_message(msg, bus).map_err(|e| e.to_string())
    }
}

/// The agent process's loop: answer the world until it says stop.
pub fn serve<L: AgentLink + ?Sized, B: KnowledgeBus + ?Sized>(
    driver: &mut AgentDriver,
    link: &mut L,
    bus: &mut B,
) -> Result<(), AgentError> {
    loop {
        let t = driver.profile.start();
        let msg = link.recv()?;
        driver.profile.stop(Activity::Wait, t);
        let reply = driver.on_message(&msg, bus)?;
        let t = driver.profile.start();
        link.reply(&reply)?;
        driver.profile.stop(Activity::Wait, t);
        if msg.phase() == Some(Phase::Stop) {
            link.farewell();
            return Ok(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::checks::Limits;
    use s2es_common::config::build::ConfigBuilder;
    use s2es_common::{NO_ACTION, Senders};
    use s2es_transport::MemoryBus;

    /// A run of `agents` tanks of `algo`, without checkpoints.
    fn config(algo: &str, agents: u32) -> Config {
        let mut b = ConfigBuilder::new();
        for s in [format!("run.algo={algo}"), format!("run.agents={agents}"), "run.checkpoints=[]".into()] {
            b.set(&s).unwrap();
        }
        b.build().unwrap()
    }

    /// A tank past its handshake.
    fn idle(cfg: &Config, me: usize, dir: &Path) -> AgentDriver {
        let mut tank = AgentDriver::new(cfg, me, dir).unwrap();
        tank.state = State::Idle;
        tank
    }

    fn world_msg(phase: Phase, step: u32, obs: Option<Observation>) -> WorldMsg {
        let mut m = WorldMsg::new(phase, 0, step);
        match obs {
            Some(o) if phase == Phase::Start => (m.first_obs, m.first_valid, m.first_active) = (o, 0b11111, 1),
            Some(o) => (m.obs, m.valid, m.active) = (o, 0b11111, 1),
            None => {}
        }
        m
    }

    #[test]
    fn a_successful_tank_shares_exactly_its_episode() {
        let cfg = config("episode-sharing", 3);
        let dir = std::env::temp_dir().join(format!("s2es-driver-test-{}", std::process::id()));
        let mut tank = idle(&cfg, 0, &dir);
        let mut bus = MemoryBus::new(Limits::for_agents(3));
        let obs: Vec<Observation> = (0..3).map(|k| std::array::from_fn(|i| ((i + k) % 4) as f32 / 4.0)).collect();
        let mut actions =
            vec![tank.on_message(&world_msg(Phase::Start, 0, Some(obs[0])), &mut bus.port(0)).unwrap().action];
        actions.push(tank.on_message(&world_msg(Phase::Outcome, 0, Some(obs[1])), &mut bus.port(0)).unwrap().action);
        let mut last = world_msg(Phase::Outcome, 1, None);
        (last.reward, last.end, last.terminated, last.episode_over, last.obs) =
            (1.0, EndKind::Success as u8, 1, 1, obs[2]);
        let reply = tank.on_message(&last, &mut bus.port(0)).unwrap();
        assert_eq!((reply.communications, reply.packets, reply.action), (1, 2, NO_ACTION));
        let mut got = Vec::new();
        bus.port(2).drain(KnowledgeKind::Episode, &Senders::EVERY, &mut got).unwrap();
        let [Knowledge::Episode(t)] = &got[..] else { panic!("one episode, got {got:?}") };
        assert_eq!(t.iter().map(|x| x.obs).collect::<Vec<_>>(), obs[..2]);
        assert_eq!(t.iter().map(|x| x.next_obs).collect::<Vec<_>>(), obs[1..]);
        assert_eq!(t.iter().map(|x| x.action).collect::<Vec<_>>(), actions);
        assert_eq!(
            t.iter().map(|x| (x.step, x.reward, x.terminal)).collect::<Vec<_>>(),
            vec![(0, 0.0, 0), (1, 1.0, 1)]
        );
        // A tank that did not succeed shares nothing; the episode closes at the end phase.
        let mut other = idle(&cfg, 1, &dir);
        other.on_message(&world_msg(Phase::Start, 0, Some(obs[0])), &mut bus.port(1)).unwrap();
        let mut crash = world_msg(Phase::Outcome, 0, None);
        (crash.end, crash.terminated, crash.episode_over) = (EndKind::Mine as u8, 1, 1);
        assert_eq!(other.on_message(&crash, &mut bus.port(1)).unwrap().communications, 0);
        let mut end = world_msg(Phase::EpisodeEnd, 1, None);
        (end.knowledge, end.senders) = (1, Senders::NONE.with(0));
        let before = other.learner().network().clone();
        other.on_message(&end, &mut bus.port(1)).unwrap();
        assert_ne!(other.learner().network(), &before, "the received episode was replayed");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Agent 0 of a 4-tank run receives its peers' experiences of one step in two arrival orders:
    /// the batch is ordered by sender, so the network it ends with is the same.
    #[test]
    fn the_synchronized_batch_is_independent_of_arrival_order() {
        let cfg = config("es-aexp-sync-all", 4);
        let dir = std::env::temp_dir().join(format!("s2es-driver-order-{}", std::process::id()));
        let peer = |sender: u32| {
            Knowledge::Augmented(AugmentedExperience {
                sender,
                episode: 0,
                step: 0,
                y: 0.2 * sender as f32,
                q: 0.5,
                has_q: 1,
                action: sender as u8,
                _pad: [0; 2],
                obs: std::array::from_fn(|i| ((i as u32 + sender) % 3) as f32 / 3.0),
            })
        };
        let networks: Vec<_> = [[1, 2, 3], [3, 1, 2]]
            .iter()
            .map(|order| {
                let mut tank = idle(&cfg, 0, &dir);
                let mut bus = MemoryBus::new(Limits::for_agents(4));
                let obs: Observation = std::array::from_fn(|i| (i % 2) as f32);
                tank.on_message(&world_msg(Phase::Start, 0, Some(obs)), &mut bus.port(0)).unwrap();
                let sent =
                    tank.on_message(&world_msg(Phase::Outcome, 0, Some(obs)), &mut bus.port(0)).unwrap().communications;
                for &j in order {
                    bus.port(j).publish(&peer(j as u32)).unwrap();
                }
                let mut learn = world_msg(Phase::Learn, 0, None);
                (learn.knowledge, learn.senders) =
                    (3 + sent, if sent == 0 { (1..4).collect() } else { (0..4).collect() });
                tank.on_message(&learn, &mut bus.port(0)).unwrap();
                tank.learner().network().clone()
            })
            .collect();
        assert_eq!(networks[0], networks[1]);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A closing round that starts the next episode does what a closing round and a Start round do
    /// one after the other: the same first action, the same network, the same traffic rows but for
    /// the one coordination message saved; and the table refuses it before the episode is over.
    #[test]
    fn a_closing_round_that_starts_the_next_episode_equals_a_separate_start() {
        let cfg = config("iql", 1);
        let obs: Vec<Observation> = (0..3).map(|k| std::array::from_fn(|i| ((i + k) % 5) as f32 / 5.0)).collect();
        let mut last = world_msg(Phase::Outcome, 0, None);
        (last.reward, last.end, last.terminated, last.episode_over) = (-1.0, EndKind::Mine as u8, 1, 1);
        let mut start = world_msg(Phase::Start, 0, Some(obs[1]));
        start.episode = 1;
        let run = |merged: bool| {
            let dir = std::env::temp_dir().join(format!("s2es-driver-merge-{merged}-{}", std::process::id()));
            let mut tank = idle(&cfg, 0, &dir);
            let mut bus = MemoryBus::new(Limits::for_agents(1));
            tank.on_message(&world_msg(Phase::Start, 0, Some(obs[0])), &mut bus.port(0)).unwrap();
            let first = if merged {
                let mut closing = last;
                (closing.starts_next, closing.first_active, closing.first_valid, closing.first_obs) =
                    (1, 1, start.first_valid, start.first_obs);
                tank.on_message(&closing, &mut bus.port(0)).unwrap().action
            } else {
                assert_eq!(tank.on_message(&last, &mut bus.port(0)).unwrap().action, NO_ACTION);
                tank.on_message(&start, &mut bus.port(0)).unwrap().action
            };
            let mut outcome = world_msg(Phase::Outcome, 0, Some(obs[2]));
            outcome.episode = 1;
            tank.on_message(&outcome, &mut bus.port(0)).unwrap();
            tank.log.flush().unwrap();
            let rows = std::fs::read_to_string(dir.join("traffic/agent_0.csv")).unwrap();
            std::fs::remove_dir_all(&dir).ok();
            (first, tank.learner().network().clone(), rows)
        };
        let (separate, merged) = (run(false), run(true));
        assert_ne!(merged.0, NO_ACTION);
        assert_eq!((separate.0, &separate.1), (merged.0, &merged.1));
        assert_eq!(separate.2, merged.2, "episode 0's row: its Start and its closing outcome either way");
        let dir = std::env::temp_dir().join(format!("s2es-driver-early-{}", std::process::id()));
        let mut tank = idle(&cfg, 0, &dir);
        let mut bus = MemoryBus::new(Limits::for_agents(1));
        tank.on_message(&world_msg(Phase::Start, 0, Some(obs[0])), &mut bus.port(0)).unwrap();
        let mut early = world_msg(Phase::Outcome, 0, Some(obs[1]));
        early.starts_next = 1;
        let e = tank.on_message(&early, &mut bus.port(0)).unwrap_err().to_string();
        assert!(e.contains("a Start message while acted"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Each state accepts exactly its phases; any other is refused naming the state, and nothing
    /// about the tank changes but that it stops.
    #[test]
    fn each_state_accepts_exactly_its_phases() {
        use Phase::*;
        let cfg = config("etl", 2);
        let dir = std::env::temp_dir().join(format!("s2es-driver-states-{}", std::process::id()));
        let sharing = Sharing { own: None, sent: 0, next: None, episode_over: false };
        let table: [(State, &[Phase]); 7] = [
            (State::New, &[Hello, Stop]),
            (State::Idle, &[Start, Probe, Stop]),
            (State::Acted(None), &[Outcome, Advise, Decide, Stop]),
            (State::Asked { obs: [0.0; 18], valid: 0b1 }, &[Advise, Decide, Stop]),
            (State::Shared(sharing), &[Learn, Stop]),
            (State::Ended { sent: 0 }, &[EpisodeEnd, Stop]),
            (State::Stopped, &[]),
        ];
        for (state, accepted) in table {
            for phase in Phase::ALL {
                let mut tank = AgentDriver::new(&cfg, 0, &dir).unwrap();
                let mut bus = MemoryBus::new(Limits::for_agents(2));
                tank.state = state;
                let mut msg = WorldMsg::new(phase, 0, 0);
                msg.knowledge = if matches!(phase, Advise | Learn | EpisodeEnd) { own_sends(&state) } else { 0 };
                msg.senders = (0..msg.knowledge as usize).collect();
                let result = tank.on_message(&msg, &mut bus.port(0));
                assert_eq!(result.is_ok(), accepted.contains(&phase), "{phase:?} while {}: {result:?}", state.name());
                if let Err(e) = result {
                    assert!(e.to_string().contains(&format!("while {}", state.name())), "{e}");
                    assert_eq!(tank.state(), &State::Stopped);
                }
            }
        }
        // A message of another step than the one under way is refused too.
        let mut tank = idle(&cfg, 0, &dir);
        tank.state = State::Acted(None);
        let e = tank.on_message(&WorldMsg::new(Outcome, 0, 3), &mut MemoryBus::new(Limits::for_agents(2)).port(0));
        assert!(e.unwrap_err().to_string().contains("episode 0 step 3 during episode 0 step 0"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
