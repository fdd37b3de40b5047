//! MiroSot 5v5 geometry and timing, in the field frame of `schemas/`
//! (origin at the centre, +x towards the opponent's goal, millimetres).
//!
//! A field's dimensions have one type, [`FieldGeometry`]; mi20's stages
//! play on [`MIROSOT`]. The robots, the ball and the camera's clock are
//! constants.

/// The field mi20's stages play on, [`FieldGeometry::MIROSOT`] by a
/// shorter name.
pub const MIROSOT: FieldGeometry = FieldGeometry::MIROSOT;

/// Robots are at most a 75 mm cube.
pub const ROBOT_SIZE_MM: f64 = 75.0;
pub const BALL_DIAMETER_MM: f64 = 42.7;
pub const BALL_RADIUS_MM: f64 = BALL_DIAMETER_MM / 2.0;
pub const BALL_MASS_KG: f64 = 0.046;

/// Robots per team.
pub const TEAM_SIZE: usize = 5;

/// The camera delivers a frame every 30 ms (about 33 fps).
pub const FRAME_PERIOD_NS: u64 = 30_000_000;
/// Typical dead time between a command and its effect on the camera image.
pub const DEAD_TIME_FRAMES: u32 = 3;

/// The dimensions of a field, as a run configuration stores them and the
/// statistics read them back from a log. mi20's stages play on
/// [`FieldGeometry::MIROSOT`]; a log of another
/// league's field says so here, and `mi20 stats` measures against it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldGeometry {
    /// Along x, goal line to goal line.
    pub length_mm: f64,
    /// Along y, side wall to side wall.
    pub width_mm: f64,
    /// The goal mouth, along y.
    pub goal_width_mm: f64,
    pub goal_depth_mm: f64,
    pub goal_area_depth_mm: f64,
    pub goal_area_width_mm: f64,
    pub penalty_area_depth_mm: f64,
    pub penalty_area_width_mm: f64,
    pub centre_circle_radius_mm: f64,
    /// Leg of the corner triangles; 0 for square corners.
    pub corner_triangle_mm: f64,
    /// The league's robots, across (drawings size them by it); MiroSot's
    /// 75 mm when a field file does not say.
    #[serde(default = "mirosot_robot", skip_serializing_if = "is_mirosot_robot")]
    pub robot_size_mm: f64,
}

fn mirosot_robot() -> f64 {
    ROBOT_SIZE_MM
}

fn is_mirosot_robot(size: &f64) -> bool {
    *size == ROBOT_SIZE_MM
}

impl FieldGeometry {
    /// The MiroSot 5v5 field: 2200 x 1800 mm, a 400 x 150 mm goal, a
    /// 150 x 500 mm goal area, a 350 x 800 mm penalty area, a 250 mm centre
    /// circle and 70 mm corner triangles.
    pub const MIROSOT: FieldGeometry = FieldGeometry {
        length_mm: 2200.0,
        width_mm: 1800.0,
        goal_width_mm: 400.0,
        goal_depth_mm: 150.0,
        goal_area_depth_mm: 150.0,
        goal_area_width_mm: 500.0,
        penalty_area_depth_mm: 350.0,
        penalty_area_width_mm: 800.0,
        centre_circle_radius_mm: 250.0,
        corner_triangle_mm: 70.0,
        robot_size_mm: ROBOT_SIZE_MM,
    };

    pub const fn half_length_mm(&self) -> f64 {
        self.length_mm / 2.0
    }

    pub const fn half_width_mm(&self) -> f64 {
        self.width_mm / 2.0
    }

    /// The playing surface and both goals grown by `margin_mm` on every
    /// side, as one closed outline (no corner triangles): what the camera's
    /// mask covers and what the synthetic camera keeps black inside a
    /// surround.
    pub fn grown_outline(&self, margin_mm: f64) -> [(f64, f64); 12] {
        let m = margin_mm;
        let (gl, gw) = (self.half_length_mm() + self.goal_depth_mm + m, self.goal_width_mm / 2.0 + m);
        let (l, w) = (self.half_length_mm() + m, self.half_width_mm() + m);
        [(-l, w), (l, w), (l, gw), (gl, gw), (gl, -gw), (l, -gw), (l, -w), (-l, -w), (-l, -gw), (-gl, -gw), (-gl, gw), (-l, gw)]
    }

    /// The field's walls as one closed outline, counter-clockwise, in mm:
    /// the corner triangles cut the corners and each goal is a pocket with
    /// a back wall.
    pub fn wall_outline(&self) -> Vec<(f64, f64)> {
        let (l, w, c) = (self.half_length_mm(), self.half_width_mm(), self.corner_triangle_mm);
        let (gw, gd) = (self.goal_width_mm / 2.0, self.goal_depth_mm);
        vec![
            (-l + c, -w),
            (l - c, -w),
            (l, -w + c),
            (l, -gw),
            (l + gd, -gw),
            (l + gd, gw),
            (l, gw),
            (l, w - c),
            (l - c, w),
            (-l + c, w),
            (-l, w - c),
            (-l, gw),
            (-l - gd, gw),
            (-l - gd, -gw),
            (-l, -gw),
            (-l, -w + c),
        ]
    }

    /// Whether `(x, y)` (mm) lies inside the wall outline, goals included
    /// (the even-odd rule).
    pub fn inside_walls(&self, (x, y): (f64, f64)) -> bool {
        let outline = self.wall_outline();
        let edges = outline.iter().zip(outline.iter().cycle().skip(1));
        edges.filter(|(a, b)| (a.1 > y) != (b.1 > y) && x < a.0 + (y - a.1) / (b.1 - a.1) * (b.0 - a.0)).count() % 2 == 1
    }

