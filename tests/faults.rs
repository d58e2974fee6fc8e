//! Faults of a multi-process run with the real binaries: a killed agent, a killed world, Ctrl-C, two
//! runs at once, and the shared memory a killed run leaves behind. Every run ends within a bound, says
//! who failed in one line, keeps its records, and leaves nothing in /dev/shm.

mod support;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::time::{Duration, Instant};
use support::*;

/// A run that cannot finish while the test watches it.
const ENDLESS: &[&str] = &[
    "--transport",
    "processes",
    "--algo",
    "s2es-q",
    "--agents",
    "3",
    "--bombs",
    "5",
    "--episodes",
    "10000000",
    "--set",
    "transport.timeout_ms=1000",
];
/// Bound on the launcher's exit after a fault (its own bound is 2 × timeout + 2 s = 4 s).
const EXIT_LIMIT: Duration = Duration::from_secs(15);
/// Bound on a run's start until its first rows are on disk (flushed every 0.5 s).
const START_LIMIT: Duration = Duration::from_secs(20);
/// Bound on one short complete run.
const RUN_LIMIT: Duration = Duration::from_secs(60);

fn start_endless(dir: &Scratch, name: &str) -> Background {
    let mut bg = Background::start(&dir.path(name), ENDLESS);
    assert!(bg.wait_rows(20, START_LIMIT), "{name}: no episodes within {START_LIMIT:?}: {}", bg.stderr_text());
    bg
}

/// episodes.csv after a failure: a header and rows, every complete line whole (the header's cells, an episode
/// number in sequence). Returns the number of rows and whether a partial last line follows them.
fn check_kept_rows(run: &Path) -> (usize, bool) {
    let (lines, rest) = complete_lines(&run.join("episodes.csv"));
    assert!(lines.len() > 1, "episodes.csv kept no rows");
    let cells = lines[0].split(',').count();
    for (i, l) in lines[1..].iter().enumerate() {
        let row: Vec<&str> = l.split(',').collect();
        assert_eq!(row.len(), cells, "row {i} is incomplete: {l:?}");
        assert_eq!(row[0], i.to_string(), "row {i} is out of sequence: {l:?}");
    }
    (lines.len() - 1, !rest.is_empty())
}

/// The launcher's stderr: exactly one line.
fn one_line(bg: &Background) -> String {
    let err = bg.stderr_text();
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line on stderr, got {err:?}");
    assert!(!err.contains("panicked"), "{err}");
    lines[0].to_string()
}

fn assert_nothing_of_the_run_left(run: &Path) {
    let left = run_processes(run);
    assert!(left.is_empty(), "processes of the run are still alive: {left:?}");
    assert_no_shm_left(run);
}

#[test]
fn a_killed_agent_fails_the_run_naming_it() {
    let dir = Scratch::new("kill-agent");
    let mut bg = start_endless(&dir, "r");
    let pid = run_pid(&bg.run, "agent", Some(1)).expect("agent_1 is running");
    sigkill(pid);
    let killed = Instant::now();
    let st = bg.wait(EXIT_LIMIT);
    let took = killed.elapsed();
    assert!(!st.success() && st.code() == Some(1), "exit {st}");
    assert!(took < EXIT_LIMIT, "{took:?}");
    let line = one_line(&bg);
    assert!(line.starts_with("error: run failed: "), "{line}");
    assert!(line.contains("agent_1 was killed by signal 9"), "{line}");
    assert!(line.starts_with("error: run failed: agent_1 is dead"), "the world names the dead agent first: {line}");
    let s = summary(&bg.run);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("agent_1"), "{s}");
    // Killed without a word: the record is the world's, which saw it go, in the episode under way.
    let f = &s["failure"];
    assert_eq!(
        (f["who"].as_str(), f["what"]["kind"].as_str(), f["seen_by"].as_str()),
        (Some("agent_1"), Some("dead"), Some("world")),
        "{s}"
    );
    let (rows, partial) = check_kept_rows(&bg.run);
    assert!(f["episode"].as_u64().is_some_and(|e| e <= rows as u64) && f["unix_ms"].as_u64() > Some(0), "{s}");
    assert!(!partial, "the world ended cleanly: its last line is whole");
    assert_eq!(s["episodes_done"], rows as u64, "the summary counts the rows on disk");
    assert_nothing_of_the_run_left(&bg.run);
}

