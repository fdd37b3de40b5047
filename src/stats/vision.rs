//! How well vision saw: detection rates, dropped frames and latency from
//! the log itself, and, when the log holds `/sim/truth`, accuracy against
//! the truth of the moment each image was exposed. Fed one message at a
//! time; holds only the last few seconds of truth.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::msg::v1::{Blobs, CameraFrame, Point2, SimTruth, Snapshot, Team};

/// Blobs inside the field mask that vision dropped, by reason, summed over
/// the `/vision/blobs` messages of a log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RejectedBlobs {
    pub too_small: u32,
    pub too_large: u32,
    /// Of a class that no patch and no ball has.
    pub unused_class: u32,
}

/// How well vision saw.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VisionHealth {
    pub frames: u64,
    pub detection_rate_by_robot: BTreeMap<u32, f64>,
    pub ball_detection_rate: f64,
    pub frames_dropped: u64,
    pub mean_latency_ms: f64,
    /// Opponents reported per frame, on average.
    pub mean_opponents: f64,
    /// The opponents the vision description expects (from `/vision/blobs`;
    /// `None` in a log without it).
    pub expected_opponents: Option<u32>,
    /// Share of frames that reported exactly the expected opponents.
    pub expected_opponents_share: Option<f64>,
    /// Blobs inside the field mask vision dropped, by reason, over the log.
    pub rejected_blobs: Option<RejectedBlobs>,
    /// Frames in which vision had no picture to read (an H.264 stream
    /// before a keyframe; `/vision/blobs`' `no_picture`).
    pub frames_without_picture: u64,
    /// Against `/sim/truth`, when the log has it.
    pub against_truth: Option<VisionAccuracy>,
}

/// Vision measured against ground truth, frame by frame: the truth of the
/// moment the image was exposed (log time minus the camera latency).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VisionAccuracy {
    /// Our robots' truth poses compared.
    pub robot_frames: u64,
    /// Share of them that vision reported with the right id within
    /// `TRUTH_MATCH_MM` of the truth.
    pub identified_share: f64,
    /// Reports of an id more than `TRUTH_MATCH_MM` away from that robot's
    /// truth (a wrong identity or a bad fit).
    pub misplaced: u64,
    pub ball_frames: u64,
    /// Frames whose truth had the ball beyond the walls and goals, where
    /// no camera framed on the field looks; not among `ball_frames`.
    pub ball_off_field_frames: u64,
    /// Share of frames in which vision found the ball within `TRUTH_MATCH_MM`.
    pub ball_found_share: f64,
    /// Share of frames in which vision found the ball within
    /// `BALL_CLOSE_MM`: half a ball, the measure a lossy camera codec is
    /// held to.
    pub ball_close_share: f64,
}

/// How close a detection must be to the truth to count as right, mm.
pub const TRUTH_MATCH_MM: f64 = 40.0;

/// The closer measure of the ball, mm (see [`VisionAccuracy::ball_close_share`]).
pub const BALL_CLOSE_MM: f64 = 20.0;

/// How far back the truth is kept for a snapshot to be compared with: a
/// camera latency longer than this finds no truth, and that frame is not
/// compared.
pub const MAX_CAMERA_LATENCY_NS: u64 = 5_000_000_000;

/// Vision's figures, one message at a time.
#[derive(Debug, Default)]
pub struct VisionTally {
    frames: u64,
    seen_by_robot: BTreeMap<u32, u64>,
    ball_seen: u64,
    frames_dropped: u64,
    latency_sum_ns: u64,
    camera_frames: u64,
    /// Truth by log time, for the last [`MAX_CAMERA_LATENCY_NS`].
    truth_at: BTreeMap<u64, SimTruth>,
    /// The camera frame's latency at the current log time, and the snapshot
    /// of that time, compared once the time moves on (a camera frame and
    /// its snapshot share a log time, in either order).
    latency_now: Option<(u64, u64)>,
    pending: Option<(u64, Snapshot)>,
    accuracy: VisionAccuracy,
    identified: u64,
    ball_found: u64,
    ball_close: u64,
    opponents: u64,
    /// Opponents reported at each snapshot's log time, to compare with the
    /// expectation of the blobs message of the same time.
    opponents_now: Option<(u64, u32)>,
    expected: Option<u32>,
    frames_as_expected: u64,
    expected_now: Option<(u64, u32)>,
    blob_frames: u64,
    rejected: RejectedBlobs,
    without_picture: u64,
    /// The field whose walls a truth ball must be inside to be compared.
    field: crate::field::FieldGeometry,
}

impl VisionTally {
    /// A tally on `field`: the truth's ball beyond its walls and goals (the
    /// simulator has let it through a wall) is counted apart.
    pub fn on(field: &crate::field::FieldGeometry) -> VisionTally {
        VisionTally { field: *field, ..VisionTally::default() }
    }

    /// Call with every message's log time first, so a pending snapshot is
    /// compared once its time has passed.
    pub fn advance(&mut self, t_ns: u64) {
        if self.pending.as_ref().is_some_and(|(t, _)| *t < t_ns) {
            self.compare_pending();
        }
    }

