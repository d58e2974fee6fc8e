//! `s2es show`: a layout file as an ASCII grid (or JSON), or one greedy episode of a run's saved
//! policies (`s2es_analysis::trajectory`).

use crate::exit::usage;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
#[command(group = clap::ArgGroup::new("what").required(true).args(["layout", "run"]))]
pub struct ShowArgs {
    /// Layout file (JSON: size, tanks with heading and status, target, mines).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// Print JSON instead of the ASCII grid.
    #[arg(long, requires = "layout")]
    pub json: bool,
    /// A run folder with checkpoints: play one greedy episode (epsilon 0) of its saved policies.
    #[arg(long, requires = "episode")]
    pub run: Option<PathBuf>,
    /// With --run: the checkpoint, i.e. the policies after this many training episodes.
    #[arg(long, requires = "run")]
    pub episode: Option<u32>,
    /// With --run: the seed of the minefield layout (default: the run's seed, i.e. its first episode's layout).
    #[arg(long, requires = "run")]
    pub seed: Option<u64>,
    /// With --run: also draw the trajectories into this PNG file.
    #[arg(long, requires = "run")]
    pub png: Option<PathBuf>,
}

/// `s2es show --layout FILE [--json]`.
pub fn layout(args: ShowArgs) -> i32 {
    let Some(layout) = args.layout else { return usage("give --layout FILE, or --run DIR --episode K") };
    let text =
        match s2es_common::bounded::read_to_string(&layout, s2es_common::bounded::MAX_LAYOUT_BYTES, "layout file") {
            Ok(t) => t,
            Err(e) => return usage(format!("{}: {e}", layout.display())),
        };
    match s2es_world::layout::read_layout(&text) {
        Ok((params, state)) => {
            if args.json {
                let v = s2es_world::layout::render_json(&params, &state);
                println!("{}", serde_json::to_string_pretty(&v).expect("JSON value serializes"));
            } else {
                print!("{}", s2es_world::layout::render_ascii(&params, &state));
            }
            0
        }
        Err(e) => usage(format!("{}: {e}", layout.display())),
    }
}

/// `s2es show --run DIR --episode K [--seed S] [--png FILE]`.
#[cfg(feature = "analysis")]
pub fn run(args: ShowArgs) -> i32 {
    let run = args.run.expect("--run is given");
    let episode = args.episode.expect("--episode comes with --run");
    match s2es_analysis::trajectory::show(&run, episode, args.seed, args.png.as_deref()) {
        Ok(text) => {
            print!("{text}");
            0
        }
        Err(e) => usage(e),
    }
}
