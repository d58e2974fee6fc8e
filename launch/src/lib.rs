//! The launcher: one run on processes or in one process, its run folder, supervision, progress and the bench.

pub mod bench;
pub mod child;
pub mod hosts;
pub mod inproc;
pub mod processes;
pub mod progress;
pub mod rundir;
pub mod runner;
