//! `s2es report DIR`: every complete run folder under DIR, aggregated over seeds per algorithm and
//! scenario into `report/curves.csv`, the figures of docs/model.md §9 (PNG and SVG), markdown tables,
//! the paper's claims decided over seeds (`claims.csv`, see `claims.rs`), and a `report.md` that
//! links them all.
//!
//! Statistics, over the runs (seeds) of one algorithm and scenario: `mean`; `std` the *sample*
//! standard deviation (n − 1 in the denominator; NaN for one run); the 95 % confidence interval of
//! the mean `mean ± t(0.975, n − 1) · std / √n` with Student's t (NaN for one run). A run's value for
//! a block is the mean over that block's episodes (blocks of 100 by default).

use crate::plot::{BoxGroup, BoxPanel, CurveFigure, Panel, PowerPanel, ScalingFigure, Series, algo_color, save_both};
use crate::runs::{
    CurvePoint, GroupKey, ICEORYX2, Metric, ReportError, RunRecord, Scenario, curve, find_runs, group, timed,
    transport_growth,
};
use crate::stats::{power_fit, stat};
use plotters::prelude::SeriesLabelPosition;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;
use std::path::{Path, PathBuf};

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

/// Aggregate the runs under `root` and write everything into `out`, part by part.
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
    std::fs::create_dir_all(out).map_err(|source| ReportError::Write { path: out.display().to_string(), source })?;
    let groups = group(&runs);
    let scenarios = groups.keys().map(|k| k.scenario).collect();
    let r = Input { root, out, block, runs: &runs, groups: &groups, scenarios, incomplete: &incomplete };
    let curves = write_curves(&r)?;
    let mut figures = write_curve_figures(&r, &curves)?;
    let (frontier_figures, frontier_md) = write_frontier(&r)?;
    figures.extend(frontier_figures);
    let (scaling_figures, scaling_notes, transport_notes) = write_scalability(&r)?;
    figures.extend(scaling_figures);
    let mut table_algos: Vec<String> =
        groups.keys().map(|k| k.algo.clone()).collect::<BTreeSet<_>>().into_iter().collect();
    table_algos.sort_by_key(|a| algo_rank(a));
    let tables = write_tables(&r, &table_algos)?;
    // rliable's robust statistics over every method.
    let robust = crate::robust::write(out, &groups, &table_algos, block, bootstrap, &write_file)?;
    figures.extend(robust.figures);
    // Claims: every claim of the paper whose runs are present, decided over seeds.
    let outcomes = crate::claims::evaluate(&crate::paper_claims::all(), &crate::claims::Records { groups: &groups });
    let claims_csv = out.join("claims.csv");
    crate::claims_report::write_csv(&claims_csv, &outcomes)
        .map_err(|e| ReportError::Write { path: claims_csv.display().to_string(), source: e.into() })?;
    let parts = Parts {
        outcomes: &outcomes,
        figures: &figures,
        scaling_notes: &scaling_notes,
        transport_notes: &transport_notes,
        frontier_md: &frontier_md,
        robust_md: &robust.markdown,
        tables: &tables,
    };
    write_markdown(&r, preamble, &parts)?;
    Ok(ReportFiles {
        dir: out.to_path_buf(),
        figures: figures.into_iter().map(|(s, _)| s).collect(),
        runs: runs.len(),
        groups: groups.len(),
        incomplete: incomplete.len(),
    })
}

/// What every part of the report reads.
struct Input<'a> {
    root: &'a Path,
    out: &'a Path,
    block: u32,
    runs: &'a [RunRecord],
    groups: &'a BTreeMap<GroupKey, Vec<&'a RunRecord>>,
    scenarios: BTreeSet<Scenario>,
    incomplete: &'a [(PathBuf, String)],
}

/// A figure's file stem and caption, in the order report.md shows them.
type Figures = Vec<(PathBuf, String)>;

/// What the other parts made, for report.md.
struct Parts<'a> {
    outcomes: &'a [crate::claims::Outcome],
    figures: &'a Figures,
    scaling_notes: &'a str,
    transport_notes: &'a str,
    frontier_md: &'a str,
    robust_md: &'a str,
    tables: &'a [(&'static str, String)],
}

fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|source| ReportError::Write { path: path.display().to_string(), source })
}

