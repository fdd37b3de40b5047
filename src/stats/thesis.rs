//! The measures of the thesis's Table 14 (section 3.4), counted from what
//! was seen, frame by frame, for both teams alike. They use positions only,
//! so they count the same on a simulated match, on vision of a real one,
//! and for an opponent whose plans nobody logs. Pure: scenes in, numbers out.
//!
//! * **Shot attempt**: a robot reaches the ball (its centre within
//!   `contact_mm` of the ball's) from behind it: the ball lies between the
//!   robot and the goal its team attacks, within [`ATTEMPT_CONE_RAD`] of
//!   the line from the robot through the ball to the goal's centre. One
//!   attempt per approach: the team's next one starts only after none of its
//!   robots has been in such contact for [`ATTEMPT_GAP_S`] (a robot
//!   pushing the ball ahead of it touches it again and again).
//! * **Recovery after a failed shot**: from a shot (the [`super`]
//!   definition) after which the team scores no goal before its next shot
//!   attempt, to that attempt; a shot followed by a stoppage first (goal,
//!   kick-off, free ball, half end) is not counted.
//! * **Penalty area**: the share of frames with 3 or more of a team's
//!   robots in its own penalty area, and with exactly 2 (a robot counts by
//!   its centre).
//! * **Long dribbles conceded**: the other team holds the ball (the
//!   possession definition) while it moves at least [`LONG_DRIBBLE_MM`]
//!   towards this team's goal from where the possession began; counted with
//!   those that end in a shot or a goal by the other team, during the
//!   possession or within [`DRIBBLE_END_S`] after it.

use serde::Serialize;

use super::events::{Scene, TimedShot};
use super::Thresholds;
use crate::field::FieldGeometry;
use crate::msg::v1::Team;

/// How far off the line to the goal's centre a robot may reach the ball
/// and still be attempting a shot, rad (45°).
pub const ATTEMPT_CONE_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// How long a team must be out of attacking contact before its next
/// contact is a new attempt, s.
pub const ATTEMPT_GAP_S: f64 = 0.3;
/// The ball's progress towards a goal that makes a possession a long
/// dribble, mm (BACKUP_ATTACKER's 600 mm behind the ball).
pub const LONG_DRIBBLE_MM: f64 = 600.0;
/// How long after a long dribble a shot or goal still counts as its end, s.
pub const DRIBBLE_END_S: f64 = 1.0;

/// One team's Table 14 figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ThesisMeasures {
    pub shot_attempts: u32,
    pub shot_attempts_per_second: f64,
    /// Shots that scored no goal before the team's next attempt.
    pub failed_shots: u32,
    /// Mean time from a failed shot to the next attempt, s; `None` when no
    /// failed shot was followed by one.
    pub recovery_after_failed_shot_s: Option<f64>,
    pub penalty_area_three_or_more_share: f64,
    pub penalty_area_two_share: f64,
    pub long_dribbles_conceded: u32,
    /// Of those, the ones ending in the other team's shot or goal.
    pub long_dribbles_conceded_ending_in_shot: u32,
    pub long_dribbles_conceded_ending_in_goal: u32,
}

/// A possession of one team and how far the ball went towards the other
/// team's goal.
#[derive(Clone, Copy, Debug)]
struct Dribble {
    holder: usize,
    start_x: f64,
    progress_mm: f64,
    /// The holder shot during it.
    shot: bool,
}

/// A long dribble that ended, waiting [`DRIBBLE_END_S`] for a shot or goal.
#[derive(Clone, Copy, Debug)]
struct Ended {
    holder: usize,
    until_ns: u64,
    shot: bool,
    goal: bool,
}

