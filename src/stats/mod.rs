//! Match statistics: functions from a decoded log to numbers and tables.
//! No file I/O; the CLI edge prints and writes them.
//!
//! Definitions (the thresholds are written into every output):
//! * **Shot**: the ball's speed rises above `shot_speed_mm_s` from below
//!   within one frame, a robot is within `contact_mm` (half a robot + the
//!   ball's radius + 10 mm) of the ball's path over that frame, and the
//!   ball's velocity ray meets the goal line that robot's team attacks
//!   inside the field. **On goal** when it meets it inside the goal mouth.
//!   A ball faster than `placed_speed_mm_s` over a frame was put down by
//!   the referee (a kick-off or a free ball), not shot.
//!   Counted from `/sim/truth` and, separately, from `/vision/snapshot`.
//! * **Goals**: GOAL events on `/game/events`, else the ball crossing a
//!   goal line inside the mouth.
//! * **Possession**: a team gains the ball when its nearest robot is within
//!   `possession_near_mm` of it while the other team's nearest is beyond
//!   `possession_far_mm`, and keeps it until the other team gains it
//!   (hysteresis, after TIGERs Mannheim's statistics). Shares of time.
//! * **Stuck events**: STUCK_DETECTED on `/motion/events`; duration until
//!   the matching RECOVERY_ENDED; recovered share: recoveries ending with
//!   progress.

pub mod diff;
pub mod events;
pub mod files;
pub mod tables;
pub mod tournament;

use std::collections::BTreeMap;

use polars::prelude::*;
use serde::Serialize;

pub(crate) use events::{shots_at, Scene};
use crate::field::{BALL_RADIUS_MM, GOAL_WIDTH_MM, HALF_LENGTH_MM, ROBOT_SIZE_MM};
use crate::log::LoggedMsg;
use crate::msg::v1::{GameEventKind, MotionEventKind, PlanType, RecoveryOutcome, Team};
use crate::msg::Msg;

/// The thresholds of the definitions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Thresholds {
    pub shot_speed_mm_s: f64,
    pub placed_speed_mm_s: f64,
    pub contact_mm: f64,
    pub possession_near_mm: f64,
    pub possession_far_mm: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            shot_speed_mm_s: 1000.0,
            placed_speed_mm_s: 6000.0,
            contact_mm: ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM + 10.0,
            possession_near_mm: 100.0,
            possession_far_mm: 200.0,
        }
    }
}

/// One team's numbers.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TeamStats {
    pub goals: u32,
    pub shots: u32,
    pub shots_on_goal: u32,
    pub shots_per_second: f64,
    pub possession: f64,
    /// Shots by robot id (our robots only have ids from vision).
    pub shots_by_robot: BTreeMap<u32, u32>,
}

/// Stuck events.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StuckStats {
    pub count: u32,
    pub per_minute: f64,
    pub mean_duration_s: f64,
    pub recovered_share: f64,
}

/// How well vision saw.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VisionHealth {
    pub frames: u64,
    pub detection_rate_by_robot: BTreeMap<u32, f64>,
    pub ball_detection_rate: f64,
    pub frames_dropped: u64,
    pub mean_latency_ms: f64,
    /// Against `/sim/truth`, when the log has it.
    pub against_truth: Option<VisionAccuracy>,
}

/// Vision measured against ground truth, frame by frame: the truth of the
/// moment the image was exposed (log time minus the camera latency).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VisionAccuracy {
    /// Our robots' truth poses compared.
    pub robot_frames: u64,
    /// Share of them that vision reported with the right id within
    /// `TRUTH_MATCH_MM` of the truth.
    pub identified_share: f64,
    /// Reports of an id more than `TRUTH_MATCH_MM` away from that robot's
    /// truth (a wrong identity or a bad fit).
    pub misplaced: u64,
    pub ball_frames: u64,
    /// Share of frames in which vision found the ball within `TRUTH_MATCH_MM`.
    pub ball_found_share: f64,
}

/// How close a detection must be to the truth to count as right, mm.
pub const TRUTH_MATCH_MM: f64 = 40.0;

