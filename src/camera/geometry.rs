//! Camera geometry: image pixels to field millimetres through a homography
//! fitted to the field corners, after optional lens undistortion.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::CameraError;
use crate::field::MIROSOT;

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
    /// The camera's height above the floor, mm: with it, what stands above
    /// the floor (robot tops, the ball's centre) is placed where it is, not
    /// where its ray meets the floor. `None`: no parallax correction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_height_mm: Option<f64>,
    /// The field point straight below the camera, mm [default: the centre].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_over_mm: Option<[f64; 2]>,
    /// Length and width in mm of the field whose corners `corners_px`
    /// marks: the run configuration's field (`--field`), MiroSot 5v5 when
    /// `None`. Not part of the calibration file.
    #[serde(skip)]
    pub size_mm: Option<(f64, f64)>,
}

/// The MiroSot field's corners in millimetres, in `corners_px` order.
pub const CORNERS_MM: [[f64; 2]; 4] = corners_mm(MIROSOT.half_length_mm(), MIROSOT.half_width_mm());

/// The corners of a field of half length `l` and half width `w`, in
/// `corners_px` order.
const fn corners_mm(l: f64, w: f64) -> [[f64; 2]; 4] {
    [[-l, w], [l, w], [l, -w], [-l, -w]]
}

impl FieldCalibration {
    /// The synthetic camera's view: the field and goals centred, 0.248 px/mm
    /// at 640x480, scaled with the resolution.
    pub fn default_for(width_px: u32, height_px: u32) -> FieldCalibration {
        let scale = 0.248 * f64::from(width_px) / 640.0;
        let (cu, cv) = (f64::from(width_px) / 2.0, f64::from(height_px) / 2.0);
        let px = |c: [f64; 2]| [cu + c[0] * scale, cv - c[1] * scale];
        FieldCalibration { width_px, height_px, corners_px: CORNERS_MM.map(px), lens: None, camera_height_mm: None, camera_over_mm: None, size_mm: None }
    }

    /// Compile into a pixel-to-field mapping.
    pub fn mapping(&self) -> Result<Mapping, CameraError> {
        let corners = self.size_mm.map_or(CORNERS_MM, |(l, w)| corners_mm(l / 2.0, w / 2.0));
        let h = homography(&self.corners_px, &corners)
            .ok_or_else(|| CameraError::Geometry("the four field corners do not span an area".to_owned()))?;
        let inverse = h.try_inverse().ok_or_else(|| CameraError::Geometry("the homography is singular".to_owned()))?;
        let parallax = self.camera_height_mm.map(|h| {
            let [x, y] = self.camera_over_mm.unwrap_or([0.0, 0.0]);
            (h, (x, y))
        });
        Ok(Mapping { field_from_image: h, image_from_field: inverse, lens: self.lens, parallax })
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
    /// Camera height and the field point below it, mm.
    parallax: Option<(f64, (f64, f64))>,
}

fn apply(m: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64) {
    let p = m * Vector3::new(x, y, 1.0);
    (p.x / p.z, p.y / p.z)
}

impl Mapping {
    /// Field millimetres of pixel positions (undistorted first when the
    /// calibration has a lens).
    pub fn to_field(&self, points: &[(f64, f64)]) -> Result<Vec<(f64, f64)>, CameraError> {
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

    /// Pixel position of a field point as the camera sees it, through the
    /// lens when the calibration has one.
    pub fn to_pixel(&self, x_mm: f64, y_mm: f64) -> (f64, f64) {
        let (u, v) = self.to_image(x_mm, y_mm);
        match &self.lens {
            None => (u, v),
            Some(lens) => lens.distort_point(u, v),
        }
    }

    /// Where a point `height_mm` above the floor is, given where its ray
    /// meets the floor: pulled towards the point below the camera by
    /// height / camera height. Unchanged without a camera height.
    pub fn lift(&self, x_mm: f64, y_mm: f64, height_mm: f64) -> (f64, f64) {
        match self.parallax {
            Some((h, (cx, cy))) if height_mm > 0.0 => {
                let k = (h - height_mm) / h;
                (cx + (x_mm - cx) * k, cy + (y_mm - cy) * k)
            }
            _ => (x_mm, y_mm),
        }
    }

    /// The inverse of [`Mapping::lift`]: where the ray through a point
    /// `height_mm` above the floor meets the floor.
    pub fn ground(&self, x_mm: f64, y_mm: f64, height_mm: f64) -> (f64, f64) {
        match self.parallax {
            Some((h, (cx, cy))) if height_mm > 0.0 => {
                let k = h / (h - height_mm);
                (cx + (x_mm - cx) * k, cy + (y_mm - cy) * k)
            }
            _ => (x_mm, y_mm),
        }
    }

    /// Pixels per millimetre near a field point.
    pub fn scale_at(&self, x_mm: f64, y_mm: f64) -> f64 {
        let (a, b) = (self.to_image(x_mm, y_mm), self.to_image(x_mm + 10.0, y_mm));
        ((b.0 - a.0).hypot(b.1 - a.1)) / 10.0
    }
}

fn undistort(lens: &Lens, points: &[(f64, f64)]) -> Result<Vec<(f64, f64)>, CameraError> {
    Ok(points.iter().map(|&(u, v)| lens.undistort_point(u, v)).collect())
}

impl Lens {
    /// Where an ideal lens would have put the image point (u, v), in pixels:
    /// OpenCV's `undistortPoints` with P = K, as OpenCV 4 computes it (five
    /// fixed-point iterations on the radial and tangential model, in double
    /// precision on single-precision points). Written out here so vision
    /// does not need OpenCV's calib3d module for one function.
    pub fn undistort_point(&self, u: f64, v: f64) -> (f64, f64) {
        const ITERATIONS: usize = 5;
        let (u, v) = (f64::from(u as f32), f64::from(v as f32));
        let (ifx, ify) = (1.0 / self.fx, 1.0 / self.fy);
        let (x0, y0) = ((u - self.cx) * ifx, (v - self.cy) * ify);
        let (mut x, mut y) = (x0, y0);
        let (k1, k2, p1, p2, k3) = (self.k1, self.k2, self.p1, self.p2, self.k3);
        for _ in 0..ITERATIONS {
            let r2 = x * x + y * y;
            let icdist = 1.0 / (1.0 + ((k3 * r2 + k2) * r2 + k1) * r2);
            if icdist < 0.0 {
                // Beyond where the model folds back: OpenCV keeps the point.
                (x, y) = (x0, y0);
                break;
            }
            let delta_x = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let delta_y = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            x = (x0 - delta_x) * icdist;
            y = (y0 - delta_y) * icdist;
        }
        (f64::from((x * self.fx + self.cx) as f32), f64::from((y * self.fy + self.cy) as f32))
    }

