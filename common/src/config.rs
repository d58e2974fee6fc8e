//! Run configuration: serde + TOML, every field documented, defaults from docs/model.md, and validation
//! that names the field and the reason in one line.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Most tanks a run may have.
pub use crate::messages::MAX_AGENTS;

/// A configuration mistake: which field, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid configuration: {field}: {reason}")]
pub struct ConfigError {
    pub field: String,
    pub reason: String,
}

fn err(field: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError { field: field.to_string(), reason: reason.into() }
}

/// The whole configuration of one run, as written to `config.toml` of the run folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub run: RunConfig,
    pub world: WorldConfig,
    pub learner: LearnerConfig,
    pub transfer: TransferConfig,
    pub etl: EtlConfig,
    pub transport: TransportConfig,
    pub records: RecordsConfig,
    /// Where it was read from, for [`Config::digest`]; never written.
    #[serde(skip)]
    read_from: Source,
}

/// FNV-1a of the `config.toml` bytes a configuration was read from ([`build::from_toml`]). Provenance,
/// not a setting: two configurations of the same settings are equal whatever file each came from.
#[derive(Debug, Clone, Copy, Default)]
struct Source(Option<u64>);

impl PartialEq for Source {
    fn eq(&self, _: &Source) -> bool {
        true
    }
}

/// How the record files are stored (their content is the same either way).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RecordsConfig {
    /// `traffic/agent_<i>.csv`, or gzip-compressed as `traffic/agent_<i>.csv.gz`.
    pub traffic: RecordFormat,
    /// `episodes.csv`, or gzip-compressed as `episodes.csv.gz`.
    pub episodes: RecordFormat,
    /// Each tank also writes `logs/agent_<i>.shares.json`: how many experiences it shared, by how the
    /// shared transition ended (what a `transfer.when` rule picks). Off: the records as ever.
    pub shares: bool,
}

/// A CSV record file as it is, or gzip-compressed (about 18x smaller for the traffic logs, 4-5x for
/// `episodes.csv`, whose elapsed-time column compresses poorly).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum RecordFormat {
    #[default]
    #[serde(rename = "csv")]
    Csv,
    #[serde(rename = "csv.gz")]
    CsvGz,
}

impl RecordFormat {
    /// As the configuration writes it.
    pub fn name(self) -> &'static str {
        match self {
            RecordFormat::Csv => "csv",
            RecordFormat::CsvGz => "csv.gz",
        }
    }

    /// The path of the record file `base` (`….csv`) in this format.
    pub fn path(self, base: &std::path::Path) -> std::path::PathBuf {
        match self {
            RecordFormat::Csv => base.to_path_buf(),
            RecordFormat::CsvGz => {
                let mut p = base.as_os_str().to_owned();
                p.push(".gz");
                p.into()
            }
        }
    }
}

/// eTL action advising (docs/model.md §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EtlConfig {
    /// Probability that an active tank asks its peers before acting.
    pub p_ask: f64,
    /// Probability that a peer answers an inquiry (one forward pass on the asker's observation).
    pub p_ans: f64,
    /// Temperature κ of following advice: P = 1 / (1 + exp(−(Q_adv − Q_own)/κ)).
    pub kappa: f64,
}

impl Default for EtlConfig {
    fn default() -> Self {
        EtlConfig { p_ask: 0.2, p_ans: 1.0, kappa: 0.1 }
    }
}

/// What is run: algorithm, scenario, length, seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Named algorithm (docs/model.md §6).
    pub algo: Algorithm,
    /// Number of tanks, one learner (and, with the process transport, one process) each.
    pub agents: u32,
    /// Number of mines.
    pub bombs: u32,
    /// Side of the square grid.
    pub size: u32,
    /// Steps before an episode is cut; 0 means the spec default: 30, or 50 on grids of side ≥ 25.
    pub max_steps: u32,
    /// Training episodes.
    pub episodes: u32,
    /// Run seed; the world and every agent derive their own seed from it (`derive_seed`).
    pub seed: u64,
    /// Episodes after which every tank saves its network to `checkpoints/agent_<i>/episode_<k>.bin`
    /// (0 = the untrained network); entries beyond `episodes` are ignored, and the final network
    /// (after `episodes`) is always saved too.
    pub checkpoints: Vec<u32>,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            algo: Algorithm::S2esQ,
            agents: 3,
            bombs: 5,
            size: 16,
            max_steps: 0,
            episodes: 30_000,
            seed: 1,
            checkpoints: vec![0, 5_000, 10_000, 30_000],
        }
    }
}

/// Minefield settings (docs/model.md §2, §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// Crashed tanks are seen by the tank sonar (false reproduces the original simulator).
    pub crashed_visible: bool,
    /// `delayed`: 0 until the target; `immediate`: (1 − γ)/(1 + Chebyshev distance) per step.
    pub reward: RewardMode,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig { crashed_visible: true, reward: RewardMode::Delayed }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardMode {
    Delayed,
    Immediate,
}

/// One tank's learner (docs/model.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// SGD learning rate (no momentum).
    pub learning_rate: f64,
    /// Discount γ; also scales the immediate reward.
    pub gamma: f64,
    /// ε at the first episode.
    pub epsilon_start: f64,
    /// ε never falls below this.
    pub epsilon_floor: f64,
    /// ε falls by this after every episode.
    pub epsilon_decay: f64,
    /// Initial weights and biases are uniform in [−init_range, init_range].
    pub init_range: f64,
    /// Bootstrap the target of a timed-out transition from o′ (false: a timeout is terminal, as in MNT).
    pub bootstrap_on_timeout: bool,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        LearnerConfig {
            learning_rate: 0.5,
            gamma: 0.9,
            epsilon_start: 0.5,
            epsilon_floor: 0.005,
            epsilon_decay: 0.0005,
            init_range: 0.5,
            bootstrap_on_timeout: false,
        }
    }
}

/// Knowledge transfer (docs/model.md §6): the named algorithm fixes (shared × learned × when); each choice can
/// be overridden here to build a variant the paper does not name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransferConfig {
    /// Override of what is shared.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shared: Option<Shared>,
    /// Override of how it is learned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned: Option<Learned>,
    /// Override of when it is shared.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub when: Option<When>,
    /// Steepness `a` of the modifying function f (Eq. 7).
    pub a: f64,
    /// Midpoint `b` (episodes) of the modifying function f (Eq. 7).
    pub b: f64,
    /// Entropy threshold H_T of S²ES-H (Eq. 11), in (0, 1].
    pub h_t: f64,
    /// Replay buffer capacity (the -ER ablations).
    pub replay_capacity: u32,
    /// Replay batch size, sampled uniformly with replacement.
    pub replay_batch: u32,
    /// Gradient steps of the replay learner per environment step, each on a batch of its own.
    pub replay_updates: u32,
    /// `when = schedule`: every experience is shared in episodes 0..until (counting from 0), none after.
    pub until: u32,
    /// `when = td-quantile` / `random`: the fraction of own transitions to share, in (0, 1].
    pub bandwidth: f64,
    /// `when = td-quantile`: how many of the tank's last |δ| values the quantile is taken over.
    pub window: u32,
}

