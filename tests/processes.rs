//! The multi-process runner end to end, with the real `s2es`, `world` and `agent` binaries over
//! iceoryx2: the same records as the in-process runner, 30 tank processes, logs, and starting a run
//! by hand.

mod support;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Bound on one short run of these tests (each takes well under a second alone).
const RUN_LIMIT: Duration = Duration::from_secs(60);

fn run_with(dir: &Scratch, name: &str, transport: &str, args: &[&str]) -> PathBuf {
    let run = support::run_with(dir, name, transport, args, RUN_LIMIT);
    assert_eq!(summary(&run)["status"], "complete", "{args:?}");
    run
}

#[test]
fn processes_and_inproc_write_the_same_records() {
    let dir = Scratch::new("equiv");
    let started = Instant::now();
    for algo in ["iql", "s2es-q", "s2es-h", "es-exp-er"] {
        for agents in [3usize, 5] {
            let n = agents.to_string();
            let args = ["--algo", algo, "--agents", &n, "--bombs", "5", "--episodes", "200", "--seed", "21"];
            let name = format!("{algo}-{agents}");
            let inproc = run_with(&dir, &format!("{name}-inproc"), "inproc", &args);
            let procs = run_with(&dir, &format!("{name}-processes"), "processes", &args);
            assert_same_records(&inproc, &procs, agents);
            assert_eq!(csv_without_timing(&procs.join("episodes.csv")).1.len(), 200, "{name}");
            assert_eq!(summary(&procs)["transport"], "iceoryx2");
            assert_no_shm_left(&procs);
        }
    }
    eprintln!("equivalence: 8 configurations in {:.1} s", started.elapsed().as_secs_f64());
}

#[test]
fn thirty_agent_processes_conserve_knowledge() {
    let dir = Scratch::new("thirty");
    let args = ["--algo", "es-aexp-sync-all", "--agents", "30", "--size", "16", "--bombs", "5", "--episodes", "3"];
    let run = run_with(&dir, "p", "processes", &args);
    let eps = csv_without_timing(&run.join("episodes.csv"));
    assert_eq!(eps.1.len(), 3);
    let (mut sent, mut deliveries, mut received) = (0.0, 0.0, 0.0);
    for i in 0..30 {
        let t = csv_without_timing(&run.join(format!("traffic/agent_{i}.csv")));
        assert_eq!(t.1.len(), 3, "agent_{i}");
        for kind in ["augmented", "regular"] {
            let s = column(&t, &format!("{kind}_sent"));
            let d = column(&t, &format!("{kind}_deliveries"));
            for (row, (s, d)) in s.iter().zip(&d).enumerate() {
                assert_eq!(*d, s * 29.0, "agent_{i} episode {row}: every {kind} send reaches the 29 peers");
            }
            sent += s.iter().sum::<f64>();
            deliveries += d.iter().sum::<f64>();
            received += column(&t, &format!("{kind}_received")).iter().sum::<f64>();
        }
    }
    assert!(sent > 0.0, "es-aexp-sync-all shares every step");
    assert_eq!(deliveries, 29.0 * sent);
    assert_eq!(received, deliveries, "every delivery is received, none lost, none invented");
    assert_eq!(column(&eps, "communications").iter().sum::<f64>(), sent);
    // And the same as all 30 in one process.
    let inproc = run_with(&dir, "i", "inproc", &args);
    assert_same_records(&inproc, &run, 30);
    assert_no_shm_left(&run);
}

#[test]
fn a_process_run_writes_every_log() {
    let dir = Scratch::new("logs");
    let run = run_with(&dir, "p", "processes", &["--algo", "s2es-q", "--agents", "3", "--episodes", "20"]);
    for name in ["world", "agent_0", "agent_1", "agent_2"] {
        let log = run.join(format!("logs/{name}.log"));
        assert!(log.exists(), "{} is missing", log.display());
        assert!(std::fs::metadata(&log).unwrap().len() > 0, "{} is empty", log.display());
    }
    assert_no_shm_left(&run);
}

/// Children started by hand; killed if the test ends before they do.
struct Hand(Vec<(String, Child)>);

