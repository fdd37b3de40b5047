//! The motion stage: ActionSet + WorldData in, Velocities out. Pure code.
//!
//! For each Action it picks the controller the Action names (pure pursuit
//! for reactive motion, proportional cosine for line-keeping defence, direct
//! velocities, or halt), steers around the other robots with the configured
//! avoidance method, limits slip, watches for a stuck robot and converts the
//! result to wheel speeds that keep the curvature when a wheel saturates.
//! Role switching is the strategy's business: motion drives whatever robot
//! an Action names.

pub mod astar;
pub mod avoid;
pub mod control;
pub mod stuck;

use std::collections::BTreeMap;

use avoid::{AvoidConfig, AvoidanceKind, Obstacle};
use control::{ControlGains, Drive, Pose, Twist, V2};
use stuck::{StuckConfig, StuckDetector, StuckEvent};

use crate::msg::v1::{
    Action, ActionSet, Controller, MotionEvent, MotionEventKind, MotionPaths, PlanType, PlannedPath, Point2,
    RecoveryOutcome, RobotState, TrackStatus, Velocities, WheelCommand, WorldData,
};
use crate::runtime::{Ctx, Current, Stage, StageError};

/// Everything motion can be tuned with.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    pub gains: ControlGains,
    pub drive: Drive,
    pub avoidance: AvoidanceKind,
    pub avoid: AvoidConfig,
    pub stuck: StuckConfig,
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            gains: ControlGains::default(),
            drive: Drive::default(),
            avoidance: AvoidanceKind::Hybrid,
            avoid: AvoidConfig::default(),
            stuck: StuckConfig::default(),
        }
    }
}

/// The motion stage.
pub struct Motion {
    cfg: MotionConfig,
    stuck: BTreeMap<u32, StuckDetector>,
}

fn v2(p: Option<Point2>) -> Option<V2> {
    p.map(|p| V2::new(p.x_mm, p.y_mm))
}

fn pose_of(r: &RobotState) -> Option<Pose> {
    let p = r.predicted.or(r.observed)?;
    Some(Pose { position: V2::new(p.x_mm, p.y_mm), theta_rad: p.theta_rad, speed_mm_s: r.speed_mm_s })
}

impl Motion {
    pub fn new(cfg: MotionConfig) -> Motion {
        Motion { cfg, stuck: BTreeMap::new() }
    }

    fn obstacles(world: &WorldData, robot_id: u32) -> Vec<Obstacle> {
        let mut out = Vec::new();
        for (team_mate, list) in [(true, &world.robots), (false, &world.opponents)] {
            for r in list {
                if (team_mate && r.robot_id == robot_id) || r.status == TrackStatus::Lost as i32 {
                    continue;
                }
                let Some(p) = pose_of(r) else { continue };
                let velocity = r.velocity.map_or(V2::zeros(), |v| V2::new(v.vx_mm_s, v.vy_mm_s));
                out.push(Obstacle { position: p.position, velocity, team_mate });
            }
        }
        out
    }

    fn drive_one(&self, action: &Action, robot: &RobotState, world: &WorldData) -> (Twist, Option<PlannedPath>) {
        let Some(pose) = pose_of(robot) else { return (Twist::default(), None) };
        let g = &self.cfg.gains;
        let controller = Controller::try_from(action.controller).unwrap_or(Controller::Halt);
        let target_pose = action.target.unwrap_or_default();
        let mut goal = V2::new(target_pose.x_mm, target_pose.y_mm);
        if action.plan == PlanType::Intercept as i32
            && let Some(ball) = world.ball.as_ref()
            && let (Some(p), Some(v)) = (v2(ball.predicted.or(ball.observed)), ball.velocity)
        {
            goal = crate::geom::meeting_point(pose.position, p, V2::new(v.vx_mm_s, v.vy_mm_s), g.pursuit_speed_mm_s);
        }
        let (twist, path) = match controller {
            Controller::Halt | Controller::Unspecified => return (Twist::default(), None),
            Controller::Velocities => {
                return (Twist { speed_mm_s: action.speed_mm_s, angular_velocity_rad_s: action.angular_velocity_rad_s }, None);
            }
            Controller::Cosine | Controller::Pursuit => {
                let kind = if action.avoid_obstacles { self.cfg.avoidance } else { AvoidanceKind::None };
                let plan = avoid::plan(kind, &self.cfg.avoid, pose.position, goal, &Motion::obstacles(world, action.robot_id));
                let arrived = (goal - pose.position).norm() < g.arrival_mm;
                let twist = if arrived && action.use_target_heading {
                    control::turn_to(&pose, target_pose.theta_rad, g, false)
                } else if controller == Controller::Cosine {
                    let pass = if plan.sub_goal == goal { action.pass_speed_mm_s } else { 0.0 };
                    control::cosine(&pose, plan.sub_goal, pass, g)
                } else {
                    control::pursuit(&pose, plan.sub_goal, g)
                };
                let path = PlannedPath {
                    robot_id: action.robot_id,
                    avoidance: plan.method.to_owned(),
                    target: Some(Point2 { x_mm: goal.x, y_mm: goal.y }),
                    sub_goal: Some(Point2 { x_mm: plan.sub_goal.x, y_mm: plan.sub_goal.y }),
                    waypoints: plan.waypoints.iter().map(|w| Point2 { x_mm: w.x, y_mm: w.y }).collect(),
                };
                (twist, Some(path))
            }
        };
        // A speed cap keeps the curvature.
        let cap = if action.max_speed_mm_s > 0.0 { action.max_speed_mm_s } else { f64::INFINITY };
        let twist = if twist.speed_mm_s.abs() > cap {
            let k = cap / twist.speed_mm_s.abs();
            Twist { speed_mm_s: twist.speed_mm_s * k, angular_velocity_rad_s: twist.angular_velocity_rad_s * k }
        } else {
            twist
        };
        (control::limit_slip(twist, g.a_max_mm_s2), path)
    }
}

