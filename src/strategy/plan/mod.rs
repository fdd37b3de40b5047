//! The plans of thesis Table 6 and the Action Creator that turns a Plan into
//! an Action for Motion. Pure geometry. The catalogue of plans and their
//! attributes is [`catalogue`].
//!
//! Every plan reads its attributes by name, with the defaults below. Plans
//! that keep a defensive line use the proportional cosine controller; the
//! others use pure pursuit (Table 15).
//!
//! Two placements follow the thesis exactly:
//! * `PEN_DEFENDER[id]` (Appendix A.3.1): the robot keeps to the straight
//!   lines of a rectangle around our goal area, `id · line_step_mm` (default
//!   100 mm) outside it. It stands where the line from the ball to our goal
//!   centre crosses those lines; when that line does not cross them (the
//!   ball is level with or behind them), it stands on the front line at the
//!   ball's height (its y) or on the side line at the ball's width (its x).
//! * `BACKUP_ATTACKER` (A.3.2): between our goal and the ball,
//!   `distance_mm` (default 600 mm) behind the ball on the line to our goal
//!   centre.

use std::collections::BTreeMap;
use std::f64::consts::FRAC_PI_2;

mod catalogue;

pub use catalogue::*;

use super::observation::{Scene, OWN_GOAL, THEIR_GOAL};
use crate::field::*;
use crate::geom::{unit_or, V2};
use crate::msg::v1::{Action, Controller, PlanType, Pose2};

/// A plan with its attributes, as a strategy file states it.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanSpec {
    pub plan: PlanType,
    pub index: u32,
    pub attributes: BTreeMap<String, f64>,
}

impl PlanSpec {
    pub fn new(plan: PlanType) -> PlanSpec {
        PlanSpec { plan, index: 0, attributes: BTreeMap::new() }
    }

    /// Attribute `key` as given, else its declared default.
    fn attr(&self, key: &str) -> f64 {
        self.attributes.get(key).copied().or_else(|| attribute_spec(self.plan, key).and_then(|a| a.default)).unwrap_or(0.0)
    }

    /// Attribute `key` as given, else `scene_default` (for attributes whose
    /// default depends on the scene).
    fn attr_or(&self, key: &str, scene_default: f64) -> f64 {
        self.attributes.get(key).copied().unwrap_or(scene_default)
    }
}


fn clamp_to_field(p: V2) -> V2 {
    let m = ROBOT_SIZE_MM / 2.0 + 5.0;
    V2::new(p.x.clamp(-MIROSOT.half_length_mm() + m, MIROSOT.half_length_mm() - m), p.y.clamp(-MIROSOT.half_width_mm() + m, MIROSOT.half_width_mm() - m))
}

fn heading(v: V2) -> f64 {
    v.y.atan2(v.x)
}

struct Target {
    at: V2,
    theta: Option<f64>,
    controller: Controller,
    pass_speed: f64,
    avoid: bool,
}

impl Target {
    fn pursuit(at: V2) -> Target {
        Target { at, theta: None, controller: Controller::Pursuit, pass_speed: 0.0, avoid: true }
    }
    fn cosine(at: V2) -> Target {
        Target { at, theta: None, controller: Controller::Cosine, pass_speed: 0.0, avoid: false }
    }
    fn facing(mut self, theta: f64) -> Target {
        self.theta = Some(theta);
        self
    }
    fn through(mut self, speed: f64) -> Target {
        self.pass_speed = speed;
        self.avoid = false;
        self
    }
}

