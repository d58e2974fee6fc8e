//! The vocabulary world, tanks and launcher share: configuration, message payloads and their checks,
//! the names of a run, record rows and their files (followed as they grow, compacted) and the run folder. No transport lives here (see `s2es-transport`).

pub mod bounded;
pub mod checks;
pub mod compact;
pub mod config;
pub mod csvfile;
pub mod digest;
pub mod failure;
pub mod files;
pub mod kinds;
pub mod logging;
pub mod messages;
pub mod names;
pub mod profile;
pub mod records;
pub mod runlock;
pub mod schedule;
pub mod signals;
pub mod tail;

pub use config::{Config, ConfigError, Role};
pub use messages::*;
