//! Per-process tracing logs in `logs/<role>.log` of the run folder; `RUST_LOG` is respected.

use std::path::Path;
use tracing_subscriber::EnvFilter;

/// Send this process's tracing output to `<run_dir>/logs/<name>.log` (default level: info; Zenoh's
/// own crates warn and above).
/// Logging is best effort: a log that cannot be opened never stops a run.
pub fn init(run_dir: &Path, name: &str) {
    let dir = run_dir.join(crate::files::LOGS_DIR);
    let Ok(file) = std::fs::create_dir_all(&dir).and_then(|_| std::fs::File::create(dir.join(format!("{name}.log"))))
    else {
        return;
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,zenoh=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_writer(std::sync::Mutex::new(file))
        .try_init();
}
