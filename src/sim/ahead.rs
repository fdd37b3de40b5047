//! The simulated world on its own thread, running ahead of the pipeline.
//!
//! A radio packet sent at frame j moves the wheels one dead time later, so
//! the world's step to frame k needs only the packets of frames up to
//! k − 1 − a, where a = ⌊(dead time − 1 ns) / frame period⌋. With the
//! default 99 ms and 30 ms frames the world may run three frames ahead:
//! while the pipeline reads frame k's image, the world already simulates,
//! renders and encodes frame k + 1. That is how a real camera works too, and
//! on two cores it nearly halves the time of a match with images.
//!
//! The result is the same match, bit for bit, as stepping the world in
//! line: the world waits for every packet it needs, receives packets in the
//! order they were sent, and a packet that arrives early only waits in the
//! receiver's queue until it falls due.

use std::sync::mpsc;

use crate::msg::v1::RadioPacket;
use crate::msg::Msg;
use crate::runtime::{Ctx, StageError};

/// A world that can run ahead of the pipeline by its dead time.
pub trait World: Send {
    /// The delay from a radio packet's send time to its effect, ns.
    fn dead_time_ns(&self) -> u64;
    /// Take a packet off the air (it takes effect one dead time after it
    /// was sent).
    fn receive(&mut self, radio: &RadioPacket);
    /// Advance to `ctx` and produce the frame's messages.
    fn frame(&mut self, ctx: &Ctx) -> Result<Vec<Msg>, StageError>;
    /// Draw the world's noise (the camera's, the referee's) from `seed`
    /// from now on. A world without noise ignores it.
    fn reseed(&mut self, _seed: u64) {}
    /// Hand the opponent to `opponent` from now on: it is warmed over the
    /// world's frames in `warm_up` (oldest first, as a log holds them) and
    /// its packets of the last dead time are on the air, the old
    /// opponent's taken off.
    fn swap_opponent(&mut self, _opponent: &crate::sim::opponent::OpponentFactory, _warm_up: &[crate::sim::fork::WarmFrame]) -> Result<(), StageError> {
        Err(StageError::failed("this world cannot change its opponent during a match"))
    }
}

/// A change to the world from the pipeline's side, made just before it
/// steps to a given frame (see [`WorldThread::change`]).
pub type Change = Box<dyn FnOnce(&mut dyn World) -> Result<(), StageError> + Send>;

/// What the pipeline sends the world thread.
enum ToWorld {
    /// The radio packet of one finished frame (`None` when it sent none).
    Radio(Option<RadioPacket>),
    /// A change, made before the world steps to the frame.
    Change(u64, Change),
}

/// How many frames a world with this dead time may run ahead.
pub fn frames_ahead(dead_time_ns: u64, period_ns: u64) -> u64 {
    dead_time_ns.saturating_sub(1) / period_ns.max(1)
}

/// Frames the world thread may hold finished: as many as it runs ahead,
/// never more than the match has (a 0-frame match once sized its queue from
/// a 1 ns fallback period and took 8.6 GB).
pub fn queue_capacity(frames: u64, ahead: u64) -> usize {
    usize::try_from(ahead.min(frames)).unwrap_or(usize::MAX - 1) + 1
}

/// The world thread's handle: send each frame's radio packet, receive each
/// frame's world messages.
pub struct WorldThread {
    /// One radio entry per frame the pipeline finished, and the changes.
    radio: Option<mpsc::Sender<ToWorld>>,
    frames: mpsc::Receiver<Result<Vec<Msg>, StageError>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// How many frames the world may run ahead.
    ahead: u64,
}

impl WorldThread {
    /// Run `world` for the frames `ctx_of(0..frames)` on a new thread.
    pub fn spawn(world: Box<dyn World>, frames: u64, ctx_of: impl Fn(u64) -> Ctx + Send + 'static) -> WorldThread {
        // The period from the clock itself, whatever the number of frames;
        // the queue never holds more frames than the match has.
        let period = ctx_of(1).log_time_ns.saturating_sub(ctx_of(0).log_time_ns).max(1);
        let ahead = frames_ahead(world.dead_time_ns(), period);
        WorldThread::spawn_ahead(world, frames, ahead, ctx_of)
    }

    /// Run `world` on a new thread no more than `ahead` frames ahead of
    /// the pipeline (at most its dead time allows): 0 steps it in line, so
    /// that a change sent after frame k acts from frame k + 1.
    pub fn spawn_ahead(mut world: Box<dyn World>, frames: u64, ahead: u64, ctx_of: impl Fn(u64) -> Ctx + Send + 'static) -> WorldThread {
        let (radio_tx, radio_rx) = mpsc::channel::<ToWorld>();
        let period = ctx_of(1).log_time_ns.saturating_sub(ctx_of(0).log_time_ns).max(1);
        let ahead = ahead.min(frames_ahead(world.dead_time_ns(), period));
        let (frame_tx, frame_rx) = mpsc::sync_channel(queue_capacity(frames, ahead));
        let thread = std::thread::Builder::new()
            .name("mi20 world".to_owned())
            .spawn(move || {
                let mut received: u64 = 0;
                let mut changes: Vec<(u64, Change)> = Vec::new();
                let take = |m: ToWorld, world: &mut Box<dyn World>, received: &mut u64, changes: &mut Vec<(u64, Change)>| match m {
                    ToWorld::Radio(p) => {
                        if let Some(p) = p {
                            world.receive(&p);
                        }
                        *received += 1;
                    }
                    ToWorld::Change(at, change) => changes.push((at, change)),
                };
                for k in 0..frames {
                    // Step k needs the packets of frames 0 ..= k - 1 - ahead.
                    let needed = k.saturating_sub(ahead);
                    while received < needed {
                        match radio_rx.recv() {
                            Ok(m) => take(m, &mut world, &mut received, &mut changes),
                            Err(_) => return,
                        }
                    }
                    // Take whatever else has arrived, in order: it only waits in the queue.
                    while let Ok(m) = radio_rx.try_recv() {
                        take(m, &mut world, &mut received, &mut changes);
                    }
                    // A change for frame k was sent before the packet of
                    // frame k - 1 - ahead, so it is here.
                    let mut failed = None;
                    for (_, change) in extract_due(&mut changes, k) {
                        if let Err(e) = change(world.as_mut()) {
                            failed = Some(e);
                        }
                    }
                    if let Some(e) = failed {
                        let _ = frame_tx.send(Err(e));
                        return;
                    }
                    let out = world.frame(&ctx_of(k));
                    let failed = out.is_err();
                    if frame_tx.send(out).is_err() || failed {
                        return;
                    }
                }
            })
            .ok();
        WorldThread { radio: Some(radio_tx), frames: frame_rx, thread, ahead }
    }

