//! The synthetic camera: renders ground truth as an overhead camera sees a
//! real MiroSot field (black matte surface, white walls and lines), with
//! both teams' robot tops as the vision description has them and the orange
//! ball, then adds the realism knobs, all seeded: sensor noise, uneven
//! lighting and a colour cast, focus blur, optional lens distortion, motion
//! blur and camera latency, and optionally a wooden surround with orange
//! things lying beyond the walls.
//! Drawing goes through OpenCV; the result is what vision reads, like real
//! footage.

use opencv::core::{Mat, Point, Scalar, Size, Vector, CV_8UC3};
use opencv::imgproc::{self, LINE_AA};
use opencv::prelude::*;
use std::collections::VecDeque;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::field::*;
use crate::msg::v1::{SimTruth, Team};
use crate::msg::Msg;
use crate::camera::geometry::{FieldCalibration, Lens, Mapping};
use crate::camera::tops::{Layer, Paint, TeamTops, Tops};
use crate::camera::CameraError;

/// What lies around the field, beyond the walls.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Surround {
    /// Black, like the field.
    #[default]
    Black,
    /// A wooden floor, in the ball's hue.
    Wood,
}

/// How the camera's frames are encoded as H.264 (the run configuration's
/// name for the camera model's settings).
pub use crate::camera::h264::H264Settings;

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
    /// Gain per channel, blue, green, red: a warm light is [0.8, 1.0, 1.15].
    pub cast_bgr: [f64; 3],
    /// How much of the image the field fills: 1 is the default framing, 0.8
    /// zooms out and shows more of the surround.
    pub framing: f64,
    pub surround: Surround,
    /// Orange things (ball-sized and larger) lying beyond the walls.
    pub orange_things: u32,
    /// The camera's height above the field centre, mm: robot tops (their
    /// height in the tops) and the ball appear pushed away from the centre
    /// by parallax. 0 is a camera infinitely far away, with no parallax.
    pub height_mm: f64,
    /// The field's own colour, BGR, before any light: a matte black.
    #[serde(skip_serializing_if = "is_default_floor")]
    pub floor_bgr: [f64; 3],
    /// Blotches across the floor: the standard deviation, in grey levels,
    /// of a smooth variation of its colour (0 = an even floor).
    #[serde(skip_serializing_if = "is_zero")]
    pub floor_texture: f64,
    /// Ceiling lamps mirrored in the floor, at seeded places: each lights a
    /// round area more brightly (everything under it) and gives the floor a
    /// sheen in its own colour.
    #[serde(skip_serializing_if = "is_zero_u32")]
    pub lamps: u32,
    /// A lamp's extra light at its centre, as a multiple of the base light.
    #[serde(skip_serializing_if = "is_zero")]
    pub lamp_gain: f64,
    /// A lamp's radius (where its light falls to 1/e), as a share of the
    /// image width.
    #[serde(skip_serializing_if = "is_zero")]
    pub lamp_radius: f64,
    /// A lamp's colour: its light's gain per channel, blue, green, red.
    #[serde(skip_serializing_if = "is_white")]
    pub lamp_bgr: [f64; 3],
    /// The floor's sheen at a lamp's centre, grey levels, in the lamp's
    /// colour: how a matte black floor takes the light's hue.
    #[serde(skip_serializing_if = "is_zero")]
    pub lamp_sheen: f64,
    /// Daylight through windows on the left: extra light at the image's left
    /// edge, as a multiple of the base light, falling off to 1/e over
    /// `window_reach` of the width, in the colour `window_bgr`. A negative
    /// reach puts the windows on the right.
    #[serde(skip_serializing_if = "is_zero")]
    pub window_gain: f64,
    #[serde(skip_serializing_if = "is_zero")]
    pub window_reach: f64,
    #[serde(skip_serializing_if = "is_white")]
    pub window_bgr: [f64; 3],
    /// The robots' sides, BGR, seen past the top from a camera at a height
    /// (`height_mm`); none: not drawn.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side_bgr: Option<[f64; 3]>,
    /// Specks on every top, each a pixel or two of one of the robot's own
    /// patch colours or the ball's, where the top is black: the stray edge
    /// pixels real tops show.
    #[serde(skip_serializing_if = "is_zero_u32")]
    pub specks: u32,
    /// Hand each frame on uncompressed (`foxglove.RawImage`, bgr8) instead
    /// of as JPEG, so vision reads the pixels as drawn. What-if forks, whose
    /// logs keep no images, skip the codec's two passes this way; a log of
    /// raw frames is about 30 times larger.
    #[serde(skip_serializing_if = "is_false")]
    pub raw_frames: bool,
    /// Hand each frame on as H.264 (`foxglove.CompressedVideo` on
    /// `/camera/video`) with these settings instead of as JPEG: a log about
    /// ten times smaller (`--camera-codec h264`). Absent: JPEG, as every
    /// log recorded before it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub h264: Option<crate::camera::h264::H264Settings>,
}

