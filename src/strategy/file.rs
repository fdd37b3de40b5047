//! Strategy files: the thesis's description language for FSMs, as TOML, read
//! into the model ([`super::model`]) from the schema ([`super::schema`]).
//! Parsed with `deny_unknown_fields`, then validated; every error names the
//! file and line, and the role, state or transition at fault.
//!
//! ```toml
//! name = "ball-chaser"
//! formation = "1-4"
//! tactic = "chase"
//! role_switching = true            # optional: exact min-distance assignment of switchable roles
//!
//! [conditions]                     # named ConditionExpressions, reusable by name
//! ball_in_defence = ["BALL_X < 0.375"]
//!
//! [timer]                          # ELAPSED_TIME, shared by all Players
//! restart_on = ["BALL_ON_OUR_SIDE"]   # restart when these observations change value
//! period_s = 3.0                      # and every 3 s
//!
//! [kick_off]                      # optional: where each robot id stands at a kick-off,
//! attack = [[-1000, 0], [-650, 300], [-100, 0], [-300, 200], [-400, -250]]   # when we kick off
//! defend = [[-1000, 0], [-650, 300], [-650, -300], [-350, 150], [-350, -150]] # when they do
//!
//! [[roles]]
//! name = "keeper"
//! robot = 0                        # robot id the role starts on
//! states = ["guard"]
//! initial = "guard"
//! initial_plan = "KEEPER"
//!
//! [[roles.transitions]]
//! name = "T1"
//! from = "guard"
//! to = "guard"
//! when = ["BALL_IN_PENALTY_AREA >= 1", "ball_in_defence"]
//! plan = "PANIC_SHOOT"
//! index = 0                        # for PEN_DEFENDER[1..3] and the like
//! attributes = { speed_mm_s = 1500 }
//! preferability = 2
//! ```

use std::collections::{BTreeMap, BTreeSet};

use toml::Spanned;

use super::fsm::{can_both_hold, satisfiable, Condition, StateMachine, Transition};
use super::observation;
use super::plan::{self, PlanSpec};
use super::schema::{RoleFile, StrategyFile};
use crate::field::TEAM_SIZE;
use crate::msg::v1::{Comparison, PlanType};
pub use super::builtin::{builtin, BUILTIN};
pub use super::model::{Loaded, Role, Strategy, StrategyError, TimerSpec};
pub use crate::rules::{KickOff, BALL_JITTER_MM, DEFAULT_KICK_OFF, KICK_OFF_JITTER_MM};

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn line(&self, offset: usize) -> usize {
        self.text[..offset.min(self.text.len())].matches('\n').count() + 1
    }

    fn err<T>(&self, at: &Spanned<T>, message: String) -> StrategyError {
        StrategyError::Invalid { file: self.file.to_owned(), line: self.line(at.span().start), message }
    }
}

/// Refuse a threshold that is not a number, or that lies outside what its
/// observation can be: such a condition would always, or never, hold.
fn check_threshold(c: &Condition) -> Result<(), String> {
    let (lo, hi) = observation::range(c.observation);
    if !(c.threshold.is_finite() && (lo..=hi).contains(&c.threshold)) {
        return Err(format!("the threshold {} is outside what {} can be ({lo} to {hi})", c.threshold, observation::name(c.observation)));
    }
    Ok(())
}

fn parse_condition(text: &str) -> Option<Condition> {
    let parts: Vec<&str> = text.split_whitespace().collect();
    let [obs, op, value] = parts.as_slice() else { return None };
    let comparison = match *op {
        "<" => Comparison::Less,
        "<=" => Comparison::LessEqual,
        ">" => Comparison::Greater,
        ">=" => Comparison::GreaterEqual,
        _ => return None,
    };
    Some(Condition { observation: observation::from_name(obs)?, comparison, threshold: value.parse().ok()? })
}

/// The largest strategy file read, bytes: the built-in ones are a few KiB.
pub const MAX_STRATEGY_BYTES: usize = 1 << 20;
/// The most transitions a strategy may have, over all its roles (the
/// built-in ones have a few dozen). Loading stays linear below it, and the
/// one check that compares transitions pairwise (equal preferability out
/// of one state) stays well under a second.
pub const MAX_TRANSITIONS: usize = 5000;

