//! The CSV record files (`episodes.csv`, the traffic logs) through the csv crate: a row type names
//! its columns and formats its fields the way the records have always printed them, and the writer
//! flushes often enough that a killed run keeps nearly everything it wrote, never half a row.
//!
//! A file may be gzip-compressed (`records.traffic = "csv.gz"`, name `….csv.gz`): one gzip stream,
//! sync-flushed at each flush, so the file always ends where a flush ended (whole rows) and a run
//! killed before the stream's trailer still decodes up to there. [`read`] is the one reader of
//! record files, plain or compressed, for every command and the Python package.

use crate::config::RecordFormat;
use flate2::Compression;
use flate2::write::GzEncoder;
use std::fmt::{Display, Write as _};
use std::fs::File;
use std::io::{self, Read, Write};
use std::marker::PhantomData;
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

/// gzip level of compressed records: the fast level, so that compressing stays a small part of a
/// step; level 6 makes the traffic logs about 2x smaller again at ~2.5x the CPU time (gzip on
/// these logs; README "Records").
const GZIP_LEVEL: u32 = 1;

/// gzip level of a finished run's records rewritten by `s2es compact`: paid once, after the run, for
/// files a third to a half the size of the fast level's sync-flushed stream.
const COMPACT_LEVEL: u32 = 9;

/// `rows` (a record file's bytes, [`decode`]d) as one gzip stream at the best level, with no name
/// or time in its header (the same rows give the same bytes): what `s2es compact` writes.
pub fn compress_best(rows: &[u8]) -> Vec<u8> {
    let mut gz = GzEncoder::new(Vec::with_capacity(rows.len() / 8 + 64), Compression::new(COMPACT_LEVEL));
    gz.write_all(rows).expect("compressing into memory cannot fail");
    gz.finish().expect("compressing into memory cannot fail")
}

/// A row of a CSV record file.
pub trait CsvRow {
    /// The column names, in order.
    fn columns() -> Vec<String>;
    /// Every field in column order, as the records print it (the bytes of a record file depend on
    /// these formats: the equivalence tests compare files bit for bit).
    fn each_field(&self, put: &mut dyn FnMut(Field<'_>));
}

/// One field of a row. Integers, nearly every field, skip `fmt`'s machinery (they print the same
/// digits as `Display`); anything else is printed by its `Display`.
pub enum Field<'a> {
    Int(u64),
    Text(&'a dyn Display),
}

/// Reads rows back: never quoted (the fields are numbers), so a stray quote in a damaged file cannot
/// swallow the rows after it; rows of another width are handed over too, for the row type to refuse.
pub fn reader(bytes: &[u8]) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new().has_headers(false).flexible(true).quoting(false).from_reader(bytes)
}

/// A CSV file of `R` rows, written row by row, flushed at most every half second and on `flush`.
/// Rows reach the file at row boundaries only.
pub struct CsvWriter<R: CsvRow> {
    path: PathBuf,
    file: File,
    /// Rows not yet on disk, whole: the csv crate encodes into memory, never into the file.
    pending: csv::Writer<Vec<u8>>,
    /// A compressed file's stream: compressed into memory at each flush, then written whole.
    gz: Option<GzEncoder<Vec<u8>>>,
    /// One field's text, reused, so a row costs no allocation.
    field: String,
    int: itoa::Buffer,
    last_flush: Instant,
    rows: PhantomData<R>,
}

impl<R: CsvRow> CsvWriter<R> {
    /// Create (truncate) the plain CSV file `path` and write the header.
    pub fn create(path: &Path) -> Result<CsvWriter<R>, RecordError> {
        Self::create_as(path, RecordFormat::Csv)
    }

    /// Create (truncate) the record file `base` (`….csv`) in `format` and write the header.
    pub fn create_as(base: &Path, format: RecordFormat) -> Result<CsvWriter<R>, RecordError> {
        let path = format.path(base);
        let wrap = |source| RecordError { path: path.clone(), source };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(wrap)?;
        }
        let file = crate::bounded::create_file(&path).map_err(wrap)?;
        let mut w = CsvWriter {
            path: path.clone(),
            file,
            pending: encoder(),
            gz: (format == RecordFormat::CsvGz).then(|| GzEncoder::new(Vec::new(), Compression::new(GZIP_LEVEL))),
            field: String::new(),
            int: itoa::Buffer::new(),
            last_flush: Instant::now(),
            rows: PhantomData,
        };
        w.pending.write_record(R::columns()).map_err(|e| w.error(e))?;
        w.flush()?;
        Ok(w)
    }

