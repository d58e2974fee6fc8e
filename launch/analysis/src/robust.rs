//! The field's robust statistics in `s2es report` (Agarwal et al., NeurIPS 2021; their library
//! rliable): per method, the interquartile mean (IQM) of final success over runs × scenarios, the
//! probability of improvement P(X > Y) and the IQM difference of every pair of methods, performance
//! profiles and IQM-over-episodes curves, each with a 95 % stratified bootstrap interval (runs
//! resampled within each scenario). A run's final success is its converged success, the mean over
//! its last 10 % of episodes (as the frontier and the claims use it).

use crate::claims::{converged, success};
use crate::plot::{CurveFigure, Panel, Series, algo_color, palette, save_both};
use crate::runs::{GroupKey, RunRecord, Scenario, block_means};
use crate::stats::{fraction_above, iqm, iqm_strata, pick, prob_improvement, stratified_bootstrap};
use plotters::prelude::SeriesLabelPosition;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// How the bootstrap intervals are drawn (`s2es report --bootstrap-reps --bootstrap-seed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bootstrap {
    pub reps: usize,
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Bootstrap { reps: 2000, seed: 0 }
    }
}

/// The τ grid of the performance profiles: 0, 0.01, …, 1.
pub fn taus() -> Vec<f64> {
    (0..=100).map(|i| i as f64 / 100.0).collect()
}

/// One method's runs, scenario by scenario (the strata), in scenario order.
#[derive(Debug, Clone)]
pub struct Method<'a> {
    pub name: String,
    pub scenarios: Vec<Scenario>,
    pub runs: Vec<Vec<&'a RunRecord>>,
}

impl Method<'_> {
    /// Final success of every run, per scenario.
    pub fn scores(&self) -> Vec<Vec<f64>> {
        self.runs.iter().map(|rs| rs.iter().map(|r| converged(r, success)).collect()).collect()
    }

    fn sizes(&self) -> Vec<usize> {
        self.runs.iter().map(Vec::len).collect()
    }

    /// The same method restricted to `scenarios` (those it has).
    fn on(&self, scenarios: &[Scenario]) -> Method<'_> {
        let keep: Vec<usize> = (0..self.scenarios.len()).filter(|&i| scenarios.contains(&self.scenarios[i])).collect();
        Method {
            name: self.name.clone(),
            scenarios: keep.iter().map(|&i| self.scenarios[i]).collect(),
            runs: keep.iter().map(|&i| self.runs[i].clone()).collect(),
        }
    }
}

/// The methods of a report's groups, in `order`.
pub fn methods<'a>(groups: &BTreeMap<GroupKey, Vec<&'a RunRecord>>, order: &[String]) -> Vec<Method<'a>> {
    order
        .iter()
        .map(|name| {
            let (scenarios, runs) = groups
                .iter()
                .filter(|(k, rs)| k.algo == *name && !rs.is_empty())
                .map(|(k, rs)| (k.scenario, rs.clone()))
                .unzip();
            Method { name: name.clone(), scenarios, runs }
        })
        .filter(|m| !m.scenarios.is_empty())
        .collect()
}

/// A point estimate and its 95 % bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub low: f64,
    pub high: f64,
}

pub fn iqm_of(m: &Method, b: Bootstrap) -> Estimate {
    let s = m.scores();
    let (low, high) = stratified_bootstrap(&[m.sizes()], b.reps, b.seed, |d| vec![iqm_strata(&pick(&s, &d[0]))])[0];
    Estimate { value: iqm_strata(&s), low, high }
}

/// A pair of methods over the scenarios both have: P(X > Y) and IQM(X) − IQM(Y), each with its
/// interval from one stratified bootstrap that resamples X's and Y's runs independently.
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    pub x: String,
    pub y: String,
    pub scenarios: usize,
    pub runs: (usize, usize),
    pub improvement: Estimate,
    pub iqm_difference: Estimate,
}

pub fn pair(x: &Method, y: &Method, b: Bootstrap) -> Option<Pair> {
    let common: Vec<Scenario> = x.scenarios.iter().copied().filter(|s| y.scenarios.contains(s)).collect();
    if common.is_empty() {
        return None;
    }
    let (x, y) = (x.on(&common), y.on(&common));
    let (sx, sy) = (x.scores(), y.scores());
    let f = |a: &[Vec<f64>], b: &[Vec<f64>]| [prob_improvement(a, b), iqm_strata(a) - iqm_strata(b)];
    let ci = stratified_bootstrap(&[x.sizes(), y.sizes()], b.reps, b.seed, |d| {
        f(&pick(&sx, &d[0]), &pick(&sy, &d[1])).to_vec()
    });
    let point = f(&sx, &sy);
    let est = |i: usize| Estimate { value: point[i], low: ci[i].0, high: ci[i].1 };
    Some(Pair {
        x: x.name.clone(),
        y: y.name.clone(),
        scenarios: common.len(),
        runs: (sx.iter().map(Vec::len).sum(), sy.iter().map(Vec::len).sum()),
        improvement: est(0),
        iqm_difference: est(1),
    })
}

