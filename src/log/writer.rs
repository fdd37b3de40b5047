//! The log writer: one chunked, zstd-compressed MCAP channel per topic, with a
//! metadata record describing the recording.
//!
//! Crash safety: a chunk is closed and flushed to the operating system at
//! least once per `max_chunk_duration_ns` of log time (one second by
//! default), so a writer killed with SIGKILL loses at most that much. Drop or
//! [`LogWriter::finish`] writes the summary section.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use super::LogError;
use crate::msg::{schema_data, Msg, Topic, PROTOBUF_ENCODING};

/// Name of the metadata record that describes a recording.
pub const METADATA_NAME: &str = "mi20";

/// What a recording was made with. Written as the `mi20` metadata record.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordingMeta {
    /// Extra entries (for example `mode`, `vision`, `open_loop`).
    pub entries: BTreeMap<String, String>,
}

impl RecordingMeta {
    /// Metadata with the tool, its version and the command line.
    pub fn new(command_line: &str) -> Self {
        let mut entries = BTreeMap::new();
        entries.insert("tool".to_owned(), "mi20".to_owned());
        entries.insert("tool_version".to_owned(), env!("CARGO_PKG_VERSION").to_owned());
        entries.insert("command_line".to_owned(), command_line.to_owned());
        RecordingMeta { entries }
    }

    /// Add or replace one entry.
    pub fn with(mut self, key: &str, value: impl Into<String>) -> Self {
        self.entries.insert(key.to_owned(), value.into());
        self
    }
}

/// Knobs of the writer.
#[derive(Clone, Copy, Debug)]
pub struct WriterOptions {
    /// Close a chunk once it holds this many uncompressed bytes.
    pub chunk_size_bytes: u64,
    /// Close a chunk at least this often, in log time.
    pub max_chunk_duration_ns: u64,
    /// zstd level 6. Level 1 was chosen when JPEG frames, which zstd
    /// cannot shrink, were most of a log; with H.264 frames the rest is,
    /// and level 6 makes a 20 s match's log 5 % smaller (3.60 to about 3.40
    /// MB, seed 21) for 4 ms of one core a second of play (docs/measured.md).
    pub zstd_level: u32,
    /// zstd worker threads; 0 compresses on the writing thread. The mcap
    /// crate's default is one per CPU, but a match already keeps two cores
    /// busy (the world thread and the pipeline), and two more threads
    /// contending for them made the headless 10-minute match slower
    /// (`benches/sim.rs`: 2.20 s on the writing thread, 2.54 s with one
    /// worker).
    pub zstd_threads: u32,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions { chunk_size_bytes: 4 << 20, max_chunk_duration_ns: 1_000_000_000, zstd_level: 6, zstd_threads: 0 }
    }
}

/// Writes typed messages to an MCAP file.
pub struct LogWriter<W: Write + Seek> {
    path: PathBuf,
    writer: mcap::Writer<W>,
    options: WriterOptions,
    /// channel name -> channel id
    channels: BTreeMap<String, u16>,
    /// The sequence number of each channel's last message, by channel id.
    sequences: Vec<u32>,
    /// The channel ids of `write_on`'s prefixes and topics, so that a
    /// message finds its channel without its name and schema name being
    /// built anew (that was 1.4 % of the headless match's pipeline thread,
    /// counted with callgrind).
    topic_channels: Vec<(String, BTreeMap<Topic, u16>)>,
    /// schema name -> schema id
    schemas: BTreeMap<String, u16>,
    chunk_started_ns: Option<u64>,
    messages_written: u64,
    /// Added to every log time given: the match start of a live or
    /// imported log ([`super::time`]), 0 for a simulated one.
    origin_ns: u64,
}

impl LogWriter<BufWriter<File>> {
    /// Create `path` (overwriting it) and write the metadata record.
    pub fn create(path: &Path, meta: &RecordingMeta, options: WriterOptions) -> Result<Self, LogError> {
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .map_err(|source| LogError::Open { path: path.to_owned(), source })?;
        }
        let file = File::create(path).map_err(|source| LogError::Open { path: path.to_owned(), source })?;
        LogWriter::new(path, BufWriter::with_capacity(1 << 20, file), meta, options)
    }
}

