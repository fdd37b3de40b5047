//! The synthetic camera: renders ground truth as an overhead camera sees a
//! real MiroSot field (black matte surface, white walls and lines), with our
//! robots' five patch layouts, the opponents' tops and the orange ball, then
//! adds seeded sensor noise, uneven lighting and blur. Drawing goes through
//! OpenCV; the result is what vision reads, like real footage.

use opencv::core::{Mat, Point, Scalar, Size, Vector, CV_8UC3};
use opencv::imgproc::{self, LINE_AA};
use opencv::prelude::*;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::field::*;
use crate::msg::v1::{ColourClass, SimTruth, Team};
use crate::vision::geometry::{FieldCalibration, Mapping};
use crate::vision::patches::{Rect, LAYOUTS, OPPONENT_LAYOUT, SLOTS, TEAM_PATCH};
use crate::vision::VisionError;

/// Realism knobs, all seeded.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    pub width_px: u32,
    pub height_px: u32,
    /// Standard deviation of the sensor noise, in grey levels.
    pub noise_sigma: f64,
    /// How much darker the corners are than the centre (0 = even light).
    pub vignetting: f64,
    /// A linear light gradient across the field (0 = none).
    pub gradient: f64,
    /// Gaussian blur sigma in pixels (0 = sharp).
    pub blur_sigma_px: f64,
    /// Overall exposure (1 = as painted; a dim hall is 0.5).
    pub brightness: f64,
    pub seed: u64,
    /// Paint the home team blue instead of yellow.
    pub home_is_blue: bool,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width_px: 640,
            height_px: 480,
            noise_sigma: 4.0,
            vignetting: 0.25,
            gradient: 0.1,
            blur_sigma_px: 0.6,
            brightness: 1.0,
            seed: 7,
            home_is_blue: false,
        }
    }
}

/// Paint colours (BGR).
fn paint(c: ColourClass) -> Scalar {
    match c {
        ColourClass::Ball => Scalar::new(0.0, 128.0, 255.0, 0.0),
        ColourClass::Yellow => Scalar::new(0.0, 220.0, 255.0, 0.0),
        ColourClass::Blue => Scalar::new(255.0, 90.0, 0.0, 0.0),
        ColourClass::Green => Scalar::new(60.0, 200.0, 40.0, 0.0),
        ColourClass::Pink => Scalar::new(200.0, 60.0, 255.0, 0.0),
        _ => Scalar::new(18.0, 18.0, 18.0, 0.0),
    }
}

const WHITE: Scalar = Scalar::new(235.0, 235.0, 235.0, 0.0);
const BODY: Scalar = Scalar::new(38.0, 38.0, 38.0, 0.0);
/// Fixed-point bits for sub-pixel drawing.
const SHIFT: i32 = 4;

/// The camera.
pub struct SyntheticCamera {
    cfg: CameraConfig,
    mapping: Mapping,
    background: Mat,
    /// Per-pixel light gain in 1/256, from vignetting and gradient.
    gain: Vec<u16>,
}

