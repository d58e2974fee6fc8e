//! One tank's learner (docs/model.md §5–6), configured by (what is shared × how it is learned × when): the
//! named algorithms are settings of this one type, not copies of it.

use crate::network::{Network, QValues, Recall, Sample};
use crate::replay::ReplayBuffer;
use crate::trigger::Trigger;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2es_common::config::{Learned, Shared, Transfer};
use s2es_common::{Config, Knowledge, N_ACTIONS, Observation, RegularExperience, Role, is_valid};

/// How the target y of an experience is obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Augmented experience: y as the sender computed it; never recomputed.
    Fixed(f32),
    /// Regular experience: y = r, or r + γ max over valid u′ of Q(o′, u′) with the learner's own network.
    Bootstrap { reward: f32, next_obs: Observation, next_valid: u8, terminal: bool },
}

/// An experience as a learner trains on it, own or received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Experience {
    pub obs: Observation,
    pub action: u8,
    pub target: Target,
}

impl Experience {
    /// The experience an experience message carries (None for advice and episodes).
    pub fn from_knowledge(k: &Knowledge) -> Option<Experience> {
        match k {
            Knowledge::Augmented(m) => Some(Experience { obs: m.obs, action: m.action, target: Target::Fixed(m.y) }),
            Knowledge::Regular(m) => Some(Experience::from_regular(m)),
            _ => None,
        }
    }

    pub fn from_regular(m: &RegularExperience) -> Experience {
        Experience {
            obs: m.obs,
            action: m.action,
            target: Target::Bootstrap {
                reward: m.reward,
                next_obs: m.next_obs,
                next_valid: m.next_valid,
                terminal: m.terminal != 0,
            },
        }
    }
}

pub use crate::network::Decision;

pub struct Learner {
    net: Network,
    rng: ChaCha8Rng,
    transfer: Transfer,
    lr: f32,
    gamma: f32,
    epsilon: (f64, f64, f64),
    bootstrap_on_timeout: bool,
    /// `transfer.when`: the rule and its state.
    trigger: Trigger,
    replay: Option<ReplayBuffer<Experience>>,
    replay_batch: usize,
    /// Gradient steps per environment step of the replay learner (the synchronized one takes one).
    replay_updates: u32,
    /// The replay buffer's indices drawn for the batch under way.
    picks: Vec<usize>,
    /// Q values of the bootstrapped targets' next observations, for the batch under way.
    next_q: Vec<QValues>,
    samples: Vec<Sample>,
    /// The forward passes run since the network last changed (acting on `o`, bootstrapping on `o′`),
    /// which its next learning step would otherwise run again.
    recall: Recall,
}

impl Learner {
    /// Tank `me` of a run: its stream is seeded from the run seed and its id alone.
    pub fn new(cfg: &Config, me: usize) -> Learner {
        let mut rng = ChaCha8Rng::seed_from_u64(s2es_common::config::derive_seed(cfg.run.seed, Role::Agent(me)));
        let net = Network::new(&mut rng, cfg.learner.init_range as f32);
        let transfer = cfg.transfer();
        let replay =
            (transfer.learned == Learned::Replay).then(|| ReplayBuffer::new(cfg.transfer.replay_capacity as usize));
        let l = &cfg.learner;
        Learner {
            net,
            rng,
            transfer,
            lr: l.learning_rate as f32,
            gamma: l.gamma as f32,
            epsilon: (l.epsilon_start, l.epsilon_floor, l.epsilon_decay),
            bootstrap_on_timeout: l.bootstrap_on_timeout,
            trigger: Trigger::new(cfg, me),
            replay,
            replay_batch: cfg.transfer.replay_batch as usize,
            replay_updates: cfg.transfer.replay_updates,
            picks: Vec::new(),
            next_q: Vec::new(),
            samples: Vec::new(),
            recall: Recall::new(),
        }
    }

    pub fn network(&self) -> &Network {
        &self.net
    }

    pub fn transfer(&self) -> Transfer {
        self.transfer
    }

    /// ε of an episode (from 0): falls by `decay` after every episode down to `floor`.
    pub fn epsilon(&self, episode: u32) -> f64 {
        let (start, floor, decay) = self.epsilon;
        (start - decay * episode as f64).max(floor)
    }

