//! The slots after the world, each a type: which implementation fills it
//! and that implementation's own settings.
//!
//! Each slot has a kind enum (`VisionKind`, `EstimatorKind`, ...) that the
//! command line takes as its value enum, the registry builds from and the
//! metadata names, so an implementation's name is written once, here. The
//! JSON of every setup is the layout logs have always stored
//! (`{"implementation": "smith", "config": {...}}`), so old logs read as
//! they are.
//!
//! Where an implementation has settings of its own, its variant carries
//! them ([`EstimatorSetup::Smoothed`]'s `alpha`); where every
//! implementation of a slot shares its settings (vision's calibration,
//! motion's config), the setup is a struct with the kind beside them.

use serde::{Deserialize, Serialize};

use super::{StrategySource, TextFile};
use crate::estimator::EstimatorConfig;
use crate::motion::MotionConfig;

/// A slot's kind enum: every implementation by its name, with a line that
/// says what it does.
pub trait Implementation: Copy + Sized + 'static {
    /// Every implementation, the default first.
    const ALL: &'static [Self];
    /// The name the command line, the metadata and the registry use.
    fn name(self) -> &'static str;
    /// What it does, in a line (`mi20 info`, the registry).
    fn describe(self) -> &'static str;
    /// The implementation called `name`.
    fn named(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|k| k.name() == name)
    }
    /// `a, b, c`: every name, for messages.
    fn names() -> String {
        Self::ALL.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ")
    }
}

/// Derive the kind enum's [`Implementation`] and `Display` from one table.
macro_rules! kinds {
    ($kind:ident { $($variant:ident => $name:literal, $what:literal;)+ }) => {
        impl Implementation for $kind {
            const ALL: &'static [Self] = &[$($kind::$variant),+];
            fn name(self) -> &'static str {
                match self { $($kind::$variant => $name),+ }
            }
            fn describe(self) -> &'static str {
                match self { $($kind::$variant => $what),+ }
            }
        }
        impl std::fmt::Display for $kind {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

/// The vision implementations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum VisionKind {
    /// Reads the camera images with OpenCV.
    Pixels,
    /// Takes the simulator's ground truth (recorded as such).
    Truth,
}

kinds!(VisionKind {
    Pixels => "pixels", "OpenCV vision on /camera/image: segmentation, blobs, patch identification";
    Truth => "truth", "snapshot from /sim/truth: every robot seen at its true pose";
});

/// The vision slot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionSetup {
    pub implementation: VisionKind,
    /// The vision file (colours, field corners, our colour, the tops), as
    /// text; without one, the synthetic camera's values. Truth vision sees
    /// no pixels, but the simulator paints the tops it describes.
    pub calibration: Option<TextFile>,
}

/// The estimator implementations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorKind {
    /// Smoothed differences and the Smith predictor (thesis 4.3).
    Smith,
    /// An EKF per robot driven by the control history.
    Kalman,
    /// Raw finite differences, no prediction.
    Differences,
    /// Exponentially smoothed differences, no prediction.
    Smoothed,
}

kinds!(EstimatorKind {
    Smith => "smith", "smoothed differences plus the Smith predictor over the control history";
    Kalman => "kalman", "EKF per robot driven by the control history; constant-velocity ball filter";
    Differences => "differences", "raw finite differences of consecutive snapshots";
    Smoothed => "smoothed", "exponentially smoothed differences (alpha 0.3 unless the run says)";
});

/// The weight of the newest difference in `smoothed`, as it always was.
pub const SMOOTHED_ALPHA: f64 = 0.3;

fn smoothed_alpha() -> f64 {
    SMOOTHED_ALPHA
}

/// The estimator slot. Every implementation carries the estimator config:
/// its dead time and robot model are the stuck detector's too.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "implementation", rename_all = "kebab-case", deny_unknown_fields)]
pub enum EstimatorSetup {
    Smith {
        config: EstimatorConfig,
    },
    Kalman {
        config: EstimatorConfig,
    },
    /// Objects unseen for `config.max_missing_ms` are reported lost.
    Differences {
        config: EstimatorConfig,
    },
    Smoothed {
        config: EstimatorConfig,
        /// Weight of the newest difference, (0, 1].
        #[serde(default = "smoothed_alpha")]
        alpha: f64,
    },
}

impl EstimatorSetup {
    /// `kind` with `config` and its own defaults.
    pub fn new(kind: EstimatorKind, config: EstimatorConfig) -> EstimatorSetup {
        match kind {
            EstimatorKind::Smith => EstimatorSetup::Smith { config },
            EstimatorKind::Kalman => EstimatorSetup::Kalman { config },
            EstimatorKind::Differences => EstimatorSetup::Differences { config },
            EstimatorKind::Smoothed => EstimatorSetup::Smoothed { config, alpha: SMOOTHED_ALPHA },
        }
    }

