//! `mi20 info`: describe a log.

use std::collections::BTreeMap;
use std::process::ExitCode;

use serde::Serialize;

use crate::config::{RunConfig, WorldSetup, METADATA_KEY};
use crate::log::{LogFile, ScanEnd, ScanReport, METADATA_NAME};
use crate::pipeline::Slot;
use crate::msg::Topic;

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The MCAP log.
    pub file: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}


/// One channel's line of `mi20 info`.
#[derive(Debug, Serialize, PartialEq)]
pub struct ChannelSummary {
    pub topic: String,
    pub schema: String,
    pub message_count: u64,
    /// Messages per second over the time this channel has messages.
    pub rate_hz: f64,
    /// Not one of mi20's topics (another program added it): every command
    /// skips it.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub foreign: bool,
    /// One of mi20's display channels for Foxglove ([`crate::display`]):
    /// mi20's commands skip it, a replay draws it afresh.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub display: bool,
    /// Empty when mi20 can decode the channel; otherwise why not.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub problem: String,
}

/// What `mi20 info` reports.
#[derive(Debug, Serialize, PartialEq)]
pub struct LogSummary {
    pub file: String,
    pub status: String,
    pub duration_s: f64,
    /// The match start in UTC (RFC 3339) for a live or imported log, whose
    /// file holds UTC times; absent for a simulated log, which counts from 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub match_start_utc: Option<String>,
    /// First and last message, in seconds from the match start.
    pub start_s: f64,
    pub end_s: f64,
    pub message_count: u64,
    pub channels: Vec<ChannelSummary>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The run configuration the log was recorded with (read from the
    /// previous layout for older logs), when it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub run_config: Option<RunConfig>,
    /// A replay output's: what the replay ran, and what it changed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replay_run_config: Option<RunConfig>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub replay_overrides: Vec<String>,
    pub problems: Vec<String>,
    /// What is worth knowing but leaves the log readable, such as a run
    /// configuration that cannot be read: a replay would refuse it.
    pub warnings: Vec<String>,
}

/// Whether the log is complete, unfinished, damaged or has a damaged
/// summary, each problem said in `problems` with the command that mends it.
fn status_of(log: &LogFile, report: &ScanReport, problems: &mut Vec<String>) -> String {
    let status = match &report.end {
        ScanEnd::Complete => "complete".to_owned(),
        ScanEnd::Unfinished { offset } => {
            problems.push(format!(
                "the log is unfinished: it stops at byte {offset} of {} with no summary or footer (its writer was stopped); \
                 every command reads the {} messages before that, and `{}` finishes it",
                report.file_len, report.messages, crate::log::recover_command(log.path())
            ));
            "unfinished".to_owned()
        }
        ScanEnd::Truncated { offset, reason } => {
            // What is readable beyond the damage too: a second, salvaging
            // walk counts what `recover` keeps.
            let readable = log.salvage(|_| Ok(())).map_or(report.messages, |r| r.messages);
            let beyond = if readable > report.messages { format!(", {readable} in all past the damage") } else { String::new() };
            problems.push(format!(
                "the log is damaged at byte {offset} of {}: {reason}; {} messages before it are readable{beyond}; \
                 `{}` rewrites it with every readable message",
                report.file_len,
                report.messages,
                crate::log::recover_command(log.path())
            ));
            "damaged".to_owned()
        }
    };
    if let Some(why) = report.data_damage.as_ref().filter(|_| status == "complete") {
        problems.push(format!(
            "the data is damaged where no chunk's own CRC looks: {why}; every chunk read whole and every command reads its {} \
             messages, but the bytes around them (a chunk's times, the message indexes) cannot be trusted; `{}` rewrites it",
            report.messages,
            crate::log::recover_command(log.path())
        ));
        return "data damaged".to_owned();
    }
    match &report.summary_damage {
        Some(why) if status == "complete" => {
            problems.push(format!(
                "the summary (the index after the data) is damaged: {why}; the data is whole and every command reads its {} messages, \
                 but an indexed reader may not; `{}` rewrites the summary",
                report.messages,
                crate::log::recover_command(log.path())
            ));
            "summary damaged".to_owned()
        }
        _ => status,
    }
}

/// Compute the summary of an open log. Never prints.
pub fn summarize(log: &LogFile) -> Result<LogSummary, crate::log::LogError> {
    // Per channel: messages; for the log: its first and last time.
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let (mut start, mut end) = (u64::MAX, 0u64);
    let report: ScanReport = log.scan(|raw| {
        let t = raw.match_time_ns();
        *counts.entry(raw.channel.id).or_insert(0) += 1;
        start = start.min(t);
        end = end.max(t);
        Ok(())
    })?;
    if report.messages == 0 {
        start = 0;
    }
    let duration_s = (end.saturating_sub(start)) as f64 * 1e-9;
    let mut problems = Vec::new();
    let status = status_of(log, &report, &mut problems);
    let mut channels = Vec::new();
    for (id, channel) in &report.channels {
        let count = counts.get(id).copied().unwrap_or(0);
        let topic = Topic::from_channel(&channel.topic).map(|(_, t)| t);
        let display = topic.is_none() && crate::msg::channels::is_display_channel(&channel.topic);
        let foreign = topic.is_none() && !display;
        let problem = if topic.is_none() || topic.is_some_and(|t| channel.decodes_as(t)) {
            String::new()
        } else {
            format!(
                "channel {:?} has schema {:?} (encoding {:?}), which mi20 cannot decode",
                channel.topic, channel.schema_name, channel.schema_encoding
            )
        };
        if !problem.is_empty() {
            problems.push(problem.clone());
        }
        channels.push(ChannelSummary {
            topic: channel.topic.clone(),
            schema: channel.schema_name.clone(),
            message_count: count,
            rate_hz: rate_hz(count, end.saturating_sub(start)),
            foreign,
            display,
            problem,
        });
    }
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let origin = log.path().display().to_string();
    let (mut run_config, mut replay_run_config, mut replay_overrides, mut warnings) = (None, None, Vec::new(), Vec::new());
    if let Some(meta) = report.metadata.get(METADATA_NAME) {
        match RunConfig::from_metadata(&origin, meta) {
            Ok(c) => run_config = Some(c),
            Err(e) => warnings.push(format!("the run configuration cannot be read, so the log cannot be replayed: {e}")),
        }
        if let Some(json) = meta.get("replay_run_config") {
            match RunConfig::from_json(&origin, json) {
                Ok(c) => replay_run_config = Some(c),
                Err(e) => warnings.push(format!("the replay's run configuration cannot be read: {e}")),
            }
        }
        if let Some(json) = meta.get("replay_overrides") {
            replay_overrides = serde_json::from_str(json).unwrap_or_else(|_| vec![json.clone()]);
        }
    }
    Ok(LogSummary {
        file: log.path().display().to_string(),
        status,
        duration_s,
        match_start_utc: report.match_start_utc_ns.map(crate::log::time::utc_string),
        start_s: start as f64 * 1e-9,
        end_s: end as f64 * 1e-9,
        message_count: report.messages,
        channels,
        metadata: report.metadata,
        run_config,
        replay_run_config,
        replay_overrides,
        problems,
        warnings,
    })
}

/// A channel's rate over the whole log's span (`span_ns`), not its own: 5
/// events in a 20 s match are 0.2 a second, however close together they
/// came. A channel that runs the whole log reads its exact rate (the gaps
/// between its messages per second); a single message counts as one gap.
fn rate_hz(count: u64, span_ns: u64) -> f64 {
    if span_ns == 0 { 0.0 } else { count.saturating_sub(1).max(count.min(1)) as f64 / (span_ns as f64 * 1e-9) }
}

pub fn run(args: InfoArgs) -> anyhow::Result<ExitCode> {
    let log = LogFile::open(&args.file)?;
    let summary = summarize(&log)?;
    if args.json {
        say!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_table(&summary);
    }
    for warning in &summary.warnings {
        eprintln!("warning: {}: {warning}", summary.file);
    }
    if summary.problems.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    for problem in &summary.problems {
        eprintln!("error: {}: {problem}", summary.file);
    }
    Ok(ExitCode::FAILURE)
}

fn print_table(s: &LogSummary) {
    say!("file:      {}", s.file);
    say!("status:    {}", s.status);
    say!("duration:  {:.3} s ({:.3} s to {:.3} s from the match start)", s.duration_s, s.start_s, s.end_s);
    match &s.match_start_utc {
        Some(utc) => say!("started:   {utc} (log times are UTC)"),
        None => say!("started:   log times count from 0 at the match start"),
    }
    say!("messages:  {}", s.message_count);
    say!("channels:");
    let width = s.channels.iter().map(|c| c.topic.len()).max().unwrap_or(0);
    let schema_width = s.channels.iter().map(|c| c.schema.len()).max().unwrap_or(0);
    for c in &s.channels {
        say!(
            "  {:<width$}  {:<schema_width$}  {:>7} msgs  {:>6.1} Hz{}",
            c.topic,
            c.schema,
            c.message_count,
            c.rate_hz,
            if !c.problem.is_empty() {
                "  (cannot decode)"
            } else if c.foreign {
                "  (not mi20's: skipped)"
            } else if c.display {
                "  (display, for Foxglove)"
            } else {
                ""
            },
        );
    }
    if let Some(run) = &s.run_config {
        say!("run configuration:");
        print_run(run);
    }
    if let Some(run) = &s.replay_run_config {
        say!("replayed with:");
        for o in &s.replay_overrides {
            say!("  override: {o}");
        }
        print_run(run);
    }
    say!("metadata:");
    for (name, entries) in &s.metadata {
        say!("  {name}:");
        for (k, v) in entries {
            if k == METADATA_KEY || k == "replay_run_config" {
                say!("    {k}: ({} bytes of JSON, shown above; `mi20 info --json` gives it whole)", v.len());
            } else {
                say!("    {k}: {v}");
            }
        }
    }
}

/// The parts of a run configuration a person looks for first.
fn print_run(run: &RunConfig) {
    say!("  seed {}, a frame every {:.2} ms ({:.1} fps), dead time {:.1} ms", run.seed, run.timing.frame_period_ms(), run.timing.fps(), run.timing.dead_time_ms);
    for slot in Slot::ALL {
        let what = match slot {
            Slot::Strategy => {
                let s = &run.strategy.home;
                format!(": {} from {} ({})", s.name, s.origin, s.content_hash)
            }
            Slot::World => match &run.world {
                WorldSetup::Physics { away, .. } => format!(", opponent {} from {} ({})", away.name, away.origin, away.content_hash),
                WorldSetup::Firasim { firasim, away } => format!(
                    " at {} (commands to {}), opponent {} from {} ({})",
                    firasim.vision_addr, firasim.command_addr, away.name, away.origin, away.content_hash
                ),
                WorldSetup::Camera { source, .. } => format!(": {source}"),
                _ => String::new(),
            },
            _ => String::new(),
        };
        say!("  {:<10} {}{what}", slot.name(), slot.implementation(run));
    }
    if let Some(c) = &run.vision.calibration {
        say!("  vision calibration from {} ({} bytes, stored)", c.origin, c.text.len());
    }
    let (f, th) = (&run.field, &run.stats);
    let league = if *f == crate::field::FieldGeometry::MIROSOT { "MiroSot 5v5" } else { "not MiroSot" };
    say!("  field      {} x {} mm, goal {} mm wide ({league})", f.length_mm, f.width_mm, f.goal_width_mm);
    say!(
        "  stats      shot above {} mm/s (placed above {}), contact {:.1} mm, possession {}/{} mm",
        th.shot_speed_mm_s, th.placed_speed_mm_s, th.contact_mm, th.possession_near_mm, th.possession_far_mm
    );
}