fn is_false(v: &bool) -> bool {
    !*v
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_zero_u32(v: &u32) -> bool {
    *v == 0
}

fn is_white(v: &[f64; 3]) -> bool {
    *v == [1.0, 1.0, 1.0]
}

fn is_default_floor(v: &[f64; 3]) -> bool {
    *v == FLOOR_BGR
}

/// A simulated camera's `/camera/image` of one frame, if it has a camera:
/// JPEG (`foxglove.CompressedImage`), H.264 (`foxglove.CompressedVideo`)
/// or raw (`foxglove.RawImage`).
#[derive(Clone, Debug, PartialEq)]
pub struct Picture(pub Option<Msg>);

impl crate::runtime::IntoMsgs for Picture {
    fn topics() -> Vec<crate::msg::Topic> {
        vec![crate::msg::Topic::CameraImage, crate::msg::Topic::CameraVideo]
    }
    fn into_msgs(self, out: &mut Vec<Msg>) {
        out.extend(self.0);
    }
}

/// The field's colour of the default camera, BGR.
pub const FLOOR_BGR: [f64; 3] = [18.0, 18.0, 18.0];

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
            cast_bgr: [1.0, 1.0, 1.0],
            framing: 1.0,
            surround: Surround::Black,
            orange_things: 0,
            height_mm: 0.0,
            floor_bgr: FLOOR_BGR,
            floor_texture: 0.0,
            lamps: 0,
            lamp_gain: 0.0,
            lamp_radius: 0.0,
            lamp_bgr: [1.0, 1.0, 1.0],
            lamp_sheen: 0.0,
            window_gain: 0.0,
            window_reach: 0.0,
            window_bgr: [1.0, 1.0, 1.0],
            side_bgr: None,
            specks: 0,
            raw_frames: false,
            h264: None,
        }
    }
}

/// The paints the camera knows, by colour class name (BGR).
pub const PAINTS: [(&str, [f64; 3]); 9] = [
    ("ball", [0.0, 128.0, 255.0]),
    ("yellow", [0.0, 220.0, 255.0]),
    ("blue", [255.0, 90.0, 0.0]),
    ("green", [60.0, 200.0, 40.0]),
    ("pink", [200.0, 60.0, 255.0]),
    ("cyan", [230.0, 220.0, 20.0]),
    ("red", [40.0, 30.0, 215.0]),
    ("purple", [170.0, 40.0, 110.0]),
    ("white", [235.0, 235.0, 235.0]),
];

/// The paint of colour class `name` in `paints`.
fn paint_in(paints: &[(String, [f64; 3])], name: &str) -> Result<Scalar, CameraError> {
    paints.iter().find(|(n, _)| n == name).map(|(_, c)| Scalar::new(c[0], c[1], c[2], 0.0)).ok_or_else(|| {
        CameraError::Geometry(format!(
            "the synthetic camera has no paint for colour class {name:?}; it paints {}",
            paints.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
        ))
    })
}

const FIELD: Scalar = Scalar::new(18.0, 18.0, 18.0, 0.0);
const BALL: Scalar = Scalar::new(0.0, 128.0, 255.0, 0.0);

/// The field calibration of a camera: the synthetic camera's framing at its
/// resolution, zoomed by `framing` about the image centre.
pub fn field_for(cfg: &CameraConfig) -> FieldCalibration {
    let mut f = FieldCalibration::default_for(cfg.width_px, cfg.height_px);
    let (cu, cv) = (f64::from(cfg.width_px) / 2.0, f64::from(cfg.height_px) / 2.0);
    for c in &mut f.corners_px {
        *c = [cu + (c[0] - cu) * cfg.framing, cv + (c[1] - cv) * cfg.framing];
    }
    f.camera_height_mm = (cfg.height_mm > 0.0).then_some(cfg.height_mm);
    f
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
    /// The robot tops it paints: home as ours, away as theirs.
    tops: Tops,
    /// The paint of every colour class it knows, BGR.
    paints: Vec<(String, [f64; 3])>,
    /// The stream's encoder, with [`CameraConfig::h264`].
    h264: Option<crate::camera::h264::H264Encoder>,
}

