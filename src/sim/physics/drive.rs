//! How the robots and the ball move between two frames: the motors ramp
//! towards the commanded wheel speeds, the tyres push the body towards the
//! wheels' motion with at most μ·m·g, the ball rolls to a stop; then the
//! engine steps. A step ends where a radio packet falls due, so each
//! packet takes effect exactly one dead time after it was sent.

use rapier2d::prelude::*;

use super::{PhysicsWorld, G, M};
use crate::field::ROBOT_SIZE_MM;
use crate::msg::v1::Team;

impl PhysicsWorld {
    /// One physics step of `dt` seconds: motors, tyres, ball rolling.
    pub(super) fn step_physics(&mut self, dt: f64) {
        let drive = self.drive();
        for r in &mut self.robots {
            let rx = if r.team == Team::Home { &self.home_rx } else { &self.away_rx };
            let command = rx.command(r.id as usize);
            let (left_before, right_before) = (r.left, r.right);
            (r.left, r.right) = drive.ramp((r.left, r.right), command, dt);
            let Some(body) = self.engine.bodies.get_mut(r.body) else { continue };
            let mass = f64::from(body.mass());
            let v = body.linvel();
            let body_now = Body { theta: f64::from(body.rotation().angle()), vx: f64::from(v.x), vy: f64::from(v.y), omega: f64::from(body.angvel()) };
            let (jx, jy, ja) = drive.push(&body_now, mass, ((left_before + r.left) / 2.0, (right_before + r.right) / 2.0), dt);
            body.apply_impulse(Vector::new(jx as f32, jy as f32), true);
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
        self.keep_ball_inside();
    }

    /// The walls are a line without thickness, and a robot pushing the ball
    /// into a corner can squeeze it through (seed 7's main job did, at
    /// 19.3 s, and the referee then gave a goal from behind the goal). The
    /// ball is then put back inside by the wall it crossed, its speed across
    /// the wall turned back as a bounce. A ball inside is never
    /// touched, so a match in which this never happens is the same, bit
    /// for bit.
    fn keep_ball_inside(&mut self) {
        let (x, y) = self.ball_position();
        let field = crate::field::FieldGeometry::MIROSOT;
        if field.inside_walls((x, y)) {
            return;
        }
        let (qx, qy) = field.nearest_wall_point((x, y));
        let (dx, dy) = (qx - x, qy - y);
        let len = dx.hypot(dy).max(1e-9);
        let (nx, ny) = (dx / len, dy / len);
        // Beyond the engine's contact prediction (20 mm), so no contact of
        // the crossing, whose normal points out, is kept.
        let inside_mm = crate::field::BALL_RADIUS_MM + f64::from(self.engine.params.prediction_distance()) / M + 5.0;
        let Some(ball) = self.engine.bodies.get_mut(self.ball) else { return };
        let v = ball.linvel();
        let (vx, vy) = (f64::from(v.x), f64::from(v.y));
        let across = vx * nx + vy * ny;
        let bounce = if across < 0.0 { (1.0 + self.config.ball_wall_restitution) * across } else { 0.0 };
        ball.set_translation(Vector::new(((qx + nx * inside_mm) * M) as f32, ((qy + ny * inside_mm) * M) as f32), true);
        ball.set_linvel(Vector::new((vx - bounce * nx) as f32, (vy - bounce * ny) as f32), true);
    }

    /// The drive model of every robot.
    pub fn drive(&self) -> Drive {
        Drive {
            accel_mm_s2: self.config.wheel_accel_mm_s2,
            max_wheel_mm_s: self.config.max_wheel_mm_s,
            wheel_base_mm: self.config.wheel_base_mm,
            tyre_friction: self.config.tyre_friction,
        }
    }

    /// Run the world from `prev_ns` to `now_ns` in physics steps of at
    /// most `step_ms`, cut where a radio packet falls due, so that it takes
    /// effect at its due time rather than at the next step (up to a whole
    /// step late: a 66 ms dead time acted as 70). No step is cut shorter
    /// than half a millisecond; a packet due that close to a step's
    /// boundary takes effect at the boundary.
    pub(super) fn advance(&mut self, prev_ns: u64, now_ns: u64) {
        const HALF_MS: u64 = 500_000;
        let step_ns = (self.config.step_ms * 1e6).round().max(1.0) as u64;
        let mut t = prev_ns;
        while t < now_ns {
            self.home_rx.apply_due(t + HALF_MS);
            self.away_rx.apply_due(t + HALF_MS);
            let mut end = (t + step_ns).min(now_ns);
            for due in [self.home_rx.next_due(end), self.away_rx.next_due(end)].into_iter().flatten() {
                if due + HALF_MS <= end {
                    end = end.min(due);
                }
            }
            let dt_ns = end - t;
            self.engine.params.dt = (dt_ns as f64 * 1e-9) as f32;
            self.step_physics(dt_ns as f64 * 1e-9);
            t = end;
        }
    }
}

/// A robot's drive as the physics world models it: the motors ramp
/// towards the commanded wheel speeds at most `accel_mm_s2` up to
/// `max_wheel_mm_s`, and the tyres push the body towards the wheels' motion
/// with at most μ·m·g. `calibrate world` fits these to another world's log
/// through the same code.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drive {
    pub accel_mm_s2: f64,
    pub max_wheel_mm_s: f64,
    pub wheel_base_mm: f64,
    pub tyre_friction: f64,
}

