//! Footage of real MiroSot halls, rendered by the synthetic camera, for
//! testing vision on what `../shared/real-halls.md` measures on another
//! university's footage: tops with a black border, the team colour over
//! half the square (cut along a diagonal) and the identity in two
//! quarter-square triangles of dull green, violet or red; a black field
//! that takes the blue team's hue under white light and the ball's under
//! yellow light, daylight from windows on one side, lamps mirrored in the
//! floor; the robots' red sides seen past their tops; stray pixels of the
//! id colours on the tops; a camera 2.5 m up with a wide-angle lens.
//!
//! Three sets, each of a layout, three lights and seeds of its own.
//! `Set::Tuning` is what vision was developed against. `Set::HeldOutA`
//! was meant to be measured only; it was measured once before vision was
//! done, so its failures (opponents and the ball) were known while vision
//! was finished on the tuning set. `Set::HeldOutB`, made then, was
//! measured only when vision was done. Each held-out set cuts its top
//! another way, with another border, robots carrying one colour twice,
//! lamps elsewhere in other colours, the windows elsewhere, another lens
//! and camera height, and seeds used nowhere else.

use mi20::msg::v1::{Point2, Pose2, SimTruth, Team, TruthBall, TruthRobot};
use mi20::sim::camera::CameraConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Set {
    Tuning,
    HeldOutA,
    HeldOutB,
}

/// The paints of the hall's robots and ball, BGR as a camera sees them
/// under a neutral light of brightness 1: the real colours' medians under
/// all lights (real-halls.md), the id colours dull.
pub const PAINTS: [(&str, [f64; 3]); 6] = [
    ("ball", [18.0, 124.0, 246.0]),
    ("yellow", [18.0, 214.0, 228.0]),
    ("blue", [222.0, 158.0, 72.0]),
    ("green", [62.0, 112.0, 72.0]),
    ("violet", [156.0, 100.0, 126.0]),
    ("red", [58.0, 46.0, 178.0]),
];

const H: f64 = 37.5;
const FL: [f64; 2] = [H, H];
const FR: [f64; 2] = [H, -H];
const BR: [f64; 2] = [-H, -H];
const BL: [f64; 2] = [-H, H];

fn points(pts: &[[f64; 2]]) -> String {
    pts.iter().map(|p| format!("[{}, {}]", p[0], p[1])).collect::<Vec<_>>().join(", ")
}

/// The vision file's robot tops as a team writes them from the
/// description: `[ours]` and `[theirs]`.
pub fn tops_text(set: Set) -> String {
    // (team half, the two id quarters, border, ids' colour pairs)
    let (team, quarters, border, pairs): ([[f64; 2]; 3], [[[f64; 2]; 3]; 2], f64, [(&str, &str); 5]) = match set {
        Set::Tuning => (
            [BL, BR, FR],
            [[FL, BL, [0.0, 0.0]], [FR, FL, [0.0, 0.0]]],
            5.0,
            [("green", "violet"), ("violet", "green"), ("red", "green"), ("green", "red"), ("violet", "red")],
        ),
        Set::HeldOutA | Set::HeldOutB => (
            [FL, BL, BR],
            [[FL, FR, [0.0, 0.0]], [FR, BR, [0.0, 0.0]]],
            4.0,
            [("red", "violet"), ("green", "green"), ("violet", "green"), ("red", "red"), ("green", "violet")],
        ),
    };
    let (team, quarters, border, pairs) = match set {
        // The front-left half, cut along the other diagonal from A's.
        Set::HeldOutB => (
            [BL, FL, FR],
            [[BL, BR, [0.0, 0.0]], [BR, FR, [0.0, 0.0]]],
            6.0,
            [("violet", "red"), ("green", "violet"), ("red", "green"), ("violet", "violet"), ("green", "red")],
        ),
        _ => (team, quarters, border, pairs),
    };
    let mut out = String::new();
    for (section, colours) in [("ours", Some(pairs)), ("theirs", None)] {
        out.push_str(&format!(
            "[{section}]\nsize_mm = 75\nheight_mm = 75\nborder = {{ width_mm = {border} }}\nteam_patch = {{ shape = \"polygon\", points_mm = [{}] }}\n",
            points(&team)
        ));
        match colours {
            Some(pairs) => {
                for (id, (a, b)) in pairs.iter().enumerate() {
                    out.push_str(&format!(
                        "[[{section}.robots]]\nid = {id}\npatches = [\n  {{ colour = \"{a}\", shape = \"polygon\", points_mm = [{}] }},\n  {{ colour = \"{b}\", shape = \"polygon\", points_mm = [{}] }},\n]\n",
                        points(&quarters[0]),
                        points(&quarters[1])
                    ));
                }
            }
            // The opponents wear the same style with colours of their own,
            // which vision need not know.
            None => out.push_str(&format!(
                "default_patches = [\n  {{ colour = \"red\", shape = \"polygon\", points_mm = [{}] }},\n  {{ colour = \"green\", shape = \"polygon\", points_mm = [{}] }},\n]\n",
                points(&quarters[0]),
                points(&quarters[1])
            )),
        }
        out.push('\n');
    }
    out
}

