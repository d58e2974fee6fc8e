//! Every invalid configuration: one line naming the field and the reason, exit code 2, and no run
//! folder left looking complete.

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