fn event(ctx: &Ctx, robot: &RobotState, kind: MotionEventKind, cause: String, outcome: RecoveryOutcome) -> MotionEvent {
    let p = robot.observed.unwrap_or_default();
    MotionEvent {
        header: ctx.header(),
        robot_id: robot.robot_id,
        kind: kind as i32,
        cause,
        outcome: outcome as i32,
        position: Some(Point2 { x_mm: p.x_mm, y_mm: p.y_mm }),
    }
}

impl Stage for Motion {
    type Input = (Current<ActionSet>, Current<WorldData>);
    type Output = (Velocities, MotionPaths, Vec<MotionEvent>);

    fn step(&mut self, ctx: &Ctx, (Current(actions), Current(world)): Self::Input) -> Result<Self::Output, StageError> {
        let mut commands = Vec::new();
        let mut paths = Vec::new();
        let mut events = Vec::new();
        for action in &actions.actions {
            let robot = world.robots.iter().find(|r| r.robot_id == action.robot_id);
            let usable = robot.filter(|r| r.status != TrackStatus::Lost as i32 && pose_of(r).is_some());
            let (mut twist, path) = match usable {
                Some(r) => self.drive_one(action, r, &world),
                // A robot vision has lost is stopped, never driven blind.
                None => (Twist::default(), None),
            };
            if let Some(r) = usable {
                let detector = self.stuck.entry(action.robot_id).or_insert_with(|| StuckDetector::new(self.cfg.stuck));
                let (recovery, stuck_events) = detector.step(r.speed_mm_s, twist.speed_mm_s);
                if let Some((v, w)) = recovery {
                    twist = Twist { speed_mm_s: v, angular_velocity_rad_s: w };
                }
                for e in stuck_events {
                    events.push(match e {
                        StuckEvent::Detected { observed_mm_s, expected_mm_s } => event(
                            ctx,
                            r,
                            MotionEventKind::StuckDetected,
                            match self.cfg.stuck.expectation {
                                stuck::Expectation::Model => format!(
                                    "{} observed speeds below {:.0}% of what the commands should have given after {:.0} ms dead time (last: {observed_mm_s:.0} of {expected_mm_s:.0} mm/s)",
                                    self.cfg.stuck.window,
                                    self.cfg.stuck.ratio * 100.0,
                                    self.cfg.stuck.dead_time_ms
                                ),
                                stuck::Expectation::Command => format!(
                                    "{} observed speeds below {:.0}% of the commands sent {} frames earlier (last: {observed_mm_s:.0} of {expected_mm_s:.0} mm/s)",
                                    self.cfg.stuck.window,
                                    self.cfg.stuck.ratio * 100.0,
                                    self.cfg.stuck.dead_time_frames
                                ),
                            },
                            RecoveryOutcome::Unspecified,
                        ),
                        StuckEvent::RecoveryStarted => event(
                            ctx,
                            r,
                            MotionEventKind::RecoveryStarted,
                            format!(
                                "{} frames at {:.0} mm/s and {:.1} rad/s",
                                self.cfg.stuck.recovery_frames,
                                twist.speed_mm_s,
                                twist.angular_velocity_rad_s
                            ),
                            RecoveryOutcome::Unspecified,
                        ),
                        StuckEvent::RecoveryEnded { progress } => event(
                            ctx,
                            r,
                            MotionEventKind::RecoveryEnded,
                            if progress { "moving as commanded again" } else { "still not moving as commanded" }.to_owned(),
                            if progress { RecoveryOutcome::Progress } else { RecoveryOutcome::NoProgress },
                        ),
                    });
                }
            }
            let (wheels, twist) = self.cfg.drive.wheels(twist);
            commands.push(WheelCommand {
                robot_id: action.robot_id,
                speed_mm_s: twist.speed_mm_s,
                angular_velocity_rad_s: twist.angular_velocity_rad_s,
                left_mm_s: wheels.left_mm_s,
                right_mm_s: wheels.right_mm_s,
            });
            paths.extend(path);
        }
        Ok((
            Velocities { header: ctx.header(), commands },
            MotionPaths { header: ctx.header(), paths },
            events,
        ))
    }