/// The performance profile of a method: at each τ the fraction of runs whose final success is
/// above τ, with its interval.
pub fn profile(m: &Method, taus: &[f64], b: Bootstrap) -> Vec<Estimate> {
    let s = m.scores();
    let f = |s: &[Vec<f64>]| taus.iter().map(|&t| fraction_above(s, t)).collect::<Vec<_>>();
    let ci = stratified_bootstrap(&[m.sizes()], b.reps, b.seed, |d| f(&pick(&s, &d[0])));
    f(&s).into_iter().zip(ci).map(|(value, (low, high))| Estimate { value, low, high }).collect()
}

/// One block of an IQM-over-episodes curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveBlock {
    pub block: u32,
    pub runs: usize,
    pub iqm: Estimate,
}

/// Per block of `block` episodes, the IQM over runs × scenarios of the runs' mean success in the
/// block (the runs that reached it), with its interval.
pub fn iqm_curve(m: &Method, block: u32, b: Bootstrap) -> Vec<CurveBlock> {
    let per_run: Vec<Vec<BTreeMap<u32, f64>>> = m
        .runs
        .iter()
        .map(|rs| {
            rs.iter()
                .map(|r| block_means(&r.episodes, block, crate::runs::Metric::SuccessRate).into_iter().collect())
                .collect()
        })
        .collect();
    let blocks: Vec<u32> =
        per_run.iter().flatten().flat_map(|r| r.keys().copied()).collect::<BTreeSet<_>>().into_iter().collect();
    let at = |idx: &[Vec<usize>], blk: u32| -> Vec<f64> {
        per_run.iter().zip(idx).flat_map(|(runs, i)| i.iter().filter_map(|&j| runs[j].get(&blk).copied())).collect()
    };
    let all: Vec<Vec<usize>> = m.sizes().iter().map(|&n| (0..n).collect()).collect();
    let ci =
        stratified_bootstrap(&[m.sizes()], b.reps, b.seed, |d| blocks.iter().map(|&k| iqm(&at(&d[0], k))).collect());
    blocks
        .iter()
        .zip(ci)
        .map(|(&k, (low, high))| {
            let v = at(&all, k);
            CurveBlock { block: k, runs: v.len(), iqm: Estimate { value: iqm(&v), low, high } }
        })
        .collect()
}

fn f(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { "nan".to_string() }
}

fn ci(e: &Estimate) -> String {
    format!("{:.3} [{:.3}, {:.3}]", e.value, e.low, e.high)
}

/// What [`write`] produced: figure stems and captions, and the markdown section for report.md.
pub struct Written {
    pub figures: Vec<(PathBuf, String)>,
    pub markdown: String,
}

