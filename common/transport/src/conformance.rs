//! One conformance suite of the transport contract, in the spirit of iceoryx2-tunnel's conformance
//! tests: every backend (the in-memory bus, iceoryx2, Zenoh) runs the same cases through a small
//! [`Harness`], and a backend's tests instantiate all of them with [`conformance_tests!`]:
//!
//! - ordering and counting: each tank gets its own message of a round, and replies in id order, each
//!   answering its round's message; every publication reaches every peer and is drained by every
//!   peer exactly once, in its step, never by its sender;
//! - refusal: a reply or a knowledge message in another tank's name never counts as that tank's;
//! - liveness and stall verdicts: a tank that never came is named once the timeout passed, one that
//!   left is named dead, one that is alive but silent is named overdue after the stall bound, and a
//!   tank names a world that left;
//! - bounded waits: each of those verdicts comes within its bound.
//!
//! A backend whose world and tanks share one process (`Harness::SEPARATE` false) cannot lose a tank
//! apart from the world; there the liveness cases check that the world names the tank that failed.
//!
//! A backend's own tests (real processes killed, stalled or writing lies past their link's checks)
//! play and drive with the same [`Player`], [`play_over`] and [`drive`].

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use crate::{AgentLink, Bounds, KnowledgeBus, TransportError, WorldLink};
use s2es_common::messages::{
    AgentMsg, AugmentedExperience, Knowledge, KnowledgeKind, NO_ACTION, OBS_LEN, PROTOCOL_VERSION, Phase, Senders,
    WorldMsg,
};

/// What a backend provides to the suite.
pub trait Harness: Sized {
    /// The backend's name in assertion messages.
    const NAME: &'static str;
    /// Whether world and tanks are apart (processes, or threads with their own ends), so that one can
    /// go or fall silent while the others live.
    const SEPARATE: bool;
    /// A fresh run of `agents` tanks with `bounds`, nothing opened yet.
    fn new(agents: usize, bounds: Bounds) -> Self;
    /// Open the world's end; returns once every tank is connected (tanks open theirs on their threads).
    fn world(&self, tanks: Vec<Tank>) -> Result<Box<dyn WorldLink + '_>, TransportError>;
    /// Open tank `id`'s end on the calling thread and play `tank` over it with [`play_over`]
    /// (backends apart only); a silent tank keeps its end until `release`.
    fn play(&self, id: usize, tank: Tank, release: &AtomicBool) -> Result<(), TransportError>;
}

/// What one tank of a case does, message by message (counted from 1, the Hello).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tank {
    /// Answers every message: publishes one experience in each Outcome round (refusing a message meant
    /// for another tank, or a publication that did not reach every peer), drains the announced ones in
    /// each Learn round (refusing anything but exactly one of this step from each announced peer) and
    /// reports how many it got in `packets`.
    Honest,
    /// Honest until its `k`-th message, which it does not answer: it leaves, its ends dropped, as a
    /// killed process's are.
    LeavesAt(u32),
    /// Honest until its `k`-th message; from then it keeps its ends but answers nothing (alive, silent).
    SilentFrom(u32),
    /// At its `k`-th message it answers in the name of tank `as_`.
    RepliesAsAt(u32, usize),
    /// In its Outcome rounds it publishes experiences labelled as tank `as_`'s.
    PublishesAs(usize),
    /// Never opens its end (backends apart only).
    Absent,
}

/// What a tank does with one message.
pub enum Move {
    Reply(AgentMsg),
    Leave,
    Silent,
}

/// A tank's state across the messages of a case; the same for every backend.
pub struct Player {
    id: usize,
    agents: usize,
    tank: Tank,
    seen: u32,
}

/// A value in [0, 1) that tells tank `id` apart: the reward of the Outcome message meant for it and the
/// target of the experiences it publishes.
pub fn tag(id: usize) -> f32 {
    id as f32 / 64.0
}

/// The experience tank `sender` publishes in the Outcome round of `episode`, `step`.
pub fn experience(sender: usize, episode: u32, step: u32) -> Knowledge {
    Knowledge::Augmented(AugmentedExperience {
        sender: sender as u32,
        episode,
        step,
        y: tag(sender),
        q: 0.25,
        action: 2,
        has_q: 1,
        _pad: [0; 2],
        obs: [0.0; OBS_LEN],
    })
}

