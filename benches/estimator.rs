//! Estimator speed. Issue target: under 10 µs per frame. Baseline in the
//! same run: plain finite differences without prediction.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::estimator::differences::Differences;
use mi20::estimator::kalman::Kalman;
use mi20::estimator::smith::Smith;
use mi20::estimator::EstimatorConfig;
use mi20::msg::v1::{BallDetection, Header, OpponentDetection, Point2, Pose2, RobotDetection, Snapshot, Velocities, WheelCommand};
use mi20::runtime::{Ctx, Current, Latest, Stage};

fn snapshot(frame: u64) -> Snapshot {
    let t = frame as f64 * 0.03;
    Snapshot {
        header: Some(Header { frame, log_time_ns: frame * 30_000_000 }),
        robots: (0..5)
            .map(|id| RobotDetection {
                robot_id: id,
                seen: true,
                pose: Some(Pose2 { x_mm: 300.0 * t.sin() + 100.0 * f64::from(id), y_mm: 200.0 * t.cos(), theta_rad: t }),
                confidence: 1.0,
                match_error_mm: 0.5,
            })
            .collect(),
        ball: Some(BallDetection { seen: true, position: Some(Point2 { x_mm: 500.0 * t.sin(), y_mm: 100.0 }) }),
        opponents: (0..5).map(|i| OpponentDetection { position: Some(Point2 { x_mm: -400.0 + 150.0 * f64::from(i) + t, y_mm: 300.0 }), area_px: 100.0 }).collect(),
        our_colour: 1,
        expected_opponents: 5,
    }
}

fn velocities(frame: u64) -> Velocities {
    Velocities {
        header: Some(Header { frame, log_time_ns: frame * 30_000_000 }),
        commands: (0..5).map(|id| WheelCommand { robot_id: id, speed_mm_s: 500.0, angular_velocity_rad_s: 1.0, left_mm_s: 467.0, right_mm_s: 533.0 }).collect(),
    }
}

fn bench(c: &mut Criterion) {
    let frames: Vec<(Snapshot, Velocities)> = (0..1000).map(|f| (snapshot(f), velocities(f))).collect();
    let mut group = c.benchmark_group("estimator frame, 5 robots, 5 opponents, ball");
    macro_rules! run {
        ($name:expr, $stage:expr, $with_history:expr) => {{
            let mut stage = $stage;
            let mut k = 0usize;
            group.bench_function($name, |b| {
                b.iter(|| {
                    k += 1;
                    let (s, v) = &frames[k % frames.len()];
                    let ctx = Ctx::new(k as u64, k as u64 * 30_000_000);
                    if k % frames.len() == 0 {
                        stage.reset();
                    }
                    black_box($with_history(&mut stage, &ctx, s.clone(), v.clone()))
                })
            });
        }};
    }
    run!("smith", Smith::new(EstimatorConfig::default()), |st: &mut Smith, ctx: &Ctx, s, v| st.step(ctx, (Current(s), Latest(Some(v)))).expect("step"));
    run!("kalman", Kalman::new(EstimatorConfig::default()), |st: &mut Kalman, ctx: &Ctx, s, v| st.step(ctx, (Current(s), Latest(Some(v)))).expect("step"));
    run!("differences (baseline)", Differences::new("differences", 1.0, &mi20::estimator::EstimatorConfig::default()).expect("alpha"), |st: &mut Differences, ctx: &Ctx, s, _v: Velocities| st.step(ctx, Current(s)).expect("step"));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