/// Write iqm.csv, improvement.csv, profiles.csv, iqm_curves.csv, robust.md and the two figures.
// Long on purpose: each file of the robust statistics written in turn, from the same bootstrap.
pub fn write(
    out: &Path,
    groups: &BTreeMap<GroupKey, Vec<&RunRecord>>,
    order: &[String],
    block: u32,
    b: Bootstrap,
    wr: &dyn Fn(&Path, &str) -> Result<(), crate::runs::ReportError>,
) -> Result<Written, crate::runs::ReportError> {
    let ms = methods(groups, order);
    // Settings of one algorithm would share its colour: with any, colours go by position.
    let color =
        |i: usize, m: &Method| if order.iter().any(|a| a.contains(' ')) { palette(i) } else { algo_color(&m.name) };
    let n_scen = |m: &Method| m.scenarios.len();

    let mut iqm_csv = String::from("method,scenarios,runs,iqm,ci95_low,ci95_high\n");
    let mut md = format!(
        "## Robust statistics (rliable)\n\nFinal success of a run: its mean success over the last 10 % of its episodes. Per method over its runs × scenarios: the interquartile mean (IQM, the mean of the middle 50 % of runs, rliable's `aggregate_iqm`) with a 95 % stratified bootstrap interval ({} replicates, seed {}, percentile method; runs resampled within each scenario). Files: [iqm.csv](iqm.csv), [improvement.csv](improvement.csv), [profiles.csv](profiles.csv), [iqm_curves.csv](iqm_curves.csv).\n\n| method | scenarios | runs | IQM of final success [95 % CI] |\n|---|---:|---:|---:|\n",
        b.reps, b.seed
    );
    for m in &ms {
        let e = iqm_of(m, b);
        let runs: usize = m.sizes().iter().sum();
        let _ = writeln!(iqm_csv, "{},{},{runs},{},{},{}", m.name, n_scen(m), f(e.value), f(e.low), f(e.high));
        let _ = writeln!(md, "| {} | {} | {runs} | {} |", m.name, n_scen(m), ci(&e));
    }
    wr(&out.join("iqm.csv"), &iqm_csv)?;

    let mut imp_csv = String::from(
        "x,y,scenarios,runs_x,runs_y,p_improvement,ci95_low,ci95_high,iqm_difference,difference_ci95_low,difference_ci95_high\n",
    );
    md.push_str("\nEvery pair of methods over the scenarios both have: the probability of improvement P(X > Y) (the Mann–Whitney U of X over Y divided by n_X·n_Y per scenario, a tie counting ½, averaged over the scenarios; rliable's `probability_of_improvement`) and IQM(X) − IQM(Y), each with a 95 % stratified bootstrap interval that resamples X's and Y's runs independently within each scenario. P(Y > X) = 1 − P(X > Y).\n\n| X | Y | scenarios | P(X > Y) [95 % CI] | IQM(X) − IQM(Y) [95 % CI] |\n|---|---|---:|---:|---:|\n");
    for (i, x) in ms.iter().enumerate() {
        for y in &ms[i + 1..] {
            let Some(p) = pair(x, y, b) else { continue };
            let (a, d) = (&p.improvement, &p.iqm_difference);
            let _ = writeln!(
                imp_csv,
                "{},{},{},{},{},{},{},{},{},{},{}",
                p.x,
                p.y,
                p.scenarios,
                p.runs.0,
                p.runs.1,
                f(a.value),
                f(a.low),
                f(a.high),
                f(d.value),
                f(d.low),
                f(d.high)
            );
            let _ = writeln!(md, "| {} | {} | {} | {} | {} |", p.x, p.y, p.scenarios, ci(a), ci(d));
        }
    }
    wr(&out.join("improvement.csv"), &imp_csv)?;

    let taus = taus();
    let mut prof_csv = String::from("method,tau,fraction,ci95_low,ci95_high\n");
    let mut prof_series = Vec::new();
    let mut curve_csv = String::from("method,block,episode_from,episode_to,runs,iqm,ci95_low,ci95_high\n");
    let mut curve_series = Vec::new();
    for (i, m) in ms.iter().enumerate() {
        let p = profile(m, &taus, b);
        for (t, e) in taus.iter().zip(&p) {
            let _ = writeln!(prof_csv, "{},{t},{},{},{}", m.name, f(e.value), f(e.low), f(e.high));
        }
        let runs: usize = m.sizes().iter().sum();
        prof_series.push(Series {
            label: format!("{} (n={runs})", m.name),
            color: color(i, m),
            x: taus.clone(),
            y: p.iter().map(|e| e.value).collect(),
            band: Some(p.iter().map(|e| (e.low, e.high)).collect()),
        });
        let c = iqm_curve(m, block, b);
        for k in &c {
            let e = &k.iqm;
            let (from, to) = (k.block * block, (k.block + 1) * block - 1);
            let _ = writeln!(
                curve_csv,
                "{},{},{from},{to},{},{},{},{}",
                m.name,
                k.block,
                k.runs,
                f(e.value),
                f(e.low),
                f(e.high)
            );
        }
        curve_series.push(Series {
            label: format!("{} (n={runs})", m.name),
            color: color(i, m),
            x: c.iter().map(|k| ((k.block + 1) * block) as f64).collect(),
            y: c.iter().map(|k| k.iqm.value).collect(),
            band: Some(c.iter().map(|k| (k.iqm.low, k.iqm.high)).collect()),
        });
    }
    wr(&out.join("profiles.csv"), &prof_csv)?;
    wr(&out.join("iqm_curves.csv"), &curve_csv)?;
    let scen: BTreeSet<Scenario> = ms.iter().flat_map(|m| m.scenarios.iter().copied()).collect();
    let over = format!("{} scenario{}", scen.len(), if scen.len() == 1 { "" } else { "s" });
    // One panel over every scenario, success on a 0..1 axis: both figures.
    let one_panel = |title: String, x: &str, y: &str, legend, series| CurveFigure {
        title,
        x_desc: x.into(),
        y_desc: y.into(),
        y_range: Some((0.0, 1.0)),
        legend,
        panels: vec![Panel { title: format!("runs × {over}"), series }],
    };
    let figs = [
        (
            "performance_profiles",
            "Performance profiles of final success (rliable)",
            one_panel(
                "Performance profiles of final success (95 % stratified bootstrap bands)".into(),
                "final success τ",
                "fraction of runs with success > τ",
                SeriesLabelPosition::LowerLeft,
                prof_series,
            ),
        ),
        (
            "iqm_curves",
            "IQM of success over episodes (rliable)",
            one_panel(
                format!("IQM of success per {block} episodes (95 % stratified bootstrap bands)"),
                "training episodes",
                "IQM of success rate",
                SeriesLabelPosition::LowerRight,
                curve_series,
            ),
        ),
    ];
    let mut figures = Vec::new();
    for (stem, caption, fig) in figs {
        save_both(&fig, &out.join(stem))?;
        figures.push((out.join(stem), caption.to_string()));
    }
    md.push_str("\nPerformance profiles: at each τ in 0, 0.01, …, 1 the fraction of a method's runs (all scenarios together) whose final success is above τ (rliable's score distribution), with a 95 % stratified bootstrap band. IQM curves: per block of episodes, the IQM over runs × scenarios of the runs' mean success in the block, with its band.\n");
    wr(&out.join("robust.md"), &md)?;
    Ok(Written { figures, markdown: md })
}
