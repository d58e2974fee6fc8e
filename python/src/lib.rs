//! `s2es._native`: the world crate's minefield behind one Python class. One native call per reset or
//! step, observations and masks out as numpy arrays. The PettingZoo surface is Python
//! (`s2es/mnt.py`); every rule of the game is `s2es_world::minefield`'s, none is restated here.

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray1, PyArray3};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::types::PyBytes;
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use s2es_common::config::{RewardMode, derive_seed};
use s2es_common::{Config, N_ACTIONS, OBS_LEN, Role};
use s2es_world::layout::{self, ACTION_NAMES};
use s2es_world::minefield::{self, DIRECTIONS, Params, Sensing, State, Status, StepResult};

/// `ends[i]` of a tank that was not active before the step (the other codes are `EndKind`'s).
const NOT_ACTING: u8 = 255;

/// Per tank its observation (float32, 18) and valid-action mask (int8, 5), `None` for a tank not
/// sensed. One array each, made here: cheaper than Python slicing rows out of a shared block.
type Arrays<'py> = (Vec<Option<Bound<'py, PyArray1<f32>>>>, Vec<Option<Bound<'py, PyArray1<i8>>>>);

/// One minefield: its settings, the episode's state and the seeded stream its layouts are drawn from.
#[pyclass(module = "s2es._native")]
struct World {
    params: Params,
    /// `None` until the first reset or layout.
    state: Option<State>,
    /// Seeded as the world process of `s2es run --seed S` seeds its own, so `reset(seed=S)` and the
    /// resets after it draw that run's layouts, episode by episode.
    rng: Option<ChaCha8Rng>,
    /// The sensing of the state as it is now (the valid sets the next step's actions are checked on).
    sensed: Vec<Option<Sensing>>,
    result: StepResult,
    actions: Vec<Option<u8>>,
}

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A Python int as a `u32` setting, with the setting's name in the error.
fn setting(name: &str, v: i64) -> PyResult<u32> {
    u32::try_from(v).map_err(|_| value_error(format!("{name} must be a non-negative integer, got {v}")))
}

fn valid_names(valid: u8) -> String {
    let names: Vec<&str> = (0..N_ACTIONS).filter(|&a| valid & 1 << a != 0).map(|a| ACTION_NAMES[a]).collect();
    names.join(" ")
}

impl World {
    fn state(&self) -> PyResult<&State> {
        self.state.as_ref().ok_or_else(|| value_error("call reset() first: the minefield has no episode yet"))
    }

    /// The arrays of the current sensing; tanks that timed out in the last step also get their o′
    /// (sensed as the world process senses them), which a learner bootstrapping on timeouts needs.
    fn arrays<'py>(&mut self, py: Python<'py>, with_timeouts: bool) -> Arrays<'py> {
        let n = self.params.agents;
        let (mut obs, mut masks) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let state = self.state.as_mut().expect("arrays of an existing state");
        for i in 0..n {
            let sn = match self.sensed[i] {
                Some(sn) => Some(sn),
                None if with_timeouts && self.result.outcomes[i].is_some_and(|o| o.truncated) => {
                    Some(minefield::sense_tank(&self.params, state, i))
                }
                None => None,
            };
            obs.push(sn.map(|sn| PyArray1::from_slice(py, &sn.obs)));
            masks.push(sn.map(|sn| {
                let bits: [i8; N_ACTIONS] = std::array::from_fn(|a| (sn.valid >> a & 1) as i8);
                PyArray1::from_slice(py, &bits)
            }));
        }
        (obs, masks)
    }

    fn active(&self) -> Vec<bool> {
        self.sensed.iter().map(Option::is_some).collect()
    }
}

