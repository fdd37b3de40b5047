//! `mi20 view`: a recorded match in the Rerun viewer, through the Rerun
//! edge of [`super::rerun`].

use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;

use super::rerun::{close, open, setup_of, Opened, RrdDefault};
use crate::log::{Filter, LogFile, LoggedMsg, METADATA_NAME};
use crate::stats::files::definitions;
use crate::viz;

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The recorded log.
    pub log: PathBuf,
    #[command(flatten)]
    pub target: RerunTarget,
    /// First second of log time to show.
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// Last second of log time to show.
    #[arg(long, value_name = "T")]
    pub to: Option<f64>,
    /// Show only this robot's plots, targets and decisions.
    #[arg(long, value_name = "N")]
    pub robot: Option<u32>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}


/// Messages read for the recording id: enough to hold the 200 non-image
/// messages it hashes, whatever the camera sent in between.
const RECORDING_ID_MESSAGES: usize = crate::stats::tables::MATCH_KEY_MESSAGES;

pub fn run(args: ViewArgs) -> anyhow::Result<ExitCode> {
    for (name, v) in [("--from", args.from), ("--to", args.to)] {
        if v.is_some_and(|t| !(t.is_finite() && t >= 0.0)) {
            anyhow::bail!("{name} must be a time in seconds, zero or more");
        }
    }
    if let (Some(a), Some(b)) = (args.from, args.to)
        && b < a
    {
        anyhow::bail!("--to {b} is before --from {a}");
    }
    if let Some(id) = args.robot
        && id as usize >= crate::field::TEAM_SIZE
    {
        anyhow::bail!("--robot must be 0 to {}, got {id}", crate::field::TEAM_SIZE - 1);
    }
    let (log_path, whatif) = what_to_view(&args.log)?;
    let log = LogFile::open(&log_path)?;
    // A first walk checks the whole file (and reads nothing into memory), so
    // a damaged log is refused before the viewer opens; then the messages
    // stream through chunk by chunk.
    let report = log.scan(|_| Ok(()))?;
    super::readable(&log, &report)?;
    let filter = Filter::default();
    let head: Vec<LoggedMsg> = log.stream(&filter).take(RECORDING_ID_MESSAGES).collect::<Result<_, _>>()?;
    let Some(first) = head.first().map(|m| m.log_time_ns) else {
        anyhow::bail!("{}: holds no messages to show", log_path.display());
    };
    let sel = viz::Selection {
        from_ns: args.from.map(|t| first + (t * 1e9) as u64),
        to_ns: args.to.map(|t| first + (t * 1e9) as u64),
        robot: args.robot,
    };
    let id = viz::recording_id(&head);
    drop(head);
    // A served stream runs until a signal, which may come as soon as the
    // port listens: the handler is there first.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if args.target.serve {
        for signal in super::ENDING_SIGNALS {
            signal_hook::flag::register(signal, stop.clone()).context("installing the signal handler")?;
        }
    }
    let inputs = [args.log.as_path(), log_path.as_path()];
    let rrd = RrdDefault { path: args.log.with_extension("rrd"), inputs: &inputs, force: args.force };
    let (rec, opened) = open(&args.target, &id, &rrd)?;
    let origin = log_path.display().to_string();
    let meta = report.metadata.get(METADATA_NAME).cloned().unwrap_or_default();
    // A fork's log beside its what-if's index draws its siblings too.
    let whatif = match whatif {
        Some(folder) => Some(folder),
        None if meta.contains_key("whatif_side") => super::whatif_rrd::folder(log_path.parent().unwrap_or(Path::new(".")))?,
        None => None,
    };
    let (field, thresholds) = match args.field.definitions()? {
        Some(given) => given,
        None => definitions(&origin, &meta)?,
    };
    // The camera overlays go through the log's own vision geometry.
    let camera = crate::config::RunConfig::from_metadata(&origin, &meta).ok().and_then(|run| setup_of(&run).camera);
    let has = |topic: crate::msg::Topic| report.channels.values().any(|c| c.topic == topic.name());
    let tracks_from_snapshots = has(crate::msg::Topic::VisionSnapshot) && !has(crate::msg::Topic::EstimatorWorld);
    let setup = viz::LogSetup { field, thresholds, camera, tracks_from_snapshots };
    let frames = viz::stream_log(&rec, log.stream(&filter), sel, &setup).with_context(|| origin.clone())?;
    say!("drawn:    {frames} frames of {} as recording {id}", log_path.display());
    if let Some(folder) = &whatif {
        let start = super::whatif_rrd::recorded_ball(&log, folder.at_ns, folder.at_ns + 1)?.first().copied().unwrap_or(folder.start);
        let recorded = match &folder.log {
            Some(p) if p != &log_path => super::whatif_rrd::recorded_ball(&LogFile::open(p)?, folder.at_ns.saturating_sub(3_000_000_000), u64::MAX)?,
            _ => Vec::new(),
        };
        super::whatif_rrd::draw(&rec, &recorded, start, folder.at_ns, &folder.ghosts).with_context(|| origin.clone())?;
        say!("ghosts:   {} forks from {:.2} s (field/whatif)", folder.ghosts.len(), folder.at_ns as f64 * 1e-9);
    }
    if matches!(opened, Opened::Served(_)) {
        say!("serving on 127.0.0.1 only until Ctrl-C; open a browser viewer on the URL below");
        close_served(&rec, &opened, &stop)?;
        return Ok(ExitCode::SUCCESS);
    }
    close(rec, opened)?;
    Ok(ExitCode::SUCCESS)
}

/// The log `view` draws, and the what-if whose ghosts it draws over it:
/// a what-if's folder (`whatif -o DIR`) is its recorded match with every
/// fork's ball.
fn what_to_view(given: &Path) -> anyhow::Result<(PathBuf, Option<super::whatif_rrd::Folder>)> {
    if !given.is_dir() {
        return Ok((given.to_path_buf(), None));
    }
    let Some(folder) = super::whatif_rrd::folder(given)? else {
        anyhow::bail!("{}: is a folder without whatif.json; view takes a log, or the folder of a what-if (whatif -o DIR)", given.display());
    };
    let Some(log) = folder.log.clone() else {
        anyhow::bail!(
            "{}: its whatif.json names the recorded log {}, which is not there (as named, in the folder or beside it)",
            given.display(),
            folder.log_named
        );
    };
    Ok((log, Some(folder)))
}

/// Keep the server up until a signal (the edge may wait on the clock).
fn close_served(rec: &rerun::RecordingStream, opened: &Opened, stop: &std::sync::atomic::AtomicBool) -> anyhow::Result<()> {
    if let Opened::Served(url) = opened {
        say!("serving:  {url}");
    }
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(200));
    }
    rec.flush_blocking().context("flushing the served stream")?;
    Ok(())
}