impl Default for TransferConfig {
    fn default() -> Self {
        TransferConfig {
            shared: None,
            learned: None,
            when: None,
            a: 0.001,
            b: 5000.0,
            h_t: 0.7,
            replay_capacity: 10_000,
            replay_batch: 32,
            replay_updates: 1,
            until: 5000,
            bandwidth: 0.1,
            window: 1500,
        }
    }
}

/// How the processes talk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransportConfig {
    /// `processes`: one world and N agent processes over iceoryx2; `inproc`: all in one process;
    /// `zenoh`: one world and N agent processes over Zenoh, on one host or several.
    pub kind: TransportKind,
    /// How a process waits for the next message.
    pub wait: WaitMode,
    /// Bound, in ms, on waiting for a peer that is not known alive (dead, gone, or never started); a
    /// dead peer is noticed within ~0.1 s whatever this says.
    pub timeout_ms: u64,
    /// A peer that is alive but silent this long (ms) fails the run, even when shorter than
    /// `timeout_ms`; 0 = wait for a live peer as long as it takes (a tank paused in a debugger).
    pub stall_ms: u64,
    /// Empty world↔agent rounds timed before the first episode: the cost of one round, the floor
    /// under a step (reported in `summary.json` as `probe_round_us`; records are unchanged).
    pub probe_rounds: u32,
    /// Time what each process does (waiting, publishing, draining, learning, acting, records) for
    /// `s2es bench`: the world's split goes to `summary.json`, each tank's to
    /// `logs/agent_<i>.profile.json`. Off by default; the records are the same either way.
    pub profile: bool,
    /// The Zenoh transport's endpoints, mode and key prefix (`kind = "zenoh"` only).
    pub zenoh: ZenohSettings,
}

/// Where the Zenoh transport listens and connects (docs/architecture.md, "Zenoh"). The world is a
/// Zenoh router listening on `listen`; every tank is a Zenoh client of it at `connect`, so discovery
/// never relies on scouting. (Zenoh peers would route knowledge to each other directly, around the
/// router, and lose the order the phases rely on; tanks are therefore clients.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSettings {
    /// The world's endpoint, `tcp/<address>:<port>`; port 0 lets `s2es run` pick a free port on
    /// this machine.
    pub listen: String,
    /// What tanks connect to, `tcp/<host>:<port>`; empty: the listen endpoint on this machine.
    pub connect: String,
    /// Key-expression prefix of the run; empty: derived from the run folder like the iceoryx2
    /// namespace (`s2es run` writes a unique one into `config.toml`, which every host then shares).
    pub prefix: String,
    /// Plain TCP links, for debugging only: anyone who reaches the world's endpoint can then read and
    /// write the run. Off: TLS with mutual authentication, each process holding a certificate of the
    /// run's own authority (`tls/` in the run folder), and the world's router lets each process
    /// publish on its own keys only.
    pub insecure: bool,
}

impl Default for ZenohSettings {
    fn default() -> Self {
        ZenohSettings {
            listen: "tcp/127.0.0.1:0".into(),
            connect: String::new(),
            prefix: String::new(),
            insecure: false,
        }
    }
}

impl ZenohSettings {
    /// The endpoint tanks connect to: `connect`, or `listen` with an unspecified address made local.
    pub fn connect_endpoint(&self) -> String {
        if !self.connect.is_empty() {
            return self.connect.clone();
        }
        self.listen.replacen("/0.0.0.0:", "/127.0.0.1:", 1).replacen("/[::]:", "/[::1]:", 1)
    }

    /// The prefix of a run folder: `s2es/<its iceoryx2 namespace>`, the same for a folder on this host.
    pub fn derived_prefix(run_dir: &std::path::Path) -> String {
        format!("s2es/{}", crate::names::namespace_for(run_dir).trim_end_matches('_'))
    }

    fn validate(&self) -> Result<(), ConfigError> {
        endpoint("transport.zenoh.listen", &self.listen)?;
        if !self.connect.is_empty() {
            endpoint("transport.zenoh.connect", &self.connect)?;
            if self.connect.ends_with(":0") {
                return Err(err("transport.zenoh.connect", "port 0 is not a port a tank can connect to"));
            }
        }
        let p = &self.prefix;
        let chunk_ok = |c: &str| !c.is_empty() && c.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b));
        if !p.is_empty() && !p.split('/').all(chunk_ok) {
            return Err(err(
                "transport.zenoh.prefix",
                format!("`{p}` is not a key prefix: chunks of [A-Za-z0-9_.-] separated by single `/`"),
            ));
        }
        Ok(())
    }
}

/// A TCP endpoint as Zenoh reads it: `tcp/<host>:<port>` (an IPv6 address in brackets).
fn endpoint(field: &str, e: &str) -> Result<(), ConfigError> {
    let bad = |why: &str| err(field, format!("`{e}` is not a Zenoh endpoint ({why}; e.g. tcp/0.0.0.0:7447)"));
    let addr = e.strip_prefix("tcp/").ok_or_else(|| bad("it must start with tcp/"))?;
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| bad("it needs <host>:<port>"))?;
    port.parse::<u16>().map_err(|_| bad("the port must be a number 0-65535"))?;
    let host_ok = match host.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
        Some(v6) => v6.parse::<std::net::Ipv6Addr>().is_ok(),
        None => !host.is_empty() && host.bytes().all(|b| b.is_ascii_alphanumeric() || b"-.".contains(&b)),
    };
    if host_ok { Ok(()) } else { Err(bad("the host must be a name, an IPv4 address or [an IPv6 address]")) }
}

impl Default for TransportConfig {
    fn default() -> Self {
        TransportConfig {
            kind: TransportKind::Iceoryx,
            wait: WaitMode::Yield,
            timeout_ms: 5000,
            // A live but silent peer is bounded too; 0 (wait forever) only when asked for.
            stall_ms: 60_000,
            probe_rounds: 0,
            profile: false,
            zenoh: ZenohSettings::default(),
        }
    }
}

