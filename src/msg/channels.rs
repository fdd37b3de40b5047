//! The names and schemas of the display channels, which the display writes
//! and every reader tells apart from the pipeline's topics: a replay writes
//! them afresh rather than copying them, `info` names them, `cut` carries
//! the latched ones. Names only; what is drawn on them is the display's.

/// The scene of the field: robots, ball, targets, truth.
pub const SCENE_CHANNEL: &str = "/scene/field";
/// The field itself.
pub const LAYOUT_CHANNEL: &str = "/scene/layout";
/// The transform that places the `field` frame.
pub const TF_CHANNEL: &str = "/tf";
/// Vision's overlays on `/camera/image`.
pub const ANNOTATIONS_CHANNEL: &str = "/camera/annotations";
/// Decisions and events as log lines.
pub const LOG_CHANNEL: &str = "/log";
/// The robots and the ball as points, for viewers without SceneUpdate.
pub const POINTS_CHANNEL: &str = "/scene/points";
/// The field's lines as points, once.
pub const LINES_CHANNEL: &str = "/scene/lines";
/// Every display channel, with its schema.
pub const CHANNELS: [(&str, &str); 7] = [
    (SCENE_CHANNEL, "foxglove.SceneUpdate"),
    (LAYOUT_CHANNEL, "foxglove.SceneUpdate"),
    (TF_CHANNEL, "foxglove.FrameTransforms"),
    (ANNOTATIONS_CHANNEL, "foxglove.ImageAnnotations"),
    (LOG_CHANNEL, "foxglove.Log"),
    (POINTS_CHANNEL, "foxglove.PointCloud"),
    (LINES_CHANNEL, "foxglove.PointCloud"),
];
/// The channels written once, at the first frame, and meant to hold from
/// then on (Foxglove's latched topics): a part of a log carries the last
/// one before it.
pub const LATCHED_CHANNELS: [&str; 2] = [LAYOUT_CHANNEL, LINES_CHANNEL];
/// The channel prefix of a replay's recomputed outputs.
pub const REPLAY_PREFIX: &str = "/replay";
/// The per-frame display channels of a replay's own outputs, beside the
/// recorded match's: (recorded channel, replay channel).
pub const REPLAY_CHANNELS: [(&str, &str); 4] = [
    (SCENE_CHANNEL, "/replay/scene/field"),
    (POINTS_CHANNEL, "/replay/scene/points"),
    (ANNOTATIONS_CHANNEL, "/replay/camera/annotations"),
    (LOG_CHANNEL, "/replay/log"),
];
/// Whether `channel` is one of the display channels (which a replay
/// writes afresh rather than copying).
pub fn is_display_channel(channel: &str) -> bool {
    CHANNELS.iter().any(|(c, _)| *c == channel) || REPLAY_CHANNELS.iter().any(|(_, r)| *r == channel)
}