    /// The point of the wall outline nearest to `(x, y)` (mm).
    pub fn nearest_wall_point(&self, (x, y): (f64, f64)) -> (f64, f64) {
        let outline = self.wall_outline();
        outline
            .iter()
            .zip(outline.iter().cycle().skip(1))
            .map(|(a, b)| {
                let (ab, ap) = ((b.0 - a.0, b.1 - a.1), (x - a.0, y - a.1));
                let t = ((ap.0 * ab.0 + ap.1 * ab.1) / (ab.0 * ab.0 + ab.1 * ab.1).max(1e-12)).clamp(0.0, 1.0);
                (a.0 + t * ab.0, a.1 + t * ab.1)
            })
            .min_by(|q, r| (q.0 - x).hypot(q.1 - y).total_cmp(&(r.0 - x).hypot(r.1 - y)))
            .unwrap_or((x, y))
    }

    /// The field's markings in mm, as polylines: the wall outline (closed),
    /// the centre line, the centre circle, both goal and penalty areas and
    /// the goal lines across the mouths. Every drawing of the field (Rerun,
    /// Foxglove, the report) draws these.
    pub fn markings(&self) -> Vec<Vec<(f64, f64)>> {
        let (l, w) = (self.half_length_mm(), self.half_width_mm());
        let mut strips = Vec::new();
        let mut outline = self.wall_outline();
        outline.push(outline[0]);
        strips.push(outline);
        strips.push(vec![(0.0, w), (0.0, -w)]);
        let r = self.centre_circle_radius_mm;
        strips.push(
            (0..=64)
                .map(|k| {
                    let a = f64::from(k) / 64.0 * std::f64::consts::TAU;
                    (r * a.cos(), r * a.sin())
                })
                .collect(),
        );
        for side in [-1.0, 1.0] {
            let gx = side * l;
            for (depth, width) in [(self.goal_area_depth_mm, self.goal_area_width_mm), (self.penalty_area_depth_mm, self.penalty_area_width_mm)] {
                let (ix, hw) = (gx - side * depth, width / 2.0);
                strips.push(vec![(gx, hw), (ix, hw), (ix, -hw), (gx, -hw)]);
            }
            strips.push(vec![(gx, self.goal_width_mm / 2.0), (gx, -self.goal_width_mm / 2.0)]);
        }
        strips
    }

    /// The area a drawing of the whole field shows: (min x, min y, width,
    /// height) in mm, the goals and `margin_mm` on every side included.
    pub fn extent(&self, margin_mm: f64) -> (f64, f64, f64, f64) {
        let (l, w) = (self.half_length_mm() + self.goal_depth_mm + margin_mm, self.half_width_mm() + margin_mm);
        (-l, -w, 2.0 * l, 2.0 * w)
    }

    /// What a field must be: every size positive and finite (corners may be
    /// square), the goal no wider than the field and the areas inside it.
    pub fn validate(&self) -> Result<(), String> {
        let sizes = [
            ("length_mm", self.length_mm),
            ("width_mm", self.width_mm),
            ("goal_width_mm", self.goal_width_mm),
            ("goal_depth_mm", self.goal_depth_mm),
            ("goal_area_depth_mm", self.goal_area_depth_mm),
            ("goal_area_width_mm", self.goal_area_width_mm),
            ("penalty_area_depth_mm", self.penalty_area_depth_mm),
            ("penalty_area_width_mm", self.penalty_area_width_mm),
            ("centre_circle_radius_mm", self.centre_circle_radius_mm),
            ("robot_size_mm", self.robot_size_mm),
        ];
        for (name, v) in sizes {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be a positive number of millimetres, got {v}"));
            }
        }
        if !(self.corner_triangle_mm.is_finite() && self.corner_triangle_mm >= 0.0) {
            return Err(format!("corner_triangle_mm must be 0 or more, got {}", self.corner_triangle_mm));
        }
        for (name, v) in [("goal_width_mm", self.goal_width_mm), ("goal_area_width_mm", self.goal_area_width_mm), ("penalty_area_width_mm", self.penalty_area_width_mm)] {
            if v > self.width_mm {
                return Err(format!("{name} ({v}) is wider than the field ({})", self.width_mm));
            }
        }
        if self.penalty_area_depth_mm > self.half_length_mm() {
            return Err(format!("penalty_area_depth_mm ({}) reaches past the halfway line", self.penalty_area_depth_mm));
        }
        Ok(())
    }
}

impl Default for FieldGeometry {
    fn default() -> Self {
        FieldGeometry::MIROSOT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_the_walls_is_the_field_and_the_goals_but_not_behind_a_wall_or_a_corner() {
        let f = FieldGeometry::MIROSOT;
        for p in [(0.0, 0.0), (-1200.0, 0.0), (1240.0, 190.0), (1090.0, 880.0 - 70.0)] {
            assert!(f.inside_walls(p), "{p:?} should be inside");
        }
        // Behind the wall beside a goal, behind a corner triangle, and
        // beyond a goal's back wall.
        for p in [(1139.0, -799.0), (-1120.0, 780.0), (1090.0, 895.0), (1260.0, 0.0)] {
            assert!(!f.inside_walls(p), "{p:?} should be outside");
        }
        let q = f.nearest_wall_point((-1120.0, 780.0));
        assert!((q.0 + 1100.0).abs() < 1e-9 && (q.1 - 780.0).abs() < 1e-9, "{q:?}");
    }
}
