//! Motion speed. Issue targets: motion with hybrid avoidance for 5 robots
//! among 10 under 50 µs per frame; A* with 10 obstacles under 100 µs per
//! query. Baselines in the same run: motion without avoidance, and
//! single-obstacle avoidance for the same query.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use mi20::motion::avoid::{self, AvoidConfig, AvoidanceKind, Obstacle};
use mi20::motion::control::V2;
use mi20::motion::{Motion, MotionConfig};
use mi20::msg::v1::{Action, ActionSet, Controller, PlanType, Pose2, RobotState, Team, TrackStatus, Velocity2, WorldData};
use mi20::runtime::{Ctx, Current, Stage};
use rand::{Rng, SeedableRng};

fn robot(id: u32, team: Team, x: f64, y: f64) -> RobotState {
    let p = Some(Pose2 { x_mm: x, y_mm: y, theta_rad: 0.3 * id as f64 });
    RobotState {
        robot_id: id,
        team: team as i32,
        status: TrackStatus::Tracked as i32,
        observed: p,
        predicted: p,
        velocity: Some(Velocity2 { vx_mm_s: 200.0, vy_mm_s: -100.0 }),
        speed_mm_s: 300.0,
        ..RobotState::default()
    }
}

/// A crowded scene: our five robots in a cluster driving through five
/// opponents to targets on the far side.
fn scene() -> (WorldData, ActionSet) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let robots = (0..5).map(|i| robot(i, Team::Home, -600.0 + rng.random_range(-150.0..150.0), -400.0 + 200.0 * i as f64)).collect();
    let opponents = (0..5).map(|i| robot(i, Team::Away, rng.random_range(-150.0..150.0), -400.0 + 200.0 * i as f64 + 30.0)).collect();
    let world = WorldData { robots, opponents, ..Default::default() };
    let actions = (0..5)
        .map(|i| Action {
            robot_id: i,
            plan: PlanType::Move as i32,
            controller: if i == 0 { Controller::Cosine } else { Controller::Pursuit } as i32,
            target: Some(Pose2 { x_mm: 700.0, y_mm: 350.0 - 170.0 * i as f64, theta_rad: 0.0 }),
            avoid_obstacles: true,
            ..Action::default()
        })
        .collect();
    (world, ActionSet { actions, ..Default::default() })
}

fn bench(c: &mut Criterion) {
    let (world, actions) = scene();
    let mut group = c.benchmark_group("motion frame, 5 robots among 10");
    for kind in [AvoidanceKind::None, AvoidanceKind::Hybrid, AvoidanceKind::Astar] {
        let mut motion = Motion::new(MotionConfig { avoidance: kind, ..MotionConfig::default() });
        let mut frame = 0u64;
        group.bench_function(kind.name(), |b| {
            b.iter(|| {
                frame += 1;
                let input = (Current(actions.clone()), Current(world.clone()));
                black_box(motion.step(&Ctx::new(frame, frame * 30_000_000), input).expect("step"))
            })
        });
    }
    group.finish();

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let obstacles: Vec<Obstacle> = (0..10)
        .map(|_| Obstacle {
            position: V2::new(rng.random_range(-500.0..500.0), rng.random_range(-500.0..500.0)),
            velocity: V2::zeros(),
            team_mate: false,
        })
        .collect();
    let cfg = AvoidConfig::default();
    let (from, goal) = (V2::new(-900.0, -100.0), V2::new(900.0, 120.0));
    let mut group = c.benchmark_group("avoidance query, 10 obstacles");
    group.bench_function("astar", |b| {
        b.iter(|| black_box(avoid::plan(AvoidanceKind::Astar, &cfg, black_box(from), goal, &obstacles)))
    });
    group.bench_function("single-obstacle (baseline)", |b| {
        b.iter(|| black_box(avoid::plan(AvoidanceKind::SingleObstacle, &cfg, black_box(from), goal, &obstacles)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
