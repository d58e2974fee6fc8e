//! The one crate that names a backend: `transport.kind` picks iceoryx2 (shared memory between
//! processes on one host) or Zenoh (TCP, across hosts), and each backend's row says how a run folder
//! is prepared for it, how a world or a tank opens it, what is cleaned up after, and its floor under a
//! round for the bench. What a process does over it is the drivers' business, behind the traits of
//! `s2es-transport`.

use s2es_common::Config;
use s2es_common::config::{TransportKind, WaitMode};
use s2es_common::names::namespace_for;
use s2es_iox::{IoxAgent, IoxConfig, IoxWorld, cleanup_namespace, seal_namespace};
use s2es_transport::{AgentLink, KnowledgeBus, TransportError, WorldLink};
use std::path::Path;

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

/// One backend of a run's processes.
struct Row {
    /// The run folder's part of the backend, before `config.toml` is written (Zenoh's TLS
    /// credentials); `run_dir` is the folder.
    prepare: fn(&Config, &Path) -> Result<(), String>,
    /// The world's end, every tank connected; the `&str` is the run's iceoryx2 namespace.
    world: fn(&Config, &Path, &str) -> Result<Box<dyn WorldLink>, TransportError>,
    /// Tank `id`'s end.
    tank: fn(&Config, usize, &Path, &str) -> Result<Box<dyn TankLink>, TransportError>,
    /// After a process is done with the backend: what of the run it can remove (all once the run's
    /// last process is gone).
    clean_up: fn(&str),
    /// The floor under one round of `n` tanks: no library and no message bytes, only waiting as the
    /// backend waits (`plain`: Zenoh without TLS), over `rounds` rounds, µs; `scratch` for its files.
    floor_us: fn(u32, WaitMode, bool, u32, &Path) -> Result<f64, String>,
}

const ICEORYX2: Row = Row {
    prepare: |_, _| Ok(()),
    world: |cfg, _, namespace| {
        let link = IoxWorld::create(&IoxConfig::from_run(cfg, namespace))?;
        seal_namespace(namespace);
        Ok(Box::new(link))
    },
    tank: |cfg, id, _, namespace| {
        let tank = IoxAgent::create(&IoxConfig::from_run(cfg, namespace), id)?;
        seal_namespace(namespace);
        Ok(Box::new(tank))
    },
    clean_up: |namespace| {
        let report = cleanup_namespace(namespace);
        tracing::debug!(?report, "shared memory cleaned");
    },
    floor_us: |n, wait, _, rounds, _| s2es_iox::barrier::round_us(n, wait, rounds),
};

/// Zenoh's row, in a build that has it.
#[cfg(feature = "zenoh")]
const ZENOH: Option<&Row> = Some(&zenoh::ZENOH);
#[cfg(not(feature = "zenoh"))]
const ZENOH: Option<&Row> = None;

/// The row of a run's backend; a run in one process has none, and a build without Zenoh says why.
fn row(kind: TransportKind) -> Result<&'static Row, TransportError> {
    let unusable = |why: &str| TransportError::Unusable(why.into());
    match kind {
        TransportKind::Iceoryx => Ok(&ICEORYX2),
        TransportKind::Zenoh => ZENOH.ok_or_else(|| unusable(kind.built().err().unwrap_or_default())),
        TransportKind::InProcess => Err(unusable("a run in one process has no world or tank processes")),
    }
}

/// Prepare a run folder for its backend (Zenoh's credentials, unless the run is plain TCP), before
/// its `config.toml` is written: a folder whose preparation failed does not look like it holds a run.
pub fn prepare(cfg: &Config, run_dir: &Path) -> Result<(), String> {
    match row(cfg.transport.kind) {
        Ok(row) => (row.prepare)(cfg, run_dir),
        // In one process: nothing to prepare.
        Err(_) if cfg.transport.kind == TransportKind::InProcess => Ok(()),
        Err(e) => Err(e.to_string()),
    }
}

