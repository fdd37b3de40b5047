//! Match events found in what was seen: the one definition of a shot, which
//! `mi20 stats` counts and `mi20 view` marks. Pure functions of scenes.

use super::Thresholds;
use crate::field::{GOAL_WIDTH_MM, HALF_LENGTH_MM, HALF_WIDTH_MM};
use crate::geom::{segment_distance, V2};
use crate::msg::v1::{SimTruth, Snapshot, Team};

/// Ball and robots in one frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scene {
    pub t_ns: u64,
    pub ball: Option<(f64, f64)>,
    /// (team, robot id if known, x, y)
    pub robots: Vec<(Team, Option<u32>, f64, f64)>,
}

impl Scene {
    /// The ground truth of a simulated frame.
    pub fn of_truth(t_ns: u64, t: &SimTruth) -> Scene {
        Scene {
            t_ns,
            ball: t.ball.and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm)),
            robots: t
                .robots
                .iter()
                .filter_map(|r| r.pose.map(|p| (Team::try_from(r.team).unwrap_or(Team::Unspecified), Some(r.robot_id), p.x_mm, p.y_mm)))
                .collect(),
        }
    }

    /// What vision saw: our robots by id, the opponents without.
    pub fn of_snapshot(t_ns: u64, s: &Snapshot) -> Scene {
        let ball = s.ball.filter(|b| b.seen).and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm));
        let mut robots: Vec<_> =
            s.robots.iter().filter(|r| r.seen).filter_map(|r| r.pose.map(|p| (Team::Home, Some(r.robot_id), p.x_mm, p.y_mm))).collect();
        robots.extend(s.opponents.iter().filter_map(|o| o.position).map(|p| (Team::Away, None, p.x_mm, p.y_mm)));
        Scene { t_ns, ball, robots }
    }
}

/// A shot with when and where it was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedShot {
    pub t_ns: u64,
    pub team: Team,
    pub robot_id: Option<u32>,
    pub on_goal: bool,
    /// Where the ball was when it was struck.
    pub x_mm: f64,
    pub y_mm: f64,
    /// The ball's speed over the frame it was struck in.
    pub speed_mm_s: f64,
}

/// Finds shots frame by frame (see the definition in [`super`]).
#[derive(Debug, Default)]
pub(crate) struct ShotDetector {
    last: Option<Scene>,
    prev_speed: f64,
}

impl ShotDetector {
    /// The next frame's scene; a shot when one was struck since the last.
    pub fn push(&mut self, scene: Scene, th: &Thresholds) -> Option<TimedShot> {
        let last = self.last.replace(scene);
        let (Some(w0), Some(w1)) = (last.as_ref(), self.last.as_ref()) else { return None };
        let (Some(a), Some(b)) = (w0.ball, w1.ball) else {
            self.prev_speed = 0.0;
            return None;
        };
        let dt = (w1.t_ns.saturating_sub(w0.t_ns)) as f64 * 1e-9;
        if dt <= 0.0 || dt > 0.1 {
            self.prev_speed = 0.0;
            return None;
        }
        let (vx, vy) = ((b.0 - a.0) / dt, (b.1 - a.1) / dt);
        let speed = vx.hypot(vy);
        if speed > th.placed_speed_mm_s {
            self.prev_speed = 0.0;
            return None;
        }
        let rising = speed >= th.shot_speed_mm_s && self.prev_speed < th.shot_speed_mm_s;
        self.prev_speed = speed;
        if !rising {
            return None;
        }
        let (pa, pb) = (V2::new(a.0, a.1), V2::new(b.0, b.1));
        let (team, robot_id, _, _) = w0
            .robots
            .iter()
            .map(|r| (segment_distance(pa, pb, V2::new(r.2, r.3)).0, r))
            .filter(|(d, _)| *d <= th.contact_mm)
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map(|(_, r)| *r)?;
        let goal_x = if team == Team::Home { HALF_LENGTH_MM } else { -HALF_LENGTH_MM };
        if (goal_x - b.0) * vx <= 0.0 {
            return None;
        }
        let y = b.1 + vy * (goal_x - b.0) / vx;
        (y.abs() <= HALF_WIDTH_MM).then_some(TimedShot {
            t_ns: w1.t_ns,
            team,
            robot_id,
            on_goal: y.abs() <= GOAL_WIDTH_MM / 2.0,
            x_mm: a.0,
            y_mm: a.1,
            speed_mm_s: speed,
        })
    }
}

/// Every shot in `scenes`, in order.
pub(crate) fn shots_at(scenes: &[Scene], th: &Thresholds) -> Vec<TimedShot> {
    let mut detector = ShotDetector::default();
    scenes.iter().filter_map(|s| detector.push(s.clone(), th)).collect()
}
