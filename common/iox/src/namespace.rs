//! How a run's iceoryx2 is set up ([`IoxConfig`], the same in every process of the run), and the
//! run's own namespace: its root directory, private to this user, and its cleanup.

use std::path::{Path as StdPath, PathBuf};
use std::sync::Once;
use std::time::Duration;

use iceoryx2::config::Config as IceConfig;
use iceoryx2::prelude::*;
use s2es_common::checks::Limits;
use s2es_common::config::WaitMode;
use s2es_common::kinds::KnowledgeServices;
use s2es_common::names::DEFAULT_KNOWLEDGE_PER_PHASE;
use s2es_transport::{Bounds, TransportError};

use crate::service::{Ipc, middleware};

/// Longest namespace: it appears twice in the path of every event socket
/// (`<user folder>/<ns>/<ns><up to 39 digits>.event`), which must stay below 108 bytes.
pub const MAX_NAMESPACE_LEN: usize = 20;

/// How the iceoryx2 transport of one run is set up; every process of the run must agree on it.
#[derive(Debug, Clone, PartialEq)]
pub struct IoxConfig {
    /// iceoryx2 namespace of the run, e.g. `s2es_<hash>_` ([`namespace_for`]).
    pub namespace: String,
    /// Number of agents N.
    pub agents: usize,
    /// How a process waits for the next message.
    pub wait: WaitMode,
    /// Bound on the silence of a peer before it is reported (`Timeout`, or `PeerDead` when it is gone).
    pub timeout: Duration,
    /// Most knowledge messages one publisher can put in one subscriber's queue within one phase; the
    /// knowledge queues hold exactly this many per connection.
    pub knowledge_per_phase: usize,
    /// The knowledge services the run opens (only those its algorithm uses).
    pub services: KnowledgeServices,
    /// A peer that is alive but silent this long fails the wait; `None`: wait for a live peer as long
    /// as it takes (a tank paused in a debugger, an overloaded machine). Dead peers are named at once.
    pub stall: Option<Duration>,
    /// What a received message may say ([`s2es_common::checks`]); its `agents` is always taken from `agents`.
    pub limits: Limits,
    /// The digest of the run configuration this process read (`Config::digest`; 0 in tests): the
    /// coordination services carry it, so a process that read another configuration cannot open them.
    pub config: u64,
}

impl IoxConfig {
    /// Yield waits, a 5 s timeout and [`DEFAULT_KNOWLEDGE_PER_PHASE`].
    pub fn new(namespace: impl Into<String>, agents: usize) -> IoxConfig {
        IoxConfig {
            namespace: namespace.into(),
            agents,
            wait: WaitMode::Yield,
            timeout: Duration::from_secs(5),
            knowledge_per_phase: DEFAULT_KNOWLEDGE_PER_PHASE,
            services: KnowledgeServices::experience(),
            stall: None,
            limits: Limits::for_agents(agents),
            config: 0,
        }
    }

    /// The transport settings of a run configuration (`run.agents`, `transport.wait`, `transport.timeout_ms`).
    pub fn from_run(config: &s2es_common::config::Config, namespace: impl Into<String>) -> IoxConfig {
        let Bounds { timeout, stall } = Bounds::of_run(config);
        IoxConfig {
            wait: config.transport.wait,
            timeout,
            services: KnowledgeServices::of_run(config),
            stall,
            limits: Limits::of_run(config),
            config: config.digest(),
            ..IoxConfig::new(namespace, config.run.agents as usize)
        }
    }

    /// The namespace's own iceoryx2 root directory, `<user folder>/<namespace>/`.
    pub fn root_dir(&self) -> PathBuf {
        root_dir_of(&self.namespace)
    }

    pub(crate) fn validate(&self) -> Result<(), TransportError> {
        check_namespace(&self.namespace)?;
        let bad = |what: &str| Err(TransportError::Middleware(format!("invalid iceoryx2 configuration: {what}")));
        if self.agents == 0 {
            return bad("agents must be at least 1");
        }
        if self.knowledge_per_phase == 0 {
            return bad("knowledge_per_phase must be at least 1");
        }
        if self.timeout.is_zero() {
            return bad("timeout must be positive");
        }
        Ok(())
    }

    /// The checks of received messages, for this many agents.
    pub(crate) fn bounds(&self) -> Bounds {
        Bounds { timeout: self.timeout, stall: self.stall }
    }

    pub(crate) fn checks(&self) -> Limits {
        Limits { agents: self.agents, ..self.limits }
    }

