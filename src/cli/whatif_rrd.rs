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
use crate::whatif::{Fork, Outcome};

/// How far before the fork the recorded ball is drawn.
const BEFORE_NS: u64 = 3_000_000_000;

/// The recorded ball between `from_ns` and `to_ns`: the truth's where the
/// log has it, else the estimator's.
pub fn recorded_ball(log: &LogFile, from_ns: u64, to_ns: u64) -> anyhow::Result<Vec<(f64, f64)>> {
    let filter = Filter { start_ns: Some(from_ns), end_ns: Some(to_ns), ..Filter::topics(&[Topic::SimTruth, Topic::EstimatorWorld]) };
    let (mut truth, mut world) = (Vec::new(), Vec::new());
    for m in log.stream(&filter) {
        match m?.msg {
            Msg::SimTruth(t) => truth.extend(t.ball.and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm))),
            Msg::WorldData(w) => world.extend(w.ball.and_then(|b| b.observed).map(|p| (p.x_mm, p.y_mm))),
            _ => {}
        }
    }
    Ok(if truth.is_empty() { world } else { truth })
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
    let rr = |e: rerun::RecordingStreamError| anyhow::anyhow!("{}: {e}", path.display());
    crate::viz::log_static(&rec, &crate::field::FieldGeometry::MIROSOT).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    rec.log_static("field/whatif/recorded/ball", &LineStrips2D::new([recorded.iter().copied().map(|(x, y)| screen(x, y))]).with_colors([Color::from_u32(ORANGE)]).with_radii([6.0]))
        .map_err(rr)?;
    let start = (fork.state.ball.x_mm, fork.state.ball.y_mm);
    rec.log_static("field/whatif/fork", &Points2D::new([screen(start.0, start.1)]).with_colors([Color::from_u32(ORANGE)]).with_radii([25.0]).with_labels([format!("fork at {:.2} s", at_ns as f64 * 1e-9)]))
        .map_err(rr)?;
    for o in outcomes {
        let (side, colour) = if o.changed { ("changed", CATEGORIES[0]) } else { ("recorded", NEUTRAL) };
        let strip: Vec<[f32; 2]> = std::iter::once(start).chain(o.ball_path.iter().copied()).map(|(x, y)| screen(x, y)).collect();
        let entity = format!("field/whatif/{side}/seed{}/ball", o.seed);
        rec.log_static(entity, &LineStrips2D::new([strip]).with_colors([Color::from_u32(colour)]).with_radii([3.0]).with_labels([format!("{side} seed {}", o.seed)]))
            .map_err(rr)?;
    }
    rec.flush_blocking().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    drop(rec);
    out.commit()?;
    Ok(())
}
