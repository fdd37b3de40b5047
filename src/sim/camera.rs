//! The synthetic camera: renders ground truth as an overhead camera sees a
//! real MiroSot field (black matte surface, white walls and lines), with our
//! robots' five patch layouts, the opponents' tops and the orange ball, then
//! adds the realism knobs, all seeded: sensor noise, uneven lighting, focus
//! blur, optional lens distortion, optional motion blur and camera latency.
//! Drawing goes through OpenCV; the result is what vision reads, like real
//! footage.

use opencv::core::{Mat, Point, Scalar, Size, Vector, CV_8UC3};
use opencv::imgproc::{self, LINE_AA};
use opencv::prelude::*;
use std::collections::VecDeque;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::field::*;
use crate::msg::v1::{ColourClass, SimTruth, Team};
use crate::vision::geometry::{FieldCalibration, Lens, Mapping};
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
    /// Radial lens distortion k1 (OpenCV's model, focal length = image
    /// width); 0 is a perfect lens, -0.1 a typical wide-angle barrel.
    pub lens_k1: f64,
    /// Exposure time for motion blur, ms (0 = none): moving robots and the
    /// ball smear along their path over the exposure.
    pub motion_blur_ms: f64,
    /// Time from exposure to the frame reaching the pipeline, ms: each frame
    /// shows the world as it was this long ago.
    pub latency_ms: f64,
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
            lens_k1: 0.0,
            motion_blur_ms: 0.0,
            latency_ms: 0.0,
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
    /// Per-byte light gain in 1/256, from vignetting and gradient.
    gain: Vec<u16>,
    /// Sensor noise for two frames, drawn once; each frame reads one
    /// frame's worth from a seeded offset.
    noise: Vec<i8>,
    /// Remap tables from the distorted image to the drawn one.
    distortion: Option<(Mat, Mat)>,
    /// Recent truths, oldest first, for latency and motion blur.
    history: VecDeque<SimTruth>,
}

