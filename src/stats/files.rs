//! Statistics of log files: which channels to decode, what to measure them
//! against, and many logs at once on every core. Each log streams through
//! the tally chunk by chunk, so a log of any length is measured in the
//! memory of a few chunks.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::tables::Tables;
use super::{MatchStats, MatchTally, Thresholds};
use crate::config::METADATA_KEY;
use crate::field::FieldGeometry;
use crate::log::{Filter, LogFile, LoggedMsg, ScanReport, METADATA_NAME};
use crate::msg::Topic;

/// The channels statistics are made from; the rest (images, observations,
/// actions, commands, paths, packets) is never decoded. `/vision/blobs` is
/// read for vision's health (what it dropped, how many opponents it
/// expects), and the estimator's world for its opponents' track ids, by
/// which every output names an opponent robot.
pub const STATS_TOPICS: [Topic; 8] = [
    Topic::CameraFrame,
    Topic::EstimatorWorld,
    Topic::GameEvents,
    Topic::MotionEvents,
    Topic::SimTruth,
    Topic::VisionBlobs,
    Topic::VisionSnapshot,
    Topic::StrategyDecisions,
];

pub fn stats_filter() -> Filter {
    with_replayed_vision(Filter::topics(&STATS_TOPICS))
}

/// `filter` and a replay's vision, which the statistics measure beside the
/// recorded vision (see [`MatchStats::replayed_vision`]).
fn with_replayed_vision(mut filter: Filter) -> Filter {
    if let Some(channels) = filter.channels.as_mut() {
        for topic in [Topic::VisionSnapshot, Topic::VisionBlobs] {
            channels.insert(format!("/replay{}", topic.name()));
        }
    }
    filter
}

/// Why a log could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    #[error("{origin}: metadata entry {entry}: {reason}")]
    Definitions { origin: String, entry: String, reason: String },
    #[error("{file}: has none of the channels statistics are made from ({channels})")]
    NothingToMeasure { file: String, channels: String },
}

/// What a log is measured against: its field and the statistics' thresholds.
pub type Definitions = (FieldGeometry, Thresholds);

/// The field and thresholds a log's statistics are counted with: those of
/// its run configuration, or MiroSot's field and the default thresholds
/// for a log that states none (the previous layout, another program's).
pub fn definitions(origin: &str, meta: &BTreeMap<String, String>) -> Result<Definitions, StatsError> {
    /// Just the two entries of a run configuration that statistics read.
    #[derive(Deserialize)]
    struct Definitions {
        #[serde(default)]
        field: FieldGeometry,
        #[serde(default)]
        stats: Thresholds,
    }
    let Some(json) = meta.get(METADATA_KEY) else { return Ok((FieldGeometry::MIROSOT, Thresholds::default())) };
    let invalid = |entry: &str, reason: String| StatsError::Definitions { origin: origin.to_owned(), entry: format!("{METADATA_NAME}.{METADATA_KEY}{entry}"), reason };
    let d: Definitions = serde_json::from_str(json).map_err(|e| invalid("", format!("the field or the statistics' thresholds do not parse: {e}")))?;
    d.field.validate().map_err(|r| invalid(".field", r))?;
    d.stats.validate().map_err(|r| invalid(".stats", r))?;
    Ok((d.field, d.stats))
}

/// One log's name, statistics, and (when asked for, for `--export` and
/// `mi20 analyze`) its table rows.
pub type LogStats = (String, MatchStats, Option<Tables>);

/// Statistics of many logs, as many at a time as there are cores, in the
/// order given; the first error (in that order) is returned.
/// `field`, when given, replaces what each log states (`--field`).
/// `frames` gathers the `frames` table too (with `with_tables`).
pub fn of_files(paths: &[PathBuf], with_tables: bool, frames: bool, field: Option<Definitions>) -> Result<Vec<LogStats>, StatsError> {
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    in_parallel(paths, jobs, |path| {
        let mut tables = with_tables.then(|| if frames { Tables::with_frames() } else { Tables::default() });
        of_log(path, tables.as_mut(), field).map(|stats| (path.display().to_string(), stats, tables))
    })
    .into_iter()
    .collect()
}

