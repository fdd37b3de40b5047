//! Stuck detection and recovery (thesis A.4).
//!
//! A ring buffer per robot holds the linear speeds sent and the speeds
//! observed. Because of the dead time, the speed observed now answers the
//! command sent one dead time earlier. When the last `window` observed speeds
//! are all below `ratio` of those commands, the robot is stuck; recovery
//! then drives it, for `recovery_frames`, the other way at `recovery_speed`
//! while turning at `recovery_turn`. Whether the recovery restored progress
//! is judged one dead time plus a window after it ends.
//!
//! One refinement over the thesis rule: the commands the window answers,
//! and the one before them, must all point the same way. A robot whose
//! controller just reversed it needs a few frames to swing its wheels
//! through zero; that is not a stall (without this, bidirectional pursuit
//! raised a false stuck event at almost every reversal in simulation).
//!
//! A second one: a robot whose observed speed rose across the window by
//! more than `accelerating_ratio` of the command is answering it, only
//! slower than the thesis's robots did (motors with an acceleration limit
//! need more than a frame to swing through a large change). A stalled robot
//! does not speed up.

use std::collections::VecDeque;

/// Thresholds (thesis values by default).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct StuckConfig {
    /// Dead time in frames: observed speeds lag commands by this much.
    pub dead_time_frames: usize,
    /// Consecutive observations that must all fall short.
    pub window: usize,
    /// Share of the command an observation must reach to count as moving.
    pub ratio: f64,
    /// Commands slower than this never count (a robot told to stand still is not stuck), mm/s.
    pub min_command_mm_s: f64,
    /// A robot whose speed rose by this share of the command across the
    /// window is accelerating, not stuck.
    pub accelerating_ratio: f64,
    pub recovery_frames: u32,
    pub recovery_speed_mm_s: f64,
    pub recovery_turn_rad_s: f64,
}