    /// Where this lens puts the ideal image point (u, v): the forward model
    /// that [`Lens::undistort_point`] inverts.
    pub fn distort_point(&self, u: f64, v: f64) -> (f64, f64) {
        let (x, y) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let r2 = x * x + y * y;
        let radial = 1.0 + ((self.k3 * r2 + self.k2) * r2 + self.k1) * r2;
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd * self.fx + self.cx, yd * self.fy + self.cy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistorting_inverts_the_lens_within_a_tenth_of_a_pixel() {
        let lens = Lens { fx: 640.0, fy: 640.0, cx: 320.0, cy: 240.0, k1: -0.2, k2: 0.02, p1: 0.001, p2: -0.0005, k3: 0.0 };
        for (u, v) in [(320.0, 240.0), (10.0, 15.0), (600.0, 470.0), (100.0, 400.0)] {
            let (du, dv) = lens.distort_point(u, v);
            let (iu, iv) = lens.undistort_point(du, dv);
            assert!((iu - u).abs() < 0.1 && (iv - v).abs() < 0.1, "({u}, {v}) -> ({du}, {dv}) -> ({iu}, {iv})");
        }
        // No distortion: the point itself, at single precision.
        let ideal = Lens { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, ..lens };
        assert_eq!(ideal.undistort_point(123.25, 77.5), (123.25, 77.5));
    }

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
    fn calibrated_corners_mark_the_field_they_are_given() {
        // The same corner pixels on a 1500 x 1300 mm (VSS) field.
        let mut cal = FieldCalibration::default_for(640, 480);
        cal.size_mm = Some((1500.0, 1300.0));
        let m = cal.mapping().unwrap();
        let corners: Vec<(f64, f64)> = cal.corners_px.iter().map(|c| (c[0], c[1])).collect();
        let field = m.to_field(&corners).unwrap();
        for (f, want) in field.iter().zip([(-750.0, 650.0), (750.0, 650.0), (750.0, -650.0), (-750.0, -650.0)]) {
            assert!((f.0 - want.0).abs() < 1e-6 && (f.1 - want.1).abs() < 1e-6, "{f:?} != {want:?}");
        }
    }

    #[test]
    fn a_tilted_view_is_undone() {
        // A camera looking at the field at an angle: a trapezoid in the image.
        let cal = FieldCalibration {
            width_px: 640,
            height_px: 480,
            corners_px: [[60.0, 40.0], [580.0, 60.0], [620.0, 450.0], [20.0, 430.0]],
            lens: None,
            camera_height_mm: None,
            camera_over_mm: None,
            size_mm: None,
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
