//! The Zenoh transport over loopback, world and agents as threads of this test (each with its own
//! session and TCP link, as separate processes would have): what only this backend has (its opening
//! handshake, lies written on the wire past a link's checks, TLS and access control, its batches).
//! The contract's cases are the conformance suite's (`tests/conformance.rs`).

use super::*;
use s2es_common::checks::Limits;
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::PROTOCOL_VERSION;
use s2es_common::messages::{Knowledge, KnowledgeKind, Phase};
use s2es_transport::{AgentLink, KnowledgeBus};
use std::thread;
use zenoh::Wait;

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
        tls: None,
        lowlatency: true,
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

// ---------------------------------------------------------------------------------------------------
// TLS and access control (issue 21).

/// A fresh folder standing for a run folder, removed on drop.
struct RunFolder(std::path::PathBuf);

impl RunFolder {
    fn new(tag: &str) -> RunFolder {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
        let dir = std::env::temp_dir().join(format!("s2es-zenoh-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        RunFolder(dir)
    }

    /// This folder with the credentials of a run of `agents` tanks whose world is reached at 127.0.0.1.
    fn issued(tag: &str, agents: usize) -> RunFolder {
        let f = RunFolder::new(tag);
        tls::issue(&f.0, agents, &["127.0.0.1".into()]).unwrap();
        f
    }

    fn tls(&self) -> Option<std::path::PathBuf> {
        Some(self.0.join(s2es_common::files::TLS_DIR))
    }
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn credentials_are_owner_only_and_a_readable_key_is_refused() {
    use std::os::unix::fs::PermissionsExt;
    let run = RunFolder::issued("modes", 2);
    let mode = |rel: &str| std::fs::metadata(run.0.join(rel)).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode("tls"), 0o700);
    for role in ["world", "agent_0", "agent_1"] {
        assert_eq!(mode(&s2es_common::files::tls_key(role)), 0o600, "{role}");
        assert!(run.0.join(s2es_common::files::tls_cert(role)).is_file());
    }
    assert!(!run.0.join("tls/ca.key").exists(), "the authority's key is never written");
    let key = run.0.join(s2es_common::files::tls_key("agent_1"));
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
    let cfg = ZenohConfig { tls: run.tls(), ..config(2) };
    let err = ZenohAgent::create(&cfg, 1, KnowledgeServices::experience()).err().expect("refused");
    let text = err.to_string();
    assert!(matches!(err, TransportError::Unusable(_)), "{text}");
    assert!(text.contains("agent_1.key: other users can read it (mode 644); chmod 600 it"), "{text}");
    std::fs::remove_file(run.0.join(s2es_common::files::tls_cert("agent_0"))).unwrap();
    let text = ZenohAgent::create(&cfg, 0, KnowledgeServices::experience()).err().expect("refused").to_string();
    assert!(text.contains("agent_0.pem") && !text.contains('\n'), "{text}");
    // A damaged or foreign file is named as such, not reported as a world that cannot be reached.
    let refused = |rel: &str, bytes: &[u8]| {
        let path = run.0.join(rel);
        std::fs::write(&path, bytes).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        ZenohAgent::create(&cfg, 1, KnowledgeServices::experience()).err().expect("refused").to_string()
    };
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    let good = std::fs::read(run.0.join(s2es_common::files::tls_cert("agent_1"))).unwrap();
    let text = refused(&s2es_common::files::tls_cert("agent_1"), b"hello");
    assert!(text.contains("agent_1.pem: not a PEM CERTIFICATE (its first line is not -----BEGIN"), "{text}");
    let cut = &good[..good.len() / 2];
    let text = refused(&s2es_common::files::tls_cert("agent_1"), cut);
    assert!(text.contains("agent_1.pem: not a PEM CERTIFICATE (no -----END CERTIFICATE----- line)"), "{text}");
    let mut garbled = good.clone();
    garbled[40] = b'*';
    let text = refused(&s2es_common::files::tls_cert("agent_1"), &garbled);
    assert!(text.contains("agent_1.pem: a damaged PEM CERTIFICATE"), "{text}");
    std::fs::write(run.0.join(s2es_common::files::tls_cert("agent_1")), &good).unwrap();
    let text = refused(&s2es_common::files::tls_key("agent_1"), &good);
    assert!(text.contains("agent_1.key: not a PEM PRIVATE KEY"), "{text}");
    assert!(!text.contains('\n'), "{text}");
}

/// Over TLS a run's tanks do their round, while a stranger without certificates and one with another
/// run's cannot connect at all, and a process holding agent_2's certificate that speaks as agent_1 is
/// neither heard nor hears anything: its reply frame would have stopped the round, and an observer of
/// the run (agent_0's certificate) would have seen its token and its episode, had the router let
/// them through; the observer does see the run's own tokens.
#[test]
fn over_tls_only_the_runs_processes_get_in_and_each_only_as_itself() {
    let run = RunFolder::issued("run", 3);
    let other = RunFolder::issued("other", 3);
    let cfg = ZenohConfig { tls: run.tls(), ..config(3) };
    let world = world_thread(&cfg);
    thread::sleep(Duration::from_millis(200));
    let tanks: Vec<_> = (0..3)
        .map(|id| {
            let cfg = cfg.clone();
            thread::spawn(move || -> Result<(), TransportError> {
                let mut a = agent(&cfg, id);
                let (link, _) = a.split();
                let hello = link.recv()?;
                link.reply(&AgentMsg::reply_to(id, &hello))?;
                let stop = link.recv()?;
                link.reply(&AgentMsg::reply_to(id, &stop))
            })
        })
        .collect();
    let mut world = world.join().unwrap().unwrap();

    let quick = Duration::from_millis(1500);
    let plain = ZenohConfig { tls: None, timeout: quick, ..cfg.clone() };
    let text = open_session(&plain, "agent_1").err().expect("no TLS: refused").to_string();
    assert!(text.contains("cannot reach the world"), "{text}");
    let foreign = ZenohConfig { tls: other.tls(), timeout: quick, ..cfg.clone() };
    let text = open_session(&foreign, "agent_1").err().expect("another run's certificates: refused").to_string();
    assert!(text.contains("cannot reach the world") && text.contains("over TLS"), "{text}");

    // agent_2's certificate and key, presented as agent_1's.
    let impostor = RunFolder::new("impostor");
    let dir = impostor.tls().unwrap();
    std::fs::create_dir(&dir).unwrap();
    let from = run.tls().unwrap();
    for (src, dst) in [("ca.pem", "ca.pem"), ("agent_2.pem", "agent_1.pem"), ("agent_2.key", "agent_1.key")] {
        std::fs::copy(from.join(src), dir.join(dst)).unwrap();
    }
    let fake = ZenohConfig { tls: impostor.tls(), ..cfg.clone() };
    let session = open_session(&fake, "agent_1").expect("a certificate of the run gets a link");
    let snoop = subscribe(&session, cfg.key("**"), 1024).unwrap();
    let token = session
        .liveliness()
        .declare_token(cfg.key(&format!("alive/agent_1/v{}/c{:016x}", PROTOCOL_VERSION + 7, cfg.config)))
        .wait()
        .unwrap();
    let observer = open_session(&cfg, "agent_0").unwrap();
    let tokens = observer
        .liveliness()
        .declare_subscriber(cfg.key("alive/**"))
        .history(true)
        .with(zenoh::handlers::FifoChannel::new(64))
        .wait()
        .unwrap();
    let knowledge = subscribe(&observer, cfg.key("knowledge/*/*"), 64).unwrap();
    let reply = publisher(&session, cfg.key("replies/agent_1")).unwrap();
    put(&reply, b"not a reply").unwrap();
    let episodes = publisher(&session, cfg.key("knowledge/episodes/agent_1")).unwrap();
    put(&episodes, b"not an episode").unwrap();
    thread::sleep(Duration::from_millis(500));

    let replies = round(&mut world, Phase::Hello).expect("the run is unharmed");
    assert_eq!(replies.iter().map(|r| r.agent).collect::<Vec<_>>(), vec![0, 1, 2]);
    round(&mut world, Phase::Stop).unwrap();
    for t in tanks {
        t.join().unwrap().unwrap();
    }
    assert!(snoop.try_recv().unwrap().is_none(), "the impostor heard nothing of the run");
    assert!(knowledge.try_recv().unwrap().is_none(), "the impostor's episode reached no one");
    let mut seen = Vec::new();
    while let Ok(Some(s)) = tokens.try_recv() {
        seen.push(s.key_expr().as_str().to_string());
    }
    let has = |part: String| seen.iter().any(|k| k.contains(&part));
    assert!(has(format!("alive/agent_1/v{PROTOCOL_VERSION}/")) && has("alive/world/".into()), "{seen:?}");
    assert!(!has(format!("/v{}/", PROTOCOL_VERSION + 7)), "the impostor's token reached no one: {seen:?}");
    drop((token, session, observer));
}

#[test]
fn low_latency_links_only_where_every_message_fits_one_batch() {
    use s2es_common::config::build::ConfigBuilder;
    let run = |sets: &[&str]| {
        let mut b = ConfigBuilder::new();
        for s in sets {
            b.set(s).unwrap();
        }
        ZenohConfig::from_run(&b.build().unwrap(), std::path::Path::new("/tmp/run"))
    };
    assert!(run(&[]).lowlatency, "the spec's 30-step episodes fit");
    assert!(run(&["run.size=25"]).lowlatency, "and its 50-step ones");
    assert!(!run(&["run.algo=episode-sharing", "run.max_steps=1000"]).lowlatency);
}

#[test]
fn an_episode_longer_than_one_batch_travels_whole() {
    // 1 000 transitions are ~164 KB, more than a low-latency link carries: such a run keeps Zenoh's
    // splitting links, and the episode arrives whole.
    const LEN: usize = 1000;
    let mut cfg = config(2);
    cfg.limits.max_steps = LEN as u32;
    cfg.lowlatency = wire::fits_one_batch(LEN);
    assert!(!cfg.lowlatency);
    let kinds = KnowledgeServices::of(&[KnowledgeKind::Episode], LEN);
    let world = world_thread(&cfg);
    let tanks: Vec<_> = (0..2)
        .map(|id| {
            let cfg = cfg.clone();
            thread::spawn(move || -> Result<Vec<usize>, TransportError> {
                let mut a = ZenohAgent::create(&cfg, id, kinds)?;
                let (link, bus) = a.split();
                let hello = link.recv()?;
                if id == 0 {
                    let t = |step| s2es_common::messages::RegularExperience {
                        sender: 0,
                        episode: 0,
                        step,
                        reward: 0.0,
                        action: 1,
                        next_valid: 0b11111,
                        terminal: 0,
                        _pad: 0,
                        obs: [0.5; s2es_common::messages::OBS_LEN],
                        next_obs: [0.25; s2es_common::messages::OBS_LEN],
                    };
                    bus.publish(&Knowledge::Episode((0..LEN as u32).map(t).collect()))?;
                }
                link.reply(&AgentMsg::reply_to(id, &hello))?;
                let next = link.recv()?;
                let mut got = Vec::new();
                bus.drain(KnowledgeKind::Episode, &s2es_common::messages::Senders::EVERY, &mut got)?;
                link.reply(&AgentMsg::reply_to(id, &next))?;
                Ok(got
                    .iter()
                    .map(|k| match k {
                        Knowledge::Episode(e) => e.len(),
                        _ => 0,
                    })
                    .collect())
            })
        })
        .collect();
    let mut world = world.join().unwrap().unwrap();
    round(&mut world, Phase::Hello).unwrap();
    round(&mut world, Phase::Stop).unwrap();
    let got: Vec<Vec<usize>> = tanks.into_iter().map(|t| t.join().unwrap().unwrap()).collect();
    assert_eq!(got, vec![vec![], vec![LEN]], "agent_1 receives agent_0's whole episode");
}
