//! Comparing two runs of a match: where their outputs first diverge, how
//! often each robot followed the same plan, how far apart the targets were,
//! and how often plans switched. Pure functions over decoded messages.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::log::LoggedMsg;
use crate::msg::{Msg, Topic};

/// The channels compared, in pipeline order.
pub const COMPARED: [Topic; 7] = [
    Topic::VisionSnapshot,
    Topic::EstimatorWorld,
    Topic::StrategyDecisions,
    Topic::StrategyActions,
    Topic::MotionVelocities,
    Topic::MotionEvents,
    Topic::RfPackets,
];

/// Where two runs first differ.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Divergence {
    pub time_s: f64,
    pub channel: String,
    /// The first robot whose entry differs, when the message has robots.
    pub robot_id: Option<u32>,
}

/// One robot's comparison.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RobotDiff {
    pub same_plan_share: f64,
    pub mean_target_distance_mm: f64,
    pub plan_switches_per_minute: [f64; 2],
}

/// The comparison of run A with run B.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Diff {
    pub first_divergence: Option<Divergence>,
    /// Messages compared per channel, and how many differed.
    pub channels: BTreeMap<String, (u64, u64)>,
    pub robots: BTreeMap<u32, RobotDiff>,
    /// Transitions that changed state, in A and in B.
    pub transitions_fired: [u64; 2],
}

/// Every message of `topic` by log time, in log order (`/motion/events`
/// has several in a frame).
fn all_by_time(msgs: &[&LoggedMsg], topic: Topic) -> BTreeMap<u64, Vec<Msg>> {
    let mut out: BTreeMap<u64, Vec<Msg>> = BTreeMap::new();
    for m in msgs.iter().filter(|m| m.msg.topic() == topic) {
        out.entry(m.log_time_ns).or_default().push(m.msg.clone());
    }
    out
}

/// The message of `topic` at each log time (channels with one a frame).
fn by_time(msgs: &[&LoggedMsg], topic: Topic) -> BTreeMap<u64, Msg> {
    msgs.iter().filter(|m| m.msg.topic() == topic).map(|m| (m.log_time_ns, m.msg.clone())).collect()
}

fn first_robot(a: &Msg, b: &Msg) -> Option<u32> {
    match (a, b) {
        (Msg::StrategyDecisions(x), Msg::StrategyDecisions(y)) => {
            x.players.iter().zip(&y.players).find(|(p, q)| p != q).map(|(p, _)| p.robot_id)
        }
        (Msg::ActionSet(x), Msg::ActionSet(y)) => x.actions.iter().zip(&y.actions).find(|(p, q)| p != q).map(|(p, _)| p.robot_id),
        (Msg::Velocities(x), Msg::Velocities(y)) => x.commands.iter().zip(&y.commands).find(|(p, q)| p != q).map(|(p, _)| p.robot_id),
        (Msg::WorldData(x), Msg::WorldData(y)) => x.robots.iter().zip(&y.robots).find(|(p, q)| p != q).map(|(p, _)| p.robot_id),
        (Msg::Snapshot(x), Msg::Snapshot(y)) => x.robots.iter().zip(&y.robots).find(|(p, q)| p != q).map(|(p, _)| p.robot_id),
        (Msg::MotionEvent(x), Msg::MotionEvent(y)) => (x != y).then_some(x.robot_id),
        _ => None,
    }
}

/// The robot a motion event is about.
fn event_robot(m: &Msg) -> Option<u32> {
    match m {
        Msg::MotionEvent(e) => Some(e.robot_id),
        _ => None,
    }
}