impl SyntheticCamera {
    pub fn new(cfg: CameraConfig) -> Result<SyntheticCamera, VisionError> {
        let mapping = FieldCalibration::default_for(cfg.width_px, cfg.height_px).mapping()?;
        for (name, v) in [("motion_blur_ms", cfg.motion_blur_ms), ("latency_ms", cfg.latency_ms)] {
            if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
                return Err(VisionError::Geometry(format!("camera {name} must be between 0 and 1000, got {v}")));
            }
        }
        if !(cfg.lens_k1.is_finite() && (-0.5..=0.5).contains(&cfg.lens_k1)) {
            return Err(VisionError::Geometry(format!("camera lens_k1 must be between -0.5 and 0.5, got {}", cfg.lens_k1)));
        }
        let mut cam = SyntheticCamera { cfg, mapping, background: Mat::default(), gain: Vec::new(), noise: Vec::new(), distortion: None, history: VecDeque::new() };
        cam.background = cam.draw_field()?;
        let (w, h) = (cfg.width_px as usize, cfg.height_px as usize);
        cam.gain = (0..w * h)
            .flat_map(|i| {
                let (x, y) = ((i % w) as f64 / w as f64 - 0.5, (i / w) as f64 / h as f64 - 0.5);
                let g = cfg.brightness * (1.0 - cfg.vignetting * (x * x + y * y) * 2.0) * (1.0 - cfg.gradient * (x + 0.5));
                [(g.clamp(0.05, 1.5) * 256.0) as u16; 3]
            })
            .collect();
        cam.noise = noise_table(cfg.noise_sigma, cfg.seed, 2 * w * h * 3);
        if let Some(lens) = cam.lens() {
            cam.distortion = Some(distortion_maps(&lens, cfg.width_px, cfg.height_px)?);
        }
        Ok(cam)
    }

    /// The lens this camera has, as a team would calibrate it; `None` for a
    /// perfect lens.
    pub fn lens(&self) -> Option<Lens> {
        lens_for(&self.cfg)
    }

    /// The camera latency in nanoseconds.
    pub fn latency_ns(&self) -> u64 {
        (self.cfg.latency_ms * 1e6).round() as u64
    }

    /// Forget the frames seen so far.
    pub fn clear(&mut self) {
        self.history.clear();
    }

    /// Take the frame of the world at `truth`: the image shows the world one
    /// latency ago, smeared over the exposure when motion blur is on.
    pub fn capture(&mut self, truth: &SimTruth, frame: u64) -> Result<Mat, VisionError> {
        let now = truth.header.map_or(0, |h| h.log_time_ns);
        self.history.push_back(truth.clone());
        let keep_ns = self.latency_ns() + (self.cfg.motion_blur_ms * 1e6) as u64;
        while self.history.len() > 2 && self.history.get(1).is_some_and(|t| t.header.map_or(0, |h| h.log_time_ns) + keep_ns <= now) {
            self.history.pop_front();
        }
        let shown_at = now.saturating_sub(self.latency_ns());
        let mut img = if self.cfg.motion_blur_ms > 0.0 {
            let start = shown_at.saturating_sub((self.cfg.motion_blur_ms * 1e6) as u64);
            let times = [start, (start + shown_at) / 2, shown_at];
            let mut sum = Mat::default();
            for (k, t) in times.iter().enumerate() {
                let sub = self.draw(&self.truth_at(*t))?;
                if k == 0 {
                    sum = sub;
                } else {
                    let mut out = Mat::default();
                    let w = 1.0 / (k + 1) as f64;
                    opencv::core::add_weighted(&sum, 1.0 - w, &sub, w, 0.0, &mut out, -1)?;
                    sum = out;
                }
            }
            sum
        } else {
            self.draw(&self.truth_at(shown_at))?
        };
        self.finish(&mut img, frame)?;
        Ok(img)
    }

    /// The world at `t`, interpolated between the truths around it.
    fn truth_at(&self, t: u64) -> SimTruth {
        let time = |s: &SimTruth| s.header.map_or(0, |h| h.log_time_ns);
        let after = self.history.iter().position(|s| time(s) >= t);
        match after {
            None => self.history.back().cloned().unwrap_or_default(),
            Some(0) => self.history[0].clone(),
            Some(i) => {
                let (a, b) = (&self.history[i - 1], &self.history[i]);
                let f = (t - time(a)) as f64 / (time(b) - time(a)).max(1) as f64;
                interpolate(a, b, f)
            }
        }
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

    /// Render one frame of `truth` with no latency or motion blur; `frame`
    /// seeds its noise.
    pub fn render(&self, truth: &SimTruth, frame: u64) -> Result<Mat, VisionError> {
        let mut img = self.draw(truth)?;
        self.finish(&mut img, frame)?;
        Ok(img)
    }

    /// The scene as drawn: field, robots, ball; no optics or sensor yet.
    fn draw(&self, truth: &SimTruth) -> Result<Mat, VisionError> {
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
        Ok(img)
    }

    /// Optics and sensor: focus blur, lens distortion, light and noise.
    fn finish(&self, img: &mut Mat, frame: u64) -> Result<(), VisionError> {
        if self.cfg.blur_sigma_px > 0.0 {
            let mut blurred = Mat::default();
            // A kernel of about three sigmas each side, at least 3x3.
            let k = ((self.cfg.blur_sigma_px * 3.0).ceil() as i32 * 2 + 1).max(3);
            imgproc::gaussian_blur(&*img, &mut blurred, Size::new(k, k), self.cfg.blur_sigma_px, 0.0, opencv::core::BORDER_REPLICATE)?;
            *img = blurred;
        }
        if let Some((map_x, map_y)) = &self.distortion {
            let mut distorted = Mat::default();
            imgproc::remap(&*img, &mut distorted, map_x, map_y, imgproc::INTER_LINEAR, opencv::core::BORDER_CONSTANT, paint(ColourClass::Field))?;
            *img = distorted;
        }
        self.expose(img, frame)
    }

    /// Uneven light and sensor noise, seeded by the camera seed and frame.
    fn expose(&self, img: &mut Mat, frame: u64) -> Result<(), VisionError> {
        let data = img.data_bytes_mut()?;
        let n = data.len();
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let offset = if self.noise.len() > n { (rng.next_u64() % (self.noise.len() - n) as u64) as usize } else { 0 };
        let noise = self.noise.get(offset..offset + n).unwrap_or(&[]);
        if noise.len() == n {
            for ((p, g), z) in data.iter_mut().zip(&self.gain[..n]).zip(noise) {
                *p = ((((u32::from(*p) * u32::from(*g)) >> 8) as i32) + i32::from(*z)).clamp(0, 255) as u8;
            }
        } else {
            for (p, g) in data.iter_mut().zip(&self.gain[..n]) {
                *p = ((u32::from(*p) * u32::from(*g)) >> 8).min(255) as u8;
            }
        }
        Ok(())
    }

    /// This frame's `/camera/image` and `/camera/frame` of a world at
    /// `truth`: the camera [`capture`](SyntheticCamera::capture)s it (with
    /// its latency and motion blur), or, for a world without a camera, a
    /// frame record alone. Every simulated world takes its pictures here.
    pub fn frame_messages(
        camera: Option<&mut SyntheticCamera>,
        truth: &SimTruth,
        ctx: &crate::runtime::Ctx,
        jpeg_quality: i32,
        source_without_camera: &str,
    ) -> Result<(Option<crate::msg::foxglove::CompressedImage>, crate::msg::v1::CameraFrame), VisionError> {
        let (image, width_px, height_px, latency_ns, source) = match camera {
            Some(camera) => {
                let img = camera.capture(truth, ctx.frame)?;
                let data = Self::encode_jpeg(&img, jpeg_quality)?;
                let image = crate::msg::jpeg_image(ctx.log_time_ns, data);
                (Some(image), camera.cfg.width_px, camera.cfg.height_px, camera.latency_ns(), "sim camera")
            }
            None => (None, 0, 0, 0, source_without_camera),
        };
        let frame = crate::msg::v1::CameraFrame {
            header: ctx.header(),
            width_px,
            height_px,
            source: source.to_owned(),
            dropped_frames: 0,
            capture_latency_ns: latency_ns,
        };
        Ok((image, frame))
    }

    /// Encode a frame as JPEG for `/camera/image`.
    pub fn encode_jpeg(img: &Mat, quality: i32) -> Result<Vec<u8>, VisionError> {
        crate::vision::jpeg::encode(img, quality)
    }
}

