//! What a match looks like in Rerun: log messages in, Rerun entities out.
//!
//! Pure conversion: the caller owns the [`rerun::RecordingStream`] (file,
//! viewer or server, chosen at the edge) and this module only logs to it.
//! Recorded logs go in bulk through `send_columns`, 100 frames per call
//! (`rows.rs` batches them); a live match goes frame by frame through
//! [`Frame`]. `layout.rs` holds the static picture: field lines, colours,
//! robot outlines and the default blueprint.
//!
//! Entities, in field millimetres with +x towards the opponent's goal and +y
//! up on screen (Rerun's 2D views put +y down, so y is negated):
//!
//! | entity | what |
//! |---|---|
//! | `field/lines` | walls, corner triangles, goals, areas, centre line and circle (static) |
//! | `field/robots/home/{id}`, `field/robots/away/{id}` | each robot's outline as the estimator tracks it (`/estimator/world`), labelled with id, role, state and plan; `.../predicted` its pose one dead time ahead |
//! | `field/ball`, `field/ball/trail`, `field/ball/predicted` | the estimated ball, its last second, and where it will be one dead time ahead |
//! | `field/vision/robots`, `field/vision/ball` | what vision saw this frame (`/vision/snapshot`) |
//! | `field/truth/robots/{home,away}/{id}`, `field/truth/ball` | the simulator's ground truth (`/sim/truth`), when the log has it |
//! | `field/targets/{id}` | target and sub-goal; `field/paths/{id}` the planned path through the A* nodes |
//! | `camera/image` | the camera frame; `camera/blobs` and `camera/robots` overlaid in pixels |
//! | `plots/speed/{id}/commanded`, `.../observed` | commanded against observed speed (the dead-time view) |
//! | `plots/ball_speed` | the ball's speed |
//! | `plots/observations/{id}/{NAME}` | the observations the fired transition tested |
//! | `fsm/{id}` | the FSM state, as a state timeline |
//! | `decisions` | the decision trace: transitions that changed state or plan |
//! | `events` | goals (each with its last touch, and own goals as `mi20 stats` counts them), kick-offs, free balls, halves, shots, stuck and recovery |
//!
//! Timelines: `log_time` (from the log) and `frame` (the camera frame).

use std::collections::{BTreeMap, VecDeque};

use rerun::{Color, RecordingStream};

use crate::field::*;
use crate::log::LoggedMsg;
use crate::msg::v1::{
    GameEventKind, MotionEventKind, Snapshot, StrategyDecisions, Team, TeamColour, WorldData,
};
use crate::msg::Msg;
use crate::stats::events::{is_stoppage, Scene, Seen, ShotDetector, StreamTouches, TimedShot};
use crate::stats::Thresholds;
use layout::{robot_outline, team_colour, Faded as _, ORANGE, TARGET, TRUTH};
pub use layout::{blueprint, field_lines, log_static, screen};
use rows::Rows;

mod layout;
mod rows;

/// Frames per `send_columns` call: a long log costs few calls (the
/// conversion's time is mostly per call).
const BATCH_FRAMES: usize = 300;
/// Camera frames go out on their own once they hold this many bytes, so a
/// batch of images stays small (`mi20 view` of a 10-minute match with
/// images must stay well under 300 MB).
const BATCH_IMAGE_BYTES: usize = 2 << 20;
/// Ball trail length, frames (about a second).
const TRAIL_FRAMES: usize = 33;

#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("Rerun: {0}")]
    Rerun(String),
    #[error("{0}")]
    Read(#[from] crate::log::LogError),
}

fn rr<E: std::fmt::Display>(e: E) -> VizError {
    VizError::Rerun(e.to_string())
}

/// Which part of the log to draw.
#[derive(Clone, Copy, Debug, Default)]
pub struct Selection {
    pub from_ns: Option<u64>,
    pub to_ns: Option<u64>,
    /// Only this robot of ours (the field still shows all).
    pub robot: Option<u32>,
}

impl Selection {
    fn keeps_time(&self, t: u64) -> bool {
        self.from_ns.is_none_or(|f| t >= f) && self.to_ns.is_none_or(|e| t <= e)
    }
    fn keeps_robot(&self, id: u32) -> bool {
        self.robot.is_none_or(|r| r == id)
    }
}

