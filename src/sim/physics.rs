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
//! - **Opponent**: the away team runs a strategy file through our own
//!   estimator, strategy and motion stages on a mirrored view of the truth
//!   (so it too attacks +x in its own frame), and sends radio packets that
//!   its robots decode after the same dead time.
//!
//! A fixed time step, a seed and a single thread: the same seed gives the
//! same match, bit for bit, on one machine. Physics runs in metres and
//! seconds (rapier's tolerances assume metres); messages are in millimetres.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::*;

use super::camera::{CameraConfig, SyntheticCamera};
use super::receiver::Receiver;
use crate::estimator::smith::Smith;
use crate::estimator::EstimatorConfig;
use crate::field::*;
use crate::motion::{Motion, MotionConfig};
use crate::msg::v1::{
    GameEvent, GameEventKind, Point2, Pose2, RadioPacket, Score, SimTruth, Team, TeamColour, TruthBall,
    TruthRobot, Velocities, Velocity2,
};
use crate::radio::RadioEncoder;
use crate::stage::{Ctx, Current, Latest, Stage, StageError};
use crate::strategy::file::{KickOff, BALL_JITTER_MM, KICK_OFF_JITTER_MM};
use crate::strategy::StrategyStage;
use crate::vision::truth::TruthVision;

const M: f64 = 1e-3;
const G: f64 = 9.81;

/// Tuning of the physics world. Defaults are a typical MiroSot robot.
#[derive(Clone, Debug, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    pub seed: u64,
    /// Our strategy (a built-in name or a TOML file); the referee reads its
    /// kick-off formation.
    pub home: String,
    /// The opponent's strategy (a built-in name or a TOML file).
    pub away: String,
    /// Delay between a radio packet and its effect on the wheels, ms, for
    /// both teams.
    pub dead_time_ms: f64,
    /// Physics time step, ms. Frames are split into whole steps.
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
            home: "one-three-rotational".to_owned(),
            away: "ball-chaser".to_owned(),
            dead_time_ms: 99.0,
            step_ms: 5.0,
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

/// The free-ball spots: one per quarter of the field.
pub const FREE_BALL_SPOTS: [(f64, f64); 4] = [(550.0, 400.0), (550.0, -400.0), (-550.0, 400.0), (-550.0, -400.0)];

struct Robot {
    team: Team,
    id: u32,
    body: RigidBodyHandle,
    /// Wheel surface speeds the motors run at, mm/s.
    left: f64,
    right: f64,
}

/// The opponent's pipeline: truth seen from the away side, then our own
/// estimator, strategy, motion and radio stages.
struct AwayTeam {
    kick_off: KickOff,
    vision: TruthVision,
    estimator: Smith,
    strategy: StrategyStage,
    motion: Motion,
    radio: RadioEncoder,
    last_velocities: Option<Velocities>,
}

impl AwayTeam {
    fn new(strategy: &str) -> Result<AwayTeam, String> {
        let loaded = crate::strategy::file::load(strategy).map_err(|e| format!("away strategy: {e}"))?;
        Ok(AwayTeam {
            kick_off: loaded.strategy.kick_off,
            vision: TruthVision { team: Team::Home, colour: TeamColour::Blue },
            estimator: Smith::new(EstimatorConfig::default()),
            strategy: StrategyStage::new(loaded.strategy),
            motion: Motion::new(MotionConfig::default()),
            radio: RadioEncoder::default(),
            last_velocities: None,
        })
    }

    /// This frame's radio packet for the away robots.
    fn step(&mut self, ctx: &Ctx, truth: &SimTruth) -> Result<RadioPacket, StageError> {
        let snapshot = self.vision.step(ctx, Current(mirror(truth)))?;
        let world = self.estimator.step(ctx, (Current(snapshot), Latest(self.last_velocities.take())))?;
        let (_, _, actions) = self.strategy.step(ctx, Current(world.clone()))?;
        let (velocities, _, _) = self.motion.step(ctx, (Current(actions), Current(world)))?;
        let packet = self.radio.step(ctx, Current(velocities.clone()))?;
        self.last_velocities = Some(velocities);
        Ok(packet)
    }
}

