//! The vision stage: pixels in, Snapshot out, on OpenCV. Pure code: images
//! arrive as messages, calibrations as values.
//!
//! * [`colour`]: named HSV colour classes compiled into a BGR lookup table.
//! * [`blobs`]: one-pass segmentation inside the field mask and connected
//!   regions.
//! * [`geometry`]: pixels to field millimetres (homography, lens).
//! * [`tops`]: what each team's robots look like from above, as data.
//! * [`identify`]: the match function with the black-space check, over
//!   whatever tops are described.
//! * [`walls`]: the field corners from the white walls of a picture.
//! * [`truth`]: a Snapshot from the simulator's ground truth instead.

pub mod blobs;
pub mod calibration;
pub mod colour;
pub mod debug;
pub mod geometry;
pub mod identify;
pub mod jpeg;
pub mod tops;
pub mod truth;
pub mod walls;

use opencv::core::{Mat, Vector};
use opencv::prelude::*;

use crate::field::BALL_RADIUS_MM;
use crate::msg::foxglove::{CompressedImage, RawImage};
use crate::msg::v1::{Blob, Blobs, BallDetection, OpponentDetection, Point2, Pose2, RobotDetection, Snapshot, TeamColour};
use crate::runtime::{Ctx, Current, Stage, StageError};
use colour::{ColourCalibration, Lut};
use geometry::{FieldCalibration, Mapping};
use identify::{identify, FieldBlob, MatchConfig, TeamModel};
use tops::Tops;

/// What can go wrong in vision.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("{file}: colour calibration: {reason}")]
    Calibration { file: String, reason: String },
    #[error("field calibration: {0}")]
    Geometry(String),
    #[error("image: {0}")]
    Image(String),
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Blob size limits per class, in pixels (at the calibration's scale).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SizeLimits {
    /// Blobs smaller than this share of the expected area are noise.
    pub min_share: f64,
    /// Blobs larger than this multiple of the expected area are not patches
    /// (two patches grown together are refused rather than misplaced). At 3,
    /// a patch touching a white line still counts: the line's blurred,
    /// chroma-bled edge takes its colour (at 2.2 such patches were lost).
    pub max_share: f64,
}

impl Default for SizeLimits {
    fn default() -> Self {
        SizeLimits { min_share: 0.3, max_share: 3.0 }
    }
}

/// Everything vision needs to know.
#[derive(Clone, Debug)]
pub struct VisionConfig {
    pub colours: ColourCalibration,
    pub field: FieldCalibration,
    pub our_colour: TeamColour,
    pub matching: MatchConfig,
    pub sizes: SizeLimits,
    /// What both teams' robots look like from above.
    pub tops: Tops,
}

impl VisionConfig {
    pub fn default_for(width_px: u32, height_px: u32) -> VisionConfig {
        VisionConfig {
            colours: ColourCalibration::default_for_sim(),
            field: FieldCalibration::default_for(width_px, height_px),
            our_colour: TeamColour::Yellow,
            matching: MatchConfig::default(),
            sizes: SizeLimits::default(),
            tops: Tops::default(),
        }
    }

    /// The colour class names of our team patch and theirs.
    pub fn team_classes(&self) -> (&str, &str) {
        let (ours, theirs) = if self.our_colour == TeamColour::Blue { ("blue", "yellow") } else { ("yellow", "blue") };
        (self.tops.ours.team_colour(ours), self.tops.theirs.team_colour(theirs))
    }

    /// Every colour class vision needs, with what needs it.
    pub fn needed_classes(&self) -> Vec<(&str, String)> {
        let (ours, theirs) = self.team_classes();
        let mut out = vec![("ball", "the ball".to_owned()), (ours, "ours.team_patch".to_owned()), (theirs, "theirs.team_patch".to_owned())];
        for (i, r) in self.tops.ours.robots.iter().enumerate() {
            for (k, p) in r.patches.iter().enumerate() {
                out.push((p.colour.as_str(), format!("ours.robots[{i}] (id {}).patches[{k}]", r.id)));
            }
        }
        out
    }
}

