//! The parts of the report a coach reads after the match: the goals in
//! order, goals and shots on a timeline, each robot's numbers, plans over
//! time and the stuck events summed up per robot. Pure: table rows in,
//! HTML and SVG out.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use polars::prelude::*;

use super::{esc, floats, strings, MatchPage};
use crate::palette;

/// One shot as the report marks it.
#[derive(Clone, Debug, PartialEq)]
pub struct ShotMark {
    pub t_s: f64,
    pub team: String,
    /// The shooter (for the opponents, its track id), when known.
    pub robot_id: Option<i64>,
    pub x_mm: f64,
    pub y_mm: f64,
    pub on_goal: bool,
}

impl ShotMark {
    /// "robot 3", or "a robot" when the shooter is not known.
    pub fn robot(&self) -> String {
        self.robot_id.map_or("a robot".to_owned(), |id| format!("robot {id}"))
    }
}

/// One goal as the report lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalMark {
    pub t_s: f64,
    /// The team the goal counts for.
    pub team: String,
    pub own_goal: bool,
    /// The last robot to touch the ball before it: (team, id).
    pub last_touch: Option<(String, Option<i64>)>,
}

fn ids(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<i64>>> {
    let c = df.column(name)?.cast(&DataType::Int64)?;
    let c = c.i64()?;
    Ok((0..c.len()).map(|i| c.get(i)).collect())
}

/// The `shots` table's rows of the statistics' `source`.
pub(super) fn shots(s: &DataFrame, source: &str) -> PolarsResult<Vec<ShotMark>> {
    let (team, src, t) = (strings(s, "team")?, strings(s, "source")?, floats(s, "t_s")?);
    let (x, y, robot) = (floats(s, "x_mm")?, floats(s, "y_mm")?, ids(s, "robot_id")?);
    let on_goal = s.column("on_goal")?.bool()?;
    Ok((0..s.height())
        .filter(|&i| src[i] == source)
        .map(|i| ShotMark {
            t_s: t[i].unwrap_or(0.0),
            team: team[i].clone(),
            robot_id: robot[i],
            x_mm: x[i].unwrap_or(0.0),
            y_mm: y[i].unwrap_or(0.0),
            on_goal: on_goal.get(i).unwrap_or(false),
        })
        .collect())
}

/// The `goals` table's rows.
pub(super) fn goals(g: &DataFrame) -> PolarsResult<Vec<GoalMark>> {
    let (t, team, touch_team) = (floats(g, "t_s")?, strings(g, "team")?, g.column("last_touch_team")?.str()?.clone());
    let (own, touch_id) = (g.column("own_goal")?.bool()?.clone(), ids(g, "last_touch_robot_id")?);
    Ok((0..g.height())
        .map(|i| GoalMark {
            t_s: t[i].unwrap_or(0.0),
            team: team[i].clone(),
            own_goal: own.get(i).unwrap_or(false),
            last_touch: touch_team.get(i).map(|tt| (tt.to_owned(), touch_id[i])),
        })
        .collect())
}

/// Our robots' plans where they change, from the `decisions` table.
pub(super) fn plans(d: &DataFrame) -> PolarsResult<BTreeMap<i64, Vec<(f64, String)>>> {
    let (t, robot, plan) = (floats(d, "t_s")?, ids(d, "robot_id")?, strings(d, "plan")?);
    let mut out: BTreeMap<i64, Vec<(f64, String)>> = BTreeMap::new();
    for i in 0..d.height() {
        let Some(id) = robot[i] else { continue };
        let runs = out.entry(id).or_default();
        if runs.last().is_none_or(|(_, p)| *p != plan[i]) {
            runs.push((t[i].unwrap_or(0.0), plan[i].clone()));
        }
    }
    Ok(out)
}

/// The goals in order: time, who scored, the last touch, own goals said.
pub(super) fn goal_table(page: &MatchPage) -> String {
    if page.goals.is_empty() {
        return "<p>No goal.</p>".to_owned();
    }
    let mut out = String::from("<table><tr><th>time</th><th>for</th><th>scorer (last touch)</th><th></th></tr>");
    for g in &page.goals {
        let touch = match &g.last_touch {
            Some((team, Some(id))) => format!("{team} {id}"),
            Some((team, None)) => format!("{team}, robot not known"),
            None => "nobody near".to_owned(),
        };
        let own = if g.own_goal { "own goal" } else { "" };
        let _ = write!(out, "<tr><td>{:.1} s</td><td>{}</td><td>{}</td><td>{own}</td></tr>", g.t_s, esc(&g.team), esc(&touch));
    }
    out.push_str("</table>");
    out
}

/// Goals (tall marks) and shots (short marks, filled when on goal) of both
/// teams on the match's time axis: home above the line, away below.
pub(super) fn event_timeline(page: &MatchPage) -> String {
    let (w, h) = (880.0, 60.0);
    let end = page.stats.duration_s.max(1e-9);
    let x = |t: f64| (t / end * (w - 20.0) + 10.0).clamp(0.0, w);
    let mut svg = format!(r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{}"><line x1="0" y1="{}" x2="{w}" y2="{}" stroke="#999"/>"##, h + 16.0, h / 2.0, h / 2.0);
    for s in &page.shots {
        let (c, up) = (page.colour(&s.team), s.team == "home");
        let (y0, y1) = if up { (h / 2.0 - 12.0, h / 2.0) } else { (h / 2.0, h / 2.0 + 12.0) };
        let fill = if s.on_goal { c.as_str() } else { "none" };
        let _ = write!(svg, r#"<rect x="{:.1}" y="{y0:.0}" width="4" height="{:.0}" fill="{fill}" stroke="{c}"><title>{} shot by {} at {:.1} s</title></rect>"#, x(s.t_s) - 2.0, y1 - y0, s.team, s.robot(), s.t_s);
    }
    for g in &page.goals {
        let c = page.colour(&g.team);
        let (y0, y1) = if g.team == "home" { (0.0, h / 2.0) } else { (h / 2.0, h) };
        let what = if g.own_goal { "own goal" } else { "goal" };
        let _ = write!(svg, r#"<line x1="{:.1}" y1="{y0:.0}" x2="{:.1}" y2="{y1:.0}" stroke="{c}" stroke-width="4"><title>{what} for {} at {:.1} s</title></line>"#, x(g.t_s), x(g.t_s), g.team, g.t_s);
    }
    let step = if end > 120.0 { 60.0 } else if end > 30.0 { 10.0 } else { 5.0 };
    let mut t = 0.0;
    while t <= end {
        let _ = write!(svg, r##"<text x="{:.1}" y="{}" font-size="11" fill="#555">{t:.0} s</text>"##, x(t).min(w - 30.0), h + 13.0);
        t += step;
    }
    svg.push_str("</svg>");
    format!("{svg}<p class=\"legend\">home above the line, away below; tall marks are goals, short ones shots (filled: on goal)</p>")
}

/// How far each robot went over the tracked positions, mm: steps longer
/// than half a metre (a robot put back for a kick-off) do not count.
fn distance_mm(points: &[(f64, f64)]) -> f64 {
    points.windows(2).map(|p| (p[1].0 - p[0].0).hypot(p[1].1 - p[0].1)).filter(|d| *d < 500.0).sum()
}

/// Each robot's time stuck: from a detection to the end of its recovery, s.
fn stuck_time_s(page: &MatchPage) -> BTreeMap<i64, (u32, f64, u32)> {
    let mut out: BTreeMap<i64, (u32, f64, u32)> = BTreeMap::new();
    let mut since: BTreeMap<i64, f64> = BTreeMap::new();
    for (t, id, kind, outcome, _, _) in &page.stuck {
        match kind.as_str() {
            "STUCK_DETECTED" => {
                out.entry(*id).or_default().0 += 1;
                since.insert(*id, *t);
            }
            "RECOVERY_ENDED" => {
                if let Some(start) = since.remove(id) {
                    let e = out.entry(*id).or_default();
                    e.1 += t - start;
                    e.2 += u32::from(outcome == "PROGRESS");
                }
            }
            _ => {}
        }
    }
    out
}

/// Per robot: distance run, shots, touches, time stuck.
pub(super) fn robot_table(page: &MatchPage) -> String {
    let stuck = stuck_time_s(page);
    let mut out = String::from("<table><tr><th>robot</th><th>distance run</th><th>shots (on goal)</th><th>touches</th><th>stuck</th></tr>");
    let ours_first = page.positions.iter().filter(|((t, _), _)| t == "home").chain(page.positions.iter().filter(|((t, _), _)| t != "home"));
    for ((team, id), points) in ours_first {
        let mine: Vec<&ShotMark> = page.shots.iter().filter(|s| s.team == *team && s.robot_id == Some(*id)).collect();
        let on_goal = mine.iter().filter(|s| s.on_goal).count();
        let touches = u32::try_from(*id).ok().and_then(|id| page.stats.teams.get(team).and_then(|t| t.touches_by_robot.get(&id))).copied().unwrap_or(0);
        let stuck = match (team.as_str(), stuck.get(id)) {
            ("home", Some((n, s, _))) => format!("{n} times, {s:.1} s"),
            ("home", None) => "never".to_owned(),
            _ => "-".to_owned(),
        };
        let _ = write!(
            out,
            "<tr><td>{} {id}</td><td>{:.1} m</td><td>{} ({on_goal})</td><td>{touches}</td><td>{stuck}</td></tr>",
            esc(team),
            distance_mm(points) / 1000.0,
            mine.len()
        );
    }
    if page.positions.is_empty() {
        return "<p>The log has no tracked positions (/estimator/world) to count from.</p>".to_owned();
    }
    out.push_str("</table>");
    out
}

/// The stuck events per robot, not one row per event.
pub(super) fn stuck_summary(page: &MatchPage) -> String {
    let stuck = stuck_time_s(page);
    if stuck.is_empty() {
        return String::new();
    }
    let mut out = String::from("<table><tr><th>robot</th><th>stuck</th><th>time stuck</th><th>recovered with progress</th></tr>");
    for (id, (n, s, progress)) in &stuck {
        let _ = write!(out, "<tr><td>home {id}</td><td>{n}</td><td>{s:.1} s</td><td>{progress} of {n}</td></tr>");
    }
    out.push_str("</table>");
    out
}

/// Each of our robots' plan over the match, one strip each, coloured by plan.
pub(super) fn plan_timeline(page: &MatchPage) -> String {
    if page.plans.is_empty() {
        return "<p>The log has no strategy decisions.</p>".to_owned();
    }
    let mut names: Vec<&String> = page.plans.values().flatten().map(|(_, p)| p).collect();
    names.sort();
    names.dedup();
    let colour = |p: &String| palette::css(names.iter().position(|q| *q == p).map_or(palette::NEUTRAL, |i| palette::CATEGORIES[i % palette::CATEGORIES.len()]));
    let (w, row, left) = (820.0, 20.0, 60.0);
    let end = page.stats.duration_s.max(1e-9);
    let mut svg = format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{:.0}">"#, w + left, row * page.plans.len() as f64 + 4.0);
    for (k, (robot, runs)) in page.plans.iter().enumerate() {
        let y = k as f64 * row;
        let _ = write!(svg, r##"<text x="0" y="{:.0}" font-size="12" fill="#333">robot {robot}</text>"##, y + 14.0);
        for (i, (from, plan)) in runs.iter().enumerate() {
            let to = runs.get(i + 1).map_or(end, |(t, _)| *t);
            let _ = write!(
                svg,
                r#"<rect x="{:.1}" y="{y:.0}" width="{:.2}" height="{:.0}" fill="{}"><title>{} from {from:.1} s to {to:.1} s</title></rect>"#,
                left + from / end * w,
                ((to - from) / end * w).max(0.5),
                row - 4.0,
                colour(plan),
                esc(plan)
            );
        }
    }
    svg.push_str("</svg>");
    let legend: Vec<String> = names.iter().map(|p| format!(r#"<span class="key" style="background:{}"></span>{}"#, colour(p), esc(p))).collect();
    format!("{svg}<p class=\"legend\">{}</p>", legend.join(" "))
}
