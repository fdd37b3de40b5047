//! Forks from kick-off: a log of our own simulator re-run from its first
//! frame with its own run configuration, to the fork, and the changes made
//! there. The fork then starts from the state the match really had, all of
//! it: the physics engine's contacts, the world's noise, both teams' state
//! machines, timers and filters. What [`super::play`] reads from the log
//! and rebuilds (positions, velocities, wheel speeds; warm-ups) comes
//! close; this is exact, and with nothing changed it plays the logged
//! match on bit for bit. It costs the match up to the fork.

use std::collections::BTreeMap;

use super::{play_on, truth_ball, truth_robots, warm_frames, warms, Fork, Outcome, StartFrom, Until, WhatIfError, WARM_UP_S};
use crate::config::RunConfig;
use crate::msg::v1::SimTruth;
use crate::msg::Msg;
use crate::pipeline::{opponent_factory, warm_up, Registry, SimMatch};
use crate::runtime::{Sink, SinkError};
use crate::sim::ahead::Change;

/// Play one fork of `fork` (a moment of a log whose run was `logged`)
/// under `run` into `sink`: the logged match re-run from kick-off to the
/// fork, checked against the logged truth there, then `run`'s team, its
/// opponent and its seed take over, each only where it differs from the
/// log's. The changed team and a changed opponent warm up over the re-run's
/// last [`WARM_UP_S`]; our team's packets on the air still arrive. A seed
/// other than the log's draws the world's noise (the camera's, the
/// referee's) anew from the fork on, and the start is not perturbed: the
/// seeds of a world without noise play alike.
pub fn play_from_kickoff(registry: &Registry, logged: &RunConfig, fork: &Fork, run: &RunConfig, until: Until, sink: &mut dyn Sink) -> Result<Outcome, WhatIfError> {
    let refuse = |reason: String| WhatIfError::Refused { origin: "--from-kickoff".to_owned(), reason };
    if fork.from != StartFrom::Truth || logged.world.physics().is_none() {
        return Err(refuse("re-runs a match our simulator's physics world played (a log with /sim/truth and the world in its run configuration)".to_owned()));
    }
    let period_ns = logged.timing.frame_period_ns.max(1);
    let at_ns = fork.state.time_ns;
    let at_frame = at_ns / period_ns;
    let (frames, stop_at_stoppage) = match until {
        Until::Stoppage { frames } => (frames, true),
        Until::Frames(frames) => (frames, false),
    };
    let mut game = SimMatch::in_line(registry, logged, at_frame + 1 + frames)?;
    let mut recent = Recent { frames: BTreeMap::new(), from_ns: at_ns.saturating_sub((WARM_UP_S * 1e9) as u64), truth: None };
    for k in 0..at_frame {
        game.step(k, &mut recent)?;
    }
    game.step_held(at_frame, &mut recent)?;
    let reached = recent.truth.take().filter(|(t, _)| *t == at_ns).map(|(_, truth)| truth);
    if let Some(difference) = differs(reached.as_ref(), fork) {
        return Err(refuse(format!(
            "the match re-run from kick-off with the log's run configuration is not the logged one at {:.2} s ({difference}): \
             the log was written by another build of mi20, or with settings its run configuration does not state",
            at_ns as f64 * 1e-9
        )));
    }
    let warm = warm_frames(recent.frames, at_ns, period_ns);
    let mut changes: Vec<Change> = Vec::new();
    if let (Some((_, logged_away)), Some((_, away))) = (logged.world.physics(), run.world.physics())
        && logged_away != away
    {
        let opponent = opponent_factory(run, &away);
        let warm = warm.clone();
        changes.push(Box::new(move |world| world.swap_opponent(&opponent, &warm)));
    }
    if run.seed != logged.seed {
        let seed = run.seed;
        changes.push(Box::new(move |world| {
            world.reseed(seed);
            Ok(())
        }));
    }
    let team_of = |r: &RunConfig| (r.vision.clone(), r.estimator.clone(), r.strategy.home.clone(), r.motion.clone(), r.radio.clone());
    if team_of(run) != team_of(logged) {
        let mut team = SimMatch::team(registry, run)?;
        warm_up(&mut team, &warm)?;
        game.hand_over(team);
    }
    game.release(at_frame, changes);
    let ball = reached.as_ref().and_then(truth_ball).map_or((fork.state.ball.x_mm, fork.state.ball.y_mm), |b| (b.x_mm, b.y_mm));
    play_on(&mut game, run, at_ns, ball, at_frame + 1, frames, stop_at_stoppage, sink)
}

/// What differs between the re-run's truth at the fork and the logged
/// state, if anything.
fn differs(reached: Option<&SimTruth>, fork: &Fork) -> Option<String> {
    let Some(truth) = reached else {
        return Some("the re-run has no truth at that frame".to_owned());
    };
    let robots = truth_robots(truth);
    for logged in &fork.state.robots {
        match robots.iter().find(|r| r.team == logged.team && r.id == logged.id) {
            Some(r) if r == logged => {}
            Some(r) => {
                return Some(format!(
                    "{} robot {} at ({:.3}, {:.3}) mm, logged at ({:.3}, {:.3}) mm",
                    r.team.name(),
                    r.id,
                    r.x_mm,
                    r.y_mm,
                    logged.x_mm,
                    logged.y_mm
                ))
            }
            None => return Some(format!("{} robot {} is not in the re-run", logged.team.name(), logged.id)),
        }
    }
    match truth_ball(truth) {
        Some(b) if b == fork.state.ball => None,
        Some(b) => Some(format!("the ball at ({:.3}, {:.3}) mm, logged at ({:.3}, {:.3}) mm", b.x_mm, b.y_mm, fork.state.ball.x_mm, fork.state.ball.y_mm)),
        None => Some("the re-run has no ball".to_owned()),
    }
}

/// Keeps the re-run's world and vision messages of the warm-up, and its
/// newest truth.
struct Recent {
    frames: BTreeMap<u64, Vec<Msg>>,
    from_ns: u64,
    truth: Option<(u64, SimTruth)>,
}

impl Sink for Recent {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) -> Result<(), SinkError> {
        if !prefix.is_empty() {
            return Ok(());
        }
        if let Msg::SimTruth(t) = msg {
            self.truth = Some((log_time_ns, t.clone()));
        }
        if warms(msg.topic()) && log_time_ns >= self.from_ns {
            self.frames.entry(log_time_ns).or_default().push(msg.clone());
        }
        Ok(())
    }
}
