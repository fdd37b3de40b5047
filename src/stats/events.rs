//! Match events found in what was seen, frame by frame: the one definition
//! of a shot (which `mi20 stats` counts and `mi20 view` marks), possession
//! with hysteresis, the ball crossing a goal line, and the last touch before
//! a goal (which says whether it was an own goal). Each is a small
//! detector fed one scene at a time, so a log of any length is measured in
//! constant memory. Pure: scenes in, events out.

use std::collections::BTreeMap;

use super::Thresholds;
use crate::field::FieldGeometry;
use crate::geom::{segment_distance, V2};
use crate::rules::goal_scored;
use crate::msg::v1::{GameEventKind, RobotState, SimTruth, Snapshot, Team, WorldData};

/// How far an opponent's track may be from the robot it names (a frame
/// late at a robot's top speed is about 75 mm).
pub const TRACK_GATE_MM: f64 = 150.0;

/// Where a ball at `at` moving at `velocity` crosses the line x = `goal_x`,
/// if it is heading towards it: the ball's path projected onto a goal line.
fn crossing_y(at: (f64, f64), velocity: (f64, f64), goal_x: f64) -> Option<f64> {
    let (vx, vy) = velocity;
    ((goal_x - at.0) * vx > 0.0).then(|| at.1 + vy * (goal_x - at.0) / vx)
}

/// Ball and robots in one frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scene {
    pub t_ns: u64,
    pub ball: Option<(f64, f64)>,
    /// (team, robot id if known, x, y)
    pub robots: Vec<(Team, Option<u32>, f64, f64)>,
}

impl Scene {
    /// The touch rule: the robot at the ball in this frame is the nearest
    /// robot of a known team within `contact_mm` of the ball's path over
    /// the frame, from `from` to `to` (a ball seen once: its position). A
    /// robot of no known team attacks no known goal, so it never touches.
    pub fn at_ball(&self, from: (f64, f64), to: (f64, f64), contact_mm: f64) -> Option<(Team, Option<u32>, f64, f64)> {
        let (a, b) = (V2::new(from.0, from.1), V2::new(to.0, to.1));
        self.robots
            .iter()
            .filter(|r| r.0 != Team::Unspecified)
            .map(|r| (segment_distance(a, b, V2::new(r.2, r.3)).0, r))
            .filter(|(d, _)| *d <= contact_mm)
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map(|(_, r)| *r)
    }

    /// The ground truth of a simulated frame.
    pub fn of_truth(t_ns: u64, t: &SimTruth) -> Scene {
        Scene {
            t_ns,
            ball: t.ball.and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm)),
            robots: t
                .robots
                .iter()
                .filter_map(|r| r.pose.map(|p| (Team::try_from(r.team).unwrap_or(Team::Unspecified), Some(r.robot_id), p.x_mm, p.y_mm)))
                .collect(),
        }
    }

    /// What the estimator tracks: where vision last saw each robot (ours by
    /// id, the opponents without) and the ball.
    pub fn of_world(t_ns: u64, w: &WorldData) -> Scene {
        let ball = w.ball.as_ref().and_then(|b| b.observed).map(|p| (p.x_mm, p.y_mm));
        let team = |r: &RobotState| Team::try_from(r.team).unwrap_or(Team::Unspecified);
        let mut robots: Vec<_> = w.robots.iter().filter_map(|r| r.observed.map(|p| (team(r), Some(r.robot_id), p.x_mm, p.y_mm))).collect();
        robots.extend(w.opponents.iter().filter_map(|r| r.observed.map(|p| (team(r), None, p.x_mm, p.y_mm))));
        Scene { t_ns, ball, robots }
    }

    /// Name the truth's robots of the team the estimator tracks as
    /// opponents by the estimator's track ids (`tracks`: id, x, y), so
    /// that a shot, a touch and a frame name one opponent robot alike: the
    /// simulator's own numbering of the other team is known to nothing
    /// else in the log. Each track names the nearest robot within
    /// [`TRACK_GATE_MM`], nearest pairs first; a robot no track is near
    /// has no id.
    pub fn name_as_tracked(&mut self, team: Team, tracks: &[(u32, f64, f64)]) {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, r) in self.robots.iter().enumerate().filter(|(_, r)| r.0 == team) {
            for (j, &(_, x, y)) in tracks.iter().enumerate() {
                let d = (r.2 - x).hypot(r.3 - y);
                if d <= TRACK_GATE_MM {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut named, mut used) = (vec![None; self.robots.len()], vec![false; tracks.len()]);
        for (_, i, j) in pairs {
            if named[i].is_none() && !used[j] {
                named[i] = Some(tracks[j].0);
                used[j] = true;
            }
        }
        for (r, id) in self.robots.iter_mut().zip(named) {
            if r.0 == team {
                r.1 = id;
            }
        }
    }

    /// What vision saw: our robots by id, the opponents without.
    pub fn of_snapshot(t_ns: u64, s: &Snapshot) -> Scene {
        let ball = s.ball.filter(|b| b.seen).and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm));
        let mut robots: Vec<_> =
            s.robots.iter().filter(|r| r.seen).filter_map(|r| r.pose.map(|p| (Team::Home, Some(r.robot_id), p.x_mm, p.y_mm))).collect();
        robots.extend(s.opponents.iter().filter_map(|o| o.position).map(|p| (Team::Away, None, p.x_mm, p.y_mm)));
        Scene { t_ns, ball, robots }
    }
}