/// What carries a run, named for what it is and written so: `iceoryx2`, `inproc`, `zenoh`. Zenoh runs
/// processes too, so iceoryx2's old word `processes` is only read, as an alias, and folders and study
/// trees written with it stay readable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TransportKind {
    /// One world and N agent processes on this host over iceoryx2 shared memory.
    #[serde(rename = "iceoryx2", alias = "processes")]
    Iceoryx,
    /// World and every tank in one process over the in-memory bus.
    #[serde(rename = "inproc")]
    InProcess,
    /// One world and N agent processes over Zenoh (TCP): tanks may live on other hosts.
    #[serde(rename = "zenoh")]
    Zenoh,
}

impl TransportKind {
    /// Whether this build has the transport: the one place that says a build has no Zenoh.
    pub fn built(self) -> Result<(), &'static str> {
        match self {
            TransportKind::Zenoh if !cfg!(feature = "zenoh") => {
                Err("this build has no Zenoh transport (build with --features zenoh)")
            }
            _ => Ok(()),
        }
    }

    /// iceoryx2's word before it was named: read, never written.
    pub const OLD_ICEORYX2: &'static str = "processes";

    /// A transport's word as records carry it now: `processes` read as `iceoryx2`, any other kept.
    pub fn normalized(word: &str) -> String {
        word.parse::<TransportKind>().map_or_else(|_| word.to_string(), |k| k.name().to_string())
    }

    /// The word users type and records carry (`transport.kind`, `summary.json`).
    pub const fn name(self) -> &'static str {
        match self {
            TransportKind::Iceoryx => "iceoryx2",
            TransportKind::InProcess => "inproc",
            TransportKind::Zenoh => "zenoh",
        }
    }
}

impl std::str::FromStr for TransportKind {
    type Err = String;
    /// By the word users type (`TransportKind::name`), or iceoryx2's old `processes`.
    fn from_str(s: &str) -> Result<TransportKind, String> {
        if s == TransportKind::OLD_ICEORYX2 {
            return Ok(TransportKind::Iceoryx);
        }
        [TransportKind::Iceoryx, TransportKind::InProcess, TransportKind::Zenoh]
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("`{s}` is not a transport (iceoryx2, inproc, zenoh)"))
    }
}

/// Wait strategies (docs/architecture.md, "iceoryx2").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaitMode {
    /// Busy-spin; collapses once processes outnumber cores.
    Spin,
    /// Poll and `sched_yield`.
    Yield,
    /// Timed event waits on an iceoryx2 listener.
    Event,
    /// Yield-poll for a short while, then timed event waits.
    Hybrid,
}

/// The names users type (docs/model.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Algorithm {
    #[serde(rename = "iql")]
    Iql,
    #[serde(rename = "s2es-q")]
    S2esQ,
    #[serde(rename = "s2es-h")]
    S2esH,
    #[serde(rename = "es-aexp-sync-all")]
    EsAexpSyncAll,
    #[serde(rename = "es-exp-sync")]
    EsExpSync,
    #[serde(rename = "es-aexp-er")]
    EsAexpEr,
    #[serde(rename = "es-exp-er")]
    EsExpEr,
    #[serde(rename = "etl")]
    Etl,
    #[serde(rename = "episode-sharing")]
    EpisodeSharing,
}

impl Algorithm {
    pub const ALL: [Algorithm; 9] = [
        Algorithm::Iql,
        Algorithm::S2esQ,
        Algorithm::S2esH,
        Algorithm::EsAexpSyncAll,
        Algorithm::EsExpSync,
        Algorithm::EsAexpEr,
        Algorithm::EsExpEr,
        Algorithm::Etl,
        Algorithm::EpisodeSharing,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Iql => "iql",
            Algorithm::S2esQ => "s2es-q",
            Algorithm::S2esH => "s2es-h",
            Algorithm::EsAexpSyncAll => "es-aexp-sync-all",
            Algorithm::EsExpSync => "es-exp-sync",
            Algorithm::EsAexpEr => "es-aexp-er",
            Algorithm::EsExpEr => "es-exp-er",
            Algorithm::Etl => "etl",
            Algorithm::EpisodeSharing => "episode-sharing",
        }
    }

    /// The (shared × learned × when) the name stands for (docs/model.md §6 table).
    pub fn transfer(self) -> Transfer {
        use {Learned::*, Shared::*, When::*};
        let (shared, learned, when) = match self {
            Algorithm::Iql => (Nothing, Synchronized, Always),
            Algorithm::S2esQ => (Augmented, Synchronized, QTrigger),
            Algorithm::S2esH => (Augmented, Synchronized, EntropyTrigger),
            Algorithm::EsAexpSyncAll => (Augmented, Synchronized, Always),
            Algorithm::EsExpSync => (Regular, Synchronized, Always),
            Algorithm::EsAexpEr => (Augmented, Replay, Always),
            Algorithm::EsExpEr => (Regular, Replay, Always),
            // The two separate strategies learn online from their own transitions; what they share
            // travels apart (advice, episodes).
            Algorithm::Etl | Algorithm::EpisodeSharing => (Nothing, Synchronized, Always),
        };
        Transfer { shared, learned, when }
    }
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Algorithm {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, ConfigError> {
        Algorithm::ALL.into_iter().find(|a| a.name() == s).ok_or_else(|| {
            let known: Vec<_> = Algorithm::ALL.iter().map(|a| a.name()).collect();
            err("run.algo", format!("unknown algorithm `{s}` (known: {})", known.join(", ")))
        })
    }
}

/// What is shared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shared {
    Nothing,
    /// ⟨o, u, r, o′, valid(o′), terminal⟩: the receiver computes y.
    Regular,
    /// ⟨o, u, y⟩ (+ Q): the receiver trains on y as given.
    Augmented,
}

/// How it is learned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Learned {
    /// Batch = this step's own + received experiences, then cleared.
    Synchronized,
    /// FIFO buffer, uniformly sampled batches.
    Replay,
}

/// When it is shared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum When {
    Always,
    /// Eq. 8.
    QTrigger,
    /// Eqs. 9–11.
    EntropyTrigger,
    /// Content-blind baseline: everything before episode `transfer.until`, nothing after.
    Schedule,
    /// SUPER's rule: |δ| above the (1 − `transfer.bandwidth`) quantile of the last `transfer.window`.
    TdQuantile,
    /// Content-blind, rate-matched: each own transition with probability `transfer.bandwidth`.
    Random,
}

/// The three choices that configure the one learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transfer {
    pub shared: Shared,
    pub learned: Learned,
    pub when: When,
}

impl Transfer {
    /// Whether a step needs the share and learn phases (otherwise one round per step).
    pub fn shares(&self) -> bool {
        self.shared != Shared::Nothing
    }
}