/// Every compared channel, time by time: how many times each run had
/// messages at, how many of them differ, and the first divergence.
fn compare_channels(a: &[&LoggedMsg], b: &[&LoggedMsg], out: &mut Diff) {
    for topic in COMPARED {
        let (ma, mb) = (all_by_time(a, topic), all_by_time(b, topic));
        if ma.is_empty() && mb.is_empty() {
            continue;
        }
        let (mut compared, mut differed) = (0u64, 0u64);
        let times: std::collections::BTreeSet<u64> = ma.keys().chain(mb.keys()).copied().collect();
        for t in times {
            compared += 1;
            let (x, y) = (ma.get(&t), mb.get(&t));
            if x == y {
                continue;
            }
            differed += 1;
            // The first pair of messages at this time that differ; a message
            // only one run has names its robot when it is a motion event.
            let robot_id = match (x, y) {
                (Some(x), Some(y)) => x.iter().zip(y).find(|(p, q)| p != q).and_then(|(p, q)| first_robot(p, q)).or_else(|| {
                    let longer = if x.len() > y.len() { x } else { y };
                    longer.get(x.len().min(y.len())).and_then(event_robot)
                }),
                (Some(only), None) | (None, Some(only)) => only.first().and_then(event_robot),
                (None, None) => None,
            };
            let here = Divergence { time_s: t as f64 * 1e-9, channel: topic.name().to_owned(), robot_id };
            // The earliest time wins; at equal times the channel earlier in the pipeline.
            if out.first_divergence.as_ref().is_none_or(|d| here.time_s < d.time_s) {
                out.first_divergence = Some(here);
            }
        }
        out.channels.insert(topic.name().to_owned(), (compared, differed));
    }
}

