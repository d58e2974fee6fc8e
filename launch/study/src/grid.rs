//! `s2es experiment grid`: the Cartesian product of algorithms, scenarios and any configuration keys
//! (`--vary KEY=V1,V2,…`), as runs of the usual sweep. A run's settings are part of its folder name
//! and, read back from its `config.toml`, of its group in `s2es report`.

use crate::experiment::{RunSpec, Scenario, Seeds};
use s2es_common::Config;
use s2es_common::config::build::ConfigBuilder;
use s2es_common::config::{ConfigError, RunConfig, default_max_steps};
use toml::{Table, Value};

/// Sections a grid may vary: what changes the learning, not the run's identity (`run`, set by
/// `--algo`, `--scenario`, `--runs`) or only its speed (`transport`).
pub const VARIABLE_SECTIONS: [&str; 4] = ["world", "learner", "transfer", "etl"];

/// The experiment name that takes the grid's flags.
pub const NAME: &str = "grid";

/// The runs of `s2es experiment grid`, its episodes per run and the one-line description of it;
/// every mistake is found here, before anything runs.
pub fn plan(
    grid: &Grid,
    seeds: &Seeds,
    episodes: Option<u32>,
    opts: &crate::runconfig::SweepOptions,
) -> Result<(Vec<RunSpec>, u32, String), GridError> {
    if let Some(s) =
        opts.sets.iter().find(|s| grid.vary.iter().any(|(k, _)| s.split('=').next().map(str::trim) == Some(k)))
    {
        return Err(GridError::Vary { arg: s.clone(), reason: "--set of a key the grid varies".into() });
    }
    let episodes = episodes.unwrap_or(RunConfig::default().episodes);
    let runs = grid.runs(seeds, episodes, |r| crate::runconfig::config_for(r, opts).map(|_| ()))?;
    let what = format!(
        "{} algorithms x {} scenarios x {} settings x {} seeds, {episodes} episodes each",
        grid.algos.len(),
        grid.scenarios.len(),
        grid.points(),
        seeds.len()
    );
    Ok((runs, episodes, what))
}

/// A grid that cannot run; the message names the flag and value at fault.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    #[error("--scenario `{0}`: expected TANKSxMINES, e.g. 5x10")]
    Scenario(String),
    #[error("--vary `{arg}`: {reason}")]
    Vary { arg: String, reason: String },
    #[error("--{flag}: {reason}")]
    Empty { flag: &'static str, reason: &'static str },
    #[error("grid point {point}: {source}")]
    Point { point: String, source: ConfigError },
}

/// What `s2es experiment grid` was asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub algos: Vec<String>,
    pub scenarios: Vec<Scenario>,
    /// Steps before an episode is cut, resolved from `--max-steps` and the grid side as `s2es run` does.
    pub max_steps: u32,
    /// Keys with their values as the configuration holds them ([`canonical`]), in key order.
    pub vary: Vec<(String, Vec<String>)>,
}

impl Grid {
    /// Parse the flags; every key and value is checked on its own here, combinations in [`Grid::runs`].
    pub fn parse(
        algos: &[String],
        scenarios: &[String],
        vary: &[String],
        size: u32,
        max_steps: Option<u32>,
    ) -> Result<Grid, GridError> {
        if algos.is_empty() {
            return Err(GridError::Empty { flag: "algo", reason: "give at least one algorithm, e.g. --algo s2es-q" });
        }
        if scenarios.is_empty() {
            return Err(GridError::Empty {
                flag: "scenario",
                reason: "give at least one scenario, e.g. --scenario 5x10",
            });
        }
        // The episode length resolves as `s2es run` resolves it (0 is the default, as in a config file).
        let max_steps = match max_steps {
            None | Some(0) => default_max_steps(size),
            Some(m) => m,
        };
        let mut parsed = Vec::new();
        for s in scenarios {
            let (a, b) = s.split_once('x').ok_or_else(|| GridError::Scenario(s.clone()))?;
            let (agents, bombs) = (
                a.trim().parse().map_err(|_| GridError::Scenario(s.clone()))?,
                b.trim().parse().map_err(|_| GridError::Scenario(s.clone()))?,
            );
            let sc = Scenario { size, agents, bombs };
            if parsed.contains(&sc) {
                return Err(GridError::Scenario(format!("{s}` given twice; `{s}")));
            }
            parsed.push(sc);
        }
        let mut axes: Vec<(String, Vec<String>)> = Vec::new();
        for arg in vary {
            let bad = |reason: String| GridError::Vary { arg: arg.clone(), reason };
            let (key, values) = arg.split_once('=').ok_or_else(|| bad("expected KEY=V1,V2,…".into()))?;
            let key = key.trim().to_string();
            let section = key.split('.').next().unwrap_or("");
            if !VARIABLE_SECTIONS.contains(&section) {
                return Err(bad(format!(
                    "a grid varies keys of the sections {} (set tanks and mines with --scenario, seeds with --runs or --seeds)",
                    VARIABLE_SECTIONS.join(", ")
                )));
            }
            if axes.iter().any(|(k, _)| *k == key) {
                return Err(bad(format!("{key} is varied twice")));
            }
            let mut canon: Vec<String> = Vec::new();
            for v in values.split(',').map(str::trim) {
                let mut b = ConfigBuilder::new();
                b.set(&format!("{key}={v}")).map_err(|e| bad(format!("value `{v}`: {e}")))?;
                let c = b.value(&key).map_or_else(String::new, canonical);
                if c.is_empty() || !c.chars().all(|ch| ch.is_ascii_alphanumeric() || "._+-".contains(ch)) {
                    return Err(bad(format!("value `{v}` cannot be part of a folder name")));
                }
                if canon.contains(&c) {
                    return Err(bad(format!("value `{v}` is given twice")));
                }
                canon.push(c);
            }
            axes.push((key, canon));
        }
        axes.sort();
        Ok(Grid { algos: algos.to_vec(), scenarios: parsed, max_steps, vary: axes })
    }