#[derive(Debug, Default, Clone, Copy)]
struct TeamState {
    attempts: u32,
    /// The last frame of attacking contact, if it was within the gap.
    last_contact_ns: Option<u64>,
    /// A shot waiting for the next attempt, and the failed shots' recoveries.
    pending_shot_ns: Option<u64>,
    failed: u32,
    recovery_sum_s: f64,
    recoveries: u32,
    area_three: u64,
    area_two: u64,
    conceded: u32,
    conceded_shot: u32,
    conceded_goal: u32,
}

/// The Table 14 figures, one scene at a time.
#[derive(Clone, Debug)]
pub(crate) struct ThesisTally {
    field: FieldGeometry,
    th: Thresholds,
    frames: u64,
    teams: [TeamState; 2],
    dribble: Option<Dribble>,
    ended: Vec<Ended>,
}

fn index(team: Team) -> Option<usize> {
    match team {
        Team::Home => Some(0),
        Team::Away => Some(1),
        Team::Unspecified => None,
    }
}

/// The teams by index: home, away.
const TEAMS: [Team; 2] = [Team::Home, Team::Away];

impl ThesisTally {
    pub fn new(field: FieldGeometry, th: Thresholds) -> ThesisTally {
        ThesisTally { field, th, frames: 0, teams: [TeamState::default(); 2], dribble: None, ended: Vec::new() }
    }

    /// Whether robot `r` of team `i` reaches ball `b` from behind it.
    fn attacking_contact(&self, i: usize, r: (f64, f64), b: (f64, f64)) -> bool {
        let (dx, dy) = (b.0 - r.0, b.1 - r.1);
        let reach = dx.hypot(dy);
        if reach > self.th.contact_mm || reach == 0.0 {
            return false;
        }
        let goal = (TEAMS[i].attack_sign() * self.field.half_length_mm(), 0.0);
        let (gx, gy) = (goal.0 - b.0, goal.1 - b.1);
        let cos = (dx * gx + dy * gy) / (reach * gx.hypot(gy).max(1e-9));
        cos >= ATTEMPT_CONE_RAD.cos()
    }

    /// The next frame's scene, with the team holding the ball after it
    /// (the possession tracker's).
    pub fn push(&mut self, scene: &Scene, holder: Option<Team>) {
        self.frames += 1;
        let t = scene.t_ns;
        for (i, &team) in TEAMS.iter().enumerate() {
            let robots = || scene.robots.iter().filter(move |r| r.0 == team);
            // Its own penalty area lies at the goal it defends.
            let own_goal_x = -team.attack_sign() * self.field.half_length_mm();
            let in_area = robots()
                .filter(|r| (r.2 - own_goal_x).abs() <= self.field.penalty_area_depth_mm && r.3.abs() <= self.field.penalty_area_width_mm / 2.0)
                .count();
            let contact = scene.ball.is_some_and(|b| robots().any(|r| self.attacking_contact(i, (r.2, r.3), b)));
            let s = &mut self.teams[i];
            s.area_three += u64::from(in_area >= 3);
            s.area_two += u64::from(in_area == 2);
            let new = s.last_contact_ns.is_none_or(|l| t.saturating_sub(l) as f64 * 1e-9 > ATTEMPT_GAP_S);
            if contact && new {
                s.attempts += 1;
                if let Some(shot_ns) = s.pending_shot_ns.take() {
                    s.failed += 1;
                    s.recovery_sum_s += t.saturating_sub(shot_ns) as f64 * 1e-9;
                    s.recoveries += 1;
                }
            }
            if contact {
                s.last_contact_ns = Some(t);
            }
        }
        self.track_dribble(scene, holder);
        self.settle(t);
    }

    /// A shot struck in the frame just pushed.
    pub fn shot(&mut self, shot: &TimedShot) {
        let Some(i) = index(shot.team) else { return };
        self.teams[i].pending_shot_ns = Some(shot.t_ns);
        if let Some(d) = self.dribble.as_mut().filter(|d| d.holder == i) {
            d.shot = true;
        }
        for e in self.ended.iter_mut().filter(|e| e.holder == i) {
            e.shot = true;
        }
    }