#[pymethods]
impl World {
    /// Checks the settings with the same rules as `s2es run` (`Config::validate`), so a bad value
    /// fails here with the same one-line reason. `max_steps = 0` means the spec default.
    #[new]
    fn new(
        agents: i64,
        bombs: i64,
        size: i64,
        max_steps: i64,
        crashed_visible: bool,
        reward: &str,
        gamma: f64,
    ) -> PyResult<World> {
        let mut cfg = Config::default();
        cfg.run.agents = setting("agents", agents)?;
        cfg.run.bombs = setting("bombs", bombs)?;
        cfg.run.size = setting("size", size)?;
        cfg.run.max_steps = setting("max_steps", max_steps)?;
        cfg.world.crashed_visible = crashed_visible;
        cfg.world.reward = match reward {
            "delayed" => RewardMode::Delayed,
            "immediate" => RewardMode::Immediate,
            other => return Err(value_error(format!("reward must be \"delayed\" or \"immediate\", got {other:?}"))),
        };
        cfg.learner.gamma = gamma;
        cfg.validate().map_err(|e| value_error(e.to_string()))?;
        let params = Params::from_config(&cfg);
        let n = params.agents;
        Ok(World {
            params,
            state: None,
            rng: None,
            sensed: Vec::with_capacity(n),
            result: StepResult::default(),
            actions: Vec::with_capacity(n),
        })
    }

    /// Spec settings as resolved: `(size, agents, bombs, max_steps, crashed_visible, reward, gamma)`.
    #[getter]
    fn settings(&self) -> (i32, usize, usize, u32, bool, &'static str, f64) {
        let p = &self.params;
        let reward = match p.reward {
            RewardMode::Delayed => "delayed",
            RewardMode::Immediate => "immediate",
        };
        (p.size, p.agents, p.bombs, p.max_steps, p.crashed_visible, reward, p.gamma)
    }

