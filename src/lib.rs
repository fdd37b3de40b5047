//! mi20 runs a FIRA MiroSot robot-soccer team and records every step it takes.
//!
//! The pipeline, after the MI20 team's design (University of Twente, 2007):
//!
//! ```text
//! world (camera or simulator) -> vision -> estimator -> strategy -> motion -> radio
//!   /camera/image /sim/truth   /vision/*  /estimator/world  /strategy/*  /motion/*  /rf/packets
//! ```
//!
//! * [`msg`]: typed messages generated from `schemas/*.proto`, and the topics.
//! * [`log`]: MCAP writer, typed reader and recovery. The only file format code.
//! * [`stage`]: the [`stage::Stage`] trait, the board, the runner and the registry.
//!   Live, simulated and replayed runs share one loop.
//! * [`pipeline`]: mi20's slots in order and every implementation by name.
//! * [`sim`], [`vision`], [`estimator`]: the stages. Pure code, no I/O.
//! * [`cli`]: the `mi20` command line, the edge where files are opened,
//!   signals handled and exit codes decided.

pub mod cli;
pub mod edge;
pub mod estimator;
pub mod field;
pub mod log;
pub mod motion;
pub mod msg;
pub mod pipeline;
pub mod radio;
pub mod sim;
pub mod strategy;
pub mod stage;
pub mod stats;
pub mod vision;
pub mod viz;
