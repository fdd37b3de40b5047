//! The display channels: what a match looks like in Foxglove, or in any
//! MCAP client that knows Foxglove's well-known schemas, derived from the
//! pipeline's own messages. Pure conversion: messages in, encoded Foxglove
//! messages out; the log sink and the live server write them.
//!
//! | channel | schema | what |
//! |---|---|---|
//! | `/scene/layout` | `foxglove.SceneUpdate` | the field: its surface and lines, once, at the first frame |
//! | `/scene/field` | `foxglove.SceneUpdate` | each frame: every robot the estimator tracks as an oriented box labelled with id, role, state and plan, the ball, targets and planned paths, and the simulator's truth as pale boxes when the log has it, where it differs from what is tracked |
//! | `/tf` | `foxglove.FrameTransforms` | the `field` frame (metres, +x towards the opponent's goal, z up) under `world` |
//! | `/camera/annotations` | `foxglove.ImageAnnotations` | vision's blobs as boxes and the identified robots and the ball as rings, in the camera's pixels |
//! | `/log` | `foxglove.Log` | game events, stuck detection and recovery, and each transition that changed a robot's state or plan |
//! | `/scene/points` | `foxglove.PointCloud` | the tracked robots (corners and front) and the ball as coloured points |
//! | `/scene/lines` | `foxglove.PointCloud` | the field's lines as points, once, at the first frame |
//!
//! The field is a topic of its own, written once: it is a quarter of a
//! frame's scene, and Foxglove, after a seek, shows each topic's latest
//! message, which on `/scene/layout` is always the field.
//!
//! A pale truth box is drawn only where it would show something: where no
//! tracked robot of its team lies within [`TRUTH_SHOWN_MM`] and
//! [`TRUTH_SHOWN_RAD`] of it. Where vision reads the truth (a headless
//! match), our robots' and the ball's boxes would lie exactly under the
//! tracked ones: 13 % of every scene's bytes (8.4 against 7.3 KB).
//!
//! The two point clouds are for Rerun's own MCAP import (`rerun LOG.mcap`,
//! `rerun mcap convert`): Rerun 0.36 draws `foxglove.PointCloud`,
//! `foxglove.FrameTransforms`, `foxglove.Log` and the camera image, but not
//! `foxglove.SceneUpdate` or `foxglove.ImageAnnotations`.
//!
//! A replay's display: [`Display::replay`] shows a replay's own outputs
//! (the `/replay` channels) where they replace the recorded ones, and the
//! recorded messages of every topic the replay does not recompute, on the
//! per-frame channels under the same prefix ([`REPLAY_CHANNELS`]). Open
//! `/replay/scene/field` beside `/scene/field` to see what the changed
//! strategy would have decided and where it would have driven, over the
//! recorded match.
//!
//! This file gathers a frame's messages and writes its channels; each
//! picture is drawn in a room of its own: the scene (`scene.rs`), the
//! point clouds (`points.rs`), the camera annotations (`annotations.rs`)
//! and the log lines (`log_lines.rs`).
//!
//! A frame's display goes out when the frame is complete: at the first
//! message of a later log time, or at [`Display::finish`]. Everything is
//! taken from the messages, so the same log gives the same display bytes.

use std::collections::{BTreeMap, BTreeSet};

use foxglove::messages::{
    line_primitive, log, packed_element_field, points_annotation, scene_entity_deletion, ArrowPrimitive, CircleAnnotation, Color,
    CubePrimitive, FrameTransform, FrameTransforms, ImageAnnotations, KeyValuePair, LinePrimitive, Log,
    PackedElementField, Point2, Point3, PointCloud, PointsAnnotation, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate, SpherePrimitive,
    TextAnnotation, TextPrimitive, Timestamp, Vector3,
};
use prost::Message as _;

use crate::field::{FieldGeometry, BALL_DIAMETER_MM};
use crate::msg::v1::{
    Blobs, ColourClass, GameEvent, GameEventKind, MotionEvent, MotionEventKind, MotionPaths, SimTruth, Snapshot,
    Team, TeamColour, WorldData,
};
use crate::msg::{Msg, Topic};
use crate::palette::{self, ORANGE, TARGET, WHITE};
use crate::camera::geometry::Mapping;
pub use crate::msg::channels::*;

mod annotations;
mod log_lines;
mod points;
mod scene;

use points::Cloud;
use scene::layout;

