//! The vision stage: pixels in, Snapshot out, on OpenCV. Pure code: images
//! arrive as messages, calibrations as values; the camera model (where the
//! field is, what tops look like) comes from [`crate::camera`].
//!
//! * [`colour`]: named HSV colour classes compiled into a BGR lookup table.
//! * [`blobs`]: one-pass segmentation inside the field mask and connected
//!   regions.
//! * [`template`]: identification by each described top as a whole, with
//!   the black-space check, and the reasons for every top turned down.
//! * [`identify`]: the rigid fit of patch barycentres that refines a pose.
//! * [`walls`]: the field corners from the white walls of a picture.
//! * [`truth`]: a Snapshot from the simulator's ground truth instead.

pub mod blobs;
pub mod calibration;
pub mod colour;
pub mod debug;
pub mod identify;
pub mod setup;
pub mod template;
pub mod truth;
pub mod walls;

use opencv::core::{Mat, Vector};
use opencv::prelude::*;

use crate::field::BALL_RADIUS_MM;
use crate::geom::dyadic;
use crate::msg::foxglove::{CompressedImage, CompressedVideo, RawImage};
use crate::msg::v1::{Blob, Blobs, BallDetection, ColourClass, MissingRobot, OpponentDetection, Point2, Pose2, RejectedTop, RobotDetection, Snapshot, TeamColour};
use crate::runtime::{Ctx, Current, Stage, StageError};
use colour::{ColourCalibration, Lut};
use crate::camera::geometry::{FieldCalibration, Mapping};
use crate::camera::image::{decode_image, raw_to_mat};
use template::{Matched, Reader, TeamTemplate};
pub use template::MatchConfig;
use crate::camera::tops::Tops;

/// What can go wrong in vision.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("{file}: {reason}")]
    Calibration { file: String, reason: String },
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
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

/// `/vision/blobs` logs a barycentre to 2^-10 px and its place on the field
/// to 2^-6 mm ([`dyadic`]): the log is for looking at, and full doubles
/// made the channel the largest after the camera's.
const BLOB_PX_BITS: i32 = 10;
const BLOB_MM_BITS: i32 = 6;

/// How far beyond the walls and goals the field mask reaches, mm: the
/// thickness of a MiroSot wall (25 mm) and a little for a calibration a
/// pixel off, so that the floor beyond the walls stays out.
pub const MASK_MARGIN_MM: f64 = 30.0;

/// Compiled vision: the lookup table, the mapping, both teams' templates,
/// the blob size limits and the field mask.
pub struct Vision {
    cfg: VisionConfig,
    lut: Lut,
    mapping: Mapping,
    ours: TeamTemplate,
    theirs: TeamTemplate,
    ball: u8,
    /// The ball's expected area, px.
    ball_px: f64,
    /// Area limits in pixels per class index; `None` for classes no patch
    /// and no ball has, whose blobs are dropped.
    limits: Vec<Option<(f64, f64)>>,
    /// Per image row, the pixels inside the field mask.
    spans: Vec<(u32, u32)>,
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
    /// Candidate tops turned down, and why.
    pub rejected_tops: Vec<RejectedTop>,
    /// Our robots not seen, and why.
    pub missing: Vec<MissingRobot>,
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
            rejected_tops: self.rejected_tops.clone(),
            missing_robots: self.missing.clone(),
            no_picture: String::new(),
        }
    }
}

/// A candidate top: a blob of a team's colour, where its team patch's
/// barycentre is on the field, and the template's verdict.
struct Candidate {
    /// The blob (in the sized blobs) whose barycentre it was tried at;
    /// none for a group of fragments, or a place away from a blob's
    /// barycentre (a blob of two team patches), whose size then says
    /// nothing of its patch's.
    blob: Option<usize>,
    area_px: u32,
    /// Its seed's place in the seeds, for a stable order among equals.
    order: usize,
    field: (f64, f64),
    matched: Option<Matched>,
    verdict: Result<(), String>,
}

/// Where a candidate top is tried: a team blob's barycentre, or that of a
/// group of small team blobs.
struct Seed {
    class: u8,
    blob: Option<usize>,
    cx: f64,
    cy: f64,
    area: u32,
    field: (f64, f64),
    order: usize,
}

/// The probe spacing and edge clearance of the templates at a field scale
/// of `px_per_mm`: a probe about every 0.8 px, each 0.9 px from any edge
/// (at most 3.5 mm, so that small patches keep probes on a fine camera).
fn probe_spacing(px_per_mm: f64) -> (f64, f64) {
    let px = 1.0 / px_per_mm.max(1e-6);
    ((0.8 * px).clamp(1.5, 4.0), (0.9 * px).clamp(1.0, 3.5))
}

