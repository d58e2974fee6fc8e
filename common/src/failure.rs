//! Why a run failed, as one record (who, what, when): what a tank leaves in its failure file, the world
//! and the launcher put into `summary.json`, and `s2es collect` and `s2es report` read back. Programs
//! decide on its fields, never on its text.

use crate::{bounded, files};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

/// Largest failure file: one record of a few hundred bytes in practice.
pub const MAX_FAILURE_BYTES: u64 = 64 << 10;

/// The launcher's name in a record: the process that saw the others' exit statuses (`s2es run`).
pub const LAUNCHER: &str = "launcher";

/// The cause of a failed run, as the process that recorded it saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The process the failure is about, as every file names it (`world`, `agent_1`, `launcher`): the
    /// one that died, broke the protocol or stopped the run; what a researcher greps runs by.
    pub who: String,
    /// What happened to it, by kind: to count failures across a study without reading lines.
    pub what: What,
    /// The line that says so, for people: what `s2es run` printed about it.
    pub message: String,
    /// Who recorded it: `who` itself when it said why, else the process that saw it go (a tank killed
    /// without a word is named by the world that lost it, or by the launcher that reaped it).
    pub seen_by: String,
    /// The episode under way (0-based, as `episodes.csv` counts), when the recorder knew it: how far
    /// the run got, and whether failures cluster at some point of training.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<u32>,
    /// When it was recorded, in ms since the Unix epoch: of several records, the earliest is the
    /// cause and the rest its consequences.
    pub unix_ms: u64,
}

/// What happened to the process a [`Failure`] is about.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum What {
    /// Gone without a word, as a peer saw it: its process exited or was killed.
    Dead,
    /// Killed by a signal, as the launcher saw its exit status.
    Killed { signal: i32 },
    /// Exited with a code other than 0, as the launcher saw its exit status.
    Exited { code: i32 },
    /// Did not answer within the bounded wait.
    Stalled { waited_ms: u64 },
    /// Sent a message the protocol does not allow at that point.
    Protocol,
    /// Sent a message that failed a check of its values (`message_kind`, e.g. `a reply`); nothing acted on it.
    Rejected { message_kind: String },
    /// Stopped on request: a termination signal, or its launcher gone.
    Stopped,
    /// The transport failed under it (middleware, a send that reached too few, an unusable endpoint).
    Transport,
    /// A record or file could not be written or read (e.g. a full disk).
    Io,
    /// The run's configuration or folder was unusable.
    Config,
    /// Anything else; `message` says what.
    Other,
}

/// Now, as [`Failure::unix_ms`] counts.
pub fn unix_ms_now() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl Failure {
    /// `who`'s failure as `seen_by` records it now.
    pub fn new(who: impl Into<String>, what: What, message: impl std::fmt::Display, seen_by: &str) -> Failure {
        let (who, message, seen_by) = (who.into(), message.to_string(), seen_by.into());
        Failure { who, what, message, seen_by, episode: None, unix_ms: unix_ms_now() }
    }

    /// The same record, in `episode`.
    pub fn in_episode(self, episode: Option<u32>) -> Failure {
        Failure { episode, ..self }
    }

    /// Whether this record is a witness's word on a process gone without one.
    pub fn is_dead_unexplained(&self) -> bool {
        self.what == What::Dead && self.seen_by != self.who
    }

    /// Leave this record as `role`'s failure file, written aside and renamed so a reader never sees
    /// half of one, and never through a link planted where it goes.
    pub fn write(&self, run_dir: &Path, role: &str) -> std::io::Result<()> {
        let path = run_dir.join(files::failure(role));
        let tmp = run_dir.join(format!("{}.tmp", files::failure(role)));
        let json = serde_json::to_string(self).expect("a failure serializes") + "\n";
        bounded::replace_file(&path, &tmp, json)
    }

    /// `role`'s failure file, if it holds a record: a regular file reached without a link, within
    /// [`MAX_FAILURE_BYTES`].
    pub fn read(run_dir: &Path, role: &str) -> Option<Failure> {
        let bytes = bounded::read_regular(&run_dir.join(files::failure(role)), MAX_FAILURE_BYTES, "failure file");
        serde_json::from_slice(&bytes.ok()?).ok()
    }

    /// The earliest failure file of `roles` recorded at or after `since_ms`: the first process that
    /// stopped the run on purpose left its record before it went; what the others found after that
    /// is a consequence. Older files (an earlier attempt in the folder) are passed over.
    pub fn earliest(run_dir: &Path, roles: impl IntoIterator<Item = String>, since_ms: u64) -> Option<Failure> {
        roles
            .into_iter()
            .filter_map(|role| Failure::read(run_dir, &role))
            .filter(|f| f.unix_ms >= since_ms)
            .min_by_key(|f| f.unix_ms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("s2es-failure-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join(files::LOGS_DIR)).unwrap();
        dir
    }

    #[test]
    fn a_failure_file_reads_back_as_written_and_the_earliest_is_the_cause() {
        let dir = scratch("round-trip");
        let first = Failure::new(
            "agent_2",
            What::Rejected { message_kind: "a reply".into() },
            "world rejected a reply from agent_2: action is 9",
            "agent_0",
        )
        .in_episode(Some(7));
        first.write(&dir, "agent_0").unwrap();
        assert_eq!(Failure::read(&dir, "agent_0"), Some(first.clone()));
        assert!(!dir.join(format!("{}.tmp", files::failure("agent_0"))).exists(), "nothing left aside");
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(files::failure("agent_0"))).unwrap()).unwrap();
        assert_eq!(json["what"], serde_json::json!({"kind": "rejected", "message_kind": "a reply"}));
        assert_eq!(
            (json["who"].as_str(), json["seen_by"].as_str(), json["episode"].as_u64()),
            (Some("agent_2"), Some("agent_0"), Some(7))
        );
        let later =
            Failure { unix_ms: first.unix_ms + 5, ..Failure::new("world", What::Dead, "world is dead", "agent_1") };
        later.write(&dir, "agent_1").unwrap();
        let roles = || (0..3).map(crate::names::agent_name);
        assert_eq!(Failure::earliest(&dir, roles(), 0), Some(first.clone()));
        assert_eq!(Failure::earliest(&dir, roles(), first.unix_ms + 1), Some(later), "older records passed over");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failure_file_that_is_a_link_or_not_a_record_is_not_read() {
        let dir = scratch("hostile");
        let record = Failure::new("agent_0", What::Io, "No space left on device", "agent_0");
        record.write(&dir, "agent_0").unwrap();
        std::os::unix::fs::symlink(dir.join(files::failure("agent_0")), dir.join(files::failure("agent_1"))).unwrap();
        assert_eq!(Failure::read(&dir, "agent_1"), None, "a link is not followed");
        std::fs::write(dir.join(files::failure("agent_2")), "agent_2 is dead\n").unwrap();
        assert_eq!(Failure::read(&dir, "agent_2"), None, "a line of text is not a record");
        std::fs::write(dir.join(files::failure("agent_2")), vec![b' '; MAX_FAILURE_BYTES as usize + 1]).unwrap();
        assert_eq!(Failure::read(&dir, "agent_2"), None, "too large");
        // A link where the file goes is replaced by the record, never written through.
        record.write(&dir, "agent_1").unwrap();
        assert!(!std::fs::symlink_metadata(dir.join(files::failure("agent_1"))).unwrap().file_type().is_symlink());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
