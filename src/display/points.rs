//! The point clouds Rerun's MCAP import draws: the tracked robots and the
//! ball every frame, the field's lines once.

use super::*;

impl Display {
    /// The tracked robots as their four corners and a white point at the
    /// front, and the ball as four points: few bytes a frame, as every
    /// frame writes them.
    pub(super) fn points(&self, f: &FrameMsgs) -> Cloud {
        let mut cloud = Cloud::default();
        let Some(w) = &f.world else { return cloud };
        let size = self.field.robot_size_mm;
        let h = size / 2.0;
        for r in w.robots.iter().chain(&w.opponents) {
            let Some(p) = r.observed else { continue };
            let team = Team::try_from(r.team).unwrap_or(Team::Unspecified);
            let colour = palette::team(team, self.home_colour);
            let (s, c) = p.theta_rad.sin_cos();
            let at = |u: f64, v: f64| (p.x_mm + c * u - s * v, p.y_mm + s * u + c * v);
            for (u, v) in [(h, h), (-h, h), (-h, -h), (h, -h)] {
                let (x, y) = at(u, v);
                cloud.point(x, y, size, colour);
            }
            let (x, y) = at(h, 0.0);
            cloud.point(x, y, size, palette::LABEL);
        }
        if let Some(b) = w.ball.as_ref().and_then(|b| b.observed) {
            for k in 0..4 {
                let a = f64::from(k) / 4.0 * std::f64::consts::TAU;
                let r = BALL_DIAMETER_MM / 2.0;
                cloud.point(b.x_mm + r * a.cos(), b.y_mm + r * a.sin(), BALL_DIAMETER_MM / 2.0, ORANGE);
            }
        }
        cloud
    }
}

/// Points of a `foxglove.PointCloud`: x, y, z as f32 metres, then red,
/// green, blue and alpha bytes.
#[derive(Default)]
pub(super) struct Cloud {
    data: Vec<u8>,
}

impl Cloud {
    const STRIDE: u32 = 16;
    /// Spacing of the points along a segment of the field's lines, mm.
    const STEP_MM: f64 = 25.0;

    fn point(&mut self, x_mm: f64, y_mm: f64, z_mm: f64, rgba: u32) {
        for v in [m(x_mm), m(y_mm), m(z_mm)] {
            self.data.extend_from_slice(&(v as f32).to_le_bytes());
        }
        self.data.extend_from_slice(&rgba.to_be_bytes());
    }

    /// Points along a segment, its end left to the next one.
    pub(super) fn segment(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), z_mm: f64, rgba: u32) {
        let n = ((x1 - x0).hypot(y1 - y0) / Self::STEP_MM).ceil().max(1.0) as u32;
        for k in 0..n {
            let a = f64::from(k) / f64::from(n);
            self.point(x0 + a * (x1 - x0), y0 + a * (y1 - y0), z_mm, rgba);
        }
    }

    pub(super) fn into_message(self, t: u64) -> PointCloud {
        use packed_element_field::NumericType;
        let field = |name: &str, offset: u32, ty: NumericType| PackedElementField { name: name.to_owned(), offset, r#type: ty as i32 };
        PointCloud {
            timestamp: Some(stamp(t)),
            frame_id: FIELD_FRAME.to_owned(),
            pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
            point_stride: Self::STRIDE,
            fields: vec![
                field("x", 0, NumericType::Float32),
                field("y", 4, NumericType::Float32),
                field("z", 8, NumericType::Float32),
                field("red", 12, NumericType::Uint8),
                field("green", 13, NumericType::Uint8),
                field("blue", 14, NumericType::Uint8),
                field("alpha", 15, NumericType::Uint8),
            ],
            data: self.data.into(),
        }
    }
}
