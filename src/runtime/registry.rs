//! The registry: stage implementations by slot and name, so "replay this log
//! through another strategy" is a one-flag change.
//!
//! Generic over the slot type `K` and the configuration `C` a factory builds
//! from: the runtime knows neither mi20's slots nor its configuration.

use std::collections::BTreeMap;
use std::fmt::Display;

use super::{DynStage, StageError};

/// Builds a stage from the run's configuration.
pub type Factory<C> = fn(&C) -> Result<Box<dyn DynStage>, StageError>;

struct Entry<C> {
    description: &'static str,
    factory: Factory<C>,
}

/// Stage implementations, by slot and implementation name.
pub struct Registry<K, C> {
    entries: BTreeMap<K, BTreeMap<&'static str, Entry<C>>>,
}

impl<K: Ord + Copy + Display, C> Default for Registry<K, C> {
    fn default() -> Self {
        Registry { entries: BTreeMap::new() }
    }
}

impl<K: Ord + Copy + Display, C> Registry<K, C> {
    pub fn new() -> Self {
        Registry::default()
    }

    pub fn register(&mut self, slot: K, name: &'static str, description: &'static str, factory: Factory<C>) -> &mut Self {
        self.entries.entry(slot).or_default().insert(name, Entry { description, factory });
        self
    }

    /// Build `name` for `slot` from `config`.
    pub fn build(&self, slot: K, name: &str, config: &C) -> Result<Box<dyn DynStage>, StageError> {
        let entry = self.entries.get(&slot).and_then(|m| m.get(name)).ok_or_else(|| self.unknown(slot, name))?;
        (entry.factory)(config)
    }

    /// Whether `slot` has an implementation `name`; the error lists those it has.
    pub fn check(&self, slot: K, name: &str) -> Result<(), StageError> {
        match self.entries.get(&slot).and_then(|m| m.get(name)) {
            Some(_) => Ok(()),
            None => Err(self.unknown(slot, name)),
        }
    }

    fn unknown(&self, slot: K, name: &str) -> StageError {
        match self.entries.get(&slot) {
            Some(m) => StageError::UnknownImplementation {
                slot: slot.to_string(),
                name: name.to_owned(),
                known: m.keys().copied().collect::<Vec<_>>().join(", "),
            },
            None => StageError::UnknownSlot {
                slot: slot.to_string(),
                known: self.slots().iter().map(ToString::to_string).collect::<Vec<_>>().join(", "),
            },
        }
    }

    pub fn slots(&self) -> Vec<K> {
        self.entries.keys().copied().collect()
    }

    /// (name, description) of every implementation of `slot`.
    pub fn implementations(&self, slot: K) -> Vec<(&'static str, &'static str)> {
        self.entries.get(&slot).map(|m| m.iter().map(|(n, e)| (*n, e.description)).collect()).unwrap_or_default()
    }
}
