//! Where the field is in a picture, from its white walls: the field
//! corners `mi20 calibrate field` writes, found without a hand on the
//! mouse. MiroSot cuts the corners with triangles and puts goals in the
//! short walls, so the corners are not in the picture: each long stretch of
//! wall is fitted with a line, and the corners are where the lines meet.
//!
//! 1. White is low saturation and bright against its surroundings: a
//!    morphological top-hat of the value, so a dim hall, daylight on one
//!    side and lamps mirrored in the floor still leave white walls white;
//!    the saturation bound follows the walls' own (beige under yellow
//!    lamps).
//! 2. The walls, with the lines that touch them, are the white region whose
//!    bounding box is largest; the floor beyond the walls (wood, clothes)
//!    is not white, and white things beyond the walls are smaller.
//! 3. Each wall's inner edge is scanned from outside inwards, away from the
//!    corner triangles and the goals; where a field line meets the wall the
//!    white run is long, and those points are dropped.
//! 4. Each wall's points are fitted with a line (Huber), and the corners
//!    are the lines' intersections.
//! 5. With `fit_lens`, a lens that bends the walls is fitted too: one
//!    radial term k1 (focal length the image width, centred, as OpenCV's
//!    model has it), the one whose undistorted wall points lie straightest.
//!    The corners are then in undistorted pixels, as the field calibration
//!    has them.

