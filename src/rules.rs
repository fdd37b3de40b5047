//! The FIRA MiroSot rules that both a strategy and the referee must keep:
//! the teams (their names, the goal each attacks, the other team) and where
//! the robots may stand at a kick-off. One copy, which the strategy loader
//! checks formations against, the simulated referee places robots by, and
//! the statistics, the viewers and the report name teams by. Pure
//! functions of positions.

use crate::msg::v1::{GameEventKind, Score, Team};
use crate::field::{FieldGeometry, BALL_RADIUS_MM, ROBOT_SIZE_MM, TEAM_SIZE, MIROSOT};

impl Team {
    /// "home", "away" or "unknown", as every table, picture and entity
    /// path names the team.
    pub fn name(self) -> &'static str {
        match self {
            Team::Home => "home",
            Team::Away => "away",
            Team::Unspecified => "unknown",
        }
    }

    /// The other team; an unknown team has none and stays unknown.
    pub fn other(self) -> Team {
        match self {
            Team::Home => Team::Away,
            Team::Away => Team::Home,
            Team::Unspecified => Team::Unspecified,
        }
    }

    /// The direction along x this team attacks: home plays towards the
    /// goal at +x, away towards -x (in the field's frame, both halves:
    /// the teams' frames turn with them). An unknown team attacks nowhere.
    pub fn attack_sign(self) -> f64 {
        match self {
            Team::Home => 1.0,
            Team::Away => -1.0,
            Team::Unspecified => 0.0,
        }
    }
}

/// The goal rule (FIRA MiroSot): a goal is scored when the whole ball has
/// crossed a goal line between the posts, by the team that attacks that
/// goal. Both simulated referees and the statistics of a log without a
/// referee decide by it.
pub fn goal_scored(field: &FieldGeometry, (x, y): (f64, f64)) -> Option<Team> {
    let inside_mouth = y.abs() < field.goal_width_mm / 2.0;
    (inside_mouth && x.abs() > field.half_length_mm() + BALL_RADIUS_MM).then_some(if x > 0.0 { Team::Home } else { Team::Away })
}

/// The referee's scoring step: the goal counted, and the events of the
/// goal and of the kick-off that the other team then takes.
pub fn score_goal(score: &mut Score, scorer: Team, at_y_mm: f64) -> [(GameEventKind, Team, String); 2] {
    match scorer {
        Team::Home => score.home += 1,
        Team::Away => score.away += 1,
        Team::Unspecified => {}
    }
    [
        (GameEventKind::Goal, scorer, format!("goal at y = {at_y_mm:.0} mm")),
        (GameEventKind::KickOff, scorer.other(), "kick-off after goal".to_owned()),
    ]
}

/// Where a team's robots stand at a kick-off, by robot id, in the team's own
/// frame (attacking +x, the ball on the centre spot): `attack` when the team
/// kicks off, `defend` when the other team does. In MiroSot the teams place
/// their own robots; the referee checks the rules, which [`KickOff::check`]
/// states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickOff {
    pub attack: [(f64, f64); TEAM_SIZE],
    pub defend: [(f64, f64); TEAM_SIZE],
}

/// The formation of a strategy file without a `[kick_off]` table: keeper,
/// two defenders, two attackers. Kicking off, one attacker stands inside the
/// centre circle; defending, it stands outside.
pub const DEFAULT_KICK_OFF: KickOff = KickOff {
    attack: [(-1000.0, 0.0), (-650.0, 300.0), (-650.0, -300.0), (-300.0, 200.0), (-150.0, -150.0)],
    defend: [(-1000.0, 0.0), (-650.0, 300.0), (-650.0, -300.0), (-300.0, 200.0), (-350.0, -150.0)],
};

/// The referee puts each robot down up to this far along y from its spot,
/// and the ball up to `BALL_JITTER_MM` from the centre spot, so no two
/// kick-offs are alike; the rules must hold for every such placement.
pub const KICK_OFF_JITTER_MM: f64 = 20.0;
pub const BALL_JITTER_MM: f64 = 30.0;

impl Default for KickOff {
    fn default() -> Self {
        DEFAULT_KICK_OFF
    }
}

impl KickOff {
    /// The kick-off rules (FIRA MiroSot): every robot wholly in its own half
    /// and on the field, clear of the ball and of each other; the defending
    /// team wholly outside the centre circle, and the kicking team with at
    /// most one robot inside it. Spots must stay clear of the ball and of
    /// each other wherever the placement jitter puts them. Says what breaks
    /// the rules, naming the robot.
    pub fn check(spots: &[(f64, f64)], attacking: bool) -> Result<(), String> {
        let half = ROBOT_SIZE_MM / 2.0;
        // A robot clears a circle when its farthest corner does.
        let outside_circle = MIROSOT.centre_circle_radius_mm + half * std::f64::consts::SQRT_2;
        if spots.len() != TEAM_SIZE {
            return Err(format!("needs {TEAM_SIZE} spots, one per robot id, got {}", spots.len()));
        }
        let mut inside = Vec::new();
        for (id, &(x, y)) in spots.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) || x.abs() > MIROSOT.half_length_mm() - half || y.abs() > MIROSOT.half_width_mm() - half {
                return Err(format!("robot {id} at ({x}, {y}) is not on the field"));
            }
            if x > -half {
                return Err(format!("robot {id} at ({x}, {y}) is not wholly in its own half (x must be at most -{half} mm)"));
            }
            if x.hypot((y.abs() - KICK_OFF_JITTER_MM - BALL_JITTER_MM).max(0.0)) < half * std::f64::consts::SQRT_2 + BALL_RADIUS_MM {
                return Err(format!("robot {id} at ({x}, {y}) touches the ball on the centre spot"));
            }
            if x.hypot(y) < outside_circle {
                inside.push(id);
            }
            for (other, &(ox, oy)) in spots.iter().enumerate().take(id) {
                if (x - ox).hypot(((y - oy).abs() - 2.0 * KICK_OFF_JITTER_MM).max(0.0)) < ROBOT_SIZE_MM * std::f64::consts::SQRT_2 {
                    return Err(format!("robots {other} and {id} overlap"));
                }
            }
        }
        match (attacking, inside.as_slice()) {
            (false, [id, ..]) => Err(format!(
                "robot {id} is inside the centre circle; the defending team stands at least {outside_circle:.0} mm from the centre"
            )),
            (true, [_, second, ..]) => Err(format!("robots {} and {second} are both inside the centre circle; the kicking team may have one there", inside[0])),
            _ => Ok(()),
        }
    }
}

