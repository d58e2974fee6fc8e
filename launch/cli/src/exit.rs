//! Exit codes of every `s2es` command and the one line that goes with a failure, in a module of their
//! own so the dispatcher (`cli`) and its subcommands agree without importing each other.

use std::fmt::Display;

/// Exit code of a user mistake.
pub const EXIT_USAGE: i32 = 2;
/// Exit code of a run that failed.
pub const EXIT_FAILED: i32 = 1;
/// Exit code of a run stopped by Ctrl-C or SIGTERM (128 + SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;

/// A user mistake: one line on stderr, exit code 2.
pub fn usage(e: impl Display) -> i32 {
    eprintln!("error: {e}");
    EXIT_USAGE
}

/// A failure of work that started: one line on stderr, exit code 1.
pub fn failed(e: impl Display) -> i32 {
    eprintln!("error: {e}");
    EXIT_FAILED
}

/// What a build without the `analysis` feature (the README's main job) says of the commands it lacks.
#[cfg(not(feature = "analysis"))]
pub const NO_ANALYSIS: &str =
    "this s2es was built without the analysis (report, show --run, watch): build it with `cargo build --release`";
