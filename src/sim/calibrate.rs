//! Our physics world fitted to another world's log (`mi20 calibrate
//! world`): the dead time and the drive ([`Drive`]: motor ramp, top wheel
//! speed, wheel base, tyre grip) that make our simulator's robot, given the
//! logged commands from a logged pose, go where the log's robot went.
//!
//! Each prediction starts at a logged frame of one of our robots, from its
//! pose, its speed and turn rate over the frame before, and the wheel
//! speeds those give; the logged commands act one dead time after they were
//! sent; the robot moves by the physics world's own drive equations
//! ([`Drive::ramp`], [`Drive::push`]) in its 10 ms steps, as a body alone.
//! Only free runs are used: the robot keeps 120 mm from every other robot
//! and 60 mm from the walls over the second predicted, since contacts are
//! the engine's, not the drive's. The error is the distance between the
//! predicted and the logged position after 0.5 s and after 1 s.

use crate::field::FieldGeometry;
use crate::sim::physics::{Body, Drive, PhysicsConfig};

/// One robot of a log: its commands (send time ns, left and right wheel
/// mm/s) and its poses (time ns, x mm, y mm, heading rad), each in time
/// order, with every other robot's positions at its poses' times.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub robot_id: u32,
    pub commands: Vec<(u64, f64, f64)>,
    pub poses: Vec<(u64, f64, f64, f64)>,
    pub others: Vec<Vec<(f64, f64)>>,
}

/// What is fitted, as a world file's `[physics]` table holds it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFit {
    pub dead_time_ms: f64,
    pub wheel_accel_mm_s2: f64,
    pub max_wheel_mm_s: f64,
    pub wheel_base_mm: f64,
    pub tyre_friction: f64,
}

impl WorldFit {
    /// Our physics world's own settings.
    pub fn of(config: &PhysicsConfig) -> WorldFit {
        WorldFit {
            dead_time_ms: config.dead_time_ms,
            wheel_accel_mm_s2: config.wheel_accel_mm_s2,
            max_wheel_mm_s: config.max_wheel_mm_s,
            wheel_base_mm: config.wheel_base_mm,
            tyre_friction: config.tyre_friction,
        }
    }

    /// `config` with these settings.
    pub fn apply(&self, config: &mut PhysicsConfig) {
        config.dead_time_ms = self.dead_time_ms;
        config.wheel_accel_mm_s2 = self.wheel_accel_mm_s2;
        config.max_wheel_mm_s = self.max_wheel_mm_s;
        config.wheel_base_mm = self.wheel_base_mm;
        config.tyre_friction = self.tyre_friction;
    }

    /// Why these settings cannot be played, if they cannot: each within
    /// the range the fit searches.
    pub fn check(&self) -> Result<(), String> {
        const NAMES: [&str; 5] = ["dead_time_ms", "wheel_accel_mm_s2", "max_wheel_mm_s", "wheel_base_mm", "tyre_friction"];
        for (k, name) in NAMES.iter().enumerate() {
            let (lo, hi) = BOUNDS[k];
            let v = self.get(k);
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(format!("{name} must be {lo} to {hi}, got {v}"));
            }
        }
        Ok(())
    }

    fn drive(&self) -> Drive {
        Drive { accel_mm_s2: self.wheel_accel_mm_s2, max_wheel_mm_s: self.max_wheel_mm_s, wheel_base_mm: self.wheel_base_mm, tyre_friction: self.tyre_friction }
    }

    fn get(&self, k: usize) -> f64 {
        [self.dead_time_ms, self.wheel_accel_mm_s2, self.max_wheel_mm_s, self.wheel_base_mm, self.tyre_friction][k]
    }

    fn set(&mut self, k: usize, v: f64) {
        match k {
            0 => self.dead_time_ms = v,
            1 => self.wheel_accel_mm_s2 = v,
            2 => self.max_wheel_mm_s = v,
            3 => self.wheel_base_mm = v,
            _ => self.tyre_friction = v,
        }
    }
}

/// The range each setting is searched in.
const BOUNDS: [(f64, f64); 5] = [(0.0, 400.0), (500.0, 60_000.0), (200.0, 5000.0), (30.0, 120.0), (0.05, 5.0)];

/// The physics step the predictions take, s (the world's default).
const STEP_S: f64 = 0.01;
/// How far a free run keeps from other robots and from the walls, mm.
const CLEAR_OF_ROBOTS_MM: f64 = 120.0;
const CLEAR_OF_WALLS_MM: f64 = 60.0;
/// The horizons of a prediction, s.
pub const HORIZONS_S: [f64; 2] = [0.5, 1.0];

/// One prediction's start: a series and a pose index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Start {
    pub series: usize,
    pub pose: usize,
}

