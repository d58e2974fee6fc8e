//! The multi-process runner: spawn one world and N agent processes (iceoryx2 or Zenoh), show progress,
//! reap them, and turn any crash into one line naming the process, with no shared memory left.

use crate::child::{self, SpawnError};
use crate::progress::Progress;
use crate::rundir::{RunDir, RunFailure};
use s2es_common::Config;
use s2es_common::failure::{Failure, LAUNCHER, What};
use s2es_common::files;
use s2es_common::names::{WORLD, agent_name, namespace_for};
use s2es_common::records::{RunStatus, RunTotals, Summary};
use s2es_common::runlock;
use s2es_common::signals;
use s2es_common::tail::EpisodeTail;
use std::os::fd::RawFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// How a multi-process run failed, as the one line the user sees.
#[derive(Debug, thiserror::Error)]
pub enum ProcessRunError {
    #[error("cannot find the {name} binary at {path} (build the workspace: cargo build --release --workspace)")]
    MissingBinary { name: &'static str, path: String },
    #[error("run folder {0} is in use by live processes of another run")]
    InUse(String),
    #[error(transparent)]
    Spawn(#[from] SpawnError),
}

/// The `world` and `agent` binaries, expected beside the running launcher.
pub fn binaries() -> Result<(PathBuf, PathBuf), ProcessRunError> {
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().unwrap_or(Path::new("."));
    let find = |name: &'static str| {
        let path = dir.join(name);
        if path.is_file() {
            Ok(path)
        } else {
            Err(ProcessRunError::MissingBinary { name, path: path.display().to_string() })
        }
    };
    Ok((find("world")?, find("agent")?))
}

struct Proc {
    who: String,
    child: Child,
    exit: Option<ExitStatus>,
    stderr: PathBuf,
}

/// How long a tank asked to stop (SIGTERM) has to flush and leave before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(2);
/// Once the world has exited, the tanks notice within ~0.1 s; this bounds a tank that does not.
const FOLLOW_WORLD: Duration = Duration::from_secs(2);

impl Proc {
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.exit.is_none() {
            self.exit = self.child.try_wait().ok().flatten();
        }
        self.exit
    }
    fn signal(&mut self, sig: libc::c_int) {
        if self.poll().is_none() {
            child::signal(&mut self.child, sig);
        }
    }
    fn kill(&mut self) {
        if self.poll().is_none() {
            let _ = self.child.kill();
            self.exit = self.child.wait().ok();
        }
    }
    /// How it ended, if not well, as the launcher saw it; with `detail`, its last stderr line too (its
    /// own error or panic), and whether there was one.
    fn describe(&self, detail: bool) -> Option<(Failure, bool)> {
        let st = self.exit?;
        if st.success() {
            return None;
        }
        let (what, text) = match (st.code(), st.signal()) {
            (_, Some(signal)) => (What::Killed { signal }, format!("{} was killed by signal {signal}", self.who)),
            (Some(code), _) => (What::Exited { code }, format!("{} exited with code {code}", self.who)),
            _ => (What::Other, format!("{} ended abnormally", self.who)),
        };
        let prefix = format!("{}: ", self.who);
        let said = child::last_line(&self.stderr).filter(|_| detail);
        let message = match &said {
            Some(line) => {
                let line = line.strip_prefix(&prefix).unwrap_or(line);
                format!("{text}: {}", line.strip_prefix("error: ").unwrap_or(line))
            }
            None => text,
        };
        Some((Failure::new(&self.who, what, message, LAUNCHER), said.is_some()))
    }
}

/// More tanks than this that ended the same way share one line.
const GROUPED: usize = 5;