/// How far beyond the walls and goals the field mask reaches, mm: the
/// thickness of a MiroSot wall (25 mm) and a little for a calibration a
/// pixel off, so that the floor beyond the walls stays out.
pub const MASK_MARGIN_MM: f64 = 30.0;

/// Compiled vision: the lookup table, the mapping, our robots' model, the
/// blob size limits and the field mask.
pub struct Vision {
    cfg: VisionConfig,
    lut: Lut,
    mapping: Mapping,
    ours: TeamModel,
    /// Their team patch's class.
    theirs: u8,
    ball: u8,
    /// The ball's expected area, px.
    ball_px: f64,
    /// Area limits in pixels per class index; `None` for classes no patch
    /// and no ball has, whose blobs are dropped.
    limits: Vec<Option<(f64, f64)>>,
    /// Per image row, the pixels inside the field mask.
    spans: Vec<(u32, u32)>,
    /// Our patches all lie within this of the robot's centre, mm.
    own_top_mm: f64,
    /// Height above the floor per class index, mm: a top's for patch
    /// classes, the ball's centre for the ball.
    heights: Vec<f64>,
}

/// What vision found in one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Seen {
    pub blobs: Vec<Blob>,
    pub snapshot: Snapshot,
    pub rejected: Rejected,
    /// The opponents the vision description expects.
    pub expected_opponents: u32,
}

/// Blobs inside the field mask that vision dropped, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Rejected {
    pub too_small: u32,
    pub too_large: u32,
    /// Of a class that no patch and no ball has.
    pub unused_class: u32,
}

impl Seen {
    /// The `/vision/blobs` message of this image.
    pub fn blobs_message(&self, header: Option<crate::msg::v1::Header>) -> Blobs {
        Blobs {
            header,
            blobs: self.blobs.clone(),
            rejected_small: self.rejected.too_small,
            rejected_large: self.rejected.too_large,
            rejected_unused_class: self.rejected.unused_class,
            expected_opponents: self.expected_opponents,
        }
    }
}

