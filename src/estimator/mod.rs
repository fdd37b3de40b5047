//! The state estimator: Snapshot in, WorldData out. Pure code, no I/O.
//!
//! So far this holds `differences`, a velocity estimate from filtered
//! differences of consecutive snapshots, without dead-time prediction.

pub mod deadtime;
pub mod differences;
