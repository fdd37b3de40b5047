//! The opponent as a simulated world plays it: a team that sees the truth
//! from its own side and answers with radio packets. The world plays it but
//! does not build it: the pipeline assembles it from our own stages.

use crate::msg::v1::{Point2, Pose2, RadioPacket, SimTruth, Team, Velocity2};
use crate::runtime::{Ctx, StageError};

/// The away team's pipeline: this frame's truth as the away team sees it
/// ([`mirror`]) in, the radio packet for its robots out. The world plays it
/// but does not build it: the pipeline assembles it from the registry, so the
/// opponent runs our own stages through one [`crate::runtime::Runner`].
pub trait Opponent: Send {
    fn step(&mut self, ctx: &Ctx, mirrored: &SimTruth) -> Result<RadioPacket, StageError>;
}

/// Builds the opponent afresh, for a new world and for every reset.
pub type OpponentFactory = std::sync::Arc<dyn Fn() -> Result<Box<dyn Opponent>, StageError> + Send + Sync>;

/// The truth as the away team sees it: teams swapped and the field turned
/// half a turn, so the away team attacks +x.
pub fn mirror(truth: &SimTruth) -> SimTruth {
    let swap = |t: i32| Team::try_from(t).unwrap_or(Team::Unspecified).other() as i32;
    let mut m = truth.clone();
    for r in &mut m.robots {
        r.team = swap(r.team);
        if let Some(p) = &mut r.pose {
            *p = Pose2 { x_mm: -p.x_mm, y_mm: -p.y_mm, theta_rad: crate::geom::wrap_angle(p.theta_rad + std::f64::consts::PI) };
        }
        if let Some(v) = &mut r.velocity {
            *v = Velocity2 { vx_mm_s: -v.vx_mm_s, vy_mm_s: -v.vy_mm_s };
        }
    }
    if let Some(b) = &mut m.ball {
        b.position = b.position.map(|p| Point2 { x_mm: -p.x_mm, y_mm: -p.y_mm });
        b.velocity = b.velocity.map(|v| Velocity2 { vx_mm_s: -v.vx_mm_s, vy_mm_s: -v.vy_mm_s });
    }
    m
}
