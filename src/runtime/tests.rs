//! Tests of the runner, the board, slots and the registry with small stages
//! of their own: a counting source, a doubler and an accumulator.

use super::*;
use crate::msg::v1::{CameraFrame, GameEvent, SimTruth, Snapshot};
use crate::msg::Msg;

/// Source: a CameraFrame whose width counts frames.
struct Counter(u32);
impl Stage for Counter {
    type Input = ();
    type Output = CameraFrame;
    fn step(&mut self, ctx: &Ctx, _: ()) -> Result<CameraFrame, StageError> {
        self.0 += 1;
        Ok(CameraFrame { header: ctx.header(), width_px: self.0, ..Default::default() })
    }
    fn reset(&mut self) {
        self.0 = 0;
    }
}

/// Reads this frame's CameraFrame, writes a SimTruth whose dead time is
/// `factor` times the width.
struct Scale(f64);
impl Stage for Scale {
    type Input = Current<CameraFrame>;
    type Output = SimTruth;
    fn step(&mut self, ctx: &Ctx, Current(f): Current<CameraFrame>) -> Result<SimTruth, StageError> {
        Ok(SimTruth { header: ctx.header(), dead_time_s: self.0 * f64::from(f.width_px), ..Default::default() })
    }
}

/// Sums every SimTruth it has seen; also reads the latest GameEvent, which
/// nobody writes, to show `Latest` tolerates absence.
struct Sum(f64);
impl Stage for Sum {
    type Input = (Current<SimTruth>, Latest<GameEvent>);
    type Output = Option<Snapshot>;
    fn step(&mut self, ctx: &Ctx, (Current(t), Latest(e)): Self::Input) -> Result<Option<Snapshot>, StageError> {
        assert!(e.is_none());
        self.0 += t.dead_time_s;
        Ok(ctx.frame.is_multiple_of(2).then(|| Snapshot { header: ctx.header(), our_colour: self.0 as i32, ..Default::default() }))
    }
    fn reset(&mut self) {
        self.0 = 0.0;
    }
}

type TestRegistry = Registry<&'static str, ()>;

/// (channel, log time, message) as the runner emitted them.
type Emitted = Vec<(String, u64, Msg)>;

fn registry() -> TestRegistry {
    let mut r = Registry::new();
    r.register("world", "counter", "counts", |_| Ok(boxed("counter", Counter(0))));
    r.register("vision", "double", "x2", |_| Ok(boxed("double", Scale(2.0))));
    r.register("vision", "triple", "x3", |_| Ok(boxed("triple", Scale(3.0))));
    r.register("estimator", "sum", "running sum", |_| Ok(boxed("sum", Sum(0.0))));
    r
}

fn full_pipeline(vision: &str) -> Pipeline {
    let r = registry();
    let cfg = ();
    Pipeline::new(vec![
        Slot::run("world", r.build("world", "counter", &cfg).unwrap()),
        Slot::run("vision", r.build("vision", vision, &cfg).unwrap()),
        Slot::run("estimator", r.build("estimator", "sum", &cfg).unwrap()),
    ])
}

fn record(frames: u64) -> Emitted {
    let mut runner = Runner::new(full_pipeline("double"), "");
    let mut sink = VecSink::default();
    for f in 0..frames {
        runner.step(&Ctx::new(f, f * 30_000_000), &[], &mut sink).unwrap();
    }
    sink.messages
}

/// What a log of `emitted` feeds a replay.
fn source(emitted: &Emitted) -> impl Iterator<Item = Result<(u64, Msg), String>> + '_ {
    emitted.iter().map(|(_, t, m)| Ok((*t, m.clone())))
}

#[test]
fn runner_steps_every_slot_in_order_and_feeds_outputs_downstream() {
    let msgs = record(4);
    // 4 frames x (frame + truth) + snapshots on even frames.
    assert_eq!(msgs.len(), 4 * 2 + 2);
    let sums: Vec<i32> = msgs
        .iter()
        .filter_map(|(_, _, m)| match m {
            Msg::Snapshot(s) => Some(s.our_colour),
            _ => None,
        })
        .collect();
    // Sum of 2*width over frames 0 and 0..=2: 2, then 2+4+6.
    assert_eq!(sums, vec![2, 12]);
    assert!(msgs.iter().all(|(c, _, _)| !c.starts_with("/replay")));
}

