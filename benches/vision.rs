//! Vision speed. Issue targets: a 640x480 frame with ten robots and a ball
//! in under 1 ms with the field mask and a layout described as data (mi20's
//! own, and the held-out VSS-style file with circles and extra colours);
//! a real hall's tops (a black border, the team colour over half the
//! square, two quarter-square triangles of id colours) under its light in
//! under 1.5 ms; all faster than a plain OpenCV baseline timed in the same
//! run: convert to HSV, then one inRange and one connectedComponentsWithStats
//! per colour class.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::msg::v1::{Point2, Pose2, SimTruth, Team, TruthBall, TruthRobot};
use mi20::sim::camera::{CameraConfig, SyntheticCamera};
use mi20::runtime::Ctx;
use mi20::vision::{Vision, VisionConfig};
use opencv::core::{Mat, Scalar};
use opencv::imgproc;

#[path = "../tests/common/hall.rs"]
#[allow(dead_code)] // the footage's frames and seeds are the tests'
mod hall;

fn scene() -> SimTruth {
    let mut robots = Vec::new();
    for (team, side) in [(Team::Home, -1.0), (Team::Away, 1.0)] {
        for id in 0..5u32 {
            let (x, y) = (side * (200.0 + 150.0 * f64::from(id)), 300.0 * f64::from(id) - 600.0);
            robots.push(TruthRobot {
                team: team as i32,
                robot_id: id,
                pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: 0.5 * f64::from(id) }),
                ..Default::default()
            });
        }
    }
    SimTruth { robots, ball: Some(TruthBall { position: Some(Point2 { x_mm: 30.0, y_mm: -40.0 }), velocity: None }), ..Default::default() }
}

/// The classes as HSV boxes, for the baseline.
fn baseline(img: &Mat, boxes: &[(Scalar, Scalar)]) -> i32 {
    let mut hsv = Mat::default();
    imgproc::cvt_color(img, &mut hsv, imgproc::COLOR_BGR2HSV, 0).expect("hsv");
    let mut total = 0;
    for (lo, hi) in boxes {
        let mut mask = Mat::default();
        opencv::core::in_range(&hsv, lo, hi, &mut mask).expect("inRange");
        let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
        total += imgproc::connected_components_with_stats(&mask, &mut labels, &mut stats, &mut centroids, 4, opencv::core::CV_32S)
            .expect("components");
    }
    total
}

fn bench(c: &mut Criterion) {
    let camera = SyntheticCamera::new(CameraConfig::default()).expect("camera");
    let img = camera.render(&scene(), 0).expect("render");
    let cfg = VisionConfig::default_for(640, 480);
    let boxes: Vec<(Scalar, Scalar)> = mi20::vision::colour::KNOWN
        .iter()
        .map(|(name, _)| {
            let r = cfg.colours.classes[*name][0];
            let f = |v: [u8; 2], i: usize| f64::from(v[i]);
            (Scalar::new(f(r.h, 0), f(r.s, 0), f(r.v, 0), 0.0), Scalar::new(f(r.h, 1), f(r.s, 1), f(r.v, 1), 0.0))
        })
        .collect();
    let vision = Vision::new(cfg).expect("vision");
    let seen = vision.process(&img, &Ctx::default()).expect("process");
    assert_eq!(seen.snapshot.robots.iter().filter(|r| r.seen).count(), 5, "the bench frame must be a real one");
    let mut group = c.benchmark_group("vision 640x480, 10 robots and a ball");
    group.bench_function("mi20 (LUT, field mask, runs, identification of the shipped tops)", |b| b.iter(|| black_box(vision.process(black_box(&img), &Ctx::default()).expect("process"))));
    group.bench_function("OpenCV baseline (HSV, inRange + connectedComponentsWithStats per class)", |b| {
        b.iter(|| black_box(baseline(black_box(&img), &boxes)))
    });
    // The VSS-style layout, given only as a file.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/footage/vss-layout.toml");
    let vss = mi20::vision::calibration::VisionCalibration::parse("vss layout", &std::fs::read_to_string(&path).expect("vss layout")).expect("vss layout");
    let vss_camera = SyntheticCamera::with_tops(CameraConfig::default(), vss.tops.clone().expect("tops")).expect("camera");
    let vss_img = vss_camera.render(&scene(), 0).expect("render");
    let vss_vision = Vision::new(vss.config_for(640, 480).expect("config")).expect("vision");
    let vss_seen = vss_vision.process(&vss_img, &Ctx::default()).expect("process");
    assert_eq!(vss_seen.snapshot.robots.iter().filter(|r| r.seen).count(), 5, "the VSS bench frame must be a real one");
    group.bench_function("mi20, VSS-style layout from a file (circles, cyan and red)", |b| {
        b.iter(|| black_box(vss_vision.process(black_box(&vss_img), &Ctx::default()).expect("process")))
    });
    // A real hall's tops, as the tuning set paints them under all its
    // lamps and daylight, with colours sampled from the frame where the
    // patches are, as a user clicks them.
    let (hall_vision, hall_img) = hall_frame();
    let hall_seen = hall_vision.process(&hall_img, &Ctx::default()).expect("process");
    assert_eq!(hall_seen.snapshot.robots.iter().filter(|r| r.seen).count(), 5, "the hall bench frame must be a real one");
    assert_eq!(hall_seen.snapshot.opponents.len(), 5, "the hall bench frame must be a real one");
    group.bench_function("mi20, a real hall's tops (border, team half, two id triangles) under lamps and daylight", |b| {
        b.iter(|| black_box(hall_vision.process(black_box(&hall_img), &Ctx::default()).expect("process")))
    });
    group.bench_function("synthetic camera render", |b| b.iter(|| black_box(camera.render(&scene(), 1).expect("render"))));
    group.finish();
}

/// Vision set up for the tuning hall (`tests/common/hall.rs`) and a frame of
/// it with ten robots and the ball.
fn hall_frame() -> (Vision, Mat) {
    use mi20::camera::tops::Tops;
    use opencv::prelude::*;
    let tops = Tops::parse("the hall's tops", &hall::tops_text(hall::Set::Tuning)).expect("tops");
    let (_, light) = hall::lights(hall::Set::Tuning)[2];
    let camera = SyntheticCamera::with_paints(light, tops.clone(), &hall::PAINTS).expect("camera");
    let mut truth = scene();
    for r in &mut truth.robots {
        r.robot_id %= 5;
    }
    let img = camera.render(&truth, 0).expect("render");
    let mut hsv = Mat::default();
    imgproc::cvt_color(&img, &mut hsv, imgproc::COLOR_BGR2HSV, 0).expect("hsv");
    let m = camera.field().mapping().expect("mapping");
    let mut samples: std::collections::BTreeMap<String, Vec<Vec<[u8; 3]>>> = Default::default();
    for (class, (x, y), height) in hall::colour_points(&truth, &tops) {
        let (gx, gy) = m.ground(x, y, height);
        let (u, v) = m.to_pixel(gx, gy);
        for (du, dv) in [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)] {
            let p = hsv.at_2d::<opencv::core::Vec3b>(v.round() as i32 + dv, u.round() as i32 + du).expect("pixel");
            samples.entry(class.clone()).or_insert_with(|| vec![Vec::new()])[0].push([p[0], p[1], p[2]]);
        }
    }
    let colours = mi20::vision::colour::ColourCalibration::from_samples(&samples).expect("colours");
    let cfg = VisionConfig { colours, field: camera.field(), tops, ..VisionConfig::default_for(640, 480) };
    (Vision::new(cfg).expect("vision"), img)
}

criterion_group!(benches, bench);
criterion_main!(benches);