/// A shot with when and where it was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedShot {
    pub t_ns: u64,
    pub team: Team,
    pub robot_id: Option<u32>,
    pub on_goal: bool,
    /// Where the ball was when it was struck.
    pub x_mm: f64,
    pub y_mm: f64,
    /// The ball's speed over the frame it was struck in.
    pub speed_mm_s: f64,
}

/// Finds shots frame by frame (see the definition in [`super`]).
#[derive(Debug)]
pub(crate) struct ShotDetector {
    field: FieldGeometry,
    th: Thresholds,
    last: Option<Scene>,
    prev_speed: f64,
}

impl ShotDetector {
    pub fn new(field: FieldGeometry, th: Thresholds) -> ShotDetector {
        ShotDetector { field, th, last: None, prev_speed: 0.0 }
    }

    /// The next frame's scene; a shot when one was struck since the last.
    pub fn push(&mut self, scene: Scene) -> Option<TimedShot> {
        let th = &self.th;
        let last = self.last.replace(scene);
        let (Some(w0), Some(w1)) = (last.as_ref(), self.last.as_ref()) else { return None };
        let (Some(a), Some(b)) = (w0.ball, w1.ball) else {
            self.prev_speed = 0.0;
            return None;
        };
        let dt = (w1.t_ns.saturating_sub(w0.t_ns)) as f64 * 1e-9;
        if dt <= 0.0 || dt > 0.1 {
            self.prev_speed = 0.0;
            return None;
        }
        let (vx, vy) = ((b.0 - a.0) / dt, (b.1 - a.1) / dt);
        let speed = vx.hypot(vy);
        if speed > th.placed_speed_mm_s {
            self.prev_speed = 0.0;
            return None;
        }
        let rising = speed >= th.shot_speed_mm_s && self.prev_speed < th.shot_speed_mm_s;
        self.prev_speed = speed;
        if !rising {
            return None;
        }
        let (team, robot_id, _, _) = w0.at_ball((a.0, a.1), (b.0, b.1), th.contact_mm)?;
        let y = crossing_y(b, (vx, vy), team.attack_sign() * self.field.half_length_mm())?;
        (y.abs() <= self.field.half_width_mm()).then_some(TimedShot {
            t_ns: w1.t_ns,
            team,
            robot_id,
            on_goal: y.abs() <= self.field.goal_width_mm / 2.0,
            x_mm: a.0,
            y_mm: a.1,
            speed_mm_s: speed,
        })
    }
}

