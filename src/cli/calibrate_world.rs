//! `mi20 calibrate world`: our physics world's dead time and drive fitted
//! to the logs of another world (rSim's through the FIRASim protocol, real
//! robots'), written as a world file `record --world-file` takes. The
//! fitting is [`crate::sim::calibrate`]'s; this reads the logs and writes
//! the file.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Context as _;

use super::args_prelude::*;
use crate::log::{Filter, LogFile};
use crate::msg::v1::Team;
use crate::msg::{Msg, Topic};
use crate::sim::calibrate::{errors, fit, free_starts, Errors, Series, Start, WorldFit, HORIZONS_S};
use crate::sim::physics::PhysicsConfig;

#[derive(Debug, Args)]
pub struct WorldArgs {
    /// Logs of the other world with our commands (/motion/velocities) and
    /// our robots' poses (/sim/truth, else /vision/snapshot): fitted on.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Logs the fit is checked on and not fitted on [default: the last
    /// third of each fitted log's time is held out instead].
    #[arg(long, value_name = "LOG", num_args = 1..)]
    pub held_out: Vec<PathBuf>,
    /// The world file to write: a `[physics]` table of the fitted settings.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub force: ForceArg,
}

/// A free run starts at most this often per robot, ns.
const START_EVERY_NS: u64 = 250_000_000;

#[derive(serde::Serialize)]
struct Report {
    fitted: WorldFit,
    ours: WorldFit,
    /// On the runs not fitted on: with our world's settings, and fitted.
    before: Errors,
    after: Errors,
    /// On the runs fitted on.
    fitted_on: Errors,
    horizons_s: [f64; 2],
}

