//! `s2es collect INTO FROM…`: a Zenoh run's records gathered from its tank hosts into the world's run
//! folder (`s2es_launch::hosts::collect`).

use crate::exit::{failed, usage};
use clap::Args;
use s2es_common::names::agent_name;
use s2es_launch::hosts::{CollectError, collect};
use std::path::PathBuf;

#[derive(Args)]
pub struct CollectArgs {
    /// The run folder of the world's host (it holds episodes.csv and summary.json).
    pub into: PathBuf,
    /// Copies of the other hosts' run folders, each holding the records of its own tanks.
    #[arg(required = true)]
    pub from: Vec<PathBuf>,
}

pub fn main(args: CollectArgs) -> i32 {
    match collect(&args.into, &args.from) {
        Ok(missing) if missing.is_empty() => {
            println!("collected every tank's records into {}", args.into.display());
            0
        }
        Ok(missing) => {
            let names: Vec<String> = missing.iter().map(|&i| agent_name(i)).collect();
            failed(format!("{} still has no traffic log of {}", args.into.display(), names.join(", ")))
        }
        Err(e @ (CollectError::NotARun(_) | CollectError::OtherRun { .. })) => usage(e),
        Err(e) => failed(e),
    }
}
