//! What a command asks of a run, typed, and the one place a
//! [`RunConfig`] is assembled from it.
//!
//! The command line parses its options into a [`MatchRequest`] (or a
//! [`FootageRequest`]), reading any file it names at the edge, and hands it
//! here; nothing after this reads an option or a file.

use super::{ConfigError, EstimatorKind, EstimatorSetup, RunConfig, StrategySource, TextFile, Thresholds, Timing, VisionKind, WorldSetup};
use crate::estimator::EstimatorConfig;
use crate::field::FieldGeometry;
use crate::sim::camera::CameraConfig;
use crate::sim::kinematic::{HomeDriver, KinematicConfig};
use crate::sim::physics::PhysicsConfig;
use crate::vision::calibration::VisionCalibration;

/// The simulated worlds a match is played in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SimWorldKind {
    /// The rapier2d field, a referee and an opponent strategy.
    Physics,
    /// The small scripted world; its opponents follow no strategy.
    Kinematic,
    /// Another simulator through the FIRASim protocol (rSim, FIRASim).
    Firasim,
}

/// A simulated match as a command asks for it.
#[derive(Clone, Debug)]
pub struct MatchRequest {
    pub seed: u64,
    pub world: SimWorldKind,
    pub home: StrategySource,
    pub away: StrategySource,
    /// The synthetic camera; `None` records no images (and sees the truth).
    pub camera: Option<CameraConfig>,
    pub jpeg_quality: i32,
    /// The FIRASim world's addresses: environments in, commands out.
    pub firasim_addrs: (String, String),
    /// Length of a half, s.
    pub half_s: f64,
    pub vision: VisionKind,
    /// A vision file: its colours and tops (the simulator's camera has its
    /// own field, so it may not mark corners).
    pub calibration: Option<TextFile>,
    pub estimator: EstimatorKind,
    /// The estimator's settings, as `calibrate dead-time` writes them.
    pub estimator_config: Option<EstimatorConfig>,
    pub camera_fps: f64,
    /// The dead time; without one, the estimator config's, else 99 ms.
    pub dead_time_ms: Option<f64>,
    /// A field file's field and thresholds (the field must be MiroSot's).
    pub field: Option<FieldChoice>,
    /// A world file's settings of our physics world (`calibrate world`
    /// writes them; they are checked where the file is read), and where
    /// they came from.
    pub world_file: Option<(String, crate::sim::calibrate::WorldFit)>,
}

/// A field and the statistics' thresholds, as a field file gives them.
#[derive(Clone, Debug)]
pub struct FieldChoice {
    /// How the user named it, for messages (`--field vss`).
    pub origin: String,
    pub geometry: FieldGeometry,
    pub thresholds: Thresholds,
}

/// Footage from a camera, a video or pictures, as `live` and `import` ask.
#[derive(Clone, Debug)]
pub struct FootageRequest {
    /// The camera, the file or the folder, for the metadata.
    pub source: String,
    pub frame_period_ns: u64,
    pub home: StrategySource,
    pub calibration: Option<TextFile>,
    pub estimator_config: Option<EstimatorConfig>,
    pub field: Option<FieldChoice>,
}

