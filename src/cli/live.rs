//! `mi20 live`: the whole pipeline on real hardware. The camera and the
//! radio are the edges; the stages in between are the ones replays use.

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;

use super::record::{estimator_config, file_stamp, now_utc_ns};
use super::sink::LogSink;
use crate::config::{RunConfig, TextFile};
use crate::edge::camera::Camera;
use crate::edge::serial::{RadioLink, SerialConfig};
use crate::log::{LogWriter, WriterOptions};
use crate::msg::v1::CameraFrame;
use crate::msg::Msg;
use crate::pipeline::{camera_pipeline, registry};
use crate::radio::packet;
use crate::sim::camera::SyntheticCamera;
use crate::runtime::{Ctx, Runner, Sink};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct LiveArgs {
    /// Camera device number, stream URL, video file or directory of pictures.
    #[arg(long)]
    pub camera: String,
    /// Serial port of the radio transmitter.
    #[arg(long)]
    pub serial: String,
    /// The serial port's speed, bits a second.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Our strategy: a built-in name or a TOML file.
    #[arg(long, default_value = "one-three-rotational")]
    pub strategy: String,
    /// Vision calibration (colours, field corners, our colour).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Estimator configuration, as `mi20 calibrate dead-time --write-config` writes it.
    #[arg(long)]
    pub estimator_config: Option<PathBuf>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output log [default: logs/live-<date>-<time>.mcap].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub viewers: LiveViewerArgs,
    /// With H.264, vision reads each frame as the camera gave it; the log holds it encoded.
    #[command(flatten)]
    pub codec: CodecArgs,
    /// Once the disk is nearly full the recording is finished and kept, and the match goes on
    /// unrecorded: the robots are not halted for want of disk.
    #[command(flatten)]
    pub disk: DiskArgs,
    #[command(flatten)]
    pub force: ForceArg,
}


/// The live log: being written, or finished early because the disk was
/// nearly full (the match goes on, unrecorded).
enum Recording {
    Writing(Box<LogSink>, super::output::Output),
    Kept { at_frame: u64, why: String, path: PathBuf },
    /// Only while one turns into the other.
    Moving,
}

impl Recording {
    /// Finish the log now, at `frame`, for `why`, and keep it.
    fn stop(&mut self, frame: u64, why: String) -> anyhow::Result<()> {
        if !matches!(self, Recording::Writing(..)) {
            return Ok(());
        }
        if let Recording::Writing(log, out) = std::mem::replace(self, Recording::Moving) {
            let path = finish_recording(*log, out)?;
            eprintln!("warning: {why}: the recording is finished and kept in {}; the match goes on unrecorded (Ctrl-C halts the robots)", path.display());
            *self = Recording::Kept { at_frame: frame, why, path };
        }
        Ok(())
    }

    /// Finish the log if it is still being written: where it is, what it
    /// holds in words, and why it stopped early, if it did.
    fn finish(self) -> anyhow::Result<(PathBuf, String, Option<String>)> {
        match self {
            Recording::Writing(log, out) => {
                let messages = log.writer.messages_written();
                Ok((finish_recording(*log, out)?, format!("{messages} messages recorded"), None))
            }
            Recording::Kept { at_frame, why, path } => {
                Ok((path, format!("recorded up to frame {at_frame}"), Some(format!("the recording stopped at frame {at_frame}: {why}"))))
            }
            Recording::Moving => anyhow::bail!("the recording was lost while it was being finished"),
        }
    }
}

/// Writes the log and hands every radio packet to the serial link.
struct LiveSink<'a> {
    recording: Recording,
    /// With `--camera-codec h264`: the raw frames vision read are encoded
    /// here on their way into the log.
    h264: Option<crate::camera::h264::H264Encoder>,
    link: &'a RadioLink,
    /// The clock the log times count from.
    started: std::time::Instant,
}

impl Sink for LiveSink<'_> {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), crate::runtime::SinkError> {
        if let Msg::RadioPacket(p) = msg
            && let Ok(decoded) = packet::decode(&p.payload)
        {
            self.link.send(decoded);
        }
        // The commands are logged when they leave for the radio, not at
        // their frame's time (their header keeps the frame): the control
        // history then says when each command really went out, which is what
        // `mi20 calibrate dead-time` measures the lag from.
        let log_time_ns = match msg {
            Msg::Velocities(_) | Msg::RadioPacket(_) => log_time_ns.max(self.started.elapsed().as_nanos() as u64),
            _ => log_time_ns,
        };
        let Recording::Writing(log, _) = &mut self.recording else { return Ok(()) };
        if let (Msg::RawImage(raw), Some(encoder)) = (msg, &mut self.h264) {
            let encoded = crate::camera::image::raw_to_mat(raw)
                .and_then(|picture| encoder.encode(&picture))
                .map_err(crate::runtime::SinkError::new)?;
            return log.emit(prefix, log_time_ns, &Msg::CompressedVideo(crate::msg::h264_frame(log_time_ns, encoded.data)));
        }
        log.emit(prefix, log_time_ns, msg)
    }
}

