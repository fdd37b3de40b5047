//! The observations of thesis Table 5, computed per Player from WorldData.
//! Pure functions; no state but the timer passed in.
//!
//! Normalisation, as the thesis uses it: booleans are 0 or 1; positions run
//! from 0 to 1, `x` from our goal line (0) to the opponent's (1) and `y` from
//! the right touch line (0) to the left (1) looking along +x; angles from 0 to
//! 1 over 0..pi; counts are divided by the team size; ELAPSED_TIME is seconds.
//!
//! | observation | definition |
//! |---|---|
//! | BALL_IN_FRONT | angle between the robot's axis (either end) and the ball, / (pi/2): 0 ahead, 1 beside |
//! | BALL_IS_FORWARD | 1 when the ball is nearer the opponent's goal line than the robot |
//! | BALL_IS_BACKWARD | 1 when the ball is nearer our goal line than the robot |
//! | BALL_IN_CLEAR_AREA | 1 when no robot but this one is within 200 mm of the ball |
//! | BALL_CLOSE_TO_OWN_GOAL | distance from the ball to our goal centre / field length |
//! | BALL_MOVING_TO_OWN_GOAL | 1 when the ball moves faster than 100 mm/s on a line that enters our goal mouth |
//! | HAS_DIRECT_SCORING_OPPORTUNITY | 1 when the robot is behind the ball within 30° of the ball-goal line, within 400 mm, and the ball's way to the goal is free |
//! | BALL_PRESSURE | opponents within 300 mm of the ball / team size |
//! | OPPONENT_DIRECT_SCORING_OPPORTUNITY | 1 when an opponent is within 300 mm behind the ball within 30° of the line to our goal |
//! | PASS_TEAM_MATE | 1 when a team mate further forward than the ball has a free line from the ball |
//! | OPPONENT_CAN_SHOOT_TO_GOAL | 1 when none of our robots blocks the line from the ball to our goal centre |
//! | BALL_MOVING_TO_OWN_SIDE | 1 when the ball moves towards our goal line faster than 100 mm/s |
//! | BALL_LYING_STILL | 1 when the ball moves slower than 50 mm/s |
//! | BALL_ON_THEIR_SIDE / BALL_ON_OUR_SIDE | 1 when the ball is in the opponent's / our half |
//! | BALL_POSSESSION | 1 when the robot nearest the ball is ours and within 150 mm of it |
//! | X_POS | the robot's x, normalised |
//! | SHOULD_SPIN | 1 when the ball is within 80 mm of the robot and both lie within 120 mm of a wall |
//! | IN_GOAL_TRIANGLE | 1 when the robot is inside the triangle of the ball and our goal posts |
//! | KICK_AWAY_FROM_OUR_SIDE | 1 when the robot is on our side of the ball, so pushing it sends it away from our goal |
//! | BALL_X / BALL_Y | the ball's position, normalised |
//! | INTERCEPT_X / INTERCEPT_Y | where this robot can meet the ball at 1500 mm/s, normalised |
//! | ELAPSED_TIME | seconds since the Player's timer was last restarted |
//! | BALL_IN_TRIANGLE_WITH_OWN_GOAL | 1 when the ball is inside the triangle of the robot and our goal posts |
//! | BALL_IN_DEFENDER_AREA | 1 when the ball is in our 37.5 % of the field |
//! | BALL_IN_PENALTY_AREA / BALL_IN_GOAL_AREA | 1 when the ball is in our penalty area (350 x 800 mm) / goal area (150 x 500 mm) |

use std::f64::consts::PI;

use crate::field::*;
use crate::geom::V2;
use crate::msg::v1::{Observation, RobotState, TrackStatus, WorldData};

/// All 29 observations, in Table 5 order.
pub const ALL: [Observation; 29] = [
    Observation::BallInFront,
    Observation::BallIsForward,
    Observation::BallIsBackward,
    Observation::BallInClearArea,
    Observation::BallCloseToOwnGoal,
    Observation::BallMovingToOwnGoal,
    Observation::HasDirectScoringOpportunity,
    Observation::BallPressure,
    Observation::OpponentDirectScoringOpportunity,
    Observation::PassTeamMate,
    Observation::OpponentCanShootToGoal,
    Observation::BallMovingToOwnSide,
    Observation::BallLyingStill,
    Observation::BallOnTheirSide,
    Observation::BallOnOurSide,
    Observation::BallPossession,
    Observation::XPos,
    Observation::ShouldSpin,
    Observation::InGoalTriangle,
    Observation::KickAwayFromOurSide,
    Observation::BallX,
    Observation::BallY,
    Observation::InterceptX,
    Observation::InterceptY,
    Observation::ElapsedTime,
    Observation::BallInTriangleWithOwnGoal,
    Observation::BallInDefenderArea,
    Observation::BallInPenaltyArea,
    Observation::BallInGoalArea,
];

