//! `s2es watch DIR` and `s2es run … --watch`: the terminal view of `s2es_watch` on a run folder or a
//! folder of runs, or on the run this command starts.

use crate::exit::{EXIT_INTERRUPTED, failed, usage};
use clap::Args;
use s2es_watch::Target;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct WatchArgs {
    /// A run folder, or a folder holding run folders at any depth (a sweep).
    pub dir: PathBuf,
}

pub fn main(args: WatchArgs) -> i32 {
    let target = match Target::open(&args.dir) {
        Ok(t) => t,
        Err(e) => return usage(e),
    };
    if !std::io::stdout().is_terminal() {
        return usage("s2es watch draws on a terminal, and stdout is not one");
    }
    match s2es_watch::show(target) {
        Ok(()) => 0,
        Err(e) => failed(e),
    }
}

/// `s2es run … --watch`: the same `s2es run` as a child (without `--watch`), watched in this terminal
/// once its folder is prepared; its exit code is ours. `q` leaves the view, not the run.
pub fn run_and_watch(out: &Path) -> i32 {
    if !std::io::stdout().is_terminal() {
        return usage("--watch draws on a terminal, and stdout is not one");
    }
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--watch").collect();
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return failed(format!("cannot find the s2es binary: {e}")),
    };
    let spawned = std::process::Command::new(exe)
        .args(&args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn();
    let child = match spawned {
        Ok(c) => c,
        Err(e) => return failed(format!("cannot start s2es run: {e}")),
    };
    let followed = s2es_watch::follow(child, out);
    let shown = match followed.view {
        Ok(()) => 0,
        Err(e) => failed(e),
    };
    match followed.status {
        Ok(st) if shown != 0 => st.code().unwrap_or(shown),
        Ok(st) => st.code().unwrap_or(EXIT_INTERRUPTED),
        Err(e) => failed(format!("s2es run: {e}")),
    }
}
