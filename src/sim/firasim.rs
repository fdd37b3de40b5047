//! A world of someone else's physics, through the FIRASim protocol
//! (`schemas/fira_message/`): each frame, both teams' wheel commands (and a
//! replacement when our referee places the teams) go to the simulator, and
//! its next environment comes back as the frame's truth.
//!
//! Our team plays yellow, the opponent blue. The referee is ours, as in the
//! physics world: goals by the rule of [`crate::rules`], kick-offs and free
//! balls placed through `Replacement`, halves. The simulator's own physics
//! (motors, mass, friction) is what makes this world another: the commands
//! act as soon as the simulator takes them, so the world adds no dead time
//! of its own, and `mi20 calibrate dead-time` measures what the protocol
//! makes of it on the world's logs.
//!
//! Pure code over a [`Transport`]: the UDP sockets live at the edge
//! (`crate::edge::firasim`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::camera::{CameraConfig, SyntheticCamera};
use super::opponent::{mirror, Opponent};
use crate::field::{FieldGeometry, TEAM_SIZE};
use crate::msg::fira::sim_to_ref::{BallReplacement, Command, Commands, Environment, Packet, Replacement, RobotReplacement};
use crate::msg::fira::Robot as FiraRobot;
use crate::msg::v1::{GameEvent, GameEventKind, Point2, Pose2, RadioPacket, Score, SimTruth, Team, TruthBall, TruthRobot, Velocity2};
use crate::msg::Msg;
use crate::rules::{cleared_of, free_ball, goal_scored, halves, score_goal, KickOff, BALL_JITTER_MM, KICK_OFF_JITTER_MM};
use crate::runtime::{Ctx, StageError};

/// Where the simulator is and how this world plays in it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiraConfig {
    /// Where the simulator's environments arrive: a unicast address this
    /// world binds, or a multicast group it joins (FIRASim's default is
    /// 224.5.23.2:10020).
    pub vision_addr: String,
    /// Where the simulator takes commands (FIRASim's default port 20011).
    pub command_addr: String,
    /// The simulated robots' wheel radius: commands go out in rad/s.
    pub wheel_radius_mm: f64,
    /// How long to wait for an environment before the world fails.
    pub timeout_ms: u64,
    pub half_s: f64,
    /// The ball lying within this of one spot for `free_ball_s` is a free ball.
    pub free_ball_still_mm: f64,
    pub free_ball_s: f64,
    /// A synthetic camera drawing the simulator's truth, for pixel vision.
    pub camera: Option<CameraConfig>,
    pub jpeg_quality: i32,
    /// Seed of the referee's placements and the camera's noise.
    pub seed: u64,
}

impl Default for FiraConfig {
    fn default() -> Self {
        FiraConfig {
            vision_addr: "127.0.0.1:10020".to_owned(),
            command_addr: "127.0.0.1:20011".to_owned(),
            wheel_radius_mm: 26.0,
            timeout_ms: 2000,
            half_s: 300.0,
            free_ball_still_mm: 20.0,
            free_ball_s: 5.0,
            camera: None,
            jpeg_quality: 80,
            seed: 0,
        }
    }
}

/// The exchange with a simulator: a packet out, the next environment in.
pub trait Transport: Send {
    fn send(&mut self, packet: &Packet) -> Result<(), String>;
    /// The first environment the simulator sends after the last packet.
    fn receive(&mut self) -> Result<Environment, String>;
}

/// The world.
pub struct FiraWorld {
    config: FiraConfig,
    transport: Box<dyn Transport>,
    away: Box<dyn Opponent>,
    kick_offs: (KickOff, KickOff),
    camera: Option<SyntheticCamera>,
    rng: ChaCha8Rng,
    /// Wheel speeds commanded, mm/s, per robot id: ours from the radio, the
    /// opponent's from its pipeline.
    home: [(f64, f64); TEAM_SIZE],
    away_wheels: [(f64, f64); TEAM_SIZE],
    /// A placement to send with the next commands.
    replace: Option<Replacement>,
    score: Score,
    half: u32,
    started: bool,
    ended: bool,
    last: Option<SimTruth>,
    still_since: (f64, f64, u64),
}

impl FiraWorld {
    /// `kick_offs`: our formation and the opponent's, each in its own frame.
    pub fn new(config: FiraConfig, transport: Box<dyn Transport>, away: Box<dyn Opponent>, kick_offs: (KickOff, KickOff)) -> Result<FiraWorld, String> {
        if !(config.wheel_radius_mm.is_finite() && config.wheel_radius_mm > 0.0) {
            return Err(format!("wheel_radius_mm must be positive, got {}", config.wheel_radius_mm));
        }
        let camera = match config.camera {
            Some(mut c) => {
                c.seed ^= config.seed;
                Some(SyntheticCamera::new(c).map_err(|e| e.to_string())?)
            }
            None => None,
        };
        Ok(FiraWorld {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            transport,
            away,
            kick_offs,
            camera,
            home: [(0.0, 0.0); TEAM_SIZE],
            away_wheels: [(0.0, 0.0); TEAM_SIZE],
            replace: None,
            score: Score::default(),
            half: 1,
            started: false,
            ended: false,
            last: None,
            still_since: (0.0, 0.0, 0),
        })
    }

