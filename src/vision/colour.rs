//! Colour segmentation: a calibration file of HSV ranges per colour class,
//! compiled into a 32x32x32 lookup table over BGR so classification is one
//! table read per pixel.

use std::collections::BTreeMap;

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
pub const FORMS_BLOBS: [bool; 256] = {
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
        let hsv: Vec<[u8; 3]> = hsv.iter().map(|p| [p[0], p[1], p[2]]).collect();
        Ok(Lut { table, names, hsv, boxes: self.classes.clone(), nearest: Vec::new() })
    }
}

/// How far a box reaches beyond the samples it came from: hue and
/// saturation in OpenCV's units, value as a share (a light 30 % dimmer or
/// brighter than where the samples were taken). A box is the samples'
/// range widened by this, so a corner a little dimmer still classifies,
/// and the floor does not.
pub const MARGIN_HUE: u8 = 4;
pub const MARGIN_SATURATION: u8 = 30;
pub const MARGIN_VALUE: f64 = 0.3;

/// One sample's pixels (a click's disc), with the outliers dropped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sample {
    pub kept: Vec<[u8; 3]>,
    /// Pixels unlike the sample's middle: an edge pixel of the patch next
    /// to it, a speck, the black around a patch.
    pub dropped: usize,
}

/// The circular difference of two hues (0 to 90).
fn hue_apart(a: u8, b: u8) -> i32 {
    let d = (i32::from(a) - i32::from(b)).abs();
    d.min(180 - d)
}

/// Drop a sample's outliers: pixels whose hue, saturation or value lies
/// far from the sample's median (more than 3 median deviations, and more
/// than 8 hue or 40 saturation or value levels). One stray pixel in a
/// small disc then cannot widen a class.
pub fn clean_sample(px: &[[u8; 3]]) -> Sample {
    if px.len() < 3 {
        return Sample { kept: px.to_vec(), dropped: 0 };
    }
    let median = |mut v: Vec<i32>| {
        v.sort_unstable();
        v[v.len() / 2]
    };
    // The hue's middle: the median of the hues unwrapped around the first
    // pixel's, so a sample of red across 0 is not split.
    let h0 = i32::from(px[0][0].min(179));
    let unwrapped: Vec<i32> = px.iter().map(|p| h0 + (i32::from(p[0].min(179)) - h0 + 90).rem_euclid(180) - 90).collect();
    let mh = median(unwrapped.clone()).rem_euclid(180) as u8;
    let ms = median(px.iter().map(|p| i32::from(p[1])).collect());
    let mv = median(px.iter().map(|p| i32::from(p[2])).collect());
    let dev = |d: Vec<i32>| median(d);
    let dh = dev(px.iter().map(|p| hue_apart(p[0].min(179), mh)).collect());
    let ds = dev(px.iter().map(|p| (i32::from(p[1]) - ms).abs()).collect());
    let dv = dev(px.iter().map(|p| (i32::from(p[2]) - mv).abs()).collect());
    let (th, ts, tv) = ((3 * dh).max(8), (3 * ds).max(40), (3 * dv).max(40));
    let kept: Vec<[u8; 3]> = px
        .iter()
        .copied()
        .filter(|p| hue_apart(p[0].min(179), mh) <= th && (i32::from(p[1]) - ms).abs() <= ts && (i32::from(p[2]) - mv).abs() <= tv)
        .collect();
    Sample { dropped: px.len() - kept.len(), kept }
}

/// The samples of one class on one picture that are unlike the others, by
/// index: a click whose median hue lies more than 15 from the median of
/// the other clicks' medians (a click on a neighbouring patch, or on the
/// black). Needs three clicks or more to say.
pub fn odd_samples(group: &[&Sample]) -> Vec<usize> {
    let medians: Vec<Option<u8>> = group
        .iter()
        .map(|s| {
            let mut h: Vec<u8> = s.kept.iter().map(|p| p[0].min(179)).collect();
            h.sort_unstable();
            h.get(h.len() / 2).copied()
        })
        .collect();
    if medians.iter().flatten().count() < 3 {
        return Vec::new();
    }
    (0..group.len())
        .filter(|&i| {
            let Some(mine) = medians[i] else { return false };
            // The middle of the others, on the circle: the one with the
            // least total distance to the rest.
            let others: Vec<u8> = medians.iter().enumerate().filter(|(k, _)| *k != i).filter_map(|(_, m)| *m).collect();
            let middle = others.iter().copied().min_by_key(|&c| others.iter().map(|&o| hue_apart(c, o)).sum::<i32>()).unwrap_or(mine);
            hue_apart(mine, middle) > 15
        })
        .collect()
}