/// The name a strategy file uses: the enum name without its prefix.
pub fn name(o: Observation) -> &'static str {
    crate::msg::observation_name(o)
}

/// The values observation `o` can take (see the module's table): 0 to 1
/// for booleans, counts and angles; a little beyond for positions, which
/// reach into the goals; up to 1.5 field lengths for BALL_CLOSE_TO_OWN_GOAL;
/// seconds up to a day for ELAPSED_TIME.
pub fn range(o: Observation) -> (f64, f64) {
    match o {
        Observation::ElapsedTime => (0.0, 86_400.0),
        Observation::BallCloseToOwnGoal => (0.0, 1.5),
        Observation::XPos | Observation::BallX | Observation::BallY | Observation::InterceptX | Observation::InterceptY => (-0.1, 1.1),
        _ => (0.0, 1.0),
    }
}

/// The observation a strategy file names.
pub fn from_name(s: &str) -> Option<Observation> {
    ALL.into_iter().find(|o| name(*o) == s)
}

/// Geometry of the match as one team sees it.
pub struct Scene {
    pub ball: V2,
    pub ball_velocity: V2,
    /// Our robots: (robot id, position, heading).
    pub ours: Vec<(u32, V2, f64)>,
    pub opponents: Vec<V2>,
}

pub const OWN_GOAL: V2 = V2::new(-MIROSOT.half_length_mm(), 0.0);
pub const THEIR_GOAL: V2 = V2::new(MIROSOT.half_length_mm(), 0.0);

fn pos(r: &RobotState) -> Option<(V2, f64)> {
    if r.status == TrackStatus::Lost as i32 {
        return None;
    }
    let p = r.predicted.or(r.observed)?;
    Some((V2::new(p.x_mm, p.y_mm), p.theta_rad))
}

impl Scene {
    /// The scene of a WorldData, or `None` without a ball.
    pub fn from_world(world: &WorldData) -> Option<Scene> {
        let ball = world.ball.as_ref()?;
        let b = ball.predicted.or(ball.observed)?;
        let v = ball.velocity.unwrap_or_default();
        Some(Scene {
            ball: V2::new(b.x_mm, b.y_mm),
            ball_velocity: V2::new(v.vx_mm_s, v.vy_mm_s),
            ours: world.robots.iter().filter_map(|r| pos(r).map(|(p, t)| (r.robot_id, p, t))).collect(),
            opponents: world.opponents.iter().filter_map(|r| pos(r).map(|(p, _)| p)).collect(),
        })
    }

    pub fn robot(&self, robot_id: u32) -> Option<(V2, f64)> {
        self.ours.iter().find(|(id, _, _)| *id == robot_id).map(|(_, p, t)| (*p, *t))
    }
}

pub fn norm_x(x: f64) -> f64 {
    ((x + MIROSOT.half_length_mm()) / MIROSOT.length_mm).clamp(0.0, 1.0)
}

pub fn norm_y(y: f64) -> f64 {
    ((y + MIROSOT.half_width_mm()) / MIROSOT.width_mm).clamp(0.0, 1.0)
}

fn b(v: bool) -> f64 {
    if v { 1.0 } else { 0.0 }
}

fn segment_distance(a: V2, b: V2, p: V2) -> f64 {
    crate::geom::segment_distance(a, b, p).0
}

fn in_triangle(p: V2, a: V2, b: V2, c: V2) -> bool {
    let s = |u: V2, v: V2, w: V2| (v.x - u.x) * (w.y - u.y) - (v.y - u.y) * (w.x - u.x);
    let (d1, d2, d3) = (s(a, b, p), s(b, c, p), s(c, a, p));
    let neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
    let pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
    !(neg && pos)
}

/// The angle between two vectors, in [0, pi].
fn angle(a: V2, c: V2) -> f64 {
    if a.norm() < 1e-9 || c.norm() < 1e-9 { 0.0 } else { a.angle(&c) }
}

