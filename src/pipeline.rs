//! mi20's pipeline: its slots in order, the topics each slot writes, and
//! the registry that builds every implementation from a [`RunConfig`].
//!
//! Recording runs every slot; replay `--from SLOT` keeps the slots upstream
//! of SLOT recorded and runs SLOT and everything downstream of it.

use std::collections::BTreeSet;
use std::fmt;
use std::sync::Arc;

use crate::config::{EstimatorKind, EstimatorSetup, Implementation as _, MotionKind, RadioKind, RunConfig, StrategyKind, VisionKind, WorldSetup};
use crate::estimator::differences::Differences;
use crate::estimator::kalman::Kalman;
use crate::estimator::smith::Smith;
use crate::motion::Motion;
use crate::msg::v1::{Team, TeamColour};
use crate::msg::{Msg, Topic};
use crate::radio::RadioEncoder;
use crate::sim::ahead::{World, WorldThread};
use crate::sim::kinematic::KinematicWorld;
use crate::sim::physics::{Opponent, OpponentFactory, PhysicsWorld, Teams};
use crate::runtime::{boxed, Ctx, DynStage, Pipeline, Runner, Sink, Slot as PipelineSlot, StageError};
use crate::strategy::StrategyStage;
use crate::vision::calibration::VisionCalibration;
use crate::vision::truth::TruthVision;
use crate::vision::{PixelVision, VisionConfig};

/// A position in mi20's pipeline, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Slot {
    World,
    Vision,
    Estimator,
    Strategy,
    Motion,
    Radio,
}

impl Slot {
    /// Every slot, in pipeline order.
    pub const ALL: [Slot; 6] = [Slot::World, Slot::Vision, Slot::Estimator, Slot::Strategy, Slot::Motion, Slot::Radio];

    /// The slots a replay may start from: the world is what was recorded,
    /// and the radio only encodes what motion decided.
    pub const REPLAYABLE: [Slot; 4] = [Slot::Vision, Slot::Estimator, Slot::Strategy, Slot::Motion];

    pub fn name(self) -> &'static str {
        match self {
            Slot::World => "world",
            Slot::Vision => "vision",
            Slot::Estimator => "estimator",
            Slot::Strategy => "strategy",
            Slot::Motion => "motion",
            Slot::Radio => "radio",
        }
    }

    /// Topics the slot writes, whichever implementation fills it.
    pub fn outputs(self) -> Vec<Topic> {
        match self {
            Slot::World => vec![Topic::CameraImage, Topic::CameraVideo, Topic::CameraFrame, Topic::SimTruth, Topic::GameEvents],
            Slot::Vision => vec![Topic::VisionBlobs, Topic::VisionSnapshot],
            Slot::Estimator => vec![Topic::EstimatorWorld],
            Slot::Strategy => vec![Topic::StrategyObservations, Topic::StrategyDecisions, Topic::StrategyActions],
            Slot::Motion => vec![Topic::MotionVelocities, Topic::MotionPaths, Topic::MotionEvents],
            Slot::Radio => vec![Topic::RfPackets],
        }
    }

    /// The implementation `run` names for this slot.
    pub fn implementation(self, run: &RunConfig) -> &str {
        match self {
            Slot::World => run.world.name(),
            Slot::Vision => run.vision.implementation.name(),
            Slot::Estimator => run.estimator.kind().name(),
            Slot::Strategy => run.strategy.implementation.name(),
            Slot::Motion => run.motion.implementation.name(),
            Slot::Radio => run.radio.implementation.name(),
        }
    }
}

impl fmt::Display for Slot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The registry of mi20's stages: by slot and name, built from a run.
pub type Registry = crate::runtime::Registry<Slot, RunConfig>;

/// The `mi20` metadata record of a log of `run`: the tool and the command
/// line, the run configuration, and for readers that want them without
/// parsing it, the seed, the implementations, the vision and the frame
/// period.
pub fn recording_meta(run: &RunConfig, command_line: &str, mode: &str) -> crate::log::RecordingMeta {
    crate::log::RecordingMeta::new(command_line)
        .with("mode", mode)
        .with(crate::config::METADATA_KEY, run.to_json())
        .with("run_config_version", crate::config::RUN_CONFIG_VERSION.to_string())
        .with("seed", run.seed.to_string())
        .with("pipeline", serde_json::to_string(&implementations(run)).unwrap_or_default())
        .with("vision", run.vision.implementation.name())
        .with("strategy", format!("{} ({})", run.strategy.home.name, run.strategy.home.content_hash))
        .with("frame_period_ns", run.timing.frame_period_ns.to_string())
}

