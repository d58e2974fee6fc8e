//! `s2es run`: one run's configuration from its flags, its run folder, and the run itself on the
//! transport it names (`s2es_launch::runner`), or only the folder and the commands that start it by hand.

use crate::args::{algo_help, config_help, with_default};
use crate::exit::{EXIT_INTERRUPTED, failed, usage};
use clap::Args;
use s2es_common::Config;
use s2es_common::config::build::{ConfigBuilder, RunFlags};
use s2es_common::config::{ConfigError, MAX_AGENTS, TransportKind};
use s2es_common::records::{RunStatus, Summary};
use s2es_launch::rundir::{RunDir, RunDirError, RunFailure};
use std::path::PathBuf;

#[derive(Args)]
pub struct RunArgs {
    #[arg(long, value_name = "NAME", help = with_default(&algo_help(), "run.algo"))]
    algo: Option<String>,
    #[arg(long, help = with_default(&format!("Number of tanks (1-{MAX_AGENTS})"), "run.agents"))]
    agents: Option<u32>,
    #[arg(long, help = with_default("Number of mines", "run.bombs"))]
    bombs: Option<u32>,
    #[arg(long, help = with_default("Side of the square grid", "run.size"))]
    size: Option<u32>,
    /// Steps before an episode is cut [default: 30, or 50 on grids of side ≥ 25].
    #[arg(long)]
    max_steps: Option<u32>,
    #[arg(long, help = with_default("Training episodes", "run.episodes"))]
    episodes: Option<u32>,
    #[arg(long, help = with_default("Run seed", "run.seed"))]
    seed: Option<u64>,
    #[arg(long, help = with_default("`iceoryx2` (one process per tank over shared memory; `processes`, its old name, is read too), `inproc` (all in this process) or `zenoh` (one process per tank over Zenoh/TCP, on one host or several)", "transport.kind"))]
    transport: Option<String>,
    #[arg(long, value_name = "FILE", help = config_help("A TOML configuration file"))]
    config: Option<PathBuf>,
    /// Override one configuration key, e.g. --set learner.gamma=0.95 (repeatable; applied last).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// The run folder to write (created; refused if it already holds a run, unless --force).
    #[arg(long)]
    out: PathBuf,
    /// Overwrite a run folder that already holds a run.
    #[arg(long)]
    force: bool,
    /// Only prepare the run folder (config.toml, a `running` summary.json, empty traffic/ and logs/)
    /// and print how to start the world and every agent by hand, one terminal each (e.g. to put one
    /// tank under a debugger).
    #[arg(long)]
    prepare_only: bool,
    /// Watch the run in this terminal while it runs (`s2es watch DIR`); q leaves the view, not the run.
    #[arg(long, conflicts_with = "prepare_only")]
    watch: bool,
}

fn config_from(args: &RunArgs) -> Result<Config, ConfigError> {
    let flags = RunFlags {
        algo: args.algo.clone(),
        agents: args.agents,
        bombs: args.bombs,
        size: args.size,
        max_steps: args.max_steps,
        episodes: args.episodes,
        seed: args.seed,
        transport: args.transport.clone(),
    };
    flags.configure(ConfigBuilder::new(), args.config.as_deref(), &args.sets)
}

pub fn main(args: RunArgs) -> i32 {
    if args.watch {
        #[cfg(feature = "analysis")]
        return crate::watch::run_and_watch(&args.out);
        #[cfg(not(feature = "analysis"))]
        return usage(crate::exit::NO_ANALYSIS);
    }
    s2es_common::signals::one_line_panics("s2es");
    let cfg = match config_from(&args) {
        Ok(c) => c,
        Err(e) => return usage(e),
    };
    let cfg = match cfg.transport.kind {
        TransportKind::Zenoh => match s2es_launch::hosts::resolve(cfg, &args.out, args.prepare_only) {
            Ok(c) => c,
            Err(e) => return usage(e),
        },
        _ => cfg,
    };
    let dir = match RunDir::prepare(&args.out, &cfg, args.force) {
        Ok(d) => d,
        // A folder that holds a run, whose run is live, or that cannot be created or locked (not
        // writable) is a choice of --out: nothing started.
        Err(
            e @ (RunDirError::Occupied(_)
            | RunDirError::Create { .. }
            | RunDirError::Lock(_)
            | RunDirError::Shared { .. }),
        ) => return usage(e),
        Err(e) => return failed(e),
    };
    if args.prepare_only {
        return print_hand_start(&cfg, &dir);
    }
    match s2es_launch::runner::run(&cfg, &dir, true) {
        Ok(summary) => {
            print_summary(&summary, &dir);
            0
        }
        Err(e @ RunFailure::Interrupted(_)) => {
            eprintln!("{e}");
            EXIT_INTERRUPTED
        }
        Err(e) => failed(e),
    }
}

fn print_hand_start(cfg: &s2es_common::Config, dir: &RunDir) -> i32 {
    let (world, agent) = match s2es_launch::processes::binaries() {
        Ok(b) => b,
        Err(e) => return failed(e),
    };
    let run = std::fs::canonicalize(dir.path()).unwrap_or_else(|_| dir.path().to_path_buf());
    if cfg.transport.kind == TransportKind::Zenoh {
        print!("{}", s2es_launch::hosts::hand_start(cfg, &run, &world, &agent));
        return 0;
    }
    // Stale resources of a crashed earlier run of this folder go now, before any process starts.
    s2es_launch::processes::clean_stale(&run);
    println!("prepared {}; start each process in its own terminal:", run.display());
    println!("  {} --run {}", world.display(), run.display());
    for i in 0..cfg.run.agents {
        println!("  {} --run {} --id {i}", agent.display(), run.display());
    }
    0
}

fn print_summary(s: &Summary, dir: &RunDir) {
    debug_assert_eq!(s.status, RunStatus::Complete);
    println!(
        "{} {}x{} tanks={} mines={} seed={}: {} episodes, {} steps",
        s.algo, s.size, s.size, s.agents, s.bombs, s.seed, s.episodes_done, s.steps
    );
    println!(
        "success rate: first 500 {:.3}, last 500 {:.3}; packets/episode {:.2}; wall {:.2} s; {:.0} steps/s",
        s.success_rate_first_500, s.success_rate_last_500, s.packets_per_episode, s.wall_s, s.steps_per_s
    );
    println!("records: {}", dir.path().display());
}
