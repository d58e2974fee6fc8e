//! The Q network of one learner (docs/model.md §5): 18 inputs → 36 sigmoid hidden units → 5 sigmoid outputs, one
//! `Q ∈ (0,1)` per action, trained by plain SGD on the batch mean of `½(y − Q(o,u))²` where only the
//! taken action's output receives gradient.
//!
//! # Layout
//!
//! The parameters are nalgebra fixed-size matrices (also the serialized form), stored in the
//! orientation the hot loops want; the loops themselves are hand-written over the matrices' backing
//! arrays (`matrix.data.0`), which measured faster than nalgebra's own products (see the benchmark).
//!
//! * `w1: SMatrix<f32, 36, 18>` — `w1[(j, i)]` is the weight from input `i` to hidden unit `j`.
//!   nalgebra is column-major, so column `i` (the 36 weights fed by input `i`) is contiguous: the hidden
//!   layer is computed as `h = b1 + Σ_i o_i · w1[:, i]` (inputs in order), eighteen 36-wide "axpy"s
//!   that vectorize lane-parallel with the 36 sums kept in registers and no horizontal sums.
//! * `b1: SVector<f32, 36>`.
//! * `w2t: SMatrix<f32, 36, 5>` — the **transpose** of the output weight matrix `W2 (5×36)`:
//!   `w2t[(j, k)] = W2[k, j]`, the weight from hidden unit `j` to output `k`. Column `k` (all weights
//!   into output `k`) is contiguous, which is what both the forward dot products (four-lane partial
//!   sums, combined as `(l0 + l1) + (l2 + l3)`) and the backward pass (which only touches the taken
//!   action's row of `W2`) read. [`Network::w2`] returns `W2` itself.
//! * `b2: SVector<f32, 5>`.
//!
//! # Flat parameter order
//!
//! [`Network::params`], [`Network::set_params`], [`Network::from_params`], [`Gradient::to_flat`] and
//! the initialization draw order are all the same, [`N_PARAMS`] = 869 values:
//!
//! 1. `w1` column-major: index `i·36 + j` is `w1[(j, i)]` (input `i` → hidden `j`), 648 values;
//! 2. `b1`, index `648 + j`, 36 values;
//! 3. `w2t` column-major: index `684 + k·36 + j` is `W2[k, j]` (hidden `j` → output `k`), 180 values;
//! 4. `b2`, index `864 + k`, 5 values.
//!
//! [`Network::new`] draws every value, in exactly that order, one draw each, from
//! `rand::distr::Uniform::new_inclusive(−r, r)` (rand 0.9), so a seeded `ChaCha8Rng` fixes the network.
//!
//! # Learning
//!
//! [`Network::sgd_step`] does one forward and one backward pass per sample at the current parameters;
//! the factor `−lr/|B|` enters each sample's backward pass at its output (everything downstream is
//! linear in it), and once the whole batch is through, each sample's scaled gradient is added to the
//! parameters, in batch order. Inputs that are exactly `0` (7 of the 8 one-hot bearing inputs)
//! contribute exactly nothing, in the forward sums and in the input-weight gradient, and are skipped in
//! both (the `Nonzero` index list). Only the taken action's row of `W2` and entry of `b2` change.
//! [`Network::gradient`] sums the per-sample gradients, each scaled by `1/|B|`, in a stack
//! accumulator, in batch order. A learner hands its [`Recall`] to the `_recalled` variants: the
//! forward passes it ran to act and to bootstrap since the parameters last changed, which its next
//! step would otherwise run again on the same bits (a tank trains on the observation it just acted
//! on); a recalled pass is the pass itself, so nothing changes (test `recalled_passes_change_no_bit`).
//!
//! The forward passes of a batch are independent (they all read the parameters before the update),
//! so groups of 8 samples run side by side, one sample per SIMD lane (`forward_lanes`); so do
//! the bootstrapped targets' forward passes ([`Network::q_values_batch`]). Each lane does exactly the
//! one-sample pass's operations in the same order, so a lane group changes no bit (test
//! `lanes_match_one_sample_at_a_time`). Within a group, several hidden units take the inputs side by
//! side, so that their chains of adds (and their sigmoids) overlap: the one-sample pass waits on
//! those chains (it is latency-bound), a group need not.
//!
//! # Determinism
//!
//! Everything is plain `f32` addition, multiplication and division in a fixed order (Rust never
//! reassociates or fuses float operations on its own; no `mul_add`, no FMA enabled), single-threaded,
//! no data-dependent algorithm choice: the same input gives bit-identical results on every run and on
//! every x86_64 machine. The kernels are compiled twice, for baseline SSE2 and for AVX2, and the
//! AVX2 copy runs where the CPU has it: wider registers, the same IEEE-exact operations per lane
//! (test `avx2_and_baseline_agree`). Skipping a zero input can change only the sign of a sum that is
//! zero, and `σ(+0) = σ(−0)`; it relies on finite weights, which the configuration's bounds on
//! `init_range` and `learning_rate` guarantee (test `skipping_zero_inputs_is_exact`).
//!
//! # Performance
//!
//! `cargo bench -p s2es-agent --bench network` on the 2-core development VM (AMD EPYC, AVX2), which
//! is noisy: compare builds side by side in one sitting. 2026-12-17 (quiet): a forward pass 154 ns,
//! the forward passes of 8 or more observations 77 ns each, an SGD step on a batch of one 157 ns, on
//! a batch of 32 145 ns per sample. The pass is latency-bound (the chains of 18 input sums and of
//! the sigmoid), which is why AVX2 alone gained little and the lane groups gain at large batches
//! only. Measured and rejected: nalgebra's own `W1·o` / `w2tᵀ·h` products, a branch per zero input
//! (mispredicted), an `f32::exp` sigmoid, a zeroed stack accumulator applied after the batch, lane
//! groups of fewer than 7 samples (a group costs about 8 × 0.8 one-sample passes).
//!
//! # Sigmoid
//!
//! [`sigmoid`] is `1 / (1 + e^{−x})` with a branch-free `e^{−x}`, which LLVM vectorizes over the 36
//! hidden units with baseline SSE2: round-to-nearest range reduction `e^z = 2^n·e^r` (the `1.5·2²³`
//! trick, no `roundps`), `r = z − n·ln 2` in two parts (Cody–Waite), a degree-6 polynomial for `e^r` on
//! `|r| ≤ ln2/2` (relative-error minimax, own error 3.4e-8), and `2^n` built from the exponent bits.
//! The input is clamped to [`SIGMOID_MIN_INPUT`]`..=`[`SIGMOID_MAX_INPUT`] = `[−80, 16]`; NaN
//! propagates. Against the exact sigmoid (f64) over `[−30, 30]` (3M evenly spaced points plus a dense
//! sweep of the f32 bit patterns in `[−2, 2]`): relative error ≤ 1.5e-7, absolute error ≤ 1.2e-7,
//! i.e. a couple of f32 ulps, asserted by the test `fast_sigmoid_error_bound`; ~2.4× faster than
//! `1/(1 + f32::exp(−x))`. The upper clamp at 16 costs at most `σ(∞) − σ(16) = 1.13e-7` absolute —
//! below the f32 spacing just under 1 — and guarantees an output **strictly below 1** in f32 (an
//! exact f32 sigmoid returns exactly `1.0` from `x ≈ 16.6` on); the lower clamp keeps `e^{−x}` finite,
//! so an output is always `≥ σ(−80) ≈ 1.8e-35 > 0`. Hence every Q value lies in the open interval
//! `(0, 1)` whatever the weights (unless they are NaN).