impl Vision {
    pub fn new(cfg: VisionConfig) -> Result<Vision, VisionError> {
        let lut = cfg.colours.lut()?;
        let mapping = cfg.field.mapping()?;
        cfg.tops.check("the vision description")?;
        cfg.matching.check().map_err(|reason| VisionError::Calibration { file: "the vision description".to_owned(), reason })?;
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
        let s = mapping.scale_at(0.0, 0.0);
        let (probe_mm, clearance_mm) = probe_spacing(s);
        let ours = TeamTemplate::compile(&cfg.tops.ours, index(our_team), class, false, probe_mm, clearance_mm)
            .map_err(|e| VisionError::Geometry(format!("ours: {e}")))?;
        // Their identification colours need not be calibrated: their
        // template matches their team patch's shape alone.
        let theirs = TeamTemplate::compile(&cfg.tops.theirs, index(their_team), |n| Some(class(n).unwrap_or(template::NOT_TEAM)), true, probe_mm, clearance_mm)
            .map_err(|e| VisionError::Geometry(format!("theirs: {e}")))?;
        let ball = index("ball");
        // Inside a top, a pixel where an identification patch lies is read
        // as the nearest of our identification colours.
        let mut id_classes: Vec<u8> = ours.robots.iter().flat_map(|r| r.slots.iter().map(|s| s.0)).collect();
        id_classes.sort_unstable();
        id_classes.dedup();
        let lut = lut.with_nearest(&id_classes);
        // Per class index: the expected areas in pixels at the scale of the
        // field centre (of the ball, of both team patches and of every
        // identification patch as the templates show them), and the height
        // above the floor.
        let px = |mm2: f64| mm2 * s * s;
        let ball_px = px(std::f64::consts::PI * BALL_RADIUS_MM * BALL_RADIUS_MM);
        let mut areas: Vec<Option<(f64, f64)>> = vec![None; 256];
        let mut heights = vec![0.0; 256];
        let mut grow = |c: u8, a: f64, height: f64| {
            let c = usize::from(c);
            areas[c] = Some(areas[c].map_or((a, a), |(lo, hi)| (lo.min(a), hi.max(a))));
            heights[c] = height;
        };
        grow(theirs.team, px(theirs.team_area_mm2), cfg.tops.theirs.height_mm);
        for r in &ours.robots {
            for (c, _, area) in &r.slots {
                grow(*c, px(*area), cfg.tops.ours.height_mm);
            }
        }
        grow(ours.team, px(ours.team_area_mm2), cfg.tops.ours.height_mm);
        areas[usize::from(ball)] = Some((ball_px, ball_px));
        heights[usize::from(ball)] = BALL_RADIUS_MM;
        let limits = areas.into_iter().map(|a| a.map(|(lo, hi)| (cfg.sizes.min_share * lo, cfg.sizes.max_share * hi))).collect();
        let spans = field_spans(&mapping, &cfg.field, cfg.tops.ours.height_mm.max(cfg.tops.theirs.height_mm))?;
        Ok(Vision { cfg, lut, mapping, ours, theirs, ball, ball_px, limits, spans, heights })
    }

    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }

    /// Per image row, the pixels `[x0, x1)` vision reads.
    pub fn field_spans(&self) -> &[(u32, u32)] {
        &self.spans
    }

    /// The colour lookup table.
    pub fn lut(&self) -> &Lut {
        &self.lut
    }

    /// Run vision on a BGR image.
    pub fn process(&self, image: &Mat, ctx: &Ctx) -> Result<Seen, VisionError> {
        self.process_near(image, ctx, None)
    }

    /// The blobs of a size their class may have, the ones dropped by
    /// reason, and the team patches dropped as too small and too large (ours,
    /// theirs).
    #[allow(clippy::type_complexity)]
    fn by_size(&self, found: &[blobs::PixelBlob]) -> (Vec<blobs::PixelBlob>, Rejected, [(u32, u32); 2]) {
        let mut rejected = Rejected::default();
        let mut dropped_team = [(0u32, 0u32); 2];
        let sized: Vec<blobs::PixelBlob> = found
            .iter()
            .copied()
            .filter(|b| {
                let area = f64::from(b.area);
                let team = [self.ours.team, self.theirs.team].iter().position(|&c| c == b.class);
                match self.limits.get(usize::from(b.class)).copied().flatten() {
                    None => rejected.unused_class += 1,
                    Some((lo, _)) if area < lo => {
                        rejected.too_small += 1;
                        if let Some(t) = team {
                            dropped_team[t].0 += 1;
                        }
                    }
                    Some((_, hi)) if area > hi => {
                        rejected.too_large += 1;
                        if let Some(t) = team {
                            dropped_team[t].1 += 1;
                        }
                    }
                    Some(_) => return true,
                }
                false
            })
            .collect();
        (sized, rejected, dropped_team)
    }

    /// The `/vision/blobs` entries of the blobs kept, at their places on
    /// the field.
    fn blob_messages(&self, sized: &[blobs::PixelBlob], field: &[(f64, f64)]) -> Vec<Blob> {
        sized
            .iter()
            .zip(field)
            .map(|(b, f)| Blob {
                colour: Lut::enum_of(b.class) as i32,
                centre_x_px: dyadic(b.cx, BLOB_PX_BITS),
                centre_y_px: dyadic(b.cy, BLOB_PX_BITS),
                area_px: b.area,
                min_x_px: b.min_x,
                min_y_px: b.min_y,
                max_x_px: b.max_x,
                max_y_px: b.max_y,
                field: Some(Point2 { x_mm: dyadic(f.0, BLOB_MM_BITS), y_mm: dyadic(f.1, BLOB_MM_BITS) }),
                class_name: self.lut.name_of(b.class).to_owned(),
            })
            .collect()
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

        let (sized, rejected, dropped_team) = self.by_size(&found);
        let mut field = self.mapping.to_field(&sized.iter().map(|b| (b.cx, b.cy)).collect::<Vec<_>>())?;
        // Robot tops and the ball's centre stand above the floor.
        for (b, f) in sized.iter().zip(field.iter_mut()) {
            let h = self.heights.get(usize::from(b.class)).copied().unwrap_or(0.0);
            *f = self.mapping.lift(f.0, f.1, h);
        }
        let class_at = |u: i32, v: i32| -> (u8, u8) {
            if u < 0 || v < 0 || u as usize >= w || v as usize >= h {
                return (ColourClass::Background as u8, ColourClass::Background as u8);
            }
            let i = v as usize * step + 3 * u as usize;
            self.lut.classes_of(bytes[i], bytes[i + 1], bytes[i + 2])
        };
        let mut ours: Vec<Candidate> = Vec::new();
        let mut theirs: Vec<Candidate> = Vec::new();
        for seed in self.seeds(&found, &sized, &field)? {
            let (template, out, opponent, height) = if seed.class == self.ours.team {
                (&self.ours, &mut ours, false, self.cfg.tops.ours.height_mm)
            } else {
                (&self.theirs, &mut theirs, true, self.cfg.tops.theirs.height_mm)
            };
            let jacobian = self.jacobian(seed.field, height);
            // A blob of two team patches grown together (two robots back
            // to back) is tried at eight more places around its middle,
            // half a team patch apart: each robot's own patch lies under
            // one of them.
            let px_per_mm2 = (jacobian[0][0] * jacobian[1][1] - jacobian[0][1] * jacobian[1][0]).abs();
            let expected_px = template.team_area_mm2 * px_per_mm2;
            let a = 0.5 * expected_px.sqrt();
            let anchors: &[(f64, f64)] = if f64::from(seed.area) > 1.6 * expected_px {
                &[(0.0, 0.0), (-1.0, -1.0), (0.0, -1.0), (1.0, -1.0), (-1.0, 0.0), (1.0, 0.0), (-1.0, 1.0), (0.0, 1.0), (1.0, 1.0)]
            } else {
                &[(0.0, 0.0)]
            };
            for &(du, dv) in anchors {
                let origin = (seed.cx + a * du, seed.cy + a * dv);
                let at = if (du, dv) == (0.0, 0.0) {
                    seed.field
                } else {
                    let f = self.mapping.to_field(&[origin])?[0];
                    self.mapping.lift(f.0, f.1, height)
                };
                let reader = Reader { origin_px: origin, jacobian, class_at: &class_at };
                let matched = template::match_top(template, &reader, &colour::FORMS_BLOBS, !opponent, &self.cfg.matching);
                let verdict = match &matched {
                    Some(m) => template::verdict(template, m, &self.cfg.matching, opponent, &|c| self.lut.name_of(c).to_owned()),
                    None => Err("the template has no probes".to_owned()),
                };
                let blob = seed.blob.filter(|_| (du, dv) == (0.0, 0.0));
                out.push(Candidate { blob, area_px: seed.area, order: seed.order, field: at, matched, verdict });
            }
        }
        let mut rejected_tops = Vec::new();
        let identified = self.assign_ours(&mut ours, &sized, &field, &mut rejected_tops);
        let robots: Vec<RobotDetection> = self
            .ours
            .robots
            .iter()
            .map(|m| m.id)
            .map(|id| match identified.iter().find(|r| r.robot_id == id) {
                Some(r) => RobotDetection {
                    robot_id: id,
                    seen: true,
                    pose: Some(Pose2 { x_mm: r.x_mm, y_mm: r.y_mm, theta_rad: r.theta_rad }),
                    confidence: r.score.clamp(0.0, 1.0),
                    match_error_mm: r.error_mm,
                },
                None => RobotDetection { robot_id: id, seen: false, ..Default::default() },
            })
            .collect();
        let missing = self.missing_reasons(&robots, &ours, dropped_team[0]);
        let opponents = self.assign_theirs(&theirs, &mut rejected_tops);
        let main_class = |u: i32, v: i32| class_at(u, v).0;
        let ball = self.choose_ball(&sized, &field, ball_near, &main_class, bytes, step, w, h).map(|i| Point2 { x_mm: field[i].0, y_mm: field[i].1 });
        let blobs = self.blob_messages(&sized, &field);
        Ok(Seen {
            blobs,
            snapshot: Snapshot {
                header: ctx.header(),
                robots,
                ball: Some(BallDetection { seen: ball.is_some(), position: ball }),
                opponents,
                our_colour: self.cfg.our_colour as i32,
                expected_opponents: self.expected_opponents(),
            },
            rejected,
            expected_opponents: self.expected_opponents(),
            rejected_tops,
            missing,
        })
    }

    /// The snapshot of a frame with no picture to read (an H.264 stream
    /// before its first keyframe): every robot and the ball unseen.
    pub fn nothing_seen(&self, ctx: &Ctx) -> Snapshot {
        Snapshot {
            header: ctx.header(),
            robots: self.ours.robots.iter().map(|m| RobotDetection { robot_id: m.id, seen: false, ..Default::default() }).collect(),
            ball: Some(BallDetection { seen: false, position: None }),
            opponents: Vec::new(),
            our_colour: self.cfg.our_colour as i32,
            expected_opponents: self.expected_opponents(),
        }
    }

    /// The seeds of candidate tops: every team blob of a team patch's size
    /// (`sized`, whose field places are `field`); and, among the blobs too
    /// small or too large for one (`found`), a team blob up to twice too
    /// large (a patch grown into lit floor or a neighbour's) and groups of
    /// two or more small team blobs within a third of a top of each other
    /// that together are a patch's size (a patch broken up by dim light or
    /// glare). The template decides what each is.
    fn seeds(&self, found: &[blobs::PixelBlob], sized: &[blobs::PixelBlob], field: &[(f64, f64)]) -> Result<Vec<Seed>, VisionError> {
        let team_of = |c: u8| (c == self.ours.team || c == self.theirs.team).then_some(c);
        let mut seeds: Vec<Seed> = Vec::new();
        for (i, b) in sized.iter().enumerate() {
            if team_of(b.class).is_some() {
                seeds.push(Seed { class: b.class, blob: Some(i), cx: b.cx, cy: b.cy, area: b.area, field: field[i], order: seeds.len() });
            }
        }
        let mut extra: Vec<(u8, f64, f64, u32)> = Vec::new();
        for class in [self.ours.team, self.theirs.team] {
            let Some((lo, hi)) = self.limits.get(usize::from(class)).copied().flatten() else { continue };
            for b in found.iter().filter(|b| b.class == class && f64::from(b.area) > hi && f64::from(b.area) <= 2.0 * hi) {
                extra.push((class, b.cx, b.cy, b.area));
            }
            // Small ones, grouped greedily around the largest; none near a
            // team blob of a patch's size (the crumbs of its edge).
            let reach = self.mapping.scale_at(0.0, 0.0) * self.ours.size_mm / 3.0;
            let near_whole = |b: &blobs::PixelBlob| sized.iter().any(|w| w.class == class && (w.cx - b.cx).hypot(w.cy - b.cy) < 1.5 * reach);
            let mut small: Vec<&blobs::PixelBlob> =
                found.iter().filter(|b| b.class == class && f64::from(b.area) < lo && f64::from(b.area) >= 0.15 * lo && !near_whole(b)).collect();
            small.sort_by(|a, b| b.area.cmp(&a.area).then(a.min_y.cmp(&b.min_y)).then(a.min_x.cmp(&b.min_x)));
            let mut used = vec![false; small.len()];
            for i in 0..small.len() {
                if used[i] {
                    continue;
                }
                used[i] = true;
                let mut group = vec![small[i]];
                for k in i + 1..small.len() {
                    if !used[k] && group.iter().any(|g| (g.cx - small[k].cx).hypot(g.cy - small[k].cy) < reach) {
                        used[k] = true;
                        group.push(small[k]);
                    }
                }
                let area: u32 = group.iter().map(|g| g.area).sum();
                if group.len() >= 2 && f64::from(area) >= lo && f64::from(area) <= hi {
                    let weight = |f: &dyn Fn(&blobs::PixelBlob) -> f64| group.iter().map(|g| f(g) * f64::from(g.area)).sum::<f64>() / f64::from(area);
                    extra.push((class, weight(&|g| g.cx), weight(&|g| g.cy), area));
                }
            }
        }
        let places = self.mapping.to_field(&extra.iter().map(|e| (e.1, e.2)).collect::<Vec<_>>())?;
        for ((class, cx, cy, area), f) in extra.into_iter().zip(places) {
            let height = if class == self.ours.team { self.cfg.tops.ours.height_mm } else { self.cfg.tops.theirs.height_mm };
            seeds.push(Seed { class, blob: None, cx, cy, area, field: self.mapping.lift(f.0, f.1, height), order: seeds.len() });
        }
        Ok(seeds)
    }

    /// d(pixel) / d(field mm) near `at` for a point `height_mm` above the
    /// floor, lens and parallax included.
    fn jacobian(&self, at: (f64, f64), height_mm: f64) -> [[f64; 2]; 2] {
        let pixel = |x: f64, y: f64| {
            let (gx, gy) = self.mapping.ground(x, y, height_mm);
            self.mapping.to_pixel(gx, gy)
        };
        let o = pixel(at.0, at.1);
        let dx = pixel(at.0 + 1.0, at.1);
        let dy = pixel(at.0, at.1 + 1.0);
        [[dx.0 - o.0, dy.0 - o.0], [dx.1 - o.1, dy.1 - o.1]]
    }

    /// Our robots from the candidates: the best scores first, each id and
    /// each blob once; the poses refined by a rigid fit of the
    /// identification blobs where they fit.
    fn assign_ours(&self, candidates: &mut [Candidate], blobs: &[blobs::PixelBlob], field: &[(f64, f64)], rejected: &mut Vec<RejectedTop>) -> Vec<Identified> {
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        let score = |c: &Candidate| c.matched.as_ref().map_or(f64::NEG_INFINITY, |m| m.score);
        order.sort_by(|&a, &b| score(&candidates[b]).total_cmp(&score(&candidates[a])).then(candidates[a].order.cmp(&candidates[b].order)));
        let mut taken: Vec<Option<f64>> = vec![None; self.ours.robots.len()];
        let mut out = Vec::new();
        for i in order {
            let c = &mut candidates[i];
            if let (Ok(()), Some(m)) = (&c.verdict, &c.matched)
                && let Some(better) = taken[m.robot]
            {
                c.verdict = Err(format!("id {} already taken by a better match (scoring {better:.2})", self.ours.robots[m.robot].id));
            }
            let (Ok(()), Some(m)) = (&c.verdict, &c.matched) else {
                rejected.push(RejectedTop {
                    team: "ours".to_owned(),
                    position: Some(Point2 { x_mm: c.field.0, y_mm: c.field.1 }),
                    reason: c.verdict.clone().err().unwrap_or_default(),
                    score: score(c).max(-9.99),
                });
                continue;
            };
            let pose = match c.blob {
                Some(b) => self.pose_of(c.field, m, blobs, field, b),
                None => self.pose_of_template(c.field, m),
            };
            if out.iter().any(|o: &Identified| (o.x_mm - pose.x_mm).hypot(o.y_mm - pose.y_mm) < 0.6 * self.ours.size_mm) {
                rejected.push(RejectedTop {
                    team: "ours".to_owned(),
                    position: Some(Point2 { x_mm: c.field.0, y_mm: c.field.1 }),
                    reason: "part of a better-matching robot's top".to_owned(),
                    score: score(c).max(-9.99),
                });
                continue;
            }
            taken[m.robot] = Some(m.score);
            out.push(pose);
        }
        out.sort_by_key(|r| r.robot_id);
        out
    }

    /// A matched robot's pose: where the template put it, refined by a
    /// rigid fit of the team blob and the identification blobs that lie
    /// where the template expects them, when that fit is close.
    /// A matched robot's pose where the template put it.
    fn pose_of_template(&self, team_at: (f64, f64), m: &Matched) -> Identified {
        let (tx, ty) = self.ours.team_centre;
        let (s, c) = m.theta_rad.sin_cos();
        Identified {
            robot_id: self.ours.robots[m.robot].id,
            x_mm: team_at.0 - (c * tx - s * ty),
            y_mm: team_at.1 - (s * tx + c * ty),
            theta_rad: m.theta_rad,
            error_mm: 0.0,
            score: m.score,
        }
    }

    fn pose_of(&self, team_at: (f64, f64), m: &Matched, blobs: &[blobs::PixelBlob], field: &[(f64, f64)], team_blob: usize) -> Identified {
        let r = &self.ours.robots[m.robot];
        let (tx, ty) = self.ours.team_centre;
        // The template's pose, refined by a rigid fit of the patches'
        // barycentres where every blob it takes is its patch's size against
        // the team blob's: the barycentres of clean blobs place a top to a
        // fraction of a pixel, but a blob that a neighbouring colour bled
        // into (a patch with no black around it, a robot's coloured side)
        // or that lost its dim edge is out of proportion, and its barycentre
        // would turn the whole top.
        let team_px = f64::from(blobs[team_blob].area);
        let clean = |area_px: u32, area_mm2: f64| {
            let ratio = (f64::from(area_px) / team_px) / (area_mm2 / self.ours.team_area_mm2).max(1e-9);
            (0.75..=1.33).contains(&ratio)
        };
        let template = self.pose_of_template(team_at, m);
        let (s, c) = m.theta_rad.sin_cos();
        let mut model = vec![(0.0, 0.0)];
        let mut observed = vec![team_at];
        for (class, (sx, sy), area) in &r.slots {
            let want = (team_at.0 + c * sx - s * sy, team_at.1 + s * sx + c * sy);
            let reach = (0.5 * area.sqrt()).max(6.0);
            let near = (0..blobs.len())
                .filter(|&i| blobs[i].class == *class)
                .map(|i| ((field[i].0 - want.0).hypot(field[i].1 - want.1), i))
                .filter(|(d, _)| *d < reach)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match near {
                Some((_, i)) if clean(blobs[i].area, *area) => {
                    model.push((*sx, *sy));
                    observed.push(field[i]);
                }
                _ => return template,
            }
        }
        if model.len() < 2 {
            return template;
        }
        let (theta, (ox, oy), error) = identify::rigid_fit(&model, &observed);
        if error > self.cfg.matching.max_error_mm || crate::geom::wrap_angle(theta - m.theta_rad).abs() > 0.15 {
            return template;
        }
        // The fit maps the team barycentre's frame onto the field.
        let (s, c) = theta.sin_cos();
        let at = (ox - (c * tx - s * ty), oy - (s * tx + c * ty));
        Identified { robot_id: r.id, x_mm: at.0, y_mm: at.1, theta_rad: crate::geom::wrap_angle(theta), error_mm: error, score: m.score }
    }

    /// Why each of our robots not seen was not: the reason its best
    /// candidate was turned down, or that there was no team patch.
    fn missing_reasons(&self, robots: &[RobotDetection], candidates: &[Candidate], (small, large): (u32, u32)) -> Vec<MissingRobot> {
        let team = self.lut.name_of(self.ours.team);
        robots
            .iter()
            .filter(|r| !r.seen)
            .map(|r| {
                let k = self.ours.robots.iter().position(|t| t.id == r.robot_id).unwrap_or(0);
                // The candidate turned down that this robot's template
                // scored best on.
                let best = candidates
                    .iter()
                    .filter(|c| c.verdict.is_err())
                    .filter_map(|c| c.matched.as_ref().map(|m| (m.scores.get(k).copied().unwrap_or(f64::NEG_INFINITY), c)))
                    .max_by(|a, b| a.0.total_cmp(&b.0));
                let reason = match best {
                    Some((s, c)) => format!(
                        "its best candidate, at ({:.0}, {:.0}) mm, where it scores {:.2}: {}",
                        c.field.0,
                        c.field.1,
                        s.max(-9.99),
                        c.verdict.clone().err().unwrap_or_default()
                    ),
                    None if small + large > 0 => format!("no team patch: {small} blobs of class {team} too small and {large} too large for one"),
                    None => format!("no team patch (class {team}) inside the field that is not another robot's"),
                };
                MissingRobot { robot_id: r.robot_id, reason }
            })
            .collect()
    }

    /// The opponents: candidates whose team patch's shape matched, the best
    /// first, none within a robot's size of a better one, at most as many
    /// as described.
    fn assign_theirs(&self, candidates: &[Candidate], rejected: &mut Vec<RejectedTop>) -> Vec<OpponentDetection> {
        let score = |c: &Candidate| c.matched.as_ref().map_or(f64::NEG_INFINITY, |m| m.score);
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        order.sort_by(|&a, &b| score(&candidates[b]).total_cmp(&score(&candidates[a])).then(candidates[a].order.cmp(&candidates[b].order)));
        let limit = self.expected_opponents() as usize;
        let (tx, ty) = self.theirs.team_centre;
        let mut out: Vec<(f64, f64, f64)> = Vec::new();
        for i in order {
            let c = &candidates[i];
            let centre = c.matched.as_ref().map_or(c.field, |m| {
                let (s, k) = m.theta_rad.sin_cos();
                (c.field.0 - (k * tx - s * ty), c.field.1 - (s * tx + k * ty))
            });
            let reason = match &c.verdict {
                Err(e) => Some(e.clone()),
                Ok(()) if out.iter().any(|o| (o.0 - centre.0).hypot(o.1 - centre.1) < 0.7 * self.theirs.size_mm) => {
                    Some("part of a better-matching opponent's top".to_owned())
                }
                Ok(()) if out.len() >= limit => Some(format!("more than the {limit} opponents described; the better-matching ones are kept")),
                Ok(()) => None,
            };
            match reason {
                Some(reason) => rejected.push(RejectedTop {
                    team: "theirs".to_owned(),
                    position: Some(Point2 { x_mm: c.field.0, y_mm: c.field.1 }),
                    reason,
                    score: score(c).max(-9.99),
                }),
                None => out.push((centre.0, centre.1, f64::from(c.area_px))),
            }
        }
        out.into_iter().map(|(x, y, area)| OpponentDetection { position: Some(Point2 { x_mm: x, y_mm: y }), area_px: area }).collect()
    }

    /// The opponents the description expects: as many as it lists, or as
    /// many as ours when it lists none.
    pub fn expected_opponents(&self) -> u32 {
        let t = &self.cfg.tops;
        (if t.theirs.robots.is_empty() { t.ours.robots.len() } else { t.theirs.robots.len() }) as u32
    }

    /// The ball among the ball-coloured blobs: the one closest to the
    /// ball's expected size and round shape, and near where it was last
    /// seen, that stands out from the floor around it. Returns its index in
    /// `blobs`.
    #[allow(clippy::too_many_arguments)]
    fn choose_ball(
        &self,
        blobs: &[blobs::PixelBlob],
        field: &[(f64, f64)],
        near: Option<(f64, f64)>,
        class_at: &dyn Fn(i32, i32) -> u8,
        bytes: &[u8],
        step: usize,
        w: usize,
        h: usize,
    ) -> Option<usize> {
        /// Distance from the last position that costs as much as being
        /// twice the expected size.
        const NEAR_MM: f64 = 400.0;
        /// A ball smeared by motion blur is still at least this round; a
        /// sliver of orange along a wall is not.
        const MIN_ASPECT: f64 = 0.4;
        let cost = |i: usize| {
            let b = &blobs[i];
            let size = (f64::from(b.area) / self.ball_px).ln().abs();
            let (bw, bh) = (f64::from(b.max_x - b.min_x), f64::from(b.max_y - b.min_y));
            // A disc fills pi/4 of its box, and its box is square.
            let fill = (f64::from(b.area) / (std::f64::consts::FRAC_PI_4 * bw * bh)).min(1.0);
            let aspect = bw.min(bh) / bw.max(bh);
            let shape = 1.0 - fill * aspect;
            let distance = near.map_or(0.0, |(x, y)| (field[i].0 - x).hypot(field[i].1 - y) / NEAR_MM * std::f64::consts::LN_2);
            (aspect >= MIN_ASPECT).then_some(size + shape + distance)
        };
        let pixel = |u: i32, v: i32| -> Option<[u8; 3]> {
            (u >= 0 && v >= 0 && (u as usize) < w && (v as usize) < h).then(|| {
                let i = v as usize * step + 3 * u as usize;
                [bytes[i], bytes[i + 1], bytes[i + 2]]
            })
        };
        let stands_out = |i: usize| {
            let b = &blobs[i];
            let r = (self.ball_px / std::f64::consts::PI).sqrt();
            stands_out(b, r, &pixel, class_at, self.ball)
        };
        (0..blobs.len())
            .filter(|&i| blobs[i].class == self.ball)
            .filter_map(|i| cost(i).map(|c| (c, i)))
            .filter(|&(_, i)| stands_out(i))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, i)| i)
    }
}

