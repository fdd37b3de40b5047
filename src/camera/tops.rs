//! Robot tops as data: what each team's robots look like from above. The
//! `[ours]` and `[theirs]` sections of a vision file describe, per team, a
//! team patch and, per robot id, the identification patches, and a border
//! round the top; any number of robots, patches of any shape (rectangles,
//! turned or not, circles and polygons such as triangles) in any named
//! colour class. The shipped default, `tops.toml`, is mi20's own five
//! robots.
//!
//! [`TeamTops::layers`] is the one drawing of a top: the synthetic camera
//! paints its layers, and vision renders the same layers into the template
//! it matches pixels against, so the two never disagree about a shape.
//!
//! Robot frame: millimetres from the centre of the top, x forwards, y to
//! the left; angles counter-clockwise.

use serde::{Deserialize, Serialize};

use super::CameraError;

/// The shipped description of mi20's robots and the simulator's opponents.
pub const DEFAULT_TEXT: &str = include_str!("tops.toml");

/// The most vertices a polygon patch may have.
pub const MAX_POLYGON_POINTS: usize = 64;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// `centre_mm`, `size_mm = [along x, along y]`, optionally turned by
    /// `angle_deg` about its centre.
    #[default]
    Rect,
    /// `centre_mm`, `diameter_mm`.
    Circle,
    /// `points_mm`: three or more corners in order, either way round (a
    /// triangle, a quarter of the square, any simple polygon).
    Polygon,
}

/// One coloured patch on a robot's top.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Patch {
    /// The colour class, as named in the colour calibration. A team patch
    /// without one has its team's colour.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub colour: String,
    #[serde(default)]
    pub shape: Shape,
    /// A rectangle's or circle's centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centre_mm: Option<[f64; 2]>,
    /// A rectangle's length along x and width along y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_mm: Option<[f64; 2]>,
    /// A circle's diameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter_mm: Option<f64>,
    /// A rectangle turned about its centre, counter-clockwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// A polygon's corners.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points_mm: Option<Vec<[f64; 2]>>,
}

impl Patch {
    /// An axis-aligned rectangle.
    pub fn rect(colour: &str, centre_mm: [f64; 2], size_mm: [f64; 2]) -> Patch {
        Patch { colour: colour.to_owned(), shape: Shape::Rect, centre_mm: Some(centre_mm), size_mm: Some(size_mm), diameter_mm: None, angle_deg: None, points_mm: None }
    }

    /// A circle.
    pub fn circle(colour: &str, centre_mm: [f64; 2], diameter_mm: f64) -> Patch {
        Patch { colour: colour.to_owned(), shape: Shape::Circle, centre_mm: Some(centre_mm), size_mm: None, diameter_mm: Some(diameter_mm), angle_deg: None, points_mm: None }
    }

    /// A polygon.
    pub fn polygon(colour: &str, points_mm: &[[f64; 2]]) -> Patch {
        Patch { colour: colour.to_owned(), shape: Shape::Polygon, centre_mm: None, size_mm: None, diameter_mm: None, angle_deg: None, points_mm: Some(points_mm.to_vec()) }
    }

    /// The centre of the patch's area.
    pub fn centre(&self) -> (f64, f64) {
        match (self.shape, self.centre_mm) {
            (Shape::Polygon, _) => centroid(&self.outline()).unwrap_or((0.0, 0.0)),
            (_, Some(c)) => (c[0], c[1]),
            (_, None) => (0.0, 0.0),
        }
    }

    pub fn area_mm2(&self) -> f64 {
        match self.shape {
            Shape::Rect => self.size_mm.map_or(0.0, |s| s[0] * s[1]),
            Shape::Circle => self.diameter_mm.map_or(0.0, |d| std::f64::consts::PI * d * d / 4.0),
            Shape::Polygon => signed_area(&self.outline()).abs(),
        }
    }

    /// The outline in the robot frame: a rectangle's four corners (turned
    /// by its angle), a circle as a 32-gon, a polygon's corners.
    pub fn outline(&self) -> Vec<(f64, f64)> {
        let (cx, cy) = self.centre_mm.map_or((0.0, 0.0), |c| (c[0], c[1]));
        match self.shape {
            Shape::Rect => {
                let (hx, hy) = self.size_mm.map_or((0.0, 0.0), |s| (s[0] / 2.0, s[1] / 2.0));
                let (s, c) = self.angle_deg.unwrap_or(0.0).to_radians().sin_cos();
                [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)].into_iter().map(|(x, y)| (cx + c * x - s * y, cy + s * x + c * y)).collect()
            }
            Shape::Circle => {
                let r = self.diameter_mm.unwrap_or(0.0) / 2.0;
                (0..32)
                    .map(|k| {
                        let a = f64::from(k) * std::f64::consts::TAU / 32.0;
                        (cx + r * a.cos(), cy + r * a.sin())
                    })
                    .collect()
            }
            Shape::Polygon => self.points_mm.as_deref().unwrap_or(&[]).iter().map(|p| (p[0], p[1])).collect(),
        }
    }
}

