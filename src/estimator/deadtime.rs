//! Dead-time calibration: the lag between the speeds commanded (control
//! history) and the speeds vision observes, estimated by least squares over
//! lags at sub-frame resolution. Pure functions over series.
//!
//! Observed speed at frame k is the central difference of the vision poses
//! at k-1 and k+1, projected on the heading: it has no lag of its own. The
//! robots execute each command until the next arrives (a zero-order hold),
//! and their motors reach it no faster than some acceleration; the model
//! simulates that response at 1 ms resolution and predicts its average over
//! the same window, shifted by the lag tau. The lag (and acceleration, from
//! a few candidates) with the least squared error wins; a parabola through
//! its neighbours refines the lag below the 1 ms grid. Without the
//! acceleration in the model, a controller that swings its commands by
//! 3 m/s in one frame reads as 20 ms or more of extra dead time.
//!
//! The error is Huber's: squared up to [`HUBER_MM_S`], linear beyond. In a
//! match robots push each other and the walls; those frames follow no motor
//! model, and with plain squares they pulled a 99 ms estimate to 64 ms on
//! the physics simulator. (Trimming the worst frames instead threw away the
//! informative frames at command changes and left the lag unidentified.)

/// One robot's series.
#[derive(Clone, Debug, Default)]
pub struct RobotSeries {
    pub robot_id: u32,
    /// (time ns, commanded linear speed mm/s), in time order.
    pub commands: Vec<(u64, f64)>,
    /// (time ns, x mm, y mm, heading rad) as vision saw it, in time order.
    pub poses: Vec<(u64, f64, f64, f64)>,
}

/// The estimate for one robot or for all.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LagFit {
    pub dead_time_ms: f64,
    /// Share of the observed speed's spread (in Huber's loss) the model
    /// explains at the best lag.
    pub fit_r2: f64,
    pub frames: usize,
}

/// The calibration result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DeadTimeEstimate {
    pub dead_time_ms: f64,
    /// Half the width of the 95 % interval about `dead_time_ms`: Student's
    /// t over the robots' own estimates (see [`interval_95_ms`]).
    pub uncertainty_ms: f64,
    pub fit_r2: f64,
    pub frames: usize,
    pub per_robot: Vec<(u32, LagFit)>,
    /// The motor acceleration that fitted best, mm/s² (infinite: none).
    pub acceleration_mm_s2: f64,
    /// The top speed that fitted best, mm/s (infinite: none).
    pub top_speed_mm_s: f64,
}

/// Residual speed beyond which the error grows linearly, mm/s.
pub const HUBER_MM_S: f64 = 150.0;

/// Huber's loss of a residual.
fn huber(r: f64) -> f64 {
    let a = r.abs();
    if a <= HUBER_MM_S { a * a } else { HUBER_MM_S * (2.0 * a - HUBER_MM_S) }
}

/// Motor accelerations the fit tries, mm/s².
pub const ACCELERATIONS_MM_S2: [f64; 7] = [f64::INFINITY, 60_000.0, 30_000.0, 20_000.0, 12_000.0, 8_000.0, 5_000.0];

/// Top speeds the fit tries, mm/s: a command beyond what the motors reach
/// is reached only up to their top. Without it, a robot braking from a
/// command it never reached brakes, in the model, from too high a speed and
/// too late, and the lag that fits best is too short (4 to 6 ms on the
/// physics simulator, whose wheels top at 2000 mm/s under commands of up
/// to 2500).
pub const TOP_SPEEDS_MM_S: [f64; 6] = [f64::INFINITY, 3000.0, 2500.0, 2000.0, 1500.0, 1000.0];

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DeadTimeError {
    #[error("too little data: {frames} usable frames (need {needed}); the robots must move under varying commands")]
    TooLittle { frames: usize, needed: usize },
}

/// The motors' response to the held commands, integrated at 1 ms steps.
struct Response {
    t0_ns: u64,
    /// Distance travelled from t0 after each millisecond, mm.
    cumulative: Vec<f64>,
}

