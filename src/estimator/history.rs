//! The control history and the Smith prediction over it (thesis 4.3).
//!
//! A command sent at time s acts on the robot from s + dead time until the
//! next command takes over. Vision sees the robot now; the commands sent
//! during the last dead time have not acted yet. The Smith predictor
//! integrates a differential-drive model over them to say where the robot
//! will be one dead time from now, which is where a new command starts.

use std::collections::{BTreeMap, VecDeque};

use crate::msg::v1::Velocities;

/// (linear mm/s, angular rad/s) per robot, as sent at one time.
type Sent = BTreeMap<u32, (f64, f64)>;

/// Commands sent, by time.
#[derive(Clone, Debug, Default)]
pub struct ControlHistory {
    entries: VecDeque<(u64, Sent)>,
    last_frame: Option<u64>,
}

/// What the predictor assumes of the robots' drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drive {
    pub wheel_base_mm: f64,
    /// Wheel acceleration limit, mm/s² (infinite: instant motors).
    pub accel_mm_s2: f64,
}

impl Drive {
    pub fn instant() -> Drive {
        Drive { wheel_base_mm: 66.0, accel_mm_s2: f64::INFINITY }
    }

    /// (left, right) wheel speeds of a twist.
    pub fn wheels(&self, v: f64, w: f64) -> (f64, f64) {
        (v - w * self.wheel_base_mm / 2.0, v + w * self.wheel_base_mm / 2.0)
    }

    pub fn twist(&self, (l, r): (f64, f64)) -> (f64, f64) {
        ((l + r) / 2.0, (r - l) / self.wheel_base_mm)
    }
}

/// A pose, mm and rad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

/// Move along an arc at (v, ω) for `dt` seconds.
pub fn integrate(p: Pose, v: f64, omega: f64, dt: f64) -> Pose {
    if dt <= 0.0 {
        return p;
    }
    if omega.abs() < 1e-6 {
        return Pose { x: p.x + v * p.theta.cos() * dt, y: p.y + v * p.theta.sin() * dt, theta: p.theta };
    }
    let theta = p.theta + omega * dt;
    let r = v / omega;
    Pose { x: p.x + r * (theta.sin() - p.theta.sin()), y: p.y - r * (theta.cos() - p.theta.cos()), theta: wrap(theta) }
}

pub use crate::geom::wrap_angle as wrap;

impl ControlHistory {
    /// Record the commands of a Velocities message (once per frame).
    pub fn push(&mut self, velocities: &Velocities) {
        let Some(h) = velocities.header else { return };
        if self.last_frame == Some(h.frame) {
            return;
        }
        self.last_frame = Some(h.frame);
        let sent = velocities.commands.iter().map(|c| (c.robot_id, (c.speed_mm_s, c.angular_velocity_rad_s))).collect();
        self.entries.push_back((h.log_time_ns, sent));
    }

