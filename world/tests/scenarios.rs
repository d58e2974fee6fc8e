//! Hand-built minefields with readings and outcomes worked out by hand from docs/model.md §2–4.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use s2es_common::config::RewardMode;
use s2es_common::{Config, EndKind};
use s2es_world::layout::read_layout;
use s2es_world::minefield::{self, Params, Sensing, State, Status, StepResult, TankOutcome};

fn world(json: &str) -> (Params, State) {
    read_layout(json).unwrap_or_else(|e| panic!("{e}"))
}

fn sense(p: &Params, s: &mut State) -> Vec<Option<Sensing>> {
    let mut out = vec![];
    minefield::sense(p, s, &mut out);
    out
}

fn inv(r: u32) -> f32 {
    (1.0 / r as f64) as f32
}

fn one_hot(k: usize) -> [f32; 8] {
    let mut b = [0.0; 8];
    b[k] = 1.0;
    b
}

fn ended(end: EndKind, reward: f64) -> Option<TankOutcome> {
    Some(TankOutcome { end, reward, terminated: end != EndKind::Timeout, truncated: end == EndKind::Timeout })
}

fn going_on(reward: f64) -> Option<TankOutcome> {
    Some(TankOutcome { end: EndKind::None, reward, terminated: false, truncated: false })
}

#[test]
fn params_come_from_the_config() {
    let p = Params::from_config(&Config::default());
    let want = Params {
        size: 16,
        agents: 3,
        bombs: 5,
        max_steps: 30,
        crashed_visible: true,
        reward: RewardMode::Delayed,
        gamma: 0.9,
    };
    assert_eq!(p, want);
    let mut cfg = Config::default();
    cfg.run.size = 25;
    cfg.learner.gamma = 0.5;
    cfg.world.reward = RewardMode::Immediate;
    let p = Params::from_config(&cfg);
    assert_eq!((p.size, p.max_steps, p.gamma, p.reward), (25, 50, 0.5, RewardMode::Immediate));
}

#[test]
fn bearings_use_signs_only_and_fold_diagonals() {
    assert_eq!(minefield::bearing((0, 15), (15, 14)), 1, "dx 15, dy -1 is NE");
    assert_eq!(minefield::bearing((3, 3), (3, 0)), 0);
    assert_eq!(minefield::bearing((3, 3), (0, 4)), 5);
    let folded: Vec<u8> = (0..8).map(minefield::initial_heading).collect();
    assert_eq!(folded, [0, 0, 2, 4, 4, 4, 6, 0]);
}

#[test]
fn seeds_differ_and_repeat() {
    let p = Params::from_config(&Config::default());
    let layouts: Vec<State> = (0..20).map(|seed| minefield::reset(&p, &mut ChaCha8Rng::seed_from_u64(seed))).collect();
    assert!(layouts.iter().skip(1).any(|s| s != &layouts[0]), "20 seeds gave one layout");
    assert_eq!(minefield::reset(&p, &mut ChaCha8Rng::seed_from_u64(7)), layouts[7]);
}

/// Tank 0 at (5,8) facing E: its sonars look N, NE, E, SE, S. A mine 3 cells N behind a tank 2 cells N
/// (each sonar set sees through the other kind), a mine 4 cells E, edges elsewhere.
#[test]
fn sonar_readings_match_the_hand_count() {
    let (p, mut s) = world(
        r#"{"size": 16, "tanks": [{"x": 5, "y": 8, "heading": 2, "status": "active"},
                                  {"x": 5, "y": 6, "heading": 4, "status": "active"}],
            "target": [12, 2], "mines": [[5, 5], [9, 8]]}"#,
    );
    let sn = sense(&p, &mut s);
    let mines = [inv(3), inv(9), inv(4), inv(8), inv(8)];
    let tanks = [inv(2), inv(9), inv(11), inv(8), inv(8)];
    // Target NE, heading E: front-left.
    let want: Vec<f32> = mines.iter().chain(&tanks).chain(&one_hot(7)).copied().collect();
    assert_eq!(sn[0].unwrap().obs.to_vec(), want);
    assert_eq!(sn[0].unwrap().valid, 0b11111);
    // Tank 1 faces S: tank 0 is 2 cells ahead, and the mine sonar passes it to the bottom edge.
    let t1 = sn[1].unwrap().obs;
    assert_eq!((t1[2], t1[7]), (inv(10), inv(2)));
}