impl Response {
    fn new(commands: &[(u64, f64)], a_max: f64, v_top: f64) -> Response {
        let (Some(first), Some(last)) = (commands.first(), commands.last()) else {
            return Response { t0_ns: 0, cumulative: vec![0.0] };
        };
        let steps = ((last.0 - first.0) / 1_000_000) as usize;
        let mut cumulative = Vec::with_capacity(steps + 1);
        let (mut r, mut acc, mut i) = (first.1, 0.0, 0);
        let dv = a_max * 1e-3;
        cumulative.push(0.0);
        for k in 0..steps {
            let t = first.0 + k as u64 * 1_000_000;
            while i + 1 < commands.len() && commands[i + 1].0 <= t {
                i += 1;
            }
            let target = commands[i].1.clamp(-v_top, v_top);
            r += (target - r).clamp(-dv, dv);
            acc += r * 1e-3;
            cumulative.push(acc);
        }
        Response { t0_ns: first.0, cumulative }
    }

    fn span(&self) -> (f64, f64) {
        (self.t0_ns as f64, self.t0_ns as f64 + (self.cumulative.len() - 1) as f64 * 1e6)
    }

    /// Distance travelled from t0 to `t` (ns), interpolated.
    fn integral(&self, t: f64) -> f64 {
        let ms = ((t - self.t0_ns as f64) / 1e6).clamp(0.0, (self.cumulative.len() - 1) as f64);
        let i = (ms.floor() as usize).min(self.cumulative.len().saturating_sub(2));
        let f = ms - i as f64;
        let next = self.cumulative.get(i + 1).copied().unwrap_or(self.cumulative[i]);
        self.cumulative[i] * (1.0 - f) + next * f
    }

    /// Average speed over [a, b] (ns).
    fn average(&self, a: f64, b: f64) -> f64 {
        (self.integral(b) - self.integral(a)) / ((b - a) * 1e-9)
    }
}

/// Observed speeds by central differences: (window start, window end, speed).
/// Only neighbouring frames count: a gap longer than `max_gap_ns` (a
/// missed detection) breaks the difference.
fn observed(poses: &[(u64, f64, f64, f64)], max_gap_ns: u64) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::new();
    for w in poses.windows(3) {
        let (a, k, b) = (w[0], w[1], w[2]);
        let dt = (b.0 - a.0) as f64 * 1e-9;
        if dt <= 0.0 || (k.0 - a.0) > max_gap_ns || (b.0 - k.0) > max_gap_ns {
            continue;
        }
        let v = ((b.1 - a.1) * k.3.cos() + (b.2 - a.2) * k.3.sin()) / dt;
        out.push((a.0 as f64, b.0 as f64, v));
    }
    out
}

/// Squared error of every lag on the grid, and the sum of squares about the mean.
fn errors(series: &RobotSeries, lags_ms: &[f64], (a_max, v_top): (f64, f64), max_gap_ns: u64) -> (Vec<f64>, f64, usize) {
    let held = Response::new(&series.commands, a_max, v_top);
    let (first, last) = held.span();
    let max_lag_ns = lags_ms.last().copied().unwrap_or(0.0) * 1e6;
    let obs: Vec<(f64, f64, f64)> =
        observed(&series.poses, max_gap_ns).into_iter().filter(|(a, b, _)| a - max_lag_ns >= first && *b <= last).collect();
    let mean = obs.iter().map(|o| o.2).sum::<f64>() / obs.len().max(1) as f64;
    let sst = obs.iter().map(|o| huber(o.2 - mean)).sum::<f64>();
    let sse = lags_ms
        .iter()
        .map(|lag| {
            let l = lag * 1e6;
            obs.iter().map(|(a, b, v)| huber(v - held.average(a - l, b - l))).sum()
        })
        .collect();
    (sse, sst, obs.len())
}

/// The minimum of `sse` on the grid, refined by a parabola through its neighbours.
fn refine(lags_ms: &[f64], sse: &[f64]) -> (f64, f64) {
    let (i, &best) = sse.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).unwrap_or((0, &0.0));
    if i == 0 || i + 1 >= sse.len() {
        return (lags_ms.get(i).copied().unwrap_or(0.0), best);
    }
    let (a, b, c) = (sse[i - 1], sse[i], sse[i + 1]);
    let denom = a - 2.0 * b + c;
    let step = lags_ms[i + 1] - lags_ms[i];
    if denom <= 0.0 {
        return (lags_ms[i], best);
    }
    let offset = 0.5 * (a - c) / denom;
    (lags_ms[i] + offset * step, b - 0.25 * (a - c) * offset)
}

/// Student's t at 97.5 % for 1 to 10 degrees of freedom; 1.96 beyond.
const T_975: [f64; 10] = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228];

