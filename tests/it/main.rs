//! mi20's integration tests, in one binary: each of these modules was a
//! binary of its own, and every one linked the whole dependency set, about
//! 7 s of a build apiece. `bounded.rs` (a counting allocator) and
//! `memory.rs` (the peak memory of its children) stay binaries of their own,
//! as what they measure is the whole process.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

#[path = "../common/mod.rs"]
mod common;

mod analysis;
mod cli;
mod config;
mod firasim;
mod hall;
mod layering;
mod log;
mod reliability;
mod sim;
mod vision;
mod viz;
mod whatif;



