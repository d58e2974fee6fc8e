//! The CSV record files (`episodes.csv`, the traffic logs) through the csv crate: a row type names
//! its columns and formats its fields the way the records have always printed them, and the writer
//! flushes often enough that a killed run keeps nearly everything it wrote, never half a row.

use crate::records::RecordError;
use std::fmt::{Display, Write as _};
use std::fs::File;
use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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
    /// One field's text, reused, so a row costs no allocation.
    field: String,
    int: itoa::Buffer,
    last_flush: Instant,
    rows: PhantomData<R>,
}

impl<R: CsvRow> CsvWriter<R> {
    /// Create (truncate) the file and write the header.
    pub fn create(path: &Path) -> Result<CsvWriter<R>, RecordError> {
        let wrap = |source| RecordError { path: path.to_path_buf(), source };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(wrap)?;
        }
        let file = File::create(path).map_err(wrap)?;
        let mut w = CsvWriter {
            path: path.to_path_buf(),
            file,
            pending: encoder(),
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
        let result = done.into_inner().map_err(|e| e.into_error()).and_then(|bytes| self.file.write_all(&bytes));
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
        let _ = self.flush();
    }
}
