//! The debug overlay: what vision found, drawn on the image it read.

use opencv::core::{Mat, Point, Rect, Scalar};
use opencv::imgproc::{self, LINE_AA};
use opencv::prelude::*;

use super::geometry::Mapping;
use super::{Seen, VisionError};
use crate::msg::v1::ColourClass;

fn colour(c: i32) -> Scalar {
    match ColourClass::try_from(c).unwrap_or(ColourClass::Unspecified) {
        ColourClass::Ball => Scalar::new(0.0, 128.0, 255.0, 0.0),
        ColourClass::Yellow => Scalar::new(0.0, 255.0, 255.0, 0.0),
        ColourClass::Blue => Scalar::new(255.0, 128.0, 0.0, 0.0),
        ColourClass::Green => Scalar::new(0.0, 255.0, 0.0, 0.0),
        ColourClass::Pink => Scalar::new(255.0, 0.0, 255.0, 0.0),
        _ => Scalar::all(255.0),
    }
}

/// A copy of `image` with blob boxes, identified robots (centre, heading,
/// id) and the ball drawn on it.
pub fn overlay(image: &Mat, seen: &Seen, mapping: &Mapping) -> Result<Mat, VisionError> {
    let mut out = image.try_clone()?;
    for b in &seen.blobs {
        let r = Rect::new(b.min_x_px as i32 - 1, b.min_y_px as i32 - 1, (b.max_x_px - b.min_x_px) as i32 + 2, (b.max_y_px - b.min_y_px) as i32 + 2);
        imgproc::rectangle(&mut out, r, colour(b.colour), 1, imgproc::LINE_8, 0)?;
    }
    let white = Scalar::all(255.0);
    for r in seen.snapshot.robots.iter().filter(|r| r.seen) {
        let Some(p) = r.pose else { continue };
        let (u, v) = mapping.to_image(p.x_mm, p.y_mm);
        let (hu, hv) = mapping.to_image(p.x_mm + 60.0 * p.theta_rad.cos(), p.y_mm + 60.0 * p.theta_rad.sin());
        let c = Point::new(u.round() as i32, v.round() as i32);
        imgproc::circle(&mut out, c, 3, white, -1, LINE_AA, 0)?;
        imgproc::line(&mut out, c, Point::new(hu.round() as i32, hv.round() as i32), white, 1, LINE_AA, 0)?;
        imgproc::put_text(&mut out, &r.robot_id.to_string(), Point::new(c.x + 8, c.y - 8), imgproc::FONT_HERSHEY_SIMPLEX, 0.5, white, 1, LINE_AA, false)?;
    }
    if let Some(b) = seen.snapshot.ball.as_ref().and_then(|b| b.position) {
        let (u, v) = mapping.to_image(b.x_mm, b.y_mm);
        imgproc::circle(&mut out, Point::new(u.round() as i32, v.round() as i32), 9, colour(ColourClass::Ball as i32), 1, LINE_AA, 0)?;
    }
    Ok(out)
}
