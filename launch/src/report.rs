//! `s2es report DIR`: every complete run folder under DIR, aggregated over seeds per algorithm and
//! scenario into `report/curves.csv`, the figures of docs/model.md §9 (PNG and SVG), markdown tables,
//! the paper's claims decided over seeds (`claims.csv`, see `claims.rs`), and a `report.md` that
//! links them all.
//!
//! Statistics, over the runs (seeds) of one algorithm and scenario: `mean`; `std` the *sample*
//! standard deviation (n − 1 in the denominator; NaN for one run); the 95 % confidence interval of
//! the mean `mean ± t(0.975, n − 1) · std / √n` with Student's t (NaN for one run). A run's value for
//! a block is the mean over that block's episodes (blocks of 100 by default).

use crate::exit::{failed, usage};
use crate::plot::{
    BoxGroup, BoxPanel, CurveFigure, Panel, PlotError, PowerPanel, ScalingFigure, Series, algo_color, save_both,
};
use crate::stats::{Stat, power_fit, stat};
use plotters::prelude::SeriesLabelPosition;
use s2es_common::files;
use s2es_common::records::{EpisodeRow, RunStatus, Summary};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// `s2es report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// A folder holding run folders at any depth (a sweep folder, several merged shards, or a single run).
    dir: PathBuf,
    /// Where to write the report (default: DIR/report).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Episodes per block of the curves.
    #[arg(long, default_value_t = 100)]
    block: u32,
    /// Markdown put at the top of report.md, e.g. how the runs were made and how long they took.
    #[arg(long)]
    preamble: Option<PathBuf>,
    /// Replicates of the stratified bootstrap of the robust statistics (IQM, P(X > Y), profiles).
    #[arg(long, default_value_t = 2000)]
    bootstrap_reps: usize,
    /// Seed of that bootstrap: the same report every time.
    #[arg(long, default_value_t = 0)]
    bootstrap_seed: u64,
}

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
    pub scenario: ScenarioKey,
    /// The algorithm, followed by its settings if any (`grid::method_label`): `s2es-q a=0.005`.
    pub algo: String,
}

/// Grid side, tanks, mines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ScenarioKey {
    pub size: u32,
    pub agents: u32,
    pub bombs: u32,
}

impl ScenarioKey {
    pub fn title(&self) -> String {
        format!("{0}x{0}, {1} tanks, {2} mines", self.size, self.agents, self.bombs)
    }
    pub fn label(&self) -> String {
        format!("{0}x{0}_a{1}_b{2}", self.size, self.agents, self.bombs)
    }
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
            Ok(run) => runs.push(run),
            Err(left) => {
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

/// Every folder under `root` (at any depth, `root` included) that holds a `summary.json`, sorted.
pub fn run_dirs(root: &Path) -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    walk(root, &mut dirs);
    dirs.sort();
    dirs
}

/// One run folder as a complete run, or why it is not one; an `episodes.csv` that cannot be read is
/// an error.
pub fn read_run(dir: &Path) -> Result<Result<RunRecord, LeftOut>, ReportError> {
    let quiet = |why: String| Ok(Err(LeftOut { why, loud: false }));
    let loud = |why: String| Ok(Err(LeftOut { why, loud: true }));
    let Some(summary) = Summary::read(dir) else { return quiet("unreadable summary.json".to_string()) };
    if summary.status != RunStatus::Complete {
        let why = format!("{:?}", summary.status).to_lowercase();
        return quiet(summary.error.map_or(why.clone(), |e| format!("{why}: {e}")));
    }
    let path = dir.join(files::EPISODES);
    let bytes = std::fs::read(&path)
        .map_err(|e| ReportError::Read { path: path.display().to_string(), reason: e.to_string() })?;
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
            Ok(cfg) => crate::grid::settings_of(&cfg),
            Err(e) => return loud(e.to_string()),
        }
    } else {
        Vec::new()
    };
    Ok(Ok(RunRecord { dir: dir.to_path_buf(), summary, episodes, settings }))
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    if dir.join(files::SUMMARY).is_file() {
        out.push(dir.to_path_buf());
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            walk(&e.path(), out);
        }
    }
}

