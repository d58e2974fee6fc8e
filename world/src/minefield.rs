//! The minefield of docs/model.md §1–4 as plain functions over an explicit [`State`]: no I/O, no clock, and the
//! only randomness is the RNG the caller hands to [`reset`], so a seed fixes an episode.

use rand::Rng;
use s2es_common::config::RewardMode;
use s2es_common::{Config, EndKind, N_ACTIONS, OBS_LEN, Observation};

/// Unit offsets of the 8 absolute headings, clockwise from north; `y` grows downward (§1).
pub const DIRECTIONS: [(i32, i32); 8] = [(0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1)];

/// Index of the first tank sonar in an observation (the mine sonars come first, §2).
pub const TANK_SONAR: usize = 5;
/// Index of the first relative-bearing slot in an observation (§2).
pub const BEARING: usize = 10;

/// The world settings the rules read; everything else in a [`Config`] is none of the minefield's business.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub size: i32,
    pub agents: usize,
    pub bombs: usize,
    pub max_steps: u32,
    pub crashed_visible: bool,
    pub reward: RewardMode,
    /// Only scales the immediate reward, `(1 − γ)/(1 + d)` (§4).
    pub gamma: f64,
}

impl Params {
    pub fn from_config(cfg: &Config) -> Params {
        Params {
            size: cfg.run.size as i32,
            agents: cfg.run.agents as usize,
            bombs: cfg.run.bombs as usize,
            max_steps: cfg.max_steps(),
            crashed_visible: cfg.world.crashed_visible,
            reward: cfg.world.reward,
            gamma: cfg.learner.gamma,
        }
    }

