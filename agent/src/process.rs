//! A tank as its own process: read the run folder's configuration, join the run's iceoryx2
//! namespace (or connect to the world's Zenoh router), answer the world until it says stop.

use crate::driver::{AgentDriver, AgentError, serve};
use s2es_common::config::ConfigError;
use s2es_common::config::build::from_run_dir;
use s2es_common::config::{Config, TransportKind};
use s2es_common::files;
use s2es_common::iox::{IoxAgent, IoxConfig, cleanup_namespace, namespace_for, seal_namespace};
use s2es_common::runlock::RunLock;
use s2es_common::transport::{AgentLink, KnowledgeBus, TransportError};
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
    let me = Role::Agent(id).to_string();
    logging::init(run_dir, &me);
    // An agent leaves when its world says stop, when the world is gone, or on SIGTERM (at its next
    // wait, its records flushed): not on a terminal's Ctrl-C, which is the world's to handle.
    signals::catch_termination();
    signals::ignore_interrupt();
    let namespace = namespace.unwrap_or_else(|| namespace_for(run_dir));
    let result = match cfg.transport.kind {
        TransportKind::Zenoh => zenoh_tank(&cfg, id, run_dir),
        _ => (|| {
            let mut iox = IoxAgent::create(&IoxConfig::from_run(&cfg, namespace.as_str()), id)?;
            seal_namespace(&namespace);
            let (link, bus) = iox.split();
            drive(&cfg, id, run_dir, link, bus)
        })(),
    };
    match &result {
        Ok(()) => tracing::info!("{me} done"),
        Err(e) => tracing::error!("{me}: {e}"),
    }
    if cfg.transport.kind != TransportKind::Zenoh {
        cleanup_namespace(&namespace);
    }
    result
}

/// Serve the world over either transport, leaving the profile and the line of a failure behind.
fn drive<L: AgentLink, B: KnowledgeBus>(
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
        let _ = std::fs::write(run_dir.join(files::profile(&me)), json);
    }
    if let Err(e) = &served {
        // Written while this tank's node is still alive: once the world sees it gone, the
        // cause is on disk for the world to name.
        let _ = std::fs::write(run_dir.join(files::failure(&me)), format!("{e}\n"));
    }
    Ok(served?)
}

/// A tank of a Zenoh run: a client of the world's router at `transport.zenoh.connect`.
#[cfg(feature = "zenoh")]
fn zenoh_tank(cfg: &Config, id: usize, run_dir: &Path) -> Result<(), AgentProcessError> {
    use s2es_common::iox::KnowledgeServices;
    use s2es_common::zenoh::{ZenohAgent, ZenohConfig};
    let mut tank = ZenohAgent::create(&ZenohConfig::from_run(cfg, run_dir), id, KnowledgeServices::of_run(cfg))?;
    let (link, bus) = tank.split();
    drive(cfg, id, run_dir, link, bus)
}

#[cfg(not(feature = "zenoh"))]
fn zenoh_tank(_: &Config, _: usize, _: &Path) -> Result<(), AgentProcessError> {
    Err(TransportError::Unusable("this agent binary was built without the zenoh feature".into()).into())
}
