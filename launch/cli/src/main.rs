//! `s2es`: the command line. Parses it and hands over to the launcher, the study, the analysis or the watch.

mod args;
mod bench;
mod cli;
mod collect;
mod compact;
mod exit;
mod experiment;
#[cfg(feature = "analysis")]
mod report;
mod run;
mod show;
#[cfg(feature = "analysis")]
mod watch;

fn main() {
    std::process::exit(cli::main());
}
