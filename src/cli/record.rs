//! `mi20 record`: play a match and record every channel.

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::Context as _;

use super::sink::LogSink;
use crate::config::{MatchRequest, RunConfig, TextFile};
use crate::estimator::EstimatorConfig;
use crate::log::{LogWriter, WriterOptions};
use crate::pipeline::{registry, SimMatch};
use crate::sim::camera::CameraConfig;

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Match length in seconds of log time (at most 3600: an hour's
    /// recording is some 4.5 GB with images).
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Seed of every random choice in the match.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Output file [default: logs/match-<date>-<time>-seed<N>.mcap].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Estimator implementation.
    #[arg(long, value_enum, default_value_t = EstimatorKind::Smith)]
    pub estimator: EstimatorKind,
    /// Estimator configuration (TOML with an [estimator] table, as
    /// `mi20 calibrate dead-time --write-config` writes it).
    #[arg(long)]
    pub estimator_config: Option<PathBuf>,
    /// Our physics world's dead time and drive from a world file (a
    /// `[physics]` table, as `mi20 calibrate world` writes it): play in a
    /// world fitted to another one. `--dead-time-ms` still wins.
    #[arg(long, value_name = "F")]
    pub world_file: Option<PathBuf>,
    /// Our strategy: a built-in name or a TOML file.
    #[arg(long, default_value = "one-three-rotational")]
    pub home: String,
    /// The opponent's strategy: a built-in name or a TOML file (physics world).
    #[arg(long, default_value = "ball-chaser")]
    pub away: String,
    /// World: `physics` (rapier2d field, referee, opponent strategy),
    /// `kinematic` (the small scripted world, opponents ignore --away) or
    /// `firasim` (another simulator through the FIRASim protocol, our
    /// referee and the --away strategy; see --firasim-vision).
    #[arg(long, value_enum, default_value = "physics")]
    pub world: crate::config::SimWorldKind,
    /// With `--world firasim`: where the simulator's environments arrive
    /// (an address to bind, or a multicast group to join, such as FIRASim's
    /// 224.5.23.2:10020).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:10020")]
    pub firasim_vision: String,
    /// With `--world firasim`: where the simulator takes commands.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:20011")]
    pub firasim_command: String,
    /// Length of a half, s (at most 3600); the match ends after two.
    #[arg(long, default_value_t = 300.0)]
    pub half_s: f64,
    /// Dead time between a radio command and its effect on the robots, ms;
    /// the estimator and the stuck detector assume the same [default: the
    /// --estimator-config file's dead_time_ms, else 99].
    #[arg(long)]
    pub dead_time_ms: Option<f64>,
    /// Vision: `pixels` reads the rendered camera images with OpenCV;
    /// `truth` takes the simulator's ground truth (recorded as such).
    #[arg(long, value_enum, default_value_t = VisionKind::Pixels)]
    pub vision: VisionKind,
    /// Write no camera images (implies --vision truth), so long batch runs stay small.
    #[arg(long)]
    pub no_images: bool,
    /// Vision file (colours, our colour, both teams' robot tops), stored in
    /// the log: the synthetic camera paints the tops it describes and vision
    /// reads them [default: mi20's own robots].
    #[arg(long, value_name = "F")]
    pub calibration: Option<PathBuf>,
    /// Camera resolution, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480")]
    pub resolution: String,
    /// Camera frame rate; every stage runs once per frame.
    #[arg(long, default_value_t = 1e9 / crate::field::FRAME_PERIOD_NS as f64)]
    pub camera_fps: f64,
    /// Camera latency, ms: each image shows the world this long ago.
    #[arg(long, default_value_t = 0.0)]
    pub camera_latency_ms: f64,
    /// Exposure time for motion blur, ms (0 = sharp).
    #[arg(long, default_value_t = 0.0)]
    pub motion_blur_ms: f64,
    /// Camera height above the field, mm: robot tops and the ball show
    /// parallax, which vision is given to correct (0 = none).
    #[arg(long, default_value_t = 0.0)]
    pub camera_height_mm: f64,
    /// Radial lens distortion k1 (0 = perfect lens; -0.1 is a typical barrel).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub lens_k1: f64,
    /// Sensor noise, standard deviation in grey levels.
    #[arg(long, default_value_t = 4.0)]
    pub noise: f64,
    /// JPEG quality of the recorded images, 1-100 (with --camera-codec jpeg, which it chooses)
    /// [default: 80]
    #[arg(long)]
    pub jpeg_quality: Option<i32>,
    #[command(flatten)]
    pub codec: CodecArgs,
    /// Pace the match to the wall clock instead of running as fast as possible.
    #[arg(long)]
    pub realtime: bool,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub viewers: LiveViewerArgs,
    #[command(flatten)]
    pub disk: DiskArgs,
    /// Fault injection for crash tests: kill this process with SIGKILL right
    /// after the frame at this log time (seconds) is written.
    #[arg(long, hide = true)]
    pub crash_at_s: Option<f64>,
    #[command(flatten)]
    pub force: ForceArg,
}


