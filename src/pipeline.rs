//! The mi20 pipeline: the order of its slots, the topics each slot writes,
//! and the registry of every stage implementation by name.
//!
//! Recording runs every slot; replay `--from SLOT` keeps the slots upstream of
//! SLOT recorded and runs SLOT and everything downstream of it.

use std::collections::{BTreeMap, BTreeSet};

use crate::estimator::differences::Differences;
use crate::estimator::kalman::Kalman;
use crate::estimator::smith::Smith;
use crate::estimator::EstimatorConfig;
use crate::msg::v1::{Team, TeamColour};
use crate::motion::{Motion, MotionConfig};
use crate::msg::Topic;
use crate::radio::RadioEncoder;
use crate::strategy::file::load as load_strategy;
use crate::strategy::StrategyStage;
use crate::sim::kinematic::{KinematicConfig, KinematicWorld};
use crate::sim::physics::{PhysicsConfig, PhysicsWorld};
use crate::msg::Msg;
use crate::sim::ahead::{World, WorldThread};
use crate::stage::{boxed, Ctx, Pipeline, Registry, Runner, Sink, Slot, StageConfig, StageError};
use crate::sim::camera::CameraConfig;
use crate::vision::truth::TruthVision;
use crate::vision::calibration::VisionCalibration;
use crate::vision::PixelVision;

/// Slots in pipeline order.
pub const SLOTS: [&str; 6] = ["world", "vision", "estimator", "strategy", "motion", "radio"];

/// Slots a replay may start from.
pub const REPLAY_FROM: [&str; 4] = ["vision", "estimator", "strategy", "motion"];

/// Topics each slot writes, whichever implementation fills it.
pub fn slot_outputs(slot: &str) -> Vec<Topic> {
    match slot {
        "world" => vec![Topic::CameraImage, Topic::CameraFrame, Topic::SimTruth, Topic::GameEvents],
        "vision" => vec![Topic::VisionBlobs, Topic::VisionSnapshot],
        "estimator" => vec![Topic::EstimatorWorld],
        "strategy" => vec![Topic::StrategyObservations, Topic::StrategyDecisions, Topic::StrategyActions],
        "motion" => vec![Topic::MotionVelocities, Topic::MotionPaths, Topic::MotionEvents],
        "radio" => vec![Topic::RfPackets],
        _ => Vec::new(),
    }
}

fn config_error(slot: &str, implementation: &str, e: impl std::fmt::Display) -> StageError {
    StageError::Config { slot: slot.to_owned(), implementation: implementation.to_owned(), reason: e.to_string() }
}

fn estimator_config(config: &StageConfig) -> Result<EstimatorConfig, StageError> {
    serde_json::from_value(config.get("estimator").cloned().unwrap_or_else(|| serde_json::json!({})))
        .map_err(|e| config_error("estimator", "smith", e))
}

