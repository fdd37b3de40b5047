//! The statistics of one log, counted one message at a time: `mi20 stats`
//! streams a log of any length through a [`MatchTally`] in the memory of a
//! few chunks. No file I/O.

use std::collections::BTreeMap;

use super::events::{is_own_goal, is_stoppage, GoalLineCrossings, LastTouch, Possession, PossessionChange, Scene, ShotDetector, TimedShot, Touch};
use super::stalls::StallTally;
use super::thesis::ThesisTally;
use super::vision::VisionTally;
use super::{MatchStats, StuckStats, TeamStats, Thresholds};
use crate::field::{FieldGeometry, ROBOT_SIZE_MM};
use crate::log::LoggedMsg;
use crate::msg::v1::{GameEventKind, MotionEventKind, PlanType, RecoveryOutcome, Team};
use crate::msg::Msg;

/// The events behind the numbers, for the tables: every shot by source
/// ("truth", "vision" or "estimator"), and the goals and possession changes
/// of the source the numbers come from.
#[derive(Clone, Debug, Default)]
pub struct MatchEvents {
    pub shots: Vec<(&'static str, TimedShot)>,
    pub goals: Vec<Goal>,
    pub possession_changes: Vec<PossessionChange>,
}

/// A goal, with the touch before it (see own goals in [`super`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    pub t_ns: u64,
    /// The team the goal counts for.
    pub team: Team,
    pub last_touch: Option<Touch>,
    pub own_goal: bool,
}

/// Shots, possession, goal-line crossings and the goals with their last
/// touches, seen by one source.
struct Source {
    field: FieldGeometry,
    scenes: u64,
    /// Robot and ball positions seen, and how many lay off the field.
    positions: u64,
    off_field: u64,
    shot_detector: ShotDetector,
    shots: Vec<TimedShot>,
    possession: Possession,
    crossings: GoalLineCrossings,
    thesis: ThesisTally,
    touch: LastTouch,
    /// The referee's goals, and the goal-line crossings (which count only
    /// in a log without a referee).
    goals: Vec<Goal>,
    crossed: Vec<Goal>,
}

impl Source {
    fn new(field: FieldGeometry, th: Thresholds) -> Source {
        Source {
            field,
            scenes: 0,
            positions: 0,
            off_field: 0,
            shot_detector: ShotDetector::new(field, th),
            shots: Vec::new(),
            possession: Possession::new(th),
            crossings: GoalLineCrossings::new(field),
            thesis: ThesisTally::new(field, th),
            touch: LastTouch::new(field, th),
            goals: Vec::new(),
            crossed: Vec::new(),
        }
    }

    /// A goal for `team` at `t_ns`, from the referee or a crossing: an own
    /// goal when the conceding team touched the ball last, and the ball was
    /// not on its way into that team's goal when the touch began.
    fn goal(&mut self, team: Team, t_ns: u64, crossed: bool) {
        self.thesis.goal(team, t_ns);
        let last_touch = self.touch.before(t_ns);
        let goal = Goal { t_ns, team, last_touch, own_goal: is_own_goal(team, last_touch) };
        if crossed { self.crossed.push(goal) } else { self.goals.push(goal) }
    }

    /// The goals the numbers count: the referee's when the log has one.
    fn counted_goals(&self, refereed: bool) -> &[Goal] {
        if refereed { &self.goals } else { &self.crossed }
    }

    fn stoppage(&mut self, t_ns: u64) {
        self.possession.stoppage(t_ns);
        self.thesis.stoppage(t_ns);
        self.touch.stoppage();
    }

