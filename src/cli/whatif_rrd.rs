//! `whatif.rrd`: the forks of a what-if over the recorded match, in Rerun.
//! The field, the recorded ball from three seconds before the fork to the
//! end of the longest fork (orange), and every fork's ball from the fork on
//! as a ghost trajectory: the changed forks in the first category colour,
//! their recorded twins in grey. Everything is static, so the picture is
//! whole at any time.

use std::path::Path;

use anyhow::Context as _;
use rerun::{Color, LineStrips2D, Points2D};

use crate::log::{Filter, LogFile};
use crate::msg::{Msg, Topic};
use crate::palette::{CATEGORIES, NEUTRAL, ORANGE};
use crate::viz::screen;
use crate::whatif::{Fork, LoggedPath, Outcome};

/// How far before the fork the recorded ball is drawn.
const BEFORE_NS: u64 = 3_000_000_000;

/// The recorded ball between `from_ns` and `to_ns`: the truth's where the
/// log has it, else the estimator's.
pub fn recorded_ball(log: &LogFile, from_ns: u64, to_ns: u64) -> anyhow::Result<Vec<(f64, f64)>> {
    Ok(recorded_path(log, from_ns, to_ns)?.ball)
}

/// The recorded ball and our robots between `from_ns` and `to_ns`, a frame
/// at a time: the truth's where the log has it, else the estimator's
/// (what vision observed).
pub fn recorded_path(log: &LogFile, from_ns: u64, to_ns: u64) -> anyhow::Result<LoggedPath> {
    let filter = Filter { start_ns: Some(from_ns), end_ns: Some(to_ns), ..Filter::topics(&[Topic::SimTruth, Topic::EstimatorWorld]) };
    let (mut truth, mut world) = (LoggedPath::default(), LoggedPath::default());
    let lost = crate::msg::v1::TrackStatus::Lost as i32;
    for m in log.stream(&filter) {
        match m?.msg {
            Msg::SimTruth(t) => {
                truth.ball.extend(t.ball.and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm)));
                truth.ours.push(crate::whatif::our_poses(&t));
            }
            Msg::WorldData(w) => {
                world.ball.extend(w.ball.and_then(|b| b.observed).map(|p| (p.x_mm, p.y_mm)));
                world.ours.push(w.robots.iter().filter(|r| r.status != lost).filter_map(|r| r.observed.map(|p| (r.robot_id, p.x_mm, p.y_mm))).collect());
            }
            _ => {}
        }
    }
    Ok(if truth.ours.is_empty() { world } else { truth })
}

pub fn write(path: &Path, log: &LogFile, fork: &Fork, at_ns: u64, outcomes: &[Outcome], dir: &Path, force: super::output::ForceArg) -> anyhow::Result<()> {
    let longest = outcomes.iter().map(|o| o.played_s).fold(0.0, f64::max);
    let recorded = recorded_ball(log, at_ns.saturating_sub(BEFORE_NS), at_ns + (longest * 1e9) as u64 + 1)?;
    let out = super::output::Output::create(path, &[], force)?;
    let rec = rerun::RecordingStreamBuilder::new(super::rerun::APP_ID)
        .recording_id(format!("mi20-whatif-{}", dir.display()))
        .with_default_blueprint(crate::viz::blueprint())
        .save(out.partial())
        .with_context(|| format!("{}: cannot write the .rrd file", path.display()))?;
    crate::viz::log_static(&rec, &crate::field::FieldGeometry::MIROSOT).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let ghosts: Vec<Ghost> = outcomes.iter().map(|o| Ghost { changed: o.changed, seed: o.seed, path: o.ball_path.clone() }).collect();
    draw(&rec, &recorded, (fork.state.ball.x_mm, fork.state.ball.y_mm), at_ns, &ghosts).with_context(|| path.display().to_string())?;
    rec.flush_blocking().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    drop(rec);
    out.commit()?;
    Ok(())
}