impl Player {
    /// Tank `id` of a run of `agents`.
    pub fn new(id: usize, agents: usize, tank: Tank) -> Player {
        Player { id, agents, tank, seen: 0 }
    }

    /// This tank's move on `msg`.
    pub fn on(&mut self, msg: &WorldMsg, bus: &mut dyn KnowledgeBus) -> Result<Move, TransportError> {
        self.seen += 1;
        match self.tank {
            Tank::LeavesAt(k) if self.seen >= k => return Ok(Move::Leave),
            Tank::SilentFrom(k) if self.seen >= k => return Ok(Move::Silent),
            _ => {}
        }
        let mut r = AgentMsg::reply_to(self.id, msg);
        match msg.phase() {
            Some(Phase::Hello) => r.version = PROTOCOL_VERSION,
            Some(Phase::Outcome) => {
                if msg.reward != tag(self.id) {
                    return Err(TransportError::Protocol(format!("agent_{} got another agent's message", self.id)));
                }
                let sender = match self.tank {
                    Tank::PublishesAs(other) => other,
                    _ => self.id,
                };
                let reached = bus.publish(&experience(sender, msg.episode, msg.step))?;
                if reached != self.agents - 1 {
                    return Err(TransportError::Protocol(format!(
                        "agent_{} published to {reached} of {} peers",
                        self.id,
                        self.agents - 1
                    )));
                }
                r.communications = 1;
                r.packets = 1;
            }
            Some(Phase::Learn) => {
                let mut got = Vec::new();
                bus.drain(KnowledgeKind::Augmented, &msg.senders, &mut got)?;
                let expected = msg.senders.without(self.id).count() as usize;
                let mut senders: Vec<usize> = got.iter().map(Knowledge::sender).collect();
                senders.sort_unstable();
                senders.dedup();
                let this_step = got.iter().all(|k| {
                    matches!(k, Knowledge::Augmented(m)
                        if (m.episode, m.step, m.y) == (msg.episode, msg.step, tag(m.sender as usize)))
                });
                if got.len() != expected || senders.len() != expected || senders.contains(&self.id) || !this_step {
                    return Err(TransportError::Protocol(format!(
                        "agent_{} drained {} experiences from {senders:?}, expected {expected} of this step",
                        self.id,
                        got.len()
                    )));
                }
                r.packets = got.len() as u32;
            }
            _ => {}
        }
        if let Tank::RepliesAsAt(k, other) = self.tank
            && self.seen == k
        {
            r.agent = other as u32;
        }
        Ok(Move::Reply(r))
    }
}

/// Play `tank`, tank `id` of `agents`, over its two ends until Stop, a move that leaves, or silence
/// until `release`.
pub fn play_over(
    id: usize,
    agents: usize,
    tank: Tank,
    link: &mut dyn AgentLink,
    bus: &mut dyn KnowledgeBus,
    release: &AtomicBool,
) -> Result<(), TransportError> {
    let mut player = Player::new(id, agents, tank);
    loop {
        let msg = link.recv()?;
        match player.on(&msg, bus)? {
            Move::Reply(r) => {
                link.reply(&r)?;
                if msg.phase() == Some(Phase::Stop) {
                    link.farewell();
                    return Ok(());
                }
            }
            Move::Leave => return Ok(()),
            Move::Silent => {
                while !release.load(Ordering::Relaxed) {
                    thread::sleep(Duration::from_millis(5));
                }
                return Ok(());
            }
        }
    }
}

/// What the world saw of one case.
pub struct Outcome {
    /// The world's first error, if any, and when it came (since the first round started).
    pub world: Result<(), TransportError>,
    pub after: Duration,
    /// Each tank's own end: Ok, or its error.
    pub tanks: Vec<Result<(), TransportError>>,
    pub tally: Tally,
}

/// What the rounds of [`drive`] counted.
pub struct Tally {
    /// The Outcome rounds' `communications`, summed.
    pub published: u64,
    /// The Learn rounds' `packets` per tank, summed.
    pub received: Vec<u64>,
}

impl Tally {
    pub fn new(agents: usize) -> Tally {
        Tally { published: 0, received: vec![0; agents] }
    }
}

