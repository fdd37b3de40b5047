//! Starting the physics world from a logged moment ([`ForkState`]) rather
//! than from a kick-off.

use rapier2d::prelude::*;

use super::{PhysicsWorld, M};
use crate::msg::v1::Team;
use crate::msg::Msg;
use crate::runtime::{Ctx, StageError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::sim::fork::{ForkState, WarmFrame};
use crate::sim::opponent::{mirror, OpponentFactory};
use crate::sim::receiver::Receiver;

impl PhysicsWorld {
    /// Put the world in `state`: every robot and the ball where, as fast
    /// and turning as the state says, the motors at their wheel speeds, the
    /// score, the half and the clock. Our packets in effect and in flight
    /// arrive as they would have. The away team was not logged: its
    /// pipeline runs over the truth of the warm-up frames, which leaves it
    /// as it was and its packets of the last dead time on the air; without
    /// warm-up frames its motors hold their speeds until its own first
    /// packets act. A robot the state lacks stays where the kick-off put it.
    pub fn fork(&mut self, state: &ForkState) -> Result<(), StageError> {
        let warmed = self.warm_opponent(state)?;
        for robot in &state.robots {
            let Some(i) = self.robots.iter().position(|r| r.team == robot.team && r.id == robot.id) else { continue };
            let handle = self.robots[i].body;
            if let Some(b) = self.engine.bodies.get_mut(handle) {
                b.set_position(Pose::new(Vector::new((robot.x_mm * M) as f32, (robot.y_mm * M) as f32), robot.theta_rad as f32), true);
                b.set_linvel(Vector::new((robot.vx_mm_s * M) as f32, (robot.vy_mm_s * M) as f32), true);
                b.set_angvel(robot.omega_rad_s as f32, true);
            }
            self.robots[i].left = robot.left_mm_s;
            self.robots[i].right = robot.right_mm_s;
            if (robot.team == Team::Away && !warmed) || (robot.team == Team::Home && state.in_effect.is_none()) {
                let rx = if robot.team == Team::Away { &mut self.away_rx } else { &mut self.home_rx };
                rx.hold(robot.id as usize, (robot.left_mm_s, robot.right_mm_s));
            }
        }
        if let Some(b) = self.engine.bodies.get_mut(self.ball) {
            b.set_position(Pose::new(Vector::new((state.ball.x_mm * M) as f32, (state.ball.y_mm * M) as f32), 0.0), true);
            b.set_linvel(Vector::new((state.ball.vx_mm_s * M) as f32, (state.ball.vy_mm_s * M) as f32), true);
        }
        let t = state.time_ns;
        for packet in state.in_effect.iter().chain(&state.in_flight) {
            self.home_rx.receive(t, packet);
        }
        self.home_rx.apply_due(t);
        self.home_rx.forget_sequence();
        self.score = state.score;
        self.half = state.half.clamp(1, 2);
        self.started = true;
        self.last_time_ns = Some(t);
        self.still_since = (state.ball.x_mm, state.ball.y_mm, t);
        Ok(())
    }

    /// The camera's and the referee's noise from `seed` on, as a match of
    /// that seed draws it (the camera's picture stays the one it painted).
    pub fn reseed_noise(&mut self, seed: u64) {
        if let Some(camera) = &mut self.camera {
            camera.reseed(self.config.seed, seed);
        }
        self.config.seed = seed;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// A new opponent from `opponent`, warmed over `warm_up` with its
    /// packets of the last dead time on the air; the old one's are taken
    /// off, and the motors keep their speeds until the new packets act.
    pub fn hand_over(&mut self, opponent: &OpponentFactory, warm_up: &[WarmFrame]) -> Result<(), StageError> {
        self.away = opponent()?;
        self.away_rx = Receiver::new(self.config.dead_time_ms);
        for robot in self.robots.iter().filter(|r| r.team == Team::Away) {
            self.away_rx.hold(robot.id as usize, (robot.left, robot.right));
        }
        self.warm_away(warm_up)?;
        self.away_rx.apply_due(self.last_time_ns.unwrap_or(0));
        Ok(())
    }

    /// Run the away team over the warm-up frames' truth, as it saw it, and
    /// take its packets off the air. Whether there were frames to run.
    fn warm_opponent(&mut self, state: &ForkState) -> Result<bool, StageError> {
        let warmed = self.warm_away(&state.warm_up)?;
        self.away_rx.apply_due(state.time_ns);
        Ok(warmed)
    }

    /// Step the away team over `frames`' truth, its packets to its
    /// receiver. Whether there was a frame with truth.
    fn warm_away(&mut self, frames: &[WarmFrame]) -> Result<bool, StageError> {
        let mut warmed = false;
        for frame in frames {
            let Some(truth) = frame.messages.iter().find_map(|m| match m {
                Msg::SimTruth(t) => Some(t),
                _ => None,
            }) else {
                continue;
            };
            let ctx = Ctx::new(frame.frame, frame.time_ns);
            let packet = self.away.step(&ctx, &mirror(truth))?;
            self.away_rx.receive(frame.time_ns, &packet);
            warmed = true;
        }
        Ok(warmed)
    }
}