/// The implementation of every slot of `run`, by slot name, for the
/// metadata's `pipeline` and `replay_pipeline` entries
/// ([`Slot::implementation`] says which field holds each).
pub fn implementations(run: &RunConfig) -> std::collections::BTreeMap<String, String> {
    Slot::ALL.into_iter().map(|slot| (slot.name().to_owned(), slot.implementation(run).to_owned())).collect()
}

fn config_error(slot: Slot, implementation: &str, e: impl fmt::Display) -> StageError {
    StageError::Config { slot: slot.name().to_owned(), implementation: implementation.to_owned(), reason: e.to_string() }
}

/// Every implementation mi20 knows. The simulated worlds are named here;
/// every other slot's names and descriptions are its kind enum's
/// ([`crate::config::slots`]), and each factory builds from the typed
/// setup of its slot.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    r.register(Slot::World, "kinematic", "seeded kinematic world: unicycle robots, rolling ball, goals", |run| {
        Ok(boxed("kinematic", kinematic_world(run)?))
    });
    r.register(Slot::World, "physics", "rapier2d MiroSot field: robots with motors and tyres, the ball, a referee, an opponent strategy", |run| {
        Ok(boxed("physics", physics_world(run)?))
    });
    r.register(Slot::World, "firasim", "another simulator through the FIRASim protocol (rSim, FIRASim): our referee, an opponent strategy", |_| {
        Err(firasim_at_the_edge())
    });
    for &kind in VisionKind::ALL {
        r.register(Slot::Vision, kind.name(), kind.describe(), vision);
    }
    for &kind in EstimatorKind::ALL {
        r.register(Slot::Estimator, kind.name(), kind.describe(), |run| estimator(&run.estimator));
    }
    for &kind in StrategyKind::ALL {
        r.register(Slot::Strategy, kind.name(), kind.describe(), |run| match run.strategy.implementation {
            StrategyKind::Fsm => {
                let loaded = run.strategy.home.load().map_err(|e| config_error(Slot::Strategy, StrategyKind::Fsm.name(), e))?;
                Ok(boxed(StrategyKind::Fsm.name(), StrategyStage::new(loaded.strategy)))
            }
        });
    }
    for &kind in MotionKind::ALL {
        r.register(Slot::Motion, kind.name(), kind.describe(), |run| match run.motion.implementation {
            MotionKind::Thesis => Ok(boxed(MotionKind::Thesis.name(), Motion::new(run.motion.config))),
        });
    }
    for &kind in RadioKind::ALL {
        r.register(Slot::Radio, kind.name(), kind.describe(), |run| match run.radio.implementation {
            RadioKind::Packet => Ok(boxed(RadioKind::Packet.name(), RadioEncoder::default())),
        });
    }
    r
}

fn vision(run: &RunConfig) -> Result<Box<dyn DynStage>, StageError> {
    match run.vision.implementation {
        VisionKind::Pixels => Ok(boxed(VisionKind::Pixels.name(), pixel_vision(run)?)),
        VisionKind::Truth => Ok(boxed(VisionKind::Truth.name(), TruthVision { team: Team::Home, colour: TeamColour::Yellow })),
    }
}

fn estimator(setup: &EstimatorSetup) -> Result<Box<dyn DynStage>, StageError> {
    Ok(match setup {
        EstimatorSetup::Smith { config } => boxed(EstimatorKind::Smith.name(), Smith::new(*config)),
        EstimatorSetup::Kalman { config } => boxed(EstimatorKind::Kalman.name(), Kalman::new(*config)),
        EstimatorSetup::Differences { config } => boxed(EstimatorKind::Differences.name(), Differences::new(EstimatorKind::Differences.name(), 1.0, config)?),
        EstimatorSetup::Smoothed { config, alpha } => boxed(EstimatorKind::Smoothed.name(), Differences::new(EstimatorKind::Smoothed.name(), *alpha, config)?),
    })
}

/// A FIRASim world cannot be built from its configuration alone: its
/// sockets open at the edge ([`firasim_world`] takes them).
fn firasim_at_the_edge() -> StageError {
    config_error(Slot::World, "firasim", "another simulator's world is opened at the edge (its sockets)")
}