/// What a log says about its world, which the drawing follows: the field
/// and thresholds its statistics count shots with
/// ([`crate::stats::files::definitions`]), and the camera geometry its
/// vision mapped pixels with (`None`: each image size's default).
#[derive(Clone, Debug)]
pub struct LogSetup {
    pub field: FieldGeometry,
    pub thresholds: Thresholds,
    pub camera: Option<crate::camera::geometry::Mapping>,
    /// The log has vision's snapshots but no estimates (a tracker's log, a
    /// real robot's run): the snapshots are drawn as the tracks would be.
    pub tracks_from_snapshots: bool,
}

impl LogSetup {
    /// MiroSot, the default thresholds and the default camera geometry.
    pub fn mirosot() -> LogSetup {
        LogSetup { field: FieldGeometry::MIROSOT, thresholds: Thresholds::default(), camera: None, tracks_from_snapshots: false }
    }
}

/// The running state of the conversion: what the last frames showed.
pub struct Converter {
    sel: Selection,
    th: Thresholds,
    rows: Rows,
    trail: VecDeque<[f32; 2]>,
    /// Last FSM state and plan per channel prefix and robot, to log
    /// changes only (a replay output holds two runs of every robot).
    last_state: BTreeMap<(String, u32), String>,
    last_plan: BTreeMap<(String, u32), (String, String)>,
    /// Role, state and plan per robot, for the labels.
    labels: BTreeMap<u32, String>,
    home_colour: TeamColour,
    /// Image size, for the overlays.
    mapping: Option<crate::camera::geometry::Mapping>,
    /// The last ball position, for its speed.
    ball: VecDeque<(u64, (f64, f64))>,
    /// Shots by the statistics' own rule, on the source `mi20 stats` counts
    /// them from: the ground truth, else what vision saw, else what the
    /// estimator tracked (each marked while the log has shown none of the
    /// sources before it).
    shots: ShotDetector,
    vision_shots: ShotDetector,
    world_shots: ShotDetector,
    /// The last touch of the ball in each source, and which source the log
    /// has shown first: whose shots are marked, and whose touch each goal's
    /// line in the events log names (own goals as `mi20 stats` counts them).
    touches: StreamTouches,
    pub frames: u64,
    /// The field the log states (or `--field`): robots drawn at its size.
    field: FieldGeometry,
    /// See [`LogSetup::tracks_from_snapshots`].
    tracks_from_snapshots: bool,
    /// Each of our robots' last pose in a snapshot: (log time, x, y), for
    /// its observed speed where no estimator gives one.
    seen_at: BTreeMap<u32, (u64, f64, f64)>,
}

impl Converter {
    pub fn new(sel: Selection, setup: &LogSetup) -> Converter {
        let (field, th) = (setup.field, setup.thresholds);
        Converter {
            sel,
            th,
            rows: Rows::default(),
            trail: VecDeque::new(),
            last_state: BTreeMap::new(),
            last_plan: BTreeMap::new(),
            labels: BTreeMap::new(),
            home_colour: TeamColour::Yellow,
            mapping: setup.camera.clone(),
            ball: VecDeque::new(),
            shots: ShotDetector::new(field, th),
            vision_shots: ShotDetector::new(field, th),
            world_shots: ShotDetector::new(field, th),
            touches: StreamTouches::new(field, th),
            frames: 0,
            field,
            tracks_from_snapshots: setup.tracks_from_snapshots,
            seen_at: BTreeMap::new(),
        }
    }

