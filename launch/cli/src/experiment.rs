//! `s2es experiment`: the grid of one experiment of docs/model.md §9, or a grid of any settings, run as
//! a sweep (`s2es_study`), one shard of it, or written as a Slurm job array.

use crate::args::{algo_help, config_help};
use crate::exit::{EXIT_FAILED, EXIT_INTERRUPTED, usage};
use clap::Args;
use s2es_common::config::TransportKind;
use s2es_common::config::build::RunFlags;
use s2es_study::experiment::{Experiment, Seeds, Shard};
use s2es_study::grid::{Grid, NAME};
use s2es_study::runconfig::SweepOptions;
use s2es_study::slurm::{Job, absolute};
use s2es_study::sweep::{describe, run};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct ExperimentArgs {
    /// comparison, ablations or scalability (docs/model.md §9), or grid (--algo, --scenario, --vary).
    experiment: String,
    /// Seeds per algorithm and scenario (seed_1 … seed_K).
    #[arg(long, default_value_t = 50)]
    runs: u32,
    /// Instead of --runs: these seeds, as ranges and single seeds, e.g. 11-20 or 1,3,5 or 1-3,10
    /// (folders stay seed_<k>; extends or replicates a sweep without rerunning its other seeds).
    #[arg(long, value_name = "A-B|K[,…]", conflicts_with = "runs", allow_hyphen_values = true)]
    seeds: Option<String>,
    /// Training episodes per run (default: the paper's, 30 000, or 15 000 for scalability).
    #[arg(long)]
    episodes: Option<u32>,
    /// Runs at a time (a run's world and agent processes count as one; default: number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Only the k-th of m disjoint parts of the sweep, e.g. 3/8 (for a cluster job array).
    #[arg(long, value_name = "k/m")]
    shard: Option<String>,
    /// `iceoryx2` (one process per tank over shared memory; `processes`, its old name, is read too)
    /// or `inproc`.
    #[arg(long, default_value = "iceoryx2")]
    transport: TransportKind,
    #[arg(long, value_name = "FILE", help = config_help(
        "A TOML configuration file applied to every run (the grid's settings take precedence)"
    ))]
    config: Option<PathBuf>,
    /// Override one configuration key in every run, e.g. --set transport.wait=hybrid (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// The sweep folder: one run folder per algorithm, scenario and seed below it.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    grid: GridArgs,
    #[command(flatten)]
    slurm: SlurmArgs,
}

/// The flags of `s2es experiment grid`.
#[derive(Args, Debug, Default)]
struct GridArgs {
    #[arg(long = "algo", value_name = "A[,B…]", value_delimiter = ',', help = format!(
        "grid: algorithms, comma-separated. {}", algo_help()
    ))]
    algos: Vec<String>,
    /// grid: scenarios as TANKSxMINES, comma-separated (e.g. 5x10,3x5), on the --size grid.
    #[arg(long = "scenario", value_name = "TxM[,…]", value_delimiter = ',')]
    scenarios: Vec<String>,
    /// grid: a configuration key and its values, e.g. transfer.b=1000,5000 (repeatable; every
    /// combination of every --vary runs).
    #[arg(long = "vary", value_name = "KEY=V1,V2,…")]
    vary: Vec<String>,
    /// grid: side of the square grid of every scenario [default: 16].
    #[arg(long)]
    size: Option<u32>,
    /// grid: steps before an episode is cut [default: 30, or 50 on grids of side ≥ 25].
    #[arg(long)]
    max_steps: Option<u32>,
}

impl GridArgs {
    /// The first grid flag given, for a named experiment that must refuse it.
    fn given(&self) -> Option<&'static str> {
        [
            (!self.algos.is_empty(), "--algo"),
            (!self.scenarios.is_empty(), "--scenario"),
            (!self.vary.is_empty(), "--vary"),
            (self.size.is_some(), "--size"),
            (self.max_steps.is_some(), "--max-steps"),
        ]
        .into_iter()
        .find_map(|(given, flag)| given.then_some(flag))
    }

    /// The flags again, as a job script passes them on.
    fn argv(&self) -> Vec<String> {
        let mut v = Vec::new();
        if !self.algos.is_empty() {
            v.extend(["--algo".to_string(), self.algos.join(",")]);
        }
        if !self.scenarios.is_empty() {
            v.extend(["--scenario".to_string(), self.scenarios.join(",")]);
        }
        for x in &self.vary {
            v.extend(["--vary".to_string(), x.clone()]);
        }
        if let Some(size) = self.size {
            v.extend(["--size".to_string(), size.to_string()]);
        }
        if let Some(m) = self.max_steps {
            v.extend(["--max-steps".to_string(), m.to_string()]);
        }
        v
    }

    /// The grid the flags ask for, each flag checked on its own (`Grid::parse`).
    fn grid(&self) -> Result<Grid, s2es_study::grid::GridError> {
        let size = self.size.unwrap_or(s2es_common::config::RunConfig::default().size);
        Grid::parse(&self.algos, &self.scenarios, &self.vary, size, self.max_steps)
    }
}

