//! Invariants of whole random episodes: placement (§1), sonar ranges and the one-hot bearing (§2), motion
//! on the grid (§3), and that a seed fixes the episode.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use s2es_common::config::RewardMode;
use s2es_world::minefield::{self, BEARING, Params, Sensing, State, Status, StepResult};

/// Grid, tank and mine counts that fit: sizes from 2 (all-corner) to 25, crowded grids included.
fn scenario() -> impl Strategy<Value = Params> {
    (2i32..=25, 1usize..=30, 0usize..=30, any::<bool>(), any::<bool>()).prop_map(
        |(size, agents, bombs, imm, crashed_visible)| {
            let cells = (size * size) as usize;
            let agents = agents.min(cells - 1);
            let bombs = bombs.min(cells - 1 - agents);
            let reward = if imm { RewardMode::Immediate } else { RewardMode::Delayed };
            Params { size, agents, bombs, max_steps: 2 * size as u32, crashed_visible, reward, gamma: 0.9 }
        },
    )
}

/// Every state of one episode and every sensing, the actions picked by `choices` among the valid ones.
fn episode(p: &Params, seed: u64, choices: &[u8]) -> (Vec<State>, Vec<Vec<Option<Sensing>>>, Vec<StepResult>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = minefield::reset(p, &mut rng);
    let (mut states, mut sensings, mut results) = (vec![s.clone()], vec![], vec![]);
    let mut sensed = vec![];
    for k in 0.. {
        minefield::sense(p, &mut s, &mut sensed);
        sensings.push(sensed.clone());
        let actions: Vec<Option<u8>> = sensed
            .iter()
            .enumerate()
            .map(|(i, sn)| {
                sn.map(|sn| {
                    let valid: Vec<u8> = (0..5).filter(|a| sn.valid & 1 << a != 0).collect();
                    valid[choices[(k + i) % choices.len()] as usize % valid.len()]
                })
            })
            .collect();
        let r = minefield::step(p, &mut s, &actions);
        states.push(s.clone());
        let over = r.episode_over;
        results.push(r);
        if over {
            break;
        }
    }
    (states, sensings, results)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn reset_places_as_the_spec_says(p in scenario(), seed in any::<u64>()) {
        let s = minefield::reset(&p, &mut ChaCha8Rng::seed_from_u64(seed));
        prop_assert_eq!(s.tanks.len(), p.agents);
        prop_assert_eq!(s.mines.len(), p.bombs);
        prop_assert_eq!(s.step, 0);
        let inside = |(x, y): (i32, i32)| (0..p.size).contains(&x) && (0..p.size).contains(&y);
        prop_assert!(inside(s.target));
        for (i, t) in s.tanks.iter().enumerate() {
            prop_assert!(inside((t.x, t.y)));
            prop_assert_eq!(t.status, Status::Active);
            prop_assert!(s.tanks[..i].iter().all(|u| (u.x, u.y) != (t.x, t.y)), "two tanks on one cell");
            prop_assert!((t.x, t.y) != s.target, "target on a tank");
            prop_assert_eq!(t.heading, minefield::initial_heading(minefield::bearing((t.x, t.y), s.target)));
            prop_assert!(t.heading % 2 == 0, "folded headings are N, E, S or W");
        }
        for (j, &m) in s.mines.iter().enumerate() {
            prop_assert!(inside(m));
            prop_assert!(m != s.target, "mine on the target");
            prop_assert!(s.tanks.iter().all(|t| (t.x, t.y) != m), "mine on a tank");
            prop_assert!(!s.mines[..j].contains(&m), "two mines on one cell");
        }
    }

    #[test]
    fn episodes_keep_the_invariants(p in scenario(), seed in any::<u64>(), choices in prop::collection::vec(0u8..5, 1..40)) {
        let (states, sensings, results) = episode(&p, seed, &choices);
        let lo = 1.0 / p.size as f32;
        for ((before, after), (sensed, r)) in states.iter().zip(&states[1..]).zip(sensings.iter().zip(&results)) {
            prop_assert_eq!(&after.mines, &before.mines, "mines moved");
            prop_assert_eq!(after.target, before.target);
            prop_assert_eq!(after.step, before.step + 1);
            // The occupancy grid kept step by step equals one built afresh from the tank and mine lists.
            let rebuilt = minefield::from_layout(&p, after.tanks.clone(), after.target, after.mines.clone(), after.step);
            prop_assert_eq!(after, &rebuilt, "occupancy grid out of step with the tanks");
            for (i, (t, sn)) in after.tanks.iter().zip(sensed).enumerate() {
                prop_assert!((0..p.size).contains(&t.x) && (0..p.size).contains(&t.y), "tank {} off the grid", i);
                let was = before.tanks[i];
                prop_assert_eq!(sn.is_some(), was.status == Status::Active);
                prop_assert_eq!(r.outcomes[i].is_some(), was.status == Status::Active);
                if was.status != Status::Active {
                    prop_assert_eq!(*t, was, "an inactive tank changed");
                    continue;
                }
                prop_assert!((t.x - was.x).abs() <= 1 && (t.y - was.y).abs() <= 1 && (t.x, t.y) != (was.x, was.y), "moved one cell");
                let sn = sn.unwrap();
                prop_assert!(sn.valid != 0 && sn.valid < 32, "valid set empty or beyond 5 actions");
                for &v in &sn.obs[..BEARING] {
                    prop_assert!((lo..=1.0).contains(&v), "sonar reading {} outside [1/size, 1]", v);
                }
                prop_assert_eq!(sn.obs[BEARING..].iter().filter(|&&v| v == 1.0).count(), 1);
                prop_assert!(sn.obs[BEARING..].iter().all(|&v| v == 0.0 || v == 1.0));
                let o = r.outcomes[i].unwrap();
                prop_assert!((0.0..=1.0).contains(&o.reward));
                prop_assert!(!(o.terminated && o.truncated));
                if t.status == Status::Done {
                    prop_assert_eq!((t.x, t.y), after.target);
                }
            }
            prop_assert_eq!(r.episode_over, after.tanks.iter().all(|t| t.status != Status::Active));
        }
        let last = states.last().unwrap();
        prop_assert!(last.step <= p.max_steps);
        prop_assert!(last.tanks.iter().all(|t| t.status != Status::Active));
    }

    #[test]
    fn a_seed_fixes_the_episode(p in scenario(), seed in any::<u64>(), choices in prop::collection::vec(0u8..5, 1..40)) {
        let a = episode(&p, seed, &choices);
        let b = episode(&p, seed, &choices);
        prop_assert_eq!(a, b);
    }
}