impl Vision {
    pub fn new(cfg: VisionConfig) -> Result<Vision, VisionError> {
        let lut = cfg.colours.lut()?;
        let mapping = cfg.field.mapping()?;
        cfg.tops.check("the vision description")?;
        // A class's index, if the calibration gives it boxes.
        let class = |n: &str| lut.index_of(n).filter(|_| cfg.colours.classes.contains_key(n));
        for (name, by) in cfg.needed_classes() {
            if class(name).is_none() {
                return Err(VisionError::Geometry(format!("colour class {name:?} ({by}) is not in the colour calibration")));
            }
        }
        // Every needed class is there now.
        let (our_team, their_team) = cfg.team_classes();
        let index = |n: &str| class(n).unwrap_or_default();
        let ours = TeamModel::compile(&cfg.tops.ours, index(our_team), class).map_err(|e| VisionError::Geometry(format!("ours: {e}")))?;
        let (theirs, ball) = (index(their_team), index("ball"));
        // Per class index: the expected areas in pixels at the scale of the
        // field centre (of the ball, and of every patch either team's tops
        // describe), and the height above the floor.
        let s = mapping.scale_at(0.0, 0.0);
        let px = |mm2: f64| mm2 * s * s;
        let ball_px = px(std::f64::consts::PI * BALL_RADIUS_MM * BALL_RADIUS_MM);
        let mut areas: Vec<Option<(f64, f64)>> = vec![None; 256];
        let mut heights = vec![0.0; 256];
        for (tops, team) in [(&cfg.tops.theirs, their_team), (&cfg.tops.ours, our_team)] {
            for (name, p) in tops.all_patches(team) {
                if let Some(c) = class(name).map(usize::from) {
                    let a = px(p.area_mm2());
                    areas[c] = Some(areas[c].map_or((a, a), |(lo, hi)| (lo.min(a), hi.max(a))));
                    heights[c] = tops.height_mm;
                }
            }
        }
        areas[usize::from(ball)] = Some((ball_px, ball_px));
        heights[usize::from(ball)] = BALL_RADIUS_MM;
        let limits = areas.into_iter().map(|a| a.map(|(lo, hi)| (cfg.sizes.min_share * lo, cfg.sizes.max_share * hi))).collect();
        let spans = field_spans(&mapping, &cfg.field, cfg.tops.ours.height_mm.max(cfg.tops.theirs.height_mm))?;
        let own_top_mm = cfg.tops.ours.all_patches(our_team).map(|(_, p)| p.centre().0.hypot(p.centre().1)).fold(0.0, f64::max) + 10.0;
        Ok(Vision { cfg, lut, mapping, ours, theirs, ball, ball_px, limits, spans, own_top_mm, heights })
    }

    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }

    /// Per image row, the pixels `[x0, x1)` vision reads.
    pub fn field_spans(&self) -> &[(u32, u32)] {
        &self.spans
    }

    /// Run vision on a BGR image.
    pub fn process(&self, image: &Mat, ctx: &Ctx) -> Result<Seen, VisionError> {
        self.process_near(image, ctx, None)
    }

    /// Run vision on a BGR image; `ball_near` is where the ball was last
    /// seen, which breaks ties between ball-coloured blobs.
    pub fn process_near(&self, image: &Mat, ctx: &Ctx, ball_near: Option<(f64, f64)>) -> Result<Seen, VisionError> {
        if image.typ() != opencv::core::CV_8UC3 {
            return Err(VisionError::Image(format!("expected an 8-bit BGR image, got OpenCV type {}", image.typ())));
        }
        let (w, h) = (image.cols() as usize, image.rows() as usize);
        if w == 0 || h == 0 {
            return Err(VisionError::Image("the image is empty".to_owned()));
        }
        let (fw, fh) = (self.cfg.field.width_px as usize, self.cfg.field.height_px as usize);
        if (w, h) != (fw, fh) {
            return Err(VisionError::Geometry(format!("the field calibration is for {fw}x{fh} images, this one is {w}x{h}")));
        }
        let step = image.step1(0)? * image.elem_size1();
        let bytes = image.data_bytes()?;
        let found = blobs::find_blobs(bytes, w, h, step, &self.lut, Some(&self.spans));

        let mut rejected = Rejected::default();
        let sized: Vec<&blobs::PixelBlob> = found
            .iter()
            .filter(|b| {
                let area = f64::from(b.area);
                match self.limits.get(usize::from(b.class)).copied().flatten() {
                    None => rejected.unused_class += 1,
                    Some((lo, _)) if area < lo => rejected.too_small += 1,
                    Some((_, hi)) if area > hi => rejected.too_large += 1,
                    Some(_) => return true,
                }
                false
            })
            .collect();
        let mut field = self.mapping.to_field(&sized.iter().map(|b| (b.cx, b.cy)).collect::<Vec<_>>())?;
        // Robot tops and the ball's centre stand above the floor.
        for (b, f) in sized.iter().zip(field.iter_mut()) {
            let h = self.heights.get(usize::from(b.class)).copied().unwrap_or(0.0);
            *f = self.mapping.lift(f.0, f.1, h);
        }
        let field_blobs: Vec<FieldBlob> = sized
            .iter()
            .zip(&field)
            .map(|(b, f)| FieldBlob { class: b.class, x_mm: f.0, y_mm: f.1, area_px: b.area })
            .collect();
        let identified = identify(&field_blobs, &self.ours, &self.cfg.matching);
        let robots = self
            .ours
            .robots
            .iter()
            .map(|m| m.id)
            .map(|id| match identified.iter().find(|r| r.robot_id == id) {
                Some(r) => RobotDetection {
                    robot_id: id,
                    seen: true,
                    pose: Some(Pose2 { x_mm: r.x_mm, y_mm: r.y_mm, theta_rad: r.theta_rad }),
                    confidence: (-r.error_mm / 3.0).exp(),
                    match_error_mm: r.error_mm,
                },
                None => RobotDetection { robot_id: id, seen: false, ..Default::default() },
            })
            .collect();
        let skip = [self.ball, self.ours.team, self.theirs];
        let reach = 0.8 * self.cfg.tops.theirs.size_mm;
        let opponents = opponent_tops(&field_blobs, self.theirs, &skip, &identified, reach, self.own_top_mm)
            .into_iter()
            .map(|(x, y, area)| OpponentDetection { position: Some(Point2 { x_mm: x, y_mm: y }), area_px: area })
            .collect();
        let ball = self.choose_ball(&sized, &field, ball_near).map(|i| Point2 { x_mm: field[i].0, y_mm: field[i].1 });
        let blobs = sized
            .iter()
            .zip(&field)
            .map(|(b, f)| Blob {
                colour: Lut::enum_of(b.class) as i32,
                centre_x_px: b.cx,
                centre_y_px: b.cy,
                area_px: b.area,
                min_x_px: b.min_x,
                min_y_px: b.min_y,
                max_x_px: b.max_x,
                max_y_px: b.max_y,
                field: Some(Point2 { x_mm: f.0, y_mm: f.1 }),
                class_name: self.lut.name_of(b.class).to_owned(),
            })
            .collect();
        Ok(Seen {
            blobs,
            snapshot: Snapshot {
                header: ctx.header(),
                robots,
                ball: Some(BallDetection { seen: ball.is_some(), position: ball }),
                opponents,
                our_colour: self.cfg.our_colour as i32,
            },
            rejected,
            expected_opponents: self.expected_opponents(),
        })
    }

    /// The opponents the description expects: as many as it lists, or as
    /// many as ours when it lists none.
    pub fn expected_opponents(&self) -> u32 {
        let t = &self.cfg.tops;
        (if t.theirs.robots.is_empty() { t.ours.robots.len() } else { t.theirs.robots.len() }) as u32
    }

    /// The ball among the ball-coloured blobs: the one closest to the
    /// ball's expected size and round shape, and near where it was last
    /// seen. Returns its index in `blobs`.
    fn choose_ball(&self, blobs: &[&blobs::PixelBlob], field: &[(f64, f64)], near: Option<(f64, f64)>) -> Option<usize> {
        /// Distance from the last position that costs as much as being
        /// twice the expected size.
        const NEAR_MM: f64 = 400.0;
        /// A ball smeared by motion blur is still at least this round; a
        /// sliver of orange along a wall is not.
        const MIN_ASPECT: f64 = 0.4;
        let cost = |i: usize| {
            let b = blobs[i];
            let size = (f64::from(b.area) / self.ball_px).ln().abs();
            let (bw, bh) = (f64::from(b.max_x - b.min_x), f64::from(b.max_y - b.min_y));
            // A disc fills pi/4 of its box, and its box is square.
            let fill = (f64::from(b.area) / (std::f64::consts::FRAC_PI_4 * bw * bh)).min(1.0);
            let aspect = bw.min(bh) / bw.max(bh);
            let shape = 1.0 - fill * aspect;
            let distance = near.map_or(0.0, |(x, y)| (field[i].0 - x).hypot(field[i].1 - y) / NEAR_MM * std::f64::consts::LN_2);
            (aspect >= MIN_ASPECT).then_some(size + shape + distance)
        };
        (0..blobs.len())
            .filter(|&i| blobs[i].class == self.ball)
            .filter_map(|i| cost(i).map(|c| (c, i)))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, i)| i)
    }
}

