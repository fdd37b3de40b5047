//! The two controllers of thesis 4.2 and the conversion to wheel speeds.
//! Pure functions of a pose and a goal.
//!
//! Robots are symmetric, so both controllers drive backwards when the goal
//! lies behind: the heading error is taken to the nearer of the robot's two
//! ends.

use std::f64::consts::{FRAC_PI_2, PI};

pub use crate::geom::V2;
use crate::geom::wrap_angle;

/// A robot's pose on the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: V2,
    pub theta_rad: f64,
    /// Signed speed along the heading, mm/s (positive forwards): which end
    /// leads now.
    pub speed_mm_s: f64,
}

/// A linear and angular velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    pub speed_mm_s: f64,
    pub angular_velocity_rad_s: f64,
}

/// The gains of both controllers (thesis defaults).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlGains {
    /// Cosine control: V_lin = K_p · d · cos(theta_e) + v_c, in 1/s.
    pub k_p: f64,
    /// Both controllers: V_ang = K_theta · theta_e, in 1/s.
    pub k_theta: f64,
    /// Pursuit stop profile s = D² / (c_a² + D²), in mm.
    pub c_a_mm: f64,
    /// Pursuit cruising speed, mm/s.
    pub pursuit_speed_mm_s: f64,
    /// Distance under which a robot counts as arrived and turns to the
    /// requested heading, mm.
    pub arrival_mm: f64,
    /// Largest centripetal acceleration ω·v before the wheels slip, mm/s².
    pub a_max_mm_s2: f64,
    /// A moving robot keeps its leading end until the goal is this far
    /// (rad) past the side, so it does not chatter between driving forwards
    /// and backwards when the goal is beside it.
    pub end_hysteresis_rad: f64,
    /// Speed above which a robot counts as moving for the hysteresis, mm/s.
    pub moving_mm_s: f64,
}

impl Default for ControlGains {
    fn default() -> Self {
        ControlGains {
            k_p: 0.3,
            k_theta: 8.0,
            c_a_mm: 129.0,
            pursuit_speed_mm_s: 1500.0,
            arrival_mm: 15.0,
            a_max_mm_s2: 6000.0,
            end_hysteresis_rad: 0.5,
            moving_mm_s: 100.0,
        }
    }
}

/// Heading error to `direction`, taken to the nearer robot end. Returns the
/// error and +1 to drive forwards or -1 to drive backwards.
fn error_to_nearer_end(theta: f64, direction: f64) -> (f64, f64) {
    let e = wrap_angle(direction - theta);
    if e.abs() > FRAC_PI_2 { (wrap_angle(e - PI), -1.0) } else { (e, 1.0) }
}

/// The end to drive with towards `direction`: the nearer one, except that a
/// moving robot keeps its leading end within the hysteresis band.
fn end_towards(pose: &Pose, direction: f64, gains: &ControlGains) -> (f64, f64) {
    let e = wrap_angle(direction - pose.theta_rad);
    let leading = if pose.speed_mm_s > gains.moving_mm_s {
        1.0
    } else if pose.speed_mm_s < -gains.moving_mm_s {
        -1.0
    } else {
        0.0
    };
    let forwards = match leading {
        l if l > 0.0 => e.abs() <= FRAC_PI_2 + gains.end_hysteresis_rad,
        l if l < 0.0 => e.abs() < FRAC_PI_2 - gains.end_hysteresis_rad,
        _ => e.abs() <= FRAC_PI_2,
    };
    if forwards { (e, 1.0) } else { (wrap_angle(e - PI), -1.0) }
}

/// Turn on the spot to `heading` (either end may face it when
/// `either_end`).
pub fn turn_to(pose: &Pose, heading: f64, gains: &ControlGains, either_end: bool) -> Twist {
    let e = if either_end { error_to_nearer_end(pose.theta_rad, heading).0 } else { wrap_angle(heading - pose.theta_rad) };
    Twist { speed_mm_s: 0.0, angular_velocity_rad_s: gains.k_theta * e }
}

/// Proportional cosine control (thesis 4.2.1):
/// V_lin = K_p · d · cos(theta_e) + v_c and V_ang = K_theta · theta_e, where
/// `pass_speed_mm_s` (v_c) lets the robot pass through the target. The sign
/// of v_c follows the driving direction.
pub fn cosine(pose: &Pose, target: V2, pass_speed_mm_s: f64, gains: &ControlGains) -> Twist {
    let to = target - pose.position;
    let d = to.norm();
    if d < gains.arrival_mm && pass_speed_mm_s == 0.0 {
        return Twist::default();
    }
    let direction = to.y.atan2(to.x);
    let full_error = wrap_angle(direction - pose.theta_rad);
    let (e, sign) = end_towards(pose, direction, gains);
    Twist {
        speed_mm_s: gains.k_p * d * full_error.cos() + sign * pass_speed_mm_s,
        angular_velocity_rad_s: gains.k_theta * e,
    }
}

