//! What a run leaves behind: episode rows, per-agent traffic rows (both written as CSV, see
//! `csvfile.rs`) and the summary.

use crate::config::Config;
use crate::csvfile::{self, CsvRow, Field};
use crate::failure::Failure;
use crate::files;
use crate::messages::KnowledgeKind;
use crate::names::Tank;
use serde::{Deserialize, Serialize};
use std::io::{self, Write};
use std::path::Path;

/// Why a record could not be written (the writer's error, [`csvfile`]).
pub use crate::csvfile::RecordError;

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
    pub const COLUMNS: [&'static str; 11] = [
        "episode",
        "successes",
        "success_rate",
        "mines",
        "collisions",
        "timeouts",
        "steps",
        "packets",
        "communications",
        "coordination",
        "elapsed_ms",
    ];

    /// A row read back (`None` for the header or a malformed row).
    pub fn from_record(r: &csv::ByteRecord) -> Option<EpisodeRow> {
        if r.len() != Self::COLUMNS.len() {
            return None;
        }
        Some(EpisodeRow {
            episode: num(r, 0)?,
            successes: num(r, 1)?,
            success_rate: num(r, 2)?,
            mines: num(r, 3)?,
            collisions: num(r, 4)?,
            timeouts: num(r, 5)?,
            steps: num(r, 6)?,
            packets: num(r, 7)?,
            communications: num(r, 8)?,
            coordination: num(r, 9)?,
            elapsed_ms: num(r, 10)?,
        })
    }

    /// Every well-formed row of an `episodes.csv` (or of a piece of one ending at a row's end); the
    /// header and malformed rows are passed over.
    pub fn read_all(bytes: &[u8]) -> Vec<EpisodeRow> {
        read_rows(bytes, EpisodeRow::from_record)
    }
}

/// Field `i` of a record file's row as a number (`None` when missing or not one).
fn num<T: std::str::FromStr>(r: &csv::ByteRecord, i: usize) -> Option<T> {
    std::str::from_utf8(r.get(i)?).ok()?.trim().parse().ok()
}

/// Every row of `bytes` that `parse` accepts; the header and malformed rows are passed over.
fn read_rows<R>(bytes: &[u8], parse: fn(&csv::ByteRecord) -> Option<R>) -> Vec<R> {
    csvfile::reader(bytes).byte_records().filter_map(|r| parse(&r.ok()?)).collect()
}

impl CsvRow for EpisodeRow {
    fn columns() -> Vec<String> {
        Self::COLUMNS.iter().map(|c| c.to_string()).collect()
    }