/// Hello, `steps` × (Outcome, Learn), Stop, over `H`; every reply checked against its round.
pub fn run<H: Harness + Sync>(agents: usize, bounds: Bounds, tanks: Vec<Tank>, steps: u32) -> Outcome {
    let h = H::new(agents, bounds);
    let release = AtomicBool::new(false);
    let ends: Mutex<Vec<Result<(), TransportError>>> = Mutex::new((0..agents).map(|_| Ok(())).collect());
    let mut out = Outcome { world: Ok(()), after: Duration::ZERO, tanks: Vec::new(), tally: Tally::new(agents) };
    thread::scope(|s| {
        if H::SEPARATE {
            for (id, &tank) in tanks.iter().enumerate().filter(|(_, t)| **t != Tank::Absent) {
                let (h, release, ends) = (&h, &release, &ends);
                s.spawn(move || {
                    let r = h.play(id, tank, release);
                    ends.lock().unwrap()[id] = r;
                });
            }
        }
        out.world = h.world(tanks.clone()).and_then(|mut world| {
            let started = Instant::now();
            let rounds = drive(&mut *world, agents, 0, steps, &mut out.tally);
            out.after = started.elapsed();
            rounds
        });
        release.store(true, Ordering::Relaxed);
    });
    out.tanks = ends.into_inner().unwrap();
    out
}

/// One reply per tank, in id order, each answering its round's message and advising no action.
pub fn check(replies: &[AgentMsg], msgs: &[WorldMsg]) {
    assert_eq!(replies.len(), msgs.len(), "one reply per tank");
    for (i, (r, m)) in replies.iter().zip(msgs).enumerate() {
        assert_eq!(
            (r.agent as usize, r.episode, r.step, r.phase, r.action),
            (i, m.episode, m.step, m.phase, NO_ACTION),
            "reply {i} in id order, to its round"
        );
    }
}

/// Hello, `steps` × (Outcome, Learn), Stop of `episode` over `n` tanks of [`Player`]s: every reply
/// [`check`]ed against its round, the Hello's in this protocol, each Outcome message the tank's own
/// (its [`tag`] as reward) and published by every tank, each Learn round's `packets` the count of peers
/// the world announced to the tank; the counts go into `tally`.
pub fn drive(
    world: &mut dyn WorldLink,
    n: usize,
    episode: u32,
    steps: u32,
    tally: &mut Tally,
) -> Result<(), TransportError> {
    let mut replies = Vec::new();
    let hello = vec![WorldMsg::new(Phase::Hello, episode, 0); n];
    world.round(&hello, &mut replies)?;
    check(&replies, &hello);
    assert!(replies.iter().all(|r| r.version == PROTOCOL_VERSION), "every tank speaks this protocol");
    for step in 0..steps {
        let outcome: Vec<WorldMsg> =
            (0..n).map(|i| WorldMsg { reward: tag(i), ..WorldMsg::new(Phase::Outcome, episode, step) }).collect();
        world.round(&outcome, &mut replies)?;
        check(&replies, &outcome);
        let sent: u32 = replies.iter().map(|r| r.communications).sum();
        assert_eq!(sent as usize, n, "every tank published once in step {step}");
        let senders: Senders = replies.iter().filter(|r| r.communications > 0).map(|r| r.agent as usize).collect();
        tally.published += sent as u64;
        let learn: Vec<WorldMsg> = (0..n)
            .map(|_| WorldMsg { knowledge: sent, senders, ..WorldMsg::new(Phase::Learn, episode, step) })
            .collect();
        world.round(&learn, &mut replies)?;
        check(&replies, &learn);
        for (i, r) in replies.iter().enumerate() {
            let announced = senders.without(i).count();
            assert_eq!(r.packets, announced, "agent_{i} drained every announced peer's experience of step {step}");
            tally.received[i] += r.packets as u64;
        }
    }
    let stop = vec![WorldMsg::new(Phase::Stop, episode, 0); n];
    world.round(&stop, &mut replies)?;
    check(&replies, &stop);
    Ok(())
}

fn bounds(timeout_ms: u64, stall_ms: Option<u64>) -> Bounds {
    Bounds { timeout: Duration::from_millis(timeout_ms), stall: stall_ms.map(Duration::from_millis) }
}

