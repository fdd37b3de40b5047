//! The colours mi20's viewers draw a match in, as RGBA: the Rerun view
//! (`viz`) and the Foxglove display channels (`display`) share them, so a
//! team, the ball or a colour class looks the same in both.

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

/// A team's colour: yellow or blue, whichever the home team wears (yellow
/// when the log does not say).
pub fn team(team: Team, home_colour: TeamColour) -> u32 {
    let home_yellow = home_colour != TeamColour::Blue;
    if (team == Team::Home) == home_yellow { YELLOW } else { BLUE }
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
