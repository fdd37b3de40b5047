//! The vision stage: pixels in, Snapshot out. Pure code, no I/O.
//!
//! So far this holds the `truth` implementation, which reads the simulator's
//! ground truth instead of pixels (the explicit `--vision truth` option).

pub mod truth;