    /// Every run with `seeds`, in the canonical order of shards; `check` builds each
    /// point's configuration as its run will (`runconfig::config_for`), so a combination that cannot run
    /// is refused before anything runs, naming the point.
    pub fn runs(
        &self,
        seeds: &Seeds,
        episodes: u32,
        check: impl Fn(&RunSpec) -> Result<(), ConfigError>,
    ) -> Result<Vec<RunSpec>, GridError> {
        let mut points: Vec<Vec<(String, String)>> = vec![Vec::new()];
        for (key, values) in &self.vary {
            points = points
                .into_iter()
                .flat_map(|p| {
                    values.iter().map(move |v| {
                        let mut q = p.clone();
                        q.push((key.clone(), v.clone()));
                        q
                    })
                })
                .collect();
        }
        let mut runs = Vec::new();
        for algo in &self.algos {
            for &scenario in &self.scenarios {
                for settings in &points {
                    let spec = RunSpec {
                        algo: algo.clone(),
                        scenario,
                        max_steps: self.max_steps,
                        seed: 1,
                        episodes,
                        settings: settings.clone(),
                    };
                    check(&spec).map_err(|source| GridError::Point {
                        point: format!(
                            "{algo} {}{}",
                            scenario.label(),
                            settings.iter().map(|(k, v)| format!(" {k}={v}")).collect::<String>()
                        ),
                        source,
                    })?;
                    runs.extend(seeds.list().iter().map(|&seed| RunSpec { seed, ..spec.clone() }));
                }
            }
        }
        crate::experiment::sort_canonical(&mut runs);
        Ok(runs)
    }

    /// Points per algorithm and scenario.
    pub fn points(&self) -> usize {
        self.vary.iter().map(|(_, v)| v.len()).product()
    }
}

/// A scalar as folder names and labels show it: `1000` for the float 1000.0, so that `b=1000` and
/// `b=1000.0` name one folder.
pub fn canonical(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Float(f) => format!("{f}"),
        other => other.to_string(),
    }
}

/// The keys of the variable sections whose value differs from the default: what sets a run apart
/// from its algorithm's defaults, so that the report never pools runs of different settings.
pub fn settings_of(cfg: &Config) -> Vec<(String, String)> {
    let have = Table::try_from(cfg).expect("a configuration serializes");
    let base = Table::try_from(Config::default()).expect("defaults serialize");
    let empty = Table::new();
    let mut out = Vec::new();
    for section in VARIABLE_SECTIONS {
        let h = have.get(section).and_then(Value::as_table).unwrap_or(&empty);
        let d = base.get(section).and_then(Value::as_table).unwrap_or(&empty);
        for (field, value) in h {
            if d.get(field) != Some(value) {
                out.push((format!("{section}.{field}"), canonical(value)));
            }
        }
    }
    out.sort();
    out
}

