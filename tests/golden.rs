//! Golden records: every algorithm's records from a short run, as a committed build wrote them, so that a
//! refactor or a speed-up that changes a record fails here, naming the file, row and column. The fixtures
//! (`tests/golden/<algo>/`) are `episodes.csv` and every traffic log with the timing columns removed.
//!
//! Regenerate them only for a change that alters records by design (a protocol change that alters the
//! coordination bytes), in its own commit that says why:
//! `S2ES_BLESS=1 cargo test --release --test golden`.

mod support;
use s2es_common::config::Algorithm;
use std::path::{Path, PathBuf};
use std::time::Duration;
use support::*;

const AGENTS: usize = 3;
/// 3 tanks, 5 mines, 300 episodes, seed 1: every phase of every family runs, in about a second each.
const RUN: [&str; 10] = ["--agents", "3", "--bombs", "5", "--episodes", "300", "--seed", "1", "--algo", ""];

fn golden_dir(algo: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(algo)
}

/// The record files of a run, relative to its folder.
fn record_files() -> Vec<String> {
    let mut files = vec!["episodes.csv".to_string()];
    files.extend((0..AGENTS).map(|i| format!("traffic/agent_{i}.csv")));
    files
}

fn to_csv((header, rows): &(Vec<String>, Vec<Vec<String>>)) -> String {
    let mut text = header.join(",") + "\n";
    for r in rows {
        text += &(r.join(",") + "\n");
    }
    text
}

/// The first difference between a golden table and a made one: file, row (1 = the first data row) and column.
fn first_difference(
    file: &str,
    golden: &(Vec<String>, Vec<Vec<String>>),
    made: &(Vec<String>, Vec<Vec<String>>),
) -> Option<String> {
    if golden.0 != made.0 {
        return Some(format!("{file}: header differs: golden {:?}, made {:?}", golden.0, made.0));
    }
    for (i, (g, m)) in golden.1.iter().zip(&made.1).enumerate() {
        if let Some(c) = (0..g.len().max(m.len())).find(|&c| g.get(c) != m.get(c)) {
            let (g, m) = (g.get(c).map_or("", String::as_str), m.get(c).map_or("", String::as_str));
            let column = golden.0.get(c).map_or("?", String::as_str);
            return Some(format!("{file}: row {}, column {column}: golden `{g}`, made `{m}`", i + 1));
        }
    }
    (golden.1.len() != made.1.len())
        .then(|| format!("{file}: golden has {} rows, made {}", golden.1.len(), made.1.len()))
}

/// Run `algo` on `transport` and compare (or, with S2ES_BLESS, write) its records.
fn check(algo: &str, transport: &str, dir: &Scratch) -> Vec<String> {
    // Blessing writes the one-process records; the other transports are then compared with them.
    let bless = std::env::var_os("S2ES_BLESS").is_some();
    if bless && transport != "inproc" {
        return Vec::new();
    }
    let mut args = RUN;
    args[9] = algo;
    let run = run_with(dir, &format!("{algo}-{transport}"), transport, &args, Duration::from_secs(120));
    let golden = golden_dir(algo);
    let mut differences = Vec::new();
    for f in record_files() {
        let made = csv_without_timing(&run.join(&f));
        let path = golden.join(&f);
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, to_csv(&made)).unwrap();
            continue;
        }
        assert!(path.is_file(), "{} is missing (S2ES_BLESS=1 makes it)", path.display());
        let name = format!("tests/golden/{algo}/{f} ({transport})");
        differences.extend(first_difference(&name, &csv_without_timing(&path), &made));
    }
    differences
}

#[test]
fn every_algorithm_writes_its_golden_records_in_one_process() {
    let dir = Scratch::new("golden-inproc");
    let differences: Vec<String> = Algorithm::ALL.iter().flat_map(|a| check(a.name(), "inproc", &dir)).collect();
    assert!(differences.is_empty(), "records differ from the golden ones:\n{}", differences.join("\n"));
}

#[test]
fn every_algorithm_writes_its_golden_records_on_processes() {
    let dir = Scratch::new("golden-processes");
    let differences: Vec<String> = Algorithm::ALL.iter().flat_map(|a| check(a.name(), "processes", &dir)).collect();
    assert!(differences.is_empty(), "records differ from the golden ones:\n{}", differences.join("\n"));
}

#[test]
fn a_difference_is_named_by_file_row_and_column() {
    let t = |rows: &[&[&str]]| {
        (
            vec!["episode".to_string(), "packets".to_string()],
            rows.iter().map(|r| r.iter().map(|c| c.to_string()).collect()).collect::<Vec<Vec<String>>>(),
        )
    };
    let golden = t(&[&["0", "5"], &["1", "7"]]);
    assert_eq!(first_difference("f", &golden, &golden), None);
    assert_eq!(
        first_difference("f", &golden, &t(&[&["0", "5"], &["1", "8"]])).as_deref(),
        Some("f: row 2, column packets: golden `7`, made `8`")
    );
    assert_eq!(first_difference("f", &golden, &t(&[&["0", "5"]])).as_deref(), Some("f: golden has 2 rows, made 1"));
}
