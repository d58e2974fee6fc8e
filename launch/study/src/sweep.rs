//! A sweep: many runs, `jobs` at a time, each run an `s2es run` child of its own (so a run's world and
//! agent processes count as one job, and a crash of one run never takes the sweep down). Runs whose
//! `summary.json` says complete are skipped, so an interrupted sweep resumes where it stopped.

use crate::experiment::RunSpec;
use crate::runconfig::{RECORD_KEYS, SweepOptions, config_for, run_flags};
use s2es_common::config::{Config, ConfigError};
use s2es_common::files;
use s2es_common::records::{RunStatus, Summary};
use s2es_common::signals;
use s2es_common::tail::EpisodeTail;
use s2es_launch::child;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

/// A mistake found before any run starts.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error(
        "{path} holds a complete run that differs from this sweep's ({what}); use another --out, or remove that folder"
    )]
    Mismatch { path: String, what: String },
    #[error("cannot find the s2es binary: {0}")]
    Exe(std::io::Error),
}

/// How a sweep ended.
#[derive(Debug, Default)]
pub struct SweepOutcome {
    /// Runs of this sweep (or shard).
    pub total: usize,
    /// Already complete before the sweep started.
    pub skipped: usize,
    /// Completed by this sweep.
    pub done: usize,
    /// Started and not completed: the run and the one line saying why.
    pub failed: Vec<(RunSpec, String)>,
    /// Not started because this build does not know the algorithm: (algorithm, runs).
    pub unknown: Vec<(String, usize)>,
    /// Stopped by a termination signal before every run was done.
    pub interrupted: bool,
    /// Runs never started because of the interruption.
    pub not_started: usize,
}

/// Whether the folder holds a complete run of exactly this spec and settings (`cfg`, the run's
/// configuration); a complete run of another spec is an error (never overwritten, never mixed in).
fn is_complete(dir: &Path, run: &RunSpec, cfg: &Config) -> Result<bool, SweepError> {
    let Some(s) = Summary::read(dir) else { return Ok(false) };
    if s.status != RunStatus::Complete {
        return Ok(false);
    }
    let want = (run.algo.as_str(), run.scenario, run.seed, run.episodes);
    let have = (s.algo.as_str(), s.scenario(), s.seed, s.episodes_planned);
    if want != have {
        return Err(SweepError::Mismatch {
            path: dir.display().to_string(),
            what: format!(
                "it has {} {}x{} tanks={} mines={} seed={} episodes={}, the sweep wants episodes={}",
                s.algo, s.size, s.size, s.agents, s.bombs, s.seed, s.episodes_planned, run.episodes
            ),
        });
    }
    let settings = |c: &Config| crate::grid::method_label("", &crate::grid::settings_of(c));
    match s2es_common::config::build::from_run_dir(dir) {
        Ok(have) if settings(&have) == settings(cfg) => Ok(true),
        Ok(have) => Err(SweepError::Mismatch {
            path: dir.display().to_string(),
            what: format!("its settings are [{} ], the sweep's [{} ]", settings(&have), settings(cfg)),
        }),
        Err(e) => Err(SweepError::Mismatch { path: dir.display().to_string(), what: e.to_string() }),
    }
}

/// One run in flight.
struct Job {
    run: RunSpec,
    dir: PathBuf,
    child: Child,
    tail: EpisodeTail,
    /// Episode rows its world has written so far.
    episodes: u64,
}

