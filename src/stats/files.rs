//! Statistics of log files: which channels to decode, and many logs at
//! once on every core.

use std::path::{Path, PathBuf};

use super::{compute, MatchStats, Thresholds};
use crate::log::{Filter, LogFile, LoggedMsg};
use crate::msg::Topic;

/// The channels statistics are made from; the rest (images, estimates,
/// observations, actions, commands, paths, packets) is never decoded,
/// which halves the time of a headless log.
pub const STATS_TOPICS: [Topic; 6] =
    [Topic::CameraFrame, Topic::GameEvents, Topic::MotionEvents, Topic::SimTruth, Topic::VisionSnapshot, Topic::StrategyDecisions];

pub fn stats_filter() -> Filter {
    Filter::topics(&STATS_TOPICS)
}

/// One log's name, statistics, and (when kept, for `--export`) messages.
pub type LogStats = (String, MatchStats, Vec<LoggedMsg>);

/// Statistics of many logs, as many at a time as there are cores, in the
/// order given; the first error (in that order) is returned.
pub fn of_files(paths: &[PathBuf], keep: bool) -> anyhow::Result<Vec<LogStats>> {
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    in_parallel(paths, jobs, |path| {
        read_for_stats(path).map(|messages| {
            let stats = compute(&messages, &Thresholds::default());
            (path.display().to_string(), stats, if keep { messages } else { Vec::new() })
        })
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
pub fn of_file(path: &Path) -> anyhow::Result<MatchStats> {
    Ok(compute(&read_for_stats(path)?, &Thresholds::default()))
}

/// The decoded messages statistics use, checked for usable channels.
pub fn read_for_stats(path: &Path) -> anyhow::Result<Vec<LoggedMsg>> {
    let log = LogFile::open(path)?;
    let (messages, report) = log.read(&stats_filter())?;
    log.require_readable(&report)?;
    let usable = [Topic::SimTruth, Topic::VisionSnapshot, Topic::EstimatorWorld, Topic::GameEvents, Topic::MotionEvents, Topic::StrategyDecisions];
    if !report.channels.values().any(|c| usable.iter().any(|t| c.topic == t.name())) {
        anyhow::bail!(
            "{}: has none of the channels statistics are made from ({})",
            path.display(),
            usable.iter().map(|t| t.name()).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(messages)
}

