//! Robot identification (thesis 4.1), with no tracking: every combination
//! of a team-colour blob with nearby green and pink blobs is scored against
//! each robot's patch layout by a least-squares rigid fit, and the
//! combinations with the least error win, each blob and each robot id used
//! once.
//!
//! The black-space check (the thesis's proposal): with the fitted pose,
//! everything on the robot's top that the layout leaves black must hold no
//! green or pink blob: no blob but the combination's own may lie inside the
//! robot's square; and every green or pink blob within
//! `unexplained_radius_mm` of the fitted centre that the combination leaves
//! unexplained adds `unexplained_penalty_mm` to its error. This rejects a
//! layout with a black slot fitted, turned, onto a robot with two patches
//! (whose other patch then lies just outside the turned square), and
//! combinations built from the patches of two touching robots.

use super::patches::{LAYOUTS, SLOTS, TEAM_PATCH};
use crate::field::ROBOT_SIZE_MM;
use crate::msg::v1::ColourClass;

/// A blob with its barycentre on the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldBlob {
    pub class: ColourClass,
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

fn is_id(c: ColourClass) -> bool {
    c == ColourClass::Green || c == ColourClass::Pink
}

struct Candidate {
    error: f64,
    robot_id: u32,
    blobs: Vec<usize>,
    pose: (f64, f64, f64),
}

/// Find our robots among `blobs`. `team` is our team colour.
pub fn identify(blobs: &[FieldBlob], team: ColourClass, cfg: &MatchConfig) -> Vec<Identified> {
    let mut candidates = Vec::new();
    for (ti, t) in blobs.iter().enumerate().filter(|(_, b)| b.class == team) {
        let near: Vec<usize> = blobs
            .iter()
            .enumerate()
            .filter(|(_, b)| is_id(b.class) && (b.x_mm - t.x_mm).hypot(b.y_mm - t.y_mm) < cfg.search_radius_mm)
            .map(|(i, _)| i)
            .collect();
        for (robot_id, layout) in LAYOUTS.iter().enumerate() {
            let filled: Vec<(usize, ColourClass)> = layout.iter().enumerate().filter_map(|(s, c)| c.map(|c| (s, c))).collect();
            let mut combos: Vec<Vec<usize>> = vec![Vec::new()];
            for (_, colour) in &filled {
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
                let mut model = vec![TEAM_PATCH.centre()];
                let mut observed = vec![(t.x_mm, t.y_mm)];
                for ((slot, _), &i) in filled.iter().zip(&combo) {
                    model.push(SLOTS[*slot].centre());
                    observed.push((blobs[i].x_mm, blobs[i].y_mm));
                }
                let (theta, (tx, ty), mut error) = rigid_fit(&model, &observed);
                if error > cfg.max_error_mm {
                    continue;
                }
                if cfg.black_space_check {
                    let (s, c) = theta.sin_cos();
                    let half = ROBOT_SIZE_MM / 2.0 + cfg.top_margin_mm;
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
                candidates.push(Candidate { error, robot_id: robot_id as u32, blobs: used, pose: (tx, ty, theta) });
            }
        }
    }
    // Least error first; ties by robot id, then blob indices, for determinism.
    candidates.sort_by(|a, b| a.error.total_cmp(&b.error).then(a.robot_id.cmp(&b.robot_id)).then(a.blobs.cmp(&b.blobs)));
    let mut used_blobs = vec![false; blobs.len()];
    let mut used_ids = [false; LAYOUTS.len()];
    let mut out = Vec::new();
    for c in candidates {
        if used_ids[c.robot_id as usize] || c.blobs.iter().any(|&i| used_blobs[i]) {
            continue;
        }
        used_ids[c.robot_id as usize] = true;
        for &i in &c.blobs {
            used_blobs[i] = true;
        }
        out.push(Identified { robot_id: c.robot_id, x_mm: c.pose.0, y_mm: c.pose.1, theta_rad: c.pose.2, error_mm: c.error });
    }
    out.sort_by_key(|r| r.robot_id);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blobs a robot's top makes at a pose, as exact barycentres.
    fn robot(id: usize, x: f64, y: f64, theta: f64, team: ColourClass) -> Vec<FieldBlob> {
        let (s, c) = theta.sin_cos();
        let at = |(px, py): (f64, f64)| (x + c * px - s * py, y + s * px + c * py);
        let (tx, ty) = at(TEAM_PATCH.centre());
        let mut out = vec![FieldBlob { class: team, x_mm: tx, y_mm: ty, area_px: 120 }];
        for (slot, colour) in LAYOUTS[id].iter().enumerate() {
            if let Some(colour) = colour {
                let (bx, by) = at(SLOTS[slot].centre());
                out.push(FieldBlob { class: *colour, x_mm: bx, y_mm: by, area_px: 40 });
            }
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
            blobs.extend(robot(id, -800.0 + 400.0 * id as f64, 100.0 * id as f64 - 200.0, 0.9 * id as f64 - 1.5, ColourClass::Yellow));
        }
        let found = identify(&blobs, ColourClass::Yellow, &MatchConfig::default());
        assert_eq!(found.len(), 5);
        for (id, r) in found.iter().enumerate() {
            assert_eq!(r.robot_id, id as u32);
            assert!((r.x_mm - (-800.0 + 400.0 * id as f64)).abs() < 1e-6);
            assert!((r.theta_rad - (0.9 * id as f64 - 1.5)).abs() < 1e-9);
        }
        // The other team's colour finds none of ours.
        assert!(identify(&blobs, ColourClass::Blue, &MatchConfig::default()).is_empty());
    }

    #[test]
    fn the_black_space_check_rejects_a_combination_with_a_patch_in_an_empty_slot() {
        // Robot 0 (green, green): without the check, robot 4's layout (green,
        // black) fits its team patch and left patch just as well.
        // A little noise on the right patch makes the three-point fit of the
        // true layout worse than the exact two-point fit of the wrong one.
        let mut blobs = robot(0, 0.0, 0.0, 0.3, ColourClass::Yellow);
        blobs[2].x_mm += 2.0;
        let plain = identify(&blobs, ColourClass::Yellow, &MatchConfig { black_space_check: false, ..MatchConfig::default() });
        let checked = identify(&blobs, ColourClass::Yellow, &MatchConfig::default());
        assert_eq!(checked.iter().map(|r| r.robot_id).collect::<Vec<_>>(), vec![0]);
        assert_ne!(plain.iter().map(|r| r.robot_id).collect::<Vec<_>>(), vec![0], "the plain match should be fooled here");
    }
}
