//! The launcher's half of issue 9, with the real binaries: a `--force` onto a live run, two runs racing
//! for one folder, a killed launcher, a full disk, a stopped tank under `stall_ms`, and another user on
//! the same machine. Each ends in one line and a summary that says why; no live run loses a byte.

mod support;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// A short run of two tank processes.
const SHORT: &[&str] = &["--transport", "processes", "--algo", "s2es-q", "--agents", "2", "--bombs", "3"];
/// Bound on a run's start until its first rows are on disk (flushed every 0.5 s).
const START_LIMIT: Duration = Duration::from_secs(20);
/// Bound on a launcher's exit after a fault.
const EXIT_LIMIT: Duration = Duration::from_secs(20);
/// Bound on one short complete run.
const RUN_LIMIT: Duration = Duration::from_secs(90);

fn args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut a: Vec<&str> = SHORT.to_vec();
    a.extend_from_slice(extra);
    a
}

fn is_root() -> bool {
    unsafe { libc::geteuid() == 0 }
}

/// stderr of an `s2es` run: exactly one line, no panic.
fn one_line(stderr: &[u8]) -> String {
    let text = String::from_utf8_lossy(stderr);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "one line on stderr, got {text:?}");
    assert!(!text.contains("panicked"), "{text}");
    lines[0].to_string()
}

fn rows(run: &Path, file: &str) -> usize {
    let p = run.join(file);
    if p.exists() { complete_lines(&p).0.len().saturating_sub(1) } else { 0 }
}

#[test]
fn force_onto_a_live_run_is_refused_and_the_live_run_completes_intact() {
    let dir = Scratch::new("force-live");
    let run = dir.path("run");
    let mut live = Background::start(&run, &args(&["--episodes", "20000", "--seed", "1"]));
    assert!(live.wait_rows(5, START_LIMIT), "no episodes: {}", live.stderr_text());
    let out = run.display().to_string();
    let forced = s2es_within(&["run", "--out", &out, "--force", "--seed", "2", "--episodes", "5"], EXIT_LIMIT);
    assert_eq!(forced.status.code(), Some(2), "refused as a usage error");
    let line = one_line(&forced.stderr);
    assert!(line.contains("in use by a live run"), "{line}");
    let st = live.wait(RUN_LIMIT);
    assert!(st.success(), "the live run failed: {}", live.stderr_text());
    assert_eq!(summary(&run)["status"], "complete");
    assert_eq!(rows(&run, "episodes.csv"), 20000, "every episode of the live run is kept");
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("seed = 1"), "config.toml is the live run's own");
    assert_no_shm_left(&run);
}

#[test]
fn two_runs_racing_for_one_new_folder_start_exactly_one() {
    let dir = Scratch::new("race");
    let bin = bin_dir().join("s2es");
    for attempt in 0..6 {
        let run = dir.path(&format!("run{attempt}"));
        let out = run.display().to_string();
        let full = [&["run", "--out", out.as_str(), "--episodes", "30"][..], SHORT].concat();
        let spawn =
            || Command::new(&bin).args(&full).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn();
        let (a, b) = (spawn().unwrap(), spawn().unwrap());
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        let ok: Vec<bool> = [&a, &b].iter().map(|o| o.status.success()).collect();
        assert_eq!(ok.iter().filter(|&&s| s).count(), 1, "attempt {attempt}: exactly one run starts: {a:?} {b:?}");
        let loser = if ok[0] { &b } else { &a };
        assert_eq!(loser.status.code(), Some(2), "attempt {attempt}: {loser:?}");
        let line = one_line(&loser.stderr);
        assert!(line.contains("in use by a live run") || line.contains("already holds a run"), "{line}");
        assert_eq!(summary(&run)["status"], "complete", "attempt {attempt}");
        assert_eq!(rows(&run, "episodes.csv"), 30);
        assert_no_shm_left(&run);
    }
}

