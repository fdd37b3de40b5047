//! The thresholds of the statistics' definitions (see [`crate::stats`]): a
//! setting of the run like any other, so it sits with the configuration and
//! the statistics read it from there.

use serde::{Deserialize, Serialize};

use crate::field::{BALL_RADIUS_MM, ROBOT_SIZE_MM};

/// The thresholds of the definitions. Part of the run configuration, so a
/// log's statistics are counted with the thresholds it was recorded with.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thresholds {
    pub shot_speed_mm_s: f64,
    pub placed_speed_mm_s: f64,
    pub contact_mm: f64,
    pub possession_near_mm: f64,
    pub possession_far_mm: f64,
    /// Possession lapses when no robot has been within `possession_far_mm`
    /// of the ball for this long (and at every stoppage).
    #[serde(default = "default_possession_lapse_s")]
    pub possession_lapse_s: f64,
}

fn default_possession_lapse_s() -> f64 {
    1.0
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            shot_speed_mm_s: 1000.0,
            placed_speed_mm_s: 6000.0,
            contact_mm: ROBOT_SIZE_MM / 2.0 + BALL_RADIUS_MM + 10.0,
            possession_near_mm: 100.0,
            possession_far_mm: 200.0,
            possession_lapse_s: default_possession_lapse_s(),
        }
    }
}

impl Thresholds {
    /// Positive, finite, a placement faster than a shot, and the far
    /// possession distance beyond the near one.
    pub fn validate(&self) -> Result<(), String> {
        // Every field by its serde name, so a new threshold is checked
        // without being listed here.
        let fields = serde_json::to_value(self).map_err(|e| e.to_string())?;
        for (name, v) in fields.as_object().into_iter().flatten() {
            // serde_json writes a non-finite number as null.
            if !v.as_f64().is_some_and(|v| v.is_finite() && v > 0.0) {
                let shown = if v.is_null() { "not a finite number".to_owned() } else { v.to_string() };
                return Err(format!("{name} must be a positive number, got {shown}"));
            }
        }
        if self.placed_speed_mm_s <= self.shot_speed_mm_s {
            return Err(format!("placed_speed_mm_s ({}) must exceed shot_speed_mm_s ({})", self.placed_speed_mm_s, self.shot_speed_mm_s));
        }
        if self.possession_far_mm < self.possession_near_mm {
            return Err(format!("possession_far_mm ({}) must be at least possession_near_mm ({})", self.possession_far_mm, self.possession_near_mm));
        }
        Ok(())
    }
}

