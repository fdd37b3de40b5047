//! Simulator speed. Issue targets: a headless 10-minute match runs at least
//! 250 times faster than real time with the stall flag and the Table 14
//! measures (#17; first 100 times); with images and pixel vision on, at
//! least 10 times. Each match runs the whole recording pipeline (world,
//! vision, estimator, strategy, motion, radio) and writes every message to
//! an in-memory MCAP log with the Foxglove display channels, as `mi20
//! record` does. Baselines in the same run: the kinematic world and the
//! match without display channels for the headless match, and the parts of
//! a frame (render, JPEG encode, decode + vision) for the pixel match.
//!
//! The figures print as time per match; real-time factor = match length /
//! time.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;
use std::io::Cursor;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::display::{Display, DisplayMsg};
use mi20::field::FRAME_PERIOD_NS;
use mi20::log::{LogWriter, WriterOptions};
use mi20::msg::Msg;
use mi20::sim::camera::{CameraConfig, SyntheticCamera};
use mi20::runtime::{Ctx, Runner, Sink};
use mi20::vision::{Vision, VisionConfig};

struct MemorySink {
    log: LogWriter<Cursor<Vec<u8>>>,
    /// The display channels, as `mi20 record`'s sink writes them.
    display: Option<(Display, Vec<DisplayMsg>)>,
}

impl Sink for MemorySink {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), mi20::runtime::SinkError> {
        if let Some((display, shown)) = &mut self.display {
            display.offer(prefix, log_time_ns, msg, shown);
            for d in shown.drain(..) {
                self.log.write_encoded(d.channel, d.schema_name, d.log_time_ns, &d.data).map_err(mi20::runtime::SinkError::new)?;
            }
        }
        self.log.write_on(prefix, log_time_ns, msg).map_err(mi20::runtime::SinkError::new)
    }
}

/// Play `seconds` of a match and return the log's size.
fn play(world: &str, images: bool, seconds: f64) -> usize {
    play_with(world, images, seconds, true)
}

fn play_with(world: &str, images: bool, seconds: f64, display: bool) -> usize {
    use mi20::config::{RunConfig, StrategySource, WorldSetup};
    let registry = mi20::pipeline::registry();
    let mut run = RunConfig::headless(7, StrategySource::builtin("one-three-rotational"), StrategySource::builtin("ball-chaser"));
    if world == "kinematic" {
        let kinematic = mi20::sim::kinematic::KinematicConfig { home_driver: mi20::sim::kinematic::HomeDriver::Radio, ..Default::default() };
        run.world = WorldSetup::Kinematic { kinematic };
    }
    if images {
        run.set_camera(Some(CameraConfig::default()));
        run.vision.implementation = mi20::config::VisionKind::Pixels;
    }
    let run = run.finish();
    let frames = (seconds * 1e9 / FRAME_PERIOD_NS as f64) as u64;
    let mut game = mi20::pipeline::SimMatch::new(&registry, &run, frames).expect("match");
    let meta = mi20::pipeline::recording_meta(&run, "bench", "record");
    // Room for the whole log up front, as a file has: a growing Vec would
    // copy the log again at every doubling, which writing a file never does.
    // A headless log is about 97 KB a second (58 MB for 600 s), one with
    // images about 1.5 MB.
    let capacity = (seconds * if images { 2.0e6 } else { 1.3e5 }) as usize;
    let writer = LogWriter::new(Path::new("bench.mcap"), Cursor::new(Vec::with_capacity(capacity)), &meta, WriterOptions::default()).expect("writer");
    let mut sink = MemorySink { log: writer, display: display.then(|| (Display::new(mi20::pipeline::camera_mapping(&run), run.field), Vec::new())) };
    for f in 0..frames {
        game.step(f, &mut sink).expect("step");
    }
    if let Some((display, shown)) = &mut sink.display {
        display.finish(shown);
        for d in shown.drain(..) {
            sink.log.write_encoded(d.channel, d.schema_name, d.log_time_ns, &d.data).expect("display");
        }
    }
    sink.log.finish().expect("finish").into_inner().len()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("headless 10-minute match (600 s)");
    group.sample_size(10);
    group.bench_function("physics world, full pipeline, log in memory", |b| b.iter(|| black_box(play("physics", false, 600.0))));
    group.bench_function("baseline: physics world, full pipeline, log in memory, no display channels", |b| {
        b.iter(|| black_box(play_with("physics", false, 600.0, false)))
    });
    group.bench_function("baseline: kinematic world, full pipeline, log in memory", |b| {
        b.iter(|| black_box(play("kinematic", false, 600.0)))
    });
    group.finish();

    let mut group = c.benchmark_group("10 s match with images and pixel vision");
    group.sample_size(10);
    group.bench_function("physics world, 640x480 JPEG, full pipeline, log in memory", |b| {
        b.iter(|| black_box(play("physics", true, 10.0)))
    });
    group.finish();

    // The parts of one pixel frame.
    let registry = mi20::pipeline::registry();
    let run = mi20::config::RunConfig::headless(7, mi20::config::StrategySource::builtin("one-three-rotational"), mi20::config::StrategySource::builtin("ball-chaser"));
    let mut world = mi20::pipeline::record_pipeline(&registry, &run).map(|p| Runner::new(p, "")).expect("world");
    let mut frame = mi20::runtime::VecSink::default();
    world.step(&Ctx::default(), &[], &mut frame).expect("frame");
    let truth = frame.messages.iter().find_map(|(_, _, m)| match m { Msg::SimTruth(t) => Some(t.clone()), _ => None }).expect("truth");
    let mut camera = SyntheticCamera::new(CameraConfig::default()).expect("camera");
    let img = camera.render(&truth, 1).expect("render");
    let jpeg = SyntheticCamera::encode_jpeg(&img, 80).expect("jpeg");
    let vision = Vision::new(VisionConfig::default_for(640, 480)).expect("vision");
    let mut group = c.benchmark_group("one 640x480 frame, by part");
    group.bench_function("render (draw, blur, light, noise)", |b| b.iter(|| black_box(camera.capture(&truth, 1).expect("capture"))));
    group.bench_function("JPEG encode, quality 80, TurboJPEG (what the camera uses)", |b| {
        b.iter(|| black_box(SyntheticCamera::encode_jpeg(&img, 80).expect("jpeg")))
    });
    group.bench_function("baseline: JPEG encode, quality 80, OpenCV imencode", |b| {
        b.iter(|| {
            let mut buf = opencv::core::Vector::<u8>::new();
            let params = opencv::core::Vector::<i32>::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, 80]);
            opencv::imgcodecs::imencode(".jpg", &img, &mut buf, &params).expect("imencode");
            black_box(buf)
        })
    });
    group.bench_function("JPEG decode, TurboJPEG (what vision uses)", |b| b.iter(|| black_box(mi20::camera::image::decode_image(&jpeg).expect("decode"))));
    group.bench_function("baseline: JPEG decode, OpenCV imdecode", |b| {
        b.iter(|| {
            let buf = opencv::core::Vector::<u8>::from_slice(&jpeg);
            black_box(opencv::imgcodecs::imdecode(&buf, mi20::camera::image::IMREAD_FLAGS).expect("decode"))
        })
    });
    group.bench_function("JPEG decode + vision", |b| {
        b.iter(|| {
            let decoded = mi20::camera::image::decode_image(&jpeg).expect("decode");
            black_box(vision.process(&decoded, &Ctx::default()).expect("vision"))
        })
    });
    group.finish();
    h264(c);
}

