//! `mi20 import video`: footage into a log.

use std::process::ExitCode;

use anyhow::Context as _;
use opencv::prelude::*;

use super::ImportVideoArgs;
use crate::edge::camera::Camera;
use crate::log::{LogWriter, RecordingMeta, WriterOptions};
use crate::msg::v1::CameraFrame;
use crate::msg::Msg;
use crate::sim::camera::SyntheticCamera;
use crate::stage::Ctx;
use crate::vision::calibration::VisionCalibration;

pub fn video(args: ImportVideoArgs) -> anyhow::Result<ExitCode> {
    let calibration_toml = match &args.calibration {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
            // Refuse a broken calibration now rather than at replay time.
            VisionCalibration::parse(&path.display().to_string(), &text)?;
            Some(text)
        }
        None => None,
    };
    let mut camera = Camera::open(&args.source)?;
    let fps = args.fps.or(camera.fps()).unwrap_or(1e9 / crate::field::FRAME_PERIOD_NS as f64);
    if !(fps.is_finite() && fps > 0.0) {
        anyhow::bail!("--fps must be positive, got {fps}");
    }
    let period_ns = (1e9 / fps).round() as u64;
    // What a replay --from vision runs downstream.
    let pipeline = crate::pipeline::camera_implementations();
    let mut config = serde_json::json!({ "strategy": { "home": "one-three-rotational" } });
    if let Some(text) = &calibration_toml {
        config["vision"] = serde_json::json!({ "calibration_toml": text });
    }
    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    let meta = RecordingMeta::new(&command_line, 0, &config.to_string())
        .with("mode", "import")
        .with("source", args.source.clone())
        .with("fps", format!("{fps}"))
        .with("pipeline", serde_json::to_string(&pipeline)?);
    let mut writer = LogWriter::create(&args.output, &meta, WriterOptions::default())?;
    let mut frames = 0u64;
    let mut size = None;
    while args.max_frames.is_none_or(|m| frames < m) {
        let Some(image) = camera.read()? else { break };
        let (w, h) = (image.cols() as u32, image.rows() as u32);
        if size.is_some_and(|s| s != (w, h)) {
            anyhow::bail!("{}: frame {frames} is {w}x{h}, earlier frames were {:?}; a log holds one image size", args.source, size);
        }
        size = Some((w, h));
        let ctx = Ctx::new(frames, frames * period_ns);
        let data = SyntheticCamera::encode_jpeg(&image, 92)?;
        let t = ctx.log_time_ns;
        let image_msg = crate::msg::jpeg_image(t, data);
        let frame = CameraFrame { header: ctx.header(), width_px: w, height_px: h, source: args.source.clone(), dropped_frames: 0, capture_latency_ns: 0 };
        writer.write(t, &Msg::CompressedImage(image_msg))?;
        writer.write(t, &Msg::CameraFrame(frame))?;
        frames += 1;
    }
    writer.finish()?;
    if frames == 0 {
        anyhow::bail!("{}: the source gave no frames", args.source);
    }
    let (w, h) = size.unwrap_or((0, 0));
    println!("imported {frames} frames ({w}x{h}) at {fps:.2} fps from {}", args.source);
    println!("written: {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}