    fn reset(&mut self) {
        self.stuck.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{Pose2, Team};

    fn robot(id: u32, x: f64, y: f64, theta: f64, speed: f64) -> RobotState {
        let p = Some(Pose2 { x_mm: x, y_mm: y, theta_rad: theta });
        RobotState {
            robot_id: id,
            team: Team::Home as i32,
            status: TrackStatus::Tracked as i32,
            observed: p,
            predicted: p,
            speed_mm_s: speed,
            ..RobotState::default()
        }
    }

    fn action(id: u32, controller: Controller, x: f64, y: f64) -> Action {
        Action {
            robot_id: id,
            plan: PlanType::Move as i32,
            controller: controller as i32,
            target: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: 0.0 }),
            avoid_obstacles: true,
            ..Action::default()
        }
    }

    #[test]
    fn each_action_gets_its_controller_and_a_command() {
        let mut m = Motion::new(MotionConfig::default());
        let world = WorldData { robots: vec![robot(0, 0.0, 0.0, 0.0, 0.0), robot(1, 500.0, 500.0, 0.0, 0.0)], ..Default::default() };
        let actions = ActionSet {
            actions: vec![action(0, Controller::Pursuit, 800.0, 0.0), action(1, Controller::Halt, 0.0, 0.0)],
            ..Default::default()
        };
        let (v, paths, events) = m.step(&Ctx::new(0, 0), (Current(actions), Current(world))).unwrap();
        assert_eq!(v.commands.len(), 2);
        assert!(v.commands[0].speed_mm_s > 500.0);
        assert_eq!((v.commands[1].left_mm_s, v.commands[1].right_mm_s), (0.0, 0.0));
        assert_eq!(paths.paths.len(), 1);
        assert!(events.is_empty());
        let c = &v.commands[0];
        assert!(((c.left_mm_s + c.right_mm_s) / 2.0 - c.speed_mm_s).abs() < 1e-9);
    }

    #[test]
    fn a_lost_robot_is_halted() {
        let mut m = Motion::new(MotionConfig::default());
        let mut r = robot(0, 0.0, 0.0, 0.0, 0.0);
        r.status = TrackStatus::Lost as i32;
        let world = WorldData { robots: vec![r], ..Default::default() };
        let actions = ActionSet { actions: vec![action(0, Controller::Pursuit, 800.0, 0.0)], ..Default::default() };
        let (v, _, _) = m.step(&Ctx::new(0, 0), (Current(actions), Current(world))).unwrap();
        assert_eq!(v.commands[0].speed_mm_s, 0.0);
    }

    #[test]
    fn a_robot_against_a_wall_is_detected_and_recovery_is_written_to_events() {
        let mut m = Motion::new(MotionConfig::default());
        let mut kinds = Vec::new();
        let mut recovery_speeds = Vec::new();
        for frame in 0..30u64 {
            // Pressed against the +x wall, told to drive on, observed still.
            let world = WorldData { robots: vec![robot(0, 1060.0, 0.0, 0.0, 0.0)], ..Default::default() };
            let actions = ActionSet { actions: vec![action(0, Controller::Pursuit, 1500.0, 0.0)], ..Default::default() };
            let (v, _, events) = m.step(&Ctx::new(frame, frame * 30_000_000), (Current(actions), Current(world))).unwrap();
            for e in events {
                kinds.push((frame, e.kind));
            }
            if kinds.iter().any(|(_, k)| *k == MotionEventKind::RecoveryStarted as i32) && recovery_speeds.len() < 13 {
                recovery_speeds.push(v.commands[0].speed_mm_s);
            }
        }
        // The command acts after 99 ms (3.3 frames) and ramps up; three
        // observations short of the modelled speed take until frame 6.
        assert_eq!(kinds[0], (6, MotionEventKind::StuckDetected as i32));
        assert_eq!(kinds[1], (6, MotionEventKind::RecoveryStarted as i32));
        // Driving back at 800 mm/s (the slip limit may trim it while turning at 5.5 rad/s).
        assert!(recovery_speeds.iter().all(|v| *v < -500.0), "{recovery_speeds:?}");
        assert!(kinds.iter().any(|(_, k)| *k == MotionEventKind::RecoveryEnded as i32));
    }
}