/// The field mask: per image row, the pixels inside the walls and goals
/// grown by [`MASK_MARGIN_MM`], through the lens, and with a camera height
/// grown further by where a top `top_mm` high at the walls appears.
fn field_spans(mapping: &Mapping, field: &FieldCalibration, top_mm: f64) -> Result<Vec<(u32, u32)>, VisionError> {
    use crate::field::{HALF_LENGTH_MM, HALF_WIDTH_MM};
    let (l, w) = field.size_mm.map_or((HALF_LENGTH_MM, HALF_WIDTH_MM), |(l, w)| (l / 2.0, w / 2.0));
    let corners = crate::field::grown_outline(l, w, MASK_MARGIN_MM);
    // Each edge in 10 mm steps, so a bending lens bends the outline too.
    let mut outline: Vector<opencv::core::Point> = Vector::new();
    for (i, a) in corners.iter().enumerate() {
        let b = corners[(i + 1) % corners.len()];
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 10.0).ceil().max(1.0) as usize;
        for k in 0..n {
            let f = k as f64 / n as f64;
            let (x, y) = mapping.ground(a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f, top_mm);
            let (u, v) = mapping.to_pixel(x, y);
            outline.push(opencv::core::Point::new((u * 16.0).round() as i32, (v * 16.0).round() as i32));
        }
    }
    let (width, height) = (field.width_px as i32, field.height_px as i32);
    let mut mask = Mat::new_rows_cols_with_default(height, width, opencv::core::CV_8UC1, opencv::core::Scalar::all(0.0))?;
    let polygons: Vector<Vector<opencv::core::Point>> = Vector::from_iter([outline]);
    opencv::imgproc::fill_poly(&mut mask, &polygons, opencv::core::Scalar::all(255.0), opencv::imgproc::LINE_8, 4, opencv::core::Point::new(0, 0))?;
    let data = mask.data_bytes()?;
    let w = width as usize;
    Ok((0..height as usize)
        .map(|y| {
            let row = &data[y * w..(y + 1) * w];
            match (row.iter().position(|&p| p != 0), row.iter().rposition(|&p| p != 0)) {
                (Some(a), Some(b)) => (a as u32, b as u32 + 1),
                _ => (0, 0),
            }
        })
        .collect())
}

