//! One run on the transport its configuration names: the one place `run` and `bench` choose it.

use crate::rundir::{RunDir, RunFailure};
use s2es_common::Config;
use s2es_common::config::TransportKind;
use s2es_common::records::Summary;

/// Run to the end on `cfg.transport.kind`; `show_progress` draws on a terminal.
pub fn run(cfg: &Config, dir: &RunDir, show_progress: bool) -> Result<Summary, RunFailure> {
    match cfg.transport.kind {
        TransportKind::InProcess => crate::inproc::run(cfg, dir, show_progress),
        TransportKind::Iceoryx | TransportKind::Zenoh => crate::processes::run(cfg, dir, show_progress),
    }
}
