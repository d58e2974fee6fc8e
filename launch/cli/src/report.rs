//! `s2es report DIR [--out OUT] [--block B]`: the analysis of a folder of runs
//! (`s2es_analysis::report`).

use crate::exit::{failed, usage};
use clap::Args;
use s2es_analysis::report::write_report;
use s2es_analysis::robust::Bootstrap;
use s2es_analysis::runs::ReportError;
use std::path::PathBuf;

#[derive(Args)]
pub struct ReportArgs {
    /// A folder holding run folders at any depth (a sweep folder, several merged shards, or a single run).
    dir: PathBuf,
    /// Where to write the report (default: DIR/report).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Episodes per block of the curves.
    #[arg(long, default_value_t = 100)]
    block: u32,
    /// Markdown put at the top of report.md, e.g. how the runs were made and how long they took.
    #[arg(long)]
    preamble: Option<PathBuf>,
    /// Replicates of the stratified bootstrap of the robust statistics (IQM, P(X > Y), profiles).
    #[arg(long, default_value_t = 2000)]
    bootstrap_reps: usize,
    /// Seed of that bootstrap: the same report every time.
    #[arg(long, default_value_t = 0)]
    bootstrap_seed: u64,
}

pub fn main(args: ReportArgs) -> i32 {
    if args.block == 0 {
        return usage("--block must be at least 1");
    }
    if !(100..=1_000_000).contains(&args.bootstrap_reps) {
        return usage(format!("--bootstrap-reps must be in 100..=1000000, got {}", args.bootstrap_reps));
    }
    if !args.dir.is_dir() {
        return usage(format!("{} is not a folder", args.dir.display()));
    }
    let out = args.out.unwrap_or_else(|| args.dir.join("report"));
    let preamble = match &args.preamble {
        None => String::new(),
        Some(p) => match std::fs::read_to_string(p) {
            Ok(text) => format!("{}\n\n", text.trim_end()),
            Err(e) => return usage(format!("cannot read --preamble {}: {e}", p.display())),
        },
    };
    let bootstrap = Bootstrap { reps: args.bootstrap_reps, seed: args.bootstrap_seed };
    match write_report(&args.dir, &out, args.block, &preamble, bootstrap) {
        Ok(f) => {
            println!(
                "{} runs in {} groups ({} incomplete left out): {} figures (PNG + SVG), curves.csv, tables",
                f.runs,
                f.groups,
                f.incomplete,
                f.figures.len()
            );
            println!("report: {}", out.join("report.md").display());
            0
        }
        Err(e @ ReportError::NoRuns { .. }) => usage(e),
        Err(e) => failed(e),
    }
}