/// The world of `run` when it is another simulator through the FIRASim
/// protocol, talking through `transport` (the edge opens the sockets).
pub fn firasim_world(run: &RunConfig, transport: Box<dyn crate::sim::firasim::Transport>) -> Result<Box<dyn World>, StageError> {
    let err = |e: String| config_error(Slot::World, "firasim", e);
    let WorldSetup::Firasim { firasim, away } = &run.world else {
        return Err(err(format!("the run configuration describes a {} world", run.world.name())));
    };
    let home = run.strategy.home.load().map_err(|e| err(format!("home strategy: {e}")))?.strategy;
    let away_kick_off = away.load().map_err(|e| err(format!("away strategy: {e}")))?.strategy.kick_off;
    let opponent = PipelineOpponent::new(&opponent_run(run, away))?;
    let mut world = crate::sim::firasim::FiraWorld::new(firasim.clone(), transport, Box::new(opponent), (home.kick_off, away_kick_off)).map_err(err)?;
    if let Some(tops) = described_tops(run).map_err(|e| config_error(Slot::Vision, VisionKind::Pixels.name(), e))? {
        world.paint_tops(tops).map_err(|e| err(e.to_string()))?;
    }
    Ok(Box::new(world))
}

fn physics_world(run: &RunConfig) -> Result<PhysicsWorld, StageError> {
    let err = |e: String| config_error(Slot::World, "physics", e);
    let WorldSetup::Physics { physics, away } = &run.world else {
        return Err(err(format!("the run configuration describes a {} world", run.world.name())));
    };
    let home = run.strategy.home.load().map_err(|e| err(format!("home strategy: {e}")))?.strategy;
    let away_kick_off = away.load().map_err(|e| err(format!("away strategy: {e}")))?.strategy.kick_off;
    let teams = Teams { home_kick_off: home.kick_off, away_kick_off, away: opponent_factory(run, away) };
    let mut world = PhysicsWorld::new(physics.clone(), teams).map_err(err)?;
    if let Some(tops) = described_tops(run).map_err(|e| config_error(Slot::Vision, VisionKind::Pixels.name(), e))? {
        world.paint_tops(tops).map_err(|e| config_error(Slot::World, "physics", e))?;
    }
    Ok(world)
}

/// The opponent `away` of `run`, as the physics world plays it.
pub fn opponent_factory(run: &RunConfig, away: &crate::config::StrategySource) -> OpponentFactory {
    let away_run = opponent_run(run, away);
    Arc::new(move || Ok(Box::new(PipelineOpponent::new(&away_run)?) as Box<dyn Opponent>))
}

/// The robot tops `run`'s vision file describes, if it describes any: the
/// simulator's camera paints them.
fn described_tops(run: &RunConfig) -> Result<Option<crate::camera::tops::Tops>, crate::vision::VisionError> {
    match &run.vision.calibration {
        Some(file) => Ok(VisionCalibration::parse(&file.origin, &file.text)?.tops),
        None => Ok(None),
    }
}

/// The opponent's run: the away strategy through the Smith predictor and
/// the thesis motion with their defaults, at the run's frame rate and dead
/// time. Fixed whatever our own team runs, so only the strategies differ
/// between the teams unless a run says otherwise.
fn opponent_run(run: &RunConfig, away: &crate::config::StrategySource) -> RunConfig {
    let mut away_run = run.clone();
    away_run.strategy.home = away.clone();
    away_run.estimator = EstimatorSetup::default();
    away_run.motion = crate::config::MotionSetup::default();
    away_run.radio.implementation = RadioKind::Packet;
    away_run.finish()
}

/// The away team: the truth as it sees it, then our own estimator, strategy,
/// motion and radio stages from the registry, stepped by one runner.
struct PipelineOpponent {
    runner: Runner,
}

impl PipelineOpponent {
    fn new(run: &RunConfig) -> Result<PipelineOpponent, StageError> {
        let registry = registry();
        // The opponent reads the truth, not pixels; it plays in blue.
        let mut slots = vec![PipelineSlot::run(Slot::Vision.name(), boxed(VisionKind::Truth.name(), TruthVision { team: Team::Home, colour: TeamColour::Blue }))];
        for &slot in &Slot::ALL[2..] {
            slots.push(run_slot(&registry, slot, run)?);
        }
        Ok(PipelineOpponent { runner: Runner::new(Pipeline::new(slots), "") })
    }
}