#[test]
fn a_killed_world_stops_the_agents_and_fails_the_run_naming_it() {
    let dir = Scratch::new("kill-world");
    let mut bg = start_endless(&dir, "r");
    let pid = run_pid(&bg.run, "world", None).expect("the world is running");
    sigkill(pid);
    let st = bg.wait(EXIT_LIMIT);
    assert_eq!(st.code(), Some(1), "exit {st}");
    let line = one_line(&bg);
    assert!(line.starts_with("error: run failed: world was killed by signal 9"), "{line}");
    // The agents noticed on their own: they exited with an error, nobody had to kill them.
    for i in 0..3 {
        assert!(line.contains(&format!("agent_{i} exited with code 1")), "{line}");
        let err = std::fs::read_to_string(bg.run.join(format!("logs/agent_{i}.stderr"))).unwrap();
        assert!(err.contains("world is dead"), "agent_{i}: {err}");
    }
    let s = summary(&bg.run);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("world"), "{s}");
    // The world wrote no summary: the launcher, which reaped it, records how it went.
    let f = &s["failure"];
    assert_eq!((f["who"].as_str(), f["seen_by"].as_str()), (Some("world"), Some("launcher")), "{s}");
    assert_eq!(f["what"], serde_json::json!({"kind": "killed", "signal": 9}), "{s}");
    // A world killed mid-write may leave half a line after its last flush; every whole line is kept.
    let (rows, _) = check_kept_rows(&bg.run);
    assert_eq!(s["episodes_done"], rows as u64, "the summary counts the rows on disk: {s}");
    assert_nothing_of_the_run_left(&bg.run);
}

#[test]
fn ctrl_c_stops_every_process_and_keeps_the_records() {
    let dir = Scratch::new("ctrl-c");
    let mut bg = start_endless(&dir, "r");
    unsafe { libc::kill(bg.pid(), libc::SIGINT) };
    let st = bg.wait(EXIT_LIMIT);
    assert_eq!(st.code(), Some(130), "exit {st}: {}", bg.stderr_text());
    let line = one_line(&bg);
    assert!(line.starts_with("interrupted: "), "{line}");
    let s = summary(&bg.run);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("termination signal"), "{s}");
    let (rows, partial) = check_kept_rows(&bg.run);
    assert!(!partial);
    assert_eq!(s["episodes_done"], rows as u64);
    // The world told the agents to stop: each traffic log holds every episode.
    for i in 0..3 {
        let t = complete_lines(&bg.run.join(format!("traffic/agent_{i}.csv")));
        assert_eq!(t.0.len() - 1, rows, "agent_{i}'s traffic log");
        assert!(t.1.is_empty());
    }
    assert_nothing_of_the_run_left(&bg.run);
}

#[test]
fn two_runs_at_once_equal_each_run_alone() {
    let dir = Scratch::new("two");
    let args = |seed: &'static str| {
        vec![
            "--transport",
            "processes",
            "--algo",
            "s2es-q",
            "--agents",
            "3",
            "--bombs",
            "5",
            "--episodes",
            "300",
            "--seed",
            seed,
        ]
    };
    let mut a = Background::start(&dir.path("a"), &args("5"));
    let mut b = Background::start(&dir.path("b"), &args("6"));
    assert_ne!(namespace(&a.run), namespace(&b.run));
    for bg in [&mut a, &mut b] {
        let st = bg.wait(RUN_LIMIT);
        assert!(st.success(), "{}: {st}: {}", bg.run.display(), bg.stderr_text());
    }
    for (name, seed) in [("a", "5"), ("b", "6")] {
        let out = dir.s(&format!("{name}-alone"));
        let mut full = vec!["run", "--out", &out];
        full.extend(args(seed));
        let o = s2es_within(&full, RUN_LIMIT);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_same_records(&dir.path(name), &dir.path(&format!("{name}-alone")), 3);
        assert_no_shm_left(&dir.path(&format!("{name}-alone")));
    }
    assert_ne!(csv_without_timing(&a.run.join("episodes.csv")).1, csv_without_timing(&b.run.join("episodes.csv")).1);
    assert_nothing_of_the_run_left(&a.run);
    assert_nothing_of_the_run_left(&b.run);
}

#[test]
fn a_killed_runs_leftovers_do_not_break_the_next_run() {
    let dir = Scratch::new("leftover");
    let mut bg = start_endless(&dir, "r");
    let procs = run_processes(&bg.run);
    assert_eq!(procs.len(), 5, "launcher, world and 3 agents: {procs:?}");
    kill_run(&bg.run); // the launcher first, so nobody cleans up
    let st = bg.wait(EXIT_LIMIT);
    assert_eq!(st.signal(), Some(libc::SIGKILL));
    assert!(wait_until(EXIT_LIMIT, || run_processes(&bg.run).is_empty()), "{:?}", run_processes(&bg.run));
    let left = shm_leftovers(&bg.run);
    assert!(left.iter().any(|p| p.starts_with("/dev/shm")), "a killed run leaves shared memory: {left:?}");
    assert_eq!(summary(&bg.run)["status"], "running", "nobody marked the killed run");
    let out = bg.run.display().to_string();
    let mut full = vec!["run", "--out", out.as_str(), "--force"];
    full.extend_from_slice(&ENDLESS[..8]);
    full.extend(["--episodes", "50"]);
    let o = s2es_within(&full, RUN_LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&bg.run);
    assert_eq!(s["status"], "complete");
    assert_eq!(s["episodes_done"], 50);
    assert_eq!(check_kept_rows(&bg.run), (50, false));
    assert_nothing_of_the_run_left(&bg.run);
}
