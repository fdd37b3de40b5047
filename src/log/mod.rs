//! MCAP I/O only: the log writer, the typed reader, and recovery of damaged
//! files. No stage logic lives here.
//!
//! Every error names the file it is about, and where it can, the channel, the
//! log time or the byte offset.

pub mod json;
mod reader;
mod recover;
pub mod time;
mod writer;

use std::path::PathBuf;

pub use reader::{recover_command, ChannelInfo, Filter, ForeignMsg, LogFile, LoggedMsg, LostSpan, MessageStream, RawMessage, ScanEnd, ScanReport, MAX_CHUNK_BYTES, MAX_COMPRESSION_RATIO};
pub use recover::{rewrite, RecoveryReport, Take};
pub use time::MATCH_START_KEY;
pub use writer::{LogWriter, RecordingMeta, WriterOptions, METADATA_NAME};

/// What can go wrong reading or writing a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: cannot open: {source}")]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot write: {source}")]
    Write { path: PathBuf, source: mcap::McapError },
    #[error("{path}: the file is empty, not an MCAP log")]
    Empty { path: PathBuf },
    #[error("{path}: is {what}, not an MCAP log")]
    NotAFile { path: PathBuf, what: &'static str },
    #[error("{path}: not an MCAP log (the file does not start with the MCAP magic bytes)")]
    NotMcap { path: PathBuf },
    #[error("{path}: corrupt record at byte {offset}: {reason}")]
    Corrupt { path: PathBuf, offset: u64, reason: String },
    #[error(
        "{path}: channel {topic:?} has schema {schema:?} (encoding {encoding:?}), which mi20 cannot decode"
    )]
    UnknownSchema { path: PathBuf, topic: String, schema: String, encoding: String },
    #[error("{path}: channel {topic:?} at log time {log_time_s:.3} s: {source}")]
    Decode { path: PathBuf, topic: String, log_time_s: f64, source: crate::msg::DecodeError },
    #[error("{path}: message on channel {topic:?} at log time {log_time_s:.3} s goes back in time")]
    TimeOrder { path: PathBuf, topic: String, log_time_s: f64 },
    #[error("{path}: {reason}")]
    Schema { path: PathBuf, reason: String },
    #[error("{path}: metadata: {reason}")]
    Metadata { path: PathBuf, reason: String },
}
