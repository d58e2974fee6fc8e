//! What only the iceoryx2 backend has: real processes (run in each wait mode, killed with a signal,
//! stalled, writing lies straight into their reply slots), its namespaces and their cleanup, its
//! opening checks and its knowledge queues. The contract's cases are the conformance suite's
//! (`tests/conformance.rs`); the processes here play and are driven with the suite's own helpers.
//!
//! The test binary re-executes itself (`current_exe`) with `S2ES_IOX_TEST_CHILD` naming a role, and
//! `--exact iox::tests::child_process` so the child runs only that role. After every test nothing of
//! its namespace may remain in `/dev/shm` or the iceoryx2 root.

use super::*;
use crate::namespace::{check_namespace, root_dir_of};
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::{Phase, Senders};
use s2es_common::names::{DEFAULT_KNOWLEDGE_PER_PHASE, namespace_for};
use s2es_transport::conformance::{self, Move, Player, Tally, Tank};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, MutexGuard};

const CHILD_ENV: &str = "S2ES_IOX_TEST_CHILD";
const CHILD_TEST: &str = "tests::child_process";

/// Child exit codes.
const EXIT_STOPPED: i32 = 0;
const EXIT_WORLD_DEAD: i32 = 20;
const EXIT_WORLD_TIMEOUT: i32 = 21;
const EXIT_OTHER: i32 = 1;

/// The process tests burn cores while they wait; run them one at a time.
fn serial() -> MutexGuard<'static, ()> {
    static SERIAL: Mutex<()> = Mutex::new(());
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// `s2es_<tag>_<pid>_` (tags of at most 6 characters), so CI's `rm /dev/shm/s2es_*` also catches leftovers.
fn test_ns(tag: &str) -> String {
    assert!(tag.len() <= 6, "{tag}");
    format!("s2es_{tag}_{}_", std::process::id())
}

fn mode_name(m: WaitMode) -> &'static str {
    match m {
        WaitMode::Spin => "spin",
        WaitMode::Yield => "yield",
        WaitMode::Event => "event",
        WaitMode::Hybrid => "hybrid",
    }
}

fn mode_of(s: &str) -> WaitMode {
    match s {
        "spin" => WaitMode::Spin,
        "yield" => WaitMode::Yield,
        "event" => WaitMode::Event,
        _ => WaitMode::Hybrid,
    }
}

/// The default checks, but episodes of any length: the tests step far past 30.
fn long_episodes(agents: usize) -> Limits {
    Limits { max_steps: u32::MAX, ..Limits::for_agents(agents) }
}

fn config(ns: &str, agents: usize, wait: WaitMode) -> IoxConfig {
    IoxConfig { timeout: Duration::from_secs(1), wait, limits: long_episodes(agents), ..IoxConfig::new(ns, agents) }
}

/// Files of the namespace left in `/dev/shm` and whether its root directory exists.
fn leftovers(ns: &str) -> Vec<String> {
    let mut left: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with(ns)).collect()
        })
        .unwrap_or_default();
    let root = root_dir_of(ns);
    if root.exists() {
        left.push(root.display().to_string());
    }
    left
}

fn assert_clean(ns: &str) {
    let report = cleanup_namespace(ns);
    assert_eq!(report.alive_nodes, 0, "{ns}: nodes still alive after the run");
    let left = leftovers(ns);
    assert!(left.is_empty(), "{ns} left {left:?}");
}

/// A run's child processes: killed, reaped and cleaned up when dropped (also when a test fails).
struct Procs {
    ns: String,
    children: Vec<Child>,
}

impl Procs {
    fn new(ns: &str) -> Procs {
        Procs { ns: ns.to_string(), children: Vec::new() }
    }

    /// Spawn a child role: `agent` (`extra` = the message from which it stops answering, 0 = never),
    /// `liar` or `skipper` (`extra` = the message it lies at) or `world` (rounds forever).
    fn spawn(&mut self, role: &str, cfg: &IoxConfig, id: usize, extra: u32) -> usize {
        let spec = format!(
            "{role}|{}|{}|{id}|{}|{}|{extra}",
            cfg.namespace,
            cfg.agents,
            mode_name(cfg.wait),
            cfg.timeout.as_millis()
        );
        let child = Command::new(std::env::current_exe().expect("test binary"))
            .args(["--exact", CHILD_TEST, "--nocapture", "--test-threads=1", "-q"])
            .env(CHILD_ENV, spec)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn a child");
        self.children.push(child);
        self.children.len() - 1
    }

