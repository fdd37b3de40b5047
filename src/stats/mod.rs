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
//! * **Goals**: GOAL events when the log has a referee (`/game/events`),
//!   even if it gave none; only a log without one counts the ball crossing
//!   a goal line inside the mouth. `goals_from` says which.
//! * **Own goals**: goals whose last touch was the conceding team's, on a
//!   ball that was not on its way into that team's goal when the touch
//!   began. A touch is a frame in which a robot of a known team is the
//!   nearest within `contact_mm` of the ball; a team's spell at the ball
//!   runs over consecutive frames, and the ball's course into it is the
//!   line through its last two positions before the spell, which meets
//!   the goal line inside the mouth or not. As in football, a deflected
//!   shot that was going in anyway is the shooter's goal. Touches before
//!   the last stoppage do not count; a goal with no known course into the
//!   last touch is no own goal.
//! * **Possession**: a team gains the ball when its nearest robot is within
//!   `possession_near_mm` of it while the other team's nearest is beyond
//!   `possession_far_mm`, and keeps it until the other team gains it
//!   (hysteresis, after TIGERs Mannheim's statistics), until no robot has
//!   been within `possession_far_mm` for `possession_lapse_s`, or until a
//!   stoppage (kick-off, goal, free ball, half start or end). Shares of
//!   time.
//! * **Teams**: robots of no known team shoot for nobody; goals a referee
//!   gave such a team are counted as `unknown`.
//! * **Stuck events**: STUCK_DETECTED on `/motion/events`; duration until
//!   the matching RECOVERY_ENDED; recovered share: recoveries ending with
//!   progress. With `/sim/truth`, the detector's precision and recall
//!   against the truth's stalls (see [`stalls`]).

pub mod diff;
pub mod events;
pub mod files;
pub mod league;
pub mod shards;
pub mod stalls;
pub mod tables;
pub mod tally;
pub mod thesis;
pub mod tournament;
pub mod vision;

use std::collections::BTreeMap;

use serde::Serialize;

pub use tables::summary_table;
pub use tally::{Goal, MatchEvents, MatchTally};
pub use crate::config::Thresholds;
pub use vision::{VisionAccuracy, VisionHealth, BALL_CLOSE_MM, TRUTH_MATCH_MM};
use crate::field::FieldGeometry;
use crate::log::LoggedMsg;

/// One team's numbers.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TeamStats {
    pub goals: u32,
    /// Goals this team put into its own net (see the definition above).
    pub own_goals: u32,
    pub shots: u32,
    pub shots_on_goal: u32,
    pub shots_per_second: f64,
    pub possession: f64,
    /// Shots by robot id (our robots only have ids from vision).
    pub shots_by_robot: BTreeMap<u32, u32>,
    /// Touches by robot id: spells at the ball by the touch rule (the
    /// nearest robot of a known team within `contact_mm`), each counted
    /// once however many frames it lasts.
    pub touches_by_robot: BTreeMap<u32, u32>,
    /// The measures of the thesis's Table 14 (see [`thesis`]).
    pub thesis: thesis::ThesisMeasures,
}

/// Stuck events.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StuckStats {
    pub count: u32,
    pub per_minute: f64,
    pub mean_duration_s: f64,
    pub recovered_share: f64,
    /// The detector against `/sim/truth`'s stall flags, when the log has them.
    pub against_truth: Option<stalls::StallAccuracy>,
}

/// Everything `mi20 stats` reports for one log.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MatchStats {
    pub duration_s: f64,
    /// From ground truth when the log has it, else from vision.
    pub teams: BTreeMap<String, TeamStats>,
    /// Where shots and possession were counted from: `truth`
    /// (`/sim/truth`), else `vision` (`/vision/snapshot`), else `estimator`
    /// (`/estimator/world`), or `none`.
    pub source: String,
    /// Robot and ball positions in the `source`, and how many lay more than
    /// a robot's size off the `field`: many mean the log's field is not the
    /// one it states (or its positions are not in millimetres).
    pub positions: u64,
    pub positions_off_field: u64,
    /// Where goals were counted from: `referee` (GOAL events), or the
    /// `source`'s goal-line crossings (`truth crossings`, `vision crossings`).
    pub goals_from: String,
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
    /// The vision of a replay from vision (`/replay/vision/...` of `mi20
    /// replay --from vision`), against the same camera frames and truth:
    /// what a changed calibration, or a lossy camera codec, costs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replayed_vision: Option<VisionHealth>,
    pub thresholds: Thresholds,
    /// The field the shots and goals were measured against.
    pub field: FieldGeometry,
}

/// The statistics of decoded messages (see [`MatchTally`], which this
/// feeds one message at a time).
pub fn compute(messages: &[LoggedMsg], field: &FieldGeometry, th: &Thresholds) -> MatchStats {
    let mut tally = MatchTally::new(*field, *th);
    for m in messages {
        tally.push(m);
    }
    tally.finish().0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_the_documented_ones() {
        let th = Thresholds::default();
        assert!((th.contact_mm - (37.5 + 21.35 + 10.0)).abs() < 1e-9);
        assert_eq!(th.shot_speed_mm_s, 1000.0);
        assert_eq!(th.validate(), Ok(()));
        let loose = Thresholds { placed_speed_mm_s: 900.0, ..th };
        assert!(loose.validate().is_err_and(|e| e.contains("placed_speed_mm_s")));
    }
}
