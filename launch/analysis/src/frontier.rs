//! The communication–success frontier of a report: one point per (algorithm, setting) and scenario,
//! x = packets per episode, y = early and converged success (the claims' windows), 95 % CIs over
//! seeds, and the Pareto front (fewest packets, highest success). Whether a trigger chooses well or
//! only stops late shows as its place against the content-blind `schedule` at equal packets.

use crate::claims::{converged, early, peak_window, success, window_mean};
use crate::plot::{Drawn, FONT, Figure, PlotError, algo_color, caption_size, draw_title, legend, significant};
use crate::runs::{GroupKey, RunRecord, Scenario};
use crate::stats::{Stat, stat};
use plotters::coord::Shift;
use plotters::coord::combinators::IntoLogRange;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write;

/// One (algorithm, setting) on one scenario, over its seeds.
#[derive(Debug, Clone)]
pub struct FrontierPoint {
    /// The method: the algorithm with any override of what × how × when (`es-aexp-sync-all
    /// when=schedule`); points of one method share a colour.
    pub method: String,
    /// `key=value …` of its other settings, empty for the defaults.
    pub setting: String,
    pub runs: usize,
    pub packets: Stat,
    pub early: Stat,
    pub converged: Stat,
    /// Success of the best early-sized window before the converged one, minus converged success:
    /// how far a method falls after its peak (the replay question).
    pub drop: Stat,
}

/// The keys that make a method of an algorithm (docs/model.md §6), not a setting of it.
const CHOICES: [&str; 3] = ["transfer.shared", "transfer.learned", "transfer.when"];

/// The points of one scenario, in the groups' order.
pub fn points(groups: &BTreeMap<GroupKey, Vec<&RunRecord>>, scenario: Scenario) -> Vec<FrontierPoint> {
    groups
        .iter()
        .filter(|(k, rs)| k.scenario == scenario && !rs.is_empty())
        .map(|(_, rs)| {
            let of = |f: &dyn Fn(&RunRecord) -> f64| stat(&rs.iter().map(|r| f(r)).collect::<Vec<_>>());
            let drop = match peak_window(rs) {
                Some((from, to)) => of(&|r| window_mean(&r.episodes, from, to, success) - converged(r, success)),
                None => stat(&[]),
            };
            let (choices, rest): (Vec<_>, Vec<_>) =
                rs[0].settings.iter().cloned().partition(|(k, _)| CHOICES.contains(&k.as_str()));
            FrontierPoint {
                method: s2es_study::grid::method_label(&rs[0].summary.algo, &choices),
                setting: s2es_study::grid::method_label("", &rest).trim().to_string(),
                runs: rs.len(),
                packets: of(&|r| r.summary.packets_per_episode),
                early: of(&|r| early(r, success)),
                converged: of(&|r| converged(r, success)),
                drop,
            }
        })
        .collect()
}

/// Indices of the points no other point dominates (at most as many packets and at least as much
/// success, one of them strictly), sorted by packets: the front of minimising x and maximising y.
pub fn pareto(points: &[(f64, f64)]) -> Vec<usize> {
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| {
            let (x, y) = points[i];
            x.is_finite() && y.is_finite() && !points.iter().any(|&(qx, qy)| qx <= x && qy >= y && (qx < x || qy > y))
        })
        .collect();
    front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[b].1.total_cmp(&points[a].1)));
    front
}

/// The frontier figure of one scenario: early and converged success, side by side.
pub struct FrontierFigure {
    pub title: String,
    pub points: Vec<FrontierPoint>,
}

const PANEL_W: u32 = 680;
const PANEL_H: u32 = 520;
const TITLE_H: u32 = 44;