    pub fn snapshot(&mut self, t_ns: u64, s: &Snapshot) {
        self.frames += 1;
        for r in &s.robots {
            *self.seen_by_robot.entry(r.robot_id).or_default() += u64::from(r.seen);
        }
        self.ball_seen += u64::from(s.ball.is_some_and(|b| b.seen && b.position.is_some()));
        self.opponents += s.opponents.len() as u64;
        self.opponents_now = Some((t_ns, s.opponents.len() as u32));
        self.match_expected();
        self.compare_pending();
        self.pending = Some((t_ns, s.clone()));
    }

    /// A frame's blobs message: what vision dropped and how many opponents
    /// it expects. Its snapshot has the same log time, in either order.
    pub fn blobs(&mut self, t_ns: u64, b: &Blobs) {
        self.blob_frames += 1;
        self.rejected.too_small += b.rejected_small;
        self.rejected.too_large += b.rejected_large;
        self.rejected.unused_class += b.rejected_unused_class;
        self.without_picture += u64::from(!b.no_picture.is_empty());
        if b.expected_opponents > 0 {
            self.expected = Some(b.expected_opponents);
            self.expected_now = Some((t_ns, b.expected_opponents));
            self.match_expected();
        }
    }

    /// Count the frame as expected when its snapshot and blobs have both
    /// arrived.
    fn match_expected(&mut self) {
        if let (Some((ts, n)), Some((tb, e))) = (self.opponents_now, self.expected_now)
            && ts == tb
        {
            self.frames_as_expected += u64::from(n == e);
            self.opponents_now = None;
            self.expected_now = None;
        }
    }

    pub fn camera(&mut self, t_ns: u64, f: &CameraFrame) {
        self.frames_dropped += u64::from(f.dropped_frames);
        self.latency_sum_ns += f.capture_latency_ns;
        self.camera_frames += 1;
        self.latency_now = Some((t_ns, f.capture_latency_ns));
    }

    pub fn truth(&mut self, t_ns: u64, t: &SimTruth) {
        self.truth_at.insert(t_ns, t.clone());
        let keep_from = t_ns.saturating_sub(MAX_CAMERA_LATENCY_NS);
        while self.truth_at.first_key_value().is_some_and(|(t, _)| *t < keep_from) {
            self.truth_at.pop_first();
        }
    }

    /// Compare the pending snapshot with the truth of its exposure.
    fn compare_pending(&mut self) {
        let Some((t_ns, s)) = self.pending.take() else { return };
        let latency = self.latency_now.filter(|(t, _)| *t == t_ns).map_or(0, |(_, l)| l);
        let Some(truth) = self.truth_at.get(&t_ns.saturating_sub(latency)) else { return };
        let within = |mm: f64, x: f64, y: f64, p: Option<Point2>| p.is_some_and(|p| (p.x_mm - x).hypot(p.y_mm - y) <= mm);
        let near = |x: f64, y: f64, p: Option<Point2>| within(TRUTH_MATCH_MM, x, y, p);
        for r in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            let Some(p) = r.pose else { continue };
            self.accuracy.robot_frames += 1;
            let seen = s.robots.iter().find(|d| d.robot_id == r.robot_id && d.seen);
            let at = seen.and_then(|d| d.pose).map(|q| Point2 { x_mm: q.x_mm, y_mm: q.y_mm });
            if near(p.x_mm, p.y_mm, at) {
                self.identified += 1;
            } else if at.is_some() {
                self.accuracy.misplaced += 1;
            }
        }
        if let Some(b) = truth.ball.as_ref().and_then(|b| b.position) {
            if !self.field.inside_walls((b.x_mm, b.y_mm)) {
                self.accuracy.ball_off_field_frames += 1;
                return;
            }
            self.accuracy.ball_frames += 1;
            let found = s.ball.as_ref().filter(|d| d.seen).and_then(|d| d.position);
            self.ball_found += u64::from(near(b.x_mm, b.y_mm, found));
            self.ball_close += u64::from(within(BALL_CLOSE_MM, b.x_mm, b.y_mm, found));
        }
    }

    /// The figures, or `None` when the log has no snapshots.
    pub fn finish(mut self) -> Option<VisionHealth> {
        self.compare_pending();
        if self.frames == 0 {
            return None;
        }
        let mut a = self.accuracy;
        a.identified_share = self.identified as f64 / a.robot_frames.max(1) as f64;
        a.ball_found_share = self.ball_found as f64 / a.ball_frames.max(1) as f64;
        a.ball_close_share = self.ball_close as f64 / a.ball_frames.max(1) as f64;
        let frames = self.frames as f64;
        Some(VisionHealth {
            frames: self.frames,
            detection_rate_by_robot: self.seen_by_robot.into_iter().map(|(id, n)| (id, n as f64 / frames)).collect(),
            ball_detection_rate: self.ball_seen as f64 / frames,
            frames_dropped: self.frames_dropped,
            mean_latency_ms: if self.camera_frames > 0 { self.latency_sum_ns as f64 / self.camera_frames as f64 * 1e-6 } else { 0.0 },
            mean_opponents: self.opponents as f64 / frames,
            expected_opponents: self.expected,
            expected_opponents_share: self.expected.map(|_| self.frames_as_expected as f64 / frames),
            rejected_blobs: (self.blob_frames > 0).then_some(self.rejected),
            frames_without_picture: self.without_picture,
            // Robot frames are counted only against a truth found.
            against_truth: (a.robot_frames > 0).then_some(a),
        })
    }
}
