//! The physics world: a MiroSot 5v5 field on rapier2d, with ten
//! differential-drive robots, the golf ball, a referee, and an opponent that
//! runs any strategy.
//!
//! - **Field**: walls all round with the 70 mm corner triangles, goals 400 mm
//!   wide and 150 mm deep with back walls, as one closed polyline.
//! - **Robots**: 75 mm square dynamic bodies. Wheel speed commands arrive
//!   through the radio packet decoder after the dead time ([`Receiver`]); the
//!   motors ramp towards them within an acceleration limit; the tyres push the
//!   body towards the wheels' motion with at most μ·m·g of force, so a robot
//!   slips when the lateral or driving force needed exceeds friction, and
//!   spins its wheels when pushed against a wall or another robot.
//! - **Ball**: 42.7 mm, 46 g, rolling friction (viscous plus a constant
//!   rolling resistance) and restitution against walls and robots.
//! - **Referee**: goals with a kick-off reset, a free ball when the ball has
//!   lain still for 5 s, two halves; every event goes to `/game/events`.
//! - **Opponent**: an [`Opponent`] that the pipeline assembles (our own
//!   stages running the away strategy) sees the truth turned half a turn
//!   (so it too attacks +x in its own frame), and sends radio packets that
//!   its robots decode after the same dead time. The world plays it; it
//!   does not build it.
//!
//! A fixed time step, a seed and a single thread: the same seed gives the
//! same match, bit for bit, on one machine. Physics runs in metres and
//! seconds (rapier's tolerances assume metres); messages are in millimetres.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::*;

use super::camera::{CameraConfig, SyntheticCamera};
use super::receiver::Receiver;
use crate::field::*;
use crate::msg::v1::{
    GameEvent, GameEventKind, Point2, Pose2, Score, SimTruth, StallCause, Team, TruthBall, TruthRobot, Velocity2,
};
use crate::rules::KickOff;
use crate::runtime::{Ctx, Stage, StageError};

mod drive;
mod fork;
mod referee;

pub use super::opponent::{mirror, Opponent, OpponentFactory};
pub use drive::{Body, Drive};
pub use crate::rules::FREE_BALL_SPOTS;

const M: f64 = 1e-3;
const G: f64 = 9.81;

/// A robot whose wheels' mean speed is below this is never stalled, mm/s
/// (the stuck detector's smallest command).
pub const STALL_MIN_WHEEL_MM_S: f64 = 100.0;
/// A robot is stalled when its body follows less than this share of its
/// wheels' speed: the thesis's stuck ratio, applied to the true speeds.
pub const STALL_RATIO: f64 = 0.7;

/// Tuning of the physics world. Defaults are a typical MiroSot robot.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    pub seed: u64,
    /// Delay between a radio packet and its effect on the wheels, ms, for
    /// both teams.
    pub dead_time_ms: f64,
    /// Physics time step, ms. Frames are split into whole steps. 10 ms (100
    /// Hz, three steps a 30 ms frame) since the headless match had to reach
    /// 250x real time: 5 ms cost a third of the match in the engine alone.
    pub step_ms: f64,
    pub robot_mass_kg: f64,
    /// Distance between the wheels, mm.
    pub wheel_base_mm: f64,
    /// Motor acceleration limit at the wheel surface, mm/s².
    pub wheel_accel_mm_s2: f64,
    /// Highest wheel speed the motors reach, mm/s.
    pub max_wheel_mm_s: f64,
    /// Tyre-floor friction coefficient: the robot slips beyond μ·g.
    pub tyre_friction: f64,
    /// Viscous rolling loss of the ball, 1/s.
    pub ball_damping_per_s: f64,
    /// Constant rolling resistance of the ball, mm/s².
    pub ball_rolling_mm_s2: f64,
    pub ball_wall_restitution: f64,
    pub robot_restitution: f64,
    /// Length of a half, s.
    pub half_s: f64,
    /// The ball counts as still when it moves less than this in `free_ball_s`.
    pub free_ball_still_mm: f64,
    pub free_ball_s: f64,
    /// The synthetic camera; `None` writes no images.
    pub camera: Option<CameraConfig>,
    pub jpeg_quality: i32,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            seed: 7,
            dead_time_ms: 99.0,
            step_ms: 10.0,
            robot_mass_kg: 0.5,
            wheel_base_mm: 66.0,
            wheel_accel_mm_s2: 12000.0,
            max_wheel_mm_s: 2000.0,
            tyre_friction: 1.5,
            ball_damping_per_s: 0.4,
            ball_rolling_mm_s2: 60.0,
            ball_wall_restitution: 0.6,
            robot_restitution: 0.2,
            half_s: 300.0,
            free_ball_still_mm: 20.0,
            free_ball_s: 5.0,
            camera: None,
            jpeg_quality: 80,
        }
    }
}

