//! Setting vision's colours up from pictures: the pixels a click samples,
//! the clicks unlike their class's others, the field's pixels of each
//! picture, how much of it each class covers, and a picture painted by
//! class. `mi20 calibrate colours` computes with these, and so will every
//! other way of setting vision up, so that they never disagree.

use std::collections::BTreeMap;

use opencv::core::{Mat, Vec3b};
use opencv::prelude::*;

use super::colour::{clean_sample, odd_samples, ColourCalibration, Lut, Sample};
use super::{Vision, VisionConfig, VisionError};
use crate::camera::geometry::FieldCalibration;

/// Pixels of one class around a point of one picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Click {
    pub class: String,
    /// The picture, 0-based.
    pub image: usize,
    pub x: i32,
    pub y: i32,
    /// Pixels within this radius are sampled.
    pub radius: i32,
}

/// A click's sample, and whether it was left out as unlike its class's
/// other clicks on its picture.
#[derive(Clone, Debug)]
pub struct Taken {
    pub sample: Sample,
    pub odd: bool,
}

/// Samples per class, one group of pixels (HSV) per picture.
pub type Samples = BTreeMap<String, Vec<Vec<[u8; 3]>>>;

/// Add `px` to `class`'s group of picture `image`.
pub fn add_pixels(samples: &mut Samples, class: &str, image: usize, px: &[[u8; 3]]) {
    let groups = samples.entry(class.to_owned()).or_default();
    if groups.len() <= image {
        groups.resize(image + 1, Vec::new());
    }
    groups[image].extend_from_slice(px);
}

/// What each click took from `hsv_images` (its disc, its outliers dropped),
/// with the clicks unlike their class's others on their picture marked and
/// left out of the samples. A click off its picture, or on a picture there
/// is not, is an error naming it by its index.
pub fn sample_clicks(hsv_images: &[Mat], clicks: &[Click]) -> Result<(Samples, Vec<Taken>), SetupError> {
    let mut taken = Vec::new();
    for (i, c) in clicks.iter().enumerate() {
        let hsv = hsv_images.get(c.image).ok_or(SetupError::NoPicture { click: i, image: c.image, pictures: hsv_images.len() })?;
        let (w, h) = (hsv.cols(), hsv.rows());
        if c.x < 0 || c.y < 0 || c.x >= w || c.y >= h {
            return Err(SetupError::OffPicture { click: i, x: c.x, y: c.y, width: w, height: h });
        }
        let mut disc = Vec::new();
        for dy in -c.radius..=c.radius {
            for dx in -c.radius..=c.radius {
                let (px, py) = (c.x + dx, c.y + dy);
                if px >= 0 && py >= 0 && px < w && py < h && dx * dx + dy * dy <= c.radius * c.radius {
                    let v: Vec3b = *hsv.at_2d::<Vec3b>(py, px)?;
                    disc.push([v[0], v[1], v[2]]);
                }
            }
        }
        taken.push(Taken { sample: clean_sample(&disc), odd: false });
    }
    for (i, c) in clicks.iter().enumerate() {
        let group: Vec<usize> = (0..clicks.len()).filter(|&k| clicks[k].class == c.class && clicks[k].image == c.image).collect();
        if group.first() != Some(&i) {
            continue;
        }
        let samples: Vec<&Sample> = group.iter().map(|&k| &taken[k].sample).collect();
        for k in odd_samples(&samples) {
            taken[group[k]].odd = true;
        }
    }
    let mut samples = Samples::new();
    for (c, t) in clicks.iter().zip(&taken).filter(|(_, t)| !t.odd) {
        add_pixels(&mut samples, &c.class, c.image, &t.sample.kept);
    }
    Ok((samples, taken))
}

/// The field of each picture: its pixels, in HSV, inside the field mask of
/// `field` (or the synthetic camera's framing); and the vision that masks
/// each picture size.
#[allow(clippy::type_complexity)]
pub fn field_pixels(images: &[Mat], hsv_images: &[Mat], field: Option<&FieldCalibration>) -> Result<(BTreeMap<(u32, u32), Vision>, Vec<Vec<[u8; 3]>>), SetupError> {
    let mut masks: BTreeMap<(u32, u32), Vision> = BTreeMap::new();
    let mut fields_hsv = Vec::new();
    for (img, hsv) in images.iter().zip(hsv_images) {
        let (w, h) = (img.cols() as u32, img.rows() as u32);
        if let std::collections::btree_map::Entry::Vacant(e) = masks.entry((w, h)) {
            let mut cfg = VisionConfig::default_for(w, h);
            if let Some(f) = field {
                cfg.field = f.clone();
            }
            e.insert(Vision::new(cfg)?);
        }
        let spans = masks[&(w, h)].field_spans();
        let data = hsv.data_bytes()?;
        let step = hsv.step1(0)? * hsv.elem_size1();
        let mut px = Vec::new();
        for (y, &(a, b)) in spans.iter().enumerate() {
            for x in a..b {
                let i = y * step + 3 * x as usize;
                px.push([data[i], data[i + 1], data[i + 2]]);
            }
        }
        fields_hsv.push(px);
    }
    Ok((masks, fields_hsv))
}