    pub(crate) fn iceoryx(&self) -> Result<IceConfig, TransportError> {
        self.validate()?;
        let mut cfg = iceoryx_config(&self.namespace)?;
        // iceoryx2 waits 1 s by default for another process to finish creating a service or port;
        // a run opens ~N services per process at once, and on a loaded machine a creator can be off
        // the CPU for longer. The run's own bound applies instead.
        cfg.global.creation_timeout = cfg.global.creation_timeout.max(self.timeout);
        Ok(cfg)
    }
}

pub(crate) fn check_namespace(ns: &str) -> Result<(), TransportError> {
    let ok = !ns.is_empty()
        && ns.len() <= MAX_NAMESPACE_LEN
        && ns.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        && !ns.starts_with('-');
    if ok {
        Ok(())
    } else {
        Err(TransportError::Middleware(format!(
            "invalid iceoryx2 namespace {ns:?}: 1 to {MAX_NAMESPACE_LEN} characters of [A-Za-z0-9_-]"
        )))
    }
}

/// A namespace's iceoryx2 root: `<user folder>/<namespace>` ([`user_dir`]), inside a folder only this
/// user can write (see [`private_user_dir`]), so another user can neither block nor touch its runs.
pub(crate) fn root_dir_of(namespace: &str) -> PathBuf {
    user_dir().join(namespace)
}

/// Longest folder of a user's iceoryx2 roots: an event socket's path (`<folder>/<ns>/<ns><up to 39
/// digits>.event`) must stay below 108 bytes with a namespace of [`MAX_NAMESPACE_LEN`].
pub const MAX_USER_DIR_LEN: usize = 20;
/// A private folder of this user for the iceoryx2 roots of its runs, taken before the defaults.
pub const RUNTIME_DIR_ENV: &str = "S2ES_RUNTIME_DIR";

/// The folder of this user's iceoryx2 roots, the first of: `$S2ES_RUNTIME_DIR` as it is;
/// `$XDG_RUNTIME_DIR/s2es` (inside the user's own runtime folder) if short enough; `<tmp>/s2es-<euid>`
/// beside iceoryx2's default root (`/tmp`). Every process of a run sees the same environment.
fn user_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(RUNTIME_DIR_ENV).filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    if let Some(xdg) = std::env::var_os("XDG_RUNTIME_DIR").filter(|d| !d.is_empty()) {
        let dir = PathBuf::from(xdg).join("s2es");
        if dir.is_absolute() && dir.as_os_str().len() <= MAX_USER_DIR_LEN {
            return dir;
        }
    }
    let default = PathBuf::from(IceConfig::default().global.root_path().to_string());
    let tmp = default.parent().map(StdPath::to_path_buf).unwrap_or_else(std::env::temp_dir);
    // SAFETY: geteuid has no preconditions.
    tmp.join(format!("s2es-{}", unsafe { libc::geteuid() }))
}

/// Create [`user_dir`] mode 0700, or accept it only if it is a real folder of this user that no
/// one else can write: a folder planted by another user would let them reach into this user's runs.
fn private_user_dir() -> Result<PathBuf, TransportError> {
    let dir = user_dir();
    s2es_common::bounded::private_dir(&dir).map_err(|why| {
        // SAFETY: geteuid has no preconditions.
        let me = unsafe { libc::geteuid() };
        middleware(format!(
            "{} is not a private folder of uid {me}: {why}; if it is yours, chmod 700 it; if not, only its owner or \
             root can remove it: set {RUNTIME_DIR_ENV} to a private folder of yours (at most {MAX_USER_DIR_LEN} \
             characters) to run meanwhile",
            dir.display()
        ))
    })?;
    if dir.as_os_str().len() > MAX_USER_DIR_LEN {
        return Err(middleware(format!(
            "{} is {} characters long, more than the {MAX_USER_DIR_LEN} an iceoryx2 socket path leaves room for; \
             set {RUNTIME_DIR_ENV} to a shorter private folder",
            dir.display(),
            dir.as_os_str().len()
        )));
    }
    Ok(dir)
}

