//! Slots, the pipeline they form, and the runner that steps it.

use std::collections::BTreeSet;
use std::fmt;

use super::{Board, Ctx, DynStage, StageError};
use crate::msg::{Msg, Topic};

/// Where the runner sends every message it emits.
pub trait Sink {
    /// Emit `msg` on its topic under `prefix` ("" or for example "/replay").
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), SinkError>;
}

/// A sink could not take a message: the error of what it writes to (a
/// log file, a radio link), kept whole so its cause stays readable.
#[derive(Debug, thiserror::Error)]
#[error(transparent)]
pub struct SinkError(pub Box<dyn std::error::Error + Send + Sync>);

impl SinkError {
    pub fn new(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> SinkError {
        SinkError(e.into())
    }
}

/// A sink that keeps everything in memory, for tests and analyses.
#[derive(Default, Debug)]
pub struct VecSink {
    /// (channel name, log time, message)
    pub messages: Vec<(String, u64, Msg)>,
}

impl Sink for VecSink {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), SinkError> {
        self.messages.push((format!("{prefix}{}", msg.topic().name()), log_time_ns, msg.clone()));
        Ok(())
    }
}

/// How a slot is filled.
pub enum SlotMode {
    /// The logged channels are re-emitted and fed downstream.
    Recorded { outputs: Vec<Topic> },
    /// An implementation computes the slot's outputs.
    Run(Box<dyn DynStage>),
}

/// One position in the pipeline, such as "vision" or "strategy".
pub struct Slot {
    pub name: String,
    pub mode: SlotMode,
}

impl Slot {
    pub fn run(name: &str, stage: Box<dyn DynStage>) -> Slot {
        Slot { name: name.to_owned(), mode: SlotMode::Run(stage) }
    }

    pub fn recorded(name: &str, outputs: Vec<Topic>) -> Slot {
        Slot { name: name.to_owned(), mode: SlotMode::Recorded { outputs } }
    }

    pub fn outputs(&self) -> Vec<Topic> {
        match &self.mode {
            SlotMode::Recorded { outputs } => outputs.clone(),
            SlotMode::Run(stage) => stage.outputs(),
        }
    }
}

/// One line of the plan `--dry-run` prints.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SlotPlan {
    pub slot: String,
    /// `None` when the slot is recorded.
    pub implementation: Option<String>,
    pub inputs: Vec<Topic>,
    pub outputs: Vec<Topic>,
}

impl fmt::Display for SlotPlan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names = |t: &[Topic]| t.iter().map(|t| t.name()).collect::<Vec<_>>().join(", ");
        match &self.implementation {
            None => write!(f, "{:<10} recorded          re-emits {}", self.slot, names(&self.outputs)),
            Some(imp) => write!(
                f,
                "{:<10} run {:<14} reads {} -> writes {}",
                self.slot,
                imp,
                if self.inputs.is_empty() { "nothing".to_owned() } else { names(&self.inputs) },
                names(&self.outputs)
            ),
        }
    }
}

/// The ordered slots of a run.
#[derive(Default)]
pub struct Pipeline {
    pub slots: Vec<Slot>,
}

impl Pipeline {
    pub fn new(slots: Vec<Slot>) -> Pipeline {
        Pipeline { slots }
    }

    /// What each slot does, in order.
    pub fn plan(&self) -> Vec<SlotPlan> {
        self.slots
            .iter()
            .map(|slot| match &slot.mode {
                SlotMode::Recorded { outputs } => SlotPlan {
                    slot: slot.name.clone(),
                    implementation: None,
                    inputs: Vec::new(),
                    outputs: outputs.clone(),
                },
                SlotMode::Run(stage) => SlotPlan {
                    slot: slot.name.clone(),
                    implementation: Some(stage.implementation().to_owned()),
                    inputs: stage.inputs(),
                    outputs: stage.outputs(),
                },
            })
            .collect()
    }

    /// Topics that are computed by a run slot.
    pub fn computed_topics(&self) -> BTreeSet<Topic> {
        self.slots
            .iter()
            .filter(|s| matches!(s.mode, SlotMode::Run(_)))
            .flat_map(|s| s.outputs())
            .collect()
    }

    /// Topics that run slots cannot do without and that no run slot
    /// computes: a log replayed through this pipeline must hold them.
    pub fn required_recorded_topics(&self) -> BTreeSet<Topic> {
        let computed = self.computed_topics();
        self.slots
            .iter()
            .filter_map(|s| match &s.mode {
                SlotMode::Run(stage) => Some(stage.required_inputs()),
                SlotMode::Recorded { .. } => None,
            })
            .flatten()
            .filter(|t| !computed.contains(t))
            .collect()
    }

