//! What if: fork a logged moment into the simulator and play on in closed
//! loop, with a changed team and with the recorded one, over seeds.
//!
//! * [`read_fork`] takes the world at match time T from a log's messages:
//!   the truth where the log has it, else the estimator's tracks, else what
//!   vision saw (a log another tracker wrote); the score
//!   and half from the referee's last event; our radio packets still on the
//!   air; and the world's frames of the [`WARM_UP_S`] before, which both
//!   teams' pipelines run over so that they stand at the fork as they
//!   stood. It also says how uncertain that start is ([`Spread`]): from
//!   the estimator's tracks, the jitter of the positions vision reported
//!   over the last second, which is what a team can know of its own world;
//!   from the truth, only [`MIN_SPREAD`], so that the forks differ.
//! * [`fork_run`] turns the log's run configuration into the fork's: the
//!   physics world of the log (or a default one, for footage) with its
//!   camera's frames handed to vision raw, the changed slots, the fork's
//!   seed.
//! * [`play`] plays one fork through the whole pipeline into a sink, and
//!   [`Outcome`] is what happened from the fork on, counted by the same
//!   statistics as `mi20 stats`.
//! * [`answer`] pairs the forks of each seed and says in numbers and words
//!   what changed.
//!
//! Pure code over messages and configurations: the command line reads the
//! log and writes the forks.

mod kickoff;

pub use kickoff::play_from_kickoff;

use serde::Serialize;

use crate::config::{RunConfig, StrategySource, WorldSetup};
use crate::field::{FieldGeometry, ROBOT_SIZE_MM};
use crate::log::LoggedMsg;
use crate::msg::v1::{GameEventKind, RadioPacket, Score, SimTruth, Team, WorldData};
use crate::msg::{Msg, Topic};
use crate::pipeline::{fork_world, Registry, SimMatch};
use crate::runtime::{Sink, SinkError, StageError};
use crate::sim::fork::{ForkBall, ForkRobot, ForkState, Spread, WarmFrame};
use crate::stats::tournament::{estimate, estimate_in, Estimate};
use crate::stats::MatchTally;

/// The topics a fork is read from (and their `/replay` recomputations:
/// see [`fork_filter`]).
pub const FORK_TOPICS: [Topic; 8] =
    [Topic::SimTruth, Topic::EstimatorWorld, Topic::VisionSnapshot, Topic::GameEvents, Topic::RfPackets, Topic::CameraImage, Topic::CameraVideo, Topic::CameraFrame];

/// The channels a fork reads up to match time `at_ns`: [`FORK_TOPICS`], and
/// a replay's own vision and tracks.
pub fn fork_filter(at_ns: u64) -> crate::log::Filter {
    let mut filter = crate::log::Filter { end_ns: Some(at_ns + 1), ..crate::log::Filter::topics(&FORK_TOPICS) };
    if let Some(channels) = &mut filter.channels {
        for topic in [Topic::EstimatorWorld, Topic::VisionSnapshot] {
            channels.insert(format!("/replay{}", topic.name()));
        }
    }
    filter
}

/// How long before the fork both teams' pipelines run over the logged
/// world, s. The estimators settle within a second, but the state
/// machines' timers, role switches and the stuck detectors remember
/// longer: from the exact state of seed 8's match at 24 s, the recorded
/// fork's ball stayed within 38 mm of the log over the first second with
/// 2 s of warm-up, 14 mm with 20 s (and with the whole match); at 26 s,
/// 221 mm against 114 mm. A fork with pixel vision pays about 1.5 s of
/// this machine's time for it.
pub const WARM_UP_S: f64 = 20.0;

/// The smallest spread a start is given: a millimetre, half a degree and
/// 10 mm/s, so that forks of a log without noise still differ.
pub const MIN_SPREAD: Spread = Spread { position_mm: 1.0, heading_rad: 0.01, velocity_mm_s: 10.0 };

/// Why a moment cannot be forked.
#[derive(Debug, thiserror::Error)]
pub enum WhatIfError {
    #[error("{origin}: {reason}")]
    Refused { origin: String, reason: String },
    #[error(transparent)]
    Stage(#[from] StageError),
}

/// Where the start was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StartFrom {
    /// `/sim/truth`: the simulator's own state.
    Truth,
    /// `/estimator/world`: the tracks our team had.
    Estimator,
    /// `/vision/snapshot`: what vision saw (a log with neither of the
    /// others), velocities from the snapshot before.
    Vision,
}

/// A moment of a log, ready to fork.
#[derive(Clone, Debug)]
pub struct Fork {
    pub state: ForkState,
    pub spread: Spread,
    pub from: StartFrom,
    /// Robots the log did not track at T, placed at their kick-off spots.
    pub placed: Vec<(Team, u32)>,
}

/// Collects what [`read_fork`] needs from the messages up to T.
#[derive(Default)]
struct Before {
    truth: Option<(u64, SimTruth)>,
    world: Option<(u64, WorldData)>,
    /// The last two snapshots.
    snapshots: [Option<(u64, crate::msg::v1::Snapshot)>; 2],
    /// A replay's recomputed tracks and snapshot (`/replay/...`).
    replayed_world: Option<(u64, WorldData)>,
    replayed_snapshot: Option<(u64, crate::msg::v1::Snapshot)>,
    /// The log has camera images.
    images: bool,
    score: Option<(Score, u32)>,
    packets: Vec<(u64, RadioPacket)>,
    /// The world's messages of the frames of the warm-up, by frame time.
    warm: std::collections::BTreeMap<u64, Vec<Msg>>,
    /// Vision's positions of our robots and the ball over the last second.
    seen: std::collections::BTreeMap<(i32, u32), Vec<(f64, f64, f64)>>,
}