/// The failures' lines, in order, the tanks that ended with the same words on one line (where the first
/// of them was) when there are more than [`GROUPED`] of them: 128 tanks that lost their world are one
/// sentence, not 128.
fn condensed(causes: impl IntoIterator<Item = Failure>) -> Vec<String> {
    let causes: Vec<Failure> = causes.into_iter().collect();
    // What a tank's line says after its name (the world's is never grouped).
    fn what(c: &Failure) -> Option<&str> {
        (c.who != WORLD).then(|| c.message.strip_prefix(c.who.as_str())).flatten()
    }
    let mut out = Vec::new();
    let mut done = vec![false; causes.len()];
    for (i, c) in causes.iter().enumerate() {
        if done[i] {
            continue;
        }
        let same: Vec<usize> = match what(c) {
            Some(w) => (i..causes.len()).filter(|&k| what(&causes[k]) == Some(w)).collect(),
            None => vec![i],
        };
        match (what(c), same.as_slice()) {
            (Some(w), [first, second, .., last]) if same.len() > GROUPED => {
                let name = |k: &usize| causes[*k].who.as_str();
                out.push(format!("{}, {}, … {} ({} tanks){w}", name(first), name(second), name(last), same.len()));
                same.iter().for_each(|&k| done[k] = true);
            }
            _ => out.push(c.message.clone()),
        }
    }
    out
}

/// Stop every process still alive: SIGTERM (with SIGCONT, so a stopped one can act on it), a grace
/// period to flush its records and leave, then SIGKILL.
fn stop_all(procs: &mut [Proc]) {
    for p in procs.iter_mut() {
        p.signal(libc::SIGTERM);
        p.signal(libc::SIGCONT);
    }
    let end = Instant::now() + STOP_GRACE;
    while Instant::now() < end && procs.iter_mut().any(|p| p.poll().is_none()) {
        std::thread::sleep(Duration::from_millis(20));
    }
    procs.iter_mut().for_each(Proc::kill);
}