    fn track_dribble(&mut self, scene: &Scene, holder: Option<Team>) {
        let holder = holder.and_then(index);
        let Some(b) = scene.ball else { return };
        match (&mut self.dribble, holder) {
            (Some(d), Some(h)) if d.holder == h => d.progress_mm = d.progress_mm.max(TEAMS[h].attack_sign() * (b.0 - d.start_x)),
            (_, h) => {
                self.end_dribble(scene.t_ns, false);
                self.dribble = h.map(|h| Dribble { holder: h, start_x: b.0, progress_mm: 0.0, shot: false });
            }
        }
    }

    /// The possession is over; a long dribble waits [`DRIBBLE_END_S`] for
    /// its ending.
    fn end_dribble(&mut self, t_ns: u64, goal: bool) {
        let Some(d) = self.dribble.take() else { return };
        if d.progress_mm >= LONG_DRIBBLE_MM {
            self.teams[1 - d.holder].conceded += 1;
            self.ended.push(Ended { holder: d.holder, until_ns: t_ns.saturating_add((DRIBBLE_END_S * 1e9) as u64), shot: d.shot, goal });
        }
    }

    /// Count the long dribbles whose time for an ending has run out.
    fn settle(&mut self, t_ns: u64) {
        let teams = &mut self.teams;
        self.ended.retain(|e| {
            if t_ns <= e.until_ns {
                return true;
            }
            let defender = &mut teams[1 - e.holder];
            defender.conceded_shot += u32::from(e.shot || e.goal);
            defender.conceded_goal += u32::from(e.goal);
            false
        });
    }

    /// A goal for `team` at `t_ns`: its pending shot scored, and its long
    /// dribble (running or just ended) ends in a goal.
    pub fn goal(&mut self, team: Team, t_ns: u64) {
        let Some(i) = index(team) else { return };
        self.teams[i].pending_shot_ns = None;
        if self.dribble.is_some_and(|d| d.holder == i) {
            self.end_dribble(t_ns, true);
        }
        for e in self.ended.iter_mut().filter(|e| e.holder == i) {
            e.goal = true;
        }
    }

    /// Play stops: nobody's pending shot waits across it, and the
    /// possession ends.
    pub fn stoppage(&mut self, t_ns: u64) {
        for s in &mut self.teams {
            s.pending_shot_ns = None;
            s.last_contact_ns = None;
        }
        self.end_dribble(t_ns, false);
    }

