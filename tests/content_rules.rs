//! The content-aware and content-blind sharing rules of issue 22 (`transfer.when = td-quantile` and
//! `random`): the same records on every transport, with augmented and regular experience and with
//! synchronized and replay learning; the random coin moves no other draw of the run.

mod support;
use std::time::Duration;
use support::*;

const RUN_LIMIT: Duration = Duration::from_secs(120);

/// (rule, what is shared, how it is learned): each rule meets each form and each learner once.
const CASES: [(&str, &str, &str); 4] = [
    ("td-quantile", "augmented", "synchronized"),
    ("td-quantile", "regular", "replay"),
    ("random", "regular", "synchronized"),
    ("random", "augmented", "replay"),
];

fn args(rule: &str, shared: &str, learned: &str) -> Vec<String> {
    let mut a: Vec<String> =
        ["--algo", "es-aexp-sync-all", "--agents", "3", "--bombs", "5", "--episodes", "150", "--seed", "17"]
            .map(String::from)
            .to_vec();
    for s in [
        format!("transfer.when={rule}"),
        format!("transfer.shared={shared}"),
        format!("transfer.learned={learned}"),
        "transfer.bandwidth=0.2".into(),
        // A short window, so the quantile moves within the run.
        "transfer.window=200".into(),
    ] {
        a.extend(["--set".to_string(), s]);
    }
    a
}

#[test]
fn both_rules_write_the_same_records_on_every_transport() {
    let dir = Scratch::new("content-equiv");
    let mut transports = vec!["processes"];
    if cfg!(feature = "zenoh") {
        transports.push("zenoh");
    }
    for (rule, shared, learned) in CASES {
        let a = args(rule, shared, learned);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let name = format!("{rule}-{shared}-{learned}");
        let inproc = run_with(&dir, &format!("{name}-inproc"), "inproc", &a, RUN_LIMIT);
        let eps = csv_without_timing(&inproc.join("episodes.csv"));
        let (packets, steps): (f64, f64) = (column(&eps, "packets").iter().sum(), column(&eps, "steps").iter().sum());
        // Some but not all tank-steps share (3 tanks, each active for at most every step).
        assert!(packets > 0.0 && packets < steps * 3.0 * 0.5, "{name}: {packets} packets in {steps} steps");
        for t in &transports {
            let other = run_with(&dir, &format!("{name}-{t}"), t, &a, RUN_LIMIT);
            assert_eq!(summary(&other)["status"], "complete", "{name} {t}");
            assert_same_records(&inproc, &other, 3);
        }
    }
}

/// The coin has a stream of its own: at bandwidth 1 `random` shares every transition, and the run is
/// share-all's, record for record (the learner's draws did not move).
#[test]
fn random_at_bandwidth_one_is_share_all() {
    let dir = Scratch::new("content-random-all");
    let base = ["--algo", "es-aexp-sync-all", "--agents", "3", "--bombs", "5", "--episodes", "60", "--seed", "4"];
    let all = run_with(&dir, "all", "inproc", &base, RUN_LIMIT);
    let mut a = base.to_vec();
    a.extend(["--set", "transfer.when=random", "--set", "transfer.bandwidth=1"]);
    let random = run_with(&dir, "random", "inproc", &a, RUN_LIMIT);
    assert_same_records(&all, &random, 3);
    // At 0.3 it shares a fraction of what share-all does (the runs part, so only roughly 0.3; the
    // coin's rate itself is checked in agent/src/trigger.rs).
    let mut a = base.to_vec();
    a.extend(["--set", "transfer.when=random", "--set", "transfer.bandwidth=0.3"]);
    let some = run_with(&dir, "some", "inproc", &a, RUN_LIMIT);
    let packets =
        |r: &std::path::Path| column(&csv_without_timing(&r.join("episodes.csv")), "packets").iter().sum::<f64>();
    let ratio = packets(&some) / packets(&all);
    assert!((0.15..0.5).contains(&ratio), "packets of random at 0.3 / share-all: {ratio}");
}

#[test]
fn a_bandwidth_outside_zero_one_is_one_line_and_exit_2() {
    let dir = Scratch::new("content-bad");
    for (set, want) in [
        ("transfer.bandwidth=0", "transfer.bandwidth: must be in (0, 1], got 0"),
        ("transfer.bandwidth=1.01", "transfer.bandwidth: must be in (0, 1], got 1.01"),
        ("transfer.window=5", "transfer.window: must be in 10..=100000"),
    ] {
        let out = dir.s("r");
        let o = s2es(&[
            "run",
            "--transport",
            "inproc",
            "--algo",
            "es-aexp-sync-all",
            "--set",
            "transfer.when=td-quantile",
            "--set",
            set,
            "--out",
            &out,
        ]);
        assert_eq!(o.status.code(), Some(2), "{set}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{set}: {err}");
        assert!(err.contains(want), "{set}: {err}");
    }
}

/// `records.shares`: each tank counts what it shared by how the transition ended, on every transport
/// alike; the count is its traffic log's, and the other records do not move.
#[test]
fn shares_are_counted_by_end_and_change_no_record() {
    let dir = Scratch::new("content-shares");
    let base = args("td-quantile", "augmented", "synchronized");
    let base: Vec<&str> = base.iter().map(String::as_str).collect();
    let plain = run_with(&dir, "plain", "inproc", &base, RUN_LIMIT);
    let mut a = base.clone();
    a.extend(["--set", "records.shares=true"]);
    let counted = run_with(&dir, "counted", "inproc", &a, RUN_LIMIT);
    let procs = run_with(&dir, "counted-processes", "processes", &a, RUN_LIMIT);
    assert_same_records(&plain, &counted, 3);
    assert_same_records(&plain, &procs, 3);
    let mut ended = 0;
    for i in 0..3 {
        assert!(!plain.join(format!("logs/agent_{i}.shares.json")).exists(), "off by default");
        let read = |run: &std::path::Path| -> serde_json::Value {
            let p = run.join(format!("logs/agent_{i}.shares.json"));
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
                .unwrap()
        };
        let (c, p) = (read(&counted), read(&procs));
        assert_eq!(c, p, "agent_{i}: the same counts in one process and on processes");
        let n = |k: &str| c[k].as_u64().unwrap_or_else(|| panic!("agent_{i}: no count {k} in {c}"));
        let sent: f64 =
            column(&csv_without_timing(&counted.join(format!("traffic/agent_{i}.csv"))), "augmented_sent").iter().sum();
        assert_eq!(n("shared") as f64, sent, "agent_{i}: shares.json counts what the traffic log sent");
        let by_end = n("success") + n("mine") + n("collision") + n("timeout");
        assert!(by_end <= n("shared"), "agent_{i}: {c}");
        ended += by_end;
    }
    assert!(ended > 0, "150 episodes of 3 tanks share some transition that ends an episode");
}
