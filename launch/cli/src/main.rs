//! `s2es`: the command line. Parses it and hands over to the launcher, the study, the analysis or the watch.

mod cli;
mod compact;

fn main() {
    std::process::exit(cli::main());
}
