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
}

impl ScanReport {
    /// What to tell a person about a log whose writer was stopped before
    /// it finished (it is read all the same); `None` for any other log.
    pub fn unfinished_warning(&self, path: &Path) -> Option<String> {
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
        let mut walker = Walker::new(self);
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
        let mut walker = Walker::new(self);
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
        MessageStream { log: self, filter, walker: Walker::new(self), buffer: BTreeMap::new(), sequence: 0, checked: BTreeSet::new(), last_ns: 0, failed: false }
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

/// Where the next record stands, seen without decoding it.
enum Next {
    /// A chunk or a message whose earliest log time is this.
    At(u64),
    /// Another kind of record: its times are unknown until it is read.
    Unknown,
    /// No more messages: the data section ended, or the file did.
    End,
}

/// A walk over a file's records, one top-level record per step.
struct Walker<'f> {
    log: &'f LogFile,
    pos: usize,
    in_summary: bool,
    seen: Declared,
    end: Option<ScanEnd>,
    /// Bytes before this offset have been handed back to the kernel.
    released: usize,
    /// Step over damage instead of ending ([`LogFile::salvage`]).
    salvage: bool,
    lost: Vec<LostSpan>,
    /// The lost chunk whose message indexes follow it.
    indexing: Option<usize>,
    /// The message count the summary's statistics state.
    promised: Option<u64>,
    /// Records of kinds the format does not define, by offset and opcode.
    unknown: Vec<(usize, u8)>,
    /// See [`ScanReport::summary_damage`].
    summary_damage: Option<String>,
}

impl<'f> Walker<'f> {
    fn new(log: &'f LogFile) -> Walker<'f> {
        Walker {
            log,
            pos: mcap::MAGIC.len(),
            in_summary: false,
            seen: Declared::default(),
            end: None,
            released: 0,
            salvage: false,
            lost: Vec::new(),
            indexing: None,
            promised: None,
            unknown: Vec::new(),
            summary_damage: None,
        }
    }

    /// Damage at `pos`: the end of an ordinary walk; a salvaging walk
    /// records the lost stretch up to `next` (or the next whole chunk, when
    /// `next` is not known) and goes on. `header` is the lost chunk's.
    fn damaged(&mut self, pos: usize, next: Option<usize>, reason: String, header: Option<&mcap::records::ChunkHeader>) -> bool {
        if !self.salvage {
            self.end = Some(ScanEnd::Truncated { offset: pos as u64, reason });
            return false;
        }
        let resume = next.or_else(|| self.next_whole_chunk(pos + 1));
        let end = resume.unwrap_or(self.log.bytes.len());
        let origin = self.seen.origin_ns.unwrap_or(0);
        self.lost.push(LostSpan {
            offset: pos as u64,
            bytes: (end - pos) as u64,
            reason,
            start_ns: header.map(|h| h.message_start_time.saturating_sub(origin)),
            end_ns: header.map(|h| h.message_end_time.saturating_sub(origin)),
            messages: BTreeMap::new(),
        });
        self.indexing = header.map(|_| self.lost.len() - 1);
        match resume {
            Some(at) => {
                self.pos = at;
                true
            }
            None => {
                self.end = Some(ScanEnd::Truncated { offset: pos as u64, reason: "no whole chunk follows the damage".to_owned() });
                false
            }
        }
    }

    /// The offset of the first chunk at or after `from` that reads whole
    /// (or of the data end), for a salvaging walk past a length it cannot
    /// trust.
    fn next_whole_chunk(&self, from: usize) -> Option<usize> {
        let buf: &[u8] = &self.log.bytes;
        let mut at = from;
        while at < buf.len() {
            let q = at + buf[at..].iter().position(|&b| b == 0x06 || b == 0x0f)?;
            at = q + 1;
            let Some((opcode, body)) = record_at(buf, q) else { continue };
            // Cheap tests first: a real chunk is followed by a record (or
            // the end), names a known compression and runs forward in time.
            let after = q + 9 + body.len();
            if buf.get(after).is_some_and(|&op| !defined_opcode(op)) {
                continue;
            }
            match mcap::read::parse_record(opcode, body) {
                Ok(Record::Chunk { header, data })
                    if ["", "zstd", "lz4"].contains(&header.compression.as_str())
                        && header.message_start_time <= header.message_end_time
                        && decompress_chunk(&header, &data).is_ok() =>
                {
                    return Some(q)
                }
                Ok(Record::DataEnd(_)) if body.len() == 4 => return Some(q),
                _ => {}
            }
        }
        None
    }

    fn report(self) -> ScanReport {
        let end = self.end.unwrap_or(ScanEnd::Unfinished { offset: self.pos as u64 });
        let match_start_utc_ns = self.seen.origin_ns.filter(|&t| t > 0);
        ScanReport {
            channels: self.seen.channels,
            match_start_utc_ns,
            metadata: self.seen.metadata,
            messages: self.seen.messages,
            end,
            file_len: self.log.bytes.len() as u64,
            lost: self.lost,
            summary_damage: self.summary_damage,
        }
    }

    fn peek(&self) -> Next {
        if self.end.is_some() || self.in_summary {
            return Next::End;
        }
        // In match time, as the buffer holds the messages.
        let origin = self.seen.origin_ns.unwrap_or(0);
        match record_at(&self.log.bytes, self.pos).map(|(opcode, body)| mcap::read::parse_record(opcode, body)) {
            Some(Ok(Record::Chunk { header, .. })) => Next::At(header.message_start_time.saturating_sub(origin)),
            Some(Ok(Record::Message { header, .. })) => Next::At(header.log_time.saturating_sub(origin)),
            Some(Ok(Record::DataEnd(_) | Record::Footer(_))) => Next::End,
            _ => Next::Unknown,
        }
    }

    /// How the walk ends at the footer at `pos` (the record after it at
    /// `next`): complete, or short of what the summary promised; a summary
    /// whose CRC fails is noted, and its count not trusted.
    fn end_at_footer(&mut self, buf: &[u8], pos: usize, next: usize, footer: &mcap::records::Footer) -> ScanEnd {
        self.summary_damage = summary_crc_error(buf, pos, footer);
        if self.summary_damage.is_some() {
            // Its message count is not to be trusted either.
            self.promised = None;
        }
        if buf[next..] != *mcap::MAGIC {
            ScanEnd::Truncated { offset: next as u64, reason: "the footer is not followed by the closing magic bytes".to_owned() }
        } else if let Some(promised) = self.promised.filter(|&p| p != self.seen.messages) {
            let unknown = if self.unknown.is_empty() {
                String::new()
            } else {
                let at: Vec<String> = self.unknown.iter().map(|(at, op)| format!("0x{op:02x} at byte {at}")).collect();
                format!(" (records of kinds the format does not define: {})", at.join(", "))
            };
            ScanEnd::Truncated {
                offset: next as u64,
                reason: format!("the summary promises {promised} messages but {} were read{unknown}", self.seen.messages),
            }
        } else {
            ScanEnd::Complete
        }
    }

    /// Read one top-level record (a chunk with all its records). `false`
    /// once the walk has ended; then [`Walker::report`] says how.
    fn step(&mut self, on_message: &mut impl FnMut(RawMessage<'_>) -> Result<(), LogError>) -> Result<bool, LogError> {
        if self.end.is_some() {
            return Ok(false);
        }
        let log = self.log;
        let buf: &'f [u8] = &log.bytes;
        let pos = self.pos;
        if pos == buf.len() {
            self.end = Some(ScanEnd::Unfinished { offset: pos as u64 });
            return Ok(false);
        }
        let Some((opcode, body)) = record_at(buf, pos) else {
            // A write cut short ends the file, unless a salvaging walk
            // finds whole chunks after it (then the length was damage).
            // Whole chunks after it mean the length was damage, even for a
            // walk that does not step over it: the file is not unfinished.
            match cut_short(buf, pos) {
                Ok(()) => match self.next_whole_chunk(pos + 1) {
                    None => {
                        self.end = Some(ScanEnd::Unfinished { offset: pos as u64 });
                        return Ok(false);
                    }
                    Some(at) => {
                        let reason = format!("a record's length runs past the end of the file, but a whole chunk follows at byte {at}: the length is damaged");
                        return Ok(self.damaged(pos, Some(at), reason, None));
                    }
                },
                Err(reason) => return Ok(self.damaged(pos, None, reason, None)),
            }
        };
        let next = pos + 9 + body.len();
        let record = match mcap::read::parse_record(opcode, body) {
            Ok(r) => r,
            Err(e) => return Ok(self.damaged(pos, Some(next), format!("record 0x{opcode:02x}: {e}"), None)),
        };
        if !matches!(record, Record::MessageIndex(_)) {
            self.indexing = None;
        }
        match record {
            Record::Footer(footer) => {
                self.end = Some(self.end_at_footer(buf, pos, next, &footer));
                return Ok(false);
            }
            Record::DataEnd(_) => self.in_summary = true,
            Record::Statistics(stats) if self.in_summary => self.promised = Some(stats.message_count),
            Record::MessageIndex(index) if !self.in_summary => {
                // A lost chunk's indexes say what it held.
                if let Some(span) = self.indexing.and_then(|i| self.lost.get_mut(i)) {
                    let topic = self.seen.channels.get(&index.channel_id).map_or_else(|| format!("channel id {}", index.channel_id), |c| c.topic.clone());
                    *span.messages.entry(topic).or_default() += index.records.len() as u64;
                }
            }
            Record::Chunk { header, data } if !self.in_summary => {
                let content = match decompress_chunk(&header, &data) {
                    Ok(c) => c,
                    Err(reason) => return Ok(self.damaged(pos, Some(next), reason, Some(&header))),
                };
                // Every record of the chunk is parsed before any is handed
                // out, so a chunk is read whole or lost whole.
                let mut records = Vec::new();
                let mut inner = 0;
                while inner < content.len() {
                    let Some((opcode, body)) = record_at(&content, inner) else {
                        return Ok(self.damaged(pos, Some(next), "a chunk ends in the middle of a record".to_owned(), Some(&header)));
                    };
                    inner += 9 + body.len();
                    match mcap::read::parse_record(opcode, body) {
                        Ok(r) => records.push(r),
                        Err(e) => return Ok(self.damaged(pos, Some(next), format!("record 0x{opcode:02x} in a chunk: {e}"), Some(&header))),
                    }
                }
                for record in records {
                    if let Visited::Damaged(reason) = self.seen.visit(record, on_message)? {
                        return Ok(self.damaged(pos, Some(next), reason, Some(&header)));
                    }
                }
            }
            Record::Unknown { opcode, data } if !self.in_summary => {
                // The format lets a reader skip kinds it does not know; the
                // summary's count tells whether messages went with them.
                self.unknown.push((pos, opcode));
                if self.salvage {
                    self.lost.push(LostSpan {
                        offset: pos as u64,
                        bytes: 9 + data.len() as u64,
                        reason: format!("a record of a kind the format does not define (opcode 0x{opcode:02x})"),
                        start_ns: None,
                        end_ns: None,
                        messages: BTreeMap::new(),
                    });
                }
            }
            other if !self.in_summary => {
                if let Visited::Damaged(reason) = self.seen.visit(other, on_message)? {
                    return Ok(self.damaged(pos, Some(next), reason, None));
                }
            }
            _ => {}
        }
        self.pos = next;
        self.release();
        Ok(true)
    }

    /// Hand the pages already read back to the kernel, so a walk over a
    /// large mapped file keeps a few chunks resident, not the whole file.
    fn release(&mut self) {
        const STEP: usize = 16 << 20;
        if let Bytes::Mapped(map) = &self.log.bytes
            && self.pos >= self.released + STEP
        {
            let upto = self.pos & !4095;
            // SAFETY: the map is read-only and private to this LogFile; the
            // released pages lie before the read position, and no borrow of
            // them outlives the record they belonged to (messages are decoded
            // into owned values). A page touched again is read from the file.
            let _ = unsafe { map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, self.released, upto - self.released) };
            self.released = upto;
        }
    }
}

/// The decoded messages of a log in log-time order; see [`LogFile::stream`].
pub struct MessageStream<'f> {
    log: &'f LogFile,
    filter: &'f Filter,
    walker: Walker<'f>,
    /// Decoded messages not yet handed out, by (log time, file order).
    buffer: BTreeMap<(u64, u64), LoggedMsg>,
    sequence: u64,
    checked: BTreeSet<u16>,
    last_ns: u64,
    failed: bool,
}

impl MessageStream<'_> {
    /// How the walk ended (read to the end first), and what the file
    /// declared.
    pub fn finish(mut self) -> Result<ScanReport, LogError> {
        while self.walker.step(&mut |_| Ok(()))? {}
        Ok(self.walker.report())
    }