#[test]
fn a_tank_on_the_edge_facing_out_reads_one_and_cannot_go_forward() {
    let (p, mut s) = world(
        r#"{"size": 16, "tanks": [{"x": 7, "y": 0, "heading": 0, "status": "active"}], "target": [7, 9], "mines": []}"#,
    );
    let sn = sense(&p, &mut s)[0].unwrap();
    assert_eq!(&sn.obs[..5], &[inv(8), 1.0, 1.0, 1.0, inv(9)]);
    assert_eq!(sn.valid, 0b10001, "only L and R stay on the grid");
    assert_eq!(sn.obs[10 + 4], 1.0, "target straight behind");
}

#[test]
fn stepping_on_a_mine_crashes_and_leaves_an_obstacle() {
    let layout = |visible: bool| {
        format!(
            r#"{{"size": 16, "crashed_visible": {visible},
                "tanks": [{{"x": 5, "y": 5, "heading": 0, "status": "active"}}, {{"x": 5, "y": 10, "heading": 0, "status": "active"}}],
                "target": [14, 14], "mines": [[5, 4]]}}"#
        )
    };
    for visible in [true, false] {
        let (p, mut s) = world(&layout(visible));
        sense(&p, &mut s);
        let r = minefield::step(&p, &mut s, &[Some(2), Some(2)]);
        assert_eq!(r.outcomes, vec![ended(EndKind::Mine, 0.0), going_on(0.0)]);
        assert!(!r.episode_over);
        assert_eq!((s.tanks[0].x, s.tanks[0].y, s.tanks[0].status), (5, 4, Status::Crashed));
        let sn = sense(&p, &mut s);
        assert_eq!(sn[0], None);
        // Tank 1 at (5,9) facing N: the crashed tank is 5 cells ahead, the grid edge 10.
        assert_eq!(sn[1].unwrap().obs[7], if visible { inv(5) } else { inv(10) });
        assert_eq!(sn[1].unwrap().obs[2], inv(5), "the mine is still there");
    }
}

/// Tanks 0 and 1 enter (5,5) together; next step tank 2 enters the wreck; all three collide.
#[test]
fn collisions_involve_every_tank_on_the_cell_and_crashed_tanks() {
    let (p, mut s) = world(
        r#"{"size": 16, "reward": "immediate", "crashed_visible": false,
            "tanks": [{"x": 4, "y": 5, "heading": 2, "status": "active"},
                      {"x": 6, "y": 5, "heading": 6, "status": "active"},
                      {"x": 5, "y": 7, "heading": 0, "status": "active"}],
            "target": [12, 12], "mines": []}"#,
    );
    sense(&p, &mut s);
    let r = minefield::step(&p, &mut s, &[Some(2), Some(2), Some(2)]);
    // Tank 2 goes on to (5,6): Chebyshev distance 7 to the target.
    assert_eq!(
        r.outcomes,
        vec![ended(EndKind::Collision, 0.0), ended(EndKind::Collision, 0.0), going_on((1.0 - 0.9) / 8.0)]
    );
    assert_eq!(s.tanks.iter().map(|t| (t.x, t.y, t.status)).collect::<Vec<_>>()[..2], [(5, 5, Status::Crashed); 2]);
    sense(&p, &mut s);
    let r = minefield::step(&p, &mut s, &[None, None, Some(2)]);
    assert_eq!(r.outcomes, vec![None, None, ended(EndKind::Collision, 0.0)]);
    assert!(r.episode_over);
    assert!(s.tanks.iter().all(|t| (t.x, t.y, t.status) == (5, 5, Status::Crashed)));
}

#[test]
fn swapping_and_following_tanks_do_not_collide() {
    let (p, mut s) = world(
        r#"{"size": 16,
            "tanks": [{"x": 3, "y": 3, "heading": 2, "status": "active"}, {"x": 4, "y": 3, "heading": 6, "status": "active"},
                      {"x": 8, "y": 8, "heading": 2, "status": "active"}, {"x": 9, "y": 8, "heading": 2, "status": "active"}],
            "target": [14, 1], "mines": []}"#,
    );
    sense(&p, &mut s);
    let r = minefield::step(&p, &mut s, &[Some(2); 4]);
    assert_eq!(r.outcomes, vec![going_on(0.0); 4]);
    let cells: Vec<_> = s.tanks.iter().map(|t| (t.x, t.y)).collect();
    assert_eq!(cells, [(4, 3), (3, 3), (9, 8), (10, 8)]);
}

