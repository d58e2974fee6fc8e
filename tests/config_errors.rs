//! Every invalid configuration: one line naming the field and the reason, exit code 2, and no run
//! folder left looking complete; and the other inputs a user names (`--out`, layout files).

mod support;
use support::*;

fn assert_rejected(args: &[&str], field: &str) {
    let dir = Scratch::new("cfg");
    let out_dir = dir.s("run");
    let mut full = vec!["run", "--out", &out_dir];
    if !args.contains(&"--transport") {
        full.extend(["--transport", "inproc"]);
    }
    if !args.contains(&"--episodes") {
        full.extend(["--episodes", "3"]);
    }
    full.extend_from_slice(args);
    let out = s2es(&full);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: stderr {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: one line, got {stderr}");
    assert!(stderr.contains(field), "{args:?}: `{stderr}` does not name {field}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!dir.path("run/summary.json").exists(), "{args:?}: a run folder was written");
}

#[test]
fn bad_values_are_named() {
    assert_rejected(&["--agents", "0"], "run.agents");
    assert_rejected(&["--size", "1"], "run.size");
    assert_rejected(&["--size", "3", "--agents", "4", "--bombs", "5"], "run.bombs");
    assert_rejected(&["--agents", "3", "--bombs", "300"], "need 304 cells, the 16x16 grid has 256");
    assert_rejected(&["--episodes", "0"], "run.episodes");
    assert_rejected(&["--set", "learner.epsilon_start=1.5"], "learner.epsilon_start");
    assert_rejected(&["--set", "learner.epsilon_floor=-0.01"], "learner.epsilon_floor");
    assert_rejected(&["--set", "transfer.a=0"], "transfer.a");
    assert_rejected(&["--set", "transfer.b=-3"], "transfer.b");
    assert_rejected(&["--set", "transfer.h_t=0"], "transfer.h_t");
    assert_rejected(&["--set", "transfer.h_t=1.5"], "transfer.h_t");
    assert_rejected(&["--algo", "q-learning-deluxe"], "run.algo");
    assert_rejected(&["--set", "learner.momentum=0.9"], "learner.momentum");
    assert_rejected(&["--set", "nosuch.key=1"], "nosuch.key");
    assert_rejected(&["--transport", "carrier-pigeon"], "transport.kind");
}

#[test]
fn bad_config_file_is_named() {
    let dir = Scratch::new("cfgfile");
    std::fs::write(dir.path("c.toml"), "[run]\nagents = 3\n[learner]\ngamma = 2.0\n").unwrap();
    assert_rejected(&["--config", &dir.s("c.toml")], "learner.gamma");
    std::fs::write(dir.path("d.toml"), "[run]\nagnets = 3\n").unwrap();
    assert_rejected(&["--config", &dir.s("d.toml")], "run.agnets");
    std::fs::write(dir.path("e.toml"), "[run\nagents = 3\n").unwrap();
    assert_rejected(&["--config", &dir.s("e.toml")], "e.toml");
    // An endless or huge file is refused after its first MiB, not read until memory runs out.
    assert_rejected(&["--config", "/dev/zero"], "/dev/zero: larger than 1 MiB");
}

fn is_root() -> bool {
    unsafe { libc::geteuid() == 0 }
}

/// An `--out` that cannot be made or locked is a usage error like an occupied one: exit 2, one line
/// naming the path, nothing started.
#[test]
fn an_out_that_cannot_be_made_is_a_usage_error() {
    let dir = Scratch::new("badout");
    std::fs::write(dir.path("file"), "").unwrap();
    let mut outs = vec![(dir.s("file/run"), "cannot create run folder")];
    if !is_root() {
        // Root writes anywhere; others meet a read-only folder.
        std::fs::create_dir(dir.path("ro")).unwrap();
        std::fs::set_permissions(dir.path("ro"), std::os::unix::fs::PermissionsExt::from_mode(0o555)).unwrap();
        outs.push((dir.s("ro"), "cannot lock run folder"));
    }
    for (out, what) in &outs {
        let o = s2es(&["run", "--transport", "inproc", "--episodes", "2", "--out", out]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{out}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(stderr.contains(what) && stderr.contains(out.as_str()), "{stderr}");
    }
}

/// A `logs/` the launcher cannot write a child's stderr file into is named with that file, not
/// reported as a binary that cannot start.
#[test]
fn an_unwritable_logs_folder_is_named() {
    let dir = Scratch::new("badlogs");
    let run = dir.path("run");
    // Root writes into a read-only folder, so the file is made impossible another way.
    std::fs::create_dir_all(run.join("logs/world.stderr")).unwrap();
    let o = s2es_within(&["run", "--episodes", "2", "--out", &dir.s("run")], std::time::Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    let named = format!("cannot write {}", canonical(&run).join("logs/world.stderr").display());
    assert!(stderr.contains(&named), "{stderr}");
    assert!(summary(&run)["error"].as_str().unwrap().contains(&named));
}

#[test]
fn an_existing_run_is_never_overwritten_by_accident() {
    let dir = Scratch::new("occupied");
    let out = dir.s("run");
    let args = ["run", "--transport", "inproc", "--algo", "iql", "--episodes", "2", "--out", &out];
    assert_eq!(s2es(&args).status.code(), Some(0));
    let before = std::fs::read(dir.path("run/episodes.csv")).unwrap();
    let again = s2es(&args);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds a run"));
    assert_eq!(std::fs::read(dir.path("run/episodes.csv")).unwrap(), before);
}

#[test]
fn a_launcher_without_its_binaries_says_which_is_missing() {
    let dir = Scratch::new("lonely");
    let lonely = dir.path("s2es");
    std::fs::copy(bin_dir().join("s2es"), &lonely).unwrap();
    let out_dir = dir.s("run");
    // A copy just written can be "busy" for exec while another test thread forks: retry briefly.
    let o = (0..50)
        .find_map(|_| {
            match std::process::Command::new(&lonely).args(["run", "--episodes", "2", "--out", &out_dir]).output() {
                Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy => {
                    std::thread::sleep(std::time::Duration::from_millis(20));
                    None
                }
                r => Some(r.unwrap()),
            }
        })
        .expect("the copied launcher starts");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("cannot find the world binary"), "{stderr}");
    assert_eq!(summary(&dir.path("run"))["status"], "failed");
}

/// A layout holds at most as many tanks as a run, and an endless file is refused unread: one line,
/// exit 2, quickly (200 000 tanks once took 94 s and 221 MB of output).
#[test]
fn a_layout_beyond_the_bounds_is_refused_in_one_line() {
    let dir = Scratch::new("biglayout");
    let tank = r#"{"x": 0, "y": 0, "heading": 0, "status": "active"}"#;
    let tanks = vec![tank; 257].join(",");
    std::fs::write(
        dir.path("many.json"),
        format!(r#"{{"size": 16, "tanks": [{tanks}], "target": [9, 9], "mines": []}}"#),
    )
    .unwrap();
    std::fs::write(dir.path("none.json"), r#"{"size": 16, "tanks": [], "target": [9, 9], "mines": []}"#).unwrap();
    for (file, what) in [
        (dir.s("many.json"), "257 tanks; a layout holds 1..=256"),
        (dir.s("none.json"), "0 tanks"),
        ("/dev/zero".to_string(), "larger than 16 MiB"),
    ] {
        let started = std::time::Instant::now();
        let o = s2es(&["show", "--layout", &file]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(stderr.contains(what) && stderr.contains(&file), "{stderr}");
        assert!(o.stdout.is_empty());
        assert!(started.elapsed().as_secs() < 10, "{file} took {:?}", started.elapsed());
    }
}