fn accuracy(msgs: &[&LoggedMsg]) -> Option<VisionAccuracy> {
    let mut truth_at: BTreeMap<u64, &crate::msg::v1::SimTruth> = BTreeMap::new();
    let mut latency_at: BTreeMap<u64, u64> = BTreeMap::new();
    for m in msgs {
        match &m.msg {
            Msg::SimTruth(t) => {
                truth_at.insert(m.log_time_ns, t);
            }
            Msg::CameraFrame(f) => {
                latency_at.insert(m.log_time_ns, f.capture_latency_ns);
            }
            _ => {}
        }
    }
    if truth_at.is_empty() {
        return None;
    }
    let mut a = VisionAccuracy::default();
    let (mut identified, mut ball_found) = (0u64, 0u64);
    for m in msgs {
        let Msg::Snapshot(s) = &m.msg else { continue };
        let exposed = m.log_time_ns.saturating_sub(latency_at.get(&m.log_time_ns).copied().unwrap_or(0));
        let Some(truth) = truth_at.get(&exposed) else { continue };
        let near = |x: f64, y: f64, p: Option<crate::msg::v1::Point2>| p.is_some_and(|p| (p.x_mm - x).hypot(p.y_mm - y) <= TRUTH_MATCH_MM);
        for r in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            let Some(p) = r.pose else { continue };
            a.robot_frames += 1;
            let seen = s.robots.iter().find(|d| d.robot_id == r.robot_id && d.seen);
            let at = seen.and_then(|d| d.pose).map(|q| crate::msg::v1::Point2 { x_mm: q.x_mm, y_mm: q.y_mm });
            if near(p.x_mm, p.y_mm, at) {
                identified += 1;
            } else if at.is_some() {
                a.misplaced += 1;
            }
        }
        if let Some(b) = truth.ball.as_ref().and_then(|b| b.position) {
            a.ball_frames += 1;
            let found = s.ball.as_ref().filter(|d| d.seen).and_then(|d| d.position);
            ball_found += u64::from(near(b.x_mm, b.y_mm, found));
        }
    }
    a.identified_share = identified as f64 / a.robot_frames.max(1) as f64;
    a.ball_found_share = ball_found as f64 / a.ball_frames.max(1) as f64;
    (a.robot_frames > 0).then_some(a)
}

/// Everything `mi20 stats` reports for one log.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MatchStats {
    pub duration_s: f64,
    /// From ground truth when the log has it, else from vision.
    pub teams: BTreeMap<String, TeamStats>,
    /// Shots counted from vision alone, per team, when the log has vision.
    pub vision_shots: BTreeMap<String, u32>,
    pub stuck_events: StuckStats,
    /// Share of frames each robot spent on each plan.
    pub plan_shares: BTreeMap<u32, BTreeMap<String, f64>>,
    /// Share of frames each robot spent in each FSM state.
    pub state_shares: BTreeMap<u32, BTreeMap<String, f64>>,
    /// Transitions that changed a robot's state or plan, per minute.
    pub transitions_per_minute: f64,
    pub vision: Option<VisionHealth>,
    pub thresholds: Thresholds,
}

/// A shot: (team, robot id if known, on goal).
type Shot = (Team, Option<u32>, bool);

fn shots(scenes: &[Scene], th: &Thresholds) -> Vec<Shot> {
    shots_at(scenes, th).into_iter().map(|s| (s.team, s.robot_id, s.on_goal)).collect()
}

/// Ball and robots per frame from ground truth and from vision.
pub(crate) fn scenes(msgs: &[&LoggedMsg]) -> (Vec<Scene>, Vec<Scene>) {
    let (mut truth, mut vision) = (Vec::new(), Vec::new());
    for m in msgs {
        match &m.msg {
            Msg::SimTruth(t) => truth.push(Scene::of_truth(m.log_time_ns, t)),
            Msg::Snapshot(s) => vision.push(Scene::of_snapshot(m.log_time_ns, s)),
            _ => {}
        }
    }
    (truth, vision)
}

