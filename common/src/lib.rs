//! What world, agents and launcher must agree on: configuration, message payloads, service names,
//! record rows, and the transport interface with its in-memory implementation.

pub mod bounded;
pub mod checks;
pub mod config;
pub mod csvfile;
pub mod files;
pub mod iox;
pub mod logging;
pub mod messages;
pub mod profile;
pub mod records;
pub mod runlock;
pub mod signals;
pub mod transport;
#[cfg(feature = "zenoh")]
pub mod zenoh;

pub use config::{Config, ConfigError, Role};
pub use messages::*;
