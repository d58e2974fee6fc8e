//! What `s2es watch SWEEPDIR` knows of a folder of runs (a sweep, an experiment, merged shards):
//! every run folder under it as `s2es report` finds them, the ones running followed row by row, the
//! complete ones read once and aggregated into the mean success curve per method and scenario.

use s2es_analysis::runs::{self, Metric, RunRead, RunRecord, Scenario};
use s2es_common::files;
use s2es_common::records::{RunStatus, Summary};
use s2es_common::tail::EpisodeTail;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A run not complete: running or failed, with what is known of it.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenRun {
    /// Relative to the sweep folder.
    pub name: String,
    /// `None`: running; else why it is not complete (failed with its cause, damaged, unreadable).
    pub failed: Option<String>,
    pub done: u32,
    pub planned: u32,
    /// Episodes per second on the run's own clock (0 before its first row).
    pub rate: f64,
}

/// One method's mean success curve on one scenario: `(block's first episode, mean)`.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodCurve {
    pub method: String,
    pub runs: usize,
    pub points: Vec<(f64, f64)>,
}

/// Everything the sweep view draws.
#[derive(Debug, Clone, Default)]
pub struct SweepModel {
    pub dir: String,
    pub complete: usize,
    pub open: Vec<OpenRun>,
    pub block: u32,
    pub curves: Vec<(Scenario, Vec<MethodCurve>)>,
}

impl SweepModel {
    pub fn running(&self) -> impl Iterator<Item = &OpenRun> {
        self.open.iter().filter(|r| r.failed.is_none())
    }
    pub fn failed(&self) -> impl Iterator<Item = &OpenRun> {
        self.open.iter().filter(|r| r.failed.is_some())
    }
    /// Seconds until the runs under way end, each at its own rate (runs not started yet are not in
    /// the folder, so they cannot be counted); `None` while a running run has no rate yet.
    pub fn eta_s(&self) -> Option<f64> {
        self.running()
            .map(|r| if r.rate > 0.0 { Some(r.planned.saturating_sub(r.done) as f64 / r.rate) } else { None })
            .try_fold(0.0f64, |m, e| e.map(|e| m.max(e)))
    }
}

/// A running run followed: its tail and what it gave so far.
struct Live {
    tail: EpisodeTail,
    done: u32,
    elapsed_ms: f64,
}

/// Follows a folder of runs.
pub struct SweepWatch {
    root: PathBuf,
    complete: BTreeMap<PathBuf, RunRecord>,
    /// Complete by their summary, but left out (damaged records): final, read once.
    left_out: BTreeMap<PathBuf, String>,
    live: BTreeMap<PathBuf, Live>,
    pub model: SweepModel,
}

/// Whether `dir` holds run folders below it.
pub fn has_runs(dir: &Path) -> bool {
    !runs::run_dirs(dir).is_empty()
}

impl SweepWatch {
    pub fn open(root: &Path) -> SweepWatch {
        let model = SweepModel { dir: root.display().to_string(), ..Default::default() };
        SweepWatch {
            root: root.to_path_buf(),
            complete: BTreeMap::new(),
            left_out: BTreeMap::new(),
            live: BTreeMap::new(),
            model,
        }
    }

    pub fn refresh(&mut self) {
        let mut open = Vec::new();
        let mut planned = BTreeSet::new();
        let mut new_complete = false;
        for dir in runs::run_dirs(&self.root) {
            if self.complete.contains_key(&dir) {
                continue;
            }
            let name = dir.strip_prefix(&self.root).unwrap_or(&dir).display().to_string();
            if let Some(why) = self.left_out.get(&dir) {
                open.push(OpenRun { name, failed: Some(why.clone()), done: 0, planned: 0, rate: 0.0 });
                continue;
            }
            let s = match Summary::load(&dir) {
                Ok(s) => s,
                Err(why) => {
                    open.push(OpenRun { name, failed: Some(why), done: 0, planned: 0, rate: 0.0 });
                    continue;
                }
            };
            planned.insert(s.episodes_planned);
            match s.status {
                RunStatus::Complete => match runs::read_run(&dir) {
                    Ok(RunRead::Complete(run)) => {
                        self.live.remove(&dir);
                        self.complete.insert(dir, run);
                        new_complete = true;
                    }
                    Ok(RunRead::LeftOut(left)) => {
                        open.push(OpenRun { name, failed: Some(left.why.clone()), done: 0, planned: 0, rate: 0.0 });
                        self.left_out.insert(dir, left.why);
                    }
                    Err(e) => open.push(OpenRun { name, failed: Some(e.to_string()), done: 0, planned: 0, rate: 0.0 }),
                },
                RunStatus::Failed => {
                    let why = s.error.clone().unwrap_or_else(|| "failed".into());
                    open.push(OpenRun {
                        name,
                        failed: Some(why),
                        done: s.episodes_done,
                        planned: s.episodes_planned,
                        rate: 0.0,
                    });
                }
                RunStatus::Running => open.push(self.follow(&dir, name, s.episodes_planned)),
            }
        }
        planned.extend(self.complete.values().map(|r| r.summary.episodes_planned));
        self.model.complete = self.complete.len();
        self.model.open = open;
        let block = crate::run::block_for(planned.last().copied().unwrap_or(1));
        if new_complete || block != self.model.block {
            self.model.block = block;
            self.model.curves = curves(&self.complete.values().cloned().collect::<Vec<_>>(), block);
        }
    }

    /// A running run: the rows appended since the last look.
    fn follow(&mut self, dir: &Path, name: String, planned: u32) -> OpenRun {
        let live = self.live.entry(dir.to_path_buf()).or_insert_with(|| Live {
            tail: EpisodeTail::new(dir.join(files::EPISODES)),
            done: 0,
            elapsed_ms: 0.0,
        });
        let (done, elapsed) = (&mut live.done, &mut live.elapsed_ms);
        live.tail.read(&mut |r| {
            *done += 1;
            *elapsed = r.elapsed_ms;
        });
        let rate = if live.elapsed_ms > 0.0 { live.done as f64 / (live.elapsed_ms / 1e3) } else { 0.0 };
        OpenRun { name, failed: None, done: live.done, planned, rate }
    }
}

/// The mean success curve of every method on every scenario, over the complete runs, as `s2es report`
/// groups and averages them.
fn curves(runs: &[RunRecord], block: u32) -> Vec<(Scenario, Vec<MethodCurve>)> {
    let mut out: BTreeMap<Scenario, Vec<MethodCurve>> = BTreeMap::new();
    for (key, members) in runs::group(runs) {
        let points = runs::curve(&members, block, Metric::SuccessRate)
            .iter()
            .map(|p| (p.episode_from as f64, p.stat.mean))
            .collect();
        out.entry(key.scenario).or_default().push(MethodCurve { method: key.algo, runs: members.len(), points });
    }
    out.into_iter().collect()
}
