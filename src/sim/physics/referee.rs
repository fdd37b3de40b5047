//! The referee of the physics world: goals and the kick-offs after them, a
//! free ball when the ball lies still, the halves and the end of the match.
//! It places the teams in their own kick-off formations, which the FIRA
//! rules in [`crate::rules`] bound.

use rand::Rng;

use super::PhysicsWorld;
use crate::field::*;
use crate::msg::v1::{GameEventKind, Team};
use crate::rules::{cleared_of, free_ball, goal_scored, halves, score_goal, BALL_JITTER_MM, KICK_OFF_JITTER_MM};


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
        let (still_mm, free_s) = (self.config.free_ball_still_mm, self.config.free_ball_s);
        if let Some((spot, call)) = free_ball(&mut self.still_since, (bx, by), now_ns, still_mm, free_s) {
            self.free_ball(spot);
            events.push(call);
        }
        let (calls, kicker) = halves(&mut self.half, &mut self.ended, self.score, now_ns, self.config.half_s);
        if let Some(kicker) = kicker {
            self.kick_off_positions(kicker);
        }
        events.extend(calls);
        events
    }

    /// Put the ball on a free-ball spot and move robots off it.
    pub(super) fn free_ball(&mut self, spot: (f64, f64)) {
        self.place(self.ball, spot.0, spot.1, 0.0);
        for i in 0..self.robots.len() {
            let (x, y, theta) = self.pose_of(self.robots[i].body);
            if let Some((cx, cy)) = cleared_of(spot, (x, y)) {
                self.place(self.robots[i].body, cx, cy, theta);
            }
        }
    }
}
