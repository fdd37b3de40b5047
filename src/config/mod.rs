//! The run configuration: every setting of every slot, typed, built in one
//! place and stored whole in every log.
//!
//! A [`RunConfig`] goes into the log's `mi20` metadata as one JSON document
//! under [`METADATA_KEY`], with a version number. The strategy is stored as
//! its full TOML text with its name and a content hash, and so is a vision
//! calibration, so a replay rebuilds the pipeline that really ran, on any
//! machine, whatever has happened to the files since. Logs written before
//! this layout are read by [`legacy`].
//!
//! Derived settings are derived here and nowhere else ([`RunConfig::finish`]):
//! the estimator's dead time and the stuck detector's window follow
//! [`Timing`]. Only [`StrategySource::resolve`] and [`TextFile::read`] touch
//! the file system, and only the command line calls them.

pub mod legacy;
mod request;
pub mod slots;
mod thresholds;

pub use request::{FieldChoice, FootageRequest, MatchRequest, SimWorldKind};
pub use slots::{
    EstimatorKind, EstimatorSetup, Implementation, MotionKind, MotionSetup, RadioKind, RadioSetup, StrategyKind, StrategySetup, VisionKind,
    VisionSetup,
};
pub use thresholds::Thresholds;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::field::{FieldGeometry, FRAME_PERIOD_NS};
use crate::sim::kinematic::KinematicConfig;
use crate::sim::physics::PhysicsConfig;
use crate::strategy::file::{parse as parse_strategy, Loaded, StrategyError, BUILTIN};

/// The version of the [`RunConfig`] layout this build writes. It also reads
/// every earlier version: version 1 had no `field` and no `stats`, which
/// were then the MiroSot field and the default thresholds.
pub const RUN_CONFIG_VERSION: u32 = 2;

/// The entry of the `mi20` metadata record that holds the [`RunConfig`].
pub const METADATA_KEY: &str = "run_config";

/// What is wrong with a run configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{origin}: {reason}")]
    Invalid { origin: String, reason: String },
    #[error("{origin}: metadata entry mi20.{key} is not a run configuration: {reason}")]
    Json { origin: String, key: String, reason: String },
    #[error(
        "{origin}: run configuration version {found} is newer than this build reads ({RUN_CONFIG_VERSION}); update mi20"
    )]
    TooNew { origin: String, found: u32 },
    #[error("{path}: cannot read: {source}")]
    Read { path: String, source: std::io::Error },
    #[error(transparent)]
    Strategy(#[from] StrategyError),
}

/// Every setting of a run: world, vision, estimator, strategy, motion and
/// radio, the camera rate and the dead time, the field, and the thresholds
/// the statistics of the run are counted with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub version: u32,
    /// Seed of every random choice (the simulated world, the camera noise).
    pub seed: u64,
    pub timing: Timing,
    pub world: WorldSetup,
    pub vision: VisionSetup,
    pub estimator: EstimatorSetup,
    pub strategy: StrategySetup,
    pub motion: MotionSetup,
    pub radio: RadioSetup,
    /// The field the match is played on, and the statistics measure against.
    #[serde(default)]
    pub field: FieldGeometry,
    /// The thresholds of the statistics' definitions (shot, possession).
    #[serde(default)]
    pub stats: Thresholds,
}

/// The camera's rate and the robots' dead time: the two clocks every stage
/// shares.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Time between two camera frames; every stage runs once per frame.
    pub frame_period_ns: u64,
    /// Delay between a radio command and its effect on the camera image:
    /// the robots' own in simulation, the one the pipeline assumes (and
    /// `mi20 calibrate dead-time` measures) on real hardware.
    pub dead_time_ms: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing { frame_period_ns: FRAME_PERIOD_NS, dead_time_ms: 99.0 }
    }
}

impl Timing {
    /// From a camera rate in frames per second.
    pub fn at_fps(fps: f64, dead_time_ms: f64) -> Timing {
        Timing { frame_period_ns: (1e9 / fps).round() as u64, dead_time_ms }
    }

