//! Colour segmentation: a calibration file of HSV ranges per colour class,
//! compiled into a 32x32x32 lookup table over BGR so classification is one
//! table read per pixel.

use std::collections::BTreeMap;
use std::path::Path;

use opencv::core::{Mat, Vec3b, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

use super::VisionError;
use crate::msg::v1::ColourClass;

/// An HSV box in OpenCV units: hue 0..180, saturation and value 0..255.
/// A hue range with `h_min > h_max` wraps through red.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct HsvRange {
    pub h: [u8; 2],
    pub s: [u8; 2],
    pub v: [u8; 2],
}

impl HsvRange {
    pub fn contains(&self, h: u8, s: u8, v: u8) -> bool {
        let hue = if self.h[0] <= self.h[1] { h >= self.h[0] && h <= self.h[1] } else { h >= self.h[0] || h <= self.h[1] };
        hue && s >= self.s[0] && s <= self.s[1] && v >= self.v[0] && v <= self.v[1]
    }
}

/// The classes mi20 knows by name, with their message enum: the ball, the
/// two team colours and the two identification colours of its own robots.
/// They keep their enum values as class indices; any other class a
/// calibration names gets an index from `FIRST_EXTRA` on.
pub const KNOWN: [(&str, ColourClass); 5] = [
    ("ball", ColourClass::Ball),
    ("yellow", ColourClass::Yellow),
    ("blue", ColourClass::Blue),
    ("green", ColourClass::Green),
    ("pink", ColourClass::Pink),
];

/// The class index of the first class beyond [`KNOWN`].
pub const FIRST_EXTRA: u8 = ColourClass::Background as u8 + 1;

/// [`Lut::forms_blobs`] of every class index.
const FORMS_BLOBS: [bool; 256] = {
    let mut t = [false; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = (i >= ColourClass::Ball as usize && i <= ColourClass::Pink as usize) || i >= FIRST_EXTRA as usize;
        i += 1;
    }
    t
};

/// A class name is a lower-case word: letters, digits, `-` and `_`.
pub fn valid_name(name: &str) -> bool {
    !name.is_empty() && name.len() <= 32 && name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
}

/// A colour calibration file.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ColourCalibration {
    /// HSV ranges per class name (ball, yellow, blue, green, pink, and
    /// optionally field). Earlier classes in KNOWN order win overlaps, then
    /// the others in name order.
    pub classes: BTreeMap<String, Vec<HsvRange>>,
}

impl ColourCalibration {
    /// The ranges that suit mi20's synthetic camera, and a starting point for
    /// `mi20 calibrate colours` on real footage.
    ///
    /// The value floors of the patch colours sit well above the black top:
    /// JPEG's chroma subsampling gives the dark gap between two touching
    /// robots' patches their colour at low brightness, and with lower floors
    /// those bridges merged the patches into one blob (vision then lost both
    /// robots: 88 % right identities over a crowded minute, 99 % with these).
    pub fn default_for_sim() -> ColourCalibration {
        let r = |h: [u8; 2], s: [u8; 2], v: [u8; 2]| vec![HsvRange { h, s, v }];
        let mut classes = BTreeMap::new();
        classes.insert("ball".into(), r([4, 19], [110, 255], [70, 255]));
        classes.insert("yellow".into(), r([20, 38], [90, 255], [130, 255]));
        classes.insert("blue".into(), r([95, 130], [120, 255], [110, 255]));
        classes.insert("green".into(), r([45, 88], [90, 255], [110, 255]));
        classes.insert("pink".into(), r([145, 178], [60, 255], [130, 255]));
        ColourCalibration { classes }
    }

