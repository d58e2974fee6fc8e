//! The world driver: the run's clock. It steps the minefield, runs each time step's phases over a
//! `WorldLink` (docs/architecture.md, "One time step, in phases") and writes `episodes.csv`.

use crate::minefield::{self, Params, Sensing, State, StepResult};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use s2es_common::config::RecordFormat;
use s2es_common::csvfile::CsvWriter;
use s2es_common::failure::{Failure, What};
use s2es_common::files;
use s2es_common::names::{Tank, WORLD};
use s2es_common::profile::{Activity, Profile};
use s2es_common::records::{EpisodeRow, RecordError, RunTotals};
use s2es_common::schedule::Schedule;
use s2es_common::{AgentMsg, Config, NO_ACTION, PROTOCOL_VERSION, Phase, Role, Senders, WorldMsg, is_valid};
use s2es_transport::{TransportError, WorldLink};
use std::path::Path;
use std::time::Instant;

/// Why the world stopped before the end of the run. Every episode row written so far is on disk.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("{0}")]
    Transport(#[from] TransportError),
    #[error("{0}")]
    Record(#[from] RecordError),
    #[error("{who}: {what}")]
    Protocol { who: String, what: String },
    #[error("stopped by a termination signal after {0} episodes")]
    Interrupted(u32),
}

impl WorldError {
    /// The cause as a record, as the world saw it.
    pub fn failure(&self) -> Failure {
        let (who, what) = match self {
            WorldError::Transport(e) => return e.failure(WORLD),
            WorldError::Protocol { who, .. } => (who.as_str(), What::Protocol),
            WorldError::Record(_) => (WORLD, What::Io),
            WorldError::Interrupted(_) => (WORLD, What::Stopped),
        };
        Failure::new(who, what, self, WORLD)
    }
}

/// The world side of a run: minefield state, its RNG, and the message buffers of one round.
pub struct WorldDriver {
    params: Params,
    episodes: u32,
    probe_rounds: u32,
    /// How `episodes.csv` is stored (`records.episodes`).
    episodes_format: RecordFormat,
    schedule: Schedule,
    rng: ChaCha8Rng,
    state: State,
    sensed: Vec<Option<Sensing>>,
    timed_out: Vec<Option<Sensing>>,
    msgs: Vec<WorldMsg>,
    replies: Vec<AgentMsg>,
    actions: Vec<Option<u8>>,
    result: StepResult,
    rounds: u64,
    totals: RunTotals,
    /// The row of the episode under way.
    row: EpisodeRow,
    /// Each tank's action of the step under way (NO_ACTION: none, or not yet).
    chosen: Vec<u8>,
    /// The step under way (its messages carry it; the minefield's own count moves on when it steps).
    step: u32,
    /// The next episode already started in the last round of this one: what its tanks sent then.
    started: Option<RoundSends>,
    profile: Profile,
}

/// Knowledge sends of one round, as the rows count them.
#[derive(Debug, Clone, Copy)]
struct RoundSends {
    communications: u32,
    packets: u64,
    /// The agents that sent in the round.
    senders: Senders,
}

/// Where the world is within an episode; each stage has one handler (`on_*`) that runs its round, or
/// the step, and returns the next stage. The order is the [`Schedule`]'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// The Start round (or the episode the last closing round started).
    Start,
    /// The tanks answered ready to act; with advising, `.0` counts their inquiries.
    Ready(Announcement),
    /// eTL: the Advise and Decide rounds for the inquiries announced.
    Advise(Announcement),
    /// The minefield steps; the Outcome round.
    Step,
    /// Experience sharing: the Learn round for the experiences sent in the Outcome round.
    Learn { sent: Announcement, over: bool },
    /// Episode sharing: the EpisodeEnd round for the episodes sent.
    EpisodeEnd(Announcement),
    /// The episode's row is complete.
    Over,
}

/// What the next phase's messages announce of the knowledge sent in a round: how many, and by whom.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Announcement {
    knowledge: u32,
    senders: Senders,
}

