//! Policy checkpoints: written at the configured episodes by every tank, in-process and as its own
//! process alike; a checkpoint loads back to the same network and the same greedy actions; and
//! `s2es show --run DIR --episode K` plays and draws them.

mod support;
use s2es_agent::checkpoint::{checkpoint_path, decode_network, encode_network};
use s2es_agent::learner::{Experience, Learner, Target};
use s2es_analysis::trajectory::{greedy_action, layout, load_network, play};
use s2es_common::config::build::{ConfigBuilder, from_toml};
use s2es_common::{N_ACTIONS, OBS_LEN, Observation};
use s2es_world::minefield::{Params, Sensing};
use support::*;

/// Deterministic pseudo-random observations and valid masks (xorshift), never an empty mask.
fn probes(n: usize) -> Vec<Sensing> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    (0..n)
        .map(|_| {
            let obs: Observation = std::array::from_fn(|_| (next() % 1000) as f32 / 1000.0);
            let valid = (next() % 31 + 1) as u8;
            Sensing { obs, valid }
        })
        .collect()
}

#[test]
fn a_checkpoint_loads_back_to_the_same_greedy_actions() {
    let mut b = ConfigBuilder::new();
    b.set("run.agents=2").unwrap();
    let cfg = b.build().unwrap();
    let mut learner = Learner::new(&cfg, 1);
    // Train it away from its initial weights.
    for (i, p) in probes(200).iter().enumerate() {
        let e = Experience { obs: p.obs, action: (i % N_ACTIONS) as u8, target: Target::Fixed((i % 3) as f32 / 2.0) };
        learner.learn(&[e]);
    }
    let dir = Scratch::new("ckpt-roundtrip");
    let path = checkpoint_path(&dir.0, 1, 7);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, encode_network(learner.network())).unwrap();
    let back = load_network(&dir.0, 1, 7).unwrap();
    assert_eq!(&back, learner.network(), "every weight comes back bit for bit");
    let probes = probes(2000);
    let before: Vec<u8> = probes.iter().map(|p| greedy_action(learner.network(), p)).collect();
    let after: Vec<u8> = probes.iter().map(|p| greedy_action(&back, p)).collect();
    assert_eq!(before, after);
    assert!(before.iter().zip(&probes).all(|(&a, p)| p.valid & (1 << a) != 0), "greedy actions are valid");
    assert!(
        (0..N_ACTIONS as u8).filter(|a| before.contains(a)).count() >= 3,
        "the probe set exercises several actions"
    );
    assert!(decode_network(&std::fs::read(&path).unwrap()[..100]).is_err(), "a truncated file is refused");
    assert_eq!(OBS_LEN, 18);
}

fn run(dir: &Scratch, name: &str, transport: &str) -> std::path::PathBuf {
    let out = dir.s(name);
    let o = s2es(&[
        "run",
        "--transport",
        transport,
        "--algo",
        "s2es-q",
        "--agents",
        "3",
        "--bombs",
        "5",
        "--episodes",
        "30",
        "--seed",
        "5",
        "--set",
        "run.checkpoints=[0, 10, 99]",
        "--out",
        &out,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.path(name)
}

#[test]
fn every_tank_saves_its_network_at_the_configured_episodes() {
    let dir = Scratch::new("ckpt-run");
    let inproc = run(&dir, "inproc", "inproc");
    let cfg = from_toml(&std::fs::read_to_string(inproc.join("config.toml")).unwrap(), "config.toml").unwrap();
    for i in 0..3 {
        let mut saved: Vec<String> = std::fs::read_dir(inproc.join(format!("checkpoints/agent_{i}")))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        saved.sort();
        assert_eq!(
            saved,
            ["episode_0.bin", "episode_10.bin", "episode_30.bin"],
            "agent_{i}: 99 is beyond the run, 30 the last"
        );
        // Checkpoint 0 is the untrained network the run's seed gives tank i.
        assert_eq!(&load_network(&inproc, i, 0).unwrap(), Learner::new(&cfg, i).network());
        assert_ne!(
            load_network(&inproc, i, 0).unwrap(),
            load_network(&inproc, i, 30).unwrap(),
            "training moved the weights"
        );
    }
    // Tanks in their own processes write the very same files.
    let procs = run(&dir, "procs", "processes");
    for i in 0..3 {
        for k in [0, 10, 30] {
            assert_eq!(
                std::fs::read(checkpoint_path(&inproc, i, k)).unwrap(),
                std::fs::read(checkpoint_path(&procs, i, k)).unwrap(),
                "agent_{i} episode {k}"
            );
        }
    }
    // Greedy play of the loaded policies is what `s2es show` prints.
    let nets: Vec<_> = (0..3).map(|i| load_network(&inproc, i, 30).unwrap()).collect();
    let params = Params::from_config(&cfg);
    let t = play(&params, &nets, layout(&params, 5));
    let o = s2es(&["show", "--run", &inproc.display().to_string(), "--episode", "30", "--png", &dir.s("traj.png")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains(&format!("{}/3 tanks reached the target in {} steps", t.successes(), t.steps)), "{text}");
    assert_eq!(text.lines().filter(|l| l.starts_with("tank ")).count(), 3, "{text}");
    assert!(text.contains("[0]") && text.contains(" T "), "{text}");
    let png = std::fs::read(dir.path("traj.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 5_000);
    // Another layout seed, and a checkpoint that does not exist.
    let other = s2es(&["show", "--run", &inproc.display().to_string(), "--episode", "0", "--seed", "9"]);
    assert!(other.status.success());
    let missing = s2es(&["show", "--run", &inproc.display().to_string(), "--episode", "20"]);
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("saved: 0, 10, 30"), "{err}");
    assert_eq!(s2es(&["show", "--episode", "3"]).status.code(), Some(2), "--episode needs --run");
    // A checkpoint of the right size holding other bytes, and one with a single byte flipped: refused
    // in one line, never a panic.
    let path = checkpoint_path(&inproc, 1, 10);
    let good = std::fs::read(&path).unwrap();
    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x10;
    let random: Vec<u8> = (0..good.len() as u64).map(|i| (i.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 56) as u8).collect();
    for (bytes, why) in [(random, "no s2es network header"), (flipped, "checksum mismatch")] {
        std::fs::write(&path, &bytes).unwrap();
        let o = s2es(&["show", "--run", &inproc.display().to_string(), "--episode", "10"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.trim_end().lines().count() == 1 && err.contains(why), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
