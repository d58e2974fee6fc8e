//! The launcher: command line, run folders, the in-process runner, process spawning and supervision.

pub mod args;
pub mod barrier;
pub mod bench;
pub mod child;
pub mod claims;
pub mod claims_report;
pub mod cli;
pub mod exit;
pub mod experiment;
pub mod frontier;
pub mod grid;
pub mod hosts;
pub mod inproc;
pub mod paper_claims;
pub mod plot;
pub mod processes;
pub mod progress;
pub mod report;
pub mod robust;
pub mod rundir;
pub mod runner;
pub mod slurm;
pub mod stats;
pub mod sweep;
pub mod tail;
pub mod trajectory;
