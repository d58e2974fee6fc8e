//! The `#[repr(C)]` payloads that cross process boundaries. Fixed size, no pointers, so iceoryx2 can
//! place them in shared memory as they are; the in-memory transport moves the very same values.

#[cfg(feature = "iox")]
use iceoryx2::prelude::ZeroCopySend;

/// Observation length (docs/model.md §2): 5 mine sonars, 5 tank sonars, 8 one-hot relative bearing.
pub const OBS_LEN: usize = 18;
/// Actions L, LF, F, RF, R (docs/model.md §3).
pub const N_ACTIONS: usize = 5;
/// One observation as the network reads it.
pub type Observation = [f32; OBS_LEN];
/// Bumped whenever a payload, the phase protocol or the service layout changes; world and agents
/// refuse a mismatch.
pub const PROTOCOL_VERSION: u32 = 9;
/// Most tanks a run may have: the width of a [`Senders`] set (every iceoryx2 service is sized from
/// the run, not from this).
pub const MAX_AGENTS: u32 = 256;
const SENDER_WORDS: usize = MAX_AGENTS as usize / 64;

/// A set of tanks of a run, tank j at bit j % 64 of word j / 64: who sent the knowledge a world
/// message announces, or whom a tank answered. As wide as [`MAX_AGENTS`], so that no run it allows is
/// capped by the protocol; fixed, so that every payload keeps one size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::Senders"))]
#[repr(C)]
pub struct Senders {
    pub words: [u64; SENDER_WORDS],
}

impl Senders {
    pub const NONE: Senders = Senders { words: [0; SENDER_WORDS] };
    /// Every tank (what a drain outside the phase protocol asks for).
    pub const EVERY: Senders = Senders { words: [u64::MAX; SENDER_WORDS] };

    /// Whether tank `id` is in the set (false for ids beyond [`MAX_AGENTS`]).
    #[inline]
    pub fn contains(&self, id: usize) -> bool {
        self.words.get(id / 64).is_some_and(|w| w >> (id % 64) & 1 == 1)
    }

    /// Add tank `id` (nothing for ids beyond [`MAX_AGENTS`], which no run has).
    #[inline]
    pub fn insert(&mut self, id: usize) {
        if let Some(w) = self.words.get_mut(id / 64) {
            *w |= 1 << (id % 64);
        }
    }

    /// The set with tank `id`.
    #[must_use]
    pub fn with(mut self, id: usize) -> Senders {
        self.insert(id);
        self
    }

    /// The set without tank `id`.
    #[must_use]
    pub fn without(mut self, id: usize) -> Senders {
        if let Some(w) = self.words.get_mut(id / 64) {
            *w &= !(1 << (id % 64));
        }
        self
    }

    /// The tanks of `self` that are not in `other`.
    #[must_use]
    pub fn minus(self, other: Senders) -> Senders {
        let mut s = self;
        s.words.iter_mut().zip(other.words).for_each(|(w, o)| *w &= !o);
        s
    }

    /// Whether a tank with an id of `n` or more is in the set (none is, in a valid message of a run
    /// of n tanks).
    #[inline]
    pub fn any_from(&self, n: usize) -> bool {
        self.words.iter().enumerate().any(|(w, &word)| match n.saturating_sub(w * 64) {
            below @ 0..64 => word >> below != 0,
            _ => false,
        })
    }

    pub fn count(&self) -> u32 {
        self.words.iter().map(|w| w.count_ones()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    /// The tanks in the set, in id order: one step per member, not per possible tank.
    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(|(w, &word)| {
            let mut rest = word;
            std::iter::from_fn(move || {
                let bit = (rest != 0).then(|| rest.trailing_zeros() as usize)?;
                rest &= rest - 1;
                Some(w * 64 + bit)
            })
        })
    }
}

impl FromIterator<usize> for Senders {
    fn from_iter<I: IntoIterator<Item = usize>>(ids: I) -> Senders {
        let mut s = Senders::NONE;
        ids.into_iter().for_each(|id| s.insert(id));
        s
    }
}

/// As error lines name a set: `{0, 3, 5}`.
impl std::fmt::Display for Senders {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ids: Vec<String> = self.iter().map(|id| id.to_string()).collect();
        write!(f, "{{{}}}", ids.join(", "))
    }
}

