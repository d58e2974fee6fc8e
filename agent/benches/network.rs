//! Timing of the Q network (`cargo bench -p s2es-agent`): the forward pass, the forward passes of a
//! batch (`q_values_batch`) and forward+backward per sample (`sgd_step`) on batches of 1 to 32 (where
//! the lane groups begin to pay), and, for comparison, the alternatives the
//! implementation was chosen over: nalgebra matrix–vector products, an `f32::exp` sigmoid, skipping
//! zero inputs in the hidden layer, and a dense (no zero skipping) update of the input weights.
//!
//! Plain `std::time::Instant` timing: each case runs in `ROUNDS` rounds of a few milliseconds and
//! reports the fastest round (and the median), in ns per operation, so that a busy machine (other
//! builds on the other core) disturbs it as little as possible.

// The alternatives index like the kernels they stand in for.
#![allow(clippy::needless_range_loop)]

use std::hint::black_box;
use std::time::Instant;

use nalgebra::{SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2es_agent::network::{HIDDEN, Network, QValues, Sample, sigmoid, sigmoid_exact};
use s2es_common::messages::{N_ACTIONS, OBS_LEN, Observation};

const ROUNDS: usize = 40;
const POOL: usize = 4096;

/// Times `iters` calls of `op(k)` in `ROUNDS` rounds; prints the fastest and the median round in ns
/// per call divided by `per_call`, and returns the fastest.
fn time(name: &str, iters: usize, per_call: usize, mut op: impl FnMut(usize)) -> f64 {
    let per_round = (iters / ROUNDS).max(1);
    for k in 0..per_round {
        op(k); // warm-up
    }
    let mut rounds = Vec::with_capacity(ROUNDS);
    for r in 0..ROUNDS {
        let t = Instant::now();
        for k in r * per_round..(r + 1) * per_round {
            op(k);
        }
        rounds.push(t.elapsed().as_nanos() as f64 / (per_round * per_call) as f64);
    }
    rounds.sort_by(f64::total_cmp);
    let unit = if per_call == 1 { "op" } else { "sample" };
    println!("{name:<56} {:>7.1} ns/{unit:<6}  (median {:.1})", rounds[0], rounds[ROUNDS / 2]);
    rounds[0]
}

/// Shaped like the real observations: 10 sonar readings `1/r`, a one-hot bearing.
fn random_obs(rng: &mut impl Rng) -> Observation {
    let mut o = [0.0f32; OBS_LEN];
    for x in o.iter_mut().take(10) {
        *x = 1.0 / rng.random_range(1..=16) as f32;
    }
    o[10 + rng.random_range(0..8)] = 1.0;
    o
}

// ---- Alternatives, built from the public matrices ------------------------------------------------

/// The network's matrices, owned, for the alternatives that update them.
#[derive(Clone)]
struct Mats {
    w1: SMatrix<f32, HIDDEN, OBS_LEN>,
    b1: SVector<f32, HIDDEN>,
    w2t: SMatrix<f32, HIDDEN, N_ACTIONS>,
    b2: SVector<f32, N_ACTIONS>,
}

impl Mats {
    fn of(net: &Network) -> Mats {
        Mats { w1: *net.w1(), b1: *net.b1(), w2t: *net.w2t(), b2: *net.b2() }
    }
}

/// nalgebra products: `σ(W1·o + b1)`, then `σ(W2·h + b2)` as `w2tᵀ·h`.
#[inline(always)]
fn q_nalgebra(m: &Mats, o: &Observation, sig: impl Fn(f32) -> f32 + Copy) -> QValues {
    let h = (m.w1 * SVector::<f32, OBS_LEN>::from(*o) + m.b1).map(sig);
    let q = (m.w2t.tr_mul(&h) + m.b2).map(sig);
    q.into()
}

/// The crate's loops (column axpys, 4-lane dot products, padded output sigmoid), with a chosen
/// sigmoid and with or without skipping zero inputs.
#[inline(always)]
fn q_loops<const SKIP: bool>(m: &Mats, o: &Observation, sig: impl Fn(f32) -> f32 + Copy) -> QValues {
    let cols = &m.w1.data.0;
    let mut h = m.b1.data.0[0];
    for i in 0..OBS_LEN {
        let x = o[i];
        if !SKIP || x != 0.0 {
            for j in 0..HIDDEN {
                h[j] += x * cols[i][j];
            }
        }
    }
    for v in h.iter_mut() {
        *v = sig(*v);
    }
    let w = &m.w2t.data.0;
    let mut q = [0.0f32; 8];
    for k in 0..N_ACTIONS {
        let mut acc = [0.0f32; 4];
        for c in 0..HIDDEN / 4 {
            for l in 0..4 {
                acc[l] += w[k][c * 4 + l] * h[c * 4 + l];
            }
        }
        q[k] = (acc[0] + acc[1]) + (acc[2] + acc[3]) + m.b2[k];
    }
    for v in q.iter_mut() {
        *v = sig(*v);
    }
    [q[0], q[1], q[2], q[3], q[4]]
}

/// One SGD step on one sample with nalgebra operations (gemv, dot, rank-1 `ger`, axpy).
#[inline(always)]
fn sgd1_nalgebra(m: &mut Mats, s: &Sample, lr: f32) -> f32 {
    let o = SVector::<f32, OBS_LEN>::from(s.obs);
    let h = (m.w1 * o + m.b1).map(sigmoid);
    let u = s.action;
    let q = sigmoid(m.w2t.column(u).dot(&h) + m.b2[u]);
    let err = q - s.y;
    let d_out = -lr * (err * (q * (1.0 - q)));
    let d_h = m.w2t.column(u).component_mul(&h.map(|v| v * (1.0 - v))) * d_out;
    m.w1.ger(1.0, &d_h, &o, 1.0);
    m.b1 += d_h;
    m.w2t.column_mut(u).axpy(d_out, &h, 1.0);
    m.b2[u] += d_out;
    0.5 * err * err
}

/// The crate's batch-of-one step with the input-weight update dense or skipping zero inputs.
#[inline(always)]
fn sgd1_loops<const SKIP: bool>(m: &mut Mats, s: &Sample, lr: f32) -> f32 {
    let cols = &m.w1.data.0;
    let mut h = m.b1.data.0[0];
    for i in 0..OBS_LEN {
        for j in 0..HIDDEN {
            h[j] += s.obs[i] * cols[i][j];
        }
    }
    for v in h.iter_mut() {
        *v = sigmoid(*v);
    }
    let u = s.action;
    let w = &m.w2t.data.0[u];
    let mut acc = [0.0f32; 4];
    for c in 0..HIDDEN / 4 {
        for l in 0..4 {
            acc[l] += w[c * 4 + l] * h[c * 4 + l];
        }
    }
    let q = sigmoid((acc[0] + acc[1]) + (acc[2] + acc[3]) + m.b2[u]);
    let err = q - s.y;
    let d_out = -lr * (err * (q * (1.0 - q)));
    let mut d_h = [0.0f32; HIDDEN];
    for j in 0..HIDDEN {
        d_h[j] = (d_out * w[j]) * (h[j] * (1.0 - h[j]));
    }
    m.b2[u] += d_out;
    let w = &mut m.w2t.data.0[u];
    for j in 0..HIDDEN {
        w[j] += d_out * h[j];
    }
    let b1 = &mut m.b1.data.0[0];
    for j in 0..HIDDEN {
        b1[j] += d_h[j];
    }
    let cols = &mut m.w1.data.0;
    for i in 0..OBS_LEN {
        let x = s.obs[i];
        if !SKIP || x != 0.0 {
            for j in 0..HIDDEN {
                cols[i][j] += x * d_h[j];
            }
        }
    }
    0.5 * err * err
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let net = Network::new(&mut rng, 0.5);
    let mats = Mats::of(&net);
    let obs: Vec<Observation> = (0..POOL).map(|_| random_obs(&mut rng)).collect();
    let samples: Vec<Sample> = (0..POOL)
        .map(|_| Sample {
            obs: random_obs(&mut rng),
            action: rng.random_range(0..N_ACTIONS),
            y: rng.random_range(0.0..=1.0),
        })
        .collect();
    let m = POOL - 1;
    const FWD: usize = 4_000_000;
    const TRAIN: usize = 2_000_000;

    println!("== sigmoid of 36 values");
    let xs: Vec<[f32; HIDDEN]> = (0..POOL).map(|_| std::array::from_fn(|_| rng.random_range(-4.0..4.0))).collect();
    time("fast sigmoid (crate)", FWD, 1, |k| {
        let mut v = *black_box(&xs[k & m]);
        for x in v.iter_mut() {
            *x = sigmoid(*x);
        }
        black_box(v);
    });
    time("exact sigmoid, f32::exp", FWD, 1, |k| {
        let mut v = *black_box(&xs[k & m]);
        for x in v.iter_mut() {
            *x = sigmoid_exact(*x);
        }
        black_box(v);
    });

    println!("== forward pass");
    let fwd = time("Network::q_values (all 5 Q)", FWD, 1, |k| {
        black_box(black_box(&net).q_values(black_box(&obs[k & m])));
    });
    time("Network::q_value (one action)", FWD, 1, |k| {
        black_box(black_box(&net).q_value(black_box(&obs[k & m]), k % N_ACTIONS));
    });
    time("alt: crate loops, skipping zero inputs", FWD, 1, |k| {
        black_box(q_loops::<true>(black_box(&mats), black_box(&obs[k & m]), sigmoid));
    });
    time("alt: crate loops, f32::exp sigmoid", FWD, 1, |k| {
        black_box(q_loops::<false>(black_box(&mats), black_box(&obs[k & m]), sigmoid_exact));
    });
    time("alt: nalgebra gemv, fast sigmoid", FWD, 1, |k| {
        black_box(q_nalgebra(black_box(&mats), black_box(&obs[k & m]), sigmoid));
    });
    time("alt: nalgebra gemv, f32::exp sigmoid", FWD, 1, |k| {
        black_box(q_nalgebra(black_box(&mats), black_box(&obs[k & m]), sigmoid_exact));
    });

    println!("== forward passes of a batch (bootstrapped targets), per observation");
    let refs: Vec<&Observation> = obs.iter().collect();
    for b in [1usize, 2, 3, 4, 5, 6, 8, 32] {
        let mut out = Vec::with_capacity(64);
        time(&format!("Network::q_values_batch of {b}"), FWD / 2, b, |k| {
            out.clear();
            let start = ((k * b) & m).min(POOL - b);
            black_box(&net).q_values_batch(black_box(&refs[start..start + b]).iter().copied(), &mut out);
            black_box(&out);
        });
    }

    println!("== forward+backward+update, per sample");
    let mut per_sample = Vec::new();
    for b in [1usize, 2, 3, 4, 5, 8, 32] {
        let mut train = net.clone();
        let t = time(&format!("Network::sgd_step, batch of {b}"), TRAIN, b, |k| {
            let start = ((k * b) & m).min(POOL - b);
            black_box(train.sgd_step(black_box(&samples[start..start + b]), 0.5));
        });
        per_sample.push(t);
    }
    time("Network::gradient, batch of 32 (no update)", TRAIN, 32, |k| {
        let start = ((k * 32) & m).min(POOL - 32);
        black_box(black_box(&net).gradient(black_box(&samples[start..start + 32])));
    });
    time("Network::loss, batch of 32", TRAIN, 32, |k| {
        let start = ((k * 32) & m).min(POOL - 32);
        black_box(black_box(&net).loss(black_box(&samples[start..start + 32])));
    });
    let mut alt = mats.clone();
    time("alt: batch of 1, crate loops, dense w1 update", TRAIN, 1, |k| {
        black_box(sgd1_loops::<false>(&mut alt, black_box(&samples[k & m]), 0.5));
    });
    let mut alt = mats.clone();
    time("alt: batch of 1, crate loops, zero-skipping w1 update", TRAIN, 1, |k| {
        black_box(sgd1_loops::<true>(&mut alt, black_box(&samples[k & m]), 0.5));
    });
    let mut alt = mats.clone();
    time("alt: batch of 1, nalgebra gemv/dot/ger/axpy", TRAIN, 1, |k| {
        black_box(sgd1_nalgebra(&mut alt, black_box(&samples[k & m]), 0.5));
    });

    println!("== a run's worth: 5M forward passes + 3M forward+backward samples");
    for (b, t) in [1, 2, 3, 4, 5, 8, 32].iter().zip(&per_sample) {
        let total = (5e6 * fwd + 3e6 * t) * 1e-9;
        println!("{:<56} {total:>7.2} s", format!("training on batches of {b}"));
    }
}
