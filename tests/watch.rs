//! `s2es watch` in a real terminal (tmux): it follows a live run until its status turns complete,
//! quits on `q` with exit code 0, and writes nothing into the run folder.

mod support;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;
use support::*;

/// Long enough that the watch draws the run while it runs, on a fast machine too (~3 s here).
const EPISODES: u32 = 120_000;

/// A tmux server of this test's own (its own socket), killed when dropped.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn new(tag: &str) -> Tmux {
        Tmux { socket: format!("s2es-{tag}-{}", std::process::id()) }
    }
    fn run(&self, args: &[&str]) -> Output {
        let o = Command::new("tmux").arg("-L").arg(&self.socket).args(args).output();
        o.expect("tmux runs (install it: apt-get install tmux; .ci/run does)")
    }
    fn screen(&self) -> String {
        String::from_utf8_lossy(&self.run(&["capture-pane", "-p", "-t", "w"]).stdout).into_owned()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.run(&["kill-server"]);
    }
}

/// The `N` of "episode N/" on the screen.
fn episodes_shown(screen: &str) -> Option<u32> {
    let at = screen.find(" episode ")? + " episode ".len();
    screen[at..].split('/').next()?.parse().ok()
}

/// Every path under `dir`, relative, sorted.
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            out.push(e.path().strip_prefix(dir).unwrap().to_path_buf());
            if e.file_type().unwrap().is_dir() {
                todo.push(e.path());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn watch_follows_a_live_run_until_complete_and_quits_on_q() {
    let dir = Scratch::new("watch");
    let run = dir.path("run");
    let mut bg =
        Background::start(&run, &["--transport", "inproc", "--episodes", &EPISODES.to_string(), "--seed", "2"]);
    assert!(wait_until(Duration::from_secs(20), || run.join("summary.json").is_file()), "the run folder is prepared");
    let tmux = Tmux::new("watch");
    let exit_file = dir.path("watch.exit");
    let cmd =
        format!("{} watch {}; echo $? > {}", bin_dir().join("s2es").display(), run.display(), exit_file.display());
    let o = tmux.run(&["new-session", "-d", "-s", "w", "-x", "160", "-y", "50", &cmd]);
    assert!(o.status.success(), "tmux new-session: {}", String::from_utf8_lossy(&o.stderr));

    let mut first = None;
    // Growth and the running status are read off one screen: a fast machine may end the run between two.
    let grew = wait_until(Duration::from_secs(120), || {
        let screen = tmux.screen();
        match (first, episodes_shown(&screen)) {
            (None, Some(n)) => {
                first = Some(n);
                false
            }
            (Some(a), Some(b)) => b > a && b < EPISODES && screen.contains("status: running"),
            _ => false,
        }
    });
    assert!(grew, "the episode count grows while the run runs: first {first:?}, now:\n{}", tmux.screen());
    assert!(bg.wait(Duration::from_secs(300)).success(), "the run completes: {}", bg.stderr_text());
    let done = wait_until(Duration::from_secs(10), || {
        let s = tmux.screen();
        s.contains("status: complete") && s.contains(&format!(" episode {EPISODES}/{EPISODES} "))
    });
    let screen = tmux.screen();
    assert!(done, "the status turns complete:\n{screen}");
    assert!(
        screen.contains(&format!("greedy paths after episode {EPISODES}")),
        "the last checkpoint is played:\n{screen}"
    );
    let before = listing(&run);

    tmux.run(&["send-keys", "-t", "w", "q"]);
    let exited =
        wait_until(Duration::from_secs(10), || std::fs::read_to_string(&exit_file).is_ok_and(|s| s.ends_with('\n')));
    assert!(exited, "q quits the view:\n{}", tmux.screen());
    assert_eq!(std::fs::read_to_string(&exit_file).unwrap().trim(), "0", "exit code 0");
    assert_eq!(listing(&run), before, "watch writes nothing into the run folder");
}

#[test]
fn watch_refuses_a_folder_that_is_not_a_run_in_one_line() {
    let dir = Scratch::new("watch-refuse");
    let o = s2es(&["watch", &dir.s("")]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("is not a run folder (no summary.json and config.toml) and holds none"), "{err}");
}