pub fn run(args: WorldArgs) -> anyhow::Result<ExitCode> {
    let inputs: Vec<&Path> = args.logs.iter().chain(&args.held_out).map(PathBuf::as_path).collect();
    if let Some(out) = &args.output {
        super::output::Output::check(out, &inputs, args.force)?;
    }
    let mut series = Vec::new();
    let (mut fit_on, mut held) = (Vec::new(), Vec::new());
    for (path, held_out) in args.logs.iter().map(|p| (p, false)).chain(args.held_out.iter().map(|p| (p, true))) {
        let first = series.len();
        let (of_log, end_ns) = read_series(path)?;
        series.extend(of_log);
        let field = crate::field::FieldGeometry::MIROSOT;
        let starts: Vec<Start> = free_starts(&series[first..], &field, START_EVERY_NS).into_iter().map(|s| Start { series: s.series + first, ..s }).collect();
        if starts.is_empty() {
            anyhow::bail!("{}: no free run of a second (a robot of ours clear of the others and the walls, with commands) to fit on", path.display());
        }
        if held_out {
            held.extend(starts);
        } else if args.held_out.is_empty() {
            // The last third of the log's time is held out.
            let cut = end_ns / 3 * 2;
            let (a, b): (Vec<Start>, Vec<Start>) = starts.into_iter().partition(|s| series[s.series].poses[s.pose].0 < cut);
            fit_on.extend(a);
            held.extend(b);
        } else {
            fit_on.extend(starts);
        }
    }
    if fit_on.is_empty() || held.is_empty() {
        anyhow::bail!("too few free runs to both fit on and check on: {} to fit, {} to check (give longer logs or --held-out)", fit_on.len(), held.len());
    }
    let ours = WorldFit::of(&PhysicsConfig::default());
    let fitted = fit(&series, &fit_on, &ours);
    let report = Report { fitted, ours, before: errors(&series, &held, &ours), after: errors(&series, &held, &fitted), fitted_on: errors(&series, &fit_on, &fitted), horizons_s: HORIZONS_S };
    if let Some(out) = &args.output {
        let text = world_file(&args, &report);
        super::output::write_file(out, &inputs, args.force, |partial| std::fs::write(partial, text.as_bytes()).with_context(|| format!("{}: cannot write", partial.display())))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
        if let Some(out) = &args.output {
            say!("written:  {} (mi20 record --world-file {} plays in it)", out.display(), out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_report(r: &Report) {
    let f = &r.fitted;
    say!(
        "fitted:   dead time {:.0} ms, motor ramp {:.0} mm/s², top wheel speed {:.0} mm/s, wheel base {:.1} mm, tyre grip {:.2} (ours: {:.0} ms, {:.0}, {:.0}, {:.1}, {:.2})",
        f.dead_time_ms,
        f.wheel_accel_mm_s2,
        f.max_wheel_mm_s,
        f.wheel_base_mm,
        f.tyre_friction,
        r.ours.dead_time_ms,
        r.ours.wheel_accel_mm_s2,
        r.ours.max_wheel_mm_s,
        r.ours.wheel_base_mm,
        r.ours.tyre_friction
    );
    say!("position error of our simulator's robot given the logged commands, on {} runs not fitted on (mean, median):", r.after.runs);
    for (h, s) in HORIZONS_S.iter().enumerate() {
        say!(
            "  after {s:.1} s: our world {:.0} mm ({:.0}), fitted {:.0} mm ({:.0})",
            r.before.mean_mm[h],
            r.before.median_mm[h],
            r.after.mean_mm[h],
            r.after.median_mm[h]
        );
    }
    say!("  (on the {} runs fitted on, fitted: {:.0} mm and {:.0} mm)", r.fitted_on.runs, r.fitted_on.mean_mm[0], r.fitted_on.mean_mm[1]);
}

fn world_file(args: &WorldArgs, r: &Report) -> String {
    let f = &r.fitted;
    let logs: Vec<String> = args.logs.iter().map(|p| p.display().to_string()).collect();
    format!(
        "# Written by `mi20 calibrate world {}`: our physics world's robots fitted to these logs.\n\
         # Position error after 1 s of logged commands, on {} runs not fitted on: {:.0} mm with our settings, {:.0} mm fitted.\n\
         [physics]\ndead_time_ms = {:.1}\nwheel_accel_mm_s2 = {:.0}\nmax_wheel_mm_s = {:.0}\nwheel_base_mm = {:.1}\ntyre_friction = {:.3}\n",
        logs.join(" "),
        r.after.runs,
        r.before.mean_mm[1],
        r.after.mean_mm[1],
        f.dead_time_ms,
        f.wheel_accel_mm_s2,
        f.max_wheel_mm_s,
        f.wheel_base_mm,
        f.tyre_friction
    )
}

/// Our robots' series in the log at `path`, and the log's last time.
fn read_series(path: &Path) -> anyhow::Result<(Vec<Series>, u64)> {
    let log = LogFile::open(path)?;
    let (messages, report) = log.read(&Filter::topics(&[Topic::MotionVelocities, Topic::SimTruth, Topic::VisionSnapshot]))?;
    super::readable(&log, &report)?;
    let has = |t: Topic| report.channels.values().any(|c| c.topic == t.name());
    if !has(Topic::MotionVelocities) {
        anyhow::bail!("{}: has no {} channel (our commands), so nothing can be fitted to it", path.display(), Topic::MotionVelocities.name());
    }
    let truth = has(Topic::SimTruth);
    if !truth && !has(Topic::VisionSnapshot) {
        anyhow::bail!("{}: has neither /sim/truth nor /vision/snapshot (our robots' poses)", path.display());
    }
    let mut by_id: BTreeMap<u32, Series> = BTreeMap::new();
    let mut end_ns = 0;
    for m in &messages {
        end_ns = end_ns.max(m.log_time_ns);
        match &m.msg {
            Msg::Velocities(v) => {
                for c in &v.commands {
                    by_id.entry(c.robot_id).or_default().commands.push((m.log_time_ns, c.left_mm_s, c.right_mm_s));
                }
            }
            Msg::SimTruth(t) if truth => {
                let all: Vec<(u32, bool, f64, f64, f64)> =
                    t.robots.iter().filter_map(|r| r.pose.map(|p| (r.robot_id, r.team == Team::Home as i32, p.x_mm, p.y_mm, p.theta_rad))).collect();
                push_poses(&mut by_id, m.log_time_ns, &all, &[]);
            }
            Msg::Snapshot(s) if !truth => {
                let ours: Vec<(u32, bool, f64, f64, f64)> = s.robots.iter().filter(|r| r.seen).filter_map(|r| r.pose.map(|p| (r.robot_id, true, p.x_mm, p.y_mm, p.theta_rad))).collect();
                let theirs: Vec<(f64, f64)> = s.opponents.iter().filter_map(|o| o.position.map(|p| (p.x_mm, p.y_mm))).collect();
                push_poses(&mut by_id, m.log_time_ns, &ours, &theirs);
            }
            _ => {}
        }
    }
    let series = by_id
        .into_iter()
        .map(|(robot_id, s)| Series { robot_id, ..s })
        .filter(|s| !s.poses.is_empty() && !s.commands.is_empty())
        .collect();
    Ok((series, end_ns))
}

/// One frame's poses: each of our robots' own, with everyone else's
/// positions beside it.
fn push_poses(by_id: &mut BTreeMap<u32, Series>, t: u64, all: &[(u32, bool, f64, f64, f64)], theirs: &[(f64, f64)]) {
    for &(id, _, x, y, theta) in all.iter().filter(|r| r.1) {
        let others = all.iter().filter(|r| !(r.1 && r.0 == id)).map(|r| (r.2, r.3)).chain(theirs.iter().copied()).collect();
        let s = by_id.entry(id).or_default();
        s.poses.push((t, x, y, theta));
        s.others.push(others);
    }
}
