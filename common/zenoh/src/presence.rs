//! Who of a run is there: every process's liveliness token (`<p>/alive/<role>/v<version>`), as this
//! process has seen them come and go.

use std::collections::HashMap;
use std::time::Duration;

use zenoh::handlers::FifoChannel;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use s2es_transport::TransportError;

use crate::session::{Inbox, ZenohConfig, middleware};

/// What the liveliness tokens of a run say about a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Seen {
    Alive(u32),
    /// Its token was there and went: the process exited, was killed, or its host is unreachable.
    Gone,
}

/// Every process's liveliness token of the run, as this process has seen them.
pub(crate) struct Presence {
    sub: Inbox,
    prefix: String,
    seen: HashMap<String, Seen>,
    /// The configuration digest each role's token carries.
    configs: HashMap<String, u64>,
    me: String,
    version: u32,
    config: u64,
}

impl Presence {
    /// Watch every token of the run, those already there included.
    pub(crate) fn watch(session: &Session, cfg: &ZenohConfig, me: &str) -> Result<Presence, TransportError> {
        let prefix = cfg.key("alive");
        let sub = session
            .liveliness()
            .declare_subscriber(format!("{prefix}/**"))
            .history(true)
            .with(FifoChannel::new(4 * cfg.agents + 16))
            .wait()
            .map_err(|e| middleware(format!("cannot watch {prefix}: {e}")))?;
        let (seen, configs) = (HashMap::new(), HashMap::new());
        Ok(Presence { sub, prefix, seen, configs, me: me.to_string(), version: cfg.version, config: cfg.config })
    }

    /// This process's own token (`alive/<role>/v<version>/c<config digest>`); declared after everything
    /// else it declared, so a peer that sees it is known to the router with all of its ports.
    pub(crate) fn declare(session: &Session, cfg: &ZenohConfig, me: &str) -> Result<LivelinessToken, TransportError> {
        session
            .liveliness()
            .declare_token(cfg.key(&format!("alive/{me}/v{}/c{:016x}", cfg.version, cfg.config)))
            .wait()
            .map_err(|e| middleware(format!("cannot declare {me}'s token: {e}")))
    }

    fn note(&mut self, s: &Sample) {
        let key = s.key_expr().as_str();
        let Some((role, v)) = key.strip_prefix(&self.prefix).and_then(|r| r.trim_start_matches('/').split_once("/v"))
        else {
            return;
        };
        let (v, config) = v.split_once("/c").map_or((v, None), |(v, c)| (v, u64::from_str_radix(c, 16).ok()));
        let Ok(version) = v.parse::<u32>() else { return };
        if let Some(c) = config {
            self.configs.insert(role.to_string(), c);
        }
        let state = match s.kind() {
            SampleKind::Put if self.seen.get(role) != Some(&Seen::Gone) => Seen::Alive(version),
            _ => Seen::Gone,
        };
        self.seen.insert(role.to_string(), state);
    }

    /// Take in every change so far.
    pub(crate) fn update(&mut self) {
        while let Ok(Some(s)) = self.sub.try_recv() {
            self.note(&s);
        }
    }

    /// Wait up to `d` for a change, then take in every change.
    pub(crate) fn wait(&mut self, d: Duration) {
        if let Ok(Some(s)) = self.sub.recv_timeout(d) {
            self.note(&s);
        }
        self.update();
    }

    pub(crate) fn state(&self, role: &str) -> Option<Seen> {
        self.seen.get(role).copied()
    }

    /// A role that speaks another protocol version, or read another run configuration, is refused,
    /// naming both versions (digests).
    pub(crate) fn check(&self, role: &str) -> Result<(), TransportError> {
        let config = self.configs.get(role).copied();
        match self.state(role) {
            Some(Seen::Alive(v)) if v != self.version => Err(TransportError::Protocol(format!(
                "{role} speaks protocol {v}, {} speaks protocol {}",
                self.me, self.version
            ))),
            Some(Seen::Alive(_)) if config.is_some_and(|c| c != self.config) => Err(TransportError::Protocol(format!(
                "{role} read another configuration than {} (digest {:016x}, {}'s {:016x}): start every process \
                 of the run from the same config.toml",
                self.me,
                config.unwrap_or(0),
                self.me,
                self.config
            ))),
            Some(Seen::Gone) => Err(TransportError::PeerDead { who: role.to_string() }),
            _ => Ok(()),
        }
    }
}