/// One of our robots, found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Identified {
    pub robot_id: u32,
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
    /// RMS residual of the blob fit that refined the pose, mm (0 when the
    /// template's pose stands).
    pub error_mm: f64,
    /// The template's score.
    pub score: f64,
}

/// HSV of a BGR pixel in OpenCV's units (h 0-179, s and v 0-255).
pub fn hsv_of([b, g, r]: [u8; 3]) -> (f64, f64, f64) {
    let (b, g, r) = (f64::from(b), f64::from(g), f64::from(r));
    let v = b.max(g).max(r);
    let min = b.min(g).min(r);
    let s = if v > 0.0 { 255.0 * (v - min) / v } else { 0.0 };
    let d = (v - min).max(1e-9);
    let h = if v == r {
        60.0 * (g - b) / d
    } else if v == g {
        120.0 + 60.0 * (b - r) / d
    } else {
        240.0 + 60.0 * (r - g) / d
    };
    (h.rem_euclid(360.0) / 2.0, s, v)
}

/// Whether a ball-coloured blob stands out from what lies around it, as a
/// ball on a floor does and a patch of lit floor does not: the ring of
/// pixels at 1.8 ball radii (`radius_px`) around it is mostly not of the
/// ball's class, and is darker, less saturated or of another hue than the
/// blob's middle.
fn stands_out(b: &blobs::PixelBlob, radius_px: f64, pixel: &dyn Fn(i32, i32) -> Option<[u8; 3]>, class_at: &dyn Fn(i32, i32) -> u8, ball: u8) -> bool {
    let (cx, cy) = (b.cx, b.cy);
    let Some(centre) = pixel(cx.round() as i32, cy.round() as i32) else { return false };
    let (hc, sc, vc) = hsv_of(centre);
    let reach = 1.8 * radius_px.max(f64::from(b.max_x - b.min_x).max(f64::from(b.max_y - b.min_y)) / 2.0);
    let (mut ball_like, mut contrast, mut n) = (0, 0, 0);
    for k in 0..16 {
        let a = f64::from(k) * std::f64::consts::TAU / 16.0;
        let (u, v) = ((cx + reach * a.cos()).round() as i32, (cy + reach * a.sin()).round() as i32);
        let Some(p) = pixel(u, v) else { continue };
        n += 1;
        if class_at(u, v) == ball {
            ball_like += 1;
        }
        let (hr, sr, vr) = hsv_of(p);
        let hue_apart = {
            let d = (hr - hc).abs();
            d.min(180.0 - d)
        };
        if vr < 0.7 * vc || sr < 0.6 * sc || hue_apart > 12.0 {
            contrast += 1;
        }
    }
    n > 0 && ball_like * 4 <= n && contrast * 4 >= n * 3
}

