//! The one place a process of a run opens its transport: `transport.kind` picks iceoryx2 (shared
//! memory between processes on one host) or Zenoh (TCP, across hosts); what a process does over it
//! is the drivers' business, behind the traits of `s2es-transport`.

use s2es_common::Config;
use s2es_common::config::TransportKind;
use s2es_common::kinds::KnowledgeServices;
use s2es_iox::{IoxAgent, IoxConfig, IoxWorld, cleanup_namespace, seal_namespace};
use s2es_transport::{AgentLink, KnowledgeBus, TransportError, WorldLink};
use std::path::Path;

/// Which backend the processes of a run speak; the in-memory bus of one process is not one of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// iceoryx2 over shared memory, in the run's own namespace.
    SharedMemory,
    /// Zenoh over TCP, through the world's router.
    Network,
}

impl Backend {
    /// The backend of a run's processes; `None` for a run in one process.
    pub fn of(cfg: &Config) -> Option<Backend> {
        match cfg.transport.kind {
            TransportKind::InProcess => None,
            TransportKind::Iceoryx => Some(Backend::SharedMemory),
            TransportKind::Zenoh => Some(Backend::Network),
        }
    }

    fn of_process(cfg: &Config) -> Result<Backend, TransportError> {
        Backend::of(cfg)
            .ok_or_else(|| TransportError::Unusable("a run in one process has no world or tank processes".into()))
    }
}

/// The world's end of the run's transport, every tank connected; `namespace` is the run's iceoryx2
/// namespace (from its folder unless the launcher gave one).
pub fn world(cfg: &Config, run_dir: &Path, namespace: &str) -> Result<Box<dyn WorldLink>, TransportError> {
    match Backend::of_process(cfg)? {
        Backend::SharedMemory => {
            let link = IoxWorld::create(&IoxConfig::from_run(cfg, namespace))?;
            seal_namespace(namespace);
            Ok(Box::new(link))
        }
        Backend::Network => zenoh::world(cfg, run_dir),
    }
}

/// A tank's two ends: coordination with the world and the knowledge bus to its peers.
pub trait TankLink {
    fn split(&mut self) -> (&mut dyn AgentLink, &mut dyn KnowledgeBus);
}

impl TankLink for IoxAgent {
    fn split(&mut self) -> (&mut dyn AgentLink, &mut dyn KnowledgeBus) {
        let (link, bus) = IoxAgent::split(self);
        (link, bus)
    }
}

/// Tank `id`'s end of the run's transport.
pub fn tank(cfg: &Config, id: usize, run_dir: &Path, namespace: &str) -> Result<Box<dyn TankLink>, TransportError> {
    match Backend::of_process(cfg)? {
        Backend::SharedMemory => {
            let tank = IoxAgent::create(&IoxConfig::from_run(cfg, namespace), id)?;
            seal_namespace(namespace);
            Ok(Box::new(tank))
        }
        Backend::Network => zenoh::tank(cfg, id, run_dir, KnowledgeServices::of_run(cfg)),
    }
}

/// After a process of the run is done with its transport: what of the run's shared memory it can
/// remove (all of it once the run's last process is gone). Zenoh leaves nothing behind.
pub fn clean_up(cfg: &Config, namespace: &str) {
    if Backend::of(cfg) == Some(Backend::SharedMemory) {
        let report = cleanup_namespace(namespace);
        tracing::debug!(?report, "shared memory cleaned");
    }
}

/// What a tank process settles before it has a second thread: with Zenoh, its runtime threads
/// (`s2es_zenoh::TANK_RUNTIME`, unless `ZENOH_RUNTIME` is set); nothing without the feature.
///
/// # Safety
///
/// It may set an environment variable, so the process must have a single thread: call it first
/// thing in `main`.
pub unsafe fn settle_tank_process() {
    #[cfg(feature = "zenoh")]
    // SAFETY: passed on from the caller.
    unsafe {
        s2es_zenoh::settle_tank_runtime()
    };
}

#[cfg(feature = "zenoh")]
mod zenoh {
    use super::*;
    use s2es_zenoh::{ZenohAgent, ZenohConfig, ZenohWorld};

    pub fn world(cfg: &Config, run_dir: &Path) -> Result<Box<dyn WorldLink>, TransportError> {
        Ok(Box::new(ZenohWorld::create(&ZenohConfig::from_run(cfg, run_dir))?))
    }

    impl TankLink for ZenohAgent {
        fn split(&mut self) -> (&mut dyn AgentLink, &mut dyn KnowledgeBus) {
            let (link, bus) = ZenohAgent::split(self);
            (link, bus)
        }
    }

    pub fn tank(
        cfg: &Config,
        id: usize,
        run_dir: &Path,
        kinds: KnowledgeServices,
    ) -> Result<Box<dyn TankLink>, TransportError> {
        Ok(Box::new(ZenohAgent::create(&ZenohConfig::from_run(cfg, run_dir), id, kinds)?))
    }
}

/// A build without the `zenoh` feature refuses a Zenoh run in one line.
#[cfg(not(feature = "zenoh"))]
mod zenoh {
    use super::*;

    fn missing() -> TransportError {
        TransportError::Unusable(
            "this binary was built without the zenoh feature (cargo build --features zenoh)".into(),
        )
    }

    pub fn world(_: &Config, _: &Path) -> Result<Box<dyn WorldLink>, TransportError> {
        Err(missing())
    }

    pub fn tank(_: &Config, _: usize, _: &Path, _: KnowledgeServices) -> Result<Box<dyn TankLink>, TransportError> {
        Err(missing())
    }
}
