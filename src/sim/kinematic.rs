//! A kinematic world: ten unicycle robots and a ball that rolls, bounces off
//! the walls and is kicked on contact, with goals and kick-offs.
//!
//! It has no rigid-body physics (robots pass through each other); it is a
//! small, fast, seeded world for demos and for testing the runner, logs and
//! replay. Everything it does is a function of the seed and the frame count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::field::*;

use super::camera::{CameraConfig, SyntheticCamera};
use super::receiver::Receiver;
use crate::geom::wrap_angle as wrap;
use crate::rules::{goal_scored, score_goal};
use crate::msg::v1::{
    GameEvent, GameEventKind, Point2, Pose2, Score, SimTruth, Team, TruthBall, TruthRobot,
    Velocity2,
};
use crate::runtime::{Ctx, Stage, StageError};

/// Who drives our (home) robots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HomeDriver {
    /// The radio packets the pipeline sends, decoded as a robot would,
    /// applied after the dead time.
    Radio,
    /// The world's own scripted players, as for the opponent.
    Scripted,
}

/// Tuning of the kinematic world.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinematicConfig {
    pub seed: u64,
    pub max_speed_mm_s: f64,
    pub max_turn_rad_s: f64,
    pub kick_speed_mm_s: f64,
    /// Share of the ball's speed kept per second of rolling.
    pub ball_speed_kept_per_s: f64,
    pub wall_restitution: f64,
    pub home_driver: HomeDriver,
    /// Delay between a radio packet and its effect on the wheels, ms.
    pub dead_time_ms: f64,
    /// Wheel acceleration limit, mm/s².
    pub wheel_accel_mm_s2: f64,
    /// Distance between the wheels, mm.
    pub wheel_base_mm: f64,
    /// The synthetic camera; `None` writes no images.
    pub camera: Option<CameraConfig>,
    pub jpeg_quality: i32,
}

impl Default for KinematicConfig {
    fn default() -> Self {
        KinematicConfig {
            seed: 7,
            max_speed_mm_s: 900.0,
            max_turn_rad_s: 8.0,
            kick_speed_mm_s: 1800.0,
            ball_speed_kept_per_s: 0.6,
            wall_restitution: 0.7,
            home_driver: HomeDriver::Scripted,
            dead_time_ms: 99.0,
            wheel_accel_mm_s2: 20000.0,
            wheel_base_mm: 66.0,
            camera: None,
            jpeg_quality: 90,
        }
    }
}

#[derive(Clone, Debug)]
struct Body {
    team: Team,
    robot_id: u32,
    x: f64,
    y: f64,
    theta: f64,
    v: f64,
    omega: f64,
    left: f64,
    right: f64,
}

/// The kinematic world: last frame's radio packet in; ground truth, game
/// events and (with a camera) the rendered image out.
pub struct KinematicWorld {
    config: KinematicConfig,
    camera: Option<SyntheticCamera>,
    rng: ChaCha8Rng,
    robots: Vec<Body>,
    ball: (f64, f64, f64, f64),
    score: Score,
    started: bool,
    last_time_ns: Option<u64>,
    /// Our robots' radio receiver.
    rx: Receiver,
}

impl KinematicWorld {
    /// The synthetic camera paints `tops` (the run's vision description).
    pub fn paint_tops(&mut self, tops: crate::camera::tops::Tops) -> Result<(), crate::camera::CameraError> {
        match &mut self.camera {
            Some(c) => c.set_tops(tops),
            None => Ok(()),
        }
    }

    pub fn new(config: KinematicConfig) -> Result<KinematicWorld, crate::camera::CameraError> {
        let camera = match config.camera {
            Some(mut c) => {
                // The camera's noise follows the match seed.
                c.seed ^= config.seed;
                Some(SyntheticCamera::new(c)?)
            }
            None => None,
        };
        Ok(KinematicWorld::with_camera(config, camera))
    }

    fn with_camera(config: KinematicConfig, camera: Option<SyntheticCamera>) -> KinematicWorld {
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        let mut world = KinematicWorld {
            camera,
            rx: Receiver::new(config.dead_time_ms),
            config,
            rng,
            robots: Vec::new(),
            ball: (0.0, 0.0, 0.0, 0.0),
            score: Score::default(),
            started: false,
            last_time_ns: None,
        };
        world.kick_off_positions();
        world
    }