    /// The metadata records that come before the first message this stream
    /// hands out. Every log mi20 writes describes itself there; a log whose
    /// description comes later may still have it in its summary
    /// ([`LogFile::summary_metadata`]).
    pub fn leading_metadata(&mut self) -> Result<&BTreeMap<String, BTreeMap<String, String>>, LogError> {
        while self.buffer.is_empty() && self.fill()? {}
        Ok(&self.walker.seen.metadata)
    }

    /// Read the next record into the buffer.
    fn fill(&mut self) -> Result<bool, LogError> {
        let (log, filter) = (self.log, self.filter);
        let (buffer, sequence, checked) = (&mut self.buffer, &mut self.sequence, &mut self.checked);
        self.walker.step(&mut |raw: RawMessage<'_>| {
            if let Some(m) = log.keep(&raw, filter, checked)? {
                buffer.insert((m.log_time_ns, *sequence), m);
                *sequence += 1;
            }
            Ok(())
        })
    }
}

impl Iterator for MessageStream<'_> {
    type Item = Result<LoggedMsg, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            if let Some((&(t, _), _)) = self.buffer.first_key_value() {
                let safe = match self.walker.peek() {
                    Next::At(next_ns) => t <= next_ns,
                    Next::End => true,
                    Next::Unknown => false,
                };
                if safe {
                    let (_, m) = self.buffer.pop_first()?;
                    if m.log_time_ns < self.last_ns {
                        self.failed = true;
                        return Some(Err(LogError::TimeOrder { path: self.log.path.clone(), topic: m.channel, log_time_s: m.log_time_ns as f64 * 1e-9 }));
                    }
                    self.last_ns = m.log_time_ns;
                    return Some(Ok(m));
                }
            }
            match self.fill() {
                Ok(true) => {}
                Ok(false) if self.buffer.is_empty() => return None,
                Ok(false) => {}
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

/// What a scan has learnt so far: schemas, channels (and those still
/// waiting for their schema), metadata, and the messages handed out.
#[derive(Default)]
struct Declared {
    schemas: BTreeMap<u16, Schema>,
    channels: BTreeMap<u16, ChannelInfo>,
    pending: Vec<mcap::records::Channel>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    messages: u64,
    /// What the log times count from, once known: the match start of the
    /// `mi20` metadata, else fixed by the first message ([`super::time::origin_of_first`]).
    origin_ns: Option<u64>,
}

/// What one record did to the walk.
#[must_use]
enum Visited {
    /// Taken in.
    Read,
    /// The file is damaged here, for this reason.
    Damaged(String),
}

impl Declared {
    /// Handle one record: read, or the place the file is damaged; `Err` is
    /// an error of the message callback.
    fn visit(&mut self, record: Record<'_>, on_message: &mut impl FnMut(RawMessage<'_>) -> Result<(), LogError>) -> Result<Visited, LogError> {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    Schema { name: header.name, encoding: header.encoding, data: std::sync::Arc::new(data.into_owned()) },
                );
                // A channel may arrive before its schema only in broken files;
                // resolve any that were waiting.
                for channel in std::mem::take(&mut self.pending) {
                    self.add_channel(channel);
                }
            }
            Record::Channel(channel) => self.add_channel(channel),
            Record::Metadata(m) => {
                if m.name == super::METADATA_NAME && self.origin_ns.is_none() {
                    match super::time::match_start_of(&m.metadata) {
                        Ok(start) => self.origin_ns = start,
                        Err(reason) => return Ok(Visited::Damaged(reason)),
                    }
                }
                self.metadata.insert(m.name, m.metadata);
            }
            Record::Message { header, data } => {
                let Some(channel) = self.channels.get(&header.channel_id) else {
                    return Ok(Visited::Damaged(format!("message refers to unknown channel id {}", header.channel_id)));
                };
                self.messages += 1;
                let origin_ns = *self.origin_ns.get_or_insert(super::time::origin_of_first(header.log_time));
                on_message(RawMessage {
                    channel,
                    sequence: header.sequence,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    origin_ns,
                    data: &data,
                })?;
            }
            _ => {}
        }
        Ok(Visited::Read)
    }

    fn add_channel(&mut self, channel: mcap::records::Channel) {
        let (schema_name, schema_encoding, schema_data) = if channel.schema_id == 0 {
            (String::new(), String::new(), Default::default())
        } else if let Some(s) = self.schemas.get(&channel.schema_id) {
            (s.name.clone(), s.encoding.clone(), s.data.clone())
        } else {
            self.pending.push(channel);
            return;
        };
        self.channels.insert(
            channel.id,
            ChannelInfo {
                id: channel.id,
                topic: channel.topic,
                message_encoding: channel.message_encoding,
                schema_name,
                schema_encoding,
                schema_data,
            },
        );
    }
}