/// PEN_DEFENDER's spot for line offset `d` (mm outside the goal area).
pub fn pen_defender_spot(ball: V2, d: f64) -> V2 {
    let front_x = -MIROSOT.half_length_mm() + MIROSOT.goal_area_depth_mm + d;
    let half_w = MIROSOT.goal_area_width_mm / 2.0 + d;
    // Where the line from the ball to our goal centre crosses the front line.
    if ball.x > front_x {
        let t = (front_x - OWN_GOAL.x) / (ball.x - OWN_GOAL.x);
        let y = OWN_GOAL.y + t * (ball.y - OWN_GOAL.y);
        if y.abs() <= half_w {
            return V2::new(front_x, y);
        }
        // ...or one of the side lines.
        let side = half_w.copysign(ball.y);
        let t = (side - OWN_GOAL.y) / (ball.y - OWN_GOAL.y);
        let x = OWN_GOAL.x + t * (ball.x - OWN_GOAL.x);
        return V2::new(x.clamp(-MIROSOT.half_length_mm() + ROBOT_SIZE_MM / 2.0, front_x), side);
    }
    // Ball level with or behind the front line: at its width on the side
    // line when it is wide, at its height on the front line otherwise.
    if ball.y.abs() > half_w {
        V2::new(ball.x.clamp(-MIROSOT.half_length_mm() + ROBOT_SIZE_MM / 2.0, front_x), half_w.copysign(ball.y))
    } else {
        V2::new(front_x, ball.y)
    }
}

/// BACKUP_ATTACKER's spot: `distance` behind the ball towards our goal.
pub fn backup_attacker_spot(ball: V2, distance: f64) -> V2 {
    clamp_to_field(ball + unit_or(OWN_GOAL - ball, V2::new(1.0, 0.0)) * distance)
}

/// Whether a robot at `rel` from the ball can shoot along `line`: behind the
/// ball (up to 250 mm), or already touching it, and off the line by at most
/// 40 mm plus 0.4 mm per mm behind, so the face of the robot meets the ball.
///
/// The test allows the robot to overlap the ball by 40 mm because both
/// positions are predicted one dead time ahead, and the prediction of a robot
/// driving into the ball does not know the ball will give way. A test on the
/// angle from the robot to the ball flips at that distance with every
/// millimetre of noise: the robot then backed off to line up again at every
/// other frame, and never shot (a kick-off showed it).
fn lined_up(rel: V2, line: V2) -> bool {
    let behind = -rel.dot(&line);
    let off_line = rel.perp(&line).abs();
    behind > -40.0 && behind < 250.0 && off_line < 40.0 + behind.max(0.0) * 0.4
}

/// Where a robot at `me` on the wrong side of the ball at `ball` goes
/// first, on its way to shoot along `line`: past the ball on the robot's
/// side, when the straight way to the spot behind the ball passes the ball
/// itself. SCORE_DIRECT with `intercept = 1` does this
/// (`docs/strategy-tuning.md`); the thesis's plan drives through the ball.
fn round_the_ball(me: V2, ball: V2, line: V2, behind: V2) -> Option<V2> {
    let rel = me - ball;
    let clear_mm = ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM + 25.0;
    if crate::geom::segment_distance(me, behind, ball).0 >= clear_mm || rel.dot(&line) <= -60.0 {
        return None;
    }
    let side = V2::new(-line.y, line.x);
    let side = if rel.dot(&side) >= 0.0 { side } else { -side };
    Some(clamp_to_field(ball + side * 110.0 - line * 40.0))
}

/// KEEPER: on the goal line, where the ball's path would cross it (its y
/// when it is still), inside the posts.
fn keeper(spec: &PlanSpec, scene: &Scene) -> Target {
    let (ball, v) = (scene.ball, scene.ball_velocity);
    let mut y = ball.y;
    if v.x < -50.0 {
        y = ball.y + v.y * (OWN_GOAL.x - ball.x) / v.x;
    }
    let limit = MIROSOT.goal_width_mm / 2.0 - ROBOT_SIZE_MM / 2.0;
    let spot = V2::new(OWN_GOAL.x + spec.attr("line_offset_mm"), y.clamp(-limit, limit));
    defend(spec, spot).facing(FRAC_PI_2)
}

