//! The sink that writes the runner's messages to a log and keeps a tally
//! for the summary printed at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;

use crate::log::LogWriter;
use crate::msg::v1::{GameEventKind, MotionEventKind, RecoveryOutcome, Score};
use crate::msg::Msg;
use crate::stage::Sink;

pub struct LogSink {
    pub writer: LogWriter<BufWriter<File>>,
    pub counts: BTreeMap<String, u64>,
    pub score: Score,
    pub goals: u64,
    pub stuck_detections: u64,
    pub recoveries_with_progress: u64,
}

impl LogSink {
    pub fn new(writer: LogWriter<BufWriter<File>>) -> LogSink {
        LogSink { writer, counts: BTreeMap::new(), score: Score::default(), goals: 0, stuck_detections: 0, recoveries_with_progress: 0 }
    }
}

impl Sink for LogSink {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), String> {
        self.writer.write_on(prefix, log_time_ns, msg).map_err(|e| e.to_string())?;
        *self.counts.entry(format!("{prefix}{}", msg.topic().name())).or_default() += 1;
        if prefix.is_empty()
            && let Msg::GameEvent(event) = msg
        {
            if let Some(score) = event.score {
                self.score = score;
            }
            if event.kind == GameEventKind::Goal as i32 {
                self.goals += 1;
            }
        }
        if prefix.is_empty()
            && let Msg::MotionEvent(event) = msg
        {
            if event.kind == MotionEventKind::StuckDetected as i32 {
                self.stuck_detections += 1;
            }
            if event.kind == MotionEventKind::RecoveryEnded as i32 && event.outcome == RecoveryOutcome::Progress as i32 {
                self.recoveries_with_progress += 1;
            }
        }
        Ok(())
    }
}
