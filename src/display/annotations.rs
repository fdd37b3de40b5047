//! Vision's blobs and identified robots over the camera image.

use super::*;

impl Display {
    pub(super) fn annotations(&self, t: u64, f: &FrameMsgs) -> ImageAnnotations {
        let ts = Some(stamp(t));
        let mut a = ImageAnnotations { timestamp: ts, ..ImageAnnotations::default() };
        for b in f.blobs.iter().flat_map(|b| &b.blobs) {
            let (x0, y0, x1, y1) = (f64::from(b.min_x_px), f64::from(b.min_y_px), f64::from(b.max_x_px) + 1.0, f64::from(b.max_y_px) + 1.0);
            let class = if b.class_name.is_empty() {
                ColourClass::try_from(b.colour).map_or("?".to_owned(), |c| c.as_str_name().trim_start_matches("COLOUR_CLASS_").to_lowercase())
            } else {
                b.class_name.clone()
            };
            a.points.push(PointsAnnotation {
                timestamp: ts,
                r#type: points_annotation::Type::LineLoop as i32,
                points: vec![Point2 { x: x0, y: y0 }, Point2 { x: x1, y: y0 }, Point2 { x: x1, y: y1 }, Point2 { x: x0, y: y1 }],
                outline_color: Some(rgba(palette::colour_class(b.colour))),
                thickness: 1.0,
                metadata: vec![kv("class", class), kv("area_px", b.area_px.to_string())],
                ..PointsAnnotation::default()
            });
        }
        let (Some(s), Some(mapping)) = (&f.snapshot, &self.mapping) else { return a };
        for r in s.robots.iter().filter(|r| r.seen) {
            let Some(p) = r.pose else { continue };
            let (u, v) = mapping.to_pixel(p.x_mm, p.y_mm);
            a.circles.push(CircleAnnotation { metadata: vec![kv("robot_id", r.robot_id.to_string())], ..ring(t, u, v, 24.0, self.team_color(Team::Home)) });
            a.texts.push(TextAnnotation {
                timestamp: ts,
                position: Some(px(u + 12.0, v - 12.0)),
                text: r.robot_id.to_string(),
                font_size: 12.0,
                text_color: Some(rgba(palette::LABEL)),
                background_color: Some(rgba(palette::LABEL_BACKGROUND)),
                ..TextAnnotation::default()
            });
        }
        if let Some(b) = s.ball.as_ref().filter(|b| b.seen).and_then(|b| b.position) {
            let (u, v) = mapping.to_pixel(b.x_mm, b.y_mm);
            a.circles.push(ring(t, u, v, 18.0, rgba(ORANGE)));
        }
        a
    }
}

/// A ring of `diameter` pixels around `u`, `v` on the image.
fn ring(t: u64, u: f64, v: f64, diameter: f64, color: Color) -> CircleAnnotation {
    CircleAnnotation {
        timestamp: Some(stamp(t)),
        position: Some(px(u, v)),
        diameter,
        thickness: 2.0,
        outline_color: Some(color),
        ..CircleAnnotation::default()
    }
}