fn text(e: &Result<(), TransportError>) -> String {
    match e {
        Ok(()) => "ok".into(),
        Err(e) => e.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------------
// The cases.

/// Every round's replies in id order, every publication drained once by every peer.
pub fn ordering_and_counting<H: Harness + Sync>() {
    let (n, steps) = (3, 20);
    let o = run::<H>(n, bounds(5_000, None), vec![Tank::Honest; n], steps);
    assert!(o.world.is_ok(), "{}: {} (the tanks: {:?})", H::NAME, text(&o.world), o.tanks);
    assert_eq!(o.tally.published, n as u64 * steps as u64, "{}", H::NAME);
    assert_eq!(
        o.tally.received,
        vec![(n as u64 - 1) * steps as u64; n],
        "{}: each tank drains every peer's messages once",
        H::NAME
    );
    assert!(o.tanks.iter().all(Result::is_ok), "{}: {:?}", H::NAME, o.tanks.iter().map(text).collect::<Vec<_>>());
}

/// A reply in another tank's name never counts as that tank's: the liar's end or the world refuses
/// it, naming the liar.
pub fn a_reply_in_another_name_is_refused<H: Harness + Sync>() {
    let o = run::<H>(3, bounds(2_000, None), vec![Tank::Honest, Tank::RepliesAsAt(2, 0), Tank::Honest], 3);
    let said = [text(&o.world), text(&o.tanks[1])].join(" | ");
    assert!(o.world.is_err(), "{}: the run went on after a lie ({said})", H::NAME);
    assert!(said.contains("agent_1"), "{}: the liar is not named: {said}", H::NAME);
    assert!(
        said.contains("agent_0") || said.contains("agent is 0"),
        "{}: the name it used is not said: {said}",
        H::NAME
    );
}

/// Knowledge labelled as another tank's is refused by the liar's bus or by its receivers.
pub fn knowledge_in_another_name_is_refused<H: Harness + Sync>() {
    let o = run::<H>(3, bounds(2_000, None), vec![Tank::Honest, Tank::PublishesAs(2), Tank::Honest], 3);
    let said = [text(&o.world), text(&o.tanks[0]), text(&o.tanks[1]), text(&o.tanks[2])].join(" | ");
    assert!(o.world.is_err(), "{}: the run went on after forged knowledge ({said})", H::NAME);
    assert!(said.contains("agent_1"), "{}: the forger is not named: {said}", H::NAME);
}

/// A world whose tank never opened its end names that tank, the first one missing (not merely the
/// first of the run), once the timeout passed.
pub fn a_tank_that_never_came_is_named<H: Harness + Sync>() {
    if !H::SEPARATE {
        return;
    }
    let o = run::<H>(3, bounds(2_000, None), vec![Tank::Honest, Tank::Absent, Tank::Honest], 1);
    let said = text(&o.world);
    assert!(matches!(&o.world, Err(TransportError::Timeout { who, .. }) if who == "agent_1"), "{}: {said}", H::NAME);
}

/// A tank that left is named dead (or, in one process, named as the tank that failed) well within
/// the timeout.
pub fn a_tank_that_left_is_named<H: Harness + Sync>() {
    let timeout = 3_000;
    let o = run::<H>(3, bounds(timeout, None), vec![Tank::Honest, Tank::LeavesAt(3), Tank::Honest], 5);
    let said = text(&o.world);
    if H::SEPARATE {
        assert!(matches!(&o.world, Err(TransportError::PeerDead { who }) if who == "agent_1"), "{}: {said}", H::NAME);
        assert!(o.after < Duration::from_millis(timeout), "{}: named after {:?}", H::NAME, o.after);
    } else {
        assert!(said.starts_with("agent_1"), "{}: {said}", H::NAME);
    }
}

/// A tank alive but silent is named overdue once the stall bound passed, not before and not much after.
pub fn a_silent_tank_is_named_after_the_stall_bound<H: Harness + Sync>() {
    if !H::SEPARATE {
        return;
    }
    let stall = 600;
    let o = run::<H>(3, bounds(10_000, Some(stall)), vec![Tank::Honest, Tank::Honest, Tank::SilentFrom(4)], 5);
    let said = text(&o.world);
    assert!(matches!(&o.world, Err(TransportError::Timeout { who, .. }) if who == "agent_2"), "{}: {said}", H::NAME);
    let stall = Duration::from_millis(stall);
    assert!(o.after >= stall, "{}: named after {:?}, before the stall bound", H::NAME, o.after);
    assert!(o.after < stall * 4, "{}: named only after {:?}", H::NAME, o.after);
}

/// A tank whose world left names the world, dead or silent, within its patience (two timeouts).
pub fn a_world_that_left_is_named_by_its_tanks<H: Harness + Sync>() {
    if !H::SEPARATE {
        return;
    }
    let timeout = 1_000;
    // Hello, then the world leaves without a Stop round, as a killed world would.
    let h = H::new(2, bounds(timeout, None));
    let release = AtomicBool::new(false);
    let ends: Mutex<Vec<Result<(), TransportError>>> = Mutex::new(Vec::new());
    thread::scope(|s| {
        for id in 0..2 {
            let (h, release, ends) = (&h, &release, &ends);
            s.spawn(move || {
                let r = h.play(id, Tank::Honest, release);
                ends.lock().unwrap().push(r);
            });
        }
        let mut world = h.world(vec![Tank::Honest; 2]).expect("world");
        let mut replies = Vec::new();
        world.round(&[WorldMsg::new(Phase::Hello, 0, 0); 2], &mut replies).expect("hello");
        let left = Instant::now();
        drop(world);
        while ends.lock().unwrap().len() < 2 && left.elapsed() < Duration::from_millis(4 * timeout) {
            thread::sleep(Duration::from_millis(10));
        }
        release.store(true, Ordering::Relaxed);
        let got = ends.lock().unwrap();
        assert_eq!(got.len(), 2, "{}: a tank still waits {:?} after its world left", H::NAME, left.elapsed());
        for r in got.iter() {
            let world = |who: &String| who == "world";
            assert!(
                matches!(r, Err(TransportError::PeerDead { who } | TransportError::Timeout { who, .. }) if world(who)),
                "{}: {}",
                H::NAME,
                text(r)
            );
        }
    });
}

/// Every case of the suite as a `#[test]` of the calling crate, over harness `$h`.
#[macro_export]
macro_rules! conformance_tests {
    ($h:ty) => {
        #[test]
        fn conformance_ordering_and_counting() {
            $crate::conformance::ordering_and_counting::<$h>();
        }
        #[test]
        fn conformance_a_reply_in_another_name_is_refused() {
            $crate::conformance::a_reply_in_another_name_is_refused::<$h>();
        }
        #[test]
        fn conformance_knowledge_in_another_name_is_refused() {
            $crate::conformance::knowledge_in_another_name_is_refused::<$h>();
        }
        #[test]
        fn conformance_a_tank_that_never_came_is_named() {
            $crate::conformance::a_tank_that_never_came_is_named::<$h>();
        }
        #[test]
        fn conformance_a_tank_that_left_is_named() {
            $crate::conformance::a_tank_that_left_is_named::<$h>();
        }
        #[test]
        fn conformance_a_silent_tank_is_named_after_the_stall_bound() {
            $crate::conformance::a_silent_tank_is_named_after_the_stall_bound::<$h>();
        }
        #[test]
        fn conformance_a_world_that_left_is_named_by_its_tanks() {
            $crate::conformance::a_world_that_left_is_named_by_its_tanks::<$h>();
        }
    };
}

#[cfg(test)]
mod memory {
    use super::*;
    use crate::{AgentHandler, InProcess};
    use s2es_common::checks::Limits;

    /// The in-memory backend: one process, the tanks called in id order by the world's round.
    struct Memory(usize);

    struct Handler(Player);

    impl AgentHandler for Handler {
        fn handle(&mut self, msg: &WorldMsg, bus: &mut dyn KnowledgeBus) -> Result<AgentMsg, String> {
            match self.0.on(msg, bus).map_err(|e| e.to_string())? {
                Move::Reply(r) => Ok(r),
                Move::Leave => Err("left the run".into()),
                Move::Silent => Err("fell silent".into()),
            }
        }
    }

    impl Harness for Memory {
        const NAME: &'static str = "in-memory";
        const SEPARATE: bool = false;
        fn new(agents: usize, _: Bounds) -> Memory {
            Memory(agents)
        }
        fn world(&self, tanks: Vec<Tank>) -> Result<Box<dyn WorldLink + '_>, TransportError> {
            let handlers = tanks.into_iter().enumerate().map(|(i, t)| Handler(Player::new(i, self.0, t))).collect();
            Ok(Box::new(InProcess::new(handlers, Limits::for_agents(self.0))))
        }
        fn play(&self, _: usize, _: Tank, _: &AtomicBool) -> Result<(), TransportError> {
            unreachable!("one process: the world calls the tanks")
        }
    }

    conformance_tests!(Memory);
}
