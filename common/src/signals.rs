//! Termination signals as a flag the drivers poll, so a process asked to stop flushes its records
//! and leaves its shared memory cleanly instead of dying mid-write.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// After this, SIGINT and SIGTERM set the flag that [`stop_requested`] reads instead of killing.
pub fn catch_termination() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(sig, on_signal as *const () as libc::sighandler_t);
        }
    }
}

/// Ignore SIGINT: a process that follows another (an agent follows its world) leaves when told to,
/// so a Ctrl-C on the terminal does not tear the run apart before the world has flushed.
pub fn ignore_interrupt() {
    // SAFETY: installing SIG_IGN has no preconditions.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_IGN);
    }
}

pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Set by the launcher in its children: its pid, so a child can tell that its launcher is gone.
pub const LAUNCHER_PID_ENV: &str = "S2ES_LAUNCHER_PID";

/// The launcher a process was spawned by (none when started by hand).
#[derive(Debug, Clone, Copy)]
pub struct Launcher {
    pid: Option<libc::pid_t>,
}

impl Launcher {
    /// The launcher named by [`LAUNCHER_PID_ENV`], if this process was spawned by one.
    pub fn from_env() -> Launcher {
        Launcher { pid: std::env::var(LAUNCHER_PID_ENV).ok().and_then(|p| p.parse().ok()) }
    }

    /// Why this process should stop on its own: its launcher died (it was reparented).
    pub fn gone(&self) -> Option<String> {
        let pid = self.pid?;
        // SAFETY: getppid has no preconditions.
        (unsafe { libc::getppid() } != pid).then(|| format!("the launcher (pid {pid}) is gone"))
    }
}

/// In a spawned child, between fork and exec: die with SIGTERM when the launcher dies, and fail the
/// spawn if it already died (then the child would never get the signal). Async-signal-safe.
pub fn die_with_parent(parent: libc::pid_t) -> std::io::Result<()> {
    // SAFETY: prctl and getppid are async-signal-safe and touch no memory of ours.
    unsafe {
        if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        if libc::getppid() != parent {
            return Err(std::io::Error::other("the launcher is gone"));
        }
    }
    Ok(())
}

/// A panic prints one line on stderr, `<role>: panic: <message> at <file:line>`, not a trace: the
/// launcher puts the last line of a child's stderr into the run's summary.
pub fn one_line_panics(role: &str) {
    let role = role.to_string();
    std::panic::set_hook(Box::new(move |info| {
        let msg = panic_text(info.payload());
        let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        say(&format!("{role}: panic: {}{at}", msg.replace('\n', " ")));
    }));
}

/// One line on stderr that never panics itself (`eprintln!` does when stderr is on a full disk).
pub fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The text of a panic's payload (a `&str` or a `String`).
pub fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown cause".into())
}
