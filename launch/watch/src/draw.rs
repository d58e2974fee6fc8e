//! The screens of `s2es watch`, each a pure function of its model (what was read from the files) and
//! the view (which tank or scenario is chosen, whether help is shown) onto a ratatui `Frame`.

use super::run::{RunModel, Status, block_for};
use super::sweep::SweepModel;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Chart, Clear, Dataset, GraphType, LegendPosition, Paragraph, Row, Table, TableState,
};
use s2es_analysis::runs::{Metric, block_means};
use s2es_analysis::trajectory::{end_name, render_grid, tank_char};
use s2es_common::records::{KINDS, first_last_mean};
use s2es_study::sweep::format_secs;

/// The smallest terminal either view draws in.
pub const MIN_WIDTH: u16 = 80;
pub const MIN_HEIGHT: u16 = 24;

/// What the person chose: the tank (run view) or scenario (sweep view), and whether help is shown.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct View {
    pub selected: usize,
    pub help: bool,
}

const SERIES: [Color; 6] = [Color::Cyan, Color::Yellow, Color::Magenta, Color::Green, Color::Red, Color::Blue];

/// A terminal below the minimum says so, centred, instead of drawing a squeezed view.
fn too_small(f: &mut Frame) -> bool {
    let a = f.area();
    if a.width >= MIN_WIDTH && a.height >= MIN_HEIGHT {
        return false;
    }
    let text = format!("terminal {}x{} is too small: s2es watch needs {MIN_WIDTH}x{MIN_HEIGHT}", a.width, a.height);
    let y = a.height / 2;
    f.render_widget(
        Paragraph::new(text).centered().wrap(ratatui::widgets::Wrap { trim: true }),
        Rect { y, height: a.height - y, ..a },
    );
    true
}

fn keys_line(f: &mut Frame, area: Rect, choose: &str) {
    f.render_widget(Paragraph::new(format!(" q quit   ←/→ {choose}   ? help")).dim(), area);
}

fn help(f: &mut Frame, lines: &[&str]) {
    let a = f.area();
    let (w, h) = (64.min(a.width), (lines.len() as u16 + 2).min(a.height));
    let r = Rect { x: a.x + (a.width - w) / 2, y: a.y + (a.height - h) / 2, width: w, height: h };
    f.render_widget(Clear, r);
    let text: Vec<Line> = lines.iter().map(|l| Line::from(*l)).collect();
    f.render_widget(Paragraph::new(text).block(Block::bordered().title(" help ")), r);
}

/// A line chart of `points` over episodes `0..=x_max`, y from 0 to `y_max`.
/// A legend names the series when `legend`.
fn line_chart<'a>(
    title: String,
    series: Vec<(String, Color, &'a [(f64, f64)])>,
    x_max: f64,
    y_max: f64,
    legend: bool,
) -> Chart<'a> {
    let sets = series
        .into_iter()
        .map(|(name, color, pts)| {
            Dataset::default().name(name).marker(Marker::Braille).graph_type(GraphType::Line).fg(color).data(pts)
        })
        .collect();
    let num = |v: f64| if y_max <= 1.0 { format!("{v:.1}") } else { format!("{v:.0}") };
    Chart::new(sets)
        .block(Block::bordered().title(title))
        .x_axis(Axis::default().bounds([0.0, x_max]).labels(["0".to_string(), format!("{x_max:.0}")]))
        .y_axis(Axis::default().bounds([0.0, y_max]).labels([num(0.0), num(y_max / 2.0), num(y_max)]))
        .legend_position(legend.then_some(LegendPosition::TopLeft))
        .hidden_legend_constraints((Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)))
}

/// The status from `summary.json`, coloured.
fn status_span(s: &Status) -> Span<'static> {
    match s {
        Status::Running { idle_s: Some(t) } if *t >= 10.0 => {
            format!("running (no new episode for {})", format_secs(*t)).yellow()
        }
        Status::Running { .. } => "running".yellow(),
        Status::Complete => "complete".green(),
        Status::Failed(cause) => format!("failed: {cause}").red(),
        Status::Unreadable => "summary.json unreadable".red(),
    }
}

