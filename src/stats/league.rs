//! The field a log is measured on when it is not the one the log states:
//! `--field mirosot-5v5 | mirosot-11v11 | vss | FILE`, for a log of another league or a tracker
//! of another field. Pure: the text of the file in, the definitions out.
//!
//! A field file is TOML:
//!
//! ```toml
//! [field]                  # every size of a FieldGeometry, in mm
//! length_mm = 9000.0
//! width_mm = 6000.0
//! goal_width_mm = 1000.0
//! goal_depth_mm = 180.0
//! goal_area_depth_mm = 1000.0
//! goal_area_width_mm = 2000.0
//! penalty_area_depth_mm = 1000.0
//! penalty_area_width_mm = 2000.0
//! centre_circle_radius_mm = 500.0
//! corner_triangle_mm = 0.0
//!
//! [sizes]                  # optional: the thresholds in mm scale with them
//! robot_mm = 180.0
//! ball_diameter_mm = 43.0
//!
//! [stats]                  # optional: any threshold, by name, over the scaled ones
//! shot_speed_mm_s = 1500.0
//! ```

use serde::Deserialize;

use super::Thresholds;
use crate::field::{FieldGeometry, BALL_DIAMETER_MM, ROBOT_SIZE_MM};

/// The fields known by name. All three are played by 75 mm robots with a
/// golf ball, so they share the default thresholds.
pub const PRESETS: [(&str, FieldGeometry); 3] = [
    ("mirosot-5v5", FieldGeometry::MIROSOT),
    ("mirosot-11v11", MIROSOT_11V11),
    ("vss", VSS_3V3),
];

/// FIRA MiroSot's large league (11 a side): a 4000 x 2800 mm field. The
/// goal and area markings are the 5v5 field's; check them against your
/// tournament's rules, and give a field file where they differ.
pub const MIROSOT_11V11: FieldGeometry = FieldGeometry { length_mm: 4000.0, width_mm: 2800.0, ..FieldGeometry::MIROSOT };

/// IEEE Very Small Size Soccer, 3 a side: 1500 x 1300 mm, a 400 x 100 mm
/// goal, a 150 x 700 mm goal area, a 200 mm centre circle and 70 mm corner
/// triangles. VSS marks no penalty area apart from the goal area, so the
/// penalty area here is the goal area. (The 5v5 VSS field is MiroSot's.)
pub const VSS_3V3: FieldGeometry = FieldGeometry {
    length_mm: 1500.0,
    width_mm: 1300.0,
    goal_width_mm: 400.0,
    goal_depth_mm: 100.0,
    goal_area_depth_mm: 150.0,
    goal_area_width_mm: 700.0,
    penalty_area_depth_mm: 150.0,
    penalty_area_width_mm: 700.0,
    centre_circle_radius_mm: 200.0,
    corner_triangle_mm: 70.0,
    robot_size_mm: 75.0,
};

/// The robot and ball of a league.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sizes {
    pub robot_mm: f64,
    pub ball_diameter_mm: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FieldFile {
    field: FieldGeometry,
    sizes: Option<Sizes>,
    stats: Option<toml::Table>,
}

impl Thresholds {
    /// The default thresholds for robots of `robot_mm` and a ball of
    /// `ball_diameter_mm`: contact at half a robot, the ball's radius and
    /// 10 mm; the possession distances in proportion to the robot (100 and
    /// 200 mm for MiroSot's 75 mm). Speeds and times stay.
    pub fn for_sizes(s: Sizes) -> Thresholds {
        let scale = s.robot_mm / ROBOT_SIZE_MM;
        let d = Thresholds::default();
        Thresholds {
            contact_mm: s.robot_mm / 2.0 + s.ball_diameter_mm / 2.0 + 10.0,
            possession_near_mm: d.possession_near_mm * scale,
            possession_far_mm: d.possession_far_mm * scale,
            ..d
        }
    }
}

/// A field known by name, with the default thresholds.
pub fn preset(name: &str) -> Option<(FieldGeometry, Thresholds)> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, field)| (*field, Thresholds::default()))
}

