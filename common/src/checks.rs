//! Every field of every message that comes from another process, checked before anything acts on it.
//!
//! Both transports run these checks where a message arrives (the iceoryx2 transport on every sample,
//! the in-memory transport on every message it moves), so a driver bug cannot pass in-process and fail
//! across processes. The checks are stateless: what a message may say in the phase it arrives in
//! (stamps, counts, the action an answer may advise) is the drivers' part. A failed check is a
//! [`Rejection`] naming the field; the transport turns it into [`TransportError::Rejected`], which
//! names the receiver, the sender and the kind, and the run stops (fail-stop): nothing is learned from
//! a message that fails.
//!
//! The ranges are those the model can produce (docs/model.md): observations, rewards and Q in [0, 1]
//! (sonar readings and one-hot bearings; rewards 0, 1 or (1−γ)/(1+d); sigmoid outputs), targets
//! y = r + γ·max Q in [0, 1 + γ].
//!
//! [`TransportError::Rejected`]: crate::transport::TransportError::Rejected

use crate::config::{Config, MAX_AGENTS};
use crate::messages::{
    AgentMsg, Answer, AugmentedExperience, EndKind, Inquiry, Knowledge, N_ACTIONS, NO_ACTION, Observation, Phase,
    RegularExperience, WorldMsg,
};

/// Why one field of a message is refused, e.g. `y is NaN`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field} {why}")]
pub struct Rejection {
    pub field: String,
    pub why: String,
}

fn reject(field: impl Into<String>, why: impl Into<String>) -> Rejection {
    Rejection { field: field.into(), why: why.into() }
}

/// What the run allows a message to say; every process derives the same from the run configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub agents: usize,
    pub episodes: u32,
    /// Steps per episode, and so the longest shared episode.
    pub max_steps: u32,
    /// Largest target y: a reward of at most 1 plus γ times a Q below 1.
    pub max_y: f32,
}

/// Every valid-action mask fits in these bits.
const ALL_ACTIONS: u8 = (1 << N_ACTIONS) - 1;

impl Limits {
    pub fn of_run(cfg: &Config) -> Limits {
        Limits {
            agents: cfg.run.agents as usize,
            episodes: cfg.run.episodes,
            max_steps: cfg.max_steps(),
            max_y: 1.0 + cfg.learner.gamma as f32,
        }
    }

    /// The default run's ranges for `agents` tanks and any number of episodes (tests of a transport).
    pub fn for_agents(agents: usize) -> Limits {
        Limits { agents, episodes: u32::MAX, max_steps: 30, max_y: 1.9 }
    }

    /// A knowledge message as agent `receiver` gets it from a peer.
    pub fn knowledge(&self, k: &Knowledge, receiver: usize) -> Result<(), Rejection> {
        match k {
            Knowledge::Augmented(m) => self.augmented(m, receiver),
            Knowledge::Regular(m) => self.regular(m, receiver),
            Knowledge::Inquiry(m) => self.inquiry(m, receiver),
            Knowledge::Answer(m) => self.answer(m, receiver),
            Knowledge::Episode(e) => self.episode(e, receiver),
        }
    }

    fn augmented(&self, m: &AugmentedExperience, receiver: usize) -> Result<(), Rejection> {
        self.peer("sender", m.sender, receiver)?;
        self.stamp(m.episode, m.step)?;
        bounded("y", m.y, 0.0, self.max_y)?;
        bounded("q", m.q, 0.0, 1.0)?;
        flag("has_q", m.has_q)?;
        action("action", m.action)?;
        observation("obs", &m.obs)
    }

    fn regular(&self, m: &RegularExperience, receiver: usize) -> Result<(), Rejection> {
        self.peer("sender", m.sender, receiver)?;
        self.stamp(m.episode, m.step)?;
        bounded("reward", m.reward, 0.0, 1.0)?;
        action("action", m.action)?;
        flag("terminal", m.terminal)?;
        mask("next_valid", m.next_valid, m.terminal == 0)?;
        observation("obs", &m.obs)?;
        observation("next_obs", &m.next_obs)
    }

    fn inquiry(&self, m: &Inquiry, receiver: usize) -> Result<(), Rejection> {
        self.peer("sender", m.sender, receiver)?;
        self.stamp(m.episode, m.step)?;
        mask("valid", m.valid, true)?;
        observation("obs", &m.obs)
    }

    fn answer(&self, m: &Answer, receiver: usize) -> Result<(), Rejection> {
        self.peer("sender", m.sender, receiver)?;
        if m.asker as usize != receiver {
            return Err(reject("asker", format!("is agent_{}, not the receiver", m.asker)));
        }
        self.stamp(m.episode, m.step)?;
        bounded("q", m.q, 0.0, 1.0)?;
        action("action", m.action)
    }

    /// A shared episode: one sender's transitions of one episode, steps 0, 1, … in order.
    fn episode(&self, e: &[RegularExperience], receiver: usize) -> Result<(), Rejection> {
        if e.is_empty() || e.len() > self.max_steps as usize {
            return Err(reject("length", format!("is {}, not in 1..={}", e.len(), self.max_steps)));
        }
        for (k, t) in e.iter().enumerate() {
            self.regular(t, receiver).map_err(|r| reject(format!("transition {k}: {}", r.field), r.why))?;
            if (t.sender, t.episode) != (e[0].sender, e[0].episode) || t.step as usize != k {
                return Err(reject(
                    format!("transition {k}"),
                    format!("is agent_{}'s step {} of episode {}, not step {k} of the same episode", t.sender, t.step, t.episode),
                ));
            }
        }
        Ok(())
    }

