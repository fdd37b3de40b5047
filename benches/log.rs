//! Log throughput: writing and reading a 60 s match's worth of estimator and
//! truth messages (2000 frames x 2 channels).

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;
use std::io::Cursor;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mi20::log::{Filter, LogFile, LogWriter, RecordingMeta, WriterOptions};
use mi20::msg::Msg;
use mi20::runtime::{Ctx, Runner, VecSink};

fn match_messages(frames: u64) -> Vec<(u64, Msg)> {
    let registry = mi20::pipeline::registry();
    let run = mi20::config::RunConfig::headless(
        7,
        mi20::config::StrategySource::builtin("one-three-rotational"),
        mi20::config::StrategySource::builtin("ball-chaser"),
    );
    let pipeline = mi20::pipeline::record_pipeline(&registry, &run).expect("default pipeline builds");
    let mut runner = Runner::new(pipeline, "");
    let mut sink = VecSink::default();
    for f in 0..frames {
        runner.step(&Ctx::new(f, f * 30_000_000), &[], &mut sink).expect("step");
    }
    sink.messages.into_iter().map(|(_, t, m)| (t, m)).collect()
}

fn write(msgs: &[(u64, Msg)]) -> Vec<u8> {
    let meta = RecordingMeta::new("bench");
    let mut w = LogWriter::new(Path::new("bench.mcap"), Cursor::new(Vec::new()), &meta, WriterOptions::default())
        .expect("writer");
    for (t, m) in msgs {
        w.write(*t, m).expect("write");
    }
    w.finish().expect("finish").into_inner()
}

fn bench(c: &mut Criterion) {
    let msgs = match_messages(2000);
    let bytes = write(&msgs);
    let mut group = c.benchmark_group("log");
    group.throughput(Throughput::Elements(msgs.len() as u64));
    group.bench_function("write 60 s match", |b| b.iter(|| black_box(write(&msgs))));
    group.bench_function("read 60 s match", |b| {
        b.iter(|| {
            let log = LogFile::from_bytes(Path::new("bench.mcap"), bytes.clone()).expect("open");
            black_box(log.read_complete(&Filter::default()).expect("read"))
        })
    });
    group.bench_function("record 60 s kinematic match (no I/O)", |b| b.iter(|| black_box(match_messages(2000))));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