/// One fork's ball from the fork on.
pub struct Ghost {
    pub changed: bool,
    pub seed: u64,
    pub path: Vec<(f64, f64)>,
}

/// Draw the recorded ball (orange), the fork's point and every fork's
/// ball as a ghost trajectory from it, static.
pub fn draw(rec: &rerun::RecordingStream, recorded: &[(f64, f64)], start: (f64, f64), at_ns: u64, ghosts: &[Ghost]) -> Result<(), rerun::RecordingStreamError> {
    if !recorded.is_empty() {
        rec.log_static("field/whatif/recorded/ball", &LineStrips2D::new([recorded.iter().copied().map(|(x, y)| screen(x, y))]).with_colors([Color::from_u32(ORANGE)]).with_radii([6.0]))?;
    }
    rec.log_static("field/whatif/fork", &Points2D::new([screen(start.0, start.1)]).with_colors([Color::from_u32(ORANGE)]).with_radii([25.0]).with_labels([format!("fork at {:.2} s", at_ns as f64 * 1e-9)]))?;
    for g in ghosts {
        let (side, colour) = if g.changed { ("changed", CATEGORIES[0]) } else { ("recorded", NEUTRAL) };
        let strip: Vec<[f32; 2]> = std::iter::once(start).chain(g.path.iter().copied()).map(|(x, y)| screen(x, y)).collect();
        let entity = format!("field/whatif/{side}/seed{}/ball", g.seed);
        rec.log_static(entity, &LineStrips2D::new([strip]).with_colors([Color::from_u32(colour)]).with_radii([3.0]).with_labels([format!("{side} seed {}", g.seed)]))?;
    }
    Ok(())
}

/// A what-if's folder as `view` reads it: `whatif.json`, the recorded log
/// it names and every fork's log beside it.
pub struct Folder {
    /// The recorded log, where it is found.
    pub log: Option<std::path::PathBuf>,
    /// As `whatif.json` names it.
    pub log_named: String,
    pub at_ns: u64,
    pub start: (f64, f64),
    pub ghosts: Vec<Ghost>,
}

#[derive(serde::Deserialize)]
struct Index {
    log: String,
    at_s: f64,
    forks: Vec<IndexEntry>,
}

#[derive(serde::Deserialize)]
struct IndexEntry {
    log: Option<String>,
    seed: u64,
    changed: bool,
}

/// The what-if of folder `dir`: `None` when it holds no `whatif.json`.
/// Each fork's ball is read from its own log's truth.
pub fn folder(dir: &Path) -> anyhow::Result<Option<Folder>> {
    let index_path = dir.join("whatif.json");
    if !index_path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&index_path).with_context(|| format!("{}: cannot read", index_path.display()))?;
    let index: Index = serde_json::from_str(&text).with_context(|| format!("{}: not a what-if's index", index_path.display()))?;
    let at_ns = (index.at_s * 1e9).round() as u64;
    let mut ghosts = Vec::new();
    let mut start = None;
    for entry in &index.forks {
        let Some(name) = &entry.log else { continue };
        let path = dir.join(name);
        let log = LogFile::open(&path).with_context(|| format!("{}: the fork {name} it lists", index_path.display()))?;
        let mut path = recorded_ball(&log, at_ns + 1, u64::MAX)?;
        if start.is_none() {
            start = path.first().copied();
        }
        path.shrink_to_fit();
        ghosts.push(Ghost { changed: entry.changed, seed: entry.seed, path });
    }
    // The recorded log as the what-if was given it, else beside the folder.
    let named = Path::new(&index.log);
    let log = [named.to_path_buf(), dir.join(named.file_name().unwrap_or_default()), dir.parent().unwrap_or(dir).join(named.file_name().unwrap_or_default())]
        .into_iter()
        .find(|p| p.is_file());
    Ok(Some(Folder { log, log_named: index.log, at_ns, start: start.unwrap_or_default(), ghosts }))
}