/// `s2es watch DIR` on a run folder.
pub fn draw_run(f: &mut Frame, m: &RunModel, v: &View) {
    if too_small(f) {
        return;
    }
    let table_h = (m.tanks.len() as u16).min(8) + 4;
    let [head, body, table, keys] = Layout::vertical([
        Constraint::Length(3),
        Constraint::Min(8),
        Constraint::Length(table_h),
        Constraint::Length(1),
    ])
    .areas(f.area());
    run_header(f, head, m);
    let size = m.cfg.run.size as u16;
    let field_w = (4 + 3 * size + 2).max(40);
    let fits = body.width >= field_w + 30 && body.height >= size + 4;
    let [charts, field] =
        Layout::horizontal([Constraint::Min(30), Constraint::Length(if fits { field_w } else { 30 })]).areas(body);
    run_charts(f, charts, m);
    if fits {
        minefield(f, field, m, v.selected);
    } else {
        let rows = 3 + size + 4 + table_h + 1;
        let need = format!("the {0}x{0} minefield needs a terminal of {1}x{rows} or more", size, field_w + 30);
        f.render_widget(
            Paragraph::new(need).wrap(ratatui::widgets::Wrap { trim: true }).block(Block::bordered()),
            field,
        );
    }
    tank_table(f, table, m, v.selected);
    keys_line(f, keys, "tank");
    if v.help {
        help(f, &RUN_HELP);
    }
}

const RUN_HELP: [&str; 8] = [
    "q: quit (the run goes on)   ←/→: choose the tank   ?: this help",
    "curves: block means over the episodes so far",
    "minefield: every tank's greedy path (ε = 0) from the latest",
    "  checkpoint on the run's layout, as `s2es show --run` plays it;",
    "  [i] start, T target, * mine, x crashed, (i) timed out",
    "tanks: sent / received / packets over the run, packets by kind;",
    "  SILENT: its traffic log stopped while the world's went on",
    "refreshed every second; nothing is written into the run folder",
];

fn run_header(f: &mut Frame, area: Rect, m: &RunModel) {
    let r = &m.cfg.run;
    let transport = m.cfg.transport.kind.name();
    let first = Line::from(vec![
        Span::from(format!(
            " {} {}x{} tanks={} mines={} seed={} · {transport} · status: ",
            r.algo.name(),
            r.size,
            r.size,
            r.agents,
            r.bombs,
            r.seed
        ))
        .bold(),
        status_span(&m.status),
    ]);
    let rates: Vec<f64> = m.rows.iter().map(|x| x.success_rate).collect();
    let (f500, l500) = first_last_mean(&rates, 500);
    let n = m.rows.len().max(1) as f64;
    let sum = |g: fn(&s2es_common::records::EpisodeRow) -> u64| m.rows.iter().map(g).sum::<u64>();
    let second = format!(
        " episode {}/{} · ε {:.3} · {:.0} steps/s · {}",
        m.rows.len(),
        r.episodes,
        m.epsilon,
        m.steps_per_s,
        m.dir
    );
    let third = format!(
        " success first 500 {f500:.3}, last 500 {l500:.3} · packets/episode {:.2} · tank ends: target {} mine {} collision {} timeout {}",
        sum(|x| x.packets) as f64 / n,
        sum(|x| x.successes as u64),
        sum(|x| x.mines as u64),
        sum(|x| x.collisions as u64),
        sum(|x| x.timeouts as u64),
    );
    f.render_widget(Paragraph::new(vec![first, Line::from(second), Line::from(third)]), area);
}

fn run_charts(f: &mut Frame, area: Rect, m: &RunModel) {
    let block = block_for(m.cfg.run.episodes);
    let x_max = m.cfg.run.episodes as f64;
    let pts = |metric| -> Vec<(f64, f64)> {
        block_means(&m.rows, block, metric).into_iter().map(|(b, v)| ((b * block) as f64, v)).collect()
    };
    let (success, packets) = (pts(Metric::SuccessRate), pts(Metric::Packets));
    let last = |p: &[(f64, f64)]| p.last().map_or("-".to_string(), |v| format!("{:.3}", v.1));
    let [top, bottom] = Layout::vertical([Constraint::Fill(1), Constraint::Fill(1)]).areas(area);
    let t = format!(" success rate, blocks of {block} episodes: last {} ", last(&success));
    f.render_widget(line_chart(t, vec![("success".into(), SERIES[0], &success)], x_max, 1.0, false), top);
    let y_max = packets.iter().map(|p| p.1).fold(0.0f64, f64::max).max(1.0) * 1.1;
    let t = format!(" packets per episode, blocks of {block}: last {} ", last(&packets));
    f.render_widget(line_chart(t, vec![("packets".into(), SERIES[1], &packets)], x_max, y_max, false), bottom);
}

