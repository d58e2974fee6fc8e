//! The launcher's children (a sweep's `s2es run`s, a run's world and tanks): how each starts with its
//! stderr in a file of the run folder, how it is signalled, and what its stderr's last line says.

use std::os::fd::AsRawFd;
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// Bytes of a child's stderr file reserved up front, so its last line fits even on a full disk.
const STDERR_RESERVE: libc::off_t = 4096;

/// Why a child did not start.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The file a child's stderr goes to: named, since "cannot start" would blame the binary.
    #[error("cannot write {path}: {source}")]
    StderrFile { path: String, source: std::io::Error },
    #[error("cannot start {who}: {source}")]
    Spawn { who: String, source: std::io::Error },
}

/// Start `cmd` (named `who` in errors) with no stdin, no stdout, and its stderr into `stderr`.
pub fn spawn_logged(cmd: &mut Command, who: &str, stderr: &Path) -> Result<Child, SpawnError> {
    let err_log = s2es_common::bounded::create_file(stderr)
        .map_err(|source| SpawnError::StderrFile { path: stderr.display().to_string(), source })?;
    // SAFETY: fallocate on an fd we own; failure (e.g. no space) only loses the reservation.
    unsafe { libc::fallocate(err_log.as_raw_fd(), libc::FALLOC_FL_KEEP_SIZE, 0, STDERR_RESERVE) };
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err_log)
        .spawn()
        .map_err(|source| SpawnError::Spawn { who: who.to_string(), source })
}

/// Send `sig` (e.g. SIGINT, to forward a Ctrl-C or a SIGTERM as a request to stop) to `child`, unless
/// it has exited: once reaped, its pid may belong to another process.
pub fn signal(child: &mut Child, sig: libc::c_int) {
    if matches!(child.try_wait(), Ok(None)) {
        // SAFETY: kill has no memory effects; the child is ours and not yet reaped.
        unsafe { libc::kill(child.id() as libc::pid_t, sig) };
    }
}

/// The last line a process printed on stderr, trimmed, if any: blank lines and a panic trace's
/// trailing `note:` aside, so the line is the cause.
pub fn last_line(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines().rev().map(str::trim).find(|l| !l.is_empty() && !l.starts_with("note:")).map(String::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("s2es-child-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_last_line_is_the_cause_not_a_note_or_a_blank() {
        let dir = scratch("last");
        let path = dir.join("x.stderr");
        std::fs::write(&path, "starting\nerror: disk full\n\nnote: run with `RUST_BACKTRACE=1`\n  \n").unwrap();
        assert_eq!(last_line(&path).as_deref(), Some("error: disk full"));
        std::fs::write(&path, "  world: error: agent_1 is dead  ").unwrap();
        assert_eq!(last_line(&path).as_deref(), Some("world: error: agent_1 is dead"));
        std::fs::write(&path, "\n\n").unwrap();
        assert_eq!(last_line(&path), None);
        assert_eq!(last_line(&dir.join("missing")), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_child_writes_its_stderr_to_the_file_and_can_be_signalled() {
        let dir = scratch("spawn");
        let path = dir.join("sh.stderr");
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo 'error: said why' >&2; exec sleep 30"]);
        let mut child = spawn_logged(&mut cmd, "sh", &path).unwrap();
        // The line is there before the signal ends the child.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while last_line(&path).is_none() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        signal(&mut child, libc::SIGTERM);
        let st = child.wait().unwrap();
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(st.signal(), Some(libc::SIGTERM));
        assert_eq!(last_line(&path).as_deref(), Some("error: said why"));
        // A reaped child is not signalled again (its pid may be another process's by now).
        signal(&mut child, libc::SIGKILL);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unwritable_stderr_file_is_named_and_nothing_starts() {
        let dir = scratch("nofile");
        let path = dir.join("in/the/way.stderr");
        let e = spawn_logged(&mut Command::new("true"), "true", &path).unwrap_err();
        assert!(matches!(e, SpawnError::StderrFile { .. }), "{e}");
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        let e = spawn_logged(&mut Command::new("/no/such/binary"), "nobody", &dir.join("n.stderr")).unwrap_err();
        assert!(e.to_string().starts_with("cannot start nobody: "), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