impl Drop for Hand {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn a_run_started_by_hand_equals_an_inproc_run() {
    let dir = Scratch::new("hand");
    let args = ["--algo", "s2es-h", "--agents", "4", "--bombs", "5", "--episodes", "100", "--seed", "8"];
    let out = dir.s("hand");
    let mut full = vec!["run", "--out", &out, "--prepare-only"];
    full.extend_from_slice(&args);
    let o = s2es_within(&full, RUN_LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(&dir.path("hand"))["status"], "running", "prepared, not run");
    assert!(!dir.path("hand/episodes.csv").exists());
    let stdout = String::from_utf8(o.stdout).unwrap();
    let commands: Vec<Vec<&str>> =
        stdout.lines().filter(|l| l.starts_with("  ")).map(|l| l.split_whitespace().collect()).collect();
    assert_eq!(commands.len(), 5, "the world and 4 agents: {stdout}");
    let bins = bin_dir();
    let run = canonical(&dir.path("hand")).display().to_string();
    assert_eq!(commands[0], [bins.join("world").display().to_string().as_str(), "--run", &run]);
    for (i, c) in commands[1..].iter().enumerate() {
        assert_eq!(*c, [bins.join("agent").display().to_string().as_str(), "--run", &run, "--id", &i.to_string()]);
    }
    // Start each as printed, agents first (the world waits for them either way).
    let mut hand = Hand(Vec::new());
    for c in commands[1..].iter().chain(&commands[..1]) {
        let child = Command::new(c[0])
            .args(&c[1..])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{c:?}: {e}"));
        hand.0.push((c[1..].join(" "), child));
    }
    let deadline = Instant::now() + RUN_LIMIT;
    for (what, child) in &mut hand.0 {
        let st = wait_within(child, deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|| panic!("{what} did not finish within {RUN_LIMIT:?}"));
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert!(st.success(), "{what}: {st}: {err}");
    }
    let hand_run = dir.path("hand");
    assert_eq!(summary(&hand_run)["status"], "complete");
    let inproc = run_with(&dir, "inproc", "inproc", &args);
    assert_same_records(&inproc, &hand_run, 4);
    assert_no_shm_left(&hand_run);
}

#[test]
fn probe_rounds_time_the_floor_and_change_no_record() {
    let dir = Scratch::new("probe");
    let args = ["--algo", "s2es-q", "--agents", "3", "--bombs", "5", "--episodes", "60", "--seed", "4"];
    let plain = run_with(&dir, "plain", "inproc", &args);
    let mut probed_args = args.to_vec();
    probed_args.extend(["--set", "transport.probe_rounds=200"]);
    let probed = run_with(&dir, "probed", "processes", &probed_args);
    assert_same_records(&plain, &probed, 3);
    let round_us = summary(&probed)["probe_round_us"].as_f64().expect("a probed run reports its round");
    assert!(round_us > 0.0, "{round_us}");
    assert!(summary(&plain).get("probe_round_us").is_none(), "an unprobed run reports no round");
    assert!(summary(&probed)["stepping_s"].as_f64().unwrap() > 0.0);
    assert_no_shm_left(&probed);
}

#[test]
fn bench_compares_processes_with_inproc_and_prints_the_floor() {
    let args =
        ["bench", "--agents", "2,3", "--wait", "yield", "--episodes", "20", "--probe-rounds", "100", "--repeat", "2"];
    let o = s2es_within(&args, RUN_LIMIT);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    let number = |c: &str, row: &str| -> f64 {
        let first = c.split_whitespace().next().unwrap_or_default();
        first.parse().unwrap_or_else(|_| panic!("a number, not `{c}`, in {row}"))
    };
    for n in ["2", "3"] {
        let rows: Vec<&str> = text.lines().filter(|l| l.starts_with(&format!("| {n} | Yield |"))).collect();
        assert_eq!(rows.len(), 2, "a row per tank count in each table:\n{text}");
        // The comparison: medians with their spread, the budget, the empty round beside the barrier.
        let cells: Vec<&str> = rows[0].split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
        assert_eq!(cells.len(), 12, "{}", rows[0]);
        assert!(cells[4].contains('±') && cells[5].contains('±'), "medians of 2 runs: {}", rows[0]);
        for c in &cells[2..] {
            assert!(number(c, rows[0]) > 0.0, "{}", rows[0]);
        }
        // Where a step's time goes: the world's and the mean tank's activities, all measured.
        let split: Vec<&str> = rows[1].split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
        assert_eq!(split.len(), 13, "{}", rows[1]);
        for (k, c) in split[2..].iter().enumerate() {
            let v = number(c, rows[1]);
            assert!(v.is_finite() && (k == 10 || v >= 0.0), "{}", rows[1]);
        }
        assert!(
            number(split[3], rows[1]) > 0.0 && number(split[6], rows[1]) > 0.0,
            "world and tanks waited: {}",
            rows[1]
        );
    }
}

/// Rounds per episode are the minimum the phases need: one per step without sharing, two with
/// (outcome, then learn), one more for episode sharing's replay; the round that closes an episode
/// also starts the next, so only the first episode pays a Start round, and the Hello round (as each
/// tank counts it in its episode-0 traffic row). Every episode's `coordination` is what the tanks'
/// traffic rows add up to. Stop is outside the episodes.
#[test]
fn each_episode_takes_the_fewest_rounds_its_phases_need() {
    let dir = Scratch::new("rounds");
    // (algo, rounds per step, extra rounds per episode)
    for (algo, per_step, extra) in [("iql", 1, 0), ("s2es-q", 2, 0), ("es-exp-er", 2, 0), ("episode-sharing", 1, 1)] {
        let args = ["--algo", algo, "--agents", "3", "--bombs", "5", "--episodes", "40", "--seed", "8"];
        let inproc = run_with(&dir, &format!("{algo}-inproc"), "inproc", &args);
        let procs = run_with(&dir, &format!("{algo}-processes"), "processes", &args);
        assert_same_records(&inproc, &procs, 3);
        let eps = csv_without_timing(&procs.join("episodes.csv"));
        let (steps, coord) = (column(&eps, "steps"), column(&eps, "coordination"));
        let traffic: Vec<_> =
            (0..3).map(|i| csv_without_timing(&procs.join(format!("traffic/agent_{i}.csv")))).collect();
        for (e, (s, c)) in steps.iter().zip(&coord).enumerate() {
            let rounds = s * per_step as f64 + extra as f64 + 2.0 * (e == 0) as u8 as f64;
            assert_eq!(*c, rounds * 2.0 * 3.0, "{algo} episode {e}: {s} steps");
            let tanks: f64 = traffic.iter().map(|t| column(t, "coord_received")[e] + column(t, "coord_sent")[e]).sum();
            assert_eq!(*c, tanks, "{algo} episode {e}: the world's coordination against the tanks' traffic");
        }
    }
}