/// `when = td-quantile` shares every transition while its window holds fewer |δ| values than this.
pub const TD_WARMUP: u32 = 10;
/// Longest `transfer.window`: the quantile costs O(window) per own transition.
pub const MAX_TD_WINDOW: u32 = 100_000;

/// Longest episode: the world and every tank hold an episode's steps in memory.
pub const MAX_STEPS: u32 = 100_000;
/// Largest `learner.init_range` and `learner.learning_rate`: beyond them the network's sums leave
/// f32's range within a few updates, so the run could only end in NaN.
pub const MAX_INIT_RANGE: f64 = 10.0;
pub const MAX_LEARNING_RATE: f64 = 10.0;
/// Most replay gradient steps per environment step: beyond it a run of the study would take days.
pub const MAX_REPLAY_UPDATES: u32 = 64;
/// Shared memory the episode service of episode sharing may take (every tank publishes slices of
/// `max_steps` transitions into every peer's queue), so a run that cannot allocate it is refused.
pub const MAX_EPISODE_SEGMENTS_BYTES: u64 = 1 << 30;

/// The spec's episode length on a grid of side `size`: 30 steps, or 50 from side 25 on.
pub fn default_max_steps(size: u32) -> u32 {
    if size >= 25 { 50 } else { 30 }
}

impl Config {
    /// The digest every process of a run announces, so that one which read another `config.toml` than
    /// its peers is refused before the run starts: FNV-1a of the bytes of the file it was read from, which
    /// a tank in any language computes from the file it read (docs/protocol.md §3.4). One built otherwise
    /// has the digest of the file `s2es run` writes for it ([`build::to_toml`]).
    pub fn digest(&self) -> u64 {
        self.read_from.0.unwrap_or_else(|| crate::digest::fnv1a(build::to_toml(self).as_bytes()))
    }

    /// The sections of a configuration file, in the order `config.toml` writes them; for help texts
    /// that must name every one.
    pub fn sections() -> Vec<String> {
        build::to_toml(&Config::default())
            .lines()
            .filter_map(|l| l.strip_prefix('[')?.strip_suffix(']'))
            .filter(|s| !s.contains('.'))
            .map(String::from)
            .collect()
    }

    /// The learner's (shared × learned × when): the algorithm's, with any override applied.
    pub fn transfer(&self) -> Transfer {
        let named = self.run.algo.transfer();
        Transfer {
            shared: self.transfer.shared.unwrap_or(named.shared),
            learned: self.transfer.learned.unwrap_or(named.learned),
            when: self.transfer.when.unwrap_or(named.when),
        }
    }

    /// eTL: tanks ask for and give action advice before acting.
    pub fn advising(&self) -> bool {
        self.run.algo == Algorithm::Etl
    }

    /// Episode sharing: successful tanks publish their episode at its end.
    pub fn episode_sharing(&self) -> bool {
        self.run.algo == Algorithm::EpisodeSharing
    }

    /// `max_steps` with the spec default applied.
    pub fn max_steps(&self) -> u32 {
        match self.run.max_steps {
            0 => default_max_steps(self.run.size),
            m => m,
        }
    }

    /// The episodes after which policies are saved: `run.checkpoints` within the run, plus the last,
    /// sorted and without repeats.
    pub fn checkpoint_episodes(&self) -> Vec<u32> {
        let mut k: Vec<u32> = self.run.checkpoints.iter().copied().filter(|&k| k <= self.run.episodes).collect();
        k.push(self.run.episodes);
        k.sort_unstable();
        k.dedup();
        k
    }

    /// Shared memory of the episode service, roughly: every tank's publisher holds a slice of
    /// `max_steps` transitions for each slot of every peer's queue.
    pub fn episode_segments_bytes(&self) -> u64 {
        let n = self.run.agents as u64;
        let slots = n * crate::names::DEFAULT_KNOWLEDGE_PER_PHASE as u64 + 3;
        n * slots * self.max_steps() as u64 * std::mem::size_of::<crate::messages::RegularExperience>() as u64
    }

    /// Fill in derived defaults so `config.toml` states everything the run used.
    pub fn resolved(mut self) -> Config {
        self.run.max_steps = self.max_steps();
        self
    }

