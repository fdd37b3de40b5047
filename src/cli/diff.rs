//! `mi20 diff`: compare two runs of a match.

use std::process::ExitCode;

use crate::field::FieldGeometry;
use crate::log::{Filter, LogFile, LoggedMsg, METADATA_NAME};
use crate::msg::Topic;
use crate::stats::diff::{diff, split_replay};
use crate::stats::{compute, Thresholds};
use crate::stats::files::definitions;

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The first log, or a replay output holding both runs.
    pub a: PathBuf,
    /// The second log.
    pub b: Option<PathBuf>,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    pub json: bool,
}


/// Every channel but the camera's frames, original and replayed.
fn filter() -> Filter {
    use crate::msg::Topic;
    let mut f = Filter::topics(&Topic::ALL.into_iter().filter(|t| !matches!(t, Topic::CameraImage | Topic::CameraVideo)).collect::<Vec<_>>());
    if let Some(channels) = f.channels.as_mut() {
        let replayed: Vec<String> = channels.iter().map(|c| format!("/replay{c}")).collect();
        channels.extend(replayed);
    }
    f
}

/// The messages of a log, and the field and thresholds its statistics are
/// counted with.
fn read(path: &std::path::Path) -> anyhow::Result<(Vec<LoggedMsg>, (FieldGeometry, Thresholds))> {
    let log = LogFile::open(path)?;
    let (messages, report) = log.read(&filter())?;
    super::readable(&log, &report)?;
    if messages.is_empty() {
        anyhow::bail!("{}: holds no messages to compare", path.display());
    }
    let definitions = definitions(&path.display().to_string(), &report.metadata.get(METADATA_NAME).cloned().unwrap_or_default())?;
    Ok((messages, definitions))
}

/// Only the channels a log recorded itself (none of a replay's).
fn originals(msgs: Vec<LoggedMsg>) -> Vec<LoggedMsg> {
    msgs.into_iter().filter(|m| Topic::from_name(&m.channel).is_some()).collect()
}

pub fn run(args: DiffArgs) -> anyhow::Result<ExitCode> {
    let (a, b, names, (da, db), compared) = match &args.b {
        Some(b) => {
            let ((msgs_a, da), (msgs_b, db)) = (read(&args.a)?, read(b)?);
            let names = (args.a.display().to_string(), b.display().to_string());
            // `diff ORIGINAL REPLAY`: the replay's own channels are what a
            // user means, not the original ones it carries along.
            let b_replayed = msgs_b.iter().any(|m| m.channel.starts_with("/replay/"));
            let a_replayed = msgs_a.iter().any(|m| m.channel.starts_with("/replay/"));
            let side = |msgs: Vec<LoggedMsg>, replayed: bool| if replayed { split_replay(&msgs).1 } else { originals(msgs) };
            let compared = match (a_replayed, b_replayed) {
                (false, false) => "the recorded channels of both".to_owned(),
                (false, true) => "a's recorded channels against b's replayed ones (/replay/...)".to_owned(),
                (true, false) => "a's replayed channels (/replay/...) against b's recorded ones".to_owned(),
                (true, true) => "the replayed channels (/replay/...) of both".to_owned(),
            };
            (side(msgs_a, a_replayed), side(msgs_b, b_replayed), names, (da, db), compared)
        }
        None => {
            let (all, d) = read(&args.a)?;
            if !all.iter().any(|m| m.channel.starts_with("/replay/")) {
                anyhow::bail!("{}: has no /replay/... channels to compare with; give a second log", args.a.display());
            }
            let (orig, replayed) = split_replay(&all);
            (orig, replayed, ("original".to_owned(), "replayed".to_owned()), (d, d), "the recorded channels with the replayed ones (/replay/...)".to_owned())
        }
    };
    let (ra, rb): (Vec<&LoggedMsg>, Vec<&LoggedMsg>) = (a.iter().collect(), b.iter().collect());
    let d = diff(&ra, &rb);
    let (sa, sb) = (compute(&a, &da.0, &da.1), compute(&b, &db.0, &db.1));
    if args.json {
        let v = serde_json::json!({ "a": names.0, "b": names.1, "compared": compared, "diff": d, "stats": { "a": sa, "b": sb } });
        say!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    say!("a: {}\nb: {}\ncomparing {compared}", names.0, names.1);
    match &d.first_divergence {
        Some(f) => say!(
            "first divergence: {:.3} s on {}{}",
            f.time_s,
            f.channel,
            f.robot_id.map(|r| format!(", robot {r}")).unwrap_or_default()
        ),
        None => say!("no divergence: every compared channel is identical"),
    }
    say!("{:<24} {:>9} {:>9}", "channel", "compared", "differ");
    for (c, (n, k)) in &d.channels {
        say!("{c:<24} {n:>9} {k:>9}");
    }
    if !d.robots.is_empty() {
        say!("{:<6} {:>10} {:>16} {:>22}", "robot", "same plan", "target apart", "plan switches/min a b");
        for (id, r) in &d.robots {
            say!(
                "{id:<6} {:>9.1}% {:>13.1} mm {:>14.1} {:>6.1}",
                r.same_plan_share * 100.0,
                r.mean_target_distance_mm,
                r.plan_switches_per_minute[0],
                r.plan_switches_per_minute[1]
            );
        }
    }
    say!("state changes: a {}, b {}", d.transitions_fired[0], d.transitions_fired[1]);
    let team = |s: &crate::stats::MatchStats, t: &str| s.teams.get(t).cloned().unwrap_or_default();
    say!("{:<24} {:>10} {:>10}", "statistics", "a", "b");
    for t in ["home", "away"] {
        say!("{:<24} {:>10} {:>10}", format!("{t} goals"), team(&sa, t).goals, team(&sb, t).goals);
        say!("{:<24} {:>10.3} {:>10.3}", format!("{t} shots/s"), team(&sa, t).shots_per_second, team(&sb, t).shots_per_second);
        say!("{:<24} {:>9.0}% {:>9.0}%", format!("{t} possession"), team(&sa, t).possession * 100.0, team(&sb, t).possession * 100.0);
    }
    say!("{:<24} {:>10} {:>10}", "stuck events", sa.stuck_events.count, sb.stuck_events.count);
    Ok(ExitCode::SUCCESS)
}
