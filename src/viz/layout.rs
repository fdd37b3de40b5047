//! The picture every view starts from: the field in screen coordinates,
//! the colours, robot outlines, the static field lines and the default
//! blueprint.

use rerun::{Color, LineStrips2D, RecordingStream};

use super::{rr, VizError};
use crate::field::*;
use crate::msg::v1::{Team, TeamColour};

/// Screen position of a field point.
pub fn screen(x_mm: f64, y_mm: f64) -> [f32; 2] {
    [x_mm as f32, -y_mm as f32]
}

pub(super) use crate::palette::{ORANGE, TARGET, TRUTH, WHITE};

/// A colour at a third of its opacity, for predictions.
pub(super) trait Faded {
    fn into_faded(self) -> Color;
}

impl Faded for Color {
    fn into_faded(self) -> Color {
        let [r, g, b, a] = self.to_array();
        Color::from_unmultiplied_rgba(r, g, b, a / 3)
    }
}

pub(super) fn team_colour(team: Team, home_colour: TeamColour) -> Color {
    Color::from_u32(crate::palette::team(team, home_colour))
}

/// The field's lines, as strips in screen coordinates.
pub fn field_lines(field: &FieldGeometry) -> Vec<Vec<[f32; 2]>> {
    field.markings().into_iter().map(|strip| strip.into_iter().map(|(x, y)| screen(x, y)).collect()).collect()
}

/// A robot `size_mm` across at its pose.
pub(super) fn robot_outline(x: f64, y: f64, theta: f64, size_mm: f64) -> Vec<[f32; 2]> {
    let h = size_mm / 2.0;
    let (s, c) = theta.sin_cos();
    let corner = |px: f64, py: f64| screen(x + c * px - s * py, y + s * px + c * py);
    // The outline, then a tick from the centre to the front.
    vec![corner(h, h), corner(-h, h), corner(-h, -h), corner(h, -h), corner(h, h), corner(h, 0.0), corner(0.0, 0.0)]
}

/// Everything static: the field, and the layout of the views.
pub fn blueprint() -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{Blueprint, Horizontal, Spatial2DView, StateTimelineView, Tabs, TextLogView, TimeSeriesView, Vertical};
    Blueprint::new(Horizontal::new([
        Vertical::new([
            Spatial2DView::new("field").with_origin("/field").into(),
            Tabs::new([
                TextLogView::new("decisions").with_origin("/decisions").into(),
                TextLogView::new("events").with_origin("/events").into(),
                StateTimelineView::new("FSM states").with_origin("/fsm").into(),
            ])
            .into(),
        ])
        .with_row_shares([3.0, 1.0])
        .into(),
        Vertical::new([
            Spatial2DView::new("camera").with_origin("/camera").into(),
            TimeSeriesView::new("commanded vs observed speed").with_origin("/plots/speed").into(),
            TimeSeriesView::new("ball speed").with_origin("/plots/ball_speed").into(),
            TimeSeriesView::new("observations").with_origin("/plots/observations").into(),
        ])
        .into(),
    ]))
}

/// Log the static field: the one the log states, or `--field`.
pub fn log_static(rec: &RecordingStream, field: &FieldGeometry) -> Result<(), VizError> {
    let k = (field.length_mm / FieldGeometry::MIROSOT.length_mm) as f32;
    rec.log_static("field/lines", &LineStrips2D::new(field_lines(field)).with_colors([Color::from_u32(WHITE)]).with_radii([4.0 * k])).map_err(rr)
}
