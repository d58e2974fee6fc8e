//! Compact traffic logs (`records.traffic = "csv.gz"`): the same records as plain CSV, byte for byte
//! once decoded, on both transports; `s2es run` keeps plain files, sweeps write compact ones unless
//! told otherwise; `s2es collect` finds them.

mod support;
use s2es_common::csvfile;
use std::path::Path;
use std::time::Duration;
use support::*;

const TANKS: usize = 3;

fn traffic(run: &Path, i: usize, suffix: &str) -> std::path::PathBuf {
    run.join(format!("traffic/agent_{i}.csv{suffix}"))
}

/// The world's host of `run` with none of the tanks' files, and a tank host with all their traffic logs.
fn hosts(dir: &Scratch, run: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let (world, tank) = (dir.path("world"), dir.path("tank"));
    host(run, &world, true);
    host(run, &tank, false);
    for i in 0..2 {
        std::fs::copy(traffic(run, i, ".gz"), traffic(&tank, i, ".gz")).unwrap();
    }
    (world, tank)
}

/// A host folder of `run` as `s2es run --prepare-only` leaves it, with the world's records if `world`.
fn host(run: &Path, dir: &Path, world: bool) {
    std::fs::create_dir_all(dir.join("traffic")).unwrap();
    std::fs::create_dir_all(dir.join("logs")).unwrap();
    std::fs::copy(run.join("config.toml"), dir.join("config.toml")).unwrap();
    if world {
        let episodes = csvfile::existing(&run.join("episodes.csv")).expect("the run's episodes");
        std::fs::copy(&episodes, dir.join(episodes.file_name().unwrap())).unwrap();
        std::fs::copy(run.join("summary.json"), dir.join("summary.json")).unwrap();
    }
}

#[test]
fn compact_traffic_decodes_to_the_plain_bytes_on_both_transports() {
    let dir = Scratch::new("compact");
    // eTL and S²ES-Q: advice columns and experience columns both non-zero.
    for algo in ["s2es-q", "etl"] {
        let args = ["--algo", algo, "--agents", "3", "--bombs", "5", "--episodes", "300", "--seed", "5"];
        let gz_args = [&args[..], &["--set", "records.traffic=csv.gz"]].concat();
        let limit = Duration::from_secs(120);
        let plain = run_with(&dir, &format!("{algo}-inproc"), "inproc", &args, limit);
        let runs = [
            run_with(&dir, &format!("{algo}-inproc-gz"), "inproc", &gz_args, limit),
            run_with(&dir, &format!("{algo}-processes-gz"), "processes", &gz_args, limit),
        ];
        for run in &runs {
            for i in 0..TANKS {
                assert!(!traffic(run, i, "").exists(), "{}: a plain log beside the compact one", run.display());
                let want = std::fs::read(traffic(&plain, i, "")).unwrap();
                assert_eq!(want.iter().filter(|&&b| b == b'\n').count(), 301);
                let got = csvfile::read(&traffic(run, i, ".gz")).unwrap();
                assert_eq!(got, want, "{}: agent_{i} decodes to other bytes", run.display());
                let size = std::fs::metadata(traffic(run, i, ".gz")).unwrap().len();
                assert!(size * 4 < want.len() as u64, "{}: agent_{i} is {size} B of {}", run.display(), want.len());
            }
            // The rest of the records is as ever: episodes.csv plain, the same rows.
            assert_same_records(&plain, run, 0);
            let cfg = std::fs::read_to_string(run.join("config.toml")).unwrap();
            assert!(cfg.contains("[records]\ntraffic = \"csv.gz\""), "{cfg}");
        }
        let cfg = std::fs::read_to_string(plain.join("config.toml")).unwrap();
        assert!(cfg.contains("[records]\ntraffic = \"csv\""), "s2es run keeps plain CSV by default: {cfg}");
    }
}

