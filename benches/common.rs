//! What several benchmarks start from: a simulated match's messages.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use mi20::field::FRAME_PERIOD_NS;
use mi20::msg::Msg;
use mi20::runtime::Sink;

/// Play a headless `seconds`-long match (seed 7, ground-truth vision) into `sink`.
pub fn headless_match(seconds: u64, sink: &mut dyn Sink) {
    let registry = mi20::pipeline::registry();
    let run = headless_setup();
    let frames = seconds * 1_000_000_000 / FRAME_PERIOD_NS;
    let mut game = mi20::pipeline::SimMatch::new(&registry, &run, frames).expect("match");
    for f in 0..frames {
        game.step(f, sink).expect("step");
    }
}

/// The run configuration of [`headless_match`], for metadata.
pub fn headless_setup() -> mi20::config::RunConfig {
    use mi20::config::{RunConfig, StrategySource};
    RunConfig::headless(7, StrategySource::builtin("one-three-rotational"), StrategySource::builtin("ball-chaser"))
}

#[allow(dead_code)]
pub fn logged(messages: Vec<(String, u64, Msg)>) -> Vec<mi20::log::LoggedMsg> {
    messages
        .into_iter()
        .map(|(channel, log_time_ns, msg)| mi20::log::LoggedMsg { channel, log_time_ns, msg })
        .collect()
}