/// `--jpeg-quality` unless given.
const DEFAULT_JPEG_QUALITY: i32 = 80;

/// The longest simulated recording, s: an hour, some 0.7 GB with H.264
/// frames (7 GB with JPEG at quality 90).
pub const MAX_RECORD_S: f64 = 3600.0;

/// A flag that SIGINT, SIGTERM and SIGHUP raise; a second signal exits at
/// once (130).
fn stop_on_ending_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in super::ENDING_SIGNALS {
        signal_hook::flag::register_conditional_shutdown(signal, 130, stop.clone()).context("installing the signal handler")?;
        signal_hook::flag::register(signal, stop.clone()).context("installing the signal handler")?;
    }
    Ok(stop)
}

/// A bar of the frames played, on a terminal only.
fn progress_bar(frames: u64) -> Option<indicatif::ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(frames);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    })
}

/// `--realtime`: each frame waits for its slot on the wall clock.
struct Pacer {
    started: std::time::Instant,
    period_ns: u64,
    /// Frames that took longer than their slot.
    late_frames: u64,
}

impl Pacer {
    fn start(period_ns: u64) -> Pacer {
        #[allow(clippy::disallowed_methods)] // --realtime paces against the wall clock, at the edge only
        let started = std::time::Instant::now();
        Pacer { started, period_ns, late_frames: 0 }
    }

    /// Wait until `frame`'s slot is over.
    fn wait(&mut self, frame: u64) {
        let due = std::time::Duration::from_nanos((frame + 1) * self.period_ns);
        match due.checked_sub(self.started.elapsed()) {
            Some(wait) => std::thread::sleep(wait),
            // The frame took longer than its slot: a real camera would have
            // dropped the next one.
            None => self.late_frames += 1,
        }
    }
}

