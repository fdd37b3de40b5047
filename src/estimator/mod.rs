//! The state estimator: Snapshot (and the control history) in, WorldData
//! out. Pure code, no I/O.
//!
//! * `smith` (default): smoothed differences and the Smith predictor over
//!   the control history (thesis 4.3).
//! * `kalman`: an EKF per robot with the control history as its input, and
//!   a constant-velocity ball filter with wall bounces.
//! * `differences`, `smoothed`: plain filtered differences, no prediction.
//! * [`deadtime`]: calibrating the dead time from a log.

pub mod deadtime;
pub mod differences;
pub mod history;
pub mod kalman;
pub mod smith;

use crate::field::{BALL_RADIUS_MM, MIROSOT};
use crate::msg::v1::{Pose2, RobotState, Snapshot, Team, TrackStatus, Velocity2};

/// Estimator settings.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// The dead time the predictor assumes; `mi20 calibrate dead-time` measures it.
    pub dead_time_ms: f64,
    /// Weight of the newest difference in the smoothed velocities (0..1].
    pub smoothing: f64,
    /// How long an unseen object is predicted before it is reported lost.
    pub max_missing_ms: f64,
    /// Opponent detections further than this from a track start a new one.
    pub opponent_gate_mm: f64,
    /// Wheel acceleration the predictor assumes, mm/s² (`mi20 calibrate
    /// dead-time` fits it too).
    pub acceleration_mm_s2: f64,
    pub wheel_base_mm: f64,
    /// A robot seen to move faster than this between two sightings has
    /// jumped, mm/s: the referee placed it, or vision swapped two ids. Its
    /// track starts afresh instead of reading the jump as speed.
    pub max_robot_speed_mm_s: f64,
    /// The same for the ball, which a kick-off or a free ball puts down
    /// elsewhere, mm/s.
    pub max_ball_speed_mm_s: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            dead_time_ms: 99.0,
            smoothing: 0.5,
            max_missing_ms: 300.0,
            opponent_gate_mm: 150.0,
            acceleration_mm_s2: 20_000.0,
            wheel_base_mm: 66.0,
            max_robot_speed_mm_s: 4000.0,
            max_ball_speed_mm_s: 6000.0,
        }
    }
}

impl EstimatorConfig {
    pub fn dead_time_ns(&self) -> u64 {
        (self.dead_time_ms.max(0.0) * 1e6).round() as u64
    }

    pub fn drive(&self) -> history::Drive {
        history::Drive { wheel_base_mm: self.wheel_base_mm, accel_mm_s2: self.acceleration_mm_s2 }
    }

    pub fn max_missing_ns(&self) -> u64 {
        (self.max_missing_ms.max(0.0) * 1e6).round() as u64
    }
}

/// Whether going from `from` to `to` in `dt_s` seconds is faster than
/// `max_mm_s`: a jump, not a motion.
pub fn jumped(from: (f64, f64), to: (f64, f64), dt_s: f64, max_mm_s: f64) -> bool {
    (to.0 - from.0).hypot(to.1 - from.1) > max_mm_s * dt_s
}

/// Record the newest commands and forget those that can no longer act.
pub fn update_history(history: &mut history::ControlHistory, velocities: Option<&crate::msg::v1::Velocities>, now_ns: u64, cfg: &EstimatorConfig) {
    if let Some(v) = velocities {
        history.push(v);
    }
    history.prune(now_ns, 2 * cfg.dead_time_ns() + cfg.max_missing_ns());
}

/// Reflect a ball that has left the field through a wall (not the goal
/// mouths) back in.
pub fn bounce(mut x: f64, mut y: f64, mut vx: f64, mut vy: f64) -> (f64, f64, f64, f64) {
    let (lx, ly) = (MIROSOT.half_length_mm() - BALL_RADIUS_MM, MIROSOT.half_width_mm() - BALL_RADIUS_MM);
    if y.abs() > ly {
        y = (2.0 * ly).copysign(y) - y;
        vy = -vy;
    }
    if x.abs() > lx && y.abs() > MIROSOT.goal_width_mm / 2.0 {
        x = (2.0 * lx).copysign(x) - x;
        vx = -vx;
    }
    (x, y, vx, vy)
}

/// Where a ball at (x, y) moving at (vx, vy) is after `dt` seconds, with
/// bounces off the walls (1 ms steps).
pub fn ball_ahead(x: f64, y: f64, vx: f64, vy: f64, dt: f64) -> (f64, f64, f64, f64) {
    let steps = (dt / 0.001).ceil().max(1.0) as usize;
    let h = dt / steps as f64;
    let mut s = (x, y, vx, vy);
    for _ in 0..steps {
        s = bounce(s.0 + s.2 * h, s.1 + s.3 * h, s.2, s.3);
    }
    s
}

