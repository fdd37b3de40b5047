//! A moment of a match as the simulator can start from it: every robot's
//! pose, velocity and wheel speeds, the ball, the score, the half, and our
//! radio packets still on the air. `mi20 whatif` reads one from a log and
//! plays on from it; [`ForkState::perturbed`] draws the small uncertainty
//! of the start for each seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::msg::v1::{RadioPacket, Score, Team};

/// One robot at the fork.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForkRobot {
    pub team: Team,
    pub id: u32,
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
    pub vx_mm_s: f64,
    pub vy_mm_s: f64,
    pub omega_rad_s: f64,
    /// The motors' wheel speeds, mm/s.
    pub left_mm_s: f64,
    pub right_mm_s: f64,
}

/// The ball at the fork.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForkBall {
    pub x_mm: f64,
    pub y_mm: f64,
    pub vx_mm_s: f64,
    pub vy_mm_s: f64,
}

/// How uncertain the start is: one standard deviation of each position,
/// heading and velocity.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Spread {
    pub position_mm: f64,
    pub heading_rad: f64,
    pub velocity_mm_s: f64,
}

/// The world at the fork.
#[derive(Clone, Debug, PartialEq)]
pub struct ForkState {
    /// Match time of the fork (the log time it was taken at), ns.
    pub time_ns: u64,
    pub robots: Vec<ForkRobot>,
    pub ball: ForkBall,
    pub score: Score,
    /// 1 or 2.
    pub half: u32,
    /// Our packets sent within one dead time before the fork: they still
    /// arrive, each one dead time after it was sent.
    pub in_flight: Vec<RadioPacket>,
    /// Our packet in effect at the fork, if the log holds it.
    pub in_effect: Option<RadioPacket>,
    /// The world's messages of the frames before the fork (the camera
    /// image, the truth, the events), oldest first: both teams' pipelines
    /// run over them before the fork, so their estimators, state machines
    /// and timers stand where they stood, and the away team's commands
    /// still on the air are the ones it sent. Empty for footage.
    pub warm_up: Vec<WarmFrame>,
}

/// One frame of the world as the log holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmFrame {
    pub frame: u64,
    pub time_ns: u64,
    pub messages: Vec<crate::msg::Msg>,
}

impl ForkState {
    /// The state with every position, heading and velocity moved by a
    /// normal draw of `spread`, from `seed`; the same seed gives the same
    /// draw, so the two sides of a pair start alike.
    pub fn perturbed(&self, spread: &Spread, seed: u64) -> ForkState {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d69_3230_666f_726b);
        let mut normal = move |sd: f64| sd * gaussian(&mut rng);
        let mut s = self.clone();
        for r in &mut s.robots {
            r.x_mm += normal(spread.position_mm);
            r.y_mm += normal(spread.position_mm);
            r.theta_rad += normal(spread.heading_rad);
            r.vx_mm_s += normal(spread.velocity_mm_s);
            r.vy_mm_s += normal(spread.velocity_mm_s);
        }
        s.ball.x_mm += normal(spread.position_mm);
        s.ball.y_mm += normal(spread.position_mm);
        s.ball.vx_mm_s += normal(spread.velocity_mm_s);
        s.ball.vy_mm_s += normal(spread.velocity_mm_s);
        s
    }
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut impl Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> ForkState {
        let robot = ForkRobot { team: Team::Home, id: 0, x_mm: 100.0, y_mm: 0.0, theta_rad: 0.0, vx_mm_s: 0.0, vy_mm_s: 0.0, omega_rad_s: 0.0, left_mm_s: 0.0, right_mm_s: 0.0 };
        ForkState { time_ns: 1, robots: vec![robot], ball: ForkBall::default(), score: Score::default(), half: 1, in_flight: Vec::new(), in_effect: None, warm_up: Vec::new() }
    }

    #[test]
    fn a_perturbation_is_its_seeds_and_of_the_size_asked() {
        let spread = Spread { position_mm: 3.0, heading_rad: 0.02, velocity_mm_s: 10.0 };
        let s = state();
        assert_eq!(s.perturbed(&spread, 4), s.perturbed(&spread, 4));
        assert_ne!(s.perturbed(&spread, 4), s.perturbed(&spread, 5));
        let xs: Vec<f64> = (0..2000).map(|k| s.perturbed(&spread, k).robots[0].x_mm - 100.0).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!(mean.abs() < 0.3 && (sd - 3.0).abs() < 0.3, "mean {mean} sd {sd}");
        let none = Spread { position_mm: 0.0, heading_rad: 0.0, velocity_mm_s: 0.0 };
        assert_eq!(s.perturbed(&none, 9), s);
    }
}