/// Every implementation mi20 knows.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    r.register("world", "kinematic", "seeded kinematic world: unicycle robots, rolling ball, goals", |config| {
        let cfg: KinematicConfig =
            serde_json::from_value(config.get("world").cloned().unwrap_or_else(|| serde_json::json!({}))).map_err(|e| config_error("world", "kinematic", e))?;
        let world = KinematicWorld::new(cfg).map_err(|e| config_error("world", "kinematic", e))?;
        Ok(boxed("kinematic", world))
    });
    r.register("world", "physics", "rapier2d MiroSot field: robots with motors and tyres, the ball, a referee, an opponent strategy", |config| {
        let cfg: PhysicsConfig =
            serde_json::from_value(config.get("world").cloned().unwrap_or_else(|| serde_json::json!({}))).map_err(|e| config_error("world", "physics", e))?;
        let world = PhysicsWorld::new(cfg).map_err(|e| config_error("world", "physics", e))?;
        Ok(boxed("physics", world))
    });
    r.register("vision", "pixels", "OpenCV vision on /camera/image: segmentation, blobs, patch identification", |config| {
        let camera: CameraConfig = serde_json::from_value(config.pointer("/world/camera").cloned().unwrap_or_else(|| serde_json::json!({})))
            .map_err(|e| config_error("vision", "pixels", e))?;
        let calibration = match config.pointer("/vision/calibration_toml").and_then(|v| v.as_str()) {
            Some(text) => VisionCalibration::parse("the log's vision calibration", text).map_err(|e| config_error("vision", "pixels", e))?,
            None => VisionCalibration::default(),
        };
        let (w, h) = calibration.field.as_ref().map_or((camera.width_px, camera.height_px), |f| (f.width_px, f.height_px));
        let mut cfg = calibration.config_for(w, h).map_err(|e| config_error("vision", "pixels", e))?;
        // A simulated lens is known exactly, as a calibrated one would be.
        let lens = crate::sim::camera::lens_for(&camera).filter(|_| calibration.field.is_none());
        if lens.is_some() {
            cfg.field.lens = lens;
        }
        let vision = if calibration.field.is_some() || lens.is_some() { PixelVision::with_field(cfg) } else { PixelVision::new(cfg) }
            .map_err(|e| config_error("vision", "pixels", e))?;
        Ok(boxed("pixels", vision))
    });
    r.register("vision", "truth", "snapshot from /sim/truth: every robot seen at its true pose", |_| {
        Ok(boxed("truth", TruthVision { team: Team::Home, colour: TeamColour::Yellow }))
    });
    r.register("estimator", "smith", "smoothed differences plus the Smith predictor over the control history", |config| {
        Ok(boxed("smith", Smith::new(estimator_config(config)?)))
    });
    r.register("estimator", "kalman", "EKF per robot driven by the control history; constant-velocity ball filter", |config| {
        Ok(boxed("kalman", Kalman::new(estimator_config(config)?)))
    });
    r.register("estimator", "differences", "raw finite differences of consecutive snapshots", |_| {
        Ok(boxed("differences", Differences::new("differences", 1.0)?))
    });
    r.register("strategy", "fsm", "the thesis FSM engine running the strategy named by config strategy.home", |config| {
        let name = config.pointer("/strategy/home").and_then(|v| v.as_str()).unwrap_or("ball-chaser");
        let loaded = load_strategy(name).map_err(|e| config_error("strategy", "fsm", e))?;
        Ok(boxed("fsm", StrategyStage::new(loaded.strategy)))
    });
    r.register("motion", "thesis", "cosine/pursuit per action, avoidance from config, stuck recovery", |config| {
        let cfg: MotionConfig = serde_json::from_value(config.get("motion").cloned().unwrap_or_else(|| serde_json::json!({})))
            .map_err(|e| config_error("motion", "thesis", e))?;
        Ok(boxed("thesis", Motion::new(cfg)))
    });
    r.register("radio", "packet", "26-byte wheel-speed packets, one per frame", |_| {
        Ok(boxed("packet", RadioEncoder::default()))
    });
    r.register("estimator", "smoothed", "exponentially smoothed differences (alpha 0.3)", |_| {
        Ok(boxed("smoothed", Differences::new("smoothed", 0.3)?))
    });
    r
}

/// The implementation of each slot that a recording uses by default.
pub fn default_implementations() -> BTreeMap<String, String> {
    [
        ("world", "physics"),
        ("vision", "pixels"),
        ("estimator", "smith"),
        ("strategy", "fsm"),
        ("motion", "thesis"),
        ("radio", "packet"),
    ]
        .into_iter()
        .map(|(s, i)| (s.to_owned(), i.to_owned()))
        .collect()
}

/// The default implementations of the slots after the camera: what footage
/// (imported or live) runs through.
pub fn camera_implementations() -> BTreeMap<String, String> {
    let mut implementations = default_implementations();
    implementations.remove("world");
    implementations
}

/// The world named `name`, built from the config's `world` table, for the
/// run-ahead world thread.
pub fn build_world(name: &str, config: &StageConfig) -> Result<Box<dyn World>, StageError> {
    let table = config.get("world").cloned().unwrap_or_else(|| serde_json::json!({}));
    match name {
        "physics" => {
            let cfg: PhysicsConfig = serde_json::from_value(table).map_err(|e| config_error("world", name, e))?;
            Ok(Box::new(PhysicsWorld::new(cfg).map_err(|e| config_error("world", name, e))?))
        }
        "kinematic" => {
            let cfg: KinematicConfig = serde_json::from_value(table).map_err(|e| config_error("world", name, e))?;
            Ok(Box::new(KinematicWorld::new(cfg).map_err(|e| config_error("world", name, e))?))
        }
        other => Err(StageError::UnknownImplementation { slot: "world".to_owned(), name: other.to_owned(), known: "physics, kinematic".to_owned() }),
    }
}

