//! What a run leaves behind: episode rows, per-agent traffic rows, the summary, and a CSV writer that
//! flushes often enough that a killed run keeps nearly everything it wrote.

use crate::config::Config;
use crate::files;
use crate::messages::KnowledgeKind;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why a record could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct RecordError {
    pub path: PathBuf,
    #[source]
    pub source: io::Error,
}

/// A CSV file written row by row, flushed at most every half second and on `finish`. Rows are
/// collected whole and written at row boundaries, so a killed writer never leaves half a row.
pub struct CsvWriter {
    path: PathBuf,
    file: File,
    pending: String,
    last_flush: Instant,
}

impl CsvWriter {
    /// Create (truncate) the file and write the header.
    pub fn create(path: &Path, header: &str) -> Result<CsvWriter, RecordError> {
        let wrap = |source| RecordError { path: path.to_path_buf(), source };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(wrap)?;
        }
        let file = File::create(path).map_err(wrap)?;
        let mut w = CsvWriter { path: path.to_path_buf(), file, pending: String::new(), last_flush: Instant::now() };
        w.row(header)?;
        w.flush()?;
        Ok(w)
    }

    pub fn row(&mut self, line: &str) -> Result<(), RecordError> {
        self.pending.push_str(line);
        self.pending.push('\n');
        if self.pending.len() > 1 << 16 || self.last_flush.elapsed() > Duration::from_millis(500) {
            self.flush()?;
        }
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.last_flush = Instant::now();
        let result = self.file.write_all(self.pending.as_bytes());
        self.pending.clear();
        result.map_err(|source| RecordError { path: self.path.clone(), source })
    }
}

impl Drop for CsvWriter {
    /// A driver that fails still leaves every row it produced on disk.
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// One row of `episodes.csv`, written by the world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeRow {
    pub episode: u32,
    pub successes: u32,
    pub success_rate: f64,
    pub mines: u32,
    pub collisions: u32,
    pub timeouts: u32,
    pub steps: u32,
    /// Knowledge-transfer packets sent by all tanks in the episode (docs/model.md §7).
    pub packets: u64,
    /// Knowledge-transfer sends by all tanks in the episode.
    pub communications: u64,
    /// Coordination messages world ⇄ agents in the episode (kept apart from knowledge).
    pub coordination: u64,
    /// Wall time since the first episode started, after the handshake (timing column: may differ
    /// between runs of one seed).
    pub elapsed_ms: f64,
}

impl EpisodeRow {
    pub const HEADER: &'static str =
        "episode,successes,success_rate,mines,collisions,timeouts,steps,packets,communications,coordination,elapsed_ms";

    /// Read a row back (`None` for the header or a malformed line).
    pub fn parse(line: &str) -> Option<EpisodeRow> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != Self::HEADER.split(',').count() {
            return None;
        }
        Some(EpisodeRow {
            episode: f[0].parse().ok()?,
            successes: f[1].parse().ok()?,
            success_rate: f[2].parse().ok()?,
            mines: f[3].parse().ok()?,
            collisions: f[4].parse().ok()?,
            timeouts: f[5].parse().ok()?,
            steps: f[6].parse().ok()?,
            packets: f[7].parse().ok()?,
            communications: f[8].parse().ok()?,
            coordination: f[9].parse().ok()?,
            elapsed_ms: f[10].parse().ok()?,
        })
    }

    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{:.3}",
            self.episode,
            self.successes,
            self.success_rate,
            self.mines,
            self.collisions,
            self.timeouts,
            self.steps,
            self.packets,
            self.communications,
            self.coordination,
            self.elapsed_ms
        )
    }
}

/// Counts of one knowledge kind in one episode, from one tank's side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct KindCounts {
    /// Sends (communications) this tank made.
    pub sent: u64,
    /// Packets in those sends.
    pub packets: u64,
    /// Receivers those sends reached.
    pub deliveries: u64,
    pub bytes_sent: u64,
    /// Messages this tank received from peers.
    pub received: u64,
    pub bytes_received: u64,
}

