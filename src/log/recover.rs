//! Rewriting a log: recovery of a damaged or unfinished one into a valid,
//! indexed file, keeping every message that can still be read and the
//! original schemas; and the cuts and filters of `mi20 cut` and `mi20
//! filter`, which copy a chosen part of a log the same way.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use super::reader::{ChannelInfo, LogFile, RawMessage, ScanEnd};
use super::LogError;

/// What a rewrite (a recovery, a cut, a filter) kept and what it lost.
#[derive(Clone, Debug, PartialEq)]
pub struct RecoveryReport {
    pub input: PathBuf,
    pub output: PathBuf,
    /// Messages written to the output.
    pub messages_recovered: u64,
    /// Messages read from the input and left out by the selection.
    pub messages_left_out: u64,
    /// The output's channels, in the order they were written.
    pub topics: Vec<String>,
    /// From the match start.
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
    /// Bytes of the input that were read as whole records.
    pub bytes_read: u64,
    /// Bytes stepped over or after the last readable record (for an
    /// intact file, 0).
    pub bytes_lost: u64,
    pub input_len: u64,
    pub end: ScanEnd,
    /// Every damaged stretch stepped over, with what it held.
    pub lost: Vec<super::LostSpan>,
    /// The messages the input's summary promises, when it has one.
    pub promised: Option<u64>,
    /// Damage outside the messages, where every record read whole: the
    /// data section's CRC or the summary's did not match (see
    /// [`super::ScanReport`]). The rewrite has both afresh.
    pub damage_outside_messages: Option<String>,
}

impl RecoveryReport {
    /// Share of the input's bytes that could not be read.
    pub fn lost_fraction(&self) -> f64 {
        if self.input_len == 0 { 0.0 } else { self.bytes_lost as f64 / self.input_len as f64 }
    }
}

/// What a rewrite does with one message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Take {
    /// Leave it out.
    Leave,
    /// Copy it as it is.
    AsIs,
    /// Copy it with this log time (a cut moves the field drawn once before
    /// its window to the window's start).
    At { log_time_ns: u64 },
    /// Copy it with these bytes instead (a cut encodes the first frames of
    /// a video stream again, so that it starts on a keyframe).
    With { data: Vec<u8> },
}

impl From<bool> for Take {
    fn from(keep: bool) -> Take {
        if keep { Take::AsIs } else { Take::Leave }
    }
}

/// In words, how whole the input of a rewrite was.
fn input_status(report: &super::ScanReport) -> String {
    let lost: u64 = report.lost.iter().map(|l| l.bytes).sum();
    let damage = if report.lost.is_empty() { String::new() } else { format!("; {} damaged stretches ({lost} bytes) stepped over", report.lost.len()) };
    let outside = report.data_damage.as_ref().or(report.summary_damage.as_ref());
    match &report.end {
        ScanEnd::Complete if report.lost.is_empty() => outside.map_or_else(|| "complete".to_owned(), |why| format!("damaged outside the messages: {why}")),
        ScanEnd::Complete => format!("damaged{damage}"),
        ScanEnd::Unfinished { offset } => format!("unfinished: its writer stopped at byte {offset} of {}{damage}", report.file_len),
        ScanEnd::Truncated { offset, reason } => format!("damaged at byte {offset} of {}: {reason}{damage}", report.file_len),
    }
}

/// The output's channels and schemas, each added at the first message
/// that needs it.
#[derive(Default)]
struct ChannelMap {
    /// Input channel id to output channel id.
    channels: BTreeMap<u16, u16>,
    schemas: BTreeMap<(String, String), u16>,
    /// The output's topics, in the order they were added.
    topics: Vec<String>,
}

impl ChannelMap {
    fn out_id<W: std::io::Write + std::io::Seek>(&mut self, writer: &mut mcap::Writer<W>, c: &ChannelInfo) -> Result<u16, mcap::McapError> {
        if let Some(id) = self.channels.get(&c.id) {
            return Ok(*id);
        }
        let schema_id = if c.schema_name.is_empty() {
            0
        } else {
            let key = (c.schema_name.clone(), c.schema_encoding.clone());
            match self.schemas.get(&key) {
                Some(id) => *id,
                None => {
                    let id = writer.add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data)?;
                    self.schemas.insert(key, id);
                    id
                }
            }
        };
        let id = writer.add_channel(schema_id, &c.topic, &c.message_encoding, &BTreeMap::new())?;
        self.channels.insert(c.id, id);
        self.topics.push(c.topic.clone());
        Ok(id)
    }
}

