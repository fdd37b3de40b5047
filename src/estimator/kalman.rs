//! The Kalman estimator: an extended Kalman filter per robot over
//! (x, y, theta, v, omega) whose process model takes the control history as
//! its input, as the thesis recommends: the motors follow the command acting
//! at each moment with a first-order lag. The filtered pose is then predicted
//! one dead time ahead like the Smith estimator does. The ball has a
//! constant-velocity filter that bounces off the walls.

use std::collections::BTreeMap;

use nalgebra::{Matrix2x4, Matrix3x5, Matrix4, SMatrix, SVector, Vector2, Vector3, Vector4};

use super::history::{wrap, ControlHistory, Pose};
use super::{bounce, jumped, track_opponents, EstimatorConfig, OpponentTrack};
use crate::msg::v1::{BallState, Point2, Pose2, RobotState, Snapshot, Team, TrackStatus, Velocities, Velocity2, WorldData};
use crate::runtime::{Ctx, Current, Latest, Stage, StageError};

type M5 = SMatrix<f64, 5, 5>;
type V5 = SVector<f64, 5>;

/// Motor time constant of the process model, s.
const MOTOR_TAU_S: f64 = 0.03;

#[derive(Clone, Copy, Debug)]
struct RobotFilter {
    s: V5,
    p: M5,
    t_ns: u64,
    seen_ns: u64,
    frames_missing: u32,
}

impl RobotFilter {
    fn predict(&mut self, to_ns: u64, control: Option<(f64, f64)>, accel_mm_s2: f64) {
        if to_ns <= self.t_ns {
            return;
        }
        let dt = (to_ns - self.t_ns) as f64 * 1e-9;
        let (x, y, th, v, w) = (self.s[0], self.s[1], self.s[2], self.s[3], self.s[4]);
        let k = if control.is_some() { 1.0 - (-dt / MOTOR_TAU_S).exp() } else { 0.0 };
        let (uv, uw) = control.unwrap_or((v, w));
        // The motors follow the command with a lag, no faster than their
        // acceleration allows.
        let dv = (k * (uv - v)).clamp(-accel_mm_s2 * dt, accel_mm_s2 * dt);
        self.s = V5::new(x + v * th.cos() * dt, y + v * th.sin() * dt, wrap(th + w * dt), v + dv, w + k * (uw - w));
        let mut f = M5::identity();
        f[(0, 2)] = -v * th.sin() * dt;
        f[(0, 3)] = th.cos() * dt;
        f[(1, 2)] = v * th.cos() * dt;
        f[(1, 3)] = th.sin() * dt;
        f[(2, 4)] = dt;
        f[(3, 3)] = 1.0 - k;
        f[(4, 4)] = 1.0 - k;
        let q = M5::from_diagonal(&V5::new(4.0, 4.0, 1e-3, 4e5, 40.0)) * dt;
        self.p = f * self.p * f.transpose() + q;
        self.t_ns = to_ns;
    }

    fn update(&mut self, z: Vector3<f64>) {
        let h = Matrix3x5::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let r = nalgebra::Matrix3::from_diagonal(&Vector3::new(4.0, 4.0, 0.001));
        let mut innovation = z - h * self.s;
        innovation[2] = wrap(innovation[2]);
        let s = h * self.p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else { return };
        let gain = self.p * h.transpose() * s_inv;
        self.s += gain * innovation;
        self.s[2] = wrap(self.s[2]);
        self.p = (M5::identity() - gain * h) * self.p;
    }
}

#[derive(Clone, Copy, Debug)]
struct BallFilter {
    s: Vector4<f64>,
    p: Matrix4<f64>,
    t_ns: u64,
    seen_ns: u64,
    frames_missing: u32,
}

impl BallFilter {
    fn predict(&mut self, to_ns: u64) {
        if to_ns <= self.t_ns {
            return;
        }
        let dt = (to_ns - self.t_ns) as f64 * 1e-9;
        let mut f = Matrix4::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        self.s = f * self.s;
        let (x, y, vx, vy) = bounce(self.s[0], self.s[1], self.s[2], self.s[3]);
        self.s = Vector4::new(x, y, vx, vy);
        // Acceleration noise of 3 m/s² on each axis.
        let qa = 3000.0f64.powi(2);
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt / 2.0, dt.powi(4) / 4.0);
        let mut q = Matrix4::zeros();
        for (i, j) in [(0, 2), (1, 3)] {
            q[(i, i)] = dt4 * qa;
            q[(i, j)] = dt3 * qa;
            q[(j, i)] = dt3 * qa;
            q[(j, j)] = dt2 * qa;
        }
        self.p = f * self.p * f.transpose() + q;
        self.t_ns = to_ns;
    }

    fn update(&mut self, z: Vector2<f64>) {
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let s = h * self.p * h.transpose() + nalgebra::Matrix2::from_diagonal(&Vector2::new(4.0, 4.0));
        let Some(s_inv) = s.try_inverse() else { return };
        let gain = self.p * h.transpose() * s_inv;
        self.s += gain * (z - h * self.s);
        self.p = (Matrix4::identity() - gain * h) * self.p;
    }
}

/// The Kalman estimator.
pub struct Kalman {
    cfg: EstimatorConfig,
    history: ControlHistory,
    robots: BTreeMap<u32, RobotFilter>,
    ball: Option<BallFilter>,
    opponents: Vec<OpponentTrack>,
}

impl Kalman {
    pub fn new(cfg: EstimatorConfig) -> Kalman {
        Kalman { cfg, history: ControlHistory::default(), robots: BTreeMap::new(), ball: None, opponents: Vec::new() }
    }
}

