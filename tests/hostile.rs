//! A hostile tank joins a prepared run in a free slot and sends one message with one field wrong
//! (tests/hostile/fake_tank.rs). For each kind and field the run stops within the bound with one line
//! naming the receiver, the sender, the kind and the field; no process panics, nothing is learned
//! from the message, and no live node is left holding the run's shared memory.

mod support;

use std::process::{Child, Command, Stdio};
use std::time::Duration;
use support::*;

/// A process of the run, its stderr in a file.
fn spawn(program: &str, args: &[&str], err: std::path::PathBuf) -> Child {
    Command::new(bin_dir().join(program))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(err).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("{program} starts: {e}"))
}

/// Run world, tanks 0 and 1 and the fake tank 2 that sends `corrupt`; returns the world's summary
/// error and every process's stderr.
fn hostile_run(tag: &str, algo: &str, sets: &[&str], corrupt: &str) -> (String, String) {
    let dir = Scratch::new(tag);
    let run = dir.path("run");
    let run_s = run.display().to_string();
    let mut args = vec!["run", "--algo", algo, "--agents", "3", "--bombs", "3", "--episodes", "200", "--seed", "2"];
    for s in sets {
        args.extend(["--set", s]);
    }
    args.extend(["--out", &run_s, "--prepare-only"]);
    let o = s2es(&args);
    assert!(o.status.success(), "prepare: {}", String::from_utf8_lossy(&o.stderr));
    let err = |who: &str| dir.path(&format!("{who}.err"));
    let mut procs = vec![
        ("world", spawn("world", &["--run", &run_s], err("world"))),
        ("agent_0", spawn("agent", &["--run", &run_s, "--id", "0"], err("agent_0"))),
        ("agent_1", spawn("agent", &["--run", &run_s, "--id", "1"], err("agent_1"))),
        ("fake", spawn("fake-tank", &["--run", &run_s, "--id", "2", "--corrupt", corrupt], err("fake"))),
    ];
    let mut stderr = String::new();
    for (who, child) in &mut procs {
        let status = wait_within(child, Duration::from_secs(30));
        let text = std::fs::read_to_string(err(who)).unwrap_or_default();
        stderr.push_str(&text);
        let status = status.unwrap_or_else(|| {
            kill_and_clean(&run);
            panic!("{corrupt}: {who} did not stop within 30 s; stderr so far:\n{stderr}")
        });
        if *who == "world" {
            assert!(!status.success(), "{corrupt}: the world completed a run with a corrupt message");
        }
    }
    assert!(!stderr.contains("panicked"), "{corrupt}: a process panicked:\n{stderr}");
    // Every process is gone: cleaning the namespace (as the launcher does) leaves nothing.
    s2es_iox::cleanup_namespace(&namespace(&run));
    assert_no_shm_left(&run);
    let summary = summary(&run);
    assert_eq!(summary["status"], "failed", "{corrupt}");
    // The record names the sender of the bad message, whoever rejected it.
    let failure = &summary["failure"];
    assert_eq!(
        (failure["who"].as_str(), failure["what"]["kind"].as_str()),
        (Some("agent_2"), Some("rejected")),
        "{corrupt}: {summary}"
    );
    (summary["error"].as_str().unwrap_or_default().to_string(), stderr)
}

/// Each malformed message, the algorithm that carries it, and the line the run must stop with.
#[test]
fn every_malformed_message_stops_the_run_naming_sender_kind_and_field() {
    let etl = ["etl.p_ask=1"];
    let cases: &[(&str, &[&str], &str, &str)] = &[
        (
            "es-aexp-sync-all",
            &[],
            "augmented.sender=99",
            // Each tank publishes on its own service, so the receiver names the real sender.
            "rejected augmented experience from agent_2: sender is 99 on agent_2's own service",
        ),
        ("es-aexp-sync-all", &[], "augmented.y=NaN", "rejected augmented experience from agent_2: y is NaN"),
        (
            "es-aexp-sync-all",
            &[],
            "augmented.y=inf",
            "rejected augmented experience from agent_2: y is inf, outside [0, 1.9]",
        ),
        (
            "es-aexp-sync-all",
            &[],
            "augmented.y=1e30",
            "rejected augmented experience from agent_2: y is 1000000000000000000000000000000, outside",
        ),
        ("s2es-q", &[], "augmented.q=NaN", "rejected augmented experience from agent_2: q is NaN"),
        ("es-aexp-sync-all", &[], "augmented.obs=NaN", "rejected augmented experience from agent_2: obs[3] is NaN"),
        (
            "es-aexp-sync-all",
            &[],
            "augmented.action=7",
            "rejected augmented experience from agent_2: action is 7, not an action",
        ),
        (
            "es-exp-sync",
            &[],
            "regular.sender=99",
            "rejected regular experience from agent_2: sender is 99 on agent_2's own service",
        ),
        ("es-exp-sync", &[], "regular.reward=NaN", "rejected regular experience from agent_2: reward is NaN"),
        (
            "es-exp-sync",
            &[],
            "regular.next_obs=-inf",
            "rejected regular experience from agent_2: next_obs[0] is -inf, outside [0, 1]",
        ),
        ("es-exp-sync", &[], "regular.action=7", "rejected regular experience from agent_2: action is 7"),
        ("etl", &etl, "inquiry.valid=0", "rejected an inquiry from agent_2: valid is empty"),
        ("etl", &etl, "inquiry.obs=NaN", "rejected an inquiry from agent_2: obs[0] is NaN"),
        ("etl", &etl, "answer.action=9", "rejected an answer from agent_2: action is 9, not an action"),
        ("etl", &etl, "answer.q=inf", "rejected an answer from agent_2: q is inf"),
        (
            "episode-sharing",
            &[],
            "episode.sender=0",
            // Episodes too go on their sender's own service: tank 2 cannot pass one off as tank 0's.
            "from agent_2: sender is 0 on agent_2's own service",
        ),
        ("iql", &[], "reply.action=9", "world rejected a reply from agent_2: action is 9, not an action"),
        ("iql", &[], "reply.action=250", "world rejected a reply from agent_2: action is 250, not an action"),
    ];
    for (k, (algo, sets, corrupt, line)) in cases.iter().enumerate() {
        let (error, stderr) = hostile_run(&format!("hostile{k}"), algo, sets, corrupt);
        assert!(error.contains(line), "{corrupt}: the summary says {error:?}, not {line:?}; stderr:\n{stderr}");
    }
}
