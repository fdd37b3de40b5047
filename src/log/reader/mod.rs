//! The typed reader. It walks an MCAP file record by record, so it reads a
//! finished file and one whose writer crashed (no summary section) alike,
//! and it can say at which byte a damaged file stops making sense.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use std::io::Read as _;
use mcap::records::Record;

use super::LogError;
use crate::msg::{Msg, Topic, PROTOBUF_ENCODING};

mod chunk;
mod declared;
mod walker;

pub use chunk::{MAX_CHUNK_BYTES, MAX_COMPRESSION_RATIO};
use chunk::{cut_short, decompress_chunk, defined_opcode, record_at};
use declared::{Declared, Visited};
pub use walker::MessageStream;
use walker::Walker;

/// The bytes of an MCAP file, memory-mapped or in memory.
pub struct LogFile {
    path: PathBuf,
    bytes: Bytes,
}

enum Bytes {
    Mapped(memmap2::Mmap),
    Owned(Vec<u8>),
}

impl std::ops::Deref for Bytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Bytes::Mapped(m) => m,
            Bytes::Owned(v) => v,
        }
    }
}

/// A channel as the file declares it.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    /// The schema record's data, as the file holds it.
    pub schema_data: std::sync::Arc<Vec<u8>>,
}

impl ChannelInfo {
    /// Not one of mi20's topics: a channel another program added, which
    /// every reader skips and `mi20 replay` copies through. mi20's own
    /// display channels ([`crate::display`]) are not foreign: every reader
    /// skips them too, but a replay draws them afresh.
    pub fn is_foreign(&self) -> bool {
        Topic::from_channel(&self.topic).is_none() && !crate::msg::channels::is_display_channel(&self.topic)
    }

    /// Whether mi20 can decode this channel as `topic`: protobuf messages of
    /// a schema that topic may carry.
    pub fn decodes_as(&self, topic: Topic) -> bool {
        self.schema_encoding == PROTOBUF_ENCODING
            && self.message_encoding == PROTOBUF_ENCODING
            && topic.schema_names().contains(&self.schema_name)
    }
}

/// How a scan ended.
#[derive(Clone, Debug, PartialEq)]
pub enum ScanEnd {
    /// The file ends with a footer and the closing magic.
    Complete,
    /// The file has no summary or footer: its writer was stopped before it
    /// could finish. It stops between two records, or inside the last one
    /// (a write cut short); everything before `offset` was read.
    Unfinished { offset: u64 },
    /// The file stops in the middle of a record (or a chunk does not
    /// decompress); everything before `offset` was read.
    Truncated { offset: u64, reason: String },
}

/// A stretch of a damaged file that a salvaging scan ([`LogFile::salvage`])
/// stepped over, and what it held as far as the file still tells.
#[derive(Clone, Debug, PartialEq)]
pub struct LostSpan {
    pub offset: u64,
    pub bytes: u64,
    pub reason: String,
    /// The log times (from the match start) of a lost chunk's messages.
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    /// The messages a lost chunk held, by channel, from its message indexes.
    pub messages: BTreeMap<String, u64>,
}

/// What a scan found, apart from the messages it handed out.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanReport {
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// The match start in UTC nanoseconds that the file's log times count
    /// from ([`super::time`]); `None` when they count from 0.
    pub match_start_utc_ns: Option<u64>,
    /// Metadata records, by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub messages: u64,
    pub end: ScanEnd,
    pub file_len: u64,
    /// What a salvaging scan stepped over; empty for any other scan.
    pub lost: Vec<LostSpan>,
    /// Why the summary after the data is damaged (its CRC does not match
    /// the footer's) although the data before it is whole.
    pub summary_damage: Option<String>,
    /// Why the data section is damaged (its CRC does not match the one its
    /// end record states) although every record in it read whole.
    pub data_damage: Option<String>,
}