    /// Every semantic rule; the first broken one is reported.
    // Long on purpose: one rule after another, each a line or two, in the order docs/model.md lists them.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.run;
        if r.agents == 0 {
            return Err(err("run.agents", "must be at least 1"));
        }
        if r.agents > MAX_AGENTS {
            return Err(err("run.agents", format!("at most {MAX_AGENTS} tanks are supported, got {}", r.agents)));
        }
        if r.size < 2 {
            return Err(err("run.size", format!("must be at least 2, got {}", r.size)));
        }
        if r.size > 1024 {
            return Err(err("run.size", format!("must be at most 1024, got {}", r.size)));
        }
        let cells = r.size as u64 * r.size as u64;
        let needed = r.agents as u64 + r.bombs as u64 + 1;
        if needed > cells {
            return Err(err(
                "run.bombs",
                format!(
                    "{} tanks + {} mines + 1 target need {needed} cells, the {size}x{size} grid has {cells}",
                    r.agents,
                    r.bombs,
                    size = r.size
                ),
            ));
        }
        if r.episodes == 0 {
            return Err(err("run.episodes", "must be at least 1"));
        }
        if self.max_steps() > MAX_STEPS {
            return Err(err("run.max_steps", format!("must be at most {MAX_STEPS}, got {}", r.max_steps)));
        }
        if self.episode_sharing() && self.episode_segments_bytes() > MAX_EPISODE_SEGMENTS_BYTES {
            return Err(err(
                "run.max_steps",
                format!(
                    "episode sharing of {} tanks with {} steps needs {} MiB of shared memory, more than {} MiB",
                    r.agents,
                    self.max_steps(),
                    self.episode_segments_bytes() >> 20,
                    MAX_EPISODE_SEGMENTS_BYTES >> 20
                ),
            ));
        }
        let l = &self.learner;
        unit("learner.epsilon_start", l.epsilon_start)?;
        unit("learner.epsilon_floor", l.epsilon_floor)?;
        unit("learner.epsilon_decay", l.epsilon_decay)?;
        if !(l.learning_rate > 0.0 && l.learning_rate <= MAX_LEARNING_RATE) {
            return Err(err(
                "learner.learning_rate",
                format!("must be in (0, {MAX_LEARNING_RATE}], got {}", l.learning_rate),
            ));
        }
        if !(0.0..1.0).contains(&l.gamma) {
            return Err(err("learner.gamma", format!("must be in [0, 1), got {}", l.gamma)));
        }
        if !(l.init_range > 0.0 && l.init_range <= MAX_INIT_RANGE) {
            return Err(err("learner.init_range", format!("must be in (0, {MAX_INIT_RANGE}], got {}", l.init_range)));
        }
        let t = &self.transfer;
        if !(t.a > 0.0 && t.a.is_finite()) {
            return Err(err("transfer.a", format!("must be > 0, got {}", t.a)));
        }
        if !(t.b > 0.0 && t.b.is_finite()) {
            return Err(err("transfer.b", format!("must be > 0, got {}", t.b)));
        }
        if !(t.h_t > 0.0 && t.h_t <= 1.0) {
            return Err(err("transfer.h_t", format!("must be in (0, 1], got {}", t.h_t)));
        }
        if !(t.bandwidth > 0.0 && t.bandwidth <= 1.0) {
            return Err(err("transfer.bandwidth", format!("must be in (0, 1], got {}", t.bandwidth)));
        }
        if !(TD_WARMUP..=MAX_TD_WINDOW).contains(&t.window) {
            return Err(err(
                "transfer.window",
                format!(
                    "must be in {TD_WARMUP}..={MAX_TD_WINDOW} (the warm-up is {TD_WARMUP} values), got {}",
                    t.window
                ),
            ));
        }
        if t.replay_batch == 0 {
            return Err(err("transfer.replay_batch", "must be at least 1"));
        }
        if !(1..=MAX_REPLAY_UPDATES).contains(&t.replay_updates) {
            return Err(err(
                "transfer.replay_updates",
                format!("must be in 1..={MAX_REPLAY_UPDATES}, got {}", t.replay_updates),
            ));
        }
        if t.replay_capacity < t.replay_batch {
            return Err(err(
                "transfer.replay_capacity",
                format!("must hold at least one batch ({}), got {}", t.replay_batch, t.replay_capacity),
            ));
        }
        let tr = self.transfer();
        if tr.shared == Shared::Nothing && tr.learned == Learned::Replay {
            return Err(err(
                "transfer.learned",
                "replay needs something shared; use `synchronized` with nothing shared",
            ));
        }
        if t.replay_updates != 1 && tr.learned != Learned::Replay {
            return Err(err(
                "transfer.replay_updates",
                "only the replay learner takes several steps per environment step; set transfer.learned = \"replay\"",
            ));
        }
        if tr.when == When::QTrigger && tr.shared != Shared::Augmented {
            return Err(err(
                "transfer.when",
                "the Q trigger compares the Q carried by augmented experience; set transfer.shared = \"augmented\"",
            ));
        }
        unit("etl.p_ask", self.etl.p_ask)?;
        unit("etl.p_ans", self.etl.p_ans)?;
        if !(self.etl.kappa > 0.0 && self.etl.kappa.is_finite()) {
            return Err(err("etl.kappa", format!("must be > 0, got {}", self.etl.kappa)));
        }
        if (self.advising() || self.episode_sharing()) && tr != self.run.algo.transfer() {
            return Err(err(
                "transfer",
                format!(
                    "{} is a strategy of its own; transfer.shared/learned/when cannot be combined with it",
                    self.run.algo
                ),
            ));
        }
        if self.transport.timeout_ms == 0 {
            return Err(err("transport.timeout_ms", "must be at least 1"));
        }
        if self.transport.kind == TransportKind::Zenoh {
            self.transport.kind.built().map_err(|why| err("transport.kind", why))?;
            self.transport.zenoh.validate()?;
        }
        Ok(())
    }
}

fn unit(field: &str, v: f64) -> Result<(), ConfigError> {
    if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(err(field, format!("must be in [0, 1], got {v}"))) }
}

/// Seed of one role of a run (splitmix64 of the run seed and the role), so every process seeds itself
/// from the run seed alone and no two roles share a stream.
pub fn derive_seed(run_seed: u64, role: Role) -> u64 {
    let tag = match role {
        Role::World => 0x5752_4c44,
        Role::Agent(i) => 0x4147_0000 + i as u64,
    };
    let mut z = run_seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Who a process is within a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    World,
    Agent(usize),
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::World => f.write_str(crate::names::WORLD),
            Role::Agent(i) => crate::names::Tank(*i).fmt(f),
        }
    }
}

/// Building a configuration from defaults, a file and `key=value` overrides, checking every key.
pub mod build {
    use super::*;
    use crate::bounded::{self, MAX_CONFIG_BYTES};
    use toml::{Table, Value};

    /// The `s2es run` flags that set a configuration key, as the command line gives them and as a sweep
    /// sets every one of them in each of its runs; `None` leaves the key to the file or the defaults.
    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct RunFlags {
        pub algo: Option<String>,
        pub agents: Option<u32>,
        pub bombs: Option<u32>,
        pub size: Option<u32>,
        pub max_steps: Option<u32>,
        pub episodes: Option<u32>,
        pub seed: Option<u64>,
        pub transport: Option<String>,
    }

    impl RunFlags {
        /// The keys the flags set, which a sweep's `--set` may not override (its grid names the run).
        pub const KEYS: [&'static str; 8] = [
            "run.algo",
            "run.agents",
            "run.bombs",
            "run.size",
            "run.max_steps",
            "run.episodes",
            "run.seed",
            "transport.kind",
        ];

        /// Each flag that is set: its key, its `s2es run` flag and its value, in the order `s2es run`
        /// applies them. Every field is named beside its key, so no table can fall out of step with it.
        pub fn entries(&self) -> Vec<(&'static str, &'static str, Value)> {
            let text = |v: &Option<String>| v.clone().map(Value::String);
            let int = |v: Option<u32>| v.map(|v| Value::Integer(v.into()));
            let all = [
                ("run.algo", "--algo", text(&self.algo)),
                ("run.agents", "--agents", int(self.agents)),
                ("run.bombs", "--bombs", int(self.bombs)),
                ("run.size", "--size", int(self.size)),
                ("run.max_steps", "--max-steps", int(self.max_steps)),
                ("run.episodes", "--episodes", int(self.episodes)),
                // TOML's integers are i64: a larger seed goes as its digits (`configure` refuses it).
                (
                    "run.seed",
                    "--seed",
                    self.seed.map(|v| i64::try_from(v).map_or(Value::String(v.to_string()), Value::Integer)),
                ),
                ("transport.kind", "--transport", text(&self.transport)),
            ];
            all.into_iter().filter_map(|(k, f, v)| v.map(|v| (k, f, v))).collect()
        }

        /// The `s2es run` arguments that give these flags (`--algo s2es-q --agents 3 …`).
        pub fn args(&self) -> Vec<String> {
            let mut out = Vec::new();
            for (_, flag, value) in self.entries() {
                out.push(flag.to_string());
                out.push(match value {
                    Value::String(s) => s,
                    v => v.to_string(),
                });
            }
            out
        }