    /// Add one message; `frame` is the camera frame it belongs to.
    pub fn add(&mut self, frame: u64, msg: &LoggedMsg) {
        let t = msg.log_time_ns;
        if !self.sel.keeps_time(t) {
            return;
        }
        // Replayed channels are drawn under `replay/`, over the original.
        let prefix = if msg.channel.starts_with("/replay/") { "replay/" } else { "" };
        let key = (frame as i64, t as i64);
        match &msg.msg {
            Msg::CompressedImage(img) if prefix.is_empty() => {
                self.rows.image_bytes += img.data.len();
                self.rows.images.push((key, img.data.clone()));
            }
            Msg::CompressedVideo(v) if prefix.is_empty() => {
                self.rows.image_bytes += v.data.len();
                self.rows.video.push((key, v.data.clone(), crate::camera::h264::is_keyframe(&v.data)));
            }
            Msg::CameraFrame(f) if self.mapping.as_ref().is_none() && f.width_px > 0 => {
                self.mapping = crate::camera::geometry::FieldCalibration::default_for(f.width_px, f.height_px).mapping().ok();
            }
            Msg::SimTruth(truth) if prefix.is_empty() => self.truth(key, t, truth),
            Msg::Snapshot(s) => {
                if prefix.is_empty() {
                    let scene = Scene::of_snapshot(t, s);
                    self.touches.push(Seen::Vision, &scene);
                    let shot = self.vision_shots.push(scene);
                    if let Some(shot) = shot.filter(|_| self.touches.first_seen() == Some(Seen::Vision)) {
                        self.mark_shot(key, &shot);
                    }
                }
                self.snapshot(key, prefix, s);
                if prefix.is_empty() && self.tracks_from_snapshots {
                    self.snapshot_as_tracks(key, t, s);
                }
            }
            Msg::Blobs(b) => self.blobs(key, prefix, b),
            Msg::WorldData(w) => {
                if prefix.is_empty() {
                    let scene = Scene::of_world(t, w);
                    self.touches.push(Seen::Estimator, &scene);
                    let shot = self.world_shots.push(scene);
                    if let Some(shot) = shot.filter(|_| self.touches.first_seen() == Some(Seen::Estimator)) {
                        self.mark_shot(key, &shot);
                    }
                }
                self.world(key, prefix, w);
            }
            Msg::Velocities(v) => {
                for c in v.commands.iter().filter(|c| self.sel.keeps_robot(c.robot_id)) {
                    self.rows.scalars.entry(format!("{prefix}plots/speed/{}/commanded", c.robot_id)).or_default().push((key, c.speed_mm_s));
                }
            }
            Msg::MotionPaths(paths) => self.paths(key, prefix, paths),
            Msg::StrategyDecisions(d) => self.decisions(key, prefix, d),
            Msg::GameEvent(e) if prefix.is_empty() => {
                let kind = GameEventKind::try_from(e.kind).unwrap_or(GameEventKind::Unspecified);
                let score = e.score.map_or(String::new(), |s| format!(" ({}:{})", s.home, s.away));
                let level = if kind == GameEventKind::Goal { "WARN" } else { "INFO" };
                let name = kind.as_str_name().trim_start_matches("GAME_EVENT_KIND_");
                let mut text = format!("{name}: {}{score}", e.detail);
                if kind == GameEventKind::Goal {
                    text.push_str(&self.touches.goal_text(Team::try_from(e.team).unwrap_or(Team::Unspecified), t));
                }
                if is_stoppage(kind) {
                    self.touches.stoppage();
                }
                self.rows.texts.entry("events".to_owned()).or_default().push((key, text, level));
            }
            Msg::MotionEvent(e) if self.sel.keeps_robot(e.robot_id) => {
                let kind = MotionEventKind::try_from(e.kind).unwrap_or(MotionEventKind::Unspecified);
                let level = if kind == MotionEventKind::StuckDetected { "WARN" } else { "DEBUG" };
                let name = kind.as_str_name().trim_start_matches("MOTION_EVENT_KIND_");
                self.rows.texts.entry(format!("{prefix}events")).or_default().push((key, format!("robot {} {name}: {}", e.robot_id, e.cause), level));
            }
            _ => {}
        }
    }

    /// The truth as a layer of its own, and the shots it shows.
    fn truth(&mut self, key: (i64, i64), t: u64, truth: &crate::msg::v1::SimTruth) {
        for r in &truth.robots {
            let Some(p) = r.pose else { continue };
            let team = Team::try_from(r.team).unwrap_or(Team::Unspecified);
            self.rows.strips.entry(format!("field/truth/robots/{}/{}", team.name(), r.robot_id)).or_default().push((
                key,
                robot_outline(p.x_mm, p.y_mm, p.theta_rad, self.field.robot_size_mm),
                Color::from_u32(TRUTH),
                // No label: the tracked robot's lies over it, and
                // two labels a robot piled up wherever robots met.
                // The entity path names it.
                String::new(),
            ));
        }
        if let Some(b) = truth.ball.as_ref().and_then(|b| b.position) {
            self.rows.points.entry("field/truth/ball".to_owned()).or_default().push((
                key,
                vec![screen(b.x_mm, b.y_mm)],
                vec![Color::from_u32(TRUTH)],
                Vec::new(),
                BALL_RADIUS_MM as f32,
            ));
        }
        let scene = Scene::of_truth(t, truth);
        self.touches.push(Seen::Truth, &scene);
        if let Some(shot) = self.shots.push(scene) {
            self.mark_shot(key, &shot);
        }

    }

