//! `agent`: one tank of a run. Usually spawned by `s2es run`; can be started by hand (e.g. under a
//! debugger).

use clap::Parser;
use s2es_common::names::{Tank, agent_name};
use std::path::PathBuf;

/// Run one tank of the run in --run over iceoryx2.
#[derive(Parser)]
#[command(version)]
struct Args {
    /// Run folder holding config.toml (made by `s2es run ... --prepare-only`).
    #[arg(long)]
    run: PathBuf,
    /// This tank's id, 0..agents.
    #[arg(long)]
    id: usize,
    /// iceoryx2 namespace (default: derived from the run folder, as the world derives it).
    #[arg(long)]
    namespace: Option<String>,
}

fn main() -> std::process::ExitCode {
    // SAFETY: first thing in main, before any thread.
    unsafe { s2es_link::settle_tank_process() };
    let args = Args::parse();
    s2es_common::signals::one_line_panics(&agent_name(args.id));
    match s2es_agent::process::run(&args.run, args.id, args.namespace) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            s2es_common::signals::say(&format!("{}: error: {e}", Tank(args.id)));
            std::process::ExitCode::from(e.exit_code())
        }
    }
}