/// A change of possession: when, the team that lost it and the team that
/// gained it ("none" before anyone had it).
pub type PossessionChange = (u64, &'static str, &'static str);

/// Who holds the ball, with hysteresis (after TIGERs Mannheim's
/// statistics): a team gains it when its nearest robot is within
/// `possession_near_mm` while the other's nearest is beyond
/// `possession_far_mm`, and keeps it until the other team gains it, until
/// no robot has been within `possession_far_mm` for `possession_lapse_s`,
/// or until a [`Possession::stoppage`].
#[derive(Debug)]
pub(crate) struct Possession {
    th: Thresholds,
    holder: Option<Team>,
    /// Since when no robot has been within `possession_far_mm`.
    unattended_since_ns: Option<u64>,
    /// Frames seen, with or without a ball.
    pub frames: u64,
    /// Frames held by home and by away.
    pub held: [u64; 2],
    pub changes: Vec<PossessionChange>,
}

impl Possession {
    pub fn new(th: Thresholds) -> Possession {
        Possession { th, holder: None, unattended_since_ns: None, frames: 0, held: [0, 0], changes: Vec::new() }
    }

    /// The game stopped (kick-off, goal, free ball, half start or end):
    /// nobody holds the ball.
    pub fn stoppage(&mut self, t_ns: u64) {
        self.change_to(t_ns, None);
        self.unattended_since_ns = None;
    }

    fn change_to(&mut self, t_ns: u64, next: Option<Team>) {
        if next != self.holder {
            self.changes.push((t_ns, self.holder.map_or("none", Team::name), next.map_or("none", Team::name)));
        }
        self.holder = next;
    }

    pub fn push(&mut self, s: &Scene) {
        self.frames += 1;
        let Some(b) = s.ball else { return };
        let nearest = |team: Team| s.robots.iter().filter(|r| r.0 == team).map(|r| (r.2 - b.0).hypot(r.3 - b.1)).fold(f64::INFINITY, f64::min);
        let (h, a) = (nearest(Team::Home), nearest(Team::Away));
        let (near, far) = (self.th.possession_near_mm, self.th.possession_far_mm);
        let unattended_since = if h.min(a) > far { *self.unattended_since_ns.get_or_insert(s.t_ns) } else {
            self.unattended_since_ns = None;
            s.t_ns
        };
        let lapsed = s.t_ns.saturating_sub(unattended_since) as f64 * 1e-9 >= self.th.possession_lapse_s;
        let next = if h < near && a > far {
            Some(Team::Home)
        } else if a < near && h > far {
            Some(Team::Away)
        } else if lapsed {
            None
        } else {
            self.holder
        };
        self.change_to(s.t_ns, next);
        match next {
            Some(Team::Away) => self.held[1] += 1,
            Some(_) => self.held[0] += 1,
            None => {}
        }
    }

    /// The team holding the ball now.
    pub fn holder(&self) -> Option<Team> {
        self.holder
    }

    /// The share of frames `team` held the ball.
    pub fn share(&self, team: Team) -> f64 {
        let held = if team == Team::Away { self.held[1] } else { self.held[0] };
        held as f64 / self.frames.max(1) as f64
    }
}

/// Goals by [`goal_scored`] between two consecutive frames that both saw
/// the ball: for logs with no referee.
#[derive(Debug)]
pub(crate) struct GoalLineCrossings {
    field: FieldGeometry,
    last_ball: Option<(f64, f64)>,
    /// Goals scored by home and by away.
    pub goals: [u32; 2],
}

impl GoalLineCrossings {
    pub fn new(field: FieldGeometry) -> GoalLineCrossings {
        GoalLineCrossings { field, last_ball: None, goals: [0, 0] }
    }

    pub fn push(&mut self, s: &Scene) {
        if let (Some(a), Some(b)) = (self.last_ball, s.ball)
            && goal_scored(&self.field, a).is_none()
        {
            match goal_scored(&self.field, b) {
                Some(Team::Home) => self.goals[0] += 1,
                Some(Team::Away) => self.goals[1] += 1,
                _ => {}
            }
        }
        self.last_ball = s.ball;
    }
}