/// The world's end of the run's transport, every tank connected; `namespace` is the run's iceoryx2
/// namespace (from its folder unless the launcher gave one).
pub fn world(cfg: &Config, run_dir: &Path, namespace: &str) -> Result<Box<dyn WorldLink>, TransportError> {
    (row(cfg.transport.kind)?.world)(cfg, run_dir, namespace)
}

/// Tank `id`'s end of the run's transport.
pub fn tank(cfg: &Config, id: usize, run_dir: &Path, namespace: &str) -> Result<Box<dyn TankLink>, TransportError> {
    (row(cfg.transport.kind)?.tank)(cfg, id, run_dir, namespace)
}

/// After a process of the run is done with its transport: what of the run it can remove.
pub fn clean_up(cfg: &Config, namespace: &str) {
    if let Ok(row) = row(cfg.transport.kind) {
        (row.clean_up)(namespace);
    }
}

/// Before any process of a new run of `run_dir` starts, and after its processes are gone: remove
/// what an earlier, crashed run of the folder left in shared memory, whatever its transport (only
/// iceoryx2 leaves any). Returns the processes of the folder's namespace still alive (a live run),
/// in which case nothing is removed.
pub fn clean_stale(run_dir: &Path) -> usize {
    clean_namespace(&namespace_for(run_dir))
}

/// [`clean_stale`] of a namespace the launcher gave its processes.
pub fn clean_namespace(namespace: &str) -> usize {
    cleanup_namespace(namespace).alive_nodes
}

/// The floor under one round of `n` processes on `kind`'s backend, for `s2es bench`: iceoryx2's is a
/// barrier of as many processes waiting as `wait` says, Zenoh's its ping–pong between two processes
/// with the run's link settings (`plain`: no TLS).
pub fn floor_us(
    kind: TransportKind,
    n: u32,
    wait: WaitMode,
    plain: bool,
    rounds: u32,
    scratch: &Path,
) -> Result<f64, String> {
    (row(kind).map_err(|e| e.to_string())?.floor_us)(n, wait, plain, rounds, scratch)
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

/// The answering side of the bench's Zenoh floor (`s2es zenoh-pong`), at the router `endpoint` with
/// the key prefix `prefix`; `tls`: the credentials folder, `None` plain TCP.
///
/// # Safety
///
/// It gives the process a tank's Zenoh runtime threads (an environment variable), so the process
/// must have a single thread until it is called.
#[cfg(feature = "zenoh")]
pub unsafe fn zenoh_pong(endpoint: &str, prefix: &str, tls: Option<std::path::PathBuf>) -> Result<(), String> {
    // SAFETY: passed on from the caller.
    unsafe { s2es_zenoh::pingpong::answer(endpoint, prefix, tls) }
}

#[cfg(feature = "zenoh")]
mod zenoh {
    use super::*;
    use s2es_common::kinds::KnowledgeServices;
    use s2es_zenoh::{ZenohAgent, ZenohConfig, ZenohWorld};

    impl TankLink for ZenohAgent {
        fn split(&mut self) -> (&mut dyn AgentLink, &mut dyn KnowledgeBus) {
            let (link, bus) = ZenohAgent::split(self);
            (link, bus)
        }
    }

    pub(super) const ZENOH: Row = Row {
        prepare: |cfg, run_dir| {
            if cfg.transport.zenoh.insecure {
                return Ok(());
            }
            let names = ZenohConfig::from_run(cfg, run_dir).world_names();
            s2es_zenoh::tls::issue(run_dir, cfg.run.agents as usize, &names)
        },
        world: |cfg, run_dir, _| Ok(Box::new(ZenohWorld::create(&ZenohConfig::from_run(cfg, run_dir))?)),
        tank: |cfg, id, run_dir, _| {
            let kinds = KnowledgeServices::of_run(cfg);
            Ok(Box::new(ZenohAgent::create(&ZenohConfig::from_run(cfg, run_dir), id, kinds)?))
        },
        // Zenoh leaves nothing behind.
        clean_up: |_| {},
        floor_us: |_, _, plain, rounds, scratch| s2es_zenoh::pingpong::round_trip_us(!plain, rounds, scratch),
    };
}