    fn kick_off_positions(&mut self) {
        // Keeper, two defenders, two attackers per side; home plays towards +x.
        const SPOTS: [(f64, f64); TEAM_SIZE] = [(-1000.0, 0.0), (-650.0, 300.0), (-650.0, -300.0), (-300.0, 200.0), (-150.0, -150.0)];
        self.robots.clear();
        for (team, side) in [(Team::Home, 1.0), (Team::Away, -1.0)] {
            for (id, (x, y)) in SPOTS.iter().enumerate() {
                let jitter: f64 = self.rng.random_range(-20.0..20.0);
                self.robots.push(Body {
                    team,
                    robot_id: id as u32,
                    x: x * side,
                    y: (y + jitter) * side,
                    theta: if side > 0.0 { 0.0 } else { std::f64::consts::PI },
                    v: 0.0,
                    omega: 0.0,
                    left: 0.0,
                    right: 0.0,
                });
            }
        }
        self.ball = (0.0, self.rng.random_range(-30.0..30.0), 0.0, 0.0);
    }

    fn target_for(&self, body: &Body, chaser: bool) -> (f64, f64) {
        let attack = body.team.attack_sign();
        let (bx, by, _, _) = self.ball;
        if body.robot_id == 0 {
            // Keeper: on its goal line, following the ball's y.
            return (-attack * (MIROSOT.half_length_mm() - 60.0), by.clamp(-MIROSOT.goal_width_mm / 2.0, MIROSOT.goal_width_mm / 2.0));
        }
        if chaser {
            // Behind the ball as seen from the attacked goal, then through it.
            let gx = attack * MIROSOT.half_length_mm();
            let (dx, dy) = (gx - bx, -by);
            let d = dx.hypot(dy).max(1.0);
            let behind = (bx - dx / d * 60.0, by - dy / d * 60.0);
            let aligned = ((body.x - behind.0) * dx + (body.y - behind.1) * dy) < 0.0;
            return if aligned { (bx + dx / d * 100.0, by + dy / d * 100.0) } else { behind };
        }
        // Support players hold a spot that follows the ball.
        let lane = if body.robot_id.is_multiple_of(2) { 1.0 } else { -1.0 };
        let depth = if body.robot_id <= 2 { -500.0 } else { -150.0 };
        ((bx * 0.5 + attack * depth).clamp(-900.0, 900.0), lane * 350.0 + by * 0.3)
    }