/// Compare run `a` with run `b` (each: unprefixed channels of one run).
pub fn diff(a: &[&LoggedMsg], b: &[&LoggedMsg]) -> Diff {
    let mut out = Diff::default();
    compare_channels(a, b, &mut out);
    // Plans and targets per robot.
    let (da, db) = (by_time(a, Topic::StrategyDecisions), by_time(b, Topic::StrategyDecisions));
    let (aa, ab) = (by_time(a, Topic::StrategyActions), by_time(b, Topic::StrategyActions));
    let plan_of = |m: &Msg| -> BTreeMap<u32, (i32, u32, String, String)> {
        match m {
            Msg::StrategyDecisions(d) => d
                .players
                .iter()
                .map(|p| {
                    let plan = p.plan.as_ref().map_or((0, 0), |pl| (pl.r#type, pl.index));
                    (p.robot_id, (plan.0, plan.1, p.state.clone(), p.next_state.clone()))
                })
                .collect(),
            _ => BTreeMap::new(),
        }
    };
    let mut same: BTreeMap<u32, (u64, u64)> = BTreeMap::new();
    let mut switches: BTreeMap<u32, [u64; 2]> = BTreeMap::new();
    let mut last: [BTreeMap<u32, (i32, u32)>; 2] = [BTreeMap::new(), BTreeMap::new()];
    let span = |m: &BTreeMap<u64, Msg>| match (m.keys().next(), m.keys().last()) {
        (Some(f), Some(l)) => (l - f) as f64 * 1e-9 / 60.0,
        _ => 0.0,
    };
    let minutes = [span(&da), span(&db)];
    for (side, decisions) in [&da, &db].into_iter().enumerate() {
        for m in decisions.values() {
            for (id, (plan, index, state, next)) in plan_of(m) {
                if last[side].get(&id).is_some_and(|p| *p != (plan, index)) {
                    switches.entry(id).or_default()[side] += 1;
                }
                last[side].insert(id, (plan, index));
                if state != next {
                    out.transitions_fired[side] += 1;
                }
            }
        }
    }
    for (t, ma) in &da {
        let Some(mb) = db.get(t) else { continue };
        let (pa, pb) = (plan_of(ma), plan_of(mb));
        for (id, x) in &pa {
            let e = same.entry(*id).or_default();
            e.1 += 1;
            if pb.get(id).is_some_and(|y| (y.0, y.1) == (x.0, x.1)) {
                e.0 += 1;
            }
        }
    }
    let mut distances: BTreeMap<u32, (f64, u64)> = BTreeMap::new();
    for (t, x) in &aa {
        let (Msg::ActionSet(x), Some(Msg::ActionSet(y))) = (x, ab.get(t)) else { continue };
        for p in &x.actions {
            if let (Some(q), Some(pt)) = (y.actions.iter().find(|q| q.robot_id == p.robot_id), p.target)
                && let Some(qt) = q.target
            {
                let e = distances.entry(p.robot_id).or_default();
                e.0 += (pt.x_mm - qt.x_mm).hypot(pt.y_mm - qt.y_mm);
                e.1 += 1;
            }
        }
    }
    let ids: std::collections::BTreeSet<u32> = same.keys().chain(distances.keys()).copied().collect();
    for id in ids {
        let (s, n) = same.get(&id).copied().unwrap_or((0, 0));
        let (d, k) = distances.get(&id).copied().unwrap_or((0.0, 0));
        let sw = switches.get(&id).copied().unwrap_or([0, 0]);
        out.robots.insert(
            id,
            RobotDiff {
                same_plan_share: if n > 0 { s as f64 / n as f64 } else { 0.0 },
                mean_target_distance_mm: if k > 0 { d / k as f64 } else { 0.0 },
                plan_switches_per_minute: [0, 1].map(|i| if minutes[i] > 0.0 { sw[i] as f64 / minutes[i] } else { 0.0 }),
            },
        );
    }
    out
}

/// Split one replay output into the original run and the replayed one: the
/// original channels, and the same log with every `/replay/...` channel in
/// place of its original.
pub fn split_replay(msgs: &[LoggedMsg]) -> (Vec<LoggedMsg>, Vec<LoggedMsg>) {
    let replayed: std::collections::BTreeSet<String> =
        msgs.iter().filter_map(|m| m.channel.strip_prefix("/replay").map(str::to_owned)).collect();
    let original: Vec<LoggedMsg> = msgs.iter().filter(|m| Topic::from_name(&m.channel).is_some()).cloned().collect();
    let mut other: Vec<LoggedMsg> = msgs
        .iter()
        .filter_map(|m| {
            if let Some(stripped) = m.channel.strip_prefix("/replay") {
                Some(LoggedMsg { channel: stripped.to_owned(), ..m.clone() })
            } else if Topic::from_name(&m.channel).is_some() && !replayed.contains(&m.channel) {
                Some(m.clone())
            } else {
                None
            }
        })
        .collect();
    other.sort_by_key(|m| m.log_time_ns);
    (original, other)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{MotionEvent, MotionEventKind};

    fn event(t_ns: u64, robot_id: u32, kind: MotionEventKind) -> LoggedMsg {
        let msg = Msg::MotionEvent(MotionEvent { robot_id, kind: kind as i32, ..MotionEvent::default() });
        LoggedMsg { channel: Topic::MotionEvents.name().to_owned(), log_time_ns: t_ns, msg }
    }

    #[test]
    fn every_motion_event_of_a_frame_is_compared() {
        // Two events in one frame; run B differs in the second only.
        let a = [event(30, 1, MotionEventKind::StuckDetected), event(30, 2, MotionEventKind::StuckDetected)];
        let b = [event(30, 1, MotionEventKind::StuckDetected), event(30, 2, MotionEventKind::RecoveryEnded)];
        let d = diff(&a.iter().collect::<Vec<_>>(), &b.iter().collect::<Vec<_>>());
        let first = d.first_divergence.expect("the second event differs");
        assert_eq!((first.channel.as_str(), first.robot_id), ("/motion/events", Some(2)));
        // B lacks the second event altogether: still a divergence, at robot 2.
        let d = diff(&a.iter().collect::<Vec<_>>(), &a[..1].iter().collect::<Vec<_>>());
        assert_eq!(d.first_divergence.and_then(|f| f.robot_id), Some(2));
        // The same events: none.
        assert_eq!(diff(&a.iter().collect::<Vec<_>>(), &a.iter().collect::<Vec<_>>()).first_divergence, None);
    }
}
