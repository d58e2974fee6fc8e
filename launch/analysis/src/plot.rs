//! Figures with plotters, written as PNG (plotters' RGB buffer, encoded by `png`) and SVG. Text is
//! drawn with the bundled DejaVu Sans through plotters' pure-Rust `ab_glyph` path, so a fresh machine
//! needs no fontconfig, FreeType or system fonts (licence: `launch/assets/DejaVuSans-LICENSE.txt`).

use crate::stats::quantile;
use plotters::coord::Shift;
use plotters::coord::combinators::IntoLogRange;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::Once;

/// DejaVu Sans 2.37 (Bitstream Vera licence, which allows bundling it with software).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family every figure asks for.
pub const FONT: &str = "sans-serif";

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("drawing {what}: {reason}")]
    Draw { what: String, reason: String },
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
}

/// Turns any plotters error into a [`PlotError`] (their error types differ per backend).
pub trait Drawn<T> {
    fn drawn(self) -> Result<T, PlotError>;
}

impl<T, E: std::fmt::Debug> Drawn<T> for Result<T, E> {
    fn drawn(self) -> Result<T, PlotError> {
        self.map_err(|e| PlotError::Draw { what: "figure".into(), reason: format!("{e:?}") })
    }
}

/// The axes every chart of the report draws: labels, descriptions, the bundled font, a light grid.
macro_rules! mesh {
    ($chart:expr, $x_desc:expr, $y_desc:expr, $x_fmt:expr, $y_fmt:expr) => {
        $chart
            .configure_mesh()
            .x_desc($x_desc)
            .y_desc($y_desc)
            .x_label_formatter($x_fmt)
            .y_label_formatter($y_fmt)
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .drawn()?
    };
}

/// The legend box every chart of the report draws.
macro_rules! legend {
    ($chart:expr, $position:expr) => {
        $chart
            .configure_series_labels()
            .position($position)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FONT, 13))
            .draw()
            .drawn()?
    };
}

pub(crate) use legend;

/// Register the bundled font with plotters (once per process).
pub fn init_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            if plotters::style::register_font(FONT, style, DEJAVU_SANS).is_err() {
                panic!("the bundled DejaVu Sans does not parse");
            }
        }
    });
}

/// Pixels kept clear between a title and the edge of its area.
pub const TITLE_PAD: u32 = 16;
/// Titles shrink no further than this before they are split in two lines.
const MIN_TITLE_SIZE: u32 = 14;

/// The font size and lines (one, or two split at a space) that fit `text` into `width × height`:
/// the largest size ≤ `max_size` on one line, else on two, else the smallest size on two lines.
/// `measure(text, size)` is the drawn width in pixels.
pub fn fit_title(
    text: &str,
    max_size: u32,
    width: u32,
    height: u32,
    measure: impl Fn(&str, u32) -> u32,
) -> (u32, Vec<String>) {
    let room = width.saturating_sub(2 * TITLE_PAD);
    let line_h = |size: u32| size * 6 / 5;
    for size in (MIN_TITLE_SIZE.min(max_size)..=max_size).rev() {
        if measure(text, size) <= room {
            return (size, vec![text.to_string()]);
        }
    }
    // Two lines: the split at a space whose longer half is shortest.
    let split = text
        .match_indices(' ')
        .map(|(i, _)| (text[..i].to_string(), text[i + 1..].to_string()))
        .min_by_key(|(a, b)| measure(a, max_size).max(measure(b, max_size)));
    let Some((a, b)) = split else { return (MIN_TITLE_SIZE.min(max_size), vec![text.to_string()]) };
    let smallest = (MIN_TITLE_SIZE * 3 / 4).max(8);
    for size in (smallest..=max_size).rev() {
        if measure(&a, size).max(measure(&b, size)) <= room && 2 * line_h(size) <= height {
            return (size, vec![a, b]);
        }
    }
    (smallest, vec![a, b])
}