impl Stage for Kalman {
    type Input = (Current<Snapshot>, Latest<Velocities>);
    type Output = WorldData;

    fn step(&mut self, ctx: &Ctx, (Current(snapshot), Latest(velocities)): Self::Input) -> Result<WorldData, StageError> {
        let now = ctx.log_time_ns;
        let dead = self.cfg.dead_time_ns();
        super::update_history(&mut self.history, velocities.as_ref(), now, &self.cfg);
        let mut robots = Vec::new();
        for det in &snapshot.robots {
            let id = det.robot_id;
            let control = self.history.acting(id, now, dead);
            let fresh = |p: Pose2| RobotFilter {
                s: V5::new(p.x_mm, p.y_mm, p.theta_rad, 0.0, 0.0),
                p: M5::from_diagonal(&V5::new(4.0, 4.0, 0.001, 1e6, 100.0)),
                t_ns: now,
                seen_ns: now,
                frames_missing: 0,
            };
            let since = |f: &RobotFilter| now.saturating_sub(f.seen_ns) as f64 * 1e-9;
            let filter = match (det.seen, det.pose, self.robots.get(&id).copied()) {
                (true, Some(p), Some(f)) if jumped((f.s[0], f.s[1]), (p.x_mm, p.y_mm), since(&f), self.cfg.max_robot_speed_mm_s) => fresh(p),
                (seen, pose, Some(mut f)) => {
                    f.predict(now, control, self.cfg.acceleration_mm_s2);
                    match (seen, pose) {
                        (true, Some(p)) => {
                            f.update(Vector3::new(p.x_mm, p.y_mm, p.theta_rad));
                            f.seen_ns = now;
                            f.frames_missing = 0;
                        }
                        _ => f.frames_missing += 1,
                    }
                    f
                }
                (true, Some(p), None) => fresh(p),
                _ => continue,
            };
            self.robots.insert(id, filter);
            if now.saturating_sub(filter.seen_ns) > self.cfg.max_missing_ns() {
                robots.push(RobotState { robot_id: id, team: Team::Home as i32, status: TrackStatus::Lost as i32, frames_missing: filter.frames_missing, ..RobotState::default() });
                continue;
            }
            let s = filter.s;
            let now_pose = Pose { x: s[0], y: s[1], theta: s[2] };
            let ahead = if self.history.is_empty() {
                now_pose
            } else {
                self.history.predict_with(id, now_pose, Some((s[3], s[4])), now, now + dead, dead, &self.cfg.drive())
            };
            let pose2 = |p: Pose| Some(Pose2 { x_mm: p.x, y_mm: p.y, theta_rad: p.theta });
            robots.push(RobotState {
                robot_id: id,
                team: Team::Home as i32,
                status: if filter.frames_missing == 0 { TrackStatus::Tracked } else { TrackStatus::Predicted } as i32,
                observed: pose2(now_pose),
                predicted: pose2(ahead),
                velocity: Some(Velocity2 { vx_mm_s: s[3] * s[2].cos(), vy_mm_s: s[3] * s[2].sin() }),
                speed_mm_s: s[3],
                angular_velocity_rad_s: s[4],
                frames_missing: filter.frames_missing,
            });
        }
        let seen_ball = snapshot.ball.filter(|b| b.seen).and_then(|b| b.position);
        let fresh_ball = |p: Point2| BallFilter {
            s: Vector4::new(p.x_mm, p.y_mm, 0.0, 0.0),
            p: Matrix4::from_diagonal(&Vector4::new(4.0, 4.0, 1e6, 1e6)),
            t_ns: now,
            seen_ns: now,
            frames_missing: 0,
        };
        self.ball = match (seen_ball, self.ball) {
            (Some(p), Some(f)) if jumped((f.s[0], f.s[1]), (p.x_mm, p.y_mm), now.saturating_sub(f.seen_ns) as f64 * 1e-9, self.cfg.max_ball_speed_mm_s) => {
                Some(fresh_ball(p))
            }
            (seen, Some(mut f)) => {
                f.predict(now);
                match seen {
                    Some(p) => {
                        f.update(Vector2::new(p.x_mm, p.y_mm));
                        f.seen_ns = now;
                        f.frames_missing = 0;
                    }
                    None => f.frames_missing += 1,
                }
                Some(f)
            }
            (Some(p), None) => Some(fresh_ball(p)),
            (None, None) => None,
        };
        let ball = self.ball.map(|f| {
            let mut ahead = f;
            ahead.predict(now + dead);
            let lost = now.saturating_sub(f.seen_ns) > self.cfg.max_missing_ns();
            BallState {
                status: if lost { TrackStatus::Lost } else if f.frames_missing == 0 { TrackStatus::Tracked } else { TrackStatus::Predicted } as i32,
                observed: Some(Point2 { x_mm: f.s[0], y_mm: f.s[1] }),
                predicted: Some(Point2 { x_mm: ahead.s[0], y_mm: ahead.s[1] }),
                velocity: Some(Velocity2 { vx_mm_s: f.s[2], vy_mm_s: f.s[3] }),
                frames_missing: f.frames_missing,
            }
        });
        let opponents = track_opponents(&mut self.opponents, &snapshot, now, &self.cfg);
        Ok(WorldData { header: ctx.header(), robots, opponents, ball, dead_time_s: dead as f64 * 1e-9, estimator: "kalman".to_owned() })
    }

    fn reset(&mut self) {
        *self = Kalman::new(self.cfg);
    }
}