        /// A run's configuration, the one way `s2es run` and a sweep assemble it: `base` (the defaults,
        /// or a sweep's with its records' format), then the file, then these flags, then each `key=value`
        /// of `sets` in order.
        pub fn configure<S: AsRef<str>>(
            &self,
            mut base: ConfigBuilder,
            file: Option<&std::path::Path>,
            sets: impl IntoIterator<Item = S>,
        ) -> Result<Config, ConfigError> {
            if let Some(seed) = self.seed.filter(|&s| i64::try_from(s).is_err()) {
                return Err(err("run.seed", format!("{seed} is beyond a TOML integer (at most {})", i64::MAX)));
            }
            if let Some(path) = file {
                base.merge_file(path)?;
            }
            for (key, _, value) in self.entries() {
                base.set_value(key, value)?;
            }
            for s in sets {
                base.set(s.as_ref())?;
            }
            base.build()
        }
    }

    /// Starts from the defaults.
    pub struct ConfigBuilder {
        table: Table,
        schema: Table,
    }

    impl Default for ConfigBuilder {
        fn default() -> Self {
            Self::new()
        }
    }

    impl ConfigBuilder {
        pub fn new() -> ConfigBuilder {
            let table = Table::try_from(Config::default()).expect("defaults serialize");
            let mut full = Config::default();
            full.transfer.shared = Some(Shared::Nothing);
            full.transfer.learned = Some(Learned::Synchronized);
            full.transfer.when = Some(When::Always);
            let schema = Table::try_from(full).expect("defaults serialize");
            ConfigBuilder { table, schema }
        }

        /// Every key a configuration may set, dotted (`transport.zenoh.insecure`), sorted: the
        /// configuration's own list, which the README's table is checked against.
        pub fn keys(&self) -> Vec<String> {
            fn walk(t: &Table, prefix: &str, out: &mut Vec<String>) {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    match v {
                        Value::Table(t) => walk(t, &key, out),
                        _ => out.push(key),
                    }
                }
            }
            let mut out = Vec::new();
            walk(&self.schema, "", &mut out);
            out.sort();
            out
        }

        /// Merge a TOML document (a config file, or a resolved `config.toml`).
        pub fn merge_toml(&mut self, text: &str, origin: &str) -> Result<(), ConfigError> {
            let doc: Table = text.parse().map_err(|e: toml::de::Error| {
                let line = e.span().map(|s| text[..s.start].lines().count().max(1)).unwrap_or(0);
                err(origin, format!("line {line}: {}", one_line(e.message())))
            })?;
            for (section, body) in doc {
                let Value::Table(body) = body else {
                    return Err(err(&section, "expected a [section] table"));
                };
                for (key, value) in body {
                    self.merge_value(&format!("{section}.{key}"), value)?;
                }
            }
            Ok(())
        }

        /// A sub-table of a section (`[transport.zenoh]`) is merged key by key, so its other keys
        /// keep their values and a wrong one is named in full.
        fn merge_value(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
            match value {
                Value::Table(t) if matches!(self.template(key), Ok(Value::Table(_))) => {
                    t.into_iter().try_for_each(|(k, v)| self.merge_value(&format!("{key}.{k}"), v))
                }
                v => self.set_value(key, v),
            }
        }

        /// The default value of a key (`section.field` or `section.table.field`): its type.
        fn template(&self, key: &str) -> Result<&Value, ConfigError> {
            let (section, field) =
                key.split_once('.').ok_or_else(|| err(key, "unknown key (keys are section.field, e.g. run.agents)"))?;
            let mut at = self.schema.get(section).ok_or_else(|| err(key, format!("unknown section `{section}`")))?;
            for part in field.split('.') {
                at = at.as_table().and_then(|t| t.get(part)).ok_or_else(|| err(key, "unknown key"))?;
            }
            Ok(at)
        }

        /// Merge a configuration file (`--config`); one larger than [`MAX_CONFIG_BYTES`] is refused
        /// unread, since `/dev/zero` or a wrong path would otherwise be read without end.
        pub fn merge_file(&mut self, path: &std::path::Path) -> Result<(), ConfigError> {
            let origin = path.display().to_string();
            let text = bounded::read_to_string(path, MAX_CONFIG_BYTES, "configuration file")
                .map_err(|e| err(&origin, e.to_string()))?;
            self.merge_toml(&text, &origin)
        }

        /// Apply one `section.key=value` override; the value is read as TOML, or as a bare string.
        pub fn set(&mut self, assignment: &str) -> Result<(), ConfigError> {
            let (key, raw) = assignment
                .split_once('=')
                .ok_or_else(|| err(assignment, "expected key=value, e.g. learner.gamma=0.95"))?;
            let key = key.trim();
            let raw = raw.trim();
            let value = format!("v = {raw}")
                .parse::<Table>()
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| Value::String(raw.to_string()));
            self.set_value(key, value)
        }

        /// Set a key to a typed value (used for the CLI's own flags).
        pub fn set_value(&mut self, key: &str, value: Value) -> Result<(), ConfigError> {
            let template = self.template(key)?;
            let value = match (template, value) {
                (Value::Float(_), Value::Integer(i)) => Value::Float(i as f64),
                (_, v) => v,
            };
            if template.type_str() != value.type_str() {
                return Err(err(key, format!("expected a {}, got a {}", template.type_str(), value.type_str())));
            }
            // Type and variant check now, so the error names the key.
            let mut probe = Table::try_from(Config::default()).expect("defaults serialize");
            insert(&mut probe, key, value.clone());
            Config::deserialize(probe).map_err(|e| err(key, one_line(&e.to_string())))?;
            insert(&mut self.table, key, value);
            Ok(())
        }

        /// A key's value as set so far (typed as the configuration holds it: integers given for
        /// floats are floats), or None for an unknown key or an unset override.
        pub fn value(&self, key: &str) -> Option<&Value> {
            let (section, field) = key.split_once('.')?;
            self.table.get(section)?.get(field)
        }

        /// The resolved, validated configuration.
        pub fn build(self) -> Result<Config, ConfigError> {
            let cfg = Config::deserialize(self.table).map_err(|e| err("config", one_line(&e.to_string())))?;
            cfg.validate()?;
            Ok(cfg.resolved())
        }
    }

    /// Set `a.b(.c)` in a table of tables, making the tables on the way.
    fn insert(table: &mut Table, key: &str, value: Value) {
        let mut parts: Vec<&str> = key.split('.').collect();
        let leaf = parts.pop().unwrap_or(key);
        let mut at = table;
        for p in parts {
            let next = at.entry(p).or_insert_with(|| Value::Table(Table::new()));
            if !next.is_table() {
                *next = Value::Table(Table::new());
            }
            at = next.as_table_mut().expect("made a table just above");
        }
        at.insert(leaf.to_string(), value);
    }

    fn one_line(s: &str) -> String {
        s.split_whitespace().collect::<Vec<_>>().join(" ")
    }

    /// The resolved configuration as `config.toml` text.
    pub fn to_toml(cfg: &Config) -> String {
        toml::to_string(cfg).expect("configuration serializes")
    }

    /// The resolved configuration of a run folder (the world and agent processes start from it).
    pub fn from_run_dir(run_dir: &std::path::Path) -> Result<Config, ConfigError> {
        let path = run_dir.join(crate::files::CONFIG);
        let origin = path.display().to_string();
        let text = bounded::read_to_string(&path, MAX_CONFIG_BYTES, "configuration file").map_err(|e| {
            err(&origin, format!("cannot read it: {e} (prepare the folder with `s2es run ... --prepare-only`)"))
        })?;
        from_toml(&text, &origin)
    }

    /// Read a resolved `config.toml` back (the agent and world binaries start from it).
    pub fn from_toml(text: &str, origin: &str) -> Result<Config, ConfigError> {
        let mut b = ConfigBuilder::new();
        b.merge_toml(text, origin)?;
        Ok(Config { read_from: Source(Some(crate::digest::fnv1a(text.as_bytes()))), ..b.build()? })
    }
}