/// The field mask: per image row, the pixels inside the walls and goals
/// grown by [`MASK_MARGIN_MM`], through the lens, and with a camera height
/// grown further by where a top `top_mm` high at the walls appears.
fn field_spans(mapping: &Mapping, field: &FieldCalibration, top_mm: f64) -> Result<Vec<(u32, u32)>, VisionError> {
    let mirosot = crate::field::FieldGeometry::MIROSOT;
    let stated = field.size_mm.map_or(mirosot, |(length_mm, width_mm)| crate::field::FieldGeometry { length_mm, width_mm, ..mirosot });
    let corners = stated.grown_outline(MASK_MARGIN_MM);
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

/// The stage: `/camera/image` (or `/camera/video`) in, `/vision/blobs` and
/// `/vision/snapshot` out.
pub struct PixelVision {
    vision: Vision,
    /// Whether the field calibration was given; if not, images of another
    /// size get the default calibration for their size.
    explicit_field: bool,
    /// Where the ball was last seen, from the frames before (so a replay
    /// of the same images finds the same balls).
    last_ball: Option<(f64, f64)>,
    /// The decoder of an H.264 camera stream, from its first frame on.
    h264: Option<crate::camera::h264::H264Decoder>,
}

impl PixelVision {
    pub fn new(cfg: VisionConfig) -> Result<PixelVision, VisionError> {
        Ok(PixelVision { vision: Vision::new(cfg)?, explicit_field: false, last_ball: None, h264: None })
    }

    /// Vision whose field calibration must match every image.
    pub fn with_field(cfg: VisionConfig) -> Result<PixelVision, VisionError> {
        Ok(PixelVision { vision: Vision::new(cfg)?, explicit_field: true, last_ball: None, h264: None })
    }

    /// The picture of an H.264 frame: exactly the pixels the decoder gives.
    /// `None` for a frame that completes no picture (a stream read from
    /// past its keyframe waits for the next one).
    fn decode_video(&mut self, frame: &CompressedVideo) -> Result<Option<Mat>, StageError> {
        if frame.format != "h264" {
            return Err(StageError::failed(format!("/camera/video: format {:?}; mi20 decodes h264", frame.format)));
        }
        let decoder = match &mut self.h264 {
            Some(d) => d,
            None => self.h264.insert(crate::camera::h264::H264Decoder::new().map_err(|e| StageError::failed(e.to_string()))?),
        };
        match decoder.decode(&frame.data) {
            Ok(image) => Ok(image),
            // A frame whose references are missing (its group's keyframe
            // was not read) completes no picture; the next keyframe does.
            Err(_) if !crate::camera::h264::is_keyframe(&frame.data) => Ok(None),
            Err(e) => Err(StageError::failed(format!("/camera/video: {e}"))),
        }
    }


    /// What vision says of a frame without a picture, and why.
    fn no_picture(&self, ctx: &Ctx, why: &str) -> (Blobs, Snapshot) {
        (Blobs { header: ctx.header(), no_picture: why.to_owned(), ..Blobs::default() }, self.vision.nothing_seen(ctx))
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
    type Input = (Option<Current<CompressedImage>>, Option<Current<RawImage>>, Option<Current<CompressedVideo>>);
    type Output = (Blobs, Snapshot);

    fn step(&mut self, ctx: &Ctx, (compressed, raw, video): Self::Input) -> Result<Self::Output, StageError> {
        let image = match (compressed, raw, video) {
            (Some(Current(c)), _, _) => decode_image(&c.data),
            (None, Some(Current(r)), _) => raw_to_mat(&r),
            (None, None, Some(Current(v))) => match self.decode_video(&v)? {
                Some(image) => Ok(image),
                // No picture yet: what vision says of a frame it cannot see.
                None => return Ok(self.no_picture(ctx, "an H.264 frame before its group's keyframe was read")),
            },
            // A frame whose picture is missing in a stream that had one (a
            // recovered log's frames left out up to a keyframe) shows nothing.
            (None, None, None) if self.h264.is_some() => return Ok(self.no_picture(ctx, "no H.264 frame in this frame (left out of a recovered log)")),
            (None, None, None) => return Err(StageError::failed("no /camera/image or /camera/video in this frame")),
        }
        .map_err(|e| StageError::failed(e.to_string()))?;
        self.fit_to(&image).map_err(|e| StageError::failed(e.to_string()))?;
        let seen = self.vision.process_near(&image, ctx, self.last_ball).map_err(|e| StageError::failed(e.to_string()))?;
        if let Some(p) = seen.snapshot.ball.and_then(|b| b.position) {
            self.last_ball = Some((p.x_mm, p.y_mm));
        }
        Ok((seen.blobs_message(ctx.header()), seen.snapshot))
    }

    /// Where vision last saw the ball is all it remembers: a logged
    /// snapshot tells it as its own step would have.
    fn stand_in(&mut self, logged: &[crate::msg::Msg]) {
        for msg in logged {
            if let crate::msg::Msg::Snapshot(s) = msg
                && let Some(p) = s.ball.and_then(|b| b.position)
            {
                self.last_ball = Some((p.x_mm, p.y_mm));
            }
        }
    }
}
