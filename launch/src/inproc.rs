//! The in-process runner: the world and N agents in one process over the in-memory transport. The
//! drivers are the very ones the processes run, so its records equal theirs.

use crate::progress::Progress;
use crate::rundir::{RunDir, RunFailure};
use s2es_agent::driver::AgentDriver;
use s2es_common::Config;
use s2es_common::failure::{Failure, LAUNCHER, What};
use s2es_common::records::{RunStatus, Summary};
use s2es_transport::InProcess;
use s2es_world::driver::{WorldDriver, WorldError};
use std::panic::AssertUnwindSafe;
use std::time::Instant;

/// Run to the end and mark the summary; on failure the summary says `failed` with the reason.
pub fn run(cfg: &Config, dir: &RunDir, show_progress: bool) -> Result<Summary, RunFailure> {
    let started = Instant::now();
    s2es_common::logging::init(dir.path(), "s2es");
    tracing::info!(algo = %cfg.run.algo, agents = cfg.run.agents, episodes = cfg.run.episodes, "in-process run");
    let agents = (0..cfg.run.agents as usize)
        .map(|i| AgentDriver::new(cfg, i, dir.path()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| RunFailure::Failed(e.to_string()))?;
    let mut link = InProcess::new(agents, s2es_common::checks::Limits::of_run(cfg));
    let mut world = WorldDriver::new(cfg);
    let mut progress = Progress::new(cfg.run.episodes, show_progress);
    s2es_common::signals::catch_termination();
    // A panic that slips through (a bug) still ends in a failed summary, never a `running` one.
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
        world.run(&mut link, dir.path(), &mut |row| {
            progress.episode(row);
            !s2es_common::signals::stop_requested()
        })
    }));
    progress.finish();
    drop(link); // flushes every traffic log
    let wall_s = started.elapsed().as_secs_f64();
    let failure = match &result {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(e.failure()),
        Err(panic) => {
            let line = format!("panic: {}", s2es_common::signals::panic_text(panic.as_ref()));
            Some(Failure::new(LAUNCHER, What::Other, line, LAUNCHER))
        }
    };
    let failure = failure.map(|f| f.in_episode(Some(world.totals().episodes)));
    let status = if failure.is_none() { RunStatus::Complete } else { RunStatus::Failed };
    let summary = Summary::new(cfg, status, failure, world.totals(), wall_s);
    let written = summary.write(dir.path());
    match (result, summary.error.clone()) {
        (Ok(Err(e @ WorldError::Interrupted(_))), _) => Err(RunFailure::Interrupted(e.to_string())),
        (_, Some(line)) => Err(RunFailure::Failed(line)),
        (_, None) => written.map(|_| summary).map_err(|e| RunFailure::Failed(e.to_string())),
    }
}