    /// Both teams in their kick-off formations for `kicker`, the ball on
    /// the centre spot, as the physics referee places them.
    fn kick_off(&mut self, kicker: Team) -> Replacement {
        let mut robots = Vec::new();
        for team in [Team::Home, Team::Away] {
            let formation = if team == Team::Home { &self.kick_offs.0 } else { &self.kick_offs.1 };
            let side = team.attack_sign();
            for id in 0..TEAM_SIZE {
                let (x, y) = if team == kicker { formation.attack[id] } else { formation.defend[id] };
                let jitter: f64 = self.rng.random_range(-KICK_OFF_JITTER_MM..KICK_OFF_JITTER_MM);
                let theta = if side > 0.0 { 0.0 } else { std::f64::consts::PI };
                robots.push(placed(team, id as u32, x * side, (y + jitter) * side, theta));
            }
        }
        let y: f64 = self.rng.random_range(-BALL_JITTER_MM..BALL_JITTER_MM);
        Replacement { ball: Some(BallReplacement { x: 0.0, y: y * 1e-3, vx: 0.0, vy: 0.0 }), robots }
    }

    /// The ball on `spot`, and every robot too near it moved out
    /// ([`cleared_of`]), as the physics referee puts them.
    fn free_ball(&self, truth: &SimTruth, spot: (f64, f64)) -> Replacement {
        let mut robots = Vec::new();
        for r in &truth.robots {
            let Some(p) = r.pose else { continue };
            if let Some((x, y)) = cleared_of(spot, (p.x_mm, p.y_mm)) {
                robots.push(placed(Team::try_from(r.team).unwrap_or(Team::Home), r.robot_id, x, y, p.theta_rad));
            }
        }
        Replacement { ball: Some(BallReplacement { x: spot.0 * 1e-3, y: spot.1 * 1e-3, vx: 0.0, vy: 0.0 }), robots }
    }

    /// The synthetic camera paints `tops` (the run's vision description).
    pub fn paint_tops(&mut self, tops: crate::camera::tops::Tops) -> Result<(), crate::camera::CameraError> {
        match &mut self.camera {
            Some(c) => c.set_tops(tops),
            None => Ok(()),
        }
    }

    fn commands(&self) -> Commands {
        let r = self.config.wheel_radius_mm;
        let mut robot_commands = Vec::new();
        for (team, wheels) in [(Team::Home, &self.home), (Team::Away, &self.away_wheels)] {
            for (id, (left, right)) in wheels.iter().enumerate() {
                robot_commands.push(Command { id: id as u32, yellowteam: team == Team::Home, wheel_left: left / r, wheel_right: right / r });
            }
        }
        Commands { robot_commands }
    }

    /// The referee, after the frame: goals, free balls, halves.
    fn referee(&mut self, truth: &SimTruth, now_ns: u64) -> Vec<(GameEventKind, Team, String)> {
        let mut events = Vec::new();
        let Some(ball) = truth.ball.and_then(|b| b.position) else { return events };
        let (bx, by) = (ball.x_mm, ball.y_mm);
        if let Some(scorer) = goal_scored(&FieldGeometry::MIROSOT, (bx, by)) {
            self.replace = Some(self.kick_off(scorer.other()));
            self.still_since = (0.0, 0.0, now_ns);
            return score_goal(&mut self.score, scorer, by).into();
        }
        let (still_mm, free_s) = (self.config.free_ball_still_mm, self.config.free_ball_s);
        if let Some((spot, call)) = free_ball(&mut self.still_since, (bx, by), now_ns, still_mm, free_s) {
            self.replace = Some(self.free_ball(truth, spot));
            events.push(call);
        }
        let (calls, kicker) = halves(&mut self.half, &mut self.ended, self.score, now_ns, self.config.half_s);
        if let Some(kicker) = kicker {
            self.replace = Some(self.kick_off(kicker));
        }
        events.extend(calls);
        events
    }

    fn failed(reason: String) -> StageError {
        StageError::Failed { slot: "world".to_owned(), implementation: "firasim".to_owned(), frame: 0, reason }
    }
}

