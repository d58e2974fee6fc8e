//! A tank as its own process: read the run folder's configuration, join the run's iceoryx2
//! namespace, answer the world until it says stop.

use crate::driver::{AgentDriver, AgentError, serve};
use s2es_common::config::ConfigError;
use s2es_common::config::build::from_run_dir;
use s2es_common::files;
use s2es_common::iox::{IoxAgent, IoxConfig, cleanup_namespace, namespace_for, seal_namespace};
use s2es_common::runlock::RunLock;
use s2es_common::transport::TransportError;
use s2es_common::{Role, logging, signals};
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
    let me = Role::Agent(id).to_string();
    logging::init(run_dir, &me);
    // An agent leaves when its world says stop, when the world is gone, or on SIGTERM (at its next
    // wait, its records flushed): not on a terminal's Ctrl-C, which is the world's to handle.
    signals::catch_termination();
    signals::ignore_interrupt();
    let namespace = namespace.unwrap_or_else(|| namespace_for(run_dir));
    let result = (|| {
        let mut iox = IoxAgent::create(&IoxConfig::from_run(&cfg, namespace.as_str()), id)?;
        seal_namespace(&namespace);
        let mut driver = AgentDriver::new(&cfg, id, run_dir)?;
        let (link, bus) = iox.split();
        let served = serve(&mut driver, link, bus);
        if driver.profile.is_on() {
            let json = serde_json::to_string(&driver.profile.seconds()).unwrap_or_default();
            let _ = std::fs::write(run_dir.join(files::profile(&me)), json);
        }
        if let Err(e) = &served {
            // Written while this tank's node is still alive: once the world sees it gone, the
            // cause is on disk for the world to name.
            let _ = std::fs::write(run_dir.join(files::failure(&me)), format!("{e}\n"));
        }
        Ok(served?)
    })();
    match &result {
        Ok(()) => tracing::info!("{me} done"),
        Err(e) => tracing::error!("{me}: {e}"),
    }
    cleanup_namespace(&namespace);
    result
}