    /// A new random episode (docs/model.md §1). `seed` restarts the layout stream; without one the stream
    /// goes on. Returns the observations, the masks, and which tanks are active.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Arrays<'py>, Vec<bool>)> {
        if let Some(seed) = seed {
            self.rng = Some(ChaCha8Rng::seed_from_u64(derive_seed(seed, Role::World)));
        }
        let rng = self.rng.as_mut().ok_or_else(|| value_error("the first reset needs a seed"))?;
        let mut state = minefield::reset(&self.params, rng);
        minefield::sense(&self.params, &mut state, &mut self.sensed);
        self.state = Some(state);
        Ok((self.arrays(py, false), self.active()))
    }

    /// Starts the episode from a layout (the JSON of `s2es show --layout`). Its settings must be this
    /// world's and its tanks as many; the number of mines is the layout's own.
    /// `seed`, when given, restarts the layout stream of the resets after it.
    #[pyo3(signature = (text, seed=None))]
    fn load_layout<'py>(
        &mut self,
        py: Python<'py>,
        text: &str,
        seed: Option<u64>,
    ) -> PyResult<(Arrays<'py>, Vec<bool>)> {
        let (p, mut state) = layout::read_layout(text).map_err(|e| value_error(e.to_string()))?;
        let mine = &self.params;
        let differs = |what: &str, theirs: String, ours: String| {
            value_error(format!("layout: {what} {theirs} differs from this environment's {ours}"))
        };
        if p.agents != mine.agents {
            return Err(differs("tank count", p.agents.to_string(), mine.agents.to_string()));
        }
        if p.size != mine.size {
            return Err(differs("size", p.size.to_string(), mine.size.to_string()));
        }
        if p.max_steps != mine.max_steps {
            return Err(differs("max_steps", p.max_steps.to_string(), mine.max_steps.to_string()));
        }
        if p.crashed_visible != mine.crashed_visible {
            return Err(differs("crashed_visible", p.crashed_visible.to_string(), mine.crashed_visible.to_string()));
        }
        if p.reward != mine.reward {
            return Err(differs("reward", format!("{:?}", p.reward), format!("{:?}", mine.reward)));
        }
        if p.gamma != mine.gamma {
            return Err(differs("gamma", p.gamma.to_string(), mine.gamma.to_string()));
        }
        if let Some(seed) = seed {
            self.rng = Some(ChaCha8Rng::seed_from_u64(derive_seed(seed, Role::World)));
        }
        minefield::sense(&self.params, &mut state, &mut self.sensed);
        self.state = Some(state);
        Ok((self.arrays(py, false), self.active()))
    }

    /// One joint step (docs/model.md §3–4). `actions[i]` is tank `i`'s action, `-1` for a tank that is not
    /// active. Every check happens before the world moves, so a refused step changes nothing.
    /// Returns the sensing after the step, the rewards and per tank its end code (0 none, 1 success,
    /// 2 mine, 3 collision, 4 timeout, 255 not active before the step).
    #[allow(clippy::type_complexity)]
    fn step<'py>(&mut self, py: Python<'py>, actions: Vec<i64>) -> PyResult<(Arrays<'py>, Vec<f64>, Vec<u8>)> {
        let n = self.params.agents;
        // Borrows the field alone, so `self.actions` can be filled while it is held.
        let Some(state) = self.state.as_ref() else { return Err(self.state().unwrap_err()) };
        if actions.len() != n {
            return Err(value_error(format!("step takes {n} action slots, got {}", actions.len())));
        }
        if self.sensed.iter().all(Option::is_none) {
            return Err(value_error("the episode is over (no tank is active); call reset()"));
        }
        self.actions.clear();
        for (i, &a) in actions.iter().enumerate() {
            let slot = match (self.sensed[i], a) {
                (Some(_), a) if a < 0 => return Err(value_error(format!("tank_{i} is active and got no action"))),
                (Some(_), a) if a >= N_ACTIONS as i64 => {
                    return Err(value_error(format!("tank_{i}: action {a} is not one of 0..=4 (L LF F RF R)")));
                }
                (Some(sn), a) if sn.valid & 1 << a == 0 => {
                    return Err(value_error(format!(
                        "tank_{i}: action {a} ({}) would leave the grid; valid now: {}",
                        ACTION_NAMES[a as usize],
                        valid_names(sn.valid)
                    )));
                }
                (Some(_), a) => Some(a as u8),
                (None, a) if a >= 0 => {
                    let status = layout::status_name(state.tanks[i].status);
                    return Err(value_error(format!("tank_{i} has ended its episode ({status}) and takes no action")));
                }
                (None, _) => None,
            };
            self.actions.push(slot);
        }
        let state = self.state.as_mut().expect("checked above");
        minefield::step_into(&self.params, state, &self.actions, &mut self.result);
        minefield::sense(&self.params, state, &mut self.sensed);
        let rewards = self.result.outcomes.iter().map(|o| o.map_or(0.0, |o| o.reward)).collect();
        let ends = self.result.outcomes.iter().map(|o| o.map_or(NOT_ACTING, |o| o.end as u8)).collect();
        Ok((self.arrays(py, true), rewards, ends))
    }

    /// The state as a layout file (JSON text) that `s2es show --layout` and `load_layout` read.
    fn layout(&self) -> PyResult<String> {
        Ok(layout::write_layout(&self.params, self.state()?))
    }

    /// Exactly what `s2es show --layout` prints for the state.
    fn render_ansi(&self) -> PyResult<String> {
        Ok(layout::render_ascii(&self.params, self.state()?))
    }

    /// The state as an RGB picture, `cell` pixels a cell: light cells, black mines, a green target,
    /// tanks in their colour with a white heading stroke, crashed tanks grey with a red cross.
    fn render_rgb<'py>(&self, py: Python<'py>, cell: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(4..=64).contains(&cell) {
            return Err(value_error(format!("cell must be 4..=64 pixels, got {cell}")));
        }
        Ok(picture(&self.params, self.state()?, cell).into_pyarray(py))
    }
}

/// Tank colours, by id modulo their number.
const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [148, 103, 189],
    [214, 39, 40],
    [23, 190, 207],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
];

/// An RGB image being drawn, `cell` pixels a grid cell.
struct Canvas {
    img: Array3<u8>,
    cell: usize,
}

