//! `mi20 recover`: rewrite a damaged or unfinished log.

use std::process::ExitCode;

use super::RecoverArgs;
use crate::log::{recover, ScanEnd};

pub fn run(args: RecoverArgs) -> anyhow::Result<ExitCode> {
    if args.input == args.output
        || std::fs::canonicalize(&args.input).ok().zip(std::fs::canonicalize(&args.output).ok()).is_some_and(|(a, b)| a == b)
    {
        anyhow::bail!("{}: recover never rewrites a log in place; choose another -o", args.input.display());
    }
    let r = recover(&args.input, &args.output)?;
    let span = match (r.first_log_time_ns, r.last_log_time_ns) {
        (Some(a), Some(b)) => format!("{:.3} s to {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9),
        _ => "no messages".to_owned(),
    };
    println!("recovered {} messages on {} channels ({span})", r.messages_recovered, r.channels);
    match &r.end {
        ScanEnd::Complete => println!("the input was complete: nothing was lost"),
        ScanEnd::Unfinished { offset } => println!(
            "the input stopped cleanly at byte {offset} without a summary: nothing readable was lost; \
             messages its writer had not yet flushed were never in the file"
        ),
        ScanEnd::Truncated { offset, reason } => println!(
            "lost {} bytes ({:.1} % of the input) after byte {offset}: {reason}",
            r.bytes_lost,
            100.0 * r.lost_fraction()
        ),
    }
    println!("written:  {}", r.output.display());
    Ok(ExitCode::SUCCESS)
}
