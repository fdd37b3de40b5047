//! The registry: stage implementations by slot and name, so "replay this log
//! through another strategy" is a one-flag change.

use std::collections::BTreeMap;

use super::{DynStage, StageError};

/// Configuration handed to a factory (the `config` of the recording, or
/// options from the command line).
pub type StageConfig = serde_json::Value;

/// Builds a stage from its configuration.
pub type Factory = fn(&StageConfig) -> Result<Box<dyn DynStage>, StageError>;

struct Entry {
    description: &'static str,
    factory: Factory,
}

/// Stage implementations, by slot name and implementation name.
#[derive(Default)]
pub struct Registry {
    entries: BTreeMap<String, BTreeMap<String, Entry>>,
}

impl Registry {
    pub fn new() -> Registry {
        Registry::default()
    }

    pub fn register(&mut self, slot: &str, name: &str, description: &'static str, factory: Factory) -> &mut Self {
        self.entries.entry(slot.to_owned()).or_default().insert(name.to_owned(), Entry { description, factory });
        self
    }

    /// Build `name` for `slot`.
    pub fn build(&self, slot: &str, name: &str, config: &StageConfig) -> Result<Box<dyn DynStage>, StageError> {
        let Some(implementations) = self.entries.get(slot) else {
            return Err(StageError::UnknownSlot { slot: slot.to_owned(), known: self.slots().join(", ") });
        };
        let Some(entry) = implementations.get(name) else {
            return Err(StageError::UnknownImplementation {
                slot: slot.to_owned(),
                name: name.to_owned(),
                known: implementations.keys().cloned().collect::<Vec<_>>().join(", "),
            });
        };
        (entry.factory)(config)
    }

    pub fn slots(&self) -> Vec<String> {
        self.entries.keys().cloned().collect()
    }

    /// (name, description) of every implementation of `slot`.
    pub fn implementations(&self, slot: &str) -> Vec<(String, &'static str)> {
        self.entries
            .get(slot)
            .map(|m| m.iter().map(|(n, e)| (n.clone(), e.description)).collect())
            .unwrap_or_default()
    }
}