/// Largest uncompressed chunk the reader accepts: 256 MiB, 64 times the
/// chunks mi20 writes, and room for a chunk that holds one large image.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Largest ratio of a chunk's uncompressed to its compressed size. Real
/// chunks (protobuf messages, JPEG frames) compress at most tens of times;
/// a chunk of zeros that claims a gigabyte from a few kilobytes is a bomb.
pub const MAX_COMPRESSION_RATIO: u64 = 1024;

/// Decompress a chunk and check it against its header. Every size is
/// checked before anything is allocated, and the output grows with what the
/// data really holds, never by what a damaged length field claims.
fn decompress_chunk<'a>(header: &mcap::records::ChunkHeader, data: &'a [u8]) -> Result<Cow<'a, [u8]>, String> {
    let claimed = header.uncompressed_size;
    if claimed > MAX_CHUNK_BYTES {
        return Err(format!("a chunk claims {claimed} bytes uncompressed, more than the {MAX_CHUNK_BYTES} mi20 accepts"));
    }
    let compressed = data.len() as u64;
    if header.compression.is_empty() && claimed != compressed {
        return Err(format!("an uncompressed chunk holds {compressed} bytes, its header says {claimed}"));
    }
    if claimed > compressed.saturating_mul(MAX_COMPRESSION_RATIO).max(64 << 10) {
        return Err(format!(
            "a chunk claims {claimed} bytes uncompressed from {compressed} compressed, a ratio over the {MAX_COMPRESSION_RATIO} mi20 accepts"
        ));
    }
    let size = claimed as usize;
    // Read at most one byte more than claimed, to tell "too long" apart.
    let inflate = |reader: &mut dyn std::io::Read, what: &str| -> Result<Vec<u8>, String> {
        // Reserve for a chunk of the size mi20 writes at most; grow past it
        // only as the data really holds more.
        let mut out = Vec::with_capacity(size.min(8 << 20));
        reader.take(claimed + 1).read_to_end(&mut out).map_err(|e| format!("a{what} chunk does not decompress: {e}"))?;
        Ok(out)
    };
    let content: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            let mut decoder = zstd::stream::read::Decoder::with_buffer(data).map_err(|e| format!("a zstd chunk does not decompress: {e}"))?;
            // A streaming writer's window may exceed a small chunk (8 MiB
            // covers zstd's levels up to 19), but never needs to exceed both
            // that and the content: a damaged frame header cannot make the
            // decoder allocate more.
            let window_log = ((claimed.max(1 << 10) - 1).ilog2() + 1).max(23);
            decoder.window_log_max(window_log).map_err(|e| format!("a zstd chunk does not decompress: {e}"))?;
            Cow::Owned(inflate(&mut decoder, " zstd")?)
        }
        "lz4" => Cow::Owned(inflate(&mut lz4_flex::frame::FrameDecoder::new(data), "n lz4")?),
        other => return Err(format!("chunk compression {other:?} is not supported (mi20 reads zstd, lz4 and none)")),
    };
    if content.len() != size {
        return Err(format!("a chunk holds {} bytes uncompressed, its header says {size}", content.len()));
    }
    if header.uncompressed_crc != 0 {
        let computed = crc32fast::hash(&content);
        if computed != header.uncompressed_crc {
            return Err(format!(
                "a chunk's CRC is {computed:08x}, its header says {:08x}",
                header.uncompressed_crc
            ));
        }
    }
    Ok(content)
}