impl<W: Write + Seek> LogWriter<W> {
    /// Start a log on `w`. `path` only names the log in errors. The log
    /// times given to the writer count from the match start; when `meta`
    /// states one ([`super::MATCH_START_KEY`]), the file holds them as UTC.
    pub fn new(path: &Path, w: W, meta: &RecordingMeta, options: WriterOptions) -> Result<Self, LogError> {
        let origin_ns = super::time::match_start_of(&meta.entries)
            .map_err(|reason| LogError::Metadata { path: path.to_owned(), reason })?
            .unwrap_or(0);
        let err = |source| LogError::Write { path: path.to_owned(), source };
        let mut writer = WriteOptions::new()
            .profile("")
            .library(format!("mi20 {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .compression_level(options.zstd_level)
            .chunk_size(Some(options.chunk_size_bytes))
            .compression_threads(options.zstd_threads)
            .create(w)
            .map_err(err)?;
        writer
            .write_metadata(&Metadata { name: METADATA_NAME.to_owned(), metadata: meta.entries.clone() })
            .map_err(err)?;
        // Make the header and metadata durable at once, so even a writer
        // killed before its first chunk leaves a file that says what it was.
        writer.flush().map_err(err)?;
        Ok(LogWriter {
            path: path.to_owned(),
            writer,
            options,
            channels: BTreeMap::new(),
            sequences: Vec::new(),
            topic_channels: Vec::new(),
            schemas: BTreeMap::new(),
            chunk_started_ns: None,
            messages_written: 0,
            origin_ns,
        })
    }

    fn err(&self) -> impl Fn(mcap::McapError) -> LogError + '_ {
        |source| LogError::Write { path: self.path.clone(), source }
    }

    fn channel_id(&mut self, channel: &str, schema_name: &str) -> Result<u16, LogError> {
        if let Some(&id) = self.channels.get(channel) {
            return Ok(id);
        }
        let schema_id = match self.schemas.get(schema_name) {
            Some(id) => *id,
            None => {
                let data = schema_data(schema_name).map_err(|e| LogError::Schema {
                    path: self.path.clone(),
                    reason: e.to_string(),
                })?;
                let id = self
                    .writer
                    .add_schema(schema_name, PROTOBUF_ENCODING, &data)
                    .map_err(|source| LogError::Write { path: self.path.clone(), source })?;
                self.schemas.insert(schema_name.to_owned(), id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema_id, channel, PROTOBUF_ENCODING, &BTreeMap::new())
            .map_err(|source| LogError::Write { path: self.path.clone(), source })?;
        self.add_known(channel, id);
        Ok(id)
    }

    fn add_known(&mut self, channel: &str, id: u16) {
        self.channels.insert(channel.to_owned(), id);
        if self.sequences.len() <= usize::from(id) {
            self.sequences.resize(usize::from(id) + 1, 0);
        }
    }

    /// Write `msg` on its own topic.
    pub fn write(&mut self, log_time_ns: u64, msg: &Msg) -> Result<(), LogError> {
        self.write_on("", log_time_ns, msg)
    }

    /// Write `msg` on its topic under `prefix` (for example `/replay`).
    pub fn write_on(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), LogError> {
        let topic = msg.topic();
        let log_time_ns = log_time_ns.saturating_add(self.origin_ns);
        self.close_chunk_if_old(log_time_ns)?;
        let known = self.topic_channels.iter().find(|(p, _)| p == prefix).and_then(|(_, ids)| ids.get(&topic)).copied();
        let channel_id = match known {
            Some(id) => id,
            None => {
                let id = self.channel_id(&format!("{prefix}{}", topic.name()), &msg.schema_name())?;
                match self.topic_channels.iter_mut().find(|(p, _)| p == prefix) {
                    Some((_, ids)) => {
                        ids.insert(topic, id);
                    }
                    None => self.topic_channels.push((prefix.to_owned(), BTreeMap::from([(topic, id)]))),
                }
                id
            }
        };
        self.write_message(channel_id, log_time_ns, &msg.encode())
    }

    /// Write already-encoded bytes of schema `schema_name` on `channel`.
    pub fn write_encoded(
        &mut self,
        channel: &str,
        schema_name: &str,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        let log_time_ns = log_time_ns.saturating_add(self.origin_ns);
        self.close_chunk_if_old(log_time_ns)?;
        let channel_id = self.channel_id(channel, schema_name)?;
        self.write_message(channel_id, log_time_ns, data)
    }

    /// Write `data` on a channel already added, at a log time that already
    /// includes the origin, in a chunk already checked for age.
    fn write_message(&mut self, channel_id: u16, log_time_ns: u64, data: &[u8]) -> Result<(), LogError> {
        // Sequence numbers start at 1 on each channel.
        let sequence = match self.sequences.get_mut(usize::from(channel_id)) {
            Some(seq) => {
                *seq += 1;
                *seq
            }
            None => 0,
        };
        let header = MessageHeader { channel_id, sequence, log_time: log_time_ns, publish_time: log_time_ns };
        // The path is cloned only on failure, not for every message.
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| LogError::Write { path: self.path.clone(), source })?;
        self.chunk_started_ns.get_or_insert(log_time_ns);
        self.messages_written += 1;
        Ok(())
    }

    /// Copy a message of a channel another program wrote (see
    /// [`super::ForeignMsg`]) with its own schema, encodings and file
    /// times, as it was: the writer's log shares the match start of the log
    /// it came from.
    pub fn write_foreign(&mut self, m: &super::ForeignMsg) -> Result<(), LogError> {
        self.close_chunk_if_old(m.log_time_ns)?;
        let channel_id = match self.channels.get(&m.channel.topic) {
            Some(&id) => id,
            None => {
                let err = |source| LogError::Write { path: self.path.clone(), source };
                let key = format!("{}\u{0}{}", m.channel.schema_name, m.channel.schema_encoding);
                let schema_id = match self.schemas.get(&key) {
                    Some(id) => *id,
                    None if m.channel.schema_name.is_empty() && m.channel.schema_data.is_empty() => 0,
                    None => {
                        let id = self.writer.add_schema(&m.channel.schema_name, &m.channel.schema_encoding, &m.channel.schema_data).map_err(err)?;
                        self.schemas.insert(key, id);
                        id
                    }
                };
                let id = self.writer.add_channel(schema_id, &m.channel.topic, &m.channel.message_encoding, &BTreeMap::new()).map_err(err)?;
                self.add_known(&m.channel.topic, id);
                id
            }
        };
        let header = MessageHeader { channel_id, sequence: m.sequence, log_time: m.log_time_ns, publish_time: m.publish_time_ns };
        self.writer.write_to_known_channel(&header, &m.data).map_err(|source| LogError::Write { path: self.path.clone(), source })?;
        self.chunk_started_ns.get_or_insert(m.log_time_ns);
        self.messages_written += 1;
        Ok(())
    }

    fn close_chunk_if_old(&mut self, log_time_ns: u64) -> Result<(), LogError> {
        if let Some(started) = self.chunk_started_ns
            && log_time_ns.saturating_sub(started) >= self.options.max_chunk_duration_ns
        {
            self.flush()?;
        }
        Ok(())
    }

    /// Close the current chunk and hand everything written so far to the
    /// operating system.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.writer.flush().map_err(self.err())?;
        self.chunk_started_ns = None;
        Ok(())
    }

    /// Messages written so far.
    pub fn messages_written(&self) -> u64 {
        self.messages_written
    }

    /// Write the summary section and finish the file.
    pub fn finish(mut self) -> Result<W, LogError> {
        self.writer.finish().map_err(self.err())?;
        let mut inner = self.writer.into_inner();
        inner.flush().map_err(|e| LogError::Write { path: self.path.clone(), source: e.into() })?;
        Ok(inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::{Filter, LogFile, MATCH_START_KEY};
    use crate::msg::v1::CameraFrame;

    fn frame(n: u64) -> Msg {
        Msg::CameraFrame(CameraFrame { header: crate::msg::header(n, n * 30_000_000), width_px: 640, height_px: 480, ..Default::default() })
    }

    fn log_with(meta: &RecordingMeta) -> Result<Vec<u8>, LogError> {
        let mut w = LogWriter::new(Path::new("t.mcap"), std::io::Cursor::new(Vec::new()), meta, WriterOptions::default())?;
        for n in 0..3 {
            w.write(n * 30_000_000, &frame(n))?;
        }
        Ok(w.finish()?.into_inner())
    }

    #[test]
    fn a_stated_match_start_puts_utc_in_the_file_and_readers_count_from_it() {
        let start = 1_797_434_027_123_000_000u64;
        let bytes = log_with(&RecordingMeta::new("test").with(MATCH_START_KEY, start.to_string())).unwrap();
        let log = LogFile::from_bytes(Path::new("t.mcap"), bytes).unwrap();
        let mut file_times = Vec::new();
        let report = log
            .scan(|raw| {
                file_times.push(raw.log_time_ns);
                Ok(())
            })
            .unwrap();
        assert_eq!(report.match_start_utc_ns, Some(start));
        assert_eq!(file_times, [start, start + 30_000_000, start + 60_000_000]);
        let read: Vec<u64> = log.read_complete(&Filter::default()).unwrap().iter().map(|m| m.log_time_ns).collect();
        assert_eq!(read, [0, 30_000_000, 60_000_000]);
        assert_eq!(log.summary_message_end_ns(), Some(60_000_000));
        // A simulated log states none and counts from 0 in the file too.
        let log = LogFile::from_bytes(Path::new("s.mcap"), log_with(&RecordingMeta::new("test")).unwrap()).unwrap();
        let mut latest = 0;
        let report = log
            .scan(|raw| {
                latest = latest.max(raw.log_time_ns);
                Ok(())
            })
            .unwrap();
        assert_eq!((report.match_start_utc_ns, latest), (None, 60_000_000));
    }

    #[test]
    fn each_channel_counts_its_own_messages_whichever_way_they_are_written() {
        let mut w = LogWriter::new(Path::new("t.mcap"), std::io::Cursor::new(Vec::new()), &RecordingMeta::new("test"), WriterOptions::default()).unwrap();
        for n in 0..3 {
            w.write_on("", n * 30_000_000, &frame(n)).unwrap();
            w.write_on("/replay", n * 30_000_000, &frame(n)).unwrap();
        }
        // Bytes already encoded, on the channel `write_on` made.
        w.write_encoded("/camera/frame", "mi20.v1.CameraFrame", 90_000_000, &frame(3).encode()).unwrap();
        let bytes = w.finish().unwrap().into_inner();
        let written: Vec<(String, u32, String)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .map(|m| (m.channel.topic.clone(), m.sequence, m.channel.schema.as_ref().map_or(String::new(), |s| s.name.clone())))
            .collect();
        let on = |topic: &str| written.iter().filter(|(t, _, _)| t == topic).map(|(_, seq, _)| *seq).collect::<Vec<_>>();
        assert_eq!(on("/camera/frame"), [1, 2, 3, 4]);
        assert_eq!(on("/replay/camera/frame"), [1, 2, 3]);
        assert!(written.iter().all(|(_, _, schema)| schema == "mi20.v1.CameraFrame"), "{written:?}");
    }

    #[test]
    fn a_match_start_that_is_no_time_is_refused_by_name() {
        let e = log_with(&RecordingMeta::new("test").with(MATCH_START_KEY, "soon")).unwrap_err().to_string();
        assert!(e.contains("t.mcap: metadata:") && e.contains(MATCH_START_KEY) && e.contains("\"soon\""), "{e}");
    }
}
