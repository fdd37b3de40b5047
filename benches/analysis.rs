//! Analysis speed. Issue targets: `stats` over 20 ten-minute logs without
//! images in under 5 s, and `replay --from strategy` of a 10-minute log at
//! least 1000 times faster than real time. Baselines in the same run: only
//! reading every channel of the 20 logs one by one (what `stats` did
//! before), and replaying --from motion (the cheapest slot).

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::log::{Filter, LogFile, LogWriter, LoggedMsg, WriterOptions};
use mi20::pipeline::Slot;
use mi20::runtime::{Runner, Sink, VecSink};

#[path = "common.rs"]
mod common;

/// A 10-minute headless match written as an mi20 log.
fn ten_minute_log() -> Vec<u8> {
    let meta = mi20::pipeline::recording_meta(&common::headless_setup(), "bench", "record");
    let mut writer = LogWriter::new(Path::new("bench.mcap"), Cursor::new(Vec::new()), &meta, WriterOptions::default()).expect("writer");
    struct W<'a>(&'a mut LogWriter<Cursor<Vec<u8>>>);
    impl Sink for W<'_> {
        fn emit(&mut self, prefix: &str, t: u64, msg: &mi20::msg::Msg) -> Result<(), mi20::runtime::SinkError> {
            self.0.write_on(prefix, t, msg).map_err(mi20::runtime::SinkError::new)
        }
    }
    common::headless_match(600, &mut W(&mut writer));
    writer.finish().expect("finish").into_inner()
}

/// What `mi20 stats` does: the statistics' channels only, every core.
fn stats_of(paths: &[PathBuf]) -> usize {
    let rows: Vec<_> = mi20::stats::files::of_files(paths, false, false, None).expect("stats").into_iter().map(|(n, s, _)| (n, s)).collect();
    mi20::stats::summary_table(&rows).expect("table").height()
}

fn read_only(paths: &[PathBuf]) -> usize {
    paths.iter().map(|p| LogFile::open(p).expect("open").read_complete(&Filter::default()).expect("read").len()).sum()
}

fn replay_from(msgs: &[LoggedMsg], from: Slot) -> usize {
    let registry = mi20::pipeline::registry();
    let present = msgs.iter().filter_map(|m| mi20::msg::Topic::from_name(&m.channel)).collect();
    let pipeline = mi20::pipeline::replay_pipeline(&registry, from, &common::headless_setup(), &[], &present).expect("pipeline");
    let mut runner = Runner::new(pipeline, "/replay");
    let mut sink = VecSink::default();
    let inputs = msgs.iter().map(|m| Ok::<_, String>((m.log_time_ns, m.msg.clone())));
    mi20::runtime::replay::replay(&mut runner, inputs, &mut sink).expect("replay");
    sink.messages.len()
}

fn bench(c: &mut Criterion) {
    let log = ten_minute_log();
    let dir = tempfile::tempdir().expect("dir");
    let paths: Vec<PathBuf> = (0..20)
        .map(|i| {
            let p = dir.path().join(format!("match-{i:02}.mcap"));
            std::fs::write(&p, &log).expect("write");
            p
        })
        .collect();
    let mut group = c.benchmark_group(format!("20 ten-minute logs without images ({} MB each)", log.len() / 1_000_000));
    group.sample_size(10);
    group.bench_function("mi20 stats: read, compute, summary table", |b| b.iter(|| black_box(stats_of(&paths))));
    group.bench_function("baseline: read every channel of the logs, one after the other", |b| b.iter(|| black_box(read_only(&paths))));
    group.finish();

    let msgs = LogFile::open(&paths[0]).expect("open").read_complete(&Filter::default()).expect("read");
    let mut group = c.benchmark_group("replay of a 10-minute log (600 s of play)");
    group.sample_size(10);
    group.bench_function("--from strategy: strategy, motion, radio", |b| b.iter(|| black_box(replay_from(&msgs, Slot::Strategy))));
    group.bench_function("baseline: --from motion", |b| b.iter(|| black_box(replay_from(&msgs, Slot::Motion))));
    group.finish();
}

/// The binary's allocator, so the figures are the command's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, bench);
criterion_main!(benches);