    /// Each robot's target, sub-goal and planned path.
    fn paths(&mut self, key: (i64, i64), prefix: &str, paths: &crate::msg::v1::MotionPaths) {
        for p in paths.paths.iter().filter(|p| self.sel.keeps_robot(p.robot_id)) {
            let Some(target) = p.target else { continue };
            let mut pts = vec![screen(target.x_mm, target.y_mm)];
            let mut colours = vec![Color::from_u32(TARGET)];
            if let Some(s) = p.sub_goal {
                pts.push(screen(s.x_mm, s.y_mm));
                colours.push(Color::from_rgb(230, 230, 120));
            }
            self.rows.points.entry(format!("{prefix}field/targets/{}", p.robot_id)).or_default().push((key, pts, colours, Vec::new(), 12.0));
            let mut path: Vec<[f32; 2]> = p.waypoints.iter().map(|w| screen(w.x_mm, w.y_mm)).collect();
            path.push(screen(target.x_mm, target.y_mm));
            if path.len() >= 2 {
                self.rows.strips.entry(format!("{prefix}field/paths/{}", p.robot_id)).or_default().push((key, path, Color::from_u32(TARGET), p.avoidance.clone()));
            }
        }

    }

    /// A SHOT line in the events log.
    fn mark_shot(&mut self, key: (i64, i64), shot: &TimedShot) {
        self.rows.texts.entry("events".to_owned()).or_default().push((key, shot_text(shot), "WARN"));
    }

    fn ball_at(&mut self, key: (i64, i64), t: u64, x: f64, y: f64) {
        self.rows.points.entry("field/ball".to_owned()).or_default().push((key, vec![screen(x, y)], vec![Color::from_u32(ORANGE)], Vec::new(), BALL_RADIUS_MM as f32));
        self.trail.push_back(screen(x, y));
        while self.trail.len() > TRAIL_FRAMES {
            self.trail.pop_front();
        }
        if self.trail.len() >= 2 {
            self.rows.strips.entry("field/ball/trail".to_owned()).or_default().push((key, self.trail.iter().copied().collect(), Color::from_u32(ORANGE), String::new()));
        }
        // Ball speed; faster than any kick, the referee put the ball back
        // on a spot.
        if let Some(&(t0, (x0, y0))) = self.ball.back() {
            let dt = t.saturating_sub(t0) as f64 * 1e-9;
            let speed = if dt > 0.0 && dt < 0.1 { (x - x0).hypot(y - y0) / dt } else { f64::INFINITY };
            if speed < self.th.placed_speed_mm_s {
                self.rows.scalars.entry("plots/ball_speed".to_owned()).or_default().push((key, speed));
            }
        }
        self.ball.push_back((t, (x, y)));
        while self.ball.len() > 2 {
            self.ball.pop_front();
        }
    }

    /// A log of vision's snapshots without estimates (a tracker's log, a
    /// real robot's run): our robots drawn as outlines with their heading
    /// and id, the ball with its trail, and each robot's observed speed
    /// from its last two poses, as the estimator's tracks would be.
    fn snapshot_as_tracks(&mut self, key: (i64, i64), t: u64, s: &Snapshot) {
        for r in s.robots.iter().filter(|r| r.seen && self.sel.keeps_robot(r.robot_id)) {
            let Some(p) = r.pose else { continue };
            let entity = format!("field/robots/home/{}", r.robot_id);
            let label = self.labels.get(&r.robot_id).cloned().unwrap_or_else(|| r.robot_id.to_string());
            let outline = robot_outline(p.x_mm, p.y_mm, p.theta_rad, self.field.robot_size_mm);
            self.rows.strips.entry(entity).or_default().push((key, outline, team_colour(Team::Home, self.home_colour), label));
            if let Some((t0, x0, y0)) = self.seen_at.insert(r.robot_id, (t, p.x_mm, p.y_mm)) {
                let dt = t.saturating_sub(t0) as f64 * 1e-9;
                if dt > 0.0 && dt <= 0.2 {
                    let speed = (p.x_mm - x0).hypot(p.y_mm - y0) / dt;
                    self.rows.scalars.entry(format!("plots/speed/{}/observed", r.robot_id)).or_default().push((key, speed));
                }
            }
        }
        if let Some(b) = s.ball.as_ref().filter(|b| b.seen).and_then(|b| b.position) {
            self.ball_at(key, t, b.x_mm, b.y_mm);
        }
    }

