//! `mi20 cut` and `mi20 filter`: a part of a log, by match time or by
//! channel, as a log of its own, in the spirit of the `mcap` CLI's
//! `filter`. Both copy messages byte for byte with the input's schemas and
//! metadata, through [`crate::log::rewrite`], and record what they did in
//! one more metadata record (`mi20.cut` or `mi20.filter`).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use anyhow::bail;
use mcap::records::Metadata;

use crate::log::{rewrite, LogFile, RecoveryReport, Take};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct CutArgs {
    /// The log to cut.
    pub input: PathBuf,
    /// First match time to keep, s from the match start (as `mi20 info` and `view --from` count).
    #[arg(long, default_value_t = 0.0)]
    pub from: f64,
    /// Last match time to keep, s [default: the end].
    #[arg(long)]
    pub to: Option<f64>,
    /// Where to write the cut log.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct FilterArgs {
    /// The log to filter.
    pub input: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// Where to write the filtered log.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

/// Which channels a log tool takes (`filter`, `cat`).
#[derive(Debug, Args)]
pub struct ChannelArgs {
    /// Only this channel (repeat for more; a trailing `*` matches a prefix, as in `/camera/*`).
    #[arg(long)]
    pub topic: Vec<String>,
    /// Not this channel (repeat for more; a trailing `*` matches a prefix).
    #[arg(long)]
    pub exclude: Vec<String>,
}

#[derive(Debug, Args)]
pub struct CatArgs {
    /// The log to print.
    pub input: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// One JSON object a line: topic, log time from the match start (ns),
    /// schema and the decoded message.
    #[arg(long)]
    pub json: bool,
}


pub fn cut(args: CutArgs) -> anyhow::Result<ExitCode> {
    let (from, to) = (args.from, args.to.unwrap_or(f64::INFINITY));
    if !(from.is_finite() && from >= 0.0) {
        bail!("--from must be a time of zero or more seconds from the match start, got {from}");
    }
    if !(to > from) {
        bail!("--to ({to} s) must come after --from ({from} s)");
    }
    let (from_ns, to_ns) = ((from * 1e9).round() as u64, if to.is_finite() { (to * 1e9).round() as u64 } else { u64::MAX });
    let note = record("mi20.cut", &args.input, [("from_s", format!("{from}")), ("to_s", if to.is_finite() { format!("{to}") } else { "end".to_owned() })]);
    let out = super::output::Output::create(&args.output, &[args.input.as_path()], args.force)?;
    let log = LogFile::open(&args.input)?;
    let latched = latched_before(&log, from_ns)?;
    let mut seen: BTreeMap<u16, u64> = BTreeMap::new();
    let mut in_window = 0u64;
    let mut video = VideoRecut::new(&log)?;
    let mut video_error = None;
    let take = |m: &crate::log::RawMessage<'_>| {
        let t = m.match_time_ns();
        if m.channel.topic == crate::msg::Topic::CameraVideo.name() {
            let inside = (from_ns..=to_ns).contains(&t);
            in_window += u64::from(inside);
            return video.take(m.data, inside).unwrap_or_else(|e| {
                video_error.get_or_insert(e);
                Take::Leave
            });
        }
        if (from_ns..=to_ns).contains(&t) {
            in_window += 1;
            return Take::AsIs;
        }
        if t < from_ns && let Some(&count) = latched.get(&m.channel.id) {
            let n = seen.entry(m.channel.id).or_insert(0);
            *n += 1;
            if *n == count {
                return Take::At { log_time_ns: m.log_time_ns + (from_ns - t) };
            }
        }
        Take::Leave
    };
    let r = rewrite(&log, out.partial(), "cut", |_| true, take, Some(note))?;
    if let Some(e) = video_error {
        bail!("{}: the H.264 frames before the cut could not be encoded again: {e}", args.input.display());
    }
    if in_window == 0 {
        bail!("{}: no message lies between {from} s and {} of the match; nothing was written", args.input.display(), describe(to));
    }
    out.commit()?;
    super::warn_of_run_config(&log);
    report("cut", &args.input, &r, &args.output);
    Ok(ExitCode::SUCCESS)
}

