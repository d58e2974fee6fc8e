//! Argument types and help texts shared by the subcommands of `s2es`, apart from the dispatcher
//! (`cli`) so a subcommand never imports it.

use clap::Args;
use s2es_common::Config;
use s2es_common::config::Algorithm;
use std::path::PathBuf;
use toml::Value;

/// `--algo` help: every algorithm this build knows, from the code, so the help cannot fall behind.
pub fn algo_help() -> String {
    let names: Vec<&str> = Algorithm::ALL.iter().map(|a| a.name()).collect();
    format!("Algorithm: {}", names.join(", "))
}

/// `--config` help: every section a configuration file may hold, from the code.
pub fn config_help(what: &str) -> String {
    format!("{what}, with any of the sections {}", Config::sections().join(", "))
}

/// A flag's help with the default of the configuration key it sets, from the code's defaults.
pub fn with_default(what: &str, key: &str) -> String {
    let defaults = toml::Table::try_from(Config::default()).expect("defaults serialize");
    let (section, field) = key.split_once('.').expect("keys are section.field");
    match defaults.get(section).and_then(|s| s.get(field)) {
        // A string unquoted, as the user types it.
        Some(Value::String(v)) => format!("{what} [default: {v}]"),
        Some(v) => format!("{what} [default: {v}]"),
        None => unreachable!("{key} is not a configuration key"),
    }
}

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