use nalgebra::{SMatrix, SVector};
use rand::distr::{Distribution, Uniform};
use s2es_common::messages::{N_ACTIONS, OBS_LEN, Observation};
use serde::{Deserialize, Serialize};

/// An action choice and the Q values it was made from (the triggers read them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub action: u8,
    pub q: QValues,
}

/// Hidden units.
pub const HIDDEN: usize = 36;
/// Number of parameters: `36·18 + 36 + 5·36 + 5`.
pub const N_PARAMS: usize = HIDDEN * OBS_LEN + HIDDEN + N_ACTIONS * HIDDEN + N_ACTIONS;
/// Initialization range of docs/model.md §5: weights and biases uniform in `[−0.5, 0.5]`.
pub const DEFAULT_INIT_RANGE: f32 = 0.5;

const OFF_B1: usize = HIDDEN * OBS_LEN;
const OFF_W2: usize = OFF_B1 + HIDDEN;
const OFF_B2: usize = OFF_W2 + N_ACTIONS * HIDDEN;

/// One Q value per action, in `(0, 1)`.
pub type QValues = [f32; N_ACTIONS];

/// One training example: the network is pulled towards `Q(obs, action) = y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub obs: Observation,
    /// `0..N_ACTIONS`; the learning functions panic otherwise.
    pub action: usize,
    pub y: f32,
}

/// The Q network. See the module documentation for the layout and the flat parameter order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Network {
    w1: SMatrix<f32, HIDDEN, OBS_LEN>,
    b1: SVector<f32, HIDDEN>,
    w2t: SMatrix<f32, HIDDEN, N_ACTIONS>,
    b2: SVector<f32, N_ACTIONS>,
}

/// Gradient of a batch mean loss, one entry per parameter, in the same layout as [`Network`].
#[derive(Clone, Debug, PartialEq)]
pub struct Gradient {
    /// `∂L/∂w1[(j, i)]`.
    pub w1: SMatrix<f32, HIDDEN, OBS_LEN>,
    pub b1: SVector<f32, HIDDEN>,
    /// `w2t[(j, k)] = ∂L/∂W2[k, j]`.
    pub w2t: SMatrix<f32, HIDDEN, N_ACTIONS>,
    pub b2: SVector<f32, N_ACTIONS>,
}

impl Gradient {
    /// All zero.
    pub fn zeros() -> Gradient {
        Gradient { w1: SMatrix::zeros(), b1: SVector::zeros(), w2t: SMatrix::zeros(), b2: SVector::zeros() }
    }

    /// Flat view, in the order of [`Network::params`].
    pub fn to_flat(&self) -> Vec<f32> {
        flatten(&self.w1, &self.b1, &self.w2t, &self.b2)
    }
}

// ---------------------------------------------------------------------------------------------------
// Sigmoid.

/// Inputs below are treated as this value: keeps `e^{−x}` finite, so `sigmoid(x) ≥ 1.8e-35 > 0`.
pub const SIGMOID_MIN_INPUT: f32 = -80.0;
/// Inputs above are treated as this value, so that `sigmoid(x) < 1` in f32 (`σ(16) = 1 − 1.13e-7`).
pub const SIGMOID_MAX_INPUT: f32 = 16.0;

// e^z = 2^n · e^r with n = round(z·log2 e) and r = z − n·ln 2, computed Cody–Waite style with
// ln 2 = LN2_HI + LN2_LO (LN2_HI has 9 significant bits, so n·LN2_HI is exact), |r| ≤ ln2/2; then
// e^r ≈ 1 + r + r²·(C2 + C3·r + C4·r² + C5·r³ + C6·r⁴), a relative-error minimax fit (Remez, in
// mpmath) on [−ln2/2, ln2/2] whose own error is 3.4e-8, about half an f32 ulp. The fit's
// coefficients (0.499999999965, 0.166666665157, 0.0416680497684, 0.00835480784789,
// 0.00138731267635) are written rounded to f32.
const LOG2E: f32 = std::f32::consts::LOG2_E;
const LN2_HI: f32 = 355.0 / 512.0;
const LN2_LO: f32 = -2.121_944_4e-4;
const C2: f32 = 0.5;
const C3: f32 = 0.166_666_67;
const C4: f32 = 0.041_668_05;
const C5: f32 = 0.008_354_808;
const C6: f32 = 0.001_387_312_7;
/// 1.5·2²³: adding it rounds a float of magnitude < 2²² to the nearest integer (ties to even), which
/// then sits in the low mantissa bits. Branch-free and SSE2-only (no `roundps`).
const ROUND_MAGIC: f32 = 12_582_912.0;

/// Fast deterministic logistic function `1 / (1 + e^{−x})`; accuracy in the module documentation.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    // Comparisons rather than f32::clamp: NaN passes through (and then propagates), no panics.
    let x = if x < SIGMOID_MIN_INPUT { SIGMOID_MIN_INPUT } else { x };
    let x = if x > SIGMOID_MAX_INPUT { SIGMOID_MAX_INPUT } else { x };
    let z = -x; // e^z with z ∈ [−16, 80]
    let t = z * LOG2E + ROUND_MAGIC;
    let n = t - ROUND_MAGIC; // round(z·log2 e) ∈ [−23, 115], as a float
    let n_bits = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits()); // the same integer, two's complement
    let r = (z - n * LN2_HI) - n * LN2_LO;
    let r2 = r * r;
    let p = ((((C6 * r + C5) * r + C4) * r + C3) * r + C2) * r2 + r + 1.0;
    // 2^n: biased exponent n + 127 ∈ [104, 242], always a normal float.
    let scale = f32::from_bits(n_bits.wrapping_add(127) << 23);
    1.0 / (1.0 + p * scale)
}

/// [`sigmoid`] on every element; vectorizes.
#[inline(always)]
fn sigmoid_in_place<const N: usize>(v: &mut [f32; N]) {
    for x in v.iter_mut() {
        *x = sigmoid(*x);
    }
}

