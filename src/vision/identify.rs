//! Robot identification (thesis 4.1), with no tracking: every combination
//! of a team-colour blob with nearby identification blobs is scored against
//! each described robot's patch layout by a least-squares rigid fit, and the
//! combinations with the least error win, each blob and each robot id used
//! once.
//!
//! The black-space check (the thesis's proposal): with the fitted pose,
//! everything on the robot's top that the layout leaves black must hold no
//! identification blob: no blob but the combination's own may lie inside
//! the robot's square; and every identification blob within
//! `unexplained_radius_mm` of the fitted centre that the combination leaves
//! unexplained adds `unexplained_penalty_mm` to its error. This rejects a
//! layout with a black slot fitted, turned, onto a robot with two patches
//! (whose other patch then lies just outside the turned square), and
//! combinations built from the patches of two touching robots.

use super::tops::TeamTops;

/// A blob with its barycentre on the field; `class` is its colour class
/// index in the lookup table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldBlob {
    pub class: u8,
    pub x_mm: f64,
    pub y_mm: f64,
    pub area_px: u32,
}

/// Thresholds of the match function.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MatchConfig {
    /// Identification blobs further than this from a team blob are not its, mm.
    pub search_radius_mm: f64,
    /// Combinations fitting worse than this (RMS, mm) are refused.
    pub max_error_mm: f64,
    pub black_space_check: bool,
    /// Margin around the robot's square for the black-space check, mm. A
    /// wrong fit shifts the square by up to about half a patch; a touching
    /// neighbour's patch barycentres lie at least 75 - 28.3 = 46.7 mm out
    /// along one axis, so 8 mm (a 45.5 mm half-size) catches the one and
    /// spares the other.
    pub top_margin_mm: f64,
    pub unexplained_radius_mm: f64,
    pub unexplained_penalty_mm: f64,
}

impl Default for MatchConfig {
    fn default() -> Self {
        MatchConfig { search_radius_mm: 70.0, max_error_mm: 9.0, black_space_check: true, top_margin_mm: 8.0, unexplained_radius_mm: 50.0, unexplained_penalty_mm: 3.0 }
    }
}

/// One of our robots, found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Identified {
    pub robot_id: u32,
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
    /// RMS residual of the fit, mm.
    pub error_mm: f64,
}

/// The rigid transform (rotation `theta`, translation `t`) that best maps
/// `model` onto `observed`, and its RMS residual (2-D Kabsch).
pub fn rigid_fit(model: &[(f64, f64)], observed: &[(f64, f64)]) -> (f64, (f64, f64), f64) {
    let n = model.len() as f64;
    let mean = |pts: &[(f64, f64)]| {
        let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        (sx / n, sy / n)
    };
    let (mp, mq) = (mean(model), mean(observed));
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (p, q) in model.iter().zip(observed) {
        let (px, py, qx, qy) = (p.0 - mp.0, p.1 - mp.1, q.0 - mq.0, q.1 - mq.1);
        sxx += px * qx + py * qy;
        sxy += px * qy - py * qx;
    }
    let theta = sxy.atan2(sxx);
    let (s, c) = theta.sin_cos();
    let t = (mq.0 - (c * mp.0 - s * mp.1), mq.1 - (s * mp.0 + c * mp.1));
    let sq: f64 = model
        .iter()
        .zip(observed)
        .map(|(p, q)| {
            let (x, y) = (c * p.0 - s * p.1 + t.0, s * p.0 + c * p.1 + t.1);
            (x - q.0).powi(2) + (y - q.1).powi(2)
        })
        .sum();
    (theta, t, (sq / n).sqrt())
}

/// A team's tops compiled for matching: class indices and patch centres.
#[derive(Clone, Debug, PartialEq)]
pub struct TeamModel {
    /// The team patch's class and centre.
    pub team: u8,
    pub team_centre: (f64, f64),
    pub size_mm: f64,
    pub robots: Vec<RobotModel>,
}

/// One robot's identification patches: class and centre.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    pub id: u32,
    pub patches: Vec<(u8, (f64, f64))>,
}