    fn push(&mut self, scene: Scene) {
        self.scenes += 1;
        // Off the field: beyond a wall, or behind a goal line deeper than
        // the goal, by more than a robot's size (what no tracker of this
        // field reports, and what a log of another field does).
        let (l, w, margin) = (self.field.half_length_mm() + self.field.goal_depth_mm, self.field.half_width_mm(), ROBOT_SIZE_MM);
        for (x, y) in scene.ball.into_iter().chain(scene.robots.iter().map(|r| (r.2, r.3))) {
            self.positions += 1;
            self.off_field += u64::from(x.abs() > l + margin || y.abs() > w + margin);
        }
        self.possession.push(&scene);
        let before = self.crossings.goals;
        self.crossings.push(&scene);
        self.thesis.push(&scene, self.possession.holder());
        // Without a referee, a crossing is the goal a pending shot scored.
        for (i, team) in [Team::Home, Team::Away].into_iter().enumerate() {
            if self.crossings.goals[i] > before[i] {
                self.goal(team, scene.t_ns, true);
            }
        }
        self.touch.push(&scene);
        if let Some(shot) = self.shot_detector.push(scene) {
            self.thesis.shot(&shot);
            self.shots.push(shot);
        }
    }
}

/// Plans, states and transitions per robot.
#[derive(Default)]
struct Decisions {
    plans: BTreeMap<u32, BTreeMap<String, u64>>,
    states: BTreeMap<u32, BTreeMap<String, u64>>,
    last_plan: BTreeMap<u32, i32>,
    transitions: u64,
}

/// Stuck events and how their recoveries ended.
#[derive(Default)]
struct Stuck {
    count: u32,
    started: BTreeMap<u32, u64>,
    durations_s: Vec<f64>,
    ended: u32,
    progress: u32,
}

/// Every figure of [`MatchStats`], fed message by message in log-time
/// order. Channels under `/replay` are left out: they are a replay's
/// recomputation, not the match.
pub struct MatchTally {
    field: FieldGeometry,
    th: Thresholds,
    span_ns: Option<(u64, u64)>,
    truth: Source,
    vision_scenes: Source,
    world_scenes: Source,
    goal_events: Option<BTreeMap<&'static str, u32>>,
    stuck: Stuck,
    stalls: StallTally,
    decisions: Decisions,
    vision: VisionTally,
    /// A replay's vision (`/replay/vision/...`) against the recorded camera
    /// frames and truth.
    replayed_vision: VisionTally,
    /// The estimator's latest opponent tracks (team, then id, x, y), which
    /// name the truth's opponents (see [`Scene::name_as_tracked`]).
    opponent_tracks: Option<(Team, Vec<(u32, f64, f64)>)>,
}

/// The opponents' tracks of one estimate, where it has any.
fn opponent_tracks(w: &crate::msg::v1::WorldData) -> Option<(Team, Vec<(u32, f64, f64)>)> {
    let team = Team::try_from(w.opponents.first()?.team).unwrap_or(Team::Unspecified);
    Some((team, w.opponents.iter().filter_map(|r| r.observed.map(|p| (r.robot_id, p.x_mm, p.y_mm))).collect()))
}

impl MatchTally {
    pub fn new(field: FieldGeometry, th: Thresholds) -> MatchTally {
        MatchTally {
            field,
            th,
            span_ns: None,
            truth: Source::new(field, th),
            vision_scenes: Source::new(field, th),
            world_scenes: Source::new(field, th),
            goal_events: None,
            stuck: Stuck::default(),
            stalls: StallTally::default(),
            decisions: Decisions::default(),
            vision: VisionTally::on(&field),
            replayed_vision: VisionTally::on(&field),
            opponent_tracks: None,
        }
    }