/// Pure pursuit (thesis 4.2.2). The goal is transformed to robot
/// coordinates (x forwards, y to the left); the curvature is C = 2·y / D²
/// and the speed follows the stop profile s = D² / (c_a² + D²). Behind the
/// robot, the same law drives it backwards.
pub fn pursuit(pose: &Pose, goal: V2, gains: &ControlGains) -> Twist {
    let to = goal - pose.position;
    let d2 = to.norm_squared();
    if d2 < gains.arrival_mm * gains.arrival_mm {
        return Twist::default();
    }
    let (s, c) = pose.theta_rad.sin_cos();
    let x = c * to.x + s * to.y;
    let y = -s * to.x + c * to.y;
    // Drive with whichever end faces the goal (keeping the leading end
    // within the hysteresis band): backwards mirrors the frame.
    let (_, sign) = end_towards(pose, y.atan2(x) + pose.theta_rad, gains);
    let lateral = sign * y;
    let curvature = 2.0 * lateral / d2;
    let stop = d2 / (gains.c_a_mm * gains.c_a_mm + d2);
    let forward = gains.pursuit_speed_mm_s * stop;
    Twist { speed_mm_s: sign * forward, angular_velocity_rad_s: curvature * forward }
}

/// Curvature C = 2·y / D² of the arc through `goal` in robot coordinates
/// (positive to the left), for tests and displays.
pub fn pursuit_curvature(pose: &Pose, goal: V2) -> f64 {
    let to = goal - pose.position;
    let (s, c) = pose.theta_rad.sin_cos();
    2.0 * (-s * to.x + c * to.y) / to.norm_squared()
}

/// Slip prevention: when the centripetal acceleration |ω·v| exceeds a_max,
/// scale v and ω by the same factor sqrt(a_max / |ω·v|), which keeps the
/// curvature ω/v and brings ω·v down to a_max.
pub fn limit_slip(t: Twist, a_max_mm_s2: f64) -> Twist {
    let a = (t.speed_mm_s * t.angular_velocity_rad_s).abs();
    if a <= a_max_mm_s2 || a == 0.0 {
        return t;
    }
    let k = (a_max_mm_s2 / a).sqrt();
    Twist { speed_mm_s: t.speed_mm_s * k, angular_velocity_rad_s: t.angular_velocity_rad_s * k }
}

/// The drive of a differential robot.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Drive {
    /// Distance between the wheels' contact points, mm.
    pub wheel_base_mm: f64,
    /// Largest wheel surface speed, mm/s.
    pub max_wheel_mm_s: f64,
}

impl Default for Drive {
    fn default() -> Self {
        Drive { wheel_base_mm: 66.0, max_wheel_mm_s: 2500.0 }
    }
}

/// Wheel surface speeds, mm/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wheels {
    pub left_mm_s: f64,
    pub right_mm_s: f64,
}

impl Drive {
    /// Wheel speeds for a twist. When a wheel would pass its limit both are
    /// scaled by the same factor, which keeps the curvature.
    pub fn wheels(&self, t: Twist) -> (Wheels, Twist) {
        let half = self.wheel_base_mm / 2.0;
        let mut w = Wheels {
            left_mm_s: t.speed_mm_s - t.angular_velocity_rad_s * half,
            right_mm_s: t.speed_mm_s + t.angular_velocity_rad_s * half,
        };
        if !(w.left_mm_s.is_finite() && w.right_mm_s.is_finite()) {
            return (Wheels::default(), Twist::default());
        }
        let peak = w.left_mm_s.abs().max(w.right_mm_s.abs());
        if peak > self.max_wheel_mm_s {
            let k = self.max_wheel_mm_s / peak;
            w.left_mm_s *= k;
            w.right_mm_s *= k;
        }
        (w, self.twist(w))
    }

