//! `s2es show --run DIR --episode K`: every tank's saved policy of checkpoint K plays one greedy
//! episode (ε = 0) on a seeded layout, with the minefield rules of `world::minefield` and the
//! networks' own Q values; the tanks' paths are drawn as ASCII and as PNG, like the paper's Fig. 4.

use crate::plot::{Drawn, FONT, Figure, PlotError, palette};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use s2es_agent::checkpoint::{checkpoint_path, decode_network};
use s2es_agent::learner::max_valid;
use s2es_agent::network::Network;
use s2es_common::config::build::from_toml;
use s2es_common::config::derive_seed;
use s2es_common::files;
use s2es_common::{Config, EndKind, N_ACTIONS, Role, is_valid};
use s2es_world::layout::ACTION_NAMES;
use s2es_world::minefield::{self, Params, Sensing, State};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Why the policies of a run cannot be shown.
#[derive(Debug, thiserror::Error)]
pub enum ShowError {
    #[error("cannot read {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("{run} has no checkpoint of episode {episode} (saved: {saved})")]
    NoCheckpoint { run: String, episode: u32, saved: String },
    #[error("{path}: not a network checkpoint: {reason}")]
    Corrupt { path: String, reason: String },
    #[error("{0}")]
    Plot(#[from] PlotError),
}

/// The configuration a run was made with.
pub fn run_config(run: &Path) -> Result<Config, ShowError> {
    let path = run.join(files::CONFIG);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ShowError::Read { path: path.display().to_string(), reason: e.to_string() })?;
    from_toml(&text, &path.display().to_string())
        .map_err(|e| ShowError::Read { path: path.display().to_string(), reason: e.to_string() })
}

/// The episodes tank 0 of a run has checkpoints of, sorted.
pub fn saved_episodes(run: &Path) -> Vec<u32> {
    let dir = checkpoint_path(run, 0, 0).parent().map(Path::to_path_buf).unwrap_or_default();
    let mut k: Vec<u32> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.strip_prefix("episode_")?.strip_suffix(".bin")?.parse().ok())
        .collect();
    k.sort_unstable();
    k
}

/// Tank `agent`'s network after `episode` training episodes.
pub fn load_network(run: &Path, agent: usize, episode: u32) -> Result<Network, ShowError> {
    let path = checkpoint_path(run, agent, episode);
    let bytes = std::fs::read(&path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            let saved = saved_episodes(run);
            ShowError::NoCheckpoint {
                run: run.display().to_string(),
                episode,
                saved: if saved.is_empty() {
                    "none".into()
                } else {
                    saved.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
                },
            }
        } else {
            ShowError::Read { path: path.display().to_string(), reason: e.to_string() }
        }
    })?;
    decode_network(&bytes).map_err(|reason| ShowError::Corrupt { path: path.display().to_string(), reason })
}

/// Every tank's network of checkpoint `episode`.
pub fn load_policies(run: &Path, cfg: &Config, episode: u32) -> Result<Vec<Network>, ShowError> {
    (0..cfg.run.agents as usize).map(|i| load_network(run, i, episode)).collect()
}

/// The greedy valid action (ε = 0): the highest Q among valid actions, the lowest index on a tie.
pub fn greedy_action(net: &Network, s: &Sensing) -> u8 {
    let q = net.q_values(&s.obs);
    let best = max_valid(&q, s.valid);
    (0..N_ACTIONS).find(|&a| is_valid(s.valid, a) && q[a] == best).expect("a valid action") as u8
}

/// One greedy episode: the layout it started from and every tank's path and end.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub params: Params,
    pub start: State,
    /// Cells each tank stood on, from its start, one per step it was active.
    pub paths: Vec<Vec<(i32, i32)>>,
    /// Actions each tank took.
    pub actions: Vec<Vec<u8>>,
    /// How and at which step (1-based) each tank's episode ended.
    pub ends: Vec<(EndKind, u32)>,
    pub steps: u32,
}

impl Trajectory {
    pub fn successes(&self) -> usize {
        self.ends.iter().filter(|(e, _)| *e == EndKind::Success).count()
    }
}

/// The layout of seed `seed`: the first episode's layout of a run with that seed (the world seeds
/// its stream the same way).
pub fn layout(params: &Params, seed: u64) -> State {
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, Role::World));
    minefield::reset(params, &mut rng)
}