use opencv::core::{Mat, Point2f, Vec4f, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use crate::camera::geometry::Lens;
use super::VisionError;

/// The field found in a picture.
#[derive(Clone, Debug, PartialEq)]
pub struct FoundField {
    /// Top left, top right, bottom right, bottom left, as
    /// [`crate::camera::geometry::FieldCalibration::corners_px`] has them.
    pub corners_px: [[f64; 2]; 4],
    /// Per wall (top, right, bottom, left): points fitted and their RMS
    /// distance from the line, px.
    pub walls: [(usize, f64); 4],
    /// The fitted lens, when asked for and the walls bend.
    pub lens: Option<Lens>,
    /// The lens fit ran to an end of its search range (k1 from -0.5 to
    /// +0.2): the walls were not what bent, and the lens was not taken.
    pub lens_at_edge: Option<f64>,
}

/// A wall's line may miss its points by this much (RMS, pixels) in a
/// 640-pixel-wide picture, in proportion at other widths; a worse fit is
/// not a wall.
pub const MAX_WALL_RMS_PX_AT_640: f64 = 2.5;

/// The least share of the picture the field may cover: a field smaller is
/// something else found (a dim picture's lines, one wall).
pub const MIN_FIELD_SHARE: f64 = 1.0 / 3.0;

impl FoundField {
    /// Whether this is a field a calibration may take, for a `w` x `h`
    /// picture: large enough and with walls that fit their lines.
    pub fn judge(&self, w: u32, h: u32) -> Result<(), String> {
        let c = &self.corners_px;
        let area = (0..4).map(|i| c[i][0] * c[(i + 1) % 4][1] - c[(i + 1) % 4][0] * c[i][1]).sum::<f64>().abs() / 2.0;
        let share = area / (f64::from(w) * f64::from(h));
        if share < MIN_FIELD_SHARE {
            return Err(format!("the field found covers {:.0} % of the picture, less than a third; is the whole field in view and lit?", share * 100.0));
        }
        let bound = MAX_WALL_RMS_PX_AT_640 * f64::from(w) / 640.0;
        for (name, (n, rms)) in WALLS.iter().zip(self.walls) {
            if rms > bound {
                return Err(format!("the {name} wall's {n} points miss their line by {rms:.1} px (RMS), more than {bound:.1} px: that is not a straight wall"));
            }
        }
        Ok(())
    }
}

/// The names of the walls, in [`FoundField::walls`] order.
pub const WALLS: [&str; 4] = ["top", "right", "bottom", "left"];

/// A line through `p` along unit vector `d`.
#[derive(Clone, Copy, Debug)]
struct Line {
    p: (f64, f64),
    d: (f64, f64),
}

fn intersect(a: Line, b: Line) -> Option<(f64, f64)> {
    let det = a.d.0 * b.d.1 - a.d.1 * b.d.0;
    if det.abs() < 1e-9 {
        return None;
    }
    let t = ((b.p.0 - a.p.0) * b.d.1 - (b.p.1 - a.p.1) * b.d.0) / det;
    Some((a.p.0 + t * a.d.0, a.p.1 + t * a.d.1))
}

/// The lens with radial term `k1` for a `w` x `h` picture.
pub fn lens_of(k1: f64, w: i32, h: i32) -> Lens {
    let f = f64::from(w);
    Lens { fx: f, fy: f, cx: f64::from(w) / 2.0, cy: f64::from(h) / 2.0, k1, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 }
}

/// Lines through each wall's points (through `lens` undistorted first),
/// and per wall the points and their RMS distance from the line.
fn fit_walls(walls: &[Vec<(f64, f64, i32)>; 4], lens: Option<&Lens>) -> Result<([Line; 4], [(usize, f64); 4]), VisionError> {
    let mut lines = [Line { p: (0.0, 0.0), d: (1.0, 0.0) }; 4];
    let mut fitted = [(0usize, 0.0f64); 4];
    for (side, points) in walls.iter().enumerate() {
        let pts: Vec<(f64, f64)> = points.iter().map(|p| lens.map_or((p.0, p.1), |l| l.undistort_point(p.0, p.1))).collect();
        let cv: Vector<Point2f> = pts.iter().map(|p| Point2f::new(p.0 as f32, p.1 as f32)).collect();
        let mut line = Vec4f::default();
        imgproc::fit_line(&cv, &mut line, imgproc::DIST_HUBER, 0.0, 0.01, 0.01)?;
        let l = Line { p: (f64::from(line[2]), f64::from(line[3])), d: (f64::from(line[0]), f64::from(line[1])) };
        let rms = (pts.iter().map(|p| ((p.0 - l.p.0) * l.d.1 - (p.1 - l.p.1) * l.d.0).powi(2)).sum::<f64>() / pts.len() as f64).sqrt();
        lines[side] = l;
        fitted[side] = (pts.len(), rms);
    }
    Ok((lines, fitted))
}

/// The walls' and lines' pixels: thin bright structures of low
/// saturation. Brightness is measured against the pixel's surroundings (a
/// morphological top-hat of the value channel, wider than a wall), so a
/// window's daylight on one side and lamps mirrored in the floor do not
/// move the threshold; and "low saturation" follows the light, as white
/// walls under yellow lamps turn beige.
fn white_mask(hsv: &Mat) -> Result<(Vec<bool>, Vec<u8>, Vec<u8>), VisionError> {
    let (w, h) = (hsv.cols(), hsv.rows());
    let data = hsv.data_bytes()?;
    let mut value = Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC1, opencv::core::Scalar::all(0.0))?;
    for (v, px) in value.data_bytes_mut()?.iter_mut().zip(data.chunks_exact(3)) {
        *v = px[2];
    }
    let k = ((w / 32) | 1).max(9);
    let kernel = imgproc::get_structuring_element(imgproc::MORPH_ELLIPSE, opencv::core::Size::new(k, k), opencv::core::Point::new(-1, -1))?;
    let mut tophat = Mat::default();
    imgproc::morphology_ex(&value, &mut tophat, imgproc::MORPH_TOPHAT, &kernel, opencv::core::Point::new(-1, -1), 1, opencv::core::BORDER_REPLICATE, imgproc::morphology_default_border_value()?)?;
    let lift = tophat.data_bytes()?;
    /// Saturation below which a pixel may be white at all.
    const MAX_SATURATION: u8 = 120;
    let percentile = |values: &mut Vec<u8>, q: f64| -> u8 {
        values.sort_unstable();
        values.get(((values.len().max(1) - 1) as f64 * q) as usize).copied().unwrap_or(0)
    };
    // The threshold: 55 % of the brightest lift nearby (a tenth of the
    // picture's width around), so a wall in the dim half of a hall lit
    // from one side is as white as one in daylight; never below 30.
    let k = ((w / 10) | 1).max(15);
    let box_kernel = imgproc::get_structuring_element(imgproc::MORPH_RECT, opencv::core::Size::new(k, k), opencv::core::Point::new(-1, -1))?;
    let mut near = Mat::default();
    imgproc::dilate(&tophat, &mut near, &box_kernel, opencv::core::Point::new(-1, -1), 1, opencv::core::BORDER_REPLICATE, imgproc::morphology_default_border_value()?)?;
    let local: Vec<u8> = near.data_bytes()?.iter().map(|&m| (f64::from(m) * 0.55).max(30.0) as u8).collect();
    // The walls' own saturation: the median of the bright pixels, plus a
    // margin, at least 70 (a white light) and at most MAX_SATURATION.
    let mut sats: Vec<u8> =
        lift.iter().zip(&local).zip(data.chunks_exact(3)).filter(|((l, t), p)| **l >= **t && p[1] <= MAX_SATURATION).map(|(_, p)| p[1]).collect();
    let max_s = (u16::from(percentile(&mut sats, 0.5)) + 30).clamp(70, u16::from(MAX_SATURATION)) as u8;
    let white = lift.iter().zip(&local).zip(data.chunks_exact(3)).map(|((l, t), p)| *l >= *t && p[1] <= max_s).collect();
    Ok((white, lift.to_vec(), local))
}