const POSTS: [V2; 2] = [V2::new(-MIROSOT.half_length_mm(), MIROSOT.goal_width_mm / 2.0), V2::new(-MIROSOT.half_length_mm(), -MIROSOT.goal_width_mm / 2.0)];
const BLOCK_MM: f64 = ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM;

/// Every observation for robot `robot_id`. `elapsed_s` is the Player's timer.
/// A robot the scene lacks gets its own values from the ball's position.
pub fn observe(scene: &Scene, robot_id: u32, elapsed_s: f64) -> [f64; 29] {
    let (p, theta) = scene.robot(robot_id).unwrap_or((scene.ball, 0.0));
    let ball = scene.ball;
    let v = scene.ball_velocity;
    let speed = v.norm();
    let to_ball = ball - p;
    let others_ours = || scene.ours.iter().filter(move |(id, _, _)| *id != robot_id).map(|(_, q, _)| *q);
    let all_others = || others_ours().chain(scene.opponents.iter().copied());

    let axis = V2::new(theta.cos(), theta.sin());
    let off_axis = angle(axis, to_ball).min(PI - angle(axis, to_ball));
    let moving_to_own_goal = speed > 100.0 && v.x < 0.0 && {
        let t = (-MIROSOT.half_length_mm() - ball.x) / v.x;
        let y = ball.y + v.y * t;
        t > 0.0 && y.abs() <= MIROSOT.goal_width_mm / 2.0
    };
    let goal_line_free = |from: V2, to: V2, skip_self: bool| {
        all_others().chain((!skip_self).then_some(p)).all(|q| segment_distance(from, to, q) > BLOCK_MM)
    };
    let direct = to_ball.norm() < 400.0
        && angle(to_ball, THEIR_GOAL - ball) < 30f64.to_radians()
        && goal_line_free(ball, THEIR_GOAL, true);
    let opponent_direct = scene
        .opponents
        .iter()
        .any(|q| (ball - q).norm() < 300.0 && angle(ball - q, OWN_GOAL - ball) < 30f64.to_radians());
    let pass = others_ours().any(|q| {
        q.x > ball.x + 100.0 && scene.opponents.iter().all(|o| segment_distance(ball, q, *o) > BLOCK_MM)
    });
    let nearest_ours = scene.ours.iter().map(|(_, q, _)| (ball - q).norm()).fold(f64::INFINITY, f64::min);
    let nearest_theirs = scene.opponents.iter().map(|q| (ball - q).norm()).fold(f64::INFINITY, f64::min);
    let near_wall = |q: V2| q.x.abs() > MIROSOT.half_length_mm() - 120.0 || q.y.abs() > MIROSOT.half_width_mm() - 120.0;
    let intercept = crate::geom::meeting_point(p, ball, v, 1500.0);
    let in_penalty = ball.x < -MIROSOT.half_length_mm() + MIROSOT.penalty_area_depth_mm && ball.y.abs() < MIROSOT.penalty_area_width_mm / 2.0;
    let in_goal_area = ball.x < -MIROSOT.half_length_mm() + MIROSOT.goal_area_depth_mm && ball.y.abs() < MIROSOT.goal_area_width_mm / 2.0;

    let mut out = [0.0; 29];
    for (i, o) in ALL.iter().enumerate() {
        out[i] = match o {
            Observation::BallInFront => off_axis / (PI / 2.0),
            Observation::BallIsForward => b(ball.x > p.x),
            Observation::BallIsBackward => b(ball.x < p.x),
            Observation::BallInClearArea => b(all_others().all(|q| (ball - q).norm() > 200.0)),
            Observation::BallCloseToOwnGoal => (ball - OWN_GOAL).norm() / MIROSOT.length_mm,
            Observation::BallMovingToOwnGoal => b(moving_to_own_goal),
            Observation::HasDirectScoringOpportunity => b(direct),
            Observation::BallPressure => {
                scene.opponents.iter().filter(|q| (ball - *q).norm() < 300.0).count() as f64 / TEAM_SIZE as f64
            }
            Observation::OpponentDirectScoringOpportunity => b(opponent_direct),
            Observation::PassTeamMate => b(pass),
            Observation::OpponentCanShootToGoal => {
                b(scene.ours.iter().all(|(_, q, _)| segment_distance(ball, OWN_GOAL, *q) > BLOCK_MM))
            }
            Observation::BallMovingToOwnSide => b(v.x < -100.0),
            Observation::BallLyingStill => b(speed < 50.0),
            Observation::BallOnTheirSide => b(ball.x > 0.0),
            Observation::BallOnOurSide => b(ball.x < 0.0),
            Observation::BallPossession => b(nearest_ours < nearest_theirs && nearest_ours < 150.0),
            Observation::XPos => norm_x(p.x),
            Observation::ShouldSpin => b(to_ball.norm() < 80.0 && near_wall(ball) && near_wall(p)),
            Observation::InGoalTriangle => b(in_triangle(p, ball, POSTS[0], POSTS[1])),
            Observation::KickAwayFromOurSide => b(p.x < ball.x),
            Observation::BallX => norm_x(ball.x),
            Observation::BallY => norm_y(ball.y),
            Observation::InterceptX => norm_x(intercept.x),
            Observation::InterceptY => norm_y(intercept.y),
            Observation::ElapsedTime => elapsed_s,
            Observation::BallInTriangleWithOwnGoal => b(in_triangle(ball, p, POSTS[0], POSTS[1])),
            Observation::BallInDefenderArea => b(norm_x(ball.x) < 0.375),
            Observation::BallInPenaltyArea => b(in_penalty),
            Observation::BallInGoalArea => b(in_goal_area),
            Observation::Unspecified => 0.0,
        };
    }
    out
}

