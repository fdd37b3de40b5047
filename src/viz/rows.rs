//! The rows of many frames, batched per entity and sent to Rerun with
//! `send_columns`: one call per entity and batch instead of one per frame.

use std::collections::BTreeMap;

use rerun::{Boxes2D, Color, EncodedImage, LineStrips2D, Points2D, RecordingStream, Scalars, StateChange, TextLog, TimeColumn, VideoStream};

use super::{rr, VizError};

/// One frame's rows for every entity, before they are batched.
#[derive(Default)]
pub(super) struct Rows {
    /// Per entity: (frame, log time ns) and the row's parts.
    pub(super) strips: BTreeMap<String, Vec<((i64, i64), Vec<[f32; 2]>, Color, String)>>,
    pub(super) points: BTreeMap<String, Vec<((i64, i64), Vec<[f32; 2]>, Vec<Color>, Vec<String>, f32)>>,
    pub(super) boxes: BTreeMap<String, Vec<((i64, i64), Vec<[f32; 2]>, Vec<[f32; 2]>, Vec<Color>)>>,
    pub(super) images: Vec<((i64, i64), Vec<u8>)>,
    /// H.264 camera frames (Annex B), with whether each is a keyframe.
    pub(super) video: Vec<((i64, i64), Vec<u8>, bool)>,
    /// The stream's codec has been logged (once, static).
    pub(super) video_started: bool,
    /// The bytes of `images` and `video`.
    pub(super) image_bytes: usize,
    pub(super) scalars: BTreeMap<String, Vec<((i64, i64), f64)>>,
    pub(super) states: BTreeMap<String, Vec<((i64, i64), String)>>,
    pub(super) texts: BTreeMap<String, Vec<((i64, i64), String, &'static str)>>,
    pub(super) frames: usize,
}

impl Rows {
    pub(super) fn is_empty(&self) -> bool {
        self.frames == 0
    }

    pub(super) fn send(&mut self, rec: &RecordingStream) -> Result<(), VizError> {
        for (entity, rows) in std::mem::take(&mut self.strips) {
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let (mut strips, mut colors, mut labels) = (Vec::new(), Vec::new(), Vec::new());
            for (_, strip, colour, label) in rows {
                strips.push(strip);
                colors.push(colour);
                labels.push(label);
            }
            let columns = LineStrips2D::new(strips).with_colors(colors).with_labels(labels).columns_of_unit_batches().map_err(rr)?;
            rec.send_columns(entity, index(&keys), columns).map_err(rr)?;
        }
        for (entity, rows) in std::mem::take(&mut self.points) {
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let lengths: Vec<usize> = rows.iter().map(|r| r.1.len()).collect();
            let radius = rows.first().map_or(5.0, |r| r.4);
            let mut positions = Vec::new();
            let mut colors = Vec::new();
            let mut labels = Vec::new();
            let mut radii = Vec::new();
            for r in rows {
                radii.extend(std::iter::repeat_n(radius, r.1.len()));
                positions.extend(r.1);
                colors.extend(r.2);
                labels.extend(r.3);
            }
            let mut points = Points2D::new(positions).with_colors(colors).with_radii(radii);
            if labels.len() == lengths.iter().sum::<usize>() {
                points = points.with_labels(labels);
            }
            let columns = points.columns(lengths).map_err(rr)?;
            rec.send_columns(entity, index(&keys), columns).map_err(rr)?;
        }
        for (entity, rows) in std::mem::take(&mut self.boxes) {
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let lengths: Vec<usize> = rows.iter().map(|r| r.1.len()).collect();
            let (mut mins, mut sizes, mut colors) = (Vec::new(), Vec::new(), Vec::new());
            for r in rows {
                mins.extend(r.1);
                sizes.extend(r.2);
                colors.extend(r.3);
            }
            let columns = Boxes2D::from_mins_and_sizes(mins, sizes).with_colors(colors).columns(lengths).map_err(rr)?;
            rec.send_columns(entity, index(&keys), columns).map_err(rr)?;
        }
        self.send_images(rec)?;
        for (entity, rows) in std::mem::take(&mut self.scalars) {
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let columns = Scalars::new(rows.iter().map(|r| r.1)).columns_of_unit_batches().map_err(rr)?;
            rec.send_columns(entity, index(&keys), columns).map_err(rr)?;
        }
        for (entity, rows) in std::mem::take(&mut self.states) {
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let columns = StateChange::new().with_state(rows.into_iter().map(|r| r.1)).columns_of_unit_batches().map_err(rr)?;
            rec.send_columns(entity, index(&keys), columns).map_err(rr)?;
        }
        for (entity, rows) in std::mem::take(&mut self.texts) {
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let levels: Vec<&'static str> = rows.iter().map(|r| r.2).collect();
            let columns = TextLog::update_fields()
                .with_many_text(rows.into_iter().map(|r| r.1))
                .with_many_level(levels)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns(entity, index(&keys), columns).map_err(rr)?;
        }
        self.frames = 0;
        Ok(())
    }

    /// Send the camera frames gathered so far: they are most of a batch's
    /// bytes, so they go out on their own once they reach
    /// [`super::BATCH_IMAGE_BYTES`], and the rest waits for a whole batch.
    pub(super) fn send_images(&mut self, rec: &RecordingStream) -> Result<(), VizError> {
        if !self.images.is_empty() {
            let rows = std::mem::take(&mut self.images);
            self.image_bytes = 0;
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let blobs: Vec<rerun::components::Blob> = rows.into_iter().map(|r| r.1.into()).collect();
            let n = blobs.len();
            let columns = EncodedImage::update_fields()
                .with_many_blob(blobs)
                .with_many_media_type(std::iter::repeat_n(rerun::components::MediaType::jpeg(), n))
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns("camera/image", index(&keys), columns).map_err(rr)?;
        }
        if !self.video.is_empty() {
            if !self.video_started {
                rec.log_static("camera/image", &VideoStream::new(rerun::components::VideoCodec::H264)).map_err(rr)?;
                self.video_started = true;
            }
            let rows = std::mem::take(&mut self.video);
            self.image_bytes = 0;
            let keys: Vec<_> = rows.iter().map(|r| r.0).collect();
            let keyframes: Vec<bool> = rows.iter().map(|r| r.2).collect();
            let samples: Vec<rerun::components::VideoSample> = rows.into_iter().map(|r| r.1.into()).collect();
            let columns = VideoStream::update_fields()
                .with_many_sample(samples)
                .with_many_is_keyframe(keyframes)
                .columns_of_unit_batches()
                .map_err(rr)?;
            rec.send_columns("camera/image", index(&keys), columns).map_err(rr)?;
        }
        Ok(())
    }
}

fn index(keys: &[(i64, i64)]) -> [TimeColumn; 2] {
    [TimeColumn::new_sequence("frame", keys.iter().map(|k| k.0)), TimeColumn::new_duration_nanos("log_time", keys.iter().map(|k| k.1))]
}