    /// ε-greedy over the valid actions, ties broken at random (docs/model.md §5).
    pub fn decide(&mut self, obs: &Observation, valid: u8, episode: u32) -> Decision {
        let q = self.net.q_values_recalled(obs, &mut self.recall);
        self.epsilon_greedy(q, valid, episode)
    }

    fn epsilon_greedy(&mut self, q: QValues, valid: u8, episode: u32) -> Decision {
        let explore = self.rng.random::<f64>() < self.epsilon(episode);
        let action = if explore {
            // A world message with an empty mask for an active tank is refused before it gets here.
            let n = (valid.count_ones() as usize).max(1);
            nth_valid(valid, self.rng.random_range(0..n))
        } else {
            let best = max_valid(&q, valid);
            let ties = (0..N_ACTIONS).filter(|&a| is_valid(valid, a) && q[a] == best).count();
            // No tie at all only if every Q is NaN; then the first valid action, which the world checks.
            let pick = if ties <= 1 { 0 } else { self.rng.random_range(0..ties) };
            (0..N_ACTIONS).filter(|&a| is_valid(valid, a) && q[a] == best).nth(pick).unwrap_or(nth_valid(valid, 0))
        };
        Decision { action: action as u8, q }
    }

    /// True with probability `p`; draws from the stream only when the outcome is uncertain, so
    /// p = 0 leaves the stream exactly as a learner that never asks (eTL with p_ask = 0 is IQL).
    pub fn chance(&mut self, p: f64) -> bool {
        if p <= 0.0 {
            false
        } else if p >= 1.0 {
            true
        } else {
            self.rng.random::<f64>() < p
        }
    }

    /// eTL advisor: the greedy valid action for another tank's observation and its Q (lowest action
    /// on a tie); None when the mask allows no action. One forward pass, the work advising costs the
    /// advisor.
    pub fn advise(&self, obs: &Observation, valid: u8) -> Option<(u8, f32)> {
        let q = self.net.q_values(obs);
        let best = max_valid(&q, valid);
        let a = (0..N_ACTIONS).find(|&a| is_valid(valid, a) && q[a] == best)?;
        Some((a as u8, best))
    }

    /// eTL asker: follow the best advice (action, Q_adv) with probability
    /// 1 / (1 + exp(−(Q_adv − Q_own)/κ)), Q_own the own greedy Q; otherwise act ε-greedily.
    pub fn decide_advised(
        &mut self,
        obs: &Observation,
        valid: u8,
        episode: u32,
        advice: Option<(u8, f32)>,
        kappa: f64,
    ) -> Decision {
        let q = self.net.q_values_recalled(obs, &mut self.recall);
        if let Some((action, q_adv)) = advice {
            let q_own = max_valid(&q, valid);
            let follow = 1.0 / (1.0 + (-(q_adv as f64 - q_own as f64) / kappa).exp());
            if self.rng.random::<f64>() < follow {
                return Decision { action, q };
            }
        }
        self.epsilon_greedy(q, valid, episode)
    }

    /// The tank's own transition as it learns from it; a timeout is terminal unless bootstrapping is on.
    pub fn own_experience(
        &self,
        decision: &Decision,
        obs: &Observation,
        reward: f32,
        next: (&Observation, u8),
        terminated: bool,
        truncated: bool,
    ) -> Experience {
        let terminal = terminated || (truncated && !self.bootstrap_on_timeout);
        Experience {
            obs: *obs,
            action: decision.action,
            target: Target::Bootstrap { reward, next_obs: *next.0, next_valid: next.1, terminal },
        }
    }

    /// y of an experience with the current network.
    pub fn target(&mut self, t: &Target) -> f32 {
        let (net, recall) = (&self.net, &mut self.recall);
        bootstrap(self.gamma, t, |next| net.q_values_recalled(next, recall))
    }