/// `s2es experiment grid` of one tiny run, in-process, with `extra` flags; the run's folder.
fn sweep(dir: &Scratch, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.s(name);
    let mut args = vec!["experiment", "grid", "--algo", "iql", "--scenario", "2x1", "--runs", "1", "--episodes", "5"];
    args.extend(["--transport", "inproc", "--out", &out]);
    args.extend_from_slice(extra);
    let o = s2es(&args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    dir.path(name).join("iql__16x16_a2_b1/seed_1")
}

#[test]
fn sweeps_write_compact_traffic_unless_told_otherwise() {
    let dir = Scratch::new("compact-sweep");
    let gz = sweep(&dir, "default", &[]);
    assert!(traffic(&gz, 0, ".gz").is_file() && !traffic(&gz, 0, "").exists());
    assert!(gz.join("episodes.csv.gz").is_file() && !gz.join("episodes.csv").exists(), "episodes compact too");
    let plain = sweep(&dir, "set", &["--set", "records.traffic=csv", "--set", "records.episodes=csv"]);
    assert!(traffic(&plain, 1, "").is_file() && !traffic(&plain, 1, ".gz").exists());
    assert!(plain.join("episodes.csv").is_file() && !plain.join("episodes.csv.gz").exists());
    assert_eq!(
        csvfile::read(&gz.join("episodes.csv.gz")).unwrap().len(),
        std::fs::read(plain.join("episodes.csv")).unwrap().len()
    );
    let file = dir.path("plain.toml");
    std::fs::write(&file, "[records]\ntraffic = \"csv\"\n").unwrap();
    let from_file = sweep(&dir, "config", &["--config", &file.display().to_string()]);
    assert!(traffic(&from_file, 0, "").is_file(), "a --config file's choice holds");
    assert_eq!(csvfile::read(&traffic(&gz, 0, ".gz")).unwrap(), std::fs::read(traffic(&plain, 0, "")).unwrap());
    // A sweep of plain runs resumes with the compact default: the format is no setting of the run.
    let out = dir.s("set");
    let args = ["experiment", "grid", "--algo", "iql", "--scenario", "2x1", "--runs", "1", "--episodes", "5"];
    let again = s2es(&[&args[..], &["--transport", "inproc", "--out", &out]].concat());
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert!(String::from_utf8_lossy(&again.stdout).contains("skipped 1 complete runs"));
    let bad = s2es(&[&args[..], &["--set", "records.traffic=zip", "--out", &out]].concat());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("records.traffic") && err.trim_end().lines().count() == 1, "{err}");
}

