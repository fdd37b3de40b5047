//! JPEG for camera frames through libjpeg-turbo's TurboJPEG: BGR pixels in
//! and out, so no channel swap on the way. Frames are 8-bit BGR OpenCV
//! matrices, as everywhere else in vision. Chroma is subsampled 4:2:0, as a
//! camera's MJPEG stream is.

use opencv::core::{Mat, Scalar, CV_8UC3};
use opencv::prelude::*;
use turbojpeg::{Image, PixelFormat, Subsamp};

use super::CameraError;

fn tj(e: turbojpeg::Error) -> CameraError {
    CameraError::Image(format!("JPEG: {e}"))
}

/// Encode an 8-bit BGR frame at `quality` (1-100).
pub fn encode(img: &Mat, quality: i32) -> Result<Vec<u8>, CameraError> {
    if img.typ() != CV_8UC3 || !img.is_continuous() {
        return Err(CameraError::Image(format!("JPEG: expected a continuous 8-bit BGR image, got OpenCV type {}", img.typ())));
    }
    let (w, h) = (img.cols() as usize, img.rows() as usize);
    let image = Image { pixels: img.data_bytes()?, width: w, pitch: 3 * w, height: h, format: PixelFormat::BGR };
    let mut compressor = turbojpeg::Compressor::new().map_err(tj)?;
    compressor.set_quality(quality.clamp(1, 100));
    compressor.set_subsamp(Subsamp::Sub2x2);
    compressor.compress_to_vec(image).map_err(tj)
}

/// The largest frame mi20 decodes, a side in pixels: 4096 covers 4K UHD
/// and every `--resolution` a recording may have. A larger header is
/// refused before its pixels are allocated (16384x16384 would ask for
/// 805 MB).
pub const MAX_SIDE_PX: usize = 4096;

/// Whether a decoder may allocate a `w` x `h` frame.
pub fn check_size(w: usize, h: usize) -> Result<(), CameraError> {
    if w == 0 || h == 0 || w > MAX_SIDE_PX || h > MAX_SIDE_PX {
        return Err(CameraError::Image(format!("the image header says {w}x{h}; mi20 decodes frames of 1 to {MAX_SIDE_PX} pixels a side")));
    }
    Ok(())
}

/// Decode a JPEG into an 8-bit BGR frame.
pub fn decode(data: &[u8]) -> Result<Mat, CameraError> {
    let mut decompressor = turbojpeg::Decompressor::new().map_err(tj)?;
    let header = decompressor.read_header(data).map_err(tj)?;
    let (w, h) = (header.width, header.height);
    check_size(w, h)?;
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

    #[test]
    fn a_header_claiming_16384_by_16384_is_refused_before_any_pixels_are_allocated() {
        let img = Mat::new_rows_cols_with_default(16, 16, CV_8UC3, Scalar::all(90.0)).expect("mat");
        let mut data = encode(&img, 90).expect("encode");
        // The SOF0 marker holds the height and width, big-endian, after its
        // length and precision.
        let sof = data.windows(2).position(|w| w == [0xFF, 0xC0]).expect("baseline SOF0");
        data[sof + 5..sof + 9].copy_from_slice(&[0x40, 0x00, 0x40, 0x00]);
        let e = decode(&data).unwrap_err().to_string();
        assert!(e.contains("16384x16384") && e.contains("4096"), "{e}");
    }
}