impl Before {
    fn push(&mut self, m: &LoggedMsg, at_ns: u64) {
        if m.log_time_ns > at_ns {
            return;
        }
        let t = m.log_time_ns;
        // A replay's recomputed tracks count where the log has none of its
        // own: footage replayed through vision.
        if m.channel.starts_with("/replay/") {
            match &m.msg {
                Msg::WorldData(world) => self.replayed_world = Some((t, world.clone())),
                Msg::Snapshot(s) => self.replayed_snapshot = Some((t, s.clone())),
                _ => {}
            }
            return;
        }
        if matches!(m.msg, Msg::CompressedImage(_) | Msg::RawImage(_) | Msg::CompressedVideo(_)) {
            self.images = true;
        }
        // The world's messages, and what vision saw: the warm-up's vision
        // stands in with it for the frames whose images it leaves out.
        if warms(m.msg.topic()) && at_ns.saturating_sub(t) <= (WARM_UP_S * 1e9) as u64 {
            self.warm.entry(t).or_default().push(m.msg.clone());
        }
        match &m.msg {
            Msg::SimTruth(truth) => self.truth = Some((t, truth.clone())),
            Msg::WorldData(world) => {
                self.world = Some((t, world.clone()));
            }
            Msg::GameEvent(e) => {
                if let Some(score) = e.score {
                    self.score = Some((score, e.half));
                }
            }
            Msg::RadioPacket(p) => self.packets.push((t, p.clone())),
            Msg::Snapshot(s) if at_ns.saturating_sub(t) <= 1_000_000_000 => {
                self.snapshots = [self.snapshots[1].take(), Some((t, s.clone()))];
                for r in s.robots.iter().filter(|r| r.seen) {
                    if let Some(p) = r.pose {
                        self.seen.entry((Team::Home as i32, r.robot_id)).or_default().push((p.x_mm, p.y_mm, p.theta_rad));
                    }
                }
                if let Some(p) = s.ball.filter(|b| b.seen).and_then(|b| b.position) {
                    self.seen.entry((-1, 0)).or_default().push((p.x_mm, p.y_mm, 0.0));
                }
            }
            _ => {}
        }
    }

    /// The jitter of vision's positions: for each series, the root mean
    /// square of its second differences over sqrt(6) (white noise of sd s
    /// gives second differences of sd s·sqrt(6); smooth motion gives
    /// almost none in 30 ms), pooled over every series.
    fn spread(&self, period_s: f64) -> Spread {
        let (mut pos, mut head, mut n) = (0.0, 0.0, 0usize);
        for (key, series) in &self.seen {
            for w in series.windows(3) {
                let (dx, dy) = (w[0].0 - 2.0 * w[1].0 + w[2].0, w[0].1 - 2.0 * w[1].1 + w[2].1);
                let dt = crate::geom::wrap_angle(w[0].2 - 2.0 * w[1].2 + w[2].2);
                // A jump (an id swap, a referee placing) is not noise.
                if dx.hypot(dy) > ROBOT_SIZE_MM {
                    continue;
                }
                pos += (dx * dx + dy * dy) / 2.0;
                if key.0 >= 0 {
                    head += dt * dt;
                }
                n += 1;
            }
        }
        if n == 0 {
            return MIN_SPREAD;
        }
        let position_mm = (pos / n as f64 / 6.0).sqrt();
        let heading_rad = (head / n as f64 / 6.0).sqrt();
        // A velocity from two such positions a frame apart.
        let velocity_mm_s = position_mm * std::f64::consts::SQRT_2 / period_s.max(1e-3);
        Spread {
            position_mm: position_mm.max(MIN_SPREAD.position_mm),
            heading_rad: heading_rad.max(MIN_SPREAD.heading_rad),
            velocity_mm_s: velocity_mm_s.max(MIN_SPREAD.velocity_mm_s),
        }
    }
}