impl Figure for FrontierFigure {
    fn size(&self) -> (u32, u32) {
        (2 * PANEL_W, PANEL_H + TITLE_H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (top, body) = root.split_vertically(TITLE_H);
        draw_title(&top, &self.title, 22)?;
        let (left, right) = body.split_horizontally(PANEL_W);
        draw_panel(&self.points, "early success (first 10 % of episodes)", |p| &p.early, &left)?;
        draw_panel(&self.points, "converged success (last 10 % of episodes)", |p| &p.converged, &right)
    }
}

// Long on purpose: one figure drawn step by step (axes, bands, points, labels, legend).
fn draw_panel<DB: DrawingBackend>(
    points: &[FrontierPoint],
    title: &str,
    y_of: impl Fn(&FrontierPoint) -> &Stat,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), PlotError> {
    let half = |s: &Stat| if s.ci95.is_finite() { s.ci95 } else { 0.0 };
    let shown: Vec<&FrontierPoint> = points.iter().filter(|p| p.packets.mean > 0.0).collect();
    let x_lo =
        shown.iter().map(|p| (p.packets.mean - half(&p.packets)).max(p.packets.mean / 2.0)).fold(f64::MAX, f64::min);
    let x_hi = shown.iter().map(|p| p.packets.mean + half(&p.packets)).fold(0.0, f64::max);
    let (x0, x1) = if shown.is_empty() { (0.1, 10.0) } else { (x_lo / 1.5, x_hi * 1.5) };
    let ys = points.iter().flat_map(|p| {
        let s = y_of(p);
        [s.mean - half(s), s.mean + half(s)]
    });
    let (y_lo, y_hi) = ys.filter(|v| v.is_finite()).fold((1.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let pad = ((y_hi - y_lo) * 0.08).max(0.02);
    let (y0, y1) = if y_lo <= y_hi { ((y_lo - pad).max(0.0), (y_hi + pad).min(1.0)) } else { (0.0, 1.0) };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, caption_size(area, title, 17)))
        .margin(12)
        .margin_right(40)
        .x_label_area_size(38)
        .y_label_area_size(58)
        .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
        .drawn()?;
    // One light line between labelled ones: a log axis otherwise draws a dense band per decade.
    chart
        .configure_mesh()
        .x_desc("packets per episode (log scale)")
        .y_desc("success rate")
        .x_label_formatter(&|v| significant(*v))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .max_light_lines(1)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .drawn()?;
    // Methods that share nothing sit at x = 0, off a log axis: a dashed level line each.
    for p in points.iter().filter(|p| p.packets.mean <= 0.0) {
        let y = y_of(p).mean;
        let color = algo_color(&p.method);
        chart.draw_series(DashedLineSeries::new([(x0, y), (x1, y)], 6, 4, color.stroke_width(1))).drawn()?;
        let label = format!("{} (no packets)", method(p));
        chart
            .draw_series(std::iter::once(Text::new(label, (x0 * 1.05, y), (FONT, 12).into_font().color(&color))))
            .drawn()?;
    }
    let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.packets.mean, y_of(p).mean)).collect();
    let front = pareto(&xy);
    let line: Vec<(f64, f64)> = front.iter().map(|&i| xy[i]).filter(|p| p.0 > 0.0).collect();
    let mut steps = Vec::new();
    for (k, &(x, y)) in line.iter().enumerate() {
        if k > 0 {
            steps.push((x, line[k - 1].1));
        }
        steps.push((x, y));
    }
    chart
        .draw_series(LineSeries::new(steps, BLACK.mix(0.6).stroke_width(1)))
        .drawn()?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.6).stroke_width(1)));
    let mut methods: Vec<&str> = shown.iter().map(|p| p.method.as_str()).collect();
    methods.sort_by_key(|m| {
        (crate::plot::ALGORITHM_ORDER.iter().position(|o| m.split(' ').next() == Some(o)), m.to_string())
    });
    methods.dedup();
    for m in methods {
        let color = algo_color(m);
        let mine: Vec<&&FrontierPoint> = shown.iter().filter(|p| p.method == m).collect();
        let bars = mine.iter().flat_map(|p| {
            let (x, s) = (p.packets.mean, y_of(p));
            let (hx, hy) = (half(&p.packets), half(s));
            [
                PathElement::new(vec![(x, (s.mean - hy).max(y0)), (x, (s.mean + hy).min(y1))], color.stroke_width(1)),
                PathElement::new(vec![((x - hx).max(x0), s.mean), (x + hx, s.mean)], color.stroke_width(1)),
            ]
        });
        chart.draw_series(bars).drawn()?;
        chart
            .draw_series(mine.iter().map(|p| Circle::new((p.packets.mean, y_of(p).mean), 4, color.filled())))
            .drawn()?
            .label(m)
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
    }
    // The front's points are named where a label fits clear of the markers and other labels (the
    // table names every point).
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let font = (FONT, 11).into_font();
    let mut taken: Vec<(i32, i32, i32, i32)> = xy
        .iter()
        .filter(|p| p.0 > 0.0 && p.1.is_finite())
        .map(|p| chart.backend_coord(p))
        .map(|(x, y)| (x - 6, y - 6, x + 6, y + 6))
        .collect();
    for &i in front.iter().filter(|&&i| xy[i].0 > 0.0) {
        let p = &points[i];
        chart.draw_series(std::iter::once(Circle::new(xy[i], 7, BLACK.stroke_width(1)))).drawn()?;
        let text = if p.setting.is_empty() { p.method.clone() } else { p.setting.clone() };
        let (w, h) = chart.plotting_area().estimate_text_size(&text, &TextStyle::from(font.clone())).drawn()?;
        let (w, h) = (w as i32, h as i32);
        let (px, py) = chart.backend_coord(&xy[i]);
        let spot = [(9, -h - 2), (9, 2), (-w - 9, -h - 2), (-w - 9, 2), (-w / 2, -h - 10), (-w / 2, 9)]
            .into_iter()
            .map(|(dx, dy)| (dx, dy, (px + dx, py + dy, px + dx + w, py + dy + h)))
            .find(|(_, _, b)| {
                b.0 >= xr.start
                    && b.2 <= xr.end
                    && b.1 >= yr.start
                    && b.3 <= yr.end
                    && !taken.iter().any(|t| b.0 < t.2 && t.0 < b.2 && b.1 < t.3 && t.1 < b.3)
            });
        if let Some((dx, dy, b)) = spot {
            taken.push(b);
            let label = EmptyElement::at(xy[i]) + Text::new(text, (dx, dy), font.clone());
            chart.draw_series(std::iter::once(label)).drawn()?;
        }
    }
    legend!(chart, SeriesLabelPosition::LowerRight);
    Ok(())
}