/// SCORE_DIRECT, SCORE_DIRECT_PURSUIT and RAY_SHOOT from robot at `me`.
fn shoot(spec: &PlanSpec, me: V2, scene: &Scene) -> Target {
    let ball = scene.ball;
    // Aim at where the ball will be when the robot gets there: 0.1 s
    // ahead (RAY_SHOOT leads further along the ball's ray), or, for
    // an intercepting SCORE_DIRECT, where the robot can meet it at
    // its shooting speed.
    let intercept = spec.plan == PlanType::ScoreDirect && spec.attr("intercept") >= 0.5;
    let aim_ball = if intercept {
        clamp_to_field(crate::geom::meeting_point(me, ball, scene.ball_velocity, spec.attr("speed_mm_s")))
    } else {
        ball + scene.ball_velocity * if spec.plan == PlanType::RayShoot { 0.4 } else { 0.1 }
    };
    let line = unit_or(THEIR_GOAL - aim_ball, V2::new(1.0, 0.0));
    let aligned = lined_up(me - aim_ball, line);
    let behind = clamp_to_field(aim_ball - line * 120.0);
    let t = if aligned {
        Target::pursuit(aim_ball + line * 150.0).through(spec.attr("speed_mm_s"))
    } else if intercept && let Some(detour) = round_the_ball(me, aim_ball, line, behind) {
        Target::pursuit(detour)
    } else {
        Target::pursuit(behind).facing(heading(line))
    };
    if spec.plan == PlanType::ScoreDirect && aligned { Target { controller: Controller::Cosine, ..t } } else { t }
}

