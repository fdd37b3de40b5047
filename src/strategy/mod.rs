//! The strategy stage: WorldData in; Observations, the decision trace and
//! the ActionSet out. Pure code.
//!
//! One Player per Role. Each frame every Player *sees* its Observations,
//! *thinks* with its Role's state machine and *acts* through a Plan, which
//! the Action Creator turns into an Action for Motion. ELAPSED_TIME comes
//! from log time, never the wall clock.

pub mod builtin;
pub mod explain;
pub mod file;
pub mod fsm;
pub mod model;
pub mod observation;
pub mod plan;
pub mod schema;

use file::Strategy;
use observation::Scene;
use plan::PlanSpec;

use crate::geom::V2;
use crate::msg::v1::{
    ActionSet, Observations, Plan, PlanAttribute, PlayerDecision, PlayerObservations, StrategyDecisions, ObservationValue,
    WorldData,
};
use crate::runtime::{Ctx, Current, Stage, StageError};

struct Player {
    state: usize,
    entered_ns: u64,
    plan: PlanSpec,
    robot_id: u32,
}

/// The strategy stage.
pub struct StrategyStage {
    strategy: Strategy,
    players: Vec<Player>,
    timer_start_ns: Option<u64>,
    last_sync: Vec<f64>,
}

/// Below this gain in summed travel (mm), role switching keeps the current
/// assignment, so roles do not flap between robots.
pub const SWITCH_HYSTERESIS_MM: f64 = 50.0;

impl StrategyStage {
    pub fn new(strategy: Strategy) -> StrategyStage {
        let players = strategy
            .roles
            .iter()
            .map(|r| Player { state: r.machine.initial, entered_ns: 0, plan: r.machine.initial_plan.clone(), robot_id: r.robot_id })
            .collect();
        StrategyStage { strategy, players, timer_start_ns: None, last_sync: Vec::new() }
    }

    pub fn strategy(&self) -> &Strategy {
        &self.strategy
    }

    fn elapsed_s(&mut self, ctx: &Ctx, scene: &Scene) -> f64 {
        let reference = self.players.first().map_or(0, |p| p.robot_id);
        let values = observation::observe(scene, reference, 0.0);
        let sync: Vec<f64> = self
            .strategy
            .timer
            .restart_on
            .iter()
            .filter_map(|o| observation::index(*o).map(|i| values[i]))
            .collect();
        let start = self.timer_start_ns.get_or_insert(ctx.log_time_ns);
        if !self.last_sync.is_empty() && sync != self.last_sync {
            *start = ctx.log_time_ns;
        }
        self.last_sync = sync;
        if let Some(period) = self.strategy.timer.period_s {
            let period_ns = (period * 1e9) as u64;
            if period_ns > 0 {
                while ctx.log_time_ns.saturating_sub(*start) >= period_ns {
                    *start += period_ns;
                }
            }
        }
        ctx.log_time_ns.saturating_sub(*start) as f64 * 1e-9
    }

    /// Reassign switchable roles to minimise the summed distance from each
    /// robot to its role's target (thesis 4.4.1), exactly, over every
    /// permutation.
    fn switch_roles(&mut self, scene: &Scene) {
        let switchable: Vec<usize> =
            (0..self.players.len()).filter(|i| self.strategy.roles[*i].switchable).collect();
        if switchable.len() < 2 {
            return;
        }
        let targets: Vec<V2> = switchable
            .iter()
            .map(|&i| {
                let a = plan::action(&self.players[i].plan, self.players[i].robot_id, scene);
                let t = a.target.unwrap_or_default();
                V2::new(t.x_mm, t.y_mm)
            })
            .collect();
        let robots: Vec<u32> = switchable.iter().map(|&i| self.players[i].robot_id).collect();
        let cost = |perm: &[usize]| -> f64 {
            perm.iter()
                .enumerate()
                .map(|(role, &r)| scene.robot(robots[r]).map_or(1e9, |(p, _)| (p - targets[role]).norm()))
                .sum()
        };
        let identity: Vec<usize> = (0..robots.len()).collect();
        let mut best = (cost(&identity), identity.clone());
        let mut perm = identity.clone();
        while next_permutation(&mut perm) {
            let c = cost(&perm);
            if c < best.0 {
                best = (c, perm.clone());
            }
        }
        if best.0 + SWITCH_HYSTERESIS_MM < cost(&identity) {
            for (role, &r) in best.1.iter().enumerate() {
                self.players[switchable[role]].robot_id = robots[r];
            }
        }
    }
}