struct Robot {
    team: Team,
    id: u32,
    body: RigidBodyHandle,
    collider: ColliderHandle,
    /// Wheel surface speeds the motors run at, mm/s.
    left: f64,
    right: f64,
}

struct Engine {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
}

impl Engine {
    fn step(&mut self) {
        self.pipeline.step(
            Vector::ZERO,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

/// The two teams as the world needs them: each one's kick-off formation,
/// which the referee places it in, and the opponent, which the world plays.
#[derive(Clone)]
pub struct Teams {
    pub home_kick_off: KickOff,
    pub away_kick_off: KickOff,
    pub away: OpponentFactory,
}

/// The physics world: last frame's radio packet in; the rendered image,
/// camera frame, ground truth and game events out.
pub struct PhysicsWorld {
    config: PhysicsConfig,
    teams: Teams,
    camera: Option<SyntheticCamera>,
    rng: ChaCha8Rng,
    engine: Engine,
    robots: Vec<Robot>,
    ball: RigidBodyHandle,
    walls: ColliderHandle,
    ball_collider: ColliderHandle,
    home_rx: Receiver,
    away_rx: Receiver,
    away: Box<dyn Opponent>,
    score: Score,
    half: u32,
    started: bool,
    ended: bool,
    last_time_ns: Option<u64>,
    /// Where and since when the ball has lain still.
    still_since: (f64, f64, u64),
}

impl PhysicsWorld {
    /// The synthetic camera paints `tops` (the run's vision description).
    pub fn paint_tops(&mut self, tops: crate::camera::tops::Tops) -> Result<(), crate::camera::CameraError> {
        match &mut self.camera {
            Some(c) => c.set_tops(tops),
            None => Ok(()),
        }
    }

    pub fn new(config: PhysicsConfig, teams: Teams) -> Result<PhysicsWorld, String> {
        let camera = match config.camera {
            Some(mut c) => {
                // The camera's noise follows the match seed.
                c.seed ^= config.seed;
                Some(SyntheticCamera::new(c).map_err(|e| e.to_string())?)
            }
            None => None,
        };
        PhysicsWorld::with_camera(config, teams, camera)
    }

    fn with_camera(config: PhysicsConfig, teams: Teams, camera: Option<SyntheticCamera>) -> Result<PhysicsWorld, String> {
        if !(config.step_ms > 0.0 && config.step_ms <= 10.0) {
            return Err(format!("step_ms must be in (0, 10], got {}", config.step_ms));
        }
        if !(config.dead_time_ms.is_finite() && config.dead_time_ms >= 0.0) {
            return Err(format!("dead_time_ms must be zero or more, got {}", config.dead_time_ms));
        }
        let params = IntegrationParameters { dt: (config.step_ms * 1e-3) as f32, ..IntegrationParameters::default() };
        let mut engine = Engine {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            pipeline: PhysicsPipeline::new(),
            params,
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
        };
        let walls = engine.bodies.insert(RigidBodyBuilder::fixed());
        let mut outline: Vec<Vector> = crate::field::FieldGeometry::MIROSOT.wall_outline().iter().map(|&(x, y)| Vector::new((x * M) as f32, (y * M) as f32)).collect();
        outline.push(outline[0]);
        let walls = engine.colliders.insert_with_parent(
            ColliderBuilder::polyline(outline, None)
                .friction(0.2)
                .restitution(config.ball_wall_restitution as f32)
                .restitution_combine_rule(CoefficientCombineRule::Max),
            walls,
            &mut engine.bodies,
        );
        let half = (ROBOT_SIZE_MM / 2.0 * M) as f32;
        let mut robots = Vec::new();
        for team in [Team::Home, Team::Away] {
            for id in 0..TEAM_SIZE as u32 {
                let body = engine.bodies.insert(RigidBodyBuilder::dynamic().can_sleep(false).ccd_enabled(true));
                let collider = engine.colliders.insert_with_parent(
                    ColliderBuilder::cuboid(half, half)
                        .mass(config.robot_mass_kg as f32)
                        .friction(0.3)
                        .restitution(config.robot_restitution as f32),
                    body,
                    &mut engine.bodies,
                );
                robots.push(Robot { team, id, body, collider, left: 0.0, right: 0.0 });
            }
        }
        let ball = engine.bodies.insert(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .ccd_enabled(true)
                .lock_rotations()
                .linear_damping(config.ball_damping_per_s as f32),
        );
        let ball_collider = engine.colliders.insert_with_parent(
            ColliderBuilder::ball((BALL_RADIUS_MM * M) as f32)
                .mass(BALL_MASS_KG as f32)
                .friction(0.1)
                .restitution(config.ball_wall_restitution as f32),
            ball,
            &mut engine.bodies,
        );
        let away = (teams.away)().map_err(|e| format!("the opponent: {e}"))?;
        let mut world = PhysicsWorld {
            teams,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            home_rx: Receiver::new(config.dead_time_ms),
            away_rx: Receiver::new(config.dead_time_ms),
            config,
            camera,
            engine,
            robots,
            ball,
            walls,
            ball_collider,
            away,
            score: Score::default(),
            half: 1,
            started: false,
            ended: false,
            last_time_ns: None,
            still_since: (0.0, 0.0, 0),
        };
        world.kick_off_positions(Team::Home);
        Ok(world)
    }

    fn place(&mut self, handle: RigidBodyHandle, x_mm: f64, y_mm: f64, theta: f64) {
        if let Some(b) = self.engine.bodies.get_mut(handle) {
            b.set_position(Pose::new(Vector::new((x_mm * M) as f32, (y_mm * M) as f32), theta as f32), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(0.0, true);
        }
    }

    fn pose_of(&self, handle: RigidBodyHandle) -> (f64, f64, f64) {
        let b = &self.engine.bodies[handle];
        let t = b.translation();
        (f64::from(t.x) / M, f64::from(t.y) / M, f64::from(b.rotation().angle()))
    }

    fn ball_position(&self) -> (f64, f64) {
        let (x, y, _) = self.pose_of(self.ball);
        (x, y)
    }

    fn truth(&self, ctx: &Ctx) -> SimTruth {
        let robots = self
            .robots
            .iter()
            .map(|r| {
                let body = &self.engine.bodies[r.body];
                let (x, y, theta) = self.pose_of(r.body);
                let v = body.linvel();
                let stall_cause = self.stall_cause(r, theta, (f64::from(v.x) / M, f64::from(v.y) / M));
                TruthRobot {
                    team: r.team as i32,
                    robot_id: r.id,
                    pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: theta }),
                    velocity: Some(Velocity2 { vx_mm_s: f64::from(v.x) / M, vy_mm_s: f64::from(v.y) / M }),
                    angular_velocity_rad_s: f64::from(body.angvel()),
                    left_mm_s: r.left,
                    right_mm_s: r.right,
                    stalled: stall_cause != StallCause::None,
                    stall_cause: stall_cause as i32,
                }
            })
            .collect();
        let (bx, by) = self.ball_position();
        let bv = self.engine.bodies[self.ball].linvel();
        SimTruth {
            header: ctx.header(),
            robots,
            ball: Some(TruthBall {
                position: Some(Point2 { x_mm: bx, y_mm: by }),
                velocity: Some(Velocity2 { vx_mm_s: f64::from(bv.x) / M, vy_mm_s: f64::from(bv.y) / M }),
            }),
            dead_time_s: self.config.dead_time_ms * 1e-3,
        }
    }

    /// Whether a robot's wheels turn without its body following, and what
    /// holds it (see `TruthRobot.stalled`): the wheels' mean speed is at
    /// least [`STALL_MIN_WHEEL_MM_S`] and the body moves along its heading,
    /// the wheels' way, at less than [`STALL_RATIO`] of it.
    fn stall_cause(&self, r: &Robot, theta: f64, (vx, vy): (f64, f64)) -> StallCause {
        let wheels = (r.left + r.right) / 2.0;
        let along = (vx * theta.cos() + vy * theta.sin()) * wheels.signum();
        if wheels.abs() < STALL_MIN_WHEEL_MM_S || along >= STALL_RATIO * wheels.abs() {
            return StallCause::None;
        }
        let (mut wall, mut robot, mut ball) = (false, false, false);
        for pair in self.engine.narrow_phase.contact_pairs_with(r.collider).filter(|p| p.has_any_active_contact()) {
            let other = if pair.collider1 == r.collider { pair.collider2 } else { pair.collider1 };
            if other == self.walls {
                wall = true;
            } else if other == self.ball_collider {
                ball = true;
            } else {
                robot = true;
            }
        }
        match (wall, robot, ball) {
            (true, _, _) => StallCause::Wall,
            (_, true, _) => StallCause::Robot,
            (_, _, true) => StallCause::Ball,
            _ => StallCause::Slip,
        }
    }

    /// The score so far.
    pub fn score(&self) -> Score {
        self.score
    }
}

super::ahead::world_stage!(
    PhysicsWorld,
    home_rx,
    fn reseed(&mut self, seed: u64) {
        self.reseed_noise(seed);
    },
    fn swap_opponent(&mut self, opponent: &crate::sim::opponent::OpponentFactory, warm_up: &[crate::sim::fork::WarmFrame]) -> Result<(), crate::runtime::StageError> {
        self.hand_over(opponent, warm_up)
    }
);

impl PhysicsWorld {
    fn frame_parts(&mut self, ctx: &Ctx) -> Result<<Self as Stage>::Output, StageError> {
        let prev_ns = match self.last_time_ns {
            Some(last) if ctx.log_time_ns > last => last,
            Some(_) => return Err(StageError::failed(format!("log time {} ns does not advance", ctx.log_time_ns))),
            None => ctx.log_time_ns,
        };
        self.last_time_ns = Some(ctx.log_time_ns);
        let mut raised = Vec::new();
        if !self.started {
            self.started = true;
            self.still_since.2 = ctx.log_time_ns;
            raised.push((GameEventKind::MatchStart, Team::Unspecified, "match start".to_owned()));
            raised.push((GameEventKind::HalfStart, Team::Unspecified, "first half".to_owned()));
            raised.push((GameEventKind::KickOff, Team::Home, "first kick-off".to_owned()));
        } else {
            self.advance(prev_ns, ctx.log_time_ns);
            raised = self.referee(ctx.log_time_ns);
        }
        let truth = self.truth(ctx);
        // The opponent sees this frame and answers; its packet is on the air
        // from now, like ours.
        let away_packet = self.away.step(ctx, &mirror(&truth))?;
        self.away_rx.receive(ctx.log_time_ns, &away_packet);
        let (bx, by) = self.ball_position();
        let events = raised
            .into_iter()
            .map(|(kind, team, detail)| GameEvent {
                header: ctx.header(),
                kind: kind as i32,
                team: team as i32,
                ball: Some(Point2 { x_mm: bx, y_mm: by }),
                score: Some(self.score),
                half: self.half,
                detail,
            })
            .collect();
        let (image, frame) = SyntheticCamera::frame_messages(self.camera.as_mut(), &truth, ctx, self.config.jpeg_quality, "physics")
            .map_err(|e| StageError::failed(e.to_string()))?;
        Ok((image, frame, truth, events))
    }

    fn reset_world(&mut self) {
        let camera = self.camera.take().map(|mut c| {
            c.clear();
            c
        });
        if let Ok(world) = PhysicsWorld::with_camera(self.config.clone(), self.teams.clone(), camera) {
            *self = world;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{RadioPacket, Velocities, WheelCommand};
    use crate::radio::RadioEncoder;
    use crate::runtime::{Current, Latest};

    /// An opponent whose robots stand still.
    struct Standing(crate::radio::RadioEncoder);
    impl Opponent for Standing {
        fn step(&mut self, ctx: &Ctx, _: &SimTruth) -> Result<RadioPacket, StageError> {
            self.0.step(ctx, Current(Velocities { header: ctx.header(), commands: Vec::new() }))
        }
    }

    /// Our default strategy's formations, against robots that stand still.
    fn default_teams() -> Teams {
        let kick_off = |name: &str| crate::strategy::file::builtin(name).expect("strategy").strategy.kick_off;
        let away: OpponentFactory = std::sync::Arc::new(|| Ok(Box::new(Standing(crate::radio::RadioEncoder::default())) as Box<dyn Opponent>));
        Teams { home_kick_off: kick_off("one-three-rotational"), away_kick_off: kick_off("ball-chaser"), away }
    }

    fn world() -> PhysicsWorld {
        PhysicsWorld::new(PhysicsConfig::default(), default_teams()).expect("world")
    }

    fn drive(world: &mut PhysicsWorld, frames: u64, commands: &[(u32, f64, f64)]) -> SimTruth {
        let mut last = None;
        let mut encoder = RadioEncoder::default();
        for frame in 0..frames {
            let ctx = Ctx::new(frame, frame * FRAME_PERIOD_NS);
            let (_, _, truth, _) = world.step(&ctx, Latest(last.take())).expect("step");
            let velocities = Velocities {
                header: ctx.header(),
                commands: commands
                    .iter()
                    .map(|&(id, l, r)| WheelCommand { robot_id: id, left_mm_s: l, right_mm_s: r, ..Default::default() })
                    .collect(),
            };
            last = Some(encoder.step(&ctx, Current(velocities)).expect("radio"));
            if frame + 1 == frames {
                return truth;
            }
        }
        unreachable!("frames must be positive")
    }

    fn home(truth: &SimTruth, id: u32) -> TruthRobot {
        truth.robots.iter().find(|r| r.team == Team::Home as i32 && r.robot_id == id).cloned().expect("robot")
    }

    #[test]
    fn a_robot_drives_straight_at_its_wheel_speed_after_the_ramp() {
        let mut w = world();
        let truth = drive(&mut w, 40, &[(0, 400.0, 400.0)]);
        let r = home(&truth, 0);
        let v = r.velocity.expect("velocity");
        assert!((v.vx_mm_s - 400.0).abs() < 10.0, "vx {}", v.vx_mm_s);
        assert!(v.vy_mm_s.abs() < 10.0, "vy {}", v.vy_mm_s);
        assert!(r.pose.expect("pose").theta_rad.abs() < 0.02);
    }

    /// Physics and motors only: no referee, no opponent.
    fn push(world: &mut PhysicsWorld, frames: u64, id: u32, left: f64, right: f64) {
        let v = Velocities { header: None, commands: vec![WheelCommand { robot_id: id, left_mm_s: left, right_mm_s: right, ..Default::default() }] };
        let packet = RadioEncoder::default().step(&Ctx::default(), Current(v)).expect("radio");
        world.home_rx = Receiver::new(0.0);
        world.home_rx.receive(0, &packet);
        let start = world.last_time_ns.unwrap_or(0);
        for f in 1..=frames {
            world.advance(start + (f - 1) * FRAME_PERIOD_NS, start + f * FRAME_PERIOD_NS);
        }
        world.last_time_ns = Some(start + frames * FRAME_PERIOD_NS);
    }

    #[test]
    fn a_robot_against_the_wall_stops_while_its_wheels_spin() {
        let mut w = world();
        // The keeper faces +x; drive it backwards into its goal's back wall.
        push(&mut w, 60, 0, -500.0, -500.0);
        let r = home(&w.truth(&Ctx::default()), 0);
        let p = r.pose.expect("pose");
        let back = -MIROSOT.half_length_mm() - MIROSOT.goal_depth_mm + ROBOT_SIZE_MM / 2.0;
        assert!((p.x_mm - back).abs() < 5.0, "the robot should rest on the back wall: {p:?}");
        let v = r.velocity.expect("velocity");
        assert!(v.vx_mm_s.hypot(v.vy_mm_s) < 5.0, "still moving at {v:?}");
        assert!((r.left_mm_s + 500.0).abs() < 1.0, "the motors run at the command");
    }

    #[test]
    fn turning_hard_at_speed_slips_sideways() {
        // 1150 mm/s on a 150 mm radius: 8.7 m/s² sideways, within the grip
        // of μ = 1.5 and far beyond μ = 0.2.
        let max_lateral = |friction: f64| {
            let mut w = PhysicsWorld::new(PhysicsConfig { tyre_friction: friction, ..PhysicsConfig::default() }, default_teams()).expect("world");
            let mut most: f64 = 0.0;
            // Past the motors' ramp, when only the turn asks for grip.
            push(&mut w, 10, 3, 900.0, 1400.0);
            for _ in 0..10 {
                push(&mut w, 1, 3, 900.0, 1400.0);
                let r = home(&w.truth(&Ctx::default()), 3);
                let (p, v) = (r.pose.expect("pose"), r.velocity.expect("velocity"));
                most = most.max((-v.vx_mm_s * p.theta_rad.sin() + v.vy_mm_s * p.theta_rad.cos()).abs());
            }
            most
        };
        let (firm, slippery) = (max_lateral(1.5), max_lateral(0.2));
        // Even with grip the velocity is off the heading by half a step's
        // turn (the tyres push along the heading at mid-step),
        // v·ω·dt/2 = 1150 · 7.6 · 0.010 / 2 ≈ 44 mm/s.
        assert!(firm < 60.0, "a firm robot slid at {firm} mm/s");
        assert!(slippery > 150.0, "a slippery robot slid at only {slippery} mm/s");
    }

    #[test]
    fn the_ball_bounces_off_the_walls_and_stays_on_the_field() {
        let mut w = world();
        if let Some(b) = w.engine.bodies.get_mut(w.ball) {
            b.set_linvel(Vector::new(0.3, 3.0), true);
        }
        let mut max_y: f64 = 0.0;
        let mut reversed = false;
        for frame in 1..100 {
            w.advance((frame - 1) * FRAME_PERIOD_NS, frame * FRAME_PERIOD_NS);
            let (_, y) = w.ball_position();
            max_y = max_y.max(y);
            reversed |= w.engine.bodies[w.ball].linvel().y < 0.0;
        }
        assert!(reversed, "the ball never came back off the wall");
        assert!(max_y < MIROSOT.half_width_mm(), "ball at y {max_y}");
    }

    /// Seed 7's main job squeezed the ball through the wall by the corner
    /// triangle at (-1100, 830): put there, moving on outwards, it is back
    /// inside the wall line after one frame and moving in, and stays on
    /// the field.
    #[test]
    fn a_ball_squeezed_through_a_wall_is_put_back_inside() {
        let mut w = world();
        w.place(w.ball, -1120.0, 780.0, 0.0);
        if let Some(b) = w.engine.bodies.get_mut(w.ball) {
            b.set_linvel(Vector::new(-0.6, -0.6), true);
        }
        w.advance(0, FRAME_PERIOD_NS);
        let (x, y) = w.ball_position();
        assert!(x > -MIROSOT.half_length_mm() && (y - 780.0).abs() < 40.0, "ball at {x}, {y}");
        assert!(w.engine.bodies[w.ball].linvel().x > 0.0, "the ball still moves out");
        for frame in 2..60 {
            w.advance((frame - 1) * FRAME_PERIOD_NS, frame * FRAME_PERIOD_NS);
            let (x, y) = w.ball_position();
            assert!(x.abs() < MIROSOT.half_length_mm() && y.abs() < MIROSOT.half_width_mm(), "frame {frame}: ball at {x}, {y}");
        }
        // The goal mouth is inside the outline: a ball in the goal stays
        // where it is, for the referee.
        let mut w = world();
        w.place(w.ball, -MIROSOT.half_length_mm() - 60.0, 0.0, 0.0);
        w.advance(0, FRAME_PERIOD_NS);
        assert!((w.ball_position().0 + MIROSOT.half_length_mm() + 60.0).abs() < 1.0);
    }

    #[test]
    fn a_ball_in_the_goal_scores_and_resets_to_kick_off() {
        let mut w = world();
        w.place(w.ball, MIROSOT.half_length_mm() + 60.0, 0.0, 0.0);
        let events = w.referee(FRAME_PERIOD_NS);
        assert_eq!(events[0].0, GameEventKind::Goal);
        assert_eq!(events[0].1, Team::Home);
        assert_eq!(w.score().home, 1);
        assert!(w.ball_position().0.abs() < 1.0);
        // The away team kicks off: its robots stand in its attacking
        // formation, ours in our defending one (each within the placement
        // jitter), all outside the centre circle but one of theirs.
        assert_eq!((events[1].0, events[1].1), (GameEventKind::KickOff, Team::Away));
        let truth = w.truth(&Ctx::new(1, FRAME_PERIOD_NS));
        let home = crate::strategy::file::builtin("one-three-rotational").expect("home").strategy.kick_off;
        let away = crate::strategy::file::builtin("ball-chaser").expect("away").strategy.kick_off;
        let mut inside = 0;
        for r in &truth.robots {
            let p = r.pose.expect("pose");
            let (x, y) = if r.team == Team::Home as i32 { home.defend[r.robot_id as usize] } else { away.attack[r.robot_id as usize] };
            let side = Team::try_from(r.team).unwrap_or(Team::Unspecified).attack_sign();
            assert!((p.x_mm - x * side).abs() < 1e-3 && (p.y_mm - y * side).abs() <= 20.0, "{r:?}");
            if p.x_mm.hypot(p.y_mm) < MIROSOT.centre_circle_radius_mm + ROBOT_SIZE_MM {
                inside += 1;
                assert_eq!(r.team, Team::Away as i32);
            }
        }
        assert_eq!(inside, 1);
    }

    #[test]
    fn a_ball_still_for_five_seconds_is_a_free_ball() {
        let mut w = world();
        w.place(w.ball, 900.0, 700.0, 0.0);
        w.still_since = (900.0, 700.0, 0);
        assert!(w.referee(4_900_000_000).is_empty());
        let events = w.referee(5_000_000_000);
        assert_eq!(events[0].0, GameEventKind::FreeBall);
        let (x, y) = w.ball_position();
        assert!((x - 550.0).abs() < 1.0 && (y - 400.0).abs() < 1.0, "ball at ({x}, {y})");
    }

    #[test]
    fn halves_end_and_the_match_ends() {
        let cfg = PhysicsConfig { half_s: 1.0, ..PhysicsConfig::default() };
        let mut w = PhysicsWorld::new(cfg, default_teams()).expect("world");
        let kinds = |events: Vec<(GameEventKind, Team, String)>| events.into_iter().map(|e| e.0).collect::<Vec<_>>();
        assert!(kinds(w.referee(1_000_000_000)).contains(&GameEventKind::HalfStart));
        assert!(kinds(w.referee(2_000_000_000)).contains(&GameEventKind::MatchEnd));
    }

    #[test]
    fn the_mirror_turns_the_field_half_a_turn() {
        let truth = drive(&mut world(), 1, &[]);
        let m = mirror(&truth);
        let (a, b) = (&truth.robots[0], &m.robots[0]);
        assert_eq!(b.team, Team::Away as i32);
        assert_eq!(b.pose.expect("pose").x_mm, -a.pose.expect("pose").x_mm);
        assert_eq!(mirror(&m).robots[0].pose.expect("pose").x_mm, a.pose.expect("pose").x_mm);
    }

    #[test]
    fn the_same_seed_gives_the_same_match_bit_for_bit() {
        let run = || {
            let mut w = world();
            let t = drive(&mut w, 200, &[(1, 600.0, 500.0), (4, 800.0, 800.0)]);
            prost::Message::encode_to_vec(&t)
        };
        assert_eq!(run(), run());
    }
}
