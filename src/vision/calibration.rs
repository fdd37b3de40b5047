//! The vision file: colour classes, where the field is in the image, our
//! team colour, and what both teams' robot tops look like. Every part is
//! optional; what is missing falls back to the synthetic camera's values
//! for the image's size and mi20's own robots (`src/camera/tops.toml`).
//!
//! ```toml
//! our_colour = "yellow"            # or "blue"
//! [colours.classes]                # any names; one or more HSV boxes each
//! ball = [{ h = [4, 19], s = [110, 255], v = [70, 255] }]
//! yellow = [...]                   # every colour the tops name likewise
//! cyan = [{ h = [80, 100], s = [120, 255], v = [90, 255] },
//!         { h = [82, 98], s = [90, 255], v = [50, 255] }]  # a darker corner
//! [field]
//! width_px = 640
//! height_px = 480
//! corners_px = [[47, 17], [593, 17], [593, 463], [47, 463]]
//! [field.lens]                     # optional
//! fx = 600.0
//! fy = 600.0
//! cx = 320.0
//! cy = 240.0
//! k1 = -0.2
//! [ours]                           # our robots' tops (see tops.rs)
//! team_patch = { shape = "circle", centre_mm = [-17, 0], diameter_mm = 30 }
//! [[ours.robots]]
//! id = 0
//! patches = [{ colour = "cyan", shape = "circle", centre_mm = [17, 17], diameter_mm = 22 }]
//! [theirs]                         # the opponents' team patch
//! team_patch = { centre_mm = [0, 0], size_mm = [40, 40] }
//! ```


use super::colour::ColourCalibration;
use crate::camera::geometry::FieldCalibration;
use crate::camera::tops::{TeamTops, Tops};
use super::{VisionConfig, VisionError};
use crate::msg::v1::TeamColour;

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    our_colour: Option<String>,
    colours: Option<toml::Value>,
    field: Option<FieldCalibration>,
    ours: Option<TeamTops>,
    theirs: Option<TeamTops>,
    matching: Option<super::MatchConfig>,
    sizes: Option<super::SizeLimits>,
}

/// A parsed calibration file.
#[derive(Clone, Debug, Default)]
pub struct VisionCalibration {
    pub our_colour: Option<TeamColour>,
    pub colours: Option<ColourCalibration>,
    pub field: Option<FieldCalibration>,
    /// Both teams' tops; a file describing one team takes the other's from
    /// the shipped default.
    pub tops: Option<Tops>,
    /// The thresholds of the match (`[matching]`).
    pub matching: Option<super::MatchConfig>,
    /// The blob size limits (`[sizes]`).
    pub sizes: Option<super::SizeLimits>,
}

impl VisionCalibration {
    /// Parse and check a vision file, every colour class its tops name
    /// calibrated.
    pub fn parse(file: &str, text: &str) -> Result<VisionCalibration, VisionError> {
        let cal = VisionCalibration::parse_draft(file, text)?;
        // Every class the tops name must be calibrated.
        let cfg = cal.config_unchecked(VisionConfig::default_for(640, 480));
        cfg.colours.require(file, cfg.needed_classes())?;
        Ok(cal)
    }

    /// Parse and check a vision file that is being set up: as
    /// [`VisionCalibration::parse`], but the colour classes its tops name
    /// may not be calibrated yet (the `--base` of `calibrate colours` and
    /// `calibrate field`).
    pub fn parse_draft(file: &str, text: &str) -> Result<VisionCalibration, VisionError> {
        let raw: File = toml::from_str(text).map_err(|e| VisionError::Calibration { file: file.to_owned(), reason: e.to_string() })?;
        let our_colour = match raw.our_colour.as_deref() {
            None => None,
            Some("yellow") => Some(TeamColour::Yellow),
            Some("blue") => Some(TeamColour::Blue),
            Some(other) => {
                return Err(VisionError::Calibration { file: file.to_owned(), reason: format!("our_colour must be \"yellow\" or \"blue\", got {other:?}") });
            }
        };
        let colours = match raw.colours {
            None => None,
            Some(v) => {
                let text = toml::to_string(&v).map_err(|e| VisionError::Calibration { file: file.to_owned(), reason: e.to_string() })?;
                Some(ColourCalibration::parse(file, &text)?)
            }
        };
        let tops = match (raw.ours, raw.theirs) {
            (None, None) => None,
            (ours, theirs) => {
                let default = Tops::default();
                let tops = Tops { ours: ours.unwrap_or(default.ours), theirs: theirs.unwrap_or(default.theirs) };
                tops.check(file)?;
                Some(tops)
            }
        };
        if let Some(f) = &raw.field {
            check_field(file, f)?;
        }
        if let Some(m) = &raw.matching {
            m.check().map_err(|reason| VisionError::Calibration { file: file.to_owned(), reason })?;
        }
        if let Some(z) = &raw.sizes
            && !(z.min_share.is_finite() && z.max_share.is_finite() && 0.0 <= z.min_share && z.min_share < 1.0 && 1.0 < z.max_share && z.max_share <= 20.0)
        {
            return Err(VisionError::Calibration {
                file: file.to_owned(),
                reason: format!("sizes: min_share must be 0 to below 1 and max_share above 1 to 20, got {} and {}", z.min_share, z.max_share),
            });
        }
        Ok(VisionCalibration { our_colour, colours, field: raw.field, tops, matching: raw.matching, sizes: raw.sizes })
    }