/// The world at match time `at_ns`, from a log's messages in time order
/// (those after `at_ns` are ignored); `run` is the log's run configuration.
pub fn read_fork(origin: &str, messages: impl IntoIterator<Item = LoggedMsg>, at_ns: u64, run: &RunConfig) -> Result<Fork, WhatIfError> {
    let refuse = |reason: String| WhatIfError::Refused { origin: origin.to_owned(), reason };
    if run.field != FieldGeometry::MIROSOT {
        return Err(refuse(format!(
            "the log's field is {} x {} mm; the simulator plays on the MiroSot 5v5 field only, so this match cannot be forked",
            run.field.length_mm, run.field.width_mm
        )));
    }
    let period_ns = run.timing.frame_period_ns.max(1);
    let dead_ns = (run.timing.dead_time_ms * 1e6).round() as u64;
    let mut before = Before::default();
    for m in messages {
        if m.log_time_ns > at_ns {
            break;
        }
        before.push(&m, at_ns);
    }
    // The newest state at most two frames old counts as the world at T.
    let fresh = |t: u64| at_ns.saturating_sub(t) <= 2 * period_ns;
    // The fork is taken at the frame the state is of.
    if before.world.is_none() {
        before.world = before.replayed_world.take();
    }
    if before.snapshots[1].is_none() {
        before.snapshots[1] = before.replayed_snapshot.take();
    }
    let (robots, ball, from, at_ns) = match (&before.truth, &before.world) {
        (Some((t, truth)), _) if fresh(*t) => (truth_robots(truth), truth_ball(truth), StartFrom::Truth, *t),
        (_, Some((t, world))) if fresh(*t) => {
            let (robots, ball) = tracked(world, run);
            (robots, ball, StartFrom::Estimator, *t)
        }
        (_, _) if before.snapshots[1].as_ref().is_some_and(|(t, _)| fresh(*t)) => {
            let (robots, ball, t) = seen(&before.snapshots, run);
            (robots, ball, StartFrom::Vision, t)
        }
        _ => {
            let newest = before.truth.as_ref().map(|(t, _)| *t).into_iter().chain(before.world.as_ref().map(|(t, _)| *t)).max();
            let last = match (newest, before.images) {
                (Some(t), _) => format!("the newest before it is at {:.2} s", t as f64 * 1e-9),
                (None, true) => "the log holds camera images only: replay it through vision first (mi20 replay LOG --from vision -o TRACKED.mcap) and fork that".to_owned(),
                (None, false) => "the log has none before it".to_owned(),
            };
            return Err(refuse(format!(
                "no truth, no estimator tracks and no vision at {:.2} s (the fork needs /sim/truth, /estimator/world or /vision/snapshot within two frames of it; {last})",
                at_ns as f64 * 1e-9
            )));
        }
    };
    let Some(ball) = ball else {
        return Err(refuse(format!("the ball is not tracked at {:.2} s, so the match cannot be forked there", at_ns as f64 * 1e-9)));
    };
    if robots.is_empty() {
        return Err(refuse(format!("no robot is tracked at {:.2} s, so the match cannot be forked there", at_ns as f64 * 1e-9)));
    }
    let field = FieldGeometry::MIROSOT;
    let outside = |x: f64, y: f64| x.abs() > field.half_length_mm() + field.goal_depth_mm + ROBOT_SIZE_MM || y.abs() > field.half_width_mm() + ROBOT_SIZE_MM;
    if let Some((x, y)) = robots.iter().map(|r| (r.x_mm, r.y_mm)).chain([(ball.x_mm, ball.y_mm)]).find(|&(x, y)| outside(x, y)) {
        return Err(refuse(format!(
            "at {:.2} s an object stands at ({x:.0}, {y:.0}) mm, off the MiroSot 5v5 field the simulator plays on: \
             this is another field's match, which cannot be forked",
            at_ns as f64 * 1e-9
        )));
    }
    let (robots, placed) = with_every_robot(robots);
    let (score, half) = before.score.unwrap_or((Score::default(), if at_ns as f64 * 1e-9 >= half_s(run) { 2 } else { 1 }));
    let before_spread = before.spread(period_ns as f64 * 1e-9);
    let sent = |p: &RadioPacket, t: u64| p.header.map_or(t, |h| h.log_time_ns);
    let in_effect = before.packets.iter().rev().find(|(t, p)| sent(p, *t) + dead_ns <= at_ns).map(|(_, p)| p.clone());
    let in_flight = before.packets.iter().filter(|(t, p)| sent(p, *t) + dead_ns > at_ns).map(|(_, p)| p.clone()).collect();
    // Only a simulated world's frames warm the pipelines: footage's camera
    // is not the simulator's.
    let warm_up = if from == StartFrom::Truth { warm_frames(before.warm, at_ns, period_ns) } else { Vec::new() };
    // The simulator's own state is known; the estimator's is as uncertain
    // as vision's jitter says.
    let spread = if from == StartFrom::Truth { MIN_SPREAD } else { before_spread };
    let state = ForkState { time_ns: at_ns, robots, ball, score, half, in_flight, in_effect, warm_up };
    Ok(Fork { state, spread, from, placed })
}

/// Whether a warm-up frame keeps messages of `topic`: the world's, and
/// what vision saw.
fn warms(topic: Topic) -> bool {
    matches!(topic, Topic::CameraImage | Topic::CameraFrame | Topic::SimTruth | Topic::GameEvents | Topic::VisionSnapshot)
}

/// The warm-up of a fork at `at_ns`: the world's messages (and vision's)
/// of each frame at or before it, by log time. A frame with vision's
/// snapshot leaves its image out, so that the snapshot stands in for vision
/// ([`Runner::warm`](crate::runtime::Runner::warm)): the same vision on the
/// same images gives the same snapshots, and where it last saw the ball,
/// all vision remembers, it takes from them. Pixel vision over the 20 s
/// cost a pixel fork two thirds of its time.
fn warm_frames(frames: std::collections::BTreeMap<u64, Vec<Msg>>, at_ns: u64, period_ns: u64) -> Vec<WarmFrame> {
    frames
        .into_iter()
        .filter(|(t, _)| *t <= at_ns)
        .map(|(time_ns, mut messages)| {
            if messages.iter().any(|m| matches!(m, Msg::Snapshot(_))) {
                messages.retain(|m| !matches!(m, Msg::CompressedImage(_) | Msg::RawImage(_)));
            }
            WarmFrame { frame: time_ns / period_ns, time_ns, messages }
        })
        .collect()
}

