//! `mi20 replay`: re-run a recorded match from a stage on. Open loop: the
//! recorded world does not react to recomputed commands.

use std::collections::BTreeSet;
use std::process::ExitCode;


use super::sink::LogSink;
use crate::config::{RunConfig, TextFile, METADATA_KEY};
use crate::log::{Filter, ForeignMsg, LogFile, LogWriter, RecordingMeta, WriterOptions, METADATA_NAME};
use crate::msg::Topic;
use crate::pipeline::{registry, replay_pipeline, Slot};
use crate::runtime::replay::replay;
use crate::runtime::{Runner, Sink};

use super::args_prelude::*;

/// The slots a replay can start from: `Slot::REPLAYABLE`, as the command
/// line offers them (so `--help` and the completions offer nothing replay
/// refuses).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReplayFrom {
    Vision,
    Estimator,
    Strategy,
    Motion,
}

impl ReplayFrom {
    pub fn slot(self) -> crate::pipeline::Slot {
        use crate::pipeline::Slot;
        match self {
            ReplayFrom::Vision => Slot::Vision,
            ReplayFrom::Estimator => Slot::Estimator,
            ReplayFrom::Strategy => Slot::Strategy,
            ReplayFrom::Motion => Slot::Motion,
        }
    }
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recorded log.
    pub log: PathBuf,
    /// First slot to recompute (the world stays as recorded, and the radio
    /// only encodes what motion decided).
    #[arg(long, value_enum)]
    pub from: ReplayFrom,
    /// Estimator implementation to run instead of the recorded one.
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorKind>,
    /// Strategy to run instead of the recorded one: a built-in name or a TOML file.
    #[arg(long)]
    pub strategy: Option<String>,
    /// Collision avoidance for motion: none, local-field, global-field,
    /// single-obstacle, astar or hybrid.
    #[arg(long)]
    pub avoidance: Option<String>,
    /// Motion implementation to run instead of the recorded one.
    #[arg(long, value_enum)]
    pub motion: Option<MotionKind>,
    /// Vision calibration (TOML, as `mi20 calibrate colours` writes it) to
    /// run vision with; needs --from vision.
    #[arg(long)]
    pub vision_calibration: Option<PathBuf>,
    /// Output log: the original channels plus the recomputed ones under /replay.
    #[arg(short, long, required_unless_present = "dry_run")]
    pub output: Option<PathBuf>,
    /// Print which slots are recorded and which implementation runs each one.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub force: ForceArg,
}


/// Channel prefix of recomputed outputs.
pub use crate::display::REPLAY_PREFIX;

/// How many bytes of other programs' channels a replay copies through
/// (they are held in memory until their time comes); beyond this it says
/// what it left out.
pub const FOREIGN_LIMIT_BYTES: usize = 64 << 20;

/// The replay's sink, with the messages of other programs' channels
/// written in among the replay's own, in log-time order.
struct PassThrough {
    sink: LogSink,
    foreign: std::iter::Peekable<std::vec::IntoIter<ForeignMsg>>,
    /// Foreign messages written so far.
    copied: u64,
}

impl PassThrough {
    /// Write the foreign messages up to `t_ns`.
    fn copy_until(&mut self, t_ns: u64) -> Result<(), String> {
        while let Some(m) = self.foreign.next_if(|m| m.match_time_ns <= t_ns) {
            self.sink.writer.write_foreign(&m).map_err(|e| e.to_string())?;
            self.copied += 1;
        }
        Ok(())
    }
}

impl Sink for PassThrough {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &crate::msg::Msg) -> Result<(), crate::runtime::SinkError> {
        self.copy_until(log_time_ns).map_err(crate::runtime::SinkError::new)?;
        self.sink.emit(prefix, log_time_ns, msg)
    }
}

