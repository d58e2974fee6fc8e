//! The exclusive lock of a run folder: `flock` on `<run>/.lock`, taken before anything is written, so
//! a `--force` onto a live run and two runs racing for one folder are refused before a byte changes.
//!
//! The launcher takes it and hands the same open file to the world and the agents it spawns (the fd
//! number travels in [`INHERITED_FD_ENV`]), so the folder stays locked until the last process of the
//! run has exited, even if the launcher is killed first. A world started by hand takes it itself.

use std::fs::{File, OpenOptions};
use std::os::fd::{AsRawFd, FromRawFd, RawFd};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::Path;

/// The lock file inside a run folder; never removed (a new file would be a new, free lock).
pub const LOCK_FILE: &str = ".lock";
/// Set by the launcher in its children: the fd of its open lock file, which they inherit.
pub const INHERITED_FD_ENV: &str = "S2ES_RUN_LOCK_FD";

/// Why a run folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{0} is in use by a live run (its lock is held); nothing was changed")]
    Busy(String),
    #[error("a second {who} tried to join {dir}: that run's {who} is live (its lock is held); nothing was changed")]
    SecondTank { who: String, dir: String },
    #[error("cannot lock run folder {path}: {source}")]
    Io { path: String, source: std::io::Error },
}

/// A held lock; released when the last process holding the open file exits.
#[derive(Debug)]
pub struct RunLock {
    file: File,
}

impl RunLock {
    /// Lock `dir` (which must exist) without waiting: a held lock is [`LockError::Busy`].
    pub fn acquire(dir: &Path) -> Result<RunLock, LockError> {
        RunLock::take(dir, LOCK_FILE, || LockError::Busy(dir.display().to_string()))
    }

    /// Tank `id`'s own lock in `dir` (`.lock.agent_<id>`), taken before the tank opens any record: one
    /// identity per process, whatever the transport; a second process of the same tank is refused.
    pub fn tank(dir: &Path, id: usize) -> Result<RunLock, LockError> {
        let who = crate::names::agent_name(id);
        let busy = || LockError::SecondTank { who: who.clone(), dir: dir.display().to_string() };
        RunLock::take(dir, &format!("{LOCK_FILE}.{who}"), busy)
    }

    fn take(dir: &Path, name: &str, busy: impl FnOnce() -> LockError) -> Result<RunLock, LockError> {
        let path = dir.join(name);
        let io = |source| LockError::Io { path: path.display().to_string(), source };
        // Read-only suffices for flock, and works on a lock file another user created.
        // Never through a link planted in the lock's place.
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&path)
            .or_else(|_| OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW).open(&path))
            .map_err(io)?;
        // SAFETY: flock on an fd we own; no memory is involved.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            return Err(match e.raw_os_error() {
                Some(libc::EWOULDBLOCK) => busy(),
                _ => io(e),
            });
        }
        Ok(RunLock { file })
    }

    /// In a process of a run: the lock its launcher handed down, if [`INHERITED_FD_ENV`] names an
    /// open fd on this folder's lock file; otherwise (started by hand) the lock taken anew.
    pub fn inherited_or_acquire(dir: &Path) -> Result<RunLock, LockError> {
        match inherited(dir) {
            Some(lock) => Ok(lock),
            None => RunLock::acquire(dir),
        }
    }

    /// The inherited lock of a process of a run, if any: a tank started by hand joins a run whose
    /// world holds the lock, so it takes none itself.
    pub fn inherited_only(dir: &Path) -> Option<RunLock> {
        inherited(dir)
    }

    /// The fd children must inherit (see [`INHERITED_FD_ENV`]).
    pub fn fd(&self) -> RawFd {
        self.file.as_raw_fd()
    }
}

fn inherited(dir: &Path) -> Option<RunLock> {
    let fd: RawFd = std::env::var(INHERITED_FD_ENV).ok()?.parse().ok()?;
    let want = std::fs::metadata(dir.join(LOCK_FILE)).ok()?;
    // SAFETY: fstat only writes the stat buffer.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    if fd < 0 || unsafe { libc::fstat(fd, &mut st) } != 0 {
        return None;
    }
    if st.st_dev != want.dev() || st.st_ino != want.ino() {
        return None;
    }
    // SAFETY: the fd is open (fstat succeeded), refers to our lock file, and nothing else owns it.
    let file = unsafe { File::from_raw_fd(fd) };
    // Our own children (none today) must not inherit it by accident.
    unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
    Some(RunLock { file })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_one_folder_is_refused_until_the_first_is_dropped() {
        let dir = std::env::temp_dir().join(format!("s2es-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = RunLock::acquire(&dir).unwrap();
        assert!(matches!(RunLock::acquire(&dir), Err(LockError::Busy(_))));
        drop(first);
        assert!(RunLock::acquire(&dir).is_ok());
        let tank = RunLock::tank(&dir, 1).unwrap();
        let e = RunLock::tank(&dir, 1).unwrap_err().to_string();
        assert!(e.starts_with("a second agent_1 tried to join "), "{e}");
        assert!(RunLock::tank(&dir, 2).is_ok(), "each tank has its own lock");
        assert!(RunLock::acquire(&dir).is_ok(), "a tank's lock is not the folder's");
        drop(tank);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