/// Knowledge kinds in column order of a traffic log.
pub const KINDS: [(KnowledgeKind, &str); 5] = [
    (KnowledgeKind::Augmented, "augmented"),
    (KnowledgeKind::Regular, "regular"),
    (KnowledgeKind::Inquiry, "inquiry"),
    (KnowledgeKind::Answer, "answer"),
    (KnowledgeKind::Episode, "episode"),
];

fn kind_index(kind: KnowledgeKind) -> usize {
    KINDS.iter().position(|(k, _)| *k == kind).expect("every kind has columns")
}

/// One tank's traffic in one episode: coordination apart from knowledge (docs/model.md §7).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TrafficRow {
    pub episode: u32,
    pub coord_received: u64,
    pub coord_bytes_received: u64,
    pub coord_sent: u64,
    pub coord_bytes_sent: u64,
    pub kinds: [KindCounts; KINDS.len()],
    /// eTL: forward passes this tank ran on other tanks' observations (the O(n²) work of advising).
    pub forward_passes_for_others: u64,
}

impl TrafficRow {
    pub fn kind_mut(&mut self, kind: KnowledgeKind) -> &mut KindCounts {
        &mut self.kinds[kind_index(kind)]
    }
    pub fn header() -> String {
        let mut h = String::from("episode,coord_received,coord_bytes_received,coord_sent,coord_bytes_sent");
        for (_, name) in KINDS {
            for col in ["sent", "packets", "deliveries", "bytes_sent", "received", "bytes_received"] {
                h.push_str(&format!(",{name}_{col}"));
            }
        }
        h.push_str(",forward_passes_for_others");
        h
    }

    pub fn csv(&self) -> String {
        let mut s = format!(
            "{},{},{},{},{}",
            self.episode, self.coord_received, self.coord_bytes_received, self.coord_sent, self.coord_bytes_sent
        );
        for k in &self.kinds {
            s.push_str(&format!(
                ",{},{},{},{},{},{}",
                k.sent, k.packets, k.deliveries, k.bytes_sent, k.received, k.bytes_received
            ));
        }
        s.push_str(&format!(",{}", self.forward_passes_for_others));
        s
    }
}

/// Run outcome as `summary.json` states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Started, not finished (or killed without a chance to say so).
    Running,
    Complete,
    Failed,
}

/// `summary.json`: totals, wall time, exit status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub status: RunStatus,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub error: Option<String>,
    pub algo: String,
    pub agents: u32,
    pub bombs: u32,
    pub size: u32,
    pub seed: u64,
    pub transport: String,
    pub episodes_planned: u32,
    pub episodes_done: u32,
    pub steps: u64,
    pub packets: u64,
    pub communications: u64,
    pub coordination: u64,
    pub packets_per_episode: f64,
    pub communications_per_episode: f64,
    pub success_rate_first_500: f64,
    pub success_rate_last_500: f64,
    pub success_rate_first_1000: f64,
    pub success_rate_last_1000: f64,
    pub wall_s: f64,
    pub steps_per_s: f64,
    /// The world's own clock from the first episode to the last (no start-up or teardown).
    #[serde(default)]
    pub stepping_s: f64,
    /// Mean µs of one empty world↔agent round, if `transport.probe_rounds` asked for it.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub probe_round_us: Option<f64>,
    /// The world's seconds per activity, if `transport.profile` asked for them.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub profile: Option<std::collections::BTreeMap<String, f64>>,
}

/// What the world counted over a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunTotals {
    pub episodes: u32,
    pub steps: u64,
    pub packets: u64,
    pub communications: u64,
    pub coordination: u64,
    /// Success rate of every episode, in order.
    pub success_rates: Vec<f64>,
    /// `elapsed_ms` of the last episode.
    pub elapsed_ms: f64,
    pub probe_round_us: Option<f64>,
    pub profile: Option<std::collections::BTreeMap<String, f64>>,
}

impl RunTotals {
    pub fn add(&mut self, row: &EpisodeRow) {
        self.episodes += 1;
        self.steps += row.steps as u64;
        self.packets += row.packets;
        self.communications += row.communications;
        self.coordination += row.coordination;
        self.success_rates.push(row.success_rate);
        self.elapsed_ms = row.elapsed_ms;
    }
}

