//! Collision avoidance (thesis 4.4 and A.5). Each method turns a robot's
//! goal into a sub-goal, given the other robots; each is a named,
//! selectable implementation so replays can compare them.
//!
//! * `none`: drive straight at the goal.
//! * `local-field`: repulsion from robots within a radius, attraction to the goal.
//! * `global-field`: all robots and walls repel with weight d^-2, the goal
//!   attracts with d^-1.5.
//! * `single-obstacle`: an intermediate target 120 mm beside the first
//!   obstacle on the straight line; a team mate that will have left by the
//!   time we arrive is ignored (the moving-obstacle exception, Figure 34).
//! * `astar`: A* over a visibility graph of six nodes around every robot.
//! * `hybrid`: the local field, switching to single-obstacle when the angle
//!   between goal and sub-goal exceeds 0.4·pi, and to A* when trapped.

use std::f64::consts::PI;

use super::astar::{self, Circle};
use crate::geom::{segment_distance, unit_or, V2};
use crate::field::{ROBOT_SIZE_MM, MIROSOT};

/// Another robot, as avoidance sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub position: V2,
    pub velocity: V2,
    /// Team mates may be waited out (the moving-obstacle exception).
    pub team_mate: bool,
}

/// Where to drive next, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct AvoidPlan {
    pub sub_goal: V2,
    /// Waypoints from the robot to the goal (A*), may be empty.
    pub waypoints: Vec<V2>,
    /// The method that produced the plan ("none", "local-field", ...).
    pub method: &'static str,
}

impl AvoidPlan {
    fn straight(goal: V2, method: &'static str) -> AvoidPlan {
        AvoidPlan { sub_goal: goal, waypoints: Vec::new(), method }
    }
}

/// The avoidance methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AvoidanceKind {
    None,
    LocalField,
    GlobalField,
    SingleObstacle,
    Astar,
    Hybrid,
}

impl AvoidanceKind {
    pub const ALL: [AvoidanceKind; 6] = [
        AvoidanceKind::None,
        AvoidanceKind::LocalField,
        AvoidanceKind::GlobalField,
        AvoidanceKind::SingleObstacle,
        AvoidanceKind::Astar,
        AvoidanceKind::Hybrid,
    ];

    pub fn name(self) -> &'static str {
        match self {
            AvoidanceKind::None => "none",
            AvoidanceKind::LocalField => "local-field",
            AvoidanceKind::GlobalField => "global-field",
            AvoidanceKind::SingleObstacle => "single-obstacle",
            AvoidanceKind::Astar => "astar",
            AvoidanceKind::Hybrid => "hybrid",
        }
    }

    pub fn from_name(name: &str) -> Option<AvoidanceKind> {
        AvoidanceKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// Tuning of every method (thesis values where the thesis gives them).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AvoidConfig {
    /// Distance between two robot centres below which they touch, plus margin, mm.
    pub clearance_mm: f64,
    /// Local field: robots within this radius repel, mm.
    pub local_radius_mm: f64,
    pub local_gain: f64,
    /// Global field weights: repulsion k_r / d², attraction k_a / d^1.5.
    pub global_repulsion: f64,
    pub global_attraction: f64,
    /// Distance from the robot at which a field sub-goal is placed, mm.
    pub field_step_mm: f64,
    /// Single-obstacle: the intermediate target's offset beside the obstacle, mm.
    pub single_offset_mm: f64,
    /// Speed the robot is assumed to travel at, for the moving-obstacle exception, mm/s.
    pub own_speed_mm_s: f64,
    /// Hybrid: switch from the field to single-obstacle above this angle, rad.
    pub hybrid_switch_rad: f64,
    /// A*: radius of the six-node circle around each robot, mm.
    pub astar_node_radius_mm: f64,
}

impl Default for AvoidConfig {
    fn default() -> Self {
        AvoidConfig {
            clearance_mm: ROBOT_SIZE_MM * std::f64::consts::SQRT_2 + 10.0,
            local_radius_mm: 250.0,
            local_gain: 1.5,
            global_repulsion: 4.0e4,
            global_attraction: 3.0e5,
            field_step_mm: 150.0,
            single_offset_mm: 120.0,
            own_speed_mm_s: 1000.0,
            hybrid_switch_rad: 0.4 * PI,
            astar_node_radius_mm: (ROBOT_SIZE_MM * std::f64::consts::SQRT_2 + 10.0) / (PI / 6.0).cos() + 2.0,
        }
    }
}