/// The possession holder per frame (hysteresis), and when it changed:
/// (time, lost by, gained by).
pub(crate) fn possession(scenes: &[Scene], th: &Thresholds) -> (Vec<Option<Team>>, Vec<(u64, &'static str, &'static str)>) {
    let mut holder: Option<Team> = None;
    let mut per_frame = Vec::with_capacity(scenes.len());
    let mut changes = Vec::new();
    for s in scenes {
        if let Some(b) = s.ball {
            let nearest = |team: Team| s.robots.iter().filter(|r| r.0 == team).map(|r| (r.2 - b.0).hypot(r.3 - b.1)).fold(f64::INFINITY, f64::min);
            let (h, a) = (nearest(Team::Home), nearest(Team::Away));
            let next = if h < th.possession_near_mm && a > th.possession_far_mm {
                Some(Team::Home)
            } else if a < th.possession_near_mm && h > th.possession_far_mm {
                Some(Team::Away)
            } else {
                holder
            };
            if next != holder {
                changes.push((s.t_ns, holder.map_or("none", team_name), next.map_or("none", team_name)));
            }
            holder = next;
        }
        per_frame.push(if s.ball.is_some() { holder } else { None });
    }
    (per_frame, changes)
}

pub(crate) fn possession_changes(scenes: &[Scene], th: &Thresholds) -> Vec<(u64, &'static str, &'static str)> {
    possession(scenes, th).1
}

fn team_name(t: Team) -> &'static str {
    if t == Team::Away { "away" } else { "home" }
}

