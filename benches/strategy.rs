//! Strategy speed. Issue target: the strategy stage for 5 Players,
//! observations included, under 20 µs per frame. Baseline in the same run:
//! the observations alone for 5 Players.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::msg::v1::{BallState, Point2, Pose2, RobotState, Team, TrackStatus, Velocity2, WorldData};
use mi20::runtime::{Ctx, Current, Stage};
use mi20::strategy::{file, observation, StrategyStage};

fn robot(id: u32, team: Team, x: f64, y: f64) -> RobotState {
    let p = Some(Pose2 { x_mm: x, y_mm: y, theta_rad: 0.4 });
    RobotState { robot_id: id, team: team as i32, status: TrackStatus::Tracked as i32, observed: p, predicted: p, ..Default::default() }
}

fn world() -> WorldData {
    WorldData {
        robots: (0..5).map(|i| robot(i, Team::Home, -900.0 + 300.0 * i as f64, 100.0 * i as f64 - 200.0)).collect(),
        opponents: (0..5).map(|i| robot(i, Team::Away, 900.0 - 300.0 * i as f64, 150.0 - 80.0 * i as f64)).collect(),
        ball: Some(BallState {
            status: TrackStatus::Tracked as i32,
            observed: Some(Point2 { x_mm: 250.0, y_mm: -120.0 }),
            predicted: Some(Point2 { x_mm: 260.0, y_mm: -118.0 }),
            velocity: Some(Velocity2 { vx_mm_s: 400.0, vy_mm_s: 60.0 }),
            frames_missing: 0,
        }),
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let w = world();
    let mut group = c.benchmark_group("strategy frame, 5 players");
    for name in ["one-three-rotational", "two-two-wings"] {
        let mut stage = StrategyStage::new(file::builtin(name).expect("builtin").strategy);
        let mut frame = 0u64;
        group.bench_function(name, |b| {
            b.iter(|| {
                frame += 1;
                black_box(stage.step(&Ctx::new(frame, frame * 30_000_000), Current(w.clone())).expect("step"))
            })
        });
    }
    let scene = observation::Scene::from_world(&w).expect("ball");
    group.bench_function("observations only (baseline)", |b| {
        b.iter(|| {
            for id in 0..5 {
                black_box(observation::observe(black_box(&scene), id, 0.5));
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