/// Draw a title centred in `area`, fitted to it by [`fit_title`], so no title is cut at the edges.
pub fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    max_size: u32,
) -> Result<(), PlotError> {
    let (w, h) = area.dim_in_pixel();
    let measure = |t: &str, size: u32| {
        area.estimate_text_size(t, &TextStyle::from((FONT, size).into_font())).map_or(u32::MAX, |d| d.0)
    };
    let (size, lines) = fit_title(text, max_size, w, h, measure);
    let line_h = (size * 6 / 5) as i32;
    let top = h as i32 / 2 - line_h * lines.len() as i32 / 2 + line_h / 2;
    let style = TextStyle::from((FONT, size).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    for (i, line) in lines.iter().enumerate() {
        area.draw(&Text::new(line.as_str(), (w as i32 / 2, top + i as i32 * line_h), style.clone())).drawn()?;
    }
    Ok(())
}

/// The largest caption size ≤ `max_size` (down to 10) at which `text` fits one line of `area`.
pub(crate) fn caption_size<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str, max_size: u32) -> u32 {
    let room = area.dim_in_pixel().0.saturating_sub(2 * TITLE_PAD);
    (10..=max_size)
        .rev()
        .find(|&s| area.estimate_text_size(text, &TextStyle::from((FONT, s).into_font())).is_ok_and(|d| d.0 <= room))
        .unwrap_or(10)
}

/// A figure drawable on any plotters backend.
pub trait Figure {
    /// Pixels (PNG) or user units (SVG).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>;
}

/// The figure drawn into an RGB buffer of its size (row-major, 3 bytes a pixel).
pub fn render_rgb(fig: &impl Figure) -> Result<(u32, u32, Vec<u8>), PlotError> {
    init_fonts();
    let (w, h) = fig.size();
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).drawn()?;
        fig.draw(&root)?;
        root.present().drawn()?;
    }
    Ok((w, h, buf))
}

/// The bounding box `(x0, x1, y0, y1)` of the inked pixels (any channel below 200) within rows
/// `rows` of an RGB buffer `w` wide: what tests check to know that nothing touches an edge.
pub fn ink_bounds(w: u32, rgb: &[u8], rows: std::ops::Range<u32>) -> Option<(u32, u32, u32, u32)> {
    let mut b: Option<(u32, u32, u32, u32)> = None;
    for y in rows {
        for x in 0..w {
            let i = (y * w + x) as usize * 3;
            if rgb[i..i + 3].iter().any(|&c| c < 200) {
                b = Some(b.map_or((x, x, y, y), |(x0, x1, y0, y1)| (x0.min(x), x1.max(x), y0.min(y), y1.max(y))));
            }
        }
    }
    b
}

/// Write the figure as a PNG file.
pub fn save_png(fig: &impl Figure, path: &Path) -> Result<(), PlotError> {
    let (w, h, buf) = render_rgb(fig).map_err(|e| named(e, path))?;
    let write = |source| PlotError::Write { path: path.display().to_string(), source };
    let file = std::io::BufWriter::new(std::fs::File::create(path).map_err(write)?);
    let mut enc = png::Encoder::new(file, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut w = enc.write_header().map_err(|e| write(std::io::Error::other(e)))?;
    w.write_image_data(&buf).map_err(|e| write(std::io::Error::other(e)))?;
    w.finish().map_err(|e| write(std::io::Error::other(e)))
}

/// Write the figure as an SVG file.
pub fn save_svg(fig: &impl Figure, path: &Path) -> Result<(), PlotError> {
    init_fonts();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size()).into_drawing_area();
        root.fill(&WHITE).drawn()?;
        fig.draw(&root).map_err(|e| named(e, path))?;
        root.present().drawn()?;
    }
    std::fs::write(path, text).map_err(|source| PlotError::Write { path: path.display().to_string(), source })
}

/// Write `<stem>.png` and `<stem>.svg`; returns both paths.
pub fn save_both(fig: &impl Figure, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    save_png(fig, &png)?;
    save_svg(fig, &svg)?;
    Ok([png, svg])
}

fn named(e: PlotError, path: &Path) -> PlotError {
    match e {
        PlotError::Draw { reason, .. } => PlotError::Draw { what: path.display().to_string(), reason },
        e => e,
    }
}

/// The paper's algorithm order: figures and tables list algorithms in it, and each keeps its colour.
pub const ALGORITHM_ORDER: [&str; 9] =
    ["s2es-q", "s2es-h", "iql", "etl", "episode-sharing", "es-exp-er", "es-aexp-er", "es-exp-sync", "es-aexp-sync-all"];

/// Palette slots of the sharing rules that are no named algorithm, so that on the frontier each rule's
/// family has a colour no named algorithm has (slot 9) or none drawn on that plane (slot 4); the
/// schedule keeps the colour it always had.
const RULE_COLORS: [(&str, usize); 2] = [("when=td-quantile", 9), ("when=random", 4)];