/// Half the width of the 95 % interval of the dead time, from the robots'
/// own estimates: Student's t (n - 1 degrees of freedom, at least one)
/// times their standard error, the standard error never below 0.5 ms.
/// The floor stands for what the robots' spread cannot show: the lag grid's
/// refinement and what all robots share (on the physics simulator, over 10
/// seeds at 66, 99 and 150 ms, the estimates' mean was off by -0.6, -0.6
/// and +0.2 ms with a spread of 0.6). With one robot, the floor alone.
pub fn interval_95_ms(estimates: &[f64]) -> f64 {
    let n = estimates.len().max(1) as f64;
    let mean = estimates.iter().sum::<f64>() / n;
    let var = estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let se = (var / n).sqrt().max(0.5);
    let df = estimates.len().saturating_sub(1).max(1);
    T_975.get(df - 1).copied().unwrap_or(1.96) * se
}

/// The median gap between successive times (in time order), ns; repeated
/// times do not count. `None` with fewer than two distinct times. A log's
/// frame period where it states none, and each robot's own in a log of
/// several robots' interleaved runs.
pub fn median_gap_ns(times: &[u64]) -> Option<u64> {
    let mut gaps: Vec<u64> = times.windows(2).map(|w| w[1].saturating_sub(w[0])).filter(|&g| g > 0).collect();
    gaps.sort_unstable();
    gaps.get(gaps.len() / 2).copied()
}

/// The gap between a robot's neighbouring poses: its own median gap (a
/// log holding several robots' runs interleaves their poses, so the log's
/// gap is shorter than each robot's), else `frame_period_ns`.
fn own_period_ns(poses: &[(u64, f64, f64, f64)], frame_period_ns: u64) -> u64 {
    median_gap_ns(&poses.iter().map(|p| p.0).collect::<Vec<_>>()).unwrap_or(frame_period_ns)
}

