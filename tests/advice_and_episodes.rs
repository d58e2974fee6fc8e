//! eTL action advising and episode sharing (docs/model.md §6–7) over real messages: the same records in both
//! transports, eTL without asking is IQL, episodes are shared only on success and every receiver gets
//! them, and the advisors' work grows as n(n−1)·p_ask·p_ans per step.

mod support;
use std::path::PathBuf;
use std::time::Duration;
use support::*;

const RUN_LIMIT: Duration = Duration::from_secs(120);

fn run_with(dir: &Scratch, name: &str, transport: &str, args: &[&str]) -> PathBuf {
    support::run_with(dir, name, transport, args, RUN_LIMIT)
}

fn traffic(run: &std::path::Path, agent: usize) -> (Vec<String>, Vec<Vec<String>>) {
    csv_without_timing(&run.join(format!("traffic/agent_{agent}.csv")))
}

#[test]
fn etl_and_episode_sharing_write_the_same_records_in_both_transports() {
    let dir = Scratch::new("advice-equiv");
    for algo in ["etl", "episode-sharing"] {
        for agents in [3usize, 5] {
            let n = agents.to_string();
            let args = ["--algo", algo, "--agents", &n, "--bombs", "5", "--episodes", "200", "--seed", "8"];
            let name = format!("{algo}-{agents}");
            let inproc = run_with(&dir, &format!("{name}-i"), "inproc", &args);
            let procs = run_with(&dir, &format!("{name}-p"), "processes", &args);
            assert_same_records(&inproc, &procs, agents);
            let packets: f64 = column(&csv_without_timing(&procs.join("episodes.csv")), "packets").iter().sum();
            assert!(packets > 0.0, "{name}: nothing was shared");
            assert_no_shm_left(&procs);
        }
    }
}

#[test]
fn etl_that_never_asks_is_iql() {
    let dir = Scratch::new("etl-iql");
    let args = ["--agents", "4", "--bombs", "5", "--episodes", "300", "--seed", "3"];
    let iql = run_with(&dir, "iql", "inproc", &[&args[..], &["--algo", "iql"]].concat());
    let etl = run_with(&dir, "etl", "inproc", &[&args[..], &["--algo", "etl", "--set", "etl.p_ask=0"]].concat());
    assert_same_records(&iql, &etl, 4);
}

#[test]
fn episodes_are_shared_on_success_only_and_reach_every_peer() {
    let dir = Scratch::new("episodes");
    let n = 4;
    let run = run_with(
        &dir,
        "r",
        "inproc",
        &["--algo", "episode-sharing", "--agents", "4", "--bombs", "3", "--episodes", "400", "--seed", "2"],
    );
    let eps = csv_without_timing(&run.join("episodes.csv"));
    let successes = column(&eps, "successes");
    let packets = column(&eps, "packets");
    let mut sent = vec![0.0; successes.len()];
    let mut shared_packets = vec![0.0; successes.len()];
    let mut received = vec![0.0; successes.len()];
    let (mut bytes_sent, mut bytes_received) = (0.0, 0.0);
    for i in 0..n {
        let t = traffic(&run, i);
        let (s, p, d, r) = (
            column(&t, "episode_sent"),
            column(&t, "episode_packets"),
            column(&t, "episode_deliveries"),
            column(&t, "episode_received"),
        );
        let (bs, br) = (column(&t, "episode_bytes_sent"), column(&t, "episode_bytes_received"));
        for e in 0..successes.len() {
            assert!(s[e] <= 1.0, "agent_{i} shared twice in episode {e}");
            assert!(p[e] <= 30.0 * s[e], "agent_{i} episode {e}: an episode holds at most max_steps transitions");
            assert!(s[e] == 0.0 || p[e] >= 1.0);
            assert_eq!(d[e], s[e] * (n as f64 - 1.0), "every peer receives a shared episode");
            assert_eq!(bs[e], p[e] * 164.0, "164 bytes per regular transition");
            sent[e] += s[e];
            shared_packets[e] += p[e];
            received[e] += r[e];
            bytes_sent += bs[e];
            bytes_received += br[e];
        }
    }
    let mut shared_any = false;
    for e in 0..successes.len() {
        assert_eq!(sent[e], successes[e], "episode {e}: exactly the successful tanks share");
        assert_eq!(received[e], sent[e] * (n as f64 - 1.0), "episode {e}: receivers see all of them");
        assert_eq!(packets[e], shared_packets[e], "episode {e}: the world counts what the tanks sent");
        shared_any |= sent[e] > 0.0;
    }
    assert!(shared_any);
    assert_eq!(bytes_received, bytes_sent * (n as f64 - 1.0), "every byte shared reaches every peer");
}

/// Mean forward passes run for others per step, over a run where tanks stay on the field (a large
/// empty grid, short episodes), against n(n−1)·p_ask·p_ans.
#[test]
fn advisors_work_grows_as_n_squared() {
    let dir = Scratch::new("advice-cost");
    let (p_ask, p_ans) = (0.5, 0.6);
    for n in [3usize, 5, 10] {
        let ns = n.to_string();
        let run = run_with(
            &dir,
            &format!("n{n}"),
            "inproc",
            &[
                "--algo",
                "etl",
                "--agents",
                &ns,
                "--bombs",
                "0",
                "--size",
                "64",
                "--max-steps",
                "4",
                "--episodes",
                "400",
                "--seed",
                "5",
                "--set",
                "etl.p_ask=0.5",
                "--set",
                "etl.p_ans=0.6",
            ],
        );
        let eps = csv_without_timing(&run.join("episodes.csv"));
        let steps: f64 = column(&eps, "steps").iter().sum();
        let passes: f64 =
            (0..n).map(|i| column(&traffic(&run, i), "forward_passes_for_others").iter().sum::<f64>()).sum();
        let answers: f64 = (0..n).map(|i| column(&traffic(&run, i), "answer_sent").iter().sum::<f64>()).sum();
        assert_eq!(passes, answers, "one forward pass per answer");
        let expected = (n * (n - 1)) as f64 * p_ask * p_ans;
        let per_step = passes / steps;
        assert!(
            (per_step / expected - 1.0).abs() < 0.1,
            "n = {n}: {per_step:.2} forward passes for others per step, expected ≈ {expected:.2}"
        );
    }
}