/// The Action Creator: what `spec` asks of robot `robot_id` in `scene`.
pub fn action(spec: &PlanSpec, robot_id: u32, scene: &Scene) -> Action {
    let ball = scene.ball;
    let (me, my_theta) = scene.robot(robot_id).unwrap_or((ball, 0.0));
    let to_goal = unit_or(THEIR_GOAL - ball, V2::new(1.0, 0.0));
    let behind = |d: f64| clamp_to_field(ball - to_goal * d);
    let mut speed = (0.0, 0.0);
    let target = match spec.plan {
        PlanType::GoBehindBall => Target::pursuit(behind(spec.attr("distance_mm"))).facing(heading(to_goal)),
        PlanType::Keeper => keeper(spec, scene),
        PlanType::FirstDefender => Target::pursuit(clamp_to_field(ball + unit_or(OWN_GOAL - ball, V2::new(1.0, 0.0)) * spec.attr("distance_mm"))),
        PlanType::PanicShoot => Target::pursuit(ball + unit_or(ball - OWN_GOAL, V2::new(1.0, 0.0)) * 100.0).through(spec.attr("speed_mm_s")),
        PlanType::Intercept => Target::pursuit(ball),
        PlanType::ScoreDirect | PlanType::ScoreDirectPursuit | PlanType::RayShoot => shoot(spec, me, scene),
        PlanType::BlockBall => defend(spec, clamp_to_field(ball + unit_or(OWN_GOAL - ball, V2::new(1.0, 0.0)) * spec.attr("distance_mm"))),
        PlanType::BlockOpponent => {
            let opp = scene
                .opponents
                .iter()
                .min_by(|a, b| (*a - ball).norm().total_cmp(&(*b - ball).norm()))
                .copied()
                .unwrap_or(ball);
            Target::pursuit(clamp_to_field(opp + unit_or(OWN_GOAL - opp, V2::new(1.0, 0.0)) * spec.attr("distance_mm")))
        }
        PlanType::Pong => Target::cosine(ball).through(spec.attr("speed_mm_s")),
        PlanType::OffensivePosition => {
            let x = -MIROSOT.half_length_mm() + MIROSOT.length_mm * spec.attr("x");
            let y = -ball.y * 0.5;
            Target::pursuit(V2::new(x, y)).facing(heading(THEIR_GOAL - V2::new(x, y)))
        }
        PlanType::Kick => {
            let dir = V2::new(my_theta.cos(), my_theta.sin());
            Target::pursuit(ball + dir * 100.0).through(spec.attr("speed_mm_s"))
        }
        PlanType::Spin => {
            // Spin so the robot's side sweeps the ball towards their goal.
            let side = (ball - me).perp(&V2::new(1.0, 0.0));
            speed = (0.0, spec.attr("angular_velocity_rad_s") * if side > 0.0 { -1.0 } else { 1.0 });
            Target { controller: Controller::Velocities, ..Target::pursuit(me) }
        }
        PlanType::Move | PlanType::ReactiveMove => {
            let at = V2::new(
                -MIROSOT.half_length_mm() + MIROSOT.length_mm * spec.attr_or("x", norm(me.x, MIROSOT.half_length_mm())),
                -MIROSOT.half_width_mm() + MIROSOT.width_mm * spec.attr_or("y", norm(me.y, MIROSOT.half_width_mm())),
            );
            let t = if spec.plan == PlanType::Move { Target::cosine(at) } else { Target::pursuit(at) };
            match spec.attributes.get("theta_rad") {
                Some(theta) => t.facing(*theta),
                None => t,
            }
        }
        PlanType::PenDefender => {
            let d = spec.attr("line_step_mm") * f64::from(spec.index.max(1));
            defend(spec, pen_defender_spot(ball, d)).facing(FRAC_PI_2)
        }
        PlanType::CentralAttacker => {
            let at = V2::new((ball.x - spec.attr("distance_mm")).max(-200.0), 0.0);
            Target::pursuit(at).facing(heading(THEIR_GOAL - at))
        }
        PlanType::Halt => Target { controller: Controller::Halt, ..Target::pursuit(me) },
        PlanType::BackupAttacker => {
            Target::pursuit(backup_attacker_spot(ball, spec.attr("distance_mm"))).facing(heading(ball - me))
        }
        PlanType::RunUpAttacker => Target::pursuit(behind(spec.attr("distance_mm"))).facing(heading(to_goal)),
        PlanType::SimpleDefender => {
            let lanes = [-300.0, -100.0, 100.0, 300.0];
            let lane = lanes[(spec.index.clamp(1, 4) - 1) as usize];
            let x = -MIROSOT.half_length_mm() + MIROSOT.penalty_area_depth_mm + spec.attr("line_offset_mm");
            Target::cosine(V2::new(x, (lane + ball.y * 0.3).clamp(-MIROSOT.half_width_mm() + 60.0, MIROSOT.half_width_mm() - 60.0))).facing(FRAC_PI_2)
        }
        PlanType::BlockDefender => {
            // Two defenders on the shooting line, 60 mm either side of it.
            let line = unit_or(ball - OWN_GOAL, V2::new(1.0, 0.0));
            let at = OWN_GOAL + line * spec.attr("distance_mm");
            let side = if spec.index <= 1 { 1.0 } else { -1.0 };
            Target::cosine(clamp_to_field(at + V2::new(-line.y, line.x) * 60.0 * side)).facing(heading(V2::new(-line.y, line.x)))
        }
        PlanType::SecondpileAttacker => {
            let back = unit_or(OWN_GOAL - ball, V2::new(1.0, 0.0)) * spec.attr("distance_mm");
            let lateral = if ball.y > 0.0 { -300.0 } else { 300.0 };
            Target::pursuit(clamp_to_field(ball + back + V2::new(0.0, lateral)))
        }
        PlanType::Velocities => {
            speed = (spec.attr("speed_mm_s"), spec.attr("angular_velocity_rad_s"));
            Target { controller: Controller::Velocities, ..Target::pursuit(me) }
        }
        PlanType::Unspecified => Target { controller: Controller::Halt, ..Target::pursuit(me) },
    };
    Action {
        robot_id,
        plan: spec.plan as i32,
        controller: target.controller as i32,
        target: Some(Pose2 { x_mm: target.at.x, y_mm: target.at.y, theta_rad: target.theta.unwrap_or(0.0) }),
        use_target_heading: target.theta.is_some(),
        pass_speed_mm_s: target.pass_speed,
        max_speed_mm_s: spec.attr("max_speed_mm_s"),
        speed_mm_s: speed.0,
        angular_velocity_rad_s: speed.1,
        avoid_obstacles: target.avoid,
    }
}

