//! mi20 runs a FIRA MiroSot robot-soccer team and records every step it takes.
//!
//! The pipeline, after the MI20 team's design (University of Twente, 2007):
//!
//! ```text
//! world (camera or simulator) -> vision -> estimator -> strategy -> motion -> radio
//!   /camera/image /sim/truth   /vision/*  /estimator/world  /strategy/*  /motion/*  /rf/packets
//! ```
//!
//! * [`runtime`]: the [`runtime::Stage`] trait, the board, the runner, a
//!   generic registry and replay over any iterator of messages. It knows no
//!   file format, no stage and no configuration.
//! * [`vision`], [`estimator`], [`strategy`], [`motion`], [`radio`]: the
//!   stages. Pure code, no I/O; they share only [`msg`], [`field`], [`geom`]
//!   and [`rules`] (`tests/it/layering.rs` checks it).
//! * [`sim`]: the simulated world and its synthetic camera.
//! * [`config`]: the [`config::RunConfig`], every setting of a run, stored
//!   whole in every log so a replay rebuilds what really ran.
//! * [`pipeline`]: mi20's slots in order and the registry that builds each
//!   implementation from a run configuration.
//! * [`msg`]: typed messages generated from `schemas/*.proto`, and the topics.
//! * [`log`]: MCAP writer, streaming reader and recovery. The only file format code.
//! * [`stats`], [`viz`]: statistics as tables, and the Rerun viewer.
//! * [`display`]: the Foxglove display channels, derived from the messages.
//! * [`report`]: the HTML match report, from the statistics and their tables.
//! * [`cli`], [`edge`]: the `mi20` command line and the devices: the edge where
//!   files are opened, signals handled and exit codes decided.

pub mod camera;
pub mod cli;
pub mod config;
pub mod display;
pub mod edge;
pub mod estimator;
pub mod field;
pub mod geom;
pub mod log;
pub mod motion;
pub mod msg;
pub mod palette;
pub mod pipeline;
pub mod report;
pub mod radio;
pub mod rules;
pub mod runtime;
pub mod sim;
pub mod stats;
pub mod strategy;
pub mod vision;
pub mod viz;
