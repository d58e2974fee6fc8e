//! Layout files (a minefield state as JSON, the shape of a conformance case) and human-readable
//! renderings of a state with what each tank senses, for `s2es show`.

use crate::minefield::{self, BEARING, Params, Sensing, State, Status, TANK_SONAR, Tank};
use s2es_common::config::{MAX_AGENTS, RewardMode};
use s2es_common::{Config, N_ACTIONS};
use serde::de::IgnoredAny;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::collections::HashSet;
use std::fmt::Write;

/// Largest grid side a layout may have (as `Config::validate` allows for runs).
pub const MAX_SIZE: i64 = 1024;

/// Action names, by action index (§3).
pub const ACTION_NAMES: [&str; N_ACTIONS] = ["L", "LF", "F", "RF", "R"];
/// Absolute heading names, by heading (§1).
pub const HEADING_NAMES: [&str; 8] = ["N", "NE", "E", "SE", "S", "SW", "W", "NW"];
/// Relative bearing names, by one-hot index (§2).
pub const BEARING_NAMES: [&str; 8] =
    ["front", "front-right", "right", "back-right", "back", "back-left", "left", "front-left"];

/// Why a layout cannot be a minefield state; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// Not JSON, or not the layout shape (missing field, wrong type, unknown field).
    #[error("layout: {0}")]
    Json(#[from] serde_json::Error),
    #[error("layout: size {0} is outside 2..={MAX_SIZE}")]
    Size(i64),
    #[error("layout: {0} tanks; a layout holds 1..={MAX_AGENTS}, as a run does")]
    Tanks(usize),
    #[error("layout: {what} at ({x}, {y}) is off the {size}x{size} grid")]
    OffGrid { what: String, x: i64, y: i64, size: i64 },
    #[error("layout: tank {tank} has heading {heading}; headings are 0..=7")]
    Heading { tank: usize, heading: i64 },
    #[error("layout: tank {tank} has unknown status `{status}` (known: active, crashed, done, timeout)")]
    Status { tank: usize, status: String },
    #[error("layout: tanks {first} and {second} share cell ({x}, {y}); only crashed tanks may share a cell")]
    SharedCell { first: usize, second: usize, x: i32, y: i32 },
    #[error("layout: crashed tank {tank} at ({x}, {y}) has neither a mine nor another crashed tank on its cell")]
    CrashWithoutCause { tank: usize, x: i32, y: i32 },
    #[error("layout: {status} tank {tank} stands on the mine at ({x}, {y})")]
    TankOnMine { tank: usize, status: &'static str, x: i32, y: i32 },
    #[error("layout: {status} tank {tank} stands on the target; only done tanks may")]
    TankOnTarget { tank: usize, status: &'static str },
    #[error("layout: done tank {tank} at ({x}, {y}) is not on the target; a done tank is reported on the target cell")]
    DoneOffTarget { tank: usize, x: i32, y: i32 },
    #[error("layout: mine on the target at ({x}, {y})")]
    MineOnTarget { x: i32, y: i32 },
    #[error("layout: two mines at ({x}, {y})")]
    DuplicateMine { x: i32, y: i32 },
    #[error("layout: gamma {0} is outside [0, 1)")]
    Gamma(f64),
    #[error("layout: max_steps must be at least 1")]
    MaxSteps,
    #[error("layout: elapsed_steps {elapsed} leaves no step of max_steps {max_steps} for the active tanks")]
    Elapsed { elapsed: u32, max_steps: u32 },
}

/// The file as written; numbers are read wide so range mistakes get a layout error, not a parse error.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LayoutFile {
    size: i64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    max_steps: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    crashed_visible: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reward: Option<RewardMode>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gamma: Option<f64>,
    /// Steps already taken in the episode (a mid-episode state), default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    elapsed_steps: Option<u32>,
    tanks: Vec<TankEntry>,
    target: (i64, i64),
    mines: Vec<(i64, i64)>,
    // The other fields of a conformance case, accepted so a case can be shown as it is.
    #[serde(rename = "name", default, skip_serializing)]
    _name: Option<IgnoredAny>,
    #[serde(rename = "note", default, skip_serializing)]
    _note: Option<IgnoredAny>,
    #[serde(rename = "expect", default, skip_serializing)]
    _expect: Option<IgnoredAny>,
    #[serde(rename = "step", default, skip_serializing)]
    _step: Option<IgnoredAny>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TankEntry {
    x: i64,
    y: i64,
    heading: i64,
    status: String,
}

/// A tank status as layout files and `s2es show` spell it.
pub fn status_name(s: Status) -> &'static str {
    match s {
        Status::Active => "active",
        Status::Crashed => "crashed",
        Status::Done => "done",
        Status::TimedOut => "timeout",
    }
}

fn parse_status(s: &str) -> Option<Status> {
    [Status::Active, Status::Crashed, Status::Done, Status::TimedOut].into_iter().find(|&st| status_name(st) == s)
}

/// Reads a layout. Absent settings take the spec defaults (those of `Config::default()` on this
/// grid); `agents` and `bombs` are the counts of tanks and mines in the file.
pub fn read_layout(text: &str) -> Result<(Params, State), LayoutError> {
    let f: LayoutFile = serde_json::from_str(text)?;
    if !(2..=MAX_SIZE).contains(&f.size) {
        return Err(LayoutError::Size(f.size));
    }
    // Bounded like a run's tanks, so a rendering (one block per tank) stays of a readable size.
    if f.tanks.is_empty() || f.tanks.len() > MAX_AGENTS as usize {
        return Err(LayoutError::Tanks(f.tanks.len()));
    }
    let mut cfg = Config::default();
    cfg.run.size = f.size as u32;
    let defaults = Params::from_config(&cfg);
    let p = Params {
        size: f.size as i32,
        agents: f.tanks.len(),
        bombs: f.mines.len(),
        max_steps: f.max_steps.unwrap_or(defaults.max_steps),
        crashed_visible: f.crashed_visible.unwrap_or(defaults.crashed_visible),
        reward: f.reward.unwrap_or(defaults.reward),
        gamma: f.gamma.unwrap_or(defaults.gamma),
    };
    let cell = |what: &dyn Fn() -> String, (x, y): (i64, i64)| {
        if (0..f.size).contains(&x) && (0..f.size).contains(&y) {
            Ok((x as i32, y as i32))
        } else {
            Err(LayoutError::OffGrid { what: what(), x, y, size: f.size })
        }
    };
    let mut tanks = Vec::with_capacity(f.tanks.len());
    for (i, t) in f.tanks.iter().enumerate() {
        let (x, y) = cell(&|| format!("tank {i}"), (t.x, t.y))?;
        if !(0..8).contains(&t.heading) {
            return Err(LayoutError::Heading { tank: i, heading: t.heading });
        }
        let status =
            parse_status(&t.status).ok_or_else(|| LayoutError::Status { tank: i, status: t.status.clone() })?;
        tanks.push(Tank { x, y, heading: t.heading as u8, status });
    }
    let target = cell(&|| "target".to_string(), f.target)?;
    let mines = f.mines.iter().enumerate().map(|(i, &m)| cell(&|| format!("mine {i}"), m)).collect::<Result<_, _>>()?;
    let s = build_state(&p, tanks, target, mines, f.elapsed_steps.unwrap_or(0))?;
    Ok((p, s))
}

/// A state from explicit parts, checked against the rules a reachable state obeys (§1, §4): what
/// [`minefield::from_layout`] assumes. `p.agents` and `p.bombs` are not compared with the parts.
pub fn build_state(
    p: &Params,
    tanks: Vec<Tank>,
    target: (i32, i32),
    mines: Vec<(i32, i32)>,
    elapsed: u32,
) -> Result<State, LayoutError> {
    let size = p.size as i64;
    if !(2..=MAX_SIZE).contains(&size) {
        return Err(LayoutError::Size(size));
    }
    if !(0.0..1.0).contains(&p.gamma) {
        return Err(LayoutError::Gamma(p.gamma));
    }
    if p.max_steps == 0 {
        return Err(LayoutError::MaxSteps);
    }
    let inside = |(x, y): (i32, i32)| (0..p.size).contains(&x) && (0..p.size).contains(&y);
    let off = |what: String, (x, y): (i32, i32)| LayoutError::OffGrid { what, x: x as i64, y: y as i64, size };
    if !inside(target) {
        return Err(off("target".into(), target));
    }
    let mut mine_cells = HashSet::with_capacity(mines.len());
    for (i, &(x, y)) in mines.iter().enumerate() {
        if !inside((x, y)) {
            return Err(off(format!("mine {i}"), (x, y)));
        }
        if (x, y) == target {
            return Err(LayoutError::MineOnTarget { x, y });
        }
        if !mine_cells.insert((x, y)) {
            return Err(LayoutError::DuplicateMine { x, y });
        }
    }
    for (i, t) in tanks.iter().enumerate() {
        let (xy, status) = ((t.x, t.y), status_name(t.status));
        if !inside(xy) {
            return Err(off(format!("tank {i}"), xy));
        }
        if t.heading > 7 {
            return Err(LayoutError::Heading { tank: i, heading: t.heading as i64 });
        }
        match t.status {
            Status::Done if xy != target => return Err(LayoutError::DoneOffTarget { tank: i, x: t.x, y: t.y }),
            Status::Done => continue,
            _ if xy == target => return Err(LayoutError::TankOnTarget { tank: i, status }),
            Status::Active | Status::TimedOut if mine_cells.contains(&xy) => {
                return Err(LayoutError::TankOnMine { tank: i, status, x: t.x, y: t.y });
            }
            _ => {}
        }
        let mut crashed_with = false;
        for (j, u) in tanks.iter().enumerate().filter(|(j, u)| *j != i && u.status != Status::Done) {
            if (u.x, u.y) != xy {
                continue;
            }
            if t.status != Status::Crashed || u.status != Status::Crashed {
                return Err(LayoutError::SharedCell { first: i.min(j), second: i.max(j), x: t.x, y: t.y });
            }
            crashed_with = true;
        }
        if t.status == Status::Crashed && !crashed_with && !mine_cells.contains(&xy) {
            return Err(LayoutError::CrashWithoutCause { tank: i, x: t.x, y: t.y });
        }
    }
    if elapsed >= p.max_steps && tanks.iter().any(|t| t.status == Status::Active) {
        return Err(LayoutError::Elapsed { elapsed, max_steps: p.max_steps });
    }
    Ok(minefield::from_layout(p, tanks, target, mines, elapsed))
}

/// The state as a layout file that [`read_layout`] reads back to the same `Params` and `State`.
pub fn write_layout(p: &Params, s: &State) -> String {
    let f = LayoutFile {
        size: p.size as i64,
        max_steps: Some(p.max_steps),
        crashed_visible: Some(p.crashed_visible),
        reward: Some(p.reward),
        gamma: Some(p.gamma),
        elapsed_steps: Some(s.step),
        tanks: s
            .tanks
            .iter()
            .map(|t| TankEntry {
                x: t.x as i64,
                y: t.y as i64,
                heading: t.heading as i64,
                status: status_name(t.status).to_string(),
            })
            .collect(),
        target: (s.target.0 as i64, s.target.1 as i64),
        mines: s.mines.iter().map(|&(x, y)| (x as i64, y as i64)).collect(),
        _name: None,
        _note: None,
        _expect: None,
        _step: None,
    };
    serde_json::to_string_pretty(&f).expect("a layout serializes")
}

/// One character per tank id: 0-9, a-z, A-Z, then `#`.
fn tank_char(i: usize) -> char {
    const IDS: &[u8] = b"0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ";
    IDS.get(i).map_or('#', |&b| b as char)
}

const ARROWS: [char; 8] = ['↑', '↗', '→', '↘', '↓', '↙', '←', '↖'];

/// Grid rows, two characters a cell: a tank is its id and heading arrow, crashed tanks `x` and the id
/// (`x+` for several), then `T` target, `*` mine, `.` empty. Done tanks have left the field.
fn grid_rows(p: &Params, s: &State) -> Vec<String> {
    let n = p.size as usize;
    let mut cells = vec![['.', ' ']; n * n];
    cells[s.target.1 as usize * n + s.target.0 as usize] = ['T', ' '];
    for &(x, y) in &s.mines {
        cells[y as usize * n + x as usize] = ['*', ' '];
    }
    for (i, t) in s.tanks.iter().enumerate() {
        let c = &mut cells[t.y as usize * n + t.x as usize];
        *c = match t.status {
            Status::Done => continue,
            Status::Crashed if c[0] == 'x' => ['x', '+'],
            Status::Crashed => ['x', tank_char(i)],
            Status::Active | Status::TimedOut => [tank_char(i), ARROWS[t.heading as usize]],
        };
    }
    cells
        .chunks(n)
        .map(|row| row.iter().flat_map(|c| [c[0], c[1], ' ']).collect::<String>().trim_end().to_string())
        .collect()
}

/// The sensing of every tank, on a copy: sensing may turn a cornered tank, and showing must not.
fn sensed(p: &Params, s: &State) -> (State, Vec<Option<Sensing>>) {
    let mut after = s.clone();
    let mut out = Vec::with_capacity(s.tanks.len());
    minefield::sense(p, &mut after, &mut out);
    (after, out)
}

fn action_names(valid: u8) -> Vec<&'static str> {
    (0..N_ACTIONS).filter(|&a| valid & 1 << a != 0).map(|a| ACTION_NAMES[a]).collect()
}