/// `len` samples of triangular noise (the sum of two uniforms) with
/// standard deviation `sigma`, from a seeded generator; empty for no noise.
fn noise_table(sigma: f64, seed: u64, len: usize) -> Vec<i8> {
    if sigma <= 0.0 {
        return Vec::new();
    }
    let amplitude = (sigma * 6f64.sqrt()).min(127.0);
    let mut state = ChaCha8Rng::seed_from_u64(seed).next_u64();
    let mut out = Vec::with_capacity(len);
    while out.len() < len {
        let bits = splitmix64(&mut state);
        for k in 0..4 {
            let pair = (bits >> (16 * k)) as u32;
            let u = f64::from(pair & 0xFF) + f64::from((pair >> 8) & 0xFF) - 255.0;
            out.push((u / 255.0 * amplitude).round() as i8);
        }
    }
    out.truncate(len);
    out
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The lens of a camera configuration: focal length = image width, centred.
pub fn lens_for(cfg: &CameraConfig) -> Option<Lens> {
    (cfg.lens_k1 != 0.0).then(|| {
        let f = f64::from(cfg.width_px);
        Lens { fx: f, fy: f, cx: f64::from(cfg.width_px) / 2.0, cy: f64::from(cfg.height_px) / 2.0, k1: cfg.lens_k1, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 }
    })
}

/// Remap tables that turn the drawn (ideal) image into what the lens makes
/// of it: each distorted pixel looks up where the ideal lens would have put
/// it, which is exactly what `undistortPoints` computes.
fn distortion_maps(lens: &Lens, width_px: u32, height_px: u32) -> Result<(Mat, Mat), VisionError> {
    use opencv::core::CV_32F;
    let (w, h) = (width_px as i32, height_px as i32);
    let mut map_x = Mat::new_rows_cols_with_default(h, w, CV_32F, Scalar::all(0.0))?;
    let mut map_y = Mat::new_rows_cols_with_default(h, w, CV_32F, Scalar::all(0.0))?;
    for v in 0..h {
        for u in 0..w {
            let (x, y) = lens.undistort_point(f64::from(u), f64::from(v));
            *map_x.at_2d_mut::<f32>(v, u)? = x as f32;
            *map_y.at_2d_mut::<f32>(v, u)? = y as f32;
        }
    }
    Ok((map_x, map_y))
}

/// The world a fraction `f` of the way from `a` to `b`.
fn interpolate(a: &SimTruth, b: &SimTruth, f: f64) -> SimTruth {
    let mix = |x: f64, y: f64| x + (y - x) * f;
    let mut out = b.clone();
    for (r, ra) in out.robots.iter_mut().zip(&a.robots) {
        if let (Some(p), Some(pa)) = (&mut r.pose, ra.pose) {
            let dtheta = crate::geom::wrap_angle(p.theta_rad - pa.theta_rad);
            *p = crate::msg::v1::Pose2 { x_mm: mix(pa.x_mm, p.x_mm), y_mm: mix(pa.y_mm, p.y_mm), theta_rad: p.theta_rad - dtheta * (1.0 - f) };
        }
    }
    if let (Some(bb), Some(ba)) = (out.ball.as_mut().and_then(|x| x.position.as_mut()), a.ball.and_then(|x| x.position)) {
        *bb = crate::msg::v1::Point2 { x_mm: mix(ba.x_mm, bb.x_mm), y_mm: mix(ba.y_mm, bb.y_mm) };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{Point2, Pose2, TruthBall, TruthRobot};

    fn at(frame: u64) -> SimTruth {
        let x = -500.0 + 20.0 * frame as f64;
        SimTruth {
            header: crate::msg::header(frame, frame * 30_000_000),
            robots: vec![TruthRobot { team: Team::Home as i32, robot_id: 1, pose: Some(Pose2 { x_mm: x, y_mm: 100.0, theta_rad: 0.3 }), ..Default::default() }],
            ball: Some(TruthBall { position: Some(Point2 { x_mm: -x, y_mm: -50.0 }), velocity: None }),
            dead_time_s: 0.0,
        }
    }

    fn bytes(m: &Mat) -> Vec<u8> {
        m.data_bytes().expect("bytes").to_vec()
    }

    #[test]
    fn a_late_camera_shows_the_world_one_latency_ago_with_this_frames_noise() {
        let mut late = SyntheticCamera::new(CameraConfig { latency_ms: 60.0, ..CameraConfig::default() }).expect("camera");
        let still = SyntheticCamera::new(CameraConfig::default()).expect("camera");
        let mut shown = Vec::new();
        for f in 0..6 {
            shown = bytes(&late.capture(&at(f), f).expect("capture"));
        }
        assert!(shown == bytes(&still.render(&at(3), 5).expect("render")));
        assert!(shown != bytes(&still.render(&at(5), 5).expect("render")));
        assert_eq!(late.latency_ns(), 60_000_000);
    }

    #[test]
    fn motion_blur_smears_a_moving_robot_and_leaves_a_still_scene_alone() {
        let cfg = CameraConfig { motion_blur_ms: 20.0, noise_sigma: 0.0, ..CameraConfig::default() };
        let mut blurred = SyntheticCamera::new(cfg).expect("camera");
        let sharp = SyntheticCamera::new(CameraConfig { noise_sigma: 0.0, ..CameraConfig::default() }).expect("camera");
        blurred.capture(&at(0), 0).expect("capture");
        let moving = bytes(&blurred.capture(&at(1), 1).expect("capture"));
        assert!(moving != bytes(&sharp.render(&at(1), 1).expect("render")));
        let mut still = SyntheticCamera::new(cfg).expect("camera");
        still.capture(&at(1), 0).expect("capture");
        let mut again = at(1);
        again.header = crate::msg::header(1, 30_000_000);
        let same = bytes(&still.capture(&again, 1).expect("capture"));
        let reference = bytes(&sharp.render(&at(1), 1).expect("render"));
        let worst = same.iter().zip(&reference).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
        assert!(worst <= 1, "a still scene changed by up to {worst} grey levels");
    }

    #[test]
    fn lens_distortion_pulls_the_corners_in_and_is_refused_when_absurd() {
        let plain = SyntheticCamera::new(CameraConfig::default()).expect("camera");
        let barrel = SyntheticCamera::new(CameraConfig { lens_k1: -0.15, ..CameraConfig::default() }).expect("camera");
        assert!(plain.lens().is_none());
        assert_eq!(barrel.lens().map(|l| l.k1), Some(-0.15));
        assert!(bytes(&plain.render(&at(2), 2).expect("render")) != bytes(&barrel.render(&at(2), 2).expect("render")));
        assert!(SyntheticCamera::new(CameraConfig { lens_k1: 2.0, ..CameraConfig::default() }).is_err());
        assert!(SyntheticCamera::new(CameraConfig { latency_ms: -1.0, ..CameraConfig::default() }).is_err());
    }
}