    /// Parse and check a calibration; `file` names it in errors. Which
    /// classes must be present depends on the robot tops, so that is
    /// checked with them ([`ColourCalibration::require`]).
    pub fn parse(file: &str, text: &str) -> Result<ColourCalibration, VisionError> {
        let cal: ColourCalibration =
            toml::from_str(text).map_err(|e| VisionError::Calibration { file: file.to_owned(), reason: e.to_string() })?;
        for (name, ranges) in &cal.classes {
            if !valid_name(name) {
                return Err(VisionError::Calibration {
                    file: file.to_owned(),
                    reason: format!("colour class {name:?}: a class name is a lower-case word (letters, digits, - and _)"),
                });
            }
            if name == "background" || ranges.is_empty() {
                return Err(VisionError::Calibration {
                    file: file.to_owned(),
                    reason: format!("colour class {name:?} needs at least one HSV box{}", if name == "background" { " and is reserved" } else { "" }),
                });
            }
        }
        if cal.classes.len() + usize::from(FIRST_EXTRA) > 250 {
            return Err(VisionError::Calibration { file: file.to_owned(), reason: format!("{} colour classes; at most 240 fit the table", cal.classes.len()) });
        }
        Ok(cal)
    }

    /// Check that every class in `needed` (with where it is needed) has
    /// ranges.
    pub fn require<'a>(&self, file: &str, needed: impl IntoIterator<Item = (&'a str, String)>) -> Result<(), VisionError> {
        let mut missing: Vec<String> = Vec::new();
        for (name, by) in needed {
            if !self.classes.contains_key(name) && !missing.iter().any(|m| m.starts_with(&format!("{name} "))) {
                missing.push(format!("{name} ({by})"));
            }
        }
        if missing.is_empty() {
            return Ok(());
        }
        Err(VisionError::Calibration { file: file.to_owned(), reason: format!("missing colour classes: {}", missing.join(", ")) })
    }

    pub fn load(path: &Path) -> Result<ColourCalibration, VisionError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| VisionError::Calibration { file: path.display().to_string(), reason: format!("cannot read: {e}") })?;
        ColourCalibration::parse(&path.display().to_string(), &text)
    }

    /// Compile the lookup table.
    pub fn lut(&self) -> Result<Lut, VisionError> {
        // The HSV value of every cell centre, converted by OpenCV itself.
        let mut cells = Mat::new_rows_cols_with_default(1, 32 * 32 * 32, CV_8UC3, opencv::core::Scalar::all(0.0))?;
        {
            let data = cells.data_typed_mut::<Vec3b>()?;
            for (i, px) in data.iter_mut().enumerate() {
                let (b, g, r) = ((i >> 10) & 31, (i >> 5) & 31, i & 31);
                *px = Vec3b::from([(b * 8 + 4) as u8, (g * 8 + 4) as u8, (r * 8 + 4) as u8]);
            }
        }
        let mut hsv = Mat::default();
        imgproc::cvt_color(&cells, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
        let hsv = hsv.data_typed::<Vec3b>()?;
        // Index of every class: the known ones their enum value, the others
        // from FIRST_EXTRA in name order. Overlaps go to the first class in
        // this order: the known ones in KNOWN's order, then the others.
        let mut names = vec![String::new(); usize::from(FIRST_EXTRA)];
        names[ColourClass::Field as usize] = "field".to_owned();
        names[ColourClass::Background as usize] = "background".to_owned();
        let mut order: Vec<(u8, &[HsvRange])> = Vec::new();
        for (name, class) in KNOWN {
            names[class as usize] = name.to_owned();
            if let Some(rs) = self.classes.get(name) {
                order.push((class as u8, rs));
            }
        }
        for (name, rs) in self.classes.iter().filter(|(n, _)| n.as_str() != "field" && !KNOWN.iter().any(|(k, _)| k == n)) {
            order.push((names.len() as u8, rs));
            names.push(name.clone());
        }
        if let Some(rs) = self.classes.get("field") {
            order.push((ColourClass::Field as u8, rs));
        }
        let mut table = vec![ColourClass::Background as u8; 32 * 32 * 32];
        for (i, px) in hsv.iter().enumerate() {
            let (h, s, v) = (px[0], px[1], px[2]);
            if let Some((class, _)) = order.iter().find(|(_, rs)| rs.iter().any(|r| r.contains(h, s, v))) {
                table[i] = *class;
            }
        }
        Ok(Lut { table, names })
    }
}

/// Percentile `q` (0..1) of sorted values.
fn percentile(sorted: &[u8], q: f64) -> u8 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