/// A stable colour per algorithm, so one algorithm looks the same in every figure.
pub fn algo_color(algo: &str) -> RGBColor {
    if let Some((_, i)) = RULE_COLORS.iter().find(|(rule, _)| algo.split(' ').any(|w| w == *rule)) {
        return palette(*i);
    }
    let i = ALGORITHM_ORDER.iter().position(|k| *k == algo).unwrap_or_else(|| {
        ALGORITHM_ORDER.len() + algo.bytes().fold(0usize, |h, b| h.wrapping_mul(31).wrapping_add(b as usize))
    });
    palette(i)
}

/// A qualitative palette (Tableau 10).
pub fn palette(i: usize) -> RGBColor {
    const P: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (214, 39, 40),
        (127, 127, 127),
        (44, 160, 44),
        (148, 103, 189),
        (255, 127, 14),
        (140, 86, 75),
        (227, 119, 194),
        (23, 190, 207),
        (188, 189, 34),
    ];
    let (r, g, b) = P[i % P.len()];
    RGBColor(r, g, b)
}

/// One line with an optional band.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// (lower, upper) edge of the band at each x (y ± one std, or a bootstrap interval); NaN draws no
    /// band there.
    pub band: Option<Vec<(f64, f64)>>,
}

/// One panel of line series.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub series: Vec<Series>,
}

/// Panels of line plots on a grid, sharing axis names: success curves, communications per episode.
#[derive(Debug, Clone)]
pub struct CurveFigure {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    /// Fixed y range (e.g. success rate 0..1); otherwise from the data.
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes (where the curves are not).
    pub legend: SeriesLabelPosition,
    pub panels: Vec<Panel>,
}

const PANEL_W: u32 = 560;
const PANEL_H: u32 = 400;
const TITLE_H: u32 = 44;
/// Room right of a chart for half of its last x tick label ("30000").
const RIGHT_MARGIN: u32 = 28;

fn grid_shape(n: usize) -> (usize, usize) {
    let cols = if n <= 1 { 1 } else { 2 };
    (n.max(1).div_ceil(cols), cols)
}

impl Figure for CurveFigure {
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = grid_shape(self.panels.len());
        (PANEL_W * cols as u32, PANEL_H * rows as u32 + TITLE_H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (top, body) = root.split_vertically(TITLE_H);
        draw_title(&top, &self.title, 22)?;
        let (rows, cols) = grid_shape(self.panels.len());
        for (panel, area) in self.panels.iter().zip(body.split_evenly((rows, cols))) {
            draw_curves(self, panel, &area)?;
        }
        Ok(())
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |r, v| match r {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

fn draw_curves<DB: DrawingBackend>(
    fig: &CurveFigure,
    panel: &Panel,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), PlotError> {
    let (x0, x1) = finite_range(panel.series.iter().flat_map(|s| s.x.iter().copied())).unwrap_or((0.0, 1.0));
    let x0 = x0.min(0.0);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let (y0, y1) = fig.y_range.unwrap_or_else(|| {
        let vals = panel.series.iter().flat_map(|s| {
            let band = s.band.iter().flatten().flat_map(|&(lo, hi)| [lo, hi]);
            s.y.iter().copied().chain(band).collect::<Vec<_>>()
        });
        let (lo, hi) = finite_range(vals).unwrap_or((0.0, 1.0));
        let lo = lo.min(0.0);
        let hi = if hi > lo { hi * 1.05 } else { lo + 1.0 };
        (lo, hi)
    });
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, caption_size(area, &panel.title, 17)))
        .margin(12)
        .margin_right(RIGHT_MARGIN)
        .x_label_area_size(38)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, y0..y1)
        .drawn()?;
    let y_digits = if y1 - y0 >= 10.0 {
        0
    } else if y1 - y0 >= 0.5 {
        1
    } else {
        2
    };
    mesh!(chart, &fig.x_desc, &fig.y_desc, &|v| format!("{v:.0}"), &|v| format!("{v:.y_digits$}"));
    for s in &panel.series {
        if let Some(band) = &s.band {
            let clamp = |v: f64| v.clamp(y0, y1);
            let upper: Vec<(f64, f64)> =
                s.x.iter().zip(band).map(|(x, b)| (*x, clamp(b.1))).filter(|p| p.1.is_finite()).collect();
            let lower: Vec<(f64, f64)> =
                s.x.iter().zip(band).rev().map(|(x, b)| (*x, clamp(b.0))).filter(|p| p.1.is_finite()).collect();
            let poly: Vec<(f64, f64)> = upper.into_iter().chain(lower).collect();
            if poly.len() >= 3 {
                chart.draw_series(std::iter::once(Polygon::new(poly, s.color.mix(0.18).filled()))).drawn()?;
            }
        }
    }
    for s in &panel.series {
        let color = s.color;
        let pts: Vec<(f64, f64)> = s.x.iter().copied().zip(s.y.iter().copied()).filter(|p| p.1.is_finite()).collect();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .drawn()?
            .label(&s.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3)));
        // Few points: mark them, so a curve of one block is still visible.
        if s.x.len() <= 30 {
            let dots =
                s.x.iter().zip(&s.y).filter(|p| p.1.is_finite()).map(|(x, y)| Circle::new((*x, *y), 3, color.filled()));
            chart.draw_series(dots).drawn()?;
        }
    }
    if !panel.series.is_empty() {
        legend!(chart, fig.legend.clone());
    }
    Ok(())
}

