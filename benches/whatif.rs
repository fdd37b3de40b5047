//! What-if forks (#34): one fork of 10 s, taken at 25 s of a recorded
//! match from its truth, through the whole pipeline, the 20 s warm-up of
//! both teams' pipelines included; with truth vision, and with the
//! synthetic camera and pixel vision. Baselines in the same run: 10 s of
//! the plain match, headless and with pixels. Real-time factor = 10 s /
//! time.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::config::{RunConfig, StrategySource};
use mi20::log::LoggedMsg;
use mi20::msg::Msg;
use mi20::pipeline::{registry, SimMatch};
use mi20::runtime::{Sink, SinkError};
use mi20::whatif::{fork_run, play, read_fork, Changes, Until};

/// Keeps the match's own messages, as a log would hold them.
struct Collect(Vec<LoggedMsg>);

impl Sink for Collect {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), SinkError> {
        if prefix.is_empty() {
            self.0.push(LoggedMsg { channel: msg.topic().name().to_owned(), log_time_ns, msg: msg.clone() });
        }
        Ok(())
    }
}

/// Keeps nothing.
struct Discard;

impl Sink for Discard {
    fn emit(&mut self, _: &str, _: u64, _: &Msg) -> Result<(), SinkError> {
        Ok(())
    }
}

const FORK_FRAMES: u64 = 333;

fn bench(c: &mut Criterion) {
    let registry = registry();
    let (home, away) = (StrategySource::builtin("one-three-rotational"), StrategySource::builtin("ball-chaser"));
    let mut group = c.benchmark_group("a 10 s what-if fork at 25 s");
    group.sample_size(10);
    for (name, run) in [
        ("truth vision", RunConfig::headless(7, home.clone(), away.clone())),
        ("pixel vision", RunConfig::simulated(7, home.clone(), away.clone())),
    ] {
        // 30 s of the match, as its log holds it.
        let mut recorded = Collect(Vec::new());
        let mut game = SimMatch::new(&registry, &run, 1000).unwrap();
        for f in 0..1000 {
            game.step(f, &mut recorded).unwrap();
        }
        let fork = read_fork("bench", recorded.0, 25_000_000_000, &run).unwrap();
        let changes = Changes { home: Some(StrategySource::builtin("two-two-rotational")), ..Changes::default() };
        let forked = fork_run(&run, &changes, true, 1, &away);
        group.bench_function(format!("{name}: the fork (20 s warm-up, 10 s of play)"), |b| {
            b.iter(|| play(&registry, &forked, &fork.state, Until::Frames(FORK_FRAMES), &mut Discard).unwrap())
        });
        group.bench_function(format!("{name}: baseline: 10 s of the match from kick-off"), |b| {
            b.iter(|| {
                let mut game = SimMatch::new(&registry, &run, FORK_FRAMES).unwrap();
                for f in 0..FORK_FRAMES {
                    game.step(f, &mut Discard).unwrap();
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
