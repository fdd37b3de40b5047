//! `mi20 recover`: rewrite a damaged or unfinished log.

use std::process::ExitCode;

use crate::log::{rewrite, LogFile, RawMessage, RecoveryReport, ScanEnd, Take};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged or unfinished log.
    pub input: PathBuf,
    /// Where to write the recovered log.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}


pub fn run(args: RecoverArgs) -> anyhow::Result<ExitCode> {
    let out = super::output::Output::create(&args.output, &[args.input.as_path()], args.force)?;
    let log = LogFile::open(&args.input)?;
    let mut video = VideoGaps::new(&log);
    let r = rewrite(&log, out.partial(), "recover", |_| true, |m| video.take(m), None)?;
    out.commit()?;
    super::warn_of_run_config(&log);
    let skipped = video.finish();
    let of = r.promised.map_or(String::new(), |p| format!(" of the {p} its summary promises"));
    say!("recovered {} messages{of} on {} channels ({})", r.messages_recovered, r.topics.len(), span(&r));
    for l in &r.lost {
        let when = match (l.start_ns, l.end_ns) {
            (Some(a), Some(b)) => format!(", log time {:.3} s to {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9),
            _ => String::new(),
        };
        let held = if l.messages.is_empty() {
            String::new()
        } else {
            let total: u64 = l.messages.values().sum();
            let on: Vec<String> = l.messages.iter().map(|(c, n)| format!("{n} on {c}")).collect();
            format!(", {total} messages ({})", on.join(", "))
        };
        say!("lost:     {} bytes at byte {}{when}{held}: {}", l.bytes, l.offset, l.reason);
    }
    // The end of the walk is a loss of its own only when it came before the
    // file's end; a walk that reached the footer only sums up what the
    // damaged stretches above already said.
    let places = r.lost.len();
    let reached_the_end = |offset: u64| offset + mcap::MAGIC.len() as u64 >= r.input_len;
    let end_lost = match &r.end {
        ScanEnd::Complete => false,
        ScanEnd::Unfinished { .. } => true,
        ScanEnd::Truncated { offset, .. } => !reached_the_end(*offset),
    };
    match &r.end {
        ScanEnd::Complete if places == 0 => match &r.damage_outside_messages {
            None => say!("the input was complete: nothing was lost"),
            Some(why) => say!("damaged:  outside the messages ({why}); every message was whole and is kept, under a new index and summary"),
        },
        ScanEnd::Complete => {}
        ScanEnd::Unfinished { offset } => say!(
            "the input's writer was stopped at byte {offset}, before its summary: a record it was writing is lost; \
             messages it had not yet flushed were never in the file"
        ),
        ScanEnd::Truncated { reason, .. } if !end_lost => say!("the file ends whole after that: {reason}"),
        ScanEnd::Truncated { offset, reason } => say!("lost:     the rest of the file after byte {offset}: {reason}"),
    }
    if r.bytes_lost > 0 {
        let stretches = if places == 1 { "the stretch above".to_owned() } else { format!("{places} stretches") };
        let tail = match (end_lost, places) {
            (false, _) => stretches,
            (true, 0) => "the end of the file".to_owned(),
            (true, _) => format!("{stretches} and the end of the file"),
        };
        say!("in all:   {} bytes lost ({:.1} % of the input), in {tail}", r.bytes_lost, 100.0 * r.lost_fraction());
    }
    for (from_ns, to_ns, frames) in &skipped {
        say!(
            "skipped:  {frames} H.264 frames on /camera/video, log time {:.3} s to {:.3} s: the frames before them were lost, so they \
             cannot be decoded; the stream goes on at the next keyframe",
            *from_ns as f64 * 1e-9,
            *to_ns as f64 * 1e-9
        );
    }
    say!("written:  {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// An H.264 stream whose frames were lost (a damaged chunk stepped over)
/// goes on at its next keyframe: the frames between, which refer to the
/// lost ones, are left out and named. Where the losses lie comes from a
/// walk over the file made at the stream's first frame (a log without one
/// is walked once): the log times of each lost stretch that held camera
/// frames (or whose contents are unknown).
struct VideoGaps<'f> {
    log: &'f LogFile,
    /// The end times of the losses not yet passed, earliest first; `None`
    /// until the first frame.
    breaks: Option<std::collections::VecDeque<u64>>,
    /// A loss lies between the last frame and this one.
    broken: bool,
    skipping: Option<(u64, u64, u64)>,
    skipped: Vec<(u64, u64, u64)>,
}

impl<'f> VideoGaps<'f> {
    fn new(log: &'f LogFile) -> VideoGaps<'f> {
        VideoGaps { log, breaks: None, broken: false, skipping: None, skipped: Vec::new() }
    }

    /// The losses that held camera frames, by their end times.
    fn losses(&self) -> std::collections::VecDeque<u64> {
        let topic = crate::msg::Topic::CameraVideo.name();
        let Ok(walk) = self.log.salvage(|_| Ok(())) else { return std::collections::VecDeque::new() };
        let mut breaks: Vec<u64> = walk
            .lost
            .iter()
            .filter(|l| l.messages.is_empty() || l.messages.contains_key(topic))
            .filter_map(|l| l.end_ns.or(l.start_ns))
            .collect();
        breaks.sort_unstable();
        breaks.into()
    }

    fn take(&mut self, m: &RawMessage<'_>) -> Take {
        use prost::Message as _;
        if m.channel.topic != crate::msg::Topic::CameraVideo.name() {
            return Take::AsIs;
        }
        let t = m.match_time_ns();
        if self.breaks.is_none() {
            self.breaks = Some(self.losses());
        }
        let breaks = self.breaks.get_or_insert_with(Default::default);
        while breaks.front().is_some_and(|&b| b < t) {
            breaks.pop_front();
            self.broken = true;
        }
        let keyframe = crate::msg::foxglove::CompressedVideo::decode(m.data).is_ok_and(|v| crate::camera::h264::is_keyframe(&v.data));
        if keyframe {
            self.broken = false;
            self.skipped.extend(self.skipping.take());
            return Take::AsIs;
        }
        if !self.broken {
            return Take::AsIs;
        }
        let span = self.skipping.get_or_insert((t, t, 0));
        span.1 = t;
        span.2 += 1;
        Take::Leave
    }

    /// Every stretch left out, the last one too if the stream ended in it.
    fn finish(mut self) -> Vec<(u64, u64, u64)> {
        self.skipped.extend(self.skipping.take());
        self.skipped
    }
}
/// The match times a rewritten log spans, as `recover`, `cut` and `filter`
/// print them.
pub(super) fn span(r: &RecoveryReport) -> String {
    match (r.first_log_time_ns, r.last_log_time_ns) {
        (Some(a), Some(b)) => format!("{:.3} s to {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9),
        _ => "no messages".to_owned(),
    }
}