impl ColourCalibration {
    /// Ranges from sampled HSV pixels: for each class, one HSV box per group
    /// of samples (a group is one picture's samples, so each lighting gets
    /// its own box rather than one box stretched over all of them). Hue
    /// takes the shortest arc of the hue circle that holds 98 % of a group,
    /// plus 4; saturation and value reach down to 70 % and 60 % of the
    /// group's 2nd percentile (a dimmer corner than the samples still
    /// classifies), never below [`FLOOR`]. A box that another of its class
    /// holds is dropped.
    pub fn from_samples(samples: &BTreeMap<String, Vec<Vec<[u8; 3]>>>) -> Result<ColourCalibration, VisionError> {
        let count = |n: &str| samples.get(n).map_or(0, |g| g.iter().map(Vec::len).sum::<usize>());
        let missing: Vec<&str> = std::iter::once("ball").chain(samples.keys().map(String::as_str)).filter(|n| count(n) < 5).collect();
        if !missing.is_empty() {
            return Err(VisionError::Calibration {
                file: "samples".to_owned(),
                reason: format!("too few samples (5 or more pixels each) for: {}", missing.join(", ")),
            });
        }
        let mut classes = BTreeMap::new();
        for (name, groups) in samples {
            let mut boxes: Vec<HsvRange> = Vec::new();
            for px in groups.iter().filter(|g| g.len() >= 5) {
                let b = tight_box(px);
                if !boxes.iter().any(|o| o.holds(&b)) {
                    boxes.retain(|o| !b.holds(o));
                    boxes.push(b);
                }
            }
            classes.insert(name.clone(), boxes);
        }
        Ok(ColourCalibration { classes })
    }
}

/// No box reaches below this saturation or value: a black field's noise,
/// JPEG's fringes and the dark gaps between patches live there (with floors
/// of 30 and 25, real black fields gave 86 to 458 noise blobs a frame).
const FLOOR: u8 = 40;

/// The box of one group of HSV samples.
fn tight_box(px: &[[u8; 3]]) -> HsvRange {
    let mut hues: Vec<u8> = px.iter().map(|p| p[0].min(179)).collect();
    hues.sort_unstable();
    // Drop 1 % at either end of the arc: find the largest gap on the circle.
    let n = hues.len();
    let (mut gap, mut after) = (0i32, 0usize);
    for i in 0..n {
        let next = if i + 1 < n { i32::from(hues[i + 1]) } else { i32::from(hues[0]) + 180 };
        if next - i32::from(hues[i]) > gap {
            gap = next - i32::from(hues[i]);
            after = (i + 1) % n;
        }
    }
    let trim = n / 100;
    let lo = hues[(after + trim) % n];
    let hi = hues[(after + n - 1 - trim) % n];
    let margin = 4;
    let h = [((i32::from(lo) - margin).rem_euclid(180)) as u8, ((i32::from(hi) + margin).rem_euclid(180)) as u8];
    let mut sat: Vec<u8> = px.iter().map(|p| p[1]).collect();
    let mut val: Vec<u8> = px.iter().map(|p| p[2]).collect();
    sat.sort_unstable();
    val.sort_unstable();
    let s_min = (f64::from(percentile(&sat, 0.02)) * 0.7) as u8;
    let v_min = (f64::from(percentile(&val, 0.02)) * 0.6) as u8;
    HsvRange { h, s: [s_min.max(FLOOR), 255], v: [v_min.max(FLOOR), 255] }
}

impl HsvRange {
    /// Whether this box holds all of `other`.
    pub fn holds(&self, other: &HsvRange) -> bool {
        let arc = |h: [u8; 2]| -> (i32, i32) {
            let (a, b) = (i32::from(h[0]), i32::from(h[1]));
            (a, if b >= a { b } else { b + 180 })
        };
        let ((a0, a1), (b0, b1)) = (arc(self.h), arc(other.h));
        let hue = (a0 <= b0 && b1 <= a1) || (a0 <= b0 + 180 && b1 + 180 <= a1);
        hue && self.s[0] <= other.s[0] && self.s[1] >= other.s[1] && self.v[0] <= other.v[0] && self.v[1] >= other.v[1]
    }
}

/// The compiled table: class of every 5-bit BGR cell, and each class
/// index's name.
#[derive(Clone)]
pub struct Lut {
    table: Vec<u8>,
    names: Vec<String>,
}

