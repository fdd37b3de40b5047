//! Robot tops as data: what each team's robots look like from above. The
//! `[ours]` and `[theirs]` sections of a vision file describe, per team, a
//! team patch and, per robot id, the identification patches; any number of
//! robots, rectangles or circles, any named colour class. Vision matches
//! blobs against our team's description; the synthetic camera paints both.
//! The shipped default, `tops.toml`, is mi20's own five robots.
//!
//! Robot frame: millimetres from the centre of the top, x forwards, y to
//! the left.

use serde::{Deserialize, Serialize};

use super::VisionError;

/// The shipped description of mi20's robots and the simulator's opponents.
pub const DEFAULT_TEXT: &str = include_str!("tops.toml");

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    #[default]
    Rect,
    Circle,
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
    pub centre_mm: [f64; 2],
    /// A rectangle's length along x and width along y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size_mm: Option<[f64; 2]>,
    /// A circle's diameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diameter_mm: Option<f64>,
}

impl Patch {
    pub fn centre(&self) -> (f64, f64) {
        (self.centre_mm[0], self.centre_mm[1])
    }

    /// Half extents along x and y (a circle's radius twice).
    pub fn half_extent(&self) -> (f64, f64) {
        match self.shape {
            Shape::Rect => self.size_mm.map_or((0.0, 0.0), |s| (s[0] / 2.0, s[1] / 2.0)),
            Shape::Circle => self.diameter_mm.map_or((0.0, 0.0), |d| (d / 2.0, d / 2.0)),
        }
    }

    pub fn area_mm2(&self) -> f64 {
        let (hx, hy) = self.half_extent();
        match self.shape {
            Shape::Rect => 4.0 * hx * hy,
            Shape::Circle => std::f64::consts::PI * hx * hx,
        }
    }

    /// The outline in the robot frame: a rectangle's four corners, or a
    /// circle as a 32-gon.
    pub fn outline(&self) -> Vec<(f64, f64)> {
        let (cx, cy) = self.centre();
        let (hx, hy) = self.half_extent();
        match self.shape {
            Shape::Rect => vec![(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)],
            Shape::Circle => (0..32)
                .map(|k| {
                    let a = f64::from(k) * std::f64::consts::TAU / 32.0;
                    (cx + hx * a.cos(), cy + hx * a.sin())
                })
                .collect(),
        }
    }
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
}

fn default_size() -> f64 {
    crate::field::ROBOT_SIZE_MM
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

    fn check(&self, file: &str, section: &str, ours: bool) -> Result<(), VisionError> {
        let err = |reason: String| Err(VisionError::Calibration { file: file.to_owned(), reason: format!("{section}.{reason}") });
        if !(self.size_mm.is_finite() && (20.0..=300.0).contains(&self.size_mm)) {
            return err(format!("size_mm must be between 20 and 300 mm, got {}", self.size_mm));
        }
        if !(self.height_mm.is_finite() && (0.0..=300.0).contains(&self.height_mm)) {
            return err(format!("height_mm must be between 0 and 300 mm, got {}", self.height_mm));
        }
        if ours && self.robots.is_empty() {
            return err("robots: describe at least one robot (id and patches)".to_owned());
        }
        check_patch(&self.team_patch, self.size_mm, true).or_else(|e| err(format!("team_patch: {e}")))?;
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
                if p.colour == "yellow" || p.colour == "blue" || p.colour == self.team_patch.colour {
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
    match (p.shape, p.size_mm, p.diameter_mm) {
        (Shape::Rect, Some(s), None) if s.iter().all(|v| v.is_finite() && *v > 0.0) => {}
        (Shape::Rect, _, _) => return Err("a rect needs size_mm = [length, width], both above zero, and no diameter_mm".to_owned()),
        (Shape::Circle, None, Some(d)) if d.is_finite() && d > 0.0 => {}
        (Shape::Circle, _, _) => return Err("a circle needs diameter_mm above zero, and no size_mm".to_owned()),
    }
    let (hx, hy) = p.half_extent();
    let (cx, cy) = p.centre();
    if !(cx.is_finite() && cy.is_finite()) || cx.abs() + hx > size_mm / 2.0 + 1e-9 || cy.abs() + hy > size_mm / 2.0 + 1e-9 {
        return Err(format!("the patch at [{cx}, {cy}] reaches beyond the {size_mm} mm top"));
    }
    Ok(())
}

fn same_layout(a: &[Patch], b: &[Patch]) -> bool {
    let key = |ps: &[Patch]| {
        let mut k: Vec<(String, i64, i64)> = ps.iter().map(|p| (p.colour.clone(), (p.centre_mm[0] * 10.0) as i64, (p.centre_mm[1] * 10.0) as i64)).collect();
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
    fn default() -> Self {
        Tops::parse("the shipped robot tops (src/vision/tops.toml)", DEFAULT_TEXT).expect("the shipped robot tops are valid")
    }
}

impl Tops {
    /// Parse and check a file holding `[ours]` and `[theirs]`.
    pub fn parse(file: &str, text: &str) -> Result<Tops, VisionError> {
        let tops: Tops = toml::from_str(text).map_err(|e| VisionError::Calibration { file: file.to_owned(), reason: e.to_string() })?;
        tops.check(file)?;
        Ok(tops)
    }

    pub fn check(&self, file: &str) -> Result<(), VisionError> {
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
            (base.replacen("size_mm = [26, 21]", "diameter_mm = 20", 1), "a rect needs size_mm"),
            (base.replacen("colour = \"green\"", "colour = \"yellow\"", 1), "is a team colour"),
        ];
        for (text, want) in cases {
            let e = Tops::parse("tops.toml", &text).expect_err(want).to_string();
            assert!(e.starts_with("tops.toml: ") && e.contains(want), "{e}");
        }
    }

    #[test]
    fn a_circle_has_its_area_and_outline() {
        let p = Patch { colour: "cyan".into(), shape: Shape::Circle, centre_mm: [10.0, 0.0], size_mm: None, diameter_mm: Some(20.0) };
        assert!((p.area_mm2() - std::f64::consts::PI * 100.0).abs() < 1e-9);
        assert!(p.outline().iter().all(|(x, y)| ((x - 10.0).hypot(*y) - 10.0).abs() < 1e-9));
        assert_eq!(check_patch(&p, 75.0, false), Ok(()));
    }
}
