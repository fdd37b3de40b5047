//! The stuck detector measured against the simulator's truth: every frame
//! of `/sim/truth` says whether each robot's wheels turn without its body
//! following (`stalled`), and what holds it. Fed one message at a time, in
//! constant memory.
//!
//! Counted in truth frames, for our (home) robots, whose motion stage
//! reports stuck events:
//! * a **stall** is a run of at least [`MIN_STALL_FRAMES`] consecutive
//!   stalled frames of one robot that begins while no recovery of that
//!   robot runs. Shorter runs are bumps, counted apart (`short`): the
//!   detector judges three observed speeds, each a difference the estimator
//!   smooths over about two frames, so a robot held for less than five
//!   frames (150 ms) moves again by itself before the observations can
//!   show it, and a recovery would only throw it back;
//! * a stall is **caught** when STUCK_DETECTED for that robot comes between
//!   its first frame and [`LAG_FRAMES`] after its last;
//! * a detection is **true** when the robot was stalled in one of the
//!   [`LAG_FRAMES`] frames up to it;
//! * **recall** is caught stalls over stalls; **precision** true detections
//!   over detections.
//!
//! A recovery runs from STUCK_DETECTED to RECOVERY_ENDED; stalls that begin
//! inside one are counted apart (`during_recovery`): the recovery is
//! driving that robot, and its detector is off by design.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::msg::v1::{SimTruth, StallCause, Team};

/// The shortest stall the detector is asked to catch, frames: as long as
/// it takes to see one ([`LAG_FRAMES`]).
pub const MIN_STALL_FRAMES: u64 = LAG_FRAMES;
/// How far a detection may trail the stall it answers, frames: the
/// detector's window of 3 frames and 2 frames of the estimator's velocity.
pub const LAG_FRAMES: u64 = 5;

/// The stuck detector against the truth.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StallAccuracy {
    /// Stalls of our robots, as defined above.
    pub stalls: u32,
    pub caught: u32,
    pub recall: f64,
    pub detections: u32,
    pub true_detections: u32,
    pub precision: f64,
    /// Stalls by what held the robot: `wall`, `robot`, `ball`, `slip`.
    pub stalls_by_cause: BTreeMap<String, u32>,
    /// Stalls that began while the robot's recovery ran.
    pub during_recovery: u32,
    /// Runs of stalled frames shorter than [`MIN_STALL_FRAMES`].
    pub short: u32,
    /// Share of our robots' frames spent stalled.
    pub stalled_share: f64,
}

/// One robot's run of stalled frames, while it lasts.
#[derive(Clone, Copy, Debug)]
struct Run {
    first: u64,
    last: u64,
    cause: StallCause,
    in_recovery: bool,
    caught: bool,
}

#[derive(Debug, Default)]
struct RobotStalls {
    run: Option<Run>,
    /// Runs that ended, still open to a late detection.
    ended: Vec<Run>,
    last_stalled: Option<u64>,
    recovering: bool,
}

/// The stall figures, one message at a time.
#[derive(Debug, Default)]
pub struct StallTally {
    /// Truth frames seen; the current frame is `frames - 1`.
    frames: u64,
    robot_frames: u64,
    stalled_frames: u64,
    robots: BTreeMap<u32, RobotStalls>,
    result: StallAccuracy,
}

fn cause_name(cause: StallCause) -> &'static str {
    match cause {
        StallCause::Wall => "wall",
        StallCause::Robot => "robot",
        StallCause::Ball => "ball",
        StallCause::Slip | StallCause::None => "slip",
    }
}

impl StallTally {
    /// Whether the log had truth with stall flags to measure against.
    pub fn has_truth(&self) -> bool {
        self.frames > 0
    }

    fn close(result: &mut StallAccuracy, run: Run) {
        if run.last - run.first + 1 < MIN_STALL_FRAMES {
            result.short += 1;
            return;
        }
        if run.in_recovery {
            result.during_recovery += 1;
            return;
        }
        result.stalls += 1;
        result.caught += u32::from(run.caught);
        *result.stalls_by_cause.entry(cause_name(run.cause).to_owned()).or_default() += 1;
    }

