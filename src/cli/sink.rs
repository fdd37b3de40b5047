//! The sink that writes the runner's messages to a log and keeps a tally
//! for the summary printed at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;

use crate::log::LogWriter;
use crate::msg::v1::Score;
use crate::msg::{Msg, Topic};
use crate::runtime::Sink;

pub struct LogSink {
    pub writer: LogWriter<BufWriter<File>>,
    /// Messages written, by channel prefix ("" or "/replay") and topic.
    pub counts: BTreeMap<String, BTreeMap<Topic, u64>>,
    /// The score so far, for the progress bar.
    pub score: Score,
    /// The referee ended the match.
    pub match_ended: bool,
    /// The same messages, streamed to Rerun off this thread.
    pub rerun: Option<super::view::LiveRerun>,
}

impl LogSink {
    pub fn new(writer: LogWriter<BufWriter<File>>) -> LogSink {
        LogSink { writer, counts: BTreeMap::new(), score: Score::default(), match_ended: false, rerun: None }
    }

    /// Channels that received messages.
    pub fn channels(&self) -> usize {
        self.counts.values().map(BTreeMap::len).sum()
    }
}

impl Sink for LogSink {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), String> {
        self.writer.write_on(prefix, log_time_ns, msg).map_err(|e| e.to_string())?;
        if let Some(rerun) = &mut self.rerun {
            rerun.offer(prefix, log_time_ns, msg);
        }
        let per_topic = match self.counts.get_mut(prefix) {
            Some(m) => m,
            None => self.counts.entry(prefix.to_owned()).or_default(),
        };
        *per_topic.entry(msg.topic()).or_default() += 1;
        if prefix.is_empty()
            && let Msg::GameEvent(event) = msg
            && let Some(score) = event.score
        {
            self.score = score;
            self.match_ended |= event.kind == crate::msg::v1::GameEventKind::MatchEnd as i32;
        }
        Ok(())
    }
}