/// The camera of every light: 640x480, 2.5 m up, a wide-angle lens, the
/// robots' red sides and stray pixels on their tops.
fn camera(set: Set) -> CameraConfig {
    CameraConfig {
        height_mm: if set == Set::HeldOutB { 2700.0 } else { 2500.0 },
        lens_k1: match set {
            Set::Tuning => -0.06,
            Set::HeldOutA => -0.09,
            Set::HeldOutB => -0.04,
        },
        side_bgr: Some([48.0, 40.0, 150.0]),
        specks: 3,
        noise_sigma: 4.0,
        blur_sigma_px: 0.7,
        ..CameraConfig::default()
    }
}

/// The three lights of a set, by name: white lamps only (the floor takes
/// the blue team's hue), yellow lamps only (the floor takes the ball's),
/// and all lamps with daylight through the windows.
pub fn lights(set: Set) -> [(&'static str, CameraConfig); 3] {
    let base = camera(set);
    match set {
        Set::Tuning => [
            (
                "white",
                CameraConfig {
                    seed: 61,
                    floor_bgr: [62.0, 54.0, 44.0],
                    floor_texture: 6.0,
                    lamps: 4,
                    lamp_gain: 0.35,
                    lamp_radius: 0.14,
                    lamp_bgr: [1.15, 1.0, 0.85],
                    lamp_sheen: 32.0,
                    brightness: 0.85,
                    vignetting: 0.4,
                    ..base
                },
            ),
            (
                "yellow",
                CameraConfig {
                    seed: 62,
                    floor_bgr: [16.0, 30.0, 50.0],
                    floor_texture: 5.0,
                    cast_bgr: [0.88, 0.95, 1.02],
                    lamps: 5,
                    lamp_gain: 0.3,
                    lamp_radius: 0.16,
                    lamp_bgr: [0.75, 0.95, 1.1],
                    lamp_sheen: 34.0,
                    brightness: 0.8,
                    ..base
                },
            ),
            (
                "all lights and windows",
                CameraConfig {
                    seed: 63,
                    floor_bgr: [48.0, 62.0, 68.0],
                    floor_texture: 7.0,
                    lamps: 6,
                    lamp_gain: 0.25,
                    lamp_radius: 0.12,
                    lamp_bgr: [0.9, 1.0, 1.1],
                    lamp_sheen: 24.0,
                    window_gain: 1.6,
                    window_reach: 0.35,
                    window_bgr: [1.1, 1.0, 0.9],
                    gradient: 0.35,
                    brightness: 0.6,
                    ..base
                },
            ),
        ],
        Set::HeldOutA => [
            (
                "white",
                CameraConfig {
                    seed: 7301,
                    floor_bgr: [58.0, 52.0, 40.0],
                    floor_texture: 8.0,
                    lamps: 6,
                    lamp_gain: 0.4,
                    lamp_radius: 0.11,
                    lamp_bgr: [1.2, 1.0, 0.8],
                    lamp_sheen: 38.0,
                    brightness: 0.8,
                    vignetting: 0.35,
                    ..base
                },
            ),
            (
                "yellow",
                CameraConfig {
                    seed: 7302,
                    floor_bgr: [14.0, 28.0, 52.0],
                    floor_texture: 6.0,
                    cast_bgr: [0.86, 0.94, 1.03],
                    lamps: 4,
                    lamp_gain: 0.35,
                    lamp_radius: 0.18,
                    lamp_bgr: [0.72, 0.94, 1.12],
                    lamp_sheen: 38.0,
                    brightness: 0.78,
                    ..base
                },
            ),
            (
                "all lights and windows",
                CameraConfig {
                    seed: 7303,
                    floor_bgr: [46.0, 60.0, 70.0],
                    floor_texture: 8.0,
                    lamps: 5,
                    lamp_gain: 0.3,
                    lamp_radius: 0.13,
                    lamp_bgr: [1.0, 1.0, 1.05],
                    lamp_sheen: 28.0,
                    // The windows on the other side: daylight from the
                    // right (a negative reach), the hall darker towards
                    // the left.
                    window_gain: 1.8,
                    window_reach: -0.3,
                    window_bgr: [1.15, 1.0, 0.85],
                    gradient: -0.3,
                    brightness: 0.6,
                    ..base
                },
            ),
        ],
        Set::HeldOutB => [
            (
                "white",
                CameraConfig {
                    seed: 8401,
                    floor_bgr: [64.0, 55.0, 43.0],
                    floor_texture: 5.0,
                    lamps: 5,
                    lamp_gain: 0.45,
                    lamp_radius: 0.1,
                    lamp_bgr: [1.1, 1.0, 0.88],
                    lamp_sheen: 36.0,
                    brightness: 0.82,
                    vignetting: 0.3,
                    ..base
                },
            ),
            (
                "yellow",
                CameraConfig {
                    seed: 8402,
                    floor_bgr: [18.0, 32.0, 54.0],
                    floor_texture: 7.0,
                    cast_bgr: [0.87, 0.95, 1.02],
                    lamps: 6,
                    lamp_gain: 0.28,
                    lamp_radius: 0.14,
                    lamp_bgr: [0.74, 0.95, 1.1],
                    lamp_sheen: 32.0,
                    brightness: 0.82,
                    ..base
                },
            ),
            (
                "all lights and windows",
                CameraConfig {
                    seed: 8403,
                    floor_bgr: [50.0, 62.0, 66.0],
                    floor_texture: 6.0,
                    lamps: 4,
                    lamp_gain: 0.3,
                    lamp_radius: 0.12,
                    lamp_bgr: [0.95, 1.0, 1.05],
                    lamp_sheen: 26.0,
                    window_gain: 1.4,
                    window_reach: 0.25,
                    window_bgr: [1.12, 1.0, 0.9],
                    gradient: 0.2,
                    brightness: 0.65,
                    ..base
                },
            ),
        ],
    }
}

/// The seed range of a set's frames.
/// Where a person clicking samples would click in a scene: each colour
/// class with a point on the field and its height, mm (the ball's middle;
/// every robot's team patch; our robots' id patches). The opponents' id
/// patches are left out, as a team does not know the other team's colours.
pub fn colour_points(truth: &SimTruth, tops: &mi20::camera::tops::Tops) -> Vec<(String, (f64, f64), f64)> {
    let mut out = Vec::new();
    if let Some(b) = truth.ball.and_then(|b| b.position) {
        out.push(("ball".to_owned(), (b.x_mm, b.y_mm), 21.35));
    }
    for r in &truth.robots {
        let Some(p) = r.pose else { continue };
        let (s, c) = p.theta_rad.sin_cos();
        let at = |(x, y): (f64, f64)| (p.x_mm + c * x - s * y, p.y_mm + s * x + c * y);
        if r.team == Team::Home as i32 {
            out.push(("yellow".to_owned(), at(tops.ours.team_patch.centre()), 75.0));
            out.extend(tops.ours.patches_of(r.robot_id).iter().map(|patch| (patch.colour.clone(), at(patch.centre()), 75.0)));
        } else {
            out.push(("blue".to_owned(), at(tops.theirs.team_patch.centre()), 75.0));
        }
    }
    out
}

pub fn first_seed(set: Set) -> u64 {
    match set {
        Set::Tuning => 6100,
        Set::HeldOutA => 7310,
        Set::HeldOutB => 8410,
    }
}

fn robot(team: Team, id: u32, x: f64, y: f64, theta: f64) -> TruthRobot {
    TruthRobot { team: team as i32, robot_id: id, pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: theta }), ..Default::default() }
}

