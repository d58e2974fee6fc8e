//! The Zenoh transport end to end over loopback, with the real `s2es`, `world` and `agent` binaries:
//! the same records as in-process, a run started by hand from `--prepare-only` in separate folders
//! (as on separate hosts) and gathered with `s2es collect`, a killed tank, and bad endpoints.
#![cfg(feature = "zenoh")]

mod support;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Bound on one short run of these tests.
const RUN_LIMIT: Duration = Duration::from_secs(120);

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn zenoh_and_inproc_write_the_same_records() {
    let dir = Scratch::new("zenoh-equiv");
    let started = Instant::now();
    let mut configs = 0;
    for algo in ["iql", "s2es-q", "etl", "episode-sharing"] {
        for agents in [3usize, 5] {
            let n = agents.to_string();
            let args = ["--algo", algo, "--agents", &n, "--bombs", "5", "--episodes", "200", "--seed", "13"];
            let name = format!("{algo}-{agents}");
            let inproc = run_with(&dir, &format!("{name}-inproc"), "inproc", &args, RUN_LIMIT);
            let zenoh = run_with(&dir, &format!("{name}-zenoh"), "zenoh", &args, RUN_LIMIT);
            assert_eq!(summary(&zenoh)["status"], "complete", "{name}");
            assert_eq!(summary(&zenoh)["transport"], "zenoh", "{name}");
            assert!(zenoh.join("tls/agent_0.key").is_file(), "{name}: a TLS run by default");
            assert_same_records(&inproc, &zenoh, agents);
            assert_eq!(csv_without_timing(&zenoh.join("episodes.csv")).1.len(), 200, "{name}");
            configs += 1;
        }
    }
    // Plain TCP, when asked for: the same records too.
    let args = ["--algo", "s2es-q", "--agents", "3", "--episodes", "200", "--seed", "13"];
    let plain = [&args[..], &["--set", "transport.zenoh.insecure=true"]].concat();
    let inproc = dir.path("s2es-q-3-inproc");
    let zenoh = run_with(&dir, "s2es-q-3-plain", "zenoh", &plain, RUN_LIMIT);
    assert!(!zenoh.join("tls").exists(), "no credentials for a plain run");
    assert_same_records(&inproc, &zenoh, 3);
    eprintln!("zenoh equivalence: {} configurations in {:.1} s", configs, started.elapsed().as_secs_f64());
}