    fn snapshot(&mut self, key: (i64, i64), prefix: &str, s: &Snapshot) {
        self.home_colour = TeamColour::try_from(s.our_colour).unwrap_or(TeamColour::Yellow);
        // On the field: our identified robots by id, the opponents unnamed.
        let (mut pts, mut colours, mut labels) = (Vec::new(), Vec::new(), Vec::new());
        for r in s.robots.iter().filter(|r| r.seen && self.sel.keeps_robot(r.robot_id)) {
            let Some(p) = r.pose else { continue };
            pts.push(screen(p.x_mm, p.y_mm));
            colours.push(team_colour(Team::Home, self.home_colour));
            labels.push(r.robot_id.to_string());
        }
        for o in &s.opponents {
            let Some(p) = o.position else { continue };
            pts.push(screen(p.x_mm, p.y_mm));
            colours.push(team_colour(Team::Away, self.home_colour));
            labels.push(String::new());
        }
        if !pts.is_empty() {
            self.rows.points.entry(format!("{prefix}field/vision/robots")).or_default().push((key, pts, colours, labels, (self.field.robot_size_mm / 4.0) as f32));
        }
        if let Some(b) = s.ball.as_ref().filter(|b| b.seen).and_then(|b| b.position) {
            self.rows.points.entry(format!("{prefix}field/vision/ball")).or_default().push((
                key,
                vec![screen(b.x_mm, b.y_mm)],
                vec![Color::from_u32(ORANGE)],
                Vec::new(),
                BALL_RADIUS_MM as f32 / 2.0,
            ));
        }
        let Some(mapping) = &self.mapping else { return };
        // Identified robots, projected back into the image.
        let (mut pts, mut colours, mut labels) = (Vec::new(), Vec::new(), Vec::new());
        for r in s.robots.iter().filter(|r| r.seen && self.sel.keeps_robot(r.robot_id)) {
            let Some(p) = r.pose else { continue };
            let (u, v) = mapping.to_image(p.x_mm, p.y_mm);
            pts.push([u as f32, v as f32]);
            colours.push(team_colour(Team::Home, self.home_colour));
            labels.push(r.robot_id.to_string());
        }
        if !pts.is_empty() {
            self.rows.points.entry(format!("{prefix}camera/robots")).or_default().push((key, pts, colours, labels, 4.0));
        }
        if prefix.is_empty()
            && let Some(b) = s.ball.as_ref().filter(|b| b.seen).and_then(|b| b.position)
        {
            let (u, v) = mapping.to_image(b.x_mm, b.y_mm);
            self.rows.points.entry("camera/ball".to_owned()).or_default().push((key, vec![[u as f32, v as f32]], vec![Color::from_u32(ORANGE)], Vec::new(), 6.0));
        }
    }

    fn blobs(&mut self, key: (i64, i64), prefix: &str, blobs: &crate::msg::v1::Blobs) {
        let (mut mins, mut sizes, mut colours) = (Vec::new(), Vec::new(), Vec::new());
        for b in &blobs.blobs {
            mins.push([b.min_x_px as f32, b.min_y_px as f32]);
            sizes.push([(b.max_x_px - b.min_x_px + 1) as f32, (b.max_y_px - b.min_y_px + 1) as f32]);
            colours.push(Color::from_u32(crate::palette::colour_class(b.colour)));
        }
        if !mins.is_empty() {
            self.rows.boxes.entry(format!("{prefix}camera/blobs")).or_default().push((key, mins, sizes, colours));
        }
    }

    fn world(&mut self, key: (i64, i64), prefix: &str, w: &WorldData) {
        for r in w.robots.iter().filter(|r| r.team == Team::Home as i32 && self.sel.keeps_robot(r.robot_id)) {
            self.rows.scalars.entry(format!("{prefix}plots/speed/{}/observed", r.robot_id)).or_default().push((key, r.speed_mm_s));
        }
        // The tracked robots: where vision last saw them, and where the
        // estimator predicts them one dead time ahead.
        for r in w.robots.iter().chain(&w.opponents) {
            let team = Team::try_from(r.team).unwrap_or(Team::Unspecified);
            let Some(p) = r.observed else { continue };
            let label = if team == Team::Home {
                self.labels.get(&r.robot_id).cloned().unwrap_or_else(|| r.robot_id.to_string())
            } else {
                format!("{} {}", team.name(), r.robot_id)
            };
            let entity = format!("{prefix}field/robots/{}/{}", team.name(), r.robot_id);
            let colour = team_colour(team, self.home_colour);
            if let Some(q) = r.predicted.filter(|q| *q != p) {
                self.rows.strips.entry(format!("{entity}/predicted")).or_default().push((key, robot_outline(q.x_mm, q.y_mm, q.theta_rad, self.field.robot_size_mm), colour.into_faded(), String::new()));
            }
            self.rows.strips.entry(entity).or_default().push((key, robot_outline(p.x_mm, p.y_mm, p.theta_rad, self.field.robot_size_mm), colour, label));
        }
        let Some(ball) = w.ball.as_ref() else { return };
        if let Some(b) = ball.observed {
            if prefix.is_empty() {
                self.ball_at(key, key.1 as u64, b.x_mm, b.y_mm);
            }
            if let Some(q) = ball.predicted.filter(|q| *q != b) {
                self.rows.points.entry(format!("{prefix}field/ball/predicted")).or_default().push((
                    key,
                    vec![screen(q.x_mm, q.y_mm)],
                    vec![Color::from_u32(ORANGE).into_faded()],
                    Vec::new(),
                    BALL_RADIUS_MM as f32,
                ));
            }
        }
    }

