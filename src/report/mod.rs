//! `mi20 report`: one self-contained HTML page for a match or a tournament,
//! to hand round after it. Pure: statistics and table rows in, a string
//! out. The page loads nothing: its style is inline and every plot is an
//! SVG drawn here, in the field's own millimetres.
//!
//! The plots are rectangles, circles, polylines and text on the field, so
//! they are drawn by hand rather than through a plotting crate, which would
//! bring axes and backends the field does not need into the build.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use polars::prelude::*;

use crate::field::FieldGeometry;
use crate::msg::v1::TeamColour;
use crate::palette;
use crate::stats::MatchStats;

mod coach;
pub use coach::{GoalMark, ShotMark};

/// Heat map cells, mm.
const CELL_MM: f64 = 100.0;

/// One match, as the report shows it.
pub struct MatchPage {
    pub name: String,
    pub stats: MatchStats,
    /// Shots of the statistics' source.
    pub shots: Vec<ShotMark>,
    /// Goals, in order.
    pub goals: Vec<GoalMark>,
    /// Our robots' plans over time: per robot, (t_s, plan) where it changed.
    pub plans: BTreeMap<i64, Vec<(f64, String)>>,
    /// Possession changes of the source: (t_s, team that gained it).
    pub possession: Vec<(f64, String)>,
    /// Motion events: (t_s, robot, kind, outcome, x, y).
    pub stuck: Vec<(f64, i64, String, String, f64, f64)>,
    /// Tracked positions per (team, robot).
    pub positions: BTreeMap<(String, i64), Vec<(f64, f64)>>,
    /// `matches` row: seed, strategies, recorded date.
    pub seed: Option<u64>,
    pub home_strategy: Option<String>,
    pub away_strategy: Option<String>,
    pub recorded: Option<String>,
    /// The colour our (home) team wore.
    pub home_colour: TeamColour,
}

fn strings(df: &DataFrame, name: &str) -> PolarsResult<Vec<String>> {
    let c = df.column(name)?.str()?;
    Ok((0..c.len()).map(|i| c.get(i).unwrap_or_default().to_owned()).collect())
}