    fn config_unchecked(&self, mut cfg: VisionConfig) -> VisionConfig {
        if let Some(c) = &self.colours {
            cfg.colours = c.clone();
        }
        if let Some(c) = self.our_colour {
            cfg.our_colour = c;
        }
        if let Some(t) = &self.tops {
            cfg.tops = t.clone();
        }
        if let Some(m) = self.matching {
            cfg.matching = m;
        }
        if let Some(z) = self.sizes {
            cfg.sizes = z;
        }
        cfg
    }

    /// The vision configuration for images of this size.
    pub fn config_for(&self, width_px: u32, height_px: u32) -> Result<VisionConfig, VisionError> {
        let mut cfg = self.config_unchecked(VisionConfig::default_for(width_px, height_px));
        if let Some(f) = &self.field {
            if (f.width_px, f.height_px) != (width_px, height_px) {
                return Err(VisionError::Geometry(format!(
                    "the field calibration is for {}x{} images, this one is {width_px}x{height_px}",
                    f.width_px, f.height_px
                )));
            }
            cfg.field = f.clone();
        }
        Ok(cfg)
    }
}

/// The field's corners must lie in the image and go round it in the order
/// the file format gives: top left, top right, bottom right, bottom left.
fn check_field(file: &str, f: &FieldCalibration) -> Result<(), VisionError> {
    let err = |reason: String| Err(VisionError::Calibration { file: file.to_owned(), reason: format!("field.{reason}") });
    if f.width_px == 0 || f.height_px == 0 || f.width_px > 16384 || f.height_px > 16384 {
        return err(format!("width_px and height_px must be 1 to 16384, got {}x{}", f.width_px, f.height_px));
    }
    let (w, h) = (f64::from(f.width_px), f64::from(f.height_px));
    for (i, [u, v]) in f.corners_px.iter().enumerate() {
        if !(u.is_finite() && v.is_finite()) || *u < -w || *u > 2.0 * w || *v < -h || *v > 2.0 * h {
            return err(format!("corners_px[{i}] = [{u}, {v}] is far outside the {}x{} image", f.width_px, f.height_px));
        }
    }
    if let Some(h) = f.camera_height_mm
        && !(h.is_finite() && (500.0..=20000.0).contains(&h))
    {
        return err(format!("camera_height_mm must be between 500 and 20000 mm, got {h}"));
    }
    if let Some([x, y]) = f.camera_over_mm
        && !(x.is_finite() && y.is_finite() && x.abs() <= 5000.0 && y.abs() <= 5000.0)
    {
        return err(format!("camera_over_mm = [{x}, {y}] must lie within 5 m of the field centre"));
    }
    // Image y points down, so the corners in the stated order turn
    // clockwise on the screen: a positive shoelace sum. Mirrored or
    // crossed corners give a negative or mixed sign.
    let c = &f.corners_px;
    for i in 0..4 {
        let (a, b, d) = (c[i], c[(i + 1) % 4], c[(i + 2) % 4]);
        let cross = (b[0] - a[0]) * (d[1] - b[1]) - (b[1] - a[1]) * (d[0] - b[0]);
        if cross <= 0.0 {
            return err(
                "corners_px must go top left, top right, bottom right, bottom left around the field (these are mirrored, crossed or in a line)"
                    .to_owned(),
            );
        }
    }
    Ok(())
}
