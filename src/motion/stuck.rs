//! Stuck detection and recovery (thesis A.4).
//!
//! The thesis's rule: when the last `window` observed speeds are all below
//! `ratio` of the commands sent one dead time earlier, the robot is stuck;
//! recovery then drives it, for `recovery_frames`, the other way at
//! `recovery_speed` while turning at `recovery_turn`. Whether the recovery
//! restored progress is judged one dead time plus a window after it ends.
//!
//! mi20 compares each observed speed with the speed the commands should
//! have given by then, not with the command itself. The detector models the
//! robot as the estimator does: each command acts `dead_time_ms` after it
//! was sent (to the millisecond, not the nearest frame), the wheels ramp
//! towards it within `acceleration_mm_s2`, and the speed is observed as the
//! estimator observes it: the mean over the last frame, smoothed with the
//! estimator's weight. Measured against the simulator's stall flags, the
//! thesis's comparison raised three false alarms in five (precision 60 %
//! on a 10-minute match): a robot whose command stepped up was still
//! ramping, or its dead time was 3.3 frames and not 3, when the window
//! judged it. The model's expectation rises as the real robot does, and a
//! reversal passes through zero, below `min_command_mm_s`, so neither is a
//! stall.
//!
//! One more guard: a robot whose observed speed rose across the window by
//! more than `accelerating_ratio` of the expectation is answering its
//! commands, only slower than modelled. A stalled robot does not speed up.

use std::collections::VecDeque;

/// What an observed speed is compared with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Expectation {
    /// The thesis's rule: the command sent `dead_time_frames` earlier.
    /// What logs recorded before the model ran with, so their replays
    /// rebuild what ran.
    Command,
    /// The speed the robot model expects by now (the default).
    Model,
}

/// Logs whose run configuration does not say ran the thesis's rule.
fn recorded_before_the_model() -> Expectation {
    Expectation::Command
}

/// Thresholds (thesis values by default) and the robot model.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct StuckConfig {
    /// What observed speeds are compared with.
    #[serde(default = "recorded_before_the_model")]
    pub expectation: Expectation,
    /// Dead time in whole frames: how long a recovery's outcome waits to
    /// be judged (the run configuration sets it from the timing).
    pub dead_time_frames: usize,
    /// The dead time the model applies to each command, ms (the run
    /// configuration's).
    pub dead_time_ms: f64,
    /// Time between frames, ms (the run configuration's).
    pub frame_period_ms: f64,
    /// Wheel acceleration the model assumes, mm/s² (the estimator's, which
    /// `mi20 calibrate dead-time` fits).
    pub acceleration_mm_s2: f64,
    /// Weight of the newest frame in the observed speeds (the estimator's
    /// smoothing).
    pub smoothing: f64,
    /// Consecutive observations that must all fall short.
    pub window: usize,
    /// Share of the expected speed an observation must reach to count as moving.
    pub ratio: f64,
    /// Expected speeds slower than this never count (a robot told to
    /// stand still is not stuck), mm/s.
    pub min_command_mm_s: f64,
    /// A robot whose speed rose by this share of the expected speed across
    /// the window is accelerating, not stuck.
    pub accelerating_ratio: f64,
    pub recovery_frames: u32,
    pub recovery_speed_mm_s: f64,
    pub recovery_turn_rad_s: f64,
}

impl Default for StuckConfig {
    fn default() -> Self {
        StuckConfig {
            expectation: Expectation::Model,
            dead_time_frames: 3,
            dead_time_ms: 99.0,
            frame_period_ms: 30.0,
            acceleration_mm_s2: 20_000.0,
            smoothing: 0.5,
            window: 3,
            ratio: 0.7,
            min_command_mm_s: 100.0,
            accelerating_ratio: 0.3,
            recovery_frames: 13,
            recovery_speed_mm_s: 800.0,
            recovery_turn_rad_s: 5.5,
        }
    }
}

