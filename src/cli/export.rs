//! `mi20 export video`: a log's camera channel as a video file through
//! OpenCV's VideoWriter, or, for a log without images, a top view drawn by
//! the synthetic camera from the truth (or from vision's snapshots), with
//! vision's snapshot drawn over it on request.

use std::process::ExitCode;

use anyhow::Context as _;
use opencv::core::{Mat, Point, Scalar, Size};
use opencv::imgproc::{self, LINE_AA};
use opencv::prelude::*;
use opencv::videoio::VideoWriter;

use crate::config::RunConfig;
use crate::log::{Filter, LogFile, METADATA_NAME};
use crate::msg::v1::{Point2, Pose2, SimTruth, Snapshot, Team, TruthBall, TruthRobot};
use crate::msg::{Msg, Topic};
use crate::sim::camera::{CameraConfig, SyntheticCamera};
use crate::camera::geometry::{FieldCalibration, Mapping};

use super::args_prelude::*;

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// The camera channel as a video (or a drawn top view when the log has
    /// no images), at the log's frame rate, optionally with what vision saw.
    #[command(after_help = "Examples:\n  mi20 export video logs/demo-seed7.mcap -o demo.mp4 --overlay\n  mi20 export video logs/headless.mcap -o top.avi")]
    Video(VideoArgs),
}

