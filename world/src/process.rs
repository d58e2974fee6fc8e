//! The world as its own process: lock the run folder (or keep the launcher's lock), read its
//! configuration, wait for the agents over iceoryx2 (or Zenoh), run the driver, write the summary, leave no
//! shared memory behind.

use crate::driver::{WorldDriver, WorldError};
use s2es_common::config::ConfigError;
use s2es_common::files;
use s2es_common::names::namespace_for;
use s2es_common::records::{RecordError, RunStatus, Summary};
use s2es_common::runlock::{LockError, RunLock};
use s2es_common::signals::Launcher;
use s2es_common::{config::build::from_run_dir, logging, signals};
use s2es_transport::{TransportError, WorldLink};
use std::path::Path;
use std::time::{Instant, SystemTime};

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
    let since = SystemTime::now();
    let mut world = WorldDriver::new(&cfg);
    // A tank's own line of why it stopped the run, read while the world's node is still alive: once it
    // is gone, every tank leaves with "world is dead", which is a consequence, not the cause.
    let mut named = None;
    let mut drive = |mut link: &mut dyn WorldLink| {
        let ran = world.run(&mut link, run_dir, &mut |_| !signals::stop_requested() && launcher.gone().is_none());
        if let Err(e) = &ran {
            named = tank_cause(run_dir, e, since);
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
    let (status, error) = match &result {
        Ok(()) => (RunStatus::Complete, None),
        Err(WorldProcessError::World(_)) if named.is_some() => (RunStatus::Failed, named),
        Err(e) => (RunStatus::Failed, Some(e.to_string())),
    };
    let summary = Summary::new(&cfg, status, error, world.totals(), started.elapsed().as_secs_f64());
    let written = summary.write(run_dir);
    s2es_link::clean_up(&cfg, &namespace);
    tracing::info!(?status, "world done");
    // The run's own failure first; a summary that could not be written after it.
    result?;
    written?;
    Ok(summary)
}

/// The line that says why the run failed, when a tank is gone: the first tank that stopped the run on
/// purpose (it rejected a message, or found one missing) left its line before it went, and what the
/// others found after that is a consequence, so the earliest line since the world started is named.
fn tank_cause(run_dir: &Path, e: &WorldError, since: SystemTime) -> Option<String> {
    let WorldError::Transport(TransportError::PeerDead { .. }) = e else { return None };
    let first = std::fs::read_dir(run_dir.join(files::LOGS_DIR))
        .into_iter()
        .flatten()
        .flatten()
        .filter(|f| f.path().extension().is_some_and(|x| x == "failure"))
        .filter_map(|f| Some((f.metadata().ok()?.modified().ok()?, f.path())))
        .filter(|(at, _)| *at >= since)
        .min()
        .and_then(|(_, path)| std::fs::read_to_string(path).ok())?;
    let line = first.trim();
    (!line.is_empty()).then(|| line.to_string())
}
