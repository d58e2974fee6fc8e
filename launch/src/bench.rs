//! `s2es bench`: the wall time of the multi-process system against the in-process runner on the same
//! work, measured in one invocation and reported as ratios (never asserted in tests), beside the
//! machine's floor (the backend's, through `s2es_link::floor_us`: a plain barrier of as many processes
//! for iceoryx2, a ping–pong for Zenoh) and where a step's time goes in the processes
//! (`transport.profile`).

use crate::rundir::RunDir;
use s2es_common::Config;
use s2es_common::config::build::ConfigBuilder;
use s2es_common::config::{TransportKind, WaitMode};
use s2es_common::files;
use s2es_common::names::agent_name;
use s2es_common::records::{EpisodeRow, Summary};
use std::collections::BTreeMap;
use std::path::Path;
use toml::Value;

/// What to compare: one scenario at several tank counts and wait modes.
pub struct BenchPlan {
    pub algo: String,
    pub agents: Vec<u32>,
    pub bombs: u32,
    pub size: u32,
    pub episodes: u32,
    pub seed: u64,
    /// Empty rounds each process run times before its first episode.
    pub probe_rounds: u32,
    pub waits: Vec<WaitMode>,
    /// The multi-process transports to measure: `Processes` (iceoryx2, once per wait mode) and/or
    /// `Zenoh` (once: it waits on its channels, whatever the wait mode says).
    pub transports: Vec<TransportKind>,
    /// Runs of each measurement; the tables print medians and the spread (max − min) / median.
    pub repeat: u32,
}

/// One multi-process measurement: a transport, how its processes wait, and for Zenoh whether its
/// links are TLS (the default) or plain TCP (`transport.zenoh.insecure`).
#[derive(Clone, Copy)]
struct Variant {
    kind: TransportKind,
    wait: WaitMode,
    plain: bool,
}

impl Variant {
    fn label(&self) -> String {
        match (self.kind, self.plain) {
            (TransportKind::Zenoh, false) => "zenoh".into(),
            (TransportKind::Zenoh, true) => "zenoh-plain".into(),
            _ => format!("{:?}", self.wait),
        }
    }

    /// The floor under one of its rounds: the barrier of as many processes, or for Zenoh its own
    /// ping–pong between two processes with the same link settings.
    fn floor_us(&self, n: u32, rounds: u32, scratch: &Path) -> Result<f64, String> {
        s2es_link::floor_us(self.kind, n, self.wait, self.plain, rounds, scratch)
    }
}

fn config(plan: &BenchPlan, agents: u32, v: Variant) -> Result<Config, String> {
    let mut b = ConfigBuilder::new();
    let int = |v: u64| Value::Integer(v as i64);
    let processes = v.kind != TransportKind::InProcess;
    let probes = if processes { plan.probe_rounds } else { 0 };
    let kind = v.kind.name().to_string();
    let wait = format!("{:?}", v.wait).to_lowercase();
    if v.plain {
        b.set_value("transport.zenoh.insecure", Value::Boolean(true)).map_err(|e| e.to_string())?;
    }
    for (key, value) in [
        ("run.algo", Value::String(plan.algo.clone())),
        ("run.agents", int(agents as u64)),
        ("run.bombs", int(plan.bombs as u64)),
        ("run.size", int(plan.size as u64)),
        ("run.episodes", int(plan.episodes as u64)),
        ("run.seed", int(plan.seed)),
        ("transport.kind", Value::String(kind)),
        ("transport.wait", Value::String(wait)),
        ("transport.probe_rounds", int(probes as u64)),
        // The split of a step's time, from the processes (its timers cost a few clock reads per step).
        ("transport.profile", Value::Boolean(processes)),
    ] {
        b.set_value(key, value).map_err(|e| e.to_string())?;
    }
    b.build().map_err(|e| e.to_string())
}

fn timed_run(cfg: &Config, dir: &Path) -> Result<Summary, String> {
    let resolved;
    let cfg = if cfg.transport.kind == TransportKind::Zenoh {
        resolved = crate::hosts::resolve(cfg.clone(), dir, false)?;
        &resolved
    } else {
        cfg
    };
    let run = RunDir::prepare(dir, cfg, true).map_err(|e| e.to_string())?;
    crate::runner::run(cfg, &run, false).map_err(|e| e.to_string())
}