fn spawn(bin: &Path, who: &str, args: &[String], dir: &Path, lock_fd: RawFd) -> Result<Proc, ProcessRunError> {
    let stderr = dir.join(files::LOGS_DIR).join(format!("{who}.stderr"));
    let launcher = std::process::id() as libc::pid_t;
    let mut cmd = Command::new(bin);
    cmd.args(args)
        .env(runlock::INHERITED_FD_ENV, lock_fd.to_string())
        .env(signals::LAUNCHER_PID_ENV, launcher.to_string());
    // SAFETY: the closure calls only async-signal-safe functions (fcntl, prctl, getppid).
    unsafe {
        cmd.pre_exec(move || {
            // The child keeps the run folder's lock (the same open file) for as long as it lives.
            if libc::fcntl(lock_fd, libc::F_SETFD, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            signals::die_with_parent(launcher)
        });
    }
    let child = child::spawn_logged(&mut cmd, who, &stderr)?;
    Ok(Proc { who: who.to_string(), child, exit: None, stderr })
}

/// Run to the end; the summary in the folder says how it ended in every case.
pub fn run(cfg: &Config, dir: &RunDir, show_progress: bool) -> Result<Summary, RunFailure> {
    let started = Instant::now();
    let mut launched = launch(cfg, dir).map_err(|e| {
        // A run that could not start says so in its summary too.
        let what = match e {
            ProcessRunError::MissingBinary { .. } | ProcessRunError::InUse(_) => What::Config,
            ProcessRunError::Spawn(_) => What::Other,
        };
        let failure = Failure::new(LAUNCHER, what, &e, LAUNCHER);
        let _ = Summary::new(cfg, RunStatus::Failed, Some(failure), &RunTotals::default(), 0.0).write(dir.path());
        RunFailure::Failed(e.to_string())
    })?;
    let (outcome, seen) = supervise(cfg, &launched.run_dir, &mut launched.procs, show_progress);
    stop_all(&mut launched.procs);
    s2es_link::clean_namespace(&launched.namespace);
    finish(cfg, &launched.run_dir, &launched.procs, outcome, &seen, started.elapsed().as_secs_f64())
}

/// Remove the stale shared memory of a crashed earlier run of this folder, before any process of a
/// new one starts; it reports the nodes still alive (a live run of the folder).
pub fn clean_stale(run_dir: &Path) -> usize {
    s2es_link::clean_stale(run_dir)
}

/// A run's processes, spawned.
struct Launched {
    run_dir: PathBuf,
    namespace: String,
    procs: Vec<Proc>,
}

/// Spawn the world and every tank; an error is a run that never started (nothing left running).
fn launch(cfg: &Config, dir: &RunDir) -> Result<Launched, ProcessRunError> {
    let (world_bin, agent_bin) = binaries()?;
    let run_dir = std::fs::canonicalize(dir.path()).unwrap_or_else(|_| dir.path().to_path_buf());
    let namespace = namespace_for(&run_dir);
    if clean_stale(&run_dir) > 0 {
        return Err(ProcessRunError::InUse(run_dir.display().to_string()));
    }
    signals::catch_termination();
    let run_arg = run_dir.display().to_string();
    let mut procs = Vec::with_capacity(cfg.run.agents as usize + 1);
    let spawned = (|| -> Result<(), ProcessRunError> {
        let lock = dir.lock_fd();
        procs.push(spawn(&world_bin, "world", &["--run".into(), run_arg.clone()], &run_dir, lock)?);
        for i in 0..cfg.run.agents as usize {
            let args = ["--run".into(), run_arg.clone(), "--id".into(), i.to_string()];
            procs.push(spawn(&agent_bin, &agent_name(i), &args, &run_dir, lock)?);
        }
        Ok(())
    })();
    if let Err(e) = spawned {
        procs.iter_mut().for_each(Proc::kill);
        s2es_link::clean_namespace(&namespace);
        return Err(e);
    }
    Ok(Launched { run_dir, namespace, procs })
}

/// What ended the supervision.
enum Ended {
    Normally,
    Interrupted,
}

/// Watch the processes until the world and every agent have exited, or a bound runs out. Also
/// returns the totals of the rows seen in `episodes.csv`, for a world that dies without a summary.
fn supervise(cfg: &Config, run_dir: &Path, procs: &mut [Proc], show_progress: bool) -> (Ended, RunTotals) {
    let grace = Duration::from_millis(cfg.transport.timeout_ms) * 2 + Duration::from_secs(2);
    let mut progress = Progress::new(cfg.run.episodes, show_progress);
    let mut tail = EpisodeTail::new(run_dir.join(files::EPISODES));
    let mut deadline: Option<Instant> = None;
    let mut interrupted = false;
    let mut seen = RunTotals::default();
    loop {
        std::thread::sleep(Duration::from_millis(20));
        tail.read(&mut |row| {
            progress.episode(row);
            seen.add(row);
        });
        if signals::stop_requested() && !interrupted {
            interrupted = true;
            // The world flushes, tells the agents to stop, and exits.
            procs[0].signal(libc::SIGINT);
            deadline.get_or_insert(Instant::now() + grace);
        }
        let alive = procs.iter_mut().map(|p| p.poll().is_none() as usize).sum::<usize>();
        if alive == 0 {
            break;
        }
        // Someone is gone: the rest must follow within the bound, or be stopped. Once the world is
        // gone, tanks have nothing to wait for.
        if procs[0].exit.is_some() {
            let follow = Instant::now() + FOLLOW_WORLD.min(grace);
            deadline = Some(deadline.map_or(follow, |d| d.min(follow)));
        } else if procs.iter().any(|p| p.exit.is_some()) {
            deadline.get_or_insert(Instant::now() + grace);
        }
        if deadline.is_some_and(|d| Instant::now() > d) {
            break;
        }
    }
    tail.read(&mut |row| {
        progress.episode(row);
        seen.add(row);
    });
    progress.finish();
    (if interrupted { Ended::Interrupted } else { Ended::Normally }, seen)
}

fn finish(
    cfg: &Config,
    run_dir: &Path,
    procs: &[Proc],
    ended: Ended,
    seen: &RunTotals,
    wall_s: f64,
) -> Result<Summary, RunFailure> {
    // A `running` summary is the launcher's own from before the start: the world wrote none.
    let world_summary = Summary::read(run_dir).filter(|s| s.status != RunStatus::Running);
    // A world that wrote its failure into the summary need not repeat it from its stderr.
    let world_said = world_summary.as_ref().is_some_and(|s| s.failure.is_some());
    let mut causes: Vec<(usize, Failure, bool)> = procs
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let (failure, said) = p.describe(!(i == 0 && world_said))?;
            Some((i, failure, said))
        })
        .collect();
    let mut summary = world_summary.clone().unwrap_or_else(|| Summary::new(cfg, RunStatus::Failed, None, seen, wall_s));
    summary.wall_s = wall_s;
    summary.steps_per_s = if wall_s > 0.0 { summary.steps as f64 / wall_s } else { 0.0 };
    let complete = causes.is_empty() && summary.status == RunStatus::Complete && matches!(ended, Ended::Normally);
    if complete {
        summary.write(run_dir).map_err(|e| RunFailure::Failed(e.to_string()))?;
        return Ok(summary);
    }
    summary.status = RunStatus::Failed;
    let world_failure = world_summary.and_then(|s| s.failure);
    // A tank the world found dead that said why itself (a full disk, a panic) is the root cause.
    let first = world_failure.as_ref().filter(|w| w.is_dead_unexplained()).and_then(|w| {
        causes
            .iter()
            .position(|(i, c, said)| *i > 0 && *said && matches!(c.what, What::Exited { .. }) && c.who == w.who)
    });
    let lines = |causes: Vec<(usize, Failure, bool)>| condensed(causes.into_iter().map(|(_, c, _)| c)).into_iter();
    let (failure, line) = match (world_failure, first) {
        (Some(w), Some(k)) => {
            let (_, blamed, _) = causes.remove(k);
            let rest: Vec<String> = std::iter::once(w.message.clone()).chain(lines(causes)).collect();
            let line = format!("{blamed} (then: {})", rest.join("; "));
            (blamed.in_episode(w.episode), line)
        }
        (Some(w), None) if causes.is_empty() => (w.clone(), w.message),
        (Some(w), None) => {
            let line = format!("{w} ({})", lines(causes).collect::<Vec<_>>().join("; "));
            (w, line)
        }
        // The world said nothing: the first process to end badly (the world first) is the cause.
        (None, _) if !causes.is_empty() => (causes[0].1.clone(), lines(causes).collect::<Vec<_>>().join("; ")),
        (None, _) => {
            let line = "the world ended without a summary";
            (Failure::new(WORLD, What::Other, line, LAUNCHER), line.to_string())
        }
    };
    summary.failure = Some(failure);
    summary.error = Some(line.clone());
    let _ = summary.write(run_dir);
    match ended {
        Ended::Interrupted => Err(RunFailure::Interrupted(format!(
            "every process stopped; records kept for {} episodes",
            summary.episodes_done
        ))),
        Ended::Normally => Err(RunFailure::Failed(line)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn many_tanks_that_ended_alike_share_a_line_and_the_order_stays() {
        let tank = |i: usize, what: &str| {
            Failure::new(agent_name(i), What::Other, format!("{}{what}", agent_name(i)), LAUNCHER)
        };
        let lost = " exited with code 1: world is dead";
        let mut causes = vec![
            Failure::new(WORLD, What::Other, "world exited with code 1", LAUNCHER),
            tank(0, " was killed by signal 9"),
        ];
        causes.extend((1..128).map(|i| tank(i, lost)));
        causes.insert(5, tank(200, " exited with code 2"));
        assert_eq!(
            condensed(causes),
            [
                "world exited with code 1",
                "agent_0 was killed by signal 9",
                "agent_1, agent_2, … agent_127 (127 tanks) exited with code 1: world is dead",
                "agent_200 exited with code 2",
            ]
        );
        let few: Vec<Failure> = (0..3).map(|i| tank(i, lost)).chain([tank(9, " exited")]).collect();
        assert_eq!(
            condensed(few.clone()),
            few.iter().map(|f| f.message.clone()).collect::<Vec<_>>(),
            "a few keep a line each"
        );
    }
}