impl ColourCalibration {
    /// Ranges from sampled HSV pixels: for each class, one HSV box per group
    /// of samples (a group is one picture's samples, so each lighting gets
    /// its own box rather than one box stretched over all of them). A box
    /// is the group's range, the hue as the shortest arc of the hue circle
    /// that holds it, widened by the margins ([`MARGIN_HUE`] and the
    /// others), never reaching below
    /// [`FLOOR`] in saturation or value. A box that another of its class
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
                let b = sample_box(px);
                if !boxes.iter().any(|o| o.holds(&b)) {
                    boxes.retain(|o| !b.holds(o));
                    boxes.push(b);
                }
            }
            classes.insert(name.clone(), boxes);
        }
        Ok(ColourCalibration { classes })
    }

    /// Keep every class off the floor: where a class's boxes take in more
    /// than `limit` (a share) of the field's pixels in some picture
    /// (`field[i]`: the HSV pixels inside the field of picture `i`, robots
    /// and all), raise the boxes' saturation and value floors step by step
    /// until they do not, as long as each box keeps 95 % of its own
    /// samples. Returns, per class trimmed, its share before and after.
    pub fn keep_off_floor(&mut self, samples: &BTreeMap<String, Vec<Vec<[u8; 3]>>>, field: &[Vec<[u8; 3]>], limit: f64) -> BTreeMap<String, (f64, f64)> {
        let share = |boxes: &[HsvRange]| -> f64 {
            field
                .iter()
                .filter(|f| !f.is_empty())
                .map(|f| f.iter().filter(|p| boxes.iter().any(|b| b.contains(p[0], p[1], p[2]))).count() as f64 / f.len() as f64)
                .fold(0.0, f64::max)
        };
        let mut out = BTreeMap::new();
        for (name, boxes) in &mut self.classes {
            let before = share(boxes);
            if before <= limit {
                continue;
            }
            let own: Vec<[u8; 3]> = samples.get(name).map(|g| g.iter().flatten().copied().collect()).unwrap_or_default();
            let kept = |b: &HsvRange| own.iter().filter(|p| b.contains(p[0], p[1], p[2])).count();
            // Each box that claims the floor by itself, narrowed by itself.
            for b in boxes.iter_mut() {
                let start = kept(b);
                while share(std::slice::from_ref(b)) > limit {
                    let mut best: Option<HsvRange> = None;
                    for k in [1usize, 2] {
                        let mut t = *b;
                        let floor = if k == 1 { &mut t.s[0] } else { &mut t.v[0] };
                        *floor = floor.saturating_add(5).min(250);
                        let fits = kept(&t) as f64 >= 0.95 * start.max(1) as f64 && t.s[0] <= t.s[1] && t.v[0] <= t.v[1] && t != *b;
                        if fits && best.is_none_or(|o| share(std::slice::from_ref(&t)) < share(std::slice::from_ref(&o))) {
                            best = Some(t);
                        }
                    }
                    match best {
                        Some(t) => *b = t,
                        None => break,
                    }
                }
            }
            out.insert(name.clone(), (before, share(boxes)));
        }
        out
    }
}

/// No box reaches below this saturation or value: a black field's noise,
/// JPEG's fringes and the dark gaps between patches live there (with floors
/// of 30 and 25, real black fields gave 86 to 458 noise blobs a frame).
const FLOOR: u8 = 40;

