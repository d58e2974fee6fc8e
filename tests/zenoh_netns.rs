//! Two hosts: the world in one network namespace, the tanks in another, joined by a veth pair and
//! talking over its addresses (`ip netns`, iproute2; needs root, as CI has). The same records as
//! in-process; a killed remote tank and a cut link (`ip link set … down`) are named within the bound
//! and the rest of the run leaves with its records kept. The namespaces are removed whatever happens.
#![cfg(feature = "zenoh")]

mod support;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use support::*;

const RUN_LIMIT: Duration = Duration::from_secs(120);
const WORLD_IP: &str = "10.77.0.1";
const TANK_IP: &str = "10.77.0.2";

fn ip(args: &[&str]) -> bool {
    Command::new("ip").args(args).stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// Two namespaces and the veth pair between them, removed on drop (a panicking test included).
struct Hosts {
    world: String,
    tanks: String,
    tank_if: String,
}

impl Hosts {
    fn new(tag: &str) -> Hosts {
        let id = std::process::id();
        let h = Hosts {
            world: format!("s2es_{tag}_w{id}"),
            tanks: format!("s2es_{tag}_t{id}"),
            tank_if: format!("vt{tag}{}", id % 100_000),
        };
        h.remove();
        let world_if = format!("vw{tag}{}", id % 100_000);
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", &h.world],
            vec!["netns", "add", &h.tanks],
            vec!["link", "add", &world_if, "type", "veth", "peer", "name", &h.tank_if],
            vec!["link", "set", &world_if, "netns", &h.world],
            vec!["link", "set", &h.tank_if, "netns", &h.tanks],
        ];
        for s in &steps {
            assert!(ip(s), "ip {s:?} failed (the test needs root and iproute2)");
        }
        let world_addr = format!("{WORLD_IP}/24");
        let tank_addr = format!("{TANK_IP}/24");
        for (ns, dev, addr) in [(&h.world, &world_if, &world_addr), (&h.tanks, &h.tank_if, &tank_addr)] {
            assert!(ip(&["-n", ns, "addr", "add", addr, "dev", dev]));
            assert!(ip(&["-n", ns, "link", "set", dev, "up"]));
            assert!(ip(&["-n", ns, "link", "set", "lo", "up"]));
        }
        h
    }

    fn remove(&self) {
        // Deleting a namespace deletes the veth end inside it, and with it the pair.
        ip(&["netns", "del", &self.world]);
        ip(&["netns", "del", &self.tanks]);
    }

    fn spawn(&self, ns: &str, bin: &str, args: &[&str]) -> Child {
        let bin = bin_dir().join(bin);
        Command::new("ip")
            .args(["netns", "exec", ns])
            .arg(bin)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("ip netns exec starts")
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        self.remove();
    }
}

