//! Blobs: one pass over the image classifies every pixel through the lookup
//! table and collects runs of equal class; runs that touch in consecutive
//! rows are merged with union-find into connected regions (4-connected),
//! each with its area, barycentre and bounding box. Only the pixels inside
//! the field mask (one span per row) are read.

use super::colour::Lut;

/// A connected region of one colour class (its index in the lookup table),
/// in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelBlob {
    pub class: u8,
    pub area: u32,
    pub cx: f64,
    pub cy: f64,
    pub min_x: u32,
    pub min_y: u32,
    /// Exclusive.
    pub max_x: u32,
    pub max_y: u32,
}

#[derive(Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
    class: u8,
}

#[derive(Clone, Copy)]
struct Acc {
    area: u64,
    sx: u64,
    sy: u64,
    min_x: u32,
    min_y: u32,
    max_x: u32,
    max_y: u32,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Blobs of a packed BGR image (`step` bytes per row). `spans`, when given,
/// holds for each row the pixels `[x0, x1)` to read; the rest are ignored.
pub fn find_blobs(bgr: &[u8], width: usize, height: usize, step: usize, lut: &Lut, spans: Option<&[(u32, u32)]>) -> Vec<PixelBlob> {
    let mut runs: Vec<Run> = Vec::with_capacity(4096);
    // Index of the first run of each row, plus one past the end.
    let mut row_start: Vec<usize> = Vec::with_capacity(height + 1);
    for y in 0..height {
        row_start.push(runs.len());
        let row = &bgr[y * step..y * step + width * 3];
        let (mut x, end) = match spans.and_then(|s| s.get(y)) {
            Some(&(x0, x1)) => ((x0 as usize).min(width), (x1 as usize).min(width)),
            None => (0, width),
        };
        while x < end {
            let class = lut.class_of(row[3 * x], row[3 * x + 1], row[3 * x + 2]);
            if !Lut::forms_blobs(class) {
                x += 1;
                continue;
            }
            let x0 = x;
            x += 1;
            while x < end && lut.class_of(row[3 * x], row[3 * x + 1], row[3 * x + 2]) == class {
                x += 1;
            }
            runs.push(Run { y: y as u32, x0: x0 as u32, x1: x as u32, class });
        }
    }
    row_start.push(runs.len());

    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    for y in 1..height {
        let (mut a, a_end) = (row_start[y - 1], row_start[y]);
        let (mut b, b_end) = (row_start[y], row_start[y + 1]);
        while a < a_end && b < b_end {
            let (ra, rb) = (runs[a], runs[b]);
            if ra.x0 < rb.x1 && rb.x0 < ra.x1 && ra.class == rb.class {
                let (pa, pb) = (find(&mut parent, a as u32), find(&mut parent, b as u32));
                if pa != pb {
                    let (lo, hi) = if pa < pb { (pa, pb) } else { (pb, pa) };
                    parent[hi as usize] = lo;
                }
            }
            if ra.x1 <= rb.x1 { a += 1 } else { b += 1 }
        }
    }

    let mut accs: Vec<Option<(u8, Acc)>> = vec![None; runs.len()];
    for (i, &r) in runs.iter().enumerate() {
        let root = find(&mut parent, i as u32) as usize;
        let len = u64::from(r.x1 - r.x0);
        // Sum of x over the run: len * (x0 + x1 - 1) / 2, kept exact in halves.
        let sx2 = len * u64::from(r.x0 + r.x1 - 1);
        let e = accs[root].get_or_insert((r.class, Acc { area: 0, sx: 0, sy: 0, min_x: u32::MAX, min_y: u32::MAX, max_x: 0, max_y: 0 }));
        let acc = &mut e.1;
        acc.area += len;
        acc.sx += sx2;
        acc.sy += len * u64::from(r.y) * 2;
        acc.min_x = acc.min_x.min(r.x0);
        acc.max_x = acc.max_x.max(r.x1);
        acc.min_y = acc.min_y.min(r.y);
        acc.max_y = acc.max_y.max(r.y + 1);
    }
    accs.into_iter()
        .flatten()
        .map(|(class, a)| PixelBlob {
            class,
            area: a.area as u32,
            // Pixel centres sit at whole coordinates, as OpenCV draws and
            // measures them (and as the wall finder and the synthetic
            // camera place points).
            cx: a.sx as f64 / (2.0 * a.area as f64),
            cy: a.sy as f64 / (2.0 * a.area as f64),
            min_x: a.min_x,
            min_y: a.min_y,
            max_x: a.max_x,
            max_y: a.max_y,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::ColourClass;
    use crate::vision::colour::ColourCalibration;

    #[test]
    fn finds_regions_with_area_barycentre_and_box() {
        let (w, h) = (20, 10);
        let mut img = vec![20u8; w * h * 3];
        let mut paint = |x0: usize, y0: usize, x1: usize, y1: usize, bgr: [u8; 3]| {
            for y in y0..y1 {
                for x in x0..x1 {
                    img[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&bgr);
                }
            }
        };
        paint(2, 2, 6, 5, [0, 128, 255]); // ball, 4x3
        paint(10, 1, 12, 9, [60, 200, 40]); // green bar
        paint(12, 7, 16, 9, [60, 200, 40]); // green foot: one L-shaped blob
        paint(17, 0, 19, 2, [200, 60, 255]); // pink
        let lut = ColourCalibration::default_for_sim().lut().unwrap();
        let mut blobs = find_blobs(&img, w, h, w * 3, &lut, None);
        blobs.sort_by_key(|b| b.class);
        assert_eq!(blobs.len(), 3);
        let ball = blobs[0];
        assert_eq!((ball.class, ball.area), (ColourClass::Ball as u8, 12));
        assert_eq!((ball.cx, ball.cy), (3.5, 3.0));
        assert_eq!((ball.min_x, ball.min_y, ball.max_x, ball.max_y), (2, 2, 6, 5));
        let green = blobs[1];
        assert_eq!((green.class, green.area), (ColourClass::Green as u8, 16 + 8));
        assert_eq!((green.min_x, green.max_x, green.min_y, green.max_y), (10, 16, 1, 9));
        assert_eq!(blobs[2].class, ColourClass::Pink as u8);
        // A mask of columns 0..8 keeps only the ball.
        let masked = find_blobs(&img, w, h, w * 3, &lut, Some(&[(0, 8); 10]));
        assert_eq!(masked.iter().map(|b| b.class).collect::<Vec<_>>(), vec![ColourClass::Ball as u8]);
    }
}
