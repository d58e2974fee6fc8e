//! How one run of a sweep is configured, the same for the sweep that checks it, the grid that plans
//! it and the `s2es run` child that makes it.

use crate::experiment::RunSpec;
use s2es_common::config::build::{ConfigBuilder, RunFlags};
use s2es_common::config::{Config, ConfigError, RecordFormat, TransportKind};
use std::path::PathBuf;
use toml::Value;

/// How every run of the sweep is started.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The sweep folder; each run goes to `out/<RunSpec::rel_dir>`.
    pub out: PathBuf,
    /// Runs at a time.
    pub jobs: usize,
    /// The transport of every run.
    pub transport: TransportKind,
    /// A TOML configuration file applied to every run before the grid's own settings.
    pub config: Option<PathBuf>,
    /// `key=value` overrides applied to every run, last.
    pub sets: Vec<String>,
}

/// How a sweep stores its record files (traffic logs and `episodes.csv`) unless its `--config` or
/// `--set` says otherwise: compressed, so that a study of thousands of runs fits on a disk (README
/// "Records"); `s2es run` keeps plain CSV.
pub const STUDY_RECORDS: RecordFormat = RecordFormat::CsvGz;
/// The keys [`STUDY_RECORDS`] sets.
pub const RECORD_KEYS: [&str; 2] = ["records.traffic", "records.episodes"];

/// The resolved configuration of one run of the sweep, exactly as its `s2es run` child builds it.
pub fn config_for(run: &RunSpec, opts: &SweepOptions) -> Result<Config, ConfigError> {
    let mut base = ConfigBuilder::new();
    for key in RECORD_KEYS {
        base.set_value(key, Value::String(STUDY_RECORDS.name().into()))?;
    }
    let grid = run.settings.iter().map(|(key, value)| format!("{key}={value}"));
    run_flags(run, opts).configure(base, opts.config.as_deref(), grid.chain(opts.sets.iter().cloned()))
}

/// The flags a grid sets in every run, with their values for `run`.
pub fn run_flags(run: &RunSpec, opts: &SweepOptions) -> RunFlags {
    let s = &run.scenario;
    RunFlags {
        algo: Some(run.algo.clone()),
        agents: Some(s.agents),
        bombs: Some(s.bombs),
        size: Some(s.size),
        max_steps: Some(run.max_steps),
        episodes: Some(run.episodes),
        seed: Some(run.seed),
        transport: Some(opts.transport.name().to_string()),
    }
}
