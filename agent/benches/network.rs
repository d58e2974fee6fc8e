//! Timing of the Q network (`cargo bench -p s2es-agent`): forward pass, forward+backward per sample
//! (batches of 1, 3, 32), and, for comparison, the alternatives the implementation was chosen over
//! (nalgebra matrix products, `f32::exp` sigmoid, no zero-input skipping). Plain `Instant` timing: each
//! case runs `REPS` rounds of `iters` operations and reports the fastest round, in ns per operation.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::{SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2es_agent::network::{HIDDEN, Network, QValues, Sample, sigmoid, sigmoid_exact};
use s2es_common::messages::{N_ACTIONS, OBS_LEN, Observation};

const REPS: usize = 7;
const POOL: usize = 4096;

/// Fastest of `REPS` rounds of `iters` calls of `op(k)`, ns per call.
fn time(name: &str, iters: usize, per_call: usize, mut op: impl FnMut(usize)) -> f64 {
    // Warm-up.
    for k in 0..iters / 10 {
        op(k);
    }
    let mut best = f64::INFINITY;
    for _ in 0..REPS {
        let t = Instant::now();
        for k in 0..iters {
            op(k);
        }
        best = best.min(t.elapsed().as_nanos() as f64 / (iters * per_call) as f64);
    }
    let unit = if per_call == 1 { "op" } else { "sample" };
    println!("{name:<58} {best:>8.1} ns/{unit}");
    best
}

/// Shaped like the real observations: 10 sonar readings `1/r`, one-hot bearing.
fn random_obs(rng: &mut impl Rng) -> Observation {
    let mut o = [0.0f32; OBS_LEN];
    for x in o.iter_mut().take(10) {
        *x = 1.0 / rng.random_range(1..=16) as f32;
    }
    o[10 + rng.random_range(0..8)] = 1.0;
    o
}

// ---- Alternatives ---------------------------------------------------------------------------------

/// nalgebra products: `σ(W1·o + b1)`, `σ(W2·h + b2)` with `W2·h = w2tᵀ·h`.
fn q_nalgebra(net: &Network, o: &Observation, sig: fn(f32) -> f32) -> QValues {
    let h = (net.w1() * SVector::<f32, OBS_LEN>::from(*o) + net.b1()).map(sig);
    let q = (net.w2t().tr_mul(&h) + net.b2()).map(sig);
    q.into()
}

/// The hand-written loops of the crate, with a chosen sigmoid and zero skipping on or off.
#[inline(always)]
fn q_loops(net: &Network, o: &Observation, sig: fn(f32) -> f32, skip_zeros: bool) -> QValues {
    let cols = &net.w1().data.0;
    let mut h = net.b1().data.0[0];
    for i in 0..OBS_LEN {
        let x = o[i];
        if !skip_zeros || x != 0.0 {
            for j in 0..HIDDEN {
                h[j] += x * cols[i][j];
            }
        }
    }
    for v in h.iter_mut() {
        *v = sig(*v);
    }
    let w = &net.w2t().data.0;
    let mut q = [0.0f32; N_ACTIONS];
    for k in 0..N_ACTIONS {
        let mut acc = [0.0f32; 4];
        for c in 0..HIDDEN / 4 {
            for l in 0..4 {
                acc[l] += w[k][c * 4 + l] * h[c * 4 + l];
            }
        }
        q[k] = sig((acc[0] + acc[1]) + (acc[2] + acc[3]) + net.b2()[k]);
    }
    q
}

/// The network's matrices, for the nalgebra training alternative.
struct NalNet {
    w1: SMatrix<f32, HIDDEN, OBS_LEN>,
    b1: SVector<f32, HIDDEN>,
    w2t: SMatrix<f32, HIDDEN, N_ACTIONS>,
    b2: SVector<f32, N_ACTIONS>,
}