    fn inside(&self, x: i32, y: i32) -> bool {
        (0..self.size).contains(&x) && (0..self.size).contains(&y)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Active,
    /// Hit a mine or collided; stays on its cell as an obstacle for the rest of the episode.
    Crashed,
    /// Reached the target and left the field; its position is the target cell.
    Done,
    /// Still active when `max_steps` ran out.
    TimedOut,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tank {
    pub x: i32,
    pub y: i32,
    pub heading: u8,
    pub status: Status,
}

// The occupancy grid holds one byte per cell, kept beside the tank and mine lists so a sonar ray
// reads one byte a cell instead of scanning every tank and mine.

/// A mine is on the cell.
const MINE: u8 = 1;
/// At least one crashed tank is on the cell; crashed tanks never leave, so a flag is enough.
const CRASHED: u8 = 2;
/// One active tank; the bits above `CRASHED` count them: 1 between steps, at most 8 right after the
/// moves (one from each neighbour).
const ACTIVE: u8 = 4;

/// One episode's world. Change it only through [`reset`], [`from_layout`], [`sense`] and [`step`]:
/// they keep the private occupancy grid in line with `tanks` and `mines`.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub tanks: Vec<Tank>,
    pub target: (i32, i32),
    pub mines: Vec<(i32, i32)>,
    /// Steps taken in this episode.
    pub step: u32,
    size: i32,
    grid: Vec<u8>,
}

impl State {
    fn at(&self, x: i32, y: i32) -> usize {
        (y * self.size + x) as usize
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensing {
    pub obs: Observation,
    /// Bit `a` set = action `a` is valid.
    pub valid: u8,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TankOutcome {
    pub end: EndKind,
    pub reward: f64,
    /// Success, mine or collision ended the tank's episode.
    pub terminated: bool,
    /// `max_steps` cut the tank's episode.
    pub truncated: bool,
}

#[derive(Clone, Debug, PartialEq, Default)]
pub struct StepResult {
    /// One entry per tank; `None` for tanks that were not active before the step.
    pub outcomes: Vec<Option<TankOutcome>>,
    /// No tank is active any more.
    pub episode_over: bool,
}

/// Absolute target bearing from the signs of `to − from` alone (§1).
pub fn bearing(from: (i32, i32), to: (i32, i32)) -> u8 {
    match ((to.0 - from.0).signum(), (to.1 - from.1).signum()) {
        (1, -1) => 1,
        (1, 0) => 2,
        (1, 1) => 3,
        (0, 1) => 4,
        (-1, 1) => 5,
        (-1, 0) => 6,
        (-1, -1) => 7,
        // (0, -1), and (0, 0), which only a tank that has left the field can have: it is never sensed.
        _ => 0,
    }
}

/// Initial heading: the bearing with diagonals folded onto north or south (§1).
pub fn initial_heading(bearing: u8) -> u8 {
    match bearing {
        1 | 7 => 0,
        3 | 5 => 4,
        b => b,
    }
}

/// Absolute heading after action `a`: turn by `a − 2` steps of 45° (§3).
pub fn turned(heading: u8, a: u8) -> u8 {
    (heading + a + 8 - 2) % 8
}

/// Valid actions of a tank at its current heading, bit `a` for action `a`: those whose move stays on
/// the grid (§3). Ignores the corner rule; [`sense`] applies it.
pub fn valid_mask(p: &Params, t: &Tank) -> u8 {
    (0..N_ACTIONS as u8).fold(0, |mask, a| {
        let (dx, dy) = DIRECTIONS[turned(t.heading, a) as usize];
        if p.inside(t.x + dx, t.y + dy) { mask | 1 << a } else { mask }
    })
}

/// Builds a state from explicit parts (tests, layout files). The parts must be consistent:
/// `layout::build_state` checks them; here an off-grid position panics.
pub fn from_layout(p: &Params, tanks: Vec<Tank>, target: (i32, i32), mines: Vec<(i32, i32)>, step: u32) -> State {
    let mut s = State { tanks, target, mines, step, size: p.size, grid: vec![0; (p.size * p.size) as usize] };
    for i in 0..s.mines.len() {
        let c = s.at(s.mines[i].0, s.mines[i].1);
        s.grid[c] |= MINE;
    }
    for i in 0..s.tanks.len() {
        let t = s.tanks[i];
        let c = s.at(t.x, t.y);
        match t.status {
            Status::Active => s.grid[c] += ACTIVE,
            Status::Crashed => s.grid[c] |= CRASHED,
            Status::Done | Status::TimedOut => {}
        }
    }
    s
}

/// A new episode (§1): each tank on a uniformly random cell without a tank, then the target on a cell
/// without a tank, then each mine on a cell without tank, mine or target; headings are the folded
/// target bearings. Panics if the grid cannot hold them all, which `Config::validate` rules out.
pub fn reset(p: &Params, rng: &mut impl Rng) -> State {
    let cells = (p.size * p.size) as usize;
    assert!(
        p.agents + p.bombs < cells,
        "{} tanks, {} mines and a target do not fit {} cells",
        p.agents,
        p.bombs,
        cells
    );
    let mut s = from_layout(p, Vec::with_capacity(p.agents), (0, 0), Vec::with_capacity(p.bombs), 0);
    let xy = |c: usize| ((c % p.size as usize) as i32, (c / p.size as usize) as i32);
    for _ in 0..p.agents {
        let c = draw(rng, cells, |c| s.grid[c] == 0);
        let (x, y) = xy(c);
        s.tanks.push(Tank { x, y, heading: 0, status: Status::Active });
        s.grid[c] = ACTIVE;
    }
    let target = draw(rng, cells, |c| s.grid[c] == 0);
    s.target = xy(target);
    for _ in 0..p.bombs {
        let c = draw(rng, cells, |c| c != target && s.grid[c] == 0);
        s.mines.push(xy(c));
        s.grid[c] = MINE;
    }
    for t in &mut s.tanks {
        t.heading = initial_heading(bearing((t.x, t.y), s.target));
    }
    s
}

/// A uniformly random cell index for which `free` holds. Rejection sampling draws exactly that
/// distribution and needs no scratch list.
fn draw(rng: &mut impl Rng, cells: usize, free: impl Fn(usize) -> bool) -> usize {
    loop {
        let c = rng.random_range(0..cells);
        if free(c) {
            return c;
        }
    }
}

/// Senses every tank (§2–3): one entry per tank in `out` (cleared first), `None` for tanks not active.
/// A tank with no valid action (a corner, facing out diagonally) is turned 180° first, so the
/// observation and the valid set both use the turned heading.
pub fn sense(p: &Params, s: &mut State, out: &mut Vec<Option<Sensing>>) {
    out.clear();
    for i in 0..s.tanks.len() {
        out.push((s.tanks[i].status == Status::Active).then(|| sense_tank(p, s, i)));
    }
}

/// Senses tank `i` whatever its status, with the corner rule. The world uses it for a tank that
/// timed out, whose o′ a learner bootstrapping on timeouts needs.
pub fn sense_tank(p: &Params, s: &mut State, i: usize) -> Sensing {
    let t = &mut s.tanks[i];
    let mut valid = valid_mask(p, t);
    if valid == 0 {
        t.heading = (t.heading + 4) % 8;
        valid = valid_mask(p, t);
    }
    let t = *t;
    let mut obs = [0.0; OBS_LEN];
    // The five sonars look where the five actions would head: h−2 … h+2.
    for a in 0..N_ACTIONS {
        let (mine, tank) = sonar(p, s, t.x, t.y, DIRECTIONS[turned(t.heading, a as u8) as usize]);
        obs[a] = mine;
        obs[TANK_SONAR + a] = tank;
    }
    let relative = (bearing((t.x, t.y), s.target) + 8 - t.heading) % 8;
    obs[BEARING + relative as usize] = 1.0;
    Sensing { obs, valid }
}

/// Mine and tank sonar along one direction in a single walk (§2): each stops at the first cell that
/// holds its kind of obstacle, or where the ray leaves the grid, at distance `r`, and reads `1/r`.
fn sonar(p: &Params, s: &State, x: i32, y: i32, (dx, dy): (i32, i32)) -> (f32, f32) {
    // Cells before the edge, so the walk needs no per-cell bounds test on x and y.
    let room = |v: i32, d: i32| match d {
        1 => p.size - 1 - v,
        -1 => v,
        _ => i32::MAX,
    };
    let len = room(x, dx).min(room(y, dy)) as u32;
    let stride = dy * s.size + dx;
    let tank = if p.crashed_visible { !MINE } else { !(MINE | CRASHED) };
    let (mut mine_r, mut tank_r) = (0, 0);
    let mut at = s.at(x, y) as i32;
    for r in 1..len + 1 {
        at += stride;
        let c = s.grid[at as usize];
        if c == 0 {
            continue;
        }
        if mine_r == 0 && c & MINE != 0 {
            mine_r = r;
        }
        if tank_r == 0 && c & tank != 0 {
            tank_r = r;
        }
        if mine_r != 0 && tank_r != 0 {
            break;
        }
    }
    let reading = |hit: u32| (1.0 / (if hit == 0 { len + 1 } else { hit }) as f64) as f32;
    (reading(mine_r), reading(tank_r))
}

/// One joint step (§3–4); allocates a fresh result, see [`step_into`] to reuse one.
pub fn step(p: &Params, s: &mut State, actions: &[Option<u8>]) -> StepResult {
    let mut out = StepResult { outcomes: Vec::with_capacity(s.tanks.len()), episode_over: false };
    step_into(p, s, actions, &mut out);
    out
}

/// One joint step (§3–4) into a reused result: every active tank turns and moves, in agent-id order;
/// then outcomes are resolved on the new positions; then the step counter advances and, at
/// `max_steps`, the tanks still active time out.
///
/// `actions[i]` must be a valid action of every active tank `i` as last sensed (checked in debug
/// builds). In release builds a missing action leaves the tank where it is, and a move off the grid
/// turns it without moving, so a bad caller cannot corrupt the grid.
pub fn step_into(p: &Params, s: &mut State, actions: &[Option<u8>], out: &mut StepResult) {
    debug_assert_eq!(actions.len(), s.tanks.len(), "one action slot per tank");
    for i in 0..s.tanks.len() {
        let t = s.tanks[i];
        if t.status != Status::Active {
            continue;
        }
        let Some(a) = actions.get(i).copied().flatten() else {
            debug_assert!(false, "active tank {i} got no action");
            continue;
        };
        debug_assert!(valid_mask(p, &t) & 1 << a != 0, "tank {i}: action {a} is not valid at {t:?}");
        let heading = turned(t.heading, a);
        let (dx, dy) = DIRECTIONS[heading as usize];
        let (x, y) = (t.x + dx, t.y + dy);
        s.tanks[i].heading = heading;
        if p.inside(x, y) {
            let (from, to) = (s.at(t.x, t.y), s.at(x, y));
            s.grid[from] -= ACTIVE;
            s.grid[to] += ACTIVE;
            (s.tanks[i].x, s.tanks[i].y) = (x, y);
        }
    }
    // Decide every outcome on the grid as the moves left it, then apply: a collision involves all
    // tanks on a cell, whatever their order.
    out.outcomes.clear();
    for t in &s.tanks {
        out.outcomes.push((t.status == Status::Active).then(|| outcome(p, s, t)));
    }
    for i in 0..s.tanks.len() {
        let Some(o) = out.outcomes[i] else { continue };
        let t = &mut s.tanks[i];
        let c = (t.y * s.size + t.x) as usize;
        match o.end {
            EndKind::Success => t.status = Status::Done,
            EndKind::Mine | EndKind::Collision => {
                t.status = Status::Crashed;
                s.grid[c] |= CRASHED;
            }
            EndKind::None | EndKind::Timeout => continue,
        }
        s.grid[c] -= ACTIVE;
    }
    s.step += 1;
    if s.step >= p.max_steps {
        for i in 0..s.tanks.len() {
            let t = &mut s.tanks[i];
            if t.status == Status::Active {
                t.status = Status::TimedOut;
                let c = (t.y * s.size + t.x) as usize;
                s.grid[c] -= ACTIVE;
                // A timeout replaces the step's intermediate reward (§4).
                out.outcomes[i] =
                    Some(TankOutcome { end: EndKind::Timeout, reward: 0.0, terminated: false, truncated: true });
            }
        }
    }
    out.episode_over = s.tanks.iter().all(|t| t.status != Status::Active);
}

/// The first case of §4 that applies to an active tank after the moves.
fn outcome(p: &Params, s: &State, t: &Tank) -> TankOutcome {
    let c = s.grid[s.at(t.x, t.y)];
    let (end, reward) = if (t.x, t.y) == s.target {
        (EndKind::Success, 1.0)
    } else if c & MINE != 0 {
        (EndKind::Mine, 0.0)
    } else if c >= 2 * ACTIVE || c & CRASHED != 0 {
        (EndKind::Collision, 0.0)
    } else {
        let reward = match p.reward {
            RewardMode::Delayed => 0.0,
            RewardMode::Immediate => {
                let d = (t.x - s.target.0).abs().max((t.y - s.target.1).abs());
                (1.0 - p.gamma) / (1.0 + d as f64)
            }
        };
        (EndKind::None, reward)
    };
    TankOutcome { end, reward, terminated: end != EndKind::None, truncated: false }
}