/// The signed area of a polygon (positive counter-clockwise).
fn signed_area(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len();
    (0..n).map(|i| pts[i].0 * pts[(i + 1) % n].1 - pts[(i + 1) % n].0 * pts[i].1).sum::<f64>() / 2.0
}

/// The centre of a polygon's area, `None` for one without area.
fn centroid(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let a = signed_area(pts);
    if a.abs() < 1e-9 {
        return None;
    }
    let n = pts.len();
    let (mut sx, mut sy) = (0.0, 0.0);
    for i in 0..n {
        let (p, q) = (pts[i], pts[(i + 1) % n]);
        let cross = p.0 * q.1 - q.0 * p.1;
        sx += (p.0 + q.0) * cross;
        sy += (p.1 + q.1) * cross;
    }
    Some((sx / (6.0 * a), sy / (6.0 * a)))
}

/// Whether (x, y) lies inside a polygon (even-odd rule; a point on an edge
/// may go either way).
pub fn inside(pts: &[(f64, f64)], x: f64, y: f64) -> bool {
    let mut inside = false;
    let n = pts.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let ((xi, yi), (xj, yj)) = (pts[i], pts[j]);
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Whether two segments cross at a point inside both.
fn segments_cross(a: (f64, f64), b: (f64, f64), c: (f64, f64), d: (f64, f64)) -> bool {
    let orient = |p: (f64, f64), q: (f64, f64), r: (f64, f64)| (q.0 - p.0) * (r.1 - p.1) - (q.1 - p.1) * (r.0 - p.0);
    let (d1, d2, d3, d4) = (orient(c, d, a), orient(c, d, b), orient(a, b, c), orient(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// A band round the top's edge, drawn over the patches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Border {
    pub width_mm: f64,
    /// The border's colour class; none (the default) is the top's own
    /// black.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub colour: String,
}

/// One robot's identification patches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTop {
    pub id: u32,
    #[serde(default)]
    pub patches: Vec<Patch>,
}

/// One team's tops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeamTops {
    /// The side of the robot's square top.
    #[serde(default = "default_size")]
    pub size_mm: f64,
    /// The top's height above the floor, for the parallax correction.
    #[serde(default = "default_size")]
    pub height_mm: f64,
    pub team_patch: Patch,
    #[serde(default)]
    pub robots: Vec<RobotTop>,
    /// The identification patches of a robot not listed in `robots` (what
    /// the synthetic camera paints on it; vision identifies only listed
    /// robots).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub default_patches: Vec<Patch>,
    /// A band round the top's edge, over the patches.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub border: Option<Border>,
}

fn default_size() -> f64 {
    crate::field::ROBOT_SIZE_MM
}

/// What a region of a drawn top is painted with.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Paint {
    /// The top's own black: the body, and the black space between patches.
    Dark,
    /// A colour class, by name.
    Class(String),
}

/// One layer of a drawn top: a region in the robot frame and its paint.
/// Later layers lie over earlier ones.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    pub paint: Paint,
    pub outline: Vec<(f64, f64)>,
}

impl TeamTops {
    /// The identification patches of robot `id`.
    pub fn patches_of(&self, id: u32) -> &[Patch] {
        self.robots.iter().find(|r| r.id == id).map_or(&self.default_patches, |r| &r.patches)
    }

    /// The team patch's colour class, given the team's own colour name.
    pub fn team_colour<'a>(&'a self, team: &'a str) -> &'a str {
        if self.team_patch.colour.is_empty() { team } else { &self.team_patch.colour }
    }

    /// Every patch of every robot with its colour, the team patch first.
    pub fn all_patches<'a>(&'a self, team: &'a str) -> impl Iterator<Item = (&'a str, &'a Patch)> + 'a {
        std::iter::once((self.team_colour(team), &self.team_patch)).chain(
            self.robots.iter().flat_map(|r| &r.patches).chain(&self.default_patches).map(|p| (p.colour.as_str(), p)),
        )
    }