/// The truth as the away team sees it: teams swapped and the field turned
/// half a turn, so the away team attacks +x.
pub fn mirror(truth: &SimTruth) -> SimTruth {
    let swap = |t: i32| if t == Team::Home as i32 { Team::Away as i32 } else { Team::Home as i32 };
    let mut m = truth.clone();
    for r in &mut m.robots {
        r.team = swap(r.team);
        if let Some(p) = &mut r.pose {
            *p = Pose2 { x_mm: -p.x_mm, y_mm: -p.y_mm, theta_rad: wrap(p.theta_rad + std::f64::consts::PI) };
        }
        if let Some(v) = &mut r.velocity {
            *v = Velocity2 { vx_mm_s: -v.vx_mm_s, vy_mm_s: -v.vy_mm_s };
        }
    }
    if let Some(b) = &mut m.ball {
        b.position = b.position.map(|p| Point2 { x_mm: -p.x_mm, y_mm: -p.y_mm });
        b.velocity = b.velocity.map(|v| Velocity2 { vx_mm_s: -v.vx_mm_s, vy_mm_s: -v.vy_mm_s });
    }
    m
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

/// The field's walls as one closed outline, counter-clockwise, in mm: the
/// corner triangles cut the corners and each goal is a pocket with a back
/// wall.
pub fn wall_outline() -> Vec<(f64, f64)> {
    let (l, w, c) = (HALF_LENGTH_MM, HALF_WIDTH_MM, CORNER_TRIANGLE_MM);
    let (gw, gd) = (GOAL_WIDTH_MM / 2.0, GOAL_DEPTH_MM);
    vec![
        (-l + c, -w),
        (l - c, -w),
        (l, -w + c),
        (l, -gw),
        (l + gd, -gw),
        (l + gd, gw),
        (l, gw),
        (l, w - c),
        (l - c, w),
        (-l + c, w),
        (-l, w - c),
        (-l, gw),
        (-l - gd, gw),
        (-l - gd, -gw),
        (-l, -gw),
        (-l, -w + c),
    ]
}

/// The physics world: last frame's radio packet in; the rendered image,
/// camera frame, ground truth and game events out.
pub struct PhysicsWorld {
    config: PhysicsConfig,
    camera: Option<SyntheticCamera>,
    rng: ChaCha8Rng,
    engine: Engine,
    robots: Vec<Robot>,
    ball: RigidBodyHandle,
    home_rx: Receiver,
    away_rx: Receiver,
    away: AwayTeam,
    score: Score,
    half: u32,
    started: bool,
    ended: bool,
    last_time_ns: Option<u64>,
    /// Where and since when the ball has lain still.
    still_since: (f64, f64, u64),
    /// Each team's kick-off formation, home first.
    kick_off: [KickOff; 2],
}

impl PhysicsWorld {
    pub fn new(config: PhysicsConfig) -> Result<PhysicsWorld, String> {
        let camera = match config.camera {
            Some(mut c) => {
                // The camera's noise follows the match seed.
                c.seed ^= config.seed;
                Some(SyntheticCamera::new(c).map_err(|e| e.to_string())?)
            }
            None => None,
        };
        PhysicsWorld::with_camera(config, camera)
    }

    fn with_camera(config: PhysicsConfig, camera: Option<SyntheticCamera>) -> Result<PhysicsWorld, String> {
        if !(config.step_ms > 0.0 && config.step_ms <= 10.0) {
            return Err(format!("step_ms must be in (0, 10], got {}", config.step_ms));
        }
        if !(config.dead_time_ms.is_finite() && config.dead_time_ms >= 0.0) {
            return Err(format!("dead_time_ms must be zero or more, got {}", config.dead_time_ms));
        }
        let mut params = IntegrationParameters::default();
        params.dt = (config.step_ms * 1e-3) as f32;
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
        let mut outline: Vec<Vector> = wall_outline().iter().map(|&(x, y)| Vector::new((x * M) as f32, (y * M) as f32)).collect();
        outline.push(outline[0]);
        engine.colliders.insert_with_parent(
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
                engine.colliders.insert_with_parent(
                    ColliderBuilder::cuboid(half, half)
                        .mass(config.robot_mass_kg as f32)
                        .friction(0.3)
                        .restitution(config.robot_restitution as f32),
                    body,
                    &mut engine.bodies,
                );
                robots.push(Robot { team, id, body, left: 0.0, right: 0.0 });
            }
        }
        let ball = engine.bodies.insert(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .ccd_enabled(true)
                .lock_rotations()
                .linear_damping(config.ball_damping_per_s as f32),
        );
        engine.colliders.insert_with_parent(
            ColliderBuilder::ball((BALL_RADIUS_MM * M) as f32)
                .mass(BALL_MASS_KG as f32)
                .friction(0.1)
                .restitution(config.ball_wall_restitution as f32),
            ball,
            &mut engine.bodies,
        );
        let away = AwayTeam::new(&config.away)?;
        let home_kick_off = crate::strategy::file::load(&config.home).map_err(|e| format!("home strategy: {e}"))?.strategy.kick_off;
        let kick_off = [home_kick_off, away.kick_off];
        let mut world = PhysicsWorld {
            kick_off,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            home_rx: Receiver::new(config.dead_time_ms),
            away_rx: Receiver::new(config.dead_time_ms),
            config,
            camera,
            engine,
            robots,
            ball,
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

    /// Every robot to its team's kick-off formation: the attacking one for
    /// `kicker`, the defending one for the other team.
    fn kick_off_positions(&mut self, kicker: Team) {
        for i in 0..self.robots.len() {
            let (team, id) = (self.robots[i].team, self.robots[i].id as usize);
            let side = if team == Team::Home { 1.0 } else { -1.0 };
            let formation = &self.kick_off[usize::from(team != Team::Home)];
            let (x, y) = if team == kicker { formation.attack[id] } else { formation.defend[id] };
            let jitter: f64 = self.rng.random_range(-KICK_OFF_JITTER_MM..KICK_OFF_JITTER_MM);
            let theta = if side > 0.0 { 0.0 } else { std::f64::consts::PI };
            self.place(self.robots[i].body, x * side, (y + jitter) * side, theta);
        }
        let y = self.rng.random_range(-BALL_JITTER_MM..BALL_JITTER_MM);
        self.place(self.ball, 0.0, y, 0.0);
        self.still_since = (0.0, y, self.last_time_ns.unwrap_or(0));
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

    /// One physics step of `dt` seconds: motors, tyres, ball rolling.
    fn step_physics(&mut self, dt: f64) {
        let accel = self.config.wheel_accel_mm_s2 * dt;
        let limit = self.config.max_wheel_mm_s;
        let base = self.config.wheel_base_mm;
        for r in &mut self.robots {
            let rx = if r.team == Team::Home { &self.home_rx } else { &self.away_rx };
            let (l_cmd, r_cmd) = rx.command(r.id as usize);
            r.left += (l_cmd.clamp(-limit, limit) - r.left).clamp(-accel, accel);
            r.right += (r_cmd.clamp(-limit, limit) - r.right).clamp(-accel, accel);
            let Some(body) = self.engine.bodies.get_mut(r.body) else { continue };
            let mass = f64::from(body.mass());
            let inertia = mass * (ROBOT_SIZE_MM * M).powi(2) / 6.0;
            let theta = f64::from(body.rotation().angle());
            let (s, c) = theta.sin_cos();
            let v = body.linvel();
            let (vx, vy) = (f64::from(v.x), f64::from(v.y));
            let forward = vx * c + vy * s;
            let lateral = -vx * s + vy * c;
            // The impulse that would make the body move as its wheels do.
            let v_wheels = (r.left + r.right) / 2.0 * M;
            let omega_wheels = (r.right - r.left) / base;
            let (jf, jl) = (mass * (v_wheels - forward), mass * -lateral);
            let j_max = self.config.tyre_friction * mass * G * dt;
            let j = jf.hypot(jl);
            let scale = if j > j_max { j_max / j } else { 1.0 };
            let (jf, jl) = (jf * scale, jl * scale);
            body.apply_impulse(Vector::new((jf * c - jl * s) as f32, (jf * s + jl * c) as f32), true);
            let ja_max = j_max * base * M / 2.0;
            let ja = (inertia * (omega_wheels - f64::from(body.angvel()))).clamp(-ja_max, ja_max);
            body.apply_torque_impulse(ja as f32, true);
        }
        if let Some(ball) = self.engine.bodies.get_mut(self.ball) {
            let v = ball.linvel();
            let speed = f64::from(v.length());
            if speed > 0.0 {
                let slow = (self.config.ball_rolling_mm_s2 * M * dt).min(speed);
                ball.set_linvel(v * ((speed - slow) / speed) as f32, true);
            }
        }
        self.engine.step();
    }

    /// Run the world from `prev_ns` to `now_ns` in whole physics steps,
    /// putting radio packets into effect at the step they fall due in.
    fn advance(&mut self, prev_ns: u64, now_ns: u64) {
        let step_ns = (self.config.step_ms * 1e6).round() as u64;
        let mut t = prev_ns;
        while t < now_ns {
            let dt_ns = step_ns.min(now_ns - t);
            self.home_rx.apply_due(t);
            self.away_rx.apply_due(t);
            self.engine.params.dt = (dt_ns as f64 * 1e-9) as f32;
            self.step_physics(dt_ns as f64 * 1e-9);
            t += dt_ns;
        }
    }

    /// The referee, after the world moved: goals, free balls, halves.
    fn referee(&mut self, now_ns: u64) -> Vec<(GameEventKind, Team, String)> {
        let mut events = Vec::new();
        let (bx, by) = self.ball_position();
        if bx.abs() > HALF_LENGTH_MM + BALL_RADIUS_MM && by.abs() < GOAL_WIDTH_MM / 2.0 {
            let scorer = if bx > 0.0 { Team::Home } else { Team::Away };
            match scorer {
                Team::Home => self.score.home += 1,
                _ => self.score.away += 1,
            }
            events.push((GameEventKind::Goal, scorer, format!("goal at y = {by:.0} mm")));
            let receiver = if scorer == Team::Home { Team::Away } else { Team::Home };
            self.kick_off_positions(receiver);
            events.push((GameEventKind::KickOff, receiver, "kick-off after goal".to_owned()));
            return events;
        }
        let (sx, sy, since) = self.still_since;
        if (bx - sx).hypot(by - sy) > self.config.free_ball_still_mm {
            self.still_since = (bx, by, now_ns);
        } else if now_ns.saturating_sub(since) as f64 * 1e-9 >= self.config.free_ball_s {
            let spot = FREE_BALL_SPOTS
                .iter()
                .copied()
                .min_by(|a, b| (a.0 - bx).hypot(a.1 - by).total_cmp(&(b.0 - bx).hypot(b.1 - by)))
                .unwrap_or((0.0, 0.0));
            self.free_ball(spot);
            self.still_since = (spot.0, spot.1, now_ns);
            events.push((GameEventKind::FreeBall, Team::Unspecified, format!("ball still at ({bx:.0}, {by:.0}) mm for {:.0} s", self.config.free_ball_s)));
        }
        let half_ns = (self.config.half_s * 1e9) as u64;
        if self.half == 1 && now_ns >= half_ns {
            self.half = 2;
            events.push((GameEventKind::HalfEnd, Team::Unspecified, "end of the first half".to_owned()));
            self.kick_off_positions(Team::Away);
            events.push((GameEventKind::HalfStart, Team::Unspecified, "second half".to_owned()));
            events.push((GameEventKind::KickOff, Team::Away, "second-half kick-off".to_owned()));
        } else if self.half == 2 && !self.ended && now_ns >= 2 * half_ns {
            self.ended = true;
            events.push((GameEventKind::HalfEnd, Team::Unspecified, "end of the second half".to_owned()));
            events.push((GameEventKind::MatchEnd, Team::Unspecified, format!("final score {}:{}", self.score.home, self.score.away)));
        }
        events
    }

    /// Put the ball on a free-ball spot and move robots off it.
    fn free_ball(&mut self, spot: (f64, f64)) {
        self.place(self.ball, spot.0, spot.1, 0.0);
        let clear = 150.0;
        for i in 0..self.robots.len() {
            let (x, y, theta) = self.pose_of(self.robots[i].body);
            let (dx, dy) = (x - spot.0, y - spot.1);
            let d = dx.hypot(dy);
            if d < clear {
                let (ux, uy) = if d > 1e-6 { (dx / d, dy / d) } else { (-1.0, 0.0) };
                self.place(self.robots[i].body, spot.0 + ux * clear, spot.1 + uy * clear, theta);
            }
        }
    }

    fn truth(&self, ctx: &Ctx) -> SimTruth {
        let robots = self
            .robots
            .iter()
            .map(|r| {
                let body = &self.engine.bodies[r.body];
                let (x, y, theta) = self.pose_of(r.body);
                let v = body.linvel();
                TruthRobot {
                    team: r.team as i32,
                    robot_id: r.id,
                    pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: theta }),
                    velocity: Some(Velocity2 { vx_mm_s: f64::from(v.x) / M, vy_mm_s: f64::from(v.y) / M }),
                    angular_velocity_rad_s: f64::from(body.angvel()),
                    left_mm_s: r.left,
                    right_mm_s: r.right,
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

    /// The score so far.
    pub fn score(&self) -> Score {
        self.score
    }
}

fn wrap(a: f64) -> f64 {
    let a = a.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI { a - std::f64::consts::TAU } else { a }
}

super::ahead::world_stage!(PhysicsWorld, home_rx);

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
        let away_packet = self.away.step(ctx, &truth)?;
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
        let failed = |e: crate::vision::VisionError| StageError::failed(e.to_string());
        let shot = match self.camera.as_mut() {
            Some(camera) => Some(camera.capture(&truth, ctx.frame).map_err(failed)?),
            None => None,
        };
        let (image, frame) =
            SyntheticCamera::frame_messages(self.camera.as_ref().zip(shot), ctx, self.config.jpeg_quality, "physics").map_err(failed)?;
        Ok((image, frame, truth, events))
    }

    fn reset_world(&mut self) {
        let camera = self.camera.take().map(|mut c| {
            c.clear();
            c
        });
        if let Ok(world) = PhysicsWorld::with_camera(self.config.clone(), camera) {
            *self = world;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::WheelCommand;

    fn world() -> PhysicsWorld {
        PhysicsWorld::new(PhysicsConfig::default()).expect("world")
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
        let back = -HALF_LENGTH_MM - GOAL_DEPTH_MM + ROBOT_SIZE_MM / 2.0;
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
            let mut w = PhysicsWorld::new(PhysicsConfig { tyre_friction: friction, ..PhysicsConfig::default() }).expect("world");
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
        // Even with grip the velocity trails the heading by one step's turn,
        // v·ω·dt = 1150 · 7.6 · 0.005 ≈ 44 mm/s.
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
        assert!(max_y < HALF_WIDTH_MM, "ball at y {max_y}");
    }

    #[test]
    fn a_ball_in_the_goal_scores_and_resets_to_kick_off() {
        let mut w = world();
        w.place(w.ball, HALF_LENGTH_MM + 60.0, 0.0, 0.0);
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
        let home = crate::strategy::file::load("one-three-rotational").expect("home").strategy.kick_off;
        let away = crate::strategy::file::load("ball-chaser").expect("away").strategy.kick_off;
        let mut inside = 0;
        for r in &truth.robots {
            let p = r.pose.expect("pose");
            let (x, y) = if r.team == Team::Home as i32 { home.defend[r.robot_id as usize] } else { away.attack[r.robot_id as usize] };
            let side = if r.team == Team::Home as i32 { 1.0 } else { -1.0 };
            assert!((p.x_mm - x * side).abs() < 1e-3 && (p.y_mm - y * side).abs() <= 20.0, "{r:?}");
            if p.x_mm.hypot(p.y_mm) < CENTRE_CIRCLE_RADIUS_MM + ROBOT_SIZE_MM {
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
        let mut cfg = PhysicsConfig::default();
        cfg.half_s = 1.0;
        let mut w = PhysicsWorld::new(cfg).expect("world");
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