impl TeamModel {
    /// Compile `tops`, its team patch in class `team` and every patch
    /// colour looked up by `class` (`None`: a class with no index).
    pub fn compile(tops: &TeamTops, team: u8, class: impl Fn(&str) -> Option<u8>) -> Result<TeamModel, String> {
        let robots = tops
            .robots
            .iter()
            .map(|r| {
                let patches = r
                    .patches
                    .iter()
                    .map(|p| class(&p.colour).map(|c| (c, p.centre())).ok_or_else(|| format!("robot {}: colour class {:?} is not calibrated", r.id, p.colour)))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(RobotModel { id: r.id, patches })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(TeamModel { team, team_centre: tops.team_patch.centre(), size_mm: tops.size_mm, robots })
    }

    /// Whether blobs of `class` are identification patches of this team.
    pub fn is_id(&self, class: u8) -> bool {
        self.robots.iter().any(|r| r.patches.iter().any(|(c, _)| *c == class))
    }
}

struct Candidate {
    error: f64,
    robot: usize,
    blobs: Vec<usize>,
    pose: (f64, f64, f64),
}

/// Find the robots of `team` among `blobs`.
pub fn identify(blobs: &[FieldBlob], team: &TeamModel, cfg: &MatchConfig) -> Vec<Identified> {
    let mut candidates = Vec::new();
    for (ti, t) in blobs.iter().enumerate().filter(|(_, b)| b.class == team.team) {
        let near: Vec<usize> = blobs
            .iter()
            .enumerate()
            .filter(|(_, b)| team.is_id(b.class) && (b.x_mm - t.x_mm).hypot(b.y_mm - t.y_mm) < cfg.search_radius_mm)
            .map(|(i, _)| i)
            .collect();
        for (robot, layout) in team.robots.iter().enumerate() {
            let mut combos: Vec<Vec<usize>> = vec![Vec::new()];
            for (colour, _) in &layout.patches {
                let mut next = Vec::new();
                for combo in &combos {
                    for &i in &near {
                        if blobs[i].class == *colour && !combo.contains(&i) {
                            let mut c = combo.clone();
                            c.push(i);
                            next.push(c);
                        }
                    }
                }
                combos = next;
            }
            for combo in combos {
                let mut model = vec![team.team_centre];
                let mut observed = vec![(t.x_mm, t.y_mm)];
                for ((_, centre), &i) in layout.patches.iter().zip(&combo) {
                    model.push(*centre);
                    observed.push((blobs[i].x_mm, blobs[i].y_mm));
                }
                let (theta, (tx, ty), mut error) = rigid_fit(&model, &observed);
                if error > cfg.max_error_mm {
                    continue;
                }
                if cfg.black_space_check {
                    let (s, c) = theta.sin_cos();
                    let half = team.size_mm / 2.0 + cfg.top_margin_mm;
                    let intruder = near.iter().filter(|i| !combo.contains(i)).any(|&i| {
                        let (dx, dy) = (blobs[i].x_mm - tx, blobs[i].y_mm - ty);
                        let (rx, ry) = (c * dx + s * dy, -s * dx + c * dy);
                        rx.abs() <= half && ry.abs() <= half
                    });
                    if intruder {
                        continue;
                    }
                    let unexplained = near
                        .iter()
                        .filter(|i| !combo.contains(i))
                        .filter(|&&i| (blobs[i].x_mm - tx).hypot(blobs[i].y_mm - ty) < cfg.unexplained_radius_mm)
                        .count();
                    error += cfg.unexplained_penalty_mm * unexplained as f64;
                }
                let mut used = vec![ti];
                used.extend(&combo);
                candidates.push(Candidate { error, robot, blobs: used, pose: (tx, ty, theta) });
            }
        }
    }
    // Least error first; ties by robot, then blob indices, for determinism.
    candidates.sort_by(|a, b| a.error.total_cmp(&b.error).then(a.robot.cmp(&b.robot)).then(a.blobs.cmp(&b.blobs)));
    let mut used_blobs = vec![false; blobs.len()];
    let mut used_robots = vec![false; team.robots.len()];
    let mut out = Vec::new();
    for c in candidates {
        if used_robots[c.robot] || c.blobs.iter().any(|&i| used_blobs[i]) {
            continue;
        }
        used_robots[c.robot] = true;
        for &i in &c.blobs {
            used_blobs[i] = true;
        }
        out.push(Identified { robot_id: team.robots[c.robot].id, x_mm: c.pose.0, y_mm: c.pose.1, theta_rad: c.pose.2, error_mm: c.error });
    }
    out.sort_by_key(|r| r.robot_id);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::msg::v1::ColourClass;
    use crate::vision::tops::Tops;

    const YELLOW: u8 = ColourClass::Yellow as u8;
    const BLUE: u8 = ColourClass::Blue as u8;

    fn model(team: u8) -> TeamModel {
        let names = [("green", ColourClass::Green), ("pink", ColourClass::Pink)];
        TeamModel::compile(&Tops::default().ours, team, |n| names.iter().find(|(k, _)| *k == n).map(|(_, c)| *c as u8)).unwrap()
    }

    /// The blobs a robot's top makes at a pose, as exact barycentres.
    fn robot(id: usize, x: f64, y: f64, theta: f64, team: u8) -> Vec<FieldBlob> {
        let m = model(team);
        let (s, c) = theta.sin_cos();
        let at = |(px, py): (f64, f64)| (x + c * px - s * py, y + s * px + c * py);
        let (tx, ty) = at(m.team_centre);
        let mut out = vec![FieldBlob { class: team, x_mm: tx, y_mm: ty, area_px: 120 }];
        for (colour, centre) in &m.robots[id].patches {
            let (bx, by) = at(*centre);
            out.push(FieldBlob { class: *colour, x_mm: bx, y_mm: by, area_px: 40 });
        }
        out
    }

    #[test]
    fn rigid_fit_recovers_a_rotation_and_translation() {
        let model = [(-20.0, 0.0), (20.0, 20.0), (20.0, -20.0)];
        let (s, c) = 0.7f64.sin_cos();
        let obs: Vec<(f64, f64)> = model.iter().map(|(x, y)| (c * x - s * y + 100.0, s * x + c * y - 50.0)).collect();
        let (theta, t, err) = rigid_fit(&model, &obs);
        assert!((theta - 0.7).abs() < 1e-12 && (t.0 - 100.0).abs() < 1e-9 && (t.1 + 50.0).abs() < 1e-9 && err < 1e-9);
    }

    #[test]
    fn all_five_layouts_are_told_apart() {
        let mut blobs = Vec::new();
        for id in 0..5 {
            blobs.extend(robot(id, -800.0 + 400.0 * id as f64, 100.0 * id as f64 - 200.0, 0.9 * id as f64 - 1.5, YELLOW));
        }
        let found = identify(&blobs, &model(YELLOW), &MatchConfig::default());
        assert_eq!(found.len(), 5);
        for (id, r) in found.iter().enumerate() {
            assert_eq!(r.robot_id, id as u32);
            assert!((r.x_mm - (-800.0 + 400.0 * id as f64)).abs() < 1e-6);
            assert!((r.theta_rad - (0.9 * id as f64 - 1.5)).abs() < 1e-9);
        }
        // The other team's colour finds none of ours.
        assert!(identify(&blobs, &model(BLUE), &MatchConfig::default()).is_empty());
    }

    #[test]
    fn the_black_space_check_rejects_a_combination_with_a_patch_in_an_empty_slot() {
        // Robot 0 (green, green): without the check, robot 4's layout (green,
        // black) fits its team patch and left patch just as well.
        // A little noise on the right patch makes the three-point fit of the
        // true layout worse than the exact two-point fit of the wrong one.
        let mut blobs = robot(0, 0.0, 0.0, 0.3, YELLOW);
        blobs[2].x_mm += 2.0;
        let plain = identify(&blobs, &model(YELLOW), &MatchConfig { black_space_check: false, ..MatchConfig::default() });
        let checked = identify(&blobs, &model(YELLOW), &MatchConfig::default());
        assert_eq!(checked.iter().map(|r| r.robot_id).collect::<Vec<_>>(), vec![0]);
        assert_ne!(plain.iter().map(|r| r.robot_id).collect::<Vec<_>>(), vec![0], "the plain match should be fooled here");
    }
}