/// The lens that makes the walls straightest (a coarse scan over k1, then a
/// fine one), none when the walls are straight already; or, when the fit
/// ran to the end of its range, no lens and the k1 it stopped at.
fn fit_lens_to(walls: &[Vec<(f64, f64, i32)>; 4], w: i32, h: i32) -> Result<(Option<Lens>, Option<f64>), VisionError> {
    // The straightest walls over k1: a coarse scan, then a fine one.
    let cost = |k1: f64| -> Result<f64, VisionError> {
        let (_, fits) = fit_walls(walls, Some(&lens_of(k1, w, h)))?;
        Ok(fits.iter().map(|(n, rms)| *n as f64 * rms * rms).sum())
    };
    // The lowest cost and its k1, the earlier on a tie.
    let mut best = (cost(0.0)?, 0.0);
    let coarse: Vec<f64> = (-25..=10).map(|k| f64::from(k) * 0.02).collect();
    for k1 in coarse {
        let c = cost(k1)?;
        if c < best.0 {
            best = (c, k1);
        }
    }
    let centre = best.1;
    for k in -20..=20 {
        let k1 = centre + f64::from(k) * 0.001;
        let c = cost(k1)?;
        if c < best.0 {
            best = (c, k1);
        }
    }
    if best.1 <= -0.49 || best.1 >= 0.19 {
        Ok((None, Some(best.1)))
    } else {
        Ok(((best.1.abs() >= 0.005).then(|| lens_of(best.1, w, h)), None))
    }
}