/// One group of values per x (e.g. the seeds' success rates at one tank count) for one algorithm.
#[derive(Debug, Clone)]
pub struct BoxGroup {
    pub x: f64,
    pub values: Vec<f64>,
}

/// Box plots per x for several algorithms, side by side: box from the first to the third quartile,
/// median line, whiskers to the minimum and maximum.
#[derive(Debug, Clone)]
pub struct BoxPanel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub y_range: (f64, f64),
    /// (label, colour, groups).
    pub algos: Vec<(String, RGBColor, Vec<BoxGroup>)>,
}

/// Points (mean over seeds) with ±std error bars on log-log axes, and the fitted power law.
#[derive(Debug, Clone)]
pub struct PowerPanel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    /// (label with the exponent, colour, (x, mean, std) points, fit (a, b) of y = a·x^b).
    pub algos: Vec<(String, RGBColor, Vec<(f64, f64, f64)>, Option<(f64, f64)>)>,
}

/// The scalability figure: success per n (box plots), time vs n and communications vs n.
#[derive(Debug, Clone)]
pub struct ScalingFigure {
    pub title: String,
    pub success: BoxPanel,
    pub others: Vec<PowerPanel>,
}

impl Figure for ScalingFigure {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * (1 + self.others.len() as u32), PANEL_H + TITLE_H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let (top, body) = root.split_vertically(TITLE_H);
        draw_title(&top, &self.title, 22)?;
        let areas = body.split_evenly((1, 1 + self.others.len()));
        draw_boxes(&self.success, &areas[0])?;
        for (p, a) in self.others.iter().zip(&areas[1..]) {
            draw_power(p, a)?;
        }
        Ok(())
    }
}

fn draw_boxes<DB: DrawingBackend>(p: &BoxPanel, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
    let xs: Vec<f64> = p.algos.iter().flat_map(|(_, _, g)| g.iter().map(|g| g.x)).collect();
    let (x0, x1) = finite_range(xs.iter().copied()).unwrap_or((0.0, 1.0));
    let mut distinct: Vec<f64> = xs.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    let step = distinct.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let step = if step.is_finite() && step > 0.0 { step } else { 1.0 };
    let pad = step * 0.6;
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, caption_size(area, &p.title, 17)))
        .margin(12)
        .margin_right(RIGHT_MARGIN)
        .x_label_area_size(38)
        .y_label_area_size(58)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), p.y_range.0..p.y_range.1)
        .drawn()?;
    mesh!(chart, &p.x_desc, &p.y_desc, &|v| format!("{v:.0}"), &|v| format!("{v:.1}"));
    let k = p.algos.len().max(1) as f64;
    let width = step * 0.7 / k;
    for (j, (label, color, groups)) in p.algos.iter().enumerate() {
        let color = *color;
        let offset = (j as f64 - (k - 1.0) / 2.0) * width;
        let mut elements: Vec<DynElement<'static, DB, (f64, f64)>> = Vec::new();
        for g in groups {
            let mut v: Vec<f64> = g.values.iter().copied().filter(|v| v.is_finite()).collect();
            if v.is_empty() {
                continue;
            }
            v.sort_by(f64::total_cmp);
            let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
            let (lo, hi) = (v[0], v[v.len() - 1]);
            let c = g.x + offset;
            let (l, r) = (c - width * 0.4, c + width * 0.4);
            elements.push(Rectangle::new([(l, q1), (r, q3)], color.mix(0.3).filled()).into_dyn());
            elements.push(Rectangle::new([(l, q1), (r, q3)], color.stroke_width(1)).into_dyn());
            elements.push(PathElement::new(vec![(l, med), (r, med)], color.stroke_width(2)).into_dyn());
            elements.push(PathElement::new(vec![(c, q3), (c, hi)], color.stroke_width(1)).into_dyn());
            elements.push(PathElement::new(vec![(c, q1), (c, lo)], color.stroke_width(1)).into_dyn());
            elements.push(
                PathElement::new(vec![(c - width * 0.2, hi), (c + width * 0.2, hi)], color.stroke_width(1)).into_dyn(),
            );
            elements.push(
                PathElement::new(vec![(c - width * 0.2, lo), (c + width * 0.2, lo)], color.stroke_width(1)).into_dyn(),
            );
        }
        chart
            .draw_series(elements)
            .drawn()?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], color.mix(0.5).filled()));
    }
    legend!(chart, SeriesLabelPosition::UpperRight);
    Ok(())
}