/// The box of one group of HSV samples: their range widened by
/// [`MARGIN_HUE`], [`MARGIN_SATURATION`] and [`MARGIN_VALUE`].
fn sample_box(px: &[[u8; 3]]) -> HsvRange {
    let mut hues: Vec<u8> = px.iter().map(|p| p[0].min(179)).collect();
    hues.sort_unstable();
    hues.dedup();
    // The shortest arc that holds every hue: it starts after the largest
    // gap on the circle.
    let n = hues.len();
    let (mut gap, mut after) = (-1i32, 0usize);
    for i in 0..n {
        let next = if i + 1 < n { i32::from(hues[i + 1]) } else { i32::from(hues[0]) + 180 };
        if next - i32::from(hues[i]) > gap {
            gap = next - i32::from(hues[i]);
            after = (i + 1) % n;
        }
    }
    let lo = hues[after];
    let hi = hues[(after + n - 1) % n];
    let mh = i32::from(MARGIN_HUE);
    let h = [((i32::from(lo) - mh).rem_euclid(180)) as u8, ((i32::from(hi) + mh).rem_euclid(180)) as u8];
    let range = |k: usize| (px.iter().map(|p| p[k]).min().unwrap_or(0), px.iter().map(|p| p[k]).max().unwrap_or(255));
    let ((s0, s1), (v0, v1)) = (range(1), range(2));
    let m = MARGIN_SATURATION;
    let s = [s0.saturating_sub(m).max(FLOOR), s1.saturating_add(m)];
    let v = [((f64::from(v0) * (1.0 - MARGIN_VALUE)) as u8).max(FLOOR), (f64::from(v1) * (1.0 + MARGIN_VALUE)).min(255.0) as u8];
    HsvRange { h, s, v }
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
    /// The HSV value of every cell's centre.
    hsv: Vec<[u8; 3]>,
    /// The boxes the table was compiled from.
    boxes: BTreeMap<String, Vec<HsvRange>>,
    /// Per cell, the nearest of a chosen set of classes ([`Lut::with_nearest`]).
    nearest: Vec<u8>,
}

/// How far an HSV value lies outside a box, in units of about a box's
/// margin (0 inside), and how far from its middle, as a share of its
/// half-width, for ties among boxes that hold it.
fn outside(b: &HsvRange, [h, s, v]: [u8; 3]) -> (f64, f64) {
    let (h0, h1) = (i32::from(b.h[0]), i32::from(if b.h[1] >= b.h[0] { b.h[1] } else { b.h[1] + 180 }));
    let mut hh = i32::from(h.min(179));
    if hh < h0 {
        hh += 180;
    }
    let dh = if hh <= h1 { 0 } else { (hh - h1).min(h0 + 180 - hh) };
    let off = |x: u8, r: [u8; 2]| f64::from((i32::from(r[0]) - i32::from(x)).max(i32::from(x) - i32::from(r[1])).max(0));
    // Value as a share of the box's own (a light 30 % dimmer is a margin),
    // hue and saturation in levels.
    let dv = if v < b.v[0] { off(v, b.v) / (MARGIN_VALUE * f64::from(b.v[0])).max(1.0) } else { off(v, b.v) / 40.0 };
    let d = f64::from(dh) / 6.0 + off(s, b.s) / 30.0 + dv;
    let mid = f64::from(h0 + h1) / 2.0;
    let centre = ((f64::from(hh) - mid).abs() / (f64::from(h1 - h0) / 2.0 + 1.0)).min(2.0);
    (d, centre)
}

impl Lut {
    /// This table, with every cell also given the nearest of `classes` (by
    /// index): the one whose box holds it, the one with the nearest middle
    /// where several do, or the one it lies nearest outside of, up to
    /// about a margin away; else background. A pixel inside a
    /// robot's top that must be one of its identification colours is read
    /// with it: a dull colour just outside its box, or in the overlap of
    /// two, goes to the nearer.
    pub fn with_nearest(mut self, classes: &[u8]) -> Lut {
        let boxes: Vec<(u8, &HsvRange)> =
            classes.iter().filter_map(|&c| self.boxes.get(self.name_of(c)).map(|bs| (c, bs))).flat_map(|(c, bs)| bs.iter().map(move |b| (c, b))).collect();
        self.nearest = self
            .hsv
            .iter()
            .map(|&p| {
                if p[1] < FLOOR || p[2] < FLOOR {
                    return ColourClass::Background as u8;
                }
                boxes
                    .iter()
                    .map(|(c, b)| (outside(b, p), *c))
                    .filter(|((d, _), _)| *d <= 1.0)
                    .min_by(|a, b| a.0.0.total_cmp(&b.0.0).then(a.0.1.total_cmp(&b.0.1)).then(a.1.cmp(&b.1)))
                    .map_or(ColourClass::Background as u8, |(_, c)| c)
            })
            .collect();
        self
    }

