//! The edge: devices the pipeline talks to. Everything in here does I/O and
//! may read the wall clock; nothing in here decides what the team does.

pub mod camera;
/// The FIRASim protocol's UDP sockets.
pub mod firasim;
pub mod serial;
