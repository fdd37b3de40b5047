//! `mi20 vision`: run vision on one picture.

use std::process::ExitCode;

use anyhow::Context as _;
use opencv::prelude::*;
use serde_json::json;

use crate::runtime::Ctx;
use crate::vision::calibration::VisionCalibration;
use crate::camera::image::decode_image;
use crate::vision::{debug, Vision};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct VisionArgs {
    /// The picture (PNG, JPEG, anything OpenCV reads).
    pub image: PathBuf,
    /// Vision calibration (colours, field corners, our colour) [default: the synthetic camera's].
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Print one JSON object (with vision's health) instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Write the picture with what vision found drawn on it.
    #[arg(long)]
    pub debug_image: Option<PathBuf>,
    #[command(flatten)]
    pub force: ForceArg,
}


pub fn run(args: VisionArgs) -> anyhow::Result<ExitCode> {
    let name = args.image.display().to_string();
    let bytes = std::fs::read(&args.image).with_context(|| format!("{name}: cannot read"))?;
    let image = decode_image(&bytes).with_context(|| format!("{name}: not a picture OpenCV can read"))?;
    let (w, h) = (image.cols() as u32, image.rows() as u32);
    let calibration = match &args.calibration {
        Some(path) => {
            // Files are read here, at the edge; vision parses text.
            let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
            VisionCalibration::parse(&path.display().to_string(), &text)?
        }
        None => VisionCalibration::default(),
    };
    let vision = Vision::new(calibration.config_for(w, h)?)?;
    let seen = vision.process(&image, &Ctx::default()).with_context(|| format!("{name}: vision failed"))?;
    if let Some(out) = &args.debug_image {
        let drawn = debug::overlay(&image, &seen, vision.mapping())?;
        let inputs: Vec<&std::path::Path> = [args.image.as_path()].into_iter().chain(args.calibration.as_deref()).collect();
        super::output::write_picture(out, &inputs, args.force, &drawn, "the debug image")?;
    }
    let s = &seen.snapshot;
    if args.json {
        let v = json!({
            "image": name,
            "width_px": w,
            "height_px": h,
            "ball": s.ball.as_ref().and_then(|b| b.position).map(|p| json!({ "x_mm": p.x_mm, "y_mm": p.y_mm })),
            "robots": s.robots.iter().map(|r| match r.pose.filter(|_| r.seen) {
                Some(p) => json!({ "robot_id": r.robot_id, "seen": true, "x_mm": p.x_mm, "y_mm": p.y_mm, "theta_rad": p.theta_rad, "confidence": r.confidence }),
                None => json!({ "robot_id": r.robot_id, "seen": false }),
            }).collect::<Vec<_>>(),
            "opponents": s.opponents.iter().filter_map(|o| o.position).map(|p| json!({ "x_mm": p.x_mm, "y_mm": p.y_mm })).collect::<Vec<_>>(),
            "health": {
                "robots_seen": s.robots.iter().filter(|r| r.seen).count(),
                "robots_described": s.robots.len(),
                "opponents": s.opponents.len(),
                "opponents_expected": seen.expected_opponents,
                "ball_found": s.ball.as_ref().is_some_and(|b| b.seen),
                "rejected_blobs": seen.rejected,
            },
            "missing": seen.missing.iter().map(|m| json!({ "robot_id": m.robot_id, "reason": m.reason })).collect::<Vec<_>>(),
            "rejected_tops": seen.rejected_tops.iter().map(|t| json!({
                "team": t.team,
                "x_mm": t.position.map(|p| p.x_mm),
                "y_mm": t.position.map(|p| p.y_mm),
                "score": t.score,
                "reason": t.reason,
            })).collect::<Vec<_>>(),
            "blobs": seen.blobs.iter().map(|b| json!({ "class": b.class_name, "area_px": b.area_px, "centre_x_px": b.centre_x_px, "centre_y_px": b.centre_y_px })).collect::<Vec<_>>(),
        });
        say!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        say!("image:     {name} ({w}x{h})");
        match s.ball.as_ref().and_then(|b| b.position) {
            Some(p) => say!("ball:      ({:.1}, {:.1}) mm", p.x_mm, p.y_mm),
            None => say!("ball:      not seen"),
        }
        for r in &s.robots {
            match r.pose.filter(|_| r.seen) {
                Some(p) => say!(
                    "robot {}:   ({:.1}, {:.1}) mm, heading {:.1} deg, score {:.2}",
                    r.robot_id, p.x_mm, p.y_mm, p.theta_rad.to_degrees(), r.confidence
                ),
                None => {
                    let why = seen.missing.iter().find(|m| m.robot_id == r.robot_id).map_or("", |m| m.reason.as_str());
                    say!("robot {}:   not seen: {why}", r.robot_id);
                }
            }
        }
        say!("opponents: {} ({} expected)", s.opponents.len(), seen.expected_opponents);
        say!(
            "blobs:     {} (dropped: {} too small, {} too large, {} of unused classes)",
            seen.blobs.len(),
            seen.rejected.too_small,
            seen.rejected.too_large,
            seen.rejected.unused_class
        );
        for t in &seen.rejected_tops {
            let (x, y) = t.position.map_or((0.0, 0.0), |p| (p.x_mm, p.y_mm));
            say!("turned down: {} top at ({x:.0}, {y:.0}) mm, score {:.2}: {}", t.team, t.score, t.reason);
        }
        if let Some(out) = &args.debug_image {
            say!("drawn:     {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
