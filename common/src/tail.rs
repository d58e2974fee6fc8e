//! Following a record file a run appends to (`episodes.csv` for progress, a tank's traffic log for
//! `s2es watch`): only whole rows, each once, however the writes are cut.

use crate::csvfile;
use crate::records::{EpisodeRow, TrafficRow};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Reads the rows of type `R` appended to a record file since the last call: the plain file `path`,
/// or its compressed twin (`….csv.gz`, records.traffic), which is read whole again when it grew and
/// handed over from the rows not seen yet.
pub struct RowTail<R> {
    path: PathBuf,
    offset: u64,
    /// Rows of a compressed file handed over so far.
    seen: usize,
    /// The bytes of a row whose end has not been written yet.
    partial: Vec<u8>,
    /// The row decoder of the file (`EpisodeRow::read_all`, `TrafficRow::read_all`).
    parse: fn(&[u8]) -> Vec<R>,
}

/// `episodes.csv`'s rows.
pub type EpisodeTail = RowTail<EpisodeRow>;

impl EpisodeTail {
    pub fn new(path: PathBuf) -> EpisodeTail {
        RowTail::with(path, EpisodeRow::read_all)
    }
}

impl RowTail<TrafficRow> {
    /// A tank's traffic log.
    pub fn traffic(path: PathBuf) -> RowTail<TrafficRow> {
        RowTail::with(path, TrafficRow::read_all)
    }
}

impl<R> RowTail<R> {
    pub fn with(path: PathBuf, parse: fn(&[u8]) -> Vec<R>) -> RowTail<R> {
        RowTail { path, offset: 0, seen: 0, partial: Vec::new(), parse }
    }

    /// Hand every whole row appended since the last call to `each`; the header and a malformed line
    /// are passed over, a file not there yet is no rows.
    pub fn read(&mut self, each: &mut dyn FnMut(&R)) {
        match csvfile::existing(&self.path) {
            Some(p) if p != self.path => self.read_compressed(&p, each),
            _ => self.read_plain(each),
        }
    }

    fn read_compressed(&mut self, path: &Path, each: &mut dyn FnMut(&R)) {
        let Ok(len) = std::fs::metadata(path).map(|m| m.len()) else { return };
        if len == self.offset {
            return;
        }
        let Ok(bytes) = csvfile::read(path) else { return };
        self.offset = len;
        let rows = (self.parse)(&bytes);
        for row in rows.iter().skip(self.seen) {
            each(row);
        }
        self.seen = self.seen.max(rows.len());
    }

    fn read_plain(&mut self, each: &mut dyn FnMut(&R)) {
        // Only a regular file of the run, and never more than a record file may hold.
        let Ok(mut f) = crate::bounded::open_regular(&self.path) else { return };
        if f.seek(SeekFrom::Start(self.offset)).is_err() {
            return;
        }
        let mut f = f.take(crate::bounded::MAX_RECORD_BYTES);
        let start = self.partial.len();
        let Ok(n) = f.read_to_end(&mut self.partial) else {
            self.partial.truncate(start);
            return;
        };
        self.offset += n as u64;
        let Some(end) = self.partial.iter().rposition(|&b| b == b'\n') else { return };
        for row in (self.parse)(&self.partial[..=end]) {
            each(&row);
        }
        self.partial.drain(..=end);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn a_compressed_log_is_followed_as_it_grows() {
        use crate::config::RecordFormat;
        use crate::csvfile::CsvWriter;
        let dir = std::env::temp_dir().join(format!("s2es-tail-gz-{}", std::process::id()));
        let base = dir.join("agent_0.csv");
        let mut w = CsvWriter::<TrafficRow>::create_as(&base, RecordFormat::CsvGz).unwrap();
        let mut tail = RowTail::traffic(base.clone());
        let mut seen = Vec::new();
        for e in 0..3 {
            w.row(&TrafficRow { episode: e, ..TrafficRow::default() }).unwrap();
            w.flush().unwrap();
            tail.read(&mut |r| seen.push(r.episode));
        }
        drop(w);
        tail.read(&mut |r| seen.push(r.episode));
        assert_eq!(seen, vec![0, 1, 2], "each row once, as it reaches the file");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn whole_rows_are_read_once_however_the_writes_are_cut() {
        let dir = std::env::temp_dir().join(format!("s2es-tail-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("episodes.csv");
        let mut tail = EpisodeTail::new(path.clone());
        let mut seen = Vec::new();
        tail.read(&mut |r| seen.push(r.episode));
        assert!(seen.is_empty(), "no file yet: no rows");
        let header = EpisodeRow::COLUMNS.join(",");
        let rows: Vec<String> = (0..3).map(|e| format!("{e},1,0.5,0,0,0,7,0,0,0,1.000")).collect();
        let text = format!("{header}\n{}\n{}\n{}\n", rows[0], rows[1], rows[2]);
        let mut f = std::fs::File::create(&path).unwrap();
        // Cut in the header, then 3 bytes into row 1, then right after its end, then at the end.
        let cuts = [10, header.len() + rows[0].len() + 5, text.len() - rows[2].len() - 1, text.len()];
        let mut at = 0;
        let mut after = Vec::new();
        for cut in cuts {
            f.write_all(&text.as_bytes()[at..cut]).unwrap();
            f.flush().unwrap();
            at = cut;
            tail.read(&mut |r| seen.push(r.episode));
            after.push(seen.len());
        }
        assert_eq!(seen, vec![0, 1, 2]);
        assert_eq!(after, vec![0, 1, 2, 3], "a row counts only once its line has ended");
        tail.read(&mut |r| seen.push(r.episode));
        assert_eq!(seen.len(), 3, "nothing new, nothing read");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