    /// Drop what can no longer act after `now_ns` with dead time `dead_ns`,
    /// keeping the command in effect at the oldest time still needed.
    pub fn prune(&mut self, now_ns: u64, keep_ns: u64) {
        let horizon = now_ns.saturating_sub(keep_ns);
        while self.entries.len() >= 2 && self.entries[1].0 <= horizon {
            self.entries.pop_front();
        }
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The command acting on `robot_id` at time `t_ns`: the latest sent at
    /// or before `t_ns - dead_ns`.
    pub fn acting(&self, robot_id: u32, t_ns: u64, dead_ns: u64) -> Option<(f64, f64)> {
        let sent_by = t_ns.checked_sub(dead_ns)?;
        self.entries.iter().rev().find(|(s, _)| *s <= sent_by).and_then(|(_, m)| m.get(&robot_id).copied())
    }

    /// Integrate `robot_id` from `pose` at `from_ns` to `to_ns` under the
    /// commands acting in between, with instant motors. Times with no known
    /// command keep still.
    pub fn predict(&self, robot_id: u32, pose: Pose, from_ns: u64, to_ns: u64, dead_ns: u64) -> Pose {
        self.predict_with(robot_id, pose, None, from_ns, to_ns, dead_ns, &Drive::instant())
    }

    /// Like [`ControlHistory::predict`], with motors that start at `speed`
    /// (v, ω) and reach each command no faster than `drive` allows; the
    /// wheels are integrated in 5 ms steps.
    #[allow(clippy::too_many_arguments)]
    pub fn predict_with(
        &self,
        robot_id: u32,
        pose: Pose,
        speed: Option<(f64, f64)>,
        from_ns: u64,
        to_ns: u64,
        dead_ns: u64,
        drive: &Drive,
    ) -> Pose {
        let mut p = pose;
        let mut t = from_ns;
        let mut wheels = speed.map(|(v, w)| drive.wheels(v, w));
        // Times within (from, to] at which a new command starts acting.
        let switches = self.entries.iter().map(|(s, _)| s + dead_ns).filter(|&a| a > from_ns && a < to_ns);
        for at in switches.chain(std::iter::once(to_ns)) {
            if at <= t {
                continue;
            }
            if let Some((v, w)) = self.acting(robot_id, t, dead_ns) {
                let target = drive.wheels(v, w);
                let span = (at - t) as f64 * 1e-9;
                if drive.accel_mm_s2.is_finite() {
                    let steps = (span / 0.005).ceil().max(1.0) as usize;
                    let h = span / steps as f64;
                    let mut current = wheels.unwrap_or(target);
                    for _ in 0..steps {
                        let dv = drive.accel_mm_s2 * h;
                        current = ((current.0 + (target.0 - current.0).clamp(-dv, dv)), (current.1 + (target.1 - current.1).clamp(-dv, dv)));
                        let (v, w) = drive.twist(current);
                        p = integrate(p, v, w, h);
                    }
                    wheels = Some(current);
                } else {
                    p = integrate(p, v, w, span);
                    wheels = Some(target);
                }
            }
            t = at;
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{Header, WheelCommand};

    fn sent(frame: u64, v: f64, w: f64) -> Velocities {
        Velocities {
            header: Some(Header { frame, log_time_ns: frame * 30_000_000 }),
            commands: vec![WheelCommand { robot_id: 1, speed_mm_s: v, angular_velocity_rad_s: w, ..Default::default() }],
        }
    }

    #[test]
    fn an_arc_of_a_quarter_turn() {
        let p = integrate(Pose::default(), 100.0 * std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2, 1.0);
        assert!((p.x - 100.0).abs() < 1e-9 && (p.y - 100.0).abs() < 1e-9 && (p.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn prediction_integrates_the_commands_that_have_not_acted_yet() {
        let mut h = ControlHistory::default();
        // 500 mm/s from frame 0, 1000 mm/s from frame 2.
        h.push(&sent(0, 500.0, 0.0));
        h.push(&sent(1, 500.0, 0.0));
        h.push(&sent(2, 1000.0, 0.0));
        h.push(&sent(2, 9999.0, 0.0)); // the same frame again is ignored
        let dead = 90_000_000;
        // At frame 3 (90 ms) the command of frame 0 starts acting; over the next
        // 90 ms: 60 ms at 500 (frames 0, 1) and 30 ms at 1000 (frame 2).
        let p = h.predict(1, Pose::default(), 90_000_000, 180_000_000, dead);
        assert!((p.x - (0.06 * 500.0 + 0.03 * 1000.0)).abs() < 1e-9, "{p:?}");
        assert_eq!(h.acting(1, 140_000_000, dead), Some((500.0, 0.0)));
        assert_eq!(h.acting(1, 150_000_000, dead), Some((1000.0, 0.0)));
        assert_eq!(h.acting(1, 30_000_000, dead), None);
        h.prune(180_000_000, 2 * dead);
        assert!(!h.is_empty());
    }
}
