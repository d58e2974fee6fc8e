//! A run folder (docs/architecture.md, "Records"): locked, then created before the run, `summary.json`
//! marked `running` until the run ends, so an interrupted run never looks complete.

use s2es_common::Config;
use s2es_common::config::build::to_toml;
use s2es_common::files;
use s2es_common::records::{RecordError, RunStatus, Summary};
use s2es_common::runlock::{LockError, RunLock};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{0} already holds a run; choose another --out, or pass --force to overwrite it")]
    Occupied(String),
    #[error("cannot create run folder {path}: {source}")]
    Create { path: String, source: std::io::Error },
    #[error("{0}")]
    Record(#[from] RecordError),
    #[error("{0}")]
    Lock(#[from] LockError),
}

/// How a started run ended without completing, as the one line the user sees.
#[derive(Debug, thiserror::Error)]
pub enum RunFailure {
    #[error("run failed: {0}")]
    Failed(String),
    #[error("interrupted: {0}")]
    Interrupted(String),
}

/// A prepared run folder, locked for as long as this value (and the children it is handed to) live.
pub struct RunDir {
    path: PathBuf,
    lock: RunLock,
}

impl RunDir {
    /// Lock the folder, then create it with `config.toml` and a `running` summary. Nothing in it is
    /// read or removed before the lock is held, so a live run's folder is never touched.
    pub fn prepare(path: &Path, cfg: &Config, force: bool) -> Result<RunDir, RunDirError> {
        let create = |p: &Path| {
            std::fs::create_dir_all(p).map_err(|source| RunDirError::Create { path: p.display().to_string(), source })
        };
        create(path)?;
        let lock = RunLock::acquire(path)?;
        let holds_run = [files::EPISODES, files::SUMMARY, files::CONFIG].iter().any(|f| path.join(f).exists());
        if holds_run && !force {
            return Err(RunDirError::Occupied(path.display().to_string()));
        }
        if holds_run {
            for f in [files::EPISODES, files::SUMMARY] {
                let _ = std::fs::remove_file(path.join(f));
            }
            let _ = std::fs::remove_dir_all(path.join(files::TRAFFIC_DIR));
            let _ = std::fs::remove_dir_all(path.join("checkpoints"));
        }
        create(&path.join(files::TRAFFIC_DIR))?;
        create(&path.join(files::LOGS_DIR))?;
        let config = path.join(files::CONFIG);
        if let Err(source) = std::fs::write(&config, to_toml(cfg)) {
            // A half-written config.toml would make the folder look like it holds a run.
            let _ = std::fs::remove_file(&config);
            return Err(RecordError { path: config, source }.into());
        }
        let dir = RunDir { path: path.to_path_buf(), lock };
        Summary::new(cfg, RunStatus::Running, None, &Default::default(), 0.0).write(&dir.path)?;
        Ok(dir)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The lock's fd, for the run's children to inherit.
    pub fn lock_fd(&self) -> std::os::fd::RawFd {
        self.lock.fd()
    }
}
