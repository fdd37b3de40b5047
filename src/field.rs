//! MiroSot 5v5 geometry and timing, in the field frame of `schemas/`
//! (origin at the centre, +x towards the opponent's goal, millimetres).
//! Constants, and the wall outline they make.

/// Field length along x.
pub const FIELD_LENGTH_MM: f64 = 2200.0;
/// Field width along y.
pub const FIELD_WIDTH_MM: f64 = 1800.0;
pub const HALF_LENGTH_MM: f64 = FIELD_LENGTH_MM / 2.0;
pub const HALF_WIDTH_MM: f64 = FIELD_WIDTH_MM / 2.0;
pub const GOAL_WIDTH_MM: f64 = 400.0;
pub const GOAL_DEPTH_MM: f64 = 150.0;
/// Goal area: depth along x, width along y.
pub const GOAL_AREA_DEPTH_MM: f64 = 150.0;
pub const GOAL_AREA_WIDTH_MM: f64 = 500.0;
/// Penalty area: depth along x, width along y.
pub const PENALTY_AREA_DEPTH_MM: f64 = 350.0;
pub const PENALTY_AREA_WIDTH_MM: f64 = 800.0;
pub const CENTRE_CIRCLE_RADIUS_MM: f64 = 250.0;
/// Leg length of the triangles that cut the four corners.
pub const CORNER_TRIANGLE_MM: f64 = 70.0;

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

/// The field's walls as one closed outline, counter-clockwise, in mm: the
/// corner triangles cut the corners and each goal is a pocket with a back
/// wall.
pub fn wall_outline() -> Vec<(f64, f64)> {
    let (l, w, c) = (HALF_LENGTH_MM, HALF_WIDTH_MM, CORNER_TRIANGLE_MM);
    let (gw, gd) = (GOAL_WIDTH_MM / 2.0, GOAL_DEPTH_MM);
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
