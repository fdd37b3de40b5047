//! The topic names of an mi20 log, named in this one place.

use std::fmt;

/// A channel of the pipeline. The string names are part of the log format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    CameraImage,
    /// H.264 camera frames (`foxglove.CompressedVideo`), in place of
    /// `/camera/image` in a log recorded with `--camera-codec h264`.
    CameraVideo,
    CameraFrame,
    VisionBlobs,
    VisionSnapshot,
    EstimatorWorld,
    StrategyObservations,
    StrategyDecisions,
    StrategyActions,
    MotionVelocities,
    MotionPaths,
    MotionEvents,
    RfPackets,
    SimTruth,
    GameEvents,
}

impl Topic {
    /// Every topic, in pipeline order.
    pub const ALL: [Topic; 15] = [
        Topic::CameraImage,
        Topic::CameraVideo,
        Topic::CameraFrame,
        Topic::VisionBlobs,
        Topic::VisionSnapshot,
        Topic::EstimatorWorld,
        Topic::StrategyObservations,
        Topic::StrategyDecisions,
        Topic::StrategyActions,
        Topic::MotionVelocities,
        Topic::MotionPaths,
        Topic::MotionEvents,
        Topic::RfPackets,
        Topic::SimTruth,
        Topic::GameEvents,
    ];

    /// The channel name in an MCAP file.
    pub const fn name(self) -> &'static str {
        match self {
            Topic::CameraImage => "/camera/image",
            Topic::CameraVideo => "/camera/video",
            Topic::CameraFrame => "/camera/frame",
            Topic::VisionBlobs => "/vision/blobs",
            Topic::VisionSnapshot => "/vision/snapshot",
            Topic::EstimatorWorld => "/estimator/world",
            Topic::StrategyObservations => "/strategy/observations",
            Topic::StrategyDecisions => "/strategy/decisions",
            Topic::StrategyActions => "/strategy/actions",
            Topic::MotionVelocities => "/motion/velocities",
            Topic::MotionPaths => "/motion/paths",
            Topic::MotionEvents => "/motion/events",
            Topic::RfPackets => "/rf/packets",
            Topic::SimTruth => "/sim/truth",
            Topic::GameEvents => "/game/events",
        }
    }

    /// The topic with this channel name, if it is one of ours.
    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Split a channel name into an optional prefix (such as `/replay`) and
    /// the topic it carries.
    pub fn from_channel(channel: &str) -> Option<(&str, Topic)> {
        Topic::ALL.into_iter().find_map(|t| {
            channel
                .strip_suffix(t.name())
                .filter(|prefix| prefix.is_empty() || prefix.starts_with('/'))
                .map(|prefix| (prefix, t))
        })
    }

    /// Fully qualified schema names this topic may carry.
    pub fn schema_names(self) -> Vec<String> {
        super::Msg::schema_names_for(self)
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