#[cfg(test)]
mod tests {
    use super::build::*;
    use super::*;

    #[test]
    fn run_flags_set_their_keys_give_their_arguments_and_rank_below_sets() {
        let flags = RunFlags {
            algo: Some("iql".into()),
            agents: Some(5),
            bombs: Some(10),
            size: Some(20),
            max_steps: Some(40),
            episodes: Some(7),
            seed: Some(9),
            transport: Some("inproc".into()),
        };
        let keys: Vec<&str> = flags.entries().iter().map(|(k, _, _)| *k).collect();
        assert_eq!(keys, RunFlags::KEYS);
        let sets = ["run.bombs=3"];
        let c = flags.configure(ConfigBuilder::new(), None, sets).unwrap();
        assert_eq!((c.run.algo.name(), c.run.agents, c.run.bombs, c.run.size), ("iql", 5, 3, 20));
        assert_eq!((c.run.max_steps, c.run.episodes, c.run.seed), (40, 7, 9));
        assert_eq!(c.transport.kind, TransportKind::InProcess);
        let args = flags.args();
        assert_eq!(&args[..4], ["--algo", "iql", "--agents", "5"]);
        assert_eq!(&args[args.len() - 2..], ["--transport", "inproc"]);
        assert!(RunFlags::default().args().is_empty());
        let big = RunFlags { seed: Some(u64::MAX), ..RunFlags::default() };
        let e = big.configure(ConfigBuilder::new(), None, [""; 0]).unwrap_err().to_string();
        assert!(e.contains("run.seed") && e.contains(&u64::MAX.to_string()), "{e}");
    }

    #[test]
    fn iceoryx2_is_written_so_and_its_old_word_still_read() {
        for word in ["iceoryx2", "processes"] {
            let c = with(&[&format!("transport.kind={word}")]).unwrap();
            assert_eq!(c.transport.kind, TransportKind::Iceoryx, "{word}");
            assert_eq!(word.parse::<TransportKind>(), Ok(TransportKind::Iceoryx));
            let file = build::from_toml(&format!("[transport]\nkind = \"{word}\"\n"), "config.toml").unwrap();
            assert_eq!(file.transport.kind, TransportKind::Iceoryx, "{word} in a file");
        }
        let written = toml::to_string(&with(&["transport.kind=processes"]).unwrap()).unwrap();
        assert!(written.contains("kind = \"iceoryx2\"") && !written.contains("processes"), "{written}");
        assert_eq!(TransportKind::normalized("processes"), "iceoryx2");
        assert_eq!(TransportKind::normalized("carrier pigeon"), "carrier pigeon");
    }

    fn with(sets: &[&str]) -> Result<Config, ConfigError> {
        let mut b = ConfigBuilder::new();
        for s in sets {
            b.set(s)?;
        }
        b.build()
    }

    #[test]
    fn defaults_are_the_spec() {
        let c = with(&[]).unwrap();
        assert_eq!(c.max_steps(), 30);
        assert_eq!(c.learner.learning_rate, 0.5);
        assert_eq!(c.transfer.h_t, 0.7);
        assert_eq!(with(&["run.size=25"]).unwrap().run.max_steps, 50);
    }

    #[test]
    fn every_bad_field_is_named() {
        let cases: &[(&str, &str)] = &[
            ("run.agents=0", "run.agents"),
            ("run.agents=257", "run.agents"),
            ("run.size=1", "run.size"),
            ("run.episodes=0", "run.episodes"),
            ("learner.epsilon_start=1.5", "learner.epsilon_start"),
            ("learner.epsilon_floor=-0.1", "learner.epsilon_floor"),
            ("transfer.a=0", "transfer.a"),
            ("transfer.b=-1", "transfer.b"),
            ("transfer.h_t=0", "transfer.h_t"),
            ("transfer.h_t=1.1", "transfer.h_t"),
            ("transfer.replay_updates=0", "transfer.replay_updates"),
            ("transfer.replay_updates=2", "transfer.replay_updates"),
            ("transfer.until=-1", "transfer.until"),
            ("transfer.bandwidth=0", "transfer.bandwidth"),
            ("transfer.bandwidth=1.5", "transfer.bandwidth"),
            ("transfer.bandwidth=nan", "transfer.bandwidth"),
            ("transfer.window=9", "transfer.window"),
            ("transfer.window=100001", "transfer.window"),
            ("transfer.when=sometimes", "transfer.when"),
            ("etl.p_ask=2", "etl.p_ask"),
            ("etl.kappa=0", "etl.kappa"),
            ("run.algo=bogus", "run.algo"),
            ("learner.bogus=1", "learner.bogus"),
            ("bogus.key=1", "bogus.key"),
            ("run.agents=many", "run.agents"),
            ("records.traffic=zip", "records.traffic"),
            ("records.traffic=1", "records.traffic"),
        ];
        for (set, field) in cases {
            let e = with(&[set]).unwrap_err();
            assert_eq!(&e.field, field, "{set}: {e}");
            assert!(!e.to_string().contains('\n'));
        }
        let e = with(&["run.size=3", "run.agents=4", "run.bombs=5"]).unwrap_err();
        assert_eq!(e.field, "run.bombs");
        assert!(e.reason.ends_with("need 10 cells, the 3x3 grid has 9"), "{e}");
    }