#[test]
fn a_killed_launcher_takes_its_processes_down_and_leaves_a_failed_summary() {
    let dir = Scratch::new("kill-launcher");
    let run = dir.path("run");
    let mut bg = Background::start(&run, &args(&["--episodes", "10000000", "--set", "transport.timeout_ms=1000"]));
    assert!(bg.wait_rows(20, START_LIMIT), "no episodes: {}", bg.stderr_text());
    let launcher = bg.pid();
    sigkill(launcher);
    let _ = bg.child.wait();
    let gone = wait_until(EXIT_LIMIT, || run_processes(&run).is_empty());
    assert!(gone, "processes outlived their launcher: {:?}", run_processes(&run));
    let s = summary(&run);
    assert_eq!(s["status"], "failed");
    let error = s["error"].as_str().unwrap_or_default();
    assert!(error.contains(&format!("the launcher (pid {launcher}) is gone")), "{error}");
    let f = &s["failure"];
    assert_eq!(
        (f["who"].as_str(), f["what"]["kind"].as_str(), f["seen_by"].as_str()),
        (Some("launcher"), Some("dead"), Some("world")),
        "{s}"
    );
    assert!(wait_until(Duration::from_secs(5), || shm_leftovers(&run).is_empty()), "{:?}", shm_leftovers(&run));
    // The folder is free again: a --force run takes it.
    let out = run.display().to_string();
    let again =
        s2es_within(&[&["run", "--out", out.as_str(), "--force", "--episodes", "3"][..], SHORT].concat(), RUN_LIMIT);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
}

/// A tmpfs of `size` mounted at `dir` for the test's life (root only).
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    fn mount(dir: &Path, size: &str) -> Option<SmallDisk> {
        std::fs::create_dir_all(dir).ok()?;
        let st = Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(dir).status();
        st.ok().filter(|s| s.success()).map(|_| SmallDisk(dir.to_path_buf()))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_ends_in_one_line_a_failed_summary_and_no_tmp_file() {
    let dir = Scratch::new("full-disk");
    for transport in ["processes", "inproc"] {
        let mnt = dir.path(transport);
        let Some(_disk) = SmallDisk::mount(&mnt, "64k") else {
            eprintln!("note: skipped, cannot mount a tmpfs (needs root)");
            return;
        };
        let run = mnt.join("run");
        let out = run.display().to_string();
        let o = s2es_within(
            &["run", "--out", &out, "--transport", transport, "--agents", "2", "--episodes", "1000000"],
            RUN_LIMIT,
        );
        assert_eq!(o.status.code(), Some(1), "{transport}: {o:?}");
        let line = one_line(&o.stderr);
        assert!(line.contains("No space left on device"), "{transport}: {line}");
        assert!(line.contains(&out), "{transport}: the line names the file: {line}");
        if let Ok(s) = std::fs::read_to_string(run.join("summary.json")) {
            let s: serde_json::Value = serde_json::from_str(&s).expect("summary.json is JSON");
            assert_eq!(s["status"], "failed", "{transport}");
            assert!(s["error"].as_str().unwrap_or_default().contains("No space left"), "{transport}: {s}");
        }
        assert!(!run.join(".summary.json.tmp").exists(), "{transport}: a .tmp file is left");
        assert_no_shm_left(&run);
    }
}

#[test]
fn a_stopped_tank_fails_the_run_after_stall_ms_and_keeps_its_rows() {
    let dir = Scratch::new("stall");
    let run = dir.path("run");
    // The timeout is far above stall_ms: a run that fails soon failed on stall_ms.
    let extra = ["--episodes", "10000000", "--set", "transport.stall_ms=1500", "--set", "transport.timeout_ms=60000"];
    let mut bg = Background::start(&run, &args(&extra));
    assert!(bg.wait_rows(20, START_LIMIT), "no episodes: {}", bg.stderr_text());
    let agent = run_pid(&run, "agent", Some(1)).expect("agent_1 runs");
    unsafe { libc::kill(agent, libc::SIGSTOP) };
    let stopped = Instant::now();
    // Let the stopped tank's last flushed rows be what the world saw, then count them.
    std::thread::sleep(Duration::from_millis(600));
    let rows_at_stop = rows(&run, "traffic/agent_1.csv");
    let st = bg.wait(Duration::from_secs(30));
    let took = stopped.elapsed();
    assert_eq!(st.code(), Some(1));
    let err = bg.stderr_text();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("agent_1 did not answer within"), "{err}");
    assert!(took < Duration::from_secs(30), "failed on stall_ms, not the 60 s timeout ({took:?})");
    let s = summary(&run);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap_or_default().contains("agent_1"), "{s}");
    let f = &s["failure"];
    assert_eq!((f["who"].as_str(), f["what"]["kind"].as_str()), (Some("agent_1"), Some("stalled")), "{s}");
    assert!(f["what"]["waited_ms"].as_u64().is_some_and(|ms| (1500..60000).contains(&ms)), "stalled for stall_ms: {s}");
    // The tank was told to stop (SIGTERM, SIGCONT) and flushed: no row it wrote is lost.
    let kept = rows(&run, "traffic/agent_1.csv");
    assert!(kept >= rows_at_stop && kept > 0, "agent_1 kept {kept} rows, {rows_at_stop} were on disk at its stop");
    assert!(kept + 1 >= rows(&run, "episodes.csv"), "agent_1's rows reach the world's last episode");
    assert_no_shm_left(&run);
}