/// Play one episode with every tank acting greedily on its own network.
pub fn play(params: &Params, nets: &[Network], start: State) -> Trajectory {
    let mut s = start.clone();
    let n = s.tanks.len();
    let mut paths: Vec<Vec<(i32, i32)>> = s.tanks.iter().map(|t| vec![(t.x, t.y)]).collect();
    let mut actions = vec![Vec::new(); n];
    let mut ends = vec![(EndKind::Timeout, params.max_steps); n];
    let mut sensed = Vec::with_capacity(n);
    loop {
        minefield::sense(params, &mut s, &mut sensed);
        let joint: Vec<Option<u8>> =
            sensed.iter().zip(nets).map(|(sn, net)| sn.as_ref().map(|sn| greedy_action(net, sn))).collect();
        let result = minefield::step(params, &mut s, &joint);
        for i in 0..n {
            if let Some(a) = joint[i] {
                actions[i].push(a);
                paths[i].push((s.tanks[i].x, s.tanks[i].y));
            }
            if let Some(o) = result.outcomes[i] {
                if o.end != EndKind::None {
                    ends[i] = (o.end, s.step);
                }
            }
        }
        if result.episode_over {
            break;
        }
    }
    Trajectory { params: params.clone(), start, paths, actions, ends, steps: s.step }
}

/// One character per tank id: 0-9, then a-z, then A-Z.
pub fn tank_char(i: usize) -> char {
    const C: &[u8] = b"0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ";
    C.get(i).map_or('?', |&c| c as char)
}

pub fn end_name(e: EndKind) -> &'static str {
    match e {
        EndKind::Success => "reached the target",
        EndKind::Mine => "hit a mine",
        EndKind::Collision => "collided",
        EndKind::Timeout => "timed out",
        EndKind::None => "still active",
    }
}

/// The grid with every tank's path, then one line per tank.
pub fn render_ascii(t: &Trajectory) -> String {
    let mut out = render_grid(t);
    for (i, path) in t.paths.iter().enumerate() {
        let (end, step) = t.ends[i];
        let acts: Vec<&str> = t.actions[i].iter().map(|&a| ACTION_NAMES[a as usize]).collect();
        let _ = writeln!(
            out,
            "tank {}: from ({}, {}) {} at step {step}; actions {}",
            tank_char(i),
            path[0].0,
            path[0].1,
            end_name(end),
            acts.join(" ")
        );
    }
    let _ = writeln!(out, "{}/{} tanks reached the target in {} steps", t.successes(), t.paths.len(), t.steps);
    out
}

/// The grid with every tank's path (a header line of column numbers, one line per row) and the
/// legend line.
pub fn render_grid(t: &Trajectory) -> String {
    let size = t.params.size as usize;
    // Three characters a cell: " . " empty, " * " mine, " T " target, " i " tank i passed,
    // " + " several tanks passed, "[i]" tank i started, "xi " tank i crashed here, "(i)" timed out here.
    let mut cells = vec![[' ', '.', ' ']; size * size];
    let at = |x: i32, y: i32| y as usize * size + x as usize;
    for &(x, y) in &t.start.mines {
        cells[at(x, y)] = [' ', '*', ' '];
    }
    let mut visitors: Vec<Option<usize>> = vec![None; size * size];
    for (i, path) in t.paths.iter().enumerate() {
        for &(x, y) in &path[1..] {
            let c = at(x, y);
            if t.start.mines.contains(&(x, y)) || (x, y) == t.start.target {
                continue;
            }
            cells[c] = match visitors[c] {
                Some(j) if j != i => [' ', '+', ' '],
                _ => [' ', tank_char(i), ' '],
            };
            visitors[c] = Some(i);
        }
    }
    let (tx, ty) = t.start.target;
    cells[at(tx, ty)] = [' ', 'T', ' '];
    for (i, path) in t.paths.iter().enumerate() {
        let &(x, y) = path.last().expect("a start");
        match t.ends[i].0 {
            EndKind::Mine | EndKind::Collision => cells[at(x, y)] = ['x', tank_char(i), ' '],
            EndKind::Timeout => cells[at(x, y)] = ['(', tank_char(i), ')'],
            _ => {}
        }
    }
    for (i, path) in t.paths.iter().enumerate() {
        let (x, y) = path[0];
        cells[at(x, y)] = ['[', tank_char(i), ']'];
    }
    let mut out = String::new();
    out.push_str("    ");
    for x in 0..size {
        let _ = write!(out, "{:^3}", x % 100);
    }
    out.push('\n');
    for y in 0..size {
        let _ = write!(out, "{y:>3} ");
        for x in 0..size {
            out.extend(cells[at(x as i32, y as i32)]);
        }
        out.truncate(out.trim_end().len());
        out.push('\n');
    }
    out.push_str(
        "legend: [i] start of tank i, i its path (+ several tanks), T target, * mine, xi crashed, (i) timed out\n",
    );
    out
}

