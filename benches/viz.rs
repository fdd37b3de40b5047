//! Rerun conversion speed. Issue target: a 10-minute log without images
//! converts to an .rrd file in under 10 s. Baseline in the same run: the
//! same conversion sending each frame on its own (the live path), instead
//! of column batches.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::log::LoggedMsg;
use mi20::runtime::VecSink;

#[path = "common.rs"]
mod common;

/// What the shots are counted against: the MiroSot field, the default
/// thresholds (those the match below ran with).
fn setup() -> mi20::viz::LogSetup {
    mi20::viz::LogSetup::mirosot()
}

/// A 10-minute headless match, as its log's messages.
fn ten_minutes() -> Vec<LoggedMsg> {
    let mut sink = VecSink::default();
    common::headless_match(600, &mut sink);
    common::logged(sink.messages)
}

fn to_rrd(msgs: &[LoggedMsg], path: &std::path::Path, batched: bool) {
    let rec = rerun::RecordingStreamBuilder::new("mi20-bench").save(path).expect("rrd");
    if batched {
        mi20::viz::stream_log(&rec, msgs.iter().map(Ok), mi20::viz::Selection::default(), &setup()).expect("stream");
    } else {
        let mut frame = mi20::viz::Frame::new(&rec, &setup()).expect("frame");
        let mut current = None;
        for m in msgs {
            let f = m.msg.header().map_or(0, |h| h.frame);
            if current.is_some_and(|c| c != f) {
                frame.end(&rec).expect("end");
            }
            current = Some(f);
            frame.add(f, m);
        }
        frame.end(&rec).expect("end");
    }
    rec.flush_blocking().expect("flush");
}

fn bench(c: &mut Criterion) {
    let msgs = ten_minutes();
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("bench.rrd");
    let mut group = c.benchmark_group(format!("10-minute log without images ({} messages) to .rrd", msgs.len()));
    group.sample_size(10);
    group.bench_function("mi20 view: column batches (send_columns)", |b| b.iter(|| to_rrd(black_box(&msgs), &path, true)));
    // What builds before the estimate and vision layers drew: the same log
    // without those two channels, so only the truth is on the field.
    let truth_only: Vec<LoggedMsg> =
        msgs.iter().filter(|m| m.channel != "/estimator/world" && m.channel != "/vision/snapshot").cloned().collect();
    group.bench_function("baseline: the truth layer only (no /estimator/world, /vision/snapshot)", |b| {
        b.iter(|| to_rrd(black_box(&truth_only), &path, true))
    });
    group.finish();
    // Frame by frame is about a hundred times slower: the baseline converts
    // the first minute only.
    let minute: Vec<LoggedMsg> = msgs.iter().filter(|m| m.log_time_ns < 60_000_000_000).cloned().collect();
    let mut group = c.benchmark_group(format!("first minute of that log ({} messages) to .rrd", minute.len()));
    group.sample_size(10);
    group.bench_function("mi20 view: column batches (send_columns)", |b| b.iter(|| to_rrd(black_box(&minute), &path, true)));
    group.bench_function("baseline: one send per frame (the live path)", |b| b.iter(|| to_rrd(black_box(&minute), &path, false)));
    group.finish();
}

/// The binary's allocator, so the figures are the command's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, bench);
criterion_main!(benches);