/// `f` of every item, `jobs` at a time, results in the items' order.
pub fn in_parallel<T: Sync, R: Send>(items: &[T], jobs: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<R>>> = items.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    if let Ok(mut slot) = slots[i].lock() {
                        *slot = Some(r);
                    }
                }
            });
        }
    });
    // A slot is empty only if its thread panicked, and the scope re-raises that.
    slots.into_iter().filter_map(|m| m.into_inner().ok().flatten()).collect()
}

/// Statistics of one log file.
pub fn of_file(path: &Path) -> Result<MatchStats, StatsError> {
    of_log(path, None, None)
}

/// Stream one log through the tally (and, when given, into `tables`), then
/// check that the file was readable and held channels to measure.
pub fn of_log(path: &Path, tables: Option<&mut Tables>, field: Option<Definitions>) -> Result<MatchStats, StatsError> {
    let origin = path.display().to_string();
    let log = LogFile::open(path)?;
    // The estimator's world is among the statistics' channels: its
    // opponent tracks name the truth's and vision's opponents, so every
    // output names an opponent robot alike, with or without the frames
    // table (which adds the commands).
    let frames = tables.as_ref().is_some_and(|t| t.has_frames());
    let filter = if frames { with_replayed_vision(Filter::topics(&[&STATS_TOPICS[..], &[Topic::MotionVelocities]].concat())) } else { stats_filter() };
    let mut stream = log.stream(&filter);
    let leading = stream.leading_metadata()?.get(METADATA_NAME).cloned();
    let meta = match leading {
        Some(meta) => meta,
        None => log.summary_metadata().and_then(|mut m| m.remove(METADATA_NAME)).unwrap_or_default(),
    };
    let (field, th) = match field {
        Some(given) => given,
        None => definitions(&origin, &meta)?,
    };
    let stats = match tables {
        Some(tables) => {
            let info = match_info(&log, &origin, &meta)?;
            tables.add_log(&origin, &info, &mut stream, &field, &th)?
        }
        None => {
            let mut tally = MatchTally::new(field, th);
            for m in &mut stream {
                tally.push(&m?);
            }
            tally.finish().0
        }
    };
    let report = stream.finish()?;
    require_measurable(&log, &report)?;
    Ok(stats)
}

/// What the `matches` table says of a log besides its statistics: its
/// key, and from its metadata the seed, the strategies and the dates.
fn match_info(log: &LogFile, origin: &str, meta: &std::collections::BTreeMap<String, String>) -> Result<super::tables::MatchInfo, StatsError> {
    use crate::config::{RunConfig, WorldSetup};
    let head: Vec<LoggedMsg> = log.stream(&Filter::default()).take(super::tables::MATCH_KEY_MESSAGES).collect::<Result<_, _>>()?;
    let key = super::tables::match_key(&head);
    let utc = |key: &str| meta.get(key).and_then(|t| chrono::DateTime::parse_from_rfc3339(t).ok()).and_then(|t| t.timestamp_nanos_opt());
    let run = RunConfig::from_metadata(origin, meta).ok();
    let (seed, away) = match run.as_ref().map(|r| &r.world) {
        Some(WorldSetup::Physics { away, .. } | WorldSetup::Firasim { away, .. }) => (run.as_ref().map(|r| r.seed), Some(away.name.clone())),
        Some(WorldSetup::Kinematic { .. }) => (run.as_ref().map(|r| r.seed), None),
        // A simulated log of an earlier layout: its world's settings as stored.
        Some(WorldSetup::Legacy { config, .. }) => (run.as_ref().map(|r| r.seed), config.get("away").and_then(|a| a.as_str()).map(str::to_owned)),
        _ => (None, None),
    };
    Ok(super::tables::MatchInfo {
        key,
        seed,
        home_strategy: run.as_ref().map(|r| r.strategy.home.name.clone()),
        away_strategy: away,
        our_colour: our_colour(&head),
        recorded_at_utc_ns: utc("recorded_at_utc"),
        match_start_utc_ns: meta.get(crate::log::MATCH_START_KEY).and_then(|t| t.parse::<i64>().ok()).filter(|&t| t > 0),
    })
}

