//! The records model of the analysis: the complete run folders under a folder read back (summary,
//! episode rows, settings), grouped by method and scenario, and their per-block means and curves.
//! Everything that reads runs (the report, the claims, the frontier, the robust statistics, the watch)
//! imports it; it imports none of them.

use crate::plot::PlotError;
use crate::stats::{Stat, power_fit, stat};
use s2es_common::config::TransportKind;
use s2es_common::files;
pub use s2es_common::records::Scenario;
use s2es_common::records::{EpisodeRow, RunStatus, Summary};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("no complete run under {dir} ({incomplete} incomplete or failed run folders found)")]
    NoRuns { dir: String, incomplete: usize },
    #[error("cannot read {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
    #[error("{0}")]
    Plot(#[from] PlotError),
}

/// One complete run: its summary, episode rows and settings.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub dir: PathBuf,
    pub summary: Summary,
    pub episodes: Vec<EpisodeRow>,
    /// What its `config.toml` sets apart from the defaults (`grid::settings_of`); empty without one.
    pub settings: Vec<(String, String)>,
}

/// Algorithm with its settings, and scenario: what the runs of a group share.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GroupKey {
    pub scenario: Scenario,
    /// The algorithm, followed by its settings if any (`grid::method_label`): `s2es-q a=0.005`.
    pub algo: String,
}

/// What a curve shows per episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    SuccessRate,
    Communications,
    Packets,
    Steps,
}

impl Metric {
    pub const ALL: [Metric; 4] = [Metric::SuccessRate, Metric::Communications, Metric::Packets, Metric::Steps];
    pub fn name(self) -> &'static str {
        match self {
            Metric::SuccessRate => "success_rate",
            Metric::Communications => "communications",
            Metric::Packets => "packets",
            Metric::Steps => "steps",
        }
    }
    fn of(self, r: &EpisodeRow) -> f64 {
        match self {
            Metric::SuccessRate => r.success_rate,
            Metric::Communications => r.communications as f64,
            Metric::Packets => r.packets as f64,
            Metric::Steps => r.steps as f64,
        }
    }
}

/// A run's mean of `metric` per block of `block` episodes: `(block index, mean)`, for every block
/// holding at least one of its episodes.
pub fn block_means(rows: &[EpisodeRow], block: u32, metric: Metric) -> Vec<(u32, f64)> {
    let mut sums: BTreeMap<u32, (f64, u32)> = BTreeMap::new();
    for r in rows {
        let e = sums.entry(r.episode / block).or_insert((0.0, 0));
        e.0 += metric.of(r);
        e.1 += 1;
    }
    sums.into_iter().map(|(b, (s, n))| (b, s / n as f64)).collect()
}

/// One row of `curves.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    pub block: u32,
    pub episode_from: u32,
    pub episode_to: u32,
    pub stat: Stat,
}

/// Curves of one metric for one group: per block, the statistics over the group's runs.
pub fn curve(runs: &[&RunRecord], block: u32, metric: Metric) -> Vec<CurvePoint> {
    let mut per_block: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    let mut last_episode: BTreeMap<u32, u32> = BTreeMap::new();
    for r in runs {
        for (b, v) in block_means(&r.episodes, block, metric) {
            per_block.entry(b).or_default().push(v);
        }
        for e in &r.episodes {
            let l = last_episode.entry(e.episode / block).or_insert(e.episode);
            *l = (*l).max(e.episode);
        }
    }
    per_block
        .into_iter()
        .map(|(b, v)| CurvePoint { block: b, episode_from: b * block, episode_to: last_episode[&b], stat: stat(&v) })
        .collect()
}

/// Every complete run folder under `root` (a folder with `summary.json` saying complete), sorted by
/// path; and the folders that hold an incomplete or failed run, with their status.
pub fn find_runs(root: &Path) -> Result<(Vec<RunRecord>, Vec<(PathBuf, String)>), ReportError> {
    let mut runs = Vec::new();
    let mut other = Vec::new();
    for dir in run_dirs(root) {
        match read_run(&dir)? {
            RunRead::Complete(run) => runs.push(run),
            RunRead::LeftOut(left) => {
                if left.loud {
                    eprintln!("warning: {}: {}; left out", dir.display(), left.why);
                }
                other.push((dir, left.why));
            }
        }
    }
    Ok((runs, other))
}

/// Why a run folder is not taken as a complete run.
#[derive(Debug, Clone, PartialEq)]
pub struct LeftOut {
    pub why: String,
    /// A folder that says complete but cannot be trusted (damaged records, unreadable config): worth a
    /// warning, unlike a run that is still running or failed.
    pub loud: bool,
}

pub use s2es_common::records::run_dirs;

/// What a run folder holds, read.
#[derive(Debug, Clone)]
pub enum RunRead {
    Complete(RunRecord),
    LeftOut(LeftOut),
}

