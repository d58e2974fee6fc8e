//! The command line. User mistakes end in one line on stderr and exit code 2; failures of a run that
//! started end in one line and exit code 1.

use clap::{Args, Parser, Subcommand};
use s2es_common::Config;
use s2es_common::config::build::{ConfigBuilder, RUN_FLAGS};
use s2es_common::config::{ConfigError, MAX_AGENTS, TransportKind};
use s2es_common::records::{RunStatus, Summary};
use s2es_launch::args::{ShowArgs, algo_help, config_help, with_default};
use s2es_launch::exit::{EXIT_INTERRUPTED, EXIT_USAGE, failed, usage};
use s2es_launch::rundir::{RunDir, RunDirError, RunFailure};
use std::path::PathBuf;
use toml::Value;

#[derive(Parser)]
#[command(
    name = "s2es",
    version,
    about = "Stationary and scalable experience sharing on the Minefield Navigation Task"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train the tanks of one run and write its run folder.
    Run(RunArgs),
    /// Print a minefield layout file as an ASCII grid with every tank's observation and valid actions;
    /// or, with --run and --episode, draw one greedy episode of a run's saved policies.
    Show(ShowArgs),
    /// Run the grid of one experiment of docs/model.md §9 (resumable, shardable).
    Experiment(s2es_study::sweep::ExperimentArgs),
    /// Aggregate run folders over seeds into curves.csv, figures (PNG, SVG), tables and report.md.
    #[cfg(feature = "analysis")]
    Report(s2es_analysis::report::ReportArgs),
    /// Wall time of the multi-process system against the in-process runner on the same work.
    Bench(BenchArgs),
    /// Gather the records a Zenoh run's tank hosts wrote into the world's run folder.
    Collect(s2es_launch::hosts::CollectArgs),
    /// Rewrite the record files of finished runs as gzip at the best level (the same rows, smaller).
    Compact(crate::compact::CompactArgs),
    /// Watch a run folder, or a folder of runs (a sweep), live in the terminal (q quits).
    #[cfg(feature = "analysis")]
    Watch(s2es_watch::WatchArgs),
    /// The answering side of `s2es bench`'s Zenoh ping-pong (the bench starts it).
    #[cfg(feature = "zenoh")]
    #[command(hide = true)]
    ZenohPong(s2es_launch::bench::PongArgs),
}

/// What a build without the `analysis` feature (the README's main job) says of the commands it lacks.
#[cfg(not(feature = "analysis"))]
const NO_ANALYSIS: &str =
    "this s2es was built without the analysis (report, show --run, watch): build it with `cargo build --release`";

#[derive(Args)]
struct BenchArgs {
    /// Tank counts to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3,5,10,15,30")]
    agents: Vec<u32>,
    /// Wait modes of the processes, comma-separated (spin, yield, event, hybrid).
    #[arg(long, value_delimiter = ',', default_value = "yield,hybrid")]
    wait: Vec<String>,
    #[arg(long, value_name = "NAME", default_value = "s2es-q", help = algo_help())]
    algo: String,
    #[arg(long, default_value_t = 5)]
    bombs: u32,
    #[arg(long, default_value_t = 16)]
    size: u32,
    #[arg(long, default_value_t = 300)]
    episodes: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Empty rounds each process run times first: the floor under a step (also the barrier's rounds).
    #[arg(long, default_value_t = 2000)]
    probe_rounds: u32,
    /// Runs of each measurement; medians and spreads are printed.
    #[arg(long, default_value_t = 1)]
    repeat: u32,
    /// Multi-process transports to measure beside in-process, comma-separated: processes (iceoryx2,
    /// each --wait mode), zenoh (loopback TCP).
    #[arg(long, value_delimiter = ',', default_value = "processes")]
    transport: Vec<String>,
}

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
    #[arg(long, help = with_default("`processes` (one process per tank, iceoryx2), `inproc` (all in this process) or `zenoh` (one process per tank over Zenoh/TCP, on one host or several)", "transport.kind"))]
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

pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // A usage mistake is one line; help and version print as usual.
        #[cfg(not(feature = "analysis"))]
        Err(e)
            if e.kind() == clap::error::ErrorKind::InvalidSubcommand
                && std::env::args().nth(1).is_some_and(|c| c == "report" || c == "watch") =>
        {
            eprintln!("error: {NO_ANALYSIS}");
            return EXIT_USAGE;
        }
        Err(e) if e.use_stderr() && e.kind() != clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // The first paragraph of clap's message, on one line.
            let text = e.render().to_string();
            let first: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).map(str::trim).collect();
            eprintln!("{}", if first.is_empty() { "error: bad arguments".to_string() } else { first.join(" ") });
            return EXIT_USAGE;
        }
        Err(e) => e.exit(),
    };
    match cli.command {
        Command::Run(args) => run(args),
        #[cfg(feature = "analysis")]
        Command::Show(args) if args.run.is_some() => s2es_analysis::trajectory::show_main(args),
        #[cfg(not(feature = "analysis"))]
        Command::Show(args) if args.run.is_some() => usage(NO_ANALYSIS),
        Command::Show(args) => show(args),
        Command::Experiment(args) => s2es_study::sweep::experiment_main(args),
        #[cfg(feature = "analysis")]
        Command::Report(args) => s2es_analysis::report::report_main(args),
        Command::Bench(args) => bench(args),
        #[cfg(feature = "zenoh")]
        // SAFETY: nothing before this point started a thread (only the arguments were parsed).
        Command::ZenohPong(args) => match unsafe { s2es_launch::bench::pong(args) } {
            Ok(()) => 0,
            Err(e) => failed(e),
        },
        Command::Collect(args) => s2es_launch::hosts::collect_main(args),
        Command::Compact(args) => crate::compact::main(args),
        #[cfg(feature = "analysis")]
        Command::Watch(args) => s2es_watch::watch_main(args),
    }
}