/// The output's metadata. It keeps the original's, so its channels are
/// still described, and records what the replay ran and what it changed.
fn output_meta(
    args: &ReplayArgs,
    origin: &str,
    meta: &std::collections::BTreeMap<String, String>,
    (run, recorded): (&RunConfig, &RunConfig),
    overrides: &[Override],
    defaults: Option<&str>,
    match_start_utc_ns: Option<u64>,
) -> anyhow::Result<RecordingMeta> {
    let mut out_meta = RecordingMeta { entries: meta.clone() }
        .with("mode", "replay")
        .with("open_loop", "true")
        .with("replay_of", origin)
        .with("replay_from", args.from.slot().name())
        .with("replay_prefix", REPLAY_PREFIX)
        .with("replay_pipeline", serde_json::to_string(&crate::pipeline::implementations(run))?)
        .with("replay_run_config", run.to_json())
        .with("replay_overrides", serde_json::to_string(&overrides.iter().map(|o| &o.what).collect::<Vec<_>>())?);
    if let Some(defaults) = defaults {
        out_meta = out_meta.with("replay_defaults", defaults);
    }
    if !meta.contains_key(METADATA_KEY) {
        // A log of the previous layout, or another program's: its run
        // configuration as read now (for another program's, the defaults).
        out_meta = out_meta.with(METADATA_KEY, recorded.to_json());
    }
    out_meta.entries.remove("recorded_at_utc");
    // The output's times count from the input's match start, so its own
    // messages and the foreign ones copied as they were line up (a log
    // another program wrote in UTC states no start of its own).
    if let Some(start) = match_start_utc_ns {
        out_meta = out_meta.with(crate::log::MATCH_START_KEY, start.to_string());
    }
    Ok(out_meta)
}