/// Lexicographic next permutation; false after the last one.
fn next_permutation(p: &mut [usize]) -> bool {
    let Some(i) = (1..p.len()).rev().find(|&i| p[i - 1] < p[i]) else { return false };
    let j = (i..p.len()).rev().find(|&j| p[j] > p[i - 1]).unwrap_or(i);
    p.swap(i - 1, j);
    p[i..].reverse();
    true
}

fn plan_msg(spec: &PlanSpec) -> Plan {
    Plan {
        r#type: spec.plan as i32,
        index: spec.index,
        attributes: spec.attributes.iter().map(|(name, value)| PlanAttribute { name: name.clone(), value: *value }).collect(),
    }
}

impl Stage for StrategyStage {
    type Input = Current<WorldData>;
    type Output = (Observations, StrategyDecisions, ActionSet);

    fn step(&mut self, ctx: &Ctx, Current(world): Current<WorldData>) -> Result<Self::Output, StageError> {
        let mut observations = Observations { header: ctx.header(), players: Vec::new() };
        let mut decisions = StrategyDecisions {
            header: ctx.header(),
            strategy: self.strategy.name.clone(),
            formation: self.strategy.formation.clone(),
            tactic: self.strategy.tactic.clone(),
            players: Vec::new(),
        };
        let mut actions = ActionSet { header: ctx.header(), actions: Vec::new() };
        // Without a ball there is nothing to decide: every Player halts.
        let Some(scene) = Scene::from_world(&world) else {
            for p in &self.players {
                actions.actions.push(plan::action(&PlanSpec::new(crate::msg::v1::PlanType::Halt), p.robot_id, &Scene {
                    ball: V2::zeros(),
                    ball_velocity: V2::zeros(),
                    ours: Vec::new(),
                    opponents: Vec::new(),
                }));
            }
            return Ok((observations, decisions, actions));
        };
        let elapsed = self.elapsed_s(ctx, &scene);
        if self.strategy.role_switching {
            self.switch_roles(&scene);
        }
        for (i, player) in self.players.iter_mut().enumerate() {
            let machine = &self.strategy.roles[i].machine;
            let values = observation::observe(&scene, player.robot_id, elapsed);
            let decision = machine.decide(player.state, &values);
            let state_before = player.state;
            let time_in_state_s = ctx.log_time_ns.saturating_sub(player.entered_ns) as f64 * 1e-9;
            let fired = decision.fired.map(|k| &machine.transitions[k]);
            if let Some(t) = fired {
                if t.to != player.state {
                    player.entered_ns = ctx.log_time_ns;
                }
                player.state = t.to;
                player.plan = t.plan.clone();
            }
            observations.players.push(PlayerObservations {
                robot_id: player.robot_id,
                role: machine.role.clone(),
                values: observation::ALL
                    .iter()
                    .zip(values)
                    .map(|(o, value)| ObservationValue { observation: *o as i32, value })
                    .collect(),
            });
            decisions.players.push(PlayerDecision {
                robot_id: player.robot_id,
                role: machine.role.clone(),
                state: machine.states[state_before].clone(),
                time_in_state_s,
                transitions: decision.traces,
                transition_fired: fired.map(|t| t.name.clone()).unwrap_or_default(),
                next_state: machine.states[player.state].clone(),
                plan: Some(plan_msg(&player.plan)),
            });
            actions.actions.push(plan::action(&player.plan, player.robot_id, &scene));
        }
        Ok((observations, decisions, actions))
    }

