//! The names every process of a run agrees on, whatever the transport: the run's namespace (from its
//! folder), each tank's name, and the knowledge queues' default depth.

use std::path::Path;

/// The name of agent `i` everywhere (node, key, log): `agent_<i>`.
pub fn agent_name(i: usize) -> String {
    format!("agent_{i}")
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
