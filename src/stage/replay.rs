//! Replay engine: steps a pipeline over logged messages, one frame per
//! distinct log time. Never opens files.

use super::{Ctx, Runner, Sink, StageError};
use crate::log::LoggedMsg;
use crate::msg::{Msg, Topic};

/// What a replay went through.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplaySummary {
    pub frames: u64,
    pub messages_in: u64,
}

/// Feed `messages` (in log-time order) through `runner`, frame by frame.
/// Only unprefixed channels are inputs: the `/replay/...` channels of an
/// earlier replay are not fed again.
pub fn replay(runner: &mut Runner, messages: &[LoggedMsg], sink: &mut dyn Sink) -> Result<ReplaySummary, StageError> {
    let inputs: Vec<&LoggedMsg> =
        messages.iter().filter(|m| Topic::from_name(&m.channel).is_some()).collect();
    let mut summary = ReplaySummary::default();
    let mut frame_counter = 0u64;
    let mut i = 0;
    while i < inputs.len() {
        let t = inputs[i].log_time_ns;
        let mut j = i;
        while j < inputs.len() && inputs[j].log_time_ns == t {
            j += 1;
        }
        let group: Vec<Msg> = inputs[i..j].iter().map(|m| m.msg.clone()).collect();
        let frame = group.iter().find_map(|m| m.header().map(|h| h.frame)).unwrap_or(frame_counter);
        runner.step(&Ctx::new(frame, t), &group, sink)?;
        summary.frames += 1;
        summary.messages_in += group.len() as u64;
        frame_counter = frame + 1;
        i = j;
    }
    Ok(summary)
}