/// A robot at the ball in one frame: the nearest robot of a known team
/// within `contact_mm` of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    pub t_ns: u64,
    pub team: Team,
    pub robot_id: Option<u32>,
    /// Whether the ball was on its way into home's and away's goal when
    /// this team's spell at the ball began (its course over the two frames
    /// before), `None` when those frames did not see it.
    pub on_target_before: Option<[bool; 2]>,
}

/// The last touch of the ball, for own goals (see the definition in
/// [`super`]). A referee's goal arrives after the frame in which it put the
/// ball back on the centre spot, where a kick-off robot may stand at it, so
/// a goal at time t takes the last touch of a frame before t. A stoppage
/// forgets every touch.
#[derive(Debug)]
pub(crate) struct LastTouch {
    field: FieldGeometry,
    contact_mm: f64,
    last: Option<Touch>,
    before_last: Option<Touch>,
    /// The ball in the two scenes before this one, oldest first.
    balls: [Option<(u64, f64, f64)>; 2],
    /// Touches by (team, robot id): spells at the ball, each counted once
    /// however many frames it lasts.
    pub touches: BTreeMap<(Team, Option<u32>), u32>,
}

impl LastTouch {
    pub fn new(field: FieldGeometry, th: Thresholds) -> LastTouch {
        LastTouch { field, contact_mm: th.contact_mm, last: None, before_last: None, balls: [None, None], touches: BTreeMap::new() }
    }

    /// Whether the ball's course from `a` to `b` runs into home's goal
    /// (at -x) and away's goal (at +x), inside the mouth.
    fn on_target(&self, a: (u64, f64, f64), b: (u64, f64, f64)) -> Option<[bool; 2]> {
        let dt = b.0.checked_sub(a.0).filter(|&d| d > 0)? as f64 * 1e-9;
        let (vx, vy) = ((b.1 - a.1) / dt, (b.2 - a.2) / dt);
        let l = self.field.half_length_mm();
        let into = |goal_x: f64| crossing_y((b.1, b.2), (vx, vy), goal_x).is_some_and(|y| y.abs() <= self.field.goal_width_mm / 2.0);
        Some([into(-l), into(l)])
    }

    pub fn push(&mut self, s: &Scene) {
        let seen = self.balls;
        self.balls = [seen[1], s.ball.map(|(x, y)| (s.t_ns, x, y))];
        let Some((bx, by)) = s.ball else { return };
        let Some((team, robot_id, _, _)) = s.at_ball((bx, by), (bx, by), self.contact_mm) else { return };
        // A team's spell at the ball goes on while it touches it frame
        // after frame; its course into a goal is the one it came in on.
        let previous = seen[1].map(|b| b.0);
        let on_target_before = match self.last {
            Some(l) if l.team == team && Some(l.t_ns) == previous => l.on_target_before,
            _ => seen[0].zip(seen[1]).and_then(|(a, b)| self.on_target(a, b)),
        };
        let touch = Touch { t_ns: s.t_ns, team, robot_id, on_target_before };
        let same_spell = self.last.is_some_and(|l| l.team == team && l.robot_id == robot_id && Some(l.t_ns) == previous);
        if !same_spell && self.last.is_none_or(|l| l.t_ns != s.t_ns) {
            *self.touches.entry((team, robot_id)).or_default() += 1;
        }
        if self.last.is_some_and(|l| l.t_ns == s.t_ns) {
            self.last = Some(touch);
        } else {
            self.before_last = self.last.replace(touch);
        }
    }

    /// The last touch in a frame before `t_ns`.
    pub fn before(&self, t_ns: u64) -> Option<Touch> {
        [self.last, self.before_last].into_iter().flatten().find(|t| t.t_ns < t_ns)
    }

    pub fn stoppage(&mut self) {
        self.last = None;
        self.before_last = None;
        self.balls = [None, None];
    }
}