    /// The drawing of robot `id`'s top, in the order it is painted: the
    /// black square, the team patch (in `team`'s colour unless the patch
    /// names one), the identification patches, the border.
    pub fn layers(&self, id: u32, team: &str) -> Vec<Layer> {
        let h = self.size_mm / 2.0;
        let square = |half: f64| vec![(-half, -half), (half, -half), (half, half), (-half, half)];
        let paint = |colour: &str| if colour.is_empty() { Paint::Dark } else { Paint::Class(colour.to_owned()) };
        let mut out = vec![Layer { paint: Paint::Dark, outline: square(h) }];
        out.push(Layer { paint: Paint::Class(self.team_colour(team).to_owned()), outline: self.team_patch.outline() });
        for p in self.patches_of(id) {
            out.push(Layer { paint: paint(&p.colour), outline: p.outline() });
        }
        if let Some(b) = &self.border {
            let i = (h - b.width_mm).max(0.0);
            let colour = paint(&b.colour);
            // Four strips: front, back, left, right.
            for strip in [
                vec![(i, -h), (h, -h), (h, h), (i, h)],
                vec![(-h, -h), (-i, -h), (-i, h), (-h, h)],
                vec![(-i, i), (i, i), (i, h), (-i, h)],
                vec![(-i, -h), (i, -h), (i, -i), (-i, -i)],
            ] {
                out.push(Layer { paint: colour.clone(), outline: strip });
            }
        }
        out
    }

    /// What robot `id`'s top shows at (x, y) in the robot frame, as
    /// [`TeamTops::layers`] draws it; `None` off the top.
    pub fn paint_at(layers: &[Layer], x: f64, y: f64) -> Option<&Paint> {
        layers.iter().rev().find(|l| inside(&l.outline, x, y)).map(|l| &l.paint)
    }

    /// The farthest any patch centre lies from the team patch's.
    pub fn reach_mm(&self) -> f64 {
        let (tx, ty) = self.team_patch.centre();
        self.all_patches("")
            .map(|(_, p)| {
                let (x, y) = p.centre();
                (x - tx).hypot(y - ty)
            })
            .fold(0.0, f64::max)
    }

    fn check(&self, file: &str, section: &str, ours: bool) -> Result<(), CameraError> {
        let err = |reason: String| Err(CameraError::Calibration { file: file.to_owned(), reason: format!("{section}.{reason}") });
        if !(self.size_mm.is_finite() && (20.0..=300.0).contains(&self.size_mm)) {
            return err(format!("size_mm must be between 20 and 300 mm, got {}", self.size_mm));
        }
        if !(self.height_mm.is_finite() && (0.0..=300.0).contains(&self.height_mm)) {
            return err(format!("height_mm must be between 0 and 300 mm, got {}", self.height_mm));
        }
        if let Some(b) = &self.border
            && !(b.width_mm.is_finite() && b.width_mm > 0.0 && b.width_mm < self.size_mm / 4.0)
        {
            return err(format!("border.width_mm must be above 0 and below a quarter of the top ({} mm), got {}", self.size_mm / 4.0, b.width_mm));
        }
        if ours && self.robots.is_empty() {
            return err("robots: describe at least one robot (id and patches)".to_owned());
        }
        check_patch(&self.team_patch, self.size_mm, true).or_else(|e| err(format!("team_patch: {e}")))?;
        let team_colour = self.team_patch.colour.as_str();
        for (i, r) in self.robots.iter().enumerate() {
            if self.robots[..i].iter().any(|o| o.id == r.id) {
                return err(format!("robots[{i}]: id {} is described twice", r.id));
            }
            if r.patches.is_empty() && ours {
                return err(format!("robots[{i}] (id {}): no patches; a robot with only its team patch cannot be told from its team-mates", r.id));
            }
            for (k, p) in r.patches.iter().enumerate() {
                check_patch(p, self.size_mm, false).or_else(|e| err(format!("robots[{i}] (id {}).patches[{k}]: {e}", r.id)))?;
                // A patch in a team colour would be taken for a team patch.
                if p.colour == "yellow" || p.colour == "blue" || p.colour == team_colour {
                    return err(format!("robots[{i}] (id {}).patches[{k}]: colour {:?} is a team colour", r.id, p.colour));
                }
            }
            for o in &self.robots[..i] {
                if same_layout(&o.patches, &r.patches) {
                    return err(format!("robots[{i}]: id {} has the same patches as id {}, so vision could not tell them apart", r.id, o.id));
                }
            }
        }
        for (k, p) in self.default_patches.iter().enumerate() {
            check_patch(p, self.size_mm, false).or_else(|e| err(format!("default_patches[{k}]: {e}")))?;
        }
        Ok(())
    }
}