impl Opponent for PipelineOpponent {
    fn step(&mut self, ctx: &Ctx, mirrored: &crate::msg::v1::SimTruth) -> Result<crate::msg::v1::RadioPacket, StageError> {
        self.runner.step(ctx, &[Msg::SimTruth(mirrored.clone())], &mut Discard)?;
        match self.runner.board().current(Topic::RfPackets) {
            Some(Msg::RadioPacket(p)) => Ok(p.clone()),
            _ => Err(StageError::failed("the opponent's radio sent no packet")),
        }
    }
}

/// A sink that keeps nothing: the opponent's messages, a warm-up's, a fork
/// played without a log.
pub struct Discard;

impl Sink for Discard {
    fn emit(&mut self, _: &str, _: u64, _: &Msg) -> Result<(), crate::runtime::SinkError> {
        Ok(())
    }
}

fn kinematic_world(run: &RunConfig) -> Result<KinematicWorld, StageError> {
    let WorldSetup::Kinematic { kinematic } = &run.world else {
        return Err(config_error(Slot::World, "kinematic", format!("the run configuration describes a {} world", run.world.name())));
    };
    let mut world = KinematicWorld::new(kinematic.clone()).map_err(|e| config_error(Slot::World, "kinematic", e))?;
    if let Some(tops) = described_tops(run).map_err(|e| config_error(Slot::Vision, VisionKind::Pixels.name(), e))? {
        world.paint_tops(tops).map_err(|e| config_error(Slot::World, "kinematic", e))?;
    }
    Ok(world)
}

/// The configuration of `run`'s pixel vision, and whether its field
/// geometry is fixed (a calibrated field, or the simulated lens) rather than
/// each image size's default.
fn pixel_vision_config(run: &RunConfig) -> Result<(VisionConfig, bool), crate::vision::VisionError> {
    let camera = run.world.camera().unwrap_or_default();
    let calibration = match &run.vision.calibration {
        Some(file) => VisionCalibration::parse(&file.origin, &file.text)?,
        None => VisionCalibration::default(),
    };
    let (w, h) = calibration.field.as_ref().map_or((camera.width_px, camera.height_px), |f| (f.width_px, f.height_px));
    let mut cfg = calibration.config_for(w, h)?;
    // Calibrated corners mark the run's field, whatever its size.
    if calibration.field.is_some() && run.field != crate::field::FieldGeometry::MIROSOT {
        cfg.field.size_mm = Some((run.field.length_mm, run.field.width_mm));
    }
    // A simulated camera's lens and framing are known exactly, as a
    // calibrated one's would be.
    let exact = calibration.field.is_none() && (crate::sim::camera::lens_for(&camera).is_some() || camera.framing != 1.0 || camera.height_mm > 0.0);
    if exact {
        let mut field = crate::sim::camera::field_for(&camera);
        field.lens = crate::sim::camera::lens_for(&camera);
        field.size_mm = cfg.field.size_mm;
        cfg.field = field;
    }
    Ok((cfg, calibration.field.is_some() || exact))
}

fn pixel_vision(run: &RunConfig) -> Result<PixelVision, StageError> {
    let err = |e: crate::vision::VisionError| config_error(Slot::Vision, VisionKind::Pixels.name(), e);
    let (cfg, fixed) = pixel_vision_config(run).map_err(err)?;
    let vision = if fixed { PixelVision::with_field(cfg) } else { PixelVision::new(cfg) };
    vision.map_err(err)
}

/// The camera geometry `run`'s pixel vision maps with, when it is fixed (a
/// calibrated field, a simulated lens): what the viewer's camera overlays
/// must project through. `None` for other vision, or the default geometry
/// of each image size.
pub fn camera_mapping(run: &RunConfig) -> Option<crate::camera::geometry::Mapping> {
    if run.vision.implementation != VisionKind::Pixels {
        return None;
    }
    // The geometry alone: no colour table is built for it.
    let (cfg, fixed) = pixel_vision_config(run).ok()?;
    if fixed { cfg.field.mapping().ok() } else { None }
}

/// The world `run` describes, for the run-ahead world thread.
pub fn build_world(run: &RunConfig) -> Result<Box<dyn World>, StageError> {
    match &run.world {
        WorldSetup::Physics { .. } => Ok(Box::new(physics_world(run)?)),
        WorldSetup::Kinematic { .. } => Ok(Box::new(kinematic_world(run)?)),
        WorldSetup::Firasim { .. } => Err(firasim_at_the_edge()),
        other => Err(StageError::UnknownImplementation {
            slot: Slot::World.name().to_owned(),
            name: other.name().to_owned(),
            known: "physics, kinematic, firasim".to_owned(),
        }),
    }
}