/// Whether a goal for `scoring`, with `touch` the last before it, is an own
/// goal (see the definition in [`super`]): the conceding team touched the
/// ball last, and the ball was not on its way into that team's goal when
/// the touch began.
pub fn is_own_goal(scoring: Team, touch: Option<Touch>) -> bool {
    let conceding = scoring.other();
    if conceding == Team::Unspecified {
        return false;
    }
    // Home's goal is at -x (index 0), away's at +x.
    touch.is_some_and(|t| t.team == conceding && t.on_target_before.is_some_and(|into| !into[usize::from(conceding == Team::Away)]))
}

/// The last touch for a viewer that draws a log as it streams (`mi20
/// view`): a [`LastTouch`] per source, and a goal takes the touches of the
/// first source the log has shown so far, in the order `mi20 stats` prefers
/// them: the truth, vision, the estimator's tracks ([`Self::first_seen`],
/// which also says whose shots the viewer marks).
#[derive(Debug)]
pub(crate) struct StreamTouches {
    touches: [LastTouch; 3],
    seen: [bool; 3],
}

/// Where a [`StreamTouches`] scene comes from, in the order the statistics
/// prefer them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Seen {
    Truth = 0,
    Vision = 1,
    Estimator = 2,
}

impl StreamTouches {
    pub fn new(field: FieldGeometry, th: Thresholds) -> StreamTouches {
        StreamTouches { touches: [LastTouch::new(field, th), LastTouch::new(field, th), LastTouch::new(field, th)], seen: [false; 3] }
    }

    pub fn push(&mut self, source: Seen, scene: &Scene) {
        self.seen[source as usize] = true;
        self.touches[source as usize].push(scene);
    }

    /// The first source, in the statistics' order, that the log has shown
    /// a scene of so far.
    pub fn first_seen(&self) -> Option<Seen> {
        [Seen::Truth, Seen::Vision, Seen::Estimator].into_iter().find(|&s| self.seen[s as usize])
    }

    /// What a goal for `scoring` at `t_ns` adds to its line: the last touch
    /// before it, and whether that made it an own goal.
    pub fn goal_text(&self, scoring: Team, t_ns: u64) -> String {
        let Some(source) = self.first_seen() else { return String::new() };
        let touch = self.touches[source as usize].before(t_ns);
        let Some(t) = touch else { return String::new() };
        let robot = t.robot_id.map_or(String::new(), |id| format!(" robot {id}"));
        let own = if is_own_goal(scoring, touch) { ", OWN GOAL" } else { "" };
        format!("; last touch {}{robot}{own}", t.team.name())
    }

    pub fn stoppage(&mut self) {
        self.touches.iter_mut().for_each(LastTouch::stoppage);
    }
}