/// Which phase a world message opens (docs/architecture.md, "One time step, in phases"). After every
/// phase that ends with a tank ready to act (Start, Outcome without sharing, Learn) the tank either
/// acts at once or, with action advising, asks first (then Advise and Decide follow).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// Handshake: the agent answers with its protocol version.
    Hello = 0,
    /// First step of an episode: `obs` is the observation to act on.
    Start = 1,
    /// Outcome of the joint action; `obs` is the next observation. Agents form their experience and
    /// publish it (experience sharing) or learn and act at once (no sharing).
    Outcome = 2,
    /// Every agent has published: drain peers, learn, act on the observation of the last outcome.
    Learn = 3,
    /// Action advising: every inquiry is queued; answer the ones you hold.
    Advise = 4,
    /// Action advising: every answer is queued; askers read theirs and act.
    Decide = 5,
    /// Episode sharing: every successful episode is published; replay them and close the episode.
    EpisodeEnd = 6,
    /// The run is over: flush records and exit.
    Stop = 7,
    /// An empty round, answered at once and counted nowhere: it times the transport's floor
    /// (`transport.probe_rounds`, for `s2es bench`).
    Probe = 8,
}

impl Phase {
    pub const ALL: [Phase; 9] = [
        Phase::Hello,
        Phase::Start,
        Phase::Outcome,
        Phase::Learn,
        Phase::Advise,
        Phase::Decide,
        Phase::EpisodeEnd,
        Phase::Stop,
        Phase::Probe,
    ];

    pub fn from_u8(v: u8) -> Option<Phase> {
        Phase::ALL.get(v as usize).copied()
    }
}

/// How a tank's episode ended (docs/model.md §4); `None` while it is still on the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum EndKind {
    #[default]
    None = 0,
    Success = 1,
    Mine = 2,
    Collision = 3,
    Timeout = 4,
}

impl EndKind {
    pub fn from_u8(v: u8) -> Option<EndKind> {
        Some(match v {
            0 => EndKind::None,
            1 => EndKind::Success,
            2 => EndKind::Mine,
            3 => EndKind::Collision,
            4 => EndKind::Timeout,
            _ => return None,
        })
    }
}

/// World → one agent: opens a phase for that agent.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::WorldMsg"))]
#[repr(C)]
pub struct WorldMsg {
    /// Episode index, from 0.
    pub episode: u32,
    /// Step index within the episode, from 0.
    pub step: u32,
    /// Knowledge messages this agent must find in its queues: those all agents published in the phase
    /// this message closes (its own included, for broadcasts), or the answers addressed to it
    /// (Decide). A receiver that drains another number fails loudly instead of learning from a part.
    pub knowledge: u32,
    /// The reward of the step this outcome reports (Outcome only).
    pub reward: f32,
    /// Who sent the `knowledge` messages (one message each). A receiver reads only these peers'
    /// queues, so a drain costs the messages sent, not the tanks in the run.
    pub senders: Senders,
    /// `Phase` as u8.
    pub phase: u8,
    /// `EndKind` of this step for this tank (Outcome only).
    pub end: u8,
    /// The tank's episode ended by success, mine or collision in this step.
    pub terminated: u8,
    /// The tank's episode was cut by `max_steps` in this step.
    pub truncated: u8,
    /// The tank is still on the field and acts on `obs` (Outcome).
    pub active: u8,
    /// Valid actions of `obs`, bit `a` for action `a`.
    pub valid: u8,
    /// The whole episode ends with this step (no tank active, or `max_steps` reached).
    pub episode_over: u8,
    /// The round that closes episode `episode` also starts episode `episode + 1` with `first_*`, and
    /// the reply acts on it: only the first episode needs a Start round of its own.
    pub starts_next: u8,
    /// The next observation (Outcome).
    pub obs: Observation,
    /// The tank is on the field at the start of the episode this message starts (Start, `starts_next`).
    pub first_active: u8,
    /// Valid actions of `first_obs`.
    pub first_valid: u8,
    pub _pad: [u8; 2],
    /// The first observation of the episode this message starts.
    pub first_obs: Observation,
    pub _tail: [u8; 4],
}