/// Estimate the dead time from every robot's series, searching lags from 0
/// to `max_lag_ms` in 1 ms steps and the accelerations of
/// [`ACCELERATIONS_MM_S2`]. Two poses of a robot further apart than one and
/// a half of its own frame gaps are not neighbours; `frame_period_ns` (the
/// camera's) stands in for a robot with too few poses to tell.
pub fn estimate(series: &[RobotSeries], max_lag_ms: f64, frame_period_ns: u64) -> Result<DeadTimeEstimate, DeadTimeError> {
    let lags: Vec<f64> = (0..=max_lag_ms.max(1.0) as usize).map(|l| l as f64).collect();
    let mut best: Option<(f64, DeadTimeEstimate)> = None;
    let motors = ACCELERATIONS_MM_S2.into_iter().flat_map(|a| TOP_SPEEDS_MM_S.into_iter().map(move |v| (a, v)));
    for motor in motors {
        let (a_max, v_top) = motor;
        let mut total = vec![0.0; lags.len()];
        let (mut sst_total, mut frames) = (0.0, 0);
        let mut per_robot = Vec::new();
        for s in series {
            let max_gap_ns = own_period_ns(&s.poses, frame_period_ns).saturating_mul(3) / 2;
            let (sse, sst, n) = errors(s, &lags, motor, max_gap_ns);
            if n < 30 || sst <= 0.0 {
                continue;
            }
            let (lag, min) = refine(&lags, &sse);
            per_robot.push((s.robot_id, LagFit { dead_time_ms: lag, fit_r2: 1.0 - min / sst, frames: n }));
            for (t, e) in total.iter_mut().zip(&sse) {
                *t += e;
            }
            sst_total += sst;
            frames += n;
        }
        if per_robot.is_empty() {
            return Err(DeadTimeError::TooLittle { frames, needed: 30 });
        }
        let (lag, min) = refine(&lags, &total);
        let uncertainty = interval_95_ms(&per_robot.iter().map(|(_, f)| f.dead_time_ms).collect::<Vec<_>>());
        let estimate = DeadTimeEstimate {
            dead_time_ms: lag,
            uncertainty_ms: uncertainty,
            fit_r2: 1.0 - min / sst_total,
            frames,
            per_robot,
            acceleration_mm_s2: a_max,
            top_speed_mm_s: v_top,
        };
        if best.as_ref().is_none_or(|(m, _)| min < *m) {
            best = Some((min, estimate));
        }
    }
    best.map(|(_, e)| e).ok_or(DeadTimeError::TooLittle { frames: 0, needed: 30 })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot driving straight along x with speeds that change every few
    /// frames, whose motion follows the commands `lag_ms` late.
    fn synthetic(lag_ms: f64, robot_id: u32) -> RobotSeries {
        let period = 30_000_000u64;
        let commands: Vec<(u64, f64)> = (0..400u64)
            .map(|k| (k * period, 400.0 * ((k / 7) as f64 * 1.7 + f64::from(robot_id)).sin()))
            .collect();
        let held = Response::new(&commands, f64::INFINITY, f64::INFINITY);
        let lag = lag_ms * 1e6;
        let poses = (20..390u64)
            .map(|k| {
                let t = (k * period) as f64;
                let x = held.integral(t - lag);
                (k * period, x, 0.0, 0.0)
            })
            .collect();
        RobotSeries { robot_id, commands, poses }
    }

    #[test]
    fn recovers_known_lags_at_sub_frame_resolution() {
        for lag in [66.0, 99.0, 150.0, 12.5] {
            let series: Vec<RobotSeries> = (0..5).map(|r| synthetic(lag, r)).collect();
            let e = estimate(&series, 300.0, 30_000_000).unwrap();
            assert!((e.dead_time_ms - lag).abs() < 1.0, "{lag}: {e:?}");
            assert!(e.fit_r2 > 0.99);
            assert_eq!(e.per_robot.len(), 5);
        }
    }

    #[test]
    fn commands_beyond_the_motors_top_speed_do_not_shorten_the_lag() {
        // Commands swing to +-2500 mm/s; the motors ramp at 12 m/s² and top
        // at 2000, as the physics simulator's do.
        let period = 30_000_000u64;
        let series: Vec<RobotSeries> = (0..5u32)
            .map(|robot_id| {
                let commands: Vec<(u64, f64)> =
                    (0..400u64).map(|k| (k * period, 2500.0 * ((k / 9) as f64 * 1.3 + f64::from(robot_id)).sin().signum())).collect();
                let motors = Response::new(&commands, 12_000.0, 2000.0);
                let poses = (20..390u64).map(|k| (k * period, motors.integral((k * period) as f64 - 99e6), 0.0, 0.0)).collect();
                RobotSeries { robot_id, commands, poses }
            })
            .collect();
        let e = estimate(&series, 300.0, period).unwrap();
        assert!((e.dead_time_ms - 99.0).abs() < 1.0, "{e:?}");
        assert_eq!((e.acceleration_mm_s2, e.top_speed_mm_s), (12_000.0, 2000.0));
    }

    #[test]
    fn robots_whose_runs_interleave_are_judged_by_their_own_frame_gaps() {
        // Two robots seen in turn: the log's snapshots come every 15 ms,
        // each robot's every 30 ms. Judged by the log's gap, no two of a
        // robot's poses would be neighbours.
        let series: Vec<RobotSeries> = (0..2)
            .map(|r| {
                let mut s = synthetic(99.0, r);
                let shift = u64::from(r) * 15_000_000;
                s.poses.iter_mut().for_each(|p| p.0 += shift);
                s.commands.iter_mut().for_each(|c| c.0 += shift);
                s
            })
            .collect();
        let e = estimate(&series, 300.0, 15_000_000).unwrap();
        assert!((e.dead_time_ms - 99.0).abs() < 1.0, "{e:?}");
        assert!(e.frames > 700, "{} frames used", e.frames);
    }

    #[test]
    fn the_interval_is_students_t_over_the_robots_with_a_floor() {
        // Five robots 1 ms apart: standard error 0.707, t(4) = 2.776.
        let half = interval_95_ms(&[98.0, 99.0, 100.0, 101.0, 102.0]);
        assert!((half - 2.776 * (2.5f64 / 5.0).sqrt()).abs() < 1e-9, "{half}");
        // Robots that agree exactly still leave the floor.
        assert!((interval_95_ms(&[99.0; 5]) - 2.776 * 0.5).abs() < 1e-9);
        assert!((interval_95_ms(&[99.0]) - 12.706 * 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_robot_that_never_moves_is_too_little_data() {
        let s = RobotSeries { robot_id: 0, commands: (0..100).map(|k| (k * 30_000_000, 0.0)).collect(), poses: (0..100).map(|k| (k * 30_000_000, 0.0, 0.0, 0.0)).collect() };
        assert!(matches!(estimate(&[s], 300.0, 30_000_000), Err(DeadTimeError::TooLittle { .. })));
    }
}