    fn decisions(&mut self, key: (i64, i64), prefix: &str, d: &StrategyDecisions) {
        for p in d.players.iter().filter(|p| self.sel.keeps_robot(p.robot_id)) {
            let plan = p
                .plan
                .as_ref()
                .and_then(|pl| crate::msg::v1::PlanType::try_from(pl.r#type).ok())
                .map_or("?", crate::msg::plan_name)
                .to_owned();
            if prefix.is_empty() {
                self.labels.insert(p.robot_id, format!("{} {} · {} · {plan}", p.robot_id, p.role, p.next_state));
            }
            let who = (prefix.to_owned(), p.robot_id);
            if self.last_state.get(&who) != Some(&p.next_state) {
                self.rows.states.entry(format!("{prefix}fsm/{}", p.robot_id)).or_default().push((key, p.next_state.clone()));
                self.last_state.insert(who.clone(), p.next_state.clone());
            }
            let Some(fired) = p.transitions.iter().find(|t| t.fired) else { continue };
            for c in &fired.conditions {
                let name = crate::msg::v1::Observation::try_from(c.observation)
                    .map_or("?", crate::msg::observation_name);
                self.rows.scalars.entry(format!("{prefix}plots/observations/{}/{name}", p.robot_id)).or_default().push((key, c.value));
            }
            let now = (p.next_state.clone(), plan.clone());
            if self.last_plan.get(&who) != Some(&now) {
                let conditions: Vec<String> = fired
                    .conditions
                    .iter()
                    .map(|c| {
                        let name = crate::msg::v1::Observation::try_from(c.observation).map_or("?", crate::msg::observation_name);
                        let cmp = crate::msg::v1::Comparison::try_from(c.comparison).map_or("?", |k| match k {
                            crate::msg::v1::Comparison::Less => "<",
                            crate::msg::v1::Comparison::LessEqual => "<=",
                            crate::msg::v1::Comparison::Greater => ">",
                            crate::msg::v1::Comparison::GreaterEqual => ">=",
                            _ => "?",
                        });
                        format!("{name} = {:.2} {cmp} {}", c.value, c.threshold)
                    })
                    .collect();
                self.rows.texts.entry(format!("{prefix}decisions")).or_default().push((
                    key,
                    format!("robot {} {}: {} -> {} by {} [{}] plan {plan}", p.robot_id, p.role, p.state, p.next_state, fired.name, conditions.join(", ")),
                    "INFO",
                ));
                self.last_plan.insert(who, now);
            }
        }
    }

    /// Close a frame; sends a batch every [`BATCH_FRAMES`] frames.
    pub fn end_frame(&mut self, rec: &RecordingStream) -> Result<(), VizError> {
        self.rows.frames += 1;
        self.frames += 1;
        if self.rows.frames >= BATCH_FRAMES {
            self.rows.send(rec)
        } else if self.rows.image_bytes >= BATCH_IMAGE_BYTES {
            self.rows.send_images(rec)
        } else {
            Ok(())
        }
    }

    /// Send whatever is left.
    pub fn finish(&mut self, rec: &RecordingStream) -> Result<(), VizError> {
        if !self.rows.is_empty() {
            self.rows.send(rec)?;
        }
        Ok(())
    }
}

/// A stable recording id for a log: a hash of its first original (not
/// replayed) messages, which a replay output copies unchanged. So a replay
/// of a match opens in the viewer as a layer over the match itself. The
/// statistics tables' `match_key` is the same hash.
pub fn recording_id<'a>(msgs: impl IntoIterator<Item = &'a LoggedMsg>) -> String {
    crate::stats::tables::match_key(msgs)
}

/// Stream a recorded match to `rec`, in time order, in column batches.
/// Returns the number of frames drawn.
pub fn stream_log<M: std::borrow::Borrow<LoggedMsg>>(
    rec: &RecordingStream,
    msgs: impl IntoIterator<Item = Result<M, crate::log::LogError>>,
    sel: Selection,
    setup: &LogSetup,
) -> Result<u64, VizError> {
    log_static(rec, &setup.field)?;
    let mut conv = Converter::new(sel, setup);
    let mut frame: Option<u64> = None;
    for m in msgs {
        let m = m?;
        let m = m.borrow();
        let f = m.msg.header().map_or(frame.unwrap_or(0), |h| h.frame);
        if frame.is_some_and(|cur| f != cur) {
            conv.end_frame(rec)?;
        }
        frame = Some(f);
        conv.add(f, m);
    }
    if frame.is_some() {
        conv.end_frame(rec)?;
    }
    conv.finish(rec)?;
    Ok(conv.frames)
}

/// A live match, frame by frame: add the frame's messages, then `end`.
pub struct Frame {
    conv: Converter,
}

impl Frame {
    pub fn new(rec: &RecordingStream, setup: &LogSetup) -> Result<Frame, VizError> {
        log_static(rec, &setup.field)?;
        Ok(Frame { conv: Converter::new(Selection::default(), setup) })
    }

