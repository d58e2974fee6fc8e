//! `s2es bench`: the wall time of the multi-process system against the in-process runner on the same
//! work, measured in one invocation and reported as ratios (never asserted in tests).

use crate::rundir::RunDir;
use s2es_common::Config;
use s2es_common::config::build::ConfigBuilder;
use s2es_common::config::{TransportKind, WaitMode};
use s2es_common::records::{Summary, files};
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
}

fn config(plan: &BenchPlan, agents: u32, kind: TransportKind, wait: WaitMode) -> Result<Config, String> {
    let mut b = ConfigBuilder::new();
    let int = |v: u64| Value::Integer(v as i64);
    let probes = if kind == TransportKind::Processes { plan.probe_rounds } else { 0 };
    let kind = format!("{kind:?}").to_lowercase();
    let wait = format!("{wait:?}").to_lowercase();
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
    ] {
        b.set_value(key, value).map_err(|e| e.to_string())?;
    }
    b.build().map_err(|e| e.to_string())
}

fn timed_run(cfg: &Config, dir: &Path) -> Result<Summary, String> {
    let run = RunDir::prepare(dir, cfg, true).map_err(|e| e.to_string())?;
    let result = match cfg.transport.kind {
        TransportKind::Inproc => crate::inproc::run(cfg, &run, false),
        TransportKind::Processes => crate::processes::run(cfg, &run, false),
    };
    result.map_err(|e| e.to_string())
}

/// `episodes.csv` without its timing column, to check both runs did the same work.
fn episodes_without_timing(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join(files::EPISODES)).unwrap_or_default();
    text.lines().map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string()).collect()
}

/// Run the plan and print one markdown table; returns an error line if any run failed.
pub fn run(plan: &BenchPlan) -> Result<(), String> {
    let scratch = std::env::temp_dir().join(format!("s2es-bench-{}", std::process::id()));
    let result = table(plan, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

/// µs per step on the world's clock (episodes only: no start-up, handshake or teardown).
fn stepping_us(s: &Summary) -> f64 {
    s.stepping_s * 1e6 / s.steps.max(1) as f64
}

const HEADER: &str = "| N | wait | steps | rounds/step | in-process µs/step | processes µs/step | ratio | ratio with start-up \
     | empty round µs | floor ratio |\n|---|---|---|---|---|---|---|---|---|---|";

fn table(plan: &BenchPlan, scratch: &Path) -> Result<(), String> {
    println!(
        "{} on {}x{}, {} mines, {} episodes, seed {}: processes against the in-process runner",
        plan.algo, plan.size, plan.size, plan.bombs, plan.episodes, plan.seed
    );
    println!("{HEADER}");
    for &n in &plan.agents {
        let inproc_dir = scratch.join(format!("a{n}_inproc"));
        let base = timed_run(&config(plan, n, TransportKind::Inproc, WaitMode::Yield)?, &inproc_dir)?;
        let rounds = base.coordination as f64 / (2.0 * n as f64 * base.steps.max(1) as f64);
        for &w in &plan.waits {
            let dir = scratch.join(format!("a{n}_{w:?}"));
            let s = timed_run(&config(plan, n, TransportKind::Processes, w)?, &dir)?;
            if episodes_without_timing(&dir) != episodes_without_timing(&inproc_dir) {
                return Err(format!("N={n} {w:?}: the processes wrote other records than the in-process run"));
            }
            let (floor, round) = match s.probe_round_us {
                Some(us) => (format!("{:.2}", rounds * us / stepping_us(&base)), format!("{us:.1}")),
                None => ("-".into(), "-".into()),
            };
            println!(
                "| {n} | {w:?} | {} | {rounds:.2} | {:.1} | {:.1} | {:.2} | {:.2} | {round} | {floor} |",
                base.steps,
                stepping_us(&base),
                stepping_us(&s),
                s.stepping_s / base.stepping_s,
                s.wall_s / base.wall_s,
            );
        }
    }
    println!(
        "ratio: processes / in-process on the world's clock (episodes only); with start-up: the launcher's wall \
         time, spawning and teardown included; floor ratio: rounds/step × one empty round / in-process µs/step, \
         the ratio a run would have if its learning cost nothing."
    );
    Ok(())
}
