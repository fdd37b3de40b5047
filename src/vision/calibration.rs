//! The vision calibration file: colour classes, where the field is in the
//! image, and our team colour. Every part is optional; what is missing
//! falls back to the synthetic camera's values for the image's size.
//!
//! ```toml
//! our_colour = "yellow"            # or "blue"
//! [colours.classes]
//! ball = [{ h = [4, 19], s = [110, 255], v = [70, 255] }]
//! yellow = [...]                   # blue, green, pink likewise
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
//! ```

use std::path::Path;

use super::colour::ColourCalibration;
use super::geometry::FieldCalibration;
use super::{VisionConfig, VisionError};
use crate::msg::v1::TeamColour;

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    our_colour: Option<String>,
    colours: Option<toml::Value>,
    field: Option<FieldCalibration>,
}

/// A parsed calibration file.
#[derive(Clone, Debug, Default)]
pub struct VisionCalibration {
    pub our_colour: Option<TeamColour>,
    pub colours: Option<ColourCalibration>,
    pub field: Option<FieldCalibration>,
}

impl VisionCalibration {
    pub fn parse(file: &str, text: &str) -> Result<VisionCalibration, VisionError> {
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
        Ok(VisionCalibration { our_colour, colours, field: raw.field })
    }

    pub fn load(path: &Path) -> Result<VisionCalibration, VisionError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| VisionError::Calibration { file: path.display().to_string(), reason: format!("cannot read: {e}") })?;
        VisionCalibration::parse(&path.display().to_string(), &text)
    }

    /// The vision configuration for images of this size.
    pub fn config_for(&self, width_px: u32, height_px: u32) -> Result<VisionConfig, VisionError> {
        let mut cfg = VisionConfig::default_for(width_px, height_px);
        if let Some(c) = &self.colours {
            cfg.colours = c.clone();
        }
        if let Some(f) = &self.field {
            if (f.width_px, f.height_px) != (width_px, height_px) {
                return Err(VisionError::Geometry(format!(
                    "the field calibration is for {}x{} images, this one is {width_px}x{height_px}",
                    f.width_px, f.height_px
                )));
            }
            cfg.field = f.clone();
        }
        if let Some(c) = self.our_colour {
            cfg.our_colour = c;
        }
        Ok(cfg)
    }
}