    /// The twist a pair of wheel speeds produces.
    pub fn twist(&self, w: Wheels) -> Twist {
        Twist {
            speed_mm_s: (w.left_mm_s + w.right_mm_s) / 2.0,
            angular_velocity_rad_s: (w.right_mm_s - w.left_mm_s) / self.wheel_base_mm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, theta: f64) -> Pose {
        Pose { position: V2::new(x, y), theta_rad: theta, speed_mm_s: 0.0 }
    }

    #[test]
    fn a_moving_robot_keeps_its_leading_end_for_a_goal_just_behind_its_side() {
        let g = ControlGains::default();
        // The goal is 100° off the heading: a robot at rest reverses, one
        // already driving forwards keeps going forwards and turns.
        let goal = V2::new(500.0 * 100f64.to_radians().cos(), 500.0 * 100f64.to_radians().sin());
        let still = at(0.0, 0.0, 0.0);
        let moving = Pose { speed_mm_s: 400.0, ..still };
        assert!(pursuit(&still, goal, &g).speed_mm_s < 0.0);
        assert!(pursuit(&moving, goal, &g).speed_mm_s > 0.0);
        assert!(cosine(&still, goal, 0.0, &g).angular_velocity_rad_s < 0.0);
        assert!(cosine(&moving, goal, 0.0, &g).angular_velocity_rad_s > 0.0);
        // Far past the band, even a moving robot reverses.
        let behind = V2::new(-500.0, 50.0);
        assert!(pursuit(&moving, behind, &g).speed_mm_s < 0.0);
    }

    #[test]
    fn cosine_follows_the_thesis_law() {
        let g = ControlGains::default();
        // Target 1000 mm ahead: pure forward at K_p·d.
        let t = cosine(&at(0.0, 0.0, 0.0), V2::new(1000.0, 0.0), 0.0, &g);
        assert!((t.speed_mm_s - 300.0).abs() < 1e-9 && t.angular_velocity_rad_s.abs() < 1e-12);
        // 30 degrees to the left: V_lin = K_p·d·cos(30°), V_ang = K_theta·30°.
        let a: f64 = 30f64.to_radians();
        let t = cosine(&at(0.0, 0.0, 0.0), V2::new(1000.0 * a.cos(), 1000.0 * a.sin()), 0.0, &g);
        assert!((t.speed_mm_s - 300.0 * a.cos()).abs() < 1e-9);
        assert!((t.angular_velocity_rad_s - 8.0 * a).abs() < 1e-9);
        // v_c adds a pass-through speed.
        let t = cosine(&at(0.0, 0.0, 0.0), V2::new(100.0, 0.0), 200.0, &g);
        assert!((t.speed_mm_s - 230.0).abs() < 1e-9);
    }

    #[test]
    fn cosine_backs_up_to_a_target_behind() {
        let t = cosine(&at(0.0, 0.0, 0.0), V2::new(-500.0, 10.0), 0.0, &ControlGains::default());
        assert!(t.speed_mm_s < -140.0, "{t:?}");
        // The back end turns towards the target: target slightly left behind -> turn right.
        assert!(t.angular_velocity_rad_s < 0.0 && t.angular_velocity_rad_s > -1.0, "{t:?}");
    }

    #[test]
    fn pursuit_curvature_sign_and_stop_profile() {
        let g = ControlGains::default();
        let robot = at(0.0, 0.0, 0.0);
        // A goal to the left bends left, to the right bends right.
        assert!(pursuit(&robot, V2::new(500.0, 200.0), &g).angular_velocity_rad_s > 0.0);
        assert!(pursuit(&robot, V2::new(500.0, -200.0), &g).angular_velocity_rad_s < 0.0);
        let goal = V2::new(300.0, 400.0);
        let c = pursuit_curvature(&robot, goal);
        assert!((c - 2.0 * 400.0 / 250_000.0).abs() < 1e-12);
        let t = pursuit(&robot, goal, &g);
        assert!((t.angular_velocity_rad_s / t.speed_mm_s - c).abs() < 1e-12);
        // Stop profile: at D = c_a the speed is half the cruising speed.
        let t = pursuit(&robot, V2::new(129.0, 0.0), &g);
        assert!((t.speed_mm_s - 750.0).abs() < 1e-9, "{t:?}");
        // Far away it approaches the cruising speed, close by it falls to zero.
        assert!(pursuit(&robot, V2::new(5000.0, 0.0), &g).speed_mm_s > 1490.0);
        assert!(pursuit(&robot, V2::new(20.0, 0.0), &g).speed_mm_s < 40.0);
        // Behind: drives backwards.
        assert!(pursuit(&robot, V2::new(-800.0, 0.0), &g).speed_mm_s < -1000.0);
    }

    #[test]
    fn slip_limiting_keeps_omega_v_at_most_a_max_and_the_curvature() {
        for (v, w) in [(2000.0, 8.0), (-1500.0, 6.0), (300.0, -20.0), (100.0, 0.5)] {
            let t = Twist { speed_mm_s: v, angular_velocity_rad_s: w };
            let l = limit_slip(t, 6000.0);
            assert!((l.speed_mm_s * l.angular_velocity_rad_s).abs() <= 6000.0 + 1e-6);
            assert!((l.angular_velocity_rad_s / l.speed_mm_s - w / v).abs() < 1e-12);
            if (v * w).abs() <= 6000.0 {
                assert_eq!(l, t);
            }
        }
    }

    #[test]
    fn wheel_saturation_keeps_curvature() {
        let drive = Drive { wheel_base_mm: 66.0, max_wheel_mm_s: 1000.0 };
        let t = Twist { speed_mm_s: 1500.0, angular_velocity_rad_s: 10.0 };
        let (w, out) = drive.wheels(t);
        assert!(w.left_mm_s.abs() <= 1000.0 + 1e-9 && w.right_mm_s.abs() <= 1000.0 + 1e-9);
        assert!((out.angular_velocity_rad_s / out.speed_mm_s - t.angular_velocity_rad_s / t.speed_mm_s).abs() < 1e-12);
        assert!((w.right_mm_s - 1000.0).abs() < 1e-9);
        let (w, _) = drive.wheels(Twist { speed_mm_s: f64::NAN, angular_velocity_rad_s: 0.0 });
        assert_eq!(w, Wheels::default());
    }
}
