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
use crate::names::Tank;

/// Why one field of a message is refused, e.g. `y is NaN`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field} {why}")]
pub struct Rejection {
    pub field: String,
    pub why: String,
}

// Cold: the checks run on every message of every step, and only a refusal builds text.
#[cold]
#[inline(never)]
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
            return Err(reject("asker", format!("is {}, not the receiver", Tank(m.asker as usize))));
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
                    format!(
                        "is {}'s step {} of episode {}, not step {k} of the same episode",
                        Tank(t.sender as usize),
                        t.step,
                        t.episode
                    ),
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
            return Err(reject(
                "knowledge",
                format!("is {}, more than the run's {} tanks send", m.knowledge, self.agents),
            ));
        }
        if m.senders.any_from(self.agents) {
            return Err(reject("senders", format!("{} names tanks outside the run", m.senders)));
        }
        if m.senders.count() != m.knowledge {
            return Err(reject(
                "senders",
                format!("names {} tanks, but knowledge is {}", m.senders.count(), m.knowledge),
            ));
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
            return Err(reject(
                "starts_next",
                format!("starts episode {} of a run of {}", m.episode as u64 + 1, self.episodes),
            ));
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
        if m.answered.any_from(self.agents) || m.answered.contains(agent) {
            return Err(reject("answered", format!("{} names tanks outside the run or the tank itself", m.answered)));
        }
        if m.action != NO_ACTION {
            action("action", m.action)?;
        }
        Ok(())
    }

    /// An agent id of the run.
    #[inline]
    fn id(&self, field: &str, id: u32) -> Result<usize, Rejection> {
        if (id as usize) < self.agents && id < MAX_AGENTS {
            Ok(id as usize)
        } else {
            Err(reject(field, format!("is {id}, the run has {} tanks", self.agents)))
        }
    }

    /// The id of a peer of `receiver`: in the run, and not the receiver itself.
    #[inline]
    fn peer(&self, field: &str, id: u32, receiver: usize) -> Result<(), Rejection> {
        if self.id(field, id)? == receiver {
            return Err(reject(field, format!("is {}, the receiver itself", Tank(id as usize))));
        }
        Ok(())
    }

    #[inline]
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
#[inline]
fn bounded(field: &str, v: f32, lo: f32, hi: f32) -> Result<(), Rejection> {
    if v.is_nan() {
        Err(reject(field, "is NaN"))
    } else if !(lo..=hi).contains(&v) {
        Err(reject(field, format!("is {v}, outside [{lo}, {hi}]")))
    } else {
        Ok(())
    }
}

/// Every value of an observation in [0, 1] (NaN fails both comparisons): one branch-free pass over
/// the 18 values, and only for a refused observation a second one to name the value.
#[inline]
fn observation(field: &str, obs: &Observation) -> Result<(), Rejection> {
    if obs.iter().fold(true, |ok, &v| ok & (v >= 0.0) & (v <= 1.0)) {
        return Ok(());
    }
    observation_rejection(field, obs)
}

#[cold]
#[inline(never)]
fn observation_rejection(field: &str, obs: &Observation) -> Result<(), Rejection> {
    for (i, &v) in obs.iter().enumerate() {
        bounded("", v, 0.0, 1.0).map_err(|r| reject(format!("{field}[{i}]"), r.why))?;
    }
    Ok(())
}

#[inline]
fn flag(field: &str, v: u8) -> Result<(), Rejection> {
    if v > 1 { Err(reject(field, format!("is {v}, not 0 or 1"))) } else { Ok(()) }
}

#[inline]
fn action(field: &str, a: u8) -> Result<(), Rejection> {
    if (a as usize) < N_ACTIONS { Ok(()) } else { Err(reject(field, format!("is {a}, not an action (0–4)"))) }
}

