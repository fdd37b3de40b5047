//! The FSM engine of thesis chapter 3: one StateMachine per Role, whose
//! Transitions are guarded by ConditionExpressions over Observations and
//! ranked by Preferability.
//!
//! A Transition is enabled when its exit State is the current State and all
//! of its Conditions hold. Among the enabled Transitions the one with the
//! highest Preferability fires; ties go to the Transition listed first in
//! the strategy file, so the choice is deterministic. When none is enabled
//! the Player stays in its State and keeps its Plan.

use super::observation;
use super::plan::PlanSpec;
use crate::msg::v1::{Comparison, ConditionTrace, Observation, TransitionTrace};

/// `OBSERVATION <comparison> threshold`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Condition {
    pub observation: Observation,
    pub comparison: Comparison,
    pub threshold: f64,
}

impl Condition {
    pub fn holds(&self, value: f64) -> bool {
        match self.comparison {
            Comparison::Less => value < self.threshold,
            Comparison::LessEqual => value <= self.threshold,
            Comparison::Greater => value > self.threshold,
            Comparison::GreaterEqual => value >= self.threshold,
            Comparison::Unspecified => false,
        }
    }

    pub fn symbol(&self) -> &'static str {
        match self.comparison {
            Comparison::Less => "<",
            Comparison::LessEqual => "<=",
            Comparison::Greater => ">",
            Comparison::GreaterEqual => ">=",
            Comparison::Unspecified => "?",
        }
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {} {}", observation::name(self.observation), self.symbol(), self.threshold)
    }
}

/// A guarded transition between two States of one Role.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub name: String,
    /// Exit and entry State, as indices into `StateMachine::states`.
    pub from: usize,
    pub to: usize,
    /// The ConditionExpression: a conjunction, named expressions expanded.
    pub conditions: Vec<Condition>,
    pub plan: PlanSpec,
    pub preferability: i32,
}

/// The behaviour of one Role.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMachine {
    pub role: String,
    pub states: Vec<String>,
    pub initial: usize,
    /// The Plan a Player follows before any Transition has fired.
    pub initial_plan: PlanSpec,
    /// In file order, which is also the tie-break order.
    pub transitions: Vec<Transition>,
}

/// The outcome of one decision.
pub struct Decision {
    pub traces: Vec<TransitionTrace>,
    /// Index into `transitions` of the one that fired.
    pub fired: Option<usize>,
}

impl StateMachine {
    /// Evaluate every Transition out of `state` against `values` (indexed as
    /// `observation::ALL`) and pick the one that fires.
    pub fn decide(&self, state: usize, values: &[f64; 29]) -> Decision {
        let mut traces = Vec::new();
        let mut best: Option<(usize, i32)> = None;
        for (i, t) in self.transitions.iter().enumerate().filter(|(_, t)| t.from == state) {
            let conditions: Vec<ConditionTrace> = t
                .conditions
                .iter()
                .map(|c| {
                    let value = observation::index(c.observation).map_or(f64::NAN, |k| values[k]);
                    ConditionTrace {
                        observation: c.observation as i32,
                        comparison: c.comparison as i32,
                        threshold: c.threshold,
                        value,
                        holds: c.holds(value),
                    }
                })
                .collect();
            let enabled = conditions.iter().all(|c| c.holds);
            if enabled && best.is_none_or(|(_, p)| t.preferability > p) {
                best = Some((i, t.preferability));
            }
            traces.push(TransitionTrace {
                name: t.name.clone(),
                entry_state: self.states[t.to].clone(),
                preferability: t.preferability,
                conditions,
                enabled,
                fired: false,
            });
        }
        let fired = best.map(|(i, _)| i);
        if let Some(i) = fired {
            let name = &self.transitions[i].name;
            for tr in traces.iter_mut().filter(|tr| &tr.name == name) {
                tr.fired = true;
            }
        }
        Decision { traces, fired }
    }
}

/// The range of values of one observation that a conjunction allows.
#[derive(Clone, Copy, Debug)]
struct Interval {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

impl Interval {
    const ALL: Interval = Interval { lo: f64::NEG_INFINITY, lo_open: true, hi: f64::INFINITY, hi_open: true };

    fn restrict(mut self, c: &Condition) -> Interval {
        let t = c.threshold;
        match c.comparison {
            Comparison::Less | Comparison::LessEqual => {
                let open = c.comparison == Comparison::Less;
                if t < self.hi || (t == self.hi && open) {
                    self.hi = t;
                    self.hi_open = open;
                }
            }
            Comparison::Greater | Comparison::GreaterEqual => {
                let open = c.comparison == Comparison::Greater;
                if t > self.lo || (t == self.lo && open) {
                    self.lo = t;
                    self.lo_open = open;
                }
            }
            Comparison::Unspecified => {}
        }
        self
    }

    fn is_empty(&self) -> bool {
        self.lo > self.hi || (self.lo == self.hi && (self.lo_open || self.hi_open))
    }

