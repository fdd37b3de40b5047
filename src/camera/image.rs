//! Camera frames as 8-bit BGR OpenCV matrices, from the bytes a camera
//! channel carries: JPEG through TurboJPEG, anything else (PNG, ...)
//! through OpenCV, raw `bgr8` as it is. Sizes are checked before anything
//! is allocated.

use opencv::core::{Mat, Vector};
use opencv::prelude::*;

use super::{jpeg, CameraError};
use crate::msg::foxglove::RawImage;

/// Colour, and no EXIF orientation: camera frames are never rotated.
pub const IMREAD_FLAGS: i32 = opencv::imgcodecs::IMREAD_COLOR | opencv::imgcodecs::IMREAD_IGNORE_ORIENTATION;

/// Decode an encoded image to BGR: JPEG through TurboJPEG, anything else
/// (PNG, ...) through OpenCV.
pub fn decode_image(data: &[u8]) -> Result<Mat, CameraError> {
    if data.is_empty() {
        return Err(CameraError::Image("the file is empty (0 bytes)".to_owned()));
    }
    if data.starts_with(&[0xFF, 0xD8]) {
        return jpeg::decode(data).map_err(|e| CameraError::Image(format!("{} bytes do not decode as an image: {e}", data.len())));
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
        return Err(CameraError::Image(format!("{} bytes do not decode as an image", data.len())));
    }
    Ok(mat)
}

/// A BGR Mat as a raw `bgr8` image message at `log_time_ns`, in the
/// camera's frame, as [`raw_to_mat`] reads it back.
pub fn mat_to_raw(img: &Mat, log_time_ns: u64) -> Result<RawImage, CameraError> {
    if img.typ() != opencv::core::CV_8UC3 {
        return Err(CameraError::Image(format!("a frame of OpenCV type {} is not 8-bit BGR", img.typ())));
    }
    let data = if img.is_continuous() { img.data_bytes()?.to_vec() } else { img.try_clone()?.data_bytes()?.to_vec() };
    Ok(RawImage {
        timestamp: Some(crate::msg::timestamp(log_time_ns)),
        frame_id: "camera".to_owned(),
        width: img.cols() as u32,
        height: img.rows() as u32,
        encoding: "bgr8".to_owned(),
        step: 3 * img.cols() as u32,
        data,
    })
}

/// A raw image message as a BGR Mat.
pub fn raw_to_mat(raw: &RawImage) -> Result<Mat, CameraError> {
    let (w, h) = (raw.width as i32, raw.height as i32);
    if raw.encoding != "bgr8" || raw.data.len() != (raw.step as usize) * (raw.height as usize) || (raw.step as usize) < 3 * raw.width as usize {
        return Err(CameraError::Image(format!(
            "raw image {}x{} {:?} with {} bytes (step {}) is not a bgr8 image",
            raw.width, raw.height, raw.encoding, raw.data.len(), raw.step
        )));
    }
    let flat = Mat::from_slice(&raw.data)?;
    let shaped = flat.reshape_nd(3, &[h, w])?;
    Ok(shaped.try_clone()?)
}