    fn each_field(&self, put: &mut dyn FnMut(Field<'_>)) {
        for v in [self.episode, self.successes] {
            put(Field::Int(v.into()));
        }
        put(Field::Text(&self.success_rate));
        for v in [self.mines, self.collisions, self.timeouts, self.steps] {
            put(Field::Int(v.into()));
        }
        for v in [self.packets, self.communications, self.coordination] {
            put(Field::Int(v));
        }
        put(Field::Text(&format_args!("{:.3}", self.elapsed_ms)));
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

    /// A row read back in the column order of `CsvRow::columns` (`None` for the header or a
    /// malformed row).
    pub fn from_record(r: &csv::ByteRecord) -> Option<TrafficRow> {
        if r.len() != 5 + 6 * KINDS.len() + 1 {
            return None;
        }
        let mut row = TrafficRow {
            episode: num(r, 0)?,
            coord_received: num(r, 1)?,
            coord_bytes_received: num(r, 2)?,
            coord_sent: num(r, 3)?,
            coord_bytes_sent: num(r, 4)?,
            forward_passes_for_others: num(r, r.len() - 1)?,
            ..Default::default()
        };
        for (k, counts) in row.kinds.iter_mut().enumerate() {
            let f = |j: usize| num(r, 5 + 6 * k + j);
            *counts = KindCounts {
                sent: f(0)?,
                packets: f(1)?,
                deliveries: f(2)?,
                bytes_sent: f(3)?,
                received: f(4)?,
                bytes_received: f(5)?,
            };
        }
        Some(row)
    }

    /// Every well-formed row of a traffic log (or of a piece of one ending at a row's end).
    pub fn read_all(bytes: &[u8]) -> Vec<TrafficRow> {
        read_rows(bytes, TrafficRow::from_record)
    }
}

impl CsvRow for TrafficRow {
    fn columns() -> Vec<String> {
        let mut h: Vec<String> =
            ["episode", "coord_received", "coord_bytes_received", "coord_sent", "coord_bytes_sent"]
                .map(String::from)
                .into();
        for (_, name) in KINDS {
            for col in ["sent", "packets", "deliveries", "bytes_sent", "received", "bytes_received"] {
                h.push(format!("{name}_{col}"));
            }
        }
        h.push("forward_passes_for_others".into());
        h
    }

    fn each_field(&self, put: &mut dyn FnMut(Field<'_>)) {
        put(Field::Int(self.episode.into()));
        for v in [self.coord_received, self.coord_bytes_received, self.coord_sent, self.coord_bytes_sent] {
            put(Field::Int(v));
        }
        for k in &self.kinds {
            for v in [k.sent, k.packets, k.deliveries, k.bytes_sent, k.received, k.bytes_received] {
                put(Field::Int(v));
            }
        }
        put(Field::Int(self.forward_passes_for_others));
    }
}

/// Whether the tanks' traffic logs (tank i's at i) agree with the world's episode rows and with one
/// another, episode by episode: each log holds the world's episodes in order; the tanks' sends and
/// packets add up to the world's `communications` and `packets`; and each kind's deliveries are what
/// the others logged as received. `complete`: the run ended complete, so every log holds exactly the
/// world's episodes (else a log may stop short, or hold the episode under way when the run stopped).
pub fn check_traffic(episodes: &[EpisodeRow], logs: &[Vec<TrafficRow>], complete: bool) -> Result<(), String> {
    for (i, log) in logs.iter().enumerate() {
        if complete && log.len() != episodes.len() {
            return Err(format!("{}: {} episode rows, the world's episodes {}", Tank(i), log.len(), episodes.len()));
        }
        if let Some((k, r)) = log.iter().enumerate().find(|(k, r)| r.episode as usize != *k) {
            return Err(format!("{}: row {} is episode {}, not {k}", Tank(i), k + 1, r.episode));
        }
    }
    let common = logs.iter().map(Vec::len).chain([episodes.len()]).min().unwrap_or(0);
    for (e, w) in episodes.iter().enumerate().take(common) {
        let total =
            |f: fn(&KindCounts) -> u64| -> u64 { logs.iter().map(|l| l[e].kinds.iter().map(f).sum::<u64>()).sum() };
        let (sent, packets) = (total(|k| k.sent), total(|k| k.packets));
        if (sent, packets) != (w.communications, w.packets) {
            return Err(format!(
                "episode {e}: the tanks' logs send {sent} times with {packets} packets, the world counted {} and {}",
                w.communications, w.packets
            ));
        }
        for (k, (_, name)) in KINDS.iter().enumerate() {
            let deliveries: u64 = logs.iter().map(|l| l[e].kinds[k].deliveries).sum();
            let received: u64 = logs.iter().map(|l| l[e].kinds[k].received).sum();
            if deliveries != received {
                return Err(format!(
                    "episode {e}: {name}: the senders' logs deliver {deliveries}, the receivers' logs received {received}"
                ));
            }
        }
    }
    Ok(())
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

/// One minefield of the study: grid side, tanks, mines. What runs are grouped by and the sweeps plan;
/// the episode length is a run setting beside it (`run.max_steps`, by default a function of the side).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Scenario {
    pub size: u32,
    pub agents: u32,
    pub bombs: u32,
}

impl Scenario {
    /// `16x16, 3 tanks, 5 mines`, as figure titles write it.
    pub fn title(&self) -> String {
        format!("{0}x{0}, {1} tanks, {2} mines", self.size, self.agents, self.bombs)
    }
    /// `<grid>x<grid>_a<agents>_b<bombs>`, as run folder and figure file names write it.
    pub fn label(&self) -> String {
        format!("{0}x{0}_a{1}_b{2}", self.size, self.agents, self.bombs)
    }
}

/// `summary.json`: totals, wall time, exit status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub status: RunStatus,
    /// A failed run's line for people, as `s2es run` printed it: the cause and what followed from it.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub error: Option<String>,
    /// A failed run's cause as a record, for programs (absent in summaries written before there was one).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub failure: Option<Failure>,
    pub algo: String,
    pub agents: u32,
    pub bombs: u32,
    pub size: u32,
    pub seed: u64,
    /// `transport.kind`'s word; a summary that says `processes` (before iceoryx2 was named) reads as
    /// `iceoryx2`.
    #[serde(deserialize_with = "transport_word")]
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

fn transport_word<'de, D: serde::Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    let word = <String as serde::Deserialize>::deserialize(d)?;
    Ok(crate::config::TransportKind::normalized(&word))
}

impl Summary {
    /// The minefield the run was made on.
    pub fn scenario(&self) -> Scenario {
        Scenario { size: self.size, agents: self.agents, bombs: self.bombs }
    }

    /// The summary of a run configured by `cfg` from what the world counted; a failure's line is its
    /// record's until the launcher adds what followed.
    pub fn new(cfg: &Config, status: RunStatus, failure: Option<Failure>, t: &RunTotals, wall_s: f64) -> Summary {
        let per_episode = |v: u64| if t.episodes == 0 { 0.0 } else { v as f64 / t.episodes as f64 };
        let (f500, l500) = first_last_mean(&t.success_rates, 500);
        let (f1000, l1000) = first_last_mean(&t.success_rates, 1000);
        Summary {
            status,
            error: failure.as_ref().map(Failure::to_string),
            failure,
            algo: cfg.run.algo.name().to_string(),
            agents: cfg.run.agents,
            bombs: cfg.run.bombs,
            size: cfg.run.size,
            seed: cfg.run.seed,
            transport: cfg.transport.kind.name().to_string(),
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
        let Err(source) = crate::bounded::replace_file(&path, &tmp, &text) else { return Ok(()) };
        // A full disk has no room for a second copy, but the old summary's blocks take the new one.
        overwrite_in_place(&path, text.as_bytes()).map_err(|_| RecordError { path, source })
    }

    /// The run's summary, if it has a readable one ([`Summary::load`] says why not).
    pub fn read(dir: &Path) -> Option<Summary> {
        Summary::load(dir).ok()
    }

    /// The run's summary, or the one line that names the file and what is wrong with it
    /// (`runs/x/seed_3/summary.json: invalid type: string "x", expected u32 at line 5 column 14`).
    pub fn load(dir: &Path) -> Result<Summary, String> {
        let path = dir.join(files::SUMMARY);
        let named = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let bytes = crate::bounded::read_regular(&path, crate::bounded::MAX_SUMMARY_BYTES, "summary.json")
            .map_err(|e| named(&e))?;
        serde_json::from_slice(&bytes).map_err(|e| named(&e))
    }
}

/// Replace an existing file's bytes without allocating new blocks where the old ones suffice.
fn overwrite_in_place(path: &Path, bytes: &[u8]) -> io::Result<()> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new().write(true).custom_flags(libc::O_NOFOLLOW).open(path)?;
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

    fn written<R: CsvRow>(rows: &[R]) -> String {
        let path = std::env::temp_dir().join(format!("s2es-records-{}-{}.csv", std::process::id(), rows.len()));
        let mut w = crate::csvfile::CsvWriter::<R>::create(&path).unwrap();
        for r in rows {
            w.row(r).unwrap();
        }
        drop(w);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        text
    }

    /// The bytes the records have always had: integers plain, rates as Rust prints an f64 (shortest
    /// round trip: `1`, not `1.0`), `elapsed_ms` with three decimals, `\n` line ends, no quotes.
    #[test]
    fn episode_rows_keep_their_bytes_and_read_back() {
        let rows = [
            EpisodeRow { episode: 0, success_rate: 0.0, elapsed_ms: 0.0, ..Default::default() },
            EpisodeRow {
                episode: 3,
                successes: 2,
                success_rate: 2.0 / 3.0,
                mines: 1,
                collisions: 4,
                timeouts: 5,
                steps: 9,
                packets: u64::MAX,
                communications: 7,
                coordination: 8,
                elapsed_ms: 1.5,
            },
            EpisodeRow { episode: 4, successes: 3, success_rate: 1.0, elapsed_ms: 12345.6789, ..Default::default() },
        ];
        let text = written(&rows);
        assert_eq!(
            text,
            "episode,successes,success_rate,mines,collisions,timeouts,steps,packets,communications,coordination,elapsed_ms\n\
             0,0,0,0,0,0,0,0,0,0,0.000\n\
             3,2,0.6666666666666666,1,4,5,9,18446744073709551615,7,8,1.500\n\
             4,3,1,0,0,0,0,0,0,0,12345.679\n"
        );
        let back = EpisodeRow::read_all(text.as_bytes());
        assert_eq!(back.len(), 3);
        assert_eq!(back[1], rows[1]);
        assert_eq!(back[2].elapsed_ms, 12345.679, "three decimals kept");
        // A cut last row and a damaged one are passed over; the rest still read.
        let damaged = format!("{text}9,1,\"0.5\n5,1,x,0,0,0,0,0,0,0,1.0\n6,1,0.5,0,0,0,0,0,0,0,1.0\n7,1,0.5");
        let read: Vec<u32> = EpisodeRow::read_all(damaged.as_bytes()).iter().map(|r| r.episode).collect();
        assert_eq!(read, vec![0, 3, 4, 6]);
    }

    #[test]
    fn traffic_rows_keep_their_bytes() {
        let mut row = TrafficRow {
            episode: 2,
            coord_received: 1,
            coord_sent: 3,
            forward_passes_for_others: 9,
            ..Default::default()
        };
        row.kind_mut(KnowledgeKind::Answer).packets = 11;
        let text = written(std::slice::from_ref(&row));
        let (header, line) = text.trim_end().split_once('\n').unwrap();
        assert!(
            header
                .starts_with("episode,coord_received,coord_bytes_received,coord_sent,coord_bytes_sent,augmented_sent,")
        );
        assert!(header.ends_with(",episode_received,episode_bytes_received,forward_passes_for_others"));
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), header.split(',').count());
        assert_eq!(fields.len(), 5 + 6 * KINDS.len() + 1);
        let answer_packets = 5 + 6 * kind_index(KnowledgeKind::Answer) + 1;
        assert_eq!(
            (fields[0], fields[1], fields[3], fields[answer_packets], fields[fields.len() - 1]),
            ("2", "1", "3", "11", "9")
        );
        assert_eq!(fields.iter().filter(|f| **f == "0").count(), fields.len() - 5);
        // Read back; a header, a cut row and a damaged one are passed over.
        let cut = &line[..line.len() - 3];
        let damaged = format!("{text}{}\n{cut}", line.replacen("2,", "x,", 1));
        assert_eq!(TrafficRow::read_all(damaged.as_bytes()), vec![row]);
    }