/// Opponents, found by their team patch. Where their team patch sits on
/// their top we may not know, so each one is placed at the area-weighted
/// centroid of its whole coloured top: its team patch and every other patch
/// within `reach_mm` of it (not of a class in `skip`), nearer to it than to
/// another opponent's, and not within `own_top_mm` of one of our identified
/// robots. Returns (x, y, area in pixels) per opponent.
pub fn opponent_tops(blobs: &[FieldBlob], opponent: u8, skip: &[u8], ours: &[identify::Identified], reach_mm: f64, own_top_mm: f64) -> Vec<(f64, f64, f64)> {
    let teams: Vec<&FieldBlob> = blobs.iter().filter(|b| b.class == opponent).collect();
    let mut sums: Vec<(f64, f64, f64)> =
        teams.iter().map(|b| (b.x_mm * f64::from(b.area_px), b.y_mm * f64::from(b.area_px), f64::from(b.area_px))).collect();
    let dist = |a: &FieldBlob, b: &FieldBlob| (a.x_mm - b.x_mm).hypot(a.y_mm - b.y_mm);
    for b in blobs.iter().filter(|b| b.class != opponent && !skip.contains(&b.class)) {
        if ours.iter().any(|r| (r.x_mm - b.x_mm).hypot(r.y_mm - b.y_mm) < own_top_mm) {
            continue;
        }
        let nearest = teams.iter().enumerate().map(|(i, t)| (dist(t, b), i)).min_by(|x, y| x.0.total_cmp(&y.0));
        if let Some((d, i)) = nearest
            && d < reach_mm
        {
            let w = f64::from(b.area_px);
            sums[i].0 += b.x_mm * w;
            sums[i].1 += b.y_mm * w;
            sums[i].2 += w;
        }
    }
    teams.iter().zip(sums).map(|(t, (x, y, w))| (x / w, y / w, f64::from(t.area_px))).collect()
}

/// Colour, and no EXIF orientation: camera frames are never rotated.
pub const IMREAD_FLAGS: i32 = opencv::imgcodecs::IMREAD_COLOR | opencv::imgcodecs::IMREAD_IGNORE_ORIENTATION;