impl StuckConfig {
    /// Refuse settings the model cannot run with.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [("frame_period_ms", self.frame_period_ms), ("acceleration_mm_s2", self.acceleration_mm_s2)];
        for (name, v) in positive {
            if !(v > 0.0) {
                return Err(format!("motion.stuck.{name} must be positive, got {v}"));
            }
        }
        if !(self.dead_time_ms.is_finite() && self.dead_time_ms >= 0.0) {
            return Err(format!("motion.stuck.dead_time_ms must be zero or more, got {}", self.dead_time_ms));
        }
        if !(self.smoothing > 0.0 && self.smoothing <= 1.0) {
            return Err(format!("motion.stuck.smoothing must be in (0, 1], got {}", self.smoothing));
        }
        if self.window == 0 {
            return Err("motion.stuck.window must be at least 1".to_owned());
        }
        Ok(())
    }

    /// Frames of commands kept: those that can still act, and those the
    /// thesis's rule compares with.
    fn commands_kept(&self) -> usize {
        ((self.dead_time_ms / self.frame_period_ms).ceil() as usize + 2).max(self.window + self.dead_time_frames + 1)
    }
}

/// What the detector says about one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StuckEvent {
    /// Stuck was detected; the last observed speed and the speed the
    /// commands should have given.
    Detected { observed_mm_s: f64, expected_mm_s: f64 },
    RecoveryStarted,
    /// The recovery's outcome, judged after it ended.
    RecoveryEnded { progress: bool },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Watching,
    Recovering { frames_left: u32, speed_mm_s: f64, turn_rad_s: f64 },
    /// Recovery is over; wait to judge it.
    Judging { frames_left: u32 },
}

/// Sub-steps of a frame in the model's ramp.
const MODEL_STEPS: usize = 6;

/// One robot's stuck detector.
#[derive(Clone, Debug)]
pub struct StuckDetector {
    cfg: StuckConfig,
    /// Commands sent, newest last, up to the previous frame.
    sent: VecDeque<f64>,
    /// The modelled wheel speed now, and the modelled observation.
    wheels_mm_s: f64,
    modelled: f64,
    /// Observed and expected speeds, newest last.
    observed: VecDeque<f64>,
    expected: VecDeque<f64>,
    phase: Phase,
}

impl StuckDetector {
    pub fn new(cfg: StuckConfig) -> StuckDetector {
        StuckDetector {
            cfg,
            sent: VecDeque::new(),
            wheels_mm_s: 0.0,
            modelled: 0.0,
            observed: VecDeque::new(),
            expected: VecDeque::new(),
            phase: Phase::Watching,
        }
    }

    /// Whether a recovery manoeuvre is driving the robot now.
    pub fn recovering(&self) -> bool {
        matches!(self.phase, Phase::Recovering { .. })
    }

    /// Run the model over the frame that just ended: the command acting at
    /// each sub-step is the newest one sent at least a dead time before it.
    fn expect(&mut self) -> f64 {
        let (period, dead) = (self.cfg.frame_period_ms, self.cfg.dead_time_ms);
        let h = period / MODEL_STEPS as f64;
        let dv = self.cfg.acceleration_mm_s2 * h * 1e-3;
        let n = self.sent.len();
        let mut sum = 0.0;
        for step in 1..=MODEL_STEPS {
            // Time of this sub-step, ms, counted back from now; the command
            // sent `k` frames before the previous one went out k + 1 frames ago.
            let ago = period - step as f64 * h;
            let age_frames = ((ago + dead) / period - 1.0).ceil().max(0.0) as usize;
            let target = if age_frames < n { self.sent[n - 1 - age_frames] } else { 0.0 };
            self.wheels_mm_s += (target - self.wheels_mm_s).clamp(-dv, dv);
            sum += self.wheels_mm_s;
        }
        let a = self.cfg.smoothing;
        self.modelled = a * sum / MODEL_STEPS as f64 + (1.0 - a) * self.modelled;
        self.modelled
    }

    fn short_of_expectation(&self) -> Option<(f64, f64)> {
        match self.cfg.expectation {
            Expectation::Model => self.short_of_model(),
            Expectation::Command => self.short_of_commands(),
        }
    }