impl WorldMsg {
    pub fn new(phase: Phase, episode: u32, step: u32) -> WorldMsg {
        WorldMsg {
            episode,
            step,
            knowledge: 0,
            reward: 0.0,
            senders: Senders::NONE,
            phase: phase as u8,
            end: 0,
            terminated: 0,
            truncated: 0,
            active: 0,
            valid: 0,
            episode_over: 0,
            starts_next: 0,
            obs: [0.0; OBS_LEN],
            first_active: 0,
            first_valid: 0,
            _pad: [0; 2],
            first_obs: [0.0; OBS_LEN],
            _tail: [0; 4],
        }
    }
    pub fn phase(&self) -> Option<Phase> {
        Phase::from_u8(self.phase)
    }
}

/// One agent → world: closes the phase for that agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::AgentMsg"))]
#[repr(C)]
pub struct AgentMsg {
    pub agent: u32,
    pub episode: u32,
    pub step: u32,
    /// Hello: the agent's `PROTOCOL_VERSION`; otherwise 0.
    pub version: u32,
    /// Knowledge sends (communications) this agent made in this phase.
    pub communications: u32,
    /// Knowledge packets (transitions' worth of payload) this agent sent in this phase.
    pub packets: u32,
    /// Advise: the tanks this agent answered (the world tells each asker whose answers to expect).
    pub answered: Senders,
    /// `Phase` this answers, as u8.
    pub phase: u8,
    /// The chosen action, or `NO_ACTION` when the agent does not act in this phase.
    pub action: u8,
    pub _pad: [u8; 6],
}

/// `AgentMsg::action` of an agent that does not act.
pub const NO_ACTION: u8 = u8::MAX;

impl AgentMsg {
    pub fn reply_to(agent: usize, msg: &WorldMsg) -> AgentMsg {
        AgentMsg {
            agent: agent as u32,
            episode: msg.episode,
            step: msg.step,
            version: 0,
            communications: 0,
            packets: 0,
            answered: Senders::NONE,
            phase: msg.phase,
            action: NO_ACTION,
            _pad: [0; 6],
        }
    }
}

/// Augmented experience ⟨o, u, y, Q⟩: the receiver trains on ⟨o, u, y⟩ as given.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::AugmentedExperience"))]
#[repr(C)]
pub struct AugmentedExperience {
    pub sender: u32,
    pub episode: u32,
    pub step: u32,
    /// The sender's target y, computed with its own network (docs/model.md §5).
    pub y: f32,
    /// Q_sender(o, u) at decision time. Every augmented sender sets it (`has_q` = 1, whatever the
    /// trigger); receivers note it for the Q trigger (Eq. 8), the only one that reads it.
    pub q: f32,
    pub action: u8,
    pub has_q: u8,
    pub _pad: [u8; 2],
    pub obs: Observation,
}

/// Regular experience ⟨o, u, r, o′, valid(o′), terminal⟩: the receiver computes y itself.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::RegularExperience"))]
#[repr(C)]
pub struct RegularExperience {
    pub sender: u32,
    pub episode: u32,
    pub step: u32,
    pub reward: f32,
    pub action: u8,
    /// Valid-action mask of `next_obs`, since `o′` alone does not tell an edge from a mine.
    pub next_valid: u8,
    /// 1 when the transition ends the sender's episode for the learning target.
    pub terminal: u8,
    pub _pad: u8,
    pub obs: Observation,
    pub next_obs: Observation,
}