    fn reset(&mut self) {
        *self = StrategyStage::new(self.strategy.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::{BallState, Pose2, RobotState, Team, TrackStatus, Point2};

    fn world(ball: (f64, f64), robots: &[(u32, f64, f64)]) -> WorldData {
        WorldData {
            robots: robots
                .iter()
                .map(|&(id, x, y)| {
                    let p = Some(Pose2 { x_mm: x, y_mm: y, theta_rad: 0.0 });
                    RobotState { robot_id: id, team: Team::Home as i32, status: TrackStatus::Tracked as i32, observed: p, predicted: p, ..Default::default() }
                })
                .collect(),
            ball: Some(BallState { status: TrackStatus::Tracked as i32, observed: Some(Point2 { x_mm: ball.0, y_mm: ball.1 }), ..Default::default() }),
            ..Default::default()
        }
    }

    #[test]
    fn permutations_are_all_visited() {
        let mut p = vec![0, 1, 2, 3];
        let mut n = 1;
        while next_permutation(&mut p) {
            n += 1;
        }
        assert_eq!(n, 24);
    }

    #[test]
    fn ball_chaser_keeps_goal_and_chases_with_a_full_trace() {
        let loaded = file::builtin("ball-chaser").unwrap();
        assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        let mut s = StrategyStage::new(loaded.strategy);
        let w = world((300.0, 100.0), &[(0, -1000.0, 0.0), (1, 0.0, 0.0), (2, 100.0, 300.0), (3, -300.0, -200.0), (4, 500.0, 0.0)]);
        let (obs, decisions, actions) = s.step(&Ctx::new(0, 0), Current(w)).unwrap();
        assert_eq!(obs.players.len(), 5);
        assert!(obs.players.iter().all(|p| p.values.len() == 29));
        assert_eq!(actions.actions.len(), 5);
        let keeper = &decisions.players[0];
        assert_eq!((keeper.role.as_str(), keeper.state.as_str(), keeper.transition_fired.as_str()), ("keeper", "guard", "K2"));
        assert_eq!(keeper.transitions.len(), 2);
        assert!(!keeper.transitions[0].enabled && keeper.transitions[1].fired);
        assert_eq!(actions.actions[1].plan, crate::msg::v1::PlanType::ScoreDirectPursuit as i32);
    }

    #[test]
    fn a_ball_lying_in_our_goal_area_makes_the_keeper_clear_it() {
        let mut s = StrategyStage::new(file::builtin("ball-chaser").unwrap().strategy);
        let w = world((-1000.0, 50.0), &[(0, -1050.0, 0.0)]);
        let (_, d, a) = s.step(&Ctx::new(0, 0), Current(w)).unwrap();
        assert_eq!((d.players[0].transition_fired.as_str(), d.players[0].next_state.as_str()), ("K1", "clear"));
        assert_eq!(a.actions[0].plan, crate::msg::v1::PlanType::PanicShoot as i32);
        // It stays in "clear" while the ball is in the goal area, and the trace
        // says how long it has been there.
        let (_, d, _) = s.step(&Ctx::new(1, 30_000_000), Current(world((-1000.0, 50.0), &[(0, -1050.0, 0.0)]))).unwrap();
        assert_eq!(d.players[0].state, "clear");
        assert!((d.players[0].time_in_state_s - 0.03).abs() < 1e-9);
        let (_, d, _) = s.step(&Ctx::new(2, 60_000_000), Current(world((0.0, 0.0), &[(0, -1050.0, 0.0)]))).unwrap();
        assert_eq!(d.players[0].next_state, "guard");
    }

    /// Walk the thesis's 1-3 attackers through their time-action tables:
    /// 3.5 s with the ball in the offense, then 3.5 s with it in the defense.
    #[test]
    fn the_rotational_attackers_never_hold_the_same_plan_while_the_ball_stays_in_one_half() {
        use crate::msg::v1::PlanType;
        let mut s = StrategyStage::new(file::builtin("one-three-thesis").unwrap().strategy);
        let robots = [(0, -1000.0, 0.0), (1, -800.0, 0.0), (2, 0.0, 300.0), (3, -200.0, -300.0), (4, 200.0, 0.0)];
        let mut timeline: Vec<(f64, [i32; 3])> = Vec::new();
        for frame in 0..234u64 {
            let t_ns = frame * 30_000_000;
            let ball = if t_ns < 3_500_000_000 { (400.0, 100.0) } else { (-400.0, -100.0) };
            let (_, decisions, actions) = s.step(&Ctx::new(frame, t_ns), Current(world(ball, &robots))).unwrap();
            let plans = [2, 3, 4].map(|i: usize| actions.actions[i].plan);
            assert!(plans[0] != plans[1] && plans[1] != plans[2] && plans[0] != plans[2], "frame {frame}: {plans:?}");
            assert!(decisions.players[2..].iter().all(|p| p.next_state == if ball.0 > 0.0 { "offense" } else { "defense" }));
            timeline.push((t_ns as f64 * 1e-9, plans));
        }
        let at = |t: f64| timeline.iter().find(|(s, _)| (*s - t).abs() < 0.016).unwrap().1;
        let (sd, ba, op) = (PlanType::ScoreDirect as i32, PlanType::BackupAttacker as i32, PlanType::OffensivePosition as i32);
        // Offense, one step per second, each attacker in its own order.
        assert_eq!(at(0.51), [sd, ba, op]);
        assert_eq!(at(1.5), [ba, op, sd]);
        assert_eq!(at(2.49), [op, sd, ba]);
        // After 3 s the cycle starts again.
        assert_eq!(at(3.3), [sd, ba, op]);
        // The ball enters the defense at 3.51 s: the timer restarts there.
        // Every attacker stands on the far side of the ball (x > -400), so
        // the intercepting step gets goal-side first with FIRST_DEFENDER.
        let (fd, bo, ca) = (PlanType::FirstDefender as i32, PlanType::BlockOpponent as i32, PlanType::CentralAttacker as i32);
        assert_eq!(at(3.6), [fd, bo, ca]);
        assert_eq!(at(4.71), [bo, ca, fd]);
        assert_eq!(at(5.7), [ca, fd, bo]);
        assert_eq!(at(6.6), [fd, bo, ca]);
        // From our side of the ball the same step intercepts.
        let mut s = StrategyStage::new(file::builtin("one-three-thesis").unwrap().strategy);
        let goal_side = [(0, -1000.0, 0.0), (1, -800.0, 0.0), (2, -600.0, 0.0), (3, -200.0, -300.0), (4, 200.0, 0.0)];
        for frame in 0..3u64 {
            let (_, _, actions) = s.step(&Ctx::new(frame, frame * 30_000_000), Current(world((-400.0, -100.0), &goal_side))).unwrap();
            assert_eq!(actions.actions[2].plan, PlanType::Intercept as i32, "frame {frame}");
        }
    }

    /// mi20's 1-3 (docs/strategy-tuning.md): all three attackers strike
    /// in the offense; in the defense two strike and one blocks, and the
    /// blocker changes every 2 s. Every strike intercepts, and the keeper
    /// and the defender drive by pure pursuit.
    #[test]
    fn our_one_three_strikes_with_three_in_the_offense_and_rotates_the_blocker_in_the_defense() {
        use crate::msg::v1::PlanType;
        let loaded = file::builtin("one-three-rotational").unwrap();
        let transitions = |from: usize, to: usize| loaded.strategy.roles[from..to].iter().flat_map(|r| &r.machine.transitions);
        assert!(transitions(2, 5).filter(|t| t.plan.plan == PlanType::ScoreDirect).all(|t| t.plan.attributes.get("intercept") == Some(&1.0)));
        let defending = [PlanType::Keeper, PlanType::BlockBall, PlanType::PenDefender];
        let pursuing = transitions(0, 2).filter(|t| defending.contains(&t.plan.plan));
        assert!(pursuing.clone().count() == 4 && pursuing.clone().all(|t| t.plan.attributes.get("pursuit") == Some(&1.0)));

        let mut s = StrategyStage::new(loaded.strategy);
        let robots = [(0, -1000.0, 0.0), (1, -800.0, 0.0), (2, 0.0, 300.0), (3, -200.0, -300.0), (4, 200.0, 0.0)];
        let (sd, bo) = (PlanType::ScoreDirect as i32, PlanType::BlockOpponent as i32);
        let mut blockers = Vec::new();
        for frame in 0..334u64 {
            let t_ns = frame * 30_000_000;
            let offense = t_ns < 3_500_000_000;
            let ball = if offense { (400.0, 100.0) } else { (-400.0, -100.0) };
            let (_, _, actions) = s.step(&Ctx::new(frame, t_ns), Current(world(ball, &robots))).unwrap();
            let plans = [2, 3, 4].map(|i: usize| actions.actions[i].plan);
            if offense {
                assert_eq!(plans, [sd, sd, sd], "frame {frame}");
            } else {
                assert_eq!((plans.iter().filter(|p| **p == sd).count(), plans.iter().filter(|p| **p == bo).count()), (2, 1), "frame {frame}: {plans:?}");
                let blocker = plans.iter().position(|p| *p == bo).unwrap();
                if blockers.last() != Some(&blocker) {
                    blockers.push(blocker);
                }
            }
        }
        // The defense begins at 3.51 s and lasts 6.5 s: attacker3 blocks
        // first, then attacker2, then attacker1, then attacker3 again.
        assert_eq!(blockers, [2, 1, 0, 2]);
    }

    #[test]
    fn every_builtin_strategy_loads_without_warnings_and_decides() {
        for (name, _) in file::BUILTIN {
            let loaded = file::builtin(name).unwrap();
            assert!(loaded.warnings.is_empty(), "{name}: {:?}", loaded.warnings);
            assert_eq!(loaded.strategy.roles.len(), 5, "{name}");
            let mut s = StrategyStage::new(loaded.strategy);
            let w = world((100.0, 50.0), &[(0, -1000.0, 0.0), (1, -700.0, 0.0), (2, -300.0, 200.0), (3, -300.0, -200.0), (4, 0.0, 0.0)]);
            let (_, d, a) = s.step(&Ctx::new(0, 0), Current(w)).unwrap();
            assert_eq!((d.players.len(), a.actions.len()), (5, 5), "{name}");
        }
    }

    #[test]
    fn observations_from_hand_built_world_data() {
        // Our robot 1 at (0, 0) with the ball behind it at (-400, 0); a team
        // mate far forward with a free line from the ball.
        let w = world((-400.0, 0.0), &[(1, 0.0, 0.0), (2, 600.0, 300.0)]);
        let scene = Scene::from_world(&w).unwrap();
        let v = observation::observe(&scene, 1, 0.0);
        let get = |o| v[observation::index(o).unwrap()];
        use crate::msg::v1::Observation as O;
        assert_eq!((get(O::BallIsBackward), get(O::BallIsForward)), (1.0, 0.0));
        assert_eq!(get(O::PassTeamMate), 1.0);
        assert_eq!(get(O::BallOnOurSide), 1.0);
        assert!((get(O::XPos) - 0.5).abs() < 1e-12);
        // An opponent on the passing line takes the pass away.
        let mut w = w;
        w.opponents.push(RobotState {
            robot_id: 0,
            team: Team::Away as i32,
            status: TrackStatus::Tracked as i32,
            observed: Some(Pose2 { x_mm: 100.0, y_mm: 150.0, theta_rad: 0.0 }),
            ..Default::default()
        });
        let v = observation::observe(&Scene::from_world(&w).unwrap(), 1, 0.0);
        assert_eq!(v[observation::index(O::PassTeamMate).unwrap()], 0.0);
    }

    /// Two switchable roles whose targets lie each near the other's robot:
    /// role switching swaps them; with it off, they keep their robots.
    #[test]
    fn role_switching_assigns_roles_to_minimise_travel_exactly() {
        let text = r#"
name = "switch"
formation = "0-3"
tactic = "test"
role_switching = true

[[roles]]
name = "left"
robot = 1
switchable = true
states = ["s"]
initial = "s"
initial_plan = "MOVE"

[[roles.transitions]]
name = "L"
from = "s"
to = "s"
plan = "MOVE"
attributes = { x = 0.5, y = 0.9 }

[[roles]]
name = "right"
robot = 2
switchable = true
states = ["s"]
initial = "s"
initial_plan = "MOVE"

[[roles.transitions]]
name = "R"
from = "s"
to = "s"
plan = "MOVE"
attributes = { x = 0.5, y = 0.1 }

[[roles]]
name = "centre"
robot = 3
switchable = true
states = ["s"]
initial = "s"
initial_plan = "MOVE"

[[roles.transitions]]
name = "C"
from = "s"
to = "s"
plan = "MOVE"
attributes = { x = 0.5, y = 0.5 }
"#;
        let strategy = file::parse("switch.toml", text).unwrap().strategy;
        // Robot 1 stands at the right target, robot 2 at the left, robot 3 in between.
        let w = world((0.0, 0.0), &[(1, 0.0, -720.0), (2, 0.0, 720.0), (3, 0.0, 0.0)]);
        let mut s = StrategyStage::new(strategy.clone());
        // Frame 0 sets the plans; frame 1 switches on their targets.
        s.step(&Ctx::new(0, 0), Current(w.clone())).unwrap();
        let (_, d, a) = s.step(&Ctx::new(1, 30_000_000), Current(w.clone())).unwrap();
        let robot_of = |role: &str| d.players.iter().find(|p| p.role == role).unwrap().robot_id;
        assert_eq!((robot_of("left"), robot_of("right"), robot_of("centre")), (2, 1, 3));
        assert!(a.actions.iter().all(|a| a.target.unwrap().y_mm.abs() < 721.0));
        let mut fixed = strategy;
        fixed.role_switching = false;
        let mut s = StrategyStage::new(fixed);
        s.step(&Ctx::new(0, 0), Current(w.clone())).unwrap();
        let (_, d, _) = s.step(&Ctx::new(1, 30_000_000), Current(w)).unwrap();
        assert_eq!(d.players.iter().map(|p| p.robot_id).collect::<Vec<_>>(), vec![1, 2, 3]);
    }

    #[test]
    fn without_a_ball_every_player_halts() {
        let mut s = StrategyStage::new(file::builtin("ball-chaser").unwrap().strategy);
        let mut w = world((0.0, 0.0), &[(0, -1000.0, 0.0)]);
        w.ball = None;
        let (_, _, a) = s.step(&Ctx::new(0, 0), Current(w)).unwrap();
        assert!(a.actions.iter().all(|a| a.controller == crate::msg::v1::Controller::Halt as i32));
    }
}
