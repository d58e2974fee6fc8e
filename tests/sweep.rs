//! `s2es experiment`: the grid of docs/model.md §9 as run folders, resumable, shardable, failures reported.

mod support;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Every run folder (one holding summary.json) under `dir`, relative, with its status.
fn runs(dir: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for group in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        for seed in std::fs::read_dir(group.path()).into_iter().flatten().flatten() {
            let p = seed.path();
            if p.join("summary.json").exists() {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, summary(&p)["status"].as_str().unwrap_or("?").to_string()));
            }
        }
    }
    out.sort();
    out
}

fn complete(dir: &Path) -> BTreeSet<String> {
    runs(dir).into_iter().filter(|(_, s)| s == "complete").map(|(r, _)| r).collect()
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The number in "skipped N complete runs".
fn skipped(o: &std::process::Output) -> usize {
    let text = stdout(o);
    let line = text.lines().find(|l| l.starts_with("skipped ")).unwrap_or_else(|| panic!("no skip line in {text}"));
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// The comparison grid with 2 seeds of `episodes` episodes, in-process.
fn sweep(out: &Path, episodes: &str, extra: &[&str]) -> std::process::Output {
    let out = out.display().to_string();
    let mut args = vec![
        "experiment",
        "comparison",
        "--runs",
        "2",
        "--episodes",
        episodes,
        "--transport",
        "inproc",
        "--jobs",
        "2",
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    s2es(&args)
}

#[test]
fn a_sweep_writes_the_grid_and_resumes_skipping_exactly_the_complete_runs() {
    let dir = Scratch::new("sweep");
    let out = dir.path("cmp");
    let first = sweep(&out, "20", &[]);
    assert!(first.status.success(), "{}{}", stdout(&first), String::from_utf8_lossy(&first.stderr));
    assert_eq!(skipped(&first), 0);
    let all = complete(&out);
    assert_eq!(all.len(), 5 * 4 * 2, "5 algorithms x 4 scenarios x 2 seeds: {all:?}");
    assert!(all.contains("s2es-q__16x16_a15_b3/seed_2"), "{all:?}");
    assert!(all.contains("episode-sharing__16x16_a5_b10/seed_1"), "{all:?}");
    let cfg = std::fs::read_to_string(out.join("iql__16x16_a10_b5/seed_2/config.toml")).unwrap();
    assert!(
        cfg.contains("agents = 10")
            && cfg.contains("bombs = 5")
            && cfg.contains("seed = 2")
            && cfg.contains("episodes = 20"),
        "{cfg}"
    );
    // An interrupted sweep leaves runs without a summary, `running` or `failed`: exactly those rerun.
    std::fs::remove_file(out.join("iql__16x16_a3_b5/seed_1/summary.json")).unwrap();
    for (run, status) in [("s2es-h__16x16_a10_b5/seed_2", "running"), ("etl__16x16_a15_b3/seed_1", "failed")] {
        let p = out.join(run).join("summary.json");
        let text = std::fs::read_to_string(&p).unwrap().replace("\"complete\"", &format!("\"{status}\""));
        std::fs::write(&p, text).unwrap();
    }
    let before = std::fs::read(out.join("s2es-q__16x16_a3_b5/seed_1/episodes.csv.gz")).unwrap();
    let again = sweep(&out, "20", &[]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(skipped(&again), all.len() - 3, "{}", stdout(&again));
    assert!(stdout(&again).contains("3 to run"), "{}", stdout(&again));
    assert_eq!(complete(&out), all);
    assert_eq!(
        std::fs::read(out.join("s2es-q__16x16_a3_b5/seed_1/episodes.csv.gz")).unwrap(),
        before,
        "a complete run is left alone"
    );
    let third = sweep(&out, "20", &[]);
    assert_eq!(skipped(&third), all.len());
    // A complete run of another length in the folder is neither overwritten nor mixed in.
    let other = sweep(&out, "30", &[]);
    assert_eq!(other.status.code(), Some(2));
    let err = String::from_utf8_lossy(&other.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("differs"), "{err}");
}

#[test]
fn a_real_interruption_resumes_where_it_stopped() {
    let dir = Scratch::new("interrupt");
    let out = dir.path("cmp");
    let out_s = out.display().to_string();
    let args = [
        "experiment",
        "ablations",
        "--runs",
        "2",
        "--episodes",
        "800",
        "--transport",
        "inproc",
        "--jobs",
        "1",
        "--out",
        &out_s,
    ];
    let mut child =
        Command::new(bin_dir().join("s2es")).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while complete(&out).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let status = child.wait().unwrap();
    let done = complete(&out);
    assert!(!done.is_empty(), "no run completed within the watchdog");
    assert!(done.len() < 16, "the interruption came before the end");
    assert_eq!(status.code(), Some(130), "an interrupted sweep exits 130");
    let text = String::from_utf8_lossy(&child.wait_with_output().unwrap().stdout).into_owned();
    assert!(text.contains("interrupted"), "{text}");
    let again = s2es(&args);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(skipped(&again), done.len(), "exactly the runs complete at the interruption are skipped");
    assert_eq!(complete(&out).len(), 8 * 2);
}

#[test]
fn shards_partition_the_sweep() {
    let dir = Scratch::new("shards");
    let out = dir.path("cmp");
    let mut seen: Vec<BTreeSet<String>> = Vec::new();
    let mut so_far = BTreeSet::new();
    for k in 1..=3 {
        let shard = format!("{k}/3");
        let o = sweep(&out, "3", &["--shard", &shard]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(skipped(&o), 0, "shards never overlap");
        let now = complete(&out);
        let new: BTreeSet<String> = now.difference(&so_far).cloned().collect();
        assert!(!new.is_empty());
        seen.push(new);
        so_far = now;
    }
    let total: usize = seen.iter().map(BTreeSet::len).sum();
    assert_eq!(total, 40, "the shards together are the whole grid");
    assert_eq!(so_far.len(), 40, "and disjoint");
    assert!(
        seen.iter().all(|s| s.len() == 13 || s.len() == 14),
        "round robin keeps shards alike: {:?}",
        seen.iter().map(BTreeSet::len).collect::<Vec<_>>()
    );
    // The same shard again finds its runs complete; the whole sweep finds every run complete.
    assert_eq!(skipped(&sweep(&out, "3", &["--shard", "2/3"])), seen[1].len());
    assert_eq!(skipped(&sweep(&out, "3", &[])), 40);
}

#[test]
fn a_failed_run_is_reported_and_the_sweep_goes_on() {
    let dir = Scratch::new("failing");
    let out = dir.path("cmp");
    // A file where the run folder needs its traffic/ folder: that one run cannot start.
    let broken = out.join("iql__16x16_a5_b10/seed_1");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("traffic"), "in the way").unwrap();
    let o = sweep(&out, "3", &[]);
    assert_eq!(o.status.code(), Some(1), "a failed run makes the sweep fail at the end");
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("FAILED")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].contains("iql__16x16_a5_b10/seed_1"), "{err}");
    assert_eq!(complete(&out).len(), 39, "every other run completed");
    assert!(stdout(&o).contains("1 failed"), "{}", stdout(&o));
}

#[test]
fn bad_arguments_are_one_line_and_exit_2() {
    let dir = Scratch::new("badargs");
    let out = dir.s("x");
    for args in [
        vec!["experiment", "nosuch", "--out", &out],
        vec!["experiment", "comparison", "--runs", "0", "--out", &out],
        vec!["experiment", "comparison", "--runs", "many", "--out", &out],
        vec!["experiment", "comparison", "--shard", "4/3", "--out", &out],
        vec!["experiment", "comparison", "--shard", "1", "--out", &out],
        vec!["experiment", "comparison", "--jobs", "0", "--out", &out],
        vec!["experiment", "comparison", "--transport", "pigeon", "--out", &out],
        vec!["experiment", "comparison", "--set", "learner.gamma=2", "--out", &out],
        vec!["experiment", "comparison", "--set", "run.agents=7", "--out", &out],
        vec!["experiment", "comparison"],
    ] {
        let o = s2es(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!PathBuf::from(&out).join("iql__16x16_a3_b5").exists(), "nothing was run");
}

#[test]
fn a_small_sweep_on_real_processes() {
    let dir = Scratch::new("sweep-proc");
    let out = dir.path("abl");
    let out_s = out.display().to_string();
    let o = s2es(&["experiment", "ablations", "--runs", "1", "--episodes", "4", "--jobs", "2", "--out", &out_s]);
    assert!(o.status.success(), "{}{}", stdout(&o), String::from_utf8_lossy(&o.stderr));
    let done = complete(&out);
    assert_eq!(done.len(), 8, "{done:?}");
    for run in &done {
        let s = summary(&out.join(run));
        assert_eq!(s["transport"], "iceoryx2");
        assert_eq!(s["agents"], 5);
        assert_eq!(s["episodes_done"], 4);
    }
}

/// The ablations (8 algorithms, one scenario) of 4 episodes, in-process, with `seeds` flags.
fn ablations(out: &Path, seeds: &[&str]) -> std::process::Output {
    let out = out.display().to_string();
    let mut args = vec!["experiment", "ablations", "--episodes", "4", "--transport", "inproc", "--jobs", "2"];
    args.extend_from_slice(seeds);
    args.extend(["--out", &out]);
    s2es(&args)
}

fn seeds_of(done: &BTreeSet<String>) -> BTreeSet<String> {
    done.iter().map(|r| r.rsplit('/').next().unwrap().to_string()).collect()
}

#[test]
fn a_seed_range_extends_a_sweep_without_rerunning_its_seeds() {
    let dir = Scratch::new("seeds");
    let out = dir.path("abl");
    let set = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<BTreeSet<String>>();
    let first = ablations(&out, &["--runs", "2"]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    assert_eq!(seeds_of(&complete(&out)), set(&["seed_1", "seed_2"]));
    // Seeds 3-4 beside them: only those run, in seed_<k> folders.
    let more = ablations(&out, &["--seeds", "3-4"]);
    assert!(more.status.success(), "{}", String::from_utf8_lossy(&more.stderr));
    assert_eq!(skipped(&more), 0, "{}", stdout(&more));
    assert!(stdout(&more).contains("8 algorithms x 1 scenarios x 2 seeds"), "{}", stdout(&more));
    assert_eq!(complete(&out).len(), 8 * 4);
    assert_eq!(seeds_of(&complete(&out)), set(&["seed_1", "seed_2", "seed_3", "seed_4"]));
    let cfg = std::fs::read_to_string(out.join("iql__16x16_a5_b10/seed_4/config.toml")).unwrap();
    assert!(cfg.contains("seed = 4"), "{cfg}");
    // A list that overlaps resumes as --runs does: the complete runs are skipped.
    let list = ablations(&out, &["--seeds", "2,4,6"]);
    assert!(list.status.success(), "{}", String::from_utf8_lossy(&list.stderr));
    assert_eq!(skipped(&list), 8 * 2, "{}", stdout(&list));
    assert!(stdout(&list).contains("8 to run"), "{}", stdout(&list));
    assert_eq!(skipped(&ablations(&out, &["--runs", "4"])), 8 * 4);
    // Shards of a range partition it.
    let mut shards = 0;
    for k in ["1/2", "2/2"] {
        let o = ablations(&out, &["--seeds", "7-8", "--shard", k]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(skipped(&o), 0, "shards never overlap");
        shards += 1;
    }
    assert_eq!(shards, 2);
    assert_eq!(complete(&out).len(), 8 * 7, "seeds 1-4, 6, 7-8");
    assert!(!seeds_of(&complete(&out)).contains("seed_5"));
}

#[test]
fn bad_seed_ranges_are_one_line_and_exit_2() {
    let dir = Scratch::new("badseeds");
    let out = dir.path("x");
    for (seeds, want) in [
        (vec!["--seeds", ""], "empty"),
        (vec!["--seeds", "20-11"], "the range 20-11 is reversed"),
        (vec!["--seeds", "0-3"], "seeds start at 1"),
        (vec!["--seeds", "99999999999999999999"], "larger than the largest seed"),
        (vec!["--seeds", "1-1000000000"], "more than 100000 seeds"),
        (vec!["--seeds", "1,x"], "`x` is not a seed"),
        (vec!["--seeds", "-2"], "empty"),
        (vec!["--seeds", "1-2", "--runs", "3"], "cannot be used with"),
    ] {
        let o = ablations(&out, &seeds);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{seeds:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{seeds:?}: {err}");
        assert!(err.contains(want), "{seeds:?}: {err}");
    }
    assert!(!out.exists(), "nothing was run");
    // A job script of a range: one task per run of those seeds, each passing the range on.
    let script = dir.path("sweep.sbatch");
    let o = ablations(&out, &["--seeds", "11-13", "--slurm", &script.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-23\n"), "8 algorithms x 3 seeds: {text}");
    assert!(text.contains(" --seeds 11-13 ") && !text.contains("--runs"), "{text}");
}