/// A body's heading (rad), velocity (m/s) and turn rate (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub theta: f64,
    pub vx: f64,
    pub vy: f64,
    pub omega: f64,
}

impl Drive {
    /// The wheel speeds (mm/s) after a step of `dt` s towards `command`.
    pub fn ramp(&self, (left, right): (f64, f64), (l_cmd, r_cmd): (f64, f64), dt: f64) -> (f64, f64) {
        let accel = self.accel_mm_s2 * dt;
        let limit = self.max_wheel_mm_s;
        (left + (l_cmd.clamp(-limit, limit) - left).clamp(-accel, accel), right + (r_cmd.clamp(-limit, limit) - right).clamp(-accel, accel))
    }

    /// The impulse (N·s along x and y, and N·m·s of torque) the tyres give
    /// `body` of `mass` kg over a step of `dt` s while its wheels run at
    /// `wheels` mm/s (their mean over the step).
    pub fn push(&self, body: &Body, mass: f64, (left, right): (f64, f64), dt: f64) -> (f64, f64, f64) {
        let base = self.wheel_base_mm;
        let inertia = mass * (ROBOT_SIZE_MM * M).powi(2) / 6.0;
        // The tyres push along the heading the body has halfway through
        // the step (the midpoint rule): with the heading at the start,
        // the velocity trailed it by a whole step's turn, v·ω·dt, which
        // at 10 ms steps was a sideways slide of 87 mm/s in a hard turn.
        let theta = body.theta + body.omega * dt / 2.0;
        let (s, c) = theta.sin_cos();
        let (vx, vy) = (body.vx, body.vy);
        let forward = vx * c + vy * s;
        let lateral = -vx * s + vy * c;
        // The impulse that would make the body move as its wheels do
        // halfway through the step, while the motors ramp: with the
        // speeds at the step's end, the body ran half a step ahead of
        // its motors (5 ms at 10 ms steps), which calibration read as a
        // shorter dead time.
        let v_wheels = (left + right) / 2.0 * M;
        let omega_wheels = (right - left) / base;
        let (jf, jl) = (mass * (v_wheels - forward), mass * -lateral);
        let j_max = self.tyre_friction * mass * G * dt;
        let j = jf.hypot(jl);
        let scale = if j > j_max { j_max / j } else { 1.0 };
        let (jf, jl) = (jf * scale, jl * scale);
        let ja_max = j_max * base * M / 2.0;
        let ja = (inertia * (omega_wheels - body.omega)).clamp(-ja_max, ja_max);
        (jf * c - jl * s, jf * s + jl * c, ja)
    }
}