    fn step_world(&mut self, dt: f64, prev_ns: u64, now_ns: u64) -> Vec<(GameEventKind, Team, String)> {
        let mut events = Vec::new();
        // The robot of each team nearest to the ball (not the keeper) chases it.
        let chasers: Vec<usize> = [Team::Home, Team::Away]
            .iter()
            .filter_map(|team| {
                self.robots
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| b.team == *team && b.robot_id != 0)
                    .min_by(|(_, a), (_, b)| {
                        let da = (a.x - self.ball.0).hypot(a.y - self.ball.1);
                        let db = (b.x - self.ball.0).hypot(b.y - self.ball.1);
                        da.total_cmp(&db)
                    })
                    .map(|(i, _)| i)
            })
            .collect();
        for i in 0..self.robots.len() {
            let body = self.robots[i].clone();
            if body.team == Team::Home && self.config.home_driver == HomeDriver::Radio {
                continue;
            }
            let (tx, ty) = self.target_for(&body, chasers.contains(&i));
            let (dx, dy) = (tx - body.x, ty - body.y);
            let dist = dx.hypot(dy);
            let err = wrap(dy.atan2(dx) - body.theta);
            let omega = (8.0 * err).clamp(-self.config.max_turn_rad_s, self.config.max_turn_rad_s);
            let v = (3.0 * dist).min(self.config.max_speed_mm_s) * err.cos().max(0.0);
            let b = &mut self.robots[i];
            b.v = v;
            b.omega = omega;
            b.theta = wrap(b.theta + omega * dt);
            b.x = (b.x + v * b.theta.cos() * dt).clamp(-MIROSOT.half_length_mm() + 40.0, MIROSOT.half_length_mm() - 40.0);
            b.y = (b.y + v * b.theta.sin() * dt).clamp(-MIROSOT.half_width_mm() + 40.0, MIROSOT.half_width_mm() - 40.0);
        }
        if self.config.home_driver == HomeDriver::Radio {
            self.drive_home(prev_ns, now_ns);
        }
        self.separate_robots();
        // Kicks: a robot touching the ball sends it along its heading.
        let (mut bx, mut by, mut vx, mut vy) = self.ball;
        for b in &self.robots {
            let (dx, dy) = (bx - b.x, by - b.y);
            let touching = dx.hypot(dy) < ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM + 5.0;
            if touching && (dx * b.theta.cos() + dy * b.theta.sin()) > 0.0 {
                let spread: f64 = self.rng.random_range(-0.15..0.15);
                let speed = self.config.kick_speed_mm_s * self.rng.random_range(0.7..1.0);
                vx = speed * (b.theta + spread).cos();
                vy = speed * (b.theta + spread).sin();
            }
        }
        // Roll, slow down, bounce.
        let keep = self.config.ball_speed_kept_per_s.powf(dt);
        bx += vx * dt;
        by += vy * dt;
        vx *= keep;
        vy *= keep;
        let y_limit = MIROSOT.half_width_mm() - BALL_RADIUS_MM;
        if by.abs() > y_limit {
            by = by.signum() * y_limit;
            vy = -vy * self.config.wall_restitution;
        }
        if let Some(scorer) = goal_scored(&FieldGeometry::MIROSOT, (bx, by)) {
            self.kick_off_positions();
            events.extend(score_goal(&mut self.score, scorer, by));
            return events;
        }
        // The end walls stop the ball, except where it fits through a
        // goal's mouth: there it rolls on into the goal.
        let x_limit = MIROSOT.half_length_mm() - BALL_RADIUS_MM;
        if bx.abs() > x_limit && by.abs() >= MIROSOT.goal_width_mm / 2.0 - BALL_RADIUS_MM {
            bx = bx.signum() * x_limit;
            vx = -vx * self.config.wall_restitution;
        }
        self.ball = (bx, by, vx, vy);
        events
    }

    /// A home robot under radio control: wheels approach the commanded
    /// speeds within the acceleration limit; walls stop it. Integrated in
    /// steps of at most 2 ms, so an acceleration ramp is not taken early.
    fn drive_by_wheels(&mut self, i: usize, dt: f64) {
        let steps = (dt / 0.002).ceil().max(1.0) as usize;
        for _ in 0..steps {
            self.drive_by_wheels_step(i, dt / steps as f64);
        }
    }

    fn drive_by_wheels_step(&mut self, i: usize, dt: f64) {
        let id = self.robots[i].robot_id as usize;
        let (l_cmd, r_cmd) = self.rx.command(id);
        let step = self.config.wheel_accel_mm_s2 * dt;
        let b = &mut self.robots[i];
        b.left += (l_cmd - b.left).clamp(-step, step);
        b.right += (r_cmd - b.right).clamp(-step, step);
        let v = (b.left + b.right) / 2.0;
        let omega = (b.right - b.left) / self.config.wheel_base_mm;
        b.theta = wrap(b.theta + omega * dt);
        let (x0, y0) = (b.x, b.y);
        b.x = (b.x + v * b.theta.cos() * dt).clamp(-MIROSOT.half_length_mm() + 40.0, MIROSOT.half_length_mm() - 40.0);
        b.y = (b.y + v * b.theta.sin() * dt).clamp(-MIROSOT.half_width_mm() + 40.0, MIROSOT.half_width_mm() - 40.0);
        // Pressed against a wall the wheels spin but the robot does not move.
        b.v = if dt > 0.0 { ((b.x - x0) * b.theta.cos() + (b.y - y0) * b.theta.sin()) / dt } else { 0.0 };
        b.omega = omega;
    }

    /// Robots are solid: two bodies closer than a robot's width are pushed
    /// apart along the line between their centres, half each (a contact
    /// model, not rigid-body dynamics). Pairs are visited in a fixed order.
    fn separate_robots(&mut self) {
        let min = ROBOT_SIZE_MM;
        for _ in 0..3 {
            for i in 0..self.robots.len() {
                for j in i + 1..self.robots.len() {
                    let (dx, dy) = (self.robots[j].x - self.robots[i].x, self.robots[j].y - self.robots[i].y);
                    let d = dx.hypot(dy);
                    if d >= min {
                        continue;
                    }
                    let (ux, uy) = if d > 1e-9 { (dx / d, dy / d) } else { (1.0, 0.0) };
                    let push = (min - d) / 2.0;
                    let lx = MIROSOT.half_length_mm() - 40.0;
                    let ly = MIROSOT.half_width_mm() - 40.0;
                    self.robots[i].x = (self.robots[i].x - ux * push).clamp(-lx, lx);
                    self.robots[i].y = (self.robots[i].y - uy * push).clamp(-ly, ly);
                    self.robots[j].x = (self.robots[j].x + ux * push).clamp(-lx, lx);
                    self.robots[j].y = (self.robots[j].y + uy * push).clamp(-ly, ly);
                }
            }
        }
    }

    /// Drive our robots from `prev_ns` to `now_ns`, switching each packet's
    /// wheel speeds in exactly one dead time after it was sent, even in the
    /// middle of a frame: the dead time is continuous, not whole frames.
    fn drive_home(&mut self, prev_ns: u64, now_ns: u64) {
        let home: Vec<usize> = (0..self.robots.len()).filter(|i| self.robots[*i].team == Team::Home).collect();
        let mut t = prev_ns;
        loop {
            let due = self.rx.next_due(now_ns);
            let until = due.unwrap_or(now_ns).max(t);
            if until > t {
                for &i in &home {
                    self.drive_by_wheels(i, (until - t) as f64 * 1e-9);
                }
                t = until;
            }
            let Some(due) = due else { break };
            self.rx.apply_due(due);
        }
    }

    fn truth(&self, ctx: &Ctx) -> SimTruth {
        SimTruth {
            header: ctx.header(),
            robots: self
                .robots
                .iter()
                .map(|b| TruthRobot {
                    team: b.team as i32,
                    robot_id: b.robot_id,
                    pose: Some(Pose2 { x_mm: b.x, y_mm: b.y, theta_rad: b.theta }),
                    velocity: Some(Velocity2 { vx_mm_s: b.v * b.theta.cos(), vy_mm_s: b.v * b.theta.sin() }),
                    angular_velocity_rad_s: b.omega,
                    left_mm_s: b.v - b.omega * self.config.wheel_base_mm / 2.0,
                    right_mm_s: b.v + b.omega * self.config.wheel_base_mm / 2.0,
                    // Robots of this world go where their wheels take them.
                    ..TruthRobot::default()
                })
                .collect(),
            ball: Some(TruthBall {
                position: Some(Point2 { x_mm: self.ball.0, y_mm: self.ball.1 }),
                velocity: Some(Velocity2 { vx_mm_s: self.ball.2, vy_mm_s: self.ball.3 }),
            }),
            dead_time_s: if self.config.home_driver == HomeDriver::Radio { self.config.dead_time_ms * 1e-3 } else { 0.0 },
        }
    }

    /// The score so far.
    pub fn score(&self) -> Score {
        self.score
    }
}


