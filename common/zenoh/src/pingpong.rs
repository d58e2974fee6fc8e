//! Zenoh's own floor under a round, for `s2es bench`: a message from the world's router to a tank's
//! coordination key and the tank's answer on its reply key, between two processes, with the link
//! settings of a run — TLS, its credentials and the router's access control, or plain TCP. The bench
//! prints it beside the empty round of the transport, as it prints the barrier beside iceoryx2's.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use s2es_common::checks::Limits;
use s2es_common::files;
use s2es_common::messages::PROTOCOL_VERSION;
use s2es_common::names::agent_name;
use s2es_transport::{TransportError, millis};

use crate::session::{WORLD, ZenohConfig, open_session, publisher, put, subscribe};

/// How long the pinging side waits for its first answer while the other process starts.
const FIRST_ANSWER: Duration = Duration::from_secs(10);

/// The setting of a ping–pong between the router at `endpoint` (`tcp/<host>:<port>`) and one tank,
/// `tls`: the credentials folder of a one-tank run ([`crate::tls::issue`]), or `None` for plain TCP.
pub fn config(endpoint: &str, prefix: &str, tls: Option<PathBuf>) -> ZenohConfig {
    let timeout = Duration::from_secs(5);
    ZenohConfig {
        prefix: prefix.to_string(),
        agents: 1,
        listen: endpoint.to_string(),
        connect: endpoint.to_string(),
        timeout,
        stall: Some(timeout),
        limits: Limits::for_agents(1),
        version: PROTOCOL_VERSION,
        config: 0,
        tls,
        // As a run of the default episode length.
        lowlatency: true,
    }
}

/// The answering side (as `agent_0`): sends back every message until an empty one, or until the
/// pinging side is silent for the timeout.
pub fn pong(cfg: &ZenohConfig) -> Result<(), TransportError> {
    let me = agent_name(0);
    let session = open_session(cfg, &me)?;
    let inbox = subscribe(&session, cfg.key(&format!("coord/{me}")), 4)?;
    let back = publisher(&session, cfg.key(&format!("replies/{me}")))?;
    loop {
        match inbox.recv_timeout(FIRST_ANSWER.max(cfg.timeout)) {
            Ok(Some(s)) => {
                let bytes = s.payload().to_bytes();
                if bytes.is_empty() {
                    return Ok(());
                }
                put(&back, &bytes)?;
            }
            _ => return Err(TransportError::Timeout { who: WORLD.into(), waited_ms: millis(cfg.timeout) }),
        }
    }
}

/// The pinging side (as the world's router): starts the answering process with `start` once it
/// listens, then times `rounds` round trips of a 64-byte message (a coordination frame's size) after
/// as many unmeasured ones; returns the mean µs of one, and the other process, told to stop (on an
/// error it stops on its own within its timeout).
pub fn ping<C>(
    cfg: &ZenohConfig,
    rounds: u32,
    start: impl FnOnce() -> std::io::Result<C>,
) -> Result<(f64, C), TransportError> {
    let me = agent_name(0);
    let session = open_session(cfg, WORLD)?;
    let out = publisher(&session, cfg.key(&format!("coord/{me}")))?;
    let inbox = subscribe(&session, cfg.key(&format!("replies/{me}")), 4)?;
    let other = start().map_err(|e| TransportError::Unusable(format!("cannot start the answering process: {e}")))?;
    let frame = [7u8; 64];
    // Until the first answer: the other process connects and its subscription reaches the router.
    let started = Instant::now();
    loop {
        put(&out, &frame)?;
        if let Ok(Some(_)) = inbox.recv_timeout(Duration::from_millis(50)) {
            break;
        }
        if started.elapsed() > FIRST_ANSWER {
            return Err(TransportError::Timeout { who: me.clone(), waited_ms: millis(FIRST_ANSWER) });
        }
    }
    while inbox.try_recv().is_ok_and(|s| s.is_some()) {}
    let one = || -> Result<(), TransportError> {
        put(&out, &frame)?;
        match inbox.recv_timeout(cfg.timeout) {
            Ok(Some(_)) => Ok(()),
            _ => Err(TransportError::Timeout { who: me.clone(), waited_ms: millis(cfg.timeout) }),
        }
    };
    for _ in 0..rounds {
        one()?;
    }
    let timed = Instant::now();
    for _ in 0..rounds {
        one()?;
    }
    let us = timed.elapsed().as_secs_f64() * 1e6 / rounds.max(1) as f64;
    put(&out, &[])?;
    Ok((us, other))
}

/// The bench's floor under a Zenoh round: the mean ping–pong round trip, µs, with this process the
/// router and `s2es zenoh-pong` (this executable, [`answer`]) the answering tank; with `tls`, over a
/// one-tank run's credentials issued under `scratch`.
pub fn round_trip_us(tls: bool, rounds: u32, scratch: &Path) -> Result<f64, String> {
    let dir = scratch.join(if tls { "pingpong_tls" } else { "pingpong_plain" });
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let creds = if tls {
        crate::tls::issue(&dir, 1, &["127.0.0.1".into()])?;
        Some(dir.join(files::TLS_DIR))
    } else {
        None
    };
    let port = std::net::TcpListener::bind(("127.0.0.1", 0))
        .and_then(|l| l.local_addr())
        .map_err(|e| format!("no free port for the ping-pong: {e}"))?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let prefix = format!("s2es/bench_pingpong_{}_{port}", std::process::id());
    let cfg = config(&endpoint, &prefix, creds.clone());
    let exe = std::env::current_exe().map_err(|e| format!("cannot find s2es itself: {e}"))?;
    let start = || {
        let mut c = std::process::Command::new(&exe);
        c.args(["zenoh-pong", "--endpoint", &endpoint, "--prefix", &prefix]);
        if let Some(t) = &creds {
            c.arg("--tls").arg(t);
        }
        c.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn()
    };
    let (us, mut pong) = ping(&cfg, rounds, start).map_err(|e| format!("zenoh ping-pong: {e}"))?;
    let _ = pong.wait();
    Ok(us)
}

/// The answering side of [`round_trip_us`] (`s2es zenoh-pong`), at the router `endpoint` with the key
/// prefix `prefix`; `tls`: the credentials folder, `None` plain TCP.
///
/// # Safety
///
/// It gives the process a tank's Zenoh runtime threads (an environment variable), so the process
/// must have a single thread until it is called.
pub unsafe fn answer(endpoint: &str, prefix: &str, tls: Option<PathBuf>) -> Result<(), String> {
    // SAFETY: passed on from the caller. The answering side runs as a tank does.
    unsafe { crate::settle_tank_runtime() };
    pong(&config(endpoint, prefix, tls)).map_err(|e| e.to_string())
}