fn floats(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<f64>>> {
    let c = df.column(name)?.cast(&DataType::Float64)?;
    let c = c.f64()?;
    Ok((0..c.len()).map(|i| c.get(i)).collect())
}

impl MatchPage {
    /// A page of the statistics alone, with no events yet.
    pub fn of_stats(name: &str, stats: MatchStats) -> MatchPage {
        MatchPage {
            name: name.to_owned(),
            stats,
            shots: Vec::new(),
            goals: Vec::new(),
            plans: BTreeMap::new(),
            possession: Vec::new(),
            stuck: Vec::new(),
            positions: BTreeMap::new(),
            seed: None,
            home_strategy: None,
            away_strategy: None,
            recorded: None,
            home_colour: TeamColour::Yellow,
        }
    }

    /// A page from a log's statistics and its tables
    /// ([`crate::stats::tables::Tables::into_frames`], with `frames`).
    pub fn new(name: &str, stats: MatchStats, tables: &[(&'static str, DataFrame)]) -> PolarsResult<MatchPage> {
        let table = |n: &str| tables.iter().find(|(t, _)| *t == n).map(|(_, df)| df);
        let mut page = MatchPage::of_stats(name, stats);
        let source = page.stats.source.clone();
        if let Some(m) = table("matches").filter(|m| m.height() > 0) {
            page.seed = m.column("seed")?.cast(&DataType::UInt64)?.u64()?.get(0);
            page.home_strategy = m.column("home_strategy")?.str()?.get(0).map(str::to_owned);
            page.away_strategy = m.column("away_strategy")?.str()?.get(0).map(str::to_owned);
            let recorded = m.column("recorded_at_utc")?.cast(&DataType::Int64)?;
            if m.column("our_colour")?.str()?.get(0) == Some("blue") {
                page.home_colour = TeamColour::Blue;
            }
            page.recorded = recorded.i64()?.get(0).and_then(|ns| chrono::DateTime::from_timestamp_nanos(ns).format("%Y-%m-%d %H:%M UTC").to_string().into());
        }
        if let Some(s) = table("shots") {
            page.shots = coach::shots(s, &source)?;
        }
        if let Some(g) = table("goals") {
            page.goals = coach::goals(g)?;
        }
        if let Some(d) = table("decisions") {
            page.plans = coach::plans(d)?;
        }
        if let Some(p) = table("possession_changes") {
            let (t, gained, src) = (floats(p, "t_s")?, strings(p, "gained_by")?, strings(p, "source")?);
            for i in 0..p.height() {
                if src[i] == source {
                    page.possession.push((t[i].unwrap_or(0.0), gained[i].clone()));
                }
            }
        }
        if let Some(k) = table("stuck") {
            let (t, id, kind, outcome) = (floats(k, "t_s")?, k.column("robot_id")?.cast(&DataType::Int64)?, strings(k, "kind")?, strings(k, "outcome")?);
            let (x, y) = (floats(k, "x_mm")?, floats(k, "y_mm")?);
            let id = id.i64()?;
            for i in 0..k.height() {
                page.stuck.push((t[i].unwrap_or(0.0), id.get(i).unwrap_or(-1), kind[i].clone(), outcome[i].clone(), x[i].unwrap_or(0.0), y[i].unwrap_or(0.0)));
            }
        }
        if let Some(f) = table(crate::stats::tables::FRAMES_TABLE) {
            let (team, id) = (strings(f, "team")?, f.column("robot_id")?.cast(&DataType::Int64)?);
            let id = id.i64()?;
            let (x, y) = (floats(f, "x_mm")?, floats(f, "y_mm")?);
            for i in 0..f.height() {
                if let (Some(x), Some(y), Some(id)) = (x[i], y[i], id.get(i)) {
                    page.positions.entry((team[i].clone(), id)).or_default().push((x, y));
                }
            }
        }
        Ok(page)
    }

    fn goals(&self, team: &str) -> u32 {
        self.stats.teams.get(team).map_or(0, |t| t.goals)
    }
}

/// Escape text for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

impl MatchPage {
    /// The colour of a team named as the tables name it, as it wore it
    /// (the `matches` table's `our_colour`; yellow where it is unknown).
    fn colour(&self, team: &str) -> String {
        palette::css(palette::team_named(team, self.home_colour))
    }
}

/// An SVG of `field` (the one the log states, or `--field`) with `inner`
/// drawn on it (field mm, +y up), `width` pixels wide.
fn field_svg(field: &FieldGeometry, width: u32, inner: &str) -> String {
    let k = mark_scale(field);
    let (x0, y0, w, h) = field.extent(50.0 * k);
    let surface = palette::css(palette::SURFACE);
    let mut lines = String::new();
    for strip in field.markings() {
        let pts: Vec<String> = strip.iter().map(|(x, y)| format!("{x:.0},{y:.0}")).collect();
        let _ = write!(lines, r##"<polyline points="{}" fill="none" stroke="{}" stroke-width="{:.0}"/>"##, pts.join(" "), palette::css(palette::WHITE), 8.0 * k);
    }
    format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" viewBox="{x0:.0} {y0:.0} {w:.0} {h:.0}"><rect x="{x0:.0}" y="{y0:.0}" width="{w:.0}" height="{h:.0}" fill="{surface}"/><g transform="scale(1,-1)">{lines}{inner}</g></svg>"##,
    )
}

/// How much larger than on MiroSot's field a mark is drawn, so marks keep
/// their size on the picture of a bigger or smaller field.
fn mark_scale(field: &FieldGeometry) -> f64 {
    field.length_mm / FieldGeometry::MIROSOT.length_mm
}

fn shot_map(page: &MatchPage) -> String {
    let field = &page.stats.field;
    let k = mark_scale(field);
    let mut inner = String::new();
    for shot in &page.shots {
        let (x, y) = (shot.x_mm, shot.y_mm);
        let c = page.colour(&shot.team);
        let fill = if shot.on_goal { c.as_str() } else { "none" };
        let _ = write!(inner, r#"<circle cx="{x:.0}" cy="{y:.0}" r="{:.0}" fill="{fill}" stroke="{c}" stroke-width="{:.0}"><title>{} {} at {:.1} s</title></circle>"#, 30.0 * k, 12.0 * k, shot.team, shot.robot(), shot.t_s);
        // Who shot, beside the mark (the text is flipped back upright).
        if let Some(id) = shot.robot_id {
            let _ = write!(inner, r##"<text x="{:.0}" y="{:.0}" transform="scale(1,-1)" font-size="{:.0}" fill="#eee">{id}</text>"##, x + 40.0 * k, -y + 20.0 * k, 70.0 * k);
        }
    }
    field_svg(field, 440, &inner)
}

fn stuck_map(page: &MatchPage) -> String {
    let field = &page.stats.field;
    let k = mark_scale(field);
    let mut inner = String::new();
    for (_, _, _, _, x, y) in page.stuck.iter().filter(|s| s.2 == "STUCK_DETECTED") {
        let (a, d) = (30.0 * k, 60.0 * k);
        let _ = write!(inner, r##"<path d="M{:.0} {:.0} l{d:.0} {d:.0} m0 -{d:.0} l-{d:.0} {d:.0}" stroke="{}" stroke-width="{:.0}"/>"##, x - a, y - a, palette::css(palette::ALERT), 14.0 * k);
    }
    field_svg(field, 440, &inner)
}

fn heat_map(field: &FieldGeometry, cells: &BTreeMap<(i64, i64), u32>, colour: &str) -> String {
    let max = cells.values().copied().max().unwrap_or(1).max(1);
    let mut inner = String::new();
    for (&(i, j), &n) in cells {
        let opacity = 0.2 + 0.8 * (f64::from(n) / f64::from(max)).sqrt();
        let _ = write!(
            inner,
            r#"<rect x="{:.0}" y="{:.0}" width="{CELL_MM:.0}" height="{CELL_MM:.0}" fill="{colour}" fill-opacity="{opacity:.3}"/>"#,
            i as f64 * CELL_MM,
            j as f64 * CELL_MM
        );
    }
    field_svg(field, 260, &inner)
}

fn cells_of(points: &[(f64, f64)]) -> BTreeMap<(i64, i64), u32> {
    let mut cells = BTreeMap::new();
    for (x, y) in points {
        *cells.entry(((x / CELL_MM).floor() as i64, (y / CELL_MM).floor() as i64)).or_insert(0) += 1;
    }
    cells
}

/// Who held the ball over the match, as a bar along match time.
fn possession_timeline(page: &MatchPage) -> String {
    let (w, h) = (880.0, 28.0);
    let end = page.stats.duration_s.max(1e-9);
    let mut svg = format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{}" viewBox="0 0 {w} {}">"#, h + 18.0, h + 18.0);
    let mut spans: Vec<(f64, f64, &str)> = Vec::new();
    let (mut from, mut holder) = (0.0, "none");
    for (t, gained) in &page.possession {
        spans.push((from, *t, holder));
        from = *t;
        holder = gained.as_str();
    }
    spans.push((from, end, holder));
    for (a, b, team) in spans.iter().filter(|(a, b, _)| b > a) {
        let _ = write!(svg, r#"<rect x="{:.2}" y="0" width="{:.2}" height="{h}" fill="{}"/>"#, a / end * w, (b - a) / end * w, page.colour(team));
    }
    let step = if end > 120.0 { 60.0 } else if end > 30.0 { 10.0 } else { 5.0 };
    let mut t = 0.0;
    while t <= end {
        let _ = write!(svg, r##"<text x="{:.1}" y="{}" font-size="11" fill="#555">{t:.0} s</text>"##, t / end * (w - 24.0), h + 14.0);
        t += step;
    }
    svg.push_str("</svg>");
    svg
}

/// Each robot's share of frames per plan, as stacked bars.
fn plan_bars(page: &MatchPage) -> String {
    let plans: Vec<&String> = {
        let mut all: Vec<&String> = page.stats.plan_shares.values().flat_map(|m| m.keys()).collect();
        all.sort();
        all.dedup();
        all
    };
    let colour = |p: &String| palette::css(palette::CATEGORIES[plans.iter().position(|q| *q == p).unwrap_or(0) % palette::CATEGORIES.len()]);
    let (w, row) = (560.0, 24.0);
    let height = row * page.stats.plan_shares.len() as f64 + 4.0;
    let mut svg = format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{height}">"#, w + 60.0);
    for (k, (robot, shares)) in page.stats.plan_shares.iter().enumerate() {
        let y = k as f64 * row;
        let _ = write!(svg, r##"<text x="0" y="{:.0}" font-size="12" fill="#333">robot {robot}</text>"##, y + 16.0);
        let mut x = 60.0;
        for (plan, share) in shares {
            let _ = write!(svg, r#"<rect x="{x:.1}" y="{y:.0}" width="{:.1}" height="{:.0}" fill="{}"><title>{} {:.1} %</title></rect>"#, share * w, row - 4.0, colour(plan), esc(plan), share * 100.0);
            x += share * w;
        }
    }
    svg.push_str("</svg>");
    let legend: Vec<String> = plans.iter().map(|p| format!(r#"<span class="key" style="background:{}"></span>{}"#, colour(p), esc(p))).collect();
    format!("{svg}<p class=\"legend\">{}</p>", legend.join(" "))
}

fn vision_table(page: &MatchPage) -> String {
    let Some(v) = &page.stats.vision else { return "<p>The log has no vision channel.</p>".to_owned() };
    let mut rows = String::new();
    for (id, rate) in &v.detection_rate_by_robot {
        let _ = write!(rows, "<tr><td>robot {id}</td><td>{:.1} %</td></tr>", rate * 100.0);
    }
    let _ = write!(rows, "<tr><td>ball</td><td>{:.1} %</td></tr>", v.ball_detection_rate * 100.0);
    let _ = write!(rows, "<tr><td>opponents a frame</td><td>{:.2}{}</td></tr>", v.mean_opponents, v.expected_opponents.map_or(String::new(), |e| format!(" of {e}")));
    let _ = write!(rows, "<tr><td>frames dropped</td><td>{}</td></tr>", v.frames_dropped);
    if v.frames_without_picture > 0 {
        let _ = write!(rows, "<tr><td>no picture (H.264 before a keyframe)</td><td>{} frames</td></tr>", v.frames_without_picture);
    }
    if let Some(t) = &v.against_truth {
        let _ = write!(rows, "<tr><td>right id, against the truth</td><td>{:.1} % of {} robot frames</td></tr>", t.identified_share * 100.0, t.robot_frames);
        let _ = write!(
            rows,
            "<tr><td>ball, against the truth</td><td>{:.1} % of {} frames within {} mm, {:.1} % within {} mm</td></tr>",
            t.ball_found_share * 100.0,
            t.ball_frames,
            crate::stats::TRUTH_MATCH_MM,
            t.ball_close_share * 100.0,
            crate::stats::BALL_CLOSE_MM
        );
    }
    format!("<table><tr><th>seen in</th><th>share of {} frames</th></tr>{rows}</table>", v.frames)
}

fn stuck_table(page: &MatchPage) -> String {
    let s = &page.stats.stuck_events;
    let mut out = format!(
        "<p>{} stuck events ({:.1} a minute), {:.2} s to recover on average, {:.0} % recovered.{}</p>",
        s.count,
        s.per_minute,
        s.mean_duration_s,
        s.recovered_share * 100.0,
        s.against_truth.as_ref().map_or(String::new(), |a| format!(" Against the truth's stalls: precision {:.1} %, recall {:.1} %.", a.precision * 100.0, a.recall * 100.0))
    );
    out.push_str(&coach::stuck_summary(page));
    out
}

fn match_section(page: &MatchPage) -> String {
    let s = &page.stats;
    let team = |t: &str| s.teams.get(t).cloned().unwrap_or_default();
    let (h, a) = (team("home"), team("away"));
    let (home, away, neutral) = (page.colour("home"), page.colour("away"), palette::css(palette::NEUTRAL));
    let mut out = String::new();
    let _ = write!(out, r#"<section><h2>{}</h2>"#, esc(&page.name));
    let mut facts = vec![format!("{:.1} s", s.duration_s)];
    if let Some(seed) = page.seed {
        facts.push(format!("seed {seed}"));
    }
    if let Some(r) = &page.recorded {
        facts.push(format!("recorded {r}"));
    }
    facts.push(format!("counted from {}", s.source));
    let _ = write!(
        out,
        r#"<p class="score"><span style="color:{home}">{}</span> {} – {} <span style="color:{away}">{}</span></p><p class="facts">{}</p>"#,
        esc(page.home_strategy.as_deref().unwrap_or("home")),
        page.goals("home"),
        page.goals("away"),
        esc(page.away_strategy.as_deref().unwrap_or("away")),
        esc(&facts.join(" · "))
    );
    let _ = write!(
        out,
        "<table><tr><th></th><th>home</th><th>away</th></tr><tr><td>shots (on goal)</td><td>{} ({})</td><td>{} ({})</td></tr><tr><td>shots a second</td><td>{:.3}</td><td>{:.3}</td></tr><tr><td>possession</td><td>{:.0} %</td><td>{:.0} %</td></tr><tr><td>own goals (into its own net)</td><td>{}</td><td>{}</td></tr></table>",
        h.shots, h.shots_on_goal, a.shots, a.shots_on_goal, h.shots_per_second, a.shots_per_second, h.possession * 100.0, a.possession * 100.0, h.own_goals, a.own_goals
    );
    let _ = write!(out, "<h3>Goals</h3>{}<h3>Goals and shots over time</h3>{}", coach::goal_table(page), coach::event_timeline(page));
    let _ = write!(out, r#"<div class="row"><figure>{}<figcaption>Shots (filled: on goal), each with its shooter's id. Home attacks +x, to the right.</figcaption></figure><figure>{}<figcaption>Where robots were detected stuck.</figcaption></figure></div>"#, shot_map(page), stuck_map(page));
    let _ = write!(out, "<h3>Possession</h3>{}<p class=\"legend\"><span class=\"key\" style=\"background:{home}\"></span>home <span class=\"key\" style=\"background:{away}\"></span>away <span class=\"key\" style=\"background:{neutral}\"></span>nobody</p>", possession_timeline(page));
    out.push_str("<h3>Where each robot was</h3><div class=\"row\">");
    let ours_first = page.positions.iter().filter(|((t, _), _)| t == "home").chain(page.positions.iter().filter(|((t, _), _)| t != "home"));
    for ((team, id), points) in ours_first {
        let _ = write!(out, "<figure>{}<figcaption>{team} {id}</figcaption></figure>", heat_map(&page.stats.field, &cells_of(points), &page.colour(team)));
    }
    if page.positions.is_empty() {
        out.push_str("<p>The log has no tracked positions (/estimator/world).</p>");
    }
    out.push_str("</div>");
    let _ = write!(out, "<h3>Stuck events</h3>{}", stuck_table(page));
    let _ = write!(out, "<h3>Each robot</h3>{}", coach::robot_table(page));
    let _ = write!(out, "<h3>Plans over time</h3>{}", coach::plan_timeline(page));
    let _ = write!(out, "<h3>Plans, share of the match</h3>{}", plan_bars(page));
    let _ = write!(out, "<h3>Vision</h3>{}</section>", vision_table(page));
    out
}

/// The whole page: a summary of every match, then each match.
pub fn html(title: &str, pages: &[MatchPage]) -> String {
    let mut out = format!(
        r#"<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width"><meta http-equiv="Content-Security-Policy" content="default-src 'none'; style-src 'unsafe-inline'; img-src data:"><title>{}</title><style>
body{{font:14px/1.4 system-ui,sans-serif;margin:24px auto;max-width:940px;color:#222}}
h1{{font-size:22px}} h2{{font-size:18px;border-top:1px solid #ccc;padding-top:14px}} h3{{font-size:15px;margin-bottom:4px}}
.score{{font-size:26px;font-weight:600;margin:4px 0}} .facts,figcaption,.legend{{color:#555;font-size:12px}}
table{{border-collapse:collapse;margin:6px 0}} td,th{{border:1px solid #ddd;padding:2px 8px;text-align:left}}
.row{{display:flex;flex-wrap:wrap;gap:10px}} figure{{margin:0}} .key{{display:inline-block;width:10px;height:10px;margin:0 3px 0 8px}}
</style></head><body><h1>{}</h1>"#,
        esc(title),
        esc(title)
    );
    if pages.len() > 1 {
        let (mut won, mut drawn, mut lost) = (0, 0, 0);
        out.push_str("<table><tr><th>match</th><th>home</th><th>away</th><th>score</th></tr>");
        for p in pages {
            let (h, a) = (p.goals("home"), p.goals("away"));
            match h.cmp(&a) {
                std::cmp::Ordering::Greater => won += 1,
                std::cmp::Ordering::Equal => drawn += 1,
                std::cmp::Ordering::Less => lost += 1,
            }
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{h} – {a}</td></tr>",
                esc(&p.name),
                esc(p.home_strategy.as_deref().unwrap_or("?")),
                esc(p.away_strategy.as_deref().unwrap_or("?"))
            );
        }
        let _ = write!(out, "</table><p class=\"score\">home won {won}, drew {drawn}, lost {lost}</p>");
    }
    for p in pages {
        out.push_str(&match_section(p));
    }
    out.push_str("</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_possession_bar_covers_the_match_in_the_holders_colours() {
        let mut page = MatchPage::of_stats("m", MatchStats { duration_s: 10.0, ..MatchStats::default() });
        page.possession = vec![(2.0, "home".to_owned()), (6.0, "away".to_owned())];
        let svg = possession_timeline(&page);
        // Nobody for 2 s, home for 4 s, away for 4 s, of an 880 px bar.
        assert!(svg.contains(r##"width="176.00" height="28" fill="#9a9a9a""##), "{svg}");
        assert!(svg.contains(r##"x="176.00" y="0" width="352.00" height="28" fill="#fad214""##), "{svg}");
        assert!(svg.contains(r##"x="528.00" y="0" width="352.00" height="28" fill="#286efa""##), "{svg}");
        // A home team in blue is drawn blue.
        page.home_colour = TeamColour::Blue;
        let svg = possession_timeline(&page);
        assert!(svg.contains(r##"x="176.00" y="0" width="352.00" height="28" fill="#286efa""##), "{svg}");
    }

    #[test]
    fn the_match_table_has_each_team_s_own_goals() {
        let mut stats = MatchStats::default();
        stats.teams.insert("home".to_owned(), crate::stats::TeamStats { goals: 3, own_goals: 0, ..Default::default() });
        stats.teams.insert("away".to_owned(), crate::stats::TeamStats { goals: 1, own_goals: 2, ..Default::default() });
        let section = match_section(&MatchPage::of_stats("m", stats));
        assert!(section.contains("<tr><td>own goals (into its own net)</td><td>0</td><td>2</td></tr>"), "{section}");
    }

    #[test]
    fn text_from_a_log_is_escaped() {
        assert_eq!(esc(r#"<b>"x" & y</b>"#), "&lt;b&gt;&quot;x&quot; &amp; y&lt;/b&gt;");
    }
}