    /// The figures so far, as if the match ended now: a running long
    /// dribble and those waiting for their ending are counted as they stand.
    pub fn measures(&self, duration_s: f64) -> [ThesisMeasures; 2] {
        let mut end = self.clone();
        end.end_dribble(u64::MAX / 2, false);
        end.settle(u64::MAX);
        let frames = end.frames.max(1) as f64;
        end.teams.map(|s| ThesisMeasures {
            shot_attempts: s.attempts,
            shot_attempts_per_second: if duration_s > 0.0 { f64::from(s.attempts) / duration_s } else { 0.0 },
            failed_shots: s.failed,
            recovery_after_failed_shot_s: (s.recoveries > 0).then(|| s.recovery_sum_s / f64::from(s.recoveries)),
            penalty_area_three_or_more_share: s.area_three as f64 / frames,
            penalty_area_two_share: s.area_two as f64 / frames,
            long_dribbles_conceded: s.conceded,
            long_dribbles_conceded_ending_in_shot: s.conceded_shot,
            long_dribbles_conceded_ending_in_goal: s.conceded_goal,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(frame: u64, ball: (f64, f64), robots: Vec<(Team, f64, f64)>) -> Scene {
        Scene { t_ns: frame * 30_000_000, ball: Some(ball), robots: robots.into_iter().map(|(t, x, y)| (t, None, x, y)).collect() }
    }

    fn tally() -> ThesisTally {
        ThesisTally::new(FieldGeometry::MIROSOT, Thresholds::default())
    }

    #[test]
    fn reaching_the_ball_from_behind_is_an_attempt_and_from_in_front_is_none() {
        let mut t = tally();
        // Home attacks +x: a robot 60 mm behind the ball, then again after a gap.
        for f in 0..3 {
            t.push(&scene(f, (500.0, 0.0), vec![(Team::Home, 440.0, 0.0)]), None);
        }
        for f in 3..20 {
            t.push(&scene(f, (500.0, 0.0), vec![(Team::Home, 0.0, 0.0)]), None);
        }
        t.push(&scene(20, (500.0, 0.0), vec![(Team::Home, 440.0, 10.0)]), None);
        // The away team (attacking -x) touching the ball from its +x side
        // attempts; from the -x side it does not.
        t.push(&scene(40, (0.0, 0.0), vec![(Team::Away, -60.0, 0.0)]), None);
        let [home, away] = t.measures(10.0);
        assert_eq!(home.shot_attempts, 2);
        assert_eq!(away.shot_attempts, 0);
        assert!((home.shot_attempts_per_second - 0.2).abs() < 1e-12);
    }

    #[test]
    fn a_failed_shot_is_timed_to_the_next_attempt_and_a_scoring_one_is_not() {
        let mut t = tally();
        let shot = |f: u64| TimedShot { t_ns: f * 30_000_000, team: Team::Home, robot_id: None, on_goal: true, x_mm: 0.0, y_mm: 0.0, speed_mm_s: 2000.0 };
        t.push(&scene(0, (0.0, 0.0), vec![(Team::Home, -500.0, 0.0)]), None);
        t.shot(&shot(0));
        // The next attempt 1.5 s later.
        t.push(&scene(50, (300.0, 0.0), vec![(Team::Home, 240.0, 0.0)]), None);
        // A shot that scores, then an attempt: no recovery counted.
        t.shot(&shot(60));
        t.goal(Team::Home, 61 * 30_000_000);
        t.push(&scene(100, (300.0, 0.0), vec![(Team::Home, 240.0, 0.0)]), None);
        let [home, _] = t.measures(10.0);
        assert_eq!(home.failed_shots, 1);
        assert!((home.recovery_after_failed_shot_s.expect("recovery") - 1.5).abs() < 1e-9);
    }

    #[test]
    fn robots_in_the_own_penalty_area_and_a_long_dribble_conceded() {
        let mut t = tally();
        // Three home robots in the home penalty area (x < -750), two away
        // robots in the away one.
        let robots = vec![(Team::Home, -1000.0, 0.0), (Team::Home, -900.0, 300.0), (Team::Home, -800.0, -300.0), (Team::Away, 1000.0, 0.0), (Team::Away, 900.0, 100.0)];
        // The away team holds the ball from x = 600 to x = -100: 700 mm
        // towards the home goal, then shoots.
        for f in 0..8 {
            t.push(&scene(f, (600.0 - 100.0 * f as f64, 0.0), robots.clone()), Some(Team::Away));
        }
        t.shot(&TimedShot { t_ns: 7 * 30_000_000, team: Team::Away, robot_id: None, on_goal: false, x_mm: -100.0, y_mm: 0.0, speed_mm_s: 1500.0 });
        t.push(&scene(8, (-300.0, 0.0), robots.clone()), None);
        t.push(&scene(9, (-500.0, 0.0), robots), None);
        let [home, away] = t.measures(1.0);
        assert_eq!(home.penalty_area_three_or_more_share, 1.0);
        assert_eq!(away.penalty_area_two_share, 1.0);
        assert_eq!((home.long_dribbles_conceded, home.long_dribbles_conceded_ending_in_shot, home.long_dribbles_conceded_ending_in_goal), (1, 1, 0));
        assert_eq!(away.long_dribbles_conceded, 0);
    }
}
