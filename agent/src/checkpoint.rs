//! Checkpoint files: a tank's network as it was after some episodes. A file is a header (magic and
//! format version), an FNV-1a 64 checksum of the body, and the body (serde + bincode, standard
//! configuration), so a corrupt or foreign file is refused in one line instead of decoding garbage.

use crate::network::Network;
use s2es_common::digest::fnv1a;
use s2es_common::names::agent_name;
use std::path::{Path, PathBuf};

/// "S2ES network", format 1.
const MAGIC: &[u8; 8] = b"S2ESNET\x01";
const HEADER: usize = MAGIC.len() + size_of::<u64>();

/// Where tank `agent` of the run in `run_dir` keeps its network as it was after `episode` episodes.
pub fn checkpoint_path(run_dir: &Path, agent: usize, episode: u32) -> PathBuf {
    checkpoint_dir(run_dir, agent).join(format!("episode_{episode}.bin"))
}

/// Tank `agent`'s checkpoint folder.
pub fn checkpoint_dir(run_dir: &Path, agent: usize) -> PathBuf {
    run_dir.join("checkpoints").join(agent_name(agent))
}

/// A network as a checkpoint file holds it.
pub fn encode_network(net: &Network) -> Vec<u8> {
    let body = bincode::serde::encode_to_vec(net, bincode::config::standard()).expect("a network serializes");
    let mut out = Vec::with_capacity(HEADER + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&fnv1a(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// The network of a checkpoint file's bytes, or why they are not one.
pub fn decode_network(bytes: &[u8]) -> Result<Network, String> {
    if bytes.len() < HEADER || &bytes[..MAGIC.len()] != MAGIC {
        return Err("no s2es network header (a file of another format or version)".into());
    }
    let (sum, body) = bytes[MAGIC.len()..].split_at(size_of::<u64>());
    let mut stored = [0; 8];
    stored.copy_from_slice(sum);
    if u64::from_le_bytes(stored) != fnv1a(body) {
        return Err("checksum mismatch (the file is damaged)".into());
    }
    let (net, used): (Network, usize) =
        bincode::serde::decode_from_slice(body, bincode::config::standard()).map_err(|e| e.to_string())?;
    if used != body.len() {
        return Err(format!("{} trailing bytes after the network", body.len() - used));
    }
    if !net.params().iter().all(|p| p.is_finite()) {
        return Err("a parameter is not finite".into());
    }
    Ok(net)
}