/// eTL: an active tank asks its peers what they would do in its place.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::Inquiry"))]
#[repr(C)]
pub struct Inquiry {
    pub sender: u32,
    pub episode: u32,
    pub step: u32,
    /// Valid actions of `obs`: the advice is the advisor's greedy *valid* action.
    pub valid: u8,
    pub _pad: [u8; 3],
    pub obs: Observation,
}

/// eTL: an advisor's greedy valid action for an asker's observation and its Q; sent to the asker only.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "iox", derive(ZeroCopySend), type_name("s2es::Answer"))]
#[repr(C)]
pub struct Answer {
    /// The advisor.
    pub sender: u32,
    /// The tank that asked.
    pub asker: u32,
    pub episode: u32,
    pub step: u32,
    pub q: f32,
    pub action: u8,
    pub _pad: [u8; 3],
}

/// A knowledge-transfer message as a driver sees it, whatever service carried it.
#[derive(Debug, Clone, PartialEq)]
pub enum Knowledge {
    Augmented(AugmentedExperience),
    Regular(RegularExperience),
    Inquiry(Inquiry),
    Answer(Answer),
    /// Episode sharing: a successful tank's whole episode, its transitions in order (travels as one
    /// slice sample of at most `max_steps` transitions).
    Episode(Vec<RegularExperience>),
}

/// Knowledge kinds, the column groups of a traffic log; `KINDS[kind as usize]` describes each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum KnowledgeKind {
    Augmented,
    Regular,
    Inquiry,
    Answer,
    Episode,
}

/// How a kind travels between tanks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// To every peer (on iceoryx2, over the sender's own service `<service>/agent_<j>`, 1 → N − 1).
    Broadcast,
    /// To the tank that asked only (on iceoryx2, in the asker's slot of the sender's own service).
    ToAsker,
}

/// One knowledge kind as the transports carry and the traffic logs count it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KindSpec {
    pub kind: KnowledgeKind,
    /// The kind in a user's words, as error lines name it.
    pub label: &'static str,
    /// The prefix of the iceoryx2 services of the kind, one per sender (`<service>/agent_<j>`).
    pub service: &'static str,
    pub route: Route,
    /// Payload bytes of one packet (an episode travels as a slice of packets).
    pub packet_bytes: usize,
}

/// Every knowledge kind, in `KnowledgeKind` order: the one table both transports, the readiness
/// barrier and the traffic counts read.
pub const KINDS: [KindSpec; 5] = [
    KindSpec {
        kind: KnowledgeKind::Augmented,
        label: "augmented experience",
        service: "knowledge/augmented",
        route: Route::Broadcast,
        packet_bytes: size_of::<AugmentedExperience>(),
    },
    KindSpec {
        kind: KnowledgeKind::Regular,
        label: "regular experience",
        service: "knowledge/regular",
        route: Route::Broadcast,
        packet_bytes: size_of::<RegularExperience>(),
    },
    KindSpec {
        kind: KnowledgeKind::Inquiry,
        label: "an inquiry",
        service: "knowledge/inquiry",
        route: Route::Broadcast,
        packet_bytes: size_of::<Inquiry>(),
    },
    KindSpec {
        kind: KnowledgeKind::Answer,
        label: "an answer",
        service: "knowledge/answers",
        route: Route::ToAsker,
        packet_bytes: size_of::<Answer>(),
    },
    KindSpec {
        kind: KnowledgeKind::Episode,
        label: "an episode",
        service: "knowledge/episodes",
        route: Route::Broadcast,
        packet_bytes: size_of::<RegularExperience>(),
    },
];

impl KnowledgeKind {
    pub fn spec(self) -> &'static KindSpec {
        &KINDS[self as usize]
    }

    pub fn label(self) -> &'static str {
        self.spec().label
    }
}

