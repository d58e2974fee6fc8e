//! The waits every backend shares, written once over a few per-backend primitives: the world's
//! readiness barrier, the world's round (deliver, collect, look at liveness, pause) and a tank's wait
//! for its next world message, with one patience and stall rule.

use std::time::{Duration, Instant};

use crate::{TransportError, accept_reply};
use s2es_common::checks::Limits;
use s2es_common::messages::{AgentMsg, WorldMsg};
use s2es_common::names::{WORLD, agent_name};

/// How often a waiting side looks at its peers' liveness while nothing arrives (one value for every
/// backend: a look costs a node listing on iceoryx2, a channel drain on Zenoh).
pub const LIVENESS_EVERY: Duration = Duration::from_millis(100);
/// A tank waits this many timeouts (and stall bounds) for its next world message: the world itself may
/// have waited a whole timeout for the slowest tank before it sends, and it is the world that should
/// name a silent tank, not every tank that the world is silent.
pub const AGENT_PATIENCE: u32 = 2;

/// The bounds of every wait of a run: the silence that ends it (`transport.timeout_ms`), and the
/// shorter silence of a live peer that ends it too, if set (`transport.stall_ms`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bounds {
    pub timeout: Duration,
    pub stall: Option<Duration>,
}

impl Bounds {
    /// As a run's configuration sets them (`stall_ms` 0: no stall bound).
    pub fn of_run(cfg: &s2es_common::config::Config) -> Bounds {
        let t = &cfg.transport;
        Bounds {
            timeout: Duration::from_millis(t.timeout_ms),
            stall: (t.stall_ms > 0).then(|| Duration::from_millis(t.stall_ms)),
        }
    }
}

/// What a backend does for the world, in the calls the shared waits make; the waits themselves are
/// [`wait_ready`] and [`world_round`].
pub trait WorldBackend {
    fn agents(&self) -> usize;
    fn bounds(&self) -> Bounds;
    /// The round's replies so far (agent i's at i), which the backend fills through [`Slots::accept`].
    fn slots(&self) -> &Slots;
    fn slots_mut(&mut self) -> &mut Slots;
    /// Readiness: how many of the ports (or peers) that must be there are, and whether all are.
    fn connected(&mut self) -> Result<(usize, bool), TransportError>;
    /// Readiness failed after `waited` without progress: name the first peer missing, dead or silent.
    fn not_ready(&mut self, waited: Duration) -> TransportError;
    /// Readiness: wait a little before the next count.
    fn pause_ready(&mut self);
    /// Start a round: agent i's message to agent i.
    fn deliver(&mut self, msgs: &[WorldMsg]) -> Result<(), TransportError>;
    /// Take the replies that came from agents that have not answered into their slots; how many came.
    /// `moved_only`: the last pause says only the slots it saw move need a read.
    fn collect(&mut self, msgs: &[WorldMsg], moved_only: bool) -> Result<usize, TransportError>;
    /// The first agent of `missing` that its backend knows to be dead.
    fn first_dead(&mut self, missing: &[usize]) -> Option<usize>;
    /// Whether every agent of `missing` is known alive (an overloaded or paused process, not a dead one).
    fn all_alive(&mut self, missing: &[usize]) -> bool;
    /// Wait a little for a reply (one wait of the run's wait mode); whether the next collect may read
    /// only the slots that moved.
    fn pause(&mut self, quiet_since: Instant) -> Result<bool, TransportError>;
}

/// The replies of one round, agent i's at i: each accepted once, from its own channel, for the
/// round's message ([`accept_reply`]).
#[derive(Debug, Clone, Default)]
pub struct Slots(Vec<Option<AgentMsg>>);