/// Tank 0 reaches the target between itself and tank 1; it leaves the field, and tank 1's front tank
/// sonar then reads the far edge. Tank 2 enters the target a step later: success, not collision.
#[test]
fn success_leaves_the_field() {
    let (p, mut s) = world(
        r#"{"size": 16, "reward": "immediate",
            "tanks": [{"x": 5, "y": 4, "heading": 4, "status": "active"}, {"x": 5, "y": 8, "heading": 0, "status": "active"},
                      {"x": 3, "y": 3, "heading": 3, "status": "active"}],
            "target": [5, 5], "mines": []}"#,
    );
    assert_eq!(sense(&p, &mut s)[1].unwrap().obs[7], inv(4));
    let r = minefield::step(&p, &mut s, &[Some(2), Some(2), Some(2)]);
    assert_eq!(r.outcomes[0], ended(EndKind::Success, 1.0));
    assert_eq!((s.tanks[0].x, s.tanks[0].y, s.tanks[0].status), (5, 5, Status::Done));
    // Tank 1 at (5,7), 2 from the target; tank 2 at (4,4), 1 from it.
    assert_eq!(r.outcomes[1..], [going_on((1.0 - 0.9) / 3.0), going_on((1.0 - 0.9) / 2.0)]);
    let sn = sense(&p, &mut s);
    assert_eq!(sn[0], None);
    // Tank 1's front tank sonar passes the target cell up to the top edge.
    assert_eq!(sn[1].unwrap().obs[7], inv(8));
    minefield::step(&p, &mut s, &[None, Some(2), Some(2)]);
    assert_eq!(s.tanks[2].status, Status::Done);
}

#[test]
fn timeout_at_max_steps_replaces_the_reward() {
    let (p, mut s) = world(
        r#"{"size": 16, "max_steps": 3, "reward": "immediate",
            "tanks": [{"x": 1, "y": 8, "heading": 2, "status": "active"}, {"x": 12, "y": 1, "heading": 2, "status": "active"}],
            "target": [15, 1], "mines": []}"#,
    );
    let mut r = StepResult::default();
    for k in 1..=2 {
        sense(&p, &mut s);
        minefield::step_into(&p, &mut s, &[Some(2), Some(2)], &mut r);
        assert!(!r.episode_over);
        assert_eq!(r.outcomes[0], going_on((1.0 - 0.9) / (1.0 + (14 - k) as f64)), "step {k}");
    }
    sense(&p, &mut s);
    // Tank 1 reaches the target on the last step: success beats the timeout.
    minefield::step_into(&p, &mut s, &[Some(2), Some(2)], &mut r);
    assert_eq!(s.step, 3);
    assert_eq!(r.outcomes, vec![ended(EndKind::Timeout, 0.0), ended(EndKind::Success, 1.0)]);
    assert!(r.episode_over);
    assert_eq!([s.tanks[0].status, s.tanks[1].status], [Status::TimedOut, Status::Done]);
    assert_eq!(sense(&p, &mut s), vec![None, None]);
}

/// A corner tank facing out diagonally has no valid move; sensing turns it 180° first.
#[test]
fn cornered_tanks_turn_around_when_sensed() {
    let (p, mut s) = world(
        r#"{"size": 16,
            "tanks": [{"x": 0, "y": 0, "heading": 7, "status": "active"}, {"x": 15, "y": 0, "heading": 1, "status": "active"},
                      {"x": 15, "y": 15, "heading": 3, "status": "active"}, {"x": 0, "y": 15, "heading": 5, "status": "active"},
                      {"x": 3, "y": 0, "heading": 0, "status": "active"}],
            "target": [7, 7], "mines": [[2, 2]]}"#,
    );
    let sn = sense(&p, &mut s);
    let headings: Vec<u8> = s.tanks.iter().map(|t| t.heading).collect();
    assert_eq!(headings, [3, 5, 7, 1, 0], "the four corners turn, the edge tank does not");
    for sn in &sn[..4] {
        let sn = sn.unwrap();
        assert_eq!(sn.valid, 0b01110, "LF, F and RF lead inward");
        assert_eq!(&sn.obs[10..], &one_hot(0), "the target is straight ahead after the turn");
    }
    let t0 = sn[0].unwrap().obs;
    assert_eq!(&t0[..5], &[1.0, inv(16), inv(2), inv(16), 1.0], "SE looks at the mine at (2,2)");
    let r = minefield::step(&p, &mut s, &[Some(2), Some(2), Some(2), Some(2), Some(4)]);
    assert!(r.outcomes.iter().all(|o| o.unwrap().end == EndKind::None));
    assert_eq!((s.tanks[0].x, s.tanks[0].y, s.tanks[0].heading), (1, 1, 3));
}

#[test]
fn a_corner_facing_out_straight_keeps_one_move_and_its_heading() {
    let (p, mut s) = world(
        r#"{"size": 16, "tanks": [{"x": 0, "y": 0, "heading": 0, "status": "active"}], "target": [7, 7], "mines": []}"#,
    );
    let sn = sense(&p, &mut s)[0].unwrap();
    assert_eq!((s.tanks[0].heading, sn.valid), (0, 0b10000));
}
