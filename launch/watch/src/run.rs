//! What `s2es watch DIR` knows of one run folder, read from the files the run writes and nothing
//! else: the episodes, every tank's traffic log, `summary.json`, and the latest checkpoint played
//! greedily on the run's layout (as `s2es show --run` plays it).

use s2es_agent::checkpoint::checkpoint_path;
use s2es_agent::learner::Learner;
use s2es_analysis::trajectory::{Trajectory, layout, load_policies, play, run_config, saved_episodes};
use s2es_common::Config;
use s2es_common::files;
use s2es_common::records::{EpisodeRow, KINDS, KindCounts, RunStatus, Summary, TrafficRow};
use s2es_common::tail::{EpisodeTail, RowTail};
use s2es_world::minefield::Params;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A tank whose log has not grown this long while the world's has is marked silent.
pub const SILENT_AFTER: Duration = Duration::from_secs(5);

/// Rows at the end of `episodes.csv` that the live steps per second is measured over.
const RATE_WINDOW: usize = 200;

/// One tank's traffic so far.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TankStats {
    /// Per knowledge kind (`KINDS` order), summed over the rows read.
    pub kinds: [KindCounts; KINDS.len()],
    pub coord_sent: u64,
    pub coord_received: u64,
    pub last_episode: Option<u32>,
    /// Its log is behind the world's: no new row for `SILENT_AFTER` (live), or fewer rows (ended).
    pub silent: bool,
}

impl TankStats {
    fn add(&mut self, r: &TrafficRow) {
        for (sum, k) in self.kinds.iter_mut().zip(&r.kinds) {
            sum.sent += k.sent;
            sum.packets += k.packets;
            sum.deliveries += k.deliveries;
            sum.received += k.received;
            sum.bytes_sent += k.bytes_sent;
            sum.bytes_received += k.bytes_received;
        }
        self.coord_sent += r.coord_sent;
        self.coord_received += r.coord_received;
        self.last_episode = Some(r.episode);
    }

    pub fn sent(&self) -> u64 {
        self.kinds.iter().map(|k| k.sent).sum()
    }
    pub fn received(&self) -> u64 {
        self.kinds.iter().map(|k| k.received).sum()
    }
    pub fn packets(&self) -> u64 {
        self.kinds.iter().map(|k| k.packets).sum()
    }
}

/// The run's status as its `summary.json` states it.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Running; how long no new episode row has come (none yet: `None`).
    Running {
        idle_s: Option<f64>,
    },
    Complete,
    Failed(String),
    /// `summary.json` is missing or not one.
    Unreadable,
}

/// The greedy episode of the latest checkpoint every tank has saved.
#[derive(Debug, Clone)]
pub struct Greedy {
    pub episode: u32,
    pub trajectory: Trajectory,
}

/// Everything the run view draws: plain data, no file handles.
#[derive(Debug, Clone)]
pub struct RunModel {
    pub dir: String,
    pub cfg: Config,
    pub status: Status,
    pub rows: Vec<EpisodeRow>,
    pub tanks: Vec<TankStats>,
    /// ε of the episode under way (after the last row).
    pub epsilon: f64,
    pub steps_per_s: f64,
    pub greedy: Option<Greedy>,
    /// Why the latest checkpoint could not be played (a file being written, a damaged one).
    pub greedy_error: Option<String>,
}

/// Follows one run folder; `refresh` reads what was appended since the last call.
pub struct RunWatch {
    dir: PathBuf,
    params: Params,
    learner: Learner,
    episodes: EpisodeTail,
    traffic: Vec<RowTail<TrafficRow>>,
    /// When each tank's log, and the world's, last grew.
    grew: Vec<Instant>,
    world_grew: Option<Instant>,
    pub model: RunModel,
}

/// Whether `dir` is a run folder: it holds a `summary.json` and a `config.toml`.
pub fn is_run(dir: &Path) -> bool {
    dir.join(files::SUMMARY).is_file() && dir.join(files::CONFIG).is_file()
}