/// How much of each picture's field each class of `cal` covers, in per
/// cent, by class and then picture.
pub fn class_shares(images: &[Mat], masks: &BTreeMap<(u32, u32), Vision>, cal: &ColourCalibration, lut: &Lut) -> Result<BTreeMap<String, Vec<f64>>, SetupError> {
    let mut shares: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (i, img) in images.iter().enumerate() {
        let (w, h) = (img.cols() as u32, img.rows() as u32);
        let Some(mask) = masks.get(&(w, h)) else { continue };
        let spans = mask.field_spans();
        let inside: u64 = spans.iter().map(|(a, b)| u64::from(b - a)).sum();
        let blobs = super::blobs::find_blobs(img.data_bytes()?, w as usize, h as usize, img.step1(0)? * img.elem_size1(), lut, Some(spans));
        for name in cal.classes.keys().filter(|n| n.as_str() != "field") {
            let class = lut.index_of(name);
            let area: u64 = blobs.iter().filter(|b| Some(b.class) == class).map(|b| u64::from(b.area)).sum();
            let share = shares.entry(name.clone()).or_insert_with(|| vec![0.0; images.len()]);
            share[i] = area as f64 / inside.max(1) as f64 * 100.0;
        }
    }
    Ok(shares)
}

/// `image` darkened, with every pixel of a colour class painted in the
/// colour `paint` gives its class's name.
pub fn painted(image: &Mat, lut: &Lut, paint: impl Fn(&str) -> [u8; 3]) -> Result<Mat, SetupError> {
    let mut out = image.try_clone()?;
    let step = out.step1(0)? * out.elem_size1();
    let (w, h) = (out.cols() as usize, out.rows() as usize);
    let data = out.data_bytes_mut()?;
    for y in 0..h {
        for x in 0..w {
            let p = &mut data[y * step + 3 * x..y * step + 3 * x + 3];
            let class = lut.class_of(p[0], p[1], p[2]);
            if Lut::forms_blobs(class) {
                p.copy_from_slice(&paint(lut.name_of(class)));
            } else {
                for c in p.iter_mut() {
                    *c /= 3;
                }
            }
        }
    }
    Ok(out)
}

/// Why a set-up step failed.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("click {click}: there is no picture {image} (0 to {})", pictures.saturating_sub(1))]
    NoPicture { click: usize, image: usize, pictures: usize },
    #[error("click {click}: {x},{y} lies outside the {width}x{height} picture")]
    OffPicture { click: usize, x: i32, y: i32, width: i32, height: i32 },
    #[error(transparent)]
    Vision(#[from] VisionError),
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two pictures, each a block of one HSV colour on black.
    fn pictures() -> Vec<Mat> {
        (0..2)
            .map(|k| {
                let mut m = Mat::new_rows_cols_with_default(20, 30, opencv::core::CV_8UC3, opencv::core::Scalar::all(0.0)).unwrap();
                for y in 5..15 {
                    for x in 5..15 {
                        *m.at_2d_mut::<Vec3b>(y, x).unwrap() = Vec3b::from([60 + k, 200, 200]);
                    }
                }
                m
            })
            .collect()
    }

    #[test]
    fn clicks_sample_their_disc_and_an_unlike_click_is_left_out() {
        let hsv = pictures();
        let click = |x, y, image| Click { class: "ball".into(), image, x, y, radius: 1 };
        let (samples, taken) = sample_clicks(&hsv, &[click(8, 8, 0), click(10, 10, 0), click(12, 9, 0), click(25, 2, 0), click(9, 9, 1)]).unwrap();
        // The click on the black (hue 0) is unlike the three on the block
        // (hue 60).
        assert_eq!(taken.iter().map(|t| t.odd).collect::<Vec<_>>(), vec![false, false, false, true, false]);
        assert_eq!(samples["ball"].len(), 2);
        assert!(samples["ball"][0].iter().all(|p| *p == [60, 200, 200]) && samples["ball"][1].iter().all(|p| *p == [61, 200, 200]));
        assert_eq!(taken[0].sample.kept.len(), 5, "a disc of radius 1");
        let e = sample_clicks(&hsv, &[click(30, 2, 0)]).unwrap_err().to_string();
        assert!(e.contains("30,2 lies outside the 30x20 picture"), "{e}");
        let e = sample_clicks(&hsv, &[click(3, 2, 2)]).unwrap_err().to_string();
        assert!(e.contains("there is no picture 2 (0 to 1)"), "{e}");
    }
}