fn half_s(run: &RunConfig) -> f64 {
    run.world.physics().map_or_else(|| crate::sim::physics::PhysicsConfig::default().half_s, |(p, _)| p.half_s)
}

fn truth_robots(truth: &SimTruth) -> Vec<ForkRobot> {
    truth
        .robots
        .iter()
        .filter_map(|r| {
            let p = r.pose?;
            let v = r.velocity.unwrap_or_default();
            Some(ForkRobot {
                team: Team::try_from(r.team).unwrap_or(Team::Unspecified),
                id: r.robot_id,
                x_mm: p.x_mm,
                y_mm: p.y_mm,
                theta_rad: p.theta_rad,
                vx_mm_s: v.vx_mm_s,
                vy_mm_s: v.vy_mm_s,
                omega_rad_s: r.angular_velocity_rad_s,
                left_mm_s: r.left_mm_s,
                right_mm_s: r.right_mm_s,
            })
        })
        .collect()
}

fn truth_ball(truth: &SimTruth) -> Option<ForkBall> {
    let b = truth.ball?;
    let p = b.position?;
    let v = b.velocity.unwrap_or_default();
    Some(ForkBall { x_mm: p.x_mm, y_mm: p.y_mm, vx_mm_s: v.vx_mm_s, vy_mm_s: v.vy_mm_s })
}

/// Our robots and the opponents as the estimator tracked them. Wheel
/// speeds follow from the speed along the heading and the turn rate; an
/// opponent track has no heading, so it faces where it moves (or our goal).
fn tracked(world: &WorldData, run: &RunConfig) -> (Vec<ForkRobot>, Option<ForkBall>) {
    let drive = run.estimator.config().drive();
    let lost = crate::msg::v1::TrackStatus::Lost as i32;
    let mut robots = Vec::new();
    for r in world.robots.iter().filter(|r| r.status != lost) {
        let Some(p) = r.observed else { continue };
        let v = r.velocity.unwrap_or_default();
        let (speed, omega) = (r.speed_mm_s, r.angular_velocity_rad_s);
        let (left_mm_s, right_mm_s) = drive.wheels(speed, omega);
        robots.push(ForkRobot {
            team: Team::Home,
            id: r.robot_id,
            x_mm: p.x_mm,
            y_mm: p.y_mm,
            theta_rad: p.theta_rad,
            vx_mm_s: v.vx_mm_s,
            vy_mm_s: v.vy_mm_s,
            omega_rad_s: omega,
            left_mm_s,
            right_mm_s,
        });
    }
    let mut next_id = 0;
    for o in world.opponents.iter().filter(|o| o.status != lost).take(crate::field::TEAM_SIZE) {
        let Some(p) = o.observed else { continue };
        let v = o.velocity.unwrap_or_default();
        let speed = v.vx_mm_s.hypot(v.vy_mm_s);
        let theta = if speed > 50.0 { v.vy_mm_s.atan2(v.vx_mm_s) } else { std::f64::consts::PI };
        robots.push(ForkRobot {
            team: Team::Away,
            id: next_id,
            x_mm: p.x_mm,
            y_mm: p.y_mm,
            theta_rad: theta,
            vx_mm_s: v.vx_mm_s,
            vy_mm_s: v.vy_mm_s,
            omega_rad_s: 0.0,
            left_mm_s: speed,
            right_mm_s: speed,
        });
        next_id += 1;
    }
    let ball = world.ball.filter(|b| b.status != lost).and_then(|b| {
        let p = b.observed?;
        let v = b.velocity.unwrap_or_default();
        Some(ForkBall { x_mm: p.x_mm, y_mm: p.y_mm, vx_mm_s: v.vx_mm_s, vy_mm_s: v.vy_mm_s })
    });
    (robots, ball)
}

/// What the newest snapshot saw, moving as far as from the one before.
fn seen(snapshots: &[Option<(u64, crate::msg::v1::Snapshot)>; 2], run: &RunConfig) -> (Vec<ForkRobot>, Option<ForkBall>, u64) {
    let drive = run.estimator.config().drive();
    let Some((t, now)) = &snapshots[1] else { return (Vec::new(), None, 0) };
    let before = snapshots[0].as_ref().filter(|(t0, _)| t0 < t);
    let dt = before.map_or(1.0, |(t0, _)| (t - t0) as f64 * 1e-9);
    let velocity = |now: (f64, f64), then: Option<(f64, f64)>| then.map_or((0.0, 0.0), |p| ((now.0 - p.0) / dt, (now.1 - p.1) / dt));
    let mut robots = Vec::new();
    for r in now.robots.iter().filter(|r| r.seen) {
        let Some(p) = r.pose else { continue };
        let then = before.and_then(|(_, s)| s.robots.iter().find(|q| q.robot_id == r.robot_id && q.seen)).and_then(|q| q.pose);
        let (vx, vy) = velocity((p.x_mm, p.y_mm), then.map(|q| (q.x_mm, q.y_mm)));
        let omega = then.map_or(0.0, |q| crate::geom::wrap_angle(p.theta_rad - q.theta_rad) / dt);
        let speed = vx * p.theta_rad.cos() + vy * p.theta_rad.sin();
        let (left_mm_s, right_mm_s) = drive.wheels(speed, omega);
        robots.push(ForkRobot { team: Team::Home, id: r.robot_id, x_mm: p.x_mm, y_mm: p.y_mm, theta_rad: p.theta_rad, vx_mm_s: vx, vy_mm_s: vy, omega_rad_s: omega, left_mm_s, right_mm_s });
    }
    for (id, o) in now.opponents.iter().filter_map(|o| o.position).take(crate::field::TEAM_SIZE).enumerate() {
        robots.push(ForkRobot { team: Team::Away, id: id as u32, x_mm: o.x_mm, y_mm: o.y_mm, theta_rad: std::f64::consts::PI, vx_mm_s: 0.0, vy_mm_s: 0.0, omega_rad_s: 0.0, left_mm_s: 0.0, right_mm_s: 0.0 });
    }
    let ball = now.ball.filter(|b| b.seen).and_then(|b| b.position).map(|p| {
        let then = before.and_then(|(_, s)| s.ball.filter(|b| b.seen).and_then(|b| b.position)).map(|q| (q.x_mm, q.y_mm));
        let (vx, vy) = velocity((p.x_mm, p.y_mm), then);
        ForkBall { x_mm: p.x_mm, y_mm: p.y_mm, vx_mm_s: vx, vy_mm_s: vy }
    });
    (robots, ball, *t)
}