    /// Whether child `k` prints `line` (among the test harness's own lines) before it exits; a child
    /// exits within its timeout.
    fn prints(&mut self, k: usize, line: &str) -> bool {
        use std::io::BufRead;
        let Some(out) = self.children[k].stdout.take() else { return false };
        std::io::BufReader::new(out).lines().map_while(Result::ok).any(|l| l == line)
    }

    fn kill(&mut self, k: usize) {
        let _ = self.children[k].kill(); // SIGKILL
        let _ = self.children[k].wait();
    }

    /// Exit code of child `k` (None when it was killed by a signal or did not exit in time).
    fn wait(&mut self, k: usize, within: Duration) -> Option<i32> {
        let end = Instant::now() + within;
        loop {
            if let Some(status) = self.children[k].try_wait().expect("try_wait") {
                return status.code();
            }
            if Instant::now() > end {
                self.kill(k);
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.children {
            if c.try_wait().ok().flatten().is_none() {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
        cleanup_namespace(&self.ns);
    }
}

// ---------------------------------------------------------------------------------------------------
// Child roles.

/// Entry point of every child; without the environment variable it is an empty test.
#[test]
fn child_process() {
    let Ok(spec) = std::env::var(CHILD_ENV) else { return };
    let f: Vec<&str> = spec.split('|').collect();
    let cfg = IoxConfig {
        namespace: f[1].to_string(),
        agents: f[2].parse().unwrap(),
        wait: mode_of(f[4]),
        timeout: Duration::from_millis(f[5].parse().unwrap()),
        knowledge_per_phase: DEFAULT_KNOWLEDGE_PER_PHASE,
        services: KnowledgeServices::experience(),
        stall: None,
        limits: long_episodes(f[2].parse().unwrap()),
        config: 0,
    };
    let id: usize = f[3].parse().unwrap();
    let extra: u32 = f[6].parse().unwrap();
    let result = match f[0] {
        "agent" => suite_agent(&cfg, id, extra),
        "liar" => liar(&cfg, id, extra, Lie::Name),
        "skipper" => liar(&cfg, id, extra, Lie::Round),
        "world" => world_forever(&cfg),
        other => Err(TransportError::Handler(format!("unknown child role {other}"))),
    };
    let code = match result {
        Ok(()) => EXIT_STOPPED,
        Err(TransportError::PeerDead { who }) if who == WORLD_NODE => EXIT_WORLD_DEAD,
        Err(TransportError::Timeout { who, .. }) if who == WORLD_NODE => EXIT_WORLD_TIMEOUT,
        Err(e) => {
            eprintln!("iox test child {spec}: {e}");
            EXIT_OTHER
        }
    };
    std::process::exit(code);
}

/// How an agent lies at its message `lie_at`, past its link's own checks, straight into its reply slot.
#[derive(Clone, Copy)]
enum Lie {
    /// It answers in its neighbour's name.
    Name,
    /// It stamps the answer with a round five ahead.
    Round,
}

/// An honest agent of the conformance suite, that stops answering from message `hang_from` (0: never).
fn suite_agent(cfg: &IoxConfig, id: usize, hang_from: u32) -> Result<(), TransportError> {
    let mut agent = IoxAgent::create(cfg, id)?;
    let (link, bus) = agent.split();
    let tank = if hang_from > 0 { Tank::SilentFrom(hang_from) } else { Tank::Honest };
    // Never released: a silent agent stays alive and silent until it is killed.
    conformance::play_over(id, cfg.agents, tank, link, bus, &AtomicBool::new(false))
}

/// An honest agent of the conformance suite that tells `lie` at its message `lie_at`.
fn liar(cfg: &IoxConfig, id: usize, lie_at: u32, lie: Lie) -> Result<(), TransportError> {
    let mut agent = IoxAgent::create(cfg, id)?;
    let (link, bus) = agent.split();
    let mut player = Player::new(id, cfg.agents, Tank::Honest);
    let mut seen = 0;
    loop {
        let msg = link.recv()?;
        seen += 1;
        let Move::Reply(mut reply) = player.on(&msg, bus)? else { unreachable!("an honest tank answers") };
        if seen == lie_at {
            let seq = link.seq.get();
            let written = match lie {
                Lie::Name => {
                    reply.agent = ((id + 1) % cfg.agents) as u32;
                    link.outbox.write(0, seq, reply)
                }
                Lie::Round => link.outbox.write(0, seq + 5, reply),
            };
            assert!(written, "the reply slot exists");
            continue;
        }
        link.reply(&reply)?;
        if msg.phase() == Some(Phase::Stop) {
            link.farewell();
            return Ok(());
        }
    }
}

/// A world that runs Act rounds until something fails.
fn world_forever(cfg: &IoxConfig) -> Result<(), TransportError> {
    let mut world = IoxWorld::create(cfg)?;
    let mut replies = Vec::new();
    for step in 0.. {
        let msgs = vec![WorldMsg::new(Phase::Start, 0, step); cfg.agents];
        world.round(&msgs, &mut replies)?;
        if step == 0 {
            println!("first round done");
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------
// The world side of the tests.

/// A whole run: N agents of the conformance suite as processes, the world here driving them as the
/// suite does; then every agent must exit cleanly.
fn run_lockstep(ns: &str, n: usize, wait: WaitMode, steps: u32, episode: u32) {
    let cfg = config(ns, n, wait);
    let mut procs = Procs::new(ns);
    for i in 0..n {
        procs.spawn("agent", &cfg, i, 0);
    }
    {
        let mut world = IoxWorld::create(&cfg).expect("world");
        let mut tally = Tally::new(n);
        conformance::drive(&mut world, n, episode, steps, &mut tally).expect("lockstep run");
        assert_eq!(tally.published, n as u64 * steps as u64);
        // Knowledge is conserved: every publication reached every peer exactly once.
        assert_eq!(tally.received, vec![(n as u64 - 1) * steps as u64; n]);
    }
    for k in 0..n {
        assert_eq!(procs.wait(k, Duration::from_secs(10)), Some(EXIT_STOPPED), "agent_{k} exit");
    }
    drop(procs);
    assert_clean(ns);
}

#[test]
fn lockstep_yield_three_agents() {
    let _g = serial();
    run_lockstep(&test_ns("yield"), 3, WaitMode::Yield, 500, 7);
}

#[test]
fn lockstep_event_three_agents() {
    let _g = serial();
    run_lockstep(&test_ns("event"), 3, WaitMode::Event, 500, 7);
}

#[test]
fn lockstep_hybrid_three_agents() {
    let _g = serial();
    run_lockstep(&test_ns("hybrid"), 3, WaitMode::Hybrid, 500, 7);
}

#[test]
fn lockstep_spin_one_agent() {
    let _g = serial();
    run_lockstep(&test_ns("spin"), 1, WaitMode::Spin, 500, 7);
}

#[test]
fn two_namespaces_at_once_do_not_interfere() {
    let _g = serial();
    let runs: Vec<_> = [("ns_a", 1000u32), ("ns_b", 2000u32)]
        .into_iter()
        .map(|(tag, episode)| {
            let ns = test_ns(tag);
            std::thread::spawn(move || run_lockstep(&ns, 2, WaitMode::Hybrid, 300, episode))
        })
        .collect();
    for r in runs {
        r.join().expect("both runs complete");
    }
}

/// Agent 1 stops answering after `hang_after` messages; the world must name it.
fn stalled_agent(tag: &str, kill: bool) -> (TransportError, Duration, Procs, IoxConfig) {
    let ns = test_ns(tag);
    // The world gives up on a live but silent agent after the timeout (by default it waits on).
    let cfg = IoxConfig { stall: Some(Duration::from_secs(1)), ..config(&ns, 3, WaitMode::Hybrid) };
    let mut procs = Procs::new(&ns);
    procs.spawn("agent", &cfg, 0, 0);
    procs.spawn("agent", &cfg, 1, 21);
    procs.spawn("agent", &cfg, 2, 0);
    let mut world = IoxWorld::create(&cfg).expect("world");
    let mut replies = Vec::new();
    for step in 0..20 {
        world.round(&vec![WorldMsg::new(Phase::Start, 0, step); 3], &mut replies).expect("rounds before the stall");
    }
    let pid = procs.children[1].id();
    let killer = kill.then(|| {
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            // SAFETY: plain kill(2) of our own child.
            unsafe { libc_kill(pid as i32, 9) };
        })
    });
    let started = Instant::now();
    let err =
        world.round(&vec![WorldMsg::new(Phase::Start, 0, 20); 3], &mut replies).expect_err("the stalled round fails");
    let took = started.elapsed();
    if let Some(k) = killer {
        k.join().unwrap();
    }
    drop(world);
    (err, took, procs, cfg)
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// Agent 1 (`role`) lies at its third message; the world's third round must fail with `expected`.
fn lying_reply_is_refused(role: &str, expected: &str) {
    let _g = serial();
    let ns = test_ns(&role[..role.len().min(6)]);
    let cfg = config(&ns, 2, WaitMode::Yield);
    let mut procs = Procs::new(&ns);
    procs.spawn("agent", &cfg, 0, 0);
    procs.spawn(role, &cfg, 1, 3);
    {
        let mut world = IoxWorld::create(&cfg).expect("world");
        let mut replies = Vec::new();
        let mut round = |step| world.round(&vec![WorldMsg::new(Phase::Start, 0, step); 2], &mut replies);
        round(0).expect("round 1");
        round(1).expect("round 2");
        let err = round(2).expect_err("agent_1 lies in round 3");
        assert_eq!(err.to_string(), expected);
    }
    procs.wait(0, Duration::from_secs(10));
    procs.wait(1, Duration::from_secs(10));
    drop(procs);
    assert_clean(&ns);
}

#[test]
fn a_reply_in_another_agents_name_is_refused_naming_its_sender() {
    lying_reply_is_refused("liar", "world rejected a reply from agent_1: agent is 0 on agent_1's own service");
}

#[test]
fn a_reply_stamped_with_another_round_is_refused_naming_its_sender() {
    lying_reply_is_refused("skipper", "world rejected a reply from agent_1: seq is 8 in round 3");
}

#[test]
fn agents_stay_until_the_world_has_read_their_stop_replies() {
    let _g = serial();
    let ns = test_ns("left");
    let cfg = config(&ns, 2, WaitMode::Yield);
    let mut procs = Procs::new(&ns);
    procs.spawn("agent", &cfg, 0, 0);
    procs.spawn("agent", &cfg, 1, 0);
    {
        let mut world = IoxWorld::create(&cfg).expect("world");
        let stop = vec![WorldMsg::new(Phase::Stop, 0, 0); 2];
        world.deliver(&stop).expect("stop sent");
        // A busy world reads the replies late; a tank gone by then could take its reply along.
        std::thread::sleep(Duration::from_millis(300));
        for k in 0..2 {
            assert!(procs.children[k].try_wait().expect("try_wait").is_none(), "agent_{k} left before the world");
        }
        assert_eq!(world.collect(&stop, false).expect("replies"), 2);
    }
    assert_eq!(procs.wait(0, Duration::from_secs(10)), Some(EXIT_STOPPED));
    assert_eq!(procs.wait(1, Duration::from_secs(10)), Some(EXIT_STOPPED));
    drop(procs);
    assert_clean(&ns);
}

#[test]
fn killed_agent_is_reported_dead_by_name() {
    let _g = serial();
    let (err, took, mut procs, cfg) = stalled_agent("kill", true);
    assert!(matches!(&err, TransportError::PeerDead { who } if who == "agent_1"), "got {err}");
    assert!(took < cfg.timeout * 3, "noticed after {took:?}");
    assert_eq!(err.to_string(), "agent_1 is dead (its process exited or was killed)");
    // The survivors see the world leave and stop with PeerDead(world).
    assert_eq!(procs.wait(0, Duration::from_secs(10)), Some(EXIT_WORLD_DEAD));
    assert_eq!(procs.wait(2, Duration::from_secs(10)), Some(EXIT_WORLD_DEAD));
    procs.wait(1, Duration::from_secs(5));
    let ns = cfg.namespace.clone();
    drop(procs);
    assert_clean(&ns);
}

#[test]
fn silent_agent_times_out_by_name() {
    let _g = serial();
    let (err, took, mut procs, cfg) = stalled_agent("silent", false);
    match &err {
        TransportError::Timeout { who, waited_ms } => {
            assert_eq!(who, "agent_1");
            assert!(*waited_ms >= 1000);
        }
        other => panic!("expected a timeout, got {other}"),
    }
    assert!(took >= cfg.timeout && took < cfg.timeout * 3, "took {took:?}");
    // The agents allow the world twice the timeout, so the world reports first and they see it leave.
    assert_eq!(procs.wait(0, Duration::from_secs(10)), Some(EXIT_WORLD_DEAD));
    assert_eq!(procs.wait(2, Duration::from_secs(10)), Some(EXIT_WORLD_DEAD));
    procs.kill(1);
    let ns = cfg.namespace.clone();
    drop(procs);
    assert_clean(&ns);
}

#[test]
fn killed_world_is_noticed_by_an_agent() {
    let _g = serial();
    let ns = test_ns("wkill");
    let cfg = config(&ns, 1, WaitMode::Event);
    let mut procs = Procs::new(&ns);
    procs.spawn("world", &cfg, 0, 0);
    {
        let mut agent = IoxAgent::create(&cfg, 0).expect("agent");
        let mut answered = 0;
        while answered < 20 {
            match agent.recv() {
                Ok(msg) => {
                    agent.reply(&AgentMsg::reply_to(0, &msg)).expect("reply");
                    answered += 1;
                }
                // The world process may still be starting.
                Err(TransportError::Timeout { .. }) if answered == 0 => {}
                Err(e) => panic!("before the kill: {e}"),
            }
        }
        procs.kill(0);
        let started = Instant::now();
        let err = loop {
            // A message sent just before the kill may still be queued.
            match agent.recv() {
                Ok(msg) => {
                    if let Err(e) = agent.reply(&AgentMsg::reply_to(0, &msg)) {
                        break e;
                    }
                }
                Err(e) => break e,
            }
            assert!(started.elapsed() < Duration::from_secs(10), "the agent never noticed");
        };
        let took = started.elapsed();
        assert!(matches!(&err, TransportError::PeerDead { who } if who == "world"), "got {err}");
        assert!(took < cfg.timeout * 3, "noticed after {took:?}");
    }
    // The agent's node cleaned the dead world's resources when it was dropped; the rest goes now.
    drop(procs);
    assert_clean(&ns);
}

#[test]
fn cleanup_after_every_process_was_killed() {
    let _g = serial();
    let ns = test_ns("allkil");
    let cfg = config(&ns, 2, WaitMode::Yield);
    let mut procs = Procs::new(&ns);
    procs.spawn("world", &cfg, 0, 0);
    procs.spawn("agent", &cfg, 0, 0);
    procs.spawn("agent", &cfg, 1, 0);
    // Kill only once every process is past its creation (a node killed while it creates its ports
    // may leave what no cleanup can attribute): the world's first round needs both agents.
    assert!(procs.prints(0, "first round done"), "the run never came up");
    for k in 0..3 {
        procs.kill(k);
    }
    assert!(!leftovers(&ns).is_empty(), "SIGKILL leaves resources");
    let report = cleanup_namespace(&ns);
    assert_eq!((report.dead_nodes, report.alive_nodes), (3, 0), "{report:?}");
    assert!(leftovers(&ns).is_empty(), "{:?}", leftovers(&ns));
    drop(procs);
    assert_clean(&ns);
}

#[test]
fn agent_without_world_times_out() {
    let _g = serial();
    let ns = test_ns("nowrld");
    let cfg = IoxConfig { timeout: Duration::from_millis(300), ..config(&ns, 1, WaitMode::Hybrid) };
    {
        let mut agent = IoxAgent::create(&cfg, 0).expect("agent");
        let err = agent.recv().expect_err("no world");
        assert!(matches!(&err, TransportError::Timeout { who, .. } if who == "world"), "got {err}");
    }
    assert_clean(&ns);
}

#[test]
fn a_process_that_read_another_configuration_is_refused_at_open_by_name() {
    let _g = serial();
    let ns = test_ns("conf");
    let cfg = config(&ns, 2, WaitMode::Yield);
    {
        let _first = IoxAgent::create(&IoxConfig { config: 7, ..cfg.clone() }, 0).expect("agent 0");
        let err = IoxAgent::create(&cfg, 1).err().expect("agent 1 read another configuration");
        let text = err.to_string();
        assert!(matches!(err, TransportError::Protocol(_)), "got {text}");
        assert!(
            text.contains("agent_1 read another configuration (digest 0000000000000000)")
                && text.contains("(digest 0000000000000007)"),
            "{text}"
        );
    }
    assert_clean(&ns);
}

#[test]
fn protocol_version_mismatch_is_refused_at_open() {
    let _g = serial();
    let ns = test_ns("vers");
    let cfg = config(&ns, 2, WaitMode::Yield);
    {
        let _old = IoxAgent::create_with_version(&cfg, 0, PROTOCOL_VERSION + 1).expect("agent of another version");
        let expect_mismatch = |err: TransportError| {
            let text = err.to_string();
            assert!(matches!(err, TransportError::Protocol(_)), "got {text}");
            assert!(
                text.contains(&format!("speaks protocol {PROTOCOL_VERSION}"))
                    && text.contains(&format!("with protocol {}", PROTOCOL_VERSION + 1)),
                "{text}"
            );
        };
        expect_mismatch(IoxAgent::create(&cfg, 1).err().expect("agent 1 refused"));
        expect_mismatch(IoxWorld::create(&cfg).err().expect("world refused"));
    }
    assert_clean(&ns);
}

#[test]
fn knowledge_bus_in_one_process() {
    let _g = serial();
    let ns = test_ns("bus");
    let cfg =
        IoxConfig { knowledge_per_phase: 2, timeout: Duration::from_millis(300), ..config(&ns, 2, WaitMode::Yield) };
    {
        let mut a0 = IoxAgent::create(&cfg, 0).expect("agent 0");
        let mut a1 = IoxAgent::create(&cfg, 1).expect("agent 1");
        let experience = |sender| conformance::experience(sender, 3, 4);
        // No world here: each test step sets the round the agents are handling.
        let at = |a: &IoxAgent, round: u64| a.link.seq.set(round);
        let drained = |a: &mut IoxAgent, from: Senders| {
            let mut got = Vec::new();
            a.drain(KnowledgeKind::Augmented, &from, &mut got).map(|()| got.iter().map(Knowledge::sender).collect())
        };
        let refusal = |r: Result<Vec<usize>, TransportError>| r.expect_err("refused").to_string();
        (at(&a0, 2), at(&a1, 2));
        assert!(
            refusal(drained(&mut a1, Senders::NONE.with(0)))
                .contains("seq is 0, expected 1: announced, but it has written no message yet")
        );
        assert_eq!(a0.publish(&experience(0)).unwrap(), 1, "one write reaches the one peer");
        assert_eq!(
            drained(&mut a0, Senders::NONE.with(0)).unwrap(),
            Vec::<usize>::new(),
            "own publications are skipped"
        );
        // In the round it was written a message is one a receiver must not have read yet.
        let early = refusal(drained(&mut a1, Senders::NONE.with(0)));
        assert!(early.contains("agent_1 rejected augmented experience from agent_0: seq is 2, expected 1: its message of round 1 was overwritten before agent_1 read it"), "{early}");
        at(&a1, 3);
        assert_eq!(drained(&mut a1, Senders::NONE.with(1)).unwrap(), Vec::<usize>::new(), "agent_0 was not announced");
        assert_eq!(drained(&mut a1, Senders::NONE.with(0)).unwrap(), vec![0]);
        assert_eq!(drained(&mut a1, Senders::EVERY).unwrap(), vec![0], "a slot is read, not consumed");
        // A sender announced in a round in which it wrote nothing.
        at(&a1, 4);
        assert!(
            refusal(drained(&mut a1, Senders::NONE.with(0)))
                .contains("seq is 2, expected 3: announced, but its slot holds an older message")
        );
        // A publication in someone else's name is for its receivers to refuse: it came over agent 1's
        // own service, so agent 0 names agent 1.
        a1.publish(&experience(0)).unwrap();
        at(&a0, 5);
        let err = refusal(drained(&mut a0, Senders::EVERY));
        assert!(
            err.contains("agent_0 rejected augmented experience from agent_1: sender is 0 on agent_1's own service"),
            "{err}"
        );
        // A second agent_1 cannot take agent_1's place.
        assert!(IoxAgent::create(&cfg, 1).is_err());
        // A write that finds a reader gone is an error at once, not a wait, naming the peer.
        drop(a1);
        let err = a0.publish(&experience(0)).expect_err("agent_1 is gone");
        assert!(matches!(&err, TransportError::PeerDead { who } if who == "agent_1"), "got {err}");
    }
    assert_clean(&ns);
}

#[test]
fn bad_configurations_are_refused() {
    for cfg in [
        IoxConfig::new("", 1),
        IoxConfig::new("has/slash", 1),
        IoxConfig::new("much_too_long_namespace", 1),
        IoxConfig::new("ok_", 0),
        IoxConfig { knowledge_per_phase: 0, ..IoxConfig::new("ok_", 1) },
    ] {
        assert!(matches!(IoxWorld::create(&cfg), Err(TransportError::Middleware(_))), "{cfg:?}");
    }
    assert!(IoxAgent::create(&IoxConfig::new(test_ns("range"), 2), 2).is_err());
    assert_clean(&test_ns("range"));
}

#[test]
fn namespace_for_is_short_stable_and_distinct() {
    let dir = std::env::temp_dir();
    let a = namespace_for(&dir);
    assert_eq!(a, namespace_for(&dir.join(".")));
    assert_ne!(a, namespace_for(&dir.join("other-run")));
    assert!(check_namespace(&a).is_ok(), "{a}");
    assert!(a.starts_with("s2es_") && a.ends_with('_') && a.len() == 18, "{a}");
}

/// Not a test: µs per round (world → N agents → world, no knowledge) for each N and wait mode.
/// `cargo test --release -p s2es-common iox::tests::bench_rounds -- --ignored --nocapture`
#[test]
#[ignore]
fn bench_rounds() {
    let _g = serial();
    for wait in [WaitMode::Yield, WaitMode::Hybrid, WaitMode::Event] {
        for n in [1usize, 5, 15, 30] {
            let ns = test_ns(&format!("b{}{n}", &mode_name(wait)[..1]));
            let cfg = IoxConfig { timeout: Duration::from_secs(5), ..config(&ns, n, wait) };
            let mut procs = Procs::new(&ns);
            for i in 0..n {
                procs.spawn("agent", &cfg, i, 0);
            }
            let setup = Instant::now();
            let mut world = IoxWorld::create(&cfg).expect("world");
            let setup = setup.elapsed();
            let mut replies = Vec::new();
            let rounds: u32 = if n <= 5 { 20_000 } else { 5_000 };
            let mut times = Vec::with_capacity(rounds as usize);
            let msgs = vec![WorldMsg::new(Phase::Hello, 0, 0); n];
            world.round(&msgs, &mut replies).unwrap();
            let total = Instant::now();
            for step in 0..rounds {
                let msgs = vec![WorldMsg::new(Phase::Start, 0, step); n];
                let t = Instant::now();
                world.round(&msgs, &mut replies).unwrap();
                times.push(t.elapsed().as_secs_f64() * 1e6);
            }
            let total = total.elapsed();
            world.round(&vec![WorldMsg::new(Phase::Stop, 0, 0); n], &mut replies).unwrap();
            drop(world);
            times.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let mean = total.as_secs_f64() * 1e6 / rounds as f64;
            println!(
                "bench {:<6} N={n:>2}: {mean:8.1} µs/round mean, p50 {:7.1}, p99 {:8.1} ({rounds} rounds; barrier {:.0} ms)",
                mode_name(wait),
                times[times.len() / 2],
                times[times.len() * 99 / 100],
                setup.as_secs_f64() * 1e3
            );
            for k in 0..n {
                assert_eq!(procs.wait(k, Duration::from_secs(10)), Some(EXIT_STOPPED));
            }
            drop(procs);
            assert_clean(&ns);
        }
    }
}