/// One run folder as a complete run, or why it is not one; an `episodes.csv` that cannot be read is
/// an error.
pub fn read_run(dir: &Path) -> Result<RunRead, ReportError> {
    let quiet = |why: String| Ok(RunRead::LeftOut(LeftOut { why, loud: false }));
    let loud = |why: String| Ok(RunRead::LeftOut(LeftOut { why, loud: true }));
    let summary = match Summary::load(dir) {
        Ok(s) => s,
        Err(why) => return loud(why),
    };
    if summary.status != RunStatus::Complete {
        let status = format!("{:?}", summary.status).to_lowercase();
        // How far a failed run got, from its record (a summary older than records has only its line).
        let why = match summary.failure.as_ref().and_then(|f| f.episode) {
            Some(episode) => format!("{status} in episode {episode}"),
            None => status,
        };
        return quiet(summary.error.map_or(why.clone(), |e| format!("{why}: {e}")));
    }
    // A damaged or planted record file names itself and leaves its run out, not the whole report.
    let path = s2es_common::csvfile::resolve(&dir.join(files::EPISODES));
    let bytes = match s2es_common::csvfile::read(&path) {
        Ok(b) => b,
        Err(e) => return loud(format!("{}: {e}", path.display())),
    };
    let episodes = EpisodeRow::read_all(&bytes);
    // A summary that says complete over records that are not (cut, damaged) is left out, loudly.
    if episodes.len() != summary.episodes_done as usize || summary.episodes_done != summary.episodes_planned {
        return loud(format!(
            "damaged: {} holds {} episode rows, summary.json says {} of {} done",
            files::EPISODES,
            episodes.len(),
            summary.episodes_done,
            summary.episodes_planned
        ));
    }
    // A run's settings are in its config.toml; one that cannot be read is left out, loudly.
    let settings = if dir.join(files::CONFIG).exists() {
        match s2es_common::config::build::from_run_dir(dir) {
            Ok(cfg) => s2es_study::grid::settings_of(&cfg),
            Err(e) => return loud(e.to_string()),
        }
    } else {
        Vec::new()
    };
    Ok(RunRead::Complete(RunRecord { dir: dir.to_path_buf(), summary, episodes, settings }))
}

/// The runs grouped by algorithm with its settings, and scenario. A run of the same seed as one already in its group but
/// on the other transport holds the very same records (the project's equivalence property), so it
/// counts once: its seed is not a second sample (the run on processes is the one kept, see
/// [`timed`]). The transports' times are compared apart ([`transport_growth`]).
pub fn group(runs: &[RunRecord]) -> BTreeMap<GroupKey, Vec<&RunRecord>> {
    let mut g: BTreeMap<GroupKey, Vec<&RunRecord>> = BTreeMap::new();
    for r in runs {
        let s = &r.summary;
        let key = GroupKey { scenario: s.scenario(), algo: s2es_study::grid::method_label(&s.algo, &r.settings) };
        let members = g.entry(key).or_default();
        match members.iter_mut().find(|m| m.summary.seed == s.seed && m.summary.transport != s.transport) {
            // The run on processes stands for its seed: its times are those of the paper's setting.
            Some(m) if s.transport == ICEORYX2 => *m = r,
            Some(_) => {}
            None => members.push(r),
        }
    }
    g
}

/// The transport of the paper's setting, one process per tank (summaries read `processes` as it).
pub const ICEORYX2: &str = TransportKind::Iceoryx.name();

/// The runs of a group whose times stand for it: those on processes if it has any, else all. (Its
/// records are the same on every transport; its times are not, and are not mixed.)
pub fn timed<'a>(rs: &[&'a RunRecord]) -> Vec<&'a RunRecord> {
    let on_processes = rs.iter().any(|r| r.summary.transport == ICEORYX2);
    rs.iter().copied().filter(|r| !on_processes || r.summary.transport == ICEORYX2).collect()
}

/// Time per episode on the world's clock (`stepping_s`: episodes only), in ms.
fn ms_per_episode(s: &Summary) -> f64 {
    s.stepping_s * 1e3 / s.episodes_done.max(1) as f64
}

/// Per transport, the growth exponent of the mean time per episode against the tank count over the
/// runs of one algorithm in one (grid, mines) family, and the mean at the largest n: what the
/// processes add to a method's cost, beside the same work in one process. Where several transports
/// ran, only the (tank count, seed) pairs that ran on all of them count.
pub fn transport_growth(runs: &[RunRecord], algo: &str, size: u32, bombs: u32) -> BTreeMap<String, (Option<f64>, f64)> {
    let family: Vec<&Summary> =
        runs.iter().map(|r| &r.summary).filter(|s| s.algo == algo && s.size == size && s.bombs == bombs).collect();
    let transports: BTreeSet<&str> = family.iter().map(|s| s.transport.as_str()).collect();
    // Only the (n, seed) pairs that ran on every transport: the transports compared on the same seeds.
    let everywhere = |s: &Summary| {
        transports.iter().all(|t| family.iter().any(|o| o.transport == *t && o.agents == s.agents && o.seed == s.seed))
    };
    let mut by: BTreeMap<String, BTreeMap<u32, Vec<f64>>> = BTreeMap::new();
    for s in family.iter().filter(|s| everywhere(s)) {
        by.entry(s.transport.clone()).or_default().entry(s.agents).or_default().push(ms_per_episode(s));
    }
    by.into_iter()
        .map(|(t, per_n)| {
            let pts: Vec<(f64, f64)> = per_n.iter().map(|(&n, v)| (n as f64, stat(v).mean)).collect();
            let last = pts.last().map_or(f64::NAN, |p| p.1);
            (t, (power_fit(&pts).map(|(_, b)| b).filter(|_| pts.len() >= 3), last))
        })
        .collect()
}

/// The paper's algorithm order first (a method by its algorithm, then its settings), then any other
/// by name.

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_average_their_episodes() {
        let rows: Vec<EpisodeRow> = (0..250)
            .map(|e| EpisodeRow { episode: e, success_rate: if e < 100 { 0.0 } else { 1.0 }, ..Default::default() })
            .collect();
        assert_eq!(block_means(&rows, 100, Metric::SuccessRate), vec![(0, 0.0), (1, 1.0), (2, 1.0)]);
    }
}