impl ScanReport {
    /// What to tell a person about a log whose writer was stopped before
    /// it finished (it is read all the same); `None` for any other log.
    pub fn unfinished_warning(&self, path: &Path) -> Option<String> {
        if let Some(why) = &self.data_damage {
            return Some(format!(
                "{}: damaged: {why}; every chunk passed its own checks, so its {} messages are read; `{}` rewrites it",
                path.display(),
                self.messages,
                recover_command(path)
            ));
        }
        if let Some(why) = &self.summary_damage {
            return Some(format!(
                "{}: its summary is damaged ({why}), but its data is whole: reading the {} messages it holds; `{}` rewrites the summary",
                path.display(),
                self.messages,
                recover_command(path)
            ));
        }
        let ScanEnd::Unfinished { offset } = self.end else { return None };
        Some(format!(
            "{}: unfinished (its writer was stopped at byte {offset} of {}, before the summary): reading the {} messages it holds; \
             `{}` finishes it",
            path.display(),
            self.file_len,
            self.messages,
            recover_command(path)
        ))
    }
}

/// Whether the summary section matches the CRC the footer (at `pos`)
/// states over it: from the summary's start through the footer's
/// `summary_offset_start` field. `None` when it does, or when the footer
/// states no summary or no CRC.
fn summary_crc_error(buf: &[u8], pos: usize, footer: &mcap::records::Footer) -> Option<String> {
    if footer.summary_crc == 0 || footer.summary_start == 0 {
        return None;
    }
    let (start, end) = (footer.summary_start as usize, pos + 1 + 8 + 8 + 8);
    if start > pos || end > buf.len() {
        return Some(format!("the footer puts the summary at byte {start}, outside the file's {} bytes before the footer", pos));
    }
    let computed = crc32fast::hash(&buf[start..end]);
    (computed != footer.summary_crc).then(|| format!("its CRC is {computed:08x}, the footer says {:08x}", footer.summary_crc))
}

/// The command that finishes an unfinished log: a killed recording's
/// `NAME.partial.mcap` into the `NAME.mcap` it was to become, any other
/// log into `NAME.recovered.mcap`.
pub fn recover_command(path: &Path) -> String {
    let name = path.display().to_string();
    let out = match name.strip_suffix(".partial.mcap") {
        Some(stem) => format!("{stem}.mcap"),
        None => path.with_extension("recovered.mcap").display().to_string(),
    };
    format!("mi20 recover {name} -o {out}")
}

/// One message handed out by [`LogFile::scan`], with its times as the file
/// holds them.
pub struct RawMessage<'a> {
    pub channel: &'a ChannelInfo,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    /// The log's match start ([`super::time`]): 0 for a simulated log.
    pub origin_ns: u64,
    pub data: &'a [u8],
}

impl RawMessage<'_> {
    /// The log time counted from the match start, as every reader shows it.
    pub fn match_time_ns(&self) -> u64 {
        self.log_time_ns.saturating_sub(self.origin_ns)
    }
}

/// A message of a channel that is not mi20's (another program added it),
/// kept as its bytes and its file times so it can be copied through as it
/// was.
#[derive(Clone, Debug, PartialEq)]
pub struct ForeignMsg {
    pub channel: ChannelInfo,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    /// Its log time from the match start, to order it among mi20's.
    pub match_time_ns: u64,
    pub data: Vec<u8>,
}

impl ForeignMsg {
    /// A copy of `raw` when its channel is not one of mi20's topics.
    pub fn of(raw: &RawMessage<'_>) -> Option<ForeignMsg> {
        raw.channel.is_foreign().then(|| ForeignMsg {
            channel: raw.channel.clone(),
            sequence: raw.sequence,
            log_time_ns: raw.log_time_ns,
            publish_time_ns: raw.publish_time_ns,
            match_time_ns: raw.match_time_ns(),
            data: raw.data.to_vec(),
        })
    }
}

