//! The walk over a file's bytes, one top-level record a step, and the
//! stream of decoded messages in log-time order it feeds. The walker
//! holds the bytes alone, not the file.

use super::*;

/// Where the next record stands, seen without decoding it.
pub(super) enum Next {
    /// A chunk or a message whose earliest log time is this.
    At(u64),
    /// Another kind of record: its times are unknown until it is read.
    Unknown,
    /// No more messages: the data section ended, or the file did.
    End,
}

/// A walk over a file's records, one top-level record per step.
pub(super) struct Walker<'f> {
    /// The file's bytes; the walker knows nothing else of the file.
    pub(super) bytes: &'f Bytes,
    pub(super) pos: usize,
    pub(super) in_summary: bool,
    pub(super) seen: Declared,
    pub(super) end: Option<ScanEnd>,
    /// Bytes before this offset have been handed back to the kernel.
    pub(super) released: usize,
    /// Step over damage instead of ending ([`LogFile::salvage`]).
    pub(super) salvage: bool,
    pub(super) lost: Vec<LostSpan>,
    /// The lost chunk whose message indexes follow it.
    pub(super) indexing: Option<usize>,
    /// The message count the summary's statistics state.
    pub(super) promised: Option<u64>,
    /// Records of kinds the format does not define, by offset and opcode.
    pub(super) unknown: Vec<(usize, u8)>,
    /// See [`ScanReport::summary_damage`].
    pub(super) summary_damage: Option<String>,
    /// The CRC of the data section's bytes so far, for the check its end
    /// record states; `None` once the walk has stepped over damage.
    pub(super) data_crc: Option<crc32fast::Hasher>,
    /// See [`ScanReport::data_damage`].
    pub(super) data_damage: Option<String>,
    /// The chunk just read, for the message indexes after it.
    pub(super) chunk_index: Option<IndexCheck>,
}

/// What the message indexes after a chunk must say: the chunk's messages
/// by (channel id, offset in the chunk) with their log times.
pub(super) struct IndexCheck {
    chunk_at: usize,
    messages: BTreeMap<(u16, u64), u64>,
    /// Index entries read so far, and whether any index followed.
    indexed: usize,
    any_index: bool,
}

