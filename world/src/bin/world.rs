//! `world`: the minefield process of a run. Usually spawned by `s2es run`; can be started by hand.

use clap::Parser;
use std::path::PathBuf;

/// Step the minefield of the run in --run and coordinate its agents over iceoryx2.
#[derive(Parser)]
#[command(version)]
struct Args {
    /// Run folder holding config.toml (made by `s2es run ... --prepare-only`).
    #[arg(long)]
    run: PathBuf,
    /// iceoryx2 namespace (default: derived from the run folder, as the agents derive it).
    #[arg(long)]
    namespace: Option<String>,
}

fn main() -> std::process::ExitCode {
    s2es_common::signals::one_line_panics("world");
    let args = Args::parse();
    match s2es_world::process::run(&args.run, args.namespace) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            s2es_common::signals::say(&format!("world: error: {e}"));
            std::process::ExitCode::from(e.exit_code())
        }
    }
}