/// One camera frame through the pipeline. A stage that panics ends the
/// match like any error: the robots are halted and the recording finished.
fn step_frame(runner: &mut Runner, ctx: &Ctx, image: &opencv::core::Mat, camera: &str, sink: &mut LiveSink) -> anyhow::Result<()> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> anyhow::Result<()> {
        // With H.264 vision reads the frame raw (the sink encodes it for
        // the log), so live vision does not depend on the codec.
        let picture = match sink.h264 {
            Some(_) => Msg::RawImage(crate::camera::image::mat_to_raw(image, ctx.log_time_ns)?),
            None => Msg::CompressedImage(crate::msg::jpeg_image(ctx.log_time_ns, SyntheticCamera::encode_jpeg(image, 90)?)),
        };
        let (w, h) = (opencv::prelude::MatTraitConst::cols(image) as u32, opencv::prelude::MatTraitConst::rows(image) as u32);
        let recorded = [
            picture,
            Msg::CameraFrame(CameraFrame { header: ctx.header(), width_px: w, height_px: h, source: camera.to_owned(), dropped_frames: 0, capture_latency_ns: 0 }),
        ];
        runner.step(ctx, &recorded, sink)?;
        Ok(())
    }))
    .unwrap_or_else(|panic| {
        let what = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned());
        Err(anyhow::anyhow!("a stage panicked: {}", what.unwrap_or_default()))
    })
}

/// Finish the log and its viewers, and put the file in place.
fn finish_recording(mut log: LogSink, out: super::output::Output) -> anyhow::Result<PathBuf> {
    let rerun = log.rerun.take();
    let foxglove = log.finish().with_context(|| format!("finishing {}", out.partial().display()))?;
    let output = out.commit()?;
    if let Some(rerun) = rerun {
        rerun.finish()?;
    }
    if let Some(f) = foxglove {
        f.finish()?;
    }
    Ok(output)
}

/// The live log's description: the run, the devices, and the UTC instant
/// its log times count from (now).
fn live_meta(run: &RunConfig, args: &LiveArgs, command_line: &str) -> crate::log::RecordingMeta {
    let start_utc_ns = now_utc_ns();
    crate::pipeline::recording_meta(run, command_line, "live")
        .with("camera", args.camera.clone())
        .with("serial", args.serial.clone())
        .with(crate::log::MATCH_START_KEY, start_utc_ns.to_string())
        .with("match_start_utc", crate::log::time::utc_string(start_utc_ns))
}