/// The rows of `episodes.csv` without their timing column, to check both runs did the same work.
fn episodes_without_timing(dir: &Path) -> Vec<EpisodeRow> {
    let path = s2es_common::csvfile::resolve(&dir.join(files::EPISODES));
    let bytes = s2es_common::csvfile::read(&path).unwrap_or_default();
    EpisodeRow::read_all(&bytes).into_iter().map(|r| EpisodeRow { elapsed_ms: 0.0, ..r }).collect()
}

/// Run the plan and print its tables; returns an error line if any run failed.
pub fn run(plan: &BenchPlan) -> Result<(), String> {
    let scratch = std::env::temp_dir().join(format!("s2es-bench-{}", std::process::id()));
    let result = tables(plan, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// µs per step on the world's clock (episodes only: no start-up, handshake or teardown).
fn stepping_us(s: &Summary) -> f64 {
    s.stepping_s * 1e6 / s.steps.max(1) as f64
}

/// Median and relative spread ((max − min) / median) of repeated measurements.
fn median(values: &mut [f64]) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let m = values[values.len() / 2];
    let spread = (values[values.len() - 1] - values[0]) / m.abs().max(f64::MIN_POSITIVE);
    (m, spread)
}

fn cell((m, spread): (f64, f64), repeat: u32) -> String {
    if repeat > 1 { format!("{m:.1} ±{:.0}%", 50.0 * spread) } else { format!("{m:.1}") }
}

/// What the processes spent per step, by activity: the world's, and the mean over tanks.
struct Split {
    world: BTreeMap<String, f64>,
    tanks: BTreeMap<String, f64>,
}

fn split(s: &Summary, dir: &Path, agents: u32) -> Split {
    let per_step = |secs: f64| secs * 1e6 / s.steps.max(1) as f64;
    let world = s.profile.iter().flatten().map(|(k, v)| (k.clone(), per_step(*v))).collect();
    let mut tanks: BTreeMap<String, f64> = BTreeMap::new();
    for i in 0..agents as usize {
        let path = dir.join(files::profile(&agent_name(i)));
        let one: BTreeMap<String, f64> =
            std::fs::read_to_string(path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
        for (k, v) in one {
            *tanks.entry(k).or_default() += per_step(v) / agents as f64;
        }
    }
    Split { world, tanks }
}

const HEADER: &str = "| N | wait | steps | rounds/step | in-process µs/step | processes µs/step | ratio | budget µs/step \
     | ratio with start-up | empty round µs | barrier round µs | round / barrier |\n\
     |---|---|---|---|---|---|---|---|---|---|---|---|";

const TANK_ACTIVITIES: [&str; 6] = ["wait", "publish", "drain", "learn", "act", "records"];

// Long on purpose: the bench's tables printed one after another.
fn tables(plan: &BenchPlan, scratch: &Path) -> Result<(), String> {
    let repeat = plan.repeat.max(1);
    println!(
        "{} on {}x{}, {} mines, {} episodes, seed {}, {repeat} run(s) each: processes against the in-process runner",
        plan.algo, plan.size, plan.size, plan.bombs, plan.episodes, plan.seed
    );
    println!("{HEADER}");
    // Every timed run (in-process and per wait mode) is a step of the bar; rows print above it.
    let zenoh = [false, true]
        .map(|plain| Variant { kind: TransportKind::Zenoh, wait: WaitMode::Yield, plain })
        .into_iter()
        .filter(|_| plan.transports.contains(&TransportKind::Zenoh));
    let iox = plan.waits.iter().filter(|_| plan.transports.contains(&TransportKind::Iceoryx));
    let variants: Vec<Variant> =
        iox.map(|&wait| Variant { kind: TransportKind::Iceoryx, wait, plain: false }).chain(zenoh).collect();
    let bar = crate::progress::bar((plan.agents.len() * (1 + variants.len()) * repeat as usize) as u64, true);
    let mut splits = Vec::new();
    for &n in &plan.agents {
        let inproc_dir = scratch.join(format!("a{n}_inproc"));
        let mut base_us = Vec::new();
        let mut base = None;
        for _ in 0..repeat {
            bar.set_message(format!("runs: N={n} in-process"));
            let inproc = Variant { kind: TransportKind::InProcess, wait: WaitMode::Yield, plain: false };
            let b = timed_run(&config(plan, n, inproc)?, &inproc_dir)?;
            bar.inc(1);
            base_us.push(stepping_us(&b));
            base = Some(b);
        }
        let base = base.ok_or("no in-process run")?;
        let expected = episodes_without_timing(&inproc_dir);
        let base_us = median(&mut base_us);
        let rounds = base.coordination as f64 / (2.0 * n as f64 * base.steps.max(1) as f64);
        for &v in &variants {
            let label = v.label();
            let dir = scratch.join(format!("a{n}_{label}"));
            let (mut us, mut wall, mut probe, mut floor) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let mut runs = Vec::new();
            for _ in 0..repeat {
                floor.push(v.floor_us(n, plan.probe_rounds.max(100), scratch)?);
                bar.set_message(format!("runs: N={n} {label}"));
                let s = timed_run(&config(plan, n, v)?, &dir)?;
                bar.inc(1);
                if episodes_without_timing(&dir) != expected {
                    return Err(format!("N={n} {label}: the processes wrote other records than the in-process run"));
                }
                us.push(stepping_us(&s));
                wall.push(s.wall_s / base.wall_s);
                probe.extend(s.probe_round_us);
                runs.push((stepping_us(&s), split(&s, &dir, n)));
            }
            let (us, wall, floor) = (median(&mut us), median(&mut wall), median(&mut floor));
            let budget = 1.5 * rounds * floor.0 + 2.0 * base_us.0;
            let (round, against) = if probe.is_empty() {
                ("-".to_string(), "-".to_string())
            } else {
                let p = median(&mut probe);
                (cell(p, repeat), format!("{:.2}", p.0 / floor.0))
            };
            // Printed whatever the bar does (a hidden bar's println prints nothing).
            let row = format!(
                "| {n} | {label} | {} | {rounds:.2} | {} | {} | {:.2} | {budget:.1} | {:.2} | {round} | {} | {against} |",
                base.steps,
                cell(base_us, repeat),
                cell(us, repeat),
                us.0 / base_us.0,
                wall.0,
                cell(floor, repeat),
            );
            bar.suspend(|| println!("{row}"));
            // The split of the run closest to the median.
            runs.sort_by(|a, b| (a.0 - us.0).abs().total_cmp(&(b.0 - us.0).abs()));
            if let Some((_, s)) = runs.into_iter().next() {
                splits.push((n, label, us.0, s));
            }
        }
    }
    bar.finish_and_clear();
    println!(
        "ratio: processes / in-process on the world's clock (episodes only); budget: 1.5 × rounds/step × barrier \
         round + 2 × in-process µs/step; with start-up: the launcher's wall times, spawning and teardown included; \
         empty round: one world⇄tanks round of the transport with no work in it (transport.probe_rounds); barrier \
         round: the same number of processes meeting over shared counters with the same wait, no library; wait \
         `zenoh`: the Zenoh transport over loopback, TLS with the run's certificates and access control, \
         `zenoh-plain` the same over plain TCP (transport.zenoh.insecure); for both, the barrier column is Zenoh's \
         own round trip between two processes with the same link settings and threads as the world and a tank (a \
         64-byte message to a tank's key and back), so `round / barrier` says how many round trips an empty round costs."
    );
    println!("\nWhere a step's time goes (µs per step; world: its own clock; tanks: the mean tank)");
    let cols = TANK_ACTIVITIES.join(" | ");
    println!("| N | wait | µs/step | world wait | world step | world records | {cols} | other |");
    println!("|---|---|---|---|---|---|{}---|", "---|".repeat(TANK_ACTIVITIES.len()));
    for (n, w, us, s) in splits {
        let get = |m: &BTreeMap<String, f64>, k: &str| m.get(k).copied().unwrap_or(0.0);
        let tank: Vec<f64> = TANK_ACTIVITIES.iter().map(|k| get(&s.tanks, k)).collect();
        let other = us - tank.iter().sum::<f64>();
        let tank: Vec<String> = tank.iter().map(|v| format!("{v:.1}")).collect();
        println!(
            "| {n} | {w} | {us:.1} | {:.1} | {:.1} | {:.1} | {} | {other:.1} |",
            get(&s.world, "wait"),
            get(&s.world, "step"),
            get(&s.world, "records"),
            tank.join(" | ")
        );
    }
    println!(
        "world wait: in barrier rounds (the tanks' work included); tank wait: from its reply to the world's next \
         message (the others' work and the transport); publish/drain: knowledge sends and drains with their checks; \
         act: forward passes to act, advise or evaluate a trigger; other: the rest of a step (message handling)."
    );
    Ok(())
}