fn check_patch(p: &Patch, size_mm: f64, team: bool) -> Result<(), String> {
    if !team && p.colour.is_empty() {
        return Err("colour is missing".to_owned());
    }
    if p.colour == "ball" || p.colour == "field" {
        return Err(format!("colour {:?} is not a patch colour", p.colour));
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    match p.shape {
        Shape::Rect => {
            if !(p.size_mm.is_some_and(|s| s.iter().all(|v| positive(*v))) && p.diameter_mm.is_none() && p.points_mm.is_none() && p.centre_mm.is_some()) {
                return Err("a rect needs centre_mm and size_mm = [length, width], both above zero, and no diameter_mm or points_mm".to_owned());
            }
            if p.angle_deg.is_some_and(|a| !a.is_finite()) {
                return Err("angle_deg must be a number of degrees".to_owned());
            }
        }
        Shape::Circle => {
            if !(p.diameter_mm.is_some_and(positive) && p.size_mm.is_none() && p.points_mm.is_none() && p.angle_deg.is_none() && p.centre_mm.is_some()) {
                return Err("a circle needs centre_mm and diameter_mm above zero, and no size_mm, angle_deg or points_mm".to_owned());
            }
        }
        Shape::Polygon => {
            let n = p.points_mm.as_ref().map_or(0, Vec::len);
            if !(3..=MAX_POLYGON_POINTS).contains(&n) || p.centre_mm.is_some() || p.size_mm.is_some() || p.diameter_mm.is_some() || p.angle_deg.is_some() {
                return Err(format!("a polygon needs points_mm with 3 to {MAX_POLYGON_POINTS} corners [x, y], and no centre_mm, size_mm, diameter_mm or angle_deg"));
            }
            let pts = p.outline();
            if pts.iter().any(|q| !(q.0.is_finite() && q.1.is_finite())) {
                return Err("points_mm must be numbers".to_owned());
            }
            for i in 0..n {
                for k in i + 1..n {
                    let (a, b, c, d) = (pts[i], pts[(i + 1) % n], pts[k], pts[(k + 1) % n]);
                    if segments_cross(a, b, c, d) {
                        return Err(format!("the polygon's edges {i} and {k} cross; give the corners in order round it"));
                    }
                }
            }
            if signed_area(&pts).abs() < 1.0 {
                return Err("the polygon has no area (its corners lie in a line)".to_owned());
            }
        }
    }
    let half = size_mm / 2.0 + 1e-9;
    if let Some([cx, cy]) = p.centre_mm
        && !(cx.is_finite() && cy.is_finite())
    {
        return Err("centre_mm must be numbers".to_owned());
    }
    if p.outline().iter().any(|q| q.0.abs() > half || q.1.abs() > half) {
        let (cx, cy) = p.centre();
        return Err(format!("the patch at [{cx}, {cy}] reaches beyond the {size_mm} mm top"));
    }
    Ok(())
}

fn same_layout(a: &[Patch], b: &[Patch]) -> bool {
    let key = |ps: &[Patch]| {
        let mut k: Vec<(String, i64, i64)> = ps
            .iter()
            .map(|p| {
                let (x, y) = p.centre();
                (p.colour.clone(), (x * 10.0).round() as i64, (y * 10.0).round() as i64)
            })
            .collect();
        k.sort();
        k
    };
    key(a) == key(b)
}

/// Both teams' tops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tops {
    pub ours: TeamTops,
    pub theirs: TeamTops,
}

impl Default for Tops {
    // The shipped text is a constant that a unit test parses; a default
    // cannot return an error.
    #[allow(clippy::expect_used)]
    fn default() -> Self {
        Tops::parse("the shipped robot tops (src/camera/tops.toml)", DEFAULT_TEXT).expect("the shipped robot tops are valid")
    }
}

impl Tops {
    /// Parse and check a file holding `[ours]` and `[theirs]`.
    pub fn parse(file: &str, text: &str) -> Result<Tops, CameraError> {
        let tops: Tops = toml::from_str(text).map_err(|e| CameraError::Calibration { file: file.to_owned(), reason: e.to_string() })?;
        tops.check(file)?;
        Ok(tops)
    }