/// The names [`preset`] knows, for messages.
pub fn preset_names() -> String {
    PRESETS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

/// A field file's text (read by the caller); `name_or_origin` names the
/// file in errors.
pub fn parse_file(name_or_origin: &str, text: &str) -> Result<(FieldGeometry, Thresholds), String> {
    let file: FieldFile = toml::from_str(text).map_err(|e| format!("{name_or_origin}: {e}"))?;
    file.field.validate().map_err(|e| format!("{name_or_origin}: [field] {e}"))?;
    let sizes = file.sizes.unwrap_or(Sizes { robot_mm: file.field.robot_size_mm, ball_diameter_mm: BALL_DIAMETER_MM });
    let mut field = file.field;
    field.robot_size_mm = sizes.robot_mm;
    // `[stats]` overrides the thresholds for these sizes, key by key,
    // through the thresholds' own serde names (an unknown key is refused
    // with the names there are).
    let mut th = Thresholds::for_sizes(sizes);
    if let Some(overrides) = file.stats {
        let mut merged = toml::Table::try_from(th).map_err(|e| format!("{name_or_origin}: [stats] {e}"))?;
        for (key, value) in overrides {
            let value = match value {
                toml::Value::Integer(i) => toml::Value::Float(i as f64),
                other => other,
            };
            merged.insert(key, value);
        }
        th = merged.try_into().map_err(|e: toml::de::Error| format!("{name_or_origin}: [stats] {}", e.message()))?;
    }
    th.validate().map_err(|e| format!("{name_or_origin}: [stats] {e}"))?;
    Ok((field, th))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SSL: &str = include_str!("../../tests/python/big_field.toml");

    #[test]
    fn stats_overrides_go_through_the_thresholds_own_names() {
        let with = |stats: &str| parse_file("f.toml", &SSL.replace("[stats]\nshot_speed_mm_s = 1500.0", stats));
        let (_, th) = with("[stats]\nshot_speed_mm_s = 1200\ncontact_mm = 120.5").unwrap();
        assert_eq!((th.shot_speed_mm_s, th.contact_mm), (1200.0, 120.5));
        let e = with("[stats]\nshot_sped_mm_s = 1200").unwrap_err();
        assert!(e.contains("f.toml: [stats] unknown field `shot_sped_mm_s`") && e.contains("`possession_lapse_s`"), "{e}");
        let e = with("[stats]\nshot_speed_mm_s = \"fast\"").unwrap_err();
        assert!(e.starts_with("f.toml: [stats]"), "{e}");
    }

    #[test]
    fn a_field_file_scales_the_thresholds_and_a_preset_is_mirosot() {
        let (field, th) = parse_file("ssl.toml", SSL).unwrap();
        assert_eq!((field.length_mm, field.goal_width_mm), (9000.0, 1000.0));
        assert!((th.contact_mm - (90.0 + 21.5 + 10.0)).abs() < 1e-9);
        assert!((th.possession_near_mm - 240.0).abs() < 1e-9 && (th.possession_far_mm - 480.0).abs() < 1e-9);
        assert_eq!(th.shot_speed_mm_s, 1500.0);
        assert_eq!(preset("mirosot-5v5"), Some((FieldGeometry::MIROSOT, Thresholds::default())));
        assert_eq!(preset("nope"), None);
        for (name, field) in PRESETS {
            assert_eq!(field.validate(), Ok(()), "{name}");
        }
        assert_eq!(preset("vss").map(|(f, _)| (f.length_mm, f.width_mm)), Some((1500.0, 1300.0)));
        // MiroSot's own sizes give the default thresholds.
        let mirosot = Thresholds::for_sizes(Sizes { robot_mm: ROBOT_SIZE_MM, ball_diameter_mm: BALL_DIAMETER_MM });
        assert!((mirosot.contact_mm - Thresholds::default().contact_mm).abs() < 1e-9);
    }

    #[test]
    fn a_bad_field_file_is_refused_with_the_file_and_the_key() {
        let e = parse_file("ssl.toml", &SSL.replace("shot_speed_mm_s", "shot_sped_mm_s")).unwrap_err();
        assert!(e.contains("ssl.toml") && e.contains("shot_sped_mm_s") && e.contains("shot_speed_mm_s"), "{e}");
        let e = parse_file("ssl.toml", &SSL.replace("width_mm = 6000.0", "width_mm = -1.0")).unwrap_err();
        assert!(e.contains("ssl.toml") && e.contains("width_mm"), "{e}");
        let e = parse_file("ssl.toml", &SSL.replace("[sizes]", "[size]")).unwrap_err();
        assert!(e.contains("ssl.toml") && e.contains("size"), "{e}");
    }
}