/// Parse and validate strategy text; `file` names it in errors.
pub fn parse(file: &str, text: &str) -> Result<Loaded, StrategyError> {
    let ctx = Ctx { file, text };
    let syntax = |message: String| StrategyError::Syntax { file: file.to_owned(), message };
    if text.len() > MAX_STRATEGY_BYTES {
        return Err(syntax(format!("is {} bytes; a strategy file may be at most {} KiB", text.len(), MAX_STRATEGY_BYTES >> 10)));
    }
    let raw: StrategyFile = toml::from_str(text).map_err(|e| syntax(e.to_string().trim_end().to_owned()))?;
    let count: usize = raw.roles.iter().map(|r| r.transitions.len()).sum();
    if count > MAX_TRANSITIONS {
        return Err(syntax(format!("has {count} transitions; a strategy may have at most {MAX_TRANSITIONS}")));
    }
    let named = named_conditions(&ctx, &raw)?;
    let timer = timer_spec(&ctx, &raw)?;
    let kick_off = kick_off(&ctx, &raw)?;
    if raw.roles.is_empty() || raw.roles.len() > TEAM_SIZE {
        return Err(StrategyError::Invalid { file: file.to_owned(), line: 1, message: format!("a strategy needs 1 to {TEAM_SIZE} roles, this one has {}", raw.roles.len()) });
    }
    let mut warnings = Vec::new();
    let (mut robots_used, mut role_names) = (BTreeSet::new(), BTreeSet::new());
    let mut roles = Vec::new();
    for r in &raw.roles {
        let role = r.name.get_ref().as_str();
        if !role_names.insert(role.to_owned()) {
            return Err(ctx.err(&r.name, format!("role {role:?} is defined twice")));
        }
        let robot = *r.robot.get_ref();
        if robot as usize >= TEAM_SIZE || !robots_used.insert(robot) {
            return Err(ctx.err(&r.robot, format!("role {role:?}: robot {robot} is out of 0..{} or taken by another role", TEAM_SIZE - 1)));
        }
        let machine = state_machine(&ctx, r, &named, &mut warnings)?;
        roles.push(Role { machine, robot_id: robot, switchable: r.switchable });
    }
    Ok(Loaded {
        strategy: Strategy {
            name: raw.name,
            formation: raw.formation,
            tactic: raw.tactic,
            description: raw.description,
            role_switching: raw.role_switching,
            timer,
            kick_off,
            roles,
            source: file.to_owned(),
        },
        warnings,
    })
}

/// The `[conditions]` table: each named list of conditions, checked.
fn named_conditions(ctx: &Ctx, raw: &StrategyFile) -> Result<BTreeMap<String, Vec<Condition>>, StrategyError> {
    let mut named = BTreeMap::new();
    for (name, items) in &raw.conditions {
        let mut list = Vec::new();
        for item in items {
            let s = item.get_ref().trim();
            let c = parse_condition(s).ok_or_else(|| ctx.err(item, format!("[conditions] {name:?}: {s:?} is not `OBSERVATION < value` with a known observation")))?;
            check_threshold(&c).map_err(|why| ctx.err(item, format!("[conditions] {name:?}: {s:?}: {why}")))?;
            list.push(c);
        }
        named.insert(name.clone(), list);
    }
    Ok(named)
}

/// One `when` item of a transition: a condition, or the name of a
/// `[conditions]` entry expanded.
fn expand(ctx: &Ctx, item: &Spanned<String>, named: &BTreeMap<String, Vec<Condition>>, role: &str, transition: &str) -> Result<Vec<Condition>, StrategyError> {
    let s = item.get_ref().trim();
    if let Some(list) = named.get(s) {
        return Ok(list.clone());
    }
    if let Some(c) = parse_condition(s) {
        check_threshold(&c).map_err(|why| ctx.err(item, format!("role {role:?}, transition {transition:?}: condition {s:?}: {why}")))?;
        return Ok(vec![c]);
    }
    let first = s.split_whitespace().next().unwrap_or("");
    let why = if !first.is_empty() && observation::from_name(first).is_none() && s.split_whitespace().count() == 3 {
        format!("unknown observation {first:?}")
    } else {
        "expected `OBSERVATION < value` (or <=, >, >=) or the name of a [conditions] entry".to_owned()
    };
    Err(ctx.err(item, format!("role {role:?}, transition {transition:?}: condition {s:?}: {why}")))
}