/// The frame every scene entity is in.
pub const FIELD_FRAME: &str = "field";
/// The truth is drawn where it is further than this from the tracked
/// position, mm...
pub const TRUTH_SHOWN_MM: f64 = 1.0;
/// ...or its heading further than this from the tracked heading, rad.
pub const TRUTH_SHOWN_RAD: f64 = 0.01;

/// A scene entity in the field's frame at `ts`.
fn scene_entity(ts: Option<Timestamp>, id: String, metadata: Vec<KeyValuePair>) -> SceneEntity {
    SceneEntity { timestamp: ts, frame_id: FIELD_FRAME.to_owned(), id, metadata, ..SceneEntity::default() }
}

/// One encoded display message.
#[derive(Clone, Debug, PartialEq)]
pub struct DisplayMsg {
    pub channel: &'static str,
    pub schema_name: &'static str,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

fn schema_of(channel: &'static str) -> &'static str {
    let recorded = REPLAY_CHANNELS.iter().find(|(_, r)| *r == channel).map_or(channel, |(c, _)| *c);
    CHANNELS.iter().find(|(c, _)| *c == recorded).map_or("", |(_, s)| *s)
}

/// What one frame's messages said.
#[derive(Default)]
struct FrameMsgs {
    world: Option<WorldData>,
    snapshot: Option<Snapshot>,
    blobs: Option<Blobs>,
    paths: Option<MotionPaths>,
    truth: Option<SimTruth>,
    /// This frame's decisions, without their transition traces.
    players: Vec<Player>,
    events: Vec<GameEvent>,
    motion: Vec<MotionEvent>,
}

/// The running conversion of one log's (unprefixed) messages.
pub struct Display {
    mapping: Option<Mapping>,
    home_colour: TeamColour,
    /// Log time of the frame being gathered.
    t_ns: Option<u64>,
    frame: FrameMsgs,
    /// The last decision of each robot, and the label drawn from it.
    labels: BTreeMap<u32, (Player, String)>,
    /// Each robot's entity ids and its id as text, made once.
    names: BTreeMap<(i32, u32), Names>,
    /// `/scene/layout` and `/scene/lines` have been written.
    layout_sent: bool,
    /// The field the log states: its lines and its robots' size.
    field: FieldGeometry,
    /// For a replay's display, the topics the replay recomputes: their
    /// recorded messages are not shown. `None` shows the log's own channels.
    recomputed: Option<BTreeSet<Topic>>,
}

impl Display {
    /// A display; `mapping` places field points in the camera's pixels.
    /// Without one (vision finds the field itself), the default framing of
    /// the camera's picture size stands in, as `export video` draws it.
    pub fn new(mapping: Option<Mapping>, field: FieldGeometry) -> Display {
        Display {
            mapping,
            field,
            home_colour: TeamColour::Yellow,
            t_ns: None,
            frame: FrameMsgs::default(),
            labels: BTreeMap::new(),
            names: BTreeMap::new(),
            layout_sent: false,
            recomputed: None,
        }
    }

    /// The display of a replay that recomputes `recomputed`: its outputs on
    /// [`REPLAY_PREFIX`] in place of the recorded messages of those topics,
    /// over the recorded rest, written to [`REPLAY_CHANNELS`]. The field,
    /// its lines and the transform are the recorded display's.
    pub fn replay(mapping: Option<Mapping>, field: FieldGeometry, recomputed: BTreeSet<Topic>) -> Display {
        Display { recomputed: Some(recomputed), ..Display::new(mapping, field) }
    }

    /// The channels this display writes, with their schemas.
    pub fn channels(&self) -> Vec<(&'static str, &'static str)> {
        CHANNELS.iter().filter_map(|&(c, _)| self.channel(c)).map(|c| (c, schema_of(c))).collect()
    }

    /// Whether this display shows a message of `topic` on `prefix`. A
    /// replay's display leaves the referee's events to the recorded `/log`.
    fn shows(&self, prefix: &str, topic: Topic) -> bool {
        match &self.recomputed {
            None => prefix.is_empty(),
            Some(_) if topic == Topic::GameEvents => false,
            Some(recomputed) if prefix.is_empty() => !recomputed.contains(&topic),
            Some(_) => prefix == REPLAY_PREFIX,
        }
    }

    /// The channel this display writes `channel`'s messages on, if it
    /// writes them: a replay's display writes a channel only when the
    /// replay recomputes something it draws, so it never repeats the
    /// recorded display.
    fn channel(&self, channel: &'static str) -> Option<&'static str> {
        let Some(recomputed) = &self.recomputed else { return Some(channel) };
        let drawn_from: &[Topic] = match channel {
            SCENE_CHANNEL => &[Topic::EstimatorWorld, Topic::StrategyDecisions, Topic::MotionPaths],
            POINTS_CHANNEL => &[Topic::EstimatorWorld],
            ANNOTATIONS_CHANNEL => &[Topic::VisionBlobs, Topic::VisionSnapshot],
            LOG_CHANNEL => &[Topic::StrategyDecisions, Topic::MotionEvents],
            _ => &[],
        };
        if !drawn_from.iter().any(|t| recomputed.contains(t)) {
            return None;
        }
        REPLAY_CHANNELS.iter().find(|(c, _)| *c == channel).map(|(_, r)| *r)
    }

    /// Take in one message: of the log's own channels, or for a replay's
    /// display of the replay's outputs and the recorded rest (see
    /// [`Display::replay`]); others are not shown. Appends to `out` the
    /// display of the previous frame when `msg` starts a new one.
    pub fn offer(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg, out: &mut Vec<DisplayMsg>) {
        if !self.shows(prefix, msg.topic()) {
            return;
        }
        if self.t_ns.is_some_and(|t| t != log_time_ns) {
            self.flush(out);
        }
        self.t_ns = Some(log_time_ns);
        let f = &mut self.frame;
        match msg {
            Msg::WorldData(m) => f.world = Some(m.clone()),
            Msg::Snapshot(m) => f.snapshot = Some(m.clone()),
            Msg::Blobs(m) => f.blobs = Some(m.clone()),
            Msg::MotionPaths(m) => f.paths = Some(m.clone()),
            Msg::SimTruth(m) => f.truth = Some(m.clone()),
            Msg::StrategyDecisions(m) => f.players = m.players.iter().map(Player::of).collect(),
            Msg::GameEvent(m) => f.events.push(m.clone()),
            Msg::CameraFrame(c) if self.mapping.is_none() => {
                self.mapping = crate::camera::geometry::FieldCalibration::default_for(c.width_px, c.height_px).mapping().ok();
            }
            Msg::MotionEvent(m) => f.motion.push(m.clone()),
            _ => {}
        }
    }

    /// The display of the last frame.
    pub fn finish(&mut self, out: &mut Vec<DisplayMsg>) {
        self.flush(out);
    }

    fn push(&self, out: &mut Vec<DisplayMsg>, channel: &'static str, t_ns: u64, data: Vec<u8>) {
        if let Some(channel) = self.channel(channel) {
            out.push(DisplayMsg { channel, schema_name: schema_of(channel), log_time_ns: t_ns, data });
        }
    }

    fn flush(&mut self, out: &mut Vec<DisplayMsg>) {
        let Some(t) = self.t_ns.take() else { return };
        let mut f = std::mem::take(&mut self.frame);
        if let Some(s) = &f.snapshot {
            self.home_colour = TeamColour::try_from(s.our_colour).unwrap_or(TeamColour::Yellow);
        }
        let lines = self.log_lines(t, &f);
        for p in std::mem::take(&mut f.players) {
            // The label is made again only when what it says changes.
            let label = match self.labels.remove(&p.robot_id) {
                Some((last, label)) if last.role == p.role && last.next_state == p.next_state && last.plan == p.plan => label,
                _ => format!("{} {} · {} · {}", p.robot_id, p.role, p.next_state, p.plan),
            };
            self.labels.insert(p.robot_id, (p, label));
        }
        let shows_field = f.world.is_some() || f.truth.is_some() || f.snapshot.is_some();
        // Each message is made only for a channel this display writes.
        if shows_field {
            if self.channel(TF_CHANNEL).is_some() {
                let tf = FrameTransforms {
                    transforms: vec![FrameTransform {
                        timestamp: Some(stamp(t)),
                        parent_frame_id: "world".to_owned(),
                        child_frame_id: FIELD_FRAME.to_owned(),
                        translation: Some(Vector3 { x: 0.0, y: 0.0, z: 0.0 }),
                        rotation: Some(yaw(0.0)),
                    }],
                };
                self.push(out, TF_CHANNEL, t, tf.encode_to_vec());
            }
            if self.channel(SCENE_CHANNEL).is_some() {
                let scene = self.scene(t, &f);
                self.push(out, SCENE_CHANNEL, t, scene.encode_to_vec());
            }
            if !self.layout_sent && self.channel(LAYOUT_CHANNEL).is_some() {
                self.layout_sent = true;
                self.push(out, LAYOUT_CHANNEL, t, layout(t, &self.field).encode_to_vec());
                let mut cloud = Cloud::default();
                for strip in self.field.markings() {
                    for pair in strip.windows(2) {
                        cloud.segment(pair[0], pair[1], 0.0, WHITE);
                    }
                }
                self.push(out, LINES_CHANNEL, t, cloud.into_message(t).encode_to_vec());
            }
            if self.channel(POINTS_CHANNEL).is_some() {
                let points = self.points(&f);
                self.push(out, POINTS_CHANNEL, t, points.into_message(t).encode_to_vec());
            }
        }
        if (f.blobs.is_some() || f.snapshot.is_some()) && self.channel(ANNOTATIONS_CHANNEL).is_some() {
            let annotations = self.annotations(t, &f);
            self.push(out, ANNOTATIONS_CHANNEL, t, annotations.encode_to_vec());
        }
        for line in lines {
            self.push(out, LOG_CHANNEL, t, line.encode_to_vec());
        }
    }

    fn team_color(&self, team: Team) -> Color {
        rgba(palette::team(team, self.home_colour))
    }

}

/// A robot's entity ids, its id as text and its label when it has no
/// decision, made once rather than every frame.
struct Names {
    robot: String,
    target: String,
    truth: String,
    robot_id: String,
    label: String,
}

impl Names {
    /// The names of `team`'s robot `robot_id` in `made`, made the first
    /// time they are asked for.
    fn made(made: &mut BTreeMap<(i32, u32), Names>, team: i32, robot_id: u32) -> &Names {
        made.entry((team, robot_id)).or_insert_with(|| Names::of(team, robot_id))
    }

    fn of(team: i32, robot_id: u32) -> Names {
        let side = Team::try_from(team).unwrap_or(Team::Unspecified).name();
        Names {
            robot: format!("robot/{side}/{robot_id}"),
            target: format!("target/{robot_id}"),
            truth: format!("truth/robot/{side}/{robot_id}"),
            robot_id: robot_id.to_string(),
            label: format!("{side} {robot_id}"),
        }
    }
}

/// What the display shows of one robot's decision.
struct Player {
    robot_id: u32,
    role: String,
    state: String,
    next_state: String,
    /// The transition that fired, empty when none did.
    fired: String,
    plan: &'static str,
}

impl Player {
    fn of(p: &crate::msg::v1::PlayerDecision) -> Player {
        Player {
            robot_id: p.robot_id,
            role: p.role.clone(),
            state: p.state.clone(),
            next_state: p.next_state.clone(),
            fired: p.transition_fired.clone(),
            plan: p.plan.as_ref().and_then(|pl| crate::msg::v1::PlanType::try_from(pl.r#type).ok()).map_or("?", crate::msg::plan_name),
        }
    }
}

/// Drawn places are rounded to 2^-12 m (a quarter of a millimetre) and
/// turns to 2^-14: finer than any screen shows, and a log's display
/// channels compress to about half of what full doubles take.
const DRAWN_M_BITS: i32 = 12;
const DRAWN_TURN_BITS: i32 = 14;
/// Places on the camera image, to 2^-4 px.
const DRAWN_PX_BITS: i32 = 4;

/// Millimetres to metres, rounded to what is drawn.
fn m(mm: f64) -> f64 {
    crate::geom::dyadic(mm * 1e-3, DRAWN_M_BITS)
}

/// A place on the camera image, rounded to what is drawn.
fn px(u: f64, v: f64) -> Point2 {
    Point2 { x: crate::geom::dyadic(u, DRAWN_PX_BITS), y: crate::geom::dyadic(v, DRAWN_PX_BITS) }
}

fn stamp(t_ns: u64) -> Timestamp {
    Timestamp::new((t_ns / 1_000_000_000) as u32, (t_ns % 1_000_000_000) as u32)
}

fn yaw(theta: f64) -> Quaternion {
    let (s, c) = (theta / 2.0).sin_cos();
    Quaternion { x: 0.0, y: 0.0, z: crate::geom::dyadic(s, DRAWN_TURN_BITS), w: crate::geom::dyadic(c, DRAWN_TURN_BITS) }
}

/// A pose at field millimetres `x`, `y`, `z`, turned by `theta` about z.
fn pose(x: f64, y: f64, z: f64, theta: f64) -> Pose {
    Pose { position: Some(Vector3 { x: m(x), y: m(y), z: m(z) }), orientation: Some(yaw(theta)) }
}

fn rgba(c: u32) -> Color {
    let [r, g, b, a] = c.to_be_bytes().map(|v| f64::from(v) / 255.0);
    Color { r, g, b, a }
}

fn kv(key: &str, value: String) -> KeyValuePair {
    KeyValuePair { key: key.to_owned(), value }
}

#[cfg(test)]
mod tests {
    use super::*;
    use super::scene::robot_box;
    use crate::msg::v1::{BallState, Point2 as P2, Pose2, RobotState, TruthBall, TruthRobot};

    fn tracked(id: u32, x: f64) -> RobotState {
        RobotState { robot_id: id, team: Team::Home as i32, observed: Some(Pose2 { x_mm: x, y_mm: 0.0, theta_rad: 0.5 }), ..RobotState::default() }
    }

    fn truth_robot(id: u32, x: f64, theta: f64) -> TruthRobot {
        TruthRobot { robot_id: id, team: Team::Home as i32, pose: Some(Pose2 { x_mm: x, y_mm: 0.0, theta_rad: theta }), ..TruthRobot::default() }
    }

    /// The entity ids of the one scene a frame of `world` and `truth` gives.
    fn scene_ids(world: WorldData, truth: SimTruth) -> Vec<String> {
        let mut display = Display::new(None, FieldGeometry::MIROSOT);
        let mut out = Vec::new();
        display.offer("", 0, &Msg::WorldData(world), &mut out);
        display.offer("", 0, &Msg::SimTruth(truth), &mut out);
        display.finish(&mut out);
        let scene = out.iter().find(|d| d.channel == SCENE_CHANNEL).expect("a scene");
        SceneUpdate::decode(scene.data.as_slice()).expect("decodes").entities.into_iter().map(|e| e.id).collect()
    }

    #[test]
    fn the_field_drawn_is_the_one_the_log_states() {
        let vss = crate::stats::league::VSS_3V3;
        let scene = layout(0, &vss);
        let entity = &scene.entities[0];
        let xs: Vec<f64> = entity.lines.iter().flat_map(|l| l.points.iter().map(|p| p.x.abs())).collect();
        // VSS 3v3: 750 mm to the goal line, 100 mm goals; drawn to the
        // quarter millimetre.
        let drawn = 2f64.powi(-DRAWN_M_BITS);
        assert!((xs.iter().copied().fold(0.0, f64::max) - 0.85).abs() <= drawn / 2.0, "{xs:?}");
        assert!((entity.cubes[0].size.unwrap().x - 1.9).abs() <= drawn / 2.0);
        let display = Display::new(None, crate::field::FieldGeometry { robot_size_mm: 180.0, ..vss });
        let pose = crate::msg::v1::Pose2 { x_mm: 0.0, y_mm: 0.0, theta_rad: 0.0 };
        assert!((robot_box(pose, display.field.robot_size_mm, rgba(0)).size.unwrap().x - 0.18).abs() <= drawn / 2.0);
    }

    #[test]
    fn truth_is_drawn_only_where_it_differs_from_what_is_tracked() {
        let world = WorldData {
            robots: vec![tracked(0, 100.0), tracked(1, 200.0), tracked(2, 300.0)],
            ball: Some(BallState { observed: Some(P2 { x_mm: 10.0, y_mm: 20.0 }), ..BallState::default() }),
            ..WorldData::default()
        };
        let truth = SimTruth {
            // 0 where it is tracked, 1 five millimetres off, 2 turned by
            // 0.05 rad, 3 not tracked at all.
            robots: vec![truth_robot(0, 100.0, 0.5), truth_robot(1, 205.0, 0.5), truth_robot(2, 300.0, 0.55), truth_robot(3, 400.0, 0.0)],
            ball: Some(TruthBall { position: Some(P2 { x_mm: 10.0, y_mm: 20.0 }), velocity: None }),
            ..SimTruth::default()
        };
        let ids = scene_ids(world.clone(), truth.clone());
        assert_eq!(ids.iter().filter(|i| i.starts_with("truth/")).count(), 3, "{ids:?}");
        for id in ["robot/home/0", "robot/home/1", "robot/home/2", "ball", "truth/robot/home/1", "truth/robot/home/2", "truth/robot/home/3"] {
            assert!(ids.iter().any(|i| i == id), "{id} in {ids:?}");
        }
        assert!(!ids.iter().any(|i| i == "truth/robot/home/0" || i == "truth/ball"), "truth under what is tracked: {ids:?}");
        // A ball that vision lost shows where the truth has it.
        let lost = WorldData { ball: None, ..world };
        assert!(scene_ids(lost, truth).iter().any(|i| i == "truth/ball"));
    }

    #[test]
    fn a_replay_s_display_draws_its_own_decisions_over_the_recorded_world_on_its_own_channels() {
        use crate::msg::v1::{Plan, PlanType, PlayerDecision, StrategyDecisions};
        let decision = |role: &str| {
            Msg::StrategyDecisions(StrategyDecisions {
                players: vec![PlayerDecision {
                    robot_id: 0,
                    role: role.to_owned(),
                    state: "s".to_owned(),
                    next_state: "s".to_owned(),
                    plan: Some(Plan { r#type: PlanType::Keeper as i32, ..Plan::default() }),
                    ..PlayerDecision::default()
                }],
                ..StrategyDecisions::default()
            })
        };
        let world = Msg::WorldData(WorldData { robots: vec![tracked(0, 0.0)], ..WorldData::default() });
        let mut display = Display::replay(None, FieldGeometry::MIROSOT, BTreeSet::from([Topic::StrategyDecisions]));
        let mut out = Vec::new();
        // As a replay's runner emits a frame: the recorded messages, then
        // the recomputed ones under the prefix.
        display.offer("", 0, &world, &mut out);
        display.offer("", 0, &decision("recorded"), &mut out);
        display.offer(REPLAY_PREFIX, 0, &decision("replayed"), &mut out);
        display.finish(&mut out);
        let channels: Vec<&str> = out.iter().map(|d| d.channel).collect();
        assert_eq!(channels, ["/replay/scene/field"], "only what the replay changes, and no field or transform");
        assert_eq!(out[0].schema_name, "foxglove.SceneUpdate");
        let scene = SceneUpdate::decode(out[0].data.as_slice()).expect("decodes");
        let robot = scene.entities.iter().find(|e| e.id == "robot/home/0").expect("robot 0");
        assert_eq!(robot.texts[0].text, "0 replayed · s · KEEPER");
        assert!(REPLAY_CHANNELS.iter().all(|(c, r)| *r == format!("{REPLAY_PREFIX}{c}") && is_display_channel(r)));
    }

    #[test]
    fn a_robot_s_label_follows_its_decisions() {
        use crate::msg::v1::{Plan, PlanType, PlayerDecision, StrategyDecisions};
        let decide = |state: &str, plan: PlanType| StrategyDecisions {
            players: vec![PlayerDecision {
                robot_id: 0,
                role: "keeper".to_owned(),
                state: "keep".to_owned(),
                next_state: state.to_owned(),
                plan: Some(Plan { r#type: plan as i32, ..Plan::default() }),
                ..PlayerDecision::default()
            }],
            ..StrategyDecisions::default()
        };
        let world = WorldData { robots: vec![tracked(0, 0.0)], ..WorldData::default() };
        let mut display = Display::new(None, FieldGeometry::MIROSOT);
        let mut out = Vec::new();
        let mut labels = Vec::new();
        for (t, (state, plan)) in [("keep", PlanType::Keeper), ("keep", PlanType::Keeper), ("clear", PlanType::ScoreDirect)].into_iter().enumerate() {
            display.offer("", t as u64, &Msg::StrategyDecisions(decide(state, plan)), &mut out);
            display.offer("", t as u64, &Msg::WorldData(world.clone()), &mut out);
        }
        display.finish(&mut out);
        for d in out.iter().filter(|d| d.channel == SCENE_CHANNEL) {
            let scene = SceneUpdate::decode(d.data.as_slice()).expect("decodes");
            let robot = scene.entities.iter().find(|e| e.id == "robot/home/0").expect("robot 0");
            labels.push(robot.texts[0].text.clone());
        }
        assert_eq!(labels, ["0 keeper · keep · KEEPER", "0 keeper · keep · KEEPER", "0 keeper · clear · SCORE_DIRECT"]);
    }
}