/// Compute the statistics of one decoded log (unprefixed channels only).
pub fn compute(messages: &[LoggedMsg], th: &Thresholds) -> MatchStats {
    let msgs: Vec<&LoggedMsg> = messages.iter().filter(|m| !m.channel.starts_with("/replay")).collect();
    let (first, last) = (msgs.first().map_or(0, |m| m.log_time_ns), msgs.last().map_or(0, |m| m.log_time_ns));
    let duration_s = last.saturating_sub(first) as f64 * 1e-9;
    let (truth, vision) = scenes(&msgs);
    let mut goals: BTreeMap<&str, u32> = BTreeMap::new();
    let mut goal_events = false;
    let mut stuck_start: BTreeMap<u32, u64> = BTreeMap::new();
    let mut stuck = StuckStats::default();
    let (mut durations, mut ended, mut progress) = (Vec::new(), 0u32, 0u32);
    let mut plans: BTreeMap<u32, BTreeMap<String, u64>> = BTreeMap::new();
    let mut states: BTreeMap<u32, BTreeMap<String, u64>> = BTreeMap::new();
    let mut last_plan: BTreeMap<u32, (String, i32)> = BTreeMap::new();
    let mut transitions = 0u64;
    let mut health = VisionHealth::default();
    let mut seen_by_robot: BTreeMap<u32, u64> = BTreeMap::new();
    let (mut ball_seen, mut latency_sum, mut frames_with_camera) = (0u64, 0u64, 0u64);
    for m in &msgs {
        match &m.msg {
            Msg::Snapshot(s) => {
                health.frames += 1;
                for r in &s.robots {
                    if r.seen {
                        *seen_by_robot.entry(r.robot_id).or_default() += 1;
                    } else {
                        seen_by_robot.entry(r.robot_id).or_default();
                    }
                }
                ball_seen += u64::from(s.ball.is_some_and(|b| b.seen && b.position.is_some()));
            }
            Msg::CameraFrame(f) => {
                health.frames_dropped += u64::from(f.dropped_frames);
                latency_sum += f.capture_latency_ns;
                frames_with_camera += 1;
            }
            Msg::GameEvent(e) if e.kind == GameEventKind::Goal as i32 => {
                goal_events = true;
                *goals.entry(team_name(Team::try_from(e.team).unwrap_or(Team::Unspecified))).or_default() += 1;
            }
            Msg::MotionEvent(e) => match MotionEventKind::try_from(e.kind) {
                Ok(MotionEventKind::StuckDetected) => {
                    stuck.count += 1;
                    stuck_start.insert(e.robot_id, m.log_time_ns);
                }
                Ok(MotionEventKind::RecoveryEnded) => {
                    ended += 1;
                    progress += u32::from(e.outcome == RecoveryOutcome::Progress as i32);
                    if let Some(s) = stuck_start.remove(&e.robot_id) {
                        durations.push(m.log_time_ns.saturating_sub(s) as f64 * 1e-9);
                    }
                }
                _ => {}
            },
            Msg::StrategyDecisions(d) => {
                for p in &d.players {
                    let plan = p.plan.as_ref().map_or(("?".to_owned(), 0), |pl| {
                        (PlanType::try_from(pl.r#type).map_or("?", crate::msg::plan_name).to_owned(), pl.r#type)
                    });
                    *plans.entry(p.robot_id).or_default().entry(plan.0.clone()).or_default() += 1;
                    *states.entry(p.robot_id).or_default().entry(p.next_state.clone()).or_default() += 1;
                    let changed_state = !p.transition_fired.is_empty() && p.next_state != p.state;
                    let changed_plan = last_plan.get(&p.robot_id).is_some_and(|l| l.1 != plan.1 && !p.transition_fired.is_empty());
                    transitions += u64::from(changed_state || changed_plan);
                    last_plan.insert(p.robot_id, plan);
                }
            }
            _ => {}
        }
    }
    // Goals from the ball crossing a goal line when the log has no referee.
    let scenes = if truth.is_empty() { &vision } else { &truth };
    if !goal_events {
        for w in scenes.windows(2) {
            if let (Some(a), Some(b)) = (w[0].ball, w[1].ball)
                && b.1.abs() < GOAL_WIDTH_MM / 2.0
            {
                if a.0 < HALF_LENGTH_MM && b.0 >= HALF_LENGTH_MM {
                    *goals.entry("home").or_default() += 1;
                }
                if a.0 > -HALF_LENGTH_MM && b.0 <= -HALF_LENGTH_MM {
                    *goals.entry("away").or_default() += 1;
                }
            }
        }
    }
    // Possession with hysteresis.
    let mut held: BTreeMap<&str, u64> = BTreeMap::new();
    for t in possession(scenes, th).0.into_iter().flatten() {
        *held.entry(team_name(t)).or_default() += 1;
    }
    let frames = scenes.len().max(1) as f64;
    let mut teams = BTreeMap::new();
    for name in ["home", "away"] {
        teams.insert(name.to_owned(), TeamStats { goals: goals.get(name).copied().unwrap_or(0), possession: held.get(name).copied().unwrap_or(0) as f64 / frames, ..TeamStats::default() });
    }
    for (team, id, on_goal) in shots(scenes, th) {
        if let Some(t) = teams.get_mut(team_name(team)) {
            t.shots += 1;
            t.shots_on_goal += u32::from(on_goal);
            if let Some(id) = id {
                *t.shots_by_robot.entry(id).or_default() += 1;
            }
        }
    }
    for t in teams.values_mut() {
        t.shots_per_second = if duration_s > 0.0 { f64::from(t.shots) / duration_s } else { 0.0 };
    }
    let mut vision_shots = BTreeMap::new();
    if !vision.is_empty() {
        for name in ["home", "away"] {
            vision_shots.insert(name.to_owned(), 0);
        }
        for (team, _, _) in shots(&vision, th) {
            *vision_shots.entry(team_name(team).to_owned()).or_default() += 1;
        }
    }
    let minutes = duration_s / 60.0;
    stuck.per_minute = if minutes > 0.0 { f64::from(stuck.count) / minutes } else { 0.0 };
    stuck.mean_duration_s = if durations.is_empty() { 0.0 } else { durations.iter().sum::<f64>() / durations.len() as f64 };
    stuck.recovered_share = if ended == 0 { 0.0 } else { f64::from(progress) / f64::from(ended) };
    let shares = |counts: BTreeMap<u32, BTreeMap<String, u64>>| -> BTreeMap<u32, BTreeMap<String, f64>> {
        counts
            .into_iter()
            .map(|(id, c)| {
                let total = c.values().sum::<u64>().max(1) as f64;
                (id, c.into_iter().map(|(k, v)| (k, v as f64 / total)).collect())
            })
            .collect()
    };
    let vision_health = (health.frames > 0).then(|| VisionHealth {
        detection_rate_by_robot: seen_by_robot.into_iter().map(|(id, n)| (id, n as f64 / health.frames as f64)).collect(),
        ball_detection_rate: ball_seen as f64 / health.frames as f64,
        mean_latency_ms: if frames_with_camera > 0 { latency_sum as f64 / frames_with_camera as f64 * 1e-6 } else { 0.0 },
        against_truth: accuracy(&msgs),
        ..health
    });
    MatchStats {
        duration_s,
        teams,
        vision_shots,
        stuck_events: stuck,
        plan_shares: shares(plans),
        state_shares: shares(states),
        transitions_per_minute: if minutes > 0.0 { transitions as f64 / minutes } else { 0.0 },
        vision: vision_health,
        thresholds: *th,
    }
}

/// One row per log, plus a total row when there are several.
pub fn summary_table(logs: &[(String, MatchStats)]) -> PolarsResult<DataFrame> {
    let mut rows: Vec<(String, MatchStats)> = logs.to_vec();
    if logs.len() > 1 {
        let mut total = MatchStats::default();
        for (_, s) in logs {
            total.duration_s += s.duration_s;
            for (name, t) in &s.teams {
                let e = total.teams.entry(name.clone()).or_default();
                e.goals += t.goals;
                e.shots += t.shots;
                e.shots_on_goal += t.shots_on_goal;
                e.possession += t.possession * s.duration_s;
            }
            total.stuck_events.count += s.stuck_events.count;
        }
        for t in total.teams.values_mut() {
            t.shots_per_second = if total.duration_s > 0.0 { f64::from(t.shots) / total.duration_s } else { 0.0 };
            t.possession = if total.duration_s > 0.0 { t.possession / total.duration_s } else { 0.0 };
        }
        total.stuck_events.per_minute = if total.duration_s > 0.0 { f64::from(total.stuck_events.count) / (total.duration_s / 60.0) } else { 0.0 };
        rows.push(("total".to_owned(), total));
    }
    let team = |s: &MatchStats, name: &str| s.teams.get(name).cloned().unwrap_or_default();
    df!(
        "log" => rows.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        "duration_s" => rows.iter().map(|(_, s)| s.duration_s).collect::<Vec<_>>(),
        "home_goals" => rows.iter().map(|(_, s)| team(s, "home").goals).collect::<Vec<_>>(),
        "away_goals" => rows.iter().map(|(_, s)| team(s, "away").goals).collect::<Vec<_>>(),
        "home_shots" => rows.iter().map(|(_, s)| team(s, "home").shots).collect::<Vec<_>>(),
        "away_shots" => rows.iter().map(|(_, s)| team(s, "away").shots).collect::<Vec<_>>(),
        "home_shots_per_s" => rows.iter().map(|(_, s)| team(s, "home").shots_per_second).collect::<Vec<_>>(),
        "away_shots_per_s" => rows.iter().map(|(_, s)| team(s, "away").shots_per_second).collect::<Vec<_>>(),
        "home_possession" => rows.iter().map(|(_, s)| team(s, "home").possession).collect::<Vec<_>>(),
        "away_possession" => rows.iter().map(|(_, s)| team(s, "away").possession).collect::<Vec<_>>(),
        "stuck_events" => rows.iter().map(|(_, s)| s.stuck_events.count).collect::<Vec<_>>(),
        "stuck_per_minute" => rows.iter().map(|(_, s)| s.stuck_events.per_minute).collect::<Vec<_>>(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(t: u64, ball: (f64, f64), robots: Vec<(Team, Option<u32>, f64, f64)>) -> Scene {
        Scene { t_ns: t * 30_000_000, ball: Some(ball), robots }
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
    fn thresholds_are_the_documented_ones() {
        let th = Thresholds::default();
        assert!((th.contact_mm - (37.5 + 21.35 + 10.0)).abs() < 1e-9);
        assert_eq!(th.shot_speed_mm_s, 1000.0);
    }
}
