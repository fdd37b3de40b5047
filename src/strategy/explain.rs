//! Reductive explanations: a decision trace turned into plain words, and a
//! strategy's state machines drawn as Graphviz dot or Mermaid. Pure text.

use std::fmt::Write as _;

use super::file::Strategy;
use super::fsm::StateMachine;
use super::{observation, plan};
use crate::msg::v1::{Comparison, ConditionTrace, Observation, PlanType, PlayerDecision, TransitionTrace};

fn symbol(c: i32) -> &'static str {
    match Comparison::try_from(c).unwrap_or(Comparison::Unspecified) {
        Comparison::Less => "<",
        Comparison::LessEqual => "<=",
        Comparison::Greater => ">",
        Comparison::GreaterEqual => ">=",
        Comparison::Unspecified => "?",
    }
}

fn condition(c: &ConditionTrace) -> String {
    let name = Observation::try_from(c.observation).map_or("?", observation::name);
    format!(
        "{name} was {} ({} {} {}: {})",
        trim(c.value),
        name,
        symbol(c.comparison),
        trim(c.threshold),
        if c.holds { "holds" } else { "fails" }
    )
}

fn trim(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}

fn conditions(t: &TransitionTrace) -> String {
    if t.conditions.is_empty() {
        "it has no conditions".to_owned()
    } else {
        t.conditions.iter().map(condition).collect::<Vec<_>>().join("; ")
    }
}

/// Why a Player did what it did, in words.
pub fn explain(d: &PlayerDecision, time_s: f64) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "At {time_s:.2} s robot {} (role {}) was in state {:?}, where it had been for {:.2} s.",
        d.robot_id, d.role, d.state, d.time_in_state_s
    );
    let plan = d.plan.as_ref().map_or("no plan".to_owned(), |p| {
        let name = PlanType::try_from(p.r#type).map_or("?", plan::name);
        let index = if p.index > 0 { format!("[{}]", p.index) } else { String::new() };
        let attrs: Vec<String> = p.attributes.iter().map(|a| format!("{} = {}", a.name, trim(a.value))).collect();
        if attrs.is_empty() { format!("{name}{index}") } else { format!("{name}{index} ({})", attrs.join(", ")) }
    });
    match d.transitions.iter().find(|t| t.fired) {
        Some(t) => {
            let _ = writeln!(
                out,
                "Transition {} fired (preferability {}) because {}, so it went to state {:?} with plan {plan}.",
                t.name,
                t.preferability,
                conditions(t),
                t.entry_state
            );
        }
        None => {
            let _ = writeln!(out, "No transition out of {:?} was enabled, so it kept its plan {plan}.", d.state);
        }
    }
    for t in d.transitions.iter().filter(|t| !t.fired) {
        let why = if t.enabled {
            "was enabled too, but lost on preferability or file order".to_owned()
        } else {
            let failing: Vec<String> = t.conditions.iter().filter(|c| !c.holds).map(condition).collect();
            format!("was not enabled: {}", failing.join("; "))
        };
        let _ = writeln!(out, "  {} (preferability {}, to {:?}) {why}.", t.name, t.preferability, t.entry_state);
    }
    out
}

/// Output formats of `mi20 fsm`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrawFormat {
    Dot,
    Mermaid,
}

fn label(m: &StateMachine, i: usize) -> String {
    let t = &m.transitions[i];
    let guard = if t.conditions.is_empty() {
        "true".to_owned()
    } else {
        t.conditions.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(" and ")
    };
    let index = if t.plan.index > 0 { format!("[{}]", t.plan.index) } else { String::new() };
    format!("{} p={}: {} / {}{}", t.name, t.preferability, guard, plan::name(t.plan.plan), index)
}