/// Decode an encoded image to BGR: JPEG through TurboJPEG, anything else
/// (PNG, ...) through OpenCV.
pub fn decode_image(data: &[u8]) -> Result<Mat, VisionError> {
    if data.is_empty() {
        return Err(VisionError::Image("the file is empty (0 bytes)".to_owned()));
    }
    if data.starts_with(&[0xFF, 0xD8]) {
        return jpeg::decode(data).map_err(|e| VisionError::Image(format!("{} bytes do not decode as an image: {e}", data.len())));
    }
    // A PNG states its size in its IHDR chunk: refuse a huge one before
    // OpenCV allocates it.
    if data.starts_with(b"\x89PNG\r\n\x1a\n")
        && let Some(ihdr) = data.get(16..24)
    {
        let side = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize;
        jpeg::check_size(side(&ihdr[..4]), side(&ihdr[4..]))?;
    }
    let buf = Vector::<u8>::from_slice(data);
    let mat = opencv::imgcodecs::imdecode(&buf, IMREAD_FLAGS)?;
    if mat.empty() {
        return Err(VisionError::Image(format!("{} bytes do not decode as an image", data.len())));
    }
    Ok(mat)
}

/// A raw image message as a BGR Mat.
pub fn raw_to_mat(raw: &RawImage) -> Result<Mat, VisionError> {
    let (w, h) = (raw.width as i32, raw.height as i32);
    if raw.encoding != "bgr8" || raw.data.len() != (raw.step as usize) * (raw.height as usize) || (raw.step as usize) < 3 * raw.width as usize {
        return Err(VisionError::Image(format!(
            "raw image {}x{} {:?} with {} bytes (step {}) is not a bgr8 image",
            raw.width, raw.height, raw.encoding, raw.data.len(), raw.step
        )));
    }
    let flat = Mat::from_slice(&raw.data)?;
    let shaped = flat.reshape_nd(3, &[h, w])?;
    Ok(shaped.try_clone()?)
}

/// The stage: `/camera/image` in, `/vision/blobs` and `/vision/snapshot` out.
pub struct PixelVision {
    vision: Vision,
    /// Whether the field calibration was given; if not, images of another
    /// size get the default calibration for their size.
    explicit_field: bool,
    /// Where the ball was last seen, from the frames before (so a replay
    /// of the same images finds the same balls).
    last_ball: Option<(f64, f64)>,
}

impl PixelVision {
    pub fn new(cfg: VisionConfig) -> Result<PixelVision, VisionError> {
        Ok(PixelVision { vision: Vision::new(cfg)?, explicit_field: false, last_ball: None })
    }

    /// Vision whose field calibration must match every image.
    pub fn with_field(cfg: VisionConfig) -> Result<PixelVision, VisionError> {
        Ok(PixelVision { vision: Vision::new(cfg)?, explicit_field: true, last_ball: None })
    }


    /// Without a given field, an image of another size gets the default
    /// calibration for its size; with one, [`Vision::process_near`] refuses
    /// it.
    fn fit_to(&mut self, image: &Mat) -> Result<(), VisionError> {
        let (w, h) = (image.cols() as u32, image.rows() as u32);
        let f = &self.vision.cfg.field;
        if (f.width_px, f.height_px) == (w, h) || self.explicit_field {
            return Ok(());
        }
        let mut cfg = self.vision.cfg.clone();
        cfg.field = FieldCalibration::default_for(w, h);
        self.vision = Vision::new(cfg)?;
        Ok(())
    }
}

impl Stage for PixelVision {
    type Input = (Option<Current<CompressedImage>>, Option<Current<RawImage>>);
    type Output = (Blobs, Snapshot);

    fn step(&mut self, ctx: &Ctx, (compressed, raw): Self::Input) -> Result<Self::Output, StageError> {
        let image = match (compressed, raw) {
            (Some(Current(c)), _) => decode_image(&c.data),
            (None, Some(Current(r))) => raw_to_mat(&r),
            (None, None) => return Err(StageError::failed("no /camera/image in this frame")),
        }
        .map_err(|e| StageError::failed(e.to_string()))?;
        self.fit_to(&image).map_err(|e| StageError::failed(e.to_string()))?;
        let seen = self.vision.process_near(&image, ctx, self.last_ball).map_err(|e| StageError::failed(e.to_string()))?;
        if let Some(p) = seen.snapshot.ball.and_then(|b| b.position) {
            self.last_ball = Some((p.x_mm, p.y_mm));
        }
        Ok((seen.blobs_message(ctx.header()), seen.snapshot))
    }
}
