//! H.264 for camera frames through OpenH264: 8-bit BGR OpenCV frames in,
//! one Annex B access unit (the frame's NAL units, start codes included)
//! out, and back. The colour conversion on both sides is OpenCV's BT.601
//! I420, so a frame's pixels come back as near as the codec allows.
//!
//! A keyframe (an IDR picture, with the SPS and PPS before it) starts every
//! group of `keyframe_interval` frames, so a reader can start decoding at
//! any group: a seek, a cut, or a damaged group skipped.

use opencv::core::{Mat, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use openh264::encoder::{BitRate, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, Profile, RateControlMode, UsageType};
use openh264::formats::{YUVBuffer, YUVSource as _};
use openh264::OpenH264API;

use super::CameraError;

fn h264(e: openh264::Error) -> CameraError {
    CameraError::Image(format!("H.264: {e}"))
}

/// How frames are encoded: stored with each log that holds H.264 frames, so
/// a replay knows what it decodes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct H264Settings {
    /// Target bit rate, bits a second.
    pub bitrate_bps: u32,
    /// A keyframe every this many frames (at 33 fps, 66 is every 2 s).
    pub keyframe_interval: u32,
    /// Frames a second the rate control plans for.
    pub frame_rate_hz: f32,
}

impl H264Settings {
    /// mi20's default: 500 kbit/s and a keyframe every 2 s at 33 fps, for
    /// 640x480 frames. At 300 kbit/s the README's main job (seed 7) found
    /// our robots by their ids in 97.2 % of robot frames, robots bunched in
    /// a corner losing their patches' colours to the halved chroma; at 500,
    /// 99.4 %, and a 10-minute match's log is still over ten times smaller
    /// than JPEG's at quality 90 (docs/measured.md).
    pub const DEFAULT: H264Settings = H264Settings { bitrate_bps: 500_000, keyframe_interval: 66, frame_rate_hz: 33.33 };
}

/// One encoded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct EncodedFrame {
    /// Annex B: every NAL unit with its start code.
    pub data: Vec<u8>,
    /// An IDR picture (with its parameter sets): decoding can start here.
    pub keyframe: bool,
}

/// An H.264 encoder of BGR frames, one stream.
pub struct H264Encoder {
    encoder: Encoder,
    settings: H264Settings,
    /// Frames since the last keyframe.
    since_keyframe: u32,
    yuv: Mat,
}

impl H264Encoder {
    pub fn new(settings: H264Settings) -> Result<H264Encoder, CameraError> {
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(settings.bitrate_bps))
            .max_frame_rate(FrameRate::from_hz(settings.frame_rate_hz))
            .usage_type(UsageType::CameraVideoRealTime)
            .rate_control_mode(RateControlMode::Bitrate)
            .profile(Profile::Baseline)
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(settings.keyframe_interval))
            .num_threads(1);
        let mut encoder = Encoder::with_api_config(OpenH264API::from_source(), config).map_err(h264)?;
        // At its first frame OpenH264 warns on stderr that a bit rate is not
        // held exactly without skipping frames; mi20 skips none (every
        // camera frame is in the log), so the warning only alarms. Its
        // trace level, the one option it takes before that, goes to errors.
        let mut level = openh264_sys2::WELS_LOG_ERROR as std::os::raw::c_int;
        // SAFETY: the encoder is created and not yet initialised, which is
        // when OpenH264 takes the trace level (welsEncoderExt.cpp, SetOption);
        // the option points at an int that outlives the call.
        unsafe { encoder.raw_api().set_option(openh264_sys2::ENCODER_OPTION_TRACE_LEVEL, (&raw mut level).cast()) };
        Ok(H264Encoder { encoder, settings, since_keyframe: 0, yuv: Mat::default() })
    }

    /// Encode the next frame (8-bit BGR, even width and height).
    pub fn encode(&mut self, img: &Mat) -> Result<EncodedFrame, CameraError> {
        if img.typ() != CV_8UC3 || img.cols() % 2 != 0 || img.rows() % 2 != 0 {
            return Err(CameraError::Image(format!(
                "H.264: expected an 8-bit BGR image of even sides, got OpenCV type {} at {}x{}",
                img.typ(),
                img.cols(),
                img.rows()
            )));
        }
        // The group's first frame is a keyframe, whatever the encoder's own
        // count: a stream's groups are then exactly the interval long.
        if self.since_keyframe == 0 {
            self.encoder.force_intra_frame();
        }
        self.since_keyframe = (self.since_keyframe + 1) % self.settings.keyframe_interval.max(1);
        imgproc::cvt_color_def(img, &mut self.yuv, imgproc::COLOR_BGR2YUV_I420)?;
        let (w, h) = (img.cols() as usize, img.rows() as usize);
        let yuv = YUVBuffer::from_vec(self.yuv.data_bytes()?.to_vec(), w, h);
        let stream = self.encoder.encode(&yuv).map_err(h264)?;
        let keyframe = matches!(stream.frame_type(), FrameType::IDR | FrameType::I);
        Ok(EncodedFrame { data: stream.to_vec(), keyframe })
    }
}