    /// The class of a pixel, and the nearest of the classes
    /// [`Lut::with_nearest`] chose (background without them).
    #[inline]
    pub fn classes_of(&self, b: u8, g: u8, r: u8) -> (u8, u8) {
        let i = ((b as usize >> 3) << 10) | ((g as usize >> 3) << 5) | (r as usize >> 3);
        (self.table[i], self.nearest.get(i).copied().unwrap_or(ColourClass::Background as u8))
    }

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
    fn a_box_is_its_samples_range_and_a_stray_pixel_does_not_widen_it() {
        // The ball samples: h 8 to 20, s from 204, v from 231, and
        // one stray pixel of the black around it in a small disc.
        let mut disc: Vec<[u8; 3]> = vec![[8, 204, 231], [14, 230, 240], [20, 250, 255], [12, 220, 236], [16, 240, 250]];
        disc.push([90, 40, 30]);
        let clean = clean_sample(&disc);
        assert_eq!((clean.kept.len(), clean.dropped), (5, 1));
        let samples: BTreeMap<String, Vec<Vec<[u8; 3]>>> = [("ball".to_owned(), vec![clean.kept.clone(), clean.kept])].into_iter().collect();
        let cal = ColourCalibration::from_samples(&samples).unwrap();
        let b = cal.classes["ball"][0];
        assert_eq!(b.h, [8 - MARGIN_HUE, 20 + MARGIN_HUE]);
        assert_eq!(b.s, [204 - MARGIN_SATURATION, 255]);
        assert_eq!(b.v, [(231.0 * (1.0 - MARGIN_VALUE)) as u8, 255]);
        // One box for the two pictures' identical samples.
        assert_eq!(cal.classes["ball"].len(), 1);
    }

    #[test]
    fn a_click_unlike_its_class_s_other_clicks_is_found() {
        let click = |h: u8| Sample { kept: vec![[h, 150, 150]; 5], dropped: 0 };
        let (a, b, c, odd) = (click(60), click(62), click(58), click(2));
        assert_eq!(odd_samples(&[&a, &b, &odd, &c]), vec![2]);
        assert!(odd_samples(&[&a, &odd]).is_empty(), "two clicks cannot say which is odd");
    }

    #[test]
    fn a_box_that_claims_the_floor_is_narrowed_while_it_keeps_its_samples() {
        // Blue patches at s 150-200, v 150-200; a bluish floor at s 100-130,
        // v 100-135 that a wide box would take.
        let patch: Vec<[u8; 3]> = (0..50).map(|i| [100, 150 + i, 150 + i]).collect();
        let floor: Vec<[u8; 3]> = (0..1000).map(|i| [100, 100 + (i % 31) as u8, 100 + (i % 36) as u8]).chain(patch.iter().copied()).collect();
        let samples: BTreeMap<String, Vec<Vec<[u8; 3]>>> = [("ball".to_owned(), vec![vec![[15, 240, 240]; 5]]), ("blue".to_owned(), vec![patch.clone()])].into_iter().collect();
        let mut cal = ColourCalibration::from_samples(&samples).unwrap();
        cal.classes.get_mut("blue").unwrap()[0].s[0] = 90;
        cal.classes.get_mut("blue").unwrap()[0].v[0] = 90;
        let trimmed = cal.keep_off_floor(&samples, std::slice::from_ref(&floor), 0.06);
        let (before, after) = trimmed["blue"];
        assert!(before > 0.9 && after <= 0.06, "{before} {after}");
        let b = cal.classes["blue"][0];
        assert!(patch.iter().filter(|p| b.contains(p[0], p[1], p[2])).count() >= 48, "{b:?}");
    }

    #[test]
    fn hue_ranges_may_wrap_through_red() {
        let r = HsvRange { h: [170, 10], s: [0, 255], v: [0, 255] };
        assert!(r.contains(175, 100, 100) && r.contains(5, 100, 100) && !r.contains(90, 100, 100));
    }
}
