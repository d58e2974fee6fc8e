//! File names inside a run folder (docs/architecture.md, "Records"): a module of their own, so the
//! configuration (which reads `config.toml`) and the records need not import each other.

pub const CONFIG: &str = "config.toml";
pub const EPISODES: &str = "episodes.csv";
pub const SUMMARY: &str = "summary.json";
pub const TRAFFIC_DIR: &str = "traffic";
pub const LOGS_DIR: &str = "logs";
/// A tank's traffic log as plain CSV; `records.traffic` may add `.gz` (`RecordFormat::path`).
pub fn traffic(agent: usize) -> String {
    format!("{TRAFFIC_DIR}/{}.csv", crate::names::Tank(agent))
}
/// The cause a tank records when it stops the run (e.g. a message it rejected), so
/// the world can name it in the summary instead of only "agent_1 is dead" (a [`crate::failure::Failure`] as JSON).
pub fn failure(role: &str) -> String {
    format!("{LOGS_DIR}/{role}.failure")
}
/// What a tank shared, by how each shared transition ended, when `records.shares` is on.
pub fn shares(role: &str) -> String {
    format!("{LOGS_DIR}/{role}.shares.json")
}
/// A tank's seconds per activity, when `transport.profile` is on.
pub fn profile(role: &str) -> String {
    format!("{LOGS_DIR}/{role}.profile.json")
}
/// The credentials of a Zenoh run (`transport.zenoh.insecure = false`): the run's own certificate
/// authority (`ca.pem`, public) and each process's certificate (`<role>.pem`) and private key
/// (`<role>.key`, secret: owner-only, on that process's host only).
pub const TLS_DIR: &str = "tls";
pub const TLS_CA: &str = "tls/ca.pem";
pub fn tls_cert(role: &str) -> String {
    format!("{TLS_DIR}/{role}.pem")
}
pub fn tls_key(role: &str) -> String {
    format!("{TLS_DIR}/{role}.key")
}