    pub fn row(&mut self, row: &R) -> Result<(), RecordError> {
        let (csv, field, int) = (&mut self.pending, &mut self.field, &mut self.int);
        let mut result = Ok(());
        row.each_field(&mut |v| {
            let text = match v {
                Field::Int(n) => int.format(n),
                Field::Text(t) => {
                    field.clear();
                    let _ = write!(field, "{t}");
                    field.as_str()
                }
            };
            if result.is_ok() {
                result = csv.write_field(text.as_bytes());
            }
        });
        result.and_then(|_| csv.write_record(None::<&[u8]>)).map_err(|e| self.error(e))?;
        if self.pending.get_ref().len() > 1 << 16 || self.last_flush.elapsed() > Duration::from_millis(500) {
            self.flush()?;
        }
        Ok(())
    }

    /// Write every row encoded so far to the file. The encoder starts afresh (at most twice a
    /// second), so what failed to reach the file is never written twice.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.last_flush = Instant::now();
        let done = std::mem::replace(&mut self.pending, encoder());
        let result = done.into_inner().map_err(|e| e.into_error()).and_then(|bytes| match &mut self.gz {
            None => self.file.write_all(&bytes),
            // A sync flush ends the compressed bytes at this row boundary, so that whatever is on
            // disk decodes to whole rows; the stream (and its dictionary) goes on after it.
            Some(gz) => {
                gz.write_all(&bytes)?;
                gz.flush()?;
                self.file.write_all(&std::mem::take(gz.get_mut()))
            }
        });
        result.map_err(|source| RecordError { path: self.path.clone(), source })
    }

    /// Flush, and end a compressed file's stream (its trailer: length and checksum), so that it is a
    /// gzip file any reader takes. Later rows would be lost: for the end of a run (`Drop`).
    fn finish(&mut self) -> Result<(), RecordError> {
        self.flush()?;
        let Some(gz) = &mut self.gz else { return Ok(()) };
        let result = gz.try_finish().and_then(|_| self.file.write_all(&std::mem::take(gz.get_mut())));
        self.gz = None;
        result.map_err(|source| RecordError { path: self.path.clone(), source })
    }

    fn error(&self, e: csv::Error) -> RecordError {
        RecordError { path: self.path.clone(), source: e.into() }
    }
}

/// The in-memory encoder of pending rows. The fields are numbers, which never need quotes, so the
/// encoder does not look for characters that would.
fn encoder() -> csv::Writer<Vec<u8>> {
    csv::WriterBuilder::new().quote_style(csv::QuoteStyle::Never).from_writer(Vec::new())
}

impl<R: CsvRow> Drop for CsvWriter<R> {
    /// A driver that fails still leaves every row it produced on disk.
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// The bytes of a record file, plain or gzip-compressed by its name (`.gz`). A compressed file cut
/// short (its run killed, its copy cut) gives its rows up to the last whole one, as a plain file cut
/// short does to the row readers; a `.gz` file that is not gzip at all is an error.
pub fn read(path: &Path) -> io::Result<Vec<u8>> {
    decode(path, crate::bounded::read_regular(path, crate::bounded::MAX_RECORD_BYTES, "record file")?)
}

/// The rows of the record file `path` whose bytes are `raw` (read already): as they are, or
/// decompressed by its name (`.gz`), as [`read`] gives them.
pub fn decode(path: &Path, raw: Vec<u8>) -> io::Result<Vec<u8>> {
    let limit = crate::bounded::MAX_RECORD_BYTES;
    if path.extension().is_none_or(|e| e != "gz") {
        return Ok(raw);
    }
    let mut out = Vec::with_capacity(raw.len() * 8);
    let mut decoder = flate2::read::MultiGzDecoder::new(&raw[..]);
    let mut buf = vec![0u8; 1 << 16];
    loop {
        match decoder.read(&mut buf) {
            Ok(0) => return Ok(out),
            // A small file that inflates without end (a gzip bomb) is refused like a large one.
            Ok(_) if out.len() as u64 > limit => return Err(crate::bounded::too_large(limit, "record file")),
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) if out.is_empty() && e.kind() != io::ErrorKind::UnexpectedEof => {
                return Err(io::Error::new(io::ErrorKind::InvalidData, format!("not a gzip file ({e})")));
            }
            Err(_) => {
                out.truncate(out.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1));
                return Ok(out);
            }
        }
    }
}

/// The record file `base` (`….csv`) of a run folder as it was written: plain, or compressed
/// (`….csv.gz`); `None` if neither is there.
pub fn existing(base: &Path) -> Option<PathBuf> {
    [RecordFormat::Csv, RecordFormat::CsvGz].into_iter().map(|f| f.path(base)).find(|p| p.is_file())
}