/// `--prepare-only` prints what to start on each host; started so, each "host" in its own folder,
/// and gathered with `s2es collect`, the run holds the records `s2es run` writes.
#[test]
fn a_run_started_by_hand_in_separate_folders_and_collected_is_the_same() {
    let dir = Scratch::new("zenoh-hosts");
    let port = free_port();
    let listen = format!("transport.zenoh.listen=tcp/127.0.0.1:{port}");
    let connect = format!("transport.zenoh.connect=tcp/127.0.0.1:{port}");
    let common = ["--algo", "s2es-h", "--agents", "3", "--episodes", "100", "--seed", "5"];
    let world_dir = dir.path("world-host");
    let mut args = vec!["run", "--transport", "zenoh", "--out", world_dir.to_str().unwrap(), "--prepare-only"];
    args.extend(common);
    args.extend(["--set", &listen, "--set", &connect]);
    let o = s2es_within(&args, RUN_LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    let world_cmd = lines.iter().find(|l| l.contains("/world --run")).expect("the world's command");
    let tank_cmds: Vec<&&str> = lines.iter().filter(|l| l.contains("/agent --run")).collect();
    assert_eq!(tank_cmds.len(), 3, "{text}");
    assert!(text.contains("config.toml") && text.contains("s2es collect"), "{text}");
    assert!(text.contains(&format!("tcp/127.0.0.1:{port}")), "{text}");
    assert!(text.contains("tls/ca.pem") && text.contains("agent_<i>.key"), "which credentials go where: {text}");
    // Two tank "hosts": their own folders holding config.toml, the run's authority, and the
    // certificate and key of their own tanks only (agent_0 on a, agent_1 and agent_2 on b).
    let hosts = [dir.path("tank-host-a"), dir.path("tank-host-b")];
    for (h, tanks) in hosts.iter().zip([&[0][..], &[1, 2][..]]) {
        std::fs::create_dir_all(h.join("tls")).unwrap();
        let mut names = vec!["config.toml".to_string(), "tls/ca.pem".to_string()];
        for i in tanks {
            names.extend([format!("tls/agent_{i}.pem"), format!("tls/agent_{i}.key")]);
        }
        for n in names {
            std::fs::copy(world_dir.join(&n), h.join(&n)).unwrap();
        }
    }
    let spawn = |cmd: &str, from: &Path, to: &Path| {
        let words: Vec<String> =
            cmd.split_whitespace().map(|w| w.replace(from.to_str().unwrap(), to.to_str().unwrap())).collect();
        Command::new(&words[0]).args(&words[1..]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap()
    };
    let mut world = spawn(world_cmd, &world_dir, &world_dir);
    let mut tanks: Vec<_> = tank_cmds.iter().enumerate().map(|(i, c)| spawn(c, &world_dir, &hosts[i.min(1)])).collect();
    let st = wait_within(&mut world, RUN_LIMIT).expect("the world exits");
    assert!(st.success(), "world: {st}");
    for t in &mut tanks {
        assert!(wait_within(t, RUN_LIMIT).expect("a tank exits").success());
    }
    assert!(!world_dir.join("traffic/agent_0.csv").exists(), "each host writes its own tanks' records only");
    let (a, b) = (hosts[0].to_str().unwrap(), hosts[1].to_str().unwrap());
    let o = s2es_within(&["collect", world_dir.to_str().unwrap(), a, b], RUN_LIMIT);
    assert!(o.status.success(), "collect: {}", String::from_utf8_lossy(&o.stderr));
    assert!(world_dir.join("checkpoints/agent_2").is_dir());
    let inproc = run_with(&dir, "inproc", "inproc", &common, RUN_LIMIT);
    assert_same_records(&inproc, &world_dir, 3);
    assert_eq!(summary(&world_dir)["status"], "complete");
    // A folder of another run is refused, naming it; collecting again changes nothing.
    let o = s2es_within(&["collect", world_dir.to_str().unwrap(), inproc.to_str().unwrap()], RUN_LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("another run"));
    assert!(s2es_within(&["collect", world_dir.to_str().unwrap(), a, b], RUN_LIMIT).status.success());
}

#[test]
fn a_killed_tank_is_named_and_the_run_keeps_its_records() {
    let dir = Scratch::new("zenoh-kill");
    let args = [
        "--transport",
        "zenoh",
        "--algo",
        "s2es-q",
        "--agents",
        "3",
        "--episodes",
        "10000000",
        "--set",
        "transport.timeout_ms=2000",
    ];
    let mut bg = Background::start(&dir.path("r"), &args);
    assert!(bg.wait_rows(20, RUN_LIMIT), "no episodes: {}", bg.stderr_text());
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        // A tank runs Zenoh on one worker (s2es_zenoh::TANK_RUNTIME): its main thread, that worker and
        // a blocking one, where Zenoh's default runtime gives it seven threads.
        for id in 0..3 {
            let pid = run_pid(&bg.run, "agent", Some(id)).expect("the tank is running");
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
            let threads: usize =
                status.lines().find_map(|l| l.strip_prefix("Threads:")).unwrap().trim().parse().unwrap();
            assert!(threads <= 4, "agent_{id} runs {threads} threads");
        }
    }
    let pid = run_pid(&bg.run, "agent", Some(1)).expect("agent_1 is running");
    sigkill(pid);
    let killed = Instant::now();
    let st = bg.wait(Duration::from_secs(30));
    assert_eq!(st.code(), Some(1), "exit {st}");
    assert!(killed.elapsed() < Duration::from_secs(10), "{:?}", killed.elapsed());
    let err = bg.stderr_text();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("agent_1") && err.contains("signal 9"), "{err}");
    let s = summary(&bg.run);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().starts_with("agent_1 is dead"), "{s}");
    let f = &s["failure"];
    assert_eq!(
        (f["who"].as_str(), f["what"]["kind"].as_str(), f["seen_by"].as_str()),
        (Some("agent_1"), Some("dead"), Some("world")),
        "{s}"
    );
    let rows = csv_without_timing(&bg.run.join("episodes.csv")).1.len();
    assert!(rows >= 20, "rows kept: {rows}");
    assert!(csv_without_timing(&bg.run.join("traffic/agent_0.csv")).1.len() >= 19);
    assert!(run_processes(&bg.run).is_empty(), "every process of the run is gone");
}