impl Summary {
    /// The summary of a run configured by `cfg` from what the world counted.
    pub fn new(cfg: &Config, status: RunStatus, error: Option<String>, t: &RunTotals, wall_s: f64) -> Summary {
        let per_episode = |v: u64| if t.episodes == 0 { 0.0 } else { v as f64 / t.episodes as f64 };
        let (f500, l500) = first_last_mean(&t.success_rates, 500);
        let (f1000, l1000) = first_last_mean(&t.success_rates, 1000);
        Summary {
            status,
            error,
            algo: cfg.run.algo.name().to_string(),
            agents: cfg.run.agents,
            bombs: cfg.run.bombs,
            size: cfg.run.size,
            seed: cfg.run.seed,
            transport: format!("{:?}", cfg.transport.kind).to_lowercase(),
            episodes_planned: cfg.run.episodes,
            episodes_done: t.episodes,
            steps: t.steps,
            packets: t.packets,
            communications: t.communications,
            coordination: t.coordination,
            packets_per_episode: per_episode(t.packets),
            communications_per_episode: per_episode(t.communications),
            success_rate_first_500: f500,
            success_rate_last_500: l500,
            success_rate_first_1000: f1000,
            success_rate_last_1000: l1000,
            wall_s,
            steps_per_s: if wall_s > 0.0 { t.steps as f64 / wall_s } else { 0.0 },
            stepping_s: t.elapsed_ms / 1e3,
            probe_round_us: t.probe_round_us,
            profile: t.profile.clone(),
        }
    }

    pub fn write(&self, dir: &Path) -> Result<(), RecordError> {
        let path = dir.join(files::SUMMARY);
        let tmp = dir.join(".summary.json.tmp");
        let text = serde_json::to_string_pretty(self).expect("summary serializes") + "\n";
        // Written aside and renamed, so a reader never sees half a summary.
        let aside = std::fs::write(&tmp, &text).and_then(|_| std::fs::rename(&tmp, &path));
        let Err(source) = aside else { return Ok(()) };
        let _ = std::fs::remove_file(&tmp);
        // A full disk has no room for a second copy, but the old summary's blocks take the new one.
        overwrite_in_place(&path, text.as_bytes()).map_err(|_| RecordError { path, source })
    }

    pub fn read(dir: &Path) -> Option<Summary> {
        let text = std::fs::read_to_string(dir.join(files::SUMMARY)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// Replace an existing file's bytes without allocating new blocks where the old ones suffice.
fn overwrite_in_place(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
    f.write_all(bytes)?;
    f.set_len(bytes.len() as u64)?;
    f.sync_data()
}

/// Mean success rate of the first and last `k` of a run's episodes.
pub fn first_last_mean(rates: &[f64], k: usize) -> (f64, f64) {
    let mean = |s: &[f64]| if s.is_empty() { 0.0 } else { s.iter().sum::<f64>() / s.len() as f64 };
    let k = k.min(rates.len());
    (mean(&rates[..k]), mean(&rates[rates.len() - k..]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_rows_read_back() {
        let row = EpisodeRow {
            episode: 3,
            successes: 2,
            success_rate: 2.0 / 3.0,
            steps: 9,
            packets: 5,
            elapsed_ms: 1.5,
            ..Default::default()
        };
        assert_eq!(EpisodeRow::parse(&row.csv()), Some(row));
        assert_eq!(EpisodeRow::parse(EpisodeRow::HEADER), None);
    }

    #[test]
    fn traffic_header_matches_row_width() {
        let row = TrafficRow::default();
        assert_eq!(TrafficRow::header().split(',').count(), row.csv().split(',').count());
        assert_eq!(EpisodeRow::HEADER.split(',').count(), EpisodeRow::default().csv().split(',').count());
    }

    #[test]
    fn first_last_means() {
        assert_eq!(first_last_mean(&[0.0, 1.0, 1.0], 2), (0.5, 1.0));
        assert_eq!(first_last_mean(&[], 500), (0.0, 0.0));
    }
}