    /// A summary written before failures were records (its cause a line only) still reads; a new one
    /// carries the record, and a complete one neither field, as before.
    #[test]
    fn old_and_new_summaries_read() {
        let old = r#"{"status":"failed","error":"agent_1 is dead (its process exited or was killed)","algo":"iql",
            "agents":3,"bombs":5,"size":16,"seed":1,"transport":"processes","episodes_planned":100,"episodes_done":4,
            "steps":9,"packets":0,"communications":0,"coordination":0,"packets_per_episode":0.0,
            "communications_per_episode":0.0,"success_rate_first_500":0.0,"success_rate_last_500":0.0,
            "success_rate_first_1000":0.0,"success_rate_last_1000":0.0,"wall_s":1.0,"steps_per_s":9.0}"#;
        let s: Summary = serde_json::from_str(old).unwrap();
        assert_eq!(
            (s.status, s.error.as_deref(), &s.failure),
            (RunStatus::Failed, Some("agent_1 is dead (its process exited or was killed)"), &None)
        );
        // Written before iceoryx2 was named: its old word reads as the new one.
        assert_eq!(s.transport, "iceoryx2");
        let cause = Failure::new("agent_1", crate::failure::What::Dead, "agent_1 is dead", crate::names::WORLD);
        let cfg = crate::config::build::from_toml("", "config.toml").unwrap();
        let new = Summary::new(&cfg, RunStatus::Failed, Some(cause.clone()), &RunTotals::default(), 1.0);
        let json: serde_json::Value = serde_json::to_value(&new).unwrap();
        assert_eq!(
            (json["error"].as_str(), json["failure"]["what"]["kind"].as_str()),
            (Some("agent_1 is dead"), Some("dead"))
        );
        assert_eq!(serde_json::from_value::<Summary>(json).unwrap().failure, Some(cause));
        let complete =
            serde_json::to_value(Summary::new(&cfg, RunStatus::Complete, None, &RunTotals::default(), 1.0)).unwrap();
        assert!(complete.get("error").is_none() && complete.get("failure").is_none(), "{complete}");
    }

    #[test]
    fn first_last_means() {
        assert_eq!(first_last_mean(&[0.0, 1.0, 1.0], 2), (0.5, 1.0));
        assert_eq!(first_last_mean(&[], 500), (0.0, 0.0));
    }
}

/// Every folder under `root` (at any depth, `root` included) that holds a `summary.json`, sorted; a
/// run folder's own subfolders are not searched, and no link is followed.
pub fn run_dirs(root: &Path) -> Vec<std::path::PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        if dir.join(files::SUMMARY).is_file() {
            out.push(dir.to_path_buf());
            return;
        }
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&e.path(), out);
            }
        }
    }
    let mut dirs = Vec::new();
    walk(root, &mut dirs);
    dirs.sort();
    dirs
}
