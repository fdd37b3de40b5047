//! `mi20 view`: a recorded match in the Rerun viewer, through the Rerun
//! edge of [`super::rerun`].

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
    let log = LogFile::open(&args.log)?;
    // A first walk checks the whole file (and reads nothing into memory), so
    // a damaged log is refused before the viewer opens; then the messages
    // stream through chunk by chunk.
    let report = log.scan(|_| Ok(()))?;
    log.require_readable(&report)?;
    if let Some(w) = report.unfinished_warning(log.path()) {
        eprintln!("warning: {w}");
    }
    let filter = Filter::default();
    let head: Vec<LoggedMsg> = log.stream(&filter).take(RECORDING_ID_MESSAGES).collect::<Result<_, _>>()?;
    let Some(first) = head.first().map(|m| m.log_time_ns) else {
        anyhow::bail!("{}: holds no messages to show", args.log.display());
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
    let inputs = [args.log.as_path()];
    let rrd = RrdDefault { path: args.log.with_extension("rrd"), inputs: &inputs, force: args.force };
    let (rec, opened) = open(&args.target, &id, &rrd)?;
    let origin = args.log.display().to_string();
    let meta = report.metadata.get(METADATA_NAME).cloned().unwrap_or_default();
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
    say!("drawn:    {frames} frames of {} as recording {id}", args.log.display());
    if matches!(opened, Opened::Served(_)) {
        say!("serving on 127.0.0.1 only until Ctrl-C; open a browser viewer on the URL below");
        close_served(&rec, &opened, &stop)?;
        return Ok(ExitCode::SUCCESS);
    }
    close(rec, opened)?;
    Ok(ExitCode::SUCCESS)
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

