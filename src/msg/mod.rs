//! Typed messages generated from `schemas/*.proto`, the topic names, and the
//! schema records that logs embed. Pure data: no I/O, no stage logic.
//!
//! Every message that crosses a stage boundary is one variant of [`Msg`], and
//! every topic is one variant of [`Topic`]. These two enums are the single
//! place where topic names and their schemas are tied together.

pub mod channels;
mod schema;
mod topic;

pub use schema::{descriptor_set, schema_data, SchemaError, PROTOBUF_ENCODING};
pub use topic::Topic;

/// Messages of the `mi20.v1` package.
#[allow(clippy::all, missing_docs)]
pub mod v1 {
    include!(concat!(env!("OUT_DIR"), "/mi20.v1.rs"));
}

/// Foxglove's well-known image schemas, so Foxglove shows `/camera/image` as it is.
#[allow(clippy::all, missing_docs)]
pub mod foxglove {
    include!(concat!(env!("OUT_DIR"), "/foxglove.rs"));
}

/// FIRASim's protocol (package `fira_message`), which a world of someone
/// else's physics speaks: `sim::firasim` plays through it.
#[allow(clippy::all, missing_docs)]
pub mod fira {
    include!(concat!(env!("OUT_DIR"), "/fira_message.rs"));

    pub mod sim_to_ref {
        include!(concat!(env!("OUT_DIR"), "/fira_message.sim_to_ref.rs"));
    }
}

use prost::{Message as _, Name as _};

/// A protobuf message could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("schema {schema:?} is not an mi20 message schema")]
    UnknownSchema { schema: String },
    #[error("schema {schema:?} cannot be carried on topic {topic:?} (expected {expected:?})")]
    WrongTopic { schema: String, topic: &'static str, expected: String },
    #[error("bytes do not decode as {schema}: {source}")]
    Protobuf { schema: String, source: prost::DecodeError },
}

/// A message type that travels on one fixed topic.
pub trait TopicMsg: Clone + Into<Msg> + Send + 'static {
    const TOPIC: Topic;
    /// The message, if `msg` is of this type.
    fn from_msg(msg: &Msg) -> Option<&Self>;
}