/// Copy `log` to `output` as a finished, indexed file with the input's
/// schemas and metadata, and `note` as one more metadata record after them
/// (what `tool` did): the channels `channel` accepts, every one of them even
/// when none of its messages is kept (a cut that holds no referee event
/// still says the referee ran), and of their messages those `message`
/// accepts. A damaged input is read as [`recover`] reads it; the report
/// says what was lost.
pub fn rewrite(
    log: &LogFile,
    output: &Path,
    tool: &str,
    channel: impl Fn(&ChannelInfo) -> bool,
    mut message: impl FnMut(&RawMessage<'_>) -> Take,
    note: Option<Metadata>,
) -> Result<RecoveryReport, LogError> {
    let out_err = |source| LogError::Write { path: output.to_owned(), source };
    let file = File::create(output).map_err(|source| LogError::Open { path: output.to_owned(), source })?;
    let mut writer = WriteOptions::new()
        .profile("")
        .library(format!("mi20 {} ({tool})", env!("CARGO_PKG_VERSION")))
        .compression(Some(Compression::Zstd))
        .create(BufWriter::new(file))
        .map_err(out_err)?;

    // The metadata goes first, as the writer puts it: a live log's match
    // start must come before its messages. Any found later follow at the end.
    let leading = log.stream(&super::Filter::default()).leading_metadata().cloned().unwrap_or_default();
    for (name, entries) in &leading {
        writer.write_metadata(&Metadata { name: name.clone(), metadata: entries.clone() }).map_err(out_err)?;
    }
    let mut channels = ChannelMap::default();
    let mut first = None;
    let mut last = None;
    let (mut written, mut left_out) = (0, 0);
    let report = log.salvage(|raw| {
        if !channel(raw.channel) {
            left_out += 1;
            return Ok(());
        }
        let out_id = channels.out_id(&mut writer, raw.channel).map_err(out_err)?;
        let (log_time, replaced) = match message(&raw) {
            Take::Leave => {
                left_out += 1;
                return Ok(());
            }
            Take::AsIs => (raw.log_time_ns, None),
            Take::At { log_time_ns } => (log_time_ns, None),
            Take::With { data } => (raw.log_time_ns, Some(data)),
        };
        written += 1;
        let t = log_time.saturating_sub(raw.origin_ns);
        first.get_or_insert(t);
        last = Some(last.map_or(t, |l: u64| l.max(t)));
        writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: out_id,
                    sequence: raw.sequence,
                    log_time,
                    publish_time: raw.publish_time_ns,
                },
                replaced.as_deref().unwrap_or(raw.data),
            )
            .map_err(out_err)
    })?;
    for (name, entries) in report.metadata.iter().filter(|(name, _)| !leading.contains_key(*name)) {
        writer.write_metadata(&Metadata { name: name.clone(), metadata: entries.clone() }).map_err(out_err)?;
    }
    if let Some(mut note) = note {
        // A part of an unfinished or damaged log says so, so that a reader
        // of the part knows it is not the whole of what was asked for.
        note.metadata.insert("input_status".to_owned(), input_status(&report));
        writer.write_metadata(&note).map_err(out_err)?;
    }
    writer.finish().map_err(out_err)?;
    drop(writer);

    let tail = match &report.end {
        ScanEnd::Complete => 0,
        ScanEnd::Unfinished { offset } | ScanEnd::Truncated { offset, .. } => report.file_len - offset,
    };
    let bytes_lost = tail + report.lost.iter().map(|l| l.bytes).sum::<u64>();
    let promised = log.summary_message_count();
    let damage_outside_messages = report.data_damage.clone().or_else(|| report.summary_damage.clone());
    Ok(RecoveryReport {
        input: log.path().to_owned(),
        output: output.to_owned(),
        messages_recovered: written,
        messages_left_out: left_out,
        topics: channels.topics,
        first_log_time_ns: first,
        last_log_time_ns: last,
        bytes_read: report.file_len - bytes_lost,
        bytes_lost,
        input_len: report.file_len,
        end: report.end,
        lost: report.lost,
        promised,
        damage_outside_messages,
    })
}