/// Index of an observation in the array [`observe`] returns.
pub fn index(o: Observation) -> Option<usize> {
    ALL.iter().position(|x| *x == o)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(ball: (f64, f64), v: (f64, f64), robot: (f64, f64, f64)) -> Scene {
        Scene {
            ball: V2::new(ball.0, ball.1),
            ball_velocity: V2::new(v.0, v.1),
            ours: vec![(1, V2::new(robot.0, robot.1), robot.2)],
            opponents: vec![],
        }
    }

    fn get(values: &[f64; 29], o: Observation) -> f64 {
        values[index(o).unwrap()]
    }

    #[test]
    fn every_observation_has_a_name_that_round_trips() {
        assert_eq!(ALL.len(), 29);
        for o in ALL {
            assert_eq!(from_name(name(o)), Some(o));
        }
        assert_eq!(name(Observation::BallX), "BALL_X");
        assert_eq!(from_name("BALL_SIZE"), None);
    }

    #[test]
    fn positions_are_normalised_along_and_across_the_field() {
        let v = observe(&scene((550.0, -450.0), (0.0, 0.0), (-1100.0, 0.0, 0.0)), 1, 2.5);
        assert!((get(&v, Observation::BallX) - 0.75).abs() < 1e-12);
        assert!((get(&v, Observation::BallY) - 0.25).abs() < 1e-12);
        assert_eq!(get(&v, Observation::XPos), 0.0);
        assert_eq!(get(&v, Observation::ElapsedTime), 2.5);
        assert_eq!(get(&v, Observation::BallOnTheirSide), 1.0);
        assert_eq!(get(&v, Observation::BallOnOurSide), 0.0);
        assert_eq!(get(&v, Observation::BallIsForward), 1.0);
        assert_eq!(get(&v, Observation::BallLyingStill), 1.0);
        assert_eq!(get(&v, Observation::KickAwayFromOurSide), 1.0);
    }

    #[test]
    fn ball_in_front_is_the_angle_off_the_robot_axis() {
        // Ball straight ahead, behind (either end counts), and beside.
        for ((bx, by), expected) in [((500.0, 0.0), 0.0), ((-500.0, 0.0), 0.0), ((0.0, 500.0), 1.0), ((500.0, 500.0), 0.5)] {
            let v = observe(&scene((bx, by), (0.0, 0.0), (0.0, 0.0, 0.0)), 1, 0.0);
            assert!((get(&v, Observation::BallInFront) - expected).abs() < 1e-9, "{bx},{by}");
        }
    }

    #[test]
    fn own_goal_danger_observations() {
        // Ball rolling fast at our goal from the middle of our half.
        let v = observe(&scene((-600.0, 50.0), (-800.0, -50.0), (0.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!(get(&v, Observation::BallMovingToOwnGoal), 1.0);
        assert_eq!(get(&v, Observation::BallMovingToOwnSide), 1.0);
        assert_eq!(get(&v, Observation::BallInDefenderArea), 1.0);
        assert_eq!(get(&v, Observation::BallInPenaltyArea), 0.0);
        assert!((get(&v, Observation::BallCloseToOwnGoal) - (500.0f64.hypot(50.0) / 2200.0)).abs() < 1e-9);
        // Rolling at the corner instead: not at the goal.
        let v = observe(&scene((-600.0, 50.0), (-800.0, 700.0), (0.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!(get(&v, Observation::BallMovingToOwnGoal), 0.0);
        // In the goal area, which lies inside the penalty area.
        let v = observe(&scene((-1000.0, 100.0), (0.0, 0.0), (0.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!(get(&v, Observation::BallInGoalArea), 1.0);
        assert_eq!(get(&v, Observation::BallInPenaltyArea), 1.0);
        let v = observe(&scene((-900.0, 300.0), (0.0, 0.0), (0.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!((get(&v, Observation::BallInGoalArea), get(&v, Observation::BallInPenaltyArea)), (0.0, 1.0));
    }

    #[test]
    fn scoring_opportunities_and_pressure() {
        // Robot 200 mm behind the ball on the line to their goal, nobody in the way.
        let mut s = scene((600.0, 0.0), (0.0, 0.0), (400.0, 0.0, 0.0));
        let v = observe(&s, 1, 0.0);
        assert_eq!(get(&v, Observation::HasDirectScoringOpportunity), 1.0);
        assert_eq!(get(&v, Observation::BallInClearArea), 1.0);
        // An opponent keeper on the line spoils it and puts pressure on the ball.
        s.opponents.push(V2::new(850.0, 10.0));
        s.opponents.push(V2::new(700.0, 150.0));
        let v = observe(&s, 1, 0.0);
        assert_eq!(get(&v, Observation::HasDirectScoringOpportunity), 0.0);
        assert!((get(&v, Observation::BallPressure) - 0.4).abs() < 1e-12);
        // An opponent behind the ball aiming at our goal.
        let s = Scene { opponents: vec![V2::new(-300.0, 0.0)], ..scene((-500.0, 0.0), (0.0, 0.0), (500.0, 0.0, 0.0)) };
        let v = observe(&s, 1, 0.0);
        assert_eq!(get(&v, Observation::OpponentDirectScoringOpportunity), 1.0);
        assert_eq!(get(&v, Observation::OpponentCanShootToGoal), 1.0);
    }

    #[test]
    fn triangles_with_the_own_goal() {
        // Robot between ball and goal: in the goal triangle.
        let v = observe(&scene((-300.0, 0.0), (0.0, 0.0), (-900.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!(get(&v, Observation::InGoalTriangle), 1.0);
        assert_eq!(get(&v, Observation::BallInTriangleWithOwnGoal), 0.0);
        // Ball between robot and goal.
        let v = observe(&scene((-900.0, 0.0), (0.0, 0.0), (-300.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!(get(&v, Observation::InGoalTriangle), 0.0);
        assert_eq!(get(&v, Observation::BallInTriangleWithOwnGoal), 1.0);
        assert_eq!(get(&v, Observation::OpponentCanShootToGoal), 1.0);
    }

    #[test]
    fn spin_and_possession() {
        let v = observe(&scene((1050.0, 850.0), (0.0, 0.0), (1000.0, 820.0, 0.0)), 1, 0.0);
        assert_eq!(get(&v, Observation::ShouldSpin), 1.0);
        assert_eq!(get(&v, Observation::BallPossession), 1.0);
        let v = observe(&scene((0.0, 0.0), (0.0, 0.0), (1000.0, 820.0, 0.0)), 1, 0.0);
        assert_eq!((get(&v, Observation::ShouldSpin), get(&v, Observation::BallPossession)), (0.0, 0.0));
    }

    #[test]
    fn intercept_is_the_meeting_point() {
        let v = observe(&scene((0.0, 0.0), (0.0, 0.0), (-500.0, 0.0, 0.0)), 1, 0.0);
        assert_eq!((get(&v, Observation::InterceptX), get(&v, Observation::InterceptY)), (0.5, 0.5));
        let v = observe(&scene((0.0, 0.0), (500.0, 0.0), (500.0, -500.0, 0.0)), 1, 0.0);
        assert!(get(&v, Observation::InterceptX) > 0.5);
    }
}