/// Every robot of both teams: those the log lacks stand still at their
/// team's defending kick-off spot ([`crate::rules::DEFAULT_KICK_OFF`]).
fn with_every_robot(mut robots: Vec<ForkRobot>) -> (Vec<ForkRobot>, Vec<(Team, u32)>) {
    let mut placed = Vec::new();
    for team in [Team::Home, Team::Away] {
        for id in 0..crate::field::TEAM_SIZE as u32 {
            if robots.iter().any(|r| r.team == team && r.id == id) {
                continue;
            }
            let (x, y) = crate::rules::DEFAULT_KICK_OFF.defend[id as usize];
            let side = team.attack_sign();
            let theta = if side > 0.0 { 0.0 } else { std::f64::consts::PI };
            robots.push(ForkRobot { team, id, x_mm: x * side, y_mm: y * side, theta_rad: theta, vx_mm_s: 0.0, vy_mm_s: 0.0, omega_rad_s: 0.0, left_mm_s: 0.0, right_mm_s: 0.0 });
            placed.push((team, id));
        }
    }
    (robots, placed)
}

/// What a fork changes, each `None` keeping what the log states.
#[derive(Clone, Debug, Default)]
pub struct Changes {
    pub home: Option<StrategySource>,
    pub away: Option<StrategySource>,
    pub estimator: Option<crate::config::EstimatorKind>,
    pub motion: Option<crate::config::MotionKind>,
    pub vision: Option<crate::config::VisionKind>,
}

impl Changes {
    /// Whether anything of our team or theirs changes.
    pub fn any(&self) -> bool {
        self.home.is_some() || self.away.is_some() || self.estimator.is_some() || self.motion.is_some()
    }
}

/// The run of a fork from the log's `run`: the same physics world (for
/// footage, a default one with the synthetic camera, and the away team
/// `fallback_away` unless the changes name it), `changes` applied, `seed`.
/// `vision` applies to both sides, the other changes to the changed side
/// only (`changed`).
pub fn fork_run(run: &RunConfig, changes: &Changes, changed: bool, seed: u64, fallback_away: &StrategySource) -> RunConfig {
    let mut fork = run.clone();
    let (physics, away) = match run.world.physics() {
        Some(world) => world,
        None => {
            // Footage: the simulator's own camera, lens and colours.
            let camera = Some(crate::sim::camera::CameraConfig::default());
            fork.vision.calibration = None;
            (crate::sim::physics::PhysicsConfig { camera, ..Default::default() }, fallback_away.clone())
        }
    };
    let away = match (&changes.away, changed) {
        (Some(a), true) => a.clone(),
        _ => away,
    };
    // The forks' logs keep no images: the camera hands vision its frames
    // raw, without a JPEG pass each way (a live camera does too).
    let mut physics = physics;
    if let Some(camera) = physics.camera.as_mut() {
        camera.raw_frames = true;
    }
    fork.world = WorldSetup::Physics { physics, away };
    if let Some(v) = changes.vision {
        fork.vision.implementation = v;
    }
    if fork.world.camera().is_none() {
        fork.vision.implementation = crate::config::VisionKind::Truth;
    }
    if changed {
        if let Some(home) = &changes.home {
            fork.strategy.home = home.clone();
        }
        if let Some(e) = changes.estimator {
            fork.estimator = fork.estimator.with_kind(e);
        }
        if let Some(m) = changes.motion {
            fork.motion.implementation = m;
        }
    }
    fork.seed = seed;
    fork.finish()
}

/// When a fork stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Until {
    /// After this many frames, or at the first stoppage (a goal, a free
    /// ball, the end of a half) if that comes first.
    Stoppage { frames: u64 },
    /// After this many frames, whatever happens.
    Frames(u64),
}