#[derive(Debug, Args)]
pub struct VideoArgs {
    /// The log to show.
    pub log: PathBuf,
    /// Draw vision's snapshot over each frame: our robots with id and
    /// heading, the opponents, the ball, and the match time.
    #[arg(long)]
    pub overlay: bool,
    /// The video to write: .mp4 (MPEG-4 part 2) or .avi (Motion JPEG); or, for a log of H.264
    /// frames, .h264: its stream as it is, not encoded again (an Annex B file that ffmpeg, VLC
    /// and OpenCV play).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}


/// One frame's messages.
#[derive(Default)]
struct Frame {
    t_ns: u64,
    image: Option<Vec<u8>>,
    /// An H.264 frame: decoded in stream order.
    video: Option<Vec<u8>>,
    snapshot: Option<Snapshot>,
    truth: Option<SimTruth>,
}

/// What draws the frames of a log without images: the synthetic camera,
/// noiseless, with the tops its vision file describes, on MiroSot's field
/// only. `None` for a log with images.
fn top_view_painter(origin: &str, meta: &std::collections::BTreeMap<String, String>, run: Option<&RunConfig>, images: bool) -> anyhow::Result<Option<SyntheticCamera>> {
    let tops = run
        .and_then(|r| r.vision.calibration.as_ref())
        .and_then(|f| crate::vision::calibration::VisionCalibration::parse(&f.origin, &f.text).ok())
        .and_then(|c| c.tops);
    let (field, _) = crate::stats::files::definitions(origin, meta)?;
    if !images && field != crate::field::FieldGeometry::MIROSOT {
        // The synthetic camera paints a MiroSot hall; another league's
        // field would put robots off its picture without a word.
        anyhow::bail!(
            "{origin}: states a {:.0} x {:.0} mm field, and the top view `export video` draws for a log without images \
             is MiroSot's 2200 x 1800 mm hall; use `mi20 view` or `mi20 report`, which draw the log's field",
            field.length_mm,
            field.width_mm
        );
    }
    if images {
        return Ok(None);
    }
    let cfg = CameraConfig { noise_sigma: 0.0, vignetting: 0.0, gradient: 0.0, ..CameraConfig::default() };
    Ok(Some(SyntheticCamera::with_tops(cfg, tops.unwrap_or_default())?))
}

pub fn video(args: VideoArgs) -> anyhow::Result<ExitCode> {
    let fourcc = match args.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("mp4") => VideoWriter::fourcc('m', 'p', '4', 'v')?,
        Some("avi") => VideoWriter::fourcc('M', 'J', 'P', 'G')?,
        Some("h264") => return remux_h264(&args),
        _ => anyhow::bail!("{}: name an .mp4 (MPEG-4), .avi (Motion JPEG) or .h264 (a log's H.264 stream as it is) file", args.output.display()),
    };
    let origin = args.log.display().to_string();
    let log = LogFile::open(&args.log)?;
    let report = log.scan(|_| Ok(()))?;
    super::readable(&log, &report)?;
    let meta = report.metadata.get(METADATA_NAME).cloned().unwrap_or_default();
    let run = RunConfig::from_metadata(&origin, &meta).ok();
    let period_ns = run.as_ref().map_or(crate::field::FRAME_PERIOD_NS, |r| r.timing.frame_period_ns).max(1);
    let fps = 1e9 / period_ns as f64;
    let has = |topic: Topic| report.channels.values().any(|c| c.topic == topic.name());
    let images = has(Topic::CameraImage) || has(Topic::CameraVideo);
    if !images && !has(Topic::SimTruth) && !has(Topic::VisionSnapshot) {
        anyhow::bail!("{origin}: holds neither /camera/image nor /camera/video nor /sim/truth nor /vision/snapshot: there is nothing to show");
    }
    let mut h264 = crate::camera::h264::H264Decoder::new()?;
    let painter = top_view_painter(&origin, &meta, run.as_ref(), images)?;
    let camera_mapping = run.as_ref().and_then(crate::pipeline::camera_mapping);
    let inputs = [args.log.as_path()];
    let out = super::output::Output::create(&args.output, &inputs, args.force)?;
    let mut writer: Option<(VideoWriter, (i32, i32), Mapping)> = None;
    let mut written = 0u64;
    let mut write = |frame: Frame| -> anyhow::Result<()> {
        let Some(picture) = picture_of(&frame, painter.as_ref(), &mut h264, &origin)? else { return Ok(()) };
        let size = (picture.cols(), picture.rows());
        if writer.is_none() {
            let w = VideoWriter::new(out.partial().display().to_string().as_str(), fourcc, fps, Size::new(size.0, size.1), true)?;
            if !w.is_opened()? {
                anyhow::bail!("{}: OpenCV cannot write this video (no encoder for it in this OpenCV build?)", args.output.display());
            }
            let mapping = match &painter {
                Some(p) => p.field().mapping()?,
                None => camera_mapping.clone().map_or_else(|| FieldCalibration::default_for(size.0 as u32, size.1 as u32).mapping(), Ok)?,
            };
            writer = Some((w, size, mapping));
        }
        let Some((w, first, mapping)) = writer.as_mut() else { return Ok(()) };
        if size != *first {
            anyhow::bail!("{origin}: the image at {:.3} s is {}x{}, earlier ones {}x{}; a video holds one size", frame.t_ns as f64 * 1e-9, size.0, size.1, first.0, first.1);
        }
        let mut picture = picture;
        if args.overlay {
            draw_overlay(&mut picture, frame.snapshot.as_ref(), mapping, frame.t_ns)?;
        }
        w.write(&picture)?;
        written += 1;
        Ok(())
    };
    let filter = Filter::topics(&[Topic::CameraImage, Topic::CameraVideo, Topic::VisionSnapshot, Topic::SimTruth]);
    let mut pending: Option<Frame> = None;
    for m in log.stream(&filter) {
        let m = m.with_context(|| origin.clone())?;
        if pending.as_ref().is_some_and(|f| f.t_ns != m.log_time_ns)
            && let Some(f) = pending.take()
        {
            write(f)?;
        }
        let f = pending.get_or_insert_with(|| Frame { t_ns: m.log_time_ns, ..Frame::default() });
        match m.msg {
            Msg::CompressedImage(i) => f.image = Some(i.data),
            Msg::CompressedVideo(v) => f.video = Some(v.data),
            Msg::Snapshot(s) => f.snapshot = Some(s),
            Msg::SimTruth(t) => f.truth = Some(t),
            _ => {}
        }
    }
    if let Some(f) = pending.take() {
        write(f)?;
    }
    let Some((mut w, size, _)) = writer else {
        anyhow::bail!("{origin}: no frame to show");
    };
    w.release()?;
    out.commit()?;
    say!(
        "written:  {} frames of {}x{} at {fps:.1} fps ({}{}) to {}",
        written,
        size.0,
        size.1,
        if images { "the camera" } else { "a drawn top view" },
        if args.overlay { ", with vision's snapshot" } else { "" },
        args.output.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The picture of one frame: its image (JPEG, or H.264 decoded in stream
/// order), else the top view drawn from its truth or snapshot; `None` for a
/// frame with nothing to show.
fn picture_of(frame: &Frame, painter: Option<&SyntheticCamera>, h264: &mut crate::camera::h264::H264Decoder, origin: &str) -> anyhow::Result<Option<Mat>> {
    let at = || format!("{origin}: the image at {:.3} s", frame.t_ns as f64 * 1e-9);
    Ok(match (&frame.image, &frame.video, painter) {
        (Some(bytes), _, _) => Some(crate::camera::image::decode_image(bytes).with_context(at)?),
        (None, Some(bytes), _) => match h264.decode(bytes) {
            Ok(picture) => picture,
            // Frames before the stream's first keyframe show nothing.
            Err(_) if !crate::camera::h264::is_keyframe(bytes) => None,
            Err(e) => return Err(anyhow::Error::new(e).context(at())),
        },
        (None, None, Some(p)) => match frame.truth.clone().or_else(|| frame.snapshot.as_ref().map(truth_of_snapshot)) {
            Some(t) => Some(p.render(&t, 0)?),
            None => None,
        },
        // A log with images: a frame without one is not shown.
        (None, None, None) => None,
    })
}

/// `export video LOG -o F.h264`: the log's H.264 stream as it is, frame
/// after frame, not encoded again.
fn remux_h264(args: &VideoArgs) -> anyhow::Result<ExitCode> {
    use std::io::Write as _;
    let origin = args.log.display().to_string();
    if args.overlay {
        anyhow::bail!("{}: an .h264 file is the stream as it was recorded, with nothing drawn over it: name an .mp4 or .avi for --overlay", args.output.display());
    }
    let log = LogFile::open(&args.log)?;
    let out = super::output::Output::create(&args.output, &[args.log.as_path()], args.force)?;
    let file = std::fs::File::create(out.partial()).with_context(|| format!("{}: cannot create", out.partial().display()))?;
    let mut file = std::io::BufWriter::new(file);
    let (mut frames, mut keyframes) = (0u64, 0u64);
    let filter = Filter::topics(&[Topic::CameraVideo]);
    let mut stream = log.stream(&filter);
    for m in stream.by_ref() {
        let m = m.with_context(|| origin.clone())?;
        if let Msg::CompressedVideo(v) = m.msg {
            // A stream starts at a keyframe, so every frame of it plays.
            if frames == 0 && !crate::camera::h264::is_keyframe(&v.data) {
                continue;
            }
            keyframes += u64::from(crate::camera::h264::is_keyframe(&v.data));
            file.write_all(&v.data).with_context(|| format!("{}: cannot write", out.partial().display()))?;
            frames += 1;
        }
    }
    let report = stream.finish()?;
    super::readable(&log, &report)?;
    if frames == 0 {
        anyhow::bail!("{origin}: holds no H.264 frames (/camera/video) to write as they are; name an .mp4 or .avi to encode its frames");
    }
    file.into_inner().map_err(|e| anyhow::anyhow!("{}: cannot write: {}", out.partial().display(), e.error()))?.sync_all()?;
    out.commit()?;
    say!("written:  {frames} H.264 frames ({keyframes} keyframes), the log's stream as it is, to {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// A world to draw from vision's snapshot: our robots as seen, the
/// opponents facing +x, the ball.
fn truth_of_snapshot(s: &Snapshot) -> SimTruth {
    let mut robots: Vec<TruthRobot> = s
        .robots
        .iter()
        .filter(|r| r.seen)
        .filter_map(|r| r.pose.map(|p| TruthRobot { team: Team::Home as i32, robot_id: r.robot_id, pose: Some(p), ..Default::default() }))
        .collect();
    for (i, o) in s.opponents.iter().enumerate() {
        if let Some(p) = o.position {
            robots.push(TruthRobot { team: Team::Away as i32, robot_id: i as u32, pose: Some(Pose2 { x_mm: p.x_mm, y_mm: p.y_mm, theta_rad: 0.0 }), ..Default::default() });
        }
    }
    let ball = s.ball.as_ref().filter(|b| b.seen).and_then(|b| b.position).map(|p| TruthBall { position: Some(Point2 { x_mm: p.x_mm, y_mm: p.y_mm }), velocity: None });
    SimTruth { header: s.header, robots, ball, dead_time_s: 0.0 }
}

/// Vision's snapshot over a frame, as the debug image draws it, and the
/// match time.
fn draw_overlay(img: &mut Mat, snapshot: Option<&Snapshot>, mapping: &Mapping, t_ns: u64) -> anyhow::Result<()> {
    if let Some(s) = snapshot {
        crate::vision::debug::draw_snapshot(img, s, mapping)?;
    }
    let label = format!("{:.2} s", t_ns as f64 * 1e-9);
    imgproc::put_text(img, &label, Point::new(8, 18), imgproc::FONT_HERSHEY_SIMPLEX, 0.5, Scalar::all(255.0), 1, LINE_AA, false)?;
    Ok(())
}
