//! The experiments of docs/model.md §9 as grids of runs, where each run lives (docs/architecture.md, "Records"),
//! and the fixed partition of a grid into shards (docs/architecture.md, "The study").

use s2es_common::config::default_max_steps;
pub use s2es_common::records::Scenario;
use std::fmt;
use std::path::PathBuf;

/// One experiment of docs/model.md §9.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    Comparison,
    Ablations,
    Scalability,
}

/// One run of a sweep: an algorithm on a scenario with one seed, and a grid's settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunSpec {
    pub algo: String,
    pub scenario: Scenario,
    /// Steps before an episode is cut (`run.max_steps`, resolved).
    pub max_steps: u32,
    pub seed: u64,
    pub episodes: u32,
    /// `s2es experiment grid`'s configuration keys and values (canonical, sorted by key); empty for
    /// the named experiments.
    pub settings: Vec<(String, String)>,
}

impl RunSpec {
    /// `<algorithm>__<grid>x<grid>_a<agents>_b<bombs>[__<key>=<value>,…]/seed_<k>`, relative to the
    /// sweep folder.
    pub fn rel_dir(&self) -> PathBuf {
        let mut name = format!("{}__{}", self.algo, self.scenario.label());
        if !self.settings.is_empty() {
            let kv: Vec<String> = self.settings.iter().map(|(k, v)| format!("{k}={v}")).collect();
            name.push_str(&format!("__{}", kv.join(",")));
        }
        PathBuf::from(name).join(format!("seed_{}", self.seed))
    }

    /// Relative cost, for progress and ordering: tank-episodes.
    pub fn cost(&self) -> f64 {
        self.episodes as f64 * self.scenario.agents as f64
    }
}

impl fmt::Display for RunSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.rel_dir().display())
    }
}

impl Experiment {
    pub const ALL: [Experiment; 3] = [Experiment::Comparison, Experiment::Ablations, Experiment::Scalability];

    pub fn name(self) -> &'static str {
        match self {
            Experiment::Comparison => "comparison",
            Experiment::Ablations => "ablations",
            Experiment::Scalability => "scalability",
        }
    }

    /// By name; the error is one line listing the known names.
    pub fn parse(s: &str) -> Result<Experiment, String> {
        Self::ALL.into_iter().find(|e| e.name() == s).ok_or_else(|| {
            let known: Vec<_> = Self::ALL.iter().map(|e| e.name()).collect();
            format!("unknown experiment `{s}` (known: {})", known.join(", "))
        })
    }

    /// Training episodes of every run (docs/model.md §9).
    pub fn default_episodes(self) -> u32 {
        match self {
            Experiment::Comparison | Experiment::Ablations => 30_000,
            Experiment::Scalability => 15_000,
        }
    }

    /// The algorithms compared (docs/model.md §9), in the paper's order.
    pub fn algorithms(self) -> &'static [&'static str] {
        match self {
            Experiment::Comparison => &["s2es-q", "s2es-h", "iql", "etl", "episode-sharing"],
            Experiment::Ablations => {
                &["iql", "es-exp-er", "es-aexp-er", "es-exp-sync", "es-aexp-sync-all", "s2es-q", "s2es-h", "etl"]
            }
            Experiment::Scalability => &["s2es-q", "etl"],
        }
    }

    /// The scenarios (docs/model.md §9).
    pub fn scenarios(self) -> Vec<Scenario> {
        let small = |agents, bombs| Scenario { size: 16, agents, bombs };
        match self {
            Experiment::Comparison => vec![small(3, 5), small(5, 10), small(10, 5), small(15, 3)],
            Experiment::Ablations => vec![small(5, 10)],
            Experiment::Scalability => (1..=6).map(|k| Scenario { size: 25, agents: 5 * k, bombs: 10 }).collect(),
        }
    }

    /// Every run of the grid with `seeds`, in the sweep's canonical order: sorted by (algorithm,
    /// scenario, seed). Shards partition this list.
    pub fn runs(self, seeds: &Seeds, episodes: u32) -> Vec<RunSpec> {
        let mut runs = Vec::new();
        for algo in self.algorithms() {
            for scenario in self.scenarios() {
                for &seed in seeds.list() {
                    let max_steps = default_max_steps(scenario.size);
                    runs.push(RunSpec {
                        algo: algo.to_string(),
                        scenario,
                        max_steps,
                        seed,
                        episodes,
                        settings: Vec::new(),
                    });
                }
            }
        }
        sort_canonical(&mut runs);
        runs
    }
}