#[test]
fn replay_with_the_same_implementations_reproduces_the_log() {
    let log = record(10);
    let r = registry();
    let cfg = ();
    let pipeline = Pipeline::new(vec![
        Slot::recorded("world", vec![crate::msg::Topic::CameraFrame]),
        Slot::run("vision", r.build("vision", "double", &cfg).unwrap()),
        Slot::run("estimator", r.build("estimator", "sum", &cfg).unwrap()),
    ]);
    assert_eq!(pipeline.required_recorded_topics().into_iter().collect::<Vec<_>>(), vec![crate::msg::Topic::CameraFrame]);
    let mut runner = Runner::new(pipeline, "/replay");
    let mut sink = VecSink::default();
    let summary = replay::replay(&mut runner, source(&log), &mut sink).unwrap();
    assert_eq!(summary.frames, 10);
    // Every original message is re-emitted unchanged...
    let originals: Vec<_> = sink.messages.iter().filter(|(c, _, _)| !c.starts_with("/replay")).collect();
    assert_eq!(originals.len(), log.len());
    // ...and every recomputed channel equals its original, message by message.
    for topic in ["/sim/truth", "/vision/snapshot"] {
        let original: Vec<_> = log.iter().filter(|(c, _, _)| c == topic).map(|(_, t, m)| (*t, m)).collect();
        let replayed: Vec<_> = sink
            .messages
            .iter()
            .filter(|(c, _, _)| *c == format!("/replay{topic}"))
            .map(|(_, t, m)| (*t, m))
            .collect();
        assert!(!original.is_empty());
        assert_eq!(original, replayed, "{topic}");
    }
}

#[test]
fn swapping_an_implementation_changes_only_downstream_channels() {
    let log = record(6);
    let r = registry();
    let cfg = ();
    let pipeline = Pipeline::new(vec![
        Slot::recorded("world", vec![crate::msg::Topic::CameraFrame]),
        Slot::run("vision", r.build("vision", "triple", &cfg).unwrap()),
        Slot::run("estimator", r.build("estimator", "sum", &cfg).unwrap()),
    ]);
    let plan: Vec<String> = pipeline.plan().iter().map(|p| p.to_string()).collect();
    assert!(plan[0].contains("recorded"), "{plan:?}");
    assert!(plan[1].contains("run triple"), "{plan:?}");
    let mut runner = Runner::new(pipeline, "/replay");
    let mut sink = VecSink::default();
    replay::replay(&mut runner, source(&log), &mut sink).unwrap();
    let dead_times: Vec<f64> = sink
        .messages
        .iter()
        .filter(|(c, _, _)| c == "/replay/sim/truth")
        .filter_map(|(_, _, m)| match m {
            Msg::SimTruth(t) => Some(t.dead_time_s),
            _ => None,
        })
        .collect();
    assert_eq!(dead_times, vec![3.0, 6.0, 9.0, 12.0, 15.0, 18.0]);
}

#[test]
fn a_missing_current_input_names_the_slot_topic_and_frame() {
    let r = registry();
    let pipeline = Pipeline::new(vec![Slot::run("vision", r.build("vision", "double", &()).unwrap())]);
    let mut runner = Runner::new(pipeline, "");
    let err = runner.step(&Ctx::new(5, 0), &[], &mut VecSink::default()).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("vision") && text.contains("/camera/frame") && text.contains("frame 5"), "{text}");
}

#[test]
fn registry_names_the_known_implementations_when_one_is_unknown() {
    let r = registry();
    let err = r.build("vision", "quadruple", &()).err().unwrap().to_string();
    assert!(err.contains("quadruple") && err.contains("double, triple"), "{err}");
    let err = r.build("radar", "x", &()).err().unwrap().to_string();
    assert!(err.contains("radar") && err.contains("estimator, vision, world"), "{err}");
    assert_eq!(r.implementations("vision").len(), 2);
}

#[test]
fn an_error_from_the_message_source_ends_the_replay_with_it() {
    let log = record(3);
    let mut runner = Runner::new(Pipeline::new(vec![Slot::recorded("world", vec![crate::msg::Topic::CameraFrame])]), "/replay");
    let items = source(&log).take(2).chain(std::iter::once(Err("chunk at byte 400 is damaged".to_owned())));
    let err = replay::replay(&mut runner, items, &mut VecSink::default()).unwrap_err().to_string();
    assert!(err.contains("chunk at byte 400 is damaged"), "{err}");
}

#[test]
fn reset_returns_stages_to_their_first_frame() {
    let mut runner = Runner::new(full_pipeline("double"), "");
    let mut first = VecSink::default();
    runner.step(&Ctx::new(0, 0), &[], &mut first).unwrap();
    runner.step(&Ctx::new(1, 1), &[], &mut VecSink::default()).unwrap();
    runner.reset();
    let mut again = VecSink::default();
    runner.step(&Ctx::new(0, 0), &[], &mut again).unwrap();
    assert_eq!(first.messages, again.messages);
}