pub fn run(args: LiveArgs) -> anyhow::Result<ExitCode> {
    if let Some(d) = args.duration {
        super::check_range("--duration", d, 0.001, super::MAX_DURATION_S, " s")?;
    }
    super::check_range("--baud", f64::from(args.baud), super::BAUD_RANGE.0, super::BAUD_RANGE.1, "")?;
    let output = args.output.clone().unwrap_or_else(|| PathBuf::from("logs").join(format!("live-{}.mcap", file_stamp())));
    let mut disk = super::output::DiskGuard::new(&output, args.disk)?;
    // Both devices must be there before anything moves.
    let mut camera = Camera::open(&args.camera)?;
    let mut serial = SerialConfig::new(&args.serial);
    serial.baud = args.baud;
    let link = RadioLink::open(serial)?;
    // Ctrl-Z halts the robots before the process stops; a resume halts
    // them again before the next fresh frame's commands.
    let _resumes = super::suspend::halt_on_suspend(link.halter())?;
    let is_footage = std::path::Path::new(&args.camera).exists();
    let period = Duration::from_secs_f64(1.0 / camera.fps().unwrap_or(1e9 / crate::field::FRAME_PERIOD_NS as f64));

    let mut run = camera_run_config(&args.camera, period, &args.strategy, args.calibration.as_deref(), args.estimator_config.as_deref(), &super::FieldArg::default())?;
    let h264 = footage_codec(&mut run, &args.codec, 1.0 / period.as_secs_f64())?;
    let registry = registry();
    let mut runner = Runner::new(camera_pipeline(&registry, &run)?, "");

    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    // Log time 0 is this instant; the file holds UTC times from it.
    #[allow(clippy::disallowed_methods)] // live: log time is the wall clock since the start
    let started = std::time::Instant::now();
    let meta = live_meta(&run, &args, &command_line);
    let stop = Arc::new(AtomicBool::new(false));
    for signal in super::ENDING_SIGNALS {
        signal_hook::flag::register(signal, stop.clone()).context("installing the signal handler")?;
    }
    // Every file the command line names is an input (the camera's footage,
    // the strategy, calibration and estimator files): see `output`.
    let out = super::output::Output::recording(&output, &[], args.force)?;
    let writer = LogWriter::create(out.partial(), &meta, WriterOptions::default())?;
    disk.watch(out.partial());
    let mut log = LogSink::new(writer, crate::pipeline::camera_mapping(&run), run.field);
    log.attach_viewers(super::sink::Viewers {
        rerun: args.viewers.rerun,
        target: &args.viewers.rerun_target,
        id: format!("mi20-live-{}", file_stamp()),
        output: &output,
        inputs: &[],
        force: args.force,
        run: &run,
        foxglove: args.viewers.foxglove,
        command: "mi20 live",
    })?;
    if std::io::stderr().is_terminal() {
        eprintln!("live: camera {} -> radio {}; Ctrl-C halts the robots", args.camera, args.serial);
    }

    let mut sink = LiveSink { recording: Recording::Writing(Box::new(log), out), h264, link: &link, started };
    let mut frame = 0u64;
    let outcome: anyhow::Result<String> = loop {
        if stop.load(Ordering::Relaxed) {
            break Ok("interrupted".to_owned());
        }
        if args.duration.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
            break Ok("duration reached".to_owned());
        }
        let image = match camera.read() {
            Ok(Some(image)) => image,
            Ok(None) if is_footage => {
                break Ok(format!("the footage ended after {frame} frames"));
            }
            Ok(None) => {
                break Err(anyhow::anyhow!("camera {} lost at frame {frame}", args.camera));
            }
            Err(e) => {
                break Err(anyhow::anyhow!("{e}"));
            }
        };
        let ctx = Ctx::new(frame, started.elapsed().as_nanos() as u64);
        if let Err(e) = step_frame(&mut runner, &ctx, &image, &args.camera, &mut sink) {
            break Err(e.context(format!("frame {frame}")));
        }
        if let Some(e) = link.take_error() {
            eprintln!("warning: {e}");
        }
        if let Some(why) = disk.check(ctx.log_time_ns)
            && let Err(e) = sink.recording.stop(frame, why)
        {
            // The log could not be finished: end the match, robots halted.
            break Err(e.context("finishing the recording before the disk is full"));
        }
        frame += 1;
        if is_footage && let Some(wait) = (period * frame as u32).checked_sub(started.elapsed()) {
            // Footage plays at its own rate, as a camera would deliver it.
            std::thread::sleep(wait);
        }
    };
    // Whatever happened: stop the robots, then keep what was recorded.
    let (sent, errors) = (link.stats().packets_sent.load(Ordering::Relaxed), link.stats().write_errors.load(Ordering::Relaxed));
    let LiveSink { recording, .. } = sink;
    link.shutdown();
    let (output, recorded, cut_short) = recording.finish()?;
    say!("robots halted; {frame} frames, {sent} radio packets ({errors} write errors), {recorded} to {}", output.display());
    match outcome {
        Ok(why) => {
            say!("live ended: {why}");
            let Some(cut_short) = cut_short else { return Ok(ExitCode::SUCCESS) };
            eprintln!("error: {cut_short}, of {frame} frames played");
            Ok(ExitCode::FAILURE)
        }
        Err(e) => {
            eprintln!("error: {e:#}; the robots were halted and the recording is kept in {}", output.display());
            Ok(ExitCode::FAILURE)
        }
    }
}

/// `--camera-codec` for footage at `fps`: the H.264 settings into the
/// camera world's run configuration, and the encoder (`None`: JPEG).
/// `live` and `import` set theirs up here.
pub fn footage_codec(run: &mut RunConfig, codec: &CodecArgs, fps: f64) -> anyhow::Result<Option<crate::camera::h264::H264Encoder>> {
    let crate::config::WorldSetup::Camera { h264, .. } = &mut run.world else { return Ok(None) };
    // The frames' size is checked by the encoder at the first frame.
    *h264 = codec.h264(codec.codec(super::CameraCodec::Jpeg, false)?, fps, (2, 2))?;
    Ok(h264.map(crate::camera::h264::H264Encoder::new).transpose()?)
}

/// The run configuration of footage from `source` at one frame every
/// `period`: our strategy, the calibration and the estimator settings given,
/// the dead time the estimator file states (else 99 ms), on `field`
/// (MiroSot unless given). `mi20 live` and `mi20 import` build theirs here.
pub fn camera_run_config(
    source: &str,
    period: Duration,
    strategy: &str,
    calibration: Option<&std::path::Path>,
    estimator: Option<&std::path::Path>,
    field: &super::FieldArg,
) -> anyhow::Result<RunConfig> {
    let request = crate::config::FootageRequest {
        source: source.to_owned(),
        frame_period_ns: period.as_nanos() as u64,
        home: super::strategy("--strategy", strategy)?,
        calibration: calibration.map(TextFile::read).transpose()?,
        estimator_config: estimator_config(estimator)?,
        field: field.choice()?,
    };
    Ok(RunConfig::for_footage(&request, source)?)
}