    pub fn push(&mut self, m: &LoggedMsg) {
        let t = m.log_time_ns;
        self.replayed_vision.advance(t);
        if m.channel.starts_with("/replay") {
            match &m.msg {
                Msg::Snapshot(s) if m.channel == "/replay/vision/snapshot" => self.replayed_vision.snapshot(t, s),
                Msg::Blobs(b) if m.channel == "/replay/vision/blobs" => self.replayed_vision.blobs(t, b),
                _ => {}
            }
            return;
        }
        self.span_ns = Some(self.span_ns.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        self.vision.advance(t);
        if let Msg::WorldData(w) = &m.msg {
            self.opponent_tracks = opponent_tracks(w).or(self.opponent_tracks.take());
        }
        match &m.msg {
            Msg::SimTruth(truth) => {
                let mut scene = Scene::of_truth(t, truth);
                if let Some((team, tracks)) = &self.opponent_tracks {
                    scene.name_as_tracked(*team, tracks);
                }
                self.truth.push(scene);
                self.vision.truth(t, truth);
                self.replayed_vision.truth(t, truth);
                self.stalls.truth(truth);
            }
            Msg::Snapshot(s) => {
                let mut scene = Scene::of_snapshot(t, s);
                if let Some((team, tracks)) = &self.opponent_tracks {
                    scene.name_as_tracked(*team, tracks);
                }
                self.vision_scenes.push(scene);
                self.vision.snapshot(t, s);
            }
            // The estimator's tracks count only in a log with neither truth
            // nor snapshots (a tournament's in-memory matches have all three).
            Msg::WorldData(w) if self.truth.scenes == 0 && self.vision_scenes.scenes == 0 => self.world_scenes.push(Scene::of_world(t, w)),
            Msg::CameraFrame(f) => {
                self.vision.camera(t, f);
                self.replayed_vision.camera(t, f);
            }
            Msg::Blobs(b) => self.vision.blobs(t, b),
            Msg::GameEvent(e) => {
                // A referee's channel, once it exists, is the only source of
                // goals, even when it has none.
                let goals = self.goal_events.get_or_insert_default();
                let kind = GameEventKind::try_from(e.kind).unwrap_or(GameEventKind::Unspecified);
                let team = Team::try_from(e.team).unwrap_or(Team::Unspecified);
                if kind == GameEventKind::Goal {
                    *goals.entry(team.name()).or_default() += 1;
                }
                for source in [&mut self.truth, &mut self.vision_scenes, &mut self.world_scenes] {
                    if kind == GameEventKind::Goal {
                        source.goal(team, t, false);
                    }
                    if is_stoppage(kind) {
                        source.stoppage(t);
                    }
                }
            }
            Msg::MotionEvent(e) => match MotionEventKind::try_from(e.kind) {
                Ok(MotionEventKind::StuckDetected) => {
                    self.stuck.count += 1;
                    self.stuck.started.insert(e.robot_id, t);
                    self.stalls.detected(e.robot_id);
                }
                Ok(MotionEventKind::RecoveryEnded) => {
                    self.stuck.ended += 1;
                    self.stalls.recovery_ended(e.robot_id);
                    self.stuck.progress += u32::from(e.outcome == RecoveryOutcome::Progress as i32);
                    if let Some(s) = self.stuck.started.remove(&e.robot_id) {
                        self.stuck.durations_s.push(t.saturating_sub(s) as f64 * 1e-9);
                    }
                }
                _ => {}
            },
            Msg::StrategyDecisions(d) => {
                let ds = &mut self.decisions;
                for p in &d.players {
                    let (plan, kind) = p
                        .plan
                        .as_ref()
                        .map_or(("?", 0), |pl| (PlanType::try_from(pl.r#type).map_or("?", crate::msg::plan_name), pl.r#type));
                    *ds.plans.entry(p.robot_id).or_default().entry(plan.to_owned()).or_default() += 1;
                    *ds.states.entry(p.robot_id).or_default().entry(p.next_state.clone()).or_default() += 1;
                    let changed_state = !p.transition_fired.is_empty() && p.next_state != p.state;
                    let changed_plan = ds.last_plan.get(&p.robot_id).is_some_and(|&l| l != kind && !p.transition_fired.is_empty());
                    ds.transitions += u64::from(changed_state || changed_plan);
                    ds.last_plan.insert(p.robot_id, kind);
                }
            }
            _ => {}
        }
    }

    /// The numbers, and the events behind them.
    pub fn finish(self) -> (MatchStats, MatchEvents) {
        let (first, last) = self.span_ns.unwrap_or((0, 0));
        let duration_s = last.saturating_sub(first) as f64 * 1e-9;
        let minutes = duration_s / 60.0;
        let per = |n: f64, over: f64| if over > 0.0 { n / over } else { 0.0 };
        let has_vision = self.vision_scenes.scenes > 0;
        // Ground truth, else what vision saw, else what the estimator tracked.
        let (main, source) = if self.truth.scenes > 0 {
            (&self.truth, "truth")
        } else if self.vision_scenes.scenes > 0 {
            (&self.vision_scenes, "vision")
        } else if self.world_scenes.scenes > 0 {
            (&self.world_scenes, "estimator")
        } else {
            (&self.vision_scenes, "none")
        };
        let mut thesis = main.thesis.measures(duration_s).into_iter();
        let goals_from = if self.goal_events.is_some() { "referee".to_owned() } else { format!("{source} crossings") };
        let counted = main.counted_goals(self.goal_events.is_some());
        let mut teams = BTreeMap::new();
        for team in [Team::Home, Team::Away] {
            let name = team.name();
            let goals = match &self.goal_events {
                Some(events) => events.get(name).copied().unwrap_or(0),
                None => main.crossings.goals[usize::from(team == Team::Away)],
            };
            let mut t = TeamStats {
                goals,
                own_goals: counted.iter().filter(|g| g.own_goal && g.last_touch.is_some_and(|t| t.team == team)).count() as u32,
                possession: main.possession.share(team),
                thesis: thesis.next().unwrap_or_default(),
                ..TeamStats::default()
            };
            for shot in main.shots.iter().filter(|s| s.team == team) {
                t.shots += 1;
                t.shots_on_goal += u32::from(shot.on_goal);
                if let Some(id) = shot.robot_id {
                    *t.shots_by_robot.entry(id).or_default() += 1;
                }
            }
            t.shots_per_second = per(f64::from(t.shots), duration_s);
            for ((_, id), n) in main.touch.touches.iter().filter(|((t, _), _)| *t == team) {
                if let Some(id) = id {
                    *t.touches_by_robot.entry(*id).or_default() += n;
                }
            }
            teams.insert(name.to_owned(), t);
        }
        // Goals the referee gave a team it did not name.
        if let Some(unknown) = self.goal_events.as_ref().and_then(|g| g.get(Team::Unspecified.name())) {
            teams.insert(Team::Unspecified.name().to_owned(), TeamStats { goals: *unknown, ..TeamStats::default() });
        }
        let vision_shots = if has_vision {
            [Team::Home, Team::Away]
                .into_iter()
                .map(|team| (team.name().to_owned(), self.vision_scenes.shots.iter().filter(|s| s.team == team).count() as u32))
                .collect()
        } else {
            BTreeMap::new()
        };
        let s = &self.stuck;
        let stuck_events = StuckStats {
            count: s.count,
            per_minute: per(f64::from(s.count), minutes),
            mean_duration_s: per(s.durations_s.iter().sum::<f64>(), s.durations_s.len() as f64),
            recovered_share: per(f64::from(s.progress), f64::from(s.ended)),
            against_truth: self.stalls.finish(),
        };
        let shares = |counts: BTreeMap<u32, BTreeMap<String, u64>>| -> BTreeMap<u32, BTreeMap<String, f64>> {
            counts
                .into_iter()
                .map(|(id, c)| {
                    let total = c.values().sum::<u64>().max(1) as f64;
                    (id, c.into_iter().map(|(k, v)| (k, v as f64 / total)).collect())
                })
                .collect()
        };
        let events = MatchEvents {
            shots: [("truth", &self.truth), ("vision", &self.vision_scenes), ("estimator", &self.world_scenes)]
                .into_iter()
                .flat_map(|(name, source)| source.shots.iter().map(move |s| (name, *s)))
                .collect(),
            goals: counted.to_vec(),
            possession_changes: main.possession.changes.clone(),
        };
        let stats = MatchStats {
            duration_s,
            teams,
            positions: main.positions,
            positions_off_field: main.off_field,
            source: source.to_owned(),
            goals_from,
            vision_shots,
            stuck_events,
            plan_shares: shares(self.decisions.plans),
            state_shares: shares(self.decisions.states),
            transitions_per_minute: per(self.decisions.transitions as f64, minutes),
            vision: self.vision.finish(),
            replayed_vision: self.replayed_vision.finish(),
            thresholds: self.th,
            field: self.field,
        };
        (stats, events)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{GameEvent, Point2, Pose2, SimTruth, TruthBall, TruthRobot};

    const FRAME_NS: u64 = 30_000_000;

    fn truth(frame: u64, ball: (f64, f64), robots: &[(Team, u32, f64, f64)]) -> LoggedMsg {
        let robots = robots
            .iter()
            .map(|&(team, id, x, y)| TruthRobot { team: team as i32, robot_id: id, pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: 0.0 }), ..Default::default() })
            .collect();
        let ball = Some(TruthBall { position: Some(Point2 { x_mm: ball.0, y_mm: ball.1 }), velocity: None });
        LoggedMsg { channel: "/sim/truth".to_owned(), log_time_ns: frame * FRAME_NS, msg: Msg::SimTruth(SimTruth { robots, ball, ..Default::default() }) }
    }

    fn event(frame: u64, kind: GameEventKind, team: Team) -> LoggedMsg {
        let e = GameEvent { kind: kind as i32, team: team as i32, ..Default::default() };
        LoggedMsg { channel: "/game/events".to_owned(), log_time_ns: frame * FRAME_NS, msg: Msg::GameEvent(e) }
    }

    fn own_goals(msgs: &[LoggedMsg]) -> (u32, u32, String) {
        let mut tally = MatchTally::new(FieldGeometry::MIROSOT, Thresholds::default());
        for m in msgs {
            tally.push(m);
        }
        let stats = tally.finish().0;
        (stats.teams["home"].own_goals, stats.teams["away"].own_goals, stats.goals_from)
    }

    /// Our robot 2 steers a ball that was rolling across the field into our
    /// own goal; the referee gives the goal to away after the frame in which
    /// it put the ball back on the centre spot, beside our kicker.
    #[test]
    fn a_goal_off_the_conceding_team_s_touch_of_a_ball_not_going_in_is_its_own_goal() {
        let away = (Team::Away, 0, 300.0, 600.0);
        let steered: Vec<LoggedMsg> = [(-900.0, -150.0, None), (-900.0, -140.0, None), (-950.0, -100.0, Some(-895.0)), (-1040.0, -50.0, Some(-985.0)), (-1130.0, 0.0, Some(-1075.0))]
            .into_iter()
            .enumerate()
            .map(|(f, (x, y, robot))| truth(f as u64, (x, y), &[robot.map_or(away, |rx| (Team::Home, 2, rx, y)), away]))
            .collect();
        let mut refereed = steered.clone();
        refereed.push(truth(5, (0.0, 0.0), &[(Team::Home, 2, -50.0, 0.0), away]));
        refereed.push(event(5, GameEventKind::Goal, Team::Away));
        refereed.push(event(5, GameEventKind::KickOff, Team::Home));
        assert_eq!(own_goals(&refereed), (1, 0, "referee".to_owned()));
        // The goal, for the `goals` table: away's, off our robot 2's touch
        // in the frame before the referee's reset.
        let mut tally = MatchTally::new(FieldGeometry::MIROSOT, Thresholds::default());
        refereed.iter().for_each(|m| tally.push(m));
        let goals = tally.finish().1.goals;
        assert_eq!(goals.len(), 1, "{goals:?}");
        let (g, touch) = (goals[0], goals[0].last_touch.expect("a touch"));
        assert_eq!((g.team, g.own_goal, g.t_ns), (Team::Away, true, 5 * FRAME_NS));
        assert_eq!((touch.team, touch.robot_id, touch.t_ns), (Team::Home, Some(2), 4 * FRAME_NS));
        // Without a referee the crossing is the goal, counted once.
        assert_eq!(own_goals(&steered), (1, 0, "truth crossings".to_owned()));
        // A shot that was going in, deflected by our robot on the way, is
        // away's goal, not ours.
        let deflected: Vec<LoggedMsg> = [(-700.0, None), (-800.0, None), (-900.0, Some((-955.0, 30.0))), (-1000.0, None), (-1130.0, None)]
            .into_iter()
            .enumerate()
            .map(|(f, (x, robot))| truth(f as u64, (x, 0.0), &[robot.map_or(away, |(rx, ry)| (Team::Home, 2, rx, ry)), away]))
            .collect();
        assert_eq!(own_goals(&deflected), (0, 0, "truth crossings".to_owned()));
        let mut tally = MatchTally::new(FieldGeometry::MIROSOT, Thresholds::default());
        deflected.iter().for_each(|m| tally.push(m));
        assert_eq!(tally.finish().1.goals.len(), 1, "the deflected ball is a goal, away's");
    }
}
