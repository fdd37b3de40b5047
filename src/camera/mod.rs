//! The camera model: what a picture of the field is, shared by everything
//! that makes or reads one (vision, the synthetic camera, the viewers, the
//! calibration commands). Pure code: no file, no device, no stage.
//!
//! * [`geometry`]: image pixels to field millimetres and back (homography,
//!   lens, parallax).
//! * [`tops`]: what each team's robots look like from above, as data, and
//!   the one rendering of a top that the synthetic camera paints and vision
//!   matches against.
//! * [`jpeg`], [`h264`], [`image`]: how frames are encoded and decoded.

pub mod geometry;
pub mod h264;
pub mod image;
pub mod jpeg;
pub mod tops;

/// What can go wrong in the camera model.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A vision file's description of the robot tops is wrong.
    #[error("{file}: {reason}")]
    Calibration { file: String, reason: String },
    #[error("field calibration: {0}")]
    Geometry(String),
    #[error("image: {0}")]
    Image(String),
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}
