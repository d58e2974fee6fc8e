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
