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
        let accel = self.config.wheel_accel_mm_s2 * dt;
        let limit = self.config.max_wheel_mm_s;
        let base = self.config.wheel_base_mm;
        for r in &mut self.robots {
            let rx = if r.team == Team::Home { &self.home_rx } else { &self.away_rx };
            let (l_cmd, r_cmd) = rx.command(r.id as usize);
            let (left_before, right_before) = (r.left, r.right);
            r.left += (l_cmd.clamp(-limit, limit) - r.left).clamp(-accel, accel);
            r.right += (r_cmd.clamp(-limit, limit) - r.right).clamp(-accel, accel);
            let Some(body) = self.engine.bodies.get_mut(r.body) else { continue };
            let mass = f64::from(body.mass());
            let inertia = mass * (ROBOT_SIZE_MM * M).powi(2) / 6.0;
            // The tyres push along the heading the body has halfway through
            // the step (the midpoint rule): with the heading at the start,
            // the velocity trailed it by a whole step's turn, v·ω·dt, which
            // at 10 ms steps was a sideways slide of 87 mm/s in a hard turn.
            let theta = f64::from(body.rotation().angle()) + f64::from(body.angvel()) * dt / 2.0;
            let (s, c) = theta.sin_cos();
            let v = body.linvel();
            let (vx, vy) = (f64::from(v.x), f64::from(v.y));
            let forward = vx * c + vy * s;
            let lateral = -vx * s + vy * c;
            // The impulse that would make the body move as its wheels do
            // halfway through the step, while the motors ramp: with the
            // speeds at the step's end, the body ran half a step ahead of
            // its motors (5 ms at 10 ms steps), which calibration read as a
            // shorter dead time.
            let (left, right) = ((left_before + r.left) / 2.0, (right_before + r.right) / 2.0);
            let v_wheels = (left + right) / 2.0 * M;
            let omega_wheels = (right - left) / base;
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
