//! Time per `reset`+`sense` and per `step`+`sense` of the minefield, with random valid actions, on the
//! paper's smallest scenario, its most crowded 16x16 one and its largest (`cargo bench -p s2es-world`;
//! `python/bench.py` prints the first two beside the Python binding's steps per second).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use s2es_common::config::RewardMode;
use s2es_world::minefield::{self, Params, Sensing, StepResult};
use std::hint::black_box;
use std::time::Instant;

fn params(size: i32, agents: usize, bombs: usize) -> Params {
    let max_steps = if size >= 25 { 50 } else { 30 };
    Params { size, agents, bombs, max_steps, crashed_visible: true, reward: RewardMode::Delayed, gamma: 0.9 }
}

/// A uniformly random valid action per active tank, as an exploring learner picks them.
fn act(rng: &mut ChaCha8Rng, sensed: &[Option<Sensing>], actions: &mut Vec<Option<u8>>) {
    actions.clear();
    actions.extend(sensed.iter().map(|sn| {
        sn.map(|sn| {
            let mut k = rng.random_range(0..sn.valid.count_ones());
            (0..5)
                .find(|&a| {
                    sn.valid & 1 << a != 0 && {
                        k = k.wrapping_sub(1);
                        k == u32::MAX
                    }
                })
                .unwrap()
        })
    }));
}

/// Nanoseconds per `reset`+`sense`.
fn time_reset(p: &Params, rng: &mut ChaCha8Rng, sensed: &mut Vec<Option<Sensing>>) -> f64 {
    let resets = 50_000;
    let t = Instant::now();
    for _ in 0..resets {
        let mut s = minefield::reset(p, rng);
        minefield::sense(p, &mut s, sensed);
        black_box(&*sensed);
    }
    t.elapsed().as_nanos() as f64 / resets as f64
}

/// Nanoseconds per `step`+`sense` over whole episodes, the measured reset cost taken out, and the
/// mean episode length.
fn time_step(p: &Params, rng: &mut ChaCha8Rng, sensed: &mut Vec<Option<Sensing>>, reset_ns: f64) -> (f64, f64) {
    let (mut steps, mut episodes) = (0u64, 0u64);
    let mut actions = Vec::with_capacity(p.agents);
    let mut result = StepResult::default();
    let t = Instant::now();
    while steps < 500_000 {
        let mut s = minefield::reset(p, rng);
        episodes += 1;
        minefield::sense(p, &mut s, sensed);
        loop {
            act(rng, sensed, &mut actions);
            minefield::step_into(p, &mut s, &actions, &mut result);
            minefield::sense(p, &mut s, sensed);
            black_box(&*sensed);
            steps += 1;
            if result.episode_over {
                break;
            }
        }
    }
    let total = t.elapsed().as_nanos() as f64;
    ((total - reset_ns * episodes as f64) / steps as f64, steps as f64 / episodes as f64)
}

/// Best of several repetitions: the machine is shared, and the least disturbed run is the closest to
/// the code's own cost.
fn bench(name: &str, p: &Params) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut sensed = Vec::with_capacity(p.agents);
    let reset_ns = (0..5).map(|_| time_reset(p, &mut rng, &mut sensed)).fold(f64::INFINITY, f64::min);
    let (mut step_ns, mut length) = (f64::INFINITY, 0.0);
    for _ in 0..5 {
        let (ns, len) = time_step(p, &mut rng, &mut sensed, reset_ns);
        (step_ns, length) = (step_ns.min(ns), len);
    }
    println!(
        "{name:<26} reset+sense {reset_ns:>6.0} ns   step+sense {step_ns:>6.0} ns   ({length:.1} steps/episode, random valid actions)"
    );
}

fn main() {
    bench("16x16, 3 tanks, 5 mines", &params(16, 3, 5));
    bench("16x16, 15 tanks, 3 mines", &params(16, 15, 3));
    bench("25x25, 30 tanks, 10 mines", &params(25, 30, 10));
}