    /// `implementation name` per run slot, for the log's metadata.
    pub fn implementations(&self) -> Vec<(String, String)> {
        self.slots
            .iter()
            .filter_map(|s| match &s.mode {
                SlotMode::Run(stage) => Some((s.name.clone(), stage.implementation().to_owned())),
                SlotMode::Recorded { .. } => None,
            })
            .collect()
    }
}

/// Steps a pipeline frame by frame.
pub struct Runner {
    pipeline: Pipeline,
    board: Board,
    computed: BTreeSet<Topic>,
    /// Channel prefix of computed outputs: "" when recording, "/replay" when
    /// replaying, so both versions live side by side in one file.
    run_prefix: String,
}

impl Runner {
    pub fn new(pipeline: Pipeline, run_prefix: &str) -> Runner {
        let computed = pipeline.computed_topics();
        Runner { pipeline, board: Board::default(), computed, run_prefix: run_prefix.to_owned() }
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// The board after the last step, for callers that look at the state.
    pub fn board(&self) -> &Board {
        &self.board
    }

    /// Forget all stage state and every message on the board.
    pub fn reset(&mut self) {
        self.board.clear();
        for slot in &mut self.pipeline.slots {
            if let SlotMode::Run(stage) = &mut slot.mode {
                stage.reset();
            }
        }
    }

    /// Step one frame. `recorded` holds the logged messages of this frame (in
    /// replay) and is empty when every slot runs. Recorded messages are
    /// re-emitted on their own channels; those of computed topics are kept in
    /// the output but do not reach the stages.
    pub fn step(&mut self, ctx: &Ctx, recorded: &[Msg], sink: &mut dyn Sink) -> Result<(), StageError> {
        self.step_in(ctx, recorded, sink, false)
    }

    /// Step one frame of a warm-up from logged messages: a slot whose
    /// outputs the frame holds and whose inputs it does not (vision, of a
    /// frame whose image was left out) stands in with its logged outputs
    /// instead of running, and its state moves only as
    /// [`Stage::stand_in`](super::Stage::stand_in) takes them up.
    pub fn warm(&mut self, ctx: &Ctx, recorded: &[Msg], sink: &mut dyn Sink) -> Result<(), StageError> {
        self.step_in(ctx, recorded, sink, true)
    }

    fn step_in(&mut self, ctx: &Ctx, recorded: &[Msg], sink: &mut dyn Sink, stand_in: bool) -> Result<(), StageError> {
        self.board.begin_frame();
        let sink_err = |msg: &Msg, prefix: &str, source: SinkError| StageError::Sink {
            channel: format!("{prefix}{}", msg.topic().name()),
            frame: ctx.frame,
            source,
        };
        for msg in recorded {
            sink.emit("", ctx.log_time_ns, msg).map_err(|r| sink_err(msg, "", r))?;
            if !self.computed.contains(&msg.topic()) {
                self.board.put(msg.clone());
            }
        }
        for slot in &mut self.pipeline.slots {
            let SlotMode::Run(stage) = &mut slot.mode else { continue };
            let declared = stage.outputs();
            if stand_in {
                let holds = |topics: &[Topic]| recorded.iter().any(|m| topics.contains(&m.topic()));
                if holds(&declared) && !holds(&stage.inputs()) {
                    let logged: Vec<Msg> = recorded.iter().filter(|m| declared.contains(&m.topic())).cloned().collect();
                    stage.stand_in(&logged);
                    for msg in logged {
                        self.board.put(msg);
                    }
                    continue;
                }
            }
            let outputs = stage.run(ctx, &self.board).map_err(|e| name_error(e, &slot.name, stage.implementation(), ctx))?;
            for msg in outputs {
                if !declared.contains(&msg.topic()) {
                    return Err(StageError::UndeclaredOutput { slot: slot.name.clone(), topic: msg.topic() });
                }
                sink.emit(&self.run_prefix, ctx.log_time_ns, &msg).map_err(|r| sink_err(&msg, &self.run_prefix, r))?;
                self.board.put(msg);
            }
        }
        Ok(())
    }
}

/// Fill in the slot, implementation and frame the stage could not know.
fn name_error(e: StageError, slot: &str, implementation: &str, ctx: &Ctx) -> StageError {
    match e {
        StageError::MissingInput { topic, .. } => StageError::MissingInput { slot: slot.to_owned(), topic, frame: ctx.frame },
        StageError::Failed { reason, .. } => StageError::Failed {
            slot: slot.to_owned(),
            implementation: implementation.to_owned(),
            frame: ctx.frame,
            reason,
        },
        other => other,
    }
}