fn draw_power<DB: DrawingBackend>(p: &PowerPanel, area: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
    let pts = || p.algos.iter().flat_map(|(_, _, v, _)| v.iter().copied()).filter(|&(x, y, _)| x > 0.0 && y > 0.0);
    let (x0, x1) = finite_range(pts().map(|(x, _, _)| x)).unwrap_or((1.0, 10.0));
    let (y0, y1) = finite_range(pts().flat_map(|(_, y, s)| [y, (y - s).max(y * 0.5), y + s])).unwrap_or((1.0, 10.0));
    let (x0, x1) = (x0 / 1.25, x1 * 1.25);
    let (y0, y1) = (y0 / 1.6, y1 * 1.6);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, caption_size(area, &p.title, 17)))
        .margin(12)
        .margin_right(RIGHT_MARGIN)
        .x_label_area_size(38)
        .y_label_area_size(64)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .drawn()?;
    mesh!(chart, &p.x_desc, &p.y_desc, &|v| significant(*v), &|v| significant(*v));
    for (label, color, points, fit) in &p.algos {
        let color = *color;
        let points: Vec<(f64, f64, f64)> = points.iter().copied().filter(|&(x, y, _)| x > 0.0 && y > 0.0).collect();
        let bars: Vec<PathElement<(f64, f64)>> = points
            .iter()
            .filter(|(_, _, s)| s.is_finite() && *s > 0.0)
            .map(|&(x, y, s)| PathElement::new(vec![(x, (y - s).max(y0)), (x, y + s)], color.stroke_width(1)))
            .collect();
        chart.draw_series(bars).drawn()?;
        chart
            .draw_series(points.iter().map(|&(x, y, _)| Circle::new((x, y), 4, color.filled())))
            .drawn()?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
        if let Some((a, b)) = fit {
            let line: Vec<(f64, f64)> = (0..=40)
                .map(|i| x0 * (x1 / x0).powf(i as f64 / 40.0))
                .map(|x| (x, a * x.powf(*b)))
                .filter(|&(_, y)| y >= y0 && y <= y1)
                .collect();
            chart.draw_series(LineSeries::new(line, color.mix(0.7).stroke_width(1))).drawn()?;
        }
    }
    legend!(chart, SeriesLabelPosition::UpperLeft);
    Ok(())
}

