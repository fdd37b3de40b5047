//! What the records declare as the walk meets them: schemas, channels,
//! metadata, and each message's channel and schema checked.

use super::*;

/// What a scan has learnt so far: schemas, channels (and those still
/// waiting for their schema), metadata, and the messages handed out.
#[derive(Default)]
pub(super) struct Declared {
    pub(super) schemas: BTreeMap<u16, Schema>,
    pub(super) channels: BTreeMap<u16, ChannelInfo>,
    pub(super) pending: Vec<mcap::records::Channel>,
    pub(super) metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub(super) messages: u64,
    /// What the log times count from, once known: the match start of the
    /// `mi20` metadata, else fixed by the first message ([`crate::log::time::origin_of_first`]).
    pub(super) origin_ns: Option<u64>,
}

/// What one record did to the walk.
#[must_use]
pub(super) enum Visited {
    /// Taken in.
    Read,
    /// The file is damaged here, for this reason.
    Damaged(String),
}

impl Declared {
    /// Handle one record: read, or the place the file is damaged; `Err` is
    /// an error of the message callback.
    pub(super) fn visit(&mut self, record: Record<'_>, on_message: &mut impl FnMut(RawMessage<'_>) -> Result<(), LogError>) -> Result<Visited, LogError> {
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
                if m.name == crate::log::METADATA_NAME && self.origin_ns.is_none() {
                    match crate::log::time::match_start_of(&m.metadata) {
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
                let origin_ns = *self.origin_ns.get_or_insert(crate::log::time::origin_of_first(header.log_time));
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

    pub(super) fn add_channel(&mut self, channel: mcap::records::Channel) {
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
