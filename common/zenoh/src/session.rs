//! A process's Zenoh session of a run: its configuration ([`ZenohConfig`], derived alike by every
//! process), the session (the world's router, or a tank's client of it), and the keys, subscribers
//! and publishers its ports are made of.

use std::path::{Path, PathBuf};
use std::time::Duration;

use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample};
use zenoh::{Session, Wait};

use s2es_common::checks::Limits;
use s2es_common::config::{Config, ZenohSettings};
use s2es_common::messages::PROTOCOL_VERSION;
use s2es_transport::{Bounds, TransportError};

use crate::tls;

/// One blocking wait for a sample (a sample that comes ends it at once); between two, a waiting side
/// looks at the clock and, every `LIVENESS_EVERY`, at its peers' tokens.
pub(crate) const WAIT_SLICE: Duration = Duration::from_millis(50);
/// Zenoh's lease bounds, ms: a lease is the timeout within these. (Half the timeout declared live
/// but starved processes dead on a machine under a load of 40: a lease is a time bound, not a pid.)
pub(crate) const LEASE_MS: (u64, u64) = (250, 60_000);

/// The role names of the tokens and errors: `world`, `agent_<i>`.
pub const WORLD: &str = s2es_common::names::WORLD;

/// How the Zenoh transport of one run is set up; every process of the run derives the same.
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohConfig {
    /// Key-expression prefix of the run (`transport.zenoh.prefix`, or the one derived from the run folder).
    pub prefix: String,
    pub agents: usize,
    /// The world's endpoint.
    pub listen: String,
    /// What tanks connect to.
    pub connect: String,
    /// Bound on the silence of a peer not known alive, and the Zenoh lease.
    pub timeout: Duration,
    /// A live but silent peer fails the wait after this; `None`: wait as long as it takes.
    pub stall: Option<Duration>,
    pub limits: Limits,
    /// The protocol version this process speaks (always [`PROTOCOL_VERSION`] outside tests).
    pub version: u32,
    /// The digest of the run configuration this process read ([`Config::digest`]); every process of a
    /// run must have read the same.
    pub config: u64,
    /// The run's credentials folder (`tls/` of the run folder): links are TLS with mutual
    /// authentication and the router's access control is on. `None`: plain TCP
    /// (`transport.zenoh.insecure`), for debugging.
    pub tls: Option<PathBuf>,
    /// Zenoh's low-latency links: the sending thread writes the link itself instead of handing each
    /// message to Zenoh's transmission task (no batching and no priorities, which a run does not
    /// use). They cannot split a message, so a run whose largest message, an episode of `max_steps`
    /// transitions, would not fit one batch keeps Zenoh's default links ([`crate::wire::fits_one_batch`]).
    pub lowlatency: bool,
}

impl ZenohConfig {
    pub fn from_run(cfg: &Config, run_dir: &Path) -> ZenohConfig {
        let z = &cfg.transport.zenoh;
        let Bounds { timeout, stall } = Bounds::of_run(cfg);
        ZenohConfig {
            prefix: if z.prefix.is_empty() { ZenohSettings::derived_prefix(run_dir) } else { z.prefix.clone() },
            agents: cfg.run.agents as usize,
            listen: z.listen.clone(),
            connect: z.connect_endpoint(),
            timeout,
            stall,
            limits: Limits::of_run(cfg),
            version: PROTOCOL_VERSION,
            config: cfg.digest(),
            tls: (!z.insecure).then(|| run_dir.join(s2es_common::files::TLS_DIR)),
            lowlatency: crate::wire::fits_one_batch(cfg.max_steps() as usize),
        }
    }

    /// The names and addresses tanks reach the world at, which its certificate carries: the host of
    /// the connect endpoint, and of the listen endpoint unless it is every address.
    pub fn world_names(&self) -> Vec<String> {
        let host = |e: &str| {
            let addr = e.split_once('/').map_or(e, |(_, a)| a);
            addr.rsplit_once(':').map_or(addr, |(h, _)| h).trim_start_matches('[').trim_end_matches(']').to_string()
        };
        let mut names = vec![host(&self.connect)];
        let listen = host(&self.listen);
        if !["0.0.0.0", "::"].contains(&listen.as_str()) && !names.contains(&listen) {
            names.push(listen);
        }
        names
    }

    /// An endpoint of the configuration (`tcp/…`) as this run's links use it: over TLS unless insecure.
    fn endpoint(&self, e: &str) -> String {
        match self.tls {
            Some(_) => e.replacen("tcp/", "tls/", 1),
            None => e.to_string(),
        }
    }

    pub(crate) fn checks(&self) -> Limits {
        Limits { agents: self.agents, ..self.limits }
    }

    pub(crate) fn key(&self, rest: &str) -> String {
        format!("{}/{rest}", self.prefix)
    }

    pub(crate) fn lease_ms(&self) -> u64 {
        (self.timeout.as_millis() as u64).clamp(LEASE_MS.0, LEASE_MS.1)
    }
}

/// Zenoh's runtime threads in a tank process (`ZENOH_RUNTIME`, Zenoh's own setting, read once when
/// Zenoh first runs): one worker thread that every runtime hands over to. Zenoh's default is six
/// workers in five runtimes, built for a router; a tank is a client with one link that answers one
/// message at a time, and a run of N tanks on two cores otherwise has 6·(N + 1) workers waking one
/// another. Measured (`s2es bench --transport zenoh`, TLS, 2 cores): the empty round at N = 5 fell
/// from 430 to 319 µs, a whole step from 1 380 to 1 147 µs. The world, the router of N links, keeps
/// Zenoh's default (with one worker its router stalls and closes a link at N = 5).
pub const TANK_RUNTIME: &str =
    "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), net: (handover: app))";