#[test]
fn collect_finds_compact_traffic_logs() {
    let dir = Scratch::new("compact-collect");
    let run = sweep(&dir, "g", &[]);
    let (world, tank) = hosts(&dir, &run);
    let o = s2es(&["collect", &world.display().to_string(), &tank.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for i in 0..2 {
        assert_eq!(std::fs::read(traffic(&world, i, ".gz")).unwrap(), std::fs::read(traffic(&run, i, ".gz")).unwrap());
    }
    std::fs::remove_file(traffic(&world, 1, ".gz")).unwrap();
    std::fs::remove_file(traffic(&tank, 1, ".gz")).unwrap();
    let o = s2es(&["collect", &world.display().to_string(), &tank.display().to_string()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no traffic log of agent_1"));
}

#[test]
fn collect_never_follows_a_link_nor_copies_names_a_run_does_not_write() {
    let dir = Scratch::new("collect-links");
    let run = sweep(&dir, "g", &[]);
    let (world, tank) = hosts(&dir, &run);
    std::fs::write(tank.join("logs/agent_0.x"), "not a name a run writes").unwrap();
    let o = s2es(&["collect", &world.display().to_string(), &tank.display().to_string()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!world.join("logs/agent_0.x").exists(), "copied a name no run writes");
    std::os::unix::fs::symlink("/etc/passwd", tank.join("logs/agent_1.log")).unwrap();
    let o = s2es(&["collect", &world.display().to_string(), &tank.display().to_string()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("agent_1.log") && err.contains("a symbolic link"), "{err}");
    assert!(!world.join("logs/agent_1.log").exists(), "followed the link");
}

/// A traffic log that disagrees with the world's episode rows (a count edited, a row deleted) is refused
/// in one line naming the episode, and nothing of it is collected.
#[test]
fn collect_refuses_traffic_that_disagrees_with_the_world() {
    let dir = Scratch::new("collect-check");
    let run = sweep(&dir, "g", &[]);
    let logs: Vec<String> =
        (0..2).map(|i| String::from_utf8(csvfile::read(&traffic(&run, i, ".gz")).unwrap()).unwrap()).collect();
    let col = logs[0].lines().next().unwrap().split(',').position(|c| c == "augmented_sent").unwrap();
    let edited = |text: &str, row: usize, keep: bool| -> String {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        if keep {
            let mut cells: Vec<String> = lines[row].split(',').map(String::from).collect();
            cells[col] = "1".into();
            lines[row] = cells.join(",");
        } else {
            lines.remove(row);
        }
        lines.join("\n") + "\n"
    };
    for (case, log1, want) in [
        ("edited", edited(&logs[1], 3, true), "episode 2: the tanks' logs send 1 times"),
        ("cut", edited(&logs[1], 5, false), "agent_1: 4 episode rows, the world's episodes 5"),
    ] {
        let (world, tank) = (dir.path(&format!("{case}-world")), dir.path(&format!("{case}-tank")));
        host(&run, &world, true);
        host(&run, &tank, false);
        std::fs::write(traffic(&tank, 0, ""), &logs[0]).unwrap();
        std::fs::write(traffic(&tank, 1, ""), log1).unwrap();
        let o = s2es(&["collect", &world.display().to_string(), &tank.display().to_string()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{case}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{case}: {err}");
        assert!(err.contains(want) && err.contains("nothing collected"), "{case}: {err}");
        assert!(!traffic(&world, 0, "").exists() && !traffic(&world, 1, "").exists(), "{case}: collected");
        // The logs as the tanks wrote them are collected.
        std::fs::write(traffic(&tank, 1, ""), &logs[1]).unwrap();
        let o = s2es(&["collect", &world.display().to_string(), &tank.display().to_string()]);
        assert!(o.status.success(), "{case}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// `s2es compact` over a folder of runs: each finished run's records become gzip at the best level,
/// decoding to the very bytes they held (plain files and the tanks' own fast streams alike), smaller,
/// and read by `s2es report` as before; a run still running is named and left alone.
#[test]
fn compact_rewrites_finished_records_smaller_and_leaves_running_ones() {
    let dir = Scratch::new("compact-after");
    let args = ["--algo", "s2es-q", "--agents", "3", "--bombs", "5", "--episodes", "2000", "--seed", "3"];
    let limit = Duration::from_secs(120);
    let plain = run_with(&dir, "runs/plain", "inproc", &args, limit);
    let gz_args = [&args[..], &["--set", "records.traffic=csv.gz", "--set", "records.episodes=csv.gz"]].concat();
    let fast = run_with(&dir, "runs/fast", "inproc", &gz_args, limit);
    let bases: Vec<String> = std::iter::once("episodes.csv".to_string())
        .chain((0..TANKS).map(|i| format!("traffic/agent_{i}.csv")))
        .collect();
    let decoded = |run: &Path| -> Vec<(Vec<u8>, u64)> {
        bases
            .iter()
            .map(|b| {
                let p = csvfile::existing(&run.join(b)).expect("a record file");
                (csvfile::read(&p).unwrap(), std::fs::metadata(&p).unwrap().len())
            })
            .collect()
    };
    let (before_plain, before_fast) = (decoded(&plain), decoded(&fast));
    let report_before = s2es(&["report", &dir.s("runs"), "--out", &dir.s("report-before"), "--bootstrap-reps", "100"]);
    assert!(report_before.status.success(), "{}", String::from_utf8_lossy(&report_before.stderr));
    // A run marked running (its process gone or not): skipped by name.
    let running = run_with(&dir, "runs/running", "inproc", &args, limit);
    let s = std::fs::read_to_string(running.join("summary.json")).unwrap();
    std::fs::write(running.join("summary.json"), s.replace("\"complete\"", "\"running\"")).unwrap();

    let o = s2es(&["compact", &dir.s("runs")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("compacted 8 files of 2 runs"), "{out}");
    assert!(err.contains("running: still running") && err.lines().count() == 1, "{err}");
    assert!(running.join("episodes.csv").is_file(), "the running run is untouched");
    for (run, before) in [(&plain, &before_plain), (&fast, &before_fast)] {
        for (b, (rows, size)) in bases.iter().zip(before) {
            let gz = run.join(format!("{b}.gz"));
            assert!(!run.join(b).exists(), "{}: the plain file went", run.join(b).display());
            assert_eq!(&csvfile::read(&gz).unwrap(), rows, "{}: the same rows", gz.display());
            let now = std::fs::metadata(&gz).unwrap().len();
            assert!(now < *size, "{}: {now} B, was {size} B", gz.display());
            assert!(!run.join(format!("{b}.gz.tmp")).exists());
        }
    }
    // The fast streams shrink by a third or more; compacting again changes nothing.
    let fast_traffic: u64 = before_fast[1..].iter().map(|(_, s)| s).sum();
    let now: u64 = (0..TANKS).map(|i| std::fs::metadata(traffic(&fast, i, ".gz")).unwrap().len()).sum();
    assert!(now * 3 < fast_traffic * 2, "traffic {fast_traffic} → {now} B");
    let again = s2es(&["compact", &dir.s("runs/plain")]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("compacted 0 files of 1 runs"));
    std::fs::remove_dir_all(&running).unwrap();
    let report_after = s2es(&["report", &dir.s("runs"), "--out", &dir.s("report-after"), "--bootstrap-reps", "100"]);
    assert!(report_after.status.success(), "{}", String::from_utf8_lossy(&report_after.stderr));
    for table in ["curves.csv", "final_success.md"] {
        let read = |d: &str| std::fs::read(dir.path(d).join(table)).unwrap_or_default();
        assert!(!read("report-before").is_empty(), "{table}");
        assert_eq!(read("report-before"), read("report-after"), "{table}: the report reads the same records");
    }
    let bad = s2es(&["compact", &dir.s("nowhere")]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("nowhere: not a folder") && err.trim_end().lines().count() == 1, "{err}");
}
