//! The statistics as tables, one row per event, for SQL analyses and for
//! Parquet export: `matches`, `shots`, `goals`, `stuck`, `decisions` and
//! `possession_changes`, optionally `frames` (one row per frame and robot);
//! and the one-row-per-log summary. Rows are added one message at a time;
//! DataFrames come out at the end. No file I/O.
//!
//! Every table has `log` (the path as given) and `match_key` (a hash of the
//! log's first messages, the same however the file is named or copied).
//! Times are `t_s` (seconds from the match start, as a number) and `t`
//! (the same as a duration); unknown values are nulls.

use polars::prelude::*;

use super::tally::MatchEvents;
use super::{MatchStats, MatchTally, Thresholds};
use crate::field::FieldGeometry;
use crate::log::LoggedMsg;
use crate::msg::v1::{MotionEventKind, PlanType, RecoveryOutcome};
use crate::msg::Msg;

/// The table names, in the order [`Tables::into_frames`] returns them.
pub const TABLES: [&str; 6] = ["matches", "shots", "goals", "stuck", "decisions", "possession_changes"];
/// The per-frame table, when asked for.
pub const FRAMES_TABLE: &str = "frames";

/// What the `matches` table says of a log besides its statistics, read
/// from its metadata.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MatchInfo {
    /// [`match_key`] of the log.
    pub key: String,
    /// The simulator's seed (none for footage or hardware).
    pub seed: Option<u64>,
    pub home_strategy: Option<String>,
    /// The simulated opponent's strategy.
    pub away_strategy: Option<String>,
    /// Our team's colour (`yellow` or `blue`), as vision was told it.
    pub our_colour: Option<String>,
    /// When the log was recorded, ns since the Unix epoch (UTC).
    pub recorded_at_utc_ns: Option<i64>,
    /// The match start of a live or imported log, ns since the Unix epoch.
    pub match_start_utc_ns: Option<i64>,
}

struct MatchRow {
    log: String,
    info: MatchInfo,
    home_goals: u32,
    away_goals: u32,
    duration_s: f64,
    /// Where the log's shots and possession are counted from.
    source: String,
    strategy: String,
    formation: String,
}

struct ShotRow {
    log: String,
    t_s: f64,
    team: &'static str,
    /// None when no robot of the team was near enough to have made it.
    robot_id: Option<i64>,
    on_goal: bool,
    source: &'static str,
    formation: String,
    x_mm: f64,
    y_mm: f64,
}

struct GoalRow {
    log: String,
    t_s: f64,
    /// The team the goal counts for.
    team: &'static str,
    own_goal: bool,
    /// The last touch before the goal (see own goals in [`super`]).
    last_touch_team: Option<&'static str>,
    last_touch_robot_id: Option<i64>,
    last_touch_t_s: Option<f64>,
    /// Where the touches were seen: `truth`, `vision` or `estimator`.
    source: String,
    formation: String,
}

struct StuckRow {
    log: String,
    t_s: f64,
    robot_id: i64,
    kind: String,
    outcome: String,
    x_mm: f64,
    y_mm: f64,
}

struct DecisionRow {
    log: String,
    t_s: f64,
    robot_id: i64,
    role: String,
    state: String,
    plan: String,
    formation: String,
}

struct PossessionRow {
    log: String,
    t_s: f64,
    source: String,
    lost_by: &'static str,
    gained_by: &'static str,
}

/// One robot in one frame, as the estimator tracked it, with the ball and
/// (for ours) the command sent.
struct FrameRow {
    log: String,
    frame: u64,
    t_s: f64,
    team: &'static str,
    robot_id: i64,
    status: &'static str,
    x_mm: Option<f64>,
    y_mm: Option<f64>,
    theta_rad: Option<f64>,
    vx_mm_s: Option<f64>,
    vy_mm_s: Option<f64>,
    angular_velocity_rad_s: f64,
    cmd_left_mm_s: Option<f64>,
    cmd_right_mm_s: Option<f64>,
    cmd_speed_mm_s: Option<f64>,
    cmd_angular_velocity_rad_s: Option<f64>,
    ball_x_mm: Option<f64>,
    ball_y_mm: Option<f64>,
    ball_vx_mm_s: Option<f64>,
    ball_vy_mm_s: Option<f64>,
}

/// The rows of every table, for one log or many.
#[derive(Default)]
pub struct Tables {
    matches: Vec<MatchRow>,
    shots: Vec<ShotRow>,
    goals: Vec<GoalRow>,
    stuck: Vec<StuckRow>,
    decisions: Vec<DecisionRow>,
    possession: Vec<PossessionRow>,
    /// `None` unless [`Tables::with_frames`].
    frames: Option<Vec<FrameRow>>,
}