impl RunConfig {
    /// The run of a simulated match, checked whole; `origin` names the
    /// request in errors ("the command line").
    pub fn for_match(request: &MatchRequest, origin: &str) -> Result<RunConfig, ConfigError> {
        let invalid = |reason: String| ConfigError::Invalid { origin: origin.to_owned(), reason };
        let r = request;
        let fitted = r.world_file.as_ref().map(|(_, f)| f.dead_time_ms);
        let dead_time_ms = r.dead_time_ms.or(fitted).or(r.estimator_config.map(|e| e.dead_time_ms)).unwrap_or(99.0);
        if let Some((file, _)) = &r.world_file
            && r.world != SimWorldKind::Physics
        {
            return Err(invalid(format!("{file}: a world file sets our physics world, and this match plays in another")));
        }
        let mut run = RunConfig::simulated(r.seed, r.home.clone(), r.away.clone());
        run.world = match (r.world, run.world) {
            (SimWorldKind::Kinematic, _) => WorldSetup::Kinematic {
                kinematic: KinematicConfig { home_driver: HomeDriver::Radio, camera: r.camera, jpeg_quality: r.jpeg_quality, ..KinematicConfig::default() },
            },
            (SimWorldKind::Physics, WorldSetup::Physics { physics, away }) => {
                let mut physics = PhysicsConfig { camera: r.camera, half_s: r.half_s, jpeg_quality: r.jpeg_quality, ..physics };
                if let Some((_, fit)) = &r.world_file {
                    fit.apply(&mut physics);
                }
                WorldSetup::Physics { physics, away }
            }
            (SimWorldKind::Physics, other) => other,
            (SimWorldKind::Firasim, WorldSetup::Physics { away, .. }) => WorldSetup::Firasim {
                firasim: crate::sim::firasim::FiraConfig {
                    vision_addr: r.firasim_addrs.0.clone(),
                    command_addr: r.firasim_addrs.1.clone(),
                    camera: r.camera,
                    half_s: r.half_s,
                    jpeg_quality: r.jpeg_quality,
                    ..Default::default()
                },
                away,
            },
            (SimWorldKind::Firasim, other) => other,
        };
        run.vision.implementation = if r.camera.is_none() { VisionKind::Truth } else { r.vision };
        if let Some(file) = &r.calibration {
            let calibration = VisionCalibration::parse(&file.origin, &file.text).map_err(|e| invalid(e.to_string()))?;
            if calibration.field.is_some() {
                return Err(invalid(format!(
                    "{}: the simulator's camera has its own field geometry; a [field] section is for real footage (live, import, replay)",
                    file.origin
                )));
            }
            run.vision.calibration = Some(file.clone());
        }
        run.estimator = EstimatorSetup::new(r.estimator, r.estimator_config.unwrap_or_default());
        run.timing = Timing::at_fps(r.camera_fps, dead_time_ms);
        if let Some(field) = &r.field {
            // A field file may set the statistics' thresholds; the field
            // itself is the one the simulator builds.
            if field.geometry != FieldGeometry::MIROSOT {
                return Err(invalid(format!(
                    "{}: the simulator, its camera and the strategies play on MiroSot 5v5 only; another field is for import, live and the readers",
                    field.origin
                )));
            }
            run.stats = field.thresholds;
        }
        let run = run.finish();
        run.validate(origin)?;
        Ok(run)
    }

    /// The run of footage, checked whole. A vision file that marks the
    /// field's corners measures the run's field; without corners, vision
    /// takes the image's default geometry, which only fits MiroSot.
    pub fn for_footage(request: &FootageRequest, origin: &str) -> Result<RunConfig, ConfigError> {
        let invalid = |reason: String| ConfigError::Invalid { origin: origin.to_owned(), reason };
        let r = request;
        let dead_time_ms = r.estimator_config.map_or(99.0, |e| e.dead_time_ms);
        let timing = Timing { frame_period_ns: r.frame_period_ns, dead_time_ms };
        let mut run = RunConfig::footage(&r.source, timing, r.home.clone());
        if let Some(e) = r.estimator_config {
            *run.estimator.config_mut() = e;
        }
        let mut marks_corners = false;
        if let Some(file) = &r.calibration {
            let calibration = VisionCalibration::parse(&file.origin, &file.text).map_err(|e| invalid(e.to_string()))?;
            marks_corners = calibration.field.is_some();
            run.vision.calibration = Some(file.clone());
        }
        if let Some(field) = &r.field {
            if field.geometry != FieldGeometry::MIROSOT && !marks_corners {
                return Err(invalid(format!(
                    "{}: vision can map another field only through a calibration whose [field] marks its corners (--calibration)",
                    field.origin
                )));
            }
            run.field = field.geometry;
            run.stats = field.thresholds;
        }
        let run = run.finish();
        run.validate(origin)?;
        Ok(run)
    }
}
