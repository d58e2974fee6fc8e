//! Help texts shared by the subcommands of `s2es`, written from the code so they cannot fall behind
//! it, apart from the dispatcher (`cli`) so a subcommand never imports it.

use s2es_common::Config;
use s2es_common::config::Algorithm;
use toml::Value;

/// `--algo` help: every algorithm this build knows, from the code, so the help cannot fall behind.
pub fn algo_help() -> String {
    let names: Vec<&str> = Algorithm::ALL.iter().map(|a| a.name()).collect();
    format!("Algorithm: {}", names.join(", "))
}

/// `--config` help: every section a configuration file may hold, from the code.
pub fn config_help(what: &str) -> String {
    format!("{what}, with any of the sections {}", Config::sections().join(", "))
}

/// A flag's help with the default of the configuration key it sets, from the code's defaults.
pub fn with_default(what: &str, key: &str) -> String {
    let defaults = toml::Table::try_from(Config::default()).expect("defaults serialize");
    let (section, field) = key.split_once('.').expect("keys are section.field");
    match defaults.get(section).and_then(|s| s.get(field)) {
        // A string unquoted, as the user types it.
        Some(Value::String(v)) => format!("{what} [default: {v}]"),
        Some(v) => format!("{what} [default: {v}]"),
        None => unreachable!("{key} is not a configuration key"),
    }
}