/// The grid of the latest greedy episode, the chosen tank's cells highlighted.
fn minefield(f: &mut Frame, area: Rect, m: &RunModel, selected: usize) {
    let Some(g) = &m.greedy else {
        let why = m.greedy_error.clone().unwrap_or_else(|| "no checkpoint saved yet".into());
        f.render_widget(Paragraph::new(why).block(Block::bordered().title(" minefield ")), area);
        return;
    };
    let t = &g.trajectory;
    let mark = tank_char(selected);
    let mut lines: Vec<Line> = render_grid(t)
        .lines()
        .take(t.params.size as usize + 1)
        .enumerate()
        .map(|(y, l)| {
            let (labels, cells) = l.split_at(4.min(l.len()));
            let mut spans = vec![Span::from(labels.to_string()).dim()];
            spans.extend(cells.chars().map(|c| match c {
                _ if y == 0 => Span::from(c.to_string()).dim(),
                c if c == mark => Span::from(c.to_string()).bold().fg(Color::Yellow),
                '*' => Span::from("*").fg(Color::Red),
                'T' => Span::from("T").bold().fg(Color::Green),
                c => Span::from(c.to_string()),
            }));
            Line::from(spans)
        })
        .collect();
    lines.push(Line::from("[i] start T target * mine xi crash (i) timeout").dim());
    lines.push(Line::from(format!(
        "{}/{} tanks reached the target in {} steps",
        t.successes(),
        t.paths.len(),
        t.steps
    )));
    for (i, (end, step)) in t.ends.iter().enumerate() {
        let line = Line::from(format!("tank {}: {} at step {step}", tank_char(i), end_name(*end)));
        lines.push(if i == selected { line.bold().fg(Color::Yellow) } else { line });
    }
    let title = format!(" greedy paths after episode {} ", g.episode);
    f.render_widget(Paragraph::new(lines).block(Block::bordered().title(title)), area);
}

fn tank_table(f: &mut Frame, area: Rect, m: &RunModel, selected: usize) {
    let [table, detail] = Layout::vertical([Constraint::Min(3), Constraint::Length(1)]).areas(area);
    let mut header = vec!["tank", "sent", "received", "packets"];
    header.extend(KINDS.iter().map(|(_, name)| &name[..3]));
    header.extend(["last episode", "greedy end", ""]);
    let rows = m.tanks.iter().enumerate().map(|(i, t)| {
        let mut cells =
            vec![tank_char(i).to_string(), t.sent().to_string(), t.received().to_string(), t.packets().to_string()];
        cells.extend(t.kinds.iter().map(|k| k.packets.to_string()));
        cells.push(t.last_episode.map_or("-".into(), |e| e.to_string()));
        cells.push(m.greedy.as_ref().map_or("-".into(), |g| end_name(g.trajectory.ends[i].0).to_string()));
        cells.push(match (t.silent, t.last_episode) {
            (true, None) => "SILENT: no rows".into(),
            (true, Some(_)) => "SILENT: stopped".into(),
            _ => String::new(),
        });
        let row = Row::new(cells);
        if t.silent { row.fg(Color::Red) } else { row }
    });
    let mut widths = vec![Constraint::Length(5), Constraint::Length(8), Constraint::Length(8), Constraint::Length(8)];
    widths.extend([Constraint::Length(6); KINDS.len()]);
    widths.extend([Constraint::Length(12), Constraint::Length(19), Constraint::Fill(1)]);
    let title = " tanks (packets by kind: augmented, regular, inquiry, answer, episode) ";
    let w = Table::new(rows, widths)
        .header(Row::new(header).bold())
        .row_highlight_style(Style::new().add_modifier(Modifier::REVERSED))
        .block(Block::bordered().title(title));
    let mut state = TableState::default().with_selected(Some(selected.min(m.tanks.len().saturating_sub(1))));
    f.render_stateful_widget(w, table, &mut state);
    f.render_widget(Paragraph::new(tank_detail(m, selected)), detail);
}

