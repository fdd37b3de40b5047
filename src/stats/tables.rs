//! The statistics as tables, one row per event, for SQL analyses and for
//! Parquet export: `matches`, `shots`, `stuck`, `decisions` and
//! `possession_changes`. Pure: decoded messages in, DataFrames out.

use polars::prelude::*;

use super::{scenes, shots_at, team_name, Thresholds};
use crate::log::LoggedMsg;
use crate::msg::v1::{MotionEventKind, PlanType, RecoveryOutcome};
use crate::msg::Msg;

/// Every table of one or more logs, by name.
pub fn tables(logs: &[(String, Vec<LoggedMsg>)], th: &Thresholds) -> PolarsResult<Vec<(&'static str, DataFrame)>> {
    let (mut m_log, mut m_duration, mut m_strategy, mut m_formation) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut s_log, mut s_t, mut s_team, mut s_robot, mut s_goal, mut s_source, mut s_formation, mut s_x, mut s_y) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut k_log, mut k_t, mut k_robot, mut k_kind, mut k_outcome, mut k_x, mut k_y) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut d_log, mut d_t, mut d_robot, mut d_role, mut d_state, mut d_plan, mut d_formation) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut p_log, mut p_t, mut p_lost, mut p_gained) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (name, messages) in logs {
        let msgs: Vec<&LoggedMsg> = messages.iter().filter(|m| !m.channel.starts_with("/replay")).collect();
        let (first, last) = (msgs.first().map_or(0, |m| m.log_time_ns), msgs.last().map_or(0, |m| m.log_time_ns));
        let mut strategy = String::new();
        let mut formation = String::new();
        let mut formation_at: Vec<(u64, String)> = Vec::new();
        for m in &msgs {
            match &m.msg {
                Msg::StrategyDecisions(d) => {
                    strategy.clone_from(&d.strategy);
                    formation.clone_from(&d.formation);
                    if formation_at.last().is_none_or(|(_, f)| *f != d.formation) {
                        formation_at.push((m.log_time_ns, d.formation.clone()));
                    }
                    for p in &d.players {
                        d_log.push(name.clone());
                        d_t.push(m.log_time_ns.saturating_sub(first) as f64 * 1e-9);
                        d_robot.push(i64::from(p.robot_id));
                        d_role.push(p.role.clone());
                        d_state.push(p.next_state.clone());
                        d_plan.push(p.plan.as_ref().and_then(|pl| PlanType::try_from(pl.r#type).ok()).map_or("?", crate::msg::plan_name).to_owned());
                        d_formation.push(d.formation.clone());
                    }
                }
                Msg::MotionEvent(e) => {
                    k_log.push(name.clone());
                    k_t.push(m.log_time_ns.saturating_sub(first) as f64 * 1e-9);
                    k_robot.push(i64::from(e.robot_id));
                    k_kind.push(MotionEventKind::try_from(e.kind).map_or("?", |k| k.as_str_name().trim_start_matches("MOTION_EVENT_KIND_")).to_owned());
                    k_outcome.push(RecoveryOutcome::try_from(e.outcome).map_or("?", |o| o.as_str_name().trim_start_matches("RECOVERY_OUTCOME_")).to_owned());
                    let p = e.position.unwrap_or_default();
                    k_x.push(p.x_mm);
                    k_y.push(p.y_mm);
                }
                _ => {}
            }
        }
        m_log.push(name.clone());
        m_duration.push(last.saturating_sub(first) as f64 * 1e-9);
        m_strategy.push(strategy);
        m_formation.push(formation.clone());
        let formation_of = |t: u64| formation_at.iter().rev().find(|(s, _)| *s <= t).map_or(formation.clone(), |(_, f)| f.clone());
        let (truth, vision) = scenes(&msgs);
        for (source, list) in [("truth", &truth), ("vision", &vision)] {
            for shot in shots_at(list, th) {
                s_log.push(name.clone());
                s_t.push(shot.t_ns.saturating_sub(first) as f64 * 1e-9);
                s_team.push(team_name(shot.team).to_owned());
                s_robot.push(shot.robot_id.map_or(-1, i64::from));
                s_goal.push(shot.on_goal);
                s_source.push(source.to_owned());
                s_formation.push(formation_of(shot.t_ns));
                s_x.push(shot.x_mm);
                s_y.push(shot.y_mm);
            }
        }
        let list = if truth.is_empty() { &vision } else { &truth };
        for (t_ns, lost, gained) in super::possession_changes(list, th) {
            p_log.push(name.clone());
            p_t.push(t_ns.saturating_sub(first) as f64 * 1e-9);
            p_lost.push(lost.to_owned());
            p_gained.push(gained.to_owned());
        }
    }
    Ok(vec![
        ("matches", df!("log" => m_log, "duration_s" => m_duration, "strategy" => m_strategy, "formation" => m_formation)?),
        (
            "shots",
            df!("log" => s_log, "t_s" => s_t, "team" => s_team, "robot_id" => s_robot, "on_goal" => s_goal, "source" => s_source,
                "formation" => s_formation, "x_mm" => s_x, "y_mm" => s_y)?,
        ),
        ("stuck", df!("log" => k_log, "t_s" => k_t, "robot_id" => k_robot, "kind" => k_kind, "outcome" => k_outcome, "x_mm" => k_x, "y_mm" => k_y)?),
        (
            "decisions",
            df!("log" => d_log, "t_s" => d_t, "robot_id" => d_robot, "role" => d_role, "state" => d_state, "plan" => d_plan, "formation" => d_formation)?,
        ),
        ("possession_changes", df!("log" => p_log, "t_s" => p_t, "lost_by" => p_lost, "gained_by" => p_gained)?),
    ])
}

/// Run a SQL query over the tables.
pub fn query(tables: &[(&'static str, DataFrame)], sql: &str) -> PolarsResult<DataFrame> {
    let mut ctx = polars::sql::SQLContext::new();
    for (name, df) in tables {
        ctx.register(name, df.clone().lazy());
    }
    ctx.execute(sql)?.collect()
}
