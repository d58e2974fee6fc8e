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
    // Plain or compressed, as the run wrote it (`records.*`): `….csv` names both.
    let file = s2es_common::csvfile::resolve(path);
    let bytes = s2es_common::csvfile::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let text = String::from_utf8(bytes).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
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

// ---------------------------------------------------------------------------------------------------
// Real processes: deadlines, the processes of a run, and what a run leaves in shared memory.

use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// `s2es` with `args`, killed (with every process of the run in `--out`) and failed when it has not
/// finished within `limit`.
pub fn s2es_within(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(bin_dir().join("s2es"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("s2es starts");
    let (out, err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let read = |mut r: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = r.read_to_end(&mut buf);
            buf
        })
    };
    let (out, err) = (read(Box::new(out)), read(Box::new(err)));
    let status = wait_within(&mut child, limit);
    let run = args.iter().position(|a| *a == "--out").map(|i| PathBuf::from(args[i + 1]));
    let Some(status) = status else {
        if let Some(run) = &run {
            kill_and_clean(run);
        }
        panic!("s2es {args:?} did not finish within {limit:?}");
    };
    Output { status, stdout: out.join().unwrap(), stderr: err.join().unwrap() }
}

/// Wait for `child` at most `limit`; on timeout it is killed and reaped, and the result is None.
pub fn wait_within(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let end = Instant::now() + limit;
    loop {
        if let Some(st) = child.try_wait().expect("try_wait") {
            return Some(st);
        }
        if Instant::now() >= end {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Poll `cond` every 10 ms until it holds (true) or `limit` passes (false).
pub fn wait_until(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    loop {
        if cond() {
            return true;
        }
        if Instant::now() >= end {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The canonical form of a run folder (as the launcher passes it to its processes).
pub fn canonical(run: &Path) -> PathBuf {
    std::fs::canonicalize(run).unwrap_or_else(|_| run.to_path_buf())
}

/// The iceoryx2 namespace of a run folder, as the launcher, world and agents derive it.
pub fn namespace(run: &Path) -> String {
    s2es_common::names::namespace_for(&canonical(run))
}

/// What the namespace of `run` holds: `/dev/shm/<ns>*` files and its iceoryx2 root dir.
pub fn shm_leftovers(run: &Path) -> Vec<PathBuf> {
    let ns = namespace(run);
    let mut left: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .filter(|e| e.file_name().as_encoded_bytes().starts_with(ns.as_bytes()))
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default();
    let root = s2es_iox::IoxConfig::new(ns.as_str(), 1).root_dir();
    if root.exists() {
        left.push(root);
    }
    left
}

pub fn assert_no_shm_left(run: &Path) {
    let left = shm_leftovers(run);
    assert!(left.is_empty(), "{} left {} files of namespace {}: {left:?}", run.display(), left.len(), namespace(run));
}

/// One live process of a run: pid and argv.
#[derive(Debug, Clone)]
pub struct RunProc {
    pub pid: i32,
    pub argv: Vec<String>,
}

impl RunProc {
    /// `world`, `agent` or `s2es`.
    pub fn program(&self) -> String {
        Path::new(&self.argv[0]).file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()
    }
    /// The value after `flag`, if any.
    pub fn arg(&self, flag: &str) -> Option<&str> {
        self.argv.iter().position(|a| a == flag).and_then(|i| self.argv.get(i + 1)).map(String::as_str)
    }
}

/// Every live process of the run in `run` (scanning /proc): its world and agents (`--run <run>`) and
/// its launcher (`s2es ... --out <run>`). Zombies have no command line and are not listed.
pub fn run_processes(run: &Path) -> Vec<RunProc> {
    let want = canonical(run);
    let mut found = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else { return found };
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<i32>().ok()) else { continue };
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else { continue };
        let argv: Vec<String> =
            raw.split(|b| *b == 0).filter(|s| !s.is_empty()).map(|s| String::from_utf8_lossy(s).into_owned()).collect();
        if argv.is_empty() {
            continue;
        }
        let p = RunProc { pid, argv };
        let dir_flag = match p.program().as_str() {
            "world" | "agent" => "--run",
            "s2es" => "--out",
            _ => continue,
        };
        if p.arg(dir_flag).is_some_and(|d| canonical(Path::new(d)) == want) {
            found.push(p);
        }
    }
    found
}

/// The pid of the run's world, or of its agent `id`, once it is running.
pub fn run_pid(run: &Path, program: &str, id: Option<usize>) -> Option<i32> {
    let id = id.map(|i| i.to_string());
    run_processes(run).into_iter().find(|p| p.program() == program && p.arg("--id") == id.as_deref()).map(|p| p.pid)
}

pub fn sigkill(pid: i32) {
    unsafe { libc::kill(pid, libc::SIGKILL) };
}

/// SIGKILL every process of the run (launcher first, so it cannot clean up behind the test's back).
pub fn kill_run(run: &Path) {
    let mut procs = run_processes(run);
    procs.sort_by_key(|p| p.program() != "s2es");
    for p in procs {
        sigkill(p.pid);
    }
}

/// Kill every process of the run, wait (bounded) until they are gone, and clear its namespace: the
/// last resort of a test that failed, so it leaves nothing behind.
pub fn kill_and_clean(run: &Path) {
    kill_run(run);
    wait_until(Duration::from_secs(5), || run_processes(run).is_empty());
    s2es_iox::cleanup_namespace(&namespace(run));
}

/// The complete (newline-terminated) lines of a file, and what follows the last newline.
pub fn complete_lines(path: &Path) -> (Vec<String>, String) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (body, rest) = match text.rfind('\n') {
        Some(i) => (&text[..=i], text[i + 1..].to_string()),
        None => ("", text.clone()),
    };
    (body.lines().map(String::from).collect(), rest)
}

/// A launcher running in the background, its output in files beside the run folder. Dropping it
/// kills whatever of the run is still alive and clears the run's namespace, so a failing test
/// leaves nothing running.
pub struct Background {
    pub child: Child,
    pub run: PathBuf,
    pub stdout: PathBuf,
    pub stderr: PathBuf,
}

impl Background {
    pub fn start(run: &Path, args: &[&str]) -> Background {
        let name = run.file_name().unwrap().to_string_lossy().into_owned();
        let stdout = run.with_file_name(format!("{name}.stdout"));
        let stderr = run.with_file_name(format!("{name}.stderr"));
        let out_dir = run.display().to_string();
        let mut full = vec!["run", "--out", out_dir.as_str()];
        full.extend_from_slice(args);
        let child = Command::new(bin_dir().join("s2es"))
            .args(&full)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).unwrap())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .expect("s2es starts");
        Background { child, run: run.to_path_buf(), stdout, stderr }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Wait until episodes.csv holds at least `rows` complete rows (false if the launcher ended first
    /// or `limit` passed).
    pub fn wait_rows(&mut self, rows: usize, limit: Duration) -> bool {
        let path = self.run.join("episodes.csv");
        let child = &mut self.child;
        wait_until(limit, || {
            child.try_wait().ok().flatten().is_some() || (path.exists() && complete_lines(&path).0.len() > rows)
        }) && self.child.try_wait().ok().flatten().is_none()
    }

    /// The launcher's exit within `limit`, or a failed test (after killing the run).
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        match wait_within(&mut self.child, limit) {
            Some(st) => st,
            None => {
                kill_and_clean(&self.run);
                panic!("the launcher of {} did not exit within {limit:?}", self.run.display());
            }
        }
    }

    pub fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        kill_and_clean(&self.run);
    }
}

/// Run `s2es run --transport <transport> --out <dir>/<name> <args>` within `limit`; it must succeed.
pub fn run_with(dir: &Scratch, name: &str, transport: &str, args: &[&str], limit: Duration) -> PathBuf {
    let out = dir.s(name);
    let mut full = vec!["run", "--transport", transport, "--out", &out];
    full.extend_from_slice(args);
    let o = s2es_within(&full, limit);
    assert!(o.status.success(), "s2es {full:?}: {}", String::from_utf8_lossy(&o.stderr));
    dir.path(name)
}