/// Exact-as-f32-allows logistic function via `f32::exp`, for comparisons (tests, benchmarks).
pub fn sigmoid_exact(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

// ---------------------------------------------------------------------------------------------------
// Small kernels on plain arrays (the nalgebra storages' arrays).

/// `a · b` with four independent partial sums (lanes), so that it vectorizes; fixed summation order.
#[inline(always)]
fn dot(a: &[f32; HIDDEN], b: &[f32; HIDDEN]) -> f32 {
    const L: usize = 4;
    let mut acc = [0.0f32; L];
    for c in 0..HIDDEN / L {
        for l in 0..L {
            acc[l] += a[c * L + l] * b[c * L + l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

const _: () = assert!(HIDDEN.is_multiple_of(4));

/// `acc += x · v`.
#[inline(always)]
fn axpy(acc: &mut [f32; HIDDEN], x: f32, v: &[f32; HIDDEN]) {
    for j in 0..HIDDEN {
        acc[j] += x * v[j];
    }
}

fn flatten(
    w1: &SMatrix<f32, HIDDEN, OBS_LEN>,
    b1: &SVector<f32, HIDDEN>,
    w2t: &SMatrix<f32, HIDDEN, N_ACTIONS>,
    b2: &SVector<f32, N_ACTIONS>,
) -> Vec<f32> {
    let mut p = Vec::with_capacity(N_PARAMS);
    p.extend_from_slice(w1.as_slice());
    p.extend_from_slice(b1.as_slice());
    p.extend_from_slice(w2t.as_slice());
    p.extend_from_slice(b2.as_slice());
    debug_assert_eq!(p.len(), N_PARAMS);
    p
}

/// Parameter-shaped arrays that per-sample contributions are added into: the stack accumulator of
/// [`Network::gradient`], or the network's own storage ([`Network::sgd_step`]).
struct Target<'a> {
    w1: &'a mut [[f32; HIDDEN]; OBS_LEN],
    b1: &'a mut [f32; HIDDEN],
    w2t: &'a mut [[f32; HIDDEN]; N_ACTIONS],
    b2: &'a mut [f32; N_ACTIONS],
}

/// Stack accumulator of scaled per-sample gradients ([`Network::gradient`]).
struct Accum {
    w1: [[f32; HIDDEN]; OBS_LEN],
    b1: [f32; HIDDEN],
    w2t: [[f32; HIDDEN]; N_ACTIONS],
    b2: [f32; N_ACTIONS],
}

impl Accum {
    #[inline(always)]
    fn zeros() -> Accum {
        Accum { w1: [[0.0; HIDDEN]; OBS_LEN], b1: [0.0; HIDDEN], w2t: [[0.0; HIDDEN]; N_ACTIONS], b2: [0.0; N_ACTIONS] }
    }

    #[inline(always)]
    fn target(&mut self) -> Target<'_> {
        Target { w1: &mut self.w1, b1: &mut self.b1, w2t: &mut self.w2t, b2: &mut self.b2 }
    }
}

thread_local! {
    /// Per-sample backward results of the batch in progress ([`Network::sgd_step`]).
    static SCRATCH: std::cell::RefCell<Vec<Backward>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// What one forward+backward pass of a sample yields.
struct Backward {
    /// ½(y − Q)².
    loss: f32,
    /// `scale · ∂½(y−Q)²/∂a` for the output pre-activation `a` of the taken action.
    d_out: f32,
    /// Hidden activations.
    h: [f32; HIDDEN],
    /// `scale · ∂½(y−Q)²/∂(hidden pre-activations)`.
    d_h: [f32; HIDDEN],
    /// The sample's nonzero inputs.
    nz: Nonzero,
}

/// Adds one sample's scaled gradient into `t`: `b2[u] += d_out`, `w2t[u] += d_out·h`, `b1 += d_h`,
/// `w1[:, i] += o_i·d_h` for every input `o_i ≠ 0` (a zero input contributes exactly nothing).
#[inline(always)]
fn add_sample(t: Target<'_>, obs: &Observation, u: usize, bw: &Backward) {
    t.b2[u] += bw.d_out;
    axpy(&mut t.w2t[u], bw.d_out, &bw.h);
    for j in 0..HIDDEN {
        t.b1[j] += bw.d_h[j];
    }
    for &i in bw.nz.indices() {
        axpy(&mut t.w1[i as usize], obs[i as usize], &bw.d_h);
    }
}

/// The inputs of an observation that are not exactly `0`, in input order. A zero input adds
/// `0·w = ±0` to a hidden pre-activation, which changes nothing but perhaps the sign of a sum that is
/// itself zero, and `σ(+0) = σ(−0)`; and it adds `±0` to its weights' gradient. So both passes skip
/// it and stay bit-identical to the dense sums, as long as every weight is finite (they start in
/// `[−r, r]` with r ≤ 10 and each update is bounded: with the configuration's learning rates no run
/// can leave f32's range). The list is built branch-free: 7 of the 8 bearing inputs are zero,
/// but which ones varies from step to step, and a branch per input mispredicts.
#[derive(Clone, Copy)]
struct Nonzero {
    idx: [u8; OBS_LEN],
    len: usize,
}

impl Nonzero {
    #[inline(always)]
    fn of(o: &Observation) -> Nonzero {
        let mut idx = [0u8; OBS_LEN];
        let mut len = 0;
        for (i, &x) in o.iter().enumerate() {
            // len ≤ i here, so the index stays in bounds.
            idx[len.min(OBS_LEN - 1)] = i as u8;
            len += (x != 0.0) as usize;
        }
        Nonzero { idx, len }
    }

    #[inline(always)]
    fn indices(&self) -> &[u8] {
        &self.idx[..self.len]
    }
}

/// Observations per group of [`Network::forward_lanes`]: one AVX2 register of `f32` (two SSE2 ones).
const LANES: usize = 8;
/// Hidden units whose sums [`Network::forward_lanes`] runs side by side: six registers of 8 lanes
/// (AVX2; twelve SSE2 ones), which leaves room in the 16 for an input and its weight.
const UNITS: usize = 6;
const _: () = assert!(HIDDEN.is_multiple_of(UNITS));
/// Smallest group worth the lanes: a group pads to [`LANES`] and does not skip zero inputs, so fewer
/// observations run faster one at a time (measured: with groups from 5 samples on, and groups of 4
/// for 2–4, a 3-tank S²ES-Q run was 0.77–0.94× as fast as with this).
const MIN_LANES: usize = 7;

/// `obs` (1 to [`LANES`] of them) padded to [`LANES`] with its last.
#[inline(always)]
fn padded<'a>(obs: &[&'a Observation]) -> [&'a Observation; LANES] {
    // A loop, not `array::from_fn`: its closure would be compiled apart, without AVX2.
    let mut out = [obs[0]; LANES];
    for (l, o) in out.iter_mut().enumerate() {
        *o = obs[l.min(obs.len() - 1)];
    }
    out
}

/// A sample's action, which indexes the output layer. Panics if it is out of range.
#[inline(always)]
fn checked_action(s: &Sample) -> usize {
    assert!(s.action < N_ACTIONS, "Sample::action {} out of range", s.action);
    s.action
}

/// Forward passes a learner ran at the network's current parameters, kept for its learning step:
/// a tank's step acts on `o` and then, before anything else changes the network, trains on `o` (and
/// may bootstrap on the same next observation twice), so the same pass would run twice on the same
/// bits and give the same bits. Kept by the observation's bit pattern, two at a time (the acting
/// observation and the next one); [`Network::sgd_step_recalled`] forgets them when it changes the
/// parameters, and a `Recall` is only ever used with the one network it was filled from.
#[derive(Default)]
pub struct Recall {
    slots: [Option<Pass>; 2],
    /// The slot the next pass goes into.
    next: usize,
}

/// One forward pass: its observation's bits, the hidden activations and the Q values.
struct Pass {
    key: [u32; OBS_LEN],
    h: [f32; HIDDEN],
    q: QValues,
}

#[inline(always)]
fn key_of(o: &Observation) -> [u32; OBS_LEN] {
    let mut k = [0u32; OBS_LEN];
    for (k, x) in k.iter_mut().zip(o) {
        *k = x.to_bits();
    }
    k
}

impl Recall {
    pub fn new() -> Recall {
        Recall::default()
    }

    #[inline(always)]
    fn get(&self, o: &Observation) -> Option<&Pass> {
        let key = key_of(o);
        self.slots.iter().flatten().find(|p| p.key == key)
    }

    #[inline(always)]
    fn put(&mut self, pass: Pass) {
        self.slots[self.next] = Some(pass);
        self.next = (self.next + 1) % self.slots.len();
    }

    fn forget(&mut self) {
        *self = Recall::default();
    }
}

/// Runs `f` compiled for AVX2 when the CPU has it, else for the baseline (SSE2). Both compile the
/// same loops: each lane does the same IEEE-exact `f32` operations in the same order, AVX2 only
/// holds twice as many hidden units in a register (no FMA is enabled, and Rust never fuses or
/// reassociates on its own), so the results are bit-identical (test `avx2_and_baseline_agree`).
#[inline(always)]
fn fastest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { with_avx2(f) };
    }
    f()
}

