//! The colours mi20 draws a match in, as RGBA: the Rerun view (`viz`), the
//! Foxglove display channels (`display`) and the HTML report (`report`,
//! through [`css`]) share them, so a team, the ball, a colour class or a
//! plan looks the same in all three, and a team is drawn in the colour it
//! wore.

use crate::msg::v1::{ColourClass, Team, TeamColour};

pub const YELLOW: u32 = 0xfad214ff;
pub const BLUE: u32 = 0x286efaff;
pub const ORANGE: u32 = 0xff8200ff;
/// The field's lines, and what has no colour of its own.
pub const WHITE: u32 = 0xe6e6e6ff;
/// Motion targets and paths.
pub const TARGET: u32 = 0x78e678ff;
const GREEN: u32 = 0x3cdc3cff;
const PINK: u32 = 0xff50dcff;
/// Text on a picture, and the outline of what is picked out.
pub const LABEL: u32 = 0xffffffff;
/// Behind text drawn over the field.
pub const LABEL_BACKGROUND: u32 = 0x00000080;
/// The field's black surface.
pub const SURFACE: u32 = 0x101010ff;
/// What has no team: nobody in possession, an unknown robot.
pub const NEUTRAL: u32 = 0x9a9a9aff;
/// The ground truth drawn under the estimate: pale grey lines...
pub const TRUTH: u32 = 0xb4b4b4a0;
/// ...and the fainter fill of its boxes, which lie under the tracked ones.
pub const TRUTH_FILL: u32 = 0xb4b4b450;
/// Motion targets drawn over the field's lines.
pub const TARGET_MARK: u32 = 0x78e678a0;
/// Where something went wrong: stuck robots.
pub const ALERT: u32 = 0xff5050ff;
/// Categories without a colour of their own (plans), in order: Tableau's
/// ten, told apart at a glance and by most colour-blind readers.
pub const CATEGORIES: [u32; 10] =
    [0x4e79a7ff, 0xf28e2bff, 0xe15759ff, 0x76b7b2ff, 0x59a14fff, 0xedc948ff, 0xb07aa1ff, 0xff9da7ff, 0x9c755fff, 0xbab0acff];

/// A colour as CSS writes it: `#rrggbb`, or `rgba(...)` when not opaque.
pub fn css(rgba: u32) -> String {
    let [r, g, b, a] = rgba.to_be_bytes();
    if a == 0xff { format!("#{r:02x}{g:02x}{b:02x}") } else { format!("rgba({r},{g},{b},{:.3})", f64::from(a) / 255.0) }
}

/// A team's colour: yellow or blue, whichever the home team wears (yellow
/// when the log does not say).
pub fn team(team: Team, home_colour: TeamColour) -> u32 {
    let home_yellow = home_colour != TeamColour::Blue;
    if (team == Team::Home) == home_yellow { YELLOW } else { BLUE }
}

/// A team's colour by its name in the tables ("home", "away"), or
/// [`NEUTRAL`] for any other.
pub fn team_named(name: &str, home_colour: TeamColour) -> u32 {
    match name {
        "home" => team(Team::Home, home_colour),
        "away" => team(Team::Away, home_colour),
        _ => NEUTRAL,
    }
}

/// The colour of one of vision's colour classes (a `ColourClass` value).
pub fn colour_class(class: i32) -> u32 {
    match ColourClass::try_from(class).unwrap_or(ColourClass::Unspecified) {
        ColourClass::Ball => ORANGE,
        ColourClass::Yellow => YELLOW,
        ColourClass::Blue => BLUE,
        ColourClass::Green => GREEN,
        ColourClass::Pink => PINK,
        _ => WHITE,
    }
}