impl Knowledge {
    pub fn sender(&self) -> usize {
        match self {
            Knowledge::Augmented(m) => m.sender as usize,
            Knowledge::Regular(m) => m.sender as usize,
            Knowledge::Inquiry(m) => m.sender as usize,
            Knowledge::Answer(m) => m.sender as usize,
            Knowledge::Episode(e) => e.first().map_or(usize::MAX, |m| m.sender as usize),
        }
    }
    /// (episode, step) the message belongs to; an episode is stamped by its last transition.
    pub fn stamp(&self) -> (u32, u32) {
        match self {
            Knowledge::Augmented(m) => (m.episode, m.step),
            Knowledge::Regular(m) => (m.episode, m.step),
            Knowledge::Inquiry(m) => (m.episode, m.step),
            Knowledge::Answer(m) => (m.episode, m.step),
            Knowledge::Episode(e) => e.last().map_or((u32::MAX, u32::MAX), |m| (m.episode, m.step)),
        }
    }
    pub fn kind(&self) -> KnowledgeKind {
        match self {
            Knowledge::Augmented(_) => KnowledgeKind::Augmented,
            Knowledge::Regular(_) => KnowledgeKind::Regular,
            Knowledge::Inquiry(_) => KnowledgeKind::Inquiry,
            Knowledge::Answer(_) => KnowledgeKind::Answer,
            Knowledge::Episode(_) => KnowledgeKind::Episode,
        }
    }
    /// Transitions' worth of payload (docs/model.md §7): an inquiry or answer is one, an episode its length.
    pub fn packets(&self) -> u32 {
        match self {
            Knowledge::Episode(e) => e.len() as u32,
            _ => 1,
        }
    }
    /// Payload bytes as they travel.
    pub fn bytes(&self) -> usize {
        self.packets() as usize * self.kind().spec().packet_bytes
    }
}

/// Whether `action` is one of the five and its bit is set in `mask` (an action ≥ 5 is never valid:
/// `1 << action` on a u8 would wrap).
pub fn is_valid(mask: u8, action: usize) -> bool {
    action < N_ACTIONS && mask & (1 << action) != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_are_stable() {
        assert_eq!(size_of::<WorldMsg>(), 16 + 32 + 8 + 72 + 4 + 72 + 4);
        assert_eq!(size_of::<AgentMsg>(), 24 + 32 + 8);
        assert_eq!(size_of::<Inquiry>(), 16 + 72);
        assert_eq!(size_of::<Answer>(), 24);
        assert_eq!(size_of::<AugmentedExperience>(), 24 + 72);
        assert_eq!(size_of::<RegularExperience>(), 20 + 144);
    }

    #[test]
    fn the_kinds_table_is_in_kind_order() {
        for (i, spec) in KINDS.iter().enumerate() {
            assert_eq!(spec.kind as usize, i);
        }
    }

    #[test]
    fn a_set_holds_every_tank_a_run_may_have() {
        let top = MAX_AGENTS as usize - 1;
        let s: Senders = [0, 63, 64, 129, top].into_iter().collect();
        assert_eq!(s.iter().collect::<Vec<_>>(), [0, 63, 64, 129, top]);
        assert_eq!((s.count(), s.to_string()), (5, format!("{{0, 63, 64, 129, {top}}}")));
        assert!(!s.contains(MAX_AGENTS as usize) && s.with(MAX_AGENTS as usize) == s);
        assert_eq!(s.without(64).minus((0..64).collect()).iter().collect::<Vec<_>>(), [129, top]);
        assert_eq!((0..MAX_AGENTS as usize).collect::<Senders>(), Senders::EVERY);
        assert!(Senders::NONE.is_empty() && !Senders::EVERY.is_empty());
        for n in [0, 1, 63, 64, 65, 129, top, top + 1] {
            assert_eq!(s.any_from(n), s.iter().any(|id| id >= n), "{n}");
        }
    }

    #[test]
    fn phases_round_trip() {
        for p in Phase::ALL {
            assert_eq!(Phase::from_u8(p as u8), Some(p));
        }
        assert_eq!(Phase::from_u8(9), None);
    }
}
