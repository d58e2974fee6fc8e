//! The launcher: command line, run folders, the in-process runner, process spawning and supervision.

pub mod bench;
pub mod cli;
pub mod experiment;
pub mod plot;
pub mod report;
pub mod sweep;
pub mod trajectory;
pub mod inproc;
pub mod processes;
pub mod progress;
pub mod rundir;
