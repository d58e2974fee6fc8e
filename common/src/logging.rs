//! Per-process tracing logs in `logs/<role>.log` of the run folder; `RUST_LOG` is respected.

use std::path::Path;
use tracing_subscriber::filter::Targets;
use tracing_subscriber::prelude::*;

/// What is logged unless `RUST_LOG` says otherwise.
const DEFAULT_FILTER: &str = "info,zenoh=warn";

/// Send this process's tracing output to `<run_dir>/logs/<name>.log` (default level: info; Zenoh's
/// own crates warn and above).
/// Logging is best effort: a log that cannot be opened never stops a run.
pub fn init(run_dir: &Path, name: &str) {
    let dir = run_dir.join(crate::files::LOGS_DIR);
    let Ok(file) =
        std::fs::create_dir_all(&dir).and_then(|_| crate::bounded::create_file(&dir.join(format!("{name}.log"))))
    else {
        return;
    };
    // `target=level` directives (`Targets`), not `EnvFilter`'s span and regex filters: those would put
    // a regex engine into every build of the main job for nothing a run logs.
    let filter = std::env::var("RUST_LOG")
        .ok()
        .and_then(|v| v.parse::<Targets>().ok())
        .unwrap_or_else(|| DEFAULT_FILTER.parse().expect("the default filter parses"));
    let layer = tracing_subscriber::fmt::layer().with_ansi(false).with_writer(std::sync::Mutex::new(file));
    let _ = tracing_subscriber::registry().with(layer).with(filter).try_init();
}