    pub fn add(&mut self, frame: u64, msg: &LoggedMsg) {
        self.conv.add(frame, msg);
    }

    /// Send this frame now (a live viewer wants every frame at once).
    pub fn end(&mut self, rec: &RecordingStream) -> Result<(), VizError> {
        self.conv.end_frame(rec)?;
        self.conv.finish(rec)
    }
}

/// A shot as the events log states it.
fn shot_text(shot: &TimedShot) -> String {
    let side = shot.team.name();
    let robot = shot.robot_id.map_or("a robot".to_owned(), |id| format!("robot {id}"));
    let on_goal = if shot.on_goal { ", on goal" } else { "" };
    format!("SHOT: {side} {robot} at {:.0} mm/s from ({:.0}, {:.0}){on_goal}", shot.speed_mm_s, shot.x_mm, shot.y_mm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::{Filter, LogFile};

    /// The times of the shots `mi20 stats` counts in `msgs` (checking they
    /// come from `source`), and of the SHOT events the viewer marks.
    fn counted_and_marked(msgs: &[LoggedMsg], source: &str) -> (Vec<u64>, Vec<u64>) {
        let setup = LogSetup::mirosot();
        let mut tally = crate::stats::MatchTally::new(setup.field, setup.thresholds);
        let mut conv = Converter::new(Selection::default(), &setup);
        for m in msgs {
            tally.push(m);
            conv.add(m.msg.header().map_or(0, |h| h.frame), m);
        }
        let (stats, events) = tally.finish();
        assert_eq!(stats.source, source);
        let counted: Vec<u64> = events.shots.iter().filter(|(s, _)| *s == source).map(|(_, s)| s.t_ns).collect();
        assert_eq!(stats.teams.values().map(|t| t.shots as usize).sum::<usize>(), counted.len());
        let marked =
            conv.rows.texts["events"].iter().filter(|(_, text, _)| text.starts_with("SHOT")).map(|((_, t), _, _)| *t as u64).collect();
        (counted, marked)
    }

    #[test]
    fn the_viewer_marks_exactly_the_shots_mi20_stats_counts_on_the_demo() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
        let msgs = LogFile::open(&path).expect("demo").read_complete(&Filter::default()).expect("read");
        let (counted, marked) = counted_and_marked(&msgs, "truth");
        assert!(!counted.is_empty(), "the demo should hold shots to compare");
        assert_eq!(marked, counted, "the viewer's SHOT events are not the statistics' shots");
        // Without the ground truth, both count what vision saw.
        let seen: Vec<LoggedMsg> = msgs.into_iter().filter(|m| m.channel != "/sim/truth").collect();
        let (counted, marked) = counted_and_marked(&seen, "vision");
        assert!(!counted.is_empty(), "vision should see shots in the demo");
        assert_eq!(marked, counted, "without truth, the viewer's SHOT events are not the statistics' shots");
        // With only the estimator's tracks, both count those.
        let tracked: Vec<LoggedMsg> = seen.into_iter().filter(|m| m.channel != "/vision/snapshot").collect();
        let (counted, marked) = counted_and_marked(&tracked, "estimator");
        assert!(!counted.is_empty(), "the estimator's tracks should show shots in the demo");
        assert_eq!(marked, counted, "from the estimator, the viewer's SHOT events are not the statistics' shots");
    }

    /// Seed 1's two minutes (a tuning seed) hold own goals of ours: the
    /// viewer's goal lines name each one, as many as `mi20 stats` counts.
    #[test]
    fn the_viewer_marks_exactly_the_own_goals_mi20_stats_counts() {
        let registry = crate::pipeline::registry();
        let run = crate::config::RunConfig::headless(1, crate::config::StrategySource::builtin("one-three-rotational"), crate::config::StrategySource::builtin("ball-chaser")).finish();
        let frames = 4000;
        let mut game = crate::pipeline::SimMatch::new(&registry, &run, frames).expect("match");
        let mut sink = crate::runtime::VecSink::default();
        for f in 0..frames {
            game.step(f, &mut sink).expect("step");
        }
        let msgs: Vec<LoggedMsg> = sink.messages.into_iter().map(|(channel, log_time_ns, msg)| LoggedMsg { channel, log_time_ns, msg }).collect();
        let setup = LogSetup::mirosot();
        let mut tally = crate::stats::MatchTally::new(setup.field, setup.thresholds);
        let mut conv = Converter::new(Selection::default(), &setup);
        for m in &msgs {
            tally.push(m);
            conv.add(m.msg.header().map_or(0, |h| h.frame), m);
        }
        let stats = tally.finish().0;
        let counted: u32 = stats.teams.values().map(|t| t.own_goals).sum();
        assert!(counted > 0, "seed 1 has own goals: {:?}", stats.teams);
        let goals: Vec<&String> = conv.rows.texts["events"].iter().filter(|(_, text, _)| text.starts_with("GOAL")).map(|(_, text, _)| text).collect();
        assert_eq!(goals.len() as u32, stats.teams.values().map(|t| t.goals).sum::<u32>(), "{goals:?}");
        assert_eq!(goals.iter().filter(|t| t.ends_with("OWN GOAL")).count() as u32, counted, "{goals:?}");
        assert!(goals.iter().all(|t| t.contains("; last touch ")), "{goals:?}");
    }

    #[test]
    fn camera_overlays_project_through_the_logs_own_calibration() {
        use crate::msg::v1::{CameraFrame, Pose2, RobotDetection};
        use crate::camera::geometry::FieldCalibration;
        // A camera that sees the field shifted and smaller than the default.
        let mut calibrated = FieldCalibration::default_for(640, 480);
        for c in &mut calibrated.corners_px {
            *c = [c[0] * 0.8 + 40.0, c[1] * 0.8 + 30.0];
        }
        let mapping = calibrated.mapping().unwrap();
        let frame = LoggedMsg {
            channel: "/camera/frame".to_owned(),
            log_time_ns: 0,
            msg: Msg::CameraFrame(CameraFrame { header: crate::msg::header(0, 0), width_px: 640, height_px: 480, ..CameraFrame::default() }),
        };
        let robot = RobotDetection { robot_id: 1, seen: true, pose: Some(Pose2 { x_mm: 500.0, y_mm: 300.0, theta_rad: 0.0 }), ..RobotDetection::default() };
        let snap = LoggedMsg {
            channel: "/vision/snapshot".to_owned(),
            log_time_ns: 0,
            msg: Msg::Snapshot(Snapshot { header: crate::msg::header(0, 0), robots: vec![robot], ..Snapshot::default() }),
        };
        let drawn_at = |setup: &LogSetup| {
            let mut conv = Converter::new(Selection::default(), setup);
            conv.add(0, &frame);
            conv.add(0, &snap);
            conv.rows.points["camera/robots"][0].1[0]
        };
        let (u, v) = mapping.to_image(500.0, 300.0);
        let ours = drawn_at(&LogSetup { camera: Some(mapping), ..LogSetup::mirosot() });
        assert!((f64::from(ours[0]) - u).abs() < 1e-3 && (f64::from(ours[1]) - v).abs() < 1e-3, "{ours:?} against ({u}, {v})");
        let default = drawn_at(&LogSetup::mirosot());
        assert!((f64::from(default[0]) - u).abs() > 10.0, "the default geometry should differ: {default:?}");
    }
}