/// `f` inlined into a function compiled with AVX2 (the kernels are all `#[inline(always)]`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

// ---------------------------------------------------------------------------------------------------

impl Network {
    /// Every weight and bias uniform in `[−init_range, init_range]`, drawn in the flat parameter order
    /// (module documentation). Panics if `init_range` is negative or not finite.
    pub fn new(rng: &mut impl rand::Rng, init_range: f32) -> Network {
        assert!(init_range.is_finite() && init_range >= 0.0, "init_range must be finite and ≥ 0, got {init_range}");
        let dist = Uniform::new_inclusive(-init_range, init_range).expect("valid uniform range");
        let p: Vec<f32> = (0..N_PARAMS).map(|_| dist.sample(rng)).collect();
        Network::from_params(&p)
    }

    /// A network from the flat parameters (module documentation). Panics unless `p.len() == N_PARAMS`.
    pub fn from_params(p: &[f32]) -> Network {
        let mut net =
            Network { w1: SMatrix::zeros(), b1: SVector::zeros(), w2t: SMatrix::zeros(), b2: SVector::zeros() };
        net.set_params(p);
        net
    }

    /// Flat copy of all parameters, in the documented order.
    pub fn params(&self) -> Vec<f32> {
        flatten(&self.w1, &self.b1, &self.w2t, &self.b2)
    }

    /// Overwrites all parameters from the flat order. Panics unless `p.len() == N_PARAMS`.
    pub fn set_params(&mut self, p: &[f32]) {
        assert_eq!(p.len(), N_PARAMS, "Network::set_params: wrong parameter count");
        self.w1.as_mut_slice().copy_from_slice(&p[..OFF_B1]);
        self.b1.as_mut_slice().copy_from_slice(&p[OFF_B1..OFF_W2]);
        self.w2t.as_mut_slice().copy_from_slice(&p[OFF_W2..OFF_B2]);
        self.b2.as_mut_slice().copy_from_slice(&p[OFF_B2..]);
    }

    /// Hidden weights, `w1[(j, i)]`: input `i` → hidden `j`.
    pub fn w1(&self) -> &SMatrix<f32, HIDDEN, OBS_LEN> {
        &self.w1
    }
    pub fn b1(&self) -> &SVector<f32, HIDDEN> {
        &self.b1
    }
    /// Output weights `W2 (5×36)`, `W2[(k, j)]`: hidden `j` → output `k` (a transposed copy).
    pub fn w2(&self) -> SMatrix<f32, N_ACTIONS, HIDDEN> {
        self.w2t.transpose()
    }
    /// The stored form of the output weights, `w2t = W2ᵀ`.
    pub fn w2t(&self) -> &SMatrix<f32, HIDDEN, N_ACTIONS> {
        &self.w2t
    }
    pub fn b2(&self) -> &SVector<f32, N_ACTIONS> {
        &self.b2
    }

    /// Hidden activations `σ(b1 + W1·o)`, summed over the nonzero inputs `nz` of `o` in input order.
    #[inline(always)]
    fn hidden(&self, o: &Observation, nz: &Nonzero) -> [f32; HIDDEN] {
        let cols = &self.w1.data.0;
        let mut h = self.b1.data.0[0];
        for &i in nz.indices() {
            axpy(&mut h, o[i as usize], &cols[i as usize]);
        }
        sigmoid_in_place(&mut h);
        h
    }

