//! `mi20 import video`: footage into a log.

use std::process::ExitCode;

use opencv::prelude::*;

use crate::edge::camera::Camera;
use crate::log::{LogWriter, WriterOptions};
use crate::msg::v1::CameraFrame;
use crate::msg::Msg;
use crate::sim::camera::SyntheticCamera;
use crate::runtime::Ctx;

use super::args_prelude::*;

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// A video file, a stream URL, a camera device number or a directory of pictures.
    #[command(after_help = "Examples:\n  mi20 import video match.mp4 -o logs/match.mcap\n  mi20 import video frames/ --fps 33 --calibration hall.toml -o logs/hall.mcap\n  mi20 replay logs/match.mcap --from vision -o replayed.mcap")]
    Video(ImportVideoArgs),
}

#[derive(Debug, Args)]
pub struct ImportVideoArgs {
    /// The footage.
    pub source: String,
    /// Vision calibration to store with the log, for replays through vision.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Frame rate when the source does not declare one (pictures) [default: 33.33].
    #[arg(long)]
    pub fps: Option<f64>,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<u64>,
    /// When the footage began, as RFC 3339 (2026-12-16T15:13:47Z or with an offset) [default: from
    /// the files' modification times, else now]. The log holds UTC times from it.
    #[arg(long, value_name = "TIME")]
    pub start: Option<String>,
    #[command(flatten)]
    pub field: FieldArg,
    /// The log to write.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub codec: CodecArgs,
    #[command(flatten)]
    pub disk: DiskArgs,
    #[command(flatten)]
    pub force: ForceArg,
}


pub fn video(args: ImportVideoArgs) -> anyhow::Result<ExitCode> {
    let mut camera = Camera::open(&args.source)?;
    let fps = args.fps.or(camera.fps()).unwrap_or(1e9 / crate::field::FRAME_PERIOD_NS as f64);
    if !(fps.is_finite() && (5.0..=240.0).contains(&fps)) {
        anyhow::bail!("--fps must be between 5 and 240, got {fps}");
    }
    // What a replay --from vision runs downstream.
    let mut run = super::live::camera_run_config(
        &args.source,
        std::time::Duration::from_secs_f64(1.0 / fps),
        "one-three-rotational",
        args.calibration.as_deref(),
        None,
        &args.field,
    )?;
    let mut encoder = super::live::footage_codec(&mut run, &args.codec, fps)?;
    // The log holds UTC times from the footage's start.
    let (start_ns, start_from) = match &args.start {
        Some(text) => (crate::log::time::parse_utc(text).map_err(|e| anyhow::anyhow!("--start: {e}"))?, "--start".to_owned()),
        None => camera.recorded_start_utc_ns(fps).unwrap_or_else(|| (super::record::now_utc_ns(), "the clock (a device or stream)".to_owned())),
    };
    let period_ns = run.timing.frame_period_ns;
    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    let meta = crate::pipeline::recording_meta(&run, &command_line, "import")
        .with("source", args.source.clone())
        .with("fps", format!("{fps}"))
        .with(crate::log::MATCH_START_KEY, start_ns.to_string())
        .with("match_start_utc", crate::log::time::utc_string(start_ns))
        .with("match_start_from", start_from.clone());
    let source = std::path::Path::new(&args.source);
    let inputs: Vec<&std::path::Path> = [source].into_iter().chain(args.calibration.as_deref()).collect();
    let mut disk = super::output::DiskGuard::new(&args.output, args.disk)?;
    let out = super::output::Output::create(&args.output, &inputs, args.force)?;
    let mut writer = LogWriter::create(out.partial(), &meta, WriterOptions::default())?;
    disk.watch(out.partial());
    let mut frames = 0u64;
    let mut size = None;
    let mut disk_low = None;
    while args.max_frames.is_none_or(|m| frames < m) {
        disk_low = disk.check(frames * period_ns);
        if disk_low.is_some() {
            break;
        }
        let Some(image) = camera.read()? else { break };
        let (w, h) = (image.cols() as u32, image.rows() as u32);
        if let Some((w0, h0)) = size.filter(|&s| s != (w, h)) {
            anyhow::bail!("{}: the picture is {w}x{h}, earlier frames were {w0}x{h0}; a log holds one image size", camera.frame_source(frames));
        }
        size = Some((w, h));
        let ctx = Ctx::new(frames, frames * period_ns);
        let t = ctx.log_time_ns;
        let image_msg = SyntheticCamera::encoded_frame(&image, t, encoder.as_mut(), 92)?;
        let frame = CameraFrame { header: ctx.header(), width_px: w, height_px: h, source: args.source.clone(), dropped_frames: 0, capture_latency_ns: 0 };
        writer.write(t, &image_msg)?;
        writer.write(t, &Msg::CameraFrame(frame))?;
        frames += 1;
    }
    writer.finish()?;
    if frames == 0 {
        anyhow::bail!("{}: the source gave no frames", args.source);
    }
    out.commit()?;
    let (w, h) = size.unwrap_or((0, 0));
    say!("imported {frames} frames ({w}x{h}) at {fps:.2} fps from {}", args.source);
    say!("started {} (from {start_from})", crate::log::time::utc_string(start_ns));
    say!("written: {}", args.output.display());
    if let Some(why) = disk_low {
        eprintln!("error: stopped after {frames} frames: {why}; the log holds them and is finished and valid");
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