/// Whether `opcode` is one of the record kinds the MCAP format defines.
fn defined_opcode(opcode: u8) -> bool {
    (0x01..=0x0f).contains(&opcode)
}

/// Why the record at `pos` is not whole: `Ok` when it is a record the
/// file ends inside (a writer stopped mid-write: a known opcode whose
/// length runs past the end, or a chunk still marked as being written),
/// else what makes it no record at all.
fn cut_short(buf: &[u8], pos: usize) -> Result<(), String> {
    let opcode = buf[pos];
    if !defined_opcode(opcode) {
        return Err(format!("no MCAP record starts here (opcode 0x{opcode:02x} is not one the format defines)"));
    }
    let Some(len_bytes) = buf.get(pos + 1..pos + 9) else { return Ok(()) };
    let len = u64::from_le_bytes(len_bytes.try_into().unwrap_or_default());
    // The mcap writer marks a chunk it is still writing with a length of
    // all ones, and fills the length in when it closes the chunk.
    if len > 1 << 40 && len != u64::MAX {
        return Err(format!("a record (opcode 0x{opcode:02x}) claims {len} bytes, which no writer writes"));
    }
    Ok(())
}

/// The opcode and body of the record starting at `pos`, if it is whole.
fn record_at(buf: &[u8], pos: usize) -> Option<(u8, &[u8])> {
    let opcode = *buf.get(pos)?;
    let len_bytes: [u8; 8] = buf.get(pos + 1..pos + 9)?.try_into().ok()?;
    let len = usize::try_from(u64::from_le_bytes(len_bytes)).ok()?;
    let start = pos + 9;
    let body = buf.get(start..start.checked_add(len)?)?;
    // Opcode 0 is reserved by the format: a run of zero bytes is a tail the
    // writer never filled in.
    if opcode == 0 {
        return None;
    }
    Some((opcode, body))
}