    pub fn check(&self, file: &str) -> Result<(), CameraError> {
        self.ours.check(file, "ours", true)?;
        self.theirs.check(file, "theirs", false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_tops_are_mi20s_five_robots() {
        let t = Tops::default();
        assert_eq!(t.ours.robots.iter().map(|r| r.id).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
        assert_eq!(t.ours.team_colour("yellow"), "yellow");
        assert!((t.ours.team_patch.area_mm2() - 28.0 * 62.0).abs() < 1e-9);
        assert_eq!(t.ours.patches_of(4).len(), 1);
        assert_eq!(t.theirs.patches_of(3).len(), 2, "opponents get the default patches");
        assert!((t.ours.reach_mm() - 39.0f64.hypot(20.5)).abs() < 1e-9);
    }

    #[test]
    fn bad_tops_are_refused_naming_the_robot_and_patch() {
        let base = DEFAULT_TEXT.to_owned();
        let cases = [
            (base.replacen("centre_mm = [20, 20.5], size_mm = [26, 21]", "centre_mm = [30, 20.5], size_mm = [26, 21]", 1), "ours.robots[0] (id 0).patches[0]"),
            (base.replacen("id = 1", "id = 0", 1), "id 0 is described twice"),
            (base.replacen("colour = \"pink\", centre_mm = [20, 20.5]", "colour = \"green\", centre_mm = [20, 20.5]", 1), "same patches as id 1"),
            (base.replacen("size_mm = [26, 21]", "diameter_mm = 20", 1), "a rect needs"),
            (base.replacen("colour = \"green\"", "colour = \"yellow\"", 1), "is a team colour"),
            (
                base.replacen("centre_mm = [20, 20.5], size_mm = [26, 21]", "shape = \"polygon\", points_mm = [[0, 0], [30, 30], [30, 0], [0, 30]]", 1),
                "edges 0 and 2 cross",
            ),
            (base.replacen("centre_mm = [20, 20.5], size_mm = [26, 21]", "shape = \"polygon\", points_mm = [[0, 0], [10, 10]]", 1), "3 to 64 corners"),
            (base.replacen("[ours]\nsize_mm = 75", "[ours]\nsize_mm = 75\nborder = { width_mm = 30 }", 1), "border.width_mm"),
            (base.replacen("centre_mm = [20, 20.5], size_mm = [26, 21]", "centre_mm = [24, 24], size_mm = [26, 21], angle_deg = 45", 1), "reaches beyond"),
        ];
        for (text, want) in cases {
            let e = Tops::parse("tops.toml", &text).expect_err(want).to_string();
            assert!(e.starts_with("tops.toml: ") && e.contains(want), "{want}: {e}");
        }
    }

    #[test]
    fn a_circle_has_its_area_and_outline() {
        let p = Patch::circle("cyan", [10.0, 0.0], 20.0);
        assert!((p.area_mm2() - std::f64::consts::PI * 100.0).abs() < 1e-9);
        assert!(p.outline().iter().all(|(x, y)| ((x - 10.0).hypot(*y) - 10.0).abs() < 1e-9));
        assert_eq!(check_patch(&p, 75.0, false), Ok(()));
    }

    #[test]
    fn a_triangle_has_its_centroid_and_area_and_a_turned_rect_its_corners() {
        // Half the 75 mm square, cut along a diagonal.
        let t = Patch::polygon("yellow", &[[-37.5, 37.5], [-37.5, -37.5], [37.5, 37.5]]);
        let (x, y) = t.centre();
        assert!((x + 12.5).abs() < 1e-9 && (y - 12.5).abs() < 1e-9, "{x} {y}");
        assert!((t.area_mm2() - 75.0 * 75.0 / 2.0).abs() < 1e-9);
        assert_eq!(check_patch(&t, 75.0, true), Ok(()));
        let mut r = Patch::rect("cyan", [0.0, 0.0], [20.0, 10.0]);
        r.angle_deg = Some(90.0);
        let o = r.outline();
        assert!((o[0].0 - 5.0).abs() < 1e-9 && (o[0].1 + 10.0).abs() < 1e-9, "{o:?}");
    }

    #[test]
    fn the_border_lies_over_the_patches_and_the_team_patch_under_them() {
        let mut tops = Tops::default().ours;
        tops.border = Some(Border { width_mm: 5.0, colour: String::new() });
        let layers = tops.layers(0, "yellow");
        let at = |x, y| TeamTops::paint_at(&layers, x, y).cloned();
        assert_eq!(at(-19.0, 0.0), Some(Paint::Class("yellow".into())));
        assert_eq!(at(20.0, 20.5), Some(Paint::Class("green".into())));
        // The green patch reaches to 31 mm along y; the border covers 32.5 on.
        assert_eq!(at(20.0, 36.0), Some(Paint::Dark));
        assert_eq!(at(0.0, 0.0), Some(Paint::Dark));
        assert_eq!(at(40.0, 0.0), None);
    }
}