/// Kills what is still running on drop, so a failed test leaves no process behind.
struct Procs(Vec<Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A prepared run across the two namespaces: the world's folder and the tanks' host folder.
fn prepare(dir: &Scratch, args: &[&str]) -> (PathBuf, PathBuf) {
    let (world_dir, tank_dir) = (dir.path("world-host"), dir.path("tank-host"));
    let listen = format!("transport.zenoh.listen=tcp/{WORLD_IP}:7447");
    let connect = format!("transport.zenoh.connect=tcp/{WORLD_IP}:7447");
    let out = world_dir.display().to_string();
    let mut full = vec!["run", "--transport", "zenoh", "--out", &out, "--prepare-only", "--set", &listen];
    full.extend(["--set", &connect]);
    full.extend_from_slice(args);
    let o = s2es_within(&full, RUN_LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The tanks' host gets config.toml and the credentials of the run's tanks, not the world's key.
    std::fs::create_dir_all(tank_dir.join("tls")).unwrap();
    for entry in std::fs::read_dir(world_dir.join("tls")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if !name.starts_with("world") {
            std::fs::copy(world_dir.join("tls").join(&name), tank_dir.join("tls").join(&name)).unwrap();
        }
    }
    std::fs::copy(world_dir.join("config.toml"), tank_dir.join("config.toml")).unwrap();
    (world_dir, tank_dir)
}

fn start(hosts: &Hosts, world_dir: &Path, tank_dir: &Path, agents: usize) -> Procs {
    let w = world_dir.display().to_string();
    let t = tank_dir.display().to_string();
    let mut procs = vec![hosts.spawn(&hosts.world, "world", &["--run", &w])];
    for i in 0..agents {
        procs.push(hosts.spawn(&hosts.tanks, "agent", &["--run", &t, "--id", &i.to_string()]));
    }
    Procs(procs)
}

fn stderr_of(c: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(e) = c.stderr.as_mut() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

#[test]
fn world_and_tanks_in_two_namespaces_write_the_in_process_records() {
    let hosts = Hosts::new("eq");
    let dir = Scratch::new("netns-equiv");
    let args = ["--algo", "s2es-q", "--agents", "3", "--episodes", "200", "--seed", "9"];
    let (world_dir, tank_dir) = prepare(&dir, &[&args[..], &["--set", "transport.probe_rounds=500"]].concat());
    let mut procs = start(&hosts, &world_dir, &tank_dir, 3);
    for p in &mut procs.0 {
        let st = wait_within(p, RUN_LIMIT).expect("exits");
        assert!(st.success(), "{st}: {}", stderr_of(p));
    }
    let o = s2es_within(&["collect", world_dir.to_str().unwrap(), tank_dir.to_str().unwrap()], RUN_LIMIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let inproc = run_with(&dir, "inproc", "inproc", &args, RUN_LIMIT);
    assert_same_records(&inproc, &world_dir, 3);
    let s = summary(&world_dir);
    assert_eq!(s["status"], "complete");
    eprintln!("empty round over the veth link, 3 tanks: {} µs", s["probe_round_us"]);
}

/// An endless run across the namespaces with a short timeout, its first rows on disk.
fn endless(hosts: &Hosts, dir: &Scratch) -> (PathBuf, PathBuf, Procs) {
    let args = ["--algo", "s2es-q", "--agents", "3", "--episodes", "10000000", "--set", "transport.timeout_ms=2000"];
    let (world_dir, tank_dir) = prepare(dir, &args);
    let procs = start(hosts, &world_dir, &tank_dir, 3);
    let rows = || csv_rows(&world_dir.join("episodes.csv"));
    assert!(wait_until(RUN_LIMIT, || rows() >= 20), "no episodes within {RUN_LIMIT:?}");
    (world_dir, tank_dir, procs)
}

fn csv_rows(path: &Path) -> usize {
    if path.exists() { complete_lines(path).0.len().saturating_sub(1) } else { 0 }
}

/// Every process exits within `limit` of `since`; their exit codes, world first.
fn all_exit(procs: &mut Procs, since: Instant, limit: Duration) -> Vec<Option<i32>> {
    procs
        .0
        .iter_mut()
        .map(|p| {
            let st = wait_within(p, limit.saturating_sub(since.elapsed())).expect("a process outlived the bound");
            st.code()
        })
        .collect()
}

#[test]
fn a_killed_remote_tank_is_named_and_the_others_leave() {
    let hosts = Hosts::new("kl");
    let dir = Scratch::new("netns-kill");
    let (world_dir, tank_dir, mut procs) = endless(&hosts, &dir);
    // `ip netns exec` execs the binary, so the child is the tank itself.
    let tank = procs.0[2].id() as i32;
    sigkill(tank);
    let killed = Instant::now();
    let codes = all_exit(&mut procs, killed, Duration::from_secs(10));
    assert_eq!(codes[0], Some(1), "the world fails");
    assert_eq!(codes[2], None, "agent_1 was killed");
    for (i, c) in codes.iter().enumerate().skip(1).filter(|(i, _)| *i != 2) {
        assert_eq!(*c, Some(1), "agent_{} leaves with an error", i - 1);
    }
    let s = summary(&world_dir);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().starts_with("agent_1 is dead"), "{s}");
    assert!(csv_rows(&world_dir.join("episodes.csv")) >= 20);
    assert!(csv_rows(&tank_dir.join("traffic/agent_0.csv")) >= 19, "the tanks' rows are kept on their host");
}

#[test]
fn a_cut_link_is_named_within_the_timeout_and_everyone_leaves() {
    let hosts = Hosts::new("ct");
    let dir = Scratch::new("netns-cut");
    let (world_dir, tank_dir, mut procs) = endless(&hosts, &dir);
    assert!(ip(&["-n", &hosts.tanks, "link", "set", &hosts.tank_if, "down"]));
    let cut = Instant::now();
    // The world names a tank within the timeout (2 s) plus a liveliness check; the tanks name the world.
    let codes = all_exit(&mut procs, cut, Duration::from_secs(15));
    let world_took = cut.elapsed();
    assert!(codes.iter().all(|c| *c == Some(1)), "every process fails: {codes:?}");
    let s = summary(&world_dir);
    assert_eq!(s["status"], "failed");
    let error = s["error"].as_str().unwrap();
    assert!(error.starts_with("agent_"), "the world names a tank: {error}");
    assert!(world_took < Duration::from_secs(15), "{world_took:?}");
    let world_err = stderr_of(&mut procs.0[0]);
    assert!(world_err.starts_with("world: error: agent_"), "{world_err}");
    for p in procs.0.iter_mut().skip(1) {
        let e = stderr_of(p);
        assert!(e.contains("world"), "a tank names the world: {e}");
    }
    assert!(csv_rows(&world_dir.join("episodes.csv")) >= 20);
    assert!(csv_rows(&tank_dir.join("traffic/agent_2.csv")) >= 19);
}