/// The physics world of `run`, put in `state`: the start of a fork.
pub fn fork_world(run: &RunConfig, state: &crate::sim::fork::ForkState) -> Result<Box<dyn World>, StageError> {
    let mut world = physics_world(run)?;
    world.fork(state)?;
    Ok(Box::new(world))
}

/// A simulated match: the world on its own thread, running ahead by its
/// dead time (see [`crate::sim::ahead`]), and every other slot in line.
/// Gives the same log as the world slot stepped in line.
pub struct SimMatch {
    world: WorldThread,
    world_name: String,
    runner: Runner,
    period_ns: u64,
    /// The packet of the last frame, when [`SimMatch::step_held`] held it.
    held: Option<Option<crate::msg::v1::RadioPacket>>,
    /// The match's first frame: the world thread counts from it.
    first: u64,
}

impl SimMatch {
    /// A match of `frames` frames, one every `run.timing.frame_period_ns`.
    pub fn new(registry: &Registry, run: &RunConfig, frames: u64) -> Result<SimMatch, StageError> {
        SimMatch::in_world(registry, run, build_world(run)?, 0, frames)
    }

    /// A match in a world already set up (a fork, see [`fork_world`]),
    /// playing frames `first .. first + frames`: the log times go on from
    /// the fork's.
    pub fn in_world(registry: &Registry, run: &RunConfig, world: Box<dyn World>, first: u64, frames: u64) -> Result<SimMatch, StageError> {
        let period_ns = run.timing.frame_period_ns;
        let runner = SimMatch::team(registry, run)?;
        let world = WorldThread::spawn(world, frames, move |k| Ctx::new(first + k, (first + k) * period_ns));
        Ok(SimMatch { world, world_name: run.world.name().to_owned(), runner, period_ns, held: None, first })
    }

    /// The match of [`SimMatch::new`] with the world stepped in line
    /// rather than ahead: the same match, bit for bit, where a change
    /// made after frame k acts from frame k + 1 ([`SimMatch::release`]).
    pub fn in_line(registry: &Registry, run: &RunConfig, frames: u64) -> Result<SimMatch, StageError> {
        let period_ns = run.timing.frame_period_ns;
        let runner = SimMatch::team(registry, run)?;
        let world = WorldThread::spawn_ahead(build_world(run)?, frames, 0, move |k| Ctx::new(k, k * period_ns));
        Ok(SimMatch { world, world_name: run.world.name().to_owned(), runner, period_ns, held: None, first: 0 })
    }

    /// Every slot of `run` after the world: our team.
    pub fn team(registry: &Registry, run: &RunConfig) -> Result<Runner, StageError> {
        let slots = Slot::ALL[1..].iter().map(|&slot| run_slot(registry, slot, run)).collect::<Result<_, _>>()?;
        Ok(Runner::new(Pipeline::new(slots), ""))
    }

    /// Our team from now on is `team` (a [`SimMatch::team`], warmed up):
    /// the old team's packets still on the air arrive.
    pub fn hand_over(&mut self, team: Runner) {
        self.runner = team;
    }

    /// [`SimMatch::step`], holding the frame's radio packet back until
    /// [`SimMatch::release`], so that changes to the world can go first.
    pub fn step_held(&mut self, frame: u64, sink: &mut dyn Sink) -> Result<(), StageError> {
        let packet = self.step_pipeline(frame, sink)?;
        self.held = Some(packet);
        Ok(())
    }

    /// Make `changes` to the world, then send the held packet: in a match
    /// [`SimMatch::in_line`], they act from the frame after the held one.
    pub fn release(&mut self, frame: u64, changes: Vec<crate::sim::ahead::Change>) {
        let at = frame.saturating_sub(self.first) + 1 + self.world.ahead();
        for change in changes {
            self.world.change(at, change);
        }
        if let Some(packet) = self.held.take() {
            self.world.send_radio(packet);
        }
    }

    /// Run every slot after the world over `frames`, the world's messages
    /// of frames before the first, as a log holds them, keeping nothing:
    /// the estimator, the state machines, their timers and the stuck
    /// detector then stand where they stood (a fork's start). Where a
    /// frame holds what vision logged and not the image, that stands in
    /// for vision (see [`Runner::warm`]).
    pub fn warm_up(&mut self, frames: &[crate::sim::fork::WarmFrame]) -> Result<(), StageError> {
        warm_up(&mut self.runner, frames)
    }