    pub fn fps(&self) -> f64 {
        1e9 / self.frame_period_ns.max(1) as f64
    }

    pub fn frame_period_ms(&self) -> f64 {
        self.frame_period_ns as f64 * 1e-6
    }

    /// The dead time in whole frames, to the nearest: how far the observed
    /// speeds lag the commands in the stuck detector's ring buffer.
    pub fn dead_time_frames(&self) -> usize {
        (self.dead_time_ms * 1e6 / self.frame_period_ns.max(1) as f64).round().max(0.0) as usize
    }

    /// Refuse rates and dead times that no camera or robot has, before
    /// anything is allocated from them.
    pub fn validate(&self) -> Result<(), String> {
        let period_ms = self.frame_period_ms();
        if !(1000.0 / 240.0 - 1e-6..=200.0 + 1e-6).contains(&period_ms) {
            return Err(format!("the frame period must be 4.2 to 200 ms (5 to 240 fps), got {period_ms:.3} ms"));
        }
        if !(self.dead_time_ms.is_finite() && (0.0..=2000.0).contains(&self.dead_time_ms)) {
            return Err(format!("the dead time must be 0 to 2000 ms, got {}", self.dead_time_ms));
        }
        Ok(())
    }
}

/// Which world feeds the pipeline, with its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "implementation", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WorldSetup {
    /// The rapier2d MiroSot field with a referee and an opponent.
    Physics {
        physics: PhysicsConfig,
        /// The opponent's strategy.
        away: StrategySource,
    },
    /// The small scripted world of the first cut.
    Kinematic { kinematic: KinematicConfig },
    /// Another simulator through the FIRASim protocol, with our referee and
    /// an opponent.
    Firasim {
        firasim: crate::sim::firasim::FiraConfig,
        /// The opponent's strategy.
        away: StrategySource,
    },
    /// Frames from a camera, a video or pictures (`live`, `import`).
    Camera {
        source: String,
        /// The frames are logged as H.264 with these settings (absent:
        /// JPEG, as every log before `--camera-codec`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        h264: Option<crate::sim::camera::H264Settings>,
    },
    /// A world described in the layout of an earlier build, kept verbatim.
    /// Replays keep the world recorded, so it is never rebuilt.
    Legacy { name: String, config: serde_json::Value },
}

impl WorldSetup {
    /// The world's implementation name, as the metadata and `--world` say it.
    pub fn name(&self) -> &str {
        match self {
            WorldSetup::Physics { .. } => "physics",
            WorldSetup::Kinematic { .. } => "kinematic",
            WorldSetup::Firasim { .. } => "firasim",
            WorldSetup::Camera { .. } => "camera",
            WorldSetup::Legacy { name, .. } => name,
        }
    }

    /// The physics world and its opponent, when the world is one (an
    /// earlier layout's too, read as this build sets it up).
    pub fn physics(&self) -> Option<(PhysicsConfig, StrategySource)> {
        match self {
            WorldSetup::Physics { physics, away } => Some((physics.clone(), away.clone())),
            WorldSetup::Legacy { name, config } => legacy::physics_of(name, config),
            WorldSetup::Kinematic { .. } | WorldSetup::Firasim { .. } | WorldSetup::Camera { .. } => None,
        }
    }

    /// The synthetic camera, when the world renders one.
    pub fn camera(&self) -> Option<crate::sim::camera::CameraConfig> {
        match self {
            WorldSetup::Physics { physics, .. } => physics.camera,
            WorldSetup::Kinematic { kinematic } => kinematic.camera,
            WorldSetup::Firasim { firasim, .. } => firasim.camera,
            WorldSetup::Legacy { config, .. } => {
                config.get("camera").and_then(|c| serde_json::from_value(c.clone()).ok())
            }
            WorldSetup::Camera { .. } => None,
        }
    }

    /// How the world's camera frames were encoded as H.264, when they were.
    pub fn h264(&self) -> Option<crate::sim::camera::H264Settings> {
        match self {
            WorldSetup::Camera { h264, .. } => *h264,
            _ => self.camera().and_then(|c| c.h264),
        }
    }
}

