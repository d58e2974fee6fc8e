//! The Zenoh transport over loopback, world and agents as threads of this test (each with its own
//! session and TCP link, as separate processes would have).

use super::*;
use s2es_common::checks::Limits;
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::PROTOCOL_VERSION;
use s2es_common::messages::{Knowledge, KnowledgeKind, Phase};
use s2es_transport::{AgentLink, KnowledgeBus};
use std::thread;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn config(agents: usize) -> ZenohConfig {
    let port = free_port();
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
    ZenohConfig {
        prefix: format!("s2es/test_{}_{nanos}", std::process::id()),
        agents,
        listen: format!("tcp/127.0.0.1:{port}"),
        connect: format!("tcp/127.0.0.1:{port}"),
        timeout: Duration::from_millis(3000),
        stall: Some(Duration::from_millis(3000)),
        limits: Limits::for_agents(agents),
        version: PROTOCOL_VERSION,
        config: 0,
    }
}

/// The world's creation waits for the agents, so it runs beside them.
fn world_thread(cfg: &ZenohConfig) -> thread::JoinHandle<Result<ZenohWorld, TransportError>> {
    let cfg = cfg.clone();
    thread::spawn(move || ZenohWorld::create(&cfg))
}

/// An agent, retrying while the world's router is not listening yet.
fn agent(cfg: &ZenohConfig, id: usize) -> ZenohAgent {
    ZenohAgent::create(cfg, id, KnowledgeServices::experience()).unwrap()
}

fn round(world: &mut ZenohWorld, phase: Phase) -> Result<Vec<AgentMsg>, TransportError> {
    let msgs = vec![WorldMsg::new(phase, 0, 0); world.cfg.agents];
    let mut replies = Vec::new();
    world.round(&msgs, &mut replies).map(|_| replies)
}

#[test]
fn a_round_and_knowledge_between_tanks_over_loopback() {
    let cfg = config(3);
    let world = world_thread(&cfg);
    thread::sleep(Duration::from_millis(200));
    let tanks: Vec<_> = (0..3)
        .map(|id| {
            let cfg = cfg.clone();
            thread::spawn(move || -> Result<Vec<usize>, TransportError> {
                let mut a = agent(&cfg, id);
                let (link, bus) = a.split();
                let hello = link.recv()?;
                assert_eq!(hello.phase(), Some(Phase::Hello));
                // Knowledge first, then the reply: it is queued at every peer before the next round.
                assert_eq!(bus.publish(&s2es_transport::conformance::experience(id, 0))?, 2);
                link.reply(&AgentMsg::reply_to(id, &hello))?;
                let learn = link.recv()?;
                let mut got = Vec::new();
                bus.drain(KnowledgeKind::Augmented, s2es_common::messages::EVERY_SENDER, &mut got)?;
                link.reply(&AgentMsg::reply_to(id, &learn))?;
                Ok(got.iter().map(Knowledge::sender).collect())
            })
        })
        .collect();
    let mut world = world.join().unwrap().unwrap();
    let replies = round(&mut world, Phase::Hello).unwrap();
    assert_eq!(replies.iter().map(|r| r.agent).collect::<Vec<_>>(), vec![0, 1, 2], "answers in id order");
    round(&mut world, Phase::Stop).unwrap();
    for (id, t) in tanks.into_iter().enumerate() {
        let mut senders = t.join().unwrap().unwrap();
        senders.sort();
        let peers: Vec<usize> = (0..3).filter(|&j| j != id).collect();
        assert_eq!(senders, peers, "agent_{id} drains every peer's message and not its own");
    }
}

#[test]
fn another_protocol_version_is_refused_at_start() {
    let cfg = config(1);
    let world = world_thread(&cfg);
    thread::sleep(Duration::from_millis(200));
    let old = ZenohConfig { version: PROTOCOL_VERSION - 1, ..cfg.clone() };
    let _tank = agent(&old, 0);
    let err = world.join().unwrap().err().expect("refused");
    let text = err.to_string();
    assert!(matches!(err, TransportError::Protocol(_)), "{text}");
    assert!(text.contains(&format!("agent_0 speaks protocol {}", PROTOCOL_VERSION - 1)), "{text}");
    assert!(text.contains(&format!("world speaks protocol {PROTOCOL_VERSION}")), "{text}");
}

#[test]
fn a_tank_that_read_another_configuration_is_refused_by_name() {
    let cfg = ZenohConfig { config: 1, ..config(1) };
    let world = world_thread(&cfg);
    thread::sleep(Duration::from_millis(200));
    let _tank = agent(&ZenohConfig { config: 2, ..cfg.clone() }, 0);
    let err = world.join().unwrap().err().expect("refused");
    let text = err.to_string();
    assert!(matches!(err, TransportError::Protocol(_)), "{text}");
    assert!(text.starts_with("protocol violation: agent_0 read another configuration than world"), "{text}");
}

#[test]
fn a_vanished_tank_is_named_within_the_timeout() {
    let cfg = config(2);
    let world = world_thread(&cfg);
    thread::sleep(Duration::from_millis(200));
    let keep = agent(&cfg, 0);
    let gone = agent(&cfg, 1);
    let mut world = world.join().unwrap().unwrap();
    drop(gone);
    let started = Instant::now();
    let err = round(&mut world, Phase::Hello).unwrap_err();
    assert!(matches!(&err, TransportError::PeerDead { who } if who == "agent_1"), "got {err}");
    assert!(started.elapsed() < cfg.timeout, "named after {:?}", started.elapsed());
    drop(keep);
}

#[test]
fn an_unreachable_world_is_one_line_within_the_timeout() {
    let cfg = ZenohConfig { timeout: Duration::from_millis(500), ..config(1) };
    let started = Instant::now();
    let err = ZenohAgent::create(&cfg, 0, KnowledgeServices::experience()).err().expect("no world");
    let text = err.to_string();
    assert!(matches!(err, TransportError::Unusable(_)), "{text}");
    assert!(text.starts_with(&format!("cannot reach the world at {}", cfg.connect)), "{text}");
    assert!(!text.contains('\n'));
    assert!(started.elapsed() < Duration::from_secs(5), "gave up after {:?}", started.elapsed());
}

#[test]
fn a_reply_in_another_tanks_name_is_rejected_naming_the_key_owner() {
    let cfg = config(2);
    let world = world_thread(&cfg);
    thread::sleep(Duration::from_millis(200));
    let _a = agent(&cfg, 0);
    let mut b = agent(&cfg, 1);
    let mut world = world.join().unwrap().unwrap();
    let liar = thread::spawn(move || {
        let hello = b.link.recv().unwrap();
        // agent_1's reply that says it is agent_0, on agent_1's key.
        let mut frame = Vec::new();
        wire::encode_reply(&AgentMsg::reply_to(0, &hello), PROTOCOL_VERSION, &mut frame);
        put(&b.link.reply, &frame).unwrap();
        thread::sleep(Duration::from_millis(500));
    });
    let err = round(&mut world, Phase::Hello).unwrap_err();
    liar.join().unwrap();
    let text = err.to_string();
    assert_eq!(text, "world rejected a reply from agent_1: agent is 0 on agent_1's own service");
}