/// A valid-action mask: actions 0–4 only, and at least one when the tank must act on it.
#[inline]
fn mask(field: &str, m: u8, nonempty: bool) -> Result<(), Rejection> {
    if m & !ALL_ACTIONS != 0 {
        Err(reject(field, format!("is {m:#07b}, with bits beyond the 5 actions")))
    } else if nonempty && m == 0 {
        Err(reject(field, "is empty"))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{OBS_LEN, Senders};
    use proptest::prelude::*;

    const N: usize = 4;
    const ME: usize = 1;

    fn lim() -> Limits {
        Limits { agents: N, episodes: 100, max_steps: 30, max_y: 1.9 }
    }

    fn aug() -> AugmentedExperience {
        AugmentedExperience {
            sender: 2,
            episode: 3,
            step: 4,
            y: 1.5,
            q: 0.5,
            action: 4,
            has_q: 1,
            _pad: [0; 2],
            obs: [0.5; OBS_LEN],
        }
    }

    fn field_of(r: Result<(), Rejection>) -> String {
        r.err().map(|r| r.field).unwrap_or_default()
    }

    /// One valid message, then each field made wrong: the rejection names that field.
    #[test]
    fn each_wrong_field_is_named() {
        let l = lim();
        let k = |m: AugmentedExperience| field_of(l.knowledge(&Knowledge::Augmented(m), ME));
        assert_eq!(k(aug()), "");
        assert_eq!(k(AugmentedExperience { sender: 99, ..aug() }), "sender");
        assert_eq!(k(AugmentedExperience { sender: ME as u32, ..aug() }), "sender");
        assert_eq!(k(AugmentedExperience { episode: 100, ..aug() }), "episode");
        assert_eq!(k(AugmentedExperience { step: 30, ..aug() }), "step");
        for y in [f32::NAN, f32::INFINITY, -0.1, 1e30] {
            assert_eq!(k(AugmentedExperience { y, ..aug() }), "y");
        }
        assert_eq!(k(AugmentedExperience { q: f32::NAN, ..aug() }), "q");
        assert_eq!(k(AugmentedExperience { has_q: 2, ..aug() }), "has_q");
        assert_eq!(k(AugmentedExperience { action: 5, ..aug() }), "action");
        let mut obs = aug();
        obs.obs[17] = f32::NEG_INFINITY;
        assert_eq!(k(obs), "obs[17]");

        let reg = RegularExperience {
            sender: 0,
            episode: 0,
            step: 0,
            reward: 0.0,
            action: 0,
            next_valid: 0,
            terminal: 1,
            _pad: 0,
            obs: [0.0; OBS_LEN],
            next_obs: [1.0; OBS_LEN],
        };
        let r = |m: RegularExperience| field_of(l.knowledge(&Knowledge::Regular(m), ME));
        assert_eq!(r(reg), "", "a terminal transition needs no next mask");
        assert_eq!(r(RegularExperience { terminal: 0, ..reg }), "next_valid", "a bootstrapped one does");
        assert_eq!(r(RegularExperience { next_valid: 0b100000, ..reg }), "next_valid");
        assert_eq!(r(RegularExperience { reward: 1.5, ..reg }), "reward");
        let ep = |e: Vec<RegularExperience>| field_of(l.knowledge(&Knowledge::Episode(e), ME));
        let second = RegularExperience { step: 1, ..reg };
        assert_eq!(ep(vec![reg, second]), "");
        assert_eq!(ep(vec![]), "length");
        assert_eq!(ep(vec![reg; 31]), "length");
        assert_eq!(ep(vec![second, reg]), "transition 0");
        assert_eq!(ep(vec![reg, RegularExperience { sender: 3, ..second }]), "transition 1");
        assert_eq!(ep(vec![reg, RegularExperience { reward: f32::NAN, ..second }]), "transition 1: reward");

        let inq = Inquiry { sender: 0, episode: 0, step: 0, valid: 0b101, _pad: [0; 3], obs: [0.0; OBS_LEN] };
        assert_eq!(field_of(l.knowledge(&Knowledge::Inquiry(inq), ME)), "");
        assert_eq!(field_of(l.knowledge(&Knowledge::Inquiry(Inquiry { valid: 0, ..inq }), ME)), "valid");
        let ans = Answer { sender: 3, asker: ME as u32, episode: 0, step: 0, q: 1.0, action: 2, _pad: [0; 3] };
        assert_eq!(field_of(l.knowledge(&Knowledge::Answer(ans), ME)), "");
        assert_eq!(field_of(l.knowledge(&Knowledge::Answer(Answer { asker: 2, ..ans }), ME)), "asker");

        let mut w = WorldMsg::new(Phase::Outcome, 3, 4);
        (w.active, w.valid, w.obs) = (1, 0b11, [0.25; OBS_LEN]);
        assert_eq!(field_of(l.world_msg(&w)), "");
        assert_eq!(field_of(l.world_msg(&WorldMsg { phase: 9, ..w })), "phase");
        assert_eq!(field_of(l.world_msg(&WorldMsg { valid: 0, ..w })), "valid");
        assert_eq!(field_of(l.world_msg(&WorldMsg { end: 5, ..w })), "end");
        assert_eq!(field_of(l.world_msg(&WorldMsg { knowledge: 5, ..w })), "knowledge");
        assert_eq!(field_of(l.world_msg(&WorldMsg { knowledge: 2, senders: ids(&[1, 3]), ..w })), "");
        assert_eq!(field_of(l.world_msg(&WorldMsg { knowledge: 1, senders: ids(&[N]), ..w })), "senders");
        assert_eq!(field_of(l.world_msg(&WorldMsg { knowledge: 1, senders: ids(&[0, 1]), ..w })), "senders");
        assert_eq!(field_of(l.world_msg(&WorldMsg { knowledge: 1, ..w })), "senders");
        assert_eq!(field_of(l.world_msg(&WorldMsg { starts_next: 1, episode: 99, ..w })), "starts_next");
        assert_eq!(field_of(l.world_msg(&WorldMsg::new(Phase::Stop, 0, 0))), "");

        let mut a = AgentMsg::reply_to(2, &w);
        assert_eq!(field_of(l.agent_msg(&a)), "");
        a.action = 4;
        assert_eq!(field_of(l.agent_msg(&a)), "");
        for (f, bad) in [
            ("action", AgentMsg { action: 9, ..a }),
            ("action", AgentMsg { action: 250, ..a }),
            ("agent", AgentMsg { agent: 4, ..a }),
            ("answered", AgentMsg { answered: ids(&[2]), ..a }),
            ("answered", AgentMsg { answered: ids(&[4]), ..a }),
            ("communications", AgentMsg { communications: 5, ..a }),
            ("packets", AgentMsg { packets: 31, ..a }),
        ] {
            assert_eq!(field_of(l.agent_msg(&bad)), f, "{bad:?}");
        }
    }

    fn ids(ids: &[usize]) -> Senders {
        ids.iter().copied().collect()
    }

    /// Any bytes as a payload: never a panic.
    fn from_bytes<T: Copy>(bytes: &[u8]) -> T {
        assert!(bytes.len() >= size_of::<T>());
        // SAFETY: every payload is repr(C) of integers and floats only, for which any bits are a value.
        unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
    }

    fn unit(v: f32) -> bool {
        (0.0..=1.0).contains(&v)
    }

    /// The rules of an augmented experience as one expression, written apart from the checks.
    fn augmented_ok(m: &AugmentedExperience) -> bool {
        (m.sender as usize) < N
            && m.sender as usize != ME
            && m.episode < 100
            && m.step < 30
            && (0.0..=1.9).contains(&m.y)
            && unit(m.q)
            && m.has_q <= 1
            && m.action < 5
            && m.obs.iter().all(|&v| unit(v))
    }

    fn regular_ok(m: &RegularExperience) -> bool {
        (m.sender as usize) < N
            && m.sender as usize != ME
            && m.episode < 100
            && m.step < 30
            && unit(m.reward)
            && m.action < 5
            && m.terminal <= 1
            && m.next_valid < 32
            && (m.terminal == 1 || m.next_valid != 0)
            && m.obs.iter().chain(&m.next_obs).all(|&v| unit(v))
    }

    fn inquiry_ok(m: &Inquiry) -> bool {
        (m.sender as usize) < N
            && m.sender as usize != ME
            && m.episode < 100
            && m.step < 30
            && m.valid != 0
            && m.valid < 32
            && m.obs.iter().all(|&v| unit(v))
    }

    fn answer_ok(m: &Answer) -> bool {
        (m.sender as usize) < N
            && m.sender as usize != ME
            && m.asker as usize == ME
            && m.episode < 100
            && m.step < 30
            && unit(m.q)
            && m.action < 5
    }

    fn agent_ok(m: &AgentMsg) -> bool {
        (m.agent as usize) < N
            && m.phase <= 8
            && m.communications as usize <= N
            && m.packets <= 30
            && m.answered.iter().all(|j| j < N && j != m.agent as usize)
            && (m.action < 5 || m.action == NO_ACTION)
    }

    /// Small values, so random draws are valid often enough to test acceptance, not only refusal.
    fn nearly_valid() -> impl Strategy<Value = Vec<u8>> {
        let byte = prop_oneof![Just(0u8), Just(1), Just(2), Just(4), Just(255), any::<u8>()];
        let float = prop_oneof![Just(0.0f32), Just(0.5), Just(1.0), Just(1.8), Just(2.0), Just(f32::NAN), any::<f32>()];
        proptest::collection::vec(
            prop_oneof![byte.prop_map(|b| vec![b, 0, 0, 0]), float.prop_map(|f| f.to_le_bytes().to_vec())],
            52,
        )
        .prop_map(|words| words.concat())
    }

    proptest! {
        #[test]
        fn random_payloads_are_accepted_exactly_when_valid(bytes in prop_oneof![nearly_valid(), proptest::collection::vec(any::<u8>(), 208)]) {
            let l = lim();
            let m: AugmentedExperience = from_bytes(&bytes);
            prop_assert_eq!(l.knowledge(&Knowledge::Augmented(m), ME).is_ok(), augmented_ok(&m), "{:?}", m);
            let m: RegularExperience = from_bytes(&bytes);
            prop_assert_eq!(l.knowledge(&Knowledge::Regular(m), ME).is_ok(), regular_ok(&m), "{:?}", m);
            let m: AgentMsg = from_bytes(&bytes);
            prop_assert_eq!(l.agent_msg(&m).is_ok(), agent_ok(&m), "{:?}", m);
            let m: Inquiry = from_bytes(&bytes);
            prop_assert_eq!(l.knowledge(&Knowledge::Inquiry(m), ME).is_ok(), inquiry_ok(&m), "{:?}", m);
            let m: Answer = from_bytes(&bytes);
            prop_assert_eq!(l.knowledge(&Knowledge::Answer(m), ME).is_ok(), answer_ok(&m), "{:?}", m);
            // World messages and episodes: no panic whatever the bytes (their rules are tabled above).
            let _ = l.world_msg(&from_bytes(&bytes));
            let e: Vec<RegularExperience> = bytes.chunks_exact(size_of::<RegularExperience>()).map(from_bytes).collect();
            let _ = l.knowledge(&Knowledge::Episode(e), ME);
        }
    }
}
