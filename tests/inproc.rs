//! The in-process runner end to end: records as specified, determinism, and learning that works.

mod support;
use support::*;

fn run_inproc(dir: &Scratch, name: &str, args: &[&str]) -> std::path::PathBuf {
    let out = dir.s(name);
    let mut full = vec!["run", "--transport", "inproc", "--out", &out];
    full.extend_from_slice(args);
    let o = s2es(&full);
    assert!(o.status.success(), "s2es {full:?}: {}", String::from_utf8_lossy(&o.stderr));
    dir.path(name)
}

#[test]
fn a_run_folder_holds_every_record() {
    let dir = Scratch::new("records");
    let run = run_inproc(
        &dir,
        "r",
        &["--algo", "s2es-q", "--agents", "3", "--bombs", "5", "--episodes", "20", "--seed", "4"],
    );
    let eps = csv_without_timing(&run.join("episodes.csv"));
    for col in [
        "episode",
        "successes",
        "success_rate",
        "mines",
        "collisions",
        "timeouts",
        "steps",
        "packets",
        "communications",
    ] {
        assert!(eps.0.iter().any(|h| h == col), "episodes.csv lacks {col}");
    }
    assert_eq!(eps.1.len(), 20);
    let ends: Vec<f64> =
        ["successes", "mines", "collisions", "timeouts"].iter().map(|c| column(&eps, c).iter().sum()).collect();
    assert_eq!(ends.iter().sum::<f64>(), 60.0, "every tank ends every episode exactly once");
    for i in 0..3 {
        let t = csv_without_timing(&run.join(format!("traffic/agent_{i}.csv")));
        assert_eq!(t.1.len(), 20);
    }
    let cfg = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(cfg.contains("seed = 4") && cfg.contains("max_steps = 30"), "{cfg}");
    let s = summary(&run);
    assert_eq!(s["status"], "complete");
    assert_eq!(s["episodes_done"], 20);
    assert!(run.join("logs/s2es.log").exists());
}

#[test]
fn same_seed_same_records_different_seed_different_records() {
    let dir = Scratch::new("determinism");
    for algo in ["iql", "s2es-q", "s2es-h", "es-exp-er"] {
        let args = ["--algo", algo, "--agents", "3", "--bombs", "5", "--episodes", "60", "--seed", "11"];
        let a = run_inproc(&dir, &format!("{algo}-a"), &args);
        let b = run_inproc(&dir, &format!("{algo}-b"), &args);
        assert_same_records(&a, &b, 3);
        let mut other = args;
        other[9] = "12";
        let c = run_inproc(&dir, &format!("{algo}-c"), &other);
        assert_ne!(
            csv_without_timing(&a.join("episodes.csv")).1,
            csv_without_timing(&c.join("episodes.csv")).1,
            "{algo}: seeds 11 and 12 gave identical episodes"
        );
    }
}

#[test]
fn knowledge_is_counted_consistently() {
    let dir = Scratch::new("counts");
    let run =
        run_inproc(&dir, "r", &["--algo", "es-aexp-sync-all", "--agents", "4", "--bombs", "3", "--episodes", "30"]);
    let eps = csv_without_timing(&run.join("episodes.csv"));
    let mut sent = 0.0;
    let mut received = 0.0;
    let mut deliveries = 0.0;
    for i in 0..4 {
        let t = csv_without_timing(&run.join(format!("traffic/agent_{i}.csv")));
        sent += column(&t, "augmented_sent").iter().sum::<f64>();
        received += column(&t, "augmented_received").iter().sum::<f64>();
        deliveries += column(&t, "augmented_deliveries").iter().sum::<f64>();
    }
    assert_eq!(sent, column(&eps, "communications").iter().sum::<f64>());
    assert_eq!(deliveries, 3.0 * sent, "every send reaches the 3 peers");
    assert_eq!(received, deliveries, "every delivery is received");
    // `always` shares every active tank-step: communications = tank-steps taken.
    let iql = run_inproc(&dir, "iql", &["--algo", "iql", "--agents", "4", "--bombs", "3", "--episodes", "30"]);
    assert_eq!(column(&csv_without_timing(&iql.join("episodes.csv")), "packets").iter().sum::<f64>(), 0.0);
}

/// Mean success rate of episodes `range` of a run folder.
fn mean_success(run: &std::path::Path, range: std::ops::Range<usize>) -> f64 {
    let rates = column(&csv_without_timing(&run.join("episodes.csv")), "success_rate");
    rates[range.clone()].iter().sum::<f64>() / range.len() as f64
}

/// Measured over seeds 1–6 at 3 000 episodes: the gap between the first 200 episodes (untrained,
/// ε ≈ 0.5) and the last 500 was at least 0.50 for iql and 0.68 for s2es-q; 0.3 leaves room.
#[test]
fn iql_and_s2es_q_learn_to_cross_the_minefield() {
    let dir = Scratch::new("learning");
    for algo in ["iql", "s2es-q"] {
        for seed in ["1", "2", "3"] {
            let run = run_inproc(
                &dir,
                &format!("{algo}-{seed}"),
                &["--algo", algo, "--agents", "3", "--bombs", "5", "--episodes", "3000", "--seed", seed],
            );
            let (untrained, trained) = (mean_success(&run, 0..200), mean_success(&run, 2500..3000));
            assert!(trained > untrained + 0.3, "{algo} seed {seed}: success {untrained:.3} → {trained:.3}");
        }
    }
}

/// What `s2es collect` checks holds for every algorithm's honest records: each tank's traffic log holds
/// the world's episodes, the tanks' sends and packets add up to the world's, and every delivery is
/// received (`records::check_traffic`); a count moved by one is caught.
#[test]
fn every_algorithm_s_traffic_agrees_with_the_world() {
    use s2es_common::records::{EpisodeRow, TrafficRow, check_traffic};
    let dir = Scratch::new("traffic-check");
    for algo in s2es_common::config::Algorithm::ALL.map(|a| a.name()) {
        let run = run_inproc(&dir, algo, &["--algo", algo, "--agents", "3", "--bombs", "5", "--episodes", "80"]);
        let read = |p: &str| s2es_common::csvfile::read(&run.join(p)).unwrap();
        let episodes = EpisodeRow::read_all(&read("episodes.csv"));
        let mut logs: Vec<Vec<TrafficRow>> =
            (0..3).map(|i| TrafficRow::read_all(&read(&format!("traffic/agent_{i}.csv")))).collect();
        assert_eq!(check_traffic(&episodes, &logs, true), Ok(()), "{algo}");
        logs[2][40].kinds[0].received += 1;
        assert!(check_traffic(&episodes, &logs, true).unwrap_err().starts_with("episode 40: "), "{algo}");
    }
}