impl Tables {
    /// Tables that also gather the `frames` table (a row per frame and
    /// robot: many more rows than the others).
    pub fn with_frames() -> Tables {
        Tables { frames: Some(Vec::new()), ..Tables::default() }
    }

    /// Whether the `frames` table is gathered.
    pub fn has_frames(&self) -> bool {
        self.frames.is_some()
    }

    /// The rows of one log, from its messages in log-time order (channels
    /// under `/replay` are left out); also returns the log's statistics.
    pub fn add_log<E>(
        &mut self,
        name: &str,
        info: &MatchInfo,
        messages: impl IntoIterator<Item = Result<LoggedMsg, E>>,
        field: &FieldGeometry,
        th: &Thresholds,
    ) -> Result<MatchStats, E> {
        let mut tally = MatchTally::new(*field, *th);
        let mut first: Option<u64> = None;
        let (mut strategy, mut formation) = (String::new(), String::new());
        // When each formation began, to name the formation of each shot.
        let mut formation_at: Vec<(u64, String)> = Vec::new();
        // Where this frame's rows of `frames` begin, and its number.
        let mut frame_rows = (0usize, None::<u64>);
        for m in messages {
            let m = m?;
            if m.channel.starts_with("/replay") {
                continue;
            }
            tally.push(&m);
            let t0 = *first.get_or_insert(m.log_time_ns);
            let t_s = m.log_time_ns.saturating_sub(t0) as f64 * 1e-9;
            match &m.msg {
                Msg::StrategyDecisions(d) => {
                    strategy.clone_from(&d.strategy);
                    formation.clone_from(&d.formation);
                    if formation_at.last().is_none_or(|(_, f)| *f != d.formation) {
                        formation_at.push((m.log_time_ns, d.formation.clone()));
                    }
                    self.push_decisions(name, t_s, d);
                }
                Msg::WorldData(w) => {
                    if let Some(rows) = self.frames.as_mut() {
                        frame_rows = (rows.len(), Some(w.header.map_or(0, |h| h.frame)));
                        push_frame_rows(rows, name, t_s, w);
                    }
                }
                Msg::Velocities(v) => {
                    if let Some(rows) = self.frames.as_mut()
                        && frame_rows.1 == v.header.map(|h| h.frame)
                    {
                        attach_commands(&mut rows[frame_rows.0..], v);
                    }
                }
                Msg::MotionEvent(e) => self.push_stuck(name, t_s, e),
                _ => {}
            }
        }
        let (stats, events) = tally.finish();
        self.push_events(name, first.unwrap_or(0), &formation_at, &formation, &stats, &events);
        let goals = |team: &str| stats.teams.get(team).map_or(0, |t| t.goals);
        self.matches.push(MatchRow {
            log: name.to_owned(),
            info: info.clone(),
            home_goals: goals("home"),
            away_goals: goals("away"),
            duration_s: stats.duration_s,
            source: stats.source.clone(),
            strategy,
            formation,
        });
        Ok(stats)
    }