impl SyntheticCamera {
    pub fn new(cfg: CameraConfig) -> Result<SyntheticCamera, VisionError> {
        let mapping = FieldCalibration::default_for(cfg.width_px, cfg.height_px).mapping()?;
        let mut cam = SyntheticCamera { cfg, mapping, background: Mat::default(), gain: Vec::new() };
        cam.background = cam.draw_field()?;
        let (w, h) = (cfg.width_px as usize, cfg.height_px as usize);
        cam.gain = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64 / w as f64 - 0.5, (i / w) as f64 / h as f64 - 0.5);
                let g = cfg.brightness * (1.0 - cfg.vignetting * (x * x + y * y) * 2.0) * (1.0 - cfg.gradient * (x + 0.5));
                (g.clamp(0.05, 1.5) * 256.0) as u16
            })
            .collect();
        Ok(cam)
    }

    pub fn config(&self) -> &CameraConfig {
        &self.cfg
    }

    fn px(&self, x: f64, y: f64) -> Point {
        let (u, v) = self.mapping.to_image(x, y);
        Point::new((u * f64::from(1 << SHIFT)).round() as i32, (v * f64::from(1 << SHIFT)).round() as i32)
    }

    fn line(&self, img: &mut Mat, a: (f64, f64), b: (f64, f64)) -> Result<(), VisionError> {
        imgproc::line(img, self.px(a.0, a.1), self.px(b.0, b.1), WHITE, 2, LINE_AA, SHIFT)?;
        Ok(())
    }

    fn polygon(&self, img: &mut Mat, corners: &[(f64, f64)], colour: Scalar) -> Result<(), VisionError> {
        let pts: Vector<Point> = corners.iter().map(|&(x, y)| self.px(x, y)).collect();
        imgproc::fill_convex_poly(img, &pts, colour, LINE_AA, SHIFT)?;
        Ok(())
    }

    fn draw_field(&self) -> Result<Mat, VisionError> {
        let (w, h) = (self.cfg.width_px as i32, self.cfg.height_px as i32);
        let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, paint(ColourClass::Field))?;
        let (l, wd) = (HALF_LENGTH_MM, HALF_WIDTH_MM);
        let c = CORNER_TRIANGLE_MM;
        // Walls, with the corners cut by the triangles.
        let outline = [(-l + c, wd), (l - c, wd), (l, wd - c), (l, -wd + c), (l - c, -wd), (-l + c, -wd), (-l, -wd + c), (-l, wd - c)];
        for i in 0..outline.len() {
            self.line(&mut img, outline[i], outline[(i + 1) % outline.len()])?;
        }
        for (sx, sy) in [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
            self.polygon(&mut img, &[(sx * l, sy * wd), (sx * (l - c), sy * wd), (sx * l, sy * (wd - c))], WHITE)?;
        }
        self.line(&mut img, (0.0, wd), (0.0, -wd))?;
        let centre = self.px(0.0, 0.0);
        let r = (CENTRE_CIRCLE_RADIUS_MM * self.mapping.scale_at(0.0, 0.0) * f64::from(1 << SHIFT)) as i32;
        imgproc::circle(&mut img, centre, r, WHITE, 2, LINE_AA, SHIFT)?;
        for side in [-1.0, 1.0] {
            let gx = side * l;
            for (depth, width) in [(GOAL_AREA_DEPTH_MM, GOAL_AREA_WIDTH_MM), (PENALTY_AREA_DEPTH_MM, PENALTY_AREA_WIDTH_MM)] {
                let ix = gx - side * depth;
                let hw = width / 2.0;
                self.line(&mut img, (gx, hw), (ix, hw))?;
                self.line(&mut img, (ix, hw), (ix, -hw))?;
                self.line(&mut img, (ix, -hw), (gx, -hw))?;
            }
            // The goal behind the line, with its back wall.
            let (hw, back) = (GOAL_WIDTH_MM / 2.0, gx + side * GOAL_DEPTH_MM);
            self.line(&mut img, (gx, hw), (back, hw))?;
            self.line(&mut img, (back, hw), (back, -hw))?;
            self.line(&mut img, (back, -hw), (gx, -hw))?;
        }
        Ok(img)
    }

    fn rect_at(x: f64, y: f64, theta: f64, r: &Rect) -> [(f64, f64); 4] {
        let (s, c) = theta.sin_cos();
        [(r.x0, r.y0), (r.x1, r.y0), (r.x1, r.y1), (r.x0, r.y1)].map(|(px, py)| (x + c * px - s * py, y + s * px + c * py))
    }

    /// Render one frame of `truth`; `frame` seeds its noise.
    pub fn render(&self, truth: &SimTruth, frame: u64) -> Result<Mat, VisionError> {
        let mut img = self.background.try_clone()?;
        let half = ROBOT_SIZE_MM / 2.0;
        let body = Rect { x0: -half, y0: -half, x1: half, y1: half };
        let (home, away) = if self.cfg.home_is_blue { (ColourClass::Blue, ColourClass::Yellow) } else { (ColourClass::Yellow, ColourClass::Blue) };
        for r in &truth.robots {
            let Some(p) = r.pose else { continue };
            let (x, y, t) = (p.x_mm, p.y_mm, p.theta_rad);
            self.polygon(&mut img, &Self::rect_at(x, y, t, &body), BODY)?;
            let (team, layout) = if r.team == Team::Home as i32 {
                (home, LAYOUTS.get(r.robot_id as usize).copied().unwrap_or([None, None]))
            } else {
                (away, OPPONENT_LAYOUT)
            };
            self.polygon(&mut img, &Self::rect_at(x, y, t, &TEAM_PATCH), paint(team))?;
            for (slot, colour) in SLOTS.iter().zip(layout) {
                if let Some(colour) = colour {
                    self.polygon(&mut img, &Self::rect_at(x, y, t, slot), paint(colour))?;
                }
            }
        }
        if let Some(b) = truth.ball.as_ref().and_then(|b| b.position) {
            let r = (BALL_RADIUS_MM * self.mapping.scale_at(b.x_mm, b.y_mm) * f64::from(1 << SHIFT)) as i32;
            imgproc::circle(&mut img, self.px(b.x_mm, b.y_mm), r, paint(ColourClass::Ball), -1, LINE_AA, SHIFT)?;
        }
        if self.cfg.blur_sigma_px > 0.0 {
            let mut blurred = Mat::default();
            imgproc::gaussian_blur(&img, &mut blurred, Size::new(0, 0), self.cfg.blur_sigma_px, 0.0, opencv::core::BORDER_REPLICATE)?;
            img = blurred;
        }
        self.expose(&mut img, frame)?;
        Ok(img)
    }

    /// Uneven light and sensor noise, seeded by the camera seed and frame.
    fn expose(&self, img: &mut Mat, frame: u64) -> Result<(), VisionError> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let data = img.data_bytes_mut()?;
        let mut noise = vec![0u8; data.len() * 2];
        if self.cfg.noise_sigma > 0.0 {
            rng.fill_bytes(&mut noise);
        }
        // Triangular noise (sum of two uniforms) with the requested sigma.
        let amplitude = self.cfg.noise_sigma * 6f64.sqrt();
        let scale = (amplitude / 255.0 * 256.0) as i32;
        for (i, px) in data.iter_mut().enumerate() {
            let g = i32::from(self.gain[i / 3]);
            let n = if self.cfg.noise_sigma > 0.0 { (i32::from(noise[2 * i]) + i32::from(noise[2 * i + 1]) - 255) * scale / 256 } else { 0 };
            *px = ((i32::from(*px) * g >> 8) + n).clamp(0, 255) as u8;
        }
        Ok(())
    }

    /// Encode a frame as JPEG for `/camera/image`.
    pub fn encode_jpeg(img: &Mat, quality: i32) -> Result<Vec<u8>, VisionError> {
        let mut buf = Vector::<u8>::new();
        let params = Vector::<i32>::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
        opencv::imgcodecs::imencode(".jpg", img, &mut buf, &params)?;
        Ok(buf.to_vec())
    }
}