/// The `[timer]` table.
fn timer_spec(ctx: &Ctx, raw: &StrategyFile) -> Result<TimerSpec, StrategyError> {
    let mut timer = TimerSpec { restart_on: Vec::new(), period_s: raw.timer.period_s.as_ref().map(|p| *p.get_ref()) };
    for item in &raw.timer.restart_on {
        let o = observation::from_name(item.get_ref())
            .ok_or_else(|| ctx.err(item, format!("[timer] restart_on: unknown observation {:?}", item.get_ref())))?;
        timer.restart_on.push(o);
    }
    if let Some(p) = &raw.timer.period_s
        && !(p.get_ref().is_finite() && *p.get_ref() > 0.0)
    {
        return Err(ctx.err(p, format!("[timer] period_s must be a positive number of seconds, got {}", p.get_ref())));
    }
    Ok(timer)
}

/// The `[kick_off]` table, each formation checked against the rules.
fn kick_off(ctx: &Ctx, raw: &StrategyFile) -> Result<KickOff, StrategyError> {
    let mut kick_off = KickOff::default();
    for (item, attacking) in [(&raw.kick_off.attack, true), (&raw.kick_off.defend, false)] {
        if let Some(item) = item {
            let spots: Vec<(f64, f64)> = item.get_ref().iter().map(|p| (p[0], p[1])).collect();
            let key = if attacking { "attack" } else { "defend" };
            KickOff::check(&spots, attacking).map_err(|why| ctx.err(item, format!("[kick_off] {key}: {why}")))?;
            let slot = if attacking { &mut kick_off.attack } else { &mut kick_off.defend };
            slot.copy_from_slice(&spots);
        }
    }
    Ok(kick_off)
}

/// One role's states, looked up by name.
struct States<'a> {
    ctx: &'a Ctx<'a>,
    role: &'a str,
    names: Vec<String>,
}

impl States<'_> {
    fn index(&self, s: &Spanned<String>, what: &str, transition: &str) -> Result<usize, StrategyError> {
        let role = self.role;
        self.names.iter().position(|x| x == s.get_ref()).ok_or_else(|| {
            self.ctx.err(s, format!("role {role:?}{transition}: {what} state {:?} does not exist (states: {})", s.get_ref(), self.names.join(", ")))
        })
    }

    /// A plan by name, with its index checked against the plan's range.
    fn plan(&self, s: &Spanned<String>, index: u32, transition: &str) -> Result<PlanSpec, StrategyError> {
        let role = self.role;
        let p = plan::from_name(s.get_ref()).ok_or_else(|| self.ctx.err(s, format!("role {role:?}{transition}: unknown plan {:?}", s.get_ref())))?;
        let max = plan::max_index(p);
        if (max == 0 && index != 0) || index > max {
            return Err(self.ctx.err(s, format!("role {role:?}{transition}: plan {} takes an index of 1 to {max}, got {index}", s.get_ref())));
        }
        let mut spec = PlanSpec::new(p);
        spec.index = if max > 0 { index.max(1) } else { 0 };
        Ok(spec)
    }
}