    /// One decisions message's rows.
    fn push_decisions(&mut self, name: &str, t_s: f64, d: &crate::msg::v1::StrategyDecisions) {
        for p in &d.players {
            self.decisions.push(DecisionRow {
                log: name.to_owned(),
                t_s,
                robot_id: i64::from(p.robot_id),
                role: p.role.clone(),
                state: p.next_state.clone(),
                plan: p.plan.as_ref().and_then(|pl| PlanType::try_from(pl.r#type).ok()).map_or("?", crate::msg::plan_name).to_owned(),
                formation: d.formation.clone(),
            });
        }
    }

    /// One motion event's row.
    fn push_stuck(&mut self, name: &str, t_s: f64, e: &crate::msg::v1::MotionEvent) {
        let p = e.position.unwrap_or_default();
        self.stuck.push(StuckRow {
            log: name.to_owned(),
            t_s,
            robot_id: i64::from(e.robot_id),
            kind: MotionEventKind::try_from(e.kind).map_or("?", |k| k.as_str_name().trim_start_matches("MOTION_EVENT_KIND_")).to_owned(),
            outcome: RecoveryOutcome::try_from(e.outcome).map_or("?", |o| o.as_str_name().trim_start_matches("RECOVERY_OUTCOME_")).to_owned(),
            x_mm: p.x_mm,
            y_mm: p.y_mm,
        });
    }

    /// The rows of the events the statistics found: shots, goals and
    /// possession changes, timed from the log's first message at `first`
    /// and named by the formation that was playing.
    fn push_events(&mut self, name: &str, first: u64, formation_at: &[(u64, String)], formation: &str, stats: &MatchStats, events: &MatchEvents) {
        let since = |t: u64| t.saturating_sub(first) as f64 * 1e-9;
        let formation_of = |t: u64| formation_at.iter().rev().find(|(s, _)| *s <= t).map_or(formation.to_owned(), |(_, f)| f.clone());
        for (source, shot) in &events.shots {
            self.shots.push(ShotRow {
                log: name.to_owned(),
                t_s: since(shot.t_ns),
                team: shot.team.name(),
                robot_id: shot.robot_id.map(i64::from),
                on_goal: shot.on_goal,
                source,
                formation: formation_of(shot.t_ns),
                x_mm: shot.x_mm,
                y_mm: shot.y_mm,
            });
        }
        for goal in &events.goals {
            self.goals.push(GoalRow {
                log: name.to_owned(),
                t_s: since(goal.t_ns),
                team: goal.team.name(),
                own_goal: goal.own_goal,
                last_touch_team: goal.last_touch.map(|t| t.team.name()),
                last_touch_robot_id: goal.last_touch.and_then(|t| t.robot_id).map(i64::from),
                last_touch_t_s: goal.last_touch.map(|t| since(t.t_ns)),
                source: stats.source.clone(),
                formation: formation_of(goal.t_ns),
            });
        }
        for &(t_ns, lost_by, gained_by) in &events.possession_changes {
            self.possession.push(PossessionRow { log: name.to_owned(), t_s: since(t_ns), source: stats.source.clone(), lost_by, gained_by });
        }
    }

    /// Another set's rows after these.
    pub fn append(&mut self, other: Tables) {
        self.matches.extend(other.matches);
        self.shots.extend(other.shots);
        self.goals.extend(other.goals);
        self.stuck.extend(other.stuck);
        self.decisions.extend(other.decisions);
        self.possession.extend(other.possession);
        if let (Some(mine), Some(theirs)) = (&mut self.frames, other.frames) {
            mine.extend(theirs);
        }
    }

    /// Every table, by name, in the order of [`TABLES`], then `frames`
    /// when it was gathered.
    pub fn into_frames(self) -> PolarsResult<Vec<(&'static str, DataFrame)>> {
        fn col<R, T>(rows: &[R], f: impl Fn(&R) -> T) -> Vec<T> {
            rows.iter().map(f).collect()
        }
        // Each log's key, from its row of `matches`.
        let keys: std::collections::BTreeMap<&str, &str> = self.matches.iter().map(|r| (r.log.as_str(), r.info.key.as_str())).collect();
        let key_of = |log: &String| keys.get(log.as_str()).map_or(String::new(), |k| (*k).to_owned());
        // `log` and `match_key` first, then the table's own columns, then
        // `t`, the duration from the match start, after `t_s`.
        let finish = |mut df: DataFrame, logs: Vec<String>, t_s: Option<Vec<f64>>| -> PolarsResult<DataFrame> {
            let keys: Vec<String> = logs.iter().map(key_of).collect();
            df.insert_column(1, Column::new("match_key".into(), keys))?;
            if let Some(t_s) = t_s {
                let at = df.get_column_index("t_s").map_or(df.width(), |i| i + 1);
                df.insert_column(at, duration("t", t_s.iter().map(|t| Some(t * 1e9)).collect())?)?;
            }
            Ok(df)
        };
        let (m, s, g, k, d, p) = (&self.matches, &self.shots, &self.goals, &self.stuck, &self.decisions, &self.possession);
        let mut out = vec![
            (
                "matches",
                finish(
                    df!("log" => col(m, |r| r.log.clone()), "seed" => col(m, |r| r.info.seed), "home_strategy" => col(m, |r| r.info.home_strategy.clone()),
                        "away_strategy" => col(m, |r| r.info.away_strategy.clone()), "our_colour" => col(m, |r| r.info.our_colour.clone()), "home_goals" => col(m, |r| r.home_goals), "away_goals" => col(m, |r| r.away_goals),
                        "duration_s" => col(m, |r| r.duration_s), "source" => col(m, |r| r.source.clone()), "strategy" => col(m, |r| r.strategy.clone()),
                        "formation" => col(m, |r| r.formation.clone()))?
                    .hstack(&[
                        duration("duration", col(m, |r| Some(r.duration_s * 1e9)))?,
                        datetime("recorded_at_utc", col(m, |r| r.info.recorded_at_utc_ns))?,
                        datetime("match_start_utc", col(m, |r| r.info.match_start_utc_ns))?,
                    ])?,
                    col(m, |r| r.log.clone()),
                    None,
                )?,
            ),
            (
                "shots",
                finish(
                    df!("log" => col(s, |r| r.log.clone()), "t_s" => col(s, |r| r.t_s), "team" => col(s, |r| r.team), "robot_id" => col(s, |r| r.robot_id),
                        "on_goal" => col(s, |r| r.on_goal), "source" => col(s, |r| r.source), "formation" => col(s, |r| r.formation.clone()),
                        "x_mm" => col(s, |r| r.x_mm), "y_mm" => col(s, |r| r.y_mm))?,
                    col(s, |r| r.log.clone()),
                    Some(col(s, |r| r.t_s)),
                )?,
            ),
            (
                "goals",
                finish(
                    df!("log" => col(g, |r| r.log.clone()), "t_s" => col(g, |r| r.t_s), "team" => col(g, |r| r.team), "own_goal" => col(g, |r| r.own_goal),
                        "last_touch_team" => col(g, |r| r.last_touch_team), "last_touch_robot_id" => col(g, |r| r.last_touch_robot_id),
                        "last_touch_t_s" => col(g, |r| r.last_touch_t_s), "source" => col(g, |r| r.source.clone()), "formation" => col(g, |r| r.formation.clone()))?,
                    col(g, |r| r.log.clone()),
                    Some(col(g, |r| r.t_s)),
                )?,
            ),
            (
                "stuck",
                finish(
                    df!("log" => col(k, |r| r.log.clone()), "t_s" => col(k, |r| r.t_s), "robot_id" => col(k, |r| r.robot_id), "kind" => col(k, |r| r.kind.clone()),
                        "outcome" => col(k, |r| r.outcome.clone()), "x_mm" => col(k, |r| r.x_mm), "y_mm" => col(k, |r| r.y_mm))?,
                    col(k, |r| r.log.clone()),
                    Some(col(k, |r| r.t_s)),
                )?,
            ),
            (
                "decisions",
                finish(
                    df!("log" => col(d, |r| r.log.clone()), "t_s" => col(d, |r| r.t_s), "robot_id" => col(d, |r| r.robot_id), "role" => col(d, |r| r.role.clone()),
                        "state" => col(d, |r| r.state.clone()), "plan" => col(d, |r| r.plan.clone()), "formation" => col(d, |r| r.formation.clone()))?,
                    col(d, |r| r.log.clone()),
                    Some(col(d, |r| r.t_s)),
                )?,
            ),
            (
                "possession_changes",
                finish(
                    df!("log" => col(p, |r| r.log.clone()), "t_s" => col(p, |r| r.t_s), "source" => col(p, |r| r.source.clone()), "lost_by" => col(p, |r| r.lost_by), "gained_by" => col(p, |r| r.gained_by))?,
                    col(p, |r| r.log.clone()),
                    Some(col(p, |r| r.t_s)),
                )?,
            ),
        ];
        if let Some(f) = &self.frames {
            out.push((
                FRAMES_TABLE,
                finish(
                    df!("log" => col(f, |r| r.log.clone()), "frame" => col(f, |r| r.frame), "t_s" => col(f, |r| r.t_s), "team" => col(f, |r| r.team),
                        "robot_id" => col(f, |r| r.robot_id), "status" => col(f, |r| r.status), "x_mm" => col(f, |r| r.x_mm), "y_mm" => col(f, |r| r.y_mm),
                        "theta_rad" => col(f, |r| r.theta_rad), "vx_mm_s" => col(f, |r| r.vx_mm_s), "vy_mm_s" => col(f, |r| r.vy_mm_s),
                        "angular_velocity_rad_s" => col(f, |r| r.angular_velocity_rad_s), "cmd_left_mm_s" => col(f, |r| r.cmd_left_mm_s),
                        "cmd_right_mm_s" => col(f, |r| r.cmd_right_mm_s), "cmd_speed_mm_s" => col(f, |r| r.cmd_speed_mm_s),
                        "cmd_angular_velocity_rad_s" => col(f, |r| r.cmd_angular_velocity_rad_s), "ball_x_mm" => col(f, |r| r.ball_x_mm),
                        "ball_y_mm" => col(f, |r| r.ball_y_mm), "ball_vx_mm_s" => col(f, |r| r.ball_vx_mm_s), "ball_vy_mm_s" => col(f, |r| r.ball_vy_mm_s))?,
                    col(f, |r| r.log.clone()),
                    Some(col(f, |r| r.t_s)),
                )?,
            ));
        }
        Ok(out)
    }
}

/// A duration column in nanoseconds, from nanoseconds as numbers.
fn duration(name: &str, ns: Vec<Option<f64>>) -> PolarsResult<Column> {
    let ns: Vec<Option<i64>> = ns.into_iter().map(|t| t.map(|t| t.round() as i64)).collect();
    Column::new(name.into(), ns).cast(&DataType::Duration(TimeUnit::Nanoseconds))
}

/// A UTC timestamp column in nanoseconds (stored without a zone).
fn datetime(name: &str, ns: Vec<Option<i64>>) -> PolarsResult<Column> {
    Column::new(name.into(), ns).cast(&DataType::Datetime(TimeUnit::Nanoseconds, None))
}

/// How many of a log's first messages [`match_key`] is given.
pub const MATCH_KEY_MESSAGES: usize = 2000;

/// A stable key for a log: a hash (FNV-1a) of its first 200 original
/// messages (not replayed, not images), which a replay output, a cut from
/// the start and a copied file keep. The viewer's recording id.
pub fn match_key<'a>(msgs: impl IntoIterator<Item = &'a LoggedMsg>) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for m in msgs.into_iter().filter(|m| !m.channel.starts_with("/replay")).filter(|m| !matches!(m.msg, Msg::CompressedImage(_) | Msg::CompressedVideo(_))).take(200) {
        eat(m.channel.as_bytes());
        eat(&m.log_time_ns.to_le_bytes());
        eat(&m.msg.encode());
    }
    format!("mi20-{h:016x}")
}