/// Plan around `obstacles` from `from` to `goal` with `kind`.
pub fn plan(kind: AvoidanceKind, cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> AvoidPlan {
    match kind {
        AvoidanceKind::None => AvoidPlan::straight(goal, "none"),
        AvoidanceKind::LocalField => local_field(cfg, from, goal, obstacles),
        AvoidanceKind::GlobalField => global_field(cfg, from, goal, obstacles),
        AvoidanceKind::SingleObstacle => single_obstacle(cfg, from, goal, obstacles).unwrap_or(AvoidPlan::straight(goal, "single-obstacle")),
        AvoidanceKind::Astar => astar_plan(cfg, from, goal, obstacles),
        AvoidanceKind::Hybrid => hybrid(cfg, from, goal, obstacles),
    }
}


/// A sub-goal `step` along `direction`, but never past the goal.
fn step_towards(from: V2, goal: V2, direction: V2, step: f64) -> V2 {
    let d = (goal - from).norm();
    from + unit_or(direction, V2::zeros()) * step.min(d.max(1.0))
}

/// Local vector field: attraction to the goal (unit), repulsion
/// gain·(1/d − 1/R)·R from every robot within R.
pub fn local_field(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> AvoidPlan {
    let force = local_force(cfg, from, goal, obstacles);
    if force.norm() < 1e-6 || (goal - from).norm() < 1.0 {
        return AvoidPlan::straight(goal, "local-field");
    }
    let sub_goal = step_towards(from, goal, force, cfg.field_step_mm);
    AvoidPlan { sub_goal, waypoints: Vec::new(), method: "local-field" }
}

fn local_force(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> V2 {
    let r = cfg.local_radius_mm;
    let mut force = unit_or(goal - from, V2::zeros());
    for o in obstacles {
        let away = from - o.position;
        let d = away.norm().max(1.0);
        if d < r {
            force += unit_or(away, V2::zeros()) * cfg.local_gain * (1.0 / d - 1.0 / r) * r;
        }
    }
    force
}

/// Global vector field: every robot and the four walls repel with k_r/d², the
/// goal attracts with k_a/d^1.5 (so it dominates near the goal).
pub fn global_field(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> AvoidPlan {
    let to_goal = goal - from;
    let dg = to_goal.norm();
    if dg < 1.0 {
        return AvoidPlan::straight(goal, "global-field");
    }
    let mut force = unit_or(to_goal, V2::zeros()) * cfg.global_attraction * dg.powf(-1.5);
    for o in obstacles {
        let away = from - o.position;
        let d = away.norm().max(10.0);
        force += unit_or(away, V2::zeros()) * cfg.global_repulsion / (d * d);
    }
    for wall_point in [
        V2::new(MIROSOT.half_length_mm(), from.y),
        V2::new(-MIROSOT.half_length_mm(), from.y),
        V2::new(from.x, MIROSOT.half_width_mm()),
        V2::new(from.x, -MIROSOT.half_width_mm()),
    ] {
        let away = from - wall_point;
        let d = away.norm().max(10.0);
        force += unit_or(away, V2::zeros()) * cfg.global_repulsion / (d * d);
    }
    let sub_goal = step_towards(from, goal, force, cfg.field_step_mm);
    AvoidPlan { sub_goal, waypoints: Vec::new(), method: "global-field" }
}

/// The obstacle nearest along the straight line from→goal that blocks it,
/// honouring the moving-obstacle exception for team mates.
fn first_blocking<'a>(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &'a [Obstacle]) -> Option<&'a Obstacle> {
    let path_len = (goal - from).norm();
    obstacles
        .iter()
        .filter_map(|o| {
            let (d, t) = segment_distance(from, goal, o.position);
            if d >= cfg.clearance_mm || (goal - o.position).norm() < cfg.clearance_mm * 0.5 {
                return None;
            }
            if o.team_mate && o.velocity.norm() > 1.0 {
                // Figure 34: by the time we reach the meeting point the team
                // mate has moved on; if it is then clear of our path, drive straight.
                let arrival_s = t * path_len / cfg.own_speed_mm_s.max(1.0);
                let later = o.position + o.velocity * arrival_s;
                if segment_distance(from, goal, later).0 >= cfg.clearance_mm {
                    return None;
                }
            }
            Some((t, o))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, o)| o)
}

/// Single-obstacle avoidance: an intermediate target `single_offset_mm`
/// beside the first obstacle on the straight line, on the side the robot
/// already passes (or the side inside the field). `None` when the line is free.
pub fn single_obstacle(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> Option<AvoidPlan> {
    let o = first_blocking(cfg, from, goal, obstacles)?;
    let dir = unit_or(goal - from, V2::zeros());
    let normal = V2::new(-dir.y, dir.x);
    let side = if (o.position - from).dot(&normal) > 0.0 { -1.0 } else { 1.0 };
    let offset = cfg.single_offset_mm.max(cfg.clearance_mm);
    let mut sub_goal = o.position + normal * side * offset;
    if !inside_field(sub_goal) {
        sub_goal = o.position - normal * side * offset;
    }
    Some(AvoidPlan { sub_goal, waypoints: vec![sub_goal, goal], method: "single-obstacle" })
}

fn inside_field(p: V2) -> bool {
    let m = ROBOT_SIZE_MM / 2.0;
    p.x.abs() <= MIROSOT.half_length_mm() - m && p.y.abs() <= MIROSOT.half_width_mm() - m
}

fn circles(cfg: &AvoidConfig, obstacles: &[Obstacle]) -> Vec<Circle> {
    obstacles.iter().map(|o| Circle { centre: o.position, radius: cfg.clearance_mm }).collect()
}

/// A* over the visibility graph; the first node of the path is the sub-goal.
pub fn astar_plan(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> AvoidPlan {
    let circles = circles(cfg, obstacles);
    match astar::shortest_path(from, goal, &circles, cfg.astar_node_radius_mm) {
        Some(path) if path.len() >= 2 => AvoidPlan { sub_goal: path[1], waypoints: path[1..].to_vec(), method: "astar" },
        _ => AvoidPlan::straight(goal, "astar"),
    }
}

/// Whether the straight line a→b touches an obstacle. Obstacles the robot
/// at `a` already touches are left out: moving away from them is allowed.
fn blocked(cfg: &AvoidConfig, a: V2, b: V2, obstacles: &[Obstacle]) -> bool {
    obstacles
        .iter()
        .filter(|o| (o.position - a).norm() >= cfg.clearance_mm)
        .any(|o| segment_distance(a, b, o.position).0 < cfg.clearance_mm * 0.95)
}

/// The hybrid method: the local field; single-obstacle when the field turns
/// the robot more than `hybrid_switch_rad` away from the goal; A* when the
/// robot is trapped, that is when the field cancels out or the
/// single-obstacle detour is itself blocked.
pub fn hybrid(cfg: &AvoidConfig, from: V2, goal: V2, obstacles: &[Obstacle]) -> AvoidPlan {
    let to_goal = goal - from;
    if to_goal.norm() < 1.0 {
        return AvoidPlan::straight(goal, "hybrid");
    }
    let force = local_force(cfg, from, goal, obstacles);
    let trapped_in_field = force.norm() < 0.05;
    let angle = if trapped_in_field { PI } else { to_goal.angle(&force) };
    if angle <= cfg.hybrid_switch_rad {
        let mut p = local_field(cfg, from, goal, obstacles);
        p.method = "hybrid/local-field";
        return p;
    }
    if !trapped_in_field && let Some(mut p) = single_obstacle(cfg, from, goal, obstacles) {
        let detour_free = inside_field(p.sub_goal)
            && !blocked(cfg, from, p.sub_goal, obstacles)
            && !obstacles.iter().any(|o| (o.position - p.sub_goal).norm() < cfg.clearance_mm);
        if detour_free {
            p.method = "hybrid/single-obstacle";
            return p;
        }
    }
    let mut p = astar_plan(cfg, from, goal, obstacles);
    p.method = "hybrid/astar";
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(x: f64, y: f64) -> Obstacle {
        Obstacle { position: V2::new(x, y), velocity: V2::zeros(), team_mate: false }
    }

    fn cfg() -> AvoidConfig {
        AvoidConfig::default()
    }

    /// Whether the polyline through `points` keeps clear of every obstacle.
    fn clear(points: &[V2], obstacles: &[Obstacle], clearance: f64) -> bool {
        points.windows(2).all(|w| obstacles.iter().all(|o| segment_distance(w[0], w[1], o.position).0 >= clearance - 1e-6))
    }

    #[test]
    fn a_free_line_is_driven_straight_by_every_method() {
        let from = V2::new(-500.0, 0.0);
        let goal = V2::new(500.0, 0.0);
        let obstacles = [still(0.0, 600.0)];
        for kind in AvoidanceKind::ALL {
            let p = plan(kind, &cfg(), from, goal, &obstacles);
            let dir = (p.sub_goal - from).normalize();
            assert!(dir.x > 0.95, "{kind:?} {p:?}");
        }
    }

    #[test]
    fn single_obstacle_places_the_target_120_mm_beside_the_obstacle() {
        let c = AvoidConfig { single_offset_mm: 120.0, clearance_mm: 100.0, ..cfg() };
        let p = single_obstacle(&c, V2::new(-500.0, 0.0), V2::new(500.0, 0.0), &[still(0.0, 20.0)]).unwrap();
        // The obstacle sits left of the line, so the robot passes right.
        assert!((p.sub_goal - V2::new(0.0, 20.0 - 120.0)).norm() < 1e-9, "{p:?}");
        assert!(single_obstacle(&c, V2::new(-500.0, 0.0), V2::new(500.0, 0.0), &[still(0.0, 300.0)]).is_none());
    }

    #[test]
    fn the_moving_obstacle_exception_lets_a_robot_drive_straight() {
        let from = V2::new(-600.0, 0.0);
        let goal = V2::new(600.0, 0.0);
        // A team mate crossing our line fast, well before we get there.
        let leaving = Obstacle { position: V2::new(0.0, 0.0), velocity: V2::new(0.0, 1500.0), team_mate: true };
        assert!(single_obstacle(&cfg(), from, goal, &[leaving]).is_none());
        // The same robot standing still, or an opponent doing the same, is avoided.
        let standing = Obstacle { velocity: V2::zeros(), ..leaving };
        assert!(single_obstacle(&cfg(), from, goal, &[standing]).is_some());
        let opponent = Obstacle { team_mate: false, ..leaving };
        assert!(single_obstacle(&cfg(), from, goal, &[opponent]).is_some());
    }

    #[test]
    fn astar_finds_a_path_through_a_gap_that_single_obstacle_cannot() {
        let c = cfg();
        let from = V2::new(-600.0, 0.0);
        let goal = V2::new(600.0, 0.0);
        // A wall of robots across the field at x = 0, 110 mm apart (closer
        // than two clearances), with one gap between y = 220 and y = 550.
        let obstacles: Vec<Obstacle> =
            (-8..=8).filter(|i| *i != 3 && *i != 4).map(|i| still(0.0, i as f64 * 110.0)).collect();
        // Single-obstacle's detour beside the robot on the line lands inside the wall.
        let single = single_obstacle(&c, from, goal, &obstacles).unwrap();
        assert!(!clear(&[from, single.sub_goal, goal], &obstacles, c.clearance_mm * 0.9));
        let p = astar_plan(&c, from, goal, &obstacles);
        assert_eq!(p.method, "astar");
        let mut path = vec![from];
        path.extend(&p.waypoints);
        assert_eq!(*path.last().unwrap(), goal);
        assert!(clear(&path, &obstacles, c.clearance_mm), "{path:?}");
        assert_eq!(p.sub_goal, path[1]);
        // It goes through the gap.
        assert!(path.iter().any(|q| q.x.abs() < 150.0 && q.y > 220.0 && q.y < 550.0), "{path:?}");
    }

    #[test]
    fn the_fields_push_away_from_a_robot_on_the_line() {
        let from = V2::new(-200.0, 0.0);
        let goal = V2::new(800.0, 0.0);
        let obstacles = [still(-60.0, 20.0)];
        for kind in [AvoidanceKind::LocalField, AvoidanceKind::GlobalField] {
            let p = plan(kind, &cfg(), from, goal, &obstacles);
            assert!(p.sub_goal.y < -1.0, "{kind:?} should bend right of the robot: {p:?}");
        }
    }

    #[test]
    fn hybrid_switches_methods_by_the_thesis_rule() {
        let c = cfg();
        // Nothing near: the field.
        assert_eq!(hybrid(&c, V2::new(0.0, 0.0), V2::new(500.0, 0.0), &[]).method, "hybrid/local-field");
        // A robot right in front: the field turns us by more than 0.4 pi.
        let p = hybrid(&c, V2::new(0.0, 0.0), V2::new(800.0, 0.0), &[still(60.0, 5.0)]);
        assert_eq!(p.method, "hybrid/single-obstacle", "{p:?}");
        // Boxed in on three sides: A*.
        let trap = [still(90.0, 0.0), still(60.0, 110.0), still(60.0, -110.0), still(170.0, 60.0), still(170.0, -60.0)];
        let p = hybrid(&c, V2::new(0.0, 0.0), V2::new(800.0, 0.0), &trap);
        assert_eq!(p.method, "hybrid/astar", "{p:?}");
    }

    #[test]
    fn names_round_trip() {
        for k in AvoidanceKind::ALL {
            assert_eq!(AvoidanceKind::from_name(k.name()), Some(k));
        }
    }
}