/// A robot placed at field millimetres, turned `theta`.
fn placed(team: Team, id: u32, x_mm: f64, y_mm: f64, theta: f64) -> RobotReplacement {
    RobotReplacement {
        position: Some(FiraRobot { robot_id: id, x: x_mm * 1e-3, y: y_mm * 1e-3, orientation: theta }),
        yellowteam: team == Team::Home,
        turnon: true,
    }
}

/// The simulator's environment as the frame's truth, in millimetres; the
/// velocities are the differences from the frame before, and each robot's
/// wheel speeds are the ones commanded (the simulator does not say what its
/// motors do).
pub fn truth_of(env: &Environment, ctx: &Ctx, before: Option<&SimTruth>, commanded: [&[(f64, f64); TEAM_SIZE]; 2]) -> Result<SimTruth, String> {
    let frame = env.frame.as_ref().ok_or("the environment has no frame")?;
    let dt = before.and_then(|b| b.header).map(|h| ctx.log_time_ns.saturating_sub(h.log_time_ns) as f64 * 1e-9).filter(|dt| *dt > 0.0);
    let velocity = |now: (f64, f64), then: Option<(f64, f64)>| match (dt, then) {
        (Some(dt), Some(p)) => ((now.0 - p.0) / dt, (now.1 - p.1) / dt),
        _ => (0.0, 0.0),
    };
    let mut robots = Vec::new();
    for (team, list) in [(Team::Home, &frame.robots_yellow), (Team::Away, &frame.robots_blue)] {
        for r in list.iter().filter(|r| (r.robot_id as usize) < TEAM_SIZE) {
            let (x, y, theta) = (r.x * 1e3, r.y * 1e3, crate::geom::wrap_angle(r.orientation));
            let then = before.and_then(|b| b.robots.iter().find(|q| q.team == team as i32 && q.robot_id == r.robot_id)).and_then(|q| q.pose);
            let (vx, vy) = velocity((x, y), then.map(|p| (p.x_mm, p.y_mm)));
            let omega = match (dt, then) {
                (Some(dt), Some(p)) => crate::geom::wrap_angle(theta - p.theta_rad) / dt,
                _ => 0.0,
            };
            let (left, right) = commanded[usize::from(team == Team::Away)][r.robot_id as usize];
            robots.push(TruthRobot {
                team: team as i32,
                robot_id: r.robot_id,
                pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: theta }),
                velocity: Some(Velocity2 { vx_mm_s: vx, vy_mm_s: vy }),
                angular_velocity_rad_s: omega,
                left_mm_s: left,
                right_mm_s: right,
                ..TruthRobot::default()
            });
        }
    }
    robots.sort_by_key(|r| (r.team, r.robot_id));
    let ball = frame.ball.as_ref().ok_or("the environment's frame has no ball")?;
    let (bx, by) = (ball.x * 1e3, ball.y * 1e3);
    let then = before.and_then(|b| b.ball).and_then(|b| b.position).map(|p| (p.x_mm, p.y_mm));
    let (vx, vy) = velocity((bx, by), then);
    Ok(SimTruth {
        header: ctx.header(),
        robots,
        ball: Some(TruthBall { position: Some(Point2 { x_mm: bx, y_mm: by }), velocity: Some(Velocity2 { vx_mm_s: vx, vy_mm_s: vy }) }),
        dead_time_s: 0.0,
    })
}

impl super::ahead::World for FiraWorld {
    fn dead_time_ns(&self) -> u64 {
        0
    }

    fn receive(&mut self, radio: &RadioPacket) {
        if let Ok(p) = crate::radio::packet::decode(&radio.payload) {
            self.home = p.commanded();
        }
    }

