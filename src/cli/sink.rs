//! The sink that writes the runner's messages to a log and keeps a tally
//! for the summary printed at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;

use crate::display::{Display, DisplayMsg};
use crate::log::{LogError, LogWriter};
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
    pub rerun: Option<super::rerun::LiveRerun>,
    /// The same messages and the display, served to Foxglove off this thread.
    pub foxglove: Option<super::foxglove::LiveFoxglove>,
    /// The Foxglove display channels, written in among the messages.
    display: Display,
    /// A replay's display of its own outputs (see [`Display::replay`]).
    replay_display: Option<Display>,
    shown: Vec<DisplayMsg>,
    /// Display messages written, by channel.
    pub display_counts: BTreeMap<&'static str, u64>,
}

/// What [`LogSink::attach_viewers`] streams to.
pub struct Viewers<'a> {
    pub rerun: bool,
    pub target: &'a super::RerunTarget,
    pub id: String,
    /// The log being written: an `.rrd` goes beside it by default.
    pub output: &'a std::path::Path,
    pub inputs: &'a [&'a std::path::Path],
    pub force: super::output::ForceArg,
    pub run: &'a crate::config::RunConfig,
    pub foxglove: Option<std::net::SocketAddr>,
    /// The command, as the Foxglove server names itself.
    pub command: &'static str,
}

impl LogSink {
    /// A sink writing to `writer`, with the display channels drawn
    /// through `mapping` (the run's camera geometry, when it has one) on
    /// the run's `field`.
    pub fn new(writer: LogWriter<BufWriter<File>>, mapping: Option<crate::camera::geometry::Mapping>, field: crate::field::FieldGeometry) -> LogSink {
        LogSink {
            writer,
            counts: BTreeMap::new(),
            score: Score::default(),
            match_ended: false,
            rerun: None,
            foxglove: None,
            display: Display::new(mapping, field),
            replay_display: None,
            shown: Vec::new(),
            display_counts: BTreeMap::new(),
        }
    }

    /// Also write the display of a replay that recomputes `recomputed`,
    /// on the `/replay` display channels.
    pub fn show_replay(&mut self, mapping: Option<crate::camera::geometry::Mapping>, field: crate::field::FieldGeometry, recomputed: std::collections::BTreeSet<Topic>) {
        self.replay_display = Some(Display::replay(mapping, field, recomputed));
    }

    /// Stream the run to the viewers its command asked for, as it is
    /// written: Rerun (`rerun`, or a target; an `.rrd` beside `output`
    /// otherwise) under recording `id`, and Foxglove at `foxglove`, whose
    /// address is said on standard output at once (a script waits for it).
    /// `record` and `live` share this.
    pub fn attach_viewers(&mut self, viewers: Viewers<'_>) -> anyhow::Result<()> {
        let Viewers { rerun, target, id, output, inputs, force, run, foxglove, command } = viewers;
        if rerun || target.is_set() {
            let rrd = super::rerun::RrdDefault { path: output.with_extension("rrd"), inputs, force };
            self.rerun = Some(super::rerun::LiveRerun::start(target, &id, &rrd, super::rerun::setup_of(run))?);
        }
        if let Some(addr) = foxglove {
            let f = super::foxglove::LiveFoxglove::start(addr, command)?;
            say!("foxglove: serving the match at ws://{} (open it in Foxglove: Open connection)", f.addr);
            super::say::flush();
            self.foxglove = Some(f);
        }
        Ok(())
    }

    fn write_shown(&mut self) -> Result<(), LogError> {
        for d in self.shown.drain(..) {
            self.writer.write_encoded(d.channel, d.schema_name, d.log_time_ns, &d.data)?;
            *self.display_counts.entry(d.channel).or_default() += 1;
            if let Some(f) = &mut self.foxglove {
                f.offer_display(&d);
            }
        }
        Ok(())
    }

    /// Write the last frame's display (once the match is over).
    pub fn end_display(&mut self) -> Result<(), LogError> {
        self.display.finish(&mut self.shown);
        if let Some(d) = &mut self.replay_display {
            d.finish(&mut self.shown);
        }
        self.write_shown()
    }

    /// Write the last frame's display and finish the log. Hands back the
    /// Foxglove server, if there is one, for its caller to finish.
    pub fn finish(mut self) -> Result<Option<super::foxglove::LiveFoxglove>, LogError> {
        self.end_display()?;
        self.writer.finish()?;
        Ok(self.foxglove)
    }

    /// Channels that received messages.
    pub fn channels(&self) -> usize {
        self.counts.values().map(BTreeMap::len).sum()
    }
}

impl Sink for LogSink {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), crate::runtime::SinkError> {
        // The display of a frame goes out when its last message is in.
        self.display.offer(prefix, log_time_ns, msg, &mut self.shown);
        if let Some(d) = &mut self.replay_display {
            d.offer(prefix, log_time_ns, msg, &mut self.shown);
        }
        self.write_shown().map_err(crate::runtime::SinkError::new)?;
        self.writer.write_on(prefix, log_time_ns, msg).map_err(crate::runtime::SinkError::new)?;
        if let Some(rerun) = &mut self.rerun {
            rerun.offer(prefix, log_time_ns, msg);
        }
        if let Some(f) = &mut self.foxglove {
            f.offer(prefix, log_time_ns, msg);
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
