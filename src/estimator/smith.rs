//! The Smith-predictor estimator (the default): association by the id
//! vision gives; velocities from exponentially smoothed differences; each of
//! our robots predicted one dead time ahead over the control history; a
//! robot vision misses is predicted from its last pose for a bounded time,
//! then reported lost. The ball moves at constant velocity and bounces off
//! the walls. Opponents are tracked by nearest neighbour.

use std::collections::BTreeMap;

use super::history::{integrate, wrap, ControlHistory, Pose};
use super::{ball_ahead, jumped, track_opponents, EstimatorConfig, OpponentTrack};
use crate::msg::v1::{BallState, Point2, Pose2, RobotState, Snapshot, Team, TrackStatus, Velocities, Velocity2, WorldData};
use crate::runtime::{Ctx, Current, Latest, Stage, StageError};

#[derive(Clone, Copy, Debug)]
struct Track {
    pose: Pose,
    vx: f64,
    vy: f64,
    omega: f64,
    seen_ns: u64,
    frames_missing: u32,
}

/// The Smith-predictor estimator.
pub struct Smith {
    cfg: EstimatorConfig,
    history: ControlHistory,
    robots: BTreeMap<u32, Track>,
    ball: Option<(f64, f64, f64, f64, u64, u32)>,
    opponents: Vec<OpponentTrack>,
}

impl Smith {
    pub fn new(cfg: EstimatorConfig) -> Smith {
        Smith { cfg, history: ControlHistory::default(), robots: BTreeMap::new(), ball: None, opponents: Vec::new() }
    }
}

impl Stage for Smith {
    type Input = (Current<Snapshot>, Latest<Velocities>);
    type Output = WorldData;

    fn step(&mut self, ctx: &Ctx, (Current(snapshot), Latest(velocities)): Self::Input) -> Result<WorldData, StageError> {
        let now = ctx.log_time_ns;
        let dead = self.cfg.dead_time_ns();
        super::update_history(&mut self.history, velocities.as_ref(), now, &self.cfg);
        let a = self.cfg.smoothing;
        let mut robots = Vec::new();
        for det in &snapshot.robots {
            let old = self.robots.get(&det.robot_id).copied();
            let track = match (det.seen, det.pose, old) {
                (true, Some(p), Some(o))
                    if now > o.seen_ns
                        && !jumped((o.pose.x, o.pose.y), (p.x_mm, p.y_mm), (now - o.seen_ns) as f64 * 1e-9, self.cfg.max_robot_speed_mm_s) =>
                {
                    let dt = (now - o.seen_ns) as f64 * 1e-9;
                    let pose = Pose { x: p.x_mm, y: p.y_mm, theta: p.theta_rad };
                    Track {
                        pose,
                        vx: a * (pose.x - o.pose.x) / dt + (1.0 - a) * o.vx,
                        vy: a * (pose.y - o.pose.y) / dt + (1.0 - a) * o.vy,
                        omega: a * wrap(pose.theta - o.pose.theta) / dt + (1.0 - a) * o.omega,
                        seen_ns: now,
                        frames_missing: 0,
                    }
                }
                (true, Some(p), _) => Track { pose: Pose { x: p.x_mm, y: p.y_mm, theta: p.theta_rad }, vx: 0.0, vy: 0.0, omega: 0.0, seen_ns: now, frames_missing: 0 },
                (_, _, Some(mut o)) => {
                    o.frames_missing += 1;
                    o
                }
                (_, _, None) => continue,
            };
            self.robots.insert(det.robot_id, track);
            let missing_ns = now.saturating_sub(track.seen_ns);
            if missing_ns > self.cfg.max_missing_ns() {
                robots.push(RobotState {
                    robot_id: det.robot_id,
                    team: Team::Home as i32,
                    status: TrackStatus::Lost as i32,
                    frames_missing: track.frames_missing,
                    ..RobotState::default()
                });
                continue;
            }
            // Where the robot is now (predicted over the frames vision
            // missed), and where it will be one dead time from now.
            let (now_pose, status) = if track.frames_missing == 0 {
                (track.pose, TrackStatus::Tracked)
            } else if self.history.is_empty() {
                (integrate(track.pose, track.vx.hypot(track.vy), track.omega, missing_ns as f64 * 1e-9), TrackStatus::Predicted)
            } else {
                (self.history.predict(det.robot_id, track.pose, track.seen_ns, now, dead), TrackStatus::Predicted)
            };
            let speed = (track.vx * now_pose.theta.cos() + track.vy * now_pose.theta.sin(), track.omega);
            let ahead = if self.history.is_empty() {
                now_pose
            } else {
                self.history.predict_with(det.robot_id, now_pose, Some(speed), now, now + dead, dead, &self.cfg.drive())
            };
            let pose2 = |p: Pose| Some(Pose2 { x_mm: p.x, y_mm: p.y, theta_rad: p.theta });
            robots.push(RobotState {
                robot_id: det.robot_id,
                team: Team::Home as i32,
                status: status as i32,
                observed: pose2(now_pose),
                predicted: pose2(ahead),
                velocity: Some(Velocity2 { vx_mm_s: track.vx, vy_mm_s: track.vy }),
                speed_mm_s: track.vx * now_pose.theta.cos() + track.vy * now_pose.theta.sin(),
                angular_velocity_rad_s: track.omega,
                frames_missing: track.frames_missing,
            });
        }
        // The ball: smoothed velocity, constant-velocity prediction with bounces.
        let seen_ball = snapshot.ball.filter(|b| b.seen).and_then(|b| b.position);
        self.ball = match (seen_ball, self.ball) {
            (Some(p), Some((x, y, vx, vy, t, _)))
                if now > t && !jumped((x, y), (p.x_mm, p.y_mm), (now - t) as f64 * 1e-9, self.cfg.max_ball_speed_mm_s) =>
            {
                let dt = (now - t) as f64 * 1e-9;
                Some((p.x_mm, p.y_mm, a * (p.x_mm - x) / dt + (1.0 - a) * vx, a * (p.y_mm - y) / dt + (1.0 - a) * vy, now, 0))
            }
            (Some(p), _) => Some((p.x_mm, p.y_mm, 0.0, 0.0, now, 0)),
            (None, Some((x, y, vx, vy, t, m))) => Some((x, y, vx, vy, t, m + 1)),
            (None, None) => None,
        };
        let ball = self.ball.map(|(x, y, vx, vy, t, missing)| {
            let lost = now.saturating_sub(t) > self.cfg.max_missing_ns();
            let (nx, ny, nvx, nvy) = ball_ahead(x, y, vx, vy, now.saturating_sub(t) as f64 * 1e-9);
            let (px, py, _, _) = ball_ahead(nx, ny, nvx, nvy, dead as f64 * 1e-9);
            BallState {
                status: if lost { TrackStatus::Lost } else if missing == 0 { TrackStatus::Tracked } else { TrackStatus::Predicted } as i32,
                observed: Some(Point2 { x_mm: nx, y_mm: ny }),
                predicted: Some(Point2 { x_mm: px, y_mm: py }),
                velocity: Some(Velocity2 { vx_mm_s: nvx, vy_mm_s: nvy }),
                frames_missing: missing,
            }
        });
        let opponents = track_opponents(&mut self.opponents, &snapshot, now, &self.cfg);
        Ok(WorldData { header: ctx.header(), robots, opponents, ball, dead_time_s: dead as f64 * 1e-9, estimator: "smith".to_owned() })
    }