/// The trajectories as a figure: grid, mines, target, one coloured path per tank.
pub struct TrajectoryFigure<'a> {
    pub title: String,
    pub t: &'a Trajectory,
}

const CELL: u32 = 34;
const MARGIN: u32 = 40;
const LEGEND_W: u32 = 230;

impl Figure for TrajectoryFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let side = CELL * self.t.params.size as u32 + 2 * MARGIN;
        (side + LEGEND_W, side + 30)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let t = self.t;
        let size = t.params.size;
        let (top, body) = root.split_vertically(40);
        crate::plot::draw_title(&top, &self.title, 15)?;
        let c = CELL as i32;
        let m = MARGIN as i32;
        let center = |x: i32, y: i32| (m + x * c + c / 2, m + y * c + c / 2 - 10);
        let grey = RGBColor(215, 215, 215);
        for k in 0..=size {
            body.draw(&PathElement::new(
                vec![(m + k * c, m - 10), (m + k * c, m + size * c - 10)],
                grey.stroke_width(1),
            ))
            .drawn()?;
            body.draw(&PathElement::new(
                vec![(m, m + k * c - 10), (m + size * c, m + k * c - 10)],
                grey.stroke_width(1),
            ))
            .drawn()?;
        }
        for k in (0..size).step_by(if size > 20 { 5 } else { 2 }) {
            let (x, _) = center(k, 0);
            body.draw(&Text::new(k.to_string(), (x - 4, m - 30), (FONT, 12))).drawn()?;
            let (_, y) = center(0, k);
            body.draw(&Text::new(k.to_string(), (m - 24, y - 6), (FONT, 12))).drawn()?;
        }
        for &(x, y) in &t.start.mines {
            body.draw(&Circle::new(center(x, y), c / 3, BLACK.filled())).drawn()?;
        }
        let (tx, ty) = center(t.start.target.0, t.start.target.1);
        body.draw(&Rectangle::new(
            [(tx - c / 2 + 3, ty - c / 2 + 3), (tx + c / 2 - 3, ty + c / 2 - 3)],
            RGBColor(230, 30, 30).filled(),
        ))
        .drawn()?;
        fn centered(size: u32, color: &'static RGBColor) -> TextStyle<'static> {
            TextStyle::from((FONT, size).into_font()).color(color).pos(Pos::new(HPos::Center, VPos::Center))
        }
        body.draw(&Text::new("T", (tx, ty), centered(16, &WHITE))).drawn()?;
        let n = t.paths.len();
        for (i, path) in t.paths.iter().enumerate() {
            let color = palette(i);
            // A small per-tank offset keeps overlapping paths apart.
            let off = ((i as i32 % 5) - 2) * 2;
            let pts: Vec<(i32, i32)> =
                path.iter().map(|&(x, y)| center(x, y)).map(|(x, y)| (x + off, y + off)).collect();
            body.draw(&PathElement::new(pts.clone(), color.stroke_width(3))).drawn()?;
            let start = pts[0];
            body.draw(&Circle::new(start, 9, color.filled())).drawn()?;
            body.draw(&Text::new(tank_char(i).to_string(), start, centered(13, &WHITE))).drawn()?;
            let end = *pts.last().expect("a start");
            match t.ends[i].0 {
                EndKind::Mine | EndKind::Collision => {
                    let d = 7;
                    body.draw(&PathElement::new(
                        vec![(end.0 - d, end.1 - d), (end.0 + d, end.1 + d)],
                        color.stroke_width(3),
                    ))
                    .drawn()?;
                    body.draw(&PathElement::new(
                        vec![(end.0 - d, end.1 + d), (end.0 + d, end.1 - d)],
                        color.stroke_width(3),
                    ))
                    .drawn()?;
                }
                EndKind::Timeout => {
                    body.draw(&Rectangle::new([(end.0 - 5, end.1 - 5), (end.0 + 5, end.1 + 5)], color.stroke_width(2)))
                        .drawn()?;
                }
                _ => {}
            }
        }
        // Legend: one line per tank (at most as many as fit).
        let lx = m + size * c + 20;
        let fit = ((size * c) / 18).max(1) as usize;
        for (i, (end, step)) in t.ends.iter().enumerate().take(fit) {
            let y = m + i as i32 * 18;
            body.draw(&Rectangle::new([(lx, y), (lx + 12, y + 12)], palette(i).filled())).drawn()?;
            let text = format!("tank {}: {} ({step})", tank_char(i), end_name(*end));
            body.draw(&Text::new(text, (lx + 18, y - 1), (FONT, 13))).drawn()?;
        }
        if n > fit {
            body.draw(&Text::new(format!("… {} more", n - fit), (lx, m + fit as i32 * 18), (FONT, 13))).drawn()?;
        }
        let ly = m + size * c + 2;
        body.draw(&Text::new("● start   ✕ crash   □ timeout   ■ T target   ● black: mine", (m, ly), (FONT, 13)))
            .drawn()?;
        Ok(())
    }
}