/// A defending plan's way to `spot`: cosine control (the thesis) or, with
/// `pursuit = 1`, pure pursuit ([`PURSUIT`]).
fn defend(spec: &PlanSpec, spot: V2) -> Target {
    if spec.attr("pursuit") >= 0.5 { Target::pursuit(spot) } else { Target::cosine(spot) }
}

fn norm(v: f64, half: f64) -> f64 {
    (v + half) / (2.0 * half)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(ball: (f64, f64)) -> Scene {
        Scene { ball: V2::new(ball.0, ball.1), ball_velocity: V2::zeros(), ours: vec![(1, V2::new(0.0, 0.0), 0.0)], opponents: vec![] }
    }

    fn target(a: &Action) -> V2 {
        let t = a.target.unwrap();
        V2::new(t.x_mm, t.y_mm)
    }

    #[test]
    fn a_declared_default_given_explicitly_changes_nothing() {
        // Robot 1 lined up 100 mm behind the ball, so the shooting plans shoot.
        let s = Scene { ball: V2::new(300.0, 0.0), ball_velocity: V2::zeros(), ours: vec![(1, V2::new(200.0, 0.0), 0.0)], opponents: vec![] };
        let with_ours = |ours: Vec<(u32, V2, f64)>| Scene { ball: s.ball, ball_velocity: s.ball_velocity, ours, opponents: vec![] };
        let in_front = with_ours(vec![(1, V2::new(400.0, 0.0), 0.0)]);
        for p in ALL {
            let mut plain = PlanSpec::new(p);
            plain.index = max_index(p).min(1);
            for a in attributes(p).iter().chain(std::iter::once(&MAX_SPEED)) {
                assert!(a.min < a.max, "{a:?}");
                let Some(default) = a.default else { continue };
                assert!((a.min..=a.max).contains(&default), "{}: {a:?}", name(p));
                let mut explicit = plain.clone();
                explicit.attributes.insert(a.name.to_owned(), default);
                assert_eq!(action(&plain, 1, &s), action(&explicit, 1, &s), "{} {}", name(p), a.name);
                // And the attribute is read: another value changes the action.
                // Lined up behind a still ball both ways of SCORE_DIRECT shoot
                // alike; in front of it, only the intercepting one goes round.
                let s = if a.name == "intercept" { &in_front } else { &s };
                let mut other = plain.clone();
                other.attributes.insert(a.name.to_owned(), if default == a.max { a.min } else { a.max });
                assert_ne!(action(&plain, 1, s), action(&other, 1, s), "{} ignores {}", name(p), a.name);
            }
        }
    }

    #[test]
    fn every_plan_has_a_name_and_an_action() {
        assert_eq!(ALL.len(), 25);
        let s = scene((300.0, 200.0));
        for p in ALL {
            assert_eq!(from_name(name(p)), Some(p));
            let mut spec = PlanSpec::new(p);
            spec.index = max_index(p).min(1);
            let a = action(&spec, 1, &s);
            assert_eq!(a.plan, p as i32);
            let t = target(&a);
            assert!(t.x.abs() <= MIROSOT.half_length_mm() && t.y.abs() <= MIROSOT.half_width_mm(), "{p:?} {t:?}");
        }
    }

    #[test]
    fn backup_attacker_stands_600_mm_behind_the_ball_towards_our_goal() {
        let s = scene((300.0, 200.0));
        let a = action(&PlanSpec::new(PlanType::BackupAttacker), 1, &s);
        let t = target(&a);
        assert!(((t - s.ball).norm() - 600.0).abs() < 1e-9);
        // On the segment from the ball to our goal centre.
        let along = (t - s.ball).normalize().dot(&(OWN_GOAL - s.ball).normalize());
        assert!((along - 1.0).abs() < 1e-12);
        assert_eq!(a.controller, Controller::Pursuit as i32);
        let mut spec = PlanSpec::new(PlanType::BackupAttacker);
        spec.attributes.insert("distance_mm".into(), 400.0);
        assert!(((target(&action(&spec, 1, &s)) - s.ball).norm() - 400.0).abs() < 1e-9);
    }

    #[test]
    fn pen_defenders_keep_to_their_lines_around_the_goal_area() {
        let front = |id: f64| -MIROSOT.half_length_mm() + MIROSOT.goal_area_depth_mm + 100.0 * id;
        for id in 1..=3u32 {
            let mut spec = PlanSpec::new(PlanType::PenDefender);
            spec.index = id;
            // Ball straight ahead: on the front line, on the ball-goal line.
            let a = action(&spec, 1, &scene((0.0, 0.0)));
            assert_eq!(target(&a), V2::new(front(f64::from(id)), 0.0));
            assert_eq!(a.controller, Controller::Cosine as i32);
            // Ball up the field to the left: where the ball-goal line crosses the front line.
            let ball = V2::new(400.0, 300.0);
            let t = target(&action(&spec, 1, &scene((ball.x, ball.y))));
            assert!((t.x - front(f64::from(id))).abs() < 1e-9);
            let expected_y = 300.0 * (t.x - OWN_GOAL.x) / (ball.x - OWN_GOAL.x);
            assert!((t.y - expected_y).abs() < 1e-9);
        }
        // Ball wide and deep: the line crosses the side line.
        let mut spec = PlanSpec::new(PlanType::PenDefender);
        spec.index = 1;
        let t = target(&action(&spec, 1, &scene((-700.0, 800.0))));
        assert!((t.y - 350.0).abs() < 1e-9 && t.x < front(1.0) + 1e-9, "{t:?}");
        // Ball behind the front line and wide: at its width on the side line.
        let t = target(&action(&spec, 1, &scene((-1000.0, 700.0))));
        assert_eq!(t, V2::new(-1000.0, 350.0));
        // Ball behind the front line inside the lines: at its height on the front line.
        let t = target(&action(&spec, 1, &scene((-1050.0, 100.0))));
        assert_eq!(t, V2::new(front(1.0), 100.0));
        // Lines grow with the id.
        spec.index = 3;
        assert!(target(&action(&spec, 1, &scene((0.0, 0.0)))).x > front(2.0));
    }

    #[test]
    fn keeper_stays_between_the_posts_on_the_goal_line() {
        let a = action(&PlanSpec::new(PlanType::Keeper), 1, &scene((0.0, 800.0)));
        let t = target(&a);
        assert!((t.x - (OWN_GOAL.x + 60.0)).abs() < 1e-9);
        assert!(t.y <= MIROSOT.goal_width_mm / 2.0 && t.y > 100.0);
        // A ball rolling at the far post is met where it will cross.
        let s = Scene { ball_velocity: V2::new(-1000.0, -100.0), ..scene((-500.0, 0.0)) };
        assert!(target(&action(&PlanSpec::new(PlanType::Keeper), 1, &s)).y < -50.0);
    }

    /// Each plan's target in one fixed scene: ball at (300, 200), our robot
    /// at the centre facing +x, an opponent at (500, 250).
    /// `pursuit = 1` changes how a defending robot gets to its spot, never
    /// the spot.
    #[test]
    fn defending_plans_drive_by_pursuit_only_when_asked() {
        let s = scene((-300.0, 200.0));
        for plan in [PlanType::Keeper, PlanType::PenDefender, PlanType::BlockBall] {
            let thesis = action(&PlanSpec::new(plan), 1, &s);
            let mut spec = PlanSpec::new(plan);
            spec.attributes.insert("pursuit".to_owned(), 1.0);
            let ours = action(&spec, 1, &s);
            assert_eq!((thesis.controller, ours.controller), (Controller::Cosine as i32, Controller::Pursuit as i32), "{plan:?}");
            assert_eq!((thesis.target, thesis.use_target_heading), (ours.target, ours.use_target_heading), "{plan:?}");
        }
    }

    #[test]
    fn each_plan_puts_its_target_where_its_definition_says() {
        let mut s = scene((300.0, 200.0));
        s.opponents.push(V2::new(500.0, 250.0));
        let ball = s.ball;
        let to_goal = (THEIR_GOAL - ball).normalize();
        let to_own = (OWN_GOAL - ball).normalize();
        let t = |p: PlanType| target(&action(&PlanSpec::new(p), 1, &s));
        let close = |a: V2, b: V2| (a - b).norm() < 1e-9;
        assert!(close(t(PlanType::GoBehindBall), ball - to_goal * 120.0));
        assert!(close(t(PlanType::RunUpAttacker), ball - to_goal * 300.0));
        assert!(close(t(PlanType::FirstDefender), ball + to_own * 150.0));
        assert!(close(t(PlanType::BlockBall), ball + to_own * 200.0));
        let opp = V2::new(500.0, 250.0);
        assert!(close(t(PlanType::BlockOpponent), opp + (OWN_GOAL - opp).normalize() * 150.0));
        assert!(close(t(PlanType::PanicShoot), ball + (ball - OWN_GOAL).normalize() * 100.0));
        assert!(close(t(PlanType::Intercept), ball));
        assert!(close(t(PlanType::Pong), ball));
        assert!(close(t(PlanType::Kick), ball + V2::new(100.0, 0.0)));
        assert!(close(t(PlanType::CentralAttacker), V2::new(50.0, 0.0)));
        assert!(close(t(PlanType::OffensivePosition), V2::new(550.0, -100.0)));
        assert!(close(t(PlanType::SecondpileAttacker), ball + to_own * 400.0 + V2::new(0.0, -300.0)));
        // The robot is 360 mm from the ball, not lined up: SCORE_DIRECT first goes behind it.
        assert!(close(t(PlanType::ScoreDirect), ball - to_goal * 120.0));
        assert!(close(t(PlanType::ScoreDirectPursuit), ball - to_goal * 120.0));
        // Lined up behind the ball: through it towards the goal, passing at speed.
        let lined = Scene { ours: vec![(1, ball - to_goal * 100.0, 0.0)], ..scene((300.0, 200.0)) };
        let a = action(&PlanSpec::new(PlanType::ScoreDirect), 1, &lined);
        assert!(close(target(&a), ball + to_goal * 150.0) && a.pass_speed_mm_s == 1200.0);
        assert_eq!(a.controller, Controller::Cosine as i32);
        // RAY_SHOOT leads the ball along its ray.
        let rolling = Scene { ball_velocity: V2::new(0.0, 500.0), ..scene((300.0, 200.0)) };
        let aim = ball + V2::new(0.0, 200.0);
        assert!(close(target(&action(&PlanSpec::new(PlanType::RayShoot), 1, &rolling)), aim - (THEIR_GOAL - aim).normalize() * 120.0));
        // Defensive lines.
        for (index, lane) in [(1, -300.0), (2, -100.0), (3, 100.0), (4, 300.0)] {
            let mut spec = PlanSpec::new(PlanType::SimpleDefender);
            spec.index = index;
            let x = -MIROSOT.half_length_mm() + MIROSOT.penalty_area_depth_mm + 100.0;
            assert!(close(target(&action(&spec, 1, &s)), V2::new(x, lane + 60.0)));
        }
        let line = (ball - OWN_GOAL).normalize();
        let normal = V2::new(-line.y, line.x);
        for (index, side) in [(1, 1.0), (2, -1.0)] {
            let mut spec = PlanSpec::new(PlanType::BlockDefender);
            spec.index = index;
            assert!(close(target(&action(&spec, 1, &s)), OWN_GOAL + line * 420.0 + normal * 60.0 * side));
        }
        // MOVE goes to its attributes (normalised), HALT stops.
        let mut spec = PlanSpec::new(PlanType::Move);
        spec.attributes.insert("x".into(), 0.25);
        spec.attributes.insert("y".into(), 0.65);
        assert!(close(target(&action(&spec, 1, &s)), V2::new(-550.0, 270.0)));
        assert_eq!(action(&PlanSpec::new(PlanType::Halt), 1, &s).controller, Controller::Halt as i32);
        assert_eq!(action(&PlanSpec::new(PlanType::ReactiveMove), 1, &s).controller, Controller::Pursuit as i32);
    }

    /// A striker whose predicted pose overlaps the ball (it is driving into
    /// it) still shoots; one beside the ball or in front of it lines up
    /// first.
    #[test]
    fn score_direct_keeps_shooting_while_it_pushes_the_ball() {
        let ball = V2::new(0.0, -18.0);
        let to_goal = (THEIR_GOAL - ball).normalize();
        let shoots = |me: V2| {
            let s = Scene { ours: vec![(1, me, 0.0)], ..scene((ball.x, ball.y)) };
            action(&PlanSpec::new(PlanType::ScoreDirect), 1, &s).pass_speed_mm_s > 0.0
        };
        // The kick-off that showed the flip: 100 mm behind, 26 mm off the line...
        assert!(shoots(V2::new(-100.0, 8.0)));
        // ...and its prediction one dead time on, 20 mm from the ball centre,
        // where the angle to the ball is 52 degrees.
        assert!(shoots(V2::new(-20.0, 8.0)));
        // Beside the ball, in front of it, or too far behind: line up first.
        assert!(!shoots(ball + V2::new(0.0, 80.0)));
        assert!(!shoots(ball + to_goal * 100.0));
        assert!(!shoots(ball - to_goal * 300.0));
        // Off the line by more than the face allows at that distance.
        assert!(!shoots(ball - to_goal * 100.0 + V2::new(-to_goal.y, to_goal.x) * 90.0));
    }

    /// With `intercept`, a striker in front of the ball goes round it on its
    /// own side instead of through it; one behind a rolling ball aims where
    /// it meets it.
    #[test]
    fn an_intercepting_striker_goes_round_the_ball_and_meets_it() {
        let mut spec = PlanSpec::new(PlanType::ScoreDirect);
        spec.attributes.insert("intercept".to_owned(), 1.0);
        let at = |s: &Scene, spec: &PlanSpec, id: u32| target(&action(spec, id, s));
        // In front of a still ball at (300, 0), a little to its left: the
        // spot beside the ball on the left, never the spot behind it.
        let s = Scene { ours: vec![(1, V2::new(450.0, 20.0), 0.0)], ..scene((300.0, 0.0)) };
        let t = at(&s, &spec, 1);
        assert!(t.y > 60.0 && (t.x - 300.0).abs() < 80.0, "{t:?}");
        let thesis = target(&action(&PlanSpec::new(PlanType::ScoreDirect), 1, &s));
        assert!(thesis.x < 300.0 && thesis.y.abs() < 30.0, "{thesis:?}");
        // Behind a ball rolling across at 600 mm/s: the aim leads the ball
        // by more than the thesis's 0.1 s.
        let rolling = Scene { ball_velocity: V2::new(0.0, 600.0), ours: vec![(1, V2::new(-300.0, 0.0), 0.0)], ..scene((300.0, 0.0)) };
        assert!(at(&rolling, &spec, 1).y > 0.1 * 600.0 + 30.0, "{:?}", at(&rolling, &spec, 1));
        // Lined up behind it, it shoots through the ball at the goal.
        let lined = Scene { ours: vec![(1, V2::new(200.0, 0.0), 0.0)], ..scene((300.0, 0.0)) };
        let shot = action(&spec, 1, &lined);
        assert!((target(&shot) - V2::new(450.0, 0.0)).norm() < 1.0 && shot.pass_speed_mm_s == 1200.0, "{shot:?}");
    }

    #[test]
    fn velocities_and_spin_drive_directly() {
        let mut spec = PlanSpec::new(PlanType::Velocities);
        spec.attributes.insert("speed_mm_s".into(), 300.0);
        spec.attributes.insert("angular_velocity_rad_s".into(), -2.0);
        let a = action(&spec, 1, &scene((0.0, 0.0)));
        assert_eq!((a.controller, a.speed_mm_s, a.angular_velocity_rad_s), (Controller::Velocities as i32, 300.0, -2.0));
        let a = action(&PlanSpec::new(PlanType::Spin), 1, &scene((50.0, 20.0)));
        assert_eq!(a.controller, Controller::Velocities as i32);
        assert_eq!(a.angular_velocity_rad_s.abs(), 12.0);
    }
}