/// Find the field in a BGR picture; with `fit_lens`, the lens too.
pub fn find_field(image: &Mat, fit_lens: bool) -> Result<FoundField, VisionError> {
    let (w, h) = (image.cols(), image.rows());
    if image.typ() != opencv::core::CV_8UC3 || w < 64 || h < 48 {
        return Err(VisionError::Image(format!("expected an 8-bit colour picture of at least 64x48 pixels, got {w}x{h}")));
    }
    let mut hsv = Mat::default();
    imgproc::cvt_color(image, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
    let wu = w as usize;
    let (white, lift, thresholds) = white_mask(&hsv)?;
    let mut mask = Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC1, opencv::core::Scalar::all(0.0))?;
    for (m, &is) in mask.data_bytes_mut()?.iter_mut().zip(&white) {
        *m = if is { 255 } else { 0 };
    }
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let n = imgproc::connected_components_with_stats(&mask, &mut labels, &mut stats, &mut centroids, 8, opencv::core::CV_32S)?;
    let mut best = None;
    for label in 1..n {
        let bw = *stats.at_2d::<i32>(label, imgproc::CC_STAT_WIDTH)?;
        let bh = *stats.at_2d::<i32>(label, imgproc::CC_STAT_HEIGHT)?;
        if best.is_none_or(|(_, area)| bw * bh > area) {
            best = Some((label, bw * bh));
        }
    }
    let Some((label, _)) = best else {
        return Err(VisionError::Image("no white walls in the picture".to_owned()));
    };
    let bx = *stats.at_2d::<i32>(label, imgproc::CC_STAT_LEFT)?;
    let by = *stats.at_2d::<i32>(label, imgproc::CC_STAT_TOP)?;
    let bw = *stats.at_2d::<i32>(label, imgproc::CC_STAT_WIDTH)?;
    let bh = *stats.at_2d::<i32>(label, imgproc::CC_STAT_HEIGHT)?;
    if bw < w / 4 || bh < h / 4 {
        return Err(VisionError::Image(format!(
            "the largest white region is {bw}x{bh} px, too small for the walls of a field in a {w}x{h} picture; is the whole field in view?"
        )));
    }
    let lab = labels.data_typed::<i32>()?;
    let on = |x: i32, y: i32| x >= 0 && y >= 0 && x < w && y < h && lab[y as usize * wu + x as usize] == label;
    let cy = f64::from(by) + f64::from(bh) / 2.0;
    // The walls' stretches away from the corners (the goals stand out of
    // the short walls, so the region is wider than the field).
    let along_top = (bx + bw * 18 / 100, bx + bw * 82 / 100);
    let (band_lo, band_hi) = (by + bh * 10 / 100, by + bh * 90 / 100);
    let goal_half = f64::from(bh) * 0.17;
    // The inner edge along one line of pixels: from `start`, step by
    // `step` to the first white pixel of the walls, then to the end of its
    // run. Returns the edge (between the last white pixel and the next) and
    // the run's length.
    let inside = |x: i32, y: i32| x >= bx && x < bx + bw && y >= by && y < by + bh;
    let edge = |(mut x, mut y): (i32, i32), (dx, dy): (i32, i32)| -> Option<(f64, f64, i32)> {
        while inside(x, y) && !on(x, y) {
            (x, y) = (x + dx, y + dy);
        }
        let first = (x, y);
        while inside(x, y) && on(x, y) {
            (x, y) = (x + dx, y + dy);
        }
        let run = (x - first.0).abs() + (y - first.1).abs();
        if run == 0 || !inside(x, y) {
            return None;
        }
        // Where the brightness crosses the threshold, between the last
        // white pixel and the next.
        let at = |x: i32, y: i32| f64::from(lift[y as usize * wu + x as usize]);
        let (a, b) = (at(x - dx, y - dy), at(x, y));
        let threshold = f64::from(thresholds[(y - dy) as usize * wu + (x - dx) as usize]);
        let t = if a > b { ((a - threshold) / (a - b)).clamp(0.0, 1.0) } else { 0.5 };
        Some((f64::from(x - dx) + t * f64::from(dx), f64::from(y - dy) + t * f64::from(dy), run))
    };
    let mut walls: [Vec<(f64, f64, i32)>; 4] = Default::default();
    // Top and bottom: each column scanned inwards.
    for x in along_top.0..along_top.1 {
        walls[0].extend(edge((x, by), (0, 1)));
        walls[2].extend(edge((x, by + bh - 1), (0, -1)));
    }
    // Left and right: each row scanned inwards, above and below the goal.
    for y in (band_lo..band_hi).filter(|&y| (f64::from(y) - cy).abs() >= goal_half) {
        walls[3].extend(edge((bx, y), (1, 0)));
        walls[1].extend(edge((bx + bw - 1, y), (-1, 0)));
    }
    for (side, points) in walls.iter_mut().enumerate() {
        // Where a field line meets the wall, the white run goes on along it.
        let mut runs: Vec<i32> = points.iter().map(|p| p.2).collect();
        runs.sort_unstable();
        let median = runs.get(runs.len() / 2).copied().unwrap_or(0);
        points.retain(|p| p.2 <= median * 2 + 2);
        if points.len() < 20 {
            return Err(VisionError::Image(format!(
                "found only {} points of the {} wall; is the whole field in view, with its walls white?",
                points.len(),
                WALLS[side]
            )));
        }
    }
    let (lens, lens_at_edge) = if fit_lens { fit_lens_to(&walls, w, h)? } else { (None, None) };
    let (lines, fitted) = fit_walls(&walls, lens.as_ref())?;
    let corner = |a: usize, b: usize| {
        intersect(lines[a], lines[b])
            .map(|(x, y)| [x, y])
            .ok_or_else(|| VisionError::Image(format!("the {} and {} walls are parallel", WALLS[a], WALLS[b])))
    };
    Ok(FoundField { corners_px: [corner(0, 3)?, corner(0, 1)?, corner(2, 1)?, corner(2, 3)?], walls: fitted, lens, lens_at_edge })
}
