//! `mi20 replay`: re-run a recorded match from a stage on. Open loop: the
//! recorded world does not react to recomputed commands.

use std::collections::{BTreeMap, BTreeSet};
use std::process::ExitCode;

use anyhow::Context as _;

use super::sink::LogSink;
use super::ReplayArgs;
use crate::msg::Topic;
use crate::log::{Filter, LogFile, LogWriter, RecordingMeta, WriterOptions, METADATA_NAME};
use crate::pipeline::{registry, replay_pipeline};
use crate::stage::replay::replay;
use crate::stage::Runner;

/// Channel prefix of recomputed outputs.
pub const REPLAY_PREFIX: &str = "/replay";

pub fn run(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    let log = LogFile::open(&args.log)?;
    let (messages, report) = log.read(&Filter::default())?;
    log.require_readable(&report)?;
    let meta = report.metadata.get(METADATA_NAME).cloned().unwrap_or_default();
    let recorded: BTreeMap<String, String> = match meta.get("pipeline") {
        Some(json) => serde_json::from_str(json)
            .with_context(|| format!("{}: metadata entry mi20.pipeline is not a JSON map: {json}", args.log.display()))?,
        None => anyhow::bail!(
            "{}: has no mi20.pipeline metadata, so the recorded implementations are unknown",
            args.log.display()
        ),
    };
    let mut config: serde_json::Value = meta
        .get("config")
        .map(|c| serde_json::from_str(c))
        .transpose()
        .with_context(|| format!("{}: metadata entry mi20.config is not JSON", args.log.display()))?
        .unwrap_or_default();
    let mut overrides = BTreeMap::new();
    if let Some(estimator) = &args.estimator {
        overrides.insert("estimator".to_owned(), estimator.clone());
    }
    if !config.is_object() {
        config = serde_json::json!({});
    }
    if let Some(strategy) = &args.strategy {
        // Refuse a broken strategy before any work.
        crate::strategy::file::load(strategy)?;
        config["strategy"] = serde_json::json!({ "home": strategy });
        overrides.insert("strategy".to_owned(), "fsm".to_owned());
    }
    if let Some(avoidance) = &args.avoidance {
        if crate::motion::avoid::AvoidanceKind::from_name(avoidance).is_none() {
            anyhow::bail!("--avoidance {avoidance:?}: known methods are none, local-field, global-field, single-obstacle, astar, hybrid");
        }
        let mut motion = config.get("motion").cloned().unwrap_or_else(|| serde_json::json!({}));
        motion["avoidance"] = serde_json::json!(avoidance);
        config["motion"] = motion;
        overrides.insert("motion".to_owned(), "thesis".to_owned());
    }
    if let Some(motion) = &args.motion {
        overrides.insert("motion".to_owned(), motion.clone());
    }
    if let Some(path) = &args.vision_calibration {
        if args.from != "vision" {
            anyhow::bail!("--vision-calibration changes vision, so it needs --from vision (got --from {})", args.from);
        }
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        // Refuse a broken calibration before any work, naming the file.
        crate::vision::calibration::VisionCalibration::parse(&path.display().to_string(), &text)?;
        let mut vision = config.get("vision").cloned().unwrap_or_else(|| serde_json::json!({}));
        vision["calibration_toml"] = serde_json::json!(text);
        config["vision"] = vision;
        overrides.insert("vision".to_owned(), "pixels".to_owned());
    }
    let present: BTreeSet<Topic> = report.channels.values().filter_map(|c| Topic::from_name(&c.topic)).collect();
    let pipeline = replay_pipeline(&registry(), &args.from, &recorded, &overrides, &present, &config)?;
    for topic in pipeline.required_recorded_topics() {
        if !present.contains(&topic) {
            anyhow::bail!(
                "{}: replay --from {} needs channel {}, which the log does not have",
                args.log.display(),
                args.from,
                topic.name()
            );
        }
    }
    if args.dry_run {
        println!("replay of {} from {} (open loop)", args.log.display(), args.from);
        for line in pipeline.plan() {
            println!("  {line}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    let Some(output) = args.output else {
        anyhow::bail!("replay needs -o OUT.mcap");
    };
    let implementations: BTreeMap<String, String> = pipeline.implementations().into_iter().collect();
    let mut out_meta = RecordingMeta { entries: meta.clone() }
        .with("mode", "replay")
        .with("open_loop", "true")
        .with("replay_of", args.log.display().to_string())
        .with("replay_from", args.from.clone())
        .with("replay_prefix", REPLAY_PREFIX)
        .with("replay_pipeline", serde_json::to_string(&implementations)?)
        .with("replay_config", config.to_string());
    out_meta.entries.remove("recorded_at_utc");
    let writer = LogWriter::create(&output, &out_meta, WriterOptions::default())?;
    let mut sink = LogSink::new(writer);
    let mut runner = Runner::new(pipeline, REPLAY_PREFIX);
    let summary = replay(&mut runner, &messages, &mut sink)?;
    sink.writer.finish()?;
    println!("replayed {} frames ({} messages in) from {}", summary.frames, summary.messages_in, args.from);
    for (topic, count) in sink.counts.get(REPLAY_PREFIX).into_iter().flatten() {
        println!("  {:<32} {count}", format!("{REPLAY_PREFIX}{}", topic.name()));
    }
    println!("written:  {}", output.display());
    Ok(ExitCode::SUCCESS)
}
