//! A tank as its own process: read the run folder's configuration, join the run's iceoryx2
//! namespace (or connect to the world's Zenoh router), answer the world until it says stop.

use crate::driver::{AgentDriver, AgentError, serve};
use s2es_common::config::Config;
use s2es_common::config::ConfigError;
use s2es_common::config::build::from_run_dir;
use s2es_common::files;
use s2es_common::names::namespace_for;
use s2es_common::runlock::RunLock;
use s2es_common::{Role, logging, signals};
use s2es_transport::{AgentLink, KnowledgeBus, TransportError};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum AgentProcessError {
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("agent id {id} is out of range: the run has {agents} tanks (ids 0..{agents})")]
    BadId { id: usize, agents: u32 },
    #[error("{0}")]
    Transport(#[from] TransportError),
    #[error("{0}")]
    Agent(#[from] AgentError),
    #[error("{0}")]
    Lock(#[from] s2es_common::runlock::LockError),
}

impl AgentProcessError {
    /// 2 for a transport that cannot start as configured (a bad endpoint, a world it cannot reach
    /// at start), 1 for everything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            AgentProcessError::Transport(TransportError::Unusable(_)) => 2,
            _ => 1,
        }
    }
}

/// Run tank `id` of the run in `run_dir`.
pub fn run(run_dir: &Path, id: usize, namespace: Option<String>) -> Result<(), AgentProcessError> {
    let cfg = from_run_dir(run_dir)?;
    if id >= cfg.run.agents as usize {
        return Err(AgentProcessError::BadId { id, agents: cfg.run.agents });
    }
    // Spawned by the launcher: keep the run folder locked while this tank writes into it. Started
    // by hand: the world holds the lock.
    let _lock = RunLock::inherited_only(run_dir);
    // One process per tank: its own lock before any of its records is opened (a second `agent --id`
    // of a live run is refused here, with nothing of the first touched).
    let _mine = RunLock::tank(run_dir, id)?;
    let me = Role::Agent(id).to_string();
    logging::init(run_dir, &me);
    // An agent leaves when its world says stop, when the world is gone, or on SIGTERM (at its next
    // wait, its records flushed): not on a terminal's Ctrl-C, which is the world's to handle.
    signals::catch_termination();
    signals::ignore_interrupt();
    let namespace = namespace.unwrap_or_else(|| namespace_for(run_dir));
    let result =
        s2es_link::tank(&cfg, id, run_dir, &namespace).map_err(AgentProcessError::from).and_then(|mut tank| {
            let (link, bus) = tank.split();
            drive(&cfg, id, run_dir, link, bus)
        });
    match &result {
        Ok(()) => tracing::info!("{me} done"),
        Err(e) => tracing::error!("{me}: {e}"),
    }
    s2es_link::clean_up(&cfg, &namespace);
    result
}

/// Serve the world over either transport, leaving the profile and the record of a failure behind.
fn drive<L: AgentLink + ?Sized, B: KnowledgeBus + ?Sized>(
    cfg: &Config,
    id: usize,
    run_dir: &Path,
    link: &mut L,
    bus: &mut B,
) -> Result<(), AgentProcessError> {
    let me = Role::Agent(id).to_string();
    let mut driver = AgentDriver::new(cfg, id, run_dir)?;
    let served = serve(&mut driver, link, bus);
    if driver.profile.is_on() {
        let json = serde_json::to_string(&driver.profile.seconds()).unwrap_or_default();
        let _ = s2es_common::bounded::write_file(&run_dir.join(files::profile(&me)), json);
    }
    if let Err(e) = &served {
        // Written while this tank's node is still alive: once the world sees it gone, the
        // cause is on disk for the world to name.
        let _ = e.failure(&me).in_episode(Some(driver.episode())).write(run_dir, &me);
    }
    Ok(served?)
}