impl RunWatch {
    pub fn open(dir: &Path) -> Result<RunWatch, String> {
        let cfg = run_config(dir).map_err(|e| e.to_string())?;
        let n = cfg.run.agents as usize;
        let now = Instant::now();
        let model = RunModel {
            dir: dir.display().to_string(),
            cfg: cfg.clone(),
            status: Status::Unreadable,
            rows: Vec::new(),
            tanks: vec![TankStats::default(); n],
            epsilon: 0.0,
            steps_per_s: 0.0,
            greedy: None,
            greedy_error: None,
        };
        Ok(RunWatch {
            dir: dir.to_path_buf(),
            params: Params::from_config(&cfg),
            learner: Learner::new(&cfg, 0),
            episodes: EpisodeTail::new(dir.join(files::EPISODES)),
            traffic: (0..n).map(|i| RowTail::traffic(dir.join(files::traffic(i)))).collect(),
            grew: vec![now; n],
            world_grew: None,
            model,
        })
    }

    /// Read what the run wrote since the last call.
    pub fn refresh(&mut self) {
        let now = Instant::now();
        let m = &mut self.model;
        let before = m.rows.len();
        self.episodes.read(&mut |r| m.rows.push(r.clone()));
        if m.rows.len() > before {
            self.world_grew = Some(now);
        }
        for (i, tail) in self.traffic.iter_mut().enumerate() {
            let tank = &mut m.tanks[i];
            let seen = tank.last_episode;
            tail.read(&mut |r| tank.add(r));
            if tank.last_episode != seen {
                self.grew[i] = now;
            }
        }
        let summary = Summary::read(&self.dir);
        m.status = match &summary {
            None => Status::Unreadable,
            Some(s) => match s.status {
                RunStatus::Running => Status::Running { idle_s: self.world_grew.map(|t| t.elapsed().as_secs_f64()) },
                RunStatus::Complete => Status::Complete,
                RunStatus::Failed => Status::Failed(s.error.clone().unwrap_or_else(|| "no cause given".into())),
            },
        };
        let live = matches!(m.status, Status::Running { .. });
        let world_last = m.rows.last().map(|r| r.episode);
        for (tank, grew) in m.tanks.iter_mut().zip(&self.grew) {
            let behind = tank.last_episode < world_last;
            tank.silent = behind && (!live || now.duration_since(*grew) >= SILENT_AFTER);
        }
        m.epsilon = self.learner.epsilon(m.rows.len() as u32);
        m.steps_per_s = match (&m.status, &summary) {
            (Status::Complete | Status::Failed(_), Some(s)) => s.steps_per_s,
            _ => live_rate(&m.rows),
        };
        self.refresh_greedy();
    }

    /// Play the latest checkpoint all tanks have saved, once it is new.
    fn refresh_greedy(&mut self) {
        let m = &mut self.model;
        let n = m.cfg.run.agents as usize;
        let latest = saved_episodes(&self.dir)
            .into_iter()
            .rev()
            .find(|&k| (0..n).all(|i| checkpoint_path(&self.dir, i, k).is_file()));
        let Some(k) = latest else { return };
        if m.greedy.as_ref().is_some_and(|g| g.episode == k) {
            return;
        }
        match load_policies(&self.dir, &m.cfg, k) {
            Ok(nets) => {
                let trajectory = play(&self.params, &nets, layout(&self.params, m.cfg.run.seed));
                m.greedy = Some(Greedy { episode: k, trajectory });
                m.greedy_error = None;
            }
            // A checkpoint half written is tried again at the next refresh.
            Err(e) => m.greedy_error = Some(e.to_string()),
        }
    }
}

/// Steps per second over the last rows, on the world's clock (`elapsed_ms`).
fn live_rate(rows: &[EpisodeRow]) -> f64 {
    let w = &rows[rows.len().saturating_sub(RATE_WINDOW)..];
    let (Some(first), Some(last)) = (w.first(), w.last()) else { return 0.0 };
    let dt = (last.elapsed_ms - first.elapsed_ms) / 1e3;
    let steps: u64 = w[1..].iter().map(|r| r.steps as u64).sum();
    if dt > 0.0 { steps as f64 / dt } else { 0.0 }
}

/// Episodes per block of a curve over `episodes`: a 1-2-5 number giving at most about 100 blocks.
pub fn block_for(episodes: u32) -> u32 {
    let want = episodes.div_ceil(100).max(1);
    let mut unit = 1u32;
    loop {
        for b in [unit, 2 * unit, 5 * unit] {
            if b >= want {
                return b;
            }
        }
        unit = unit.saturating_mul(10);
    }
}