/// The ASCII rendering of checkpoint `episode` of `run`; also the PNG when `png` is given.
pub fn show(run: &Path, episode: u32, seed: Option<u64>, png: Option<&Path>) -> Result<String, ShowError> {
    let cfg = run_config(run)?;
    let nets = load_policies(run, &cfg, episode)?;
    let params = Params::from_config(&cfg);
    let seed = seed.unwrap_or(cfg.run.seed);
    let t = play(&params, &nets, layout(&params, seed));
    let name = run_name(run);
    let title = format!(
        "{name}: greedy policies after {episode} episodes, layout seed {seed}: {}/{} reached the target",
        t.successes(),
        t.paths.len()
    );
    let mut out = format!("{title}\n{}", render_ascii(&t));
    if let Some(path) = png {
        crate::plot::save_png(&TrajectoryFigure { title, t: &t }, path)?;
        let _ = writeln!(out, "figure: {}", path.display());
    }
    Ok(out)
}

/// `<algorithm>__<scenario>/seed_<k>` for a sweep's run folder, else the folder's name.
fn run_name(run: &Path) -> String {
    let canon = std::fs::canonicalize(run).unwrap_or_else(|_| PathBuf::from(run));
    let parts: Vec<String> =
        canon.components().rev().take(2).map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    match parts.as_slice() {
        [seed, group] if seed.starts_with("seed_") => format!("{group}/{seed}"),
        [last, ..] => last.clone(),
        [] => run.display().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::config::build::ConfigBuilder;

    #[test]
    fn a_greedy_episode_follows_the_rules() {
        let mut b = ConfigBuilder::new();
        b.set("run.agents=4").unwrap();
        let cfg = b.build().unwrap();
        let params = Params::from_config(&cfg);
        let nets: Vec<Network> = (0..4).map(|i| s2es_agent::learner::Learner::new(&cfg, i).network().clone()).collect();
        let t = play(&params, &nets, layout(&params, 3));
        assert_eq!(t.start, layout(&params, 3), "a seed fixes the layout");
        for (i, p) in t.paths.iter().enumerate() {
            assert_eq!(p.len(), t.actions[i].len() + 1);
            for w in p.windows(2) {
                assert!(
                    (w[0].0 - w[1].0).abs() <= 1 && (w[0].1 - w[1].1).abs() <= 1 && w[0] != w[1],
                    "one cell a step"
                );
            }
            assert!(t.ends[i].1 <= params.max_steps);
        }
        let again = play(&params, &nets, layout(&params, 3));
        assert_eq!(again.paths, t.paths, "greedy play is deterministic");
        let text = render_ascii(&t);
        assert!(text.contains("[0]") && text.contains(" T "), "{text}");
    }

    #[test]
    fn the_trajectory_figure_fits_its_title() {
        let cfg = ConfigBuilder::new().build().unwrap();
        let params = Params::from_config(&cfg);
        let nets: Vec<Network> = (0..3).map(|i| s2es_agent::learner::Learner::new(&cfg, i).network().clone()).collect();
        let t = play(&params, &nets, layout(&params, 1));
        let title =
            "s2es-q__16x16_a3_b5/seed_1 after 30000 episodes, layout of seed 1: 2/3 tanks reached the target".into();
        crate::plot::tests::assert_fits(&TrajectoryFigure { title, t: &t }, 40, "trajectory");
    }
}