/// An opponent track.
#[derive(Clone, Copy, Debug)]
pub struct OpponentTrack {
    pub id: u32,
    pub x: f64,
    pub y: f64,
    pub vx: f64,
    pub vy: f64,
    pub seen_ns: u64,
}

/// The opponents vision saw, associated with the tracks: first each
/// detection with the nearest track within the gate (greedy by distance);
/// then, where there would be more tracks than the opponents vision
/// expects (`Snapshot::expected_opponents`), each detection left with the
/// nearest track left, however far (a kick-off, a free ball, any jump of
/// the world: the robot is the same one, somewhere else); then new tracks
/// for the rest, up to the expected count, with the lowest free ids. So an
/// opponent keeps its id through a kick-off and no old track lingers
/// beside the new one. A log from before the expectation was stated (0)
/// keeps every detection a track. Velocities are smoothed, and restart at
/// a jump.
pub fn track_opponents(tracks: &mut Vec<OpponentTrack>, snapshot: &Snapshot, now: u64, cfg: &EstimatorConfig) -> Vec<RobotState> {
    let detections: Vec<(f64, f64)> = snapshot.opponents.iter().filter_map(|o| o.position).map(|p| (p.x_mm, p.y_mm)).collect();
    let limit = if snapshot.expected_opponents > 0 { snapshot.expected_opponents as usize } else { usize::MAX };
    let (mut used_t, mut used_d) = (vec![false; tracks.len()], vec![false; detections.len()]);
    let a = cfg.smoothing;
    let associate = |gate: f64, used_t: &mut [bool], used_d: &mut [bool], tracks: &mut [OpponentTrack]| {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ti, t) in tracks.iter().enumerate().filter(|(ti, _)| !used_t[*ti]) {
            for (di, d) in detections.iter().enumerate().filter(|(di, _)| !used_d[*di]) {
                let dist = (t.x - d.0).hypot(t.y - d.1);
                if dist < gate {
                    pairs.push((dist, ti, di));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        for (dist, ti, di) in pairs {
            if used_t[ti] || used_d[di] {
                continue;
            }
            used_t[ti] = true;
            used_d[di] = true;
            let t = &mut tracks[ti];
            let (x, y) = detections[di];
            if dist >= cfg.opponent_gate_mm {
                // A jump: the same robot elsewhere, at rest as far as we know.
                (t.vx, t.vy) = (0.0, 0.0);
            } else if now > t.seen_ns {
                let dt = (now - t.seen_ns) as f64 * 1e-9;
                t.vx = a * (x - t.x) / dt + (1.0 - a) * t.vx;
                t.vy = a * (y - t.y) / dt + (1.0 - a) * t.vy;
            }
            t.x = x;
            t.y = y;
            t.seen_ns = now;
        }
    };
    associate(cfg.opponent_gate_mm, &mut used_t, &mut used_d, tracks);
    let free_detections = used_d.iter().filter(|u| !**u).count();
    if tracks.len() + free_detections > limit {
        associate(f64::INFINITY, &mut used_t, &mut used_d, tracks);
    }
    for (di, d) in detections.iter().enumerate() {
        if !used_d[di] && tracks.len() < limit {
            let id = (0..).find(|id| !tracks.iter().any(|t| t.id == *id)).unwrap_or(0);
            tracks.push(OpponentTrack { id, x: d.0, y: d.1, vx: 0.0, vy: 0.0, seen_ns: now });
        }
    }
    tracks.retain(|t| now.saturating_sub(t.seen_ns) <= cfg.max_missing_ns());
    tracks.sort_by_key(|t| t.id);
    tracks
        .iter()
        .map(|t| {
            let stale = t.seen_ns < now;
            let p = Some(Pose2 { x_mm: t.x, y_mm: t.y, theta_rad: 0.0 });
            RobotState {
                robot_id: t.id,
                team: Team::Away as i32,
                status: if stale { TrackStatus::Predicted } else { TrackStatus::Tracked } as i32,
                observed: p,
                predicted: p,
                velocity: Some(Velocity2 { vx_mm_s: t.vx, vy_mm_s: t.vy }),
                frames_missing: u32::from(stale),
                ..RobotState::default()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{BallDetection, Header, Point2, RobotDetection, Velocities, WorldData};
    use crate::runtime::{Ctx, Current, Latest, Stage};

    fn snapshot(frame: u64, robot_x: f64, ball_x: f64) -> Snapshot {
        Snapshot {
            header: Some(Header { frame, log_time_ns: frame * 30_000_000 }),
            robots: vec![RobotDetection { robot_id: 0, seen: true, pose: Some(Pose2 { x_mm: robot_x, y_mm: 0.0, theta_rad: 0.0 }), confidence: 1.0, match_error_mm: 0.0 }],
            ball: Some(BallDetection { seen: true, position: Some(Point2 { x_mm: ball_x, y_mm: 300.0 }) }),
            ..Default::default()
        }
    }

    /// A robot and a ball moving at 1500 mm/s, then put down 1000 mm away
    /// (a kick-off): the speeds before are kept, and after the jump the
    /// tracks start afresh instead of reporting 33 m/s.
    fn jumps_restart_the_tracks<S>(mut stage: S)
    where
        S: Stage<Input = (Current<Snapshot>, Latest<Velocities>), Output = WorldData>,
    {
        let mut step = |f: u64, x: f64| stage.step(&Ctx::new(f, f * 30_000_000), (Current(snapshot(f, x, x)), Latest(None))).unwrap();
        let mut w = WorldData::default();
        for f in 0..10u64 {
            w = step(f, -500.0 + 45.0 * f as f64);
        }
        let ball_vx = |w: &WorldData| w.ball.as_ref().unwrap().velocity.unwrap().vx_mm_s;
        assert!((w.robots[0].speed_mm_s - 1500.0).abs() < 150.0, "robot {}", w.robots[0].speed_mm_s);
        assert!((ball_vx(&w) - 1500.0).abs() < 150.0, "ball {}", ball_vx(&w));
        let w = step(10, -1000.0);
        assert!(w.robots[0].speed_mm_s.abs() < 1.0, "robot after the jump {}", w.robots[0].speed_mm_s);
        assert!(ball_vx(&w).abs() < 1.0, "ball after the jump {}", ball_vx(&w));
        assert_eq!(w.robots[0].observed.unwrap().x_mm, -1000.0);
    }

    #[test]
    fn opponents_keep_their_ids_through_a_kick_off_and_never_outnumber_the_expected() {
        let cfg = EstimatorConfig::default();
        let at = |xs: &[(f64, f64)], expected: u32| Snapshot {
            opponents: xs.iter().map(|&(x, y)| crate::msg::v1::OpponentDetection { position: Some(Point2 { x_mm: x, y_mm: y }), area_px: 0.0 }).collect(),
            expected_opponents: expected,
            ..Default::default()
        };
        let mut tracks = Vec::new();
        let before = [(-800.0, 0.0), (-400.0, 300.0), (0.0, -300.0), (400.0, 500.0), (800.0, -600.0)];
        for f in 0..5u64 {
            track_opponents(&mut tracks, &at(&before, 5), f * 30_000_000, &cfg);
        }
        let ids = |tracks: &[OpponentTrack]| tracks.iter().map(|t| (t.id, t.x.round() as i64)).collect::<Vec<_>>();
        assert_eq!(ids(&tracks), vec![(0, -800), (1, -400), (2, 0), (3, 400), (4, 800)]);
        // The kick-off: four of them put down far away, one where it was.
        let after = [(-790.0, 0.0), (300.0, 100.0), (300.0, -100.0), (600.0, 200.0), (600.0, -200.0)];
        let out = track_opponents(&mut tracks, &at(&after, 5), 5 * 30_000_000, &cfg);
        assert_eq!(out.len(), 5, "no old track lingers beside the new ones");
        assert!(out.iter().all(|r| r.robot_id < 5), "{out:?}");
        assert_eq!(tracks[0].x, -790.0, "the robot that stayed keeps its id");
        assert!(out.iter().all(|r| r.velocity.unwrap().vx_mm_s.abs() < 500.0), "a jump is no speed: {out:?}");
        // A sixth detection (a false one) makes no sixth track.
        let six = [(-790.0, 0.0), (300.0, 100.0), (300.0, -100.0), (600.0, 200.0), (600.0, -200.0), (0.0, 800.0)];
        assert_eq!(track_opponents(&mut tracks, &at(&six, 5), 6 * 30_000_000, &cfg).len(), 5);
        // A log from before the expectation was stated keeps each detection.
        let mut old = Vec::new();
        assert_eq!(track_opponents(&mut old, &at(&six, 0), 0, &cfg).len(), 6);
    }

    #[test]
    fn a_robot_or_ball_put_down_elsewhere_starts_a_new_track_in_both_estimators() {
        jumps_restart_the_tracks(smith::Smith::new(EstimatorConfig::default()));
        jumps_restart_the_tracks(kalman::Kalman::new(EstimatorConfig::default()));
    }
}
