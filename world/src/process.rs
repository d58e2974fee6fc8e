//! The world as its own process: lock the run folder (or keep the launcher's lock), read its
//! configuration, wait for the agents over iceoryx2 (or Zenoh), run the driver, write the summary, leave no
//! shared memory behind.

use crate::driver::{WorldDriver, WorldError};
use s2es_common::config::ConfigError;
use s2es_common::failure::{Failure, LAUNCHER, What, unix_ms_now};
use s2es_common::names::{WORLD, agent_name, namespace_for};
use s2es_common::records::{RecordError, RunStatus, Summary};
use s2es_common::runlock::{LockError, RunLock};
use s2es_common::signals::Launcher;
use s2es_common::{config::build::from_run_dir, logging, signals};
use s2es_transport::{TransportError, WorldLink};
use std::path::Path;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum WorldProcessError {
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("{0}")]
    Lock(#[from] LockError),
    #[error("{0}")]
    Transport(#[from] TransportError),
    #[error("{0}")]
    World(#[from] WorldError),
    #[error("{0}")]
    Record(#[from] RecordError),
    #[error("{0}")]
    LauncherGone(String),
}

impl WorldProcessError {
    /// The cause as a record, as the world saw it.
    pub fn failure(&self) -> Failure {
        let (who, what) = match self {
            WorldProcessError::World(e) => return e.failure(),
            WorldProcessError::Transport(e) => return e.failure(WORLD),
            WorldProcessError::Record(_) => (WORLD, What::Io),
            WorldProcessError::Config(_) | WorldProcessError::Lock(_) => (WORLD, What::Config),
            WorldProcessError::LauncherGone(_) => (LAUNCHER, What::Dead),
        };
        Failure::new(who, what, self, WORLD)
    }

    /// 2 for a transport that cannot start as configured (a bad endpoint), 1 for everything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            WorldProcessError::Transport(TransportError::Unusable(_))
            | WorldProcessError::World(WorldError::Transport(TransportError::Unusable(_))) => 2,
            _ => 1,
        }
    }
}

/// Run the world of the run in `run_dir`; the summary says how it ended, whatever the result.
pub fn run(run_dir: &Path, namespace: Option<String>) -> Result<Summary, WorldProcessError> {
    let cfg = from_run_dir(run_dir)?;
    // Before the first byte: a folder whose run is live is refused untouched.
    let _lock = RunLock::inherited_or_acquire(run_dir)?;
    logging::init(run_dir, "world");
    signals::catch_termination();
    let launcher = Launcher::from_env();
    let namespace = namespace.unwrap_or_else(|| namespace_for(run_dir));
    tracing::info!(%namespace, agents = cfg.run.agents, "world starting");
    let started = Instant::now();
    let since = unix_ms_now();
    let mut world = WorldDriver::new(&cfg);
    // A tank's own record of why it stopped the run, read while the world's node is still alive: once
    // it is gone, every tank leaves with "world is dead", which is a consequence, not the cause.
    let mut named = None;
    let mut drive = |mut link: &mut dyn WorldLink| {
        let ran = world.run(&mut link, run_dir, &mut |_| !signals::stop_requested() && launcher.gone().is_none());
        if let Err(WorldError::Transport(TransportError::PeerDead { .. })) = &ran {
            named = Failure::earliest(run_dir, (0..cfg.run.agents as usize).map(agent_name), since);
        }
        ran
    };
    let result = s2es_link::world(&cfg, run_dir, &namespace)
        .map_err(WorldError::from)
        .and_then(|mut link| drive(&mut *link))
        .map_err(WorldProcessError::from);
    // A launcher that died is the cause of whatever followed (a stop, tanks leaving).
    let result = match (result, launcher.gone()) {
        (Err(e), Some(gone)) => Err(WorldProcessError::LauncherGone(format!("{gone}; the world stopped: {e}"))),
        (r, _) => r,
    };
    // A tank killed without a word is named by the world, which lost it, in the episode under way.
    let (status, failure) = match &result {
        Ok(()) => (RunStatus::Complete, None),
        Err(WorldProcessError::World(_)) if named.is_some() => (RunStatus::Failed, named),
        Err(e) => (RunStatus::Failed, Some(e.failure().in_episode(Some(world.totals().episodes)))),
    };
    let summary = Summary::new(&cfg, status, failure, world.totals(), started.elapsed().as_secs_f64());
    let written = summary.write(run_dir);
    s2es_link::clean_up(&cfg, &namespace);
    tracing::info!(?status, "world done");
    // The run's own failure first; a summary that could not be written after it.
    result?;
    written?;
    Ok(summary)
}