/// A text file that travels inside the log: where it came from, and what it
/// said.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextFile {
    /// The path as given when the run started, for messages.
    pub origin: String,
    pub text: String,
}

impl TextFile {
    pub fn read(path: &Path) -> Result<TextFile, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.display().to_string(), source })?;
        Ok(TextFile { origin: path.display().to_string(), text })
    }
}

/// A strategy as it ran: its name, where it came from, its full TOML text
/// and a hash of that text.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategySource {
    /// The strategy's own `name`.
    pub name: String,
    /// `builtin:NAME` or the path as given.
    pub origin: String,
    /// `sha256:` and the hex digest of `toml`.
    pub content_hash: String,
    pub toml: String,
}

impl StrategySource {
    /// A built-in strategy by name, or a TOML file by path; refused here
    /// when it does not load, naming the file and line.
    pub fn resolve(name_or_path: &str) -> Result<StrategySource, ConfigError> {
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return StrategySource::from_text(&format!("builtin:{name}"), text);
        }
        let path = Path::new(name_or_path);
        if path.exists() || name_or_path.ends_with(".toml") {
            let file = TextFile::read(path)?;
            return StrategySource::from_text(&file.origin, &file.text);
        }
        Err(StrategyError::Unknown {
            name: name_or_path.to_owned(),
            known: BUILTIN.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
        }
        .into())
    }

    /// A built-in strategy. Panics on an unknown name: for defaults and
    /// tests, where the name is a literal.
    #[allow(clippy::expect_used)]
    pub fn builtin(name: &str) -> StrategySource {
        let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name).expect("a built-in strategy");
        StrategySource::from_text(&format!("builtin:{name}"), text).expect("built-in strategies load")
    }

    /// Strategy text from `origin`, checked by loading it.
    pub fn from_text(origin: &str, text: &str) -> Result<StrategySource, ConfigError> {
        let loaded = parse_strategy(origin, text)?;
        Ok(StrategySource {
            name: loaded.strategy.name,
            origin: origin.to_owned(),
            content_hash: content_hash(text),
            toml: text.to_owned(),
        })
    }

    /// Load the stored text. Errors name the origin and say the text is the
    /// one stored in the log.
    pub fn load(&self) -> Result<Loaded, StrategyError> {
        parse_strategy(&self.origin, &self.toml)
    }

    /// Whether the stored text still hashes to the stored hash.
    pub fn intact(&self) -> bool {
        content_hash(&self.toml) == self.content_hash
    }
}

/// `sha256:` and the hex digest of `text`.
pub fn content_hash(text: &str) -> String {
    use sha2::Digest as _;
    let digest = sha2::Sha256::digest(text.as_bytes());
    let mut hex = String::with_capacity(7 + 64);
    hex.push_str("sha256:");
    for b in digest {
        hex.push_str(&format!("{b:02x}"));
    }
    hex
}

impl RunConfig {
    /// The main job's match: our `home` strategy against `away` on the
    /// physics field, rendered pixels through OpenCV vision, the Smith
    /// predictor, the thesis motion and the packet radio, at 33 fps with a
    /// 99 ms dead time.
    pub fn simulated(seed: u64, home: StrategySource, away: StrategySource) -> RunConfig {
        let physics = PhysicsConfig { seed, camera: Some(crate::sim::camera::CameraConfig::default()), ..PhysicsConfig::default() };
        RunConfig::default_slots(seed, Timing::default(), WorldSetup::Physics { physics, away }, home)
    }

    /// mi20's default implementation of every slot after the world, with
    /// their default settings.
    fn default_slots(seed: u64, timing: Timing, world: WorldSetup, home: StrategySource) -> RunConfig {
        RunConfig {
            version: RUN_CONFIG_VERSION,
            seed,
            timing,
            world,
            vision: VisionSetup { implementation: VisionKind::Pixels, calibration: None },
            estimator: EstimatorSetup::default(),
            strategy: StrategySetup { implementation: StrategyKind::Fsm, home },
            motion: MotionSetup::default(),
            radio: RadioSetup { implementation: RadioKind::Packet },
            field: FieldGeometry::MIROSOT,
            stats: Thresholds::default(),
        }
        .finish()
    }