impl Announcement {
    fn into_msg(self, mut m: WorldMsg) -> WorldMsg {
        (m.knowledge, m.senders) = (self.knowledge, self.senders);
        m
    }
}

impl WorldDriver {
    pub fn new(cfg: &Config) -> WorldDriver {
        let params = Params::from_config(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(s2es_common::config::derive_seed(cfg.run.seed, Role::World));
        let state = minefield::reset(&params, &mut rng);
        let n = params.agents;
        WorldDriver {
            params,
            episodes: cfg.run.episodes,
            probe_rounds: cfg.transport.probe_rounds,
            episodes_format: cfg.records.episodes,
            schedule: Schedule::of(cfg),
            rng,
            state,
            sensed: Vec::with_capacity(n),
            timed_out: vec![None; n],
            msgs: Vec::with_capacity(n),
            replies: Vec::with_capacity(n),
            actions: vec![None; n],
            result: StepResult::default(),
            rounds: 0,
            totals: RunTotals::default(),
            row: EpisodeRow::default(),
            chosen: Vec::with_capacity(n),
            step: 0,
            started: None,
            profile: Profile::new(cfg.transport.profile),
        }
    }

    /// Run every episode, writing `episodes.csv` (or `.csv.gz`) under `run_dir`. `progress` sees each row and
    /// returns false to stop early (a termination signal): the agents are still told to stop.
    pub fn run<L: WorldLink>(
        &mut self,
        link: &mut L,
        run_dir: &Path,
        progress: &mut dyn FnMut(&EpisodeRow) -> bool,
    ) -> Result<(), WorldError> {
        let mut out = CsvWriter::<EpisodeRow>::create_as(&run_dir.join(files::EPISODES), self.episodes_format)?;
        self.hello(link)?;
        self.probe(link)?;
        let started = Instant::now();
        for episode in 0..self.episodes {
            let mut row = self.episode(link, episode)?;
            row.elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
            let t = self.profile.start();
            out.row(&row)?;
            self.profile.stop(Activity::Records, t);
            self.totals.add(&row);
            if self.profile.is_on() {
                self.totals.profile = Some(self.profile.seconds());
            }
            if !progress(&row) {
                out.flush()?;
                self.broadcast(link, |_| WorldMsg::new(Phase::Stop, 0, 0))?;
                return Err(WorldError::Interrupted(self.totals.episodes));
            }
        }
        out.flush()?;
        self.broadcast(link, |_| WorldMsg::new(Phase::Stop, 0, 0))?;
        Ok(())
    }

    /// What the world counted so far (all of the run once `run` returns Ok).
    pub fn totals(&self) -> &RunTotals {
        &self.totals
    }

    /// Handshake: every agent must speak this protocol version.
    fn hello<L: WorldLink>(&mut self, link: &mut L) -> Result<(), WorldError> {
        self.broadcast(link, |_| WorldMsg::new(Phase::Hello, 0, 0))?;
        for r in &self.replies {
            if r.version != PROTOCOL_VERSION {
                return Err(WorldError::Protocol {
                    who: Role::Agent(r.agent as usize).to_string(),
                    what: format!("speaks protocol {}, the world speaks {PROTOCOL_VERSION}", r.version),
                });
            }
        }
        Ok(())
    }

    /// Time `probe_rounds` empty rounds: what one round costs on this transport, with no work in it.
    fn probe<L: WorldLink>(&mut self, link: &mut L) -> Result<(), WorldError> {
        if self.probe_rounds == 0 {
            return Ok(());
        }
        fill(&mut self.msgs, self.params.agents, |_| WorldMsg::new(Phase::Probe, 0, 0));
        let started = Instant::now();
        for _ in 0..self.probe_rounds {
            link.round(&self.msgs, &mut self.replies)?;
        }
        self.totals.probe_round_us = Some(started.elapsed().as_secs_f64() * 1e6 / self.probe_rounds as f64);
        Ok(())
    }

    /// One episode, as the state machine of [`Stage`]: every stage runs its round (or the step) and
    /// names the next, until the episode is over.
    fn episode<L: WorldLink>(&mut self, link: &mut L, episode: u32) -> Result<EpisodeRow, WorldError> {
        // Episode 0 also counts the Hello round, as every tank's traffic row of episode 0 does.
        let rounds_before = if episode == 0 { 0 } else { self.rounds };
        self.row = EpisodeRow { episode, ..EpisodeRow::default() };
        let mut stage = Stage::Start;
        while stage != Stage::Over {
            stage = match stage {
                Stage::Start => self.on_start(link, episode)?,
                Stage::Ready(sent) => self.on_ready(sent),
                Stage::Advise(asked) => self.on_advise(link, episode, asked)?,
                Stage::Step => self.on_step(link, episode)?,
                Stage::Learn { sent, over } => self.on_learn(link, episode, sent, over)?,
                Stage::EpisodeEnd(sent) => self.on_episode_end(link, episode, sent)?,
                Stage::Over => unreachable!("the loop ends at Over"),
            };
        }
        self.row.steps = self.step + 1;
        let mut row = std::mem::take(&mut self.row);
        row.success_rate = row.successes as f64 / self.params.agents as f64;
        row.coordination = (self.rounds - rounds_before) * 2 * self.params.agents as u64;
        Ok(row)
    }

    /// The episode's Start round: every tank gets its first observation and answers ready to act;
    /// unless the closing round of the last episode started this one already.
    fn on_start<L: WorldLink>(&mut self, link: &mut L, episode: u32) -> Result<Stage, WorldError> {
        if let Some(sends) = self.started.take() {
            return Ok(Stage::Ready(self.count(sends)));
        }
        if episode > 0 {
            self.state = minefield::reset(&self.params, &mut self.rng);
        }
        minefield::sense(&self.params, &mut self.state, &mut self.sensed);
        fill(&mut self.msgs, self.params.agents, |_| WorldMsg::new(Phase::Start, episode, 0));
        self.put_start();
        Ok(Stage::Ready(self.round(link)?))
    }

    /// The tanks answered with actions (or, with advising, `sent` inquiries): advise first if any asked.
    fn on_ready(&mut self, sent: Announcement) -> Stage {
        self.step = self.state.step;
        self.take_actions();
        match self.schedule.advising && sent.knowledge > 0 {
            true => Stage::Advise(sent),
            false => Stage::Step,
        }
    }

    /// The joint action is in: step the minefield, then the Outcome round.
    fn on_step<L: WorldLink>(&mut self, link: &mut L, episode: u32) -> Result<Stage, WorldError> {
        self.collect_actions()?;
        let t = self.profile.start();
        minefield::step_into(&self.params, &mut self.state, &self.actions, &mut self.result);
        minefield::sense(&self.params, &mut self.state, &mut self.sensed);
        self.sense_timed_out();
        self.profile.stop(Activity::Step, t);
        tally(&mut self.row, &self.result);
        let (over, step) = (self.result.episode_over, self.step);
        let (result, sensed, timed_out) = (&self.result, &self.sensed, &self.timed_out);
        fill(&mut self.msgs, self.params.agents, |i| {
            outcome_msg(episode, step, result, sensed[i].as_ref().or(timed_out[i].as_ref()), i)
        });
        let sent = self.closing_round(link, episode, over, Phase::Outcome)?;
        Ok(match self.schedule.shares {
            true => Stage::Learn { sent, over },
            false => self.after_step(sent, over),
        })
    }

    /// Experience sharing: every tank learns from the `sent` experiences of the Outcome round.
    fn on_learn<L: WorldLink>(
        &mut self,
        link: &mut L,
        episode: u32,
        sent: Announcement,
        over: bool,
    ) -> Result<Stage, WorldError> {
        let step = self.step;
        fill(&mut self.msgs, self.params.agents, |_| {
            let mut m = sent.into_msg(WorldMsg::new(Phase::Learn, episode, step));
            m.episode_over = over as u8;
            m
        });
        let sent = self.closing_round(link, episode, over, Phase::Learn)?;
        Ok(self.after_step(sent, over))
    }

    /// Episode sharing: the episode is over; every tank learns from the `sent` episodes.
    fn on_episode_end<L: WorldLink>(
        &mut self,
        link: &mut L,
        episode: u32,
        sent: Announcement,
    ) -> Result<Stage, WorldError> {
        let step = self.step;
        fill(&mut self.msgs, self.params.agents, |_| sent.into_msg(WorldMsg::new(Phase::EpisodeEnd, episode, step)));
        self.closing_round(link, episode, true, Phase::EpisodeEnd)?;
        Ok(Stage::Over)
    }

    /// After a step's last round: the next step, or the episode's end (with its EpisodeEnd round).
    fn after_step(&self, sent: Announcement, over: bool) -> Stage {
        match (over, self.schedule.episode_sharing) {
            (false, _) => Stage::Ready(sent),
            (true, true) => Stage::EpisodeEnd(sent),
            (true, false) => Stage::Over,
        }
    }

    /// The round of `self.msgs`, of `phase`. When it is the episode's closing round (the episode is
    /// `over`, `phase` is the schedule's closing phase, and another episode follows), it also starts
    /// the next episode: the minefield is reset, the messages carry each tank's first observation, and
    /// what the tanks send in reply belongs to the next episode's row.
    fn closing_round<L: WorldLink>(
        &mut self,
        link: &mut L,
        episode: u32,
        over: bool,
        phase: Phase,
    ) -> Result<Announcement, WorldError> {
        let starts_next = over && episode + 1 < self.episodes && phase == self.schedule.closing();
        if !starts_next {
            return self.round(link);
        }
        self.state = minefield::reset(&self.params, &mut self.rng);
        minefield::sense(&self.params, &mut self.state, &mut self.sensed);
        self.put_start();
        self.msgs.iter_mut().for_each(|m| m.starts_next = 1);
        self.started = Some(self.exchange(link)?);
        Ok(Announcement::default())
    }

    /// Each tank's first observation of the episode into its message of the round.
    fn put_start(&mut self) {
        for (m, s) in self.msgs.iter_mut().zip(&self.sensed) {
            if let Some(s) = s {
                m.first_active = 1;
                m.first_valid = s.valid;
                m.first_obs = s.obs;
            }
        }
    }

    /// The actions of the round that made the tanks ready (NO_ACTION for askers and inactive tanks).
    fn take_actions(&mut self) {
        self.chosen.clear();
        self.chosen.extend(self.replies.iter().map(|r| r.action));
    }

    /// eTL: `asked` inquiries are out; every tank answers (Advise), then every asker decides (Decide).
    fn on_advise<L: WorldLink>(
        &mut self,
        link: &mut L,
        episode: u32,
        asked: Announcement,
    ) -> Result<Stage, WorldError> {
        let step = self.step;
        self.broadcast(link, |_| asked.into_msg(WorldMsg::new(Phase::Advise, episode, step)))?;
        // An answer goes only to a tank that asked in this step (and never to its own sender).
        for (j, r) in self.replies.iter().enumerate() {
            if let Some(stray) = r.answered.minus(asked.senders.without(j)).iter().next() {
                return Err(WorldError::Protocol {
                    who: Role::Agent(j).to_string(),
                    what: format!("answered {}, which did not ask", Tank(stray)),
                });
            }
        }
        // Each asker learns how many answers are addressed to it, and from whom: one pass over the answers,
        // filed straight into its Decide message.
        fill(&mut self.msgs, self.params.agents, |_| WorldMsg::new(Phase::Decide, episode, step));
        for (j, r) in self.replies.iter().enumerate() {
            for asker in r.answered.iter() {
                let m = &mut self.msgs[asker];
                m.senders.insert(j);
                m.knowledge += 1;
            }
        }
        self.round(link)?;
        for (chosen, r) in self.chosen.iter_mut().zip(&self.replies) {
            if r.action != NO_ACTION {
                *chosen = r.action;
            }
        }
        Ok(Stage::Step)
    }

    /// o′ of the tanks that timed out in this step (they are off the field, so `sense` skips them).
    fn sense_timed_out(&mut self) {
        for (i, o) in self.result.outcomes.iter().enumerate() {
            self.timed_out[i] = match o {
                Some(o) if o.truncated => Some(minefield::sense_tank(&self.params, &mut self.state, i)),
                _ => None,
            };
        }
    }

    /// The joint action of the chosen actions: every active tank must choose a valid action, no other may.
    fn collect_actions(&mut self) -> Result<(), WorldError> {
        for (i, &action) in self.chosen.iter().enumerate() {
            let valid = self.sensed[i].map(|s| s.valid);
            self.actions[i] = match (valid, action) {
                (None, NO_ACTION) => None,
                (Some(mask), a) if a != NO_ACTION && is_valid(mask, a as usize) => Some(a),
                (_, a) => {
                    return Err(WorldError::Protocol {
                        who: Role::Agent(i).to_string(),
                        what: format!("answered action {a}, which its state does not allow"),
                    });
                }
            };
        }
        Ok(())
    }

    /// One barrier round: message `make(i)` to agent i, every reply back.
    fn broadcast<L: WorldLink>(
        &mut self,
        link: &mut L,
        make: impl Fn(usize) -> WorldMsg,
    ) -> Result<Announcement, WorldError> {
        fill(&mut self.msgs, self.params.agents, make);
        self.round(link)
    }

    /// One barrier round of the messages in `self.msgs`; returns the knowledge sends the agents made
    /// in it, which also count into the episode's row.
    fn round<L: WorldLink>(&mut self, link: &mut L) -> Result<Announcement, WorldError> {
        let sends = self.exchange(link)?;
        Ok(self.count(sends))
    }

    /// One barrier round of `self.msgs`: the knowledge sends the agents made in it.
    fn exchange<L: WorldLink>(&mut self, link: &mut L) -> Result<RoundSends, WorldError> {
        let t = self.profile.start();
        link.round(&self.msgs, &mut self.replies)?;
        self.profile.stop(Activity::Wait, t);
        self.rounds += 1;
        // Outside the advise phase (answers to several askers) a tank sends at most one message a
        // phase, so the next phase can announce the senders and their count.
        let advise = self.msgs.first().is_some_and(|m| m.phase == Phase::Advise as u8);
        if let Some((i, r)) = self.replies.iter().enumerate().find(|(_, r)| !advise && r.communications > 1) {
            return Err(WorldError::Protocol {
                who: Role::Agent(i).to_string(),
                what: format!("sent {} knowledge messages in one phase, at most 1 is allowed", r.communications),
            });
        }
        Ok(RoundSends {
            communications: self.replies.iter().map(|r| r.communications).sum(),
            packets: self.replies.iter().map(|r| r.packets as u64).sum(),
            senders: (self.replies.iter().enumerate()).filter(|(_, r)| r.communications > 0).map(|(i, _)| i).collect(),
        })
    }

    /// Count `sends` into the episode's row; returns what the next phase announces of them.
    fn count(&mut self, sends: RoundSends) -> Announcement {
        self.row.communications += sends.communications as u64;
        self.row.packets += sends.packets;
        Announcement { knowledge: sends.communications, senders: sends.senders }
    }
}

fn fill(msgs: &mut Vec<WorldMsg>, agents: usize, make: impl Fn(usize) -> WorldMsg) {
    msgs.clear();
    msgs.extend((0..agents).map(make));
}

/// The next observation of an outcome: that of an active tank, or the o′ of a tank that just timed out
/// (inactive, but a learner bootstrapping on timeouts needs it).
fn put_next(m: &mut WorldMsg, s: Option<&Sensing>, still_active: bool) {
    if let Some(s) = s {
        m.valid = s.valid;
        m.obs = s.obs;
    }
    m.active = still_active as u8;
}

fn outcome_msg(episode: u32, step: u32, result: &StepResult, next: Option<&Sensing>, i: usize) -> WorldMsg {
    let mut m = WorldMsg::new(Phase::Outcome, episode, step);
    let mut still_active = next.is_some();
    if let Some(o) = &result.outcomes[i] {
        m.reward = o.reward as f32;
        m.end = o.end as u8;
        m.terminated = o.terminated as u8;
        m.truncated = o.truncated as u8;
        still_active &= o.end == s2es_common::EndKind::None;
    }
    put_next(&mut m, next, still_active);
    m.episode_over = result.episode_over as u8;
    m
}

fn tally(row: &mut EpisodeRow, result: &StepResult) {
    use s2es_common::EndKind::*;
    for o in result.outcomes.iter().flatten() {
        match o.end {
            Success => row.successes += 1,
            Mine => row.mines += 1,
            Collision => row.collisions += 1,
            Timeout => row.timeouts += 1,
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tanks that answer every round in one process: `script(i, msg, valid, reply)` fills tank i's
    /// reply (`valid`: the actions its state allows now), which starts as a bare answer.
    struct Scripted(fn(usize, &WorldMsg, u8, &mut AgentMsg));

    impl WorldLink for Scripted {
        fn round(&mut self, msgs: &[WorldMsg], replies: &mut Vec<AgentMsg>) -> Result<(), TransportError> {
            replies.clear();
            for (i, m) in msgs.iter().enumerate() {
                let mut r = AgentMsg::reply_to(i, m);
                let valid = if m.starts_next != 0 || m.phase == Phase::Start as u8 { m.first_valid } else { m.valid };
                if m.phase() == Some(Phase::Hello) {
                    r.version = PROTOCOL_VERSION;
                }
                (self.0)(i, m, valid, &mut r);
                replies.push(r);
            }
            Ok(())
        }
    }

    /// Acts on the first valid action wherever a tank may act.
    fn act(m: &WorldMsg, valid: u8, r: &mut AgentMsg) {
        if valid != 0 && !matches!(m.phase(), Some(Phase::Hello | Phase::Advise | Phase::Stop)) {
            r.action = valid.trailing_zeros() as u8;
        }
    }

    fn run_with(cfg: &Config, tanks: Scripted) -> WorldError {
        let dir = std::env::temp_dir().join(format!(
            "s2es-world-scripted-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let mut tanks = tanks;
        let err = WorldDriver::new(cfg).run(&mut tanks, &dir, &mut |_| true).expect_err("the run is stopped");
        std::fs::remove_dir_all(&dir).ok();
        err
    }

    #[test]
    fn an_answer_to_a_tank_that_did_not_ask_is_refused_naming_its_sender() {
        let mut cfg = Config::default();
        cfg.run.algo = s2es_common::config::Algorithm::Etl;
        cfg.run.agents = 3;
        cfg.run.episodes = 1;
        // Agent 0 asks in every step (its inquiry counted, no action); agent 1 also answers agent 2.
        let err = run_with(
            &cfg,
            Scripted(|i, m, valid, r| match (i, m.phase()) {
                (0, Some(Phase::Start | Phase::Outcome)) => r.communications = 1,
                (_, Some(Phase::Advise)) if i != 0 => {
                    r.answered = if i == 1 { [0, 2].into_iter().collect() } else { Senders::NONE.with(0) };
                    r.communications = r.answered.count();
                }
                (0, Some(Phase::Decide)) | (_, Some(Phase::Start | Phase::Outcome)) => act(m, valid, r),
                _ => {}
            }),
        );
        assert_eq!(err.to_string(), "agent_1: answered agent_2, which did not ask");
    }

    #[test]
    fn a_tank_that_claims_two_messages_in_one_phase_is_named() {
        let mut cfg = Config::default();
        cfg.run.algo = s2es_common::config::Algorithm::EsAexpSyncAll;
        cfg.run.episodes = 1;
        // Every tank shares its experience in the outcome round; agent 0 claims two.
        let err = run_with(
            &cfg,
            Scripted(|i, m, valid, r| match m.phase() {
                Some(Phase::Outcome) => r.communications = if i == 0 { 2 } else { 1 },
                _ => act(m, valid, r),
            }),
        );
        assert_eq!(err.to_string(), "agent_0: sent 2 knowledge messages in one phase, at most 1 is allowed");
    }
}