/// The flags that turn a sweep into a job script.
#[derive(Args, Debug, Default)]
struct SlurmArgs {
    /// Write an sbatch job-array script to FILE (one shard per array task) instead of running.
    #[arg(long, value_name = "FILE")]
    slurm: Option<PathBuf>,
    /// With --slurm: array tasks [default: one per run, at most 1000].
    #[arg(long, requires = "slurm")]
    tasks: Option<usize>,
    /// With --slurm: one more `#SBATCH` line, e.g. --sbatch=--partition=cpu or --sbatch=--time=2:00:00
    /// (repeatable).
    #[arg(long = "sbatch", value_name = "OPTION", requires = "slurm", allow_hyphen_values = true)]
    sbatch: Vec<String>,
}

/// Exit codes: 0 every run complete, 1 some run failed, 2 bad arguments, 130 interrupted.
// Long on purpose: the command line of `s2es experiment` read in order, each step a few lines.
pub fn main(args: ExperimentArgs) -> i32 {
    let shard = match args.shard.as_deref().map(Shard::parse).transpose() {
        Ok(s) => s.unwrap_or(Shard::WHOLE),
        Err(e) => return usage(e),
    };
    if args.runs == 0 {
        return usage("--runs must be at least 1");
    }
    let seeds = match args.seeds.as_deref().map(Seeds::parse).transpose() {
        Ok(s) => s.unwrap_or_else(|| Seeds::first(args.runs)),
        Err(e) => return usage(e),
    };
    if args.jobs == Some(0) {
        return usage("--jobs must be at least 1");
    }
    if args.episodes == Some(0) {
        return usage("--episodes must be at least 1");
    }
    // The grid names each run folder; an override of a grid key would make the name lie.
    if let Some(s) = args.sets.iter().find(|s| RunFlags::KEYS.contains(&s.split('=').next().unwrap_or("").trim())) {
        return usage(format!("--set {s}: the experiment's grid sets this key (use --runs, --episodes, --transport)"));
    }
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let opts = SweepOptions {
        out: args.out.clone(),
        jobs,
        transport: args.transport,
        config: args.config.clone(),
        sets: args.sets.clone(),
    };
    let (all, episodes, what) = if args.experiment == NAME {
        match args.grid.grid().and_then(|grid| s2es_study::grid::plan(&grid, &seeds, args.episodes, &opts)) {
            Ok(p) => p,
            Err(e) => return usage(&e),
        }
    } else {
        if let Some(flag) = args.grid.given() {
            return usage(&format!("{flag} is a flag of `s2es experiment grid` only"));
        }
        let exp = match Experiment::parse(&args.experiment) {
            Ok(e) => e,
            Err(e) => return usage(&format!("{e}, or grid")),
        };
        let episodes = args.episodes.unwrap_or(exp.default_episodes());
        let what = format!(
            "{} algorithms x {} scenarios x {} seeds, {episodes} episodes each",
            exp.algorithms().len(),
            exp.scenarios().len(),
            seeds.len()
        );
        (exp.runs(&seeds, episodes), episodes, what)
    };
    if let Some(script) = &args.slurm.slurm {
        let mut argv = vec![args.experiment.clone()];
        match &args.seeds {
            Some(s) => argv.extend(["--seeds".into(), s.clone()]),
            None => argv.extend(["--runs".into(), args.runs.to_string()]),
        }
        argv.extend(["--episodes".into(), episodes.to_string(), "--transport".into(), args.transport.name().into()]);
        argv.extend(args.grid.argv());
        if let Some(c) = &args.config {
            argv.extend(["--config".into(), absolute(c).display().to_string()]);
        }
        for s in &args.sets {
            argv.extend(["--set".into(), s.clone()]);
        }
        if args.shard.is_some() {
            return usage(&"--shard with --slurm: the script gives every array task its own shard");
        }
        let job = Job::new(&all, argv, &args.out, args.transport);
        return match job.write(script, args.slurm.tasks, &args.slurm.sbatch) {
            Ok(text) => {
                println!("{text}");
                0
            }
            Err(e) => usage(&e),
        };
    }
    let n_all = all.len();
    let runs = shard.select(all);
    println!(
        "experiment {}: {} runs{} ({what}, {})",
        args.experiment,
        runs.len(),
        if shard == Shard::WHOLE { String::new() } else { format!(" in shard {shard} of {n_all}") },
        args.transport.name()
    );
    let started = Instant::now();
    match run(&runs, &opts) {
        Ok(o) => {
            println!("{}", describe(&o, &args.out, started.elapsed().as_secs_f64()));
            if o.interrupted {
                EXIT_INTERRUPTED
            } else if o.failed.is_empty() {
                0
            } else {
                EXIT_FAILED
            }
        }
        Err(e) => usage(e),
    }
}