    /// A headless match (no images, ground-truth vision), as tournaments,
    /// benchmarks and tests play them.
    pub fn headless(seed: u64, home: StrategySource, away: StrategySource) -> RunConfig {
        let mut config = RunConfig::simulated(seed, home, away);
        config.set_camera(None);
        config.vision.implementation = VisionKind::Truth;
        config
    }

    /// Footage from a camera, a video or pictures, through the default
    /// pipeline after the camera.
    pub fn footage(source: &str, timing: Timing, home: StrategySource) -> RunConfig {
        RunConfig::default_slots(0, timing, WorldSetup::Camera { source: source.to_owned(), h264: None }, home)
    }

    /// The simulated world's camera (`None`: no images).
    pub fn set_camera(&mut self, camera: Option<crate::sim::camera::CameraConfig>) {
        match &mut self.world {
            WorldSetup::Physics { physics, .. } => physics.camera = camera,
            WorldSetup::Kinematic { kinematic } => kinematic.camera = camera,
            WorldSetup::Firasim { firasim, .. } => firasim.camera = camera,
            WorldSetup::Camera { .. } | WorldSetup::Legacy { .. } => {}
        }
    }

    /// Derive every setting that follows from another, in one place: the
    /// simulated robots' dead time, the estimator's and the stuck
    /// detector's window all follow [`Timing`], and the world's seed the
    /// run's. Call after changing `timing` or `seed`.
    pub fn finish(mut self) -> RunConfig {
        let dead_time_ms = self.timing.dead_time_ms;
        match &mut self.world {
            WorldSetup::Physics { physics, .. } => {
                physics.dead_time_ms = dead_time_ms;
                physics.seed = self.seed;
            }
            WorldSetup::Kinematic { kinematic } => {
                kinematic.dead_time_ms = dead_time_ms;
                kinematic.seed = self.seed;
            }
            // Another simulator's dead time is its own: measured, not set.
            WorldSetup::Firasim { firasim, .. } => firasim.seed = self.seed,
            WorldSetup::Camera { .. } | WorldSetup::Legacy { .. } => {}
        }
        self.estimator.config_mut().dead_time_ms = dead_time_ms;
        let estimator = *self.estimator.config();
        // The stuck detector models the robot as the estimator does.
        let stuck = &mut self.motion.config.stuck;
        stuck.dead_time_frames = self.timing.dead_time_frames();
        stuck.dead_time_ms = dead_time_ms;
        stuck.frame_period_ms = self.timing.frame_period_ms();
        stuck.acceleration_mm_s2 = estimator.acceleration_mm_s2;
        stuck.smoothing = estimator.smoothing;
        self
    }