impl SyntheticCamera {
    /// A camera that paints mi20's own robot tops.
    pub fn new(cfg: CameraConfig) -> Result<SyntheticCamera, CameraError> {
        SyntheticCamera::with_tops(cfg, Tops::default())
    }

    /// A camera that paints the home team's robots as `tops.ours` and the
    /// away team's as `tops.theirs`.
    pub fn with_tops(cfg: CameraConfig, tops: Tops) -> Result<SyntheticCamera, CameraError> {
        SyntheticCamera::with_paints(cfg, tops, &PAINTS)
    }

    /// A camera that paints `tops` with its own paints (BGR per colour
    /// class), as robots of another team are painted.
    pub fn with_paints(cfg: CameraConfig, tops: Tops, paints: &[(&str, [f64; 3])]) -> Result<SyntheticCamera, CameraError> {
        let paints: Vec<(String, [f64; 3])> = paints.iter().map(|(n, c)| ((*n).to_owned(), *c)).collect();
        if !(cfg.framing.is_finite() && (0.3..=1.5).contains(&cfg.framing)) {
            return Err(CameraError::Geometry(format!("camera framing must be between 0.3 and 1.5, got {}", cfg.framing)));
        }
        if !(cfg.height_mm == 0.0 || (cfg.height_mm.is_finite() && (500.0..=20000.0).contains(&cfg.height_mm))) {
            return Err(CameraError::Geometry(format!("camera height_mm must be 0 (no parallax) or 500 to 20000, got {}", cfg.height_mm)));
        }
        if !cfg.cast_bgr.iter().all(|g| g.is_finite() && (0.0..=3.0).contains(g)) {
            return Err(CameraError::Geometry(format!("camera cast_bgr gains must be between 0 and 3, got {:?}", cfg.cast_bgr)));
        }
        let (home, away) = if cfg.home_is_blue { ("blue", "yellow") } else { ("yellow", "blue") };
        for (name, _) in tops.ours.all_patches(home).chain(tops.theirs.all_patches(away)) {
            paint_in(&paints, name)?;
        }
        let mapping = field_for(&cfg).mapping()?;
        for (name, v) in [("motion_blur_ms", cfg.motion_blur_ms), ("latency_ms", cfg.latency_ms)] {
            if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
                return Err(CameraError::Geometry(format!("camera {name} must be between 0 and 1000, got {v}")));
            }
        }
        let gain_ok = |g: &f64| g.is_finite() && (0.0..=3.0).contains(g);
        let level_ok = |v: &f64| v.is_finite() && (0.0..=255.0).contains(v);
        if !(cfg.lamp_bgr.iter().all(gain_ok) && cfg.window_bgr.iter().all(gain_ok) && cfg.floor_bgr.iter().all(level_ok) && cfg.side_bgr.iter().flatten().all(level_ok)) {
            return Err(CameraError::Geometry("camera lamp_bgr and window_bgr gains must be 0 to 3, floor_bgr and side_bgr 0 to 255".to_owned()));
        }
        for (name, v, max) in [
            ("floor_texture", cfg.floor_texture, 100.0),
            ("lamp_gain", cfg.lamp_gain, 10.0),
            ("lamp_radius", cfg.lamp_radius, 2.0),
            ("lamp_sheen", cfg.lamp_sheen, 255.0),
            ("window_gain", cfg.window_gain, 10.0),
            ("window_reach", cfg.window_reach.abs(), 5.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(CameraError::Geometry(format!("camera {name} must be between 0 and {max}, got {v}")));
            }
        }
        if cfg.lamps > 64 || cfg.specks > 64 {
            return Err(CameraError::Geometry(format!("camera lamps and specks must be at most 64, got {} and {}", cfg.lamps, cfg.specks)));
        }
        if !(cfg.lens_k1.is_finite() && (-0.5..=0.5).contains(&cfg.lens_k1)) {
            return Err(CameraError::Geometry(format!("camera lens_k1 must be between -0.5 and 0.5, got {}", cfg.lens_k1)));
        }
        let mut cam =
            SyntheticCamera { cfg, mapping, background: Mat::default(), gain: Vec::new(), noise: Vec::new(), distortion: None, history: VecDeque::new(), tops, paints, h264: None };
        cam.h264 = cfg.h264.map(crate::camera::h264::H264Encoder::new).transpose()?;
        cam.background = cam.draw_field()?;
        let (w, h) = (cfg.width_px as usize, cfg.height_px as usize);
        let lamps = cam.lamp_places();
        cam.gain = (0..w * h)
            .flat_map(|i| {
                let (x, y) = ((i % w) as f64 / w as f64 - 0.5, (i / w) as f64 / h as f64 - 0.5);
                let g = cfg.brightness * (1.0 - cfg.vignetting * (x * x + y * y) * 2.0) * (1.0 - cfg.gradient * (x + 0.5));
                let (lamp, window) = cam.extra_light(&lamps, x + 0.5, y + 0.5);
                std::array::from_fn::<u16, 3, _>(|k| {
                    let extra = cfg.brightness * (lamp * cfg.lamp_bgr[k] + window * cfg.window_bgr[k]);
                    ((g * cfg.cast_bgr[k] + extra).clamp(0.05, 4.0) * 256.0) as u16
                })
            })
            .collect();
        cam.noise = noise_table(cfg.noise_sigma, cfg.seed, 2 * w * h * 3);
        if let Some(lens) = cam.lens() {
            cam.distortion = Some(distortion_maps(&lens, cfg.width_px, cfg.height_px)?);
        }
        Ok(cam)
    }

    /// Where the lamps are mirrored in the floor, as shares of the image's
    /// width and height: seeded, within its middle 80 %.
    fn lamp_places(&self) -> Vec<(f64, f64)> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ 0x1A4D_5EED);
        let mut unit = || 0.1 + 0.8 * f64::from(rng.next_u32() % 10_000) / 10_000.0;
        (0..self.cfg.lamps).map(|_| (unit(), unit())).collect()
    }

    /// The lamps' and the window's extra light at a point given as shares
    /// of the image's width and height.
    fn extra_light(&self, lamps: &[(f64, f64)], x: f64, y: f64) -> (f64, f64) {
        let aspect = f64::from(self.cfg.height_px) / f64::from(self.cfg.width_px);
        let lamp = if lamps.is_empty() || self.cfg.lamp_radius <= 0.0 {
            0.0
        } else {
            let r2 = self.cfg.lamp_radius * self.cfg.lamp_radius;
            self.cfg.lamp_gain * lamps.iter().map(|&(u, v)| (-((x - u).powi(2) + ((y - v) * aspect).powi(2)) / r2).exp()).sum::<f64>()
        };
        let reach = self.cfg.window_reach;
        let window = match reach {
            r if self.cfg.window_gain > 0.0 && r > 0.0 => self.cfg.window_gain * (-x / r).exp(),
            r if self.cfg.window_gain > 0.0 && r < 0.0 => self.cfg.window_gain * (-(1.0 - x) / -r).exp(),
            _ => 0.0,
        };
        (lamp, window)
    }

    /// The floor as drawn before the light: its colour, its blotches and
    /// the lamps' sheen; `None` for the default camera's even black.
    fn floor(&self) -> Result<Option<Mat>, CameraError> {
        let c = &self.cfg;
        if c.floor_bgr == FLOOR_BGR && c.floor_texture == 0.0 && (c.lamps == 0 || c.lamp_sheen == 0.0) {
            return Ok(None);
        }
        let (w, h) = (c.width_px as usize, c.height_px as usize);
        // Blotches: a coarse seeded grid, smoothly enlarged; one grey value
        // and a smaller one per channel in each cell.
        let (gw, gh) = (16usize, 12usize);
        let mut rng = ChaCha8Rng::seed_from_u64(c.seed ^ 0xF100_125E);
        let mut uniform = || f64::from(rng.next_u32() % 20_001) / 10_000.0 - 1.0;
        let mut coarse = Mat::new_rows_cols_with_default(gh as i32, gw as i32, opencv::core::CV_32FC3, Scalar::all(0.0))?;
        for px in coarse.data_typed_mut::<opencv::core::Vec3f>()? {
            let grey = uniform();
            *px = opencv::core::Vec3f::from(std::array::from_fn(|_| (c.floor_texture * 1.7 * (grey + 0.4 * uniform())) as f32));
        }
        let mut blotches = Mat::default();
        imgproc::resize(&coarse, &mut blotches, Size::new(w as i32, h as i32), 0.0, 0.0, imgproc::INTER_CUBIC)?;
        let blotch = blotches.data_typed::<opencv::core::Vec3f>()?;
        let lamps = self.lamp_places();
        let mut img = Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC3, Scalar::all(0.0))?;
        let data = img.data_bytes_mut()?;
        for i in 0..w * h {
            let (x, y) = ((i % w) as f64 / w as f64, (i / w) as f64 / h as f64);
            let (lamp, _) = self.extra_light(&lamps, x, y);
            let sheen = if c.lamp_gain > 0.0 { c.lamp_sheen * lamp / c.lamp_gain } else { 0.0 };
            for k in 0..3 {
                let v = c.floor_bgr[k] + f64::from(blotch[i][k]) + sheen * c.lamp_bgr[k];
                data[3 * i + k] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
        Ok(Some(img))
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
    pub fn capture(&mut self, truth: &SimTruth, frame: u64) -> Result<Mat, CameraError> {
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

    /// Paint `tops` from now on.
    pub fn set_tops(&mut self, tops: Tops) -> Result<(), CameraError> {
        let paints: Vec<(&str, [f64; 3])> = self.paints.iter().map(|(n, c)| (n.as_str(), *c)).collect();
        *self = SyntheticCamera::with_paints(self.cfg, tops, &paints)?;
        Ok(())
    }

    /// The field calibration this camera's pictures have.
    pub fn field(&self) -> FieldCalibration {
        let mut f = field_for(&self.cfg);
        f.lens = self.lens();
        f
    }

    fn px(&self, x: f64, y: f64) -> Point {
        let (u, v) = self.mapping.to_image(x, y);
        Point::new((u * f64::from(1 << SHIFT)).round() as i32, (v * f64::from(1 << SHIFT)).round() as i32)
    }

    fn line(&self, img: &mut Mat, a: (f64, f64), b: (f64, f64)) -> Result<(), CameraError> {
        imgproc::line(img, self.px(a.0, a.1), self.px(b.0, b.1), WHITE, 2, LINE_AA, SHIFT)?;
        Ok(())
    }

    fn polygon(&self, img: &mut Mat, corners: &[(f64, f64)], colour: Scalar) -> Result<(), CameraError> {
        let pts: Vector<Point> = corners.iter().map(|&(x, y)| self.px(x, y)).collect();
        imgproc::fill_convex_poly(img, &pts, colour, LINE_AA, SHIFT)?;
        Ok(())
    }

    fn draw_field(&self) -> Result<Mat, CameraError> {
        let (w, h) = (self.cfg.width_px as i32, self.cfg.height_px as i32);
        let floor = self.floor()?;
        let mut img = match &floor {
            Some(f) => f.try_clone()?,
            None => Mat::new_rows_cols_with_default(h, w, CV_8UC3, FIELD)?,
        };
        let (l, wd) = (MIROSOT.half_length_mm(), MIROSOT.half_width_mm());
        let c = MIROSOT.corner_triangle_mm;
        if self.cfg.surround == Surround::Wood {
            self.draw_surround(&mut img, floor.as_ref())?;
        }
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
        let r = (MIROSOT.centre_circle_radius_mm * self.mapping.scale_at(0.0, 0.0) * f64::from(1 << SHIFT)) as i32;
        imgproc::circle(&mut img, centre, r, WHITE, 2, LINE_AA, SHIFT)?;
        for side in [-1.0, 1.0] {
            let gx = side * l;
            for (depth, width) in [(MIROSOT.goal_area_depth_mm, MIROSOT.goal_area_width_mm), (MIROSOT.penalty_area_depth_mm, MIROSOT.penalty_area_width_mm)] {
                let ix = gx - side * depth;
                let hw = width / 2.0;
                self.line(&mut img, (gx, hw), (ix, hw))?;
                self.line(&mut img, (ix, hw), (ix, -hw))?;
                self.line(&mut img, (ix, -hw), (gx, -hw))?;
            }
            // The goal behind the line, with its back wall.
            let (hw, back) = (MIROSOT.goal_width_mm / 2.0, gx + side * MIROSOT.goal_depth_mm);
            self.line(&mut img, (gx, hw), (back, hw))?;
            self.line(&mut img, (back, hw), (back, -hw))?;
            self.line(&mut img, (back, -hw), (gx, -hw))?;
        }
        Ok(img)
    }

    /// A wooden floor beyond the walls (planks in the ball's hue, with
    /// grain), the field's black inside them, and orange things on the wood.
    fn draw_surround(&self, img: &mut Mat, floor: Option<&Mat>) -> Result<(), CameraError> {
        let (w, h) = (self.cfg.width_px as usize, self.cfg.height_px as usize);
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ 0x005E_ED0F_0A4E);
        let plank_px = 14.0 * f64::from(self.cfg.width_px) / 640.0;
        {
            let data = img.data_bytes_mut()?;
            let shades: Vec<f64> = (0..=(h as f64 / plank_px) as usize + 1).map(|_| 0.75 + 0.35 * (rng.next_u32() % 1000) as f64 / 1000.0).collect();
            for y in 0..h {
                let shade = shades[(y as f64 / plank_px) as usize];
                for x in 0..w {
                    let grain = 0.9 + 0.1 * ((x as f64 * 0.21 + (y as f64 * 0.7).sin() * 3.0).sin());
                    let g = shade * grain;
                    let px = &mut data[(y * w + x) * 3..(y * w + x) * 3 + 3];
                    px.copy_from_slice(&[(55.0 * g) as u8, (100.0 * g) as u8, (150.0 * g).min(255.0) as u8]);
                }
            }
        }
        // The playing surface and the goals black, to 35 mm beyond the wall
        // lines: the 25 mm walls and their shadow.
        let inside = crate::field::FieldGeometry::MIROSOT.grown_outline(35.0);
        // Seen from a camera at a height, the 50 mm walls hide the floor
        // just beyond them.
        let pts: Vector<Point> = inside
            .iter()
            .map(|&(x, y)| {
                let (x, y) = self.mapping.ground(x, y, 50.0);
                self.px(x, y)
            })
            .collect();
        let polygons = Vector::<Vector<Point>>::from_iter([pts]);
        match floor {
            None => imgproc::fill_poly(img, &polygons, FIELD, LINE_AA, SHIFT, Point::new(0, 0))?,
            Some(floor) => {
                let mut mask = Mat::new_rows_cols_with_default(img.rows(), img.cols(), opencv::core::CV_8UC1, Scalar::all(0.0))?;
                imgproc::fill_poly(&mut mask, &polygons, Scalar::all(255.0), imgproc::LINE_8, SHIFT, Point::new(0, 0))?;
                floor.copy_to_masked(img, &mask)?;
            }
        }
        // Orange things on the wood: at least 150 mm beyond the walls, from
        // ball-sized up to three times its diameter, some elongated.
        let mut placed = 0;
        let mut tries = 0;
        while placed < self.cfg.orange_things && tries < 10_000 {
            tries += 1;
            let u = f64::from(rng.next_u32() % self.cfg.width_px);
            let v = f64::from(rng.next_u32() % self.cfg.height_px);
            let (x, y) = self.mapping.to_field(&[(u, v)])?[0];
            let beyond = (x.abs() - MIROSOT.half_length_mm()).max(y.abs() - MIROSOT.half_width_mm());
            let beside_goal = y.abs() < MIROSOT.goal_width_mm / 2.0 + 150.0 && x.abs() < MIROSOT.half_length_mm() + MIROSOT.goal_depth_mm + 150.0;
            if beyond < 150.0 || beside_goal {
                continue;
            }
            let size = 1.0 + 2.0 * f64::from(rng.next_u32() % 1000) / 1000.0;
            let stretch = if rng.next_u32() % 2 == 0 { 1.0 } else { 1.8 };
            let r = BALL_RADIUS_MM * size * self.mapping.scale_at(x, y);
            let axes = Size::new((r * stretch) as i32 * (1 << SHIFT), r as i32 * (1 << SHIFT));
            let angle = f64::from(rng.next_u32() % 180);
            imgproc::ellipse(img, self.px(x, y), axes, angle, 0.0, 360.0, BALL, -1, LINE_AA, SHIFT)?;
            placed += 1;
        }
        Ok(())
    }

    /// A top's specks: each a pixel or two of one of the robot's patch
    /// colours or the ball's, where the top is black, seeded by the frame
    /// and the robot.
    fn draw_specks(
        &self,
        img: &mut Mat,
        layers: &[Layer],
        tops: &TeamTops,
        robot_id: u32,
        at: &dyn Fn((f64, f64), f64) -> (f64, f64),
        (frame, index): (u64, usize),
    ) -> Result<(), CameraError> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ frame.wrapping_mul(0x5BEC_C0FF) ^ (index as u64).wrapping_mul(0x9E37_79B9));
        let mut colours: Vec<&str> = tops.patches_of(robot_id).iter().map(|p| p.colour.as_str()).collect();
        colours.push("ball");
        let half = tops.size_mm / 2.0;
        for _ in 0..self.cfg.specks {
            for _ in 0..8 {
                let mut unit = || f64::from(rng.next_u32() % 10_000) / 10_000.0 * 2.0 - 1.0;
                let q = (unit() * half, unit() * half);
                if TeamTops::paint_at(layers, q.0, q.1) != Some(&Paint::Dark) {
                    continue;
                }
                let colour = paint_in(&self.paints, colours[rng.next_u32() as usize % colours.len()])?;
                let (x, y) = at(q, tops.height_mm);
                let radius = 8 + (rng.next_u32() % 8) as i32;
                imgproc::circle(img, self.px(x, y), radius, colour, -1, LINE_AA, SHIFT)?;
                break;
            }
        }
        Ok(())
    }

    /// Render one frame of `truth` with no latency or motion blur; `frame`
    /// seeds its noise.
    pub fn render(&self, truth: &SimTruth, frame: u64) -> Result<Mat, CameraError> {
        let mut img = self.draw(truth)?;
        self.finish(&mut img, frame)?;
        Ok(img)
    }

    /// The scene as drawn: field, robots, ball; no optics or sensor yet.
    fn draw(&self, truth: &SimTruth) -> Result<Mat, CameraError> {
        let mut img = self.background.try_clone()?;
        let (home, away) = if self.cfg.home_is_blue { ("blue", "yellow") } else { ("yellow", "blue") };
        let frame = truth.header.map_or(0, |h| h.frame);
        // The robots' sides first: a top hides its neighbour's side.
        if let Some(side) = self.cfg.side_bgr.filter(|_| self.cfg.height_mm > 0.0) {
            for r in &truth.robots {
                let Some(p) = r.pose else { continue };
                let tops = if r.team == Team::Home as i32 { &self.tops.ours } else { &self.tops.theirs };
                let (s, c) = p.theta_rad.sin_cos();
                let half = tops.size_mm / 2.0;
                let square = [(-half, -half), (half, -half), (half, half), (-half, half)];
                let at = |(px, py): (f64, f64), height: f64| self.mapping.ground(p.x_mm + c * px - s * py, p.y_mm + s * px + c * py, height);
                let corners: Vec<(f64, f64)> = square.iter().map(|&q| at(q, 0.0)).chain(square.iter().map(|&q| at(q, tops.height_mm))).collect();
                self.polygon(&mut img, &convex_hull(&corners), Scalar::new(side[0], side[1], side[2], 0.0))?;
            }
        }
        for (index, r) in truth.robots.iter().enumerate() {
            let Some(p) = r.pose else { continue };
            let (tops, team) = if r.team == Team::Home as i32 { (&self.tops.ours, home) } else { (&self.tops.theirs, away) };
            let (s, c) = p.theta_rad.sin_cos();
            let h = tops.height_mm;
            let at = |(px, py): (f64, f64), height: f64| self.mapping.ground(p.x_mm + c * px - s * py, p.y_mm + s * px + c * py, height);
            let layers = tops.layers(r.robot_id, team);
            for layer in &layers {
                let colour = match &layer.paint {
                    Paint::Dark => BODY,
                    Paint::Class(name) => paint_in(&self.paints, name)?,
                };
                let outline: Vec<(f64, f64)> = layer.outline.iter().map(|&q| at(q, h)).collect();
                if is_convex(&outline) {
                    self.polygon(&mut img, &outline, colour)?;
                } else {
                    let pts: Vector<Point> = outline.iter().map(|&(x, y)| self.px(x, y)).collect();
                    imgproc::fill_poly(&mut img, &Vector::<Vector<Point>>::from_iter([pts]), colour, LINE_AA, SHIFT, Point::new(0, 0))?;
                }
            }
            if self.cfg.specks > 0 {
                self.draw_specks(&mut img, &layers, tops, r.robot_id, &at, (frame, index))?;
            }
        }
        if let Some(b) = truth.ball.as_ref().and_then(|b| b.position) {
            // The ball's outline is where its centre's height is.
            let (bx, by) = self.mapping.ground(b.x_mm, b.y_mm, BALL_RADIUS_MM);
            let grow = if self.cfg.height_mm > 0.0 { self.cfg.height_mm / (self.cfg.height_mm - BALL_RADIUS_MM) } else { 1.0 };
            let r = (BALL_RADIUS_MM * grow * self.mapping.scale_at(bx, by) * f64::from(1 << SHIFT)) as i32;
            imgproc::circle(&mut img, self.px(bx, by), r, BALL, -1, LINE_AA, SHIFT)?;
        }
        Ok(img)
    }

    /// Optics and sensor: focus blur, lens distortion, light and noise.
    fn finish(&self, img: &mut Mat, frame: u64) -> Result<(), CameraError> {
        if self.cfg.blur_sigma_px > 0.0 {
            let mut blurred = Mat::default();
            // A kernel of about three sigmas each side, at least 3x3.
            let k = ((self.cfg.blur_sigma_px * 3.0).ceil() as i32 * 2 + 1).max(3);
            imgproc::gaussian_blur(&*img, &mut blurred, Size::new(k, k), self.cfg.blur_sigma_px, 0.0, opencv::core::BORDER_REPLICATE)?;
            *img = blurred;
        }
        if let Some((map_x, map_y)) = &self.distortion {
            let mut distorted = Mat::default();
            imgproc::remap(&*img, &mut distorted, map_x, map_y, imgproc::INTER_LINEAR, opencv::core::BORDER_CONSTANT, FIELD)?;
            *img = distorted;
        }
        self.expose(img, frame)
    }

    /// Draw the sensor noise as a match of seed `seed` would, where it was
    /// `was` (the camera's seed holds the match's).
    pub fn reseed(&mut self, was: u64, seed: u64) {
        self.cfg.seed ^= was ^ seed;
    }

    /// Uneven light and sensor noise, seeded by the camera seed and frame.
    fn expose(&self, img: &mut Mat, frame: u64) -> Result<(), CameraError> {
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
    /// its latency and motion blur) and hands it on as JPEG (or raw, with
    /// [`CameraConfig::raw_frames`]), or, for a world without a camera, a
    /// frame record alone. Every simulated world takes its pictures here.
    pub fn frame_messages(
        camera: Option<&mut SyntheticCamera>,
        truth: &SimTruth,
        ctx: &crate::runtime::Ctx,
        jpeg_quality: i32,
        source_without_camera: &str,
    ) -> Result<(Picture, crate::msg::v1::CameraFrame), CameraError> {
        let (image, width_px, height_px, latency_ns, source) = match camera {
            Some(camera) => {
                let img = camera.capture(truth, ctx.frame)?;
                let image = if camera.cfg.raw_frames {
                    Msg::RawImage(crate::camera::image::mat_to_raw(&img, ctx.log_time_ns)?)
                } else {
                    Self::encoded_frame(&img, ctx.log_time_ns, camera.h264.as_mut(), jpeg_quality)?
                };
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
        Ok((Picture(image), frame))
    }

    /// Encode a frame as JPEG for `/camera/image`.
    pub fn encode_jpeg(img: &Mat, quality: i32) -> Result<Vec<u8>, CameraError> {
        crate::camera::jpeg::encode(img, quality)
    }

    /// A frame as a log holds it at `log_time_ns`: the stream's next access
    /// unit on `/camera/video` when there is an H.264 encoder, else a JPEG
    /// at `jpeg_quality` on `/camera/image`. Every writer of camera frames
    /// (the simulated camera, `import`, a fork's log) encodes here.
    pub fn encoded_frame(img: &Mat, log_time_ns: u64, h264: Option<&mut crate::camera::h264::H264Encoder>, jpeg_quality: i32) -> Result<Msg, CameraError> {
        Ok(match h264 {
            Some(encoder) => Msg::CompressedVideo(crate::msg::h264_frame(log_time_ns, encoder.encode(img)?.data)),
            None => Msg::CompressedImage(crate::msg::jpeg_image(log_time_ns, Self::encode_jpeg(img, jpeg_quality)?)),
        })
    }
}

/// Whether a polygon is convex (its turns all one way).
fn is_convex(pts: &[(f64, f64)]) -> bool {
    let n = pts.len();
    let turn = |i: usize| {
        let (a, b, c) = (pts[i], pts[(i + 1) % n], pts[(i + 2) % n]);
        (b.0 - a.0) * (c.1 - b.1) - (b.1 - a.1) * (c.0 - b.0)
    };
    let turns: Vec<f64> = (0..n).map(turn).filter(|t| t.abs() > 1e-9).collect();
    turns.iter().all(|t| *t > 0.0) || turns.iter().all(|t| *t < 0.0)
}

/// The convex hull of points (Andrew's monotone chain), counter-clockwise.
fn convex_hull(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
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
fn distortion_maps(lens: &Lens, width_px: u32, height_px: u32) -> Result<(Mat, Mat), CameraError> {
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