pub fn run(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    let origin = args.log.display().to_string();
    let log = LogFile::open(&args.log)?;
    // A first walk reads the metadata and the channels and checks the whole
    // file; the messages then stream through chunk by chunk.
    // Messages of channels another program added are kept, to be copied
    // through in time order, up to FOREIGN_LIMIT_BYTES.
    let (mut foreign, mut foreign_bytes, mut foreign_dropped) = (Vec::new(), 0usize, 0u64);
    // The frame times of the first channels a replay reads, for a log that
    // states no frame rate of its own (bounded: the first 4096 frames).
    let mut frame_times: std::collections::BTreeMap<String, Vec<u64>> = std::collections::BTreeMap::new();
    let report = log.scan(|raw| {
        if matches!(raw.channel.topic.as_str(), "/vision/snapshot" | "/estimator/world") {
            let times = frame_times.entry(raw.channel.topic.clone()).or_default();
            if times.len() < 4096 {
                times.push(raw.match_time_ns());
            }
        }
        if raw.channel.is_foreign() {
            if foreign_bytes + raw.data.len() > FOREIGN_LIMIT_BYTES {
                foreign_dropped += 1;
            } else if let Some(m) = ForeignMsg::of(&raw) {
                foreign_bytes += m.data.len();
                foreign.push(m);
            }
        }
        Ok(())
    })?;
    super::readable(&log, &report)?;
    foreign.sort_by_key(|m| m.match_time_ns);
    let meta = report.metadata.get(METADATA_NAME).cloned().unwrap_or_default();
    let (recorded, defaults) = if meta.contains_key(METADATA_KEY) || meta.contains_key("pipeline") {
        (RunConfig::from_metadata(&origin, &meta)?, None)
    } else {
        let (config, defaults) = foreign_run(&args, &origin, &frame_times)?;
        (config, Some(defaults))
    };
    let (run, overrides) = apply_overrides(&args, recorded.clone())?;
    let overridden: Vec<Slot> = overrides.iter().map(|o| o.slot).collect();
    let present: BTreeSet<Topic> = report.channels.values().filter_map(|c| Topic::from_name(&c.topic)).collect();
    let pipeline = replay_pipeline(&registry(), args.from.slot(), &run, &overridden, &present)?;
    for topic in pipeline.required_recorded_topics() {
        if !present.contains(&topic) {
            anyhow::bail!("{origin}: replay --from {} needs channel {}, which the log does not have", args.from.slot(), topic.name());
        }
    }
    if let Some(defaults) = &defaults {
        say!("{origin} states no run configuration (another program wrote it); what was not named runs with defaults: {defaults}");
    }
    if args.dry_run {
        say!("replay of {origin} from {} (open loop)", args.from.slot());
        for line in pipeline.plan() {
            say!("  {line}");
        }
        for o in &overrides {
            say!("  override: {}", o.what);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let Some(output) = args.output.clone() else {
        anyhow::bail!("replay needs -o OUT.mcap");
    };
    let out_meta = output_meta(&args, &origin, &meta, (&run, &recorded), &overrides, defaults.as_deref(), report.match_start_utc_ns)?;
    let inputs: Vec<&std::path::Path> = [args.log.as_path()]
        .into_iter()
        .chain(args.strategy.as_deref().map(std::path::Path::new))
        .chain(args.vision_calibration.as_deref())
        .collect();
    let out = super::output::Output::create(&output, &inputs, args.force)?;
    let writer = LogWriter::create(out.partial(), &out_meta, WriterOptions::default())?;
    let foreign_topics: BTreeSet<String> = foreign.iter().map(|m| m.channel.topic.clone()).collect();
    let mapping = crate::pipeline::camera_mapping(&run);
    let mut sink = PassThrough { sink: LogSink::new(writer, mapping.clone(), run.field), foreign: foreign.into_iter().peekable(), copied: 0 };
    let mut runner = Runner::new(pipeline, REPLAY_PREFIX);
    // What the replay decided, drawn over the recorded match.
    sink.sink.show_replay(mapping, run.field, runner.pipeline().computed_topics());
    // Only mi20's unprefixed channels are inputs: the /replay channels of an
    // earlier replay are not fed again, and channels another program added
    // are left out.
    let inputs = Filter { channels: Some(present.iter().map(|t| t.name().to_owned()).collect()), ..Filter::default() };
    let summary = replay(&mut runner, log.stream(&inputs).map(|m| m.map(|m| (m.log_time_ns, m.msg))), &mut sink)?;
    sink.copy_until(u64::MAX).map_err(anyhow::Error::msg)?;
    let PassThrough { mut sink, copied, .. } = sink;
    sink.end_display()?;
    let counts = sink.counts.clone();
    let display_counts = sink.display_counts.clone();
    let _ = sink.finish()?;
    out.commit()?;
    say!("replayed {} frames ({} messages in) from {}", summary.frames, summary.messages_in, args.from.slot());
    if copied > 0 {
        say!("  copied {copied} messages of channels mi20 does not own: {}", foreign_topics.into_iter().collect::<Vec<_>>().join(", "));
    }
    if foreign_dropped > 0 {
        eprintln!(
            "warning: {foreign_dropped} messages of channels mi20 does not own were left out of {}: they exceed the {} MiB a replay copies",
            output.display(),
            FOREIGN_LIMIT_BYTES >> 20
        );
    }
    for o in &overrides {
        say!("  override: {}", o.what);
    }
    for (topic, count) in counts.get(REPLAY_PREFIX).into_iter().flatten() {
        say!("  {:<32} {count}", format!("{REPLAY_PREFIX}{}", topic.name()));
    }
    for (channel, count) in display_counts.iter().filter(|(c, _)| c.starts_with(REPLAY_PREFIX)) {
        say!("  {channel:<32} {count} (display)");
    }
    say!("written:  {}", output.display());
    Ok(ExitCode::SUCCESS)
}

/// The run of a log another program wrote (no mi20 run configuration):
/// the slot the replay starts from must be named, since nothing says what
/// ran there; every other slot runs mi20's default, and the frame period
/// is the log's own (the median gap of its snapshots or estimates). Gives
/// the configuration and, in words, the defaults it took.
fn foreign_run(
    args: &ReplayArgs,
    origin: &str,
    frame_times: &std::collections::BTreeMap<String, Vec<u64>>,
) -> anyhow::Result<(RunConfig, String)> {
        let named = match args.from {
        ReplayFrom::Vision => args.vision_calibration.is_some(),
        ReplayFrom::Estimator => args.estimator.is_some(),
        ReplayFrom::Strategy => args.strategy.is_some(),
        ReplayFrom::Motion => args.motion.is_some() || args.avoidance.is_some(),
    };
    if !named {
        let option = match args.from {
            ReplayFrom::Vision => "--vision-calibration FILE",
            ReplayFrom::Estimator => "--estimator NAME",
            ReplayFrom::Strategy => "--strategy NAME|FILE",
            ReplayFrom::Motion => "--motion NAME (or --avoidance)",
        };
        anyhow::bail!(
            "{origin}: has no mi20 run configuration (another program wrote it), so what ran is unknown; \
             name what replays with {option}, and the other slots run mi20's defaults"
        );
    }
    let period = ["/vision/snapshot", "/estimator/world"].iter().find_map(|c| crate::estimator::deadtime::median_gap_ns(frame_times.get(*c)?));
    let timing = period.map_or_else(crate::config::Timing::default, |frame_period_ns| crate::config::Timing { frame_period_ns, ..Default::default() });
    let run = RunConfig::footage(&format!("replay of {origin}"), timing, crate::config::StrategySource::builtin("one-three-rotational"));
    let frame = match period {
        Some(_) => format!("a frame every {:.2} ms (the log's own)", timing.frame_period_ms()),
        None => format!("a frame every {:.2} ms (mi20's default; the log has no snapshots or estimates to measure)", timing.frame_period_ms()),
    };
    // Only the slots that run (from --from on) and were not named.
    let runs = |from: ReplayFrom| from as u8 >= args.from as u8;
    let mut taken = Vec::new();
    if runs(ReplayFrom::Vision) && args.vision_calibration.is_none() {
        taken.push(format!("vision {}", run.vision.implementation));
    }
    if runs(ReplayFrom::Estimator) && args.estimator.is_none() {
        taken.push(format!("estimator {}", run.estimator.kind()));
    }
    if runs(ReplayFrom::Strategy) && args.strategy.is_none() {
        taken.push(format!("strategy {}", run.strategy.home.name));
    }
    if args.motion.is_none() && args.avoidance.is_none() {
        taken.push(format!("motion {}", run.motion.implementation));
    }
    taken.push(frame);
    taken.push(format!("dead time {:.0} ms", timing.dead_time_ms));
    taken.push(format!("a {:.0} x {:.0} mm field", run.field.length_mm, run.field.width_mm));
    let defaults = taken.join(", ");
    Ok((run, defaults))
}

/// One change a replay makes to the recorded run, in words.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    pub slot: Slot,
    pub what: String,
}

/// The recorded run with the replay's options applied: each replaces only
/// what it names. Every option is checked before any work.
pub fn apply_overrides(args: &ReplayArgs, mut run: RunConfig) -> anyhow::Result<(RunConfig, Vec<Override>)> {
    let mut overrides = Vec::new();
    if let Some(estimator) = &args.estimator {
        overrides.push(Override { slot: Slot::Estimator, what: format!("estimator {} -> {estimator}", run.estimator.kind()) });
        run.estimator = run.estimator.with_kind(*estimator);
    }
    if let Some(strategy) = &args.strategy {
        let source = super::strategy("--strategy", strategy)?;
        overrides.push(Override {
            slot: Slot::Strategy,
            what: format!(
                "strategy {} ({}) -> {} ({}, {})",
                run.strategy.home.name, run.strategy.home.content_hash, source.name, source.origin, source.content_hash
            ),
        });
        run.strategy.home = source;
    }
    if let Some(avoidance) = &args.avoidance {
        let Some(kind) = crate::motion::avoid::AvoidanceKind::from_name(avoidance) else {
            anyhow::bail!("--avoidance {avoidance:?}: known methods are none, local-field, global-field, single-obstacle, astar, hybrid");
        };
        overrides.push(Override { slot: Slot::Motion, what: format!("motion avoidance {:?} -> {avoidance}", run.motion.config.avoidance) });
        run.motion.config.avoidance = kind;
    }
    if let Some(motion) = &args.motion {
        overrides.push(Override { slot: Slot::Motion, what: format!("motion {} -> {motion}", run.motion.implementation) });
        run.motion.implementation = *motion;
    }
    if let Some(path) = &args.vision_calibration {
        if args.from != super::ReplayFrom::Vision {
            anyhow::bail!("--vision-calibration changes vision, so it needs --from vision (got --from {})", args.from.slot());
        }
        let file = TextFile::read(path)?;
        // Refuse a broken calibration before any work, naming the file.
        crate::vision::calibration::VisionCalibration::parse(&file.origin, &file.text)?;
        overrides.push(Override { slot: Slot::Vision, what: format!("vision calibration -> {}", file.origin) });
        run.vision.calibration = Some(file);
        run.vision.implementation = crate::config::VisionKind::Pixels;
    }
    Ok((run, overrides))
}
