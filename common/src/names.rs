//! The names every process of a run agrees on, whatever the transport: the run's namespace (from its
//! folder), each tank's name, and the knowledge queues' default depth.

use std::path::Path;

/// Tank `i` as every process, node, key, file and message names it: `agent_<i>` (the paper's tanks are
/// its agents). Formatted in place (`format!("{} …", Tank(i))`) or as a [`String`] by [`agent_name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tank(pub usize);

impl std::fmt::Display for Tank {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "agent_{}", self.0)
    }
}

/// The name of tank `i` everywhere (node, key, log): `agent_<i>`.
pub fn agent_name(i: usize) -> String {
    Tank(i).to_string()
}

/// The name of the world process everywhere: `world`.
pub const WORLD: &str = "world";

/// How many knowledge messages of one kind a tank may have queued per phase, by default (iceoryx2's
/// `knowledge_per_phase`): every algorithm publishes at most one experience per agent per phase; the
/// rest is margin.
pub const DEFAULT_KNOWLEDGE_PER_PHASE: usize = 4;

/// A short namespace that is stable for a run folder: `s2es_<12 hex digits of FNV-1a>_` of the canonical
/// absolute path, so a world and agents started by hand with the same run folder agree. Call it once
/// the folder exists (a missing folder hashes its absolute, uncanonicalized path).
pub fn namespace_for(run_dir: &Path) -> String {
    let path = std::fs::canonicalize(run_dir)
        .or_else(|_| std::path::absolute(run_dir))
        .unwrap_or_else(|_| run_dir.to_path_buf());
    let h = crate::digest::fnv1a(path.as_os_str().as_encoded_bytes());
    format!("s2es_{:012x}_", h >> 16)
}
