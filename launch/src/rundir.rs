//! A run folder (architecture.md, "Records"): created before the run, `summary.json` marked
//! `running` until the run ends, so an interrupted run never looks complete.

use s2es_common::Config;
use s2es_common::config::build::to_toml;
use s2es_common::records::{RecordError, RunStatus, Summary, files, first_last_mean};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{0} already holds a run; choose another --out, or pass --force to overwrite it")]
    Occupied(String),
    #[error("cannot create run folder {path}: {source}")]
    Create { path: String, source: std::io::Error },
    #[error("{0}")]
    Record(#[from] RecordError),
}

pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// Create the folder with `config.toml` and a `running` summary.
    pub fn prepare(path: &Path, cfg: &Config, force: bool) -> Result<RunDir, RunDirError> {
        let holds_run = [files::EPISODES, files::SUMMARY, files::CONFIG].iter().any(|f| path.join(f).exists());
        if holds_run && !force {
            return Err(RunDirError::Occupied(path.display().to_string()));
        }
        let create = |p: &Path| {
            std::fs::create_dir_all(p).map_err(|source| RunDirError::Create { path: p.display().to_string(), source })
        };
        create(path)?;
        if holds_run {
            for f in [files::EPISODES, files::SUMMARY] {
                let _ = std::fs::remove_file(path.join(f));
            }
            let _ = std::fs::remove_dir_all(path.join(files::TRAFFIC_DIR));
        }
        create(&path.join(files::TRAFFIC_DIR))?;
        create(&path.join(files::LOGS_DIR))?;
        std::fs::write(path.join(files::CONFIG), to_toml(cfg))
            .map_err(|source| RunDirError::Create { path: path.join(files::CONFIG).display().to_string(), source })?;
        let dir = RunDir { path: path.to_path_buf() };
        dir.summary(cfg, RunStatus::Running, None, &Default::default(), 0.0).write(&dir.path)?;
        Ok(dir)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The summary of a run from what the world counted.
    pub fn summary(
        &self,
        cfg: &Config,
        status: RunStatus,
        error: Option<String>,
        t: &s2es_world::driver::RunTotals,
        wall_s: f64,
    ) -> Summary {
        let per_episode = |v: u64| if t.episodes == 0 { 0.0 } else { v as f64 / t.episodes as f64 };
        let (f500, l500) = first_last_mean(&t.success_rates, 500);
        let (f1000, l1000) = first_last_mean(&t.success_rates, 1000);
        Summary {
            status,
            error,
            algo: cfg.run.algo.name().to_string(),
            agents: cfg.run.agents,
            bombs: cfg.run.bombs,
            size: cfg.run.size,
            seed: cfg.run.seed,
            transport: format!("{:?}", cfg.transport.kind).to_lowercase(),
            episodes_planned: cfg.run.episodes,
            episodes_done: t.episodes,
            steps: t.steps,
            packets: t.packets,
            communications: t.communications,
            coordination: t.coordination,
            packets_per_episode: per_episode(t.packets),
            communications_per_episode: per_episode(t.communications),
            success_rate_first_500: f500,
            success_rate_last_500: l500,
            success_rate_first_1000: f1000,
            success_rate_last_1000: l1000,
            wall_s,
            steps_per_s: if wall_s > 0.0 { t.steps as f64 / wall_s } else { 0.0 },
        }
    }
}
