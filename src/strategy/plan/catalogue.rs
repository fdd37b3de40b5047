//! The plan catalogue: every plan of thesis Table 6 by name, the index
//! range it takes, and the attributes it reads, each with its unit,
//! default and range. What a strategy file may say; [`super`] executes it.

use crate::msg::v1::PlanType;

/// Every plan type, in Table 6 order.
pub const ALL: [PlanType; 25] = [
    PlanType::GoBehindBall,
    PlanType::Keeper,
    PlanType::FirstDefender,
    PlanType::PanicShoot,
    PlanType::Intercept,
    PlanType::ScoreDirect,
    PlanType::BlockBall,
    PlanType::BlockOpponent,
    PlanType::Pong,
    PlanType::OffensivePosition,
    PlanType::Kick,
    PlanType::Spin,
    PlanType::Move,
    PlanType::PenDefender,
    PlanType::ScoreDirectPursuit,
    PlanType::CentralAttacker,
    PlanType::Halt,
    PlanType::ReactiveMove,
    PlanType::BackupAttacker,
    PlanType::RunUpAttacker,
    PlanType::SimpleDefender,
    PlanType::BlockDefender,
    PlanType::RayShoot,
    PlanType::SecondpileAttacker,
    PlanType::Velocities,
];

/// Largest index of the indexed plans.
pub fn max_index(p: PlanType) -> u32 {
    match p {
        PlanType::PenDefender => 3,
        PlanType::SimpleDefender => 4,
        PlanType::BlockDefender => 2,
        _ => 0,
    }
}

/// The name a strategy file uses.
pub fn name(p: PlanType) -> &'static str {
    crate::msg::plan_name(p)
}

pub fn from_name(s: &str) -> Option<PlanType> {
    ALL.into_iter().find(|p| name(*p) == s)
}

/// One attribute a plan takes: its name (with its unit in it), what it
/// means, its default and the range a strategy file may give it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttributeSpec {
    pub name: &'static str,
    pub unit: &'static str,
    /// `None`: the default depends on the scene (see `meaning`).
    pub default: Option<f64>,
    pub min: f64,
    pub max: f64,
    pub meaning: &'static str,
}

const fn attribute(name: &'static str, unit: &'static str, default: f64, min: f64, max: f64, meaning: &'static str) -> AttributeSpec {
    AttributeSpec { name, unit, default: Some(default), min, max, meaning }
}

/// Every plan takes this one: a cap on the robot's speed.
pub const MAX_SPEED: AttributeSpec =
    attribute("max_speed_mm_s", "mm/s", 0.0, 0.0, 4000.0, "the highest speed motion may drive the robot at; 0 leaves motion's own");

const fn distance(default: f64, meaning: &'static str) -> AttributeSpec {
    attribute("distance_mm", "mm", default, 0.0, 2500.0, meaning)
}

const fn pass_speed(default: f64) -> AttributeSpec {
    attribute("speed_mm_s", "mm/s", default, 0.0, 4000.0, "the speed the robot passes through its target at")
}

/// Which controller takes a defending robot to its spot: the thesis's
/// cosine control slows down in proportion to the distance left (90 mm/s at
/// 300 mm), so a keeper that has been pushed off its line comes back too late.
const PURSUIT: AttributeSpec = attribute(
    "pursuit",
    "0 or 1",
    0.0,
    0.0,
    1.0,
    "1: drive to the spot with pure pursuit, at cruising speed until near it (mi20); 0: cosine control, whose speed falls with the distance (the thesis)",
);

const fn field_share(name: &'static str, meaning: &'static str) -> AttributeSpec {
    AttributeSpec { name, unit: "share of the field", default: None, min: 0.0, max: 1.0, meaning }
}