#[test]
fn bad_endpoints_and_an_unreachable_world_are_one_line_and_exit_2() {
    let dir = Scratch::new("zenoh-bad");
    let out = dir.s("r");
    for (set, field) in [
        ("transport.zenoh.listen=udp/0.0.0.0:7447", "transport.zenoh.listen"),
        ("transport.zenoh.listen=tcp/0.0.0.0", "transport.zenoh.listen"),
        ("transport.zenoh.connect=tcp/host:99999", "transport.zenoh.connect"),
        ("transport.zenoh.prefix=a//b", "transport.zenoh.prefix"),
        ("transport.zenoh.mode=peer", "transport.zenoh.mode"),
    ] {
        let o = s2es_within(&["run", "--transport", "zenoh", "--out", &out, "--set", set], RUN_LIMIT);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{set}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(field), "{set}: {err}");
        assert!(!dir.path("r").join("config.toml").exists(), "{set}: no run folder");
    }
    // Across hosts, port 0 and a missing connect endpoint cannot work.
    let o = s2es_within(&["run", "--transport", "zenoh", "--out", &out, "--prepare-only"], RUN_LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    // A tank whose world is nowhere: one line, exit 2, within the timeout.
    let port = free_port();
    let o = s2es_within(
        &[
            "run",
            "--transport",
            "zenoh",
            "--out",
            &out,
            "--prepare-only",
            "--agents",
            "1",
            "--set",
            &format!("transport.zenoh.listen=tcp/127.0.0.1:{port}"),
            "--set",
            &format!("transport.zenoh.connect=tcp/127.0.0.1:{port}"),
            "--set",
            "transport.timeout_ms=500",
        ],
        RUN_LIMIT,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let started = Instant::now();
    let tank = Command::new(bin_dir().join("agent")).args(["--run", &out, "--id", "0"]).output().unwrap();
    let err = String::from_utf8_lossy(&tank.stderr);
    assert_eq!(tank.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with(&format!("agent_0: error: cannot reach the world at tcp/127.0.0.1:{port}")), "{err}");
    assert!(started.elapsed() < Duration::from_secs(10), "{:?}", started.elapsed());
}

#[test]
fn bench_puts_zenoh_beside_iceoryx2_and_in_process() {
    let args = [
        "bench",
        "--agents",
        "2",
        "--wait",
        "yield",
        "--transport",
        "processes,zenoh",
        "--episodes",
        "10",
        "--probe-rounds",
        "50",
    ];
    let o = s2es_within(&args, RUN_LIMIT);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    // Zenoh over TLS and over plain TCP, each beside its own ping-pong between two processes.
    for wait in ["Yield", "zenoh", "zenoh-plain"] {
        let rows: Vec<&str> = text.lines().filter(|l| l.starts_with(&format!("| 2 | {wait} |"))).collect();
        assert_eq!(rows.len(), 2, "a row in each table for {wait}:\n{text}");
        let cells: Vec<&str> = rows[0].split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
        let number =
            |i: usize, what: &str| -> f64 { cells[i].parse().unwrap_or_else(|_| panic!("{what} in {}", rows[0])) };
        assert!(number(9, "an empty round") > 0.0, "{}", rows[0]);
        assert!(number(10, "a floor") > 0.0, "{}", rows[0]);
    }
    let o = s2es_within(&["bench", "--transport", "inproc"], RUN_LIMIT);
    assert_eq!(o.status.code(), Some(2), "in-process is the baseline, not a transport to compare");
}