/// Run every run of `runs` that is not complete yet, `opts.jobs` at a time.
// Long on purpose: the scheduler is one loop (start jobs, reap them, report, stop on a signal) whose
// state would otherwise be passed between a handful of functions.
pub fn run(runs: &[RunSpec], opts: &SweepOptions) -> Result<SweepOutcome, SweepError> {
    let exe = std::env::current_exe().map_err(SweepError::Exe)?;
    let mut outcome = SweepOutcome { total: runs.len(), ..Default::default() };
    // Everything that can be checked before the first run: configurations and earlier records.
    let mut unknown: Vec<(String, usize)> = Vec::new();
    let mut pending: Vec<RunSpec> = Vec::new();
    for run in runs {
        let cfg = match config_for(run, opts) {
            Ok(cfg) => cfg,
            Err(e) if e.field == "run.algo" => {
                match unknown.iter_mut().find(|(a, _)| *a == run.algo) {
                    Some((_, n)) => *n += 1,
                    None => {
                        eprintln!(
                            "warning: skipping algorithm `{}`: this build does not know it ({})",
                            run.algo, e.reason
                        );
                        unknown.push((run.algo.clone(), 1));
                    }
                }
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        if is_complete(&opts.out.join(run.rel_dir()), run, &cfg)? {
            outcome.skipped += 1;
        } else {
            pending.push(run.clone());
        }
    }
    outcome.unknown = unknown;
    // Seed by seed, so a partial sweep already compares every algorithm; the costliest runs of a
    // seed first, so the last jobs of a wave are short.
    pending.sort_by(|a, b| a.seed.cmp(&b.seed).then(b.cost().total_cmp(&a.cost())));
    let jobs = opts.jobs.max(1);
    println!(
        "skipped {} complete runs; {} to run, {} at a time, records in {}",
        outcome.skipped,
        pending.len(),
        jobs.min(pending.len().max(1)),
        opts.out.display()
    );
    signals::catch_termination();
    // Progress in tank-episodes, the runs' cost, so a long run moves the bar as much as it takes.
    let bar = s2es_launch::progress::bar(pending.iter().map(RunSpec::cost).sum::<f64>() as u64, true);
    let mut done_cost = 0.0;
    let mut queue = pending.into_iter();
    let mut running: Vec<Job> = Vec::new();
    let mut stop_sent = false;
    loop {
        let stopping = signals::stop_requested();
        while !stopping && running.len() < jobs {
            let Some(run) = queue.next() else { break };
            match start(&exe, &run, opts) {
                Ok(job) => running.push(job),
                Err(e) => {
                    bar.suspend(|| eprintln!("FAILED {run}: {e}"));
                    done_cost += run.cost();
                    outcome.failed.push((run, e));
                }
            }
        }
        if stopping && !stop_sent {
            // A Ctrl-C on the terminal reached the children already; a SIGTERM to the sweep did not.
            for job in &mut running {
                child::signal(&mut job.child, libc::SIGINT);
            }
            stop_sent = true;
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut i = 0;
        while i < running.len() {
            match running[i].child.try_wait() {
                Ok(Some(status)) => {
                    let job = running.swap_remove(i);
                    let summary = Summary::read(&job.dir);
                    done_cost += job.run.cost();
                    match summary {
                        Some(s) if s.status == RunStatus::Complete && status.success() => outcome.done += 1,
                        s => {
                            let why = s
                                .and_then(|s| s.error)
                                .or_else(|| {
                                    child::last_line(&job.dir.join(files::LOGS_DIR).join(SWEEP_STDERR))
                                        .map(|l| l.trim_start_matches("error: ").to_string())
                                })
                                .unwrap_or_else(|| format!("s2es run ended with {status}"));
                            if !stopping {
                                bar.suspend(|| eprintln!("FAILED {}: {why}", job.run));
                            }
                            outcome.failed.push((job.run, why));
                        }
                    }
                }
                Ok(None) => i += 1,
                Err(_) => i += 1,
            }
        }
        let partial: f64 = running
            .iter_mut()
            .map(|j| {
                let n = &mut j.episodes;
                j.tail.read(&mut |_| *n += 1);
                j.run.cost() * (j.episodes as f64 / j.run.episodes.max(1) as f64).min(1.0)
            })
            .sum();
        bar.set_position((done_cost + partial) as u64);
        bar.set_message(format!(
            "tank-episodes; runs: {} done, {} running, {} failed, {} skipped;",
            outcome.done,
            running.len(),
            outcome.failed.len(),
            outcome.skipped
        ));
    }
    bar.finish_and_clear();
    outcome.not_started = queue.count();
    outcome.interrupted = signals::stop_requested();
    if outcome.interrupted {
        // Runs stopped by the signal are resumed, not failures.
        let stopped = outcome.failed.len();
        outcome.not_started += stopped;
        outcome.failed.clear();
    }
    Ok(outcome)
}

/// Where a run's `s2es run` child writes its stderr.
pub const SWEEP_STDERR: &str = "sweep.stderr";

fn start(exe: &Path, run: &RunSpec, opts: &SweepOptions) -> Result<Job, String> {
    let dir = opts.out.join(run.rel_dir());
    let logs = dir.join(files::LOGS_DIR);
    std::fs::create_dir_all(&logs).map_err(|e| format!("cannot create {}: {e}", logs.display()))?;
    let mut cmd = Command::new(exe);
    cmd.arg("run");
    cmd.args(run_flags(run, opts).args());
    if let Some(c) = &opts.config {
        cmd.arg("--config").arg(c);
    }
    for (key, value) in &run.settings {
        cmd.arg("--set").arg(format!("{key}={value}"));
    }
    for s in &opts.sets {
        cmd.arg("--set").arg(s);
    }
    // The sweep's default of the records' format, after a --config file and --set had their say
    // (last, since `s2es run` ranks --set above its --config).
    let records = config_for(run, opts).map_err(|e| e.to_string())?.records;
    for (key, format) in RECORD_KEYS.iter().zip([records.traffic, records.episodes]) {
        cmd.arg("--set").arg(format!("{key}={}", format.name()));
    }
    // --force: whatever an earlier, unfinished attempt left in the folder goes.
    cmd.arg("--out").arg(&dir).arg("--force");
    let child = child::spawn_logged(&mut cmd, "s2es run", &logs.join(SWEEP_STDERR)).map_err(|e| e.to_string())?;
    Ok(Job { run: run.clone(), tail: EpisodeTail::new(dir.join(files::EPISODES)), dir, child, episodes: 0 })
}

/// `1h02m`, `3m05s`, `12s`.
pub fn format_secs(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s}s"),
        60..3600 => format!("{}m{:02}s", s / 60, s % 60),
        _ => format!("{}h{:02}m", s / 3600, s % 3600 / 60),
    }
}

/// The one summary paragraph of a sweep, for stdout.
pub fn describe(o: &SweepOutcome, out: &Path, elapsed_s: f64) -> String {
    let mut s = format!(
        "{} runs: {} skipped (complete before), {} done, {} failed",
        o.total,
        o.skipped,
        o.done,
        o.failed.len()
    );
    if o.interrupted {
        s.push_str(&format!(", {} not finished (interrupted; run the same command again to resume)", o.not_started));
    }
    let unknown: usize = o.unknown.iter().map(|(_, n)| n).sum();
    if unknown > 0 {
        let names: BTreeSet<&str> = o.unknown.iter().map(|(a, _)| a.as_str()).collect();
        s.push_str(&format!(
            ", {unknown} not run (algorithms this build does not know: {})",
            names.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    s.push_str(&format!("; {}\n", format_secs(elapsed_s)));
    for (run, why) in &o.failed {
        s.push_str(&format!("  failed: {run}: {why}\n"));
    }
    s.push_str(&format!("records: {}   (figures and tables: s2es report {})", out.display(), out.display()));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_hours_minutes_seconds() {
        assert_eq!(format_secs(3725.0), "1h02m");
        assert_eq!(format_secs(185.0), "3m05s");
    }
}
