//! The launcher: command line, run folders, the in-process runner, process spawning and supervision.

pub mod barrier;
pub mod bench;
pub mod cli;
pub mod experiment;
pub mod inproc;
pub mod plot;
pub mod processes;
pub mod progress;
pub mod report;
pub mod rundir;
pub mod sweep;
pub mod trajectory;