/// The environment variable Zenoh reads its runtime threads from.
pub const RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// Gives this process a tank's Zenoh runtime ([`TANK_RUNTIME`]) unless `ZENOH_RUNTIME` is set
/// already (the user's own choice wins).
///
/// # Safety
///
/// It sets an environment variable, so the process must have a single thread: call it first thing
/// in `main`.
pub unsafe fn settle_tank_runtime() {
    if std::env::var_os(RUNTIME_ENV).is_none() {
        // SAFETY: the caller guarantees no other thread exists to read the environment meanwhile.
        unsafe { std::env::set_var(RUNTIME_ENV, TANK_RUNTIME) };
    }
}

pub(crate) fn middleware(what: impl std::fmt::Display) -> TransportError {
    TransportError::Middleware(format!("zenoh: {what}"))
}

/// A Zenoh session of `role` (`world`: the router; a tank: a client of it), over TLS with the run's
/// credentials unless the run is insecure. A setting Zenoh refuses, credentials that cannot be read,
/// an endpoint it cannot listen on and a world it cannot reach (or that refuses this process's
/// certificate) within the timeout are all [`TransportError::Unusable`]: nothing ran yet.
pub(crate) fn open_session(cfg: &ZenohConfig, role: &str) -> Result<Session, TransportError> {
    let world = role == WORLD;
    let mut z = zenoh::Config::default();
    let mode = if world { "router" } else { "client" };
    let (listen, connect) =
        if world { (vec![cfg.endpoint(&cfg.listen)], vec![]) } else { (vec![], vec![cfg.endpoint(&cfg.connect)]) };
    let json = |v: &Vec<String>| serde_json::to_string(v).unwrap_or_default();
    let text = |s: &str| serde_json::Value::from(s).to_string();
    let mut settings = vec![
        ("mode", format!("{mode:?}")),
        ("listen/endpoints", json(&listen)),
        ("connect/endpoints", json(&connect)),
        ("connect/timeout_ms", cfg.timeout.as_millis().to_string()),
        ("connect/exit_on_failure", "true".into()),
        // A tank started before its world listens tries again soon (Zenoh's first retry is after 1 s).
        ("connect/retry", r#"{"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2}"#.into()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("transport/link/tx/lease", cfg.lease_ms().to_string()),
        ("transport/link/tx/keep_alive", "4".into()),
    ];
    if cfg.lowlatency {
        // Zenoh refuses low latency beside its priorities (QoS), which a run does not use.
        settings.extend([
            ("transport/unicast/lowlatency", "true".into()),
            ("transport/unicast/qos/enabled", "false".into()),
        ]);
    }
    match &cfg.tls {
        Some(dir) => {
            let c = tls::Credentials::load(dir, role)?;
            let (key, cert) = if world {
                ("transport/link/tls/listen_private_key_base64", "transport/link/tls/listen_certificate_base64")
            } else {
                ("transport/link/tls/connect_private_key_base64", "transport/link/tls/connect_certificate_base64")
            };
            settings.extend([
                ("transport/link/tls/root_ca_certificate_base64", text(&c.ca)),
                (key, text(&c.key)),
                (cert, text(&c.cert)),
                ("transport/link/tls/enable_mtls", "true".into()),
                ("transport/link/tls/verify_name_on_connect", "true".into()),
            ]);
            if world {
                settings.push(("access_control", tls::access_control(&cfg.prefix, cfg.agents)));
            }
        }
        None if world => tracing::warn!(
            "transport.zenoh.insecure: plain TCP links, anyone who reaches {} can read and write this run",
            cfg.listen
        ),
        None => {}
    }
    for (key, value) in settings {
        // Only the key goes into the message: a value may be a private key.
        z.insert_json5(key, &value).map_err(|e| TransportError::Unusable(format!("zenoh setting {key}: {e}")))?;
    }
    zenoh::open(z).wait().map_err(|e| {
        let what = if world {
            format!("the world cannot listen on {}", cfg.listen)
        } else {
            let tls = if cfg.tls.is_some() { " over TLS with this run's certificates" } else { "" };
            format!("cannot reach the world at {}{tls} within {} ms", cfg.connect, cfg.timeout.as_millis())
        };
        TransportError::Unusable(format!("{what}: {}", one_line(&e.to_string())))
    })
}

pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

pub(crate) type Inbox = Subscriber<FifoChannelHandler<Sample>>;

pub(crate) fn subscribe(session: &Session, key: String, capacity: usize) -> Result<Inbox, TransportError> {
    session
        .declare_subscriber(key.clone())
        .with(FifoChannel::new(capacity))
        .wait()
        .map_err(|e| middleware(format!("cannot subscribe to {key}: {e}")))
}

/// Reliable (the default), blocking instead of dropping on congestion, sent at once, and to other
/// processes only (an agent's own subscriber matches its own broadcast key).
pub(crate) fn publisher(session: &Session, key: String) -> Result<Publisher<'static>, TransportError> {
    session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Block)
        .express(true)
        .allowed_destination(Locality::Remote)
        .wait()
        .map_err(|e| middleware(format!("cannot publish on {key}: {e}")))
}

pub(crate) fn put(p: &Publisher<'_>, frame: &[u8]) -> Result<(), TransportError> {
    p.put(frame.to_vec()).wait().map_err(|e| middleware(format!("put on {}: {e}", p.key_expr())))
}

/// The agent id a key's last chunk names (`agent_<j>`), if it is one of the run's.
pub(crate) fn sender_of(key: &str, agents: usize) -> Option<usize> {
    let id = key.rsplit('/').next()?.strip_prefix("agent_")?;
    id.parse::<usize>().ok().filter(|&j| j < agents && id == j.to_string())
}