/// One decoded message, with the channel it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedMsg {
    /// The full channel name (with any prefix such as `/replay`).
    pub channel: String,
    /// From the match start: a live log's UTC times less its start.
    pub log_time_ns: u64,
    pub msg: Msg,
}

/// Which messages to read.
#[derive(Clone, Debug, Default)]
pub struct Filter {
    /// Channel names to keep; `None` keeps all.
    pub channels: Option<BTreeSet<String>>,
    /// Keep messages with `start_ns <= log_time` (from the match start).
    pub start_ns: Option<u64>,
    /// Keep messages with `log_time < end_ns` (from the match start).
    pub end_ns: Option<u64>,
}

impl Filter {
    /// Keep only these topics (unprefixed).
    pub fn topics(topics: &[Topic]) -> Filter {
        Filter { channels: Some(topics.iter().map(|t| t.name().to_owned()).collect()), ..Filter::default() }
    }

    fn keeps_channel(&self, channel: &str) -> bool {
        self.channels.as_ref().is_none_or(|c| c.contains(channel))
    }

    fn keeps_time(&self, t: u64) -> bool {
        self.start_ns.is_none_or(|s| s <= t) && self.end_ns.is_none_or(|e| t < e)
    }
}

struct Schema {
    name: String,
    encoding: String,
    data: std::sync::Arc<Vec<u8>>,
}

impl LogFile {
    /// Map `path` into memory. An empty file or one without the MCAP magic is
    /// refused here.
    pub fn open(path: &Path) -> Result<LogFile, LogError> {
        // A directory, a FIFO or a device is refused before it is opened
        // (opening a FIFO would wait for a writer forever).
        let kind = std::fs::metadata(path).map_err(|source| LogError::Open { path: path.to_owned(), source })?.file_type();
        if !kind.is_file() {
            let what = if kind.is_dir() { "a directory" } else { "not a regular file (a FIFO, socket or device)" };
            return Err(LogError::NotAFile { path: path.to_owned(), what });
        }
        let file = std::fs::File::open(path).map_err(|source| LogError::Open { path: path.to_owned(), source })?;
        let len = file.metadata().map_err(|source| LogError::Open { path: path.to_owned(), source })?.len();
        let bytes = if len == 0 {
            Bytes::Owned(Vec::new())
        } else {
            // SAFETY: the map is read-only and lives as long as `LogFile`. A
            // log that another process truncates while we read it can fault;
            // mi20 never rewrites a log in place.
            let map = unsafe { memmap2::Mmap::map(&file) }
                .map_err(|source| LogError::Open { path: path.to_owned(), source })?;
            Bytes::Mapped(map)
        };
        LogFile::check_magic(path, &bytes)?;
        Ok(LogFile { path: path.to_owned(), bytes })
    }

    /// A log held in memory; `name` stands for its path in errors.
    pub fn from_bytes(name: &Path, bytes: Vec<u8>) -> Result<LogFile, LogError> {
        LogFile::check_magic(name, &bytes)?;
        Ok(LogFile { path: name.to_owned(), bytes: Bytes::Owned(bytes) })
    }