/// The runs grouped by algorithm with its settings, and scenario. A run of the same seed as one already in its group but
/// on the other transport holds the very same records (the project's equivalence property), so it
/// counts once: its seed is not a second sample. The transports' times are compared apart
/// ([`transport_growth`]).
pub fn group(runs: &[RunRecord]) -> BTreeMap<GroupKey, Vec<&RunRecord>> {
    let mut g: BTreeMap<GroupKey, Vec<&RunRecord>> = BTreeMap::new();
    for r in runs {
        let s = &r.summary;
        let key = GroupKey {
            scenario: ScenarioKey { size: s.size, agents: s.agents, bombs: s.bombs },
            algo: crate::grid::method_label(&s.algo, &r.settings),
        };
        let members = g.entry(key).or_default();
        if !members.iter().any(|m| m.summary.seed == s.seed && m.summary.transport != s.transport) {
            members.push(r);
        }
    }
    g
}

/// Time per episode on the world's clock (`stepping_s`: episodes only), in ms.
fn ms_per_episode(s: &Summary) -> f64 {
    s.stepping_s * 1e3 / s.episodes_done.max(1) as f64
}

/// Per transport, the growth exponent of the mean time per episode against the tank count over the
/// runs of one algorithm in one (grid, mines) family, and the mean at the largest n: what the
/// processes add to a method's cost, beside the same work in one process.
pub fn transport_growth(runs: &[RunRecord], algo: &str, size: u32, bombs: u32) -> BTreeMap<String, (Option<f64>, f64)> {
    let mut by: BTreeMap<String, BTreeMap<u32, Vec<f64>>> = BTreeMap::new();
    for r in runs.iter().map(|r| &r.summary).filter(|s| s.algo == algo && s.size == size && s.bombs == bombs) {
        by.entry(r.transport.clone()).or_default().entry(r.agents).or_default().push(ms_per_episode(r));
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
fn algo_rank(a: &str) -> (usize, String) {
    let order = crate::plot::ALGORITHM_ORDER;
    let base = a.split(' ').next().unwrap_or(a);
    (order.iter().position(|o| *o == base).unwrap_or(order.len()), a.to_string())
}

/// The ablation groups drawn as figures of their own (the paper's Figs. 7–9; which algorithms each
/// figure holds is our reading of them): file stem, title, algorithms.
pub const ABLATION_GROUPS: [(&str, &str, &[&str]); 3] = [
    (
        "ablation_fig7_replay_vs_synchronized",
        "Fig. 7: experience replay vs synchronized learning",
        &["es-exp-er", "es-exp-sync", "es-aexp-er", "es-aexp-sync-all"],
    ),
    (
        "ablation_fig8_regular_vs_augmented",
        "Fig. 8: regular vs augmented experience",
        &["iql", "es-exp-sync", "es-aexp-sync-all"],
    ),
    (
        "ablation_fig9_when_to_share",
        "Fig. 9: when to share (triggers)",
        &["iql", "es-aexp-sync-all", "s2es-q", "s2es-h", "etl"],
    ),
];

/// What `write_report` produced.
#[derive(Debug, Default)]
pub struct ReportFiles {
    pub dir: PathBuf,
    /// Figure stems written (each as .png and .svg).
    pub figures: Vec<PathBuf>,
    pub runs: usize,
    pub groups: usize,
    pub incomplete: usize,
}

/// Columns of `curves.csv`.
pub const CURVES_HEADER: [&str; 13] = [
    "algorithm",
    "size",
    "agents",
    "bombs",
    "metric",
    "block",
    "episode_from",
    "episode_to",
    "runs",
    "mean",
    "std",
    "ci95_low",
    "ci95_high",
];

type Curves = BTreeMap<GroupKey, BTreeMap<&'static str, Vec<CurvePoint>>>;

fn fmt_f(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { "nan".to_string() }
}

/// Aggregate the runs under `root` and write everything into `out`.
pub fn write_report(
    root: &Path,
    out: &Path,
    block: u32,
    preamble: &str,
    bootstrap: crate::robust::Bootstrap,
) -> Result<ReportFiles, ReportError> {
    let (runs, incomplete) = find_runs(root)?;
    let runs: Vec<RunRecord> = runs.into_iter().filter(|r| !r.dir.starts_with(out)).collect();
    if runs.is_empty() {
        return Err(ReportError::NoRuns { dir: root.display().to_string(), incomplete: incomplete.len() });
    }
    let wr = |path: &Path, text: &str| {
        std::fs::write(path, text).map_err(|source| ReportError::Write { path: path.display().to_string(), source })
    };
    std::fs::create_dir_all(out).map_err(|source| ReportError::Write { path: out.display().to_string(), source })?;
    let groups = group(&runs);
    let mut curves: Curves = BTreeMap::new();
    let csv_path = out.join("curves.csv");
    let csv_err = |e: csv::Error| ReportError::Write { path: csv_path.display().to_string(), source: e.into() };
    let mut csv = csv::Writer::from_path(&csv_path).map_err(csv_err)?;
    csv.write_record(CURVES_HEADER).map_err(csv_err)?;
    for (key, rs) in &groups {
        for m in Metric::ALL {
            let c = curve(rs, block, m);
            for p in &c {
                let s = &p.stat;
                let ints = [key.scenario.size, key.scenario.agents, key.scenario.bombs];
                let mut rec: Vec<String> = vec![key.algo.clone()];
                rec.extend(ints.iter().map(u32::to_string));
                rec.push(m.name().to_string());
                rec.extend([p.block, p.episode_from, p.episode_to].iter().map(u32::to_string));
                rec.push(s.n.to_string());
                rec.extend([s.mean, s.std, s.mean - s.ci95, s.mean + s.ci95].map(fmt_f));
                csv.write_record(&rec).map_err(csv_err)?;
            }
            curves.entry(key.clone()).or_default().insert(m.name(), c);
        }
    }
    csv.flush().map_err(|e| ReportError::Write { path: csv_path.display().to_string(), source: e })?;
    drop(csv);

    let scenarios: BTreeSet<ScenarioKey> = groups.keys().map(|k| k.scenario).collect();
    let mut figures: Vec<(PathBuf, String)> = Vec::new();
    let algos_of = |sc: &ScenarioKey, only: Option<&[&str]>| {
        let mut a: Vec<String> = groups
            .keys()
            .filter(|k| k.scenario == *sc && only.is_none_or(|o| o.contains(&k.algo.as_str())))
            .map(|k| k.algo.clone())
            .collect();
        a.sort_by_key(|a| algo_rank(a));
        a
    };
    let series = |sc: &ScenarioKey, algo: &str, metric: &str| {
        let c = &curves[&GroupKey { scenario: *sc, algo: algo.to_string() }][metric];
        let n = c.iter().map(|p| p.stat.n).max().unwrap_or(0);
        Series {
            label: format!("{algo} (n={n})"),
            color: algo_color(algo),
            x: c.iter().map(|p| p.episode_to as f64 + 1.0).collect(),
            y: c.iter().map(|p| p.stat.mean).collect(),
            band: Some(c.iter().map(|p| (p.stat.mean - p.stat.std, p.stat.mean + p.stat.std)).collect()),
        }
    };
    let panels = |metric: &str, only: Option<&[&str]>, min_algos: usize| -> Vec<Panel> {
        scenarios
            .iter()
            .filter_map(|sc| {
                let algos = algos_of(sc, only);
                let mut series: Vec<Series> = algos.iter().map(|a| series(sc, a, metric)).collect();
                // Settings of one algorithm would share its colour: with any, colours go by position.
                if algos.iter().any(|a| a.contains(' ')) {
                    series.iter_mut().enumerate().for_each(|(i, s)| s.color = crate::plot::palette(i));
                }
                (algos.len() >= min_algos).then(|| Panel { title: sc.title(), series })
            })
            .collect()
    };
    let per = format!("per {block} episodes");
    let success = CurveFigure {
        title: format!("Success rate {per} (mean ± std over runs)"),
        x_desc: "training episodes".into(),
        y_desc: "success rate".into(),
        y_range: Some((0.0, 1.0)),
        legend: SeriesLabelPosition::LowerRight,
        panels: panels("success_rate", None, 1),
    };
    save_both(&success, &out.join("success"))?;
    figures.push((out.join("success"), "Success rate per block, one panel per scenario".into()));
    for (stem, title, members) in ABLATION_GROUPS {
        let p = panels("success_rate", Some(members), 2);
        if p.is_empty() {
            continue;
        }
        let fig = CurveFigure {
            title: format!("{title}: success rate {per}"),
            x_desc: "training episodes".into(),
            y_desc: "success rate".into(),
            y_range: Some((0.0, 1.0)),
            legend: SeriesLabelPosition::LowerRight,
            panels: p,
        };
        save_both(&fig, &out.join(stem))?;
        figures.push((out.join(stem), title.to_string()));
    }
    let comms = CurveFigure {
        title: format!("Communications per episode, mean {per} (± std over runs)"),
        x_desc: "training episodes".into(),
        y_desc: "communications per episode".into(),
        y_range: None,
        legend: SeriesLabelPosition::UpperRight,
        panels: panels("communications", None, 1),
    };
    save_both(&comms, &out.join("communications"))?;
    figures
        .push((out.join("communications"), "Knowledge-transfer communications per episode (Figs. 6, 10 style)".into()));

    // The communication–success frontier of every scenario with two methods or more.
    let mut frontier_md = String::new();
    let mut frontier_csv = String::from(
        "method,setting,size,agents,bombs,runs,packets_mean,packets_ci95,early_mean,early_ci95,converged_mean,converged_ci95,drop_mean,drop_ci95\n",
    );
    for sc in scenarios.iter().filter(|sc| groups.keys().filter(|k| k.scenario == **sc).count() >= 2) {
        let points = crate::frontier::points(&groups, *sc);
        let fig = crate::frontier::FrontierFigure {
            title: format!("Communication vs success on {} (95 % CI over seeds)", sc.title()),
            points: points.clone(),
        };
        let stem = out.join(format!("frontier_{}", sc.label()));
        save_both(&fig, &stem)?;
        figures.push((stem, format!("Communication–success frontier on {}", sc.title())));
        frontier_md.push_str(&crate::frontier::table(sc, &points));
        frontier_md.push('\n');
        for p in &points {
            let nums =
                [p.packets, p.early, p.converged, p.drop].map(|s| format!("{},{}", fmt_f(s.mean), fmt_f(s.ci95)));
            let _ = writeln!(
                frontier_csv,
                "{},{},{},{},{},{},{}",
                p.method,
                p.setting,
                sc.size,
                sc.agents,
                sc.bombs,
                p.runs,
                nums.join(",")
            );
        }
    }
    if !frontier_md.is_empty() {
        wr(&out.join("frontier.csv"), &frontier_csv)?;
        wr(&out.join("frontier.md"), &frontier_md)?;
    }

    // Scalability: a (grid, mines) family with at least three tank counts.
    let mut families: BTreeMap<(u32, u32), BTreeSet<u32>> = BTreeMap::new();
    for sc in &scenarios {
        families.entry((sc.size, sc.bombs)).or_default().insert(sc.agents);
    }
    let mut scaling_notes = String::new();
    let mut transport_notes = String::new();
    for ((size, bombs), ns) in families.iter().filter(|(_, ns)| ns.len() >= 3) {
        let fam: Vec<&GroupKey> =
            groups.keys().filter(|k| k.scenario.size == *size && k.scenario.bombs == *bombs).collect();
        let mut algos: Vec<String> = fam.iter().map(|k| k.algo.clone()).collect::<BTreeSet<_>>().into_iter().collect();
        algos.sort_by_key(|a| algo_rank(a));
        let mut boxes = Vec::new();
        let mut time = Vec::new();
        let mut com = Vec::new();
        for algo in &algos {
            let mut groups_n = Vec::new();
            let mut t_pts = Vec::new();
            let mut c_pts = Vec::new();
            for &n in ns {
                let key =
                    GroupKey { scenario: ScenarioKey { size: *size, agents: n, bombs: *bombs }, algo: algo.clone() };
                let Some(rs) = groups.get(&key) else { continue };
                groups_n.push(BoxGroup {
                    x: n as f64,
                    values: rs.iter().map(|r| r.summary.success_rate_last_1000).collect(),
                });
                let t = stat(&rs.iter().map(|r| r.summary.wall_s).collect::<Vec<_>>());
                t_pts.push((n as f64, t.mean, t.std));
                let c = stat(&rs.iter().map(|r| r.summary.communications_per_episode).collect::<Vec<_>>());
                c_pts.push((n as f64, c.mean, c.std));
            }
            let fit = |pts: &[(f64, f64, f64)]| power_fit(&pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
            let (tf, cf) = (fit(&t_pts), fit(&c_pts));
            let exp = |f: Option<(f64, f64)>| f.map_or("no fit".to_string(), |(_, b)| format!("∝ n^{b:.2}"));
            let _ = writeln!(
                scaling_notes,
                "| {algo} | {size}x{size}, {bombs} mines | {} | {} | {} |",
                ns.iter().map(u32::to_string).collect::<Vec<_>>().join(", "),
                exp(tf),
                exp(cf)
            );
            let growth = transport_growth(&runs, algo, *size, *bombs);
            let cell = |t: &str| {
                growth.get(t).map_or("-".to_string(), |(b, last)| {
                    format!(
                        "{} ({last:.2} ms at n = {})",
                        b.map_or("no fit".into(), |b| format!("∝ n^{b:.2}")),
                        ns.last().unwrap_or(&0)
                    )
                })
            };
            let ratio = match (growth.get("processes"), growth.get("inproc")) {
                (Some((_, p)), Some((_, i))) => format!("{:.1}", p / i),
                _ => "-".into(),
            };
            let _ = writeln!(
                transport_notes,
                "| {algo} | {size}x{size}, {bombs} mines | {} | {} | {ratio} |",
                cell("processes"),
                cell("inproc")
            );
            boxes.push((algo.clone(), algo_color(algo), groups_n));
            time.push((format!("{algo} ({})", exp(tf)), algo_color(algo), t_pts, tf));
            com.push((format!("{algo} ({})", exp(cf)), algo_color(algo), c_pts, cf));
        }
        let fig = ScalingFigure {
            title: format!("Scalability on {size}x{size} with {bombs} mines"),
            success: BoxPanel {
                title: "success rate, last 1000 episodes".into(),
                x_desc: "tanks n".into(),
                y_desc: "success rate".into(),
                y_range: (0.0, 1.0),
                algos: boxes,
            },
            others: vec![
                PowerPanel {
                    title: "wall time per run (log-log)".into(),
                    x_desc: "tanks n".into(),
                    y_desc: "seconds".into(),
                    algos: time,
                },
                PowerPanel {
                    title: "communications per episode (log-log)".into(),
                    x_desc: "tanks n".into(),
                    y_desc: "communications per episode".into(),
                    algos: com,
                },
            ],
        };
        let stem = out.join(format!("scalability_{size}x{size}_b{bombs}"));
        save_both(&fig, &stem)?;
        figures.push((
            stem,
            format!("Scalability on {size}x{size} with {bombs} mines: success, time and communications vs n"),
        ));
    }

    // Tables: algorithms as rows, scenarios as columns.
    let mut table_algos: Vec<String> =
        groups.keys().map(|k| k.algo.clone()).collect::<BTreeSet<_>>().into_iter().collect();
    table_algos.sort_by_key(|a| algo_rank(a));
    let table = |title: &str, note: &str, value: &dyn Fn(&RunRecord) -> f64, digits: usize| {
        let mut t = format!("### {title}\n\n{note}\n\n| algorithm |");
        for sc in &scenarios {
            let _ = write!(t, " {} |", sc.title());
        }
        t.push_str("\n|---|");
        t.push_str(&"---:|".repeat(scenarios.len()));
        t.push('\n');
        for algo in &table_algos {
            let _ = write!(t, "| {algo} |");
            for sc in &scenarios {
                match groups.get(&GroupKey { scenario: *sc, algo: algo.clone() }) {
                    Some(rs) => {
                        let s = stat(&rs.iter().map(|r| value(r)).collect::<Vec<_>>());
                        let std = if s.std.is_finite() { format!(" ± {:.digits$}", s.std) } else { String::new() };
                        let _ = write!(t, " {:.digits$}{std} (n={}) |", s.mean, s.n);
                    }
                    None => t.push_str(" – |"),
                }
            }
            t.push('\n');
        }
        t
    };
    let tables = [
        (
            "compute_time",
            table(
                "Total compute time per run (s)",
                "Wall-clock time of a whole run (`summary.json` `wall_s`), mean ± sample std over seeds. Runs of a sweep share the machine with the other jobs of the sweep, so these include that contention.",
                &|r| r.summary.wall_s,
                1,
            ),
        ),
        (
            "packets_per_episode",
            table(
                "Packets per episode",
                "Knowledge-transfer packets per episode over the whole run (`summary.json` `packets_per_episode`; docs/model.md §7), mean ± sample std over seeds.",
                &|r| r.summary.packets_per_episode,
                1,
            ),
        ),
        (
            "final_success",
            table(
                "Success rate, last 1000 episodes",
                "Mean success rate of a run's last 1000 training episodes (all of them in shorter runs), mean ± sample std over seeds.",
                &|r| r.summary.success_rate_last_1000,
                3,
            ),
        ),
    ];
    for (name, text) in &tables {
        wr(&out.join(format!("{name}.md")), text)?;
    }

    // rliable's robust statistics over every method.
    let robust = crate::robust::write(out, &groups, &table_algos, block, bootstrap, &wr)?;
    figures.extend(robust.figures);

    // Claims: every claim of the paper whose runs are present, decided over seeds.
    let outcomes = crate::claims::evaluate(&crate::paper_claims::all(), &crate::claims::Records { groups: &groups });
    let claims_csv = out.join("claims.csv");
    crate::claims_report::write_csv(&claims_csv, &outcomes)
        .map_err(|e| ReportError::Write { path: claims_csv.display().to_string(), source: e.into() })?;

    // report.md
    let rel = |p: &Path| p.strip_prefix(out).unwrap_or(p).display().to_string();
    let mut md = format!("{preamble}# Report of {}\n\n", root.display());
    let _ = writeln!(
        md,
        "{} complete runs in {} groups (algorithm × scenario); {} incomplete or failed run folders left out.\n",
        runs.len(),
        groups.len(),
        incomplete.len()
    );
    md.push_str(&format!(
        "Curves: [curves.csv](curves.csv), one row per algorithm, scenario, metric (success_rate, communications, packets, steps per episode) and block of {block} episodes. A run's value for a block is its mean over the block's episodes; over the runs (seeds) of a group: `mean`, `std` = sample standard deviation (n − 1), and the 95 % confidence interval of the mean `mean ± t(0.975, n − 1)·std/√n` (Student's t). Both are `nan` for a single run. Bands in the figures are ± one std.\n\n"
    ));
    md.push_str(&crate::claims_report::markdown(&outcomes));
    md.push_str("## Figures\n\n");
    for (stem, caption) in &figures {
        let png = rel(&stem.with_extension("png"));
        let svg = rel(&stem.with_extension("svg"));
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({png})\n\n[{png}]({png}) · [{svg}]({svg})\n");
    }
    if !scaling_notes.is_empty() {
        md.push_str("Growth exponents: least-squares fit of ln y = ln a + b ln n over the per-n means (points with y > 0).\n\n| algorithm | family | n | wall time | communications per episode |\n|---|---|---|---|---|\n");
        md.push_str(&scaling_notes);
        md.push('\n');
        md.push_str("Time per episode on the world's clock (`stepping_s`: episodes only, no start-up), per transport: the growth exponent over n and the mean at the largest n. The two transports write the same records, so a seed run on both counts once in every other figure and table; here they are set side by side to show what the processes add.\n\n| algorithm | family | processes | in-process | processes / in-process at the largest n |\n|---|---|---|---|---|\n");
        md.push_str(&transport_notes);
        md.push('\n');
    }
    if !frontier_md.is_empty() {
        md.push_str("## Frontier\n\nOne point per method (algorithm and setting) and scenario: [frontier.csv](frontier.csv), [frontier.md](frontier.md).\n\n");
        md.push_str(&frontier_md);
    }
    md.push_str(&robust.markdown);
    md.push('\n');
    md.push_str("## Tables\n\n");
    for (name, text) in &tables {
        let _ = writeln!(md, "{text}\n([{name}.md]({name}.md))\n");
    }
    if !incomplete.is_empty() {
        md.push_str("## Left out\n\n");
        for (dir, why) in &incomplete {
            let _ = writeln!(md, "- {}: {why}", dir.display());
        }
        md.push('\n');
    }
    wr(&out.join("report.md"), &md)?;
    Ok(ReportFiles {
        dir: out.to_path_buf(),
        figures: figures.into_iter().map(|(s, _)| s).collect(),
        runs: runs.len(),
        groups: groups.len(),
        incomplete: incomplete.len(),
    })
}

/// `s2es report DIR [--out OUT] [--block B]`.
pub fn report_main(args: ReportArgs) -> i32 {
    if args.block == 0 {
        return usage("--block must be at least 1");
    }
    if !(100..=1_000_000).contains(&args.bootstrap_reps) {
        return usage(format!("--bootstrap-reps must be in 100..=1000000, got {}", args.bootstrap_reps));
    }
    if !args.dir.is_dir() {
        return usage(format!("{} is not a folder", args.dir.display()));
    }
    let out = args.out.unwrap_or_else(|| args.dir.join("report"));
    let preamble = match &args.preamble {
        None => String::new(),
        Some(p) => match std::fs::read_to_string(p) {
            Ok(text) => format!("{}\n\n", text.trim_end()),
            Err(e) => return usage(format!("cannot read --preamble {}: {e}", p.display())),
        },
    };
    let bootstrap = crate::robust::Bootstrap { reps: args.bootstrap_reps, seed: args.bootstrap_seed };
    match write_report(&args.dir, &out, args.block, &preamble, bootstrap) {
        Ok(f) => {
            println!(
                "{} runs in {} groups ({} incomplete left out): {} figures (PNG + SVG), curves.csv, tables",
                f.runs,
                f.groups,
                f.incomplete,
                f.figures.len()
            );
            println!("report: {}", out.join("report.md").display());
            0
        }
        Err(e @ ReportError::NoRuns { .. }) => usage(e),
        Err(e) => failed(e),
    }
}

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