impl Slots {
    pub fn new(agents: usize) -> Slots {
        Slots(vec![None; agents])
    }
    /// Agent `i` has not answered this round.
    pub fn open(&self, i: usize) -> bool {
        self.0.get(i).is_some_and(Option::is_none)
    }
    /// Agent `from`'s reply `r`, as its own channel delivered it.
    pub fn accept(
        &mut self,
        limits: &Limits,
        from: usize,
        msgs: &[WorldMsg],
        r: &AgentMsg,
    ) -> Result<(), TransportError> {
        accept_reply(limits, from, msgs, &mut self.0, r)
    }
    fn missing(&self) -> Vec<usize> {
        (0..self.0.len()).filter(|&i| self.open(i)).collect()
    }
    fn clear(&mut self) {
        self.0.iter_mut().for_each(|s| *s = None);
    }
}

/// The readiness barrier: wait until every agent's ports are there; the timeout bounds the time
/// without progress (each port or peer that arrives restarts it).
pub fn wait_ready(b: &mut impl WorldBackend) -> Result<(), TransportError> {
    let timeout = b.bounds().timeout;
    let mut last_progress = Instant::now();
    let mut best = 0;
    loop {
        let (have, ready) = b.connected()?;
        if ready {
            return Ok(());
        }
        if have > best {
            best = have;
            last_progress = Instant::now();
        }
        if last_progress.elapsed() >= timeout {
            return Err(b.not_ready(last_progress.elapsed()));
        }
        b.pause_ready();
    }
}

/// One round of the world on any backend: deliver `msgs[i]` to agent i, then collect every reply,
/// looking at the liveness of the missing agents whenever silence lasts ([`LIVENESS_EVERY`]), until
/// all came (`replies` in id order) or a dead or overdue agent ends the round, named.
pub fn world_round(
    b: &mut impl WorldBackend,
    msgs: &[WorldMsg],
    replies: &mut Vec<AgentMsg>,
) -> Result<(), TransportError> {
    let n = b.agents();
    if msgs.len() != n {
        return Err(TransportError::Protocol(format!("a round of {} messages for {n} agents", msgs.len())));
    }
    replies.clear();
    b.slots_mut().clear();
    b.deliver(msgs)?;
    let bounds = b.bounds();
    let mut got = 0;
    let mut wait = ReplyWait::new(bounds.timeout, bounds.stall, LIVENESS_EVERY);
    // No agent can have answered a message just written: the first look is at moved slots only.
    let mut moved_only = true;
    loop {
        let new = b.collect(msgs, moved_only)?;
        if new > 0 {
            got += new;
            wait.progress();
        }
        if got == n {
            break;
        }
        if let Some(due) = wait.look() {
            let missing = b.slots().missing();
            if let Some(dead) = b.first_dead(&missing) {
                return Err(TransportError::PeerDead { who: agent_name(dead) });
            }
            if due {
                wait.overdue(missing.first().copied().unwrap_or(0), || b.all_alive(&missing))?;
            }
        }
        moved_only = b.pause(wait.since())?;
    }
    // `got == n` replies, each accepted into an empty slot: every slot is filled.
    replies.extend(b.slots().0.iter().flatten());
    Ok(())
}

/// What a backend does for a tank's wait for its next world message; the wait is [`next_world_msg`].
pub trait TankBackend {
    fn bounds(&self) -> Bounds;
    /// The next world message if it is there, checked; never waits.
    fn poll(&mut self) -> Result<Option<WorldMsg>, TransportError>;
    /// A look at the world's liveness: an error when the world is known dead or unusable.
    fn look_at_world(&mut self) -> Result<(), TransportError>;
    /// Whether the world is known alive now.
    fn world_alive(&mut self) -> bool;
    /// Why the world was silent for `waited`: dead, or silent.
    fn world_failure(&mut self, waited: Duration) -> TransportError;
    /// Wait a little (one wait of the run's wait mode); a message that came meanwhile, checked.
    fn pause(&mut self, quiet_since: Instant) -> Result<Option<WorldMsg>, TransportError>;
}

