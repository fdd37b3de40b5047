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

/// The free-ball spots: one per quarter of the field.
pub const FREE_BALL_SPOTS: [(f64, f64); 4] = [(550.0, 400.0), (550.0, -400.0), (-550.0, 400.0), (-550.0, -400.0)];

/// How far every robot must stand from a free-ball spot, mm.
pub const FREE_BALL_CLEAR_MM: f64 = 150.0;

/// Where a robot at `(x, y)` is moved to for a free ball on `spot`: out to
/// [`FREE_BALL_CLEAR_MM`] along the line from the spot, if it stands nearer.
pub fn cleared_of(spot: (f64, f64), (x, y): (f64, f64)) -> Option<(f64, f64)> {
    let (dx, dy) = (x - spot.0, y - spot.1);
    let d = dx.hypot(dy);
    (d < FREE_BALL_CLEAR_MM).then(|| {
        let (ux, uy) = if d > 1e-6 { (dx / d, dy / d) } else { (-1.0, 0.0) };
        (spot.0 + ux * FREE_BALL_CLEAR_MM, spot.1 + uy * FREE_BALL_CLEAR_MM)
    })
}

/// A referee's call, as every simulated world makes it.
pub type Call = (GameEventKind, Team, String);

/// Where the ball has lain still since when, and whether it has lain
/// within `still_mm` of one spot for `free_ball_s`: then the spot it is
/// put on (the nearest of [`FREE_BALL_SPOTS`]), with the call, and the
/// clock starts again there.
pub fn free_ball(still: &mut (f64, f64, u64), (bx, by): (f64, f64), now_ns: u64, still_mm: f64, free_ball_s: f64) -> Option<((f64, f64), Call)> {
    let (sx, sy, since) = *still;
    if (bx - sx).hypot(by - sy) > still_mm {
        *still = (bx, by, now_ns);
        return None;
    }
    if (now_ns.saturating_sub(since) as f64 * 1e-9) < free_ball_s {
        return None;
    }
    let spot = FREE_BALL_SPOTS.iter().copied().min_by(|a, b| (a.0 - bx).hypot(a.1 - by).total_cmp(&(b.0 - bx).hypot(b.1 - by))).unwrap_or((0.0, 0.0));
    *still = (spot.0, spot.1, now_ns);
    Some((spot, (GameEventKind::FreeBall, Team::Unspecified, format!("ball still at ({bx:.0}, {by:.0}) mm for {free_ball_s:.0} s"))))
}

/// The halves at `now_ns`: the end of the first (then the away team kicks
/// off the second: `Some(Team::Away)`, for the caller to place) and the end
/// of the match, each once.
pub fn halves(half: &mut u32, ended: &mut bool, score: Score, now_ns: u64, half_s: f64) -> (Vec<Call>, Option<Team>) {
    let half_ns = (half_s * 1e9) as u64;
    if *half == 1 && now_ns >= half_ns {
        *half = 2;
        let calls = vec![
            (GameEventKind::HalfEnd, Team::Unspecified, "end of the first half".to_owned()),
            (GameEventKind::HalfStart, Team::Unspecified, "second half".to_owned()),
            (GameEventKind::KickOff, Team::Away, "second-half kick-off".to_owned()),
        ];
        return (calls, Some(Team::Away));
    }
    if *half == 2 && !*ended && now_ns >= 2 * half_ns {
        *ended = true;
        let calls = vec![
            (GameEventKind::HalfEnd, Team::Unspecified, "end of the second half".to_owned()),
            (GameEventKind::MatchEnd, Team::Unspecified, format!("final score {}:{}", score.home, score.away)),
        ];
        return (calls, None);
    }
    (Vec::new(), None)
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


#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_still_for_the_free_ball_time_goes_to_the_nearest_spot_once() {
        let mut still = (400.0, 300.0, 0);
        // Moving restarts the clock where the ball is.
        assert!(free_ball(&mut still, (450.0, 300.0), 1_000_000_000, 20.0, 5.0).is_none());
        assert_eq!(still, (450.0, 300.0, 1_000_000_000));
        assert!(free_ball(&mut still, (455.0, 300.0), 5_900_000_000, 20.0, 5.0).is_none());
        let (spot, (kind, _, detail)) = free_ball(&mut still, (455.0, 300.0), 6_000_000_000, 20.0, 5.0).unwrap();
        assert_eq!((spot, kind), ((550.0, 400.0), GameEventKind::FreeBall));
        assert!(detail.contains("(455, 300)"), "{detail}");
        assert_eq!(still, (550.0, 400.0, 6_000_000_000));
    }

    #[test]
    fn each_half_ends_once_and_the_away_team_kicks_off_the_second() {
        let (mut half, mut ended) = (1, false);
        let score = Score { home: 2, away: 1 };
        assert_eq!(halves(&mut half, &mut ended, score, 9_000_000_000, 10.0), (Vec::new(), None));
        let (calls, kicker) = halves(&mut half, &mut ended, score, 10_000_000_000, 10.0);
        assert_eq!((half, kicker, calls.len()), (2, Some(Team::Away), 3));
        assert_eq!(halves(&mut half, &mut ended, score, 15_000_000_000, 10.0).0.len(), 0);
        let (calls, kicker) = halves(&mut half, &mut ended, score, 20_000_000_000, 10.0);
        assert!(ended && kicker.is_none() && calls[1].2 == "final score 2:1", "{calls:?}");
        assert!(halves(&mut half, &mut ended, score, 30_000_000_000, 10.0).0.is_empty());
    }
}