/// The free runs of `series`, one start every `every_ns` at most.
pub fn free_starts(series: &[Series], field: &FieldGeometry, every_ns: u64) -> Vec<Start> {
    let horizon_ns = (HORIZONS_S[1] * 1e9) as u64;
    let (hx, hy) = (field.half_length_mm() - CLEAR_OF_WALLS_MM, field.half_width_mm() - CLEAR_OF_WALLS_MM);
    let mut starts = Vec::new();
    for (si, s) in series.iter().enumerate() {
        let mut next_ns = 0;
        for i in 1..s.poses.len() {
            let t0 = s.poses[i].0;
            if t0 < next_ns || s.commands.first().is_none_or(|c| c.0 > t0) {
                continue;
            }
            let end = s.poses.partition_point(|p| p.0 <= t0 + horizon_ns);
            if end == 0 || s.poses[end - 1].0 + 50_000_000 < t0 + horizon_ns {
                continue;
            }
            let free = (i - 1..end).all(|k| {
                let (_, x, y, _) = s.poses[k];
                x.abs() < hx && y.abs() < hy && s.others.get(k).is_none_or(|o| o.iter().all(|&(ox, oy)| (x - ox).hypot(y - oy) > CLEAR_OF_ROBOTS_MM))
            });
            if free {
                starts.push(Start { series: si, pose: i });
                next_ns = t0 + every_ns;
            }
        }
    }
    starts
}

/// One step of [`STEP_S`] of a robot free of contacts under `command`:
/// its wheels ramp towards it and its tyres push the body, through the
/// physics world's own equations; the body moves `at` (mm).
fn advance(drive: &Drive, body: &mut Body, wheels: &mut (f64, f64), command: (f64, f64), at: &mut (f64, f64)) {
    let inertia_per_mass = (crate::field::ROBOT_SIZE_MM * 1e-3).powi(2) / 6.0;
    let before = *wheels;
    *wheels = drive.ramp(*wheels, command, STEP_S);
    let (jx, jy, ja) = drive.push(body, 1.0, ((before.0 + wheels.0) / 2.0, (before.1 + wheels.1) / 2.0), STEP_S);
    body.vx += jx;
    body.vy += jy;
    body.omega += ja / inertia_per_mass;
    at.0 += body.vx * STEP_S * 1e3;
    at.1 += body.vy * STEP_S * 1e3;
    body.theta += body.omega * STEP_S;
}

/// The errors (mm) of one prediction at [`HORIZONS_S`].
pub fn predict(s: &Series, start: usize, fit: &WorldFit) -> Option<[f64; 2]> {
    let (t_prev, xp, yp, thp) = *s.poses.get(start.checked_sub(1)?)?;
    let (t0, x0, y0, th0) = *s.poses.get(start)?;
    let dt0 = (t0.checked_sub(t_prev)? as f64 * 1e-9).max(1e-3);
    let (vx, vy) = ((x0 - xp) * 1e-3 / dt0, (y0 - yp) * 1e-3 / dt0);
    let omega = crate::geom::wrap_angle(th0 - thp) / dt0;
    let forward_mm_s = (vx * th0.cos() + vy * th0.sin()) * 1e3;
    let half_turn = omega * fit.wheel_base_mm / 2.0;
    let mut wheels = (forward_mm_s - half_turn, forward_mm_s + half_turn);
    let mut body = Body { theta: th0, vx, vy, omega };
    let mut at = (x0, y0);
    let drive = fit.drive();
    let dead_ns = (fit.dead_time_ms * 1e6) as u64;
    let mut errors = [0.0; 2];
    let mut t = t0;
    let step_ns = (STEP_S * 1e9) as u64;
    for (h, horizon) in HORIZONS_S.iter().enumerate() {
        let until = t0 + (horizon * 1e9) as u64;
        while t < until {
            // The command in effect: the newest sent a dead time ago.
            let due = s.commands.partition_point(|c| c.0 + dead_ns <= t);
            let command = if due == 0 { wheels } else { (s.commands[due - 1].1, s.commands[due - 1].2) };
            advance(&drive, &mut body, &mut wheels, command, &mut at);
            t += step_ns;
        }
        let k = s.poses.partition_point(|p| p.0 < until).min(s.poses.len() - 1);
        let (_, lx, ly, _) = s.poses[k];
        errors[h] = (at.0 - lx).hypot(at.1 - ly);
    }
    Some(errors)
}

/// The mean errors (mm) at [`HORIZONS_S`] over `starts`, and their
/// medians.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Errors {
    pub runs: usize,
    pub mean_mm: [f64; 2],
    pub median_mm: [f64; 2],
}

pub fn errors(series: &[Series], starts: &[Start], fit: &WorldFit) -> Errors {
    let all: Vec<[f64; 2]> = starts.iter().filter_map(|s| predict(&series[s.series], s.pose, fit)).collect();
    let n = all.len();
    if n == 0 {
        return Errors::default();
    }
    let mut out = Errors { runs: n, ..Errors::default() };
    for h in 0..2 {
        let mut v: Vec<f64> = all.iter().map(|e| e[h]).collect();
        out.mean_mm[h] = v.iter().sum::<f64>() / n as f64;
        v.sort_by(f64::total_cmp);
        out.median_mm[h] = v[n / 2];
    }
    out
}

