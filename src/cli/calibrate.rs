//! `mi20 calibrate`: dead time from a log; colours, field and lens from
//! pictures.

use std::collections::BTreeMap;
use std::process::ExitCode;

use anyhow::Context as _;
use opencv::core::{Mat, Point, Scalar, CV_8UC3};
use opencv::imgproc::{self, LINE_AA};

use crate::estimator::deadtime::{estimate, DeadTimeEstimate, RobotSeries};
use crate::log::{Filter, LogFile};
use crate::msg::{Msg, Topic};

use super::args_prelude::*;

#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Estimate the dead time from the control history and the speeds vision observed.
    #[command(after_help = "Examples:\n  mi20 calibrate dead-time logs/match.mcap\n  mi20 calibrate dead-time logs/match.mcap --json --write-config estimator.toml --chart lag.png")]
    DeadTime(DeadTimeArgs),
    /// Write a vision calibration from pixels sampled on pictures of the hall.
    #[command(after_help = "Examples:\n  mi20 calibrate colours hall.png --sample ball=312,240 --sample yellow=100,80,3 --sample blue=400,90 \\\n      --sample green=108,74,2 --sample pink=95,70,2 -o hall.toml\n  mi20 calibrate colours a.png b.png --sample ball=10,20@1 ... -o hall.toml\n  mi20 calibrate colours hall.png --mask hall-labels.png -o hall.toml --preview classes.png")]
    Colours(ColoursArgs),
    /// Find the field in pictures from its white walls (or take its corners
    /// as pixels) and write the [field] section of a vision file, with a
    /// check picture of the fitted outline.
    #[command(after_help = "Examples:\n  mi20 calibrate field hall.png -o field.toml --check fitted.png\n  \
        mi20 calibrate field a.png b.png c.png --camera-height-mm 2500 --base team.toml -o team-field.toml\n  \
        mi20 calibrate field hall.png --corners 47,17,593,17,593,463,47,463 -o field.toml")]
    Field(FieldArgs),
    /// Fit our physics world's dead time and drive to another world's logs
    /// (rSim's, a real robot's) and write them as a world file.
    #[command(after_help = "Examples:\n  mi20 calibrate world rsim-a.mcap rsim-b.mcap --held-out rsim-c.mcap -o rsim-world.toml\n  \
        mi20 record --world-file rsim-world.toml --duration 120")]
    World(super::calibrate_world::WorldArgs),
}

#[derive(Debug, Args)]
pub struct FieldArgs {
    /// Pictures of the whole field from the camera as it will play; with
    /// several, each corner is the median of what each picture gives. A
    /// picture whose walls are not found, whose field covers less than a
    /// third of it, or whose walls do not fit straight lines (2.5 px RMS at
    /// 640 px wide) is skipped with a warning.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// The field corners as pixels instead, TLX,TLY,TRX,TRY,BRX,BRY,BLX,BLY:
    /// top left, top right, bottom right, bottom left (our goal on the
    /// left), where the walls' inner edges would meet without the corner
    /// triangles.
    #[arg(long, value_name = "PIXELS")]
    pub corners: Option<String>,
    /// The camera's height above the floor, mm, for the parallax correction
    /// of robot tops and the ball.
    #[arg(long)]
    pub camera_height_mm: Option<f64>,
    /// Fit the lens as well: the radial distortion k1 that makes the walls
    /// straightest (focal length the image width, centred).
    #[arg(long)]
    pub fit_lens: bool,
    /// A vision file to start from: its other sections are kept (its
    /// comments are not), its [field] replaced.
    #[arg(long, value_name = "VISION.toml")]
    pub base: Option<PathBuf>,
    /// Write each picture the field was found in with the fitted field
    /// drawn over it: OUT.png for one picture, OUT-PICTURE.png (the
    /// picture's own name added) for several.
    #[arg(long, value_name = "OUT.png")]
    pub check: Option<PathBuf>,
    /// The vision file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct ColoursArgs {
    /// Pictures of the field under the hall's light.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// CLASS=X,Y[,RADIUS][@IMAGE]: pixels of a colour class (ball, yellow,
    /// blue, green, pink, or any class your robot tops name) around X,Y
    /// within RADIUS (default 2, at most 20) on picture IMAGE (0-based,
    /// default 0). Each picture's samples of a class make one HSV box.
    #[arg(long = "sample")]
    pub samples: Vec<String>,
    /// A label picture the size of the first picture whose grey values mark
    /// the classes: 1 ball, 2 yellow, 3 blue, 4 green, 5 pink, 0 unlabelled.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Our team colour, written to the calibration.
    #[arg(long, value_enum, default_value = "yellow")]
    pub our_colour: TeamColourArg,
    /// Write the first picture with each class's pixels painted over it.
    #[arg(long, value_name = "OUT.png")]
    pub preview: Option<PathBuf>,
    /// No class may cover more than this percentage of the field in any
    /// picture: a box that takes in the floor is narrowed (its saturation
    /// and value floors raised while it keeps 95 % of its samples), and a
    /// warning says so when that is not enough.
    #[arg(long, default_value_t = 1.0, value_name = "PERCENT")]
    pub warn_share: f64,
    /// A vision file whose [field] says where the field is in these
    /// pictures, so coverage is measured over your field [default: the
    /// --base file's, else the synthetic camera's framing].
    #[arg(long, value_name = "VISION.toml")]
    pub field: Option<PathBuf>,
    /// A vision file to start from: its other sections are kept (its
    /// comments are not), its [colours] and our_colour replaced.
    #[arg(long, value_name = "VISION.toml")]
    pub base: Option<PathBuf>,
    /// The calibration file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct DeadTimeArgs {
    /// A log with /motion/velocities (the control history) and /vision/snapshot.
    pub log: PathBuf,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Longest lag to search, ms.
    #[arg(long, default_value_t = 400.0)]
    pub max_lag_ms: f64,
    /// Write the estimate as `[estimator] dead_time_ms = ...` to this TOML file.
    #[arg(long)]
    pub write_config: Option<PathBuf>,
    /// Save a chart of commanded (shifted by the estimate) against observed speed.
    #[arg(long)]
    pub chart: Option<PathBuf>,
    #[command(flatten)]
    pub force: ForceArg,
}