fn settings_line(p: &Params, s: &State) -> String {
    format!(
        "{0}x{0}, step {1}/{2}, crashed tanks {3}, reward {4} (gamma {5})",
        p.size,
        s.step,
        p.max_steps,
        if p.crashed_visible { "visible" } else { "invisible" },
        match p.reward {
            RewardMode::Delayed => "delayed",
            RewardMode::Immediate => "immediate",
        },
        p.gamma
    )
}

/// The grid, then per tank its status, its 18 observation values (labelled) and its valid actions.
pub fn render_ascii(p: &Params, s: &State) -> String {
    let (after, sensing) = sensed(p, s);
    let mut out = settings_line(p, s);
    out.push('\n');
    out.push_str("    ");
    for x in 0..p.size {
        let _ = write!(out, "{:<3}", x % 100);
    }
    out.truncate(out.trim_end().len());
    out.push('\n');
    for (y, row) in grid_rows(p, s).iter().enumerate() {
        let _ = writeln!(out, "{y:>3} {row}");
    }
    out.push_str("legend: <id><arrow> tank and heading, x<id> crashed tank (x+ several), T target, * mine\n");
    for (i, (t, sn)) in s.tanks.iter().zip(&sensing).enumerate() {
        let _ = write!(
            out,
            "tank {i}: {} at ({}, {}) heading {}",
            status_name(t.status),
            t.x,
            t.y,
            HEADING_NAMES[t.heading as usize]
        );
        if t.status == Status::Crashed {
            out.push_str(if s.mines.contains(&(t.x, t.y)) { ", on a mine" } else { ", collided" });
        }
        let Some(sn) = sn else {
            out.push('\n');
            continue;
        };
        let turned = after.tanks[i].heading;
        if turned != t.heading {
            let _ = write!(out, ", turned to {} at sensing (no valid move)", HEADING_NAMES[turned as usize]);
        }
        out.push('\n');
        for (label, from) in [("mine sonar", 0), ("tank sonar", TANK_SONAR)] {
            let _ = write!(out, "  {label} ");
            for (k, name) in ACTION_NAMES.iter().enumerate() {
                let _ = write!(out, " {name} {:.4}", sn.obs[from + k]);
            }
            out.push('\n');
        }
        let bits: Vec<String> = sn.obs[BEARING..].iter().map(|v| v.to_string()).collect();
        let rel = sn.obs[BEARING..].iter().position(|&v| v == 1.0).map_or("none", |k| BEARING_NAMES[k]);
        let _ = writeln!(out, "  bearing     {} ({rel})", bits.join(" "));
        let _ = writeln!(out, "  valid       {}", action_names(sn.valid).join(" "));
    }
    out
}