/// `program args` as uid/gid 65534 (nobody), in `cwd`.
fn as_nobody(program: &Path, args: &[&str], cwd: &Path) -> std::process::Output {
    let mut cmd = Command::new(program);
    cmd.args(args).current_dir(cwd).env_remove("S2ES_RUN_LOCK_FD");
    unsafe {
        cmd.pre_exec(|| {
            if libc::setgroups(0, std::ptr::null()) != 0 || libc::setgid(65534) != 0 || libc::setuid(65534) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.output().expect("runs as nobody")
}

#[test]
fn another_user_can_neither_open_a_root_run_nor_be_blocked_from_its_own() {
    if !is_root() {
        eprintln!("note: skipped, needs root to drop to uid 65534");
        return;
    }
    let dir = Scratch::new("other-user");
    let run = dir.path("root-run");
    let mut bg = Background::start(&run, &args(&["--episodes", "10000000"]));
    assert!(bg.wait_rows(5, START_LIMIT), "no episodes: {}", bg.stderr_text());
    let data: Vec<String> = shm_leftovers(&run).iter().map(|p| p.display().to_string()).collect();
    assert!(!data.is_empty(), "the live run has shared memory");
    let mut probe =
        String::from("for f in \"$@\"; do if head -c1 \"$f\" >/dev/null 2>&1; then echo \"OPENED $f\"; fi; done");
    probe.push_str("; ls /tmp/s2es-0 >/dev/null 2>&1 && echo LISTED; true");
    let mut sh_args = vec!["-c", probe.as_str(), "sh"];
    sh_args.extend(data.iter().map(String::as_str));
    let o = as_nobody(Path::new("/bin/sh"), &sh_args, Path::new("/"));
    let seen = String::from_utf8_lossy(&o.stdout);
    assert!(seen.trim().is_empty(), "uid 65534 reached the root run: {seen}");
    // Its own run, in a folder anyone can write (sticky, as /tmp: a non-sticky one is refused as --out's
    // parent), is not blocked by root's files.
    let open = dir.path("open");
    std::fs::create_dir_all(&open).unwrap();
    std::fs::set_permissions(&open, std::os::unix::fs::PermissionsExt::from_mode(0o1777)).unwrap();
    let own = open.join("run").display().to_string();
    // The build's own folder may sit where uid 65534 cannot reach (a clone in a 0700 temporary folder).
    let bin = dir.path("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for b in ["s2es", "world", "agent"] {
        let (from, to) = (bin_dir().join(b), bin.join(b));
        std::fs::hard_link(&from, &to).or_else(|_| std::fs::copy(&from, &to).map(|_| ())).unwrap();
    }
    let o =
        as_nobody(&bin.join("s2es"), &[&["run", "--out", own.as_str(), "--episodes", "20"][..], SHORT].concat(), &open);
    assert!(o.status.success(), "nobody's own run failed: {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(&open.join("run"))["status"], "complete");
    // Nothing either run made is writable by others (other tests' runs are not this test's to judge).
    let mine = [namespace(&run), namespace(&open.join("run"))];
    let find = Command::new("find")
        .args(["/tmp/s2es-0", "/tmp/s2es-65534", "/dev/shm", "-perm", "-o+w", "-not", "-type", "l"])
        .output()
        .unwrap();
    let loose: Vec<String> = String::from_utf8_lossy(&find.stdout)
        .lines()
        .filter(|l| mine.iter().any(|ns| l.contains(ns)))
        .map(String::from)
        .collect();
    assert!(loose.is_empty(), "world-writable: {loose:?}");
    let _ = bg.child.kill();
}

#[test]
fn a_world_started_by_hand_on_a_live_runs_folder_is_refused_untouched() {
    let dir = Scratch::new("hand-world");
    let run = dir.path("run");
    let mut live = Background::start(&run, &args(&["--episodes", "20000"]));
    assert!(live.wait_rows(5, START_LIMIT), "no episodes: {}", live.stderr_text());
    let world_log = std::fs::read(run.join("logs/world.log")).unwrap();
    let o = Command::new(bin_dir().join("world")).arg("--run").arg(&run).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let line = one_line(&o.stderr);
    assert!(line.starts_with("world: error: ") && line.contains("in use by a live run"), "{line}");
    assert!(std::fs::read(run.join("logs/world.log")).unwrap().starts_with(&world_log), "the live world's log is kept");
    assert!(live.wait(RUN_LIMIT).success(), "{}", live.stderr_text());
    assert_eq!(rows(&run, "episodes.csv"), 20000);
}
