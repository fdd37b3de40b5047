//! The tops of our five robots: a team-colour patch over the back half and
//! two identification slots in the front half, each green, pink or empty.
//! Vision matches blobs against these layouts; the synthetic camera paints
//! them. Robot frame: millimetres, x forwards, y to the left.

use crate::msg::v1::ColourClass;

/// An axis-aligned rectangle in the robot frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    pub fn centre(&self) -> (f64, f64) {
        ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)
    }

    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }

    pub fn area(&self) -> f64 {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }
}

/// The team-colour patch: the back half of the top. Every patch keeps at
/// least 4.5 mm of black to the robot's edge (6.5 mm at the sides), so the
/// patches of two touching robots stay separate blobs.
pub const TEAM_PATCH: Rect = Rect { x0: -33.0, y0: -31.0, x1: -5.0, y1: 31.0 };
/// The left and right identification slots.
/// The slots sit 20 mm apart so that two patches of one colour stay two
/// blobs even after JPEG's chroma subsampling smears colour into the gap.
pub const SLOTS: [Rect; 2] =
    [Rect { x0: 7.0, y0: 10.0, x1: 33.0, y1: 31.0 }, Rect { x0: 7.0, y0: -31.0, x1: 33.0, y1: -10.0 }];

/// Colour of each slot per robot id; `None` is a slot left black, which the
/// black-space check relies on.
pub const LAYOUTS: [[Option<ColourClass>; 2]; 5] = [
    [Some(ColourClass::Green), Some(ColourClass::Green)],
    [Some(ColourClass::Pink), Some(ColourClass::Pink)],
    [Some(ColourClass::Green), Some(ColourClass::Pink)],
    [Some(ColourClass::Pink), Some(ColourClass::Green)],
    [Some(ColourClass::Green), None],
];

/// The identification patches of the opponent's robots (what vision must
/// not be fooled by): both slots in the colours of the opponent's choice.
pub const OPPONENT_LAYOUT: [Option<ColourClass>; 2] = [Some(ColourClass::Pink), Some(ColourClass::Green)];