/// An f32 as the JSON number of its shortest decimal, so 1/6 reads 0.16666667 and not the f64 widening
/// 0.1666666716337204; it reads back to the same f32.
fn json_f32(v: f32) -> Value {
    json!(v.to_string().parse::<f64>().expect("an f32 prints as a number"))
}

/// The same content as [`render_ascii`], as JSON: the layout fields, the grid rows, and per tank its
/// sensing (`null` when not active).
pub fn render_json(p: &Params, s: &State) -> Value {
    let (after, sensing) = sensed(p, s);
    let tanks: Vec<Value> = s
        .tanks
        .iter()
        .zip(&sensing)
        .enumerate()
        .map(|(i, (t, sn))| {
            let sensing = sn.map(|sn| {
                let nums = |r: std::ops::Range<usize>| sn.obs[r].iter().map(|&v| json_f32(v)).collect::<Vec<_>>();
                let rel = sn.obs[BEARING..].iter().position(|&v| v == 1.0);
                json!({
                    "heading": after.tanks[i].heading,
                    "observation": nums(0..sn.obs.len()),
                    "mine_sonar": nums(0..TANK_SONAR),
                    "tank_sonar": nums(TANK_SONAR..BEARING),
                    "bearing": nums(BEARING..sn.obs.len()),
                    "bearing_name": rel.map(|k| BEARING_NAMES[k]),
                    "valid_actions": action_names(sn.valid),
                })
            });
            json!({
                "id": i,
                "x": t.x,
                "y": t.y,
                "heading": t.heading,
                "heading_name": HEADING_NAMES[t.heading as usize],
                "status": status_name(t.status),
                "sensing": sensing,
            })
        })
        .collect();
    json!({
        "size": p.size,
        "max_steps": p.max_steps,
        "crashed_visible": p.crashed_visible,
        "reward": p.reward,
        "gamma": p.gamma,
        "elapsed_steps": s.step,
        "target": [s.target.0, s.target.1],
        "mines": s.mines.iter().map(|&(x, y)| [x, y]).collect::<Vec<_>>(),
        "settings": settings_line(p, s),
        "grid": grid_rows(p, s),
        "labels": { "sonar": ACTION_NAMES, "bearing": BEARING_NAMES, "actions": ACTION_NAMES },
        "tanks": tanks,
    })
}