    pub fn truth(&mut self, truth: &SimTruth) {
        let frame = self.frames;
        self.frames += 1;
        for r in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            self.robot_frames += 1;
            let robot = self.robots.entry(r.robot_id).or_default();
            // A run that ended long enough ago can no longer be caught.
            let result = &mut self.result;
            robot.ended.retain(|e| {
                let open = frame <= e.last + LAG_FRAMES;
                if !open {
                    Self::close(result, *e);
                }
                open
            });
            if r.stalled {
                self.stalled_frames += 1;
                robot.last_stalled = Some(frame);
                let cause = StallCause::try_from(r.stall_cause).unwrap_or(StallCause::Slip);
                match &mut robot.run {
                    Some(run) => run.last = frame,
                    None => robot.run = Some(Run { first: frame, last: frame, cause, in_recovery: robot.recovering, caught: false }),
                }
            } else if let Some(run) = robot.run.take() {
                robot.ended.push(run);
            }
        }
    }

    pub fn detected(&mut self, robot_id: u32) {
        let Some(frame) = self.frames.checked_sub(1) else { return };
        self.result.detections += 1;
        let robot = self.robots.entry(robot_id).or_default();
        if robot.last_stalled.is_some_and(|s| frame <= s + LAG_FRAMES) {
            self.result.true_detections += 1;
        }
        for run in robot.run.iter_mut().chain(robot.ended.iter_mut()) {
            run.caught = true;
        }
        robot.recovering = true;
    }

    pub fn recovery_ended(&mut self, robot_id: u32) {
        self.robots.entry(robot_id).or_default().recovering = false;
    }

    pub fn finish(mut self) -> Option<StallAccuracy> {
        if !self.has_truth() {
            return None;
        }
        let mut result = std::mem::take(&mut self.result);
        for robot in self.robots.into_values() {
            for run in robot.ended.into_iter().chain(robot.run) {
                Self::close(&mut result, run);
            }
        }
        let share = |a: u32, b: u32| if b > 0 { f64::from(a) / f64::from(b) } else { 1.0 };
        result.recall = share(result.caught, result.stalls);
        result.precision = share(result.true_detections, result.detections);
        result.stalled_share = if self.robot_frames > 0 { self.stalled_frames as f64 / self.robot_frames as f64 } else { 0.0 };
        Some(result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::TruthRobot;

    fn frame(tally: &mut StallTally, stalled: bool) {
        let cause = if stalled { StallCause::Wall } else { StallCause::None };
        tally.truth(&SimTruth {
            robots: vec![TruthRobot { team: Team::Home as i32, robot_id: 2, stalled, stall_cause: cause as i32, ..TruthRobot::default() }],
            ..SimTruth::default()
        });
    }

    #[test]
    fn a_stall_caught_late_and_a_false_alarm() {
        let mut t = StallTally::default();
        for _ in 0..10 {
            frame(&mut t, false);
        }
        // Stalled for 5 frames; the detector answers 2 frames after it ends.
        for _ in 0..5 {
            frame(&mut t, true);
        }
        frame(&mut t, false);
        frame(&mut t, false);
        t.detected(2);
        for _ in 0..20 {
            frame(&mut t, false);
        }
        t.recovery_ended(2);
        // A detection with no stall anywhere near.
        t.detected(2);
        t.recovery_ended(2);
        let a = t.finish().expect("truth");
        assert_eq!((a.stalls, a.caught, a.detections, a.true_detections), (1, 1, 2, 1));
        assert_eq!(a.recall, 1.0);
        assert_eq!(a.precision, 0.5);
        assert_eq!(a.stalls_by_cause.get("wall"), Some(&1));
        assert!((a.stalled_share - 5.0 / 37.0).abs() < 1e-12);
    }

    #[test]
    fn short_stalls_and_stalls_inside_a_recovery_are_not_asked_for() {
        let mut t = StallTally::default();
        // Two frames: shorter than the detector's window.
        frame(&mut t, true);
        frame(&mut t, true);
        for _ in 0..10 {
            frame(&mut t, false);
        }
        // A stall that begins while a recovery drives the robot.
        t.detected(2);
        for _ in 0..6 {
            frame(&mut t, true);
        }
        t.recovery_ended(2);
        // A stall nobody caught.
        for _ in 0..10 {
            frame(&mut t, false);
        }
        for _ in 0..6 {
            frame(&mut t, true);
        }
        let a = t.finish().expect("truth");
        assert_eq!((a.stalls, a.caught, a.during_recovery, a.short), (1, 0, 1, 1));
        assert_eq!(a.recall, 0.0);
        assert_eq!((a.detections, a.true_detections), (1, 0));
    }

    #[test]
    fn a_log_without_truth_has_no_figures() {
        assert_eq!(StallTally::default().finish(), None);
    }
}
