//! `mi20 recover`: rewrite a damaged or unfinished log.

use std::process::ExitCode;

use super::RecoverArgs;
use crate::log::{recover, RecoveryReport, ScanEnd};

pub fn run(args: RecoverArgs) -> anyhow::Result<ExitCode> {
    let out = super::output::Output::create(&args.output, &[args.input.as_path()], args.force)?;
    let r = recover(&args.input, out.partial())?;
    out.commit()?;
    let of = r.promised.map_or(String::new(), |p| format!(" of the {p} its summary promises"));
    say!("recovered {} messages{of} on {} channels ({})", r.messages_recovered, r.topics.len(), span(&r));
    for l in &r.lost {
        let when = match (l.start_ns, l.end_ns) {
            (Some(a), Some(b)) => format!(", log time {:.3} s to {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9),
            _ => String::new(),
        };
        let held = if l.messages.is_empty() {
            String::new()
        } else {
            let total: u64 = l.messages.values().sum();
            let on: Vec<String> = l.messages.iter().map(|(c, n)| format!("{n} on {c}")).collect();
            format!(", {total} messages ({})", on.join(", "))
        };
        say!("lost:     {} bytes at byte {}{when}{held}: {}", l.bytes, l.offset, l.reason);
    }
    match &r.end {
        ScanEnd::Complete => say!("the input was complete: nothing was lost"),
        ScanEnd::Unfinished { offset } => say!(
            "the input's writer was stopped at byte {offset}, before its summary: {} bytes of a record it was writing are lost; \
             messages it had not yet flushed were never in the file",
            r.bytes_lost
        ),
        ScanEnd::Truncated { offset, reason } => say!(
            "lost {} bytes ({:.1} % of the input) after byte {offset}: {reason}",
            r.bytes_lost,
            100.0 * r.lost_fraction()
        ),
    }
    say!("written:  {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// The match times a rewritten log spans, as `recover`, `cut` and `filter`
/// print them.
pub(super) fn span(r: &RecoveryReport) -> String {
    match (r.first_log_time_ns, r.last_log_time_ns) {
        (Some(a), Some(b)) => format!("{:.3} s to {:.3} s", a as f64 * 1e-9, b as f64 * 1e-9),
        _ => "no messages".to_owned(),
    }
}
