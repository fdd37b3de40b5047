//! `mi20 explain`: why a robot did what it did.

use std::process::ExitCode;

use crate::log::{Filter, LogFile};
use crate::msg::{Msg, Topic};
use crate::strategy::explain::explain;

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct ExplainArgs {
    /// The recorded log.
    pub log: PathBuf,
    /// Robot id (0 to 4).
    #[arg(long)]
    pub robot: u32,
    /// Log time in seconds; the last decision at or before it is explained.
    #[arg(long)]
    pub at: f64,
}


pub fn run(args: ExplainArgs) -> anyhow::Result<ExitCode> {
    if !(args.at.is_finite() && args.at >= 0.0) {
        anyhow::bail!("--at must be a time in seconds, got {}", args.at);
    }
    let log = LogFile::open(&args.log)?;
    let at_ns = (args.at * 1e9).round() as u64;
    let mut filter = Filter::topics(&[Topic::StrategyDecisions]);
    filter.end_ns = Some(at_ns.saturating_add(1));
    let (messages, report) = log.read(&filter)?;
    super::readable(&log, &report)?;
    if !report.channels.values().any(|c| c.topic == Topic::StrategyDecisions.name()) {
        anyhow::bail!("{}: has no {} channel, so there is nothing to explain", args.log.display(), Topic::StrategyDecisions.name());
    }
    let Some((time_ns, decisions)) = messages.iter().rev().find_map(|m| match &m.msg {
        Msg::StrategyDecisions(d) => Some((m.log_time_ns, d)),
        _ => None,
    }) else {
        anyhow::bail!("{}: no decision at or before {:.3} s", args.log.display(), args.at);
    };
    // A time past the log's end would show its last decision as if it were then.
    if let Some(end) = log.summary_message_end_ns().or_else(|| messages.last().map(|m| m.log_time_ns))
        && at_ns > end.saturating_add(1_000_000_000)
    {
        let at = if args.at < 1e6 { args.at.to_string() } else { format!("{:e}", args.at) };
        anyhow::bail!("--at {at} s is after the end of {} ({:.3} s)", args.log.display(), end as f64 * 1e-9);
    }
    let Some(player) = decisions.players.iter().find(|p| p.robot_id == args.robot) else {
        let ids: Vec<String> = decisions.players.iter().map(|p| p.robot_id.to_string()).collect();
        anyhow::bail!("{}: robot {} made no decision at {:.3} s; robots: {}", args.log.display(), args.robot, time_ns as f64 * 1e-9, ids.join(", "));
    };
    say!("strategy {} ({}, {})", decisions.strategy, decisions.formation, decisions.tactic);
    say_text!("{}", explain(player, time_ns as f64 * 1e-9));
    Ok(ExitCode::SUCCESS)
}
