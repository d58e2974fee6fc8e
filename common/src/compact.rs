//! Compaction (`s2es compact DIR…`): the record files of finished runs (`episodes.csv`, the traffic logs), plain
//! or as the tanks compressed them while running (the fast level, sync-flushed at every flush),
//! rewritten as one gzip stream at the best level, `….csv.gz`: the same bytes once decoded, which
//! every reader takes as it takes the run's own (issue 24: a 50-seed study's records in ≤ 3 GB). A
//! file is replaced only after its new form was written beside it, synced and read back equal.

use crate::config::RecordFormat;
use crate::records::{RunStatus, Summary};
use crate::runlock::RunLock;
use crate::{bounded, csvfile, files};
use std::path::{Path, PathBuf};

/// What a compaction did.
#[derive(Debug, Default, PartialEq)]
pub struct Compacted {
    pub runs: usize,
    pub files: usize,
    /// Bytes of the record files before and after, of the runs compacted.
    pub before: u64,
    pub after: u64,
    /// Run folders left alone, each with the reason.
    pub skipped: Vec<String>,
}

/// Compact the record files of every finished run at or below `dirs`, `jobs` runs at a time. A run
/// still running, or whose folder a live process holds locked, is skipped and named; a file that
/// cannot be read or written is an error naming it, the files compacted so far left compacted (each
/// is whole).
pub fn compact(dirs: &[PathBuf], jobs: usize) -> Result<Compacted, String> {
    let runs: Vec<PathBuf> = dirs.iter().flat_map(|d| crate::records::run_dirs(d)).collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<Result<Compacted, String>> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..jobs.clamp(1, runs.len().max(1)))
            .map(|_| {
                s.spawn(|| {
                    let mut done = Compacted::default();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(run) = runs.get(k) else { return Ok(done) };
                        compact_run(run, &mut done)?;
                    }
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap_or_else(|_| Err("a compaction thread panicked".into()))).collect()
    });
    let mut all = Compacted::default();
    for r in results {
        let r = r?;
        all.runs += r.runs;
        all.files += r.files;
        all.before += r.before;
        all.after += r.after;
        all.skipped.extend(r.skipped);
    }
    all.skipped.sort();
    Ok(all)
}

/// One run folder, if finished and not held by a live process.
fn compact_run(run: &Path, done: &mut Compacted) -> Result<(), String> {
    match Summary::load(run) {
        Ok(s) if s.status != RunStatus::Running => {}
        Ok(_) => {
            done.skipped.push(format!("{}: still running", run.display()));
            return Ok(());
        }
        Err(e) => {
            done.skipped.push(e);
            return Ok(());
        }
    }
    let Ok(_lock) = RunLock::acquire(run) else {
        done.skipped.push(format!("{}: a live process holds it", run.display()));
        return Ok(());
    };
    let cfg = crate::config::build::from_run_dir(run).map_err(|e| e.to_string())?;
    let bases = std::iter::once(files::EPISODES.to_string()).chain((0..cfg.run.agents as usize).map(files::traffic));
    for base in bases {
        if let Some((before, after)) = compact_file(&run.join(base))? {
            done.files += 1;
            done.before += before;
            done.after += after;
        }
    }
    done.runs += 1;
    Ok(())
}

/// One record file (`base`, `….csv`, as written: plain or `.gz`) rewritten as `….csv.gz` at the
/// best level; its sizes before and after, or `None` when it is not there or already as small.
fn compact_file(base: &Path) -> Result<Option<(u64, u64)>, String> {
    let Some(path) = csvfile::existing(base) else { return Ok(None) };
    let named = |e: std::io::Error| format!("{}: {e}", path.display());
    let raw = bounded::read_regular(&path, bounded::MAX_RECORD_BYTES, "record file").map_err(named)?;
    let before = raw.len() as u64;
    let rows = csvfile::decode(&path, raw).map_err(named)?;
    let best = csvfile::compress_best(&rows);
    let gz = RecordFormat::CsvGz.path(base);
    if path == gz && best.len() as u64 >= before {
        return Ok(None);
    }
    let tmp = gz.with_extension("gz.tmp");
    let tmp_named = |e: std::io::Error| format!("{}: {e}", tmp.display());
    {
        use std::io::Write;
        let mut f = bounded::create_file(&tmp).map_err(tmp_named)?;
        f.write_all(&best).and_then(|()| f.sync_all()).map_err(tmp_named)?;
    }
    // Read back as every reader reads it (as the `.gz` it becomes), before the old form goes.
    let back = bounded::read_regular(&tmp, bounded::MAX_RECORD_BYTES, "record file").map_err(tmp_named)?;
    if csvfile::decode(&gz, back).map_err(tmp_named)? != rows {
        let _ = std::fs::remove_file(&tmp);
        return Err(format!("{}: the compacted copy does not decode to the same rows; left as it was", path.display()));
    }
    std::fs::rename(&tmp, &gz).map_err(tmp_named)?;
    if path != gz {
        std::fs::remove_file(&path).map_err(named)?;
    }
    Ok(Some((before, best.len() as u64)))
}