    /// A world message as an agent gets it.
    pub fn world_msg(&self, m: &WorldMsg) -> Result<(), Rejection> {
        let phase = Phase::from_u8(m.phase).ok_or_else(|| reject("phase", format!("is {}, not a phase", m.phase)))?;
        if !matches!(phase, Phase::Hello | Phase::Stop | Phase::Probe) {
            self.stamp(m.episode, m.step)?;
        }
        if m.knowledge as usize > self.agents {
            return Err(reject("knowledge", format!("is {}, more than the run's {} tanks send", m.knowledge, self.agents)));
        }
        bounded("reward", m.reward, 0.0, 1.0)?;
        EndKind::from_u8(m.end).ok_or_else(|| reject("end", format!("is {}, not an end kind", m.end)))?;
        for (field, v) in [
            ("terminated", m.terminated),
            ("truncated", m.truncated),
            ("active", m.active),
            ("episode_over", m.episode_over),
            ("starts_next", m.starts_next),
            ("first_active", m.first_active),
        ] {
            flag(field, v)?;
        }
        if m.starts_next != 0 && m.episode.checked_add(1).is_none_or(|e| e >= self.episodes) {
            return Err(reject("starts_next", format!("starts episode {} of a run of {}", m.episode as u64 + 1, self.episodes)));
        }
        mask("valid", m.valid, m.active != 0)?;
        observation("obs", &m.obs)?;
        mask("first_valid", m.first_valid, m.first_active != 0)?;
        observation("first_obs", &m.first_obs)
    }

    /// Agent `agent`'s reply as the world gets it.
    pub fn agent_msg(&self, m: &AgentMsg) -> Result<(), Rejection> {
        let agent = self.id("agent", m.agent)?;
        Phase::from_u8(m.phase).ok_or_else(|| reject("phase", format!("is {}, not a phase", m.phase)))?;
        if m.communications as usize > self.agents {
            return Err(reject("communications", format!("is {}, more than one per tank", m.communications)));
        }
        let most = self.agents.max(self.max_steps as usize);
        if m.packets as usize > most {
            return Err(reject("packets", format!("is {}, more than {most}", m.packets)));
        }
        let allowed = if self.agents >= 64 { u64::MAX } else { (1u64 << self.agents) - 1 } & !(1u64 << agent);
        if m.answered & !allowed != 0 {
            return Err(reject("answered", format!("{:#x} names tanks outside the run or the tank itself", m.answered)));
        }
        if m.action != NO_ACTION {
            action("action", m.action)?;
        }
        Ok(())
    }

    /// An agent id of the run.
    fn id(&self, field: &str, id: u32) -> Result<usize, Rejection> {
        if (id as usize) < self.agents && id < MAX_AGENTS {
            Ok(id as usize)
        } else {
            Err(reject(field, format!("is {id}, the run has {} tanks", self.agents)))
        }
    }

    /// The id of a peer of `receiver`: in the run, and not the receiver itself.
    fn peer(&self, field: &str, id: u32, receiver: usize) -> Result<(), Rejection> {
        if self.id(field, id)? == receiver {
            return Err(reject(field, format!("is agent_{id}, the receiver itself")));
        }
        Ok(())
    }

    fn stamp(&self, episode: u32, step: u32) -> Result<(), Rejection> {
        if episode >= self.episodes {
            return Err(reject("episode", format!("is {episode}, the run has {}", self.episodes)));
        }
        if step >= self.max_steps {
            return Err(reject("step", format!("is {step}, an episode has at most {}", self.max_steps)));
        }
        Ok(())
    }
}

/// A finite value in [lo, hi].
fn bounded(field: &str, v: f32, lo: f32, hi: f32) -> Result<(), Rejection> {
    if v.is_nan() {
        Err(reject(field, "is NaN"))
    } else if !(lo..=hi).contains(&v) {
        Err(reject(field, format!("is {v}, outside [{lo}, {hi}]")))
    } else {
        Ok(())
    }
}

fn observation(field: &str, obs: &Observation) -> Result<(), Rejection> {
    for (i, &v) in obs.iter().enumerate() {
        bounded("", v, 0.0, 1.0).map_err(|r| reject(format!("{field}[{i}]"), r.why))?;
    }
    Ok(())
}

fn flag(field: &str, v: u8) -> Result<(), Rejection> {
    if v > 1 { Err(reject(field, format!("is {v}, not 0 or 1"))) } else { Ok(()) }
}

fn action(field: &str, a: u8) -> Result<(), Rejection> {
    if (a as usize) < N_ACTIONS { Ok(()) } else { Err(reject(field, format!("is {a}, not an action (0–4)"))) }
}

/// A valid-action mask: actions 0–4 only, and at least one when the tank must act on it.
fn mask(field: &str, m: u8, nonempty: bool) -> Result<(), Rejection> {
    if m & !ALL_ACTIONS != 0 {
        Err(reject(field, format!("is {m:#07b}, with bits beyond the 5 actions")))
    } else if nonempty && m == 0 {
        Err(reject(field, "is empty"))
    } else {
        Ok(())
    }
}