    fn intersect(&self, o: &Interval) -> Interval {
        let (lo, lo_open) = if self.lo > o.lo || (self.lo == o.lo && self.lo_open) { (self.lo, self.lo_open) } else { (o.lo, o.lo_open) };
        let (hi, hi_open) = if self.hi < o.hi || (self.hi == o.hi && self.hi_open) { (self.hi, self.hi_open) } else { (o.hi, o.hi_open) };
        Interval { lo, lo_open, hi, hi_open }
    }
}

fn intervals(conditions: &[Condition]) -> Vec<(Observation, Interval)> {
    let mut out: Vec<(Observation, Interval)> = Vec::new();
    for c in conditions {
        match out.iter_mut().find(|(o, _)| *o == c.observation) {
            Some((_, i)) => *i = i.restrict(c),
            None => out.push((c.observation, Interval::ALL.restrict(c))),
        }
    }
    out
}

/// Whether some observation values enable both condition sets. Observations
/// are treated as independent, so this errs towards "yes".
pub fn can_both_hold(a: &[Condition], b: &[Condition]) -> bool {
    let (ia, ib) = (intervals(a), intervals(b));
    if ia.iter().chain(&ib).any(|(_, i)| i.is_empty()) {
        return false;
    }
    ia.iter().all(|(o, i)| ib.iter().filter(|(p, _)| p == o).all(|(_, j)| !i.intersect(j).is_empty()))
}

/// Whether a condition set can ever hold on its own.
pub fn satisfiable(a: &[Condition]) -> bool {
    intervals(a).iter().all(|(_, i)| !i.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::PlanType;

    fn c(o: Observation, comparison: Comparison, threshold: f64) -> Condition {
        Condition { observation: o, comparison, threshold }
    }

    fn machine() -> StateMachine {
        let t = |name: &str, from, to, conditions, preferability| Transition {
            name: name.into(),
            from,
            to,
            conditions,
            plan: PlanSpec::new(PlanType::Halt),
            preferability,
        };
        StateMachine {
            role: "r".into(),
            states: vec!["A".into(), "B".into()],
            initial: 0,
            initial_plan: PlanSpec::new(PlanType::Halt),
            transitions: vec![
                t("T1", 0, 1, vec![c(Observation::BallX, Comparison::Less, 0.5)], 1),
                t("T2", 0, 0, vec![c(Observation::BallX, Comparison::LessEqual, 0.3)], 2),
                t("T3", 0, 1, vec![], 2),
                t("T4", 1, 0, vec![c(Observation::BallX, Comparison::GreaterEqual, 0.5)], 1),
            ],
        }
    }

    fn values(ball_x: f64) -> [f64; 29] {
        let mut v = [0.0; 29];
        v[observation::index(Observation::BallX).unwrap()] = ball_x;
        v
    }

    #[test]
    fn the_most_preferable_enabled_transition_fires_and_ties_go_to_the_first_listed() {
        let m = machine();
        // T1 (1), T2 (2) and T3 (2) are enabled: T2 and T3 tie, T2 is listed first.
        let d = m.decide(0, &values(0.2));
        assert_eq!(d.fired, Some(1));
        assert_eq!(d.traces.len(), 3);
        assert_eq!(d.traces.iter().filter(|t| t.enabled).count(), 3);
        assert!(d.traces[1].fired && !d.traces[2].fired);
        // BALL_X = 0.4: T2 is not enabled; T3 beats T1.
        assert_eq!(m.decide(0, &values(0.4)).fired, Some(2));
        // From B only T4 counts, and it needs BALL_X >= 0.5.
        assert_eq!(m.decide(1, &values(0.4)).fired, None);
        assert_eq!(m.decide(1, &values(0.5)).fired, Some(3));
        let trace = &m.decide(1, &values(0.5)).traces[0];
        assert_eq!(trace.conditions[0].value, 0.5);
        assert!(trace.conditions[0].holds);
    }

    #[test]
    fn all_four_comparisons() {
        for (cmp, v, expected) in [
            (Comparison::Less, 0.5, false),
            (Comparison::LessEqual, 0.5, true),
            (Comparison::Greater, 0.5, false),
            (Comparison::GreaterEqual, 0.5, true),
            (Comparison::Greater, 0.6, true),
        ] {
            assert_eq!(c(Observation::BallX, cmp, 0.5).holds(v), expected, "{cmp:?} {v}");
        }
    }

    #[test]
    fn overlap_of_condition_sets() {
        let lt = |t| c(Observation::BallX, Comparison::Less, t);
        let ge = |t| c(Observation::BallX, Comparison::GreaterEqual, t);
        assert!(!can_both_hold(&[lt(0.5)], &[ge(0.5)]));
        assert!(can_both_hold(&[lt(0.6)], &[ge(0.5)]));
        assert!(can_both_hold(&[lt(0.5)], &[c(Observation::BallY, Comparison::Less, 0.1)]));
        assert!(can_both_hold(&[], &[ge(0.5)]));
        assert!(!satisfiable(&[lt(0.2), ge(0.3)]));
        assert!(!can_both_hold(&[lt(0.2), ge(0.3)], &[]));
    }
}