/// A stage whose output type is a Vec of frames.
struct Frames;
impl Stage for Frames {
    type Input = ();
    type Output = Vec<CameraFrame>;
    fn step(&mut self, _: &Ctx, _: ()) -> Result<Vec<CameraFrame>, StageError> {
        Ok(Vec::new())
    }
}

#[test]
fn declared_topics_come_from_the_stage_types() {
    let s = boxed("frames", Frames);
    assert_eq!(s.outputs(), vec![crate::msg::Topic::CameraFrame]);
    assert!(s.inputs().is_empty());
    let sum = boxed("sum", Sum(0.0));
    assert_eq!(sum.inputs(), vec![crate::msg::Topic::SimTruth, crate::msg::Topic::GameEvents]);
    // Latest inputs are optional: a log without them can still be replayed.
    assert_eq!(sum.required_inputs(), vec![crate::msg::Topic::SimTruth]);
}

#[test]
fn a_warm_up_lets_a_logged_output_stand_in_for_a_slot_whose_input_the_frame_lacks() {
    let r = registry();
    let pipeline = Pipeline::new(vec![
        Slot::recorded("world", vec![crate::msg::Topic::CameraFrame]),
        Slot::run("vision", r.build("vision", "double", &()).unwrap()),
        Slot::run("estimator", r.build("estimator", "sum", &()).unwrap()),
    ]);
    let mut runner = Runner::new(pipeline, "");
    let logged_truth = |d: f64| Msg::SimTruth(SimTruth { dead_time_s: d, ..Default::default() });
    let frame = |w: u32| Msg::CameraFrame(CameraFrame { width_px: w, ..Default::default() });
    let mut sink = VecSink::default();
    // Frame 0 holds vision's logged output and not its input: it stands in.
    runner.warm(&Ctx::new(0, 0), &[logged_truth(100.0)], &mut sink).unwrap();
    // Frame 1 holds the input: vision runs (and the logged output, a
    // computed topic, does not reach the estimator).
    runner.warm(&Ctx::new(1, 30), &[frame(5), logged_truth(1000.0)], &mut sink).unwrap();
    // Frame 2: vision runs; the estimator has summed 100 + 10 + 2 x 1.
    runner.warm(&Ctx::new(2, 60), &[frame(1)], &mut sink).unwrap();
    let sums: Vec<i32> = sink.messages.iter().filter_map(|(_, _, m)| if let Msg::Snapshot(s) = m { Some(s.our_colour) } else { None }).collect();
    assert_eq!(sums, vec![100, 112]);
    // A plain step never stands in: without its input, vision fails.
    assert!(runner.step(&Ctx::new(3, 90), &[logged_truth(1.0)], &mut sink).is_err());
}

/// Adds each frame's width to the last total it wrote, and takes the total
/// up from a logged output that stands in for it.
struct Running(f64);
impl Stage for Running {
    type Input = Current<CameraFrame>;
    type Output = SimTruth;
    fn step(&mut self, ctx: &Ctx, Current(f): Current<CameraFrame>) -> Result<SimTruth, StageError> {
        self.0 += f64::from(f.width_px);
        Ok(SimTruth { header: ctx.header(), dead_time_s: self.0, ..Default::default() })
    }
    fn stand_in(&mut self, logged: &[Msg]) {
        for m in logged {
            if let Msg::SimTruth(t) = m {
                self.0 = t.dead_time_s;
            }
        }
    }
}

#[test]
fn a_stage_standing_in_with_its_logged_outputs_takes_up_its_state_from_them() {
    let pipeline = Pipeline::new(vec![Slot::recorded("world", vec![crate::msg::Topic::CameraFrame]), Slot::run("vision", boxed("running", Running(0.0)))]);
    let mut runner = Runner::new(pipeline, "");
    let mut sink = VecSink::default();
    runner.warm(&Ctx::new(0, 0), &[Msg::SimTruth(SimTruth { dead_time_s: 100.0, ..Default::default() })], &mut sink).unwrap();
    runner.warm(&Ctx::new(1, 30), &[Msg::CameraFrame(CameraFrame { width_px: 5, ..Default::default() })], &mut sink).unwrap();
    let totals: Vec<f64> = sink.messages.iter().filter_map(|(_, _, m)| if let Msg::SimTruth(t) = m { Some(t.dead_time_s) } else { None }).collect();
    // The logged 100 was re-emitted, then the stage went on from it.
    assert_eq!(totals, vec![100.0, 105.0]);
}