impl Lut {
    /// The index of a class by name.
    pub fn index_of(&self, name: &str) -> Option<u8> {
        self.names.iter().position(|n| n == name).map(|i| i as u8)
    }

    /// The name of a class index ("" for none).
    pub fn name_of(&self, class: u8) -> &str {
        self.names.get(usize::from(class)).map_or("", String::as_str)
    }

    /// Whether a class forms blobs: not field, background or unknown. One
    /// table read: it runs for every pixel.
    #[inline]
    pub fn forms_blobs(class: u8) -> bool {
        FORMS_BLOBS[usize::from(class)]
    }

    /// The message enum of a class index (unspecified for a class beyond
    /// [`KNOWN`]).
    pub fn enum_of(class: u8) -> ColourClass {
        if class < FIRST_EXTRA { ColourClass::try_from(i32::from(class)).unwrap_or(ColourClass::Unspecified) } else { ColourClass::Unspecified }
    }

    #[inline]
    pub fn class_of(&self, b: u8, g: u8, r: u8) -> u8 {
        self.table[((b as usize >> 3) << 10) | ((g as usize >> 3) << 5) | (r as usize >> 3)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sim_calibration_classifies_the_paint_colours() {
        let lut = ColourCalibration::default_for_sim().lut().unwrap();
        let c = |b, g, r| ColourClass::try_from(i32::from(lut.class_of(b, g, r))).unwrap();
        assert_eq!(c(0, 128, 255), ColourClass::Ball);
        assert_eq!(c(0, 220, 255), ColourClass::Yellow);
        assert_eq!(c(255, 90, 0), ColourClass::Blue);
        assert_eq!(c(60, 200, 40), ColourClass::Green);
        assert_eq!(c(200, 60, 255), ColourClass::Pink);
        assert_eq!(c(20, 20, 20), ColourClass::Background);
        assert_eq!(c(240, 240, 240), ColourClass::Background);
        // Dim light: the same paints at half brightness.
        assert_eq!(c(0, 64, 128), ColourClass::Ball);
        assert_eq!(c(40, 120, 25), ColourClass::Green);
    }

    #[test]
    fn a_calibration_with_missing_classes_names_them() {
        let cal = ColourCalibration::parse("hall.toml", "[classes]\nball = [{ h = [5, 20], s = [100, 255], v = [60, 255] }]\n").unwrap();
        let e = cal.require("hall.toml", [("ball", "the ball".to_owned()), ("cyan", "ours.robots[0]".to_owned())]).unwrap_err().to_string();
        assert!(e.contains("hall.toml") && e.contains("missing colour classes: cyan (ours.robots[0])"), "{e}");
        let e = ColourCalibration::parse("x.toml", "[classes\n").err().unwrap().to_string();
        assert!(e.contains("x.toml"), "{e}");
        let e = ColourCalibration::parse("y.toml", "[classes]\nCyan = [{ h = [5, 20], s = [100, 255], v = [60, 255] }]\n").unwrap_err().to_string();
        assert!(e.contains("y.toml") && e.contains("\"Cyan\""), "{e}");
    }

    #[test]
    fn extra_classes_get_their_own_index_and_name() {
        let mut cal = ColourCalibration::default_for_sim();
        cal.classes.insert("cyan".into(), vec![HsvRange { h: [80, 100], s: [120, 255], v: [100, 255] }]);
        let lut = cal.lut().unwrap();
        let cyan = lut.class_of(230, 230, 20);
        assert_eq!((cyan, lut.name_of(cyan), lut.index_of("cyan")), (FIRST_EXTRA, "cyan", Some(FIRST_EXTRA)));
        assert!(Lut::forms_blobs(cyan) && !Lut::forms_blobs(ColourClass::Field as u8));
        assert_eq!(Lut::enum_of(cyan), ColourClass::Unspecified);
        assert_eq!(lut.index_of("green"), Some(ColourClass::Green as u8));
    }

    #[test]
    fn hue_ranges_may_wrap_through_red() {
        let r = HsvRange { h: [170, 10], s: [0, 255], v: [0, 255] };
        assert!(r.contains(175, 100, 100) && r.contains(5, 100, 100) && !r.contains(90, 100, 100));
    }
}