/// The attributes `p` takes besides [`MAX_SPEED`], with their defaults.
/// The Action Creator reads its defaults from here, so a strategy file and
/// the code cannot disagree about them.
pub fn attributes(p: PlanType) -> &'static [AttributeSpec] {
    const GO_BEHIND_BALL: [AttributeSpec; 1] = [distance(120.0, "how far behind the ball, on the line from their goal")];
    const KEEPER: [AttributeSpec; 2] =
        [attribute("line_offset_mm", "mm", 60.0, 0.0, 300.0, "how far in front of our goal line the keeper stands"), PURSUIT];
    const FIRST_DEFENDER: [AttributeSpec; 1] = [distance(150.0, "how far from the ball towards our goal")];
    const SHOOT_1500: [AttributeSpec; 1] = [pass_speed(1500.0)];
    const SHOOT_1200: [AttributeSpec; 1] = [pass_speed(1200.0)];
    const SCORE_DIRECT: [AttributeSpec; 2] = [
        pass_speed(1200.0),
        attribute(
            "intercept",
            "0 or 1",
            0.0,
            0.0,
            1.0,
            "1: aim where the robot can meet the ball and go round a ball it is on the wrong side of (mi20); 0: aim 0.1 s ahead of the ball (the thesis)",
        ),
    ];
    const BLOCK_BALL: [AttributeSpec; 2] = [distance(200.0, "how far from the ball towards our goal"), PURSUIT];
    const BLOCK_OPPONENT: [AttributeSpec; 1] = [distance(150.0, "how far from the opponent nearest the ball towards our goal")];
    const PONG: [AttributeSpec; 1] = [pass_speed(800.0)];
    const OFFENSIVE: [AttributeSpec; 1] = [attribute("x", "share of the field", 0.75, 0.0, 1.0, "where along the field, from our goal line (0) to theirs (1)")];
    const SPIN: [AttributeSpec; 1] = [attribute("angular_velocity_rad_s", "rad/s", 12.0, 0.0, 30.0, "how fast the robot spins")];
    const MOVE: [AttributeSpec; 3] = [
        field_share("x", "where along the field, from our goal line (0) to theirs (1); default where the robot is"),
        field_share("y", "where across the field, from the right wall (0) to the left (1); default where the robot is"),
        AttributeSpec { name: "theta_rad", unit: "rad", default: None, min: -7.0, max: 7.0, meaning: "the heading to arrive at; default any" },
    ];
    const PEN_DEFENDER: [AttributeSpec; 2] =
        [attribute("line_step_mm", "mm", 100.0, 0.0, 500.0, "how far apart the defensive lines are, outside the goal area"), PURSUIT];
    const CENTRAL: [AttributeSpec; 1] = [distance(250.0, "how far behind the ball, on the centre line")];
    const BACKUP: [AttributeSpec; 1] = [distance(600.0, "how far behind the ball, on the line to our goal")];
    const RUN_UP: [AttributeSpec; 1] = [distance(300.0, "how far behind the ball, on the line from their goal")];
    const SIMPLE_DEFENDER: [AttributeSpec; 1] =
        [attribute("line_offset_mm", "mm", 100.0, 0.0, 800.0, "how far in front of the penalty area the defenders' line is")];
    const BLOCK_DEFENDER: [AttributeSpec; 1] = [distance(420.0, "how far from our goal centre, on the line to the ball")];
    const SECOND_PILE: [AttributeSpec; 1] = [distance(400.0, "how far from the ball towards our goal")];
    const VELOCITIES: [AttributeSpec; 2] = [
        attribute("speed_mm_s", "mm/s", 0.0, -4000.0, 4000.0, "forward speed"),
        attribute("angular_velocity_rad_s", "rad/s", 0.0, -30.0, 30.0, "turn rate, anticlockwise positive"),
    ];
    match p {
        PlanType::GoBehindBall => &GO_BEHIND_BALL,
        PlanType::Keeper => &KEEPER,
        PlanType::FirstDefender => &FIRST_DEFENDER,
        PlanType::PanicShoot | PlanType::Kick => &SHOOT_1500,
        PlanType::ScoreDirect => &SCORE_DIRECT,
        PlanType::ScoreDirectPursuit | PlanType::RayShoot => &SHOOT_1200,
        PlanType::BlockBall => &BLOCK_BALL,
        PlanType::BlockOpponent => &BLOCK_OPPONENT,
        PlanType::Pong => &PONG,
        PlanType::OffensivePosition => &OFFENSIVE,
        PlanType::Spin => &SPIN,
        PlanType::Move | PlanType::ReactiveMove => &MOVE,
        PlanType::PenDefender => &PEN_DEFENDER,
        PlanType::CentralAttacker => &CENTRAL,
        PlanType::BackupAttacker => &BACKUP,
        PlanType::RunUpAttacker => &RUN_UP,
        PlanType::SimpleDefender => &SIMPLE_DEFENDER,
        PlanType::BlockDefender => &BLOCK_DEFENDER,
        PlanType::SecondpileAttacker => &SECOND_PILE,
        PlanType::Velocities => &VELOCITIES,
        PlanType::Intercept | PlanType::Halt | PlanType::Unspecified => &[],
    }
}

/// The declaration of attribute `key` of plan `p`, [`MAX_SPEED`] included.
pub fn attribute_spec(p: PlanType, key: &str) -> Option<&'static AttributeSpec> {
    attributes(p).iter().chain(std::iter::once(&MAX_SPEED)).find(|a| a.name == key)
}

/// Whether `value` may be given as attribute `key` of plan `p`; the error
/// says what the plan takes.
pub fn check_attribute(p: PlanType, key: &str, value: f64) -> Result<(), String> {
    let Some(a) = attribute_spec(p, key) else {
        let known: Vec<&str> = attributes(p).iter().chain(std::iter::once(&MAX_SPEED)).map(|a| a.name).collect();
        return Err(format!("plan {} has no attribute {key:?}; it takes {}", name(p), known.join(", ")));
    };
    if !(value.is_finite() && (a.min..=a.max).contains(&value)) {
        return Err(format!("plan {} attribute {key} = {value} is out of range: {} to {} {}", name(p), a.min, a.max, a.unit));
    }
    Ok(())
}
