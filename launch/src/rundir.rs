//! A run folder (docs/architecture.md, "Records"): locked, then created before the run, `summary.json`
//! marked `running` until the run ends, so an interrupted run never looks complete.

use s2es_common::Config;
use s2es_common::config::RecordFormat;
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
    #[error(
        "{path} can be written by other users ({why}), who could plant links in it that a run would follow; chmod go-w it, or choose another --out"
    )]
    Shared { path: String, why: String },
    /// The folder's part of the backend (a Zenoh run's certificates) could not be made or written.
    #[error("{0}")]
    Credentials(String),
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
        refuse_shared(path)?;
        create(path)?;
        refuse_shared(path)?;
        let lock = RunLock::acquire(path)?;
        let episodes = [RecordFormat::Csv, RecordFormat::CsvGz].map(|f| f.path(&path.join(files::EPISODES)));
        let holds_run =
            episodes.iter().chain(&[path.join(files::SUMMARY), path.join(files::CONFIG)]).any(|f| f.exists());
        if holds_run && !force {
            return Err(RunDirError::Occupied(path.display().to_string()));
        }
        if holds_run {
            for f in episodes.iter().chain(&[path.join(files::SUMMARY)]) {
                let _ = std::fs::remove_file(f);
            }
            let _ = std::fs::remove_dir_all(path.join(files::TRAFFIC_DIR));
            let _ = std::fs::remove_dir_all(path.join("checkpoints"));
        }
        for sub in [files::TRAFFIC_DIR, files::LOGS_DIR] {
            create(&path.join(sub))?;
            // A link planted in place of a subfolder would take the run's records elsewhere.
            if std::fs::symlink_metadata(path.join(sub)).is_ok_and(|m| !m.is_dir()) {
                return Err(RunDirError::Shared {
                    path: path.join(sub).display().to_string(),
                    why: "it is a link, not a folder".into(),
                });
            }
        }
        // Before config.toml: a folder whose credentials failed does not look like it holds a run.
        s2es_link::prepare(cfg, path).map_err(RunDirError::Credentials)?;
        let config = path.join(files::CONFIG);
        if let Err(source) = s2es_common::bounded::write_file(&config, to_toml(cfg)) {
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

/// A run folder (if it exists) and the folder it is in must be writable by this user alone, as ssh
/// asks of a home folder: else another user could swap in links before the run writes through them.
/// A sticky folder (`/tmp`) is fine as a parent: there no one removes or renames another's entries.
fn refuse_shared(path: &Path) -> Result<(), RunDirError> {
    use std::os::unix::fs::MetadataExt;
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    let check = |p: &Path, parent: bool| -> Result<(), RunDirError> {
        let Ok(m) = std::fs::symlink_metadata(p) else { return Ok(()) };
        let others_write = m.mode() & 0o022 != 0;
        let sticky = m.mode() & 0o1000 != 0;
        let why = if !parent && m.file_type().is_symlink() {
            Some("it is a symbolic link".to_string())
        } else if m.uid() != me && m.uid() != 0 && !parent {
            Some(format!("it belongs to uid {}", m.uid()))
        } else if others_write && !(parent && sticky) {
            Some(format!("mode {:o}", m.mode() & 0o7777))
        } else {
            None
        };
        match why {
            Some(why) => Err(RunDirError::Shared { path: p.display().to_string(), why }),
            None => Ok(()),
        }
    };
    check(&abs, false)?;
    match abs.parent() {
        Some(parent) => check(parent, true),
        None => Ok(()),
    }
}