/// One SGD step on one sample with nalgebra operations (rank-1 update `ger` for W1).
fn sgd1_nalgebra(net: &mut NalNet, s: &Sample, lr: f32) -> f32 {
    let o = SVector::<f32, OBS_LEN>::from(s.obs);
    let h = (net.w1 * o + net.b1).map(sigmoid);
    let u = s.action;
    let q = sigmoid(net.w2t.column(u).dot(&h) + net.b2[u]);
    let err = q - s.y;
    let d_out = err * q * (1.0 - q);
    let d_h = net.w2t.column(u).component_mul(&h.map(|v| v * (1.0 - v))) * d_out;
    net.w1.ger(-lr, &d_h, &o, 1.0);
    net.b1.axpy(-lr, &d_h, 1.0);
    net.w2t.column_mut(u).axpy(-lr * d_out, &h, 1.0);
    net.b2[u] -= lr * d_out;
    0.5 * err * err
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let net = Network::new(&mut rng, 0.5);
    let obs: Vec<Observation> = (0..POOL).map(|_| random_obs(&mut rng)).collect();
    let samples: Vec<Sample> = (0..POOL)
        .map(|_| Sample {
            obs: random_obs(&mut rng),
            action: rng.random_range(0..N_ACTIONS),
            y: rng.random_range(0.0..=1.0),
        })
        .collect();
    let m = POOL - 1;

    println!("== sigmoid (36 values)");
    let xs: Vec<[f32; HIDDEN]> = (0..POOL)
        .map(|_| std::array::from_fn(|_| rng.random_range(-4.0..4.0)))
        .collect();
    time("fast sigmoid ×36 (vectorized)", 2_000_000, 1, |k| {
        let mut v = *black_box(&xs[k & m]);
        for x in v.iter_mut() {
            *x = sigmoid(*x);
        }
        black_box(v);
    });
    time("exact sigmoid ×36 (f32::exp)", 2_000_000, 1, |k| {
        let mut v = *black_box(&xs[k & m]);
        for x in v.iter_mut() {
            *x = sigmoid_exact(*x);
        }
        black_box(v);
    });

    println!("== forward pass (all 5 Q values)");
    let fwd = time("Network::q_values", 5_000_000, 1, |k| {
        black_box(black_box(&net).q_values(black_box(&obs[k & m])));
    });
    time("Network::q_value (one action)", 5_000_000, 1, |k| {
        black_box(black_box(&net).q_value(black_box(&obs[k & m]), k % N_ACTIONS));
    });
    time("alt: same loops, no zero-input skip", 5_000_000, 1, |k| {
        black_box(q_loops(black_box(&net), black_box(&obs[k & m]), sigmoid, false));
    });
    time("alt: same loops, f32::exp sigmoid", 5_000_000, 1, |k| {
        black_box(q_loops(black_box(&net), black_box(&obs[k & m]), sigmoid_exact, true));
    });
    time("alt: nalgebra W1*o, W2t^T*h, fast sigmoid", 5_000_000, 1, |k| {
        black_box(q_nalgebra(black_box(&net), black_box(&obs[k & m]), sigmoid));
    });
    time("alt: nalgebra W1*o, W2t^T*h, f32::exp sigmoid", 5_000_000, 1, |k| {
        black_box(q_nalgebra(black_box(&net), black_box(&obs[k & m]), sigmoid_exact));
    });

    println!("== forward+backward (Network::sgd_step), per sample");
    let mut train = net.clone();
    let mut per_sample = Vec::new();
    for b in [1usize, 3, 32] {
        let iters = 3_000_000 / b;
        let t = time(&format!("sgd_step, batch of {b}"), iters, b, |k| {
            let start = (k * b) & m;
            let start = start.min(POOL - b);
            black_box(train.sgd_step(black_box(&samples[start..start + b]), 0.5));
        });
        per_sample.push(t);
    }
    time("Network::gradient, batch of 32 (no update)", 3_000_000 / 32, 32, |k| {
        let start = ((k * 32) & m).min(POOL - 32);
        black_box(black_box(&train).gradient(black_box(&samples[start..start + 32])));
    });
    time("Network::loss, batch of 32", 3_000_000 / 32, 32, |k| {
        let start = ((k * 32) & m).min(POOL - 32);
        black_box(black_box(&train).loss(black_box(&samples[start..start + 32])));
    });
    let mut alt = NalNet { w1: *net.w1(), b1: *net.b1(), w2t: *net.w2t(), b2: *net.b2() };
    time("alt: nalgebra ops (gemv, dot, ger), batch of 1", 3_000_000, 1, |k| {
        black_box(sgd1_nalgebra(&mut alt, black_box(&samples[k & m]), 0.5));
    });

    println!("== a run's worth: 5M forward passes + 3M forward+backward samples");
    for (b, t) in [1, 3, 32].iter().zip(&per_sample) {
        println!(
            "{:<58} {:>8.2} s",
            format!("with batches of {b}"),
            (5e6 * fwd + 3e6 * t) * 1e-9
        );
    }
}
