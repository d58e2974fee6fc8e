//! Layout files: defaults, every kind of bad layout, round trips, and the two renderings.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use s2es_common::config::RewardMode;
use s2es_world::layout::{LayoutError, read_layout, render_ascii, render_json, write_layout};
use s2es_world::minefield::{self, Params, Status};

fn tank(x: i64, y: i64, heading: i64, status: &str) -> String {
    format!(r#"{{"x": {x}, "y": {y}, "heading": {heading}, "status": "{status}"}}"#)
}

fn layout(size: i64, tanks: &[String], target: (i64, i64), mines: &[(i64, i64)], extra: &str) -> String {
    let mines: Vec<String> = mines.iter().map(|(x, y)| format!("[{x}, {y}]")).collect();
    format!(
        r#"{{"size": {size}, "tanks": [{}], "target": [{}, {}], "mines": [{}]{extra}}}"#,
        tanks.join(", "),
        target.0,
        target.1,
        mines.join(", ")
    )
}

#[test]
fn absent_settings_take_the_spec_defaults() {
    let (p, s) = read_layout(&layout(16, &[tank(1, 1, 0, "active")], (5, 5), &[(2, 2)], "")).unwrap();
    assert_eq!(
        p,
        Params {
            size: 16,
            agents: 1,
            bombs: 1,
            max_steps: 30,
            crashed_visible: true,
            reward: RewardMode::Delayed,
            gamma: 0.9
        }
    );
    assert_eq!(s.step, 0);
    let (p, _) = read_layout(&layout(25, &[tank(1, 1, 0, "active")], (5, 5), &[], "")).unwrap();
    assert_eq!(p.max_steps, 50);
    let extra =
        r#", "max_steps": 7, "crashed_visible": false, "reward": "immediate", "gamma": 0.5, "elapsed_steps": 3"#;
    let (p, s) = read_layout(&layout(16, &[tank(1, 1, 0, "active")], (5, 5), &[], extra)).unwrap();
    assert_eq!((p.max_steps, p.crashed_visible, p.reward, p.gamma, s.step), (7, false, RewardMode::Immediate, 0.5, 3));
}

/// Recognises the error a bad layout must give.
type Expect = fn(&LayoutError) -> bool;

#[test]
// Long on purpose: a table of bad layouts, one case a few lines.
fn bad_layouts_are_refused_in_one_line() {
    let a = |x, y| tank(x, y, 0, "active");
    let c = |x, y| tank(x, y, 0, "crashed");
    let cases: Vec<(String, Expect)> = vec![
        ("{".into(), |e| matches!(e, LayoutError::Json(_))),
        (layout(16, &[a(1, 1)], (5, 5), &[], r#", "colour": 1"#), |e| matches!(e, LayoutError::Json(_))),
        (layout(1, &[a(0, 0)], (0, 0), &[], ""), |e| matches!(e, LayoutError::Size(1))),
        (layout(16, &[a(16, 1)], (5, 5), &[], ""), |e| matches!(e, LayoutError::OffGrid { x: 16, .. })),
        (layout(16, &[a(1, 1)], (5, -1), &[], ""), |e| matches!(e, LayoutError::OffGrid { y: -1, .. })),
        (layout(16, &[a(1, 1)], (5, 5), &[(0, 99)], ""), |e| matches!(e, LayoutError::OffGrid { y: 99, .. })),
        (layout(16, &[tank(1, 1, 8, "active")], (5, 5), &[], ""), |e| {
            matches!(e, LayoutError::Heading { heading: 8, .. })
        }),
        (layout(16, &[tank(1, 1, 0, "sleeping")], (5, 5), &[], ""), |e| matches!(e, LayoutError::Status { .. })),
        (layout(16, &[a(1, 1), a(1, 1)], (5, 5), &[], ""), |e| {
            matches!(e, LayoutError::SharedCell { first: 0, second: 1, .. })
        }),
        (layout(16, &[c(1, 1), a(1, 1)], (5, 5), &[(1, 1)], ""), |e| matches!(e, LayoutError::SharedCell { .. })),
        (layout(16, &[c(1, 1)], (5, 5), &[], ""), |e| matches!(e, LayoutError::CrashWithoutCause { tank: 0, .. })),
        (layout(16, &[a(1, 1)], (5, 5), &[(1, 1)], ""), |e| matches!(e, LayoutError::TankOnMine { tank: 0, .. })),
        (layout(16, &[a(5, 5)], (5, 5), &[], ""), |e| matches!(e, LayoutError::TankOnTarget { tank: 0, .. })),
        (layout(16, &[tank(1, 1, 0, "done")], (5, 5), &[], ""), |e| matches!(e, LayoutError::DoneOffTarget { .. })),
        (layout(16, &[a(1, 1)], (5, 5), &[(5, 5)], ""), |e| matches!(e, LayoutError::MineOnTarget { .. })),
        (layout(16, &[a(1, 1)], (5, 5), &[(2, 2), (2, 2)], ""), |e| {
            matches!(e, LayoutError::DuplicateMine { x: 2, y: 2 })
        }),
        (layout(16, &[a(1, 1)], (5, 5), &[], r#", "gamma": 1.0"#), |e| matches!(e, LayoutError::Gamma(_))),
        (layout(16, &[a(1, 1)], (5, 5), &[], r#", "max_steps": 0"#), |e| matches!(e, LayoutError::MaxSteps)),
        (layout(16, &[a(1, 1)], (5, 5), &[], r#", "max_steps": 4, "elapsed_steps": 4"#), |e| {
            matches!(e, LayoutError::Elapsed { .. })
        }),
    ];
    for (text, is_expected) in cases {
        let e = read_layout(&text).expect_err(&text);
        assert!(is_expected(&e), "{text}: got {e:?}");
        let msg = e.to_string();
        assert!(msg.starts_with("layout: ") && !msg.contains('\n'), "{msg}");
    }
}

#[test]
fn crashed_tanks_may_share_a_cell_and_a_mine() {
    let c = |x, y| tank(x, y, 0, "crashed");
    read_layout(&layout(16, &[c(3, 3), c(3, 3)], (5, 5), &[], "")).unwrap();
    read_layout(&layout(16, &[c(3, 3), c(3, 3), c(7, 7)], (5, 5), &[(7, 7)], "")).unwrap();
    read_layout(&layout(16, &[tank(5, 5, 0, "done"), tank(5, 5, 3, "done")], (5, 5), &[], "")).unwrap();
}

#[test]
fn written_layouts_read_back_the_same() {
    let p = Params {
        size: 12,
        agents: 6,
        bombs: 9,
        max_steps: 20,
        crashed_visible: false,
        reward: RewardMode::Immediate,
        gamma: 0.95,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut s = minefield::reset(&p, &mut rng);
    let mut sensed = vec![];
    // Play on to a state with crashed, done or timed-out tanks, checking the round trip at every step.
    loop {
        let (p2, s2) = read_layout(&write_layout(&p, &s)).unwrap();
        assert_eq!((&p2, &s2), (&p, &s));
        minefield::sense(&p, &mut s, &mut sensed);
        let actions: Vec<Option<u8>> = sensed.iter().map(|sn| sn.map(|sn| sn.valid.trailing_zeros() as u8)).collect();
        if minefield::step(&p, &mut s, &actions).episode_over {
            break;
        }
    }
    assert!(s.tanks.iter().all(|t| t.status != Status::Active));
    let (_, s2) = read_layout(&write_layout(&p, &s)).unwrap();
    assert_eq!(s2, s);
}

#[test]
fn a_conformance_case_reads_as_a_layout() {
    let doc: serde_json::Value = serde_json::from_str(include_str!("fixtures/mnt-conformance.json")).unwrap();
    let case = &doc["cases"][0];
    let (p, s) = read_layout(&case.to_string()).unwrap();
    assert_eq!((p.size, s.tanks.len(), s.mines.len()), (16, 2, 5));
}

const SHOWN: &str = r#"{"size": 5, "tanks": [{"x": 0, "y": 0, "heading": 7, "status": "active"},
    {"x": 2, "y": 2, "heading": 2, "status": "active"}, {"x": 4, "y": 4, "heading": 0, "status": "crashed"},
    {"x": 3, "y": 1, "heading": 0, "status": "done"}], "target": [3, 1], "mines": [[4, 4], [1, 3]]}"#;

#[test]
fn ascii_shows_the_grid_the_observations_and_the_valid_actions() {
    let (p, s) = read_layout(SHOWN).unwrap();
    let text = render_ascii(&p, &s);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "5x5, step 0/30, crashed tanks visible, reward delayed (gamma 0.9)");
    assert_eq!(lines[1], "    0  1  2  3  4");
    assert_eq!(lines[2], "  0 0↖ .  .  .  .");
    assert_eq!(lines[3], "  1 .  .  .  T  .");
    assert_eq!(lines[4], "  2 .  .  1→ .  .");
    assert_eq!(lines[5], "  3 .  *  .  .  .");
    assert_eq!(lines[6], "  4 .  .  .  .  x2");
    assert!(text.contains("tank 0: active at (0, 0) heading NW, turned to SE at sensing (no valid move)\n"));
    // Tank 1 faces E: L looks N (edge, 3 cells), LF NE (target cell is no obstacle), RF SE at the
    // crashed tank on the mine 2 cells away, R S to the edge.
    assert!(text.contains("  mine sonar  L 0.3333 LF 0.3333 F 0.3333 RF 0.5000 R 0.3333\n"), "{text}");
    assert!(text.contains("  tank sonar  L 0.3333 LF 0.3333 F 0.3333 RF 0.5000 R 0.3333\n"), "{text}");
    assert!(text.contains("  bearing     0 0 0 0 0 0 0 1 (front-left)\n"));
    assert!(text.contains("  valid       LF F RF\n"), "tank 0 after its turn");
    assert!(text.contains("tank 2: crashed at (4, 4) heading N, on a mine\n"));
    assert!(text.contains("tank 3: done at (3, 1) heading N\n"));
}

#[test]
fn json_carries_the_same_content() {
    let (p, s) = read_layout(SHOWN).unwrap();
    let v = render_json(&p, &s);
    let mut sensed_state = s.clone();
    let mut sensed = vec![];
    minefield::sense(&p, &mut sensed_state, &mut sensed);
    for (i, sn) in sensed.iter().enumerate() {
        let t = &v["tanks"][i];
        assert_eq!(t["status"], ["active", "active", "crashed", "done"][i]);
        let Some(sn) = sn else {
            assert!(t["sensing"].is_null());
            continue;
        };
        let obs: Vec<f32> =
            t["sensing"]["observation"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
        assert_eq!(obs, sn.obs.to_vec());
        assert_eq!(t["sensing"]["heading"], sensed_state.tanks[i].heading);
    }
    assert_eq!(v["tanks"][0]["heading"], 7, "the given heading; the turned one is under sensing");
    assert_eq!(v["tanks"][0]["sensing"]["valid_actions"], serde_json::json!(["LF", "F", "RF"]));
    assert_eq!(v["tanks"][1]["sensing"]["mine_sonar"][0], serde_json::json!(0.33333334));
    assert_eq!(v["grid"][2], ".  .  1→ .  .");
    assert_eq!(v["target"], serde_json::json!([3, 1]));
}