    /// What the network is trained on for `exps`: each with its target from the current network.
    /// The bootstrapped targets' next observations go through the network together (bit-identical
    /// to one at a time, and faster for a replay batch).
    fn fill_samples<'a>(&mut self, exps: impl Iterator<Item = &'a Experience> + Clone, samples: &mut Vec<Sample>) {
        let mut next_q = std::mem::take(&mut self.next_q);
        next_q.clear();
        self.net.q_values_batch_recalled(
            exps.clone().filter_map(|e| match &e.target {
                Target::Bootstrap { next_obs, terminal: false, .. } => Some(next_obs),
                _ => None,
            }),
            &mut next_q,
            &self.recall,
        );
        let mut next = next_q.iter();
        samples.extend(exps.map(|e| Sample {
            obs: e.obs,
            action: e.action as usize,
            y: bootstrap(self.gamma, &e.target, |_| *next.next().expect("one Q per bootstrapped target")),
        }));
        self.next_q = next_q;
    }

    /// The trigger: whether the own experience `own`, made from `decision` in episode `episode`, is
    /// shared. Nothing is learned between acting and sharing, so `decision.q` is the current
    /// network's Q(o, ·) and |δ| = |y − Q(o, u)| costs only y (a forward pass on o′ when regular).
    pub fn should_share(&mut self, decision: &Decision, own: &Experience, episode: u32) -> bool {
        if self.transfer.shared == Shared::Nothing {
            return false;
        }
        let td =
            self.trigger.needs_td().then(|| (self.target(&own.target) - decision.q[decision.action as usize]).abs());
        self.trigger.fires(decision, episode, td)
    }

    /// Remember the Q a peer carried (Eq. 8); used from the next decision on.
    pub fn note_peer_q(&mut self, peer: usize, q: f32) {
        self.trigger.note_peer_q(peer, q);
    }

    /// One learning step on this step's experiences, already in sender-id order: synchronized
    /// (exactly these, then forgotten) or replay (into the buffer, then `replay_updates` sampled
    /// batches, one gradient step each).
    pub fn learn(&mut self, step: &[Experience]) {
        let updates = match &mut self.replay {
            None => 1,
            Some(buffer) => {
                for e in step {
                    buffer.push(*e);
                }
                self.replay_updates
            }
        };
        for _ in 0..updates {
            // Every target from the same network, before the step changes it.
            let mut samples = std::mem::take(&mut self.samples);
            samples.clear();
            match self.replay.take() {
                None => self.fill_samples(step.iter(), &mut samples),
                Some(buffer) => {
                    if buffer.len() >= self.replay_batch {
                        let mut picks = std::mem::take(&mut self.picks);
                        picks.clear();
                        buffer.draw(&mut self.rng, self.replay_batch, &mut picks);
                        self.fill_samples(picks.iter().map(|&i| buffer.get(i)), &mut samples);
                        self.picks = picks;
                    }
                    self.replay = Some(buffer);
                }
            }
            self.net.sgd_step_recalled(&samples, self.lr, &mut self.recall);
            self.samples = samples;
        }
    }

    pub fn replay_len(&self) -> usize {
        self.replay.as_ref().map_or(0, ReplayBuffer::len)
    }
}

/// y of an experience, given the network's Q values of its next observation when it bootstraps.
fn bootstrap(gamma: f32, t: &Target, q_next: impl FnOnce(&Observation) -> QValues) -> f32 {
    match t {
        Target::Fixed(y) => *y,
        Target::Bootstrap { reward, terminal: true, .. } => *reward,
        Target::Bootstrap { reward, next_obs, next_valid, terminal: false } => {
            reward + gamma * max_valid(&q_next(next_obs), *next_valid)
        }
    }
}

/// Highest Q among valid actions.
pub fn max_valid(q: &QValues, valid: u8) -> f32 {
    (0..N_ACTIONS).filter(|&a| is_valid(valid, a)).map(|a| q[a]).fold(f32::NEG_INFINITY, f32::max)
}

