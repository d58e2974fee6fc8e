//! When to share (docs/model.md §6): the modifying function (Eq. 7), the Q trigger (Eq. 8), the entropy
//! trigger (Eqs. 9–11), the schedule, SUPER's TD-quantile rule and rate-matched random sharing, as plain
//! functions of what the tank knows at decision time, and [`Trigger`], the one place that picks the rule.

use crate::network::{Decision, QValues};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2es_common::config::{TD_WARMUP, When, derive_seed};
use s2es_common::{Config, N_ACTIONS, Role};
use std::collections::VecDeque;

/// The ChaCha stream of the `random` rule's coin: the tank's own seed on a stream of its own, so
/// its draws move no other draw of the run (the learner's stream is stream 0).
const COIN_STREAM: u64 = 1;

/// The rule `transfer.when` names, with its parameters and what it remembers between transitions.
pub struct Trigger {
    when: When,
    me: usize,
    f: ModifyingFunction,
    h_t: f64,
    /// `schedule`: episodes (from 0) below this share.
    until: u32,
    /// Q_ij of Eq. 8: the Q carried by the last experience peer j shared (0 until it has).
    peer_q: Vec<f32>,
    /// `td-quantile` and `random`: the fraction of own transitions meant to be shared.
    bandwidth: f64,
    td: TdWindow,
    coin: Option<ChaCha8Rng>,
}

impl Trigger {
    /// Tank `me`'s rule of a run.
    pub fn new(cfg: &Config, me: usize) -> Trigger {
        let t = &cfg.transfer;
        let when = cfg.transfer().when;
        let coin = (when == When::Random).then(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(cfg.run.seed, Role::Agent(me)));
            rng.set_stream(COIN_STREAM);
            rng
        });
        Trigger {
            when,
            me,
            f: ModifyingFunction { a: t.a, b: t.b },
            h_t: t.h_t,
            until: t.until,
            peer_q: vec![0.0; cfg.run.agents as usize],
            bandwidth: t.bandwidth,
            td: TdWindow::new(if when == When::TdQuantile { t.window as usize } else { 0 }),
            coin,
        }
    }

    /// Whether [`Trigger::fires`] needs |δ| of the transition (one forward pass for regular experience).
    pub fn needs_td(&self) -> bool {
        self.when == When::TdQuantile
    }

    /// Whether the own transition made from `decision` in `episode` (from 0) is shared; `td` is its
    /// |δ| = |y − Q(o, u)|, given when [`Trigger::needs_td`] asks for it.
    pub fn fires(&mut self, decision: &Decision, episode: u32, td: Option<f32>) -> bool {
        let tau = episode as f64 + 1.0;
        match self.when {
            When::Always => true,
            When::QTrigger => q_trigger(decision.q[decision.action as usize], &self.peer_q, self.me, &self.f, tau),
            When::EntropyTrigger => entropy_trigger(&decision.q, &self.f, tau, self.h_t),
            When::Schedule => episode < self.until,
            When::TdQuantile => self.td.fires(td.expect("td-quantile is given |δ| (needs_td)"), self.bandwidth),
            When::Random => random_share(self.coin.as_mut().expect("the random rule has its coin"), self.bandwidth),
        }
    }

    /// Remember the Q a peer carried (Eq. 8); used from the next decision on.
    pub fn note_peer_q(&mut self, peer: usize, q: f32) {
        if let Some(slot) = self.peer_q.get_mut(peer) {
            *slot = q;
        }
    }
}

/// SUPER's quantile rule (Gerstgrasser et al., NeurIPS 2023) over the |δ| of the tank's last own
/// transitions: share iff |δ| > the (1 − bandwidth) quantile of the window, the current value not in
/// it. A tie at the threshold is not shared; while the window holds fewer than [`TD_WARMUP`] values,
/// everything is.
pub struct TdWindow {
    values: VecDeque<f32>,
    capacity: usize,
    scratch: Vec<f32>,
}

impl TdWindow {
    pub fn new(capacity: usize) -> TdWindow {
        TdWindow { values: VecDeque::with_capacity(capacity), capacity, scratch: Vec::with_capacity(capacity) }
    }

    /// Decide on `td` against the window, then add it (dropping the oldest value when full).
    pub fn fires(&mut self, td: f32, bandwidth: f64) -> bool {
        let share = self.values.len() < TD_WARMUP as usize || {
            self.scratch.clear();
            self.scratch.extend(self.values.iter().copied());
            td as f64 > quantile(&mut self.scratch, 1.0 - bandwidth)
        };
        if self.values.len() == self.capacity {
            self.values.pop_front();
        }
        self.values.push_back(td);
        share
    }
}