fn method(p: &FrontierPoint) -> String {
    if p.setting.is_empty() { p.method.clone() } else { format!("{} {}", p.method, p.setting) }
}

fn with_ci(s: &Stat, digits: usize) -> String {
    if s.ci95.is_finite() {
        format!("{:.digits$} [{:.digits$}, {:.digits$}]", s.mean, s.mean - s.ci95, s.mean + s.ci95)
    } else {
        format!("{:.digits$}", s.mean)
    }
}

/// The markdown table of one scenario's points: every number with its 95 % CI over seeds, and
/// whether the point is on the front of either panel.
pub fn table(scenario: &Scenario, points: &[FrontierPoint]) -> String {
    let on = |f: fn(&FrontierPoint) -> f64| {
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.packets.mean, f(p))).collect();
        pareto(&xy)
    };
    let (fe, fc) = (on(|p| p.early.mean), on(|p| p.converged.mean));
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].packets.mean.total_cmp(&points[b].packets.mean));
    let mut t = format!(
        "### Frontier: {}\n\n| method | setting | runs | packets per episode | early success | converged success | peak − converged | Pareto front |\n|---|---|---:|---:|---:|---:|---:|---|\n",
        scenario.title()
    );
    for i in order {
        let p = &points[i];
        let front: Vec<&str> = [(fe.contains(&i), "early"), (fc.contains(&i), "converged")]
            .into_iter()
            .filter_map(|(on, name)| on.then_some(name))
            .collect();
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            p.method,
            if p.setting.is_empty() { "defaults" } else { &p.setting },
            p.runs,
            with_ci(&p.packets, 1),
            with_ci(&p.early, 3),
            with_ci(&p.converged, 3),
            with_ci(&p.drop, 3),
            front.join(", ")
        );
    }
    t.push_str("\nNumbers are means over seeds with the 95 % confidence interval of the mean in brackets (Student's t). Early and converged success are the first and last 10 % of a run's episodes; peak − converged is the success of the best window of that width before the converged one (stepped by a tenth of it, chosen on the mean over seeds) minus converged success. A point is on the Pareto front when no other point has at most as many packets and at least as much success, one of them strictly.\n");
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_of_a_hand_made_set() {
        // (packets, success): 0 and 1 are cheapest and best in turn; 2 is dominated by 1; 3 costs
        // more than 1 for more success; 4 ties 3 in success at a higher cost; 5 equals 1 (neither
        // dominates the other); NaN never counts.
        let pts = [(0.0, 0.5), (10.0, 0.7), (20.0, 0.6), (40.0, 0.9), (80.0, 0.9), (10.0, 0.7), (f64::NAN, 1.0)];
        assert_eq!(pareto(&pts), vec![0, 1, 5, 3]);
        assert_eq!(pareto(&[]), Vec::<usize>::new());
        assert_eq!(pareto(&[(5.0, 0.1)]), vec![0]);
    }

    fn point(method: &str, setting: &str, packets: f64, early: f64, converged: f64) -> FrontierPoint {
        let s = |m: f64| Stat { n: 5, mean: m, std: 0.01, ci95: 0.012 };
        FrontierPoint {
            method: method.into(),
            setting: setting.into(),
            runs: 5,
            packets: s(packets),
            early: s(early),
            converged: s(converged),
            drop: s(0.0),
        }
    }

    #[test]
    fn the_figure_fits_and_the_table_marks_the_front() {
        let pts = vec![
            point("iql", "", 0.0, 0.3, 0.8),
            point("s2es-q", "a=0.001 b=5000", 300.0, 0.5, 0.85),
            point("es-aexp-sync-all when=schedule", "until=2000", 200.0, 0.45, 0.86),
            point("es-aexp-sync-all", "", 2000.0, 0.6, 0.84),
        ];
        let fig = FrontierFigure {
            title: "Communication vs success on 16x16, 5 tanks, 10 mines".into(),
            points: pts.clone(),
        };
        crate::plot::tests::assert_fits(&fig, TITLE_H, "frontier");
        let sc = Scenario { size: 16, agents: 5, bombs: 10 };
        let t = table(&sc, &pts);
        let row = |m: &str| t.lines().find(|l| l.contains(m)).unwrap().to_string();
        assert!(row("| iql | defaults |").ends_with("| early, converged |"), "{t}");
        assert!(row("until=2000").ends_with("| early, converged |"), "{t}");
        assert!(row("a=0.001").ends_with("| early |"), "{t}");
        assert!(row("| es-aexp-sync-all | defaults |").ends_with("| early |"), "{t}");
        assert!(row("a=0.001").contains("| 300.0 [300.0, 300.0] | 0.500 [0.488, 0.512] |"), "{t}");
    }

    #[test]
    fn the_four_families_share_one_plane_each_in_a_colour_of_its_own() {
        let mut pts = vec![point("s2es-q", "", 300.0, 0.5, 0.85), point("s2es-h", "", 280.0, 0.5, 0.84)];
        for (i, until) in [1000, 2000, 4000].iter().enumerate() {
            pts.push(point(
                "es-aexp-sync-all when=schedule",
                &format!("until={until}"),
                100.0 * (i + 1) as f64,
                0.4,
                0.8,
            ));
        }
        for rule in ["td-quantile", "random"] {
            for (i, b) in ["0.01", "0.1", "0.5"].iter().enumerate() {
                let m = format!("es-aexp-sync-all when={rule}");
                pts.push(point(&m, &format!("bandwidth={b}"), 20.0 * 10f64.powi(i as i32), 0.45, 0.82));
            }
        }
        let families: Vec<&str> =
            pts.iter().map(|p| p.method.as_str()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
        assert_eq!(families.len(), 5, "{families:?}");
        let colors: std::collections::BTreeSet<(u8, u8, u8)> =
            families.iter().map(|m| algo_color(m)).map(|c| (c.0, c.1, c.2)).collect();
        assert_eq!(colors.len(), 5, "each family its own colour: {families:?}");
        // One table row per bandwidth, named by its setting.
        let t = table(&Scenario { size: 16, agents: 3, bombs: 5 }, &pts);
        for b in ["0.01", "0.1", "0.5"] {
            assert_eq!(t.matches(&format!("| bandwidth={b} |")).count(), 2, "{t}");
        }
        let fig = FrontierFigure { title: "Communication vs success on 16x16, 3 tanks, 5 mines".into(), points: pts };
        crate::plot::tests::assert_fits(&fig, TITLE_H, "frontier of four families");
    }
}