    /// How many frames the world may run ahead of the pipeline.
    pub fn ahead(&self) -> u64 {
        self.ahead
    }

    /// Make `change` to the world just before it steps to frame `at`
    /// (counted as `spawn`'s `ctx_of` counts). Sent before the packet of
    /// frame `at - 1 - ahead`, it is there in time whatever the threads'
    /// speeds: the world cannot step to `at` without that packet.
    pub fn change(&self, at: u64, change: Change) {
        if let Some(tx) = &self.radio {
            let _ = tx.send(ToWorld::Change(at, change));
        }
    }

    /// The next frame's world messages.
    pub fn next_frame(&self) -> Result<Vec<Msg>, StageError> {
        self.frames.recv().map_err(|_| StageError::failed("the world thread stopped".to_owned()))?
    }

    /// The radio packet of the frame the pipeline just finished (`None`
    /// when it sent none), for the world's robots. Call once per frame.
    pub fn send_radio(&self, packet: Option<RadioPacket>) {
        if let Some(tx) = &self.radio {
            let _ = tx.send(ToWorld::Radio(packet));
        }
    }
}

impl Drop for WorldThread {
    fn drop(&mut self) {
        // Closing both channels ends the thread wherever it waits.
        self.radio = None;
        if let Some(t) = self.thread.take() {
            drop(std::mem::replace(&mut self.frames, mpsc::sync_channel(0).1));
            let _ = t.join();
        }
    }
}

/// The changes of `changes` due at frame `k` (and any overdue), in the
/// order they were sent.
fn extract_due(changes: &mut Vec<(u64, Change)>, k: u64) -> Vec<(u64, Change)> {
    let (due, later) = std::mem::take(changes).into_iter().partition(|(at, _)| *at <= k);
    *changes = later;
    due
}

/// The messages of a world's Stage output, for [`World::frame`].
pub fn msgs(output: impl crate::runtime::IntoMsgs) -> Vec<Msg> {
    let mut out = Vec::new();
    output.into_msgs(&mut out);
    out
}

/// The `Stage` and [`World`] impls every simulated world shares: in line,
/// the world slot takes last frame's radio packet and steps; on the world
/// thread, packets and frames come separately. The world needs
/// `config.dead_time_ms`, `last_time_ns`, a receiver field, `frame_parts`
/// and `reset_world`.
macro_rules! world_stage {
    ($world:ty, $receiver:ident $(, $extra:item)*) => {
        impl $crate::runtime::Stage for $world {
            /// The newest radio packet: last frame's, since radio runs after the world.
            type Input = $crate::runtime::Latest<$crate::msg::v1::RadioPacket>;
            type Output = (
                $crate::sim::camera::Picture,
                $crate::msg::v1::CameraFrame,
                $crate::msg::v1::SimTruth,
                Vec<$crate::msg::v1::GameEvent>,
            );

            fn step(
                &mut self,
                ctx: &$crate::runtime::Ctx,
                $crate::runtime::Latest(radio): Self::Input,
            ) -> Result<Self::Output, $crate::runtime::StageError> {
                if let Some(radio) = &radio {
                    $crate::sim::ahead::World::receive(self, radio);
                }
                self.frame_parts(ctx)
            }

            fn reset(&mut self) {
                self.reset_world();
            }
        }

        impl $crate::sim::ahead::World for $world {
            fn dead_time_ns(&self) -> u64 {
                (self.config.dead_time_ms * 1e6).round() as u64
            }

            fn receive(&mut self, radio: &$crate::msg::v1::RadioPacket) {
                let now = self.last_time_ns.unwrap_or(0);
                self.$receiver.receive(now, radio);
            }

            fn frame(&mut self, ctx: &$crate::runtime::Ctx) -> Result<Vec<$crate::msg::Msg>, $crate::runtime::StageError> {
                Ok($crate::sim::ahead::msgs(self.frame_parts(ctx)?))
            }

            $($extra)*
        }
    };
}
pub(crate) use world_stage;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_queue_holds_the_frames_run_ahead_and_never_more_than_the_match() {
        // 99 ms of dead time at 30 ms a frame: three frames ahead.
        let ahead = frames_ahead(99_000_000, 30_000_000);
        assert_eq!(ahead, 3);
        assert_eq!(queue_capacity(20_000, ahead), 4);
        // A match of no frame or one frame holds at most that.
        assert_eq!(queue_capacity(0, ahead), 1);
        assert_eq!(queue_capacity(1, ahead), 2);
        // Even with a period of 1 ns (99 million frames ahead).
        assert_eq!(queue_capacity(0, frames_ahead(99_000_000, 1)), 1);
    }
}