/// What happened in one fork, from the fork on (our team is home).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    pub seed: u64,
    pub changed: bool,
    pub played_s: f64,
    /// `goal`, `free_ball`, `half_end` or `time`.
    pub ended_by: String,
    pub goals_for: u32,
    pub goals_against: u32,
    pub shots_for: u32,
    pub shots_against: u32,
    /// Seconds from the fork to our first shot, if we shot.
    pub first_shot_s: Option<f64>,
    pub possession: f64,
    /// Where the ball was when the fork ended, mm.
    pub ball_end: (f64, f64),
    /// The ball's path from the fork on, a point a frame (the fork's log
    /// holds it in full; the record draws it).
    #[serde(skip)]
    pub ball_path: Vec<(f64, f64)>,
    /// Our robots (id, x, y) a frame at a time from the frame after the
    /// fork, mm.
    #[serde(skip)]
    pub our_path: Vec<Vec<(u32, f64, f64)>>,
}

/// A sink that passes everything on and keeps the statistics of the fork
/// (without the images), and the first stoppage.
struct Watch<'a> {
    inner: &'a mut dyn Sink,
    tally: MatchTally,
    stoppage: Option<String>,
    ball: (f64, f64),
    path: Vec<(f64, f64)>,
    ours: Vec<Vec<(u32, f64, f64)>>,
    last_ns: u64,
}

impl Sink for Watch<'_> {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), SinkError> {
        self.inner.emit(prefix, log_time_ns, msg)?;
        if !prefix.is_empty() || matches!(msg, Msg::CompressedImage(_) | Msg::RawImage(_) | Msg::CompressedVideo(_)) {
            return Ok(());
        }
        self.last_ns = log_time_ns;
        match msg {
            Msg::GameEvent(e) if self.stoppage.is_none() => {
                let kind = GameEventKind::try_from(e.kind).unwrap_or(GameEventKind::Unspecified);
                self.stoppage = match kind {
                    GameEventKind::Goal => Some("goal"),
                    GameEventKind::FreeBall => Some("free_ball"),
                    GameEventKind::HalfEnd | GameEventKind::MatchEnd => Some("half_end"),
                    _ => None,
                }
                .map(str::to_owned);
                if self.stoppage.is_some() && self.path.len() >= 2 {
                    // The referee has already put the ball back: the fork
                    // ends where the ball was before (in the goal, say).
                    self.path.pop();
                    self.ball = self.path.last().copied().unwrap_or(self.ball);
                }
            }
            Msg::SimTruth(t) => {
                if let Some(p) = t.ball.and_then(|b| b.position) {
                    self.ball = (p.x_mm, p.y_mm);
                    self.path.push(self.ball);
                }
                self.ours.push(our_poses(t));
            }
            _ => {}
        }
        let m = LoggedMsg { channel: msg.topic().name().to_owned(), log_time_ns, msg: msg.clone() };
        self.tally.push(&m);
        Ok(())
    }
}

/// Play one fork of `state` under `run` into `sink`, from the frame after
/// the fork until `until`.
pub fn play(registry: &Registry, run: &RunConfig, state: &ForkState, until: Until, sink: &mut dyn Sink) -> Result<Outcome, WhatIfError> {
    let period_ns = run.timing.frame_period_ns.max(1);
    let first = state.time_ns / period_ns + 1;
    let (frames, stop_at_stoppage) = match until {
        Until::Stoppage { frames } => (frames, true),
        Until::Frames(frames) => (frames, false),
    };
    let world = fork_world(run, state)?;
    let mut game = SimMatch::in_world(registry, run, world, first, frames)?;
    game.warm_up(&state.warm_up)?;
    play_on(&mut game, run, state.time_ns, (state.ball.x_mm, state.ball.y_mm), first, frames, stop_at_stoppage, sink)
}

/// Play `game` on from the fork at `at_ns` (the ball at `ball`), frames
/// `first ..`, and count what happens.
#[allow(clippy::too_many_arguments)]
fn play_on(game: &mut SimMatch, run: &RunConfig, at_ns: u64, ball: (f64, f64), first: u64, frames: u64, stop_at_stoppage: bool, sink: &mut dyn Sink) -> Result<Outcome, WhatIfError> {
    let mut watch = Watch { inner: sink, tally: MatchTally::new(run.field, run.stats), stoppage: None, ball, path: Vec::new(), ours: Vec::new(), last_ns: at_ns };
    for k in 0..frames {
        game.step(first + k, &mut watch)?;
        if stop_at_stoppage && watch.stoppage.is_some() {
            break;
        }
    }
    let Watch { tally, stoppage, ball, path, ours, last_ns, .. } = watch;
    let (stats, events) = tally.finish();
    let team = |t: Team| stats.teams.get(t.name()).cloned().unwrap_or_default();
    let (us, them) = (team(Team::Home), team(Team::Away));
    let first_shot_s = events
        .shots
        .iter()
        .filter(|(source, s)| *source == stats.source && s.team == Team::Home)
        .map(|(_, s)| s.t_ns.saturating_sub(at_ns) as f64 * 1e-9)
        .reduce(f64::min);
    Ok(Outcome {
        seed: run.seed,
        changed: false,
        played_s: last_ns.saturating_sub(at_ns) as f64 * 1e-9,
        ended_by: stoppage.unwrap_or_else(|| "time".to_owned()),
        goals_for: us.goals,
        goals_against: them.goals,
        shots_for: us.shots,
        shots_against: them.shots,
        first_shot_s,
        possession: us.possession,
        ball_end: ball,
        ball_path: path,
        our_path: ours,
    })
}