/// The settings that predict `starts` best (the mean of both horizons'
/// mean errors): a coordinate search from `from` with each dead time of
/// 0 to 240 ms in 24 ms steps (the dead time trades off against the
/// motors' ramp, so one start finds a local best), the best of them
/// searched on; within [`BOUNDS`].
pub fn fit(series: &[Series], starts: &[Start], from: &WorldFit) -> WorldFit {
    let cost = |f: &WorldFit| {
        let e = errors(series, starts, f);
        if e.runs == 0 { f64::INFINITY } else { (e.mean_mm[0] + e.mean_mm[1]) / 2.0 }
    };
    let mut best = (*from, cost(from));
    for k in 0..=10 {
        let mut start = *from;
        start.dead_time_ms = 24.0 * f64::from(k);
        let found = descend(&cost, start, 0..3);
        if found.1 < best.1 {
            best = found;
        }
    }
    descend(&cost, best.0, 2..8).0
}

/// Coordinate descent over `rounds` (the grid halves each round).
fn descend(cost: &impl Fn(&WorldFit) -> f64, from: WorldFit, rounds: std::ops::Range<i32>) -> (WorldFit, f64) {
    let mut best = from;
    let mut best_cost = cost(&best);
    for round in rounds {
        let shrink = 0.5f64.powi(round);
        for (k, &(lo, hi)) in BOUNDS.iter().enumerate() {
            let here = best.get(k);
            let candidates: Vec<f64> = if k == 0 {
                [-64.0, -32.0, -16.0, -8.0, 8.0, 16.0, 32.0, 64.0].iter().map(|d| here + d * shrink).collect()
            } else {
                [0.5, 0.7, 0.85, 1.0 / 0.85, 1.0 / 0.7, 2.0].iter().map(|r: &f64| here * r.powf(shrink)).collect()
            };
            for v in candidates {
                let mut trial = best;
                trial.set(k, v.clamp(lo, hi));
                let c = cost(&trial);
                if c < best_cost {
                    (best, best_cost) = (trial, c);
                }
            }
        }
    }
    (best, best_cost)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot of the model itself driven by `truth`, logged every 30 ms
    /// with a command change every 0.3 s.
    fn simulated(truth: &WorldFit, seconds: f64) -> Series {
        let mut s = Series { robot_id: 0, ..Series::default() };
        let drive = truth.drive();
        let mut at: (f64, f64) = (-600.0, 0.0);
        let mut body = Body { theta: 0.0, vx: 0.0, vy: 0.0, omega: 0.0 };
        let mut wheels = (0.0, 0.0);
        let dead_ns = (truth.dead_time_ms * 1e6) as u64;
        let frames = (seconds / 0.03) as u64;
        for f in 0..frames {
            let t = f * 30_000_000;
            if f % 10 == 0 {
                // Circle the middle, steering at a point that wanders.
                let phase = f as f64 * 0.05;
                let (gx, gy) = (500.0 * phase.cos(), 350.0 * (1.3 * phase).sin());
                let error = crate::geom::wrap_angle((gy - at.1).atan2(gx - at.0) - body.theta);
                let turn = (error * 400.0).clamp(-500.0, 500.0);
                let speed = [300.0, 800.0, 1200.0, 500.0][(f / 10 % 4) as usize];
                let (l, r) = (speed - turn, speed + turn);
                s.commands.push((t, l, r));
            }
            s.poses.push((t, at.0, at.1, body.theta));
            s.others.push(Vec::new());
            for k in 0..3 {
                let now = t + k * 10_000_000;
                let due = s.commands.partition_point(|c| c.0 + dead_ns <= now);
                let command = if due == 0 { (0.0, 0.0) } else { (s.commands[due - 1].1, s.commands[due - 1].2) };
                advance(&drive, &mut body, &mut wheels, command, &mut at);
            }
        }
        s
    }

    #[test]
    fn the_fit_finds_the_world_that_made_the_log_better_than_the_defaults_predict_it() {
        let truth = WorldFit { dead_time_ms: 40.0, wheel_accel_mm_s2: 3000.0, max_wheel_mm_s: 900.0, wheel_base_mm: 80.0, tyre_friction: 0.8 };
        let series = vec![simulated(&truth, 60.0)];
        let starts = free_starts(&series, &FieldGeometry::MIROSOT, 250_000_000);
        assert!(starts.len() > 50, "{} free runs", starts.len());
        let (fit_on, held): (Vec<Start>, Vec<Start>) = starts.iter().partition(|s| s.pose < 1300);
        let ours = WorldFit::of(&PhysicsConfig::default());
        let fitted = fit(&series, &fit_on, &ours);
        let (before, after) = (errors(&series, &held, &ours), errors(&series, &held, &fitted));
        assert!(after.mean_mm[1] < before.mean_mm[1] / 3.0, "before {before:?}, after {after:?}, fitted {fitted:?}");
        assert!((fitted.dead_time_ms - truth.dead_time_ms).abs() <= 20.0, "{fitted:?}: {after:?}, the truth {:?}, fit-on {:?} {:?}", errors(&series, &held, &truth), errors(&series, &fit_on, &fitted), errors(&series, &fit_on, &truth));
        // The world's own settings predict its log within a frame's motion.
        assert!(errors(&series, &held, &truth).mean_mm[1] < 25.0);
    }
}
