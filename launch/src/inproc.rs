//! The in-process runner: the world and N agents in one process over the in-memory transport. The
//! drivers are the very ones the processes run, so its records equal theirs.

use crate::progress::Progress;
use crate::rundir::{RunDir, RunFailure};
use s2es_agent::driver::AgentDriver;
use s2es_common::Config;
use s2es_common::records::{RunStatus, Summary};
use s2es_common::transport::InProcess;
use s2es_world::driver::{WorldDriver, WorldError};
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
    let result = world.run(&mut link, dir.path(), &mut |row| {
        progress.episode(row);
        !s2es_common::signals::stop_requested()
    });
    progress.finish();
    drop(link); // flushes every traffic log
    let wall_s = started.elapsed().as_secs_f64();
    let (status, error) = match &result {
        Ok(()) => (RunStatus::Complete, None),
        Err(e) => (RunStatus::Failed, Some(e.to_string())),
    };
    let summary = Summary::new(cfg, status, error, world.totals(), wall_s);
    summary.write(dir.path()).map_err(|e| RunFailure::Failed(e.to_string()))?;
    match result {
        Ok(()) => Ok(summary),
        Err(e @ WorldError::Interrupted(_)) => Err(RunFailure::Interrupted(e.to_string())),
        Err(e) => Err(RunFailure::Failed(e.to_string())),
    }
}