impl Canvas {
    fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        let side = self.img.shape()[0];
        if x < side && y < side {
            for (k, v) in c.into_iter().enumerate() {
                self.img[[y, x, k]] = v;
            }
        }
    }

    /// Fills cell `(cx, cy)` but for `inset` pixels on each side.
    fn square(&mut self, (cx, cy): (usize, usize), inset: usize, c: [u8; 3]) {
        let cell = self.cell;
        for y in cy * cell + inset..(cy + 1) * cell - inset {
            for x in cx * cell + inset..(cx + 1) * cell - inset {
                self.put(x, y, c);
            }
        }
    }

    fn disc(&mut self, (cx, cy): (usize, usize), c: [u8; 3]) {
        let cell = self.cell as f64;
        let (mx, my) = ((cx as f64 + 0.5) * cell, (cy as f64 + 0.5) * cell);
        for y in cy * self.cell..(cy + 1) * self.cell {
            for x in cx * self.cell..(cx + 1) * self.cell {
                let (dx, dy) = (x as f64 + 0.5 - mx, y as f64 + 0.5 - my);
                if dx * dx + dy * dy <= (0.35 * cell).powi(2) {
                    self.put(x, y, c);
                }
            }
        }
    }
}

fn picture(p: &Params, s: &State, cell: usize) -> Array3<u8> {
    let side = p.size as usize * cell;
    let mut cv = Canvas { img: Array3::zeros((side, side, 3)), cell };
    // Light cells with a one-pixel grid line on their top and left edges.
    for y in 0..side {
        for x in 0..side {
            let line = x % cell == 0 || y % cell == 0;
            cv.put(x, y, if line { [200, 200, 190] } else { [240, 240, 230] });
        }
    }
    cv.square((s.target.0 as usize, s.target.1 as usize), 1, [40, 160, 60]);
    for &(x, y) in &s.mines {
        cv.disc((x as usize, y as usize), [30, 30, 30]);
    }
    for (i, t) in s.tanks.iter().enumerate() {
        let (x, y) = (t.x as usize, t.y as usize);
        match t.status {
            Status::Done => {}
            Status::Crashed => {
                cv.square((x, y), 2, [130, 130, 130]);
                for k in 2..cell - 2 {
                    cv.put(x * cell + k, y * cell + k, [220, 30, 30]);
                    cv.put((x + 1) * cell - 1 - k, y * cell + k, [220, 30, 30]);
                }
            }
            Status::Active | Status::TimedOut => {
                cv.square((x, y), 2, PALETTE[i % PALETTE.len()]);
                // A stroke from the centre towards the heading.
                let (dx, dy) = DIRECTIONS[t.heading as usize];
                let (cx, cy) = ((x * cell + cell / 2) as i64, (y * cell + cell / 2) as i64);
                for k in 0..(cell / 2 - 1) as i64 {
                    let (px, py) = ((cx + dx as i64 * k) as usize, (cy + dy as i64 * k) as usize);
                    // Two pixels wide, so it reads at small cell sizes too.
                    for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        cv.put(px + ox - 1, py + oy - 1, [255, 255, 255]);
                    }
                }
            }
        }
    }
    cv.img
}

/// The bytes of a record file of a run folder, plain or gzip-compressed (`….csv.gz`), decoded by the
/// records' one reader (`s2es_common::csvfile::read`): a compressed file cut short by a killed run
/// gives its whole rows, as a plain one does.
#[pyfunction]
fn read_record<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyBytes>> {
    match s2es_common::csvfile::read(&path) {
        Ok(bytes) => Ok(PyBytes::new(py, &bytes)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(PyFileNotFoundError::new_err(format!("{}: no such file", path.display())))
        }
        Err(e) => Err(PyOSError::new_err(format!("{}: {e}", path.display()))),
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<World>()?;
    m.add_function(wrap_pyfunction!(read_record, m)?)?;
    m.add("OBS_LEN", OBS_LEN)?;
    m.add("N_ACTIONS", N_ACTIONS)?;
    // By end code, as `step` returns them (`EndKind as u8`).
    m.add("END_NAMES", ("none", "success", "mine", "collision", "timeout"))?;
    Ok(())
}
