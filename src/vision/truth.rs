//! Truth vision: a Snapshot built from `/sim/truth`, with every robot seen
//! at its true pose. It measures the pipeline without vision error, and is
//! always named as such in a log's metadata.

use crate::msg::v1::{BallDetection, OpponentDetection, Point2, RobotDetection, SimTruth, Snapshot, Team, TeamColour};
use crate::runtime::{Ctx, Current, Stage, StageError};

/// Snapshot from ground truth for one team.
pub struct TruthVision {
    pub team: Team,
    pub colour: TeamColour,
}

impl Stage for TruthVision {
    type Input = Current<SimTruth>;
    type Output = Snapshot;

    fn step(&mut self, ctx: &Ctx, Current(truth): Current<SimTruth>) -> Result<Snapshot, StageError> {
        let mut robots: Vec<RobotDetection> = truth
            .robots
            .iter()
            .filter(|r| r.team == self.team as i32)
            .map(|r| RobotDetection {
                robot_id: r.robot_id,
                seen: r.pose.is_some(),
                pose: r.pose,
                confidence: 1.0,
                match_error_mm: 0.0,
            })
            .collect();
        robots.sort_by_key(|r| r.robot_id);
        let opponents: Vec<OpponentDetection> = truth
            .robots
            .iter()
            .filter(|r| r.team != self.team as i32)
            .filter_map(|r| r.pose)
            .map(|p| OpponentDetection { position: Some(Point2 { x_mm: p.x_mm, y_mm: p.y_mm }), area_px: 0.0 })
            .collect();
        let ball = truth.ball.and_then(|b| b.position);
        Ok(Snapshot {
            header: ctx.header(),
            robots,
            ball: Some(BallDetection { seen: ball.is_some(), position: ball }),
            expected_opponents: truth.robots.iter().filter(|r| r.team != self.team as i32).count() as u32,
            opponents,
            our_colour: self.colour as i32,
        })
    }
}