    /// Play frame `frame` (frames go in order from 0).
    pub fn step(&mut self, frame: u64, sink: &mut dyn Sink) -> Result<(), StageError> {
        let packet = self.step_pipeline(frame, sink)?;
        self.world.send_radio(packet);
        Ok(())
    }

    /// The world's frame through our team; its radio packet, not sent.
    fn step_pipeline(&mut self, frame: u64, sink: &mut dyn Sink) -> Result<Option<crate::msg::v1::RadioPacket>, StageError> {
        let ctx = Ctx::new(frame, frame * self.period_ns);
        let world = self.world.next_frame().map_err(|e| match e {
            StageError::Failed { reason, .. } => StageError::Failed { slot: "world".to_owned(), implementation: self.world_name.clone(), frame, reason },
            other => other,
        })?;
        self.runner.step(&ctx, &world, sink)?;
        Ok(match self.runner.board().current(Topic::RfPackets) {
            Some(Msg::RadioPacket(p)) => Some(p.clone()),
            _ => None,
        })
    }
}

/// Run `team` (a [`SimMatch::team`]) over `frames` as [`SimMatch::warm_up`]
/// does.
pub fn warm_up(team: &mut Runner, frames: &[crate::sim::fork::WarmFrame]) -> Result<(), StageError> {
    for f in frames {
        team.warm(&Ctx::new(f.frame, f.time_ns), &f.messages, &mut Discard)?;
    }
    Ok(())
}

fn run_slot(registry: &Registry, slot: Slot, run: &RunConfig) -> Result<PipelineSlot, StageError> {
    let stage: Box<dyn DynStage> = registry.build(slot, slot.implementation(run), run)?;
    Ok(PipelineSlot::run(slot.name(), stage))
}

/// A pipeline where every slot runs, the world in line.
pub fn record_pipeline(registry: &Registry, run: &RunConfig) -> Result<Pipeline, StageError> {
    let slots = Slot::ALL.iter().map(|&slot| run_slot(registry, slot, run)).collect::<Result<_, _>>()?;
    Ok(Pipeline::new(slots))
}

/// The pipeline of footage (live or imported): the camera's frames are the
/// world, and every slot after it runs.
pub fn camera_pipeline(registry: &Registry, run: &RunConfig) -> Result<Pipeline, StageError> {
    let mut slots = vec![PipelineSlot::recorded(Slot::World.name(), vec![Topic::CameraImage, Topic::CameraVideo, Topic::CameraFrame])];
    for &slot in &Slot::ALL[1..] {
        slots.push(run_slot(registry, slot, run)?);
    }
    Ok(Pipeline::new(slots))
}

/// A replay pipeline: slots before `from` are recorded and re-emit the
/// topics of theirs the log holds (`present`); `from` and later slots run
/// the implementations `run` names. `overridden` lists the slots the user
/// swapped, which must not be upstream of `from`.
pub fn replay_pipeline(
    registry: &Registry,
    from: Slot,
    run: &RunConfig,
    overridden: &[Slot],
    present: &BTreeSet<Topic>,
) -> Result<Pipeline, StageError> {
    if !Slot::REPLAYABLE.contains(&from) {
        return Err(StageError::UnknownSlot {
            slot: from.name().to_owned(),
            known: format!("{} (a replay keeps the world recorded and re-runs from one of these)", names(&Slot::REPLAYABLE)),
        });
    }
    if let Some(&slot) = overridden.iter().find(|&&s| s < from) {
        return Err(StageError::Config {
            slot: slot.name().to_owned(),
            implementation: slot.implementation(run).to_owned(),
            reason: format!("slot {slot} is upstream of --from {from} and stays recorded; replay --from {slot} to swap it"),
        });
    }
    let mut slots = Vec::new();
    for slot in Slot::ALL {
        if slot < from {
            let outputs: Vec<Topic> = slot.outputs().into_iter().filter(|t| present.contains(t)).collect();
            slots.push(PipelineSlot::recorded(slot.name(), outputs));
        } else {
            slots.push(run_slot(registry, slot, run)?);
        }
    }
    Ok(Pipeline::new(slots))
}

/// `a, b, c` of some slots' names.
pub fn names(slots: &[Slot]) -> String {
    slots.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
}
