//! `s2es compact DIR…`: the record files of finished runs rewritten as gzip at the best level
//! (`s2es_common::compact`).

use crate::exit::{failed, usage};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct CompactArgs {
    /// Run folders, or folders of runs (a sweep, a study): every run folder below them is compacted.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Runs compacted at once (threads).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
}

pub fn main(args: CompactArgs) -> i32 {
    if let Some(d) = args.dirs.iter().find(|d| !d.is_dir()) {
        return usage(format!("{}: not a folder", d.display()));
    }
    match s2es_common::compact::compact(&args.dirs, args.jobs) {
        Ok(c) => {
            for s in &c.skipped {
                eprintln!("skipped {s}");
            }
            let mb = |b: u64| b as f64 / 1e6;
            println!("compacted {} files of {} runs: {:.1} MB → {:.1} MB", c.files, c.runs, mb(c.before), mb(c.after));
            0
        }
        Err(e) => failed(e),
    }
}
