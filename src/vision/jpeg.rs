//! JPEG for camera frames through libjpeg-turbo's TurboJPEG: BGR pixels in
//! and out, so no channel swap on the way. Frames are 8-bit BGR OpenCV
//! matrices, as everywhere else in vision. Chroma is subsampled 4:2:0, as a
//! camera's MJPEG stream is.

use opencv::core::{Mat, Scalar, CV_8UC3};
use opencv::prelude::*;
use turbojpeg::{Image, PixelFormat, Subsamp};

use super::VisionError;

fn tj(e: turbojpeg::Error) -> VisionError {
    VisionError::Image(format!("JPEG: {e}"))
}

/// Encode an 8-bit BGR frame at `quality` (1-100).
pub fn encode(img: &Mat, quality: i32) -> Result<Vec<u8>, VisionError> {
    if img.typ() != CV_8UC3 || !img.is_continuous() {
        return Err(VisionError::Image(format!("JPEG: expected a continuous 8-bit BGR image, got OpenCV type {}", img.typ())));
    }
    let (w, h) = (img.cols() as usize, img.rows() as usize);
    let image = Image { pixels: img.data_bytes()?, width: w, pitch: 3 * w, height: h, format: PixelFormat::BGR };
    let mut compressor = turbojpeg::Compressor::new().map_err(tj)?;
    compressor.set_quality(quality.clamp(1, 100));
    compressor.set_subsamp(Subsamp::Sub2x2);
    compressor.compress_to_vec(image).map_err(tj)
}

/// Decode a JPEG into an 8-bit BGR frame.
pub fn decode(data: &[u8]) -> Result<Mat, VisionError> {
    let mut decompressor = turbojpeg::Decompressor::new().map_err(tj)?;
    let header = decompressor.read_header(data).map_err(tj)?;
    let (w, h) = (header.width, header.height);
    if w == 0 || h == 0 || w > 16_384 || h > 16_384 {
        return Err(VisionError::Image(format!("JPEG: implausible size {w}x{h}")));
    }
    let mut mat = Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC3, Scalar::all(0.0))?;
    let image = Image { pixels: mat.data_bytes_mut()?, width: w, pitch: 3 * w, height: h, format: PixelFormat::BGR };
    decompressor.decompress(data, image).map_err(tj)?;
    Ok(mat)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_survives_the_round_trip_and_garbage_is_refused() {
        let mut img = Mat::new_rows_cols_with_default(48, 64, CV_8UC3, Scalar::new(20.0, 120.0, 240.0, 0.0)).expect("mat");
        *img.at_2d_mut::<opencv::core::Vec3b>(10, 10).expect("px") = opencv::core::Vec3b::from([255, 255, 255]);
        let data = encode(&img, 90).expect("encode");
        assert_eq!(&data[..2], &[0xFF, 0xD8]);
        let back = decode(&data).expect("decode");
        assert_eq!((back.cols(), back.rows()), (64, 48));
        let px = back.at_2d::<opencv::core::Vec3b>(30, 40).expect("px");
        // BGR order kept: blue low, red high.
        assert!((i32::from(px[0]) - 20).abs() < 8 && (i32::from(px[2]) - 240).abs() < 8, "{px:?}");
        assert!(decode(&[0xFF, 0xD8, 0, 1, 2]).is_err());
    }
}
