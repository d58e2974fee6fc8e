//! The machine's own floor under a round: one world and N agent processes meeting at a barrier over
//! shared counters, waiting the way the transport waits, with no library and no message bytes in
//! between. `s2es bench` prints it beside the empty iceoryx2 round, so the transport's overhead is
//! the difference of two numbers measured in the same run.
//!
//! A round: the world bumps `round`; each agent, polling, sees it and bumps `answered`; the world,
//! polling, sees all N answers. Processes are forked (they only touch atomics, yield, sleep and
//! `_exit`, all async-signal-safe), so no binary or allocator is involved.

use crate::poll_pause;
use s2es_common::config::WaitMode;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::Instant;

#[repr(C)]
struct Shared {
    round: AtomicU32,
    answered: AtomicU32,
    /// The world's measured nanoseconds for all rounds.
    elapsed_ns: AtomicU64,
}

/// One pause of a polling loop, as the transport pauses; event waits are stood in for by futex waits
/// on the counter.
fn pause(mode: WaitMode, word: &AtomicU32, seen: u32, since: Instant) {
    if let Some(pause) = poll_pause(mode, since) {
        return pause();
    }
    let slice = libc::timespec { tv_sec: 0, tv_nsec: 2_000_000 };
    // SAFETY: a futex wait on a live, aligned u32 of a shared mapping, with a timeout.
    unsafe {
        libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAIT, seen, &slice as *const libc::timespec);
    }
}

fn wake(mode: WaitMode, word: &AtomicU32) {
    if matches!(mode, WaitMode::Event | WaitMode::Hybrid) {
        // SAFETY: a futex wake on a live, aligned u32 of a shared mapping.
        unsafe {
            libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, i32::MAX);
        }
    }
}

/// Wait until `word` reaches `target`.
fn wait_for(mode: WaitMode, word: &AtomicU32, target: u32) {
    let since = Instant::now();
    loop {
        let seen = word.load(Ordering::Acquire);
        if seen >= target {
            return;
        }
        pause(mode, word, seen, since);
    }
}

fn agent(s: &Shared, mode: WaitMode, rounds: u32) {
    for r in 1..=rounds {
        wait_for(mode, &s.round, r);
        s.answered.fetch_add(1, Ordering::AcqRel);
        wake(mode, &s.answered);
    }
}

fn world(s: &Shared, mode: WaitMode, agents: u32, rounds: u32) {
    let start = Instant::now();
    for r in 1..=rounds {
        s.round.store(r, Ordering::Release);
        wake(mode, &s.round);
        wait_for(mode, &s.answered, r * agents);
    }
    s.elapsed_ns.store(start.elapsed().as_nanos() as u64, Ordering::Release);
}

/// Mean µs of one round of `agents` + 1 processes over `rounds` rounds.
pub fn round_us(agents: u32, mode: WaitMode, rounds: u32) -> Result<f64, String> {
    let len = size_of::<Shared>();
    // SAFETY: a fresh anonymous shared mapping, unmapped below; zeroed memory is valid atomics.
    let mem = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            len,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED | libc::MAP_ANONYMOUS,
            -1,
            0,
        )
    };
    if mem == libc::MAP_FAILED {
        return Err(format!("barrier: cannot map shared memory: {}", std::io::Error::last_os_error()));
    }
    // SAFETY: the mapping is live and large enough until munmap below.
    let shared = unsafe { &*(mem as *const Shared) };
    let mut children = Vec::new();
    let mut failed = None;
    for i in 0..=agents {
        // SAFETY: the child only runs the loops above (atomics, yield, futex, clock) and `_exit`.
        match unsafe { libc::fork() } {
            -1 => {
                failed = Some(format!("barrier: cannot fork: {}", std::io::Error::last_os_error()));
                break;
            }
            0 => {
                if i == 0 {
                    world(shared, mode, agents, rounds);
                } else {
                    agent(shared, mode, rounds);
                }
                // SAFETY: leaves the forked child without running the parent's destructors.
                unsafe { libc::_exit(0) }
            }
            pid => children.push(pid),
        }
    }
    if failed.is_some() {
        // A partial barrier never completes: end it.
        for &pid in &children {
            // SAFETY: our own children.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
    }
    let mut clean = true;
    for pid in children {
        let mut status = 0;
        // SAFETY: waiting for our own child.
        unsafe { libc::waitpid(pid, &mut status, 0) };
        clean &= libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    }
    let ns = shared.elapsed_ns.load(Ordering::Acquire);
    // SAFETY: unmapping the mapping made above; no reference to it outlives this call.
    unsafe { libc::munmap(mem, len) };
    if let Some(e) = failed {
        return Err(e);
    }
    if !clean || ns == 0 {
        return Err("barrier: a process of the barrier did not finish".into());
    }
    Ok(ns as f64 / 1e3 / rounds.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_barrier_of_processes_completes_every_round() {
        for mode in [WaitMode::Yield, WaitMode::Hybrid, WaitMode::Event] {
            let us = round_us(3, mode, 200).unwrap();
            assert!(us > 0.0 && us.is_finite(), "{mode:?}: {us}");
        }
    }
}