/// The iceoryx2 configuration of a namespace: defaults (no config file lookup), the namespace as the
/// prefix, and the namespace's own root directory.
fn iceoryx_config(namespace: &str) -> Result<IceConfig, TransportError> {
    quiet_logs();
    let mut cfg = IceConfig::default();
    // No automatic cleanup of "dead" nodes while a run is under way: a node in the middle of its
    // creation can look dead to another process, which would then remove a live peer's resources.
    // The launcher cleans the namespace before the run starts and after every process has exited.
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    cfg.global.service.cleanup_dead_nodes_on_open = false;
    cfg.global.prefix =
        FileName::new(namespace.as_bytes()).map_err(|e| middleware(format!("namespace {namespace:?}: {e:?}")))?;
    let mut root = private_user_dir()?.join(namespace).to_string_lossy().into_owned();
    root.push('/');
    let root = Path::new(root.as_bytes()).map_err(|e| middleware(format!("iceoryx2 root {root:?}: {e:?}")))?;
    cfg.global.set_root_path(&root);
    Ok(cfg)
}

/// The services open in a run's namespace, each with its messaging pattern (`blackboard`,
/// `publish-subscribe`, `event`), sorted: what a run really opens, beside what the docs say it opens.
pub fn services(cfg: &IoxConfig) -> Result<Vec<(String, String)>, TransportError> {
    let icfg = cfg.iceoryx()?;
    let mut out = Vec::new();
    <Ipc as iceoryx2::service::Service>::list(&icfg, |details| {
        use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as Static;
        let pattern = match details.static_details.messaging_pattern() {
            Static::Blackboard(_) => "blackboard",
            Static::PublishSubscribe(_) => "publish-subscribe",
            Static::Event(_) => "event",
            _ => "other",
        };
        out.push((details.static_details.name().to_string(), pattern.to_string()));
        CallbackProgression::Continue
    })
    .map_err(|e| middleware(format!("listing the services of {}: {e:?}", cfg.namespace)))?;
    out.sort();
    Ok(out)
}

/// Keep iceoryx2 quiet on the console: errors only, unless `IOX2_LOG_LEVEL` says otherwise.
fn quiet_logs() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Error));
}

/// What [`cleanup_namespace`] found and removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources were removed.
    pub dead_nodes: usize,
    /// Nodes still alive; when there are any, no file is removed (they are in use).
    pub alive_nodes: usize,
    /// Files and directories removed from `/dev/shm` and the namespace's root directory.
    pub removed: usize,
}

/// Remove everything a run left in its namespace: the stale resources of its dead nodes
/// (`Node::list` + `try_remove_stale_resources`), then `/dev/shm/<namespace>*` (one node counter file
/// stays there by design otherwise) and the namespace's iceoryx2 root directory. Call it after every
/// process of the run has exited: while a node of the namespace is alive, only dead nodes are cleaned.
pub fn cleanup_namespace(namespace: &str) -> CleanupReport {
    let mut report = CleanupReport::default();
    if check_namespace(namespace).is_err() {
        return report;
    }
    if let Ok(cfg) = iceoryx_config(namespace)
        && root_dir_of(namespace).exists()
    {
        let _ = Node::<Ipc>::list(&cfg, |state| {
            match state {
                NodeState::Alive(_) => report.alive_nodes += 1,
                NodeState::Dead(view) => {
                    if view.try_remove_stale_resources().is_ok() {
                        report.dead_nodes += 1;
                    }
                }
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        });
    }
    if report.alive_nodes > 0 {
        tracing::warn!(namespace, alive = report.alive_nodes, "iceoryx2 namespace still in use; files kept");
        return report;
    }
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            // Only this user's files: another user's run may share the prefix, never its files.
            let mine = entry.metadata().is_ok_and(|m| std::os::unix::fs::MetadataExt::uid(&m) == me);
            if mine
                && entry.file_name().as_encoded_bytes().starts_with(namespace.as_bytes())
                && std::fs::remove_file(entry.path()).is_ok()
            {
                report.removed += 1;
            }
        }
    }
    let root = root_dir_of(namespace);
    if root.exists() && std::fs::remove_dir_all(&root).is_ok() {
        report.removed += 1;
    }
    report
}

/// Make this user's `/dev/shm` files of the namespace owner-only. iceoryx2 creates the node counter
/// (`*.global_mgmt`) readable and writable by everyone on purpose; a run's processes are one user,
/// so nobody else needs it. Call it once this process's node exists.
pub fn seal_namespace(namespace: &str) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    let Ok(entries) = std::fs::read_dir("/dev/shm") else { return };
    for entry in entries.flatten() {
        let Ok(meta) = entry.metadata() else { continue };
        if entry.file_name().as_encoded_bytes().starts_with(namespace.as_bytes())
            && meta.uid() == me
            && meta.mode() & 0o077 != 0
        {
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}
