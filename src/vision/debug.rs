//! The debug overlay: what vision found, drawn on the image it read.

use opencv::core::{Mat, Point, Rect, Scalar};
use opencv::imgproc::{self, LINE_AA};
use opencv::prelude::*;

use crate::camera::geometry::Mapping;
use super::{Seen, VisionError};
use crate::msg::v1::{ColourClass, Snapshot};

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

/// A copy of `image` with blob boxes and the snapshot ([`draw_snapshot`])
/// drawn on it.
pub fn overlay(image: &Mat, seen: &Seen, mapping: &Mapping) -> Result<Mat, VisionError> {
    let mut out = image.try_clone()?;
    for b in &seen.blobs {
        let r = Rect::new(b.min_x_px as i32 - 1, b.min_y_px as i32 - 1, (b.max_x_px - b.min_x_px) as i32 + 2, (b.max_y_px - b.min_y_px) as i32 + 2);
        imgproc::rectangle(&mut out, r, colour(b.colour), 1, imgproc::LINE_8, 0)?;
    }
    draw_snapshot(&mut out, &seen.snapshot, mapping)?;
    draw_reasons(&mut out, seen, mapping)?;
    Ok(out)
}

/// Every candidate top turned down, as a red ring with the first words of
/// its reason, and every robot not seen, listed with its reason in the
/// picture's top left corner.
fn draw_reasons(img: &mut Mat, seen: &Seen, mapping: &Mapping) -> Result<(), VisionError> {
    let red = Scalar::new(40.0, 40.0, 255.0, 0.0);
    let font = imgproc::FONT_HERSHEY_SIMPLEX;
    for t in &seen.rejected_tops {
        let Some(p) = t.position else { continue };
        let (u, v) = mapping.to_pixel(p.x_mm, p.y_mm);
        let c = Point::new(u.round() as i32, v.round() as i32);
        imgproc::circle(img, c, 7, red, 1, LINE_AA, 0)?;
        let short: String = t.reason.split(':').next().unwrap_or("").chars().take(24).collect();
        imgproc::put_text(img, &short, Point::new(c.x + 8, c.y + 12), font, 0.3, red, 1, LINE_AA, false)?;
    }
    for (k, m) in seen.missing.iter().enumerate() {
        let line: String = format!("{} not seen: {}", m.robot_id, m.reason).chars().take(110).collect();
        imgproc::put_text(img, &line, Point::new(4, 12 + 11 * k as i32), font, 0.32, red, 1, LINE_AA, false)?;
    }
    Ok(())
}

/// A snapshot drawn on an image through `mapping` (lens included): each of
/// our robots as a dot with its heading and id, each opponent as a cross,
/// the ball as a ring. The debug image and `mi20 export video --overlay`
/// draw it.
pub fn draw_snapshot(img: &mut Mat, snapshot: &Snapshot, mapping: &Mapping) -> Result<(), VisionError> {
    let white = Scalar::all(255.0);
    let at = |x: f64, y: f64| {
        let (u, v) = mapping.to_pixel(x, y);
        Point::new(u.round() as i32, v.round() as i32)
    };
    for r in snapshot.robots.iter().filter(|r| r.seen) {
        let Some(p) = r.pose else { continue };
        let c = at(p.x_mm, p.y_mm);
        imgproc::circle(img, c, 3, white, -1, LINE_AA, 0)?;
        imgproc::line(img, c, at(p.x_mm + 60.0 * p.theta_rad.cos(), p.y_mm + 60.0 * p.theta_rad.sin()), white, 1, LINE_AA, 0)?;
        imgproc::put_text(img, &r.robot_id.to_string(), Point::new(c.x + 8, c.y - 8), imgproc::FONT_HERSHEY_SIMPLEX, 0.5, white, 1, LINE_AA, false)?;
    }
    for o in snapshot.opponents.iter().filter_map(|o| o.position) {
        imgproc::draw_marker(img, at(o.x_mm, o.y_mm), colour(ColourClass::Blue as i32), imgproc::MARKER_TILTED_CROSS, 12, 1, imgproc::LINE_8)?;
    }
    if let Some(b) = snapshot.ball.as_ref().filter(|b| b.seen).and_then(|b| b.position) {
        imgproc::circle(img, at(b.x_mm, b.y_mm), 9, colour(ColourClass::Ball as i32), 1, LINE_AA, 0)?;
    }
    Ok(())
}
