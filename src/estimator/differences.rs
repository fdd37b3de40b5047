//! Velocities from exponentially smoothed differences of consecutive
//! snapshots. `alpha` = 1 gives raw differences; smaller values smooth more.
//! No dead-time prediction: `predicted` equals `observed`. An object unseen
//! for longer than the config's `max_missing_ms` is reported lost.

use std::collections::BTreeMap;

use crate::msg::v1::{
    BallState, Point2, Pose2, RobotState, Snapshot, Team, TrackStatus, Velocity2, WorldData,
};
use crate::runtime::{Ctx, Current, Stage, StageError};

#[derive(Clone, Copy, Debug, Default)]
struct Track {
    x: f64,
    y: f64,
    theta: f64,
    vx: f64,
    vy: f64,
    omega: f64,
    time_ns: u64,
    frames_missing: u32,
}

/// The finite-difference estimator.
pub struct Differences {
    name: &'static str,
    alpha: f64,
    max_missing_ns: u64,
    robots: BTreeMap<u32, Track>,
    ball: Option<Track>,
}

impl Differences {
    /// `alpha` in (0, 1]: weight of the newest difference; `config` says
    /// how long an unseen object is kept.
    pub fn new(name: &'static str, alpha: f64, config: &crate::estimator::EstimatorConfig) -> Result<Differences, StageError> {
        if !(alpha > 0.0 && alpha <= 1.0) {
            return Err(StageError::Config {
                slot: "estimator".to_owned(),
                implementation: name.to_owned(),
                reason: format!("alpha must lie in (0, 1], got {alpha}"),
            });
        }
        Ok(Differences { name, alpha, max_missing_ns: config.max_missing_ns(), robots: BTreeMap::new(), ball: None })
    }

    fn update(&self, old: Option<Track>, x: f64, y: f64, theta: f64, time_ns: u64) -> Track {
        let Some(old) = old.filter(|o| time_ns > o.time_ns) else {
            return Track { x, y, theta, time_ns, ..Track::default() };
        };
        let dt = (time_ns - old.time_ns) as f64 * 1e-9;
        let a = self.alpha;
        let dtheta = crate::geom::wrap_angle(theta - old.theta);
        Track {
            x,
            y,
            theta,
            vx: a * (x - old.x) / dt + (1.0 - a) * old.vx,
            vy: a * (y - old.y) / dt + (1.0 - a) * old.vy,
            omega: a * dtheta / dt + (1.0 - a) * old.omega,
            time_ns,
            frames_missing: 0,
        }
    }
}

/// Tracked when seen this frame, predicted while unseen for at most
/// `max_missing_ns` since it was last seen, then lost.
fn status(track: &Track, now_ns: u64, max_missing_ns: u64) -> i32 {
    if track.frames_missing == 0 {
        TrackStatus::Tracked as i32
    } else if now_ns.saturating_sub(track.time_ns) <= max_missing_ns {
        TrackStatus::Predicted as i32
    } else {
        TrackStatus::Lost as i32
    }
}

impl Stage for Differences {
    type Input = Current<Snapshot>;
    type Output = WorldData;

    fn step(&mut self, ctx: &Ctx, Current(snapshot): Current<Snapshot>) -> Result<WorldData, StageError> {
        let mut robots = Vec::new();
        for det in &snapshot.robots {
            let old = self.robots.get(&det.robot_id).copied();
            let track = match (det.seen, det.pose) {
                (true, Some(p)) => self.update(old, p.x_mm, p.y_mm, p.theta_rad, ctx.log_time_ns),
                _ => match old {
                    Some(mut t) => {
                        t.frames_missing += 1;
                        t
                    }
                    None => continue,
                },
            };
            self.robots.insert(det.robot_id, track);
            let pose = Some(Pose2 { x_mm: track.x, y_mm: track.y, theta_rad: track.theta });
            robots.push(RobotState {
                robot_id: det.robot_id,
                team: Team::Home as i32,
                status: status(&track, ctx.log_time_ns, self.max_missing_ns),
                observed: pose,
                predicted: pose,
                velocity: Some(Velocity2 { vx_mm_s: track.vx, vy_mm_s: track.vy }),
                speed_mm_s: track.vx * track.theta.cos() + track.vy * track.theta.sin(),
                angular_velocity_rad_s: track.omega,
                frames_missing: track.frames_missing,
            });
        }
        let opponents = snapshot
            .opponents
            .iter()
            .enumerate()
            .filter_map(|(i, o)| o.position.map(|p| (i, p)))
            .map(|(i, p)| RobotState {
                robot_id: i as u32,
                team: Team::Away as i32,
                status: TrackStatus::Tracked as i32,
                observed: Some(Pose2 { x_mm: p.x_mm, y_mm: p.y_mm, theta_rad: 0.0 }),
                predicted: Some(Pose2 { x_mm: p.x_mm, y_mm: p.y_mm, theta_rad: 0.0 }),
                ..RobotState::default()
            })
            .collect();
        let seen_ball = snapshot.ball.filter(|b| b.seen).and_then(|b| b.position);
        self.ball = match (seen_ball, self.ball) {
            (Some(p), old) => Some(self.update(old, p.x_mm, p.y_mm, 0.0, ctx.log_time_ns)),
            (None, Some(mut t)) => {
                t.frames_missing += 1;
                Some(t)
            }
            (None, None) => None,
        };
        let ball = self.ball.map(|t| BallState {
            status: status(&t, ctx.log_time_ns, self.max_missing_ns),
            observed: Some(Point2 { x_mm: t.x, y_mm: t.y }),
            predicted: Some(Point2 { x_mm: t.x, y_mm: t.y }),
            velocity: Some(Velocity2 { vx_mm_s: t.vx, vy_mm_s: t.vy }),
            frames_missing: t.frames_missing,
        });
        Ok(WorldData {
            header: ctx.header(),
            robots,
            opponents,
            ball,
            dead_time_s: 0.0,
            estimator: self.name.to_owned(),
        })
    }

    fn reset(&mut self) {
        self.robots.clear();
        self.ball = None;
    }
}