/// Ten robots and, unless `ball` is false, the ball, at random places on
/// the field; in one scene of three, two of the robots stand touching side
/// by side, as they do in a scramble.
pub fn scene(rng: &mut ChaCha8Rng, ball: bool) -> SimTruth {
    let mut placed: Vec<(f64, f64)> = Vec::new();
    let mut robots: Vec<TruthRobot> = Vec::new();
    let touching = rng.random_range(0..3) == 0;
    let free = |rng: &mut ChaCha8Rng, clearance: f64, placed: &mut Vec<(f64, f64)>| loop {
        let p = (rng.random_range(-1030.0..1030.0), rng.random_range(-830.0..830.0));
        if placed.iter().all(|q| (p.0 - q.0).hypot(p.1 - q.1) > clearance) {
            placed.push(p);
            return p;
        }
    };
    for team in [Team::Home, Team::Away] {
        for id in 0..5 {
            // Not PI: the held-out footage was drawn with these bounds.
            #[allow(clippy::approx_constant)]
            let theta = rng.random_range(-3.14..3.14);
            if touching && team == Team::Away && id == 0 {
                // Beside our robot 0, touching it, turned a little (two
                // 75 mm squares side by side, one turned by up to 0.25
                // rad, meet at up to 83 mm between their centres).
                let p: Pose2 = robots[0].pose.unwrap_or_default();
                let (s, c) = p.theta_rad.sin_cos();
                let (x, y) = (p.x_mm - s * 84.0, p.y_mm + c * 84.0);
                if x.abs() < 1030.0 && y.abs() < 830.0 {
                    placed.push((x, y));
                    robots.push(robot(team, id, x, y, p.theta_rad + rng.random_range(-0.25..0.25)));
                    continue;
                }
            }
            let (x, y) = free(rng, 125.0, &mut placed);
            robots.push(robot(team, id, x, y, theta));
        }
    }
    let ball = ball.then(|| {
        let (x, y) = free(rng, 70.0, &mut placed);
        TruthBall { position: Some(Point2 { x_mm: x, y_mm: y }), velocity: None }
    });
    SimTruth { robots, ball, ..Default::default() }
}

/// A random number generator for frame `k` of a set.
pub fn rng(set: Set, k: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(first_seed(set) + k)
}