/// H.264 against JPEG on the demo's 600 frames of play (#36): the size of
/// the whole stream at mi20's default settings and of JPEG at quality 90,
/// printed, and the cost of a frame each way.
fn h264(c: &mut Criterion) {
    use mi20::camera::h264::{H264Decoder, H264Encoder, H264Settings};
    let log = mi20::log::LogFile::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")).expect("demo");
    let frames: Vec<opencv::core::Mat> = log
        .read_complete(&mi20::log::Filter::topics(&[mi20::msg::Topic::CameraImage]))
        .expect("frames")
        .into_iter()
        .filter_map(|m| match m.msg {
            Msg::CompressedImage(i) => Some(mi20::camera::image::decode_image(&i.data).expect("decode")),
            _ => None,
        })
        .collect();
    let mut encoder = H264Encoder::new(H264Settings::DEFAULT).expect("encoder");
    let stream: Vec<Vec<u8>> = frames.iter().map(|f| encoder.encode(f).expect("encode").data).collect();
    let h264_bytes: usize = stream.iter().map(Vec::len).sum();
    let jpeg_bytes: usize = frames.iter().map(|f| SyntheticCamera::encode_jpeg(f, 90).expect("jpeg").len()).sum();
    eprintln!(
        "{} frames: H.264 at {} bit/s {} bytes, JPEG quality 90 {} bytes ({:.1}x smaller)",
        frames.len(),
        H264Settings::DEFAULT.bitrate_bps,
        h264_bytes,
        jpeg_bytes,
        jpeg_bytes as f64 / h264_bytes as f64
    );
    let group_len = H264Settings::DEFAULT.keyframe_interval as usize;
    let mut group = c.benchmark_group("one 640x480 frame of play, H.264 against JPEG");
    let mut next = 0;
    let name = format!(
        "H.264 encode, {} kbit/s (the default), a keyframe every {} frames (OpenH264)",
        H264Settings::DEFAULT.bitrate_bps / 1000,
        H264Settings::DEFAULT.keyframe_interval
    );
    group.bench_function(name, |b| {
        b.iter(|| {
            let f = encoder.encode(&frames[next % group_len]).expect("encode");
            next += 1;
            black_box(f)
        })
    });
    group.bench_function("baseline: JPEG encode, quality 90, TurboJPEG", |b| {
        b.iter(|| {
            let f = SyntheticCamera::encode_jpeg(&frames[next % group_len], 90).expect("jpeg");
            next += 1;
            black_box(f)
        })
    });
    let mut decoder = H264Decoder::new().expect("decoder");
    // From the first group's keyframe on, its frames in order, then again.
    next = 0;
    group.bench_function("H.264 decode (OpenH264)", |b| {
        b.iter(|| {
            // A group's frames in order, from its keyframe.
            let f = decoder.decode(&stream[next % group_len]).expect("decode");
            next += 1;
            black_box(f)
        })
    });
    let jpegs: Vec<Vec<u8>> = frames.iter().take(group_len).map(|f| SyntheticCamera::encode_jpeg(f, 90).expect("jpeg")).collect();
    group.bench_function("baseline: JPEG decode, quality 90, TurboJPEG", |b| {
        b.iter(|| {
            let f = mi20::camera::image::decode_image(&jpegs[next % group_len]).expect("decode");
            next += 1;
            black_box(f)
        })
    });
    group.finish();
}

/// The binary's allocator, so the figures are the command's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

criterion_group!(benches, bench);
criterion_main!(benches);
