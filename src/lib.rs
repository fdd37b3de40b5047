//! mi20 runs a FIRA MiroSot robot-soccer team and records every step it takes.
//!
//! The pipeline, after the MI20 team's design (University of Twente, 2007):
//!
//! ```text
//! world (camera or simulator) -> vision -> estimator -> strategy -> motion -> radio
//!   /camera/image /sim/truth   /vision/*  /estimator/world  /strategy/*  /motion/*  /rf/packets
//! ```
//!
//! The modules stand on floors, and each uses only the floors below it
//! (`tests/it/layering.rs` holds the table and fails on any other import):
//!
//! * Ground: [`field`] (the field's geometry), [`msg`] (typed messages
//!   generated from `schemas/*.proto`, the topics and the display channels'
//!   names), [`geom`], [`rules`] (teams, the goal rule, the kick-off rules),
//!   [`palette`], [`camera`] (the camera model: geometry, lens, tops as
//!   drawn, JPEG), [`runtime`] (the [`runtime::Stage`] trait, the board, the
//!   runner, a generic registry and replay over any iterator of messages; it
//!   knows no file format, no stage and no configuration) and [`log`] (MCAP
//!   writer, streaming reader and recovery: the only file format code).
//! * [`vision`], [`estimator`], [`strategy`], [`motion`], [`radio`]: the
//!   stages. Pure code, no I/O; they share only the ground floor but the
//!   log. [`sim`]: the simulated world and its synthetic camera.
//! * [`config`]: the [`config::RunConfig`], every setting of a run, stored
//!   whole in every log so a replay rebuilds what really ran.
//! * [`pipeline`]: mi20's slots in order and the registry that builds each
//!   implementation from a run configuration. [`stats`]: statistics as
//!   tables. [`display`]: the Foxglove display channels, derived from the
//!   messages.
//! * [`viz`] (the Rerun viewer) and [`report`] (the HTML match report), which
//!   draw the statistics.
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
pub mod whatif;
