//! Every case of the shared conformance fixtures (`fixtures/README.md` in /work/shared): the sensing of
//! the given state, then one joint step, its outcomes, and the sensing after it.

use s2es_common::EndKind;
use s2es_world::layout::{read_layout, write_layout};
use s2es_world::minefield::{self, Sensing, State};
use serde_json::Value;

const FIXTURES: &str = include_str!("fixtures/mnt-conformance.json");

/// Observations are f32 here and f64 in the fixtures (README: relative tolerance 1e-6).
fn close(got: f32, want: f64) -> bool {
    (got as f64 - want).abs() <= 1e-6 * want.abs()
}

fn end_name(e: EndKind) -> &'static str {
    match e {
        EndKind::None => "none",
        EndKind::Success => "success",
        EndKind::Mine => "mine",
        EndKind::Collision => "collision",
        EndKind::Timeout => "timeout",
    }
}

/// Compares a sensing with the fixture's `observations`, `valid_actions` and `headings_after_sensing`.
fn check_sensing(
    what: &str,
    s: &State,
    got: &[Option<Sensing>],
    e: &Value,
    obs: &str,
    valid: &str,
    errs: &mut Vec<String>,
) {
    for (i, g) in got.iter().enumerate() {
        let (want_obs, want_valid, want_h) = (&e[obs][i], &e[valid][i], &e["headings_after_sensing"][i]);
        match g {
            None => {
                if !(want_obs.is_null() && want_valid.is_null() && want_h.is_null()) {
                    errs.push(format!("{what}: tank {i} not sensed, fixture senses it"));
                }
            }
            Some(sn) => {
                let want: Vec<f64> =
                    want_obs.as_array().map_or(vec![], |a| a.iter().map(|v| v.as_f64().unwrap()).collect());
                if want.len() != sn.obs.len() || sn.obs.iter().zip(&want).any(|(&g, &w)| !close(g, w)) {
                    errs.push(format!("{what}: tank {i} observation {:?}, want {want:?}", sn.obs));
                }
                let actions: Vec<u64> = (0..5).filter(|a| sn.valid & 1 << a != 0).collect();
                let want_actions: Vec<u64> =
                    want_valid.as_array().map_or(vec![], |a| a.iter().map(|v| v.as_u64().unwrap()).collect());
                if actions != want_actions {
                    errs.push(format!("{what}: tank {i} valid {actions:?}, want {want_actions:?}"));
                }
                if want_h.as_u64() != Some(s.tanks[i].heading as u64) {
                    errs.push(format!("{what}: tank {i} heading after sensing {}, want {want_h}", s.tanks[i].heading));
                }
            }
        }
    }
}

fn run_case(case: &Value) -> Vec<String> {
    let name = case["name"].as_str().unwrap();
    let mut errs = vec![];
    let (p, mut s) = read_layout(&case.to_string()).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(p.size as i64, case["size"].as_i64().unwrap(), "{name}");
    assert_eq!(p.max_steps as u64, case["max_steps"].as_u64().unwrap(), "{name}");
    assert_eq!(p.crashed_visible, case["crashed_visible"].as_bool().unwrap(), "{name}");
    assert_eq!(p.gamma, case["gamma"].as_f64().unwrap(), "{name}");
    let (p2, s2) = read_layout(&write_layout(&p, &s)).unwrap();
    assert!(p2 == p && s2 == s, "{name}: layout does not round-trip");

    let mut sensed = vec![];
    minefield::sense(&p, &mut s, &mut sensed);
    check_sensing(&format!("{name} before"), &s, &sensed, &case["expect"], "observations", "valid_actions", &mut errs);

    let st = &case["step"];
    let actions: Vec<Option<u8>> =
        st["actions"].as_array().unwrap().iter().map(|a| a.as_u64().map(|a| a as u8)).collect();
    let r = minefield::step(&p, &mut s, &actions);
    let e = &st["expect"];
    assert!(!r.episode_over || s.tanks.iter().all(|t| t.status != minefield::Status::Active));
    for (i, t) in s.tanks.iter().enumerate() {
        let want_pos = (e["positions"][i][0].as_i64().unwrap() as i32, e["positions"][i][1].as_i64().unwrap() as i32);
        if (t.x, t.y) != want_pos {
            errs.push(format!("{name}: tank {i} at ({}, {}), want {want_pos:?}", t.x, t.y));
        }
        if e["headings"][i].as_u64() != Some(t.heading as u64) {
            errs.push(format!("{name}: tank {i} heading {}, want {}", t.heading, e["headings"][i]));
        }
        let end = r.outcomes[i].map_or("none", |o| end_name(o.end));
        if e["outcomes"][i].as_str() != Some(end) {
            errs.push(format!("{name}: tank {i} outcome {end}, want {}", e["outcomes"][i]));
        }
        // Rewards are f64 expressions evaluated as the README says, so they must match exactly.
        let reward = r.outcomes[i].map(|o| o.reward);
        if e["rewards"][i].as_f64() != reward {
            errs.push(format!("{name}: tank {i} reward {reward:?}, want {}", e["rewards"][i]));
        }
        if let Some(o) = r.outcomes[i] {
            assert_eq!(o.terminated, o.end != EndKind::None, "{name}: tank {i}");
            assert!(!o.truncated, "{name}: the fixture step never times out");
        }
    }
    minefield::sense(&p, &mut s, &mut sensed);
    check_sensing(&format!("{name} after"), &s, &sensed, e, "observations_after", "valid_actions_after", &mut errs);
    errs
}

#[test]
fn every_conformance_case_passes() {
    let doc: Value = serde_json::from_str(FIXTURES).unwrap();
    assert_eq!(doc["format"], "mnt-conformance");
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 45, "the fixture file changed; update this count knowingly");
    let errs: Vec<String> = cases.iter().flat_map(run_case).collect();
    assert!(errs.is_empty(), "{} mismatches:\n{}", errs.len(), errs.join("\n"));
}