/// The `p` quantile of `xs` (not empty, no NaN) with linear interpolation between order statistics,
/// numpy's default: h = (n − 1)·p, x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎). Reorders `xs` (O(n), no sort).
pub fn quantile(xs: &mut [f32], p: f64) -> f64 {
    let h = (xs.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let k = h.floor() as usize;
    let (_, lo, above) = xs.select_nth_unstable_by(k, f32::total_cmp);
    let lo = *lo as f64;
    match above.iter().copied().min_by(f32::total_cmp) {
        Some(hi) if h > k as f64 => lo + (h - k as f64) * (hi as f64 - lo),
        _ => lo,
    }
}

/// Rate-matched, content-blind sharing: each own transition with probability `bandwidth`, one draw
/// of the tank's own coin per transition (also at bandwidth 1, so the coin's stream is the same).
pub fn random_share(coin: &mut ChaCha8Rng, bandwidth: f64) -> bool {
    coin.random::<f64>() < bandwidth
}

/// f(x, τ) = x / (1 + exp(−a(τ − b))) (Eq. 7): damps a trigger's threshold early in training so that
/// nearly everything is shared while the tanks know little.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModifyingFunction {
    pub a: f64,
    pub b: f64,
}

impl ModifyingFunction {
    /// `tau`: episodes experienced, counting from 1.
    pub fn apply(&self, x: f64, tau: f64) -> f64 {
        x / (1.0 + (-self.a * (tau - self.b)).exp())
    }
}

/// Q trigger (Eq. 8): share iff Q_i > mean over peers j of f(Q_ij, τ). `peer_q[j]` is the Q carried by
/// the last experience peer j shared (0 until it has); `me` is skipped. Without peers it always fires.
pub fn q_trigger(q_own: f32, peer_q: &[f32], me: usize, f: &ModifyingFunction, tau: f64) -> bool {
    let peers = peer_q.len().saturating_sub(1);
    if peers == 0 {
        return true;
    }
    let sum: f64 = peer_q.iter().enumerate().filter(|(j, _)| *j != me).map(|(_, &q)| f.apply(q as f64, tau)).sum();
    q_own as f64 > sum / peers as f64
}

/// H = −Σ p_m log p_m / log 5 with p_m = Q_m / Σ Q (Eqs. 9–10): 1 when the tank cannot tell its
/// actions apart, lower as it grows certain.
pub fn normalized_entropy(q: &QValues) -> f64 {
    let total: f64 = q.iter().map(|&v| v as f64).sum();
    let h: f64 = q.iter().map(|&v| v as f64 / total).filter(|&p| p > 0.0).map(|p| -p * p.ln()).sum();
    h / (N_ACTIONS as f64).ln()
}