/// For each channel drawn once and meant to hold (the field), how many of
/// its messages come before `from_ns`: the last of them is carried into
/// the cut at its start, so the cut still shows the field.
fn latched_before(log: &LogFile, from_ns: u64) -> Result<BTreeMap<u16, u64>, crate::log::LogError> {
    let mut before = BTreeMap::new();
    if from_ns == 0 {
        return Ok(before);
    }
    log.salvage(|raw| {
        if raw.match_time_ns() < from_ns && crate::display::LATCHED_CHANNELS.contains(&raw.channel.topic.as_str()) {
            *before.entry(raw.channel.id).or_insert(0) += 1;
        }
        Ok(())
    })?;
    Ok(before)
}

pub fn filter(args: FilterArgs) -> anyhow::Result<ExitCode> {
    if args.channels.topic.is_empty() && args.channels.exclude.is_empty() {
        bail!("say which channels to keep (--topic) or to drop (--exclude)");
    }
    let log = LogFile::open(&args.input)?;
    // A pattern that names no channel of the log is a typo: refuse it
    // before writing anything, with the channels there are.
    if let Some(topics) = log.summary_topics() {
        for pattern in args.channels.topic.iter().chain(&args.channels.exclude) {
            if !topics.iter().any(|t| matches(pattern, t)) {
                bail!(
                    "{}: no channel matches {pattern:?}; the log has {}",
                    args.input.display(),
                    topics.iter().map(String::as_str).collect::<Vec<_>>().join(", ")
                );
            }
        }
    }
    let note = record("mi20.filter", &args.input, [("topics", args.channels.topic.join(" ")), ("excluded", args.channels.exclude.join(" "))]);
    let out = super::output::Output::create(&args.output, &[args.input.as_path()], args.force)?;
    let r = rewrite(&log, out.partial(), "filter", |c| args.channels.keeps(&c.topic), |_| Take::AsIs, Some(note))?;
    if r.messages_recovered == 0 {
        bail!("{}: the filter keeps no message; nothing was written", args.input.display());
    }
    out.commit()?;
    super::warn_of_run_config(&log);
    report("filter", &args.input, &r, &args.output);
    let mut kept = r.topics.clone();
    kept.sort();
    say!("channels: {}", kept.join(", "));
    Ok(ExitCode::SUCCESS)
}

pub fn cat(args: super::CatArgs) -> anyhow::Result<ExitCode> {
    use std::io::Write as _;
    let log = crate::log::LogFile::open(&args.input)?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut decoder = crate::log::json::JsonDecoder::default();
    let (mut printed, mut failed) = (0u64, 0u64);
    let mut first_failure: Option<String> = None;
    let report = log.scan(|raw| {
        if !args.channels.keeps(&raw.channel.topic) {
            return Ok(());
        }
        let t = raw.match_time_ns();
        let line = if args.json {
            let mut line = serde_json::json!({ "topic": raw.channel.topic, "log_time_ns": t, "schema": raw.channel.schema_name });
            match decoder.decode(&raw) {
                Ok(m) => line["message"] = m,
                Err(e) => {
                    failed += 1;
                    let why = format!("{}: channel {} at {:.6} s: {e}", args.input.display(), raw.channel.topic, t as f64 * 1e-9);
                    first_failure.get_or_insert(why.clone());
                    line["error"] = serde_json::json!(why);
                }
            }
            line.to_string()
        } else {
            format!("{:>12.6} {} {} {} bytes", t as f64 * 1e-9, raw.channel.topic, raw.channel.schema_name, raw.data.len())
        };
        printed += 1;
        // A closed pipe ends the command (quietly, by SIGPIPE).
        writeln!(out, "{line}").map_err(|e| crate::log::LogError::Schema { path: "standard output".into(), reason: format!("cannot write: {e}") })
    })?;
    out.flush()?;
    super::readable(&log, &report)?;
    if printed == 0 {
        bail!("{}: no message on the channels asked for ({} channels in the log)", args.input.display(), report.channels.len());
    }
    if let Some(why) = first_failure {
        bail!("{why} (and {} more messages that did not decode)", failed - 1);
    }
    Ok(ExitCode::SUCCESS)
}

/// Whether `topic` matches `pattern`: the same topic, or, for a pattern
/// ending in `*`, any topic that begins with what comes before it
/// (`/camera/*`).
fn matches(pattern: &str, topic: &str) -> bool {
    match pattern.strip_suffix('*') {
        Some(prefix) => topic.starts_with(prefix),
        None => topic == pattern,
    }
}

