//! What several benchmarks start from: a simulated match's messages.

use mi20::field::FRAME_PERIOD_NS;
use mi20::msg::Msg;
use mi20::stage::Sink;

/// Play a headless `seconds`-long match (seed 7, ground-truth vision) into `sink`.
pub fn headless_match(seconds: u64, sink: &mut dyn Sink) {
    let registry = mi20::pipeline::registry();
    let (implementations, config) = headless_setup();
    let frames = seconds * 1_000_000_000 / FRAME_PERIOD_NS;
    let mut game = mi20::pipeline::SimMatch::new(&registry, &implementations, &config, frames, FRAME_PERIOD_NS).expect("match");
    for f in 0..frames {
        game.step(f, sink).expect("step");
    }
}

/// The implementations and configuration of [`headless_match`], for metadata.
#[allow(dead_code)]
pub fn headless_setup() -> (std::collections::BTreeMap<String, String>, serde_json::Value) {
    let mut implementations = mi20::pipeline::default_implementations();
    implementations.insert("vision".to_owned(), "truth".to_owned());
    (implementations, serde_json::json!({ "world": { "seed": 7 }, "strategy": { "home": "one-three-rotational" } }))
}

#[allow(dead_code)]
pub fn logged(messages: Vec<(String, u64, Msg)>) -> Vec<mi20::log::LoggedMsg> {
    messages
        .into_iter()
        .map(|(prefix, t, msg)| mi20::log::LoggedMsg { channel: format!("{prefix}{}", msg.topic().name()), log_time_ns: t, msg })
        .collect()
}