/// `algo` with its settings, as the report names a group: `s2es-h a=0.0005 b=1000` (field names
/// alone; no two sections share one).
pub fn method_label(algo: &str, settings: &[(String, String)]) -> String {
    let mut s = algo.to_string();
    for (k, v) in settings {
        s.push_str(&format!(" {}={v}", k.rsplit('.').next().unwrap_or(k)));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn check(run: &RunSpec) -> Result<(), ConfigError> {
        let opts = crate::runconfig::SweepOptions {
            out: PathBuf::from("/nonexistent"),
            jobs: 1,
            transport: s2es_common::config::TransportKind::InProcess,
            config: None,
            sets: Vec::new(),
        };
        crate::runconfig::config_for(run, &opts).map(|_| ())
    }

    fn grid(algos: &[&str], vary: &[&str]) -> Result<Grid, GridError> {
        Grid::parse(&strings(algos), &strings(&["5x10", "3x5"]), &strings(vary), 16, None)
    }

    #[test]
    fn expands_the_product_and_names_each_point() {
        let g = grid(&["s2es-h", "s2es-q"], &["transfer.h_t=0.5,0.9", "transfer.b=1000.0,5000"]).unwrap();
        assert_eq!(g.points(), 4);
        let runs = g.runs(&Seeds::first(3), 100, check).unwrap();
        assert_eq!(runs.len(), 2 * 2 * 4 * 3);
        let dirs: std::collections::BTreeSet<PathBuf> = runs.iter().map(RunSpec::rel_dir).collect();
        assert_eq!(dirs.len(), runs.len(), "one folder per run");
        // Keys in order, values as the configuration holds them (1000.0 and 1000 are one folder).
        assert_eq!(runs[0].rel_dir(), PathBuf::from("s2es-h__16x16_a3_b5__transfer.b=1000,transfer.h_t=0.5/seed_1"));
        assert_eq!(runs[0].max_steps, 30);
        assert!(runs.windows(2).all(|w| (&w[0].algo, w[0].scenario, &w[0].settings, w[0].seed)
            < (&w[1].algo, w[1].scenario, &w[1].settings, w[1].seed)));
        // No --vary: the named experiments' folder names.
        let plain = grid(&["iql"], &[]).unwrap().runs(&Seeds::first(1), 10, check).unwrap();
        assert_eq!(plain[0].rel_dir(), PathBuf::from("iql__16x16_a3_b5/seed_1"));
        let big = Grid::parse(&strings(&["iql"]), &strings(&["5x10"]), &[], 25, None).unwrap();
        assert_eq!(big.max_steps, 50);
    }

    #[test]
    fn bad_keys_values_and_combinations_are_refused_in_one_line() {
        let cases: &[(&[&str], &[&str], &str)] = &[
            (
                &["s2es-q"],
                &["transfer.bogus=1,2"],
                "--vary `transfer.bogus=1,2`: value `1`: invalid configuration: transfer.bogus: unknown key",
            ),
            (&["s2es-q"], &["transfer.h_t=0.5,1.5"], "transfer.h_t: must be in (0, 1], got 1.5"),
            (&["s2es-q"], &["transfer.a=x"], "transfer.a: expected a float, got a string"),
            (&["s2es-q"], &["run.agents=3,5"], "a grid varies keys of the sections world, learner, transfer, etl"),
            (&["s2es-q"], &["transport.wait=spin"], "a grid varies keys of the sections"),
            (&["s2es-q"], &["transfer.a=0.1", "transfer.a=0.2"], "transfer.a is varied twice"),
            (&["s2es-q"], &["transfer.a=0.1,0.10"], "value `0.10` is given twice"),
            (&["s2es-q"], &["transfer.a"], "expected KEY=V1,V2"),
            (
                &["bogus"],
                &[],
                "grid point bogus 16x16_a5_b10: invalid configuration: run.algo: unknown variant `bogus`",
            ),
            (
                &["es-exp-sync"],
                &["transfer.replay_updates=1,4"],
                "grid point es-exp-sync 16x16_a5_b10 transfer.replay_updates=4: invalid configuration: transfer.replay_updates: only the replay learner",
            ),
        ];
        for (algos, vary, want) in cases {
            let e = grid(algos, vary).and_then(|g| g.runs(&Seeds::first(2), 10, check)).unwrap_err().to_string();
            assert!(e.contains(want), "{vary:?}: {e}");
            assert!(!e.contains('\n'));
        }
        let e = Grid::parse(&strings(&["iql"]), &strings(&["5by10"]), &[], 16, None).unwrap_err();
        assert_eq!(e.to_string(), "--scenario `5by10`: expected TANKSxMINES, e.g. 5x10");
        let e = Grid::parse(&strings(&["iql"]), &strings(&["20x300"]), &[], 16, None)
            .unwrap()
            .runs(&Seeds::first(1), 10, check)
            .unwrap_err();
        assert!(e.to_string().contains("run.bombs"), "{e}");
    }

    #[test]
    fn settings_are_what_differs_from_the_defaults() {
        let mut b = ConfigBuilder::new();
        for s in [
            "run.algo=es-aexp-sync-all",
            "transfer.when=schedule",
            "transfer.until=3000",
            "transfer.b=5000",
            "run.agents=7",
        ] {
            b.set(s).unwrap();
        }
        let cfg = b.build().unwrap();
        let s = settings_of(&cfg);
        assert_eq!(s, vec![("transfer.until".into(), "3000".into()), ("transfer.when".into(), "schedule".into())]);
        assert_eq!(method_label("es-aexp-sync-all", &s), "es-aexp-sync-all until=3000 when=schedule");
        assert!(settings_of(&Config::default()).is_empty());
    }
}