/// The longest lag `calibrate dead-time` searches: the range of dead times
/// a run configuration accepts.
pub const MAX_LAG_LIMIT_MS: f64 = 2000.0;

/// Each robot's commands and observed poses, from a log's messages.
fn robot_series(messages: &[crate::log::LoggedMsg]) -> Vec<RobotSeries> {
    let mut series: BTreeMap<u32, RobotSeries> = BTreeMap::new();
    for m in messages {
        match &m.msg {
            Msg::Velocities(v) => {
                for c in &v.commands {
                    let s = series.entry(c.robot_id).or_insert_with(|| RobotSeries { robot_id: c.robot_id, ..Default::default() });
                    s.commands.push((m.log_time_ns, c.speed_mm_s));
                }
            }
            Msg::Snapshot(snap) => {
                for r in snap.robots.iter().filter(|r| r.seen) {
                    let Some(p) = r.pose else { continue };
                    let s = series.entry(r.robot_id).or_insert_with(|| RobotSeries { robot_id: r.robot_id, ..Default::default() });
                    s.poses.push((m.log_time_ns, p.x_mm, p.y_mm, p.theta_rad));
                }
            }
            _ => {}
        }
    }
    series.into_values().collect()
}

pub fn dead_time(args: DeadTimeArgs) -> anyhow::Result<ExitCode> {
    if !(args.max_lag_ms.is_finite() && (1.0..=MAX_LAG_LIMIT_MS).contains(&args.max_lag_ms)) {
        anyhow::bail!("--max-lag-ms must be 1 to {MAX_LAG_LIMIT_MS}, got {}", args.max_lag_ms);
    }
    for path in [&args.write_config, &args.chart].into_iter().flatten() {
        super::output::Output::check(path, &[args.log.as_path()], args.force)?;
    }
    let log = LogFile::open(&args.log)?;
    let (messages, report) = log.read(&Filter::topics(&[Topic::MotionVelocities, Topic::VisionSnapshot]))?;
    super::readable(&log, &report)?;
    for topic in [Topic::MotionVelocities, Topic::VisionSnapshot] {
        if !report.channels.values().any(|c| c.topic == topic.name()) {
            let what = if topic == Topic::MotionVelocities { "the control history" } else { "the observed poses" };
            anyhow::bail!("{}: has no {} channel ({what}), so the dead time cannot be estimated", args.log.display(), topic.name());
        }
    }
    let series = robot_series(&messages);
    let period = frame_period(&args.log, &report.metadata, &messages)?;
    let e = estimate(&series, args.max_lag_ms, period.frame_period_ns).with_context(|| format!("{}", args.log.display()))?;
    let stamped_at_frames = !period.simulated && commands_at_frame_times(&series);
    let stamp_warning = "the commands' log times are the frames' times, so the estimate counts from each frame's exposure, not \
                         from when its command went to the radio: it is the pipeline's processing time plus the radio's dead \
                         time, the whole delay a Smith predictor bridges (and the one to set as dead_time_ms); subtract the \
                         processing time for the radio's own";
    if let Some(path) = &args.write_config {
        let text = format!(
            "# Written by `mi20 calibrate dead-time {}`: {:.1} ms ± {:.1} ms (95 %), fit R² {:.3}.\n[estimator]\ndead_time_ms = {:.1}\n{}",
            args.log.display(),
            e.dead_time_ms,
            e.uncertainty_ms,
            e.fit_r2,
            e.dead_time_ms,
            if e.acceleration_mm_s2.is_finite() { format!("acceleration_mm_s2 = {:.0}\n", e.acceleration_mm_s2) } else { String::new() }
        );
        super::output::write_file(path, &[args.log.as_path()], args.force, |partial| {
            std::fs::write(partial, text).with_context(|| format!("{}: cannot write", partial.display()))
        })?;
    }
    if let Some(path) = &args.chart
        && let Some(s) = series.iter().max_by_key(|s| s.poses.len())
    {
        super::output::write_file(path, &[args.log.as_path()], args.force, |partial| chart(s, &e, partial))?;
    }
    if args.json {
        let v = serde_json::json!({
            "dead_time_ms": e.dead_time_ms,
            "uncertainty_ms": e.uncertainty_ms,
            "interval_95_ms": [e.dead_time_ms - e.uncertainty_ms, e.dead_time_ms + e.uncertainty_ms],
            "fit_r2": e.fit_r2,
            "frames": e.frames,
            "frame_period_ns": period.frame_period_ns,
            "frame_period_source": period.source,
            "commands_at_frame_times": stamped_at_frames,
            "acceleration_mm_s2": if e.acceleration_mm_s2.is_finite() { serde_json::json!(e.acceleration_mm_s2) } else { serde_json::Value::Null },
            "top_speed_mm_s": if e.top_speed_mm_s.is_finite() { serde_json::json!(e.top_speed_mm_s) } else { serde_json::Value::Null },
            "per_robot": e.per_robot.iter().map(|(id, f)| serde_json::json!({
                "robot_id": id, "dead_time_ms": f.dead_time_ms, "fit_r2": f.fit_r2, "frames": f.frames,
            })).collect::<Vec<_>>(),
        });
        say!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        say!(
            "dead time: {:.1} ms ± {:.1} ms (95 %; {:.2} frames at {:.1} fps, a frame every {:.2} ms {}), fit R² {:.3} over {} frames",
            e.dead_time_ms,
            e.uncertainty_ms,
            e.dead_time_ms / (period.frame_period_ns as f64 * 1e-6),
            1e9 / period.frame_period_ns as f64,
            period.frame_period_ns as f64 * 1e-6,
            period.source,
            e.fit_r2,
            e.frames
        );
        if e.acceleration_mm_s2.is_finite() {
            say!("  best fit with the motors accelerating at {:.0} mm/s²", e.acceleration_mm_s2);
        }
        if e.top_speed_mm_s.is_finite() {
            say!("  and topping at {:.0} mm/s (commands beyond it are not reached)", e.top_speed_mm_s);
        }
        if stamped_at_frames {
            say!("  warning: {stamp_warning}");
        }
        for (id, f) in &e.per_robot {
            say!("  robot {id}: {:.1} ms, R² {:.3}, {} frames", f.dead_time_ms, f.fit_r2, f.frames);
        }
        if let Some(p) = &args.write_config {
            say!("written: {}", p.display());
        }
        if let Some(p) = &args.chart {
            say!("chart:   {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Whether every command was logged at the time of a frame: a pipeline
/// that stamps its commands with the frame's time, not the send time.
fn commands_at_frame_times(series: &[RobotSeries]) -> bool {
    let mut any = false;
    for s in series {
        let frames: std::collections::BTreeSet<u64> = s.poses.iter().map(|p| p.0).collect();
        if frames.is_empty() || s.commands.is_empty() {
            continue;
        }
        if !s.commands.iter().all(|c| frames.contains(&c.0)) {
            return false;
        }
        any = true;
    }
    any
}

/// A log's frame period and where it was read.
struct FramePeriod {
    frame_period_ns: u64,
    source: &'static str,
    /// The log is of mi20's simulator, whose commands act from the frame's
    /// time by construction.
    simulated: bool,
}

/// The frame period of a log: its run configuration's, else the median gap
/// between its snapshots (a log that another program wrote).
fn frame_period(
    path: &std::path::Path,
    metadata: &BTreeMap<String, BTreeMap<String, String>>,
    messages: &[crate::log::LoggedMsg],
) -> anyhow::Result<FramePeriod> {
    if let Some(meta) = metadata.get(crate::log::METADATA_NAME)
        && let Ok(run) = crate::config::RunConfig::from_metadata(&path.display().to_string(), meta)
    {
        let simulated = matches!(run.world.name(), "physics" | "kinematic");
        return Ok(FramePeriod { frame_period_ns: run.timing.frame_period_ns, source: "from the log's run configuration", simulated });
    }
    let times: Vec<u64> = messages.iter().filter(|m| m.msg.topic() == Topic::VisionSnapshot).map(|m| m.log_time_ns).collect();
    match crate::estimator::deadtime::median_gap_ns(&times) {
        Some(g) => Ok(FramePeriod { frame_period_ns: g, source: "the median gap between its snapshots", simulated: false }),
        None => anyhow::bail!("{}: has fewer than two /vision/snapshot messages, so its frame period is unknown", path.display()),
    }
}

/// Commanded speed shifted by the estimate (grey) against observed speed
/// (orange) for the first 10 s of one robot.
fn chart(s: &RobotSeries, e: &DeadTimeEstimate, path: &std::path::Path) -> anyhow::Result<()> {
    let (w, h) = (900, 360);
    let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(255.0))?;
    let t0 = s.poses.first().map_or(0, |p| p.0);
    let span_ns = 10e9;
    let x = |t: u64| ((t.saturating_sub(t0)) as f64 / span_ns * f64::from(w - 60) + 40.0) as i32;
    let y = |v: f64| (f64::from(h) / 2.0 - v / 2500.0 * f64::from(h - 40)) as i32;
    imgproc::line(&mut img, Point::new(40, y(0.0)), Point::new(w - 20, y(0.0)), Scalar::all(200.0), 1, LINE_AA, 0)?;
    let lag = (e.dead_time_ms * 1e6) as u64;
    let grey = Scalar::new(120.0, 120.0, 120.0, 0.0);
    for c in s.commands.windows(2) {
        let (a, b) = (c[0].0 + lag, c[1].0 + lag);
        if a.saturating_sub(t0) as f64 > span_ns {
            break;
        }
        imgproc::line(&mut img, Point::new(x(a), y(c[0].1)), Point::new(x(b), y(c[0].1)), grey, 2, LINE_AA, 0)?;
        imgproc::line(&mut img, Point::new(x(b), y(c[0].1)), Point::new(x(b), y(c[1].1)), grey, 2, LINE_AA, 0)?;
    }
    let orange = Scalar::new(0.0, 128.0, 255.0, 0.0);
    for p in s.poses.windows(3) {
        if p[1].0.saturating_sub(t0) as f64 > span_ns {
            break;
        }
        let dt = (p[2].0 - p[0].0) as f64 * 1e-9;
        let v = ((p[2].1 - p[0].1) * p[1].3.cos() + (p[2].2 - p[0].2) * p[1].3.sin()) / dt;
        imgproc::circle(&mut img, Point::new(x(p[1].0), y(v)), 2, orange, -1, LINE_AA, 0)?;
    }
    let label = format!("robot {}: commanded (grey, shifted {:.1} ms) vs observed speed (orange), first 10 s", s.robot_id, e.dead_time_ms);
    imgproc::put_text(&mut img, &label, Point::new(40, 20), imgproc::FONT_HERSHEY_SIMPLEX, 0.45, Scalar::all(0.0), 1, LINE_AA, false)?;
    let ok = opencv::imgcodecs::imwrite(path.display().to_string().as_str(), &img, &opencv::core::Vector::new())
        .with_context(|| format!("{}: cannot write the chart", path.display()))?;
    if !ok {
        anyhow::bail!("{}: OpenCV could not write the chart", path.display());
    }
    Ok(())
}

/// The largest `--sample` radius: a patch is 6 to 12 px across on real
/// footage, and a sample wider than a patch takes in the black around it.
const MAX_SAMPLE_RADIUS_PX: i32 = 20;

/// One `--sample` argument.
fn parse_sample(text: &str) -> anyhow::Result<(String, i32, i32, i32, usize)> {
    let bad = || anyhow::anyhow!("--sample {text:?}: expected CLASS=X,Y[,RADIUS][@IMAGE], for example ball=320,240,3");
    let (class, rest) = text.split_once('=').ok_or_else(bad)?;
    let (coords, image) = match rest.split_once('@') {
        Some((c, i)) => (c, i.parse::<usize>().map_err(|_| bad())?),
        None => (rest, 0),
    };
    let nums: Vec<i32> = coords.split(',').map(|n| n.trim().parse::<i32>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    let (x, y, r) = match nums.as_slice() {
        [x, y] => (*x, *y, 2),
        [x, y, r] if (0..=MAX_SAMPLE_RADIUS_PX).contains(r) => (*x, *y, *r),
        [_, _, r] => anyhow::bail!("--sample {text:?}: radius {r} px; a sample is a patch's few pixels, 0 to {MAX_SAMPLE_RADIUS_PX}"),
        _ => return Err(bad()),
    };
    if !crate::vision::colour::valid_name(class) || class == "background" {
        anyhow::bail!("--sample {text:?}: {class:?} is not a colour class name (a lower-case word, such as ball, yellow, blue, green, pink or cyan)");
    }
    Ok((class.to_owned(), x, y, r, image))
}

/// The vision file of `--field` or `--base`, parsed, with where it came from.
fn field_of(path: Option<&std::path::Path>) -> anyhow::Result<Option<crate::camera::geometry::FieldCalibration>> {
    let Some(path) = path else { return Ok(None) };
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(crate::vision::calibration::VisionCalibration::parse_draft(&path.display().to_string(), &text)?.field)
}

/// The vision file `--base` names, checked as a draft and kept as TOML so
/// that the sections a calibration does not write stay as they were;
/// empty without one.
fn base_table(base: Option<&std::path::Path>) -> anyhow::Result<toml::Table> {
    let Some(path) = base else { return Ok(toml::Table::new()) };
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    crate::vision::calibration::VisionCalibration::parse_draft(&path.display().to_string(), &text)?;
    text.parse::<toml::Table>().with_context(|| format!("{}: not TOML", path.display()))
}

/// The pictures, and each in HSV; each must be the size the field is for.
fn read_pictures(paths: &[std::path::PathBuf], field: Option<&crate::camera::geometry::FieldCalibration>) -> anyhow::Result<(Vec<opencv::core::Mat>, Vec<opencv::core::Mat>)> {
    use opencv::prelude::*;
    let mut images = Vec::new();
    let mut hsv_images = Vec::new();
    for path in paths {
        let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let bgr = crate::camera::image::decode_image(&bytes).with_context(|| format!("{}: not a picture", path.display()))?;
        if let Some(f) = field
            && (bgr.cols() as u32, bgr.rows() as u32) != (f.width_px, f.height_px)
        {
            anyhow::bail!("{}: the picture is {}x{}, the field given is for {}x{} pictures", path.display(), bgr.cols(), bgr.rows(), f.width_px, f.height_px);
        }
        let mut hsv = Mat::default();
        imgproc::cvt_color(&bgr, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
        hsv_images.push(hsv);
        images.push(bgr);
    }
    Ok((images, hsv_images))
}

/// Samples per class, one group per picture, from the clicks (each
/// click's outliers dropped, and a click unlike its class's others on its
/// picture left out, and named) and the label picture; with each click as
/// given and what it took.
#[allow(clippy::type_complexity)]
fn samples_of(args: &ColoursArgs, hsv_images: &[opencv::core::Mat]) -> anyhow::Result<(crate::vision::setup::Samples, Vec<(String, crate::vision::setup::Taken)>)> {
    use crate::vision::setup::{add_pixels, sample_clicks, Click, SetupError};
    use opencv::core::Vec3b;
    use opencv::prelude::*;
    let mut clicks = Vec::new();
    for text in &args.samples {
        let (class, x, y, radius, image) = parse_sample(text)?;
        clicks.push(Click { class, image, x, y, radius });
    }
    let (mut samples, taken) = sample_clicks(hsv_images, &clicks).map_err(|e| match e {
        SetupError::NoPicture { click, image, pictures } => anyhow::anyhow!("--sample {:?}: there is no picture {image} (0 to {})", args.samples[click], pictures - 1),
        SetupError::OffPicture { click, x, y, width, height } => {
            anyhow::anyhow!("--sample {:?}: {x},{y} lies outside the {width}x{height} picture {}", args.samples[click], args.images[clicks[click].image].display())
        }
        other => other.into(),
    })?;
    for ((text, click), t) in args.samples.iter().zip(&clicks).zip(&taken) {
        if t.odd {
            eprintln!(
                "warning: --sample {text}: its colour is unlike the other {} samples on picture {}; left out (did it hit a neighbouring patch?)",
                click.class, click.image
            );
        }
    }
    if let Some(mask_path) = &args.mask {
        let mask = opencv::imgcodecs::imread(mask_path.display().to_string().as_str(), opencv::imgcodecs::IMREAD_GRAYSCALE)?;
        let hsv = &hsv_images[0];
        if mask.empty() || (mask.cols(), mask.rows()) != (hsv.cols(), hsv.rows()) {
            anyhow::bail!("{}: the label picture must be a readable picture the size of {}", mask_path.display(), args.images[0].display());
        }
        for y in 0..mask.rows() {
            for x in 0..mask.cols() {
                let label = *mask.at_2d::<u8>(y, x)?;
                if let Some((name, _)) = crate::vision::colour::KNOWN.get(usize::from(label).wrapping_sub(1)) {
                    let v = *hsv.at_2d::<Vec3b>(y, x)?;
                    add_pixels(&mut samples, name, 0, &[[v[0], v[1], v[2]]]);
                }
            }
        }
    }
    Ok((samples, args.samples.iter().cloned().zip(taken).collect()))
}

pub fn colours(args: ColoursArgs) -> anyhow::Result<ExitCode> {
    if !(args.warn_share.is_finite() && (0.0..=100.0).contains(&args.warn_share)) {
        anyhow::bail!("--warn-share must be a percentage from 0 to 100, got {}", args.warn_share);
    }
    let inputs: Vec<&std::path::Path> =
        args.images.iter().map(std::path::PathBuf::as_path).chain(args.mask.as_deref()).chain(args.field.as_deref()).chain(args.base.as_deref()).collect();
    super::output::Output::check(&args.output, &inputs, args.force)?;
    if let Some(p) = &args.preview {
        super::output::Output::check(p, &inputs, args.force)?;
    }
    let mut base = base_table(args.base.as_deref())?;
    let field = match field_of(args.field.as_deref())? {
        Some(f) => Some(f),
        None => field_of(args.base.as_deref())?,
    };
    let (images, hsv_images) = read_pictures(&args.images, field.as_ref())?;
    let (samples, taken) = samples_of(&args, &hsv_images)?;
    let mut cal = crate::vision::colour::ColourCalibration::from_samples(&samples)?;
    let (masks, fields_hsv) = crate::vision::setup::field_pixels(&images, &hsv_images, field.as_ref())?;
    let trimmed = cal.keep_off_floor(&samples, &fields_hsv, args.warn_share / 100.0);
    let lut = cal.lut()?;
    base.insert("our_colour".to_owned(), toml::Value::String(args.our_colour.name().to_owned()));
    base.insert("colours".to_owned(), toml::Value::try_from(&cal)?);
    let text = format!(
        "# Written by `mi20 calibrate colours` from {} picture(s), {} sampled pixels{}.\n{}",
        args.images.len(),
        samples.values().flatten().map(Vec::len).sum::<usize>(),
        args.base.as_ref().map_or(String::new(), |b| format!(", over {}", b.display())),
        toml::to_string(&base)?
    );
    crate::vision::calibration::VisionCalibration::parse(&args.output.display().to_string(), &text)?;
    // How much of each picture's field each class covers.
    let shares = crate::vision::setup::class_shares(&images, &masks, &cal, &lut)?;
    super::output::write_file(&args.output, &inputs, args.force, |partial| {
        std::fs::write(partial, &text).with_context(|| format!("{}: cannot write", partial.display()))
    })?;
    if let Some(path) = &args.preview {
        let painted = preview(&images[0], &lut)?;
        super::output::write_picture(path, &inputs, args.force, &painted, "the preview")?;
    }
    for (text, sample) in taken.iter().filter(|(_, t)| !t.odd).map(|(text, t)| (text, &t.sample)) {
        let range = |k: usize| {
            let v: Vec<u8> = sample.kept.iter().map(|p| p[k]).collect();
            (v.iter().copied().min().unwrap_or(0), v.iter().copied().max().unwrap_or(0))
        };
        let ((h0, h1), (s0, s1), (v0, v1)) = (range(0), range(1), range(2));
        let dropped = if sample.dropped > 0 { format!(", {} dropped as unlike the rest", sample.dropped) } else { String::new() };
        say!("sample {text}: {} px{dropped}; h {h0}..{h1} s {s0}..{s1} v {v0}..{v1}", sample.kept.len());
    }
    use crate::vision::colour::{MARGIN_HUE, MARGIN_SATURATION, MARGIN_VALUE};
    say!("boxes: the samples' range, widened by h {MARGIN_HUE} s {MARGIN_SATURATION} v {:.0} %", MARGIN_VALUE * 100.0);
    for (name, ranges) in &cal.classes {
        let covers = shares.get(name).map_or(String::new(), |s| s.iter().map(|v| format!("{v:.2} %")).collect::<Vec<_>>().join(", "));
        for r in ranges {
            say!("{name:<7} h {:>3}..{:<3} s {:>3}..{:<3} v {:>3}..{:<3}", r.h[0], r.h[1], r.s[0], r.s[1], r.v[0], r.v[1]);
        }
        say!("        {} pixels sampled; covers {covers} of the field", samples[name].iter().map(Vec::len).sum::<usize>());
        if let Some((before, after)) = trimmed.get(name) {
            say!("        narrowed to keep off the floor: it covered {:.1} % of a picture's field, now {:.1} %", before * 100.0, after * 100.0);
        }
        if let Some((i, worst)) = shares.get(name).and_then(|s| s.iter().copied().enumerate().max_by(|a, b| a.1.total_cmp(&b.1)))
            && worst > args.warn_share
        {
            eprintln!(
                "warning: class {name} covers {worst:.1} % of the field in {} (more than --warn-share {} %): its boxes take in the floor even narrowed; \
                 sample more pixels of it, or look at --preview",
                args.images[i].display(),
                args.warn_share
            );
        }
    }
    say!("written: {}", args.output.display());
    if let Some(p) = &args.preview {
        say!("preview: {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `image` darkened, with every pixel of a colour class painted in a bright
/// colour of its own (the synthetic camera's paint where it has one).
fn preview(image: &Mat, lut: &crate::vision::colour::Lut) -> anyhow::Result<Mat> {
    Ok(crate::vision::setup::painted(image, lut, |name| match crate::sim::camera::PAINTS.iter().find(|(n, _)| *n == name) {
        Some((_, c)) => [c[0] as u8, c[1] as u8, c[2] as u8],
        None => [255, 255, 255],
    })?)
}

/// The field's corners found from the walls of each picture (the median
/// over the pictures it was found in), the lens fitted with `fit_lens`, and
/// the pictures it was found in; a picture whose field is not found, or
/// not judged a field, is skipped and named.
#[allow(clippy::type_complexity)]
fn find_corners(
    pictures: &[(std::path::PathBuf, opencv::core::Mat)],
    fit_lens: bool,
    (w, h): (u32, u32),
) -> anyhow::Result<([[f64; 2]; 4], Option<crate::camera::geometry::Lens>, Vec<usize>)> {
    let mut used = Vec::new();
    let mut found = Vec::new();
    for (i, (path, image)) in pictures.iter().enumerate() {
        let f = match crate::vision::walls::find_field(image, fit_lens) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("warning: {}: skipped, its walls were not found: {e}", path.display());
                continue;
            }
        };
        if let Err(why) = f.judge(w, h) {
            eprintln!("warning: {}: skipped: {why}", path.display());
            continue;
        }
        let fits: Vec<String> =
            crate::vision::walls::WALLS.iter().zip(f.walls).map(|(name, (n, rms))| format!("{name} {n} points, {rms:.2} px")).collect();
        say!("{}: walls {}", path.display(), fits.join("; "));
        if let Some(k1) = f.lens_at_edge {
            eprintln!(
                "warning: {}: the lens fit ran to the end of its range (k1 {k1:+.2}), so it is not the walls that bend; no lens taken from this picture",
                path.display()
            );
        } else if fit_lens {
            say!("{}: lens k1 {:.3}", path.display(), f.lens.map_or(0.0, |l| l.k1));
        }
        found.push((f.corners_px, f.lens.map_or(0.0, |l| l.k1), f.lens_at_edge.is_none()));
        used.push(i);
    }
    if found.is_empty() {
        let names: Vec<String> = pictures.iter().map(|(p, _)| p.display().to_string()).collect();
        anyhow::bail!("the field was found in none of {}; give --corners TLX,TLY,... instead", names.join(", "));
    }
    let k1s: Vec<f64> = found.iter().filter(|f| f.2).map(|f| f.1).collect();
    let lens = (fit_lens && !k1s.is_empty()).then(|| crate::vision::walls::lens_of(median(k1s), w as i32, h as i32)).filter(|l| l.k1.abs() >= 0.005);
    Ok((median_corners(&found.iter().map(|f| f.0).collect::<Vec<_>>()), lens, used))
}

pub fn field(args: super::FieldArgs) -> anyhow::Result<ExitCode> {
    use crate::camera::geometry::FieldCalibration;
    use opencv::prelude::*;
    if let Some(h) = args.camera_height_mm
        && !(h.is_finite() && (500.0..=20000.0).contains(&h))
    {
        anyhow::bail!("--camera-height-mm must be between 500 and 20000 mm, got {h}");
    }
    let inputs: Vec<&std::path::Path> = args.images.iter().map(std::path::PathBuf::as_path).chain(args.base.as_deref()).collect();
    super::output::Output::check(&args.output, &inputs, args.force)?;
    if let Some(p) = &args.check {
        super::output::Output::check(p, &inputs, args.force)?;
    }
    let mut base = base_table(args.base.as_deref())?;
    let mut pictures = Vec::new();
    for path in &args.images {
        let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
        let image = crate::camera::image::decode_image(&bytes).with_context(|| format!("{}: not a picture", path.display()))?;
        if let Some((_, first)) = pictures.first() {
            let first: &opencv::core::Mat = first;
            if (image.cols(), image.rows()) != (first.cols(), first.rows()) {
                anyhow::bail!(
                    "{}: the picture is {}x{}, {} is {}x{}; one calibration is for one image size",
                    path.display(),
                    image.cols(),
                    image.rows(),
                    args.images[0].display(),
                    first.cols(),
                    first.rows()
                );
            }
        }
        pictures.push((path.clone(), image));
    }
    let (w, h) = (pictures[0].1.cols() as u32, pictures[0].1.rows() as u32);
    let mut lens = None;
    // The pictures the field was found in, for the check pictures.
    let mut used: Vec<usize> = (0..pictures.len()).collect();
    let corners = match &args.corners {
        Some(text) => parse_corners(text, w, h)?,
        None => {
            let (corners, found_lens, found_in) = find_corners(&pictures, args.fit_lens, (w, h))?;
            (lens, used) = (found_lens, found_in);
            corners
        }
    };
    let field = FieldCalibration {
        width_px: w,
        height_px: h,
        corners_px: corners,
        lens,
        camera_height_mm: args.camera_height_mm,
        camera_over_mm: None,
        size_mm: None,
    };
    let mapping = field.mapping()?;
    base.insert("field".to_owned(), toml::Value::try_from(&field)?);
    let text = format!("# [field] written by `mi20 calibrate field` from {}.\n{}", args.images.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "), toml::to_string(&base)?);
    // The file must read back as a vision file.
    crate::vision::calibration::VisionCalibration::parse_draft(&args.output.display().to_string(), &text).with_context(|| {
        let from: Vec<String> = used.iter().map(|&i| pictures[i].0.display().to_string()).collect();
        format!("the field found in {} does not make a vision file", from.join(", "))
    })?;
    super::output::write_file(&args.output, &inputs, args.force, |partial| {
        std::fs::write(partial, &text).with_context(|| format!("{}: cannot write", partial.display()))
    })?;
    for (name, c) in ["top left", "top right", "bottom right", "bottom left"].iter().zip(corners) {
        say!("{name:<12} {:>7.1}, {:>6.1} px", c[0], c[1]);
    }
    if let Some(path) = &args.check {
        // One check picture per picture the field was found in: the name
        // given when one picture was given, the name with each picture's
        // own name added when several were.
        for &i in &used {
            let out = check_name(path, &pictures[i].0, pictures.len());
            let drawn = draw_field(&pictures[i].1, &mapping)?;
            super::output::write_picture(&out, &inputs, args.force, &drawn, "the check picture")?;
            say!("check:       {}", out.display());
        }
    }
    say!("written: {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// The check picture of `picture`: `check` itself when there is one, else
/// `check`'s name with the picture's added (`fitted.png` and `hall-a.png`
/// give `fitted-hall-a.png`).
fn check_name(check: &std::path::Path, picture: &std::path::Path, pictures: usize) -> std::path::PathBuf {
    if pictures <= 1 {
        return check.to_path_buf();
    }
    let stem = check.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let ext = check.extension().map_or("png".to_owned(), |e| e.to_string_lossy().into_owned());
    let own = picture.file_stem().map_or(String::new(), |s| s.to_string_lossy().into_owned());
    check.with_file_name(format!("{stem}-{own}.{ext}"))
}

/// `--corners TLX,TLY,TRX,TRY,BRX,BRY,BLX,BLY`.
fn parse_corners(text: &str, w: u32, h: u32) -> anyhow::Result<[[f64; 2]; 4]> {
    let bad = || anyhow::anyhow!("--corners {text:?}: expected eight numbers TLX,TLY,TRX,TRY,BRX,BRY,BLX,BLY (pixels)");
    let v: Vec<f64> = text.split(',').map(|n| n.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if v.len() != 8 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad());
    }
    let corners = [[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]];
    // The vision file's own check names what is wrong.
    let probe = format!(
        "[field]\nwidth_px = {w}\nheight_px = {h}\ncorners_px = [{}]\n",
        corners.iter().map(|c| format!("[{}, {}]", c[0], c[1])).collect::<Vec<_>>().join(", ")
    );
    crate::vision::calibration::VisionCalibration::parse("--corners", &probe)?;
    Ok(corners)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

/// Each corner's median over the pictures.
fn median_corners(found: &[[[f64; 2]; 4]]) -> [[f64; 2]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|k| median(found.iter().map(|c| c[i][k]).collect())))
}

/// The picture with the fitted field drawn over it: the field's markings
/// as the viewers draw them ([`crate::field::FieldGeometry::markings`]: walls with their
/// corner triangles and goal pockets, the halfway line, the centre circle,
/// the goal and penalty areas), each goal picked out, and the four corners
/// marked.
fn draw_field(image: &Mat, mapping: &crate::camera::geometry::Mapping) -> anyhow::Result<Mat> {
    use crate::field::*;
    use opencv::prelude::*;
    let mut out = image.try_clone()?;
    let green = Scalar::new(60.0, 255.0, 60.0, 0.0);
    let magenta = Scalar::new(255.0, 60.0, 255.0, 0.0);
    let polyline = |img: &mut Mat, pts: &[(f64, f64)], colour: Scalar| -> anyhow::Result<()> {
        for pair in pts.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            let n = ((x1 - x0).hypot(y1 - y0) / 20.0).ceil().max(1.0) as usize;
            for k in 0..n {
                let f = |t: f64| {
                    let (u, v) = mapping.to_pixel(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
                    Point::new((u * 16.0).round() as i32, (v * 16.0).round() as i32)
                };
                imgproc::line(img, f(k as f64 / n as f64), f((k + 1) as f64 / n as f64), colour, 1, LINE_AA, 4)?;
            }
        }
        Ok(())
    };
    for strip in crate::field::FieldGeometry::MIROSOT.markings() {
        polyline(&mut out, &strip, green)?;
    }
    let (l, w) = (MIROSOT.half_length_mm(), MIROSOT.half_width_mm());
    for side in [-1.0, 1.0] {
        let gx = side * l;
        let (hw, back) = (MIROSOT.goal_width_mm / 2.0, gx + side * MIROSOT.goal_depth_mm);
        polyline(&mut out, &[(gx, hw), (back, hw), (back, -hw), (gx, -hw)], magenta)?;
    }
    for (x, y) in [(-l, w), (l, w), (l, -w), (-l, -w)] {
        let (u, v) = mapping.to_pixel(x, y);
        let p = Point::new(u.round() as i32, v.round() as i32);
        imgproc::draw_marker(&mut out, p, magenta, imgproc::MARKER_CROSS, 12, 1, imgproc::LINE_8)?;
    }
    Ok(out)
}