/// Whether play stops at this event: nobody holds the ball, and touches
/// before it no longer count.
pub fn is_stoppage(kind: GameEventKind) -> bool {
    matches!(
        kind,
        GameEventKind::KickOff | GameEventKind::Goal | GameEventKind::FreeBall | GameEventKind::HalfStart | GameEventKind::HalfEnd | GameEventKind::MatchEnd
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(t: u64, ball: (f64, f64), robots: Vec<(Team, Option<u32>, f64, f64)>) -> Scene {
        Scene { t_ns: t * 30_000_000, ball: Some(ball), robots }
    }

    fn shots(scenes: &[Scene], th: &Thresholds) -> Vec<(Team, Option<u32>, bool)> {
        let mut detector = ShotDetector::new(FieldGeometry::MIROSOT, *th);
        scenes.iter().filter_map(|s| detector.push(s.clone())).map(|s| (s.team, s.robot_id, s.on_goal)).collect()
    }

    #[test]
    fn a_kick_towards_the_goal_is_a_shot_on_goal_and_a_pass_backwards_is_none() {
        let th = Thresholds::default();
        let kicker = vec![(Team::Home, Some(3), 480.0, 0.0)];
        // Still, then 1500 mm/s towards +x after contact.
        let s = vec![scene(0, (520.0, 0.0), kicker.clone()), scene(1, (520.0, 0.0), kicker.clone()), scene(2, (565.0, 2.0), kicker.clone())];
        assert_eq!(shots(&s, &th), vec![(Team::Home, Some(3), true)]);
        // The same kick by an away robot attacks -x: the ray misses its goal line.
        let away = vec![(Team::Away, None, 480.0, 0.0)];
        let s = vec![scene(0, (520.0, 0.0), away.clone()), scene(1, (520.0, 0.0), away.clone()), scene(2, (565.0, 2.0), away)];
        assert!(shots(&s, &th).is_empty());
        // Fast but nobody near: no shot.
        let s = vec![scene(0, (0.0, 0.0), vec![]), scene(1, (0.0, 0.0), vec![]), scene(2, (45.0, 0.0), vec![])];
        assert!(shots(&s, &th).is_empty());
        // Wide of the posts: a shot, not on goal.
        let s = vec![scene(0, (520.0, 0.0), kicker.clone()), scene(1, (520.0, 0.0), kicker.clone()), scene(2, (560.0, 25.0), kicker.clone())];
        assert_eq!(shots(&s, &th), vec![(Team::Home, Some(3), false)]);
        // The referee puts the ball on the centre spot after a goal, past
        // robots on the way: a placement, not a shot. A real kick in the
        // next frame still counts.
        let near_path = vec![(Team::Home, Some(2), 500.0, 40.0)];
        let s = vec![
            scene(0, (1120.0, 0.0), near_path.clone()),
            scene(1, (0.0, 0.0), near_path.clone()),
            scene(2, (0.0, 0.0), kicker.clone()),
            scene(3, (520.0, 0.0), kicker.clone()),
            scene(4, (520.0, 0.0), kicker.clone()),
            scene(5, (565.0, 2.0), kicker),
        ];
        assert_eq!(shots(&s, &th), vec![(Team::Home, Some(3), true)]);
    }

    #[test]
    fn possession_needs_one_team_near_and_the_other_far_and_then_stays() {
        let mut p = Possession::new(Thresholds::default());
        let home_near = vec![(Team::Home, Some(1), 50.0, 0.0), (Team::Away, None, 500.0, 0.0)];
        let both_near = vec![(Team::Home, Some(1), 50.0, 0.0), (Team::Away, None, -60.0, 0.0)];
        p.push(&scene(0, (0.0, 0.0), both_near.clone()));
        p.push(&scene(1, (0.0, 0.0), home_near));
        p.push(&scene(2, (0.0, 0.0), both_near));
        p.push(&Scene { t_ns: 90_000_000, ball: None, robots: vec![] });
        assert_eq!(p.held, [2, 0]);
        assert_eq!(p.frames, 4);
        assert_eq!(p.changes, vec![(30_000_000, "none", "home")]);
        assert!((p.share(Team::Home) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn possession_lapses_when_nobody_is_near_for_a_while_and_at_a_stoppage() {
        let mut p = Possession::new(Thresholds::default());
        let home_near = vec![(Team::Home, Some(1), 50.0, 0.0), (Team::Away, None, 500.0, 0.0)];
        let nobody_near = vec![(Team::Home, Some(1), 400.0, 0.0), (Team::Away, None, 500.0, 0.0)];
        p.push(&scene(0, (0.0, 0.0), home_near.clone()));
        // Alone from frame 1: at frame 34 that is 0.99 s, still home's; at
        // frame 35, 1.02 s, it lapses.
        for f in 1..=34 {
            p.push(&scene(f, (0.0, 0.0), nobody_near.clone()));
        }
        assert_eq!(p.changes, vec![(0, "none", "home")]);
        p.push(&scene(35, (0.0, 0.0), nobody_near));
        assert_eq!(p.changes.last(), Some(&(35 * 30_000_000, "home", "none")));
        // Gained again, then a goal stops the game.
        p.push(&scene(36, (0.0, 0.0), home_near));
        p.stoppage(37 * 30_000_000);
        assert_eq!(p.changes[2..], [(36 * 30_000_000, "none", "home"), (37 * 30_000_000, "home", "none")]);
    }

    #[test]
    fn a_goal_line_crossing_counts_inside_the_mouth_only() {
        let field = FieldGeometry::MIROSOT;
        let mut g = GoalLineCrossings::new(field);
        // The whole ball over the line (its centre 21.35 mm beyond) counts,
        // once; half over, it does not yet.
        for (t, x, y) in [(0, 1090.0, 0.0), (1, 1110.0, 0.0), (2, 1130.0, 0.0), (3, 1140.0, 0.0), (4, -1090.0, 300.0), (5, -1130.0, 300.0)] {
            g.push(&scene(t, (x, y), vec![]));
            if t == 1 {
                assert_eq!(g.goals, [0, 0], "half the ball is over the line");
            }
        }
        assert_eq!(g.goals, [1, 0], "the second crossing is beside the goal");
        // A wider field moves the goal line: the same ball is not a goal.
        let wide = FieldGeometry { length_mm: 2400.0, ..field };
        let mut g = GoalLineCrossings::new(wide);
        g.push(&scene(0, (1090.0, 0.0), vec![]));
        g.push(&scene(1, (1130.0, 0.0), vec![]));
        assert_eq!(g.goals, [0, 0]);
    }

    #[test]
    fn the_last_touch_before_a_goal_is_of_a_frame_before_it() {
        let th = Thresholds::default();
        let mut touch = LastTouch::new(FieldGeometry::MIROSOT, th);
        // Our robot 3 at the ball, then nobody, then (in the goal's frame)
        // the away kicker beside the ball the referee put back.
        touch.push(&scene(0, (-900.0, 0.0), vec![(Team::Home, Some(3), -850.0, 0.0), (Team::Away, None, -700.0, 0.0)]));
        touch.push(&scene(1, (-1000.0, 0.0), vec![(Team::Home, Some(3), -850.0, 0.0)]));
        touch.push(&scene(2, (0.0, 0.0), vec![(Team::Away, Some(0), 50.0, 0.0)]));
        let last = touch.before(2 * 30_000_000).expect("a touch");
        assert_eq!((last.team, last.robot_id, last.t_ns), (Team::Home, Some(3), 0));
        // The first frame has no course into it.
        assert_eq!(last.on_target_before, None);
        // Within contact_mm of the ball's centre only, and never a robot of
        // no known team.
        let mut far = LastTouch::new(FieldGeometry::MIROSOT, th);
        far.push(&scene(0, (0.0, 0.0), vec![(Team::Home, Some(1), th.contact_mm + 1.0, 0.0), (Team::Unspecified, None, 10.0, 0.0)]));
        assert_eq!(far.before(u64::MAX), None);
        // A stoppage forgets the touches.
        touch.stoppage();
        assert_eq!(touch.before(u64::MAX), None);
    }

    #[test]
    fn a_spell_at_the_ball_is_one_touch_however_many_frames_it_lasts() {
        let th = Thresholds::default();
        let mut touch = LastTouch::new(FieldGeometry::MIROSOT, th);
        let at = |t: u64, robots| scene(t, (0.0, 0.0), robots);
        // Home 3 for three frames, then away 1, then nobody, then home 3 again.
        for t in 0..3 {
            touch.push(&at(t, vec![(Team::Home, Some(3), 30.0, 0.0)]));
        }
        touch.push(&at(3, vec![(Team::Away, Some(1), -30.0, 0.0)]));
        touch.push(&at(4, vec![(Team::Away, Some(1), -300.0, 0.0)]));
        touch.push(&at(5, vec![(Team::Home, Some(3), 30.0, 0.0)]));
        assert_eq!(touch.touches.get(&(Team::Home, Some(3))), Some(&2), "{:?}", touch.touches);
        assert_eq!(touch.touches.get(&(Team::Away, Some(1))), Some(&1));
    }
}
