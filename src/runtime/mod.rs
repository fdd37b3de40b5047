//! The Stage trait and the pipeline runner. Live, simulated and replayed runs
//! share one loop: [`Runner::step`] steps every slot of a [`Pipeline`] once
//! per camera frame. Never opens files and never reads a clock: time comes in
//! through [`Ctx`].
//!
//! Stages exchange messages through a [`Board`] that holds the latest message
//! of every topic. A stage declares what it reads with its `Input` type
//! ([`Current`] for this frame's message, [`Latest`] for the newest one from
//! any frame, so a closed loop such as the simulator reading last frame's
//! radio packets falls out of the same rule) and what it writes with its
//! `Output` type.
//!
//! In replay each slot is either *recorded* (the logged channel is re-emitted
//! and fed downstream) or *run* (recomputed by an implementation picked by
//! name from the [`Registry`]).

mod board;
mod pipeline;
mod registry;
pub mod replay;
#[cfg(test)]
mod tests;

pub use board::{Board, Current, FromBoard, IntoMsgs, Latest};
pub use pipeline::{Pipeline, Runner, Sink, SinkError, Slot, SlotMode, SlotPlan, VecSink};
pub use registry::{Factory, Registry};

use crate::msg::Topic;

/// Where the pipeline is in the match. Taken from the log or the frame
/// source, never from the operating system's clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Ctx {
    /// Camera frame number, from 0.
    pub frame: u64,
    /// Log time in nanoseconds since the start of the match.
    pub log_time_ns: u64,
}

impl Ctx {
    pub fn new(frame: u64, log_time_ns: u64) -> Ctx {
        Ctx { frame, log_time_ns }
    }

    /// Log time in seconds.
    pub fn time_s(&self) -> f64 {
        self.log_time_ns as f64 * 1e-9
    }

    /// The header every message of this frame carries.
    pub fn header(&self) -> Option<crate::msg::v1::Header> {
        crate::msg::header(self.frame, self.log_time_ns)
    }
}

/// A stage of the pipeline: a value with one method that does the work.
///
/// Modelled on copper's `CuTask`: associated input and output types, and a
/// no-op `reset` hook.
pub trait Stage: Send {
    type Input: FromBoard;
    type Output: IntoMsgs;

    fn step(&mut self, ctx: &Ctx, input: Self::Input) -> Result<Self::Output, StageError>;

    /// Forget all state, as at the start of a match.
    fn reset(&mut self) {}

    /// This frame's logged outputs stand in for a step (a warm-up from a
    /// log, [`Runner::warm`]): a stage whose state follows its own outputs
    /// takes it up from them. By default the state does not move.
    fn stand_in(&mut self, _logged: &[crate::msg::Msg]) {}
}

/// Errors of stages and of the runner.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error("slot {slot:?} needs {topic} in frame {frame}, but no stage or log provided it")]
    MissingInput { slot: String, topic: Topic, frame: u64 },
    #[error("slot {slot:?} has no implementation {name:?}; known: {known}")]
    UnknownImplementation { slot: String, name: String, known: String },
    #[error("no slot is called {slot:?}; slots: {known}")]
    UnknownSlot { slot: String, known: String },
    #[error("{slot} {implementation}: configuration: {reason}")]
    Config { slot: String, implementation: String, reason: String },
    #[error("{slot} {implementation} at frame {frame}: {reason}")]
    Failed { slot: String, implementation: String, frame: u64, reason: String },
    #[error("slot {slot:?} produced {topic}, which it does not declare")]
    UndeclaredOutput { slot: String, topic: Topic },
    #[error("reading the recorded messages: {reason}")]
    Source { reason: String },
    #[error("writing {channel} at frame {frame}: {source}")]
    Sink { channel: String, frame: u64, source: pipeline::SinkError },
}

impl StageError {
    /// A stage failed with a reason in words; the runner fills in the names.
    pub fn failed(reason: impl Into<String>) -> StageError {
        StageError::Failed { slot: String::new(), implementation: String::new(), frame: 0, reason: reason.into() }
    }
}

/// A stage behind a trait object, as the runner holds it.
pub trait DynStage: Send {
    /// Name of the implementation, as the registry knows it.
    fn implementation(&self) -> &str;
    /// Every topic the stage reads.
    fn inputs(&self) -> Vec<Topic>;
    /// The topics it cannot run without.
    fn required_inputs(&self) -> Vec<Topic>;
    fn outputs(&self) -> Vec<Topic>;
    fn run(&mut self, ctx: &Ctx, board: &Board) -> Result<Vec<crate::msg::Msg>, StageError>;
    fn reset(&mut self);
    /// [`Stage::stand_in`].
    fn stand_in(&mut self, logged: &[crate::msg::Msg]);
}

struct Named<S> {
    implementation: String,
    stage: S,
}

impl<S: Stage> DynStage for Named<S> {
    fn implementation(&self) -> &str {
        &self.implementation
    }

    fn inputs(&self) -> Vec<Topic> {
        S::Input::topics()
    }

    fn required_inputs(&self) -> Vec<Topic> {
        S::Input::required_topics()
    }

    fn outputs(&self) -> Vec<Topic> {
        S::Output::topics()
    }

    fn run(&mut self, ctx: &Ctx, board: &Board) -> Result<Vec<crate::msg::Msg>, StageError> {
        let input = S::Input::from_board(board).map_err(|topic| StageError::MissingInput {
            slot: String::new(),
            topic,
            frame: ctx.frame,
        })?;
        let mut out = Vec::new();
        self.stage.step(ctx, input)?.into_msgs(&mut out);
        Ok(out)
    }

    fn reset(&mut self) {
        self.stage.reset();
    }

    fn stand_in(&mut self, logged: &[crate::msg::Msg]) {
        self.stage.stand_in(logged);
    }
}

/// Box a stage under an implementation name.
pub fn boxed<S: Stage + 'static>(implementation: &str, stage: S) -> Box<dyn DynStage> {
    Box::new(Named { implementation: implementation.to_owned(), stage })
}