    fn check_magic(path: &Path, bytes: &[u8]) -> Result<(), LogError> {
        if bytes.is_empty() {
            return Err(LogError::Empty { path: path.to_owned() });
        }
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(LogError::NotMcap { path: path.to_owned() });
        }
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Walk every record in file order and hand each message to `on_message`.
    /// A damaged tail ends the walk; the report says where and why. Holds one
    /// chunk at a time.
    pub fn scan(
        &self,
        mut on_message: impl FnMut(RawMessage<'_>) -> Result<(), LogError>,
    ) -> Result<ScanReport, LogError> {
        let mut walker = Walker::new(&self.bytes);
        while walker.step(&mut on_message)? {}
        Ok(walker.report())
    }

    /// Like [`LogFile::scan`], but a damaged stretch does not end the walk:
    /// a chunk that does not decompress or parse is stepped over by its
    /// length, and where a length cannot be trusted the walk goes on at the
    /// next chunk that reads whole. Channels the lost stretches declared are
    /// taken from the summary when it is intact. The report lists every
    /// stretch stepped over. For `mi20 recover`.
    pub fn salvage(
        &self,
        mut on_message: impl FnMut(RawMessage<'_>) -> Result<(), LogError>,
    ) -> Result<ScanReport, LogError> {
        let mut walker = Walker::new(&self.bytes);
        walker.salvage = true;
        self.walk_summary(|_, record| {
            if matches!(record, Record::Schema { .. } | Record::Channel(_)) {
                let _ = walker.seen.visit(record, &mut |_| Ok(()));
            }
        });
        while walker.step(&mut on_message)? {}
        Ok(walker.report())
    }

    /// The messages the filter keeps, decoded one chunk at a time and handed
    /// out in log-time order (file order among equal times), so a log of any
    /// length is read in the memory of a few chunks. A message that comes
    /// earlier than one already handed out (chunks that overlap in time
    /// further than the next chunk) is an error, not a silent reordering.
    pub fn stream<'f>(&'f self, filter: &'f Filter) -> MessageStream<'f> {
        MessageStream::new(self, filter)
    }

    /// The metadata records that a finished file's summary indexes, read
    /// without walking its data; `None` for a file with no summary (a writer
    /// that stopped early). Every offset is checked against the file.
    pub fn summary_metadata(&self) -> Option<BTreeMap<String, BTreeMap<String, String>>> {
        let mut out = BTreeMap::new();
        self.walk_summary(|bytes, record| {
            if let Record::MetadataIndex(index) = record
                && let Some(Ok(Record::Metadata(m))) =
                    usize::try_from(index.offset).ok().and_then(|at| record_at(bytes, at)).map(|(op, body)| mcap::read::parse_record(op, body))
            {
                out.insert(m.name, m.metadata);
            }
        })?;
        Some(out)
    }

    /// The statistics record of a finished file's summary; `None` for a
    /// file with no summary or none in it.
    fn summary_statistics(&self) -> Option<mcap::records::Statistics> {
        let mut statistics = None;
        self.walk_summary(|_, record| {
            if let Record::Statistics(s) = record {
                statistics = Some(s);
            }
        })?;
        statistics
    }

    /// The message count a finished file's summary states; `None` for a
    /// file with no summary.
    pub fn summary_message_count(&self) -> Option<u64> {
        self.summary_statistics().map(|s| s.message_count)
    }

    /// The last message's log time from the match start, as a finished
    /// file's summary states it; `None` for a file with no summary.
    pub fn summary_message_end_ns(&self) -> Option<u64> {
        let s = self.summary_statistics()?;
        let (first, last) = (s.message_start_time, s.message_end_time);
        let stated = self.summary_metadata().and_then(|m| m.get(super::METADATA_NAME).and_then(|e| super::time::match_start_of(e).ok().flatten()));
        Some(last.saturating_sub(stated.unwrap_or_else(|| super::time::origin_of_first(first))))
    }

    /// The channels' topics that a finished file's summary lists, without
    /// walking its data; `None` for a file with no summary.
    pub fn summary_topics(&self) -> Option<BTreeSet<String>> {
        let mut out = BTreeSet::new();
        self.walk_summary(|_, record| {
            if let Record::Channel(c) = record {
                out.insert(c.topic);
            }
        })?;
        Some(out)
    }

    /// Every record of the summary section, with the file's bytes.
    fn walk_summary(&self, mut visit: impl FnMut(&[u8], Record<'_>)) -> Option<()> {
        let bytes: &[u8] = &self.bytes;
        let footer = mcap::read::footer(bytes).ok()?;
        let mut pos = usize::try_from(footer.summary_start).ok().filter(|&p| p >= mcap::MAGIC.len())?;
        while let Some((opcode, body)) = record_at(bytes, pos) {
            pos += 9 + body.len();
            match mcap::read::parse_record(opcode, body) {
                Ok(Record::Footer(_)) | Err(_) => break,
                Ok(record) => visit(bytes, record),
            }
        }
        Some(())
    }

    /// Decode the messages the filter keeps, in log-time order (file order
    /// among equal times). A file whose tail is damaged yields what came
    /// before the damage; the report says what happened.
    pub fn read(&self, filter: &Filter) -> Result<(Vec<LoggedMsg>, ScanReport), LogError> {
        let mut out = Vec::new();
        let mut checked: BTreeSet<u16> = BTreeSet::new();
        let report = self.scan(|raw| {
            out.extend(self.keep(&raw, filter, &mut checked)?);
            Ok(())
        })?;
        // Stable: messages of equal time keep file order.
        if !out.is_sorted_by_key(|m| m.log_time_ns) {
            out.sort_by_key(|m| m.log_time_ns);
        }
        Ok((out, report))
    }

    /// Like [`LogFile::read`], but a file that is not complete is an error.
    pub fn read_complete(&self, filter: &Filter) -> Result<Vec<LoggedMsg>, LogError> {
        let (msgs, report) = self.read(filter)?;
        self.require_readable(&report)?;
        Ok(msgs)
    }

    /// Turn a damaged scan end into an error. An unfinished file (its
    /// writer stopped) is readable and is not an error; see
    /// [`ScanReport::unfinished_warning`].
    pub fn require_readable(&self, report: &ScanReport) -> Result<(), LogError> {
        match &report.end {
            ScanEnd::Complete | ScanEnd::Unfinished { .. } => Ok(()),
            ScanEnd::Truncated { offset, reason } => Err(LogError::Corrupt {
                path: self.path.clone(),
                offset: *offset,
                reason: format!("{reason}; the {} messages before it are readable: `mi20 recover` keeps them", report.messages),
            }),
        }
    }

    /// The message `raw` decoded, when `filter` keeps it. Every channel the
    /// filter keeps is checked once (in `checked`), even when the time
    /// window drops its messages.
    fn keep(&self, raw: &RawMessage<'_>, filter: &Filter, checked: &mut BTreeSet<u16>) -> Result<Option<LoggedMsg>, LogError> {
        if !filter.keeps_channel(&raw.channel.topic) {
            return Ok(None);
        }
        // A channel another program added (a team's script, `mcap merge`)
        // is skipped, as other readers skip what they do not know; `mi20
        // info` lists it.
        let Some(topic) = self.check_channel(raw.channel, checked)? else { return Ok(None) };
        let t = raw.match_time_ns();
        if !filter.keeps_time(t) {
            return Ok(None);
        }
        let msg = Msg::decode(topic, &raw.channel.schema_name, raw.data).map_err(|source| LogError::Decode {
            path: self.path.clone(),
            topic: raw.channel.topic.clone(),
            log_time_s: t as f64 * 1e-9,
            source,
        })?;
        Ok(Some(LoggedMsg { channel: raw.channel.topic.clone(), log_time_ns: t, msg }))
    }

    /// Check once per channel that mi20 can decode it.
    /// The mi20 topic a channel carries, checked once per channel; `None`
    /// for a channel that is not mi20's. A channel with an mi20 topic name
    /// and a schema mi20 cannot decode is an error: its data would be lost.
    fn check_channel(&self, channel: &ChannelInfo, checked: &mut BTreeSet<u16>) -> Result<Option<Topic>, LogError> {
        let unknown_schema = || LogError::UnknownSchema {
            path: self.path.clone(),
            topic: channel.topic.clone(),
            schema: channel.schema_name.clone(),
            encoding: channel.schema_encoding.clone(),
        };
        let Some((_, topic)) = Topic::from_channel(&channel.topic) else { return Ok(None) };
        if !checked.contains(&channel.id) {
            if !channel.decodes_as(topic) {
                return Err(unknown_schema());
            }
            checked.insert(channel.id);
        }
        Ok(Some(topic))
    }
}