/// The record file `base` (`….csv`) as it was written, or `base` itself when neither form is there (so
/// that an error names the file a reader expected).
pub fn resolve(base: &Path) -> PathBuf {
    existing(base).unwrap_or_else(|| base.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::records::TrafficRow;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("s2es-csvfile-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn row(e: u32) -> TrafficRow {
        TrafficRow { episode: e, coord_received: e as u64 % 7, coord_sent: 3, ..Default::default() }
    }

    /// Write rows 0..n in `format`, flushing after every `every` rows; returns the path and the file's
    /// length after each flush, with the rows on disk by then.
    fn write(dir: &Path, format: RecordFormat, n: u32, every: u32, finish: bool) -> (PathBuf, Vec<(u64, u32)>) {
        let base = dir.join("agent_0.csv");
        let mut w = CsvWriter::<TrafficRow>::create_as(&base, format).unwrap();
        let mut flushed = vec![(std::fs::metadata(format.path(&base)).unwrap().len(), 0)];
        for e in 0..n {
            w.row(&row(e)).unwrap();
            if (e + 1) % every == 0 {
                w.flush().unwrap();
                flushed.push((std::fs::metadata(format.path(&base)).unwrap().len(), e + 1));
            }
        }
        if finish {
            drop(w);
        } else {
            // A killed process: what was flushed is on disk, the stream's trailer never is.
            w.flush().unwrap();
            std::mem::forget(w);
        }
        (format.path(&base), flushed)
    }

    #[test]
    fn compressed_records_decode_to_the_plain_bytes() {
        let dir = scratch("same");
        let (plain, _) = write(&dir.join("plain"), RecordFormat::Csv, 3000, 700, true);
        let (gz, _) = write(&dir.join("gz"), RecordFormat::CsvGz, 3000, 700, true);
        assert_eq!(gz.file_name().unwrap(), "agent_0.csv.gz");
        let plain_bytes = std::fs::read(&plain).unwrap();
        assert_eq!(read(&plain).unwrap(), plain_bytes, "a plain file reads as it is");
        assert_eq!(read(&gz).unwrap(), plain_bytes);
        assert!(std::fs::metadata(&gz).unwrap().len() * 5 < plain_bytes.len() as u64, "compact");
        // A finished file is one standard gzip stream (what pandas and Python's gzip read).
        let mut whole = Vec::new();
        flate2::read::GzDecoder::new(&std::fs::read(&gz).unwrap()[..]).read_to_end(&mut whole).unwrap();
        assert_eq!(whole, plain_bytes);
        assert_eq!(existing(&dir.join("gz/agent_0.csv")), Some(gz));
        assert_eq!(existing(&dir.join("plain/agent_0.csv")), Some(plain));
        assert_eq!(existing(&dir.join("agent_0.csv")), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_cut_compressed_file_keeps_every_row_flushed_before_the_cut() {
        let dir = scratch("cut");
        let (plain, _) = write(&dir.join("plain"), RecordFormat::Csv, 1000, 100, true);
        let text = std::fs::read(&plain).unwrap();
        let lines: Vec<&[u8]> = text.split_inclusive(|&b| b == b'\n').collect();
        // Rows 0..k as the plain file holds them, header included.
        let rows = |k: u32| lines[..=k as usize].concat();
        let (gz, flushed) = write(&dir.join("gz"), RecordFormat::CsvGz, 1000, 100, false);
        let bytes = std::fs::read(&gz).unwrap();
        assert_eq!(read(&gz).unwrap(), text, "killed after its last flush: every row is kept");
        let cut = dir.join("cut.csv.gz");
        for at in 0..=bytes.len() {
            std::fs::write(&cut, &bytes[..at]).unwrap();
            let got = read(&cut).unwrap();
            // Whole rows only, a prefix of the file's, and at least every row flushed by then.
            let before = flushed.iter().rev().find(|(len, _)| *len <= at as u64).map(|&(_, k)| k);
            assert!(text.starts_with(&got), "cut at {at}: not a prefix of the rows");
            assert!(got.is_empty() || got.ends_with(b"\n"), "cut at {at}: half a row");
            if let Some(k) = before {
                assert!(got.len() >= rows(k).len(), "cut at {at}: lost rows flushed before it ({k})");
            }
            if flushed.iter().any(|(len, _)| *len == at as u64) {
                assert_eq!(got, rows(before.unwrap()), "cut at a flush {at}");
            }
        }
        std::fs::write(&cut, b"episode,coord_received\n0,1\n").unwrap();
        let e = read(&cut).unwrap_err();
        assert!(e.to_string().contains("not a gzip file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