/// Entropy trigger (Eq. 11): share iff f(H, τ) < H_T.
pub fn entropy_trigger(q: &QValues, f: &ModifyingFunction, tau: f64, h_t: f64) -> bool {
    f.apply(normalized_entropy(q), tau) < h_t
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::config::build::ConfigBuilder;

    fn trigger(sets: &[&str]) -> Trigger {
        let mut b = ConfigBuilder::new();
        for s in sets {
            b.set(s).unwrap();
        }
        Trigger::new(&b.build().unwrap(), 0)
    }

    #[test]
    fn quantile_interpolates_like_numpy() {
        // numpy.quantile([1, 2, 3, 4], q) for q = 0, 0.5, 0.9, 1: 1, 2.5, 3.7, 4.
        for (p, want) in [(0.0, 1.0), (0.5, 2.5), (0.9, 3.7), (1.0, 4.0)] {
            let mut xs = [4.0, 1.0, 3.0, 2.0];
            assert!((quantile(&mut xs, p) - want).abs() < 1e-6, "p = {p}");
        }
        assert_eq!(quantile(&mut [7.0], 0.3), 7.0);
        // Repeated values: h = 2.4 between the two 5s.
        assert_eq!(quantile(&mut [5.0, 1.0, 5.0, 9.0, 1.0, 5.0], 0.5), 5.0);
    }

    #[test]
    fn td_window_warms_up_then_shares_above_the_quantile_only() {
        let mut w = TdWindow::new(20);
        // The first 10 share whatever they are.
        assert!((0..10).all(|_| w.fires(0.0, 0.1)));
        // Window: ten 0s → the 0.9 quantile is 0; a tie at it is not shared, anything above is.
        assert!(!w.fires(0.0, 0.1));
        assert!(w.fires(1e-6, 0.1));
        // Window: 11 zeros and 1e-6 (h = 9.9 between two zeros) → 0.
        assert!(w.fires(0.5, 0.1));
        // Fill with 1..=20: the window keeps the last 20 only, whose 0.9 quantile is 18 + 0.1·(19 − 18).
        for v in 1..=20 {
            w.fires(v as f32, 0.1);
        }
        assert!(!w.fires(18.0, 0.1));
        // Now 2..=20 and 18: x₍₁₇₎ = 18, x₍₁₈₎ = 19 → 18.1 again.
        assert!(w.fires(18.2, 0.1));
        assert_eq!(w.values.len(), 20);
    }

    #[test]
    fn the_random_coin_shares_about_the_bandwidth_and_repeats_by_seed() {
        let draws = |seed: &str, me: usize| {
            let mut b = ConfigBuilder::new();
            for s in ["transfer.when=random", "transfer.bandwidth=0.2", seed] {
                b.set(s).unwrap();
            }
            let mut t = Trigger::new(&b.build().unwrap(), me);
            let d = Decision { action: 0, q: [0.0; 5] };
            (0..10_000).map(|_| t.fires(&d, 0, None)).collect::<Vec<_>>()
        };
        let a = draws("run.seed=3", 0);
        let share = a.iter().filter(|&&s| s).count() as f64 / a.len() as f64;
        assert!((share - 0.2).abs() < 0.015, "{share}");
        assert_eq!(a, draws("run.seed=3", 0));
        assert_ne!(a, draws("run.seed=4", 0));
        assert_ne!(a, draws("run.seed=3", 1));
        // The coin is not the learner's stream: stream 1 of the same seed differs from stream 0.
        let mut learner = ChaCha8Rng::seed_from_u64(derive_seed(3, Role::Agent(0)));
        let first: Vec<bool> = (0..64).map(|_| learner.random::<f64>() < 0.2).collect();
        assert_ne!(first, a[..64]);
    }

    #[test]
    fn only_td_quantile_asks_for_the_td_error() {
        assert!(trigger(&["transfer.when=td-quantile"]).needs_td());
        for w in ["always", "q-trigger", "entropy-trigger", "schedule", "random"] {
            assert!(!trigger(&[&format!("transfer.when={w}")]).needs_td(), "{w}");
        }
        let mut t = trigger(&["transfer.when=td-quantile", "transfer.window=10", "transfer.bandwidth=0.5"]);
        let d = Decision { action: 0, q: [0.0; 5] };
        assert!((0..10).all(|i| t.fires(&d, 0, Some(i as f32))), "warm-up");
        // Window 0..=9: median 4.5, shared above it; then 1..=9 and 4.6: median 4.8.
        assert!(t.fires(&d, 0, Some(4.6)) && !t.fires(&d, 0, Some(4.7)));
    }

    const F: ModifyingFunction = ModifyingFunction { a: 0.001, b: 5000.0 };

    #[test]
    fn modifying_function_by_hand() {
        // τ = b: the logistic is exactly ½.
        assert_eq!(F.apply(0.8, 5000.0), 0.4);
        // τ = 1: 1/(1+e^{4.999}) = 0.0067008...
        let v = F.apply(1.0, 1.0);
        assert!((v - 1.0 / (1.0 + 4.999f64.exp())).abs() < 1e-15);
        assert!((v - 0.006_699_502).abs() < 1e-9);
        // τ = 10 000: 1/(1+e^{-5}) = 0.993307...
        assert!((F.apply(1.0, 10_000.0) - 0.993_307_149_075_715_2).abs() < 1e-12);
    }

    #[test]
    fn q_trigger_by_hand() {
        // peers 1 and 2 last shared Q 0.6 and 0.8; at τ = b the threshold is mean(0.3, 0.4) = 0.35.
        let peer_q = [0.0, 0.6, 0.8];
        assert!(q_trigger(0.36, &peer_q, 0, &F, 5000.0));
        assert!(!q_trigger(0.34, &peer_q, 0, &F, 5000.0));
        // Own slot is ignored: agent 1's peers are 0 (Q 0) and 2 (0.8) → threshold 0.2.
        assert!(q_trigger(0.21, &peer_q, 1, &F, 5000.0));
        assert!(!q_trigger(0.19, &peer_q, 1, &F, 5000.0));
        // Early on almost everything passes: threshold ≈ 0.0067 · 0.7.
        assert!(q_trigger(0.01, &peer_q, 0, &F, 1.0));
        assert!(q_trigger(0.0, &[0.0], 0, &F, 1.0), "a lone tank has nobody to compare with");
    }

    #[test]
    fn entropy_by_hand() {
        assert!((normalized_entropy(&[0.3; 5]) - 1.0).abs() < 1e-12);
        // p = (0.5, 0.125 ×4): H = −(0.5 ln 0.5 + 4·0.125 ln 0.125)/ln 5
        let q = [0.8, 0.2, 0.2, 0.2, 0.2];
        let expect = -(0.5f64 * 0.5f64.ln() + 4.0 * 0.125 * 0.125f64.ln()) / 5f64.ln();
        assert!((normalized_entropy(&q) - expect).abs() < 1e-6);
        assert!((expect - 0.861_353).abs() < 1e-6);
        // At τ = b: f(H) = H/2 = 0.43 < 0.7 fires; at τ = 20 000 f ≈ H = 0.86 ≥ 0.7 refuses.
        assert!(entropy_trigger(&q, &F, 5000.0, 0.7));
        assert!(!entropy_trigger(&q, &F, 20_000.0, 0.7));
        // Uniform Q: f(1, τ) < 0.7 only while τ < b + ln(0.7/0.3)/a ≈ 5847.3.
        assert!(entropy_trigger(&[0.5; 5], &F, 5847.0, 0.7));
        assert!(!entropy_trigger(&[0.5; 5], &F, 5848.0, 0.7));
    }
}