impl Default for StuckConfig {
    fn default() -> Self {
        StuckConfig {
            dead_time_frames: 3,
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

/// What the detector says about one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StuckEvent {
    /// Stuck was detected; `cause` gives the numbers.
    Detected { observed_mm_s: f64, commanded_mm_s: f64 },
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

/// One robot's stuck detector.
#[derive(Clone, Debug)]
pub struct StuckDetector {
    cfg: StuckConfig,
    sent: VecDeque<f64>,
    observed: VecDeque<f64>,
    phase: Phase,
}

impl StuckDetector {
    pub fn new(cfg: StuckConfig) -> StuckDetector {
        StuckDetector { cfg, sent: VecDeque::new(), observed: VecDeque::new(), phase: Phase::Watching }
    }

    /// Whether a recovery manoeuvre is driving the robot now.
    pub fn recovering(&self) -> bool {
        matches!(self.phase, Phase::Recovering { .. })
    }

    fn short_of_commands(&self) -> Option<(f64, f64)> {
        // `sent` holds commands up to the previous frame, `observed` up to
        // this one. The observation k frames back answers the command sent
        // d frames before it, which is k + d - 1 entries from the end of `sent`.
        let (w, d) = (self.cfg.window, self.cfg.dead_time_frames.max(1));
        let n = self.observed.len();
        if n < w || self.sent.len() < w + d {
            return None;
        }
        // The command just before the window keeps the direction too.
        let before = self.sent[self.sent.len() - w - d];
        let direction = self.sent[self.sent.len() - d].signum();
        if before.signum() != direction {
            return None;
        }
        let gained = (self.observed[n - 1] - self.observed[n - w]) * direction;
        if gained > self.cfg.accelerating_ratio * self.sent[self.sent.len() - d].abs() {
            return None;
        }
        let mut last = (0.0, 0.0);
        for k in 0..w {
            let observed = self.observed[n - 1 - k];
            let commanded = self.sent[self.sent.len() - k - d];
            if commanded.abs() < self.cfg.min_command_mm_s
                || commanded.signum() != direction
                || observed.abs() >= self.cfg.ratio * commanded.abs()
            {
                return None;
            }
            if k == 0 {
                last = (observed, commanded);
            }
        }
        Some(last)
    }

    /// Feed this frame's observed speed and decide. `desired_mm_s` is what
    /// the controller wants to send; the result is the speed and turn rate to
    /// send instead when a recovery is running.
    pub fn step(&mut self, observed_mm_s: f64, desired_mm_s: f64) -> (Option<(f64, f64)>, Vec<StuckEvent>) {
        let mut events = Vec::new();
        let keep = self.cfg.window + self.cfg.dead_time_frames + 1;
        self.observed.push_back(observed_mm_s);
        while self.observed.len() > keep {
            self.observed.pop_front();
        }
        let override_twist = match self.phase {
            Phase::Watching => match self.short_of_commands() {
                Some((observed, commanded)) => {
                    events.push(StuckEvent::Detected { observed_mm_s: observed, commanded_mm_s: commanded });
                    events.push(StuckEvent::RecoveryStarted);
                    // Turn back when it was driving forwards, forwards when backwards.
                    let back = -commanded.signum();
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
                    let progress = self.short_of_commands().is_none();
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
        while self.sent.len() > keep {
            self.sent.pop_front();
        }
        (override_twist, events)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_pressed_against_a_wall_is_detected_within_the_window_after_the_dead_time() {
        let cfg = StuckConfig::default();
        let mut d = StuckDetector::new(cfg);
        let mut detected_at = None;
        let mut recovery = Vec::new();
        for frame in 0..40 {
            // Commanded 500 mm/s forwards from frame 0; the wall keeps it at 0.
            let (o, events) = d.step(0.0, 500.0);
            if events.iter().any(|e| matches!(e, StuckEvent::Detected { .. })) && detected_at.is_none() {
                detected_at = Some(frame);
                assert!(events.contains(&StuckEvent::RecoveryStarted));
            }
            if let Some(t) = o {
                recovery.push((frame, t));
            }
        }
        let at = detected_at.expect("stuck detected");
        // The first observation answering a command arrives one dead time
        // after it; three of them take two more frames, and the frame before
        // the window must show the same direction: within 3 frames after the
        // dead time.
        assert!(at <= cfg.dead_time_frames + cfg.window, "detected at frame {at}");
        assert_eq!(at, cfg.dead_time_frames + cfg.window);
        // Recovery: 13 frames backwards at 800 mm/s, turning at 5.5 rad/s.
        let first: Vec<_> = recovery.iter().take_while(|(f, _)| *f < at + 13).collect();
        assert_eq!(first.len(), 13);
        assert!(first.iter().all(|(_, t)| *t == (-800.0, 5.5)));
        assert_eq!(first[0].0, at);
    }

    #[test]
    fn a_reversal_is_not_a_stall() {
        let mut d = StuckDetector::new(StuckConfig::default());
        // Forwards at 700, then reversed to -700; the wheels take 3 frames
        // to swing through zero, after which the robot follows.
        let mut observed = vec![700.0; 10];
        observed.extend([700.0, 700.0, 700.0, 100.0, -300.0, -500.0]);
        observed.extend(vec![-650.0; 20]);
        for (f, o) in observed.iter().enumerate() {
            let cmd = if f < 10 { 700.0 } else { -700.0 };
            assert!(d.step(*o, cmd).1.is_empty(), "frame {f}");
        }
    }

    #[test]
    fn a_robot_ramping_up_behind_its_command_is_not_stuck_but_a_slow_stall_is() {
        // From rest to 1000 mm/s at 12 m/s²: 360 mm/s more each frame.
        let mut d = StuckDetector::new(StuckConfig::default());
        for f in 0..12 {
            let observed = if f < 4 { 0.0 } else { (360.0 * (f - 3) as f64).min(1000.0) };
            assert!(d.step(observed, 1000.0).1.is_empty(), "frame {f}");
        }
        // Pushing against a robot: creeping at 100 mm/s, gaining nothing.
        let mut d = StuckDetector::new(StuckConfig::default());
        let detected = (0..12).any(|_| d.step(100.0, 1000.0).1.iter().any(|e| matches!(e, StuckEvent::Detected { .. })));
        assert!(detected);
    }

    #[test]
    fn a_moving_robot_and_a_robot_told_to_stand_still_are_not_stuck() {
        let mut d = StuckDetector::new(StuckConfig::default());
        for _ in 0..50 {
            assert!(d.step(450.0, 500.0).1.is_empty());
        }
        let mut d = StuckDetector::new(StuckConfig::default());
        for _ in 0..50 {
            assert!(d.step(0.0, 0.0).1.is_empty());
        }
    }

    #[test]
    fn a_backwards_stuck_robot_recovers_forwards_and_the_outcome_is_judged() {
        let mut d = StuckDetector::new(StuckConfig::default());
        let mut events = Vec::new();
        let mut recovering_speeds = Vec::new();
        for frame in 0..60 {
            // Stuck until frame 10, free afterwards: observed follows the command with the dead time.
            let observed = if frame < 10 { 0.0 } else { -380.0 };
            let (o, e) = d.step(observed, -400.0);
            if let Some((v, _)) = o {
                recovering_speeds.push(v);
            }
            events.extend(e);
        }
        assert!(recovering_speeds.iter().all(|v| *v == 800.0));
        assert!(events.contains(&StuckEvent::RecoveryEnded { progress: true }), "{events:?}");
    }
}