    /// The thesis's rule, with mi20's two refinements of before the model:
    /// the commands the window answers, and the one before them, point the
    /// same way, and a robot whose speed rose across the window by more
    /// than `accelerating_ratio` of the command is not stuck.
    fn short_of_commands(&self) -> Option<(f64, f64)> {
        // `sent` holds commands up to the previous frame, `observed` up to
        // this one. The observation k frames back answers the command sent
        // d frames before it, which is k + d - 1 entries from the end of `sent`.
        let (w, d) = (self.cfg.window, self.cfg.dead_time_frames.max(1));
        let n = self.observed.len();
        if n < w || self.sent.len() < w + d {
            return None;
        }
        let before = self.sent[self.sent.len() - w - d];
        let direction = self.sent[self.sent.len() - d].signum();
        if before.signum() != direction {
            return None;
        }
        let gained = (self.observed[n - 1] - self.observed[n - w]) * direction;
        if gained > self.cfg.accelerating_ratio * self.sent[self.sent.len() - d].abs() {
            return None;
        }
        for k in 0..w {
            let (observed, commanded) = (self.observed[n - 1 - k], self.sent[self.sent.len() - k - d]);
            if commanded.abs() < self.cfg.min_command_mm_s || commanded.signum() != direction || observed.abs() >= self.cfg.ratio * commanded.abs() {
                return None;
            }
        }
        Some((self.observed[n - 1], self.sent[self.sent.len() - d]))
    }

    fn short_of_model(&self) -> Option<(f64, f64)> {
        let w = self.cfg.window;
        let n = self.observed.len();
        if n < w || self.expected.len() < w {
            return None;
        }
        let direction = self.expected[n - 1].signum();
        let gained = (self.observed[n - 1] - self.observed[n - w]) * direction;
        if gained > self.cfg.accelerating_ratio * self.expected[n - 1].abs() {
            return None;
        }
        for k in 0..w {
            let (observed, expected) = (self.observed[n - 1 - k], self.expected[n - 1 - k]);
            if expected.abs() < self.cfg.min_command_mm_s || expected.signum() != direction || observed * direction >= self.cfg.ratio * expected.abs() {
                return None;
            }
        }
        Some((self.observed[n - 1], self.expected[n - 1]))
    }