    fn frame(&mut self, ctx: &Ctx) -> Result<Vec<Msg>, StageError> {
        let mut raised = Vec::new();
        if !self.started {
            self.started = true;
            self.replace = Some(self.kick_off(Team::Home));
            self.still_since = (0.0, 0.0, ctx.log_time_ns);
            raised.push((GameEventKind::MatchStart, Team::Unspecified, "match start".to_owned()));
            raised.push((GameEventKind::HalfStart, Team::Unspecified, "first half".to_owned()));
            raised.push((GameEventKind::KickOff, Team::Home, "first kick-off".to_owned()));
        }
        let packet = Packet { cmd: Some(self.commands()), replace: self.replace.take() };
        self.transport.send(&packet).map_err(FiraWorld::failed)?;
        let env = self.transport.receive().map_err(FiraWorld::failed)?;
        let truth = truth_of(&env, ctx, self.last.as_ref(), [&self.home, &self.away_wheels]).map_err(FiraWorld::failed)?;
        if raised.is_empty() {
            raised = self.referee(&truth, ctx.log_time_ns);
        }
        let away = self.away.step(ctx, &mirror(&truth))?;
        if let Ok(p) = crate::radio::packet::decode(&away.payload) {
            self.away_wheels = p.commanded();
        }
        let ball = truth.ball.and_then(|b| b.position).unwrap_or_default();
        let (image, frame) = SyntheticCamera::frame_messages(self.camera.as_mut(), &truth, ctx, self.config.jpeg_quality, "firasim")
            .map_err(|e| FiraWorld::failed(e.to_string()))?;
        let mut out: Vec<Msg> = image.0.into_iter().collect();
        out.push(Msg::CameraFrame(frame));
        out.push(Msg::SimTruth(truth.clone()));
        for (kind, team, detail) in raised {
            out.push(Msg::GameEvent(GameEvent { header: ctx.header(), kind: kind as i32, team: team as i32, ball: Some(ball), score: Some(self.score), half: self.half, detail }));
        }
        self.last = Some(truth);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::fira::{Ball, Frame};

    /// A simulator that keeps every packet and answers with one frame.
    struct Echo {
        sent: std::sync::Arc<std::sync::Mutex<Vec<Packet>>>,
        ball_x: f64,
    }

    impl Transport for Echo {
        fn send(&mut self, packet: &Packet) -> Result<(), String> {
            self.sent.lock().map_err(|e| e.to_string())?.push(packet.clone());
            Ok(())
        }
        fn receive(&mut self) -> Result<Environment, String> {
            let robot = |id| FiraRobot { robot_id: id, x: -0.5, y: 0.1 * f64::from(id), orientation: 0.0 };
            let frame = Frame { ball: Some(Ball { x: self.ball_x, y: 0.0, z: 0.02 }), robots_yellow: (0..5).map(robot).collect(), robots_blue: Vec::new() };
            Ok(Environment { step: 1, frame: Some(frame), field: None })
        }
    }

    struct Still;
    impl Opponent for Still {
        fn step(&mut self, ctx: &Ctx, _: &SimTruth) -> Result<RadioPacket, StageError> {
            use crate::runtime::Stage as _;
            crate::radio::RadioEncoder::default().step(ctx, crate::runtime::Current(crate::msg::v1::Velocities { header: ctx.header(), commands: Vec::new() }))
        }
    }

    #[test]
    fn the_world_places_the_kick_off_sends_commands_in_rad_s_and_scores_a_ball_in_the_goal() {
        use super::super::ahead::World as _;
        let sent = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let transport = Box::new(Echo { sent: sent.clone(), ball_x: 1.2 });
        let kick = crate::rules::DEFAULT_KICK_OFF;
        let mut world = FiraWorld::new(FiraConfig::default(), transport, Box::new(Still), (kick, kick)).unwrap();
        let v = crate::msg::v1::Velocities {
            header: None,
            commands: vec![crate::msg::v1::WheelCommand { robot_id: 2, left_mm_s: 260.0, right_mm_s: -130.0, ..Default::default() }],
        };
        let packet = {
            use crate::runtime::Stage as _;
            crate::radio::RadioEncoder::default().step(&Ctx::new(0, 0), crate::runtime::Current(v)).unwrap()
        };
        world.receive(&packet);
        let first = world.frame(&Ctx::new(0, 0)).unwrap();
        // The first packet places both teams; ours is yellow.
        let packets = sent.lock().unwrap().clone();
        let placed = packets[0].replace.as_ref().unwrap();
        assert_eq!(placed.robots.len(), 10);
        assert!(placed.robots.iter().filter(|r| r.yellowteam).all(|r| r.position.unwrap().x < 0.0));
        let command = packets[0].cmd.as_ref().unwrap().robot_commands.iter().find(|c| c.yellowteam && c.id == 2).copied().unwrap();
        assert!((command.wheel_left - 10.0).abs() < 1e-9 && (command.wheel_right + 5.0).abs() < 1e-9, "{command:?}");
        let Some(Msg::SimTruth(truth)) = first.iter().find(|m| matches!(m, Msg::SimTruth(_))) else { panic!("no truth") };
        assert_eq!(truth.robots.len(), 5);
        assert!((truth.robots[1].pose.unwrap().y_mm - 100.0).abs() < 1e-9);
        // The ball at 1.2 m is in the goal we attack: a goal, and the
        // kick-off goes with the next packet.
        let second = world.frame(&Ctx::new(1, 30_000_000)).unwrap();
        let goal = second.iter().find_map(|m| match m {
            Msg::GameEvent(e) if e.kind == GameEventKind::Goal as i32 => Some(e.clone()),
            _ => None,
        });
        assert_eq!(goal.unwrap().score.unwrap().home, 1);
        world.frame(&Ctx::new(2, 60_000_000)).unwrap();
        assert!(sent.lock().unwrap()[2].replace.is_some());
    }
}