    /// Check what the types cannot: rates, the dead time, and that stored
    /// strategy texts still match their hashes. `origin` names the config in
    /// errors (a log's path, or "the command line").
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let invalid = |reason: String| ConfigError::Invalid { origin: origin.to_owned(), reason };
        if !(1..=RUN_CONFIG_VERSION).contains(&self.version) {
            return Err(invalid(format!("run configuration version {} is not one of 1 to {RUN_CONFIG_VERSION}", self.version)));
        }
        self.timing.validate().map_err(|r| invalid(format!("timing: {r}")))?;
        self.field.validate().map_err(|r| invalid(format!("field: {r}")))?;
        self.stats.validate().map_err(|r| invalid(format!("stats: {r}")))?;
        self.motion.config.stuck.validate().map_err(invalid)?;
        self.estimator.validate().map_err(invalid)?;
        // The simulator and its camera are built for MiroSot 5v5. Footage
        // of another field is read through a calibration that marks its
        // corners, so vision and the statistics measure on it (the
        // strategies and motion of a replay still assume MiroSot).
        if self.field != FieldGeometry::MIROSOT && !matches!(self.world, WorldSetup::Camera { .. }) {
            return Err(invalid(format!(
                "field: mi20's simulator plays on the MiroSot 5v5 field ({} x {} mm), not {} x {} mm; another field is for footage and for reading logs",
                FieldGeometry::MIROSOT.length_mm, FieldGeometry::MIROSOT.width_mm, self.field.length_mm, self.field.width_mm
            )));
        }
        let mut strategies = vec![("strategy.home", &self.strategy.home)];
        if let WorldSetup::Physics { away, .. } | WorldSetup::Firasim { away, .. } = &self.world {
            strategies.push(("world.away", away));
        }
        for (field, s) in strategies {
            if !s.intact() {
                return Err(invalid(format!(
                    "{field}: the stored text of strategy {:?} ({}) does not match its hash {}; the log was edited",
                    s.name, s.origin, s.content_hash
                )));
            }
        }
        Ok(())
    }

    /// As one JSON document, for the log's metadata.
    pub fn to_json(&self) -> String {
        // A struct of plain fields always serializes.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parse the metadata entry of a log; `origin` names the log in errors.
    pub fn from_json(origin: &str, json: &str) -> Result<RunConfig, ConfigError> {
        #[derive(Deserialize)]
        struct Version {
            version: u32,
        }
        let err = |e: serde_json::Error| ConfigError::Json { origin: origin.to_owned(), key: METADATA_KEY.to_owned(), reason: e.to_string() };
        let Version { version } = serde_json::from_str(json).map_err(err)?;
        if version > RUN_CONFIG_VERSION {
            return Err(ConfigError::TooNew { origin: origin.to_owned(), found: version });
        }
        let config: RunConfig = serde_json::from_str(json).map_err(err)?;
        config.validate(origin)?;
        Ok(config)
    }

    /// The run configuration of a log, from its `mi20` metadata: this
    /// layout, or the previous one (see [`legacy`]).
    /// What to tell a reader of a log whose mi20 metadata holds a run
    /// configuration that does not read (damaged, or of a build that wrote
    /// fields this one does not know): it is read all the same, but a
    /// replay would refuse it. `None` when it reads, or there is none.
    /// `meta` is the log's mi20 metadata record.
    pub fn unreadable_warning(origin: &str, meta: Option<&std::collections::BTreeMap<String, String>>) -> Option<String> {
        let meta = meta?;
        meta.get(METADATA_KEY)?;
        RunConfig::from_metadata(origin, meta)
            .err()
            .map(|e| format!("{e}: the log is read without its run configuration, and cannot be replayed"))
    }

    pub fn from_metadata(
        origin: &str,
        meta: &std::collections::BTreeMap<String, String>,
    ) -> Result<RunConfig, ConfigError> {
        match meta.get(METADATA_KEY) {
            Some(json) => RunConfig::from_json(origin, json),
            None => legacy::from_metadata(origin, meta),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stuck_window_and_the_estimator_follow_the_dead_time_and_the_frame_rate() {
        let mut c = RunConfig::simulated(3, StrategySource::builtin("one-three-rotational"), StrategySource::builtin("ball-chaser"));
        assert_eq!(c.motion.config.stuck.dead_time_frames, 3);
        c.timing = Timing::at_fps(60.0, 150.0);
        let c = c.finish();
        assert_eq!(c.motion.config.stuck.dead_time_frames, 9);
        assert_eq!(c.estimator.config().dead_time_ms, 150.0);
        // The detector's robot model is the estimator's, at this frame rate.
        let stuck = c.motion.config.stuck;
        assert_eq!((stuck.dead_time_ms, stuck.frame_period_ms), (150.0, c.timing.frame_period_ms()));
        assert_eq!((stuck.acceleration_mm_s2, stuck.smoothing), (c.estimator.config().acceleration_mm_s2, c.estimator.config().smoothing));
        let WorldSetup::Physics { physics, .. } = &c.world else { panic!("physics") };
        assert_eq!((physics.dead_time_ms, physics.seed), (150.0, 3));
    }

    #[test]
    fn a_run_config_round_trips_through_json_and_refuses_unknown_fields() {
        let c = RunConfig::simulated(7, StrategySource::builtin("two-two-wings"), StrategySource::builtin("ball-chaser"));
        let json = c.to_json();
        assert_eq!(RunConfig::from_json("t.mcap", &json).unwrap(), c);
        let typo = json.replacen("\"seed\":7", "\"seed\":7,\"sede\":1", 1);
        let e = RunConfig::from_json("t.mcap", &typo).unwrap_err().to_string();
        assert!(e.contains("t.mcap") && e.contains("sede"), "{e}");
        let newer = json.replacen("\"version\":2", "\"version\":9", 1);
        let e = RunConfig::from_json("t.mcap", &newer).unwrap_err().to_string();
        assert!(e.contains("version 9") && e.contains("update mi20"), "{e}");
    }

    #[test]
    fn version_one_had_no_field_and_no_thresholds_and_reads_as_mirosot() {
        let c = RunConfig::simulated(7, StrategySource::builtin("ball-chaser"), StrategySource::builtin("ball-chaser"));
        let mut value: serde_json::Value = serde_json::from_str(&c.to_json()).unwrap();
        let object = value.as_object_mut().unwrap();
        object.remove("field");
        object.remove("stats");
        object.insert("version".to_owned(), 1.into());
        let read = RunConfig::from_json("v1.mcap", &value.to_string()).unwrap();
        assert_eq!((read.version, read.field, read.stats), (1, FieldGeometry::MIROSOT, Thresholds::default()));
    }

    #[test]
    fn the_pipeline_runs_on_the_mirosot_field_and_sane_thresholds_only() {
        let mut c = RunConfig::simulated(7, StrategySource::builtin("ball-chaser"), StrategySource::builtin("ball-chaser"));
        c.field.length_mm = 9000.0;
        let e = c.validate("t.mcap").unwrap_err().to_string();
        assert!(e.contains("field") && e.contains("MiroSot") && e.contains("9000"), "{e}");
        c.field = FieldGeometry { goal_width_mm: 0.0, ..FieldGeometry::MIROSOT };
        let e = c.validate("t.mcap").unwrap_err().to_string();
        assert!(e.contains("field: goal_width_mm"), "{e}");
        c.field = FieldGeometry::MIROSOT;
        c.stats.shot_speed_mm_s = f64::NAN;
        let e = c.validate("t.mcap").unwrap_err().to_string();
        assert!(e.contains("stats: shot_speed_mm_s"), "{e}");
    }

    #[test]
    fn an_edited_strategy_text_no_longer_matches_its_hash() {
        let mut c = RunConfig::simulated(7, StrategySource::builtin("ball-chaser"), StrategySource::builtin("ball-chaser"));
        c.strategy.home.toml.push_str("\n# edited\n");
        let e = c.validate("t.mcap").unwrap_err().to_string();
        assert!(e.contains("strategy.home") && e.contains("does not match its hash"), "{e}");
        assert!(content_hash("").starts_with("sha256:e3b0c442"), "{}", content_hash(""));
    }

    #[test]
    fn strategies_resolve_by_name_or_path_and_errors_name_them() {
        assert_eq!(StrategySource::resolve("ball-chaser").unwrap().origin, "builtin:ball-chaser");
        let e = StrategySource::resolve("tiki-taka").unwrap_err().to_string();
        assert!(e.contains("tiki-taka") && e.contains("ball-chaser"), "{e}");
        let e = StrategySource::resolve("/nonexistent/strategy.toml").unwrap_err().to_string();
        assert!(e.contains("/nonexistent/strategy.toml") && e.contains("cannot read"), "{e}");
        let dir = std::env::temp_dir().join(format!("mi20-config-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("mine.toml");
        std::fs::write(&file, StrategySource::builtin("ball-chaser").toml.replacen("name = \"ball-chaser\"", "name = \"mine\"", 1)).unwrap();
        let s = StrategySource::resolve(file.to_str().unwrap()).unwrap();
        assert_eq!((s.name.as_str(), s.origin.as_str()), ("mine", file.to_str().unwrap()));
        assert!(s.intact() && s.load().is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