/// One role's state machine: its states, transitions and initial plan,
/// every state reachable; warnings for dead ends, conditions that never
/// hold and ties.
fn state_machine(ctx: &Ctx, r: &RoleFile, named: &BTreeMap<String, Vec<Condition>>, warnings: &mut Vec<String>) -> Result<StateMachine, StrategyError> {
    let role = r.name.get_ref().as_str();
    let mut seen = BTreeSet::new();
    for s in &r.states {
        if !seen.insert(s.get_ref().clone()) {
            return Err(ctx.err(s, format!("role {role:?}: state {:?} is listed twice", s.get_ref())));
        }
    }
    let states = States { ctx, role, names: r.states.iter().map(|s| s.get_ref().clone()).collect() };
    let initial = states.index(&r.initial, "initial", "")?;
    let initial_plan = match &r.initial_plan {
        Some(p) => states.plan(p, 0, "")?,
        None => PlanSpec::new(PlanType::Halt),
    };
    let mut transitions = Vec::new();
    let mut transition_names = BTreeSet::new();
    for t in &r.transitions {
        let tname = t.name.get_ref().as_str();
        if !transition_names.insert(tname.to_owned()) {
            return Err(ctx.err(&t.name, format!("role {role:?}: transition {tname:?} is defined twice")));
        }
        let label = format!(", transition {tname:?}");
        let (from, to) = (states.index(&t.from, "exit", &label)?, states.index(&t.to, "entry", &label)?);
        let mut conditions = Vec::new();
        for item in &t.when {
            conditions.extend(expand(ctx, item, named, role, tname)?);
        }
        if !satisfiable(&conditions) {
            warnings.push(format!("{}:{}: role {role:?}, transition {tname:?}: its conditions can never all hold", ctx.file, ctx.line(t.name.span().start)));
        }
        let mut plan = states.plan(&t.plan, t.index, &label)?;
        if let Some(attributes) = &t.attributes {
            for (key, &value) in attributes.get_ref() {
                plan::check_attribute(plan.plan, key, value).map_err(|why| ctx.err(attributes, format!("role {role:?}{label}: {why}")))?;
            }
            plan.attributes = attributes.get_ref().clone();
        }
        transitions.push(Transition { name: tname.to_owned(), from, to, conditions, plan, preferability: t.preferability });
    }
    check_reachable(ctx, r, &states.names, initial, &transitions)?;
    warn_dead_ends_and_ties(ctx, r, &states.names, initial, &transitions, warnings);
    Ok(StateMachine { role: role.to_owned(), states: states.names, initial, initial_plan, transitions })
}

/// Every state must be reachable from the initial one.
fn check_reachable(ctx: &Ctx, r: &RoleFile, states: &[String], initial: usize, transitions: &[Transition]) -> Result<(), StrategyError> {
    let mut reached = BTreeSet::from([initial]);
    loop {
        let before = reached.len();
        for t in transitions {
            if reached.contains(&t.from) {
                reached.insert(t.to);
            }
        }
        if reached.len() == before {
            break;
        }
    }
    match r.states.iter().enumerate().find(|(i, _)| !reached.contains(i)) {
        Some((_, s)) => Err(ctx.err(s, format!("role {:?}: state {:?} is unreachable from the initial state {:?}", r.name.get_ref(), s.get_ref(), states[initial]))),
        None => Ok(()),
    }
}