fn config_from(args: &RunArgs) -> Result<Config, ConfigError> {
    let mut b = ConfigBuilder::new();
    if let Some(path) = &args.config {
        b.merge_file(path)?;
    }
    let int = |v: u64| Value::Integer(v as i64);
    // In the order of the one flag ↔ key table, which the sweeps' `s2es run` children read too.
    let values = [
        args.algo.clone().map(Value::String),
        args.agents.map(|v| int(v as u64)),
        args.bombs.map(|v| int(v as u64)),
        args.size.map(|v| int(v as u64)),
        args.max_steps.map(|v| int(v as u64)),
        args.episodes.map(|v| int(v as u64)),
        args.seed.map(int),
        args.transport.clone().map(Value::String),
    ];
    for ((key, _flag), value) in RUN_FLAGS.iter().zip(values) {
        if let Some(v) = value {
            b.set_value(key, v)?;
        }
    }
    for s in &args.sets {
        b.set(s)?;
    }
    b.build()
}

fn run(args: RunArgs) -> i32 {
    if args.watch {
        #[cfg(feature = "analysis")]
        return s2es_watch::run_and_watch(&args.out);
        #[cfg(not(feature = "analysis"))]
        return usage(NO_ANALYSIS);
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

fn show(args: ShowArgs) -> i32 {
    let Some(layout) = args.layout else { return usage("give --layout FILE, or --run DIR --episode K") };
    let text =
        match s2es_common::bounded::read_to_string(&layout, s2es_common::bounded::MAX_LAYOUT_BYTES, "layout file") {
            Ok(t) => t,
            Err(e) => return usage(format!("{}: {e}", layout.display())),
        };
    match s2es_world::layout::read_layout(&text) {
        Ok((params, state)) => {
            if args.json {
                let v = s2es_world::layout::render_json(&params, &state);
                println!("{}", serde_json::to_string_pretty(&v).expect("JSON value serializes"));
            } else {
                print!("{}", s2es_world::layout::render_ascii(&params, &state));
            }
            0
        }
        Err(e) => usage(format!("{}: {e}", layout.display())),
    }
}

fn bench(args: BenchArgs) -> i32 {
    let mut waits = Vec::new();
    for w in &args.wait {
        match toml::Value::String(w.clone()).try_into() {
            Ok(mode) => waits.push(mode),
            Err(_) => return usage(format!("--wait: unknown wait mode `{w}` (spin, yield, event, hybrid)")),
        }
    }
    let mut transports = Vec::new();
    for t in &args.transport {
        match toml::Value::String(t.clone()).try_into() {
            Ok(kind @ (TransportKind::Iceoryx | TransportKind::Zenoh)) => transports.push(kind),
            _ => return usage(format!("--transport: `{t}` is not a multi-process transport (processes, zenoh)")),
        }
    }
    if transports.contains(&TransportKind::Zenoh) && !cfg!(feature = "zenoh") {
        return usage("--transport: this build has no Zenoh transport (build with --features zenoh)");
    }
    let plan = s2es_launch::bench::BenchPlan {
        algo: args.algo,
        agents: args.agents,
        bombs: args.bombs,
        size: args.size,
        episodes: args.episodes,
        seed: args.seed,
        probe_rounds: args.probe_rounds,
        waits,
        transports,
        repeat: args.repeat,
    };
    match s2es_launch::bench::run(&plan) {
        Ok(()) => 0,
        Err(e) => failed(e),
    }
}