    /// [`Network::q_values`] of every observation of `obs`, appended to `out` in order; bit-identical
    /// to one call per observation, and faster for more than a few of them.
    pub fn q_values_batch<'a>(&self, obs: impl IntoIterator<Item = &'a Observation>, out: &mut Vec<QValues>) {
        self.q_values_batch_recalled(obs, out, &Recall::new())
    }

    /// [`Network::q_values_batch`], taking a pass from `recall` where it has one (same bits).
    pub fn q_values_batch_recalled<'a>(
        &self,
        obs: impl IntoIterator<Item = &'a Observation>,
        out: &mut Vec<QValues>,
        recall: &Recall,
    ) {
        fastest(
            #[inline(always)]
            || {
                const NONE: Observation = [0.0; OBS_LEN];
                let mut group = [&NONE; LANES];
                let mut n = 0;
                for o in obs {
                    group[n] = o;
                    n += 1;
                    if n == LANES {
                        self.q_values_group(&group[..n], out, recall);
                        n = 0;
                    }
                }
                self.q_values_group(&group[..n], out, recall);
            },
        )
    }

    /// The Q values of the observations of `group` (at most [`LANES`]), in lanes if they are enough.
    #[inline(always)]
    fn q_values_group(&self, group: &[&Observation], out: &mut Vec<QValues>, recall: &Recall) {
        if group.len() < MIN_LANES {
            for o in group {
                out.push(match recall.get(o) {
                    Some(p) => p.q,
                    None => self.q_values_in(o),
                });
            }
        } else {
            out.extend_from_slice(&self.forward_lanes(&padded(group)).1[..group.len()]);
        }
    }

    /// The forward passes of [`LANES`] observations at once, one per lane: each lane computes its
    /// observation's sums in exactly the order of the one-observation pass (over every input, which
    /// gives the same bits as skipping the zero ones: see [`Nonzero`]). The work is laid out so that
    /// no sum waits on another: [`UNITS`] hidden units at a time, each one register of the lanes, take
    /// the inputs in order side by side (independent chains of adds instead of one chain of 18
    /// per unit), and their sigmoids run side by side too; the output sums are the four partial sums
    /// of [`dot`], lane by lane. Returns each observation's hidden activations and Q values.
    #[inline(always)]
    fn forward_lanes(&self, obs: &[&Observation; LANES]) -> ([[f32; HIDDEN]; LANES], [QValues; LANES]) {
        let mut x = [[0.0f32; LANES]; OBS_LEN];
        for (l, o) in obs.iter().enumerate() {
            for i in 0..OBS_LEN {
                x[i][l] = o[i];
            }
        }
        let (w1, b1) = (&self.w1.data.0, &self.b1.data.0[0]);
        let mut hl = [[0.0f32; LANES]; HIDDEN];
        for first in (0..HIDDEN).step_by(UNITS) {
            let mut a = [[0.0f32; LANES]; UNITS];
            for (u, a) in a.iter_mut().enumerate() {
                *a = [b1[first + u]; LANES];
            }
            for i in 0..OBS_LEN {
                for (u, a) in a.iter_mut().enumerate() {
                    let w = w1[i][first + u];
                    for l in 0..LANES {
                        a[l] += x[i][l] * w;
                    }
                }
            }
            for (u, a) in a.iter_mut().enumerate() {
                sigmoid_in_place(a);
                hl[first + u] = *a;
            }
        }
        let (w2t, b2) = (&self.w2t.data.0, &self.b2.data.0[0]);
        let mut qa = [[0.0f32; LANES]; N_ACTIONS];
        for (k, qa) in qa.iter_mut().enumerate() {
            // The four partial sums of `dot`, lane by lane.
            let mut acc = [[0.0f32; LANES]; 4];
            for c in 0..HIDDEN / 4 {
                for (p, acc) in acc.iter_mut().enumerate() {
                    let w = w2t[k][c * 4 + p];
                    for l in 0..LANES {
                        acc[l] += w * hl[c * 4 + p][l];
                    }
                }
            }
            for l in 0..LANES {
                qa[l] = (acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]) + b2[k];
            }
        }
        for qa in qa.iter_mut() {
            sigmoid_in_place(qa);
        }
        let mut q = [[0.0f32; N_ACTIONS]; LANES];
        for (k, qa) in qa.iter().enumerate() {
            for l in 0..LANES {
                q[l][k] = qa[l];
            }
        }
        let mut h = [[0.0f32; HIDDEN]; LANES];
        for (j, hl) in hl.iter().enumerate() {
            for l in 0..LANES {
                h[l][j] = hl[l];
            }
        }
        (h, q)
    }

    /// Forward pass: `Q(o, u)` for every action `u`.
    pub fn q_values(&self, o: &Observation) -> QValues {
        fastest(
            #[inline(always)]
            || self.q_values_in(o),
        )
    }

    /// [`Network::q_values`], from `recall` if it has the pass, else computed and kept there.
    pub fn q_values_recalled(&self, o: &Observation, recall: &mut Recall) -> QValues {
        if let Some(p) = recall.get(o) {
            return p.q;
        }
        let pass = fastest(
            #[inline(always)]
            || {
                let h = self.hidden(o, &Nonzero::of(o));
                Pass { key: key_of(o), h, q: self.q_of_hidden(&h) }
            },
        );
        let q = pass.q;
        recall.put(pass);
        q
    }

    #[inline(always)]
    fn q_values_in(&self, o: &Observation) -> QValues {
        self.q_of_hidden(&self.hidden(o, &Nonzero::of(o)))
    }

    /// The Q values from the hidden activations `s`.
    #[inline(always)]
    fn q_of_hidden(&self, s: &[f32; HIDDEN]) -> QValues {
        let w = &self.w2t.data.0;
        let b = &self.b2.data.0[0];
        // Padded to two SSE vectors for the sigmoid.
        let mut q = [0.0f32; 8];
        for ((q, w), b) in q.iter_mut().zip(w).zip(b) {
            *q = dot(w, s) + b;
        }
        sigmoid_in_place(&mut q);
        [q[0], q[1], q[2], q[3], q[4]]
    }

    /// `Q(o, u)` of one action, computing only that output; bit-identical to `q_values(o)[action]`.
    /// Panics if `action ≥ N_ACTIONS`.
    pub fn q_value(&self, o: &Observation, action: usize) -> f32 {
        fastest(
            #[inline(always)]
            || self.q_one(o, action),
        )
    }

    #[inline(always)]
    fn q_one(&self, o: &Observation, action: usize) -> f32 {
        let s = self.hidden(o, &Nonzero::of(o));
        sigmoid(dot(&self.w2t.data.0[action], &s) + self.b2.data.0[0][action])
    }

    /// Mean over the batch of `½(y − Q(o, u))²`; 0 for an empty batch. Bit-identical to what
    /// [`Network::sgd_step`] returns for the same batch. Panics if an action is out of range.
    pub fn loss(&self, batch: &[Sample]) -> f32 {
        if batch.is_empty() {
            return 0.0;
        }
        fastest(
            #[inline(always)]
            || {
                let mut sum = 0.0f32;
                for s in batch {
                    let e = s.y - self.q_one(&s.obs, s.action);
                    sum += 0.5 * e * e;
                }
                sum / batch.len() as f32
            },
        )
    }

    /// Forward and backward pass of one sample, the gradient scaled by `scale`. Panics if the action
    /// is out of range.
    #[inline(always)]
    fn backward(&self, s: &Sample, scale: f32) -> Backward {
        let u = checked_action(s);
        let nz = Nonzero::of(&s.obs);
        let h = self.hidden(&s.obs, &nz);
        let q = sigmoid(dot(&self.w2t.data.0[u], &h) + self.b2.data.0[0][u]);
        self.backward_from(s, nz, h, q, scale)
    }

    /// The backward pass of a sample from its forward pass: hidden activations `h` and the taken
    /// action's `q`.
    #[inline(always)]
    fn backward_from(&self, s: &Sample, nz: Nonzero, h: [f32; HIDDEN], q: f32, scale: f32) -> Backward {
        let w = &self.w2t.data.0[s.action];
        let err = q - s.y;
        // scale · ∂½(y−Q)²/∂a = scale · (Q − y) · Q(1 − Q).
        let d_out = scale * (err * (q * (1.0 - q)));
        let mut d_h = [0.0f32; HIDDEN];
        for j in 0..HIDDEN {
            d_h[j] = (d_out * w[j]) * (h[j] * (1.0 - h[j]));
        }
        Backward { loss: 0.5 * err * err, d_out, h, d_h, nz }
    }

    /// Σ over the batch of `scale ·` the per-sample gradients, in batch order.
    #[inline(always)]
    fn accumulate(&self, batch: &[Sample], scale: f32) -> Accum {
        let mut g = Accum::zeros();
        for s in batch {
            let bw = self.backward(s, scale);
            add_sample(g.target(), &s.obs, s.action, &bw);
        }
        g
    }

    /// Gradient of [`Network::loss`] with respect to every parameter, `Σ_b ∇(½(y_b − Q_b)²/|B|)`
    /// (each sample's gradient is scaled by `1/|B|` at its output). All zero for an empty batch.
    pub fn gradient(&self, batch: &[Sample]) -> Gradient {
        if batch.is_empty() {
            return Gradient::zeros();
        }
        let g = fastest(
            #[inline(always)]
            || self.accumulate(batch, 1.0 / batch.len() as f32),
        );
        Gradient {
            w1: SMatrix::from_data(nalgebra::ArrayStorage(g.w1)),
            b1: SVector::from_data(nalgebra::ArrayStorage([g.b1])),
            w2t: SMatrix::from_data(nalgebra::ArrayStorage(g.w2t)),
            b2: SVector::from_data(nalgebra::ArrayStorage([g.b2])),
        }
    }

    /// One plain SGD step on the batch mean loss, `θ ← θ + Σ_b (−lr/|B|)·∇½(y_b − Q_b)²`. One
    /// forward+backward pass per sample at the current `θ`, the factor `−lr/|B|` entering at the
    /// output; the per-sample results are kept in a thread-local scratch buffer and, once the whole
    /// batch is through, each sample's scaled gradient is added to the parameters in batch order.
    /// Returns the mean loss measured before the update. An empty batch is a no-op returning 0.
    /// Panics if an action is out of range (before changing anything).
    pub fn sgd_step(&mut self, batch: &[Sample], lr: f32) -> f32 {
        self.sgd_step_recalled(batch, lr, &mut Recall::new())
    }

    /// [`Network::sgd_step`], taking the forward passes `recall` has (same bits); `recall` is empty
    /// afterwards, unless the batch was empty (the parameters did not change).
    pub fn sgd_step_recalled(&mut self, batch: &[Sample], lr: f32, recall: &mut Recall) -> f32 {
        if batch.is_empty() {
            return 0.0;
        }
        let loss = fastest(
            #[inline(always)]
            || self.sgd_step_in(batch, lr, recall),
        );
        recall.forget();
        loss
    }

    /// One sample's forward (from `recall` if it has it) and backward pass.
    #[inline(always)]
    fn backward_recalled(&self, s: &Sample, scale: f32, recall: &Recall) -> Backward {
        match recall.get(&s.obs) {
            Some(p) => self.backward_from(s, Nonzero::of(&s.obs), p.h, p.q[checked_action(s)], scale),
            None => self.backward(s, scale),
        }
    }

    #[inline(always)]
    fn sgd_step_in(&mut self, batch: &[Sample], lr: f32, recall: &Recall) -> f32 {
        let n = batch.len();
        let scale = -(lr / n as f32);
        if n == 1 {
            let s = &batch[0];
            let bw = self.backward_recalled(s, scale, recall);
            add_sample(self.target(), &s.obs, s.action, &bw);
            return bw.loss;
        }
        // Taken out of the thread-local and put back, rather than used inside `with`'s closure,
        // which would be compiled apart from this function and without AVX2.
        let mut bws = SCRATCH.take();
        bws.clear();
        for group in batch.chunks(LANES) {
            if group.len() < MIN_LANES {
                // Loops, not `extend` over a closure: that would be compiled apart, without AVX2.
                for s in group {
                    bws.push(self.backward_recalled(s, scale, recall));
                }
            } else {
                let mut obs = [&group[0].obs; LANES];
                for (o, s) in obs.iter_mut().zip(group) {
                    *o = &s.obs;
                }
                let (h, q) = self.forward_lanes(&padded(&obs[..group.len()]));
                for (l, s) in group.iter().enumerate() {
                    let u = checked_action(s);
                    bws.push(self.backward_from(s, Nonzero::of(&s.obs), h[l], q[l][u], scale));
                }
            }
        }
        let mut loss = 0.0f32;
        for bw in bws.iter() {
            loss += bw.loss;
        }
        for (s, bw) in batch.iter().zip(bws.iter()) {
            add_sample(self.target(), &s.obs, s.action, bw);
        }
        SCRATCH.set(bws);
        loss / n as f32
    }

    #[inline(always)]
    fn target(&mut self) -> Target<'_> {
        Target {
            w1: &mut self.w1.data.0,
            b1: &mut self.b1.data.0[0],
            w2t: &mut self.w2t.data.0,
            b2: &mut self.b2.data.0[0],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    /// An observation shaped like the real ones: 10 sonar readings `1/r`, a one-hot bearing.
    fn random_obs(rng: &mut impl Rng) -> Observation {
        let mut o = [0.0f32; OBS_LEN];
        for x in o.iter_mut().take(10) {
            *x = 1.0 / rng.random_range(1..=16) as f32;
        }
        o[10 + rng.random_range(0..8)] = 1.0;
        o
    }

    /// Arbitrary dense inputs, for coverage of every input weight.
    fn dense_obs(rng: &mut impl Rng) -> Observation {
        std::array::from_fn(|_| rng.random_range(-1.0..=1.0))
    }

    fn random_batch(rng: &mut impl Rng, n: usize, dense: bool) -> Vec<Sample> {
        (0..n)
            .map(|_| Sample {
                obs: if dense { dense_obs(rng) } else { random_obs(rng) },
                action: rng.random_range(0..N_ACTIONS),
                y: rng.random_range(0.0..=1.0),
            })
            .collect()
    }

    // f64 reference straight from the flat parameters and the spec's formulas.
    fn ref_q(p: &[f64], o: &Observation, u: usize) -> f64 {
        let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
        let mut h = [0.0f64; HIDDEN];
        for (j, hj) in h.iter_mut().enumerate() {
            let mut a = p[OFF_B1 + j];
            for (i, &x) in o.iter().enumerate() {
                a += p[i * HIDDEN + j] * x as f64;
            }
            *hj = sig(a);
        }
        let mut a = p[OFF_B2 + u];
        for (j, &hj) in h.iter().enumerate() {
            a += p[OFF_W2 + u * HIDDEN + j] * hj;
        }
        sig(a)
    }

    fn ref_loss(p: &[f64], batch: &[Sample]) -> f64 {
        batch
            .iter()
            .map(|s| {
                let e = s.y as f64 - ref_q(p, &s.obs, s.action);
                0.5 * e * e
            })
            .sum::<f64>()
            / batch.len() as f64
    }

    #[test]
    fn forward_matches_f64_reference() {
        let mut r = rng(1);
        for _ in 0..20 {
            let net = Network::new(&mut r, 0.5);
            let p: Vec<f64> = net.params().iter().map(|&x| x as f64).collect();
            for _ in 0..20 {
                let o = if r.random() { random_obs(&mut r) } else { dense_obs(&mut r) };
                let q = net.q_values(&o);
                for (u, &qu) in q.iter().enumerate() {
                    let e = (qu as f64 - ref_q(&p, &o, u)).abs();
                    assert!(e < 1e-6, "q[{u}] off by {e}");
                    assert_eq!(qu, net.q_value(&o, u));
                }
            }
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut r = rng(2);
        for (n, dense) in [(1, true), (5, false), (32, true), (7, false)] {
            // A wider init range than the default, so that the hidden units are not all near-linear.
            let net = Network::new(&mut r, 1.0);
            let batch = random_batch(&mut r, n, dense);
            let g = net.gradient(&batch).to_flat();
            let p: Vec<f64> = net.params().iter().map(|&x| x as f64).collect();
            assert!((net.loss(&batch) as f64 - ref_loss(&p, &batch)).abs() < 1e-6);
            let eps = 1e-6;
            let mut max_g = 0.0f64;
            for k in 0..N_PARAMS {
                let mut pp = p.clone();
                pp[k] = p[k] + eps;
                let lp = ref_loss(&pp, &batch);
                pp[k] = p[k] - eps;
                let lm = ref_loss(&pp, &batch);
                let fd = (lp - lm) / (2.0 * eps);
                let an = g[k] as f64;
                max_g = max_g.max(fd.abs());
                assert!(
                    (an - fd).abs() <= 2e-6 + 1e-3 * fd.abs(),
                    "batch {n}: param {k}: analytic {an} vs finite difference {fd}"
                );
            }
            assert!(max_g > 1e-3, "degenerate test: gradient ~ 0");
        }
    }

    #[test]
    fn sgd_step_lowers_loss_and_reports_loss_before() {
        let mut r = rng(3);
        for n in [1, 3, 32] {
            let mut net = Network::new(&mut r, 0.5);
            let batch = random_batch(&mut r, n, false);
            let before = net.loss(&batch);
            let reported = net.sgd_step(&batch, 0.5);
            assert_eq!(reported, before);
            let after = net.loss(&batch);
            assert!(after < before, "batch {n}: loss {before} -> {after}");
            // Repeated steps keep lowering it.
            for _ in 0..200 {
                net.sgd_step(&batch, 0.5);
            }
            assert!(net.loss(&batch) < after);
        }
    }

    #[test]
    fn sgd_step_is_minus_lr_times_gradient() {
        let mut r = rng(4);
        let net = Network::new(&mut r, 0.5);
        let batch = random_batch(&mut r, 9, true);
        let g = net.gradient(&batch).to_flat();
        let mut stepped = net.clone();
        stepped.sgd_step(&batch, 0.3);
        for ((a, b), g) in net.params().iter().zip(stepped.params()).zip(g) {
            assert!((a - 0.3 * g - b).abs() <= 1e-7, "{a} - 0.3*{g} != {b}");
        }
    }

    #[test]
    fn batch_of_one_changes_only_the_taken_output() {
        let mut r = rng(5);
        for u in 0..N_ACTIONS {
            let mut net = Network::new(&mut r, 0.5);
            let before = net.clone();
            let s = Sample { obs: random_obs(&mut r), action: u, y: 1.0 };
            net.sgd_step(&[s], 0.5);
            for k in 0..N_ACTIONS {
                let changed_row = (0..HIDDEN).any(|j| net.w2t[(j, k)] != before.w2t[(j, k)]);
                let changed_bias = net.b2[k] != before.b2[k];
                assert_eq!(changed_row, k == u, "action {u}: row {k}");
                assert_eq!(changed_bias, k == u, "action {u}: bias {k}");
            }
            assert_ne!(net.b1, before.b1);
            // Input weights of zero inputs get no gradient.
            for i in 0..OBS_LEN {
                let changed = (0..HIDDEN).any(|j| net.w1[(j, i)] != before.w1[(j, i)]);
                assert_eq!(changed, s.obs[i] != 0.0, "input {i}");
            }
            // And the Q of the taken action moved towards y = 1.
            assert!(net.q_value(&s.obs, u) > before.q_value(&s.obs, u));
        }
    }

    #[test]
    fn q_values_in_open_unit_interval() {
        let mut r = rng(6);
        for range in [0.5, 5.0, 1e3] {
            for _ in 0..50 {
                let net = Network::new(&mut r, range);
                for _ in 0..20 {
                    let o = if r.random() { random_obs(&mut r) } else { dense_obs(&mut r) };
                    for q in net.q_values(&o) {
                        assert!(q > 0.0 && q < 1.0, "range {range}: q = {q}");
                    }
                }
            }
        }
        // Saturated both ways.
        let mut p = vec![0.0; N_PARAMS];
        p[OFF_B2..].copy_from_slice(&[1e6, -1e6, 50.0, -50.0, 0.0]);
        let q = Network::from_params(&p).q_values(&[0.0; OBS_LEN]);
        assert!(q.iter().all(|&q| q > 0.0 && q < 1.0), "{q:?}");
        assert_eq!(q[4], 0.5);
    }

    #[test]
    fn same_seed_same_network() {
        let a = Network::new(&mut rng(7), 0.5);
        let b = Network::new(&mut rng(7), 0.5);
        let c = Network::new(&mut rng(8), 0.5);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let p = a.params();
        assert!(p.iter().all(|x| x.abs() <= 0.5));
        assert!(p.iter().any(|x| x.abs() > 0.45), "covers the range");
        // The draw order is the flat order: the first draw is w1[(0, 0)].
        let first: f32 = Uniform::new_inclusive(-0.5f32, 0.5).unwrap().sample(&mut rng(7));
        assert_eq!(a.w1[(0, 0)], first);
        assert_eq!(p[0], first);
    }

    #[test]
    fn training_is_bit_identical_run_to_run() {
        let run = || {
            let mut r = rng(9);
            let mut net = Network::new(&mut r, 0.5);
            let mut losses = Vec::new();
            for _ in 0..100 {
                let b = random_batch(&mut r, 3, false);
                losses.push(net.sgd_step(&b, 0.5).to_bits());
            }
            (net.params().iter().map(|x| x.to_bits()).collect::<Vec<_>>(), losses)
        };
        assert_eq!(run(), run());
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn invalid_action_panics() {
        let mut net = Network::new(&mut rng(12), 0.5);
        let s = Sample { obs: [0.0; OBS_LEN], action: N_ACTIONS, y: 0.0 };
        net.sgd_step(&[s, s], 0.5);
    }

    #[test]
    fn empty_batch_is_a_no_op() {
        let mut net = Network::new(&mut rng(10), 0.5);
        let before = net.clone();
        assert_eq!(net.sgd_step(&[], 0.5), 0.0);
        assert_eq!(net, before);
        assert_eq!(net.loss(&[]), 0.0);
        assert_eq!(net.gradient(&[]), Gradient::zeros());
    }

    #[test]
    fn params_and_serde_round_trip() {
        let net = Network::new(&mut rng(11), 0.5);
        let p = net.params();
        assert_eq!(p.len(), N_PARAMS);
        assert_eq!(Network::from_params(&p), net);
        let w2 = net.w2();
        for k in 0..N_ACTIONS {
            for j in 0..HIDDEN {
                assert_eq!(w2[(k, j)], p[OFF_W2 + k * HIDDEN + j]);
            }
        }
        let cfg = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&net, cfg).unwrap();
        let (back, _): (Network, _) = bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!(back, net);
    }

    /// The dense forward pass the zero-skipping one replaces: every input, in order.
    fn dense_q_values(net: &Network, o: &Observation) -> QValues {
        let mut h = net.b1.data.0[0];
        for (&x, col) in o.iter().zip(&net.w1.data.0) {
            axpy(&mut h, x, col);
        }
        sigmoid_in_place(&mut h);
        std::array::from_fn(|k| sigmoid(dot(&net.w2t.data.0[k], &h) + net.b2.data.0[0][k]))
    }

    fn bits<const N: usize>(v: [f32; N]) -> [u32; N] {
        v.map(f32::to_bits)
    }

    #[test]
    fn skipping_zero_inputs_is_exact() {
        let mut r = rng(13);
        for _ in 0..200 {
            let net = Network::new(&mut r, 1.0);
            for _ in 0..20 {
                let mut o = if r.random() { random_obs(&mut r) } else { dense_obs(&mut r) };
                if r.random() {
                    o[r.random_range(0..OBS_LEN)] = -0.0;
                }
                assert_eq!(bits(net.q_values(&o)), bits(dense_q_values(&net, &o)));
            }
        }
        // A hidden sum that is exactly zero, then a zero input on a negative weight: the dense sum
        // ends at −0, the skipping one at +0, and σ gives 0.5 for both.
        let mut p = vec![0.0; N_PARAMS];
        p[OFF_B1] = 0.5;
        p[0] = -0.5; // input 0 → hidden 0
        p[HIDDEN] = -0.25; // input 1 → hidden 0
        let net = Network::from_params(&p);
        let mut o = [0.0; OBS_LEN];
        o[0] = 1.0;
        assert_eq!(bits(net.q_values(&o)), bits(dense_q_values(&net, &o)));
        assert_eq!(sigmoid(-0.0).to_bits(), sigmoid(0.0).to_bits());
    }

    #[test]
    fn lanes_match_one_sample_at_a_time() {
        let mut r = rng(15);
        for dense in [false, true] {
            let mut lanes = Network::new(&mut r, 1.0);
            let mut single = lanes.clone();
            for n in (1..=34).chain([64, 100]) {
                let batch = random_batch(&mut r, n, dense);
                let obs: Vec<&Observation> = batch.iter().map(|s| &s.obs).collect();
                let mut q = Vec::new();
                lanes.q_values_batch(obs.iter().copied(), &mut q);
                assert_eq!(q.len(), n);
                for (q, o) in q.iter().zip(&obs) {
                    assert_eq!(bits(*q), bits(single.q_values(o)), "batch of {n}");
                }
                // The batch step as it was before lane groups: every backward pass, then every update.
                let scale = -(0.5 / n as f32);
                let bws: Vec<Backward> = batch.iter().map(|s| single.backward(s, scale)).collect();
                let loss = bws.iter().fold(0.0f32, |sum, bw| sum + bw.loss) / n as f32;
                for (s, bw) in batch.iter().zip(&bws) {
                    add_sample(single.target(), &s.obs, s.action, bw);
                }
                assert_eq!(lanes.sgd_step(&batch, 0.5).to_bits(), loss.to_bits(), "batch of {n}");
                let (pl, ps) = (lanes.params(), single.params());
                assert!(pl.iter().zip(&ps).all(|(a, b)| a.to_bits() == b.to_bits()), "batch of {n}");
            }
        }
    }

    #[test]
    fn recalled_passes_change_no_bit() {
        let mut r = rng(21);
        let mut plain = Network::new(&mut r, 1.0);
        let mut recalled = plain.clone();
        let mut recall = Recall::new();
        for n in [1, 2, 3, 5, 6, 7, 9, 1, 2] {
            let batch = random_batch(&mut r, n, false);
            // As a tank: act on one observation, bootstrap on another, then learn from the batch.
            let (acted, next) = (&batch[0].obs, &batch[n - 1].obs);
            for o in [acted, next, acted] {
                assert_eq!(bits(recalled.q_values_recalled(o, &mut recall)), bits(plain.q_values(o)));
                assert!(recall.get(o).is_some());
            }
            let obs: Vec<&Observation> = batch.iter().map(|s| &s.obs).collect();
            let (mut a, mut b) = (Vec::new(), Vec::new());
            recalled.q_values_batch_recalled(obs.iter().copied(), &mut a, &recall);
            plain.q_values_batch(obs.iter().copied(), &mut b);
            assert!(a.iter().zip(&b).all(|(a, b)| bits(*a) == bits(*b)), "batch of {n}");
            let loss = recalled.sgd_step_recalled(&batch, 0.5, &mut recall);
            assert_eq!(loss.to_bits(), plain.sgd_step(&batch, 0.5).to_bits(), "batch of {n}");
            let (pr, pp) = (recalled.params(), plain.params());
            assert!(pr.iter().zip(&pp).all(|(a, b)| a.to_bits() == b.to_bits()), "batch of {n}");
            assert!(recall.get(acted).is_none(), "forgotten once the parameters changed");
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_and_baseline_agree() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("this CPU has no AVX2: only the baseline code runs here");
            return;
        }
        let mut r = rng(14);
        for dense in [false, true] {
            let mut base = Network::new(&mut r, 1.0);
            let mut wide = base.clone();
            for step in 0..300 {
                let batch = random_batch(&mut r, [1, 2, 3, 7, 32][step % 5], dense);
                for s in &batch {
                    // The `_in` kernels called here compile for the baseline; inside `with_avx2`, for AVX2.
                    // SAFETY: AVX2 is present (checked above).
                    let q = unsafe {
                        with_avx2(
                            #[inline(always)]
                            || wide.q_values_in(&s.obs),
                        )
                    };
                    assert_eq!(bits(q), bits(base.q_values_in(&s.obs)));
                }
                let lb = base.sgd_step_in(&batch, 0.5, &Recall::new());
                // SAFETY: as above.
                let lw = unsafe {
                    with_avx2(
                        #[inline(always)]
                        || wide.sgd_step_in(&batch, 0.5, &Recall::new()),
                    )
                };
                assert_eq!(lb.to_bits(), lw.to_bits());
                let (pb, pw) = (base.params(), wide.params());
                assert!(pb.iter().zip(&pw).all(|(a, b)| a.to_bits() == b.to_bits()), "step {step}");
            }
        }
    }

    #[test]
    fn fast_sigmoid_error_bound() {
        let exact = |x: f32| 1.0 / (1.0 + (-(x as f64)).exp());
        let (mut max_rel, mut max_abs) = (0.0f64, 0.0f64);
        let n = 3_000_000;
        for k in 0..=n {
            let x = -30.0 + 60.0 * (k as f64 / n as f64);
            let x = x as f32;
            let (f, e) = (sigmoid(x) as f64, exact(x));
            max_abs = max_abs.max((f - e).abs());
            max_rel = max_rel.max(((f - e) / e).abs());
        }
        // And a dense sweep of the f32 bit patterns in [-2, 2], where the hidden units live.
        for bits in (0..2.0f32.to_bits()).step_by(1024) {
            for x in [f32::from_bits(bits), -f32::from_bits(bits)] {
                let (f, e) = (sigmoid(x) as f64, exact(x));
                max_abs = max_abs.max((f - e).abs());
                max_rel = max_rel.max(((f - e) / e).abs());
            }
        }
        eprintln!("fast sigmoid on [-30, 30]: max relative error {max_rel:.3e}, max absolute {max_abs:.3e}");
        assert!(max_rel <= 2.5e-7, "relative error {max_rel}");
        assert!(max_abs <= 1.25e-7, "absolute error {max_abs}");
        // Clamps, monotonicity at the edges, NaN.
        assert!(sigmoid(1e30) < 1.0 && sigmoid(f32::INFINITY) < 1.0);
        assert!(sigmoid(-1e30) > 0.0 && sigmoid(f32::NEG_INFINITY) > 0.0);
        assert_eq!(sigmoid(0.0), 0.5);
        assert!(sigmoid(f32::NAN).is_nan());
        for w in [-100.0f32, -80.0, -30.0, 0.0, 15.0, 16.0, 30.0].windows(2) {
            assert!(sigmoid(w[0]) <= sigmoid(w[1]));
        }
        assert!((sigmoid(3.0) - sigmoid_exact(3.0)).abs() < 1e-7);
    }
}