/// A state entered by a transition that no transition leaves, not even
/// back to itself, keeps its robot on the plan it entered with for the rest
/// of the match. (A role of one state and no transitions plays its initial
/// plan throughout, as meant.) And equal preferability out of one state
/// that can both be enabled: the file order decides, which is rarely what
/// the author meant. One warning a state, however many pairs it has.
fn warn_dead_ends_and_ties(ctx: &Ctx, r: &RoleFile, states: &[String], initial: usize, transitions: &[Transition], warnings: &mut Vec<String>) {
    let (file, role) = (ctx.file, r.name.get_ref());
    for (i, s) in r.states.iter().enumerate() {
        if i != initial && !transitions.iter().any(|t| t.from == i) {
            warnings.push(format!(
                "{file}:{}: role {role:?}: state {:?} is a dead end (no transition leaves it): a robot that enters it keeps its plan for the rest of the match",
                ctx.line(s.span().start),
                s.get_ref()
            ));
        }
    }
    let mut ties: BTreeMap<usize, (usize, &Transition, &Transition)> = BTreeMap::new();
    for (i, a) in transitions.iter().enumerate() {
        for b in &transitions[i + 1..] {
            if a.from == b.from && a.preferability == b.preferability && can_both_hold(&a.conditions, &b.conditions) {
                ties.entry(a.from).or_insert((0, a, b)).0 += 1;
            }
        }
    }
    for (from, (pairs, a, b)) in ties {
        let more = if pairs > 1 { format!(" ({} more such pairs leave this state)", pairs - 1) } else { String::new() };
        warnings.push(format!(
            "{file}: role {role:?}, state {:?}: transitions {:?} and {:?} have equal preferability {} and can both be enabled; {:?} wins because it is listed first{more}",
            states[from], a.name, b.name, a.preferability, a.name
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::Observation;

    const GOOD: &str = r#"name = "t"
formation = "1-1"
tactic = "test"

[conditions]
ahead = ["BALL_X >= 0.5"]

[timer]
restart_on = ["BALL_ON_OUR_SIDE"]
period_s = 3.0

[[roles]]
name = "striker"
robot = 1
states = ["wait", "go"]
initial = "wait"

[[roles.transitions]]
name = "T1"
from = "wait"
to = "go"
when = ["ahead", "BALL_Y < 0.5"]
plan = "PEN_DEFENDER"
index = 2
attributes = { line_step_mm = 80 }
preferability = 2

[[roles.transitions]]
name = "T2"
from = "go"
to = "wait"
when = ["BALL_X < 0.5"]
plan = "HALT"
"#;

    fn broken(find: &str, replace: &str) -> String {
        assert!(GOOD.contains(find), "{find}");
        parse("bad.toml", &GOOD.replacen(find, replace, 1)).expect_err("refused").to_string()
    }

    #[test]
    fn a_good_file_compiles_named_conditions_and_indexed_plans() {
        let loaded = parse("good.toml", GOOD).unwrap();
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        let s = loaded.strategy;
        let t = &s.roles[0].machine.transitions[0];
        assert_eq!(t.conditions.len(), 2);
        assert_eq!(t.conditions[0].to_string(), "BALL_X >= 0.5");
        assert_eq!((t.plan.plan, t.plan.index, t.plan.attributes["line_step_mm"]), (PlanType::PenDefender, 2, 80.0));
        assert_eq!(s.timer.restart_on, vec![Observation::BallOnOurSide]);
        assert_eq!(s.timer.period_s, Some(3.0));
    }

    #[test]
    fn an_unknown_observation_names_file_line_role_and_transition() {
        let e = broken(r#""BALL_Y < 0.5""#, r#""BALL_SIZE < 0.5""#);
        assert!(e.starts_with("bad.toml:22:"), "{e}");
        assert!(e.contains("striker") && e.contains("T1") && e.contains("unknown observation \"BALL_SIZE\""), "{e}");
    }

    #[test]
    fn an_unknown_plan_is_refused() {
        let e = broken(r#"plan = "HALT""#, r#"plan = "DANCE""#);
        assert!(e.starts_with("bad.toml:33:") && e.contains("unknown plan \"DANCE\"") && e.contains("T2"), "{e}");
    }

    #[test]
    fn a_transition_to_a_missing_state_is_refused() {
        let e = broken(r#"to = "go""#, r#"to = "gone""#);
        assert!(e.starts_with("bad.toml:21:") && e.contains("entry state \"gone\" does not exist") && e.contains("T1"), "{e}");
    }

    #[test]
    fn an_unreachable_state_is_refused() {
        let e = broken(r#"states = ["wait", "go"]"#, r#"states = ["wait", "go", "sulk"]"#);
        assert!(e.starts_with("bad.toml:15:") && e.contains("state \"sulk\" is unreachable"), "{e}");
    }

    #[test]
    fn numbers_that_are_not_numbers_or_out_of_range_are_refused_at_their_line() {
        for (find, replace, want) in [
            (r#""BALL_Y < 0.5""#, r#""BALL_Y < NaN""#, "threshold NaN is outside what BALL_Y can be"),
            (r#""BALL_Y < 0.5""#, r#""BALL_Y < inf""#, "threshold inf"),
            (r#""BALL_Y < 0.5""#, r#""BALL_Y < 7""#, "threshold 7 is outside what BALL_Y can be (-0.1 to 1.1)"),
            (r#"["BALL_X >= 0.5"]"#, r#"["BALL_PRESSURE >= -1"]"#, "threshold -1 is outside what BALL_PRESSURE can be (0 to 1)"),
            ("line_step_mm = 80", "line_step_mm = nan", "out of range"),
        ] {
            let e = broken(find, replace);
            assert!(e.contains(want), "{replace}: {e}");
            let line = GOOD.replacen(find, replace, 1).lines().position(|l| l.contains(replace)).unwrap() + 1;
            assert!(e.contains(&format!("bad.toml:{line}:")), "{replace}: line {line}: {e}");
        }
        let e = broken("period_s = 3.0", "period_s = inf");
        let line = GOOD.lines().position(|l| l.starts_with("period_s")).unwrap() + 1;
        assert!(e.contains(&format!("bad.toml:{line}:")) && e.contains("period_s must be a positive number"), "{e}");
    }

    #[test]
    fn a_state_no_transition_leaves_is_a_warning() {
        let text = GOOD.replace("from = \"go\"\nto = \"wait\"", "from = \"wait\"\nto = \"wait\"");
        let loaded = parse("dead.toml", &text).unwrap();
        assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
        let line = text.lines().position(|l| l.starts_with("states")).unwrap() + 1;
        assert!(loaded.warnings[0].contains("state \"go\" is a dead end") && loaded.warnings[0].starts_with(&format!("dead.toml:{line}:")), "{:?}", loaded.warnings);
    }

    #[test]
    fn many_ties_out_of_one_state_are_one_warning_and_a_huge_file_is_refused_by_name() {
        let mut text = GOOD.to_owned();
        let extra: String = (0..300)
            .map(|k| format!("\n[[roles.transitions]]\nname = \"X{k}\"\nfrom = \"wait\"\nto = \"wait\"\nwhen = [\"BALL_Y < 0.9\"]\nplan = \"HALT\"\npreferability = 2\n"))
            .collect();
        let at = text.find("[[roles.transitions]]\nname = \"T2\"").unwrap();
        text.insert_str(at, &extra);
        let loaded = parse("ties.toml", &text).unwrap();
        // 301 transitions tie out of "wait": 45 150 pairs, one warning.
        assert_eq!(loaded.warnings.len(), 1, "{:?}", &loaded.warnings[..loaded.warnings.len().min(3)]);
        assert!(loaded.warnings[0].contains("more such pairs leave this state"), "{}", loaded.warnings[0]);
        let big = format!("{GOOD}\n# {}\n", "x".repeat(MAX_STRATEGY_BYTES));
        let e = parse("big.toml", &big).unwrap_err().to_string();
        assert!(e.starts_with("big.toml: is ") && e.contains("at most 1024 KiB"), "{e}");
        let many: String = (0..=MAX_TRANSITIONS)
            .map(|k| format!("\n[[roles.transitions]]\nname = \"Y{k}\"\nfrom = \"wait\"\nto = \"wait\"\nwhen = [\"BALL_Y < 0.9\"]\nplan = \"HALT\"\npreferability = {k}\n"))
            .collect();
        let mut text = GOOD.to_owned();
        text.insert_str(at, &many);
        if text.len() <= MAX_STRATEGY_BYTES {
            let e = parse("many.toml", &text).unwrap_err().to_string();
            assert!(e.contains("transitions; a strategy may have at most 5000"), "{e}");
        }
    }

    #[test]
    fn equal_preferability_that_can_both_fire_is_a_warning() {
        let text = GOOD.replace(
            "[[roles.transitions]]\nname = \"T2\"",
            "[[roles.transitions]]\nname = \"T3\"\nfrom = \"wait\"\nto = \"wait\"\nwhen = [\"BALL_Y < 0.9\"]\nplan = \"HALT\"\npreferability = 2\n\n[[roles.transitions]]\nname = \"T2\"",
        );
        let loaded = parse("warn.toml", &text).unwrap();
        assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
        assert!(loaded.warnings[0].contains("\"T1\" and \"T3\"") && loaded.warnings[0].contains("listed first"));
        // Disjoint guards do not warn.
        let text = text.replace("when = [\"BALL_Y < 0.9\"]", "when = [\"BALL_X < 0.5\"]");
        assert!(parse("ok.toml", &text).unwrap().warnings.is_empty());
    }

    #[test]
    fn syntax_errors_and_unknown_fields_name_the_file_and_line() {
        let e = broken("preferability = 2", "preferability = ");
        assert!(e.starts_with("bad.toml:") && e.contains("line 26"), "{e}");
        let e = broken("preferability = 2", "preference = 2");
        assert!(e.contains("bad.toml") && e.contains("preference"), "{e}");
        let e = broken("index = 2", "index = 7");
        assert!(e.contains("takes an index of 1 to 3"), "{e}");
    }

    #[test]
    fn a_misspelt_or_out_of_range_plan_attribute_names_file_line_role_transition_and_plan() {
        let e = broken("attributes = { line_step_mm = 80 }", "attributes = { line_stepp_mm = 80 }");
        assert!(e.starts_with("bad.toml:25:"), "{e}");
        assert!(e.contains("\"striker\"") && e.contains("\"T1\"") && e.contains("plan PEN_DEFENDER has no attribute \"line_stepp_mm\""), "{e}");
        assert!(e.contains("line_step_mm, pursuit, max_speed_mm_s"), "{e}");
        let e = broken("attributes = { line_step_mm = 80 }", "attributes = { line_step_mm = -80 }");
        assert!(e.starts_with("bad.toml:25:") && e.contains("out of range: 0 to 500 mm"), "{e}");
        // Every plan takes a speed cap.
        parse("ok.toml", &GOOD.replace("line_step_mm = 80", "max_speed_mm_s = 900")).unwrap();
    }

    #[test]
    fn kick_off_formations_follow_the_rules_and_errors_name_the_robot() {
        // Without a table: the default formation, which is legal.
        let s = parse("good.toml", GOOD).unwrap().strategy;
        assert_eq!(s.kick_off, DEFAULT_KICK_OFF);
        KickOff::check(&DEFAULT_KICK_OFF.attack, true).unwrap();
        KickOff::check(&DEFAULT_KICK_OFF.defend, false).unwrap();
        let with = |table: &str| parse("ko.toml", &GOOD.replacen("[[roles]]", &format!("{table}\n\n[[roles]]"), 1));
        let s = with("[kick_off]\nattack = [[-1000, 0], [-650, 300], [-100, 0], [-300, 200], [-400, -250]]").unwrap().strategy;
        assert_eq!(s.kick_off.attack[2], (-100.0, 0.0));
        assert_eq!(s.kick_off.defend, DEFAULT_KICK_OFF.defend);
        let refused = |table: &str| with(table).expect_err("refused").to_string();
        // Defending inside the centre circle: the file, line, key and robot.
        let e = refused("[kick_off]\ndefend = [[-1000, 0], [-650, 300], [-100, 0], [-300, 200], [-400, -250]]");
        assert!(e.starts_with("ko.toml:13:") && e.contains("[kick_off] defend") && e.contains("robot 2 is inside the centre circle"), "{e}");
        let e = refused("[kick_off]\nattack = [[-1000, 0], [-650, 300], [-100, 0], [-150, 150], [-400, -250]]");
        assert!(e.contains("robots 2 and 3 are both inside the centre circle"), "{e}");
        let e = refused("[kick_off]\nattack = [[-1000, 0], [-650, 300], [100, 0], [-300, 200], [-400, -250]]");
        assert!(e.contains("robot 2") && e.contains("own half"), "{e}");
        let e = refused("[kick_off]\nattack = [[-1000, 0], [-650, 300]]");
        assert!(e.contains("needs 5 spots"), "{e}");
        let e = refused("[kick_off]\nattack = [[-1000, 0], [-650, 300], [-650, 330], [-300, 200], [-400, -250]]");
        assert!(e.contains("robots 1 and 2 overlap"), "{e}");
        // 110 mm apart clears the diagonal, but not once each is put down
        // 20 mm off its spot towards the other.
        let e = refused("[kick_off]\nattack = [[-1000, 0], [-650, 300], [-650, 190], [-300, 200], [-400, -250]]");
        assert!(e.contains("robots 1 and 2 overlap"), "{e}");
        let e = refused("[kick_off]\nattack = [[-1000, 0], [-650, 300], [-40, 0], [-300, 200], [-400, -250]]");
        assert!(e.contains("robot 2") && e.contains("touches the ball"), "{e}");
    }

    #[test]
    fn built_in_strategies_load_by_name_and_unknown_names_list_them() {
        assert_eq!(builtin("ball-chaser").unwrap().strategy.source, "builtin:ball-chaser");
        let e = builtin("tiki-taka").err().unwrap().to_string();
        assert!(e.contains("tiki-taka") && e.contains("ball-chaser"), "{e}");
    }
}