super::ahead::world_stage!(KinematicWorld, rx);

impl KinematicWorld {
    fn frame_parts(&mut self, ctx: &Ctx) -> Result<<Self as Stage>::Output, StageError> {
        let prev_ns = self.last_time_ns.unwrap_or(ctx.log_time_ns);
        let dt = match self.last_time_ns {
            Some(last) if ctx.log_time_ns > last => (ctx.log_time_ns - last) as f64 * 1e-9,
            Some(_) => return Err(StageError::failed(format!("log time {} ns does not advance", ctx.log_time_ns))),
            None => 0.0,
        };
        self.last_time_ns = Some(ctx.log_time_ns);
        let mut events = Vec::new();
        let event = |kind: GameEventKind, team: Team, detail: String, world: &KinematicWorld| GameEvent {
            header: ctx.header(),
            kind: kind as i32,
            team: team as i32,
            ball: Some(Point2 { x_mm: world.ball.0, y_mm: world.ball.1 }),
            score: Some(world.score),
            half: 1,
            detail,
        };
        if !self.started {
            self.started = true;
            events.push(event(GameEventKind::MatchStart, Team::Unspecified, "match start".to_owned(), self));
            events.push(event(GameEventKind::KickOff, Team::Home, "first kick-off".to_owned(), self));
        } else {
            for (kind, team, detail) in self.step_world(dt, prev_ns, ctx.log_time_ns) {
                events.push(event(kind, team, detail, self));
            }
        }
        let truth = self.truth(ctx);
        let (image, frame) = SyntheticCamera::frame_messages(self.camera.as_mut(), &truth, ctx, self.config.jpeg_quality, "kinematic")
            .map_err(|e| StageError::failed(e.to_string()))?;
        Ok((image, frame, truth, events))
    }

    fn reset_world(&mut self) {
        let camera = self.camera.take().map(|mut c| {
            c.clear();
            c
        });
        *self = KinematicWorld::with_camera(self.config.clone(), camera);
    }
}