/// Draw the state machines of `strategy` (all roles, or only `role`).
pub fn draw(strategy: &Strategy, role: Option<&str>, format: DrawFormat) -> Result<String, String> {
    let roles: Vec<_> = strategy.roles.iter().filter(|r| role.is_none_or(|name| r.machine.role == name)).collect();
    if roles.is_empty() {
        let known: Vec<&str> = strategy.roles.iter().map(|r| r.machine.role.as_str()).collect();
        return Err(format!("strategy {:?} has no role {:?}; roles: {}", strategy.name, role.unwrap_or(""), known.join(", ")));
    }
    let mut out = String::new();
    match format {
        DrawFormat::Dot => {
            let _ = writeln!(out, "digraph {:?} {{", strategy.name);
            let _ = writeln!(out, "  label = {:?};", format!("{} ({}, {})", strategy.name, strategy.formation, strategy.tactic));
            for (k, r) in roles.iter().enumerate() {
                let m = &r.machine;
                let _ = writeln!(out, "  subgraph cluster_{k} {{");
                let _ = writeln!(out, "    label = {:?};", format!("{} (robot {})", m.role, r.robot_id));
                let _ = writeln!(out, "    \"{}/start\" [shape = point];", m.role);
                for s in &m.states {
                    let _ = writeln!(out, "    \"{}/{}\" [label = {:?}];", m.role, s, s);
                }
                let _ = writeln!(
                    out,
                    "    \"{}/start\" -> \"{}/{}\" [label = {:?}];",
                    m.role,
                    m.role,
                    m.states[m.initial],
                    plan::name(m.initial_plan.plan)
                );
                for (i, t) in m.transitions.iter().enumerate() {
                    let _ = writeln!(
                        out,
                        "    \"{}/{}\" -> \"{}/{}\" [label = {:?}];",
                        m.role, m.states[t.from], m.role, m.states[t.to], label(m, i)
                    );
                }
                let _ = writeln!(out, "  }}");
            }
            let _ = writeln!(out, "}}");
        }
        DrawFormat::Mermaid => {
            let _ = writeln!(out, "stateDiagram-v2");
            for r in roles {
                let m = &r.machine;
                let id = |s: &str| format!("{}_{}", m.role, s).replace(|c: char| !c.is_ascii_alphanumeric(), "_");
                let _ = writeln!(out, "  state \"{} (robot {})\" as {} {{", m.role, r.robot_id, id("role"));
                for s in &m.states {
                    let _ = writeln!(out, "    state \"{s}\" as {}", id(s));
                }
                let _ = writeln!(out, "    [*] --> {}: {}", id(&m.states[m.initial]), plan::name(m.initial_plan.plan));
                for (i, t) in m.transitions.iter().enumerate() {
                    let _ = writeln!(out, "    {} --> {}: {}", id(&m.states[t.from]), id(&m.states[t.to]), label(m, i).replace(':', " -"));
                }
                let _ = writeln!(out, "  }}");
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{Plan, PlanAttribute};

    fn trace(name: &str, enabled: bool, fired: bool, value: f64) -> TransitionTrace {
        TransitionTrace {
            name: name.into(),
            entry_state: "go".into(),
            preferability: 2,
            conditions: vec![ConditionTrace {
                observation: Observation::BallX as i32,
                comparison: Comparison::GreaterEqual as i32,
                threshold: 0.5,
                value,
                holds: value >= 0.5,
            }],
            enabled,
            fired,
        }
    }

    #[test]
    fn explains_the_state_the_transition_the_conditions_and_the_time_in_state() {
        let d = PlayerDecision {
            robot_id: 2,
            role: "striker".into(),
            state: "wait".into(),
            time_in_state_s: 3.25,
            transitions: vec![trace("T1", true, true, 0.61), trace("T2", false, false, 0.61)],
            transition_fired: "T1".into(),
            next_state: "go".into(),
            plan: Some(Plan { r#type: PlanType::BackupAttacker as i32, index: 0, attributes: vec![PlanAttribute { name: "distance_mm".into(), value: 600.0 }] }),
        };
        let text = explain(&d, 12.5);
        assert!(text.contains("At 12.50 s robot 2 (role striker) was in state \"wait\", where it had been for 3.25 s."), "{text}");
        assert!(text.contains("Transition T1 fired (preferability 2) because BALL_X was 0.61 (BALL_X >= 0.5: holds)"), "{text}");
        assert!(text.contains("plan BACKUP_ATTACKER (distance_mm = 600)"), "{text}");
        let mut none = d.clone();
        none.transitions = vec![trace("T1", false, false, 0.2)];
        let text = explain(&none, 1.0);
        assert!(text.contains("No transition out of \"wait\" was enabled") && text.contains("BALL_X was 0.2 (BALL_X >= 0.5: fails)"), "{text}");
    }

    #[test]
    fn draws_every_state_and_transition() {
        let s = super::super::file::builtin("ball-chaser").unwrap().strategy;
        let dot = draw(&s, Some("keeper"), DrawFormat::Dot).unwrap();
        assert!(dot.starts_with("digraph") && dot.contains("\"keeper/guard\" -> \"keeper/clear\"") && dot.contains("K1 p=2"), "{dot}");
        assert!(!dot.contains("chaser1"));
        let mermaid = draw(&s, None, DrawFormat::Mermaid).unwrap();
        assert!(mermaid.starts_with("stateDiagram-v2") && mermaid.contains("keeper_guard --> keeper_clear") && mermaid.contains("chaser4"), "{mermaid}");
        let err = draw(&s, Some("goalie"), DrawFormat::Dot).unwrap_err();
        assert!(err.contains("goalie") && err.contains("keeper"), "{err}");
    }
}
