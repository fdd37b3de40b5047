//! The strategies that ship with mi20, as TOML compiled into the binary.

use super::file::parse;
use super::model::{Loaded, StrategyError};

/// The strategies that ship with mi20, by name.
pub const BUILTIN: [(&str, &str); 6] = [
    ("one-three-rotational", include_str!("builtin/one-three-rotational.toml")),
    ("one-three-thesis", include_str!("builtin/one-three-thesis.toml")),
    ("two-two-wings", include_str!("builtin/two-two-wings.toml")),
    ("two-two-rotational", include_str!("builtin/two-two-rotational.toml")),
    ("ball-chaser", include_str!("builtin/ball-chaser.toml")),
    ("deep-defence", include_str!("builtin/deep-defence.toml")),
];

/// A built-in strategy by name. Files are read at the edge
/// ([`crate::config::StrategySource::resolve`]) and parsed with [`parse`].
pub fn builtin(name: &str) -> Result<Loaded, StrategyError> {
    match BUILTIN.iter().find(|(n, _)| *n == name) {
        Some((name, text)) => parse(&format!("builtin:{name}"), text),
        None => Err(StrategyError::Unknown { name: name.to_owned(), known: BUILTIN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ") }),
    }
}