/// Whether an Annex B access unit holds an IDR picture (NAL type 5).
pub fn is_keyframe(data: &[u8]) -> bool {
    openh264::nal_units(data).any(|nal| nal.iter().find(|&&b| b != 0).is_some_and(|_| nal_type(nal) == Some(5)))
}

/// The type of an Annex B NAL unit (its start code included).
fn nal_type(nal: &[u8]) -> Option<u8> {
    let start = nal.iter().position(|&b| b == 1)?;
    nal.get(start + 1).map(|b| b & 0x1f)
}

/// An H.264 decoder of one stream into BGR frames.
pub struct H264Decoder {
    decoder: openh264::decoder::Decoder,
    i420: Vec<u8>,
}

impl H264Decoder {
    pub fn new() -> Result<H264Decoder, CameraError> {
        let decoder = openh264::decoder::Decoder::with_api_config(OpenH264API::from_source(), openh264::decoder::DecoderConfig::new()).map_err(h264)?;
        Ok(H264Decoder { decoder, i420: Vec::new() })
    }

    /// Decode one access unit; `None` when it completes no picture (a
    /// stream that starts past its keyframe, or parameter sets alone).
    pub fn decode(&mut self, data: &[u8]) -> Result<Option<Mat>, CameraError> {
        let Some(frame) = self.decoder.decode(data).map_err(h264)? else { return Ok(None) };
        let (w, h) = frame.dimensions();
        super::jpeg::check_size(w, h)?;
        let (sy, su, sv) = frame.strides();
        // I420, contiguous, as OpenCV's conversion takes it.
        self.i420.clear();
        for row in 0..h {
            self.i420.extend_from_slice(&frame.y()[row * sy..row * sy + w]);
        }
        for (plane, stride) in [(frame.u(), su), (frame.v(), sv)] {
            for row in 0..h / 2 {
                self.i420.extend_from_slice(&plane[row * stride..row * stride + w / 2]);
            }
        }
        let i420 = Mat::new_rows_cols_with_data(h as i32 * 3 / 2, w as i32, &self.i420)?;
        let mut bgr = Mat::default();
        imgproc::cvt_color_def(&i420, &mut bgr, imgproc::COLOR_YUV2BGR_I420)?;
        Ok(Some(bgr))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Scalar;

    fn picture(shift: i32) -> Mat {
        let mut img = Mat::new_rows_cols_with_default(120, 160, CV_8UC3, Scalar::new(20.0, 20.0, 20.0, 0.0)).unwrap();
        imgproc::circle_def(&mut img, opencv::core::Point::new(40 + shift, 60), 15, Scalar::new(0.0, 128.0, 255.0, 0.0)).unwrap();
        imgproc::rectangle_def(&mut img, opencv::core::Rect::new(100, 30 + shift / 2, 30, 30), Scalar::new(255.0, 200.0, 0.0, 0.0)).unwrap();
        img
    }

    #[test]
    fn frames_come_back_near_their_pixels_with_a_keyframe_each_interval() {
        let settings = H264Settings { keyframe_interval: 5, ..H264Settings::DEFAULT };
        let mut enc = H264Encoder::new(settings).unwrap();
        let mut dec = H264Decoder::new().unwrap();
        for i in 0..12 {
            let img = picture(i);
            let f = enc.encode(&img).unwrap();
            assert_eq!(f.keyframe, i % 5 == 0, "frame {i}");
            assert_eq!(is_keyframe(&f.data), f.keyframe, "frame {i}");
            let back = dec.decode(&f.data).unwrap().expect("a picture a frame");
            let mut diff = Mat::default();
            opencv::core::absdiff(&img, &back, &mut diff).unwrap();
            let mean = opencv::core::mean_def(&diff).unwrap();
            assert!(mean[0] < 4.0 && mean[1] < 4.0 && mean[2] < 4.0, "frame {i}: mean difference {mean:?}");
        }
    }

    #[test]
    fn a_decoder_that_starts_mid_group_waits_for_the_next_keyframe() {
        let settings = H264Settings { keyframe_interval: 4, ..H264Settings::DEFAULT };
        let mut enc = H264Encoder::new(settings).unwrap();
        let frames: Vec<EncodedFrame> = (0..8).map(|i| enc.encode(&picture(i)).unwrap()).collect();
        let mut dec = H264Decoder::new().unwrap();
        for (i, f) in frames.iter().enumerate().skip(2) {
            let got = dec.decode(&f.data);
            if i < 4 {
                assert!(matches!(got, Ok(None) | Err(_)), "frame {i} decoded without its keyframe");
            } else {
                assert!(got.unwrap().is_some(), "frame {i}");
            }
        }
        assert!(H264Decoder::new().unwrap().decode(b"\x00\x00\x00\x01garbage").map_or(true, |f| f.is_none()));
    }
}

