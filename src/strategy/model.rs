//! The strategy model: what a strategy file means once it is validated,
//! roles with their state machines, the timer and the kick-off formation.

use super::fsm::StateMachine;
use crate::msg::v1::Observation;
use crate::rules::KickOff;

/// A role of a strategy: its machine and the robot it starts on.
#[derive(Clone, Debug, PartialEq)]
pub struct Role {
    pub machine: StateMachine,
    pub robot_id: u32,
    pub switchable: bool,
}

/// When ELAPSED_TIME restarts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimerSpec {
    pub restart_on: Vec<Observation>,
    pub period_s: Option<f64>,
}

/// A validated strategy.
#[derive(Clone, Debug, PartialEq)]
pub struct Strategy {
    pub name: String,
    pub formation: String,
    pub tactic: String,
    pub description: String,
    pub role_switching: bool,
    pub timer: TimerSpec,
    pub kick_off: KickOff,
    pub roles: Vec<Role>,
    /// Where it came from: a path, or `builtin:NAME`.
    pub source: String,
}

/// What is wrong with a strategy file.
#[derive(Debug, thiserror::Error)]
pub enum StrategyError {
    #[error("{file}: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Invalid { file: String, line: usize, message: String },
    #[error("no strategy is called {name:?}; built in: {known}")]
    Unknown { name: String, known: String },
}

/// A strategy and the warnings its validation raised.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub strategy: Strategy,
    pub warnings: Vec<String>,
}