/// A cut of an H.264 stream starts on a keyframe: the frames of the window
/// before the stream's next keyframe are decoded (from the keyframe before
/// the window, kept for the purpose) and encoded again as a new group, the
/// first a keyframe; from the next keyframe on, the frames are copied.
struct VideoRecut {
    settings: crate::camera::h264::H264Settings,
    /// The frames since the last keyframe before the window.
    group: Vec<Vec<u8>>,
    /// While the window's first group is being encoded again.
    recut: Option<(crate::camera::h264::H264Decoder, crate::camera::h264::H264Encoder)>,
    /// The window's first frame has been seen.
    started: bool,
}

impl VideoRecut {
    fn new(log: &LogFile) -> anyhow::Result<VideoRecut> {
        // The encoder's settings the log was recorded with, else mi20's.
        let settings = log
            .summary_metadata()
            .and_then(|m| m.get(crate::log::METADATA_NAME).cloned())
            .and_then(|meta| crate::config::RunConfig::from_metadata(&log.path().display().to_string(), &meta).ok())
            .and_then(|run| run.world.h264())
            .unwrap_or(crate::camera::h264::H264Settings::DEFAULT);
        Ok(VideoRecut { settings, group: Vec::new(), recut: None, started: false })
    }

    /// What the cut does with one `/camera/video` message (its protobuf
    /// bytes), inside the window or not.
    fn take(&mut self, bytes: &[u8], inside: bool) -> anyhow::Result<Take> {
        use prost::Message as _;
        let frame = crate::msg::foxglove::CompressedVideo::decode(bytes)?;
        let keyframe = crate::camera::h264::is_keyframe(&frame.data);
        if !inside {
            if !self.started {
                if keyframe {
                    self.group.clear();
                }
                self.group.push(frame.data);
            }
            return Ok(Take::Leave);
        }
        if !self.started {
            self.started = true;
            if keyframe || self.group.is_empty() {
                return Ok(Take::AsIs);
            }
            let mut decoder = crate::camera::h264::H264Decoder::new()?;
            for data in self.group.drain(..) {
                let _ = decoder.decode(&data)?;
            }
            self.recut = Some((decoder, crate::camera::h264::H264Encoder::new(self.settings)?));
        }
        if keyframe {
            self.recut = None;
        }
        let Some((decoder, encoder)) = &mut self.recut else { return Ok(Take::AsIs) };
        let Some(picture) = decoder.decode(&frame.data)? else { return Ok(Take::Leave) };
        let again = crate::msg::foxglove::CompressedVideo { data: encoder.encode(&picture)?.data, ..frame };
        Ok(Take::With { data: again.encode_to_vec() })
    }
}

fn describe(to: f64) -> String {
    if to.is_finite() { format!("{to} s") } else { "the end".to_owned() }
}

/// The metadata record that says what a tool did to which log.
fn record<const N: usize>(name: &str, input: &Path, entries: [(&str, String); N]) -> Metadata {
    let mut metadata: BTreeMap<String, String> = entries.into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
    metadata.insert("source".to_owned(), input.display().to_string());
    metadata.insert("command_line".to_owned(), std::env::args().collect::<Vec<_>>().join(" "));
    Metadata { name: name.to_owned(), metadata }
}

fn report(tool: &str, input: &Path, r: &RecoveryReport, output: &Path) {
    let span = super::recover::span(r);
    say!("{tool}: kept {} messages on {} channels ({span}), left out {}", r.messages_recovered, r.topics.len(), r.messages_left_out);
    if r.bytes_lost > 0 {
        eprintln!(
            "warning: {}: {} bytes of the input could not be read (run `mi20 recover` on it to see what was lost); the output holds what could, \
             and its metadata (mi20.{tool}.input_status) says so",
            input.display(),
            r.bytes_lost
        );
    } else if let Some(why) = &r.damage_outside_messages {
        eprintln!(
            "warning: {}: damaged outside its messages ({why}); every message read whole, and the output's metadata \
             (mi20.{tool}.input_status) says so",
            input.display()
        );
    }
    say!("written:  {}", output.display());
}

impl super::ChannelArgs {
    /// Whether a channel passes `--topic` (all do without one) and not
    /// `--exclude`.
    pub fn keeps(&self, topic: &str) -> bool {
        (self.topic.is_empty() || self.topic.iter().any(|p| matches(p, topic))) && !self.exclude.iter().any(|p| matches(p, topic))
    }
}