/// `curves.csv`: one row per group, metric and block; the curves, for the figures.
fn write_curves(r: &Input<'_>) -> Result<Curves, ReportError> {
    let (groups, out, block) = (r.groups, r.out, r.block);
    let mut curves: Curves = BTreeMap::new();
    let csv_path = out.join("curves.csv");
    let csv_err = |e: csv::Error| ReportError::Write { path: csv_path.display().to_string(), source: e.into() };
    let mut csv = csv::Writer::from_path(&csv_path).map_err(csv_err)?;
    csv.write_record(CURVES_HEADER).map_err(csv_err)?;
    for (key, rs) in groups {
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

    Ok(curves)
}

/// The success and communication curves: `success`, the ablation groups', `communications`.
fn write_curve_figures(r: &Input<'_>, curves: &Curves) -> Result<Figures, ReportError> {
    let (groups, scenarios, out, block) = (r.groups, &r.scenarios, r.out, r.block);
    let mut figures: Figures = Vec::new();
    let algos_of = |sc: &Scenario, only: Option<&[&str]>| {
        let mut a: Vec<String> = groups
            .keys()
            .filter(|k| k.scenario == *sc && only.is_none_or(|o| o.contains(&k.algo.as_str())))
            .map(|k| k.algo.clone())
            .collect();
        a.sort_by_key(|a| algo_rank(a));
        a
    };
    let series = |sc: &Scenario, algo: &str, metric: &str| {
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

    Ok(figures)
}

/// The communication–success frontier of every scenario with two methods or more: a figure each,
/// `frontier.csv` and `frontier.md`; returns the figures and the markdown.
fn write_frontier(r: &Input<'_>) -> Result<(Figures, String), ReportError> {
    let (groups, scenarios, out) = (r.groups, &r.scenarios, r.out);
    let mut figures: Figures = Vec::new();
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
        write_file(&out.join("frontier.csv"), &frontier_csv)?;
        write_file(&out.join("frontier.md"), &frontier_md)?;
    }

    Ok((figures, frontier_md))
}

/// Scalability, for every (grid, mines) family with at least three tank counts: a figure each, and the
/// rows of the growth table and of the per-transport table (markdown).
// Long on purpose: one family's figure and its two table rows per algorithm share a dozen locals.
fn write_scalability(r: &Input<'_>) -> Result<(Figures, String, String), ReportError> {
    let (groups, scenarios, out, runs) = (r.groups, &r.scenarios, r.out, r.runs);
    let mut figures: Figures = Vec::new();
    let mut families: BTreeMap<(u32, u32), BTreeSet<u32>> = BTreeMap::new();
    for sc in scenarios {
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
                let key = GroupKey { scenario: Scenario { size: *size, agents: n, bombs: *bombs }, algo: algo.clone() };
                let Some(rs) = groups.get(&key) else { continue };
                groups_n.push(BoxGroup {
                    x: n as f64,
                    values: rs.iter().map(|r| r.summary.success_rate_last_1000).collect(),
                });
                let t = stat(&timed(rs).iter().map(|r| r.summary.wall_s).collect::<Vec<_>>());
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
            let growth = transport_growth(runs, algo, *size, *bombs);
            let cell = |t: &str| {
                growth.get(t).map_or("-".to_string(), |(b, last)| {
                    format!(
                        "{} ({last:.2} ms at n = {})",
                        b.map_or("no fit".into(), |b| format!("∝ n^{b:.2}")),
                        ns.last().unwrap_or(&0)
                    )
                })
            };
            let ratio = match (growth.get(ICEORYX2), growth.get("inproc")) {
                (Some((_, p)), Some((_, i))) => format!("{:.1}", p / i),
                _ => "-".into(),
            };
            let _ = writeln!(
                transport_notes,
                "| {algo} | {size}x{size}, {bombs} mines | {} | {} | {ratio} |",
                cell(ICEORYX2),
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

    Ok((figures, scaling_notes, transport_notes))
}

/// The markdown tables (algorithms as rows, scenarios as columns), each in its own file; returns them.
fn write_tables(r: &Input<'_>, table_algos: &[String]) -> Result<Vec<(&'static str, String)>, ReportError> {
    let (groups, scenarios, out) = (r.groups, &r.scenarios, r.out);
    // `times`: a table of times, taken from the runs that stand for a group's times (`runs::timed`).
    let table = |title: &str, note: &str, value: &dyn Fn(&RunRecord) -> f64, digits: usize, times: bool| {
        let mut t = format!("### {title}\n\n{note}\n\n| algorithm |");
        for sc in scenarios {
            let _ = write!(t, " {} |", sc.title());
        }
        t.push_str("\n|---|");
        t.push_str(&"---:|".repeat(scenarios.len()));
        t.push('\n');
        for algo in table_algos {
            let _ = write!(t, "| {algo} |");
            for sc in scenarios {
                match groups.get(&GroupKey { scenario: *sc, algo: algo.clone() }) {
                    Some(rs) => {
                        let rs = if times { timed(rs) } else { rs.clone() };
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
                "Wall-clock time of a whole run (`summary.json` `wall_s`), mean ± sample std over seeds. Runs of a sweep share the machine with the other jobs of the sweep, so these include that contention. Where a group also ran on processes, only those runs count here.",
                &|r| r.summary.wall_s,
                1,
                true,
            ),
        ),
        (
            "packets_per_episode",
            table(
                "Packets per episode",
                "Knowledge-transfer packets per episode over the whole run (`summary.json` `packets_per_episode`; docs/model.md §7), mean ± sample std over seeds.",
                &|r| r.summary.packets_per_episode,
                1,
                false,
            ),
        ),
        (
            "final_success",
            table(
                "Success rate, last 1000 episodes",
                "Mean success rate of a run's last 1000 training episodes (all of them in shorter runs), mean ± sample std over seeds.",
                &|r| r.summary.success_rate_last_1000,
                3,
                false,
            ),
        ),
    ];
    for (name, text) in &tables {
        write_file(&out.join(format!("{name}.md")), text)?;
    }

    Ok(tables.into())
}

/// `report.md`: how the runs were counted, the claims, every figure, the scalability and frontier
/// tables, the robust statistics, the tables and what was left out.
fn write_markdown(r: &Input<'_>, preamble: &str, parts: &Parts<'_>) -> Result<(), ReportError> {
    let (root, out, block, runs, groups, incomplete) = (r.root, r.out, r.block, r.runs, r.groups, r.incomplete);
    let Parts { outcomes, figures, scaling_notes, transport_notes, frontier_md, robust_md, tables } = parts;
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
    md.push_str(&crate::claims_report::markdown(outcomes));
    md.push_str("## Figures\n\n");
    for (stem, caption) in figures.iter() {
        let png = rel(&stem.with_extension("png"));
        let svg = rel(&stem.with_extension("svg"));
        let _ = writeln!(md, "### {caption}\n\n![{caption}]({png})\n\n[{png}]({png}) · [{svg}]({svg})\n");
    }
    if !scaling_notes.is_empty() {
        md.push_str("Growth exponents: least-squares fit of ln y = ln a + b ln n over the per-n means (points with y > 0).\n\n| algorithm | family | n | wall time | communications per episode |\n|---|---|---|---|---|\n");
        md.push_str(scaling_notes);
        md.push('\n');
        md.push_str("Time per episode on the world's clock (`stepping_s`: episodes only, no start-up), per transport: the growth exponent over n and the mean at the largest n. The two transports write the same records, so a seed run on both counts once in every other figure and table; here they are set side by side to show what the processes add.\n\n| algorithm | family | processes | in-process | processes / in-process at the largest n |\n|---|---|---|---|---|\n");
        md.push_str(transport_notes);
        md.push('\n');
    }
    if !frontier_md.is_empty() {
        md.push_str("## Frontier\n\nOne point per method (algorithm and setting) and scenario: [frontier.csv](frontier.csv), [frontier.md](frontier.md).\n\n");
        md.push_str(frontier_md);
    }
    md.push_str(robust_md);
    md.push('\n');
    md.push_str("## Tables\n\n");
    for (name, text) in tables.iter() {
        let _ = writeln!(md, "{text}\n([{name}.md]({name}.md))\n");
    }
    if !incomplete.is_empty() {
        md.push_str("## Left out\n\n");
        for (dir, why) in incomplete {
            let _ = writeln!(md, "- {}: {why}", dir.display());
        }
        md.push('\n');
    }
    write_file(&out.join("report.md"), &md)
}
