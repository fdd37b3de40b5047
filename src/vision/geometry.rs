//! Camera geometry: image pixels to field millimetres through a homography
//! fitted to the field corners, after optional lens undistortion.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use opencv::core::{Mat, Point2f, Vector};

use super::VisionError;
use crate::field::{HALF_LENGTH_MM, HALF_WIDTH_MM};

/// Lens intrinsics and distortion (OpenCV's model).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Lens {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    #[serde(default)]
    pub k1: f64,
    #[serde(default)]
    pub k2: f64,
    #[serde(default)]
    pub p1: f64,
    #[serde(default)]
    pub p2: f64,
    #[serde(default)]
    pub k3: f64,
}

/// Where the field is in the image.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct FieldCalibration {
    pub width_px: u32,
    pub height_px: u32,
    /// Pixel positions of the field corners, in the order (-x,+y), (+x,+y),
    /// (+x,-y), (-x,-y): top left, top right, bottom right, bottom left for
    /// a camera that sees our goal on the left.
    pub corners_px: [[f64; 2]; 4],
    #[serde(default)]
    pub lens: Option<Lens>,
}

/// The field corners in millimetres, in `corners_px` order.
pub const CORNERS_MM: [[f64; 2]; 4] =
    [[-HALF_LENGTH_MM, HALF_WIDTH_MM], [HALF_LENGTH_MM, HALF_WIDTH_MM], [HALF_LENGTH_MM, -HALF_WIDTH_MM], [-HALF_LENGTH_MM, -HALF_WIDTH_MM]];

impl FieldCalibration {
    /// The synthetic camera's view: the field and goals centred, 0.248 px/mm
    /// at 640x480, scaled with the resolution.
    pub fn default_for(width_px: u32, height_px: u32) -> FieldCalibration {
        let scale = 0.248 * f64::from(width_px) / 640.0;
        let (cu, cv) = (f64::from(width_px) / 2.0, f64::from(height_px) / 2.0);
        let px = |c: [f64; 2]| [cu + c[0] * scale, cv - c[1] * scale];
        FieldCalibration { width_px, height_px, corners_px: CORNERS_MM.map(px), lens: None }
    }

    /// Compile into a pixel-to-field mapping.
    pub fn mapping(&self) -> Result<Mapping, VisionError> {
        let h = homography(&self.corners_px, &CORNERS_MM)
            .ok_or_else(|| VisionError::Geometry("the four field corners do not span an area".to_owned()))?;
        let inverse = h.try_inverse().ok_or_else(|| VisionError::Geometry("the homography is singular".to_owned()))?;
        Ok(Mapping { field_from_image: h, image_from_field: inverse, lens: self.lens })
    }
}

/// Solve the 8-parameter homography that maps `src[i]` to `dst[i]`.
fn homography(src: &[[f64; 2]; 4], dst: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let ([x, y], [u, v]) = (src[i], dst[i]);
        let r = 2 * i;
        a.row_mut(r).copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a.row_mut(r + 1).copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    Some(Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0))
}

/// Pixel <-> field, compiled from a calibration.
#[derive(Clone, Debug)]
pub struct Mapping {
    field_from_image: Matrix3<f64>,
    image_from_field: Matrix3<f64>,
    lens: Option<Lens>,
}

fn apply(m: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64) {
    let p = m * Vector3::new(x, y, 1.0);
    (p.x / p.z, p.y / p.z)
}

impl Mapping {
    /// Field millimetres of pixel positions (undistorted first when the
    /// calibration has a lens).
    pub fn to_field(&self, points: &[(f64, f64)]) -> Result<Vec<(f64, f64)>, VisionError> {
        let undistorted = match &self.lens {
            None => points.to_vec(),
            Some(lens) => undistort(lens, points)?,
        };
        Ok(undistorted.iter().map(|&(x, y)| apply(&self.field_from_image, x, y)).collect())
    }

    /// Pixel position of a field point, ignoring lens distortion.
    pub fn to_image(&self, x_mm: f64, y_mm: f64) -> (f64, f64) {
        apply(&self.image_from_field, x_mm, y_mm)
    }

    /// Pixels per millimetre near a field point.
    pub fn scale_at(&self, x_mm: f64, y_mm: f64) -> f64 {
        let (a, b) = (self.to_image(x_mm, y_mm), self.to_image(x_mm + 10.0, y_mm));
        ((b.0 - a.0).hypot(b.1 - a.1)) / 10.0
    }
}

fn undistort(lens: &Lens, points: &[(f64, f64)]) -> Result<Vec<(f64, f64)>, VisionError> {
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let src: Vector<Point2f> = points.iter().map(|&(x, y)| Point2f::new(x as f32, y as f32)).collect();
    let k = Mat::from_slice_2d(&[[lens.fx, 0.0, lens.cx], [0.0, lens.fy, lens.cy], [0.0, 0.0, 1.0]])?;
    let coefficients = [lens.k1, lens.k2, lens.p1, lens.p2, lens.k3];
    let d = Mat::from_slice(&coefficients)?;
    let mut dst: Vector<Point2f> = Vector::new();
    // P = K keeps the result in pixels.
    opencv::calib3d::undistort_points(&src, &mut dst, &k, &d, &Mat::default(), &k)?;
    Ok(dst.iter().map(|p| (f64::from(p.x), f64::from(p.y))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_map_to_corners_and_back() {
        let m = FieldCalibration::default_for(640, 480).mapping().unwrap();
        let cal = FieldCalibration::default_for(640, 480);
        let field = m.to_field(&cal.corners_px.map(|c| (c[0], c[1]))).unwrap();
        for (f, c) in field.iter().zip(CORNERS_MM) {
            assert!((f.0 - c[0]).abs() < 1e-6 && (f.1 - c[1]).abs() < 1e-6);
        }
        let (u, v) = m.to_image(0.0, 0.0);
        assert!((u - 320.0).abs() < 1e-9 && (v - 240.0).abs() < 1e-9);
        assert!((m.scale_at(0.0, 0.0) - 0.248).abs() < 1e-9);
    }

    #[test]
    fn a_tilted_view_is_undone() {
        // A camera looking at the field at an angle: a trapezoid in the image.
        let cal = FieldCalibration {
            width_px: 640,
            height_px: 480,
            corners_px: [[60.0, 40.0], [580.0, 60.0], [620.0, 450.0], [20.0, 430.0]],
            lens: None,
        };
        let m = cal.mapping().unwrap();
        let (u, v) = m.to_image(300.0, -200.0);
        let back = m.to_field(&[(u, v)]).unwrap()[0];
        assert!((back.0 - 300.0).abs() < 1e-6 && (back.1 + 200.0).abs() < 1e-6);
    }

    #[test]
    fn a_lens_without_distortion_changes_nothing() {
        let mut cal = FieldCalibration::default_for(640, 480);
        cal.lens = Some(Lens { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0, k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 });
        let with = cal.mapping().unwrap().to_field(&[(100.0, 100.0)]).unwrap()[0];
        cal.lens = None;
        let without = cal.mapping().unwrap().to_field(&[(100.0, 100.0)]).unwrap()[0];
        assert!((with.0 - without.0).abs() < 1e-2 && (with.1 - without.1).abs() < 1e-2);
    }
}