/// A tick label with two significant digits at most, e.g. 0.7, 0.05, 30, 2000.
pub fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (1 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Nothing inked within 2 px of the image's edges, and the title band's ink at least
    /// `TITLE_PAD − 4` px from the left and right edges: a clipped title touches the edge.
    pub(crate) fn assert_fits(fig: &impl Figure, title_h: u32, what: &str) {
        let (w, h, rgb) = render_rgb(fig).unwrap();
        let (x0, x1, y0, y1) = ink_bounds(w, &rgb, 0..h).expect("something is drawn");
        assert!(
            x0 >= 2 && y0 >= 2 && x1 + 3 <= w && y1 + 3 <= h,
            "{what}: ink at the edge {:?} of {w}x{h}",
            (x0, x1, y0, y1)
        );
        let (t0, t1, _, _) = ink_bounds(w, &rgb, 0..title_h).expect("a title");
        let pad = TITLE_PAD - 4;
        assert!(t0 >= pad && t1 + pad < w, "{what}: title spans x {t0}..{t1} of {w}");
    }

    fn series(label: &str, i: usize) -> Series {
        let x: Vec<f64> = (1..=300).map(|b| b as f64 * 100.0).collect();
        let y: Vec<f64> = x.iter().map(|x| (x / 30_000.0 + 0.05 * i as f64).min(1.0)).collect();
        Series {
            label: label.into(),
            color: palette(i),
            band: Some(y.iter().map(|v| (v - 0.05, v + 0.05)).collect()),
            x,
            y,
        }
    }

    fn curves(title: &str, panels: usize) -> CurveFigure {
        let names = ["es-aexp-sync-all (n=10)", "es-exp-er (n=10)", "s2es-q (n=10)", "s2es-h (n=10)", "etl (n=10)"];
        CurveFigure {
            title: title.into(),
            x_desc: "training episodes".into(),
            y_desc: "success rate".into(),
            y_range: Some((0.0, 1.0)),
            legend: SeriesLabelPosition::LowerRight,
            panels: (0..panels)
                .map(|p| Panel {
                    title: format!("16x16, {} tanks, 10 mines", 3 + p),
                    series: names.iter().enumerate().map(|(i, n)| series(n, i)).collect(),
                })
                .collect(),
        }
    }

    #[test]
    fn every_title_and_legend_fits() {
        let long = "Fig. 7: experience replay vs synchronized learning: success rate per 100 episodes";
        assert_fits(&curves(long, 1), TITLE_H, "one panel, long title");
        assert_fits(&curves(&format!("{long} {long}"), 1), TITLE_H, "one panel, two long titles");
        assert_fits(&curves("Success rate per 100 episodes (mean ± std over runs)", 4), TITLE_H, "four panels");
        assert_fits(&curves("Communications per episode", 3), TITLE_H, "three panels");
        let pts = |b: f64| (1..=6).map(|k| (5.0 * k as f64, (5.0 * k as f64).powf(b), 1.0)).collect::<Vec<_>>();
        let power = |title: &str| PowerPanel {
            title: title.into(),
            x_desc: "tanks n".into(),
            y_desc: "seconds".into(),
            algos: vec![
                ("s2es-q (∝ n^1.02)".into(), palette(0), pts(1.0), Some((1.0, 1.0))),
                ("etl (∝ n^2.01)".into(), palette(3), pts(2.0), Some((1.0, 2.0))),
            ],
        };
        let boxes = (1..=6).map(|k| BoxGroup { x: 5.0 * k as f64, values: vec![0.4, 0.5, 0.6] }).collect::<Vec<_>>();
        let scaling = ScalingFigure {
            title: "Scalability on 25x25 with 10 mines".into(),
            success: BoxPanel {
                title: "success rate, last 1000 episodes".into(),
                x_desc: "tanks n".into(),
                y_desc: "success rate".into(),
                y_range: (0.0, 1.0),
                algos: vec![("s2es-q".into(), palette(0), boxes.clone()), ("etl".into(), palette(3), boxes)],
            },
            others: vec![power("wall time per run (log-log)"), power("communications per episode (log-log)")],
        };
        assert_fits(&scaling, TITLE_H, "scalability");
    }

    #[test]
    fn a_title_too_wide_for_one_line_takes_two() {
        // 10 px a character: 40 characters need 400 px, the room is 300 − 2·16.
        let measure = |t: &str, size: u32| t.chars().count() as u32 * 10 * size / 20;
        let text = "aaaa bbbb cccc dddd eeee ffff gggg hhhh";
        let (size, lines) = fit_title(text, 20, 300, 44, measure);
        assert_eq!(lines.len(), 2, "{size} {lines:?}");
        assert!(
            lines.iter().all(|l| measure(l, size) <= 300 - 2 * TITLE_PAD) && 2 * (size * 6 / 5) <= 44,
            "{size} {lines:?}"
        );
        assert_eq!(fit_title("short", 20, 300, 44, measure), (20, vec!["short".to_string()]));
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(significant(0.7000000000000001), "0.7");
        assert_eq!(significant(0.05), "0.05");
        assert_eq!(significant(30.0), "30");
        assert_eq!(significant(2000.0), "2000");
        assert_eq!(significant(1.5), "1.5");
    }
}