/// One line on the chosen tank: its coordination and each knowledge kind it used.
fn tank_detail(m: &RunModel, i: usize) -> String {
    let Some(t) = m.tanks.get(i) else { return String::new() };
    let mut s = format!(" tank {}: coordination sent {} received {}", tank_char(i), t.coord_sent, t.coord_received);
    for ((_, name), k) in KINDS.iter().zip(&t.kinds).filter(|(_, k)| k.sent + k.received > 0) {
        s.push_str(&format!(
            " · {name}: {} sends, {} packets, {} deliveries, {} received",
            k.sent, k.packets, k.deliveries, k.received
        ));
    }
    s
}

const SWEEP_HELP: [&str; 6] = [
    "q: quit (the sweep goes on)   ←/→: choose the scenario   ?: help",
    "curves: mean success rate per method over its complete runs",
    "  (blocks of episodes, as `s2es report` averages them)",
    "running: episodes done of planned, episodes per second",
    "ETA: until the runs under way end; runs not started yet are",
    "  not in the folder, so not counted",
];

/// `s2es watch SWEEPDIR` on a folder of runs.
pub fn draw_sweep(f: &mut Frame, m: &SweepModel, v: &View) {
    if too_small(f) {
        return;
    }
    let [head, body, keys] =
        Layout::vertical([Constraint::Length(2), Constraint::Min(8), Constraint::Length(1)]).areas(f.area());
    let (running, failed) = (m.running().count(), m.failed().count());
    let eta = match (running, m.eta_s()) {
        (0, _) => "none under way".to_string(),
        (_, Some(s)) => format!("{} for the runs under way", format_secs(s)),
        (_, None) => "not known yet".to_string(),
    };
    let head_text = vec![
        Line::from(format!(" {}", m.dir)).bold(),
        Line::from(vec![
            Span::from(format!(" {} complete", m.complete)).green(),
            Span::from(format!(" · {running} running")).yellow(),
            Span::from(format!(" · {failed} failed")).red(),
            Span::from(format!(" · ETA {eta}")),
        ]),
    ];
    f.render_widget(Paragraph::new(head_text), head);
    let [chart, list] = Layout::horizontal([Constraint::Fill(3), Constraint::Fill(2)]).areas(body);
    sweep_chart(f, chart, m, v.selected);
    sweep_list(f, list, m);
    keys_line(f, keys, "scenario");
    if v.help {
        help(f, &SWEEP_HELP);
    }
}

fn sweep_chart(f: &mut Frame, area: Rect, m: &SweepModel, selected: usize) {
    let Some((scenario, curves)) = m.curves.get(selected.min(m.curves.len().saturating_sub(1))) else {
        let p = Paragraph::new("no complete run yet").block(Block::bordered().title(" mean success rate "));
        f.render_widget(p, area);
        return;
    };
    let x_max = curves.iter().flat_map(|c| c.points.last()).map(|p| p.0).fold(0.0f64, f64::max).max(1.0);
    let series = curves
        .iter()
        .enumerate()
        .map(|(i, c)| (format!("{} (n={})", c.method, c.runs), SERIES[i % SERIES.len()], c.points.as_slice()))
        .collect();
    let title = format!(
        " mean success rate on {} (scenario {}/{}), blocks of {} ",
        scenario.title(),
        selected.min(m.curves.len() - 1) + 1,
        m.curves.len(),
        m.block
    );
    f.render_widget(line_chart(title, series, x_max, 1.0, true), area);
}

fn sweep_list(f: &mut Frame, area: Rect, m: &SweepModel) {
    let mut lines: Vec<Line> = Vec::new();
    for r in m.running() {
        lines.push(Line::from(format!("{}  {}/{}  {:.1} ep/s", r.name, r.done, r.planned, r.rate)).yellow());
    }
    for r in m.failed() {
        lines.push(Line::from(format!("{}: {}", r.name, r.failed.as_deref().unwrap_or(""))).red());
    }
    if lines.is_empty() {
        lines.push(Line::from("no run running or failed").dim());
    }
    let p = Paragraph::new(lines).wrap(ratatui::widgets::Wrap { trim: false });
    f.render_widget(p.block(Block::bordered().title(" running and failed runs ")), area);
}