/// Run a SQL query over the tables.
pub fn query(tables: &[(&'static str, DataFrame)], sql: &str) -> PolarsResult<DataFrame> {
    let mut ctx = polars::sql::SQLContext::new();
    for (name, df) in tables {
        ctx.register(name, df.clone().lazy());
    }
    ctx.execute(sql)?.collect()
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
                e.own_goals += t.own_goals;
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
        "home_own_goals" => rows.iter().map(|(_, s)| team(s, "home").own_goals).collect::<Vec<_>>(),
        "away_own_goals" => rows.iter().map(|(_, s)| team(s, "away").own_goals).collect::<Vec<_>>(),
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


/// One world message's rows of the `frames` table: every robot tracked,
/// with the ball; the commands are attached when they arrive.
fn push_frame_rows(rows: &mut Vec<FrameRow>, name: &str, t_s: f64, w: &crate::msg::v1::WorldData) {
    let frame = w.header.map_or(0, |h| h.frame);
    let ball = w.ball.as_ref();
    let ball_at = ball.and_then(|b| b.observed);
    let ball_v = ball.and_then(|b| b.velocity);
    for r in w.robots.iter().chain(&w.opponents) {
        let team = crate::msg::v1::Team::try_from(r.team).unwrap_or(crate::msg::v1::Team::Unspecified);
        rows.push(FrameRow {
            log: name.to_owned(),
            frame,
            t_s,
            team: team.name(),
            robot_id: i64::from(r.robot_id),
            status: crate::msg::v1::TrackStatus::try_from(r.status).map_or("?", |s| s.as_str_name().trim_start_matches("TRACK_STATUS_")),
            x_mm: r.observed.map(|p| p.x_mm),
            y_mm: r.observed.map(|p| p.y_mm),
            theta_rad: r.observed.map(|p| p.theta_rad),
            vx_mm_s: r.velocity.map(|v| v.vx_mm_s),
            vy_mm_s: r.velocity.map(|v| v.vy_mm_s),
            angular_velocity_rad_s: r.angular_velocity_rad_s,
            cmd_left_mm_s: None,
            cmd_right_mm_s: None,
            cmd_speed_mm_s: None,
            cmd_angular_velocity_rad_s: None,
            ball_x_mm: ball_at.map(|b| b.x_mm),
            ball_y_mm: ball_at.map(|b| b.y_mm),
            ball_vx_mm_s: ball_v.map(|v| v.vx_mm_s),
            ball_vy_mm_s: ball_v.map(|v| v.vy_mm_s),
        });
    }
}

/// A frame's commands, onto our robots' rows of that frame.
fn attach_commands(frame: &mut [FrameRow], v: &crate::msg::v1::Velocities) {
    for c in &v.commands {
        if let Some(r) = frame.iter_mut().find(|r| r.team == "home" && r.robot_id == i64::from(c.robot_id)) {
            r.cmd_left_mm_s = Some(c.left_mm_s);
            r.cmd_right_mm_s = Some(c.right_mm_s);
            r.cmd_speed_mm_s = Some(c.speed_mm_s);
            r.cmd_angular_velocity_rad_s = Some(c.angular_velocity_rad_s);
        }
    }
}

