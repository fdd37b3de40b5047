//! The referee of the physics world: goals and the kick-offs after them, a
//! free ball when the ball lies still, the halves and the end of the match.
//! It places the teams in their own kick-off formations, which the FIRA
//! rules in [`crate::rules`] bound.

use rand::Rng;

use super::PhysicsWorld;
use crate::field::*;
use crate::msg::v1::{GameEventKind, Team};
use crate::rules::{goal_scored, score_goal, BALL_JITTER_MM, KICK_OFF_JITTER_MM};

/// The free-ball spots: one per quarter of the field.
pub const FREE_BALL_SPOTS: [(f64, f64); 4] = [(550.0, 400.0), (550.0, -400.0), (-550.0, 400.0), (-550.0, -400.0)];


impl PhysicsWorld {
    /// Every robot to its team's kick-off formation: the attacking one for
    /// `kicker`, the defending one for the other team.
    pub(super) fn kick_off_positions(&mut self, kicker: Team) {
        for i in 0..self.robots.len() {
            let (team, id) = (self.robots[i].team, self.robots[i].id as usize);
            let side = team.attack_sign();
            let formation = if team == Team::Home { &self.teams.home_kick_off } else { &self.teams.away_kick_off };
            let (x, y) = if team == kicker { formation.attack[id] } else { formation.defend[id] };
            let jitter: f64 = self.rng.random_range(-KICK_OFF_JITTER_MM..KICK_OFF_JITTER_MM);
            let theta = if side > 0.0 { 0.0 } else { std::f64::consts::PI };
            self.place(self.robots[i].body, x * side, (y + jitter) * side, theta);
        }
        let y = self.rng.random_range(-BALL_JITTER_MM..BALL_JITTER_MM);
        self.place(self.ball, 0.0, y, 0.0);
        self.still_since = (0.0, y, self.last_time_ns.unwrap_or(0));
    }

    /// The referee, after the world moved: goals, free balls, halves.
    pub(super) fn referee(&mut self, now_ns: u64) -> Vec<(GameEventKind, Team, String)> {
        let mut events = Vec::new();
        let (bx, by) = self.ball_position();
        if let Some(scorer) = goal_scored(&FieldGeometry::MIROSOT, (bx, by)) {
            self.kick_off_positions(scorer.other());
            return score_goal(&mut self.score, scorer, by).into();
        }
        let (sx, sy, since) = self.still_since;
        if (bx - sx).hypot(by - sy) > self.config.free_ball_still_mm {
            self.still_since = (bx, by, now_ns);
        } else if now_ns.saturating_sub(since) as f64 * 1e-9 >= self.config.free_ball_s {
            let spot = FREE_BALL_SPOTS
                .iter()
                .copied()
                .min_by(|a, b| (a.0 - bx).hypot(a.1 - by).total_cmp(&(b.0 - bx).hypot(b.1 - by)))
                .unwrap_or((0.0, 0.0));
            self.free_ball(spot);
            self.still_since = (spot.0, spot.1, now_ns);
            events.push((GameEventKind::FreeBall, Team::Unspecified, format!("ball still at ({bx:.0}, {by:.0}) mm for {:.0} s", self.config.free_ball_s)));
        }
        let half_ns = (self.config.half_s * 1e9) as u64;
        if self.half == 1 && now_ns >= half_ns {
            self.half = 2;
            events.push((GameEventKind::HalfEnd, Team::Unspecified, "end of the first half".to_owned()));
            self.kick_off_positions(Team::Away);
            events.push((GameEventKind::HalfStart, Team::Unspecified, "second half".to_owned()));
            events.push((GameEventKind::KickOff, Team::Away, "second-half kick-off".to_owned()));
        } else if self.half == 2 && !self.ended && now_ns >= 2 * half_ns {
            self.ended = true;
            events.push((GameEventKind::HalfEnd, Team::Unspecified, "end of the second half".to_owned()));
            events.push((GameEventKind::MatchEnd, Team::Unspecified, format!("final score {}:{}", self.score.home, self.score.away)));
        }
        events
    }

    /// Put the ball on a free-ball spot and move robots off it.
    pub(super) fn free_ball(&mut self, spot: (f64, f64)) {
        self.place(self.ball, spot.0, spot.1, 0.0);
        let clear = 150.0;
        for i in 0..self.robots.len() {
            let (x, y, theta) = self.pose_of(self.robots[i].body);
            let (dx, dy) = (x - spot.0, y - spot.1);
            let d = dx.hypot(dy);
            if d < clear {
                let (ux, uy) = if d > 1e-6 { (dx / d, dy / d) } else { (-1.0, 0.0) };
                self.place(self.robots[i].body, spot.0 + ux * clear, spot.1 + uy * clear, theta);
            }
        }
    }
}