macro_rules! messages {
    ($( $(#[$doc:meta])* $variant:ident($ty:ty) => $topic:ident ),* $(,)?) => {
        /// One message on one of the pipeline's topics.
        #[derive(Clone, Debug, PartialEq)]
        pub enum Msg {
            $( $(#[$doc])* $variant($ty), )*
        }

        impl Msg {
            /// The topic this message belongs on.
            pub fn topic(&self) -> Topic {
                match self { $( Msg::$variant(_) => Topic::$topic, )* }
            }

            /// Fully qualified protobuf name of this message's schema.
            pub fn schema_name(&self) -> String {
                match self { $( Msg::$variant(_) => <$ty>::full_name(), )* }
            }

            /// Protobuf wire bytes.
            pub fn encode(&self) -> Vec<u8> {
                match self { $( Msg::$variant(m) => m.encode_to_vec(), )* }
            }

            /// Decode `bytes` of schema `schema` (fully qualified protobuf name),
            /// checking that the schema may be carried on `topic`.
            pub fn decode(topic: Topic, schema: &str, bytes: &[u8]) -> Result<Msg, DecodeError> {
                $(
                    if schema == <$ty>::full_name() {
                        if topic != Topic::$topic {
                            return Err(DecodeError::WrongTopic {
                                schema: schema.to_owned(),
                                topic: topic.name(),
                                expected: topic.schema_names().join(" or "),
                            });
                        }
                        return <$ty>::decode(bytes)
                            .map(Msg::$variant)
                            .map_err(|source| DecodeError::Protobuf { schema: schema.to_owned(), source });
                    }
                )*
                Err(DecodeError::UnknownSchema { schema: schema.to_owned() })
            }

            /// Schema names of every message variant, in declaration order.
            pub fn all_schema_names() -> Vec<String> {
                vec![ $( <$ty>::full_name(), )* ]
            }

            /// Schema names a topic may carry.
            pub(crate) fn schema_names_for(topic: Topic) -> Vec<String> {
                let mut names = Vec::new();
                $( if topic == Topic::$topic { names.push(<$ty>::full_name()); } )*
                names
            }
        }

        $(
            impl From<$ty> for Msg {
                fn from(m: $ty) -> Msg { Msg::$variant(m) }
            }

            impl TopicMsg for $ty {
                const TOPIC: Topic = Topic::$topic;
                fn from_msg(msg: &Msg) -> Option<&Self> {
                    match msg { Msg::$variant(m) => Some(m), _ => None }
                }
            }
        )*
    };
}

messages! {
    /// A compressed camera image (JPEG or PNG).
    CompressedImage(foxglove::CompressedImage) => CameraImage,
    /// An uncompressed camera image.
    RawImage(foxglove::RawImage) => CameraImage,
    /// One H.264 camera frame (Annex B).
    CompressedVideo(foxglove::CompressedVideo) => CameraVideo,
    CameraFrame(v1::CameraFrame) => CameraFrame,
    Blobs(v1::Blobs) => VisionBlobs,
    Snapshot(v1::Snapshot) => VisionSnapshot,
    WorldData(v1::WorldData) => EstimatorWorld,
    Observations(v1::Observations) => StrategyObservations,
    StrategyDecisions(v1::StrategyDecisions) => StrategyDecisions,
    ActionSet(v1::ActionSet) => StrategyActions,
    Velocities(v1::Velocities) => MotionVelocities,
    MotionPaths(v1::MotionPaths) => MotionPaths,
    MotionEvent(v1::MotionEvent) => MotionEvents,
    RadioPacket(v1::RadioPacket) => RfPackets,
    SimTruth(v1::SimTruth) => SimTruth,
    GameEvent(v1::GameEvent) => GameEvents,
}

impl Msg {
    /// The mi20 header, for messages that carry one (images carry a
    /// timestamp instead).
    pub fn header(&self) -> Option<&v1::Header> {
        match self {
            Msg::CompressedImage(_) | Msg::RawImage(_) | Msg::CompressedVideo(_) => None,
            Msg::CameraFrame(m) => m.header.as_ref(),
            Msg::Blobs(m) => m.header.as_ref(),
            Msg::Snapshot(m) => m.header.as_ref(),
            Msg::WorldData(m) => m.header.as_ref(),
            Msg::Observations(m) => m.header.as_ref(),
            Msg::StrategyDecisions(m) => m.header.as_ref(),
            Msg::ActionSet(m) => m.header.as_ref(),
            Msg::Velocities(m) => m.header.as_ref(),
            Msg::MotionPaths(m) => m.header.as_ref(),
            Msg::MotionEvent(m) => m.header.as_ref(),
            Msg::RadioPacket(m) => m.header.as_ref(),
            Msg::SimTruth(m) => m.header.as_ref(),
            Msg::GameEvent(m) => m.header.as_ref(),
        }
    }
}

/// The name strategy files and the viewer use for a plan: its proto name
/// without the `PLAN_TYPE_` prefix, such as `PEN_DEFENDER`.
pub fn plan_name(p: v1::PlanType) -> &'static str {
    p.as_str_name().trim_start_matches("PLAN_TYPE_")
}

/// The name strategy files and the viewer use for an observation, such as
/// `BALL_X`.
pub fn observation_name(o: v1::Observation) -> &'static str {
    o.as_str_name().trim_start_matches("OBSERVATION_")
}

/// Build a header for frame `frame` at `log_time_ns`.
pub fn header(frame: u64, log_time_ns: u64) -> Option<v1::Header> {
    Some(v1::Header { frame, log_time_ns })
}

/// A camera frame's stamp: its log time.
pub fn timestamp(log_time_ns: u64) -> prost_types::Timestamp {
    prost_types::Timestamp { seconds: (log_time_ns / 1_000_000_000) as i64, nanos: (log_time_ns % 1_000_000_000) as i32 }
}

/// An H.264 camera frame at `log_time_ns`, as `/camera/video` carries it.
pub fn h264_frame(log_time_ns: u64, data: Vec<u8>) -> foxglove::CompressedVideo {
    foxglove::CompressedVideo {
        timestamp: Some(timestamp(log_time_ns)),
        frame_id: "camera".to_owned(),
        data,
        format: "h264".to_owned(),
    }
}

/// A JPEG camera image at `log_time_ns`, as `/camera/image` carries it.
pub fn jpeg_image(log_time_ns: u64, data: Vec<u8>) -> foxglove::CompressedImage {
    foxglove::CompressedImage {
        timestamp: Some(timestamp(log_time_ns)),
        frame_id: "camera".to_owned(),
        data,
        format: "jpeg".to_owned(),
    }
}