    #[test]
    fn values_that_cannot_run_are_refused() {
        let cases: &[(&[&str], &str)] = &[
            (&["learner.init_range=1e39"], "learner.init_range"),
            (&["learner.init_range=inf"], "learner.init_range"),
            (&["learner.learning_rate=1e30"], "learner.learning_rate"),
            (&["learner.learning_rate=nan"], "learner.learning_rate"),
            (&["run.max_steps=4294967295"], "run.max_steps"),
            (&["run.algo=episode-sharing", "run.agents=64", "run.max_steps=100000"], "run.max_steps"),
        ];
        for (sets, field) in cases {
            let e = with(sets).unwrap_err();
            assert_eq!(&e.field, field, "{sets:?}: {e}");
        }
        assert!(with(&["learner.init_range=10", "learner.learning_rate=10", "run.max_steps=100000"]).is_ok());
        assert!(with(&["run.algo=episode-sharing", "run.agents=30", "run.size=25"]).is_ok());
        assert!(with(&["run.agents=256", "run.size=32"]).is_ok(), "the protocol holds 256 tanks");
    }

    #[test]
    fn sections_are_those_of_the_struct() {
        assert_eq!(Config::sections(), ["run", "world", "learner", "transfer", "etl", "transport", "records"]);
    }

    #[test]
    fn resolved_config_round_trips() {
        let sets =
            ["run.algo=es-exp-er", "transfer.b=100", "run.seed=7", "records.traffic=csv.gz", "records.episodes=csv.gz"];
        let c = with(&sets).unwrap();
        let back = from_toml(&to_toml(&c), "config.toml").unwrap();
        assert_eq!(c, back);
        assert_eq!((back.records.traffic, back.records.episodes), (RecordFormat::CsvGz, RecordFormat::CsvGz));
        // A config.toml written before the settings existed reads as plain CSV.
        let old = to_toml(&c).replace("[records]\ntraffic = \"csv.gz\"\nepisodes = \"csv.gz\"\nshares = false\n", "");
        assert!(!old.contains("[records]"), "{old}");
        let old = from_toml(&old, "config.toml").unwrap().records;
        assert_eq!((old.traffic, old.episodes), (RecordFormat::Csv, RecordFormat::Csv));
        assert_eq!(c.transfer().learned, Learned::Replay);
    }

    #[test]
    fn the_digest_is_fnv1a_of_the_bytes_read() {
        let c = with(&["run.agents=3"]).unwrap();
        let text = to_toml(&c);
        assert_eq!(c.digest(), crate::digest::fnv1a(text.as_bytes()), "built: the digest of the file s2es writes");
        assert_eq!(from_toml(&text, "config.toml").unwrap().digest(), c.digest());
        // Edited by hand: the same settings, the digest of the bytes as they are.
        let edited = format!("# by hand\n{text}");
        let read = from_toml(&edited, "config.toml").unwrap();
        assert_eq!(read, c);
        assert_eq!(read.digest(), crate::digest::fnv1a(edited.as_bytes()));
    }

    #[test]
    fn checkpoints_default_to_the_paper_and_the_last_episode() {
        assert_eq!(with(&[]).unwrap().checkpoint_episodes(), vec![0, 5_000, 10_000, 30_000]);
        assert_eq!(with(&["run.episodes=12000"]).unwrap().checkpoint_episodes(), vec![0, 5_000, 10_000, 12_000]);
        let c = with(&["run.episodes=50", "run.checkpoints=[20, 10, 10, 99]"]).unwrap();
        assert_eq!(c.checkpoint_episodes(), vec![10, 20, 50]);
        assert_eq!(from_toml(&to_toml(&c), "config.toml").unwrap(), c);
        assert_eq!(with(&["run.checkpoints=[]"]).unwrap().checkpoint_episodes(), vec![30_000]);
        assert_eq!(with(&["run.checkpoints=5"]).unwrap_err().field, "run.checkpoints");
        assert_eq!(with(&["run.checkpoints=[\"a\"]"]).unwrap_err().field, "run.checkpoints");
    }

    #[test]
    #[cfg(feature = "zenoh")]
    fn zenoh_settings_are_nested_keys_checked_only_for_zenoh() {
        let c = with(&["transport.kind=zenoh", "transport.zenoh.listen=tcp/0.0.0.0:7447"]).unwrap();
        assert_eq!(c.transport.zenoh.listen, "tcp/0.0.0.0:7447");
        assert_eq!(c.transport.zenoh.connect_endpoint(), "tcp/127.0.0.1:7447");
        assert_eq!(from_toml(&to_toml(&c), "config.toml").unwrap(), c);
        let mut b = ConfigBuilder::new();
        b.merge_toml("[transport.zenoh]\nconnect = \"tcp/10.0.0.1:7447\"\n", "f.toml").unwrap();
        let merged = b.build().unwrap();
        assert_eq!(merged.transport.zenoh.connect, "tcp/10.0.0.1:7447");
        assert_eq!(merged.transport.zenoh.listen, ZenohSettings::default().listen, "the other keys keep theirs");
        let mut b = ConfigBuilder::new();
        let e = b.merge_toml("[transport.zenoh]\nbogus = 1\n", "f.toml").unwrap_err();
        assert_eq!(e.field, "transport.zenoh.bogus");
        for (set, field) in [
            ("transport.zenoh.listen=tcp/0.0.0.0", "transport.zenoh.listen"),
            ("transport.zenoh.listen=udp/0.0.0.0:1", "transport.zenoh.listen"),
            ("transport.zenoh.connect=tcp/[zz]:1", "transport.zenoh.connect"),
            ("transport.zenoh.connect=tcp/h:0", "transport.zenoh.connect"),
            ("transport.zenoh.prefix=a/*", "transport.zenoh.prefix"),
        ] {
            assert_eq!(with(&["transport.kind=zenoh", set]).unwrap_err().field, field, "{set}");
            assert!(with(&[set]).is_ok(), "{set}: checked only when the run uses Zenoh");
        }
    }

    #[test]
    #[cfg(not(feature = "zenoh"))]
    fn a_build_without_zenoh_refuses_it_in_one_line() {
        let e = with(&["transport.kind=zenoh"]).unwrap_err();
        assert_eq!(e.field, "transport.kind");
        assert!(e.reason.contains("--features zenoh"), "{e}");
    }

    #[test]
    fn derived_seeds_differ_by_role() {
        let s = [derive_seed(1, Role::World), derive_seed(1, Role::Agent(0)), derive_seed(1, Role::Agent(1))];
        assert!(s[0] != s[1] && s[1] != s[2] && s[0] != s[2]);
        assert_eq!(derive_seed(1, Role::Agent(1)), s[2]);
    }
}
