//! Replay engine: steps a pipeline over recorded messages, one frame per
//! distinct log time. Never opens files and knows no file format: messages
//! come from any iterator, so a reader can stream them chunk by chunk.

use super::{Ctx, Runner, Sink, StageError};
use crate::msg::Msg;

/// What a replay went through.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplaySummary {
    pub frames: u64,
    pub messages_in: u64,
}

/// Feed `messages` (log time and message, in log-time order) through
/// `runner`, frame by frame. A message whose header names a frame starts
/// that frame's number; otherwise frames count on. An error from the source
/// ends the replay with that error.
pub fn replay<E: std::fmt::Display>(
    runner: &mut Runner,
    messages: impl IntoIterator<Item = Result<(u64, Msg), E>>,
    sink: &mut dyn Sink,
) -> Result<ReplaySummary, StageError> {
    let mut summary = ReplaySummary::default();
    let mut next_frame = 0u64;
    let mut group: Vec<Msg> = Vec::new();
    let mut group_time = None;
    let mut flush = |group: &mut Vec<Msg>, t: u64, summary: &mut ReplaySummary| -> Result<(), StageError> {
        let frame = group.iter().find_map(|m| m.header().map(|h| h.frame)).unwrap_or(next_frame);
        runner.step(&Ctx::new(frame, t), group, sink)?;
        summary.frames += 1;
        summary.messages_in += group.len() as u64;
        next_frame = frame + 1;
        group.clear();
        Ok(())
    };
    for item in messages {
        let (t, msg) = item.map_err(|e| StageError::Source { reason: e.to_string() })?;
        if let Some(previous) = group_time
            && previous != t
        {
            flush(&mut group, previous, &mut summary)?;
        }
        group_time = Some(t);
        group.push(msg);
    }
    if let Some(t) = group_time {
        flush(&mut group, t, &mut summary)?;
    }
    Ok(summary)
}