/// A tank's wait for its next world message on any backend, bounded: a dead world, a world silent
/// past [`AGENT_PATIENCE`] timeouts (or stall bounds), or a termination signal ends it.
pub fn next_world_msg(b: &mut impl TankBackend) -> Result<WorldMsg, TransportError> {
    let bounds = b.bounds();
    let start = Instant::now();
    let mut last_check = start;
    let mut warned = start;
    loop {
        if let Some(msg) = b.poll()? {
            return Ok(msg);
        }
        if s2es_common::signals::stop_requested() {
            return Err(TransportError::Stopped);
        }
        let quiet = start.elapsed();
        // The world names a stalled agent first, so the agents allow it more of both bounds.
        let stall = bounds.stall.map(|s| s * AGENT_PATIENCE);
        if quiet >= bounds.timeout * AGENT_PATIENCE || !patient(stall, quiet) {
            if !patient(stall, quiet) || !b.world_alive() {
                return Err(b.world_failure(quiet));
            }
            if warned.elapsed() >= bounds.timeout {
                tracing::warn!("the {WORLD} is silent for {} ms but alive; still waiting", millis(quiet));
                warned = Instant::now();
            }
        }
        if last_check.elapsed() >= LIVENESS_EVERY {
            b.look_at_world()?;
            last_check = Instant::now();
        }
        if let Some(msg) = b.pause(start)? {
            return Ok(msg);
        }
    }
}

/// Whether a live peer silent for `quiet` is still waited for.
fn patient(stall: Option<Duration>, quiet: Duration) -> bool {
    stall.is_none_or(|s| quiet < s)
}

pub fn millis(d: Duration) -> u64 {
    d.as_millis().min(u64::MAX as u128) as u64
}

/// The world's clock while it waits for a round's replies, the same for every transport: when the last
/// reply came, when the agents were last looked at, when a silent but live one was last warned about.
struct ReplyWait {
    timeout: Duration,
    stall: Option<Duration>,
    /// How often silence makes the world look at its agents' liveness.
    every: Duration,
    last_progress: Instant,
    last_check: Instant,
    warned: Instant,
}

impl ReplyWait {
    fn new(timeout: Duration, stall: Option<Duration>, every: Duration) -> ReplyWait {
        let now = Instant::now();
        ReplyWait { timeout, stall, every, last_progress: now, last_check: now, warned: now - timeout }
    }

    /// A reply came.
    fn progress(&mut self) {
        self.last_progress = Instant::now();
    }

    /// When the last reply came (or the wait started).
    fn since(&self) -> Instant {
        self.last_progress
    }

    /// Whether to look at the agents' liveness now; Some(true) when the silence also reached a bound
    /// (the timeout, or a stall bound shorter than it), so [`ReplyWait::overdue`] must decide.
    fn look(&mut self) -> Option<bool> {
        let quiet = self.last_progress.elapsed();
        let due = quiet >= self.timeout || !patient(self.stall, quiet);
        if !due && self.last_check.elapsed() < self.every {
            return None;
        }
        self.last_check = Instant::now();
        Some(due)
    }

    /// After a look that found no dead agent: a timeout naming `first` (the first agent still
    /// missing) past the stall bound, or past the timeout unless every missing agent is alive (then
    /// the world warns, once a timeout, and waits on).
    fn overdue(&mut self, first: usize, all_alive: impl FnOnce() -> bool) -> Result<(), TransportError> {
        let quiet = self.last_progress.elapsed();
        let who = agent_name(first);
        let waited_ms = millis(quiet);
        if !patient(self.stall, quiet) || (quiet >= self.timeout && !all_alive()) {
            return Err(TransportError::Timeout { who, waited_ms });
        }
        if self.warned.elapsed() >= self.timeout {
            tracing::warn!("{who} silent for {waited_ms} ms but alive; still waiting");
            self.warned = Instant::now();
        }
        Ok(())
    }
}