/// Our team's colour, from the first snapshot vision made.
fn our_colour(head: &[LoggedMsg]) -> Option<String> {
    head.iter().find_map(|m| match &m.msg {
        crate::msg::Msg::Snapshot(s) => crate::msg::v1::TeamColour::try_from(s.our_colour).ok(),
        _ => None,
    })
    .filter(|c| *c != crate::msg::v1::TeamColour::Unspecified)
    .map(|c| c.as_str_name().trim_start_matches("TEAM_COLOUR_").to_lowercase())
}

/// A damaged file, or one with none of the channels statistics are made
/// from, is an error that names the file.
fn require_measurable(log: &LogFile, report: &ScanReport) -> Result<(), StatsError> {
    log.require_readable(report)?;
    // This module is the statistics' edge to files: the one warning it says itself.
    if let Some(w) = report.unfinished_warning(log.path()) {
        eprintln!("warning: {w}");
    }
    if let Some(w) = crate::config::RunConfig::unreadable_warning(&log.path().display().to_string(), report.metadata.get(crate::log::METADATA_NAME)) {
        eprintln!("warning: {w}");
    }
    let usable = [Topic::SimTruth, Topic::VisionSnapshot, Topic::EstimatorWorld, Topic::GameEvents, Topic::MotionEvents, Topic::StrategyDecisions];
    if !report.channels.values().any(|c| usable.iter().any(|t| c.topic == t.name())) {
        return Err(StatsError::NothingToMeasure {
            file: log.path().display().to_string(),
            channels: usable.iter().map(|t| t.name()).collect::<Vec<_>>().join(", "),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::{LogWriter, RecordingMeta, WriterOptions};

    fn meta_with(run_config: &str) -> BTreeMap<String, String> {
        BTreeMap::from([(METADATA_KEY.to_owned(), run_config.to_owned())])
    }

    #[test]
    fn a_log_is_measured_with_the_field_and_thresholds_it_states() {
        // None stated (another program's log, the previous layout): MiroSot.
        assert_eq!(definitions("a.mcap", &BTreeMap::new()).unwrap(), (FieldGeometry::MIROSOT, Thresholds::default()));
        // A version-1 run configuration has neither entry.
        assert_eq!(definitions("a.mcap", &meta_with(r#"{"version":1,"seed":3}"#)).unwrap().1, Thresholds::default());
        let th = Thresholds { shot_speed_mm_s: 1500.0, ..Thresholds::default() };
        let json = serde_json::json!({ "version": 2, "stats": th, "field": FieldGeometry { length_mm: 2400.0, ..FieldGeometry::MIROSOT } });
        let (field, read) = definitions("a.mcap", &meta_with(&json.to_string())).unwrap();
        assert_eq!((field.length_mm, read), (2400.0, th));
        // Wrong ones are refused, naming the log and the entry.
        let e = definitions("a.mcap", &meta_with(r#"{"stats":{"shot_speed_mm_s":-1}}"#)).unwrap_err().to_string();
        assert!(e.contains("a.mcap") && e.contains("mi20.run_config"), "{e}");
        let bad = serde_json::json!({ "stats": Thresholds { possession_far_mm: 50.0, ..Thresholds::default() } });
        let e = definitions("a.mcap", &meta_with(&bad.to_string())).unwrap_err().to_string();
        assert!(e.contains("mi20.run_config.stats") && e.contains("possession_far_mm"), "{e}");
    }

    #[test]
    fn the_summary_indexes_the_metadata_of_a_finished_log() {
        let meta = RecordingMeta::new("mi20 test").with(METADATA_KEY, "{}");
        let path = Path::new("mem.mcap");
        let writer = LogWriter::new(path, std::io::Cursor::new(Vec::new()), &meta, WriterOptions::default()).unwrap();
        let bytes = writer.finish().unwrap().into_inner();
        let log = LogFile::from_bytes(path, bytes.clone()).unwrap();
        assert_eq!(log.summary_metadata().and_then(|mut m| m.remove(METADATA_NAME)), Some(meta.entries));
        // An unfinished file has no summary to ask.
        let cut = LogFile::from_bytes(path, bytes[..bytes.len() - 40].to_vec()).unwrap();
        assert_eq!(cut.summary_metadata(), None);
    }
}
