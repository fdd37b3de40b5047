//! Camera sources at the edge: a camera device or a video file or stream
//! through OpenCV's VideoCapture, or a directory of pictures read in name
//! order. Each frame comes out as a BGR image.

use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{VideoCapture, CAP_ANY, CAP_PROP_FPS, CAP_PROP_FRAME_COUNT};

#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("camera {source_name}: cannot open ({reason})")]
    Open { source_name: String, reason: String },
    #[error("camera {source_name}: frame {frame}: {reason}")]
    Read { source_name: String, frame: u64, reason: String },
}

enum Kind {
    Capture(VideoCapture),
    Pictures(Vec<PathBuf>),
}

/// An open camera source.
pub struct Camera {
    name: String,
    kind: Kind,
    frame: u64,
}

const PICTURES: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff"];

impl Camera {
    /// Open `spec`: a directory of pictures, a device number (`0`), or a
    /// video file or stream URL.
    pub fn open(spec: &str) -> Result<Camera, CameraError> {
        let open_err = |reason: String| CameraError::Open { source_name: spec.to_owned(), reason };
        let path = Path::new(spec);
        if path.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| open_err(e.to_string()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().and_then(|e| e.to_str()).is_some_and(|e| PICTURES.contains(&e.to_lowercase().as_str())))
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(open_err("the directory holds no pictures (png, jpg, bmp, tif)".to_owned()));
            }
            return Ok(Camera { name: spec.to_owned(), kind: Kind::Pictures(files), frame: 0 });
        }
        let capture = match spec.parse::<i32>() {
            Ok(index) => VideoCapture::new(index, CAP_ANY),
            Err(_) => {
                if !spec.contains("://") && !path.exists() {
                    return Err(open_err("no such file".to_owned()));
                }
                VideoCapture::from_file(spec, CAP_ANY)
            }
        }
        .map_err(|e| open_err(e.to_string()))?;
        if !capture.is_opened().unwrap_or(false) {
            return Err(open_err("OpenCV could not open it as a camera, video or stream".to_owned()));
        }
        Ok(Camera { name: spec.to_owned(), kind: Kind::Capture(capture), frame: 0 })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where frame `frame` came from: the picture's file for a folder of
    /// pictures, the source's name otherwise.
    pub fn frame_source(&self, frame: u64) -> String {
        match &self.kind {
            Kind::Pictures(files) => files.get(frame as usize).map_or_else(|| self.name.clone(), |f| f.display().to_string()),
            Kind::Capture(_) => format!("{} (frame {frame})", self.name),
        }
    }

    /// Frames per second the source declares, if any.
    pub fn fps(&self) -> Option<f64> {
        match &self.kind {
            Kind::Capture(c) => c.get(CAP_PROP_FPS).ok().filter(|f| f.is_finite() && *f > 0.0),
            Kind::Pictures(_) => None,
        }
    }

    /// When the footage began, in nanoseconds since 1970 UTC, as its files
    /// tell, and how that was found: a directory's first picture's
    /// modification time, or a video file's less its length at `fps`
    /// (recorders write a file until the recording ends). `None` for a
    /// device or a stream, which deliver frames now.
    pub fn recorded_start_utc_ns(&self, fps: f64) -> Option<(u64, String)> {
        let modified = |p: &Path| -> Option<u64> {
            let t = std::fs::metadata(p).ok()?.modified().ok()?;
            u64::try_from(t.duration_since(std::time::UNIX_EPOCH).ok()?.as_nanos()).ok()
        };
        match &self.kind {
            Kind::Pictures(files) => {
                let first = files.first()?;
                Some((modified(first)?, format!("the modification time of {}", first.display())))
            }
            Kind::Capture(c) => {
                let path = Path::new(&self.name);
                if !path.is_file() {
                    return None;
                }
                let end = modified(path)?;
                let frames = c.get(CAP_PROP_FRAME_COUNT).ok().filter(|n| n.is_finite() && *n > 0.0);
                let length_ns = frames.map_or(0.0, |n| n / fps * 1e9) as u64;
                let how = if frames.is_some() { "its modification time less its length" } else { "its modification time" };
                Some((end.saturating_sub(length_ns), format!("{how} ({})", path.display())))
            }
        }
    }

    /// The next frame, or `None` when the source has ended.
    pub fn read(&mut self) -> Result<Option<Mat>, CameraError> {
        let frame = self.frame;
        let read_err = |reason: String| CameraError::Read { source_name: self.name.clone(), frame, reason };
        let mat = match &mut self.kind {
            Kind::Capture(c) => {
                let mut m = Mat::default();
                match c.read(&mut m) {
                    Ok(true) if !m.empty() => m,
                    Ok(_) => return Ok(None),
                    Err(e) => return Err(read_err(e.to_string())),
                }
            }
            Kind::Pictures(files) => {
                let Some(file) = files.get(frame as usize) else { return Ok(None) };
                let bytes = std::fs::read(file).map_err(|e| read_err(format!("{}: {e}", file.display())))?;
                crate::camera::image::decode_image(&bytes).map_err(|e| read_err(format!("{}: {e}", file.display())))?
            }
        };
        self.frame += 1;
        Ok(Some(mat))
    }
}
