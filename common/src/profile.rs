//! Where a process's time goes, for `s2es bench`: wall time per activity, measured only when
//! `transport.profile` is on. Off, a timer is one branch and no clock read, so runs that do not ask
//! pay nothing; on or off, the records are the same.

use std::collections::BTreeMap;
use std::time::Instant;

/// What a process can be doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activity {
    /// In a barrier round (the world) or waiting for the world's next message (a tank).
    Wait,
    /// Publishing or sending knowledge.
    Publish,
    /// Draining and checking received knowledge.
    Drain,
    /// Learning steps.
    Learn,
    /// Forward passes to act, advise, or evaluate a trigger.
    Act,
    /// Writing records and checkpoints.
    Records,
    /// Stepping and sensing the minefield (the world).
    Step,
}

const NAMES: [&str; 7] = ["wait", "publish", "drain", "learn", "act", "records", "step"];

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Profile {
    on: bool,
    ns: [u64; NAMES.len()],
}

impl Profile {
    pub fn new(on: bool) -> Profile {
        Profile { on, ns: [0; NAMES.len()] }
    }

    pub fn is_on(&self) -> bool {
        self.on
    }

    /// A running timer, or None when profiling is off.
    #[inline]
    pub fn start(&self) -> Option<Instant> {
        self.on.then(Instant::now)
    }

    /// Add the time since `start` to `activity`.
    #[inline]
    pub fn stop(&mut self, activity: Activity, start: Option<Instant>) {
        if let Some(t) = start {
            self.ns[activity as usize] += t.elapsed().as_nanos() as u64;
        }
    }

    /// Seconds per activity, by name (only those that took any time).
    pub fn seconds(&self) -> BTreeMap<String, f64> {
        NAMES.iter().zip(self.ns).filter(|(_, ns)| *ns > 0).map(|(n, ns)| (n.to_string(), ns as f64 / 1e9)).collect()
    }
}
