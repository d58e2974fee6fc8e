//! Shared helpers of the end-to-end tests: the real binaries, scratch folders, record comparison.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The folder holding the workspace binaries (`s2es`, `world`, `agent`) of this test build.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>/deps/..").to_path_buf();
    for b in ["s2es", "world", "agent"] {
        assert!(
            dir.join(b).exists(),
            "{} is missing: build the binaries first (cargo build --release --workspace --bins)",
            dir.join(b).display()
        );
    }
    dir
}

pub fn s2es(args: &[&str]) -> Output {
    Command::new(bin_dir().join("s2es")).args(args).output().expect("s2es runs")
}

/// A fresh scratch folder under the system temp dir, removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Scratch {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
        let p = std::env::temp_dir().join(format!("s2es-test-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }
    pub fn path(&self, rel: &str) -> PathBuf {
        self.0.join(rel)
    }
    pub fn s(&self, rel: &str) -> String {
        self.path(rel).display().to_string()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A CSV file as header + rows, with timing columns (`*_ms`, `*_s`) removed.
pub fn csv_without_timing(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("a header").split(',').map(String::from).collect();
    let keep: Vec<usize> =
        (0..header.len()).filter(|&i| !(header[i].ends_with("_ms") || header[i].ends_with("_s"))).collect();
    let pick = |cells: Vec<&str>| keep.iter().map(|&i| cells[i].to_string()).collect::<Vec<_>>();
    let rows = lines.map(|l| pick(l.split(',').collect())).collect();
    (pick(header.iter().map(String::as_str).collect()), rows)
}

/// Column `name` of a CSV read by `csv_without_timing`, parsed as f64.
pub fn column(csv: &(Vec<String>, Vec<Vec<String>>), name: &str) -> Vec<f64> {
    let i = csv.0.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    csv.1.iter().map(|r| r[i].parse().unwrap()).collect()
}

/// Assert two run folders hold the same records (episodes and every traffic log), timing aside.
pub fn assert_same_records(a: &Path, b: &Path, agents: usize) {
    let mut files = vec!["episodes.csv".to_string()];
    files.extend((0..agents).map(|i| format!("traffic/agent_{i}.csv")));
    for f in files {
        let (ra, rb) = (csv_without_timing(&a.join(&f)), csv_without_timing(&b.join(&f)));
        assert_eq!(ra.0, rb.0, "{f}: headers differ");
        assert_eq!(ra.1.len(), rb.1.len(), "{f}: row counts differ");
        for (i, (x, y)) in ra.1.iter().zip(&rb.1).enumerate() {
            assert_eq!(x, y, "{f}: row {i} differs");
        }
    }
}

pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}