fn nth_valid(valid: u8, n: usize) -> usize {
    (0..N_ACTIONS).filter(|&a| is_valid(valid, a)).nth(n).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::config::build::ConfigBuilder;

    fn cfg(sets: &[&str]) -> Config {
        let mut b = ConfigBuilder::new();
        for s in sets {
            b.set(s).unwrap();
        }
        b.build().unwrap()
    }

    fn obs(seed: u32) -> Observation {
        std::array::from_fn(|i| ((i as u32 * 7 + seed * 13) % 10) as f32 / 10.0)
    }

    #[test]
    fn greedy_respects_the_mask_and_epsilon_schedule() {
        let mut l = Learner::new(&cfg(&["learner.epsilon_start=0.0", "learner.epsilon_floor=0.0"]), 0);
        for mask in 1u8..32 {
            let d = l.decide(&obs(1), mask, 0);
            assert!(is_valid(mask, d.action as usize));
            assert_eq!(d.q[d.action as usize], max_valid(&d.q, mask));
        }
        let l = Learner::new(&cfg(&[]), 0);
        assert_eq!(l.epsilon(0), 0.5);
        assert!((l.epsilon(100) - 0.45).abs() < 1e-12);
        assert_eq!(l.epsilon(5000), 0.005);
    }

    #[test]
    fn exploration_only_picks_valid_actions() {
        let mut l = Learner::new(&cfg(&["learner.epsilon_start=1.0"]), 0);
        let mut seen = [0; N_ACTIONS];
        for _ in 0..1000 {
            seen[l.decide(&obs(2), 0b10110, 0).action as usize] += 1;
        }
        assert_eq!(seen[0] + seen[3], 0);
        assert!(seen[1] > 250 && seen[2] > 250 && seen[4] > 250, "{seen:?}");
    }

    #[test]
    fn targets_follow_the_spec() {
        let mut l = Learner::new(&cfg(&[]), 0);
        let next = obs(3);
        let boot = Target::Bootstrap { reward: 0.1, next_obs: next, next_valid: 0b00110, terminal: false };
        let q = l.network().q_values(&next);
        assert_eq!(l.target(&boot), 0.1 + 0.9 * q[1].max(q[2]));
        let term = Target::Bootstrap { reward: 1.0, next_obs: next, next_valid: 0b11111, terminal: true };
        assert_eq!(l.target(&term), 1.0);
        assert_eq!(l.target(&Target::Fixed(0.42)), 0.42);
        let d = Decision { action: 2, q };
        let timeout = l.own_experience(&d, &obs(1), 0.0, (&next, 0b11111), false, true);
        assert_eq!(l.target(&timeout.target), 0.0, "a timeout is terminal by default");
        let mut lb = Learner::new(&cfg(&["learner.bootstrap_on_timeout=true"]), 0);
        let timeout = lb.own_experience(&d, &obs(1), 0.0, (&next, 0b11111), false, true);
        assert!(lb.target(&timeout.target) > 0.0);
    }

    #[test]
    fn synchronized_batch_is_independent_of_arrival_order() {
        // The driver sorts by sender; the learner then sees one order however messages arrived.
        let exps: Vec<Experience> = (0..4)
            .map(|i| Experience { obs: obs(i), action: (i % 5) as u8, target: Target::Fixed(0.1 * i as f32) })
            .collect();
        let mut a = Learner::new(&cfg(&["run.agents=4", "run.algo=es-aexp-sync-all"]), 0);
        let mut b = Learner::new(&cfg(&["run.agents=4", "run.algo=es-aexp-sync-all"]), 0);
        let mut arrived = vec![(3, exps[3]), (1, exps[1]), (0, exps[0]), (2, exps[2])];
        arrived.sort_by_key(|(sender, _)| *sender);
        a.learn(&exps);
        b.learn(&arrived.iter().map(|(_, e)| *e).collect::<Vec<_>>());
        assert_eq!(a.network(), b.network());
    }

    #[test]
    fn replay_fills_then_trains_on_samples() {
        let mut l =
            Learner::new(&cfg(&["run.algo=es-aexp-er", "transfer.replay_batch=4", "transfer.replay_capacity=6"]), 0);
        let before = l.network().clone();
        let e = Experience { obs: obs(1), action: 1, target: Target::Fixed(1.0) };
        l.learn(&[e, e, e]);
        assert_eq!(l.network(), &before, "no step before the buffer holds a batch");
        l.learn(&[e, e, e, e, e]);
        assert_eq!(l.replay_len(), 6);
        assert_ne!(l.network(), &before);
    }

    #[test]
    fn replay_updates_take_that_many_sampled_steps() {
        // k updates draw k batches from the stream and step k times: the same as k learn calls on
        // nothing new, which one update per call makes.
        let base = ["run.algo=es-aexp-er", "transfer.replay_batch=4", "transfer.replay_capacity=8"];
        let mut three = Learner::new(&cfg(&[&base[..], &["transfer.replay_updates=3"]].concat()), 0);
        let mut one = Learner::new(&cfg(&base), 0);
        let e = |i| Experience { obs: obs(i), action: (i % 5) as u8, target: Target::Fixed(0.2 * i as f32) };
        let step: Vec<Experience> = (0..5).map(e).collect();
        three.learn(&step);
        one.learn(&step);
        assert_ne!(three.network(), one.network());
        one.learn(&[]);
        one.learn(&[]);
        assert_eq!(three.network(), one.network());
    }

    #[test]
    fn the_schedule_shares_before_until_only() {
        let mut l = Learner::new(&cfg(&["run.algo=es-aexp-sync-all", "transfer.when=schedule", "transfer.until=7"]), 0);
        let d = Decision { action: 0, q: [0.5; 5] };
        assert!((0..7).all(|e| l.should_share(&d, &fixed(0.0), e)));
        assert!((7..100).all(|e| !l.should_share(&d, &fixed(0.0), e)));
    }

    /// An own experience shared augmented, with its y fixed.
    fn fixed(y: f32) -> Experience {
        Experience { obs: obs(1), action: 0, target: Target::Fixed(y) }
    }

    #[test]
    fn td_quantile_reads_y_minus_q_of_the_own_transition() {
        for shared in ["augmented", "regular"] {
            let sets = ["run.algo=es-aexp-sync-all", "transfer.when=td-quantile", "transfer.window=10"];
            let mut l = Learner::new(&cfg(&[&sets[..], &[&format!("transfer.shared={shared}")]].concat()), 0);
            let d = Decision { action: 2, q: [0.0, 0.0, 0.5, 0.0, 0.0] };
            // Terminal regular experience: y = r; augmented: y as fixed. |δ| = |y − 0.5|.
            let own = |y: f32| match shared {
                "augmented" => fixed(y),
                _ => Experience {
                    obs: obs(1),
                    action: 2,
                    target: Target::Bootstrap { reward: y, next_obs: obs(2), next_valid: 0b11111, terminal: true },
                },
            };
            // Warm-up with |δ| = 0.1 · i, then the window's 0.9 quantile (bandwidth 0.1) is 0.81.
            assert!((0..10).all(|i| l.should_share(&d, &own(0.5 + 0.1 * i as f32), 0)), "{shared}");
            assert!(l.should_share(&d, &own(0.5 - 0.85), 0), "{shared}: |δ| = 0.85");
            assert!(!l.should_share(&d, &own(0.5 + 0.8), 0), "{shared}: |δ| = 0.8");
        }
    }

    #[test]
    fn advice_is_greedy_and_followed_by_confidence() {
        let mut l = Learner::new(&cfg(&["run.algo=etl", "learner.epsilon_start=0.0", "learner.epsilon_floor=0.0"]), 0);
        let o = obs(4);
        let (a, q) = l.advise(&o, 0b01110).unwrap();
        let own = l.network().q_values(&o);
        assert_eq!(q, max_valid(&own, 0b01110));
        assert!((1..4).contains(&(a as usize)) && own[a as usize] == q);
        // Advice far better than own knowledge is followed; far worse is not (κ = 0.1).
        let bad = (0..N_ACTIONS).find(|&b| b != a as usize && is_valid(0b01110, b)).unwrap() as u8;
        let followed =
            (0..200).filter(|_| l.decide_advised(&o, 0b01110, 0, Some((bad, 5.0)), 0.1).action == bad).count();
        assert_eq!(followed, 200);
        let followed =
            (0..200).filter(|_| l.decide_advised(&o, 0b01110, 0, Some((bad, -5.0)), 0.1).action == bad).count();
        assert_eq!(followed, 0, "ε = 0 and the greedy action is not `bad`");
        assert!(!l.chance(0.0) && l.chance(1.0));
    }

    #[test]
    fn triggers_read_the_decision() {
        let mut l = Learner::new(&cfg(&["run.algo=s2es-h"]), 0);
        let d = Decision { action: 0, q: [0.5; 5] };
        assert!(l.should_share(&d, &fixed(0.0), 0), "uniform Q early: the entropy trigger fires");
        assert!(!l.should_share(&d, &fixed(0.0), 20_000), "uniform Q late: it refuses");
        let mut l = Learner::new(&cfg(&["run.algo=s2es-q"]), 0);
        l.note_peer_q(1, 0.9);
        l.note_peer_q(2, 0.9);
        let low = Decision { action: 0, q: [0.3; 5] };
        assert!(l.should_share(&low, &fixed(0.0), 0));
        assert!(!l.should_share(&low, &fixed(0.0), 9_999), "f(0.9, 10 000) ≈ 0.894 > 0.3");
        assert!(!Learner::new(&cfg(&["run.algo=iql"]), 0).should_share(&low, &fixed(0.0), 0));
    }
}