    fn reset(&mut self) {
        *self = Smith::new(self.cfg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{BallDetection, Header, RobotDetection, WheelCommand};

    fn snapshot(frame: u64, seen: bool, x: f64) -> Snapshot {
        Snapshot {
            header: Some(Header { frame, log_time_ns: frame * 30_000_000 }),
            robots: vec![RobotDetection { robot_id: 0, seen, pose: seen.then_some(Pose2 { x_mm: x, y_mm: 0.0, theta_rad: 0.0 }), confidence: 1.0, match_error_mm: 0.0 }],
            ball: Some(BallDetection { seen: true, position: Some(Point2 { x_mm: 100.0 + 10.0 * frame as f64, y_mm: 0.0 }) }),
            ..Default::default()
        }
    }

    fn command(frame: u64, v: f64) -> Velocities {
        Velocities {
            header: Some(Header { frame, log_time_ns: frame * 30_000_000 }),
            commands: vec![WheelCommand { robot_id: 0, speed_mm_s: v, left_mm_s: v, right_mm_s: v, ..Default::default() }],
        }
    }

    #[test]
    fn an_unseen_robot_is_predicted_for_a_bounded_time_then_lost() {
        let mut s = Smith::new(EstimatorConfig { acceleration_mm_s2: f64::INFINITY, ..EstimatorConfig::default() });
        // 300 mm/s forwards, seen for 10 frames (9 mm a frame).
        for f in 0..10u64 {
            let w = s.step(&Ctx::new(f, f * 30_000_000), (Current(snapshot(f, true, 9.0 * f as f64)), Latest(Some(command(f.saturating_sub(1), 300.0))))).unwrap();
            assert_eq!(w.robots[0].status, TrackStatus::Tracked as i32);
        }
        let mut statuses = Vec::new();
        for f in 10..25u64 {
            let w = s.step(&Ctx::new(f, f * 30_000_000), (Current(snapshot(f, false, 0.0)), Latest(Some(command(f - 1, 300.0))))).unwrap();
            statuses.push(w.robots[0].status);
            if f == 12 {
                // Predicted along the commands: about 9 mm a frame since the last sighting.
                let x = w.robots[0].observed.unwrap().x_mm;
                assert!((x - 9.0 * 12.0).abs() < 2.0, "{x}");
            }
        }
        // 300 ms of prediction (10 frames), then lost.
        assert_eq!(statuses.iter().filter(|s| **s == TrackStatus::Predicted as i32).count(), 10);
        assert_eq!(*statuses.last().unwrap(), TrackStatus::Lost as i32);
    }

    #[test]
    fn the_ball_is_predicted_one_dead_time_ahead_and_bounces() {
        let (x, y, vx, _) = ball_ahead(1000.0, 0.0, 1000.0, 0.0, 0.3);
        // Goal mouth: no bounce, it goes on.
        assert!(x > 1100.0 && vx > 0.0 && y == 0.0);
        let (x, _, vx, _) = ball_ahead(1000.0, 500.0, 1000.0, 0.0, 0.3);
        assert!(x < 1100.0 && vx < 0.0, "{x} {vx}");
    }
}
