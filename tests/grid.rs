//! `s2es experiment grid`: expansion and naming, resume of a partly done grid, refusal of bad keys and
//! values; the report's groups by setting and its frontier; the `schedule` baseline at the episode
//! level; `transfer.replay_updates = 1` against the records of the replay learners before it existed.

mod support;
use std::path::Path;
use support::*;

fn text(o: &std::process::Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Run folders (holding summary.json) at any depth below `dir`, relative, sorted.
fn run_dirs(dir: &Path) -> Vec<String> {
    let mut todo = vec![dir.to_path_buf()];
    let mut found = Vec::new();
    while let Some(d) = todo.pop() {
        if d.join("summary.json").is_file() {
            found.push(d.strip_prefix(dir).unwrap().display().to_string());
        } else {
            todo.extend(std::fs::read_dir(&d).into_iter().flatten().flatten().map(|e| e.path()).filter(|p| p.is_dir()));
        }
    }
    found.sort();
    found
}

/// The test's grid: 2 scenarios x 2 values of b x 2 seeds of 30 episodes, in-process.
fn grid(out: &Path, extra: &[&str]) -> std::process::Output {
    let fixed = "experiment grid --algo s2es-q --scenario 2x3,3x2 --vary transfer.b=100,200.0 --runs 2 --episodes 30";
    let out = out.display().to_string();
    let mut args: Vec<&str> = fixed.split(' ').collect();
    args.extend(["--transport", "inproc", "--jobs", "2", "--out", &out]);
    args.extend_from_slice(extra);
    s2es(&args)
}

#[test]
fn a_grid_names_every_run_by_its_settings_and_resumes() {
    let dir = Scratch::new("grid");
    let out = dir.path("g");
    let first = grid(&out, &[]);
    assert!(first.status.success(), "{:?}", text(&first));
    let all = run_dirs(&out);
    assert_eq!(all.len(), 2 * 2 * 2, "{all:?}");
    assert!(all.contains(&"s2es-q__16x16_a2_b3__transfer.b=100/seed_1".to_string()), "{all:?}");
    assert!(all.contains(&"s2es-q__16x16_a3_b2__transfer.b=200/seed_2".to_string()), "{all:?}");
    let cfg = std::fs::read_to_string(out.join("s2es-q__16x16_a3_b2__transfer.b=200/seed_2/config.toml")).unwrap();
    assert!(cfg.contains("b = 200.0") && cfg.contains("agents = 3") && cfg.contains("episodes = 30"), "{cfg}");

    // A partly done grid: one run never finished, one failed; exactly those run again.
    std::fs::remove_file(out.join("s2es-q__16x16_a2_b3__transfer.b=100/seed_1/summary.json")).unwrap();
    let p = out.join("s2es-q__16x16_a3_b2__transfer.b=100/seed_2/summary.json");
    std::fs::write(&p, std::fs::read_to_string(&p).unwrap().replace("\"complete\"", "\"failed\"")).unwrap();
    let again = grid(&out, &[]);
    let (so, se) = text(&again);
    assert!(again.status.success(), "{so}{se}");
    assert!(so.contains("skipped 6 complete runs; 2 to run"), "{so}");
    assert_eq!(run_dirs(&out), all);

    // The same folders with other settings are neither overwritten nor mixed in.
    let other = grid(&out, &["--set", "learner.gamma=0.8"]);
    let (_, se) = text(&other);
    assert_eq!(other.status.code(), Some(2), "{se}");
    assert_eq!(se.trim_end().lines().count(), 1, "{se}");
    assert!(se.contains("differs") && se.contains("gamma=0.8"), "{se}");

    // The report groups by setting and draws the frontier.
    let rep = s2es(&["report", &out.display().to_string()]);
    assert!(rep.status.success(), "{:?}", text(&rep));
    let curves = std::fs::read_to_string(out.join("report/curves.csv")).unwrap();
    assert!(curves.lines().any(|l| l.starts_with("s2es-q b=100,16,2,3,success_rate,")), "{curves}");
    assert!(curves.lines().any(|l| l.starts_with("s2es-q b=200,16,3,2,packets,")), "{curves}");
    let frontier = std::fs::read_to_string(out.join("report/frontier.csv")).unwrap();
    assert_eq!(frontier.lines().count(), 1 + 4, "{frontier}");
    assert!(frontier.lines().any(|l| l.starts_with("s2es-q,b=100,16,2,3,2,")), "{frontier}");
    for f in ["frontier_16x16_a2_b3.png", "frontier_16x16_a3_b2.svg", "frontier.md"] {
        assert!(out.join("report").join(f).is_file(), "{f}");
    }
}

#[test]
fn bad_grids_are_refused_in_one_line_before_anything_runs() {
    let dir = Scratch::new("grid-bad");
    let out = dir.path("g");
    let cases: &[(&[&str], &str)] = &[
        (&["--vary", "transfer.bogus=1,2"], "transfer.bogus: unknown key"),
        (&["--vary", "transfer.h_t=0.5,1.5"], "transfer.h_t: must be in (0, 1], got 1.5"),
        (&["--vary", "run.agents=2,3"], "a grid varies keys of the sections"),
        (&["--vary", "transfer.b=100"], "transfer.b is varied twice"),
        (&["--vary", "transfer.replay_updates=1,3"], "transfer.replay_updates=3: invalid configuration"),
        (&["--set", "transfer.b=5"], "--set of a key the grid varies"),
        (&["--scenario", "2by3"], "--scenario `2by3`: expected TANKSxMINES"),
        (&["--algo", "nonsense"], "grid point nonsense"),
    ];
    for (extra, want) in cases {
        let o = grid(&out, extra);
        let (_, se) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {se}");
        assert_eq!(se.trim_end().lines().count(), 1, "{extra:?}: {se}");
        assert!(se.contains(want), "{extra:?}: {se}");
        assert!(!out.exists(), "{extra:?}: nothing is written");
    }
    let named = s2es(&["experiment", "comparison", "--vary", "transfer.b=1,2", "--out", &out.display().to_string()]);
    assert_eq!(named.status.code(), Some(2));
    assert!(text(&named).1.contains("--vary is a flag of `s2es experiment grid` only"), "{:?}", text(&named));
}

/// episodes.csv and every tank's traffic, timing columns removed.
fn records(run: &Path, agents: usize) -> Vec<(Vec<String>, Vec<Vec<String>>)> {
    let mut r = vec![csv_without_timing(&run.join("episodes.csv"))];
    r.extend((0..agents).map(|i| csv_without_timing(&run.join(format!("traffic/agent_{i}.csv")))));
    r
}

#[test]
fn the_schedule_shares_everything_until_its_episode_and_nothing_after() {
    let dir = Scratch::new("schedule");
    let run = |name: &str, sets: &[&str]| {
        let mut args = vec![
            "run",
            "--algo",
            "es-aexp-sync-all",
            "--agents",
            "3",
            "--bombs",
            "5",
            "--episodes",
            "60",
            "--seed",
            "4",
        ];
        args.extend(["--transport", "inproc", "--out"]);
        let out = dir.s(name);
        args.push(&out);
        for s in sets {
            args.extend(["--set", s]);
        }
        let o = s2es(&args);
        assert!(o.status.success(), "{:?}", text(&o));
        records(&dir.path(name), 3)
    };
    let all = run("all", &[]);
    let sched = run("sched", &["transfer.when=schedule", "transfer.until=25"]);
    let (header, rows) = &sched[0];
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (packets, steps) = (col("packets"), col("steps"));
    for (e, row) in rows.iter().enumerate() {
        let p: u64 = row[packets].parse().unwrap();
        if e < 25 {
            // Every active tank's every step (3 tanks; steps counts the world's steps).
            assert!(p > 0 && p >= row[steps].parse::<u64>().unwrap(), "episode {e}: {p} packets");
        } else {
            assert_eq!(p, 0, "episode {e} shares nothing");
        }
    }
    // Before the switch it is ES-AEXP-SYNC-ALL, row for row, in the world's and every tank's records.
    for ((h_all, r_all), (h_s, r_s)) in all.iter().zip(&sched) {
        assert_eq!(h_all, h_s);
        assert_eq!(r_all[..25], r_s[..25]);
        assert_ne!(r_all[25..], r_s[25..]);
    }
}

#[test]
fn one_replay_update_gives_the_records_of_the_replay_learners_before_it() {
    // The fixtures are episodes.csv (timing column removed) of runs made by the build before
    // `transfer.replay_updates` existed: `s2es run --transport inproc --algo A --agents 3 --bombs 5
    // --episodes 300 --seed 3`.
    let dir = Scratch::new("replay-updates");
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    for algo in ["es-exp-er", "es-aexp-er"] {
        let mut made = Vec::new();
        for (name, set) in
            [("default", None), ("one", Some("transfer.replay_updates=1")), ("two", Some("transfer.replay_updates=2"))]
        {
            let out = dir.s(&format!("{algo}-{name}"));
            let mut args =
                vec!["run", "--algo", algo, "--agents", "3", "--bombs", "5", "--episodes", "300", "--seed", "3"];
            args.extend(["--transport", "inproc", "--out", &out]);
            if let Some(s) = set {
                args.extend(["--set", s]);
            }
            let o = s2es(&args);
            assert!(o.status.success(), "{:?}", text(&o));
            made.push(csv_without_timing(&Path::new(&out).join("episodes.csv")));
        }
        let today = csv_without_timing(&fixtures.join(format!("{algo}_a3_b5_seed3_300.csv")));
        assert_eq!(made[0], today, "{algo}: the default");
        assert_eq!(made[1], today, "{algo}: replay_updates = 1");
        assert_ne!(made[2].1, today.1, "{algo}: two updates per step learn otherwise");
    }
}