/// One side's forks in numbers.
#[derive(Clone, Debug, Serialize)]
pub struct SideAnswer {
    /// `changed` or `recorded`.
    pub side: String,
    pub forks: usize,
    pub goals_for: Estimate,
    pub goals_against: Estimate,
    pub shots_for: Estimate,
    pub shots_against: Estimate,
    /// Forks in which we scored, and in which we conceded.
    pub scored_in: usize,
    pub conceded_in: usize,
    /// Seconds to our first shot, over the forks with one.
    pub first_shot_s: Estimate,
    pub shot_in: usize,
    pub possession: Estimate,
    /// Where the ball ended along the field, mm (+ towards their goal).
    pub ball_end_x_mm: Estimate,
}

/// The paired answer of a what-if.
#[derive(Clone, Debug, Serialize)]
pub struct Answer {
    pub at_s: f64,
    pub seeds: usize,
    pub changed: SideAnswer,
    pub recorded: SideAnswer,
    /// Changed minus recorded, per seed: goal difference, shots, ball end.
    pub goal_difference: Estimate,
    pub shots_for: Estimate,
    pub ball_end_x_mm: Estimate,
    pub verdict: String,
}

fn side(name: &str, forks: &[&Outcome]) -> SideAnswer {
    let of = |f: &dyn Fn(&Outcome) -> f64| forks.iter().map(|o| f(o)).collect::<Vec<_>>();
    let counted = |f: &dyn Fn(&Outcome) -> f64| estimate_in(&of(f), 0.0, f64::INFINITY);
    let first: Vec<f64> = forks.iter().filter_map(|o| o.first_shot_s).collect();
    SideAnswer {
        side: name.to_owned(),
        forks: forks.len(),
        goals_for: counted(&|o| f64::from(o.goals_for)),
        goals_against: counted(&|o| f64::from(o.goals_against)),
        shots_for: counted(&|o| f64::from(o.shots_for)),
        shots_against: counted(&|o| f64::from(o.shots_against)),
        scored_in: forks.iter().filter(|o| o.goals_for > 0).count(),
        conceded_in: forks.iter().filter(|o| o.goals_against > 0).count(),
        first_shot_s: estimate_in(&first, 0.0, f64::INFINITY),
        shot_in: first.len(),
        possession: estimate_in(&of(&|o| o.possession), 0.0, 1.0),
        ball_end_x_mm: estimate(&of(&|o| o.ball_end.0)),
    }
}

/// Pair the forks seed by seed and say what the change did.
pub fn answer(at_ns: u64, outcomes: &[Outcome]) -> Answer {
    let changed: Vec<&Outcome> = outcomes.iter().filter(|o| o.changed).collect();
    let recorded: Vec<&Outcome> = outcomes.iter().filter(|o| !o.changed).collect();
    let pairs: Vec<(&Outcome, &Outcome)> = changed.iter().filter_map(|c| recorded.iter().find(|r| r.seed == c.seed).map(|r| (*c, *r))).collect();
    let diff = |f: &dyn Fn(&Outcome) -> f64| estimate(&pairs.iter().map(|(c, r)| f(c) - f(r)).collect::<Vec<_>>());
    let (c, r) = (side("changed", &changed), side("recorded", &recorded));
    let goal_difference = diff(&|o| f64::from(o.goals_for) - f64::from(o.goals_against));
    let verdict = verdict(&c, &r, &goal_difference);
    Answer {
        at_s: at_ns as f64 * 1e-9,
        seeds: pairs.len(),
        goal_difference,
        shots_for: diff(&|o| f64::from(o.shots_for)),
        ball_end_x_mm: diff(&|o| o.ball_end.0),
        changed: c,
        recorded: r,
        verdict,
    }
}

fn verdict(c: &SideAnswer, r: &SideAnswer, gd: &Estimate) -> String {
    let mut words = format!(
        "the changed team concedes in {} of {} forks against {} of {}, and scores in {} of {} against {} of {}",
        c.conceded_in, c.forks, r.conceded_in, r.forks, c.scored_in, c.forks, r.scored_in, r.forks
    );
    let sign = if gd.low > 0.0 {
        "; the change is better: its goal difference is higher".to_owned()
    } else if gd.high < 0.0 {
        "; the change is worse: its goal difference is lower".to_owned()
    } else {
        "; the forks cannot tell the two apart: the goal difference's interval holds 0".to_owned()
    };
    words.push_str(&format!("{sign} (paired difference {:+.2} [{:+.2}, {:+.2}] goals a fork)", gd.mean, gd.low, gd.high));
    words
}

/// Our robots (id, x, y) in `truth`, mm.
pub fn our_poses(truth: &SimTruth) -> Vec<(u32, f64, f64)> {
    truth.robots.iter().filter(|r| r.team == Team::Home as i32).filter_map(|r| r.pose.map(|p| (r.robot_id, p.x_mm, p.y_mm))).collect()
}

/// The match as the log holds it after a fork, a frame at a time from the
/// frame after it: the ball and our robots (id, x, y), mm.
#[derive(Clone, Debug, Default)]
pub struct LoggedPath {
    pub ball: Vec<(f64, f64)>,
    pub ours: Vec<Vec<(u32, f64, f64)>>,
}