impl<'f> Walker<'f> {
    pub(super) fn new(bytes: &'f Bytes) -> Walker<'f> {
        Walker {
            bytes,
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
            data_crc: Some({
                let mut h = crc32fast::Hasher::new();
                h.update(mcap::MAGIC);
                h
            }),
            data_damage: None,
            chunk_index: None,
        }
    }

    /// Damage at `pos`: the end of an ordinary walk; a salvaging walk
    /// records the lost stretch up to `next` (or the next whole chunk, when
    /// `next` is not known) and goes on. `header` is the lost chunk's.
    pub(super) fn damaged(&mut self, pos: usize, next: Option<usize>, reason: String, header: Option<&mcap::records::ChunkHeader>) -> bool {
        // The damage is said; the data section's CRC and the lost chunk's
        // indexes can only agree with it.
        self.data_crc = None;
        self.chunk_index = None;
        if !self.salvage {
            self.end = Some(ScanEnd::Truncated { offset: pos as u64, reason });
            return false;
        }
        let resume = next.or_else(|| self.next_whole_chunk(pos + 1));
        let end = resume.unwrap_or(self.bytes.len());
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
    pub(super) fn next_whole_chunk(&self, from: usize) -> Option<usize> {
        let buf: &[u8] = self.bytes;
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

    pub(super) fn report(self) -> ScanReport {
        let end = self.end.unwrap_or(ScanEnd::Unfinished { offset: self.pos as u64 });
        let match_start_utc_ns = self.seen.origin_ns.filter(|&t| t > 0);
        ScanReport {
            channels: self.seen.channels,
            match_start_utc_ns,
            metadata: self.seen.metadata,
            messages: self.seen.messages,
            end,
            file_len: self.bytes.len() as u64,
            lost: self.lost,
            summary_damage: self.summary_damage,
            data_damage: self.data_damage.or_else(|| {
                let at: Vec<String> = self.unknown.iter().map(|(at, op)| format!("0x{op:02x} at byte {at}")).collect();
                (!at.is_empty()).then(|| format!("records of kinds the MCAP format does not define were skipped ({})", at.join(", ")))
            }),
        }
    }

    pub(super) fn peek(&self) -> Next {
        if self.end.is_some() || self.in_summary {
            return Next::End;
        }
        // In match time, as the buffer holds the messages.
        let origin = self.seen.origin_ns.unwrap_or(0);
        match record_at(self.bytes, self.pos).map(|(opcode, body)| mcap::read::parse_record(opcode, body)) {
            Some(Ok(Record::Chunk { header, .. })) => Next::At(header.message_start_time.saturating_sub(origin)),
            Some(Ok(Record::Message { header, .. })) => Next::At(header.log_time.saturating_sub(origin)),
            Some(Ok(Record::DataEnd(_) | Record::Footer(_))) => Next::End,
            _ => Next::Unknown,
        }
    }

    /// How the walk ends at the footer at `pos` (the record after it at
    /// `next`): complete, or short of what the summary promised; a summary
    /// whose CRC fails is noted, and its count not trusted.
    pub(super) fn end_at_footer(&mut self, buf: &[u8], pos: usize, next: usize, footer: &mcap::records::Footer) -> ScanEnd {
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
    pub(super) fn step(&mut self, on_message: &mut impl FnMut(RawMessage<'_>) -> Result<(), LogError>) -> Result<bool, LogError> {
        if self.end.is_some() {
            return Ok(false);
        }
        let buf: &'f [u8] = self.bytes;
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
            self.close_index_check();
        }
        match record {
            Record::Footer(footer) => {
                self.end = Some(self.end_at_footer(buf, pos, next, &footer));
                return Ok(false);
            }
            Record::DataEnd(end) => {
                self.check_data_crc(end.data_section_crc);
                self.in_summary = true;
            }
            Record::Statistics(stats) if self.in_summary => self.promised = Some(stats.message_count),
            Record::MessageIndex(index) if !self.in_summary => {
                // A lost chunk's indexes say what it held.
                if let Some(span) = self.indexing.and_then(|i| self.lost.get_mut(i)) {
                    let topic = self.seen.channels.get(&index.channel_id).map_or_else(|| format!("channel id {}", index.channel_id), |c| c.topic.clone());
                    *span.messages.entry(topic).or_default() += index.records.len() as u64;
                }
                self.check_index(&index);
            }
            Record::Chunk { header, data } if !self.in_summary => {
                if let Some(end) = self.read_chunk(pos, next, &header, &data, on_message)? {
                    return Ok(end);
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
        if let Some(crc) = &mut self.data_crc {
            crc.update(&buf[pos..next]);
        }
        self.pos = next;
        self.release();
        Ok(true)
    }

    /// Read the chunk at `pos` (the record after it at `next`) whole, and
    /// hand out its messages; `Some` with what [`Walker::step`] returns when
    /// it is lost.
    fn read_chunk(
        &mut self,
        pos: usize,
        next: usize,
        header: &mcap::records::ChunkHeader,
        data: &[u8],
        on_message: &mut impl FnMut(RawMessage<'_>) -> Result<(), LogError>,
    ) -> Result<Option<bool>, LogError> {
        let content = match decompress_chunk(header, data) {
            Ok(c) => c,
            Err(reason) => return Ok(Some(self.damaged(pos, Some(next), reason, Some(header)))),
        };
        if matches!(content, Cow::Owned(_)) {
            // Its records are read from the decompressed copy: the
            // compressed bytes are not needed again.
            self.release_before(next);
        }
        // Every record of the chunk is parsed before any is handed
        // out, so a chunk is read whole or lost whole.
        let mut records = Vec::new();
        let mut inner = 0;
        while inner < content.len() {
            let Some((opcode, body)) = record_at(&content, inner) else {
                return Ok(Some(self.damaged(pos, Some(next), "a chunk ends in the middle of a record".to_owned(), Some(header))));
            };
            let at = inner as u64;
            inner += 9 + body.len();
            match mcap::read::parse_record(opcode, body) {
                Ok(r) => records.push((at, r)),
                Err(e) => return Ok(Some(self.damaged(pos, Some(next), format!("record 0x{opcode:02x} in a chunk: {e}"), Some(header)))),
            }
        }
        self.expect_index(pos, header, &records);
        for (_, record) in records {
            if let Visited::Damaged(reason) = self.seen.visit(record, on_message)? {
                return Ok(Some(self.damaged(pos, Some(next), reason, Some(header))));
            }
        }
        Ok(None)
    }

    /// Damage where every record read whole: the first reason is kept.
    fn note_outside_damage(&mut self, reason: String) {
        self.data_damage.get_or_insert(reason);
    }

    /// The chunk at `pos` read whole: its header's times must be its
    /// messages', and the message indexes after it must list them.
    fn expect_index(&mut self, pos: usize, header: &mcap::records::ChunkHeader, records: &[(u64, Record<'_>)]) {
        let messages: BTreeMap<(u16, u64), u64> = records
            .iter()
            .filter_map(|(at, r)| match r {
                Record::Message { header, .. } => Some(((header.channel_id, *at), header.log_time)),
                _ => None,
            })
            .collect();
        if let (Some(first), Some(last)) = (messages.values().min(), messages.values().max())
            && (*first, *last) != (header.message_start_time, header.message_end_time)
        {
            self.note_outside_damage(format!(
                "the chunk at byte {pos} says its messages span log times {} to {}, they span {first} to {last}",
                header.message_start_time, header.message_end_time
            ));
        }
        self.chunk_index = Some(IndexCheck { chunk_at: pos, messages, indexed: 0, any_index: false });
    }

    /// One message index after the chunk: every entry a message of it.
    fn check_index(&mut self, index: &mcap::records::MessageIndex) {
        let Some(check) = &mut self.chunk_index else { return };
        check.any_index = true;
        check.indexed += index.records.len();
        let wrong = index.records.iter().find(|e| check.messages.get(&(index.channel_id, e.offset)) != Some(&e.log_time));
        if let Some(e) = wrong {
            let reason = format!(
                "the message index of channel {} after the chunk at byte {} lists a message at offset {} and log time {} that the chunk does not hold",
                index.channel_id, check.chunk_at, e.offset, e.log_time
            );
            self.note_outside_damage(reason);
        }
    }

    /// The indexes after a chunk ended: they listed each of its messages once.
    fn close_index_check(&mut self) {
        if let Some(check) = self.chunk_index.take()
            && check.any_index
            && check.indexed != check.messages.len()
        {
            self.note_outside_damage(format!(
                "the message indexes after the chunk at byte {} list {} messages, the chunk holds {}",
                check.chunk_at,
                check.indexed,
                check.messages.len()
            ));
        }
    }

    /// Compare the data section's bytes read so far with the CRC its end
    /// record states (0: none stated). A mismatch with every record read
    /// whole is damage in what no record checks: a chunk's times, a message
    /// index, a record kept outside the chunks.
    fn check_data_crc(&mut self, stated: u32) {
        let Some(crc) = self.data_crc.take() else { return };
        let computed = crc.finalize();
        if stated != 0 && computed != stated {
            self.data_damage = Some(format!(
                "the data section's CRC is {computed:08x}, its end record says {stated:08x}: bytes that no chunk's own CRC covers \
                 (record and chunk headers, message indexes) are damaged"
            ));
        }
    }

    /// Hand the pages already read back to the kernel, so a walk over a
    /// large mapped file keeps a few chunks resident, not the whole file.
    pub(super) fn release(&mut self) {
        const STEP: usize = 16 << 20;
        if self.pos >= self.released + STEP {
            self.release_before(self.pos);
        }
    }

    /// Hand the pages wholly before `end` back to the kernel.
    fn release_before(&mut self, end: usize) {
        if let Bytes::Mapped(map) = &self.bytes
            && end & !4095 > self.released
        {
            let upto = end & !4095;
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

impl<'f> MessageStream<'f> {
    pub(super) fn new(log: &'f LogFile, filter: &'f Filter) -> MessageStream<'f> {
        MessageStream { log, filter, walker: Walker::new(&log.bytes), buffer: BTreeMap::new(), sequence: 0, checked: BTreeSet::new(), last_ns: 0, failed: false }
    }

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
    pub(super) fn fill(&mut self) -> Result<bool, LogError> {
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
