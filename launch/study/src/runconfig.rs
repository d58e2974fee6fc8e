//! How one run of a sweep is configured, the same for the sweep that checks it, the grid that plans
//! it and the `s2es run` child that makes it.

use crate::experiment::RunSpec;
use s2es_common::config::build::{ConfigBuilder, RUN_FLAGS};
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
    let mut b = ConfigBuilder::new();
    for key in RECORD_KEYS {
        b.set_value(key, Value::String(STUDY_RECORDS.name().into()))?;
    }
    if let Some(path) = &opts.config {
        b.merge_file(path)?;
    }
    for (key, _, value) in run_flags(run, opts) {
        let value = match value.parse::<i64>() {
            Ok(i) => Value::Integer(i),
            Err(_) => Value::String(value),
        };
        b.set_value(key, value)?;
    }
    for (key, value) in &run.settings {
        b.set(&format!("{key}={value}"))?;
    }
    for s in &opts.sets {
        b.set(s)?;
    }
    b.build()
}

/// [`RUN_FLAGS`], which a grid sets in every run, with their values for `run`: (key, flag, value).
pub fn run_flags(run: &RunSpec, opts: &SweepOptions) -> [(&'static str, &'static str, String); 8] {
    let s = &run.scenario;
    let values = [
        run.algo.clone(),
        s.agents.to_string(),
        s.bombs.to_string(),
        s.size.to_string(),
        run.max_steps.to_string(),
        run.episodes.to_string(),
        run.seed.to_string(),
        opts.transport.name().to_string(),
    ];
    std::array::from_fn(|i| (RUN_FLAGS[i].0, RUN_FLAGS[i].1, values[i].clone()))
}