    /// Feed this frame's observed speed and decide. `desired_mm_s` is what
    /// the controller wants to send; the result is the speed and turn rate to
    /// send instead when a recovery is running.
    pub fn step(&mut self, observed_mm_s: f64, desired_mm_s: f64) -> (Option<(f64, f64)>, Vec<StuckEvent>) {
        let mut events = Vec::new();
        let expected = self.expect();
        let keep = self.cfg.window + self.cfg.dead_time_frames + 1;
        for (queue, value) in [(&mut self.observed, observed_mm_s), (&mut self.expected, expected)] {
            queue.push_back(value);
            while queue.len() > keep {
                queue.pop_front();
            }
        }
        let override_twist = match self.phase {
            Phase::Watching => match self.short_of_expectation() {
                Some((observed, expected)) => {
                    events.push(StuckEvent::Detected { observed_mm_s: observed, expected_mm_s: expected });
                    events.push(StuckEvent::RecoveryStarted);
                    // Turn back when it was driving forwards, forwards when backwards.
                    let back = -expected.signum();
                    let speed = back * self.cfg.recovery_speed_mm_s;
                    let turn = self.cfg.recovery_turn_rad_s;
                    self.phase = Phase::Recovering { frames_left: self.cfg.recovery_frames - 1, speed_mm_s: speed, turn_rad_s: turn };
                    Some((speed, turn))
                }
                None => None,
            },
            Phase::Recovering { frames_left, speed_mm_s, turn_rad_s } => {
                self.phase = if frames_left <= 1 {
                    Phase::Judging { frames_left: (self.cfg.dead_time_frames + self.cfg.window) as u32 }
                } else {
                    Phase::Recovering { frames_left: frames_left - 1, speed_mm_s, turn_rad_s }
                };
                Some((speed_mm_s, turn_rad_s))
            }
            Phase::Judging { frames_left } => {
                if frames_left <= 1 {
                    // Progress: the robot now moves as it is told (or is told to stand still).
                    let progress = self.short_of_expectation().is_none();
                    events.push(StuckEvent::RecoveryEnded { progress });
                    self.phase = Phase::Watching;
                } else {
                    self.phase = Phase::Judging { frames_left: frames_left - 1 };
                }
                None
            }
        };
        let sent = override_twist.map_or(desired_mm_s, |(v, _)| v);
        self.sent.push_back(sent);
        while self.sent.len() > self.cfg.commands_kept() {
            self.sent.pop_front();
        }
        (override_twist, events)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot as the detector sees it, simulated apart from the detector's
    /// model: each command acts after `dead_ms`, the wheels ramp at
    /// `accel`, the body follows unless `blocked` says it cannot, and the
    /// speed is observed as the estimator observes it (the mean over the
    /// frame, smoothed by half).
    struct Robot {
        dead_ms: f64,
        accel: f64,
        sent: Vec<f64>,
        wheels: f64,
        observed: f64,
    }

    impl Robot {
        fn new(dead_ms: f64, accel: f64) -> Robot {
            Robot { dead_ms, accel, sent: Vec::new(), wheels: 0.0, observed: 0.0 }
        }

        /// The observation at the end of frame `frame` (1 ms steps); the
        /// body moves at `follow` of the wheels' speed.
        fn observe(&mut self, frame: usize, follow: f64) -> f64 {
            let mut body = 0.0;
            for ms in 0..30 {
                let t = (frame as f64 - 1.0) * 30.0 + ms as f64 + 1.0;
                let acting = ((t - self.dead_ms) / 30.0).floor();
                let target = if acting >= 0.0 { self.sent.get(acting as usize).copied().unwrap_or(0.0) } else { 0.0 };
                self.wheels += (target - self.wheels).clamp(-self.accel * 1e-3, self.accel * 1e-3);
                body += self.wheels * follow / 30.0;
            }
            self.observed = 0.5 * body + 0.5 * self.observed;
            self.observed
        }

        /// Run `frames` frames: the controller wants `command(frame)`, the
        /// body follows `follow(frame)` of its wheels. Returns every frame's
        /// events and the twist the detector sent instead, if any.
        fn run(
            &mut self,
            detector: &mut StuckDetector,
            frames: usize,
            command: impl Fn(usize) -> f64,
            follow: impl Fn(usize) -> f64,
        ) -> Vec<(usize, Vec<StuckEvent>, Option<(f64, f64)>)> {
            (0..frames)
                .map(|f| {
                    let observed = if f == 0 { 0.0 } else { self.observe(f, follow(f)) };
                    let (o, events) = detector.step(observed, command(f));
                    self.sent.push(o.map_or(command(f), |(v, _)| v));
                    (f, events, o)
                })
                .collect()
        }
    }

    fn detections(frames: &[(usize, Vec<StuckEvent>, Option<(f64, f64)>)]) -> Vec<usize> {
        frames.iter().filter(|(_, e, _)| e.iter().any(|e| matches!(e, StuckEvent::Detected { .. }))).map(|(f, _, _)| *f).collect()
    }

    #[test]
    fn a_robot_pressed_against_a_wall_is_detected_once_the_window_has_seen_it() {
        let cfg = StuckConfig::default();
        let mut d = StuckDetector::new(cfg);
        // Commanded 500 mm/s forwards from frame 0; the wall keeps it still.
        let frames = Robot::new(99.0, 12_000.0).run(&mut d, 40, |_| 500.0, |_| 0.0);
        let at = detections(&frames)[0];
        // The command acts after 3.3 frames; the model's expectation passes
        // 100 mm/s in frame 4, and three observations short of it take
        // until frame 6.
        assert_eq!(at, 6);
        assert!(frames[at].1.contains(&StuckEvent::RecoveryStarted));
        // Recovery: 13 frames backwards at 800 mm/s, turning at 5.5 rad/s.
        let recovery: Vec<_> = frames.iter().filter_map(|(f, _, o)| o.map(|o| (*f, o))).take_while(|(f, _)| *f < at + 13).collect();
        assert_eq!(recovery.len(), 13);
        assert!(recovery.iter().all(|(_, t)| *t == (-800.0, 5.5)));
        assert_eq!(recovery[0].0, at);
    }

    #[test]
    fn steps_and_reversals_of_a_free_robot_are_not_stalls() {
        // Forwards at 700, reversed to -700, stepped up to -1500 and down to
        // 200: the robot follows each change after the dead time and its ramp.
        let command = |f: usize| match f {
            0..=19 => 700.0,
            20..=39 => -700.0,
            40..=59 => -1500.0,
            _ => 200.0,
        };
        let frames = Robot::new(99.0, 12_000.0).run(&mut StuckDetector::new(StuckConfig::default()), 90, command, |_| 1.0);
        assert_eq!(detections(&frames), Vec::<usize>::new());
    }

    #[test]
    fn a_robot_slower_than_the_model_is_not_stuck_but_a_creeping_one_is() {
        // A robot 40 % slower to accelerate and 20 ms later than assumed
        // (the simulated robot's ramp against the estimator's default),
        // told to go from rest to 1000 mm/s and back.
        let command = |f: usize| if f % 40 < 20 { 1000.0 } else { -1000.0 };
        let frames = Robot::new(120.0, 12_000.0).run(&mut StuckDetector::new(StuckConfig::default()), 120, command, |_| 1.0);
        assert_eq!(detections(&frames), Vec::<usize>::new());
        // Pushing against a robot: the body keeps a tenth of the wheels' speed.
        let frames = Robot::new(99.0, 12_000.0).run(&mut StuckDetector::new(StuckConfig::default()), 20, |_| 1000.0, |_| 0.1);
        assert_eq!(detections(&frames).len(), 1);
    }

    #[test]
    fn a_moving_robot_and_a_robot_told_to_stand_still_are_not_stuck() {
        let frames = Robot::new(99.0, 12_000.0).run(&mut StuckDetector::new(StuckConfig::default()), 50, |_| 500.0, |_| 0.9);
        assert_eq!(detections(&frames), Vec::<usize>::new());
        let frames = Robot::new(99.0, 12_000.0).run(&mut StuckDetector::new(StuckConfig::default()), 50, |_| 0.0, |_| 0.0);
        assert_eq!(detections(&frames), Vec::<usize>::new());
    }

    #[test]
    fn a_backwards_stuck_robot_recovers_forwards_and_the_outcome_is_judged() {
        // Stuck until frame 12, free afterwards.
        let frames = Robot::new(99.0, 12_000.0).run(
            &mut StuckDetector::new(StuckConfig::default()),
            60,
            |_| -400.0,
            |f| if f < 12 { 0.0 } else { 1.0 },
        );
        let overrides: Vec<f64> = frames.iter().filter_map(|(_, _, o)| o.map(|(v, _)| v)).collect();
        assert_eq!(overrides.len(), 13);
        assert!(overrides.iter().all(|v| *v == 800.0));
        let events: Vec<StuckEvent> = frames.into_iter().flat_map(|(_, e, _)| e).collect();
        assert!(events.contains(&StuckEvent::RecoveryEnded { progress: true }), "{events:?}");
    }

    #[test]
    fn logs_recorded_before_the_model_replay_with_the_thesis_rule() {
        // A stored configuration without `expectation` ran the thesis's rule.
        let stored: StuckConfig = serde_json::from_str(r#"{"dead_time_frames": 3}"#).expect("config");
        assert_eq!(stored.expectation, Expectation::Command);
        assert_eq!(StuckConfig::default().expectation, Expectation::Model);
        // That rule detects a robot pressed against a wall one dead time
        // and a window after the command, and fires on a step up of a
        // robot that ramps (what the model no longer does).
        let mut d = StuckDetector::new(stored);
        let at = (0..40).find(|_| d.step(0.0, 500.0).1.iter().any(|e| matches!(e, StuckEvent::Detected { .. })));
        assert_eq!(at, Some(6));
        let step = |f: usize| if f < 20 { 200.0 } else { 900.0 };
        let frames = Robot::new(99.0, 12_000.0).run(&mut StuckDetector::new(stored), 40, step, |_| 1.0);
        assert!(!detections(&frames).is_empty());
        let frames = Robot::new(99.0, 12_000.0).run(&mut StuckDetector::new(StuckConfig::default()), 40, step, |_| 1.0);
        assert_eq!(detections(&frames), Vec::<usize>::new());
    }

    #[test]
    fn settings_the_model_cannot_run_with_are_refused() {
        assert_eq!(StuckConfig::default().validate(), Ok(()));
        let bad = StuckConfig { smoothing: 0.0, ..StuckConfig::default() };
        assert!(bad.validate().is_err_and(|e| e.contains("motion.stuck.smoothing")));
        let bad = StuckConfig { frame_period_ms: -1.0, ..StuckConfig::default() };
        assert!(bad.validate().is_err_and(|e| e.contains("frame_period_ms")));
    }
}