/// A simulated match: the world on its own thread, running ahead by its
/// dead time (see [`crate::sim::ahead`]), and every other slot in line.
/// Gives the same log as the world slot stepped in line.
pub struct SimMatch {
    world: WorldThread,
    world_name: String,
    runner: Runner,
    period_ns: u64,
}

impl SimMatch {
    /// A match of `frames` frames, one every `period_ns`.
    pub fn new(
        registry: &Registry,
        implementations: &BTreeMap<String, String>,
        config: &StageConfig,
        frames: u64,
        period_ns: u64,
    ) -> Result<SimMatch, StageError> {
        let world_name = implementations.get("world").map_or("physics", String::as_str);
        let world = build_world(world_name, config)?;
        let mut rest = implementations.clone();
        rest.remove("world");
        let runner = Runner::new(record_pipeline(registry, &rest, config)?, "");
        let world = WorldThread::spawn(world, frames, move |k| Ctx::new(k, k * period_ns));
        Ok(SimMatch { world, world_name: world_name.to_owned(), runner, period_ns })
    }

    /// Play frame `frame` (frames go in order from 0).
    pub fn step(&mut self, frame: u64, sink: &mut dyn Sink) -> Result<(), StageError> {
        let ctx = Ctx::new(frame, frame * self.period_ns);
        let world = self.world.next_frame().map_err(|e| match e {
            StageError::Failed { reason, .. } => StageError::Failed { slot: "world".to_owned(), implementation: self.world_name.clone(), frame, reason },
            other => other,
        })?;
        self.runner.step(&ctx, &world, sink)?;
        let packet = match self.runner.board().current(Topic::RfPackets) {
            Some(Msg::RadioPacket(p)) => Some(p.clone()),
            _ => None,
        };
        self.world.send_radio(packet);
        Ok(())
    }
}

/// A pipeline where every slot in `implementations` runs.
pub fn record_pipeline(
    registry: &Registry,
    implementations: &BTreeMap<String, String>,
    config: &StageConfig,
) -> Result<Pipeline, StageError> {
    let mut slots = Vec::new();
    for slot in SLOTS {
        if let Some(name) = implementations.get(slot) {
            slots.push(Slot::run(slot, registry.build(slot, name, config)?));
        }
    }
    Ok(Pipeline::new(slots))
}

/// A replay pipeline: slots before `from` are recorded, `from` and later
/// slots run. `recorded` names the implementation each slot had in the log;
/// `overrides` swaps in others by slot; `present` lists the topics the log
/// holds, which is what a recorded slot re-emits.
pub fn replay_pipeline(
    registry: &Registry,
    from: &str,
    recorded: &BTreeMap<String, String>,
    overrides: &BTreeMap<String, String>,
    present: &BTreeSet<Topic>,
    config: &StageConfig,
) -> Result<Pipeline, StageError> {
    let Some(start) = SLOTS.iter().position(|s| *s == from).filter(|_| REPLAY_FROM.contains(&from)) else {
        return Err(StageError::UnknownSlot { slot: from.to_owned(), known: REPLAY_FROM.join(", ") });
    };
    for slot in overrides.keys() {
        let position = SLOTS.iter().position(|s| s == slot);
        if position.is_none_or(|p| p < start) {
            return Err(StageError::Config {
                slot: slot.clone(),
                implementation: overrides[slot].clone(),
                reason: format!("slot {slot:?} is upstream of --from {from} and stays recorded; replay --from {slot} to swap it"),
            });
        }
    }
    let mut slots = Vec::new();
    for (i, slot) in SLOTS.iter().enumerate() {
        let chosen = overrides.get(*slot).or_else(|| recorded.get(*slot));
        if i < start {
            let outputs: Vec<Topic> = slot_outputs(slot).into_iter().filter(|t| present.contains(t)).collect();
            if recorded.contains_key(*slot) || !outputs.is_empty() {
                slots.push(Slot::recorded(slot, outputs));
            }
        } else if let Some(name) = chosen {
            slots.push(Slot::run(slot, registry.build(slot, name, config)?));
        }
    }
    Ok(Pipeline::new(slots))
}
