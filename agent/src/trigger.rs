//! When to share (docs/model.md §6): the modifying function (Eq. 7), the Q trigger (Eq. 8) and the entropy
//! trigger (Eqs. 9–11), as plain functions of what the tank knows at decision time.

use crate::network::QValues;
use s2es_common::N_ACTIONS;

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