/// The seeds of a sweep, ascending and distinct: `--runs K` (1..=K) or `--seeds 11-20,25`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(Vec<u64>);

impl Seeds {
    /// Most seeds one sweep may name: beyond it a typo (`1-1000000000`) would plan runs for hours.
    pub const MAX: usize = 100_000;
    /// Largest seed: `run.seed` is a TOML integer (i64).
    pub const MAX_SEED: u64 = i64::MAX as u64;

    /// Seeds 1..=k (`--runs k`).
    pub fn first(k: u32) -> Seeds {
        Seeds((1..=k as u64).collect())
    }

    /// `a-b` ranges and single seeds, comma-separated (`11-20`, `1,3,5`, `1-3,10`); every seed at
    /// least 1, none twice. The error is one line naming the flag and the fault.
    pub fn parse(s: &str) -> Result<Seeds, String> {
        let bad = |why: String| format!("--seeds `{s}`: {why}");
        let seed = |t: &str| -> Result<u64, String> {
            let t = t.trim();
            if t.is_empty() {
                return Err(bad("a range or seed is empty (e.g. 11-20 or 1,3,5)".into()));
            }
            match t.parse::<u64>() {
                Ok(0) => Err(bad("seeds start at 1 (run folders seed_1, seed_2, …)".into())),
                Ok(v) if v <= Self::MAX_SEED => Ok(v),
                Ok(_) => Err(bad(format!("{t} is larger than the largest seed {}", Self::MAX_SEED))),
                Err(_) if t.bytes().all(|b| b.is_ascii_digit()) => {
                    Err(bad(format!("{t} is larger than the largest seed {}", Self::MAX_SEED)))
                }
                Err(_) => Err(bad(format!("`{t}` is not a seed (a whole number ≥ 1)"))),
            }
        };
        let mut seeds = Vec::new();
        for part in s.split(',') {
            let (lo, hi) = match part.split_once('-') {
                Some((a, b)) => (seed(a)?, seed(b)?),
                None => {
                    let v = seed(part)?;
                    (v, v)
                }
            };
            if hi < lo {
                return Err(bad(format!("the range {lo}-{hi} is reversed (write {hi}-{lo})")));
            }
            if (hi - lo) as usize >= Self::MAX || seeds.len() + (hi - lo) as usize >= Self::MAX {
                return Err(bad(format!("more than {} seeds", Self::MAX)));
            }
            seeds.extend(lo..=hi);
        }
        seeds.sort_unstable();
        if let Some(w) = seeds.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(format!("seed {} is named twice", w[0])));
        }
        Ok(Seeds(seeds))
    }

    pub fn list(&self) -> &[u64] {
        &self.0
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// The order shards partition: by (algorithm, scenario, settings, seed).
pub fn sort_canonical(runs: &mut [RunSpec]) {
    runs.sort_by(|a, b| (&a.algo, a.scenario, &a.settings, a.seed).cmp(&(&b.algo, b.scenario, &b.settings, b.seed)));
}

/// `k/m`: the k-th (1-based) of m disjoint parts of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Parse `k/m` with `1 ≤ k ≤ m`.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || format!("--shard `{s}`: expected k/m with 1 <= k <= m, e.g. 2/8");
        let (k, m) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (k.trim().parse().map_err(|_| bad())?, m.trim().parse().map_err(|_| bad())?);
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The runs of this shard: every m-th run of the canonical list, starting at the k-th. Round
    /// robin keeps the shards' costs alike; it depends on the list alone, never on what is done.
    pub fn select(self, runs: Vec<RunSpec>) -> Vec<RunSpec> {
        runs.into_iter().enumerate().filter(|(i, _)| i % self.count == self.index - 1).map(|(_, r)| r).collect()
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn grids_are_those_of_the_spec() {
        let c = Experiment::Comparison.runs(&Seeds::first(50), 30_000);
        assert_eq!(c.len(), 5 * 4 * 50);
        assert_eq!(Experiment::Ablations.runs(&Seeds::first(50), 1).len(), 8 * 50);
        let s = Experiment::Scalability.runs(&Seeds::first(2), 15_000);
        assert_eq!(s.len(), 2 * 6 * 2);
        assert!(s.iter().all(|r| r.scenario.size == 25 && r.max_steps == 50 && r.scenario.bombs == 10));
        let dirs: HashSet<_> = c.iter().map(RunSpec::rel_dir).collect();
        assert_eq!(dirs.len(), c.len(), "one folder per run");
        assert_eq!(c[0].rel_dir(), PathBuf::from("episode-sharing__16x16_a3_b5/seed_1"));
    }

    #[test]
    fn shards_partition_the_grid() {
        let all = Experiment::Comparison.runs(&Seeds::first(7), 10);
        for m in [1, 2, 3, 8, 1000] {
            let mut seen = Vec::new();
            for k in 1..=m {
                seen.extend(Shard { index: k, count: m }.select(all.clone()));
            }
            assert_eq!(seen.len(), all.len());
            let set: HashSet<_> = seen.iter().map(RunSpec::rel_dir).collect();
            assert_eq!(set.len(), all.len(), "m = {m}: a run in two shards");
        }
        assert_eq!(Shard::parse("2/8"), Ok(Shard { index: 2, count: 8 }));
        for bad in ["0/3", "4/3", "1/0", "x/2", "3", "1/2/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn seed_ranges_and_lists() {
        let seeds = |s: &str| Seeds::parse(s).map(|v| v.list().to_vec());
        assert_eq!(seeds("11-20"), Ok((11..=20).collect()));
        assert_eq!(seeds("5,1,3"), Ok(vec![1, 3, 5]));
        assert_eq!(seeds(" 1-3 , 10 "), Ok(vec![1, 2, 3, 10]));
        assert_eq!(seeds("7-7"), Ok(vec![7]));
        assert_eq!(Seeds::first(3), Seeds::parse("1-3").unwrap());
        assert_eq!(seeds("9223372036854775807"), Ok(vec![Seeds::MAX_SEED]));
        for (bad, why) in [
            ("", "empty"),
            ("1,,2", "empty"),
            ("3-", "empty"),
            ("20-11", "the range 20-11 is reversed"),
            ("0", "seeds start at 1"),
            ("0-5", "seeds start at 1"),
            ("9223372036854775808", "larger than the largest seed"),
            ("99999999999999999999999", "larger than the largest seed"),
            ("1-1000000000", "more than 100000 seeds"),
            ("1-3,2", "seed 2 is named twice"),
            ("a-b", "`a` is not a seed"),
            ("-3", "empty"),
            ("1.5", "is not a seed"),
        ] {
            let e = Seeds::parse(bad).unwrap_err();
            assert!(e.starts_with(&format!("--seeds `{bad}`: ")) && e.contains(why), "{bad}: {e}");
            assert!(!e.contains('\n'));
        }
        // Runs of a range are those of the full grid with those seeds, each in its seed_<k> folder.
        let part = Experiment::Ablations.runs(&Seeds::parse("3-4").unwrap(), 10);
        let all = Experiment::Ablations.runs(&Seeds::first(4), 10);
        assert_eq!(part, all.iter().filter(|r| r.seed >= 3).cloned().collect::<Vec<_>>());
        assert!(part.iter().all(|r| r.rel_dir().ends_with(format!("seed_{}", r.seed))));
    }
}