    pub fn kind(&self) -> EstimatorKind {
        match self {
            EstimatorSetup::Smith { .. } => EstimatorKind::Smith,
            EstimatorSetup::Kalman { .. } => EstimatorKind::Kalman,
            EstimatorSetup::Differences { .. } => EstimatorKind::Differences,
            EstimatorSetup::Smoothed { .. } => EstimatorKind::Smoothed,
        }
    }

    pub fn config(&self) -> &EstimatorConfig {
        match self {
            EstimatorSetup::Smith { config }
            | EstimatorSetup::Kalman { config }
            | EstimatorSetup::Differences { config }
            | EstimatorSetup::Smoothed { config, .. } => config,
        }
    }

    pub fn config_mut(&mut self) -> &mut EstimatorConfig {
        match self {
            EstimatorSetup::Smith { config }
            | EstimatorSetup::Kalman { config }
            | EstimatorSetup::Differences { config }
            | EstimatorSetup::Smoothed { config, .. } => config,
        }
    }

    /// Another implementation with the same config.
    pub fn with_kind(&self, kind: EstimatorKind) -> EstimatorSetup {
        EstimatorSetup::new(kind, *self.config())
    }

    /// What the types cannot say.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            EstimatorSetup::Smoothed { alpha, .. } if !(*alpha > 0.0 && *alpha <= 1.0) => {
                Err(format!("estimator.alpha must lie in (0, 1], got {alpha}"))
            }
            _ => Ok(()),
        }
    }
}

impl Default for EstimatorSetup {
    fn default() -> Self {
        EstimatorSetup::Smith { config: EstimatorConfig::default() }
    }
}

/// The strategy implementations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum StrategyKind {
    /// The thesis FSM engine.
    Fsm,
}

kinds!(StrategyKind {
    Fsm => "fsm", "the thesis FSM engine running the strategy stored in the run configuration";
});

/// The strategy slot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategySetup {
    pub implementation: StrategyKind,
    /// Our strategy.
    pub home: StrategySource,
}

/// The motion implementations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum MotionKind {
    /// Cosine and pursuit control, avoidance, stuck recovery.
    Thesis,
}

kinds!(MotionKind {
    Thesis => "thesis", "cosine/pursuit per action, avoidance from config, stuck recovery";
});

/// The motion slot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSetup {
    pub implementation: MotionKind,
    pub config: MotionConfig,
}

impl Default for MotionSetup {
    fn default() -> Self {
        MotionSetup { implementation: MotionKind::Thesis, config: MotionConfig::default() }
    }
}

/// The radio implementations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum RadioKind {
    /// The 26-byte wheel-speed packet.
    Packet,
}

kinds!(RadioKind {
    Packet => "packet", "26-byte wheel-speed packets, one per frame";
});

/// The radio slot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioSetup {
    pub implementation: RadioKind,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_setup_keeps_the_json_layout_old_logs_hold() {
        let smith = serde_json::to_value(EstimatorSetup::default()).unwrap();
        assert_eq!(smith["implementation"], "smith");
        assert!(smith["config"].is_object());
        let text = serde_json::to_string(&EstimatorSetup::default()).unwrap();
        assert!(text.starts_with("{\"implementation\":\"smith\",\"config\":{"), "{text}");
        // A smoothed estimator of an old log has no alpha: it ran at 0.3.
        let old = serde_json::json!({"implementation": "smoothed", "config": smith["config"]});
        let read: EstimatorSetup = serde_json::from_value(old).unwrap();
        assert_eq!(read, EstimatorSetup::new(EstimatorKind::Smoothed, EstimatorConfig::default()));
        let radio: RadioSetup = serde_json::from_str("{\"implementation\":\"packet\"}").unwrap();
        assert_eq!(radio.implementation, RadioKind::Packet);
        let e = serde_json::from_str::<RadioSetup>("{\"implementation\":\"morse\"}").unwrap_err().to_string();
        assert!(e.contains("morse") && e.contains("packet"), "{e}");
    }

    #[test]
    fn names_are_written_once_and_found_by_name() {
        for &k in EstimatorKind::ALL {
            assert_eq!(EstimatorKind::named(k.name()), Some(k));
            assert_eq!(EstimatorSetup::new(k, EstimatorConfig::default()).kind(), k);
            // The command line spells them as the metadata does.
            let value = clap::ValueEnum::to_possible_value(&k).unwrap();
            assert_eq!(value.get_name(), k.name());
        }
        assert_eq!(VisionKind::names(), "pixels, truth");
        let bad = EstimatorSetup::Smoothed { config: EstimatorConfig::default(), alpha: 0.0 };
        assert!(bad.validate().unwrap_err().contains("alpha"));
    }
}