pub fn run(args: RecordArgs) -> anyhow::Result<ExitCode> {
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= MAX_RECORD_S) {
        anyhow::bail!("--duration must be a positive number of seconds, at most {MAX_RECORD_S} (an hour), got {}", args.duration);
    }
    let output = args.output.clone().unwrap_or_else(|| default_output(args.seed));
    let run = run_config(&args)?;
    let vision = run.vision.implementation;
    let period_ns = run.timing.frame_period_ns;
    let registry = registry();
    let frames = (args.duration * 1e9 / period_ns as f64).round() as u64;
    let mut game = sim_match(&registry, &run, frames)?;

    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    let meta = crate::pipeline::recording_meta(&run, &command_line, "record")
        .with("duration_s", args.duration.to_string())
        .with("recorded_at_utc", utc_timestamp());
    // SIGINT, SIGTERM and SIGHUP end the match after the current frame; the file is
    // then finished as usual. A second signal exits at once. Installed before
    // the file exists, so a signal sent once the file is there finds it.
    let stop = stop_on_ending_signals()?;
    let mut disk = super::output::DiskGuard::new(&output, args.disk)?;
    // Every file the command line names is an input (the strategy,
    // calibration, estimator and world files): see `output`.
    let out = super::output::Output::recording(&output, &[], args.force)?;
    let writer = LogWriter::create(out.partial(), &meta, WriterOptions::default())?;
    disk.watch(out.partial());
    let mut sink = LogSink::new(writer, crate::pipeline::camera_mapping(&run), run.field);
    sink.attach_viewers(super::sink::Viewers {
        rerun: args.viewers.rerun,
        target: &args.viewers.rerun_target,
        id: format!("mi20-record-seed{}-{}", args.seed, file_stamp()),
        output: &output,
        inputs: &[],
        force: args.force,
        run: &run,
        foxglove: args.viewers.foxglove,
        command: "mi20 record",
    })?;
    let progress = progress_bar(frames);
    let mut pacer = Pacer::start(period_ns);
    let mut interrupted = false;
    let mut disk_low = None;
    let mut frames_run = 0;
    for frame in 0..frames {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        game.step(frame, &mut sink).with_context(|| format!("recording {} (what was recorded is in {})", output.display(), out.partial().display()))?;
        frames_run += 1;
        if sink.match_ended {
            break;
        }
        disk_low = disk.check(frame * period_ns);
        if disk_low.is_some() {
            break;
        }
        if let Some(bar) = &progress {
            bar.set_position(frame + 1);
            bar.set_message(format!("{}:{}", sink.score.home, sink.score.away));
        }
        if args.crash_at_s.is_some_and(|t| (frame * period_ns) as f64 * 1e-9 >= t) {
            // Fault injection: die as a crash would, with no chance to finish.
            let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGKILL);
        }
        if args.realtime {
            pacer.wait(frame);
        }
    }
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    sink.end_display().with_context(|| format!("finishing {}", out.partial().display()))?;
    let (shown, shown_on) = (sink.display_counts.values().sum::<u64>(), sink.display_counts.len());
    let messages = sink.writer.messages_written() - shown;
    let channels = sink.channels();
    let rerun = sink.rerun.take();
    let score = sink.score;
    let foxglove = sink.finish().with_context(|| format!("finishing {}", out.partial().display()))?;
    let output = out.commit()?;

    let seconds = frames_run as f64 * period_ns as f64 * 1e-9;
    if interrupted {
        say!("interrupted after {seconds:.2} s; the log is finished and valid");
    }
    if let Some(why) = &disk_low {
        eprintln!("error: stopped after {seconds:.2} s of the {:.2} asked: {why}; the log is finished and valid", args.duration);
    }
    say!("match:    {seconds:.2} s, {frames_run} frames, seed {}, vision {vision}", args.seed);
    say!("score:    home {} - {} away", score.home, score.away);
    say!("messages: {messages} on {channels} channels, and {shown} on {shown_on} display channels for Foxglove");
    if args.realtime {
        say!("paced:    {} of {frames_run} frames finished after their {:.1} ms slot", pacer.late_frames, period_ns as f64 * 1e-6);
    }
    say!("written:  {}", output.display());
    if let Some(rerun) = rerun {
        rerun.finish()?;
    }
    if let Some(f) = foxglove {
        f.finish()?;
    }
    say!();
    if frames_run == 0 {
        // Stopped before the first frame: a valid, empty log, and no match to describe.
        say!("no frames were played, so there are no statistics");
        return Ok(ExitCode::SUCCESS);
    }
    let stats = super::stats::of_file(&output)?;
    super::stats::print_one(&mut std::io::stdout(), "statistics", &stats)?;
    // A match cut short by the disk is not the match asked for.
    Ok(if disk_low.is_some() { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

/// The match `run` describes: a world of ours, or another simulator's
/// through the FIRASim protocol, whose sockets open here at the edge.
fn sim_match(registry: &crate::pipeline::Registry, run: &RunConfig, frames: u64) -> anyhow::Result<SimMatch> {
    Ok(match &run.world {
        crate::config::WorldSetup::Firasim { firasim, .. } => {
            let transport = crate::edge::firasim::UdpTransport::open(firasim).map_err(anyhow::Error::msg)?;
            SimMatch::in_world(registry, run, crate::pipeline::firasim_world(run, Box::new(transport))?, 0, frames)?
        }
        _ => SimMatch::new(registry, run, frames)?,
    })
}

/// The run configuration of `mi20 record`, built from its options in one
/// place; every option is checked here, before anything runs.
pub fn run_config(args: &RecordArgs) -> anyhow::Result<RunConfig> {
    let (width, height) = parse_resolution(&args.resolution)?;
    if let Some(ms) = args.dead_time_ms
        && !(ms.is_finite() && (0.0..=2000.0).contains(&ms))
    {
        anyhow::bail!("--dead-time-ms must be 0 to 2000, got {ms}");
    }
    if !(args.camera_fps.is_finite() && (5.0..=240.0).contains(&args.camera_fps)) {
        anyhow::bail!("--camera-fps must be between 5 and 240, got {}", args.camera_fps);
    }
    let jpeg_quality = args.jpeg_quality.unwrap_or(DEFAULT_JPEG_QUALITY);
    if !(1..=100).contains(&jpeg_quality) {
        anyhow::bail!("--jpeg-quality must be between 1 and 100, got {jpeg_quality}");
    }
    if !(args.half_s.is_finite() && args.half_s > 0.0 && args.half_s <= MAX_RECORD_S) {
        anyhow::bail!("--half-s must be a positive number of seconds, at most {MAX_RECORD_S}, got {}", args.half_s);
    }
    if !(args.camera_height_mm == 0.0 || (args.camera_height_mm.is_finite() && (500.0..=20000.0).contains(&args.camera_height_mm))) {
        anyhow::bail!("--camera-height-mm must be 0 (no parallax) or 500 to 20000 mm, got {}", args.camera_height_mm);
    }
    if !(args.noise.is_finite() && (0.0..=64.0).contains(&args.noise)) {
        anyhow::bail!("--noise must be between 0 and 64 grey levels, got {}", args.noise);
    }
    let codec = args.codec.codec(super::CameraCodec::H264, args.jpeg_quality.is_some())?;
    let h264 = args.codec.h264(codec, args.camera_fps, (width, height))?;
    let camera = (!args.no_images).then(|| CameraConfig {
        width_px: width,
        height_px: height,
        noise_sigma: args.noise,
        lens_k1: args.lens_k1,
        motion_blur_ms: args.motion_blur_ms,
        latency_ms: args.camera_latency_ms,
        height_mm: args.camera_height_mm,
        h264,
        ..CameraConfig::default()
    });
    let request = MatchRequest {
        seed: args.seed,
        world: args.world,
        home: super::strategy("--home", &args.home)?,
        away: super::strategy("--away", &args.away)?,
        camera,
        jpeg_quality,
        firasim_addrs: (args.firasim_vision.clone(), args.firasim_command.clone()),
        half_s: args.half_s,
        vision: args.vision,
        calibration: args.calibration.as_deref().map(TextFile::read).transpose()?,
        estimator: args.estimator,
        estimator_config: estimator_config(args.estimator_config.as_deref())?,
        camera_fps: args.camera_fps,
        dead_time_ms: args.dead_time_ms,
        field: args.field.choice()?,
        world_file: world_file(args.world_file.as_deref())?,
    };
    Ok(RunConfig::for_match(&request, "the command line")?)
}

/// The `[physics]` table of a world file, as `mi20 calibrate world`
/// writes it, each setting within the range a world can play.
pub fn world_file(path: Option<&std::path::Path>) -> anyhow::Result<Option<(String, crate::sim::calibrate::WorldFit)>> {
    let Some(path) = path else { return Ok(None) };
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let table: toml::Table = toml::from_str(&text).with_context(|| format!("{}: not TOML", path.display()))?;
    let section = table.get("physics").cloned().ok_or_else(|| anyhow::anyhow!("{}: has no [physics] table (mi20 calibrate world writes one)", path.display()))?;
    let fit: crate::sim::calibrate::WorldFit = section.try_into().with_context(|| format!("{}: [physics]", path.display()))?;
    fit.check().map_err(|e| anyhow::anyhow!("{}: [physics] {e}", path.display()))?;
    Ok(Some((path.display().to_string(), fit)))
}

/// The `[estimator]` table of a configuration file, as `mi20 calibrate
/// dead-time --write-config` writes it.
pub fn estimator_config(path: Option<&std::path::Path>) -> anyhow::Result<Option<EstimatorConfig>> {
    let Some(path) = path else { return Ok(None) };
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let table: toml::Table = toml::from_str(&text).with_context(|| format!("{}: not TOML", path.display()))?;
    let section = table.get("estimator").cloned().ok_or_else(|| anyhow::anyhow!("{}: has no [estimator] table", path.display()))?;
    let cfg: EstimatorConfig = section.try_into().with_context(|| format!("{}: [estimator]", path.display()))?;
    Ok(Some(cfg))
}

fn parse_resolution(text: &str) -> anyhow::Result<(u32, u32)> {
    let parsed = text.split_once('x').and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)));
    match parsed {
        Some((w, h)) if (160..=4096).contains(&w) && (120..=4096).contains(&h) => Ok((w, h)),
        _ => anyhow::bail!("--resolution must be WIDTHxHEIGHT between 160x120 and 4096x4096, got {text:?}"),
    }
}

fn default_output(seed: u64) -> PathBuf {
    PathBuf::from("logs").join(format!("match-{}-seed{seed}.mcap", file_stamp()))
}

/// Now in UTC as `YYYYMMDD-HHMMSS`, for file names.
pub fn file_stamp() -> String {
    utc_timestamp().replace([':', '-'], "").replace('T', "-").trim_end_matches('Z').to_owned()
}

/// Now, in nanoseconds since 1970 UTC. Only the edge reads the clock.
pub fn now_utc_ns() -> u64 {
    #[allow(clippy::disallowed_methods)]
    let since = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH);
    since.map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Now, in UTC, as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_timestamp() -> String {
    crate::log::time::utc_string_to_the_second(now_utc_ns())
}