/// How closely the recorded forks follow the match as it was logged, over
/// the first `frames` frames: the median over the forks of each one's mean
/// distance, mm. `None` without recorded forks or without the logged
/// thing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Fidelity {
    /// The ball's distance.
    pub ball_mm: Option<f64>,
    /// Our robots' distance, over the robots both hold.
    pub robots_mm: Option<f64>,
}

pub fn fidelity(logged: &LoggedPath, outcomes: &[Outcome], frames: usize) -> Fidelity {
    let recorded: Vec<&Outcome> = outcomes.iter().filter(|o| !o.changed).collect();
    let ball = recorded.iter().filter_map(|o| {
        let n = frames.min(logged.ball.len()).min(o.ball_path.len());
        (n > 0).then(|| (0..n).map(|k| (o.ball_path[k].0 - logged.ball[k].0).hypot(o.ball_path[k].1 - logged.ball[k].1)).sum::<f64>() / n as f64)
    });
    let ball_mm = median(ball.collect());
    let robots = recorded.iter().filter_map(|o| {
        let (mut sum, mut n) = (0.0, 0usize);
        for (forked, seen) in o.our_path.iter().zip(&logged.ours).take(frames) {
            for &(id, x, y) in forked {
                if let Some(&(_, lx, ly)) = seen.iter().find(|r| r.0 == id) {
                    sum += (x - lx).hypot(y - ly);
                    n += 1;
                }
            }
        }
        (n > 0).then(|| sum / n as f64)
    });
    Fidelity { ball_mm, robots_mm: median(robots.collect()) }
}

fn median(mut xs: Vec<f64>) -> Option<f64> {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    (n > 0).then(|| if n % 2 == 1 { xs[n / 2] } else { (xs[n / 2 - 1] + xs[n / 2]) / 2.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(seed: u64, changed: bool, goals_for: u32, goals_against: u32) -> Outcome {
        Outcome {
            seed,
            changed,
            played_s: 5.0,
            ended_by: "time".to_owned(),
            goals_for,
            goals_against,
            shots_for: goals_for,
            shots_against: goals_against,
            first_shot_s: (goals_for > 0).then_some(1.0),
            possession: 0.5,
            ball_end: (0.0, 0.0),
            ball_path: Vec::new(),
            our_path: Vec::new(),
        }
    }

    #[test]
    fn the_answer_pairs_forks_by_seed_and_says_which_side_concedes() {
        let mut outcomes = Vec::new();
        for seed in 0..10 {
            outcomes.push(outcome(seed, true, 0, u32::from(seed < 2)));
            outcomes.push(outcome(seed, false, 0, u32::from(seed < 8)));
        }
        let a = answer(3_000_000_000, &outcomes);
        assert_eq!((a.seeds, a.changed.conceded_in, a.recorded.conceded_in), (10, 2, 8));
        assert!(a.goal_difference.mean > 0.5 && a.goal_difference.low > 0.0, "{:?}", a.goal_difference);
        assert!(a.verdict.contains("concedes in 2 of 10 forks against 8 of 10") && a.verdict.contains("better"), "{}", a.verdict);
        let same: Vec<Outcome> = (0..6).flat_map(|s| [outcome(s, true, 1, 0), outcome(s, false, 1, 0)]).collect();
        assert!(answer(0, &same).verdict.contains("cannot tell"), "{}", answer(0, &same).verdict);
    }

    #[test]
    fn vision_jitter_gives_the_spread_and_smooth_motion_none() {
        let mut before = Before::default();
        // A robot moving at constant speed: no second differences.
        before.seen.insert((0, 1), (0..30).map(|k| (10.0 * f64::from(k), 0.0, 0.0)).collect());
        assert_eq!(before.spread(0.03), MIN_SPREAD);
        // Alternating ±3 mm: second differences of 12 mm in x.
        before.seen.insert((0, 2), (0..30).map(|k| (if k % 2 == 0 { 3.0 } else { -3.0 }, 0.0, 0.0)).collect());
        let s = before.spread(0.03);
        assert!(s.position_mm > 2.0 && s.position_mm < 4.0, "{s:?}");
    }

    #[test]
    fn fidelity_is_the_median_over_the_recorded_forks_of_each_one_s_mean_distance() {
        let logged = LoggedPath { ball: vec![(0.0, 0.0), (0.0, 0.0)], ours: vec![vec![(0, 0.0, 0.0), (1, 100.0, 0.0)], vec![(0, 0.0, 0.0)]] };
        let fork = |changed: bool, d: f64| Outcome {
            ball_path: vec![(d, 0.0), (d, 0.0)],
            // Robot 1 is not tracked in the second frame; robot 2 never.
            our_path: vec![vec![(0, 0.0, d), (1, 100.0, d), (2, 9e9, 0.0)], vec![(0, 0.0, 3.0 * d)]],
            ..outcome(1, changed, 0, 0)
        };
        let outcomes = [fork(false, 1.0), fork(false, 2.0), fork(false, 30.0), fork(true, 1000.0)];
        let f = fidelity(&logged, &outcomes, 2);
        assert_eq!(f.ball_mm, Some(2.0));
        // Fork 2: (2 + 2 + 6) / 3.
        assert_eq!(f.robots_mm, Some(10.0 / 3.0));
        assert_eq!(fidelity(&LoggedPath::default(), &outcomes, 2), Fidelity::default());
    }

}
