//! `mi20 tournament`: closed-loop simulated matches of two strategies, one
//! seed each, played `--jobs` at a time; statistics per strategy with 95 %
//! confidence intervals, and verdicts with their intervals.
//!
//! Matches are headless (ground-truth vision, no images) so a tournament of
//! minutes of play runs in seconds; both teams run the same estimator,
//! motion and dead time, and only the strategies differ.

use std::process::ExitCode;

use anyhow::Context as _;

use super::TournamentArgs;
use crate::config::{RunConfig, StrategySource};
use crate::log::LoggedMsg;
use crate::pipeline::{registry, SimMatch};
use crate::runtime::VecSink;
use crate::stats::tournament::{summarise, verdict, Estimate};
use crate::stats::{MatchStats, MatchTally};

/// One headless match of `home` against `away` with `seed`.
pub fn play(home: &StrategySource, away: &StrategySource, seed: u64, duration_s: f64) -> anyhow::Result<MatchStats> {
    let registry = registry();
    let run = RunConfig::headless(seed, home.clone(), away.clone());
    let frames = (duration_s * 1e9 / run.timing.frame_period_ns as f64).round() as u64;
    let mut game = SimMatch::new(&registry, &run, frames)?;
    // Each frame's messages go into the tally as they are made, so a match
    // of any length is measured in constant memory.
    let mut tally = MatchTally::new(run.field, run.stats);
    let mut sink = VecSink::default();
    for f in 0..frames {
        game.step(f, &mut sink).with_context(|| format!("match with seed {seed}"))?;
        for (channel, log_time_ns, msg) in sink.messages.drain(..) {
            tally.push(&LoggedMsg { channel, log_time_ns, msg });
        }
    }
    Ok(tally.finish().0)
}

fn show(e: &Estimate) -> String {
    format!("{:.3} [{:.3}, {:.3}]", e.mean, e.low, e.high)
}

pub fn run(args: TournamentArgs) -> anyhow::Result<ExitCode> {
    if args.matches < 2 {
        anyhow::bail!("--matches must be at least 2 for a confidence interval, got {}", args.matches);
    }
    if !(args.duration.is_finite() && args.duration >= 1.0) {
        anyhow::bail!("--duration must be at least 1 s, got {}", args.duration);
    }
    // Refuse a bad strategy before any match starts; every match plays the
    // same text.
    let home = super::strategy("--home", &args.home)?;
    let away = super::strategy("--away", &args.away)?;
    let seeds: Vec<u64> = (0..args.matches).map(|i| args.first_seed + i).collect();
    let results = crate::stats::files::in_parallel(&seeds, args.jobs.clamp(1, 64), |&seed| {
        play(&home, &away, seed, args.duration).with_context(|| format!("seed {seed}"))
    });
    let stats = results.into_iter().collect::<anyhow::Result<Vec<MatchStats>>>()?;
    let t = summarise(&args.home, &args.away, &stats);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&t)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("{} matches of {:.0} s, seeds {}..{}, ground-truth vision; means with 95 % confidence intervals", t.matches, t.duration_s, args.first_seed, args.first_seed + args.matches - 1);
    println!("{:<24} {:>26} {:>26}", "", t.home.strategy, t.away.strategy);
    println!("{:<24} {:>26} {:>26}", "goals for", show(&t.home.goals_for), show(&t.away.goals_for));
    println!("{:<24} {:>26} {:>26}", "goals against", show(&t.home.goals_against), show(&t.away.goals_against));
    let wdl = |s: &crate::stats::tournament::Side| format!("{}-{}-{}", s.wins, s.draws, s.losses);
    println!("{:<24} {:>26} {:>26}", "won-drawn-lost", wdl(&t.home), wdl(&t.away));
    println!("{:<24} {:>26} {:>26}", "shots per second", show(&t.home.shots_per_second), show(&t.away.shots_per_second));
    println!("{:<24} {:>26} {:>26}", "possession", show(&t.home.possession), show(&t.away.possession));
    let stuck = t.home.stuck_per_minute.as_ref().map_or("-".to_owned(), show);
    println!("{:<24} {:>26} {:>26}", "stuck events per minute", stuck, "(not reported)");
    println!();
    println!("the thesis's Table 14 measures (README: Table 14 in numbers)");
    let rows: [(&str, fn(&crate::stats::tournament::Side) -> &Estimate); 6] = [
        ("shot attempts per second", |s| &s.shot_attempts_per_second),
        ("recovery after failed shot, s", |s| &s.recovery_after_failed_shot_s),
        ("3+ in own penalty area", |s| &s.penalty_area_three_or_more_share),
        ("2 in own penalty area", |s| &s.penalty_area_two_share),
        ("long dribbles conceded", |s| &s.long_dribbles_conceded),
        ("  ending in shot or goal", |s| &s.long_dribbles_conceded_ending_in_shot),
    ];
    for (name, get) in rows {
        println!("{:<32} {:>22} {:>22}", name, show(get(&t.home)), show(get(&t.away)));
    }
    println!();
    println!("verdict: {}", verdict(&t, "goals per match", &t.goal_difference, ""));
    println!("verdict: {}", verdict(&t, "shots per second", &t.shots_per_second_difference, "/s"));
    let d = &t.thesis_difference;
    println!("verdict: {}", verdict(&t, "shot attempts per second", &d.shot_attempts_per_second, "/s"));
    println!("verdict: {}", verdict(&t, "time from a failed shot to the next attempt", &d.recovery_after_failed_shot_s, " s"));
    println!("verdict: {}", verdict(&t, "time with 3+ robots in its penalty area", &d.penalty_area_three_or_more_share, ""));
    println!("verdict: {}", verdict(&t, "time with 2 robots in its penalty area", &d.penalty_area_two_share, ""));
    println!("verdict: {}", verdict(&t, "long dribbles conceded ending in a shot or goal", &d.long_dribbles_conceded_ending_in_shot, ""));
    Ok(ExitCode::SUCCESS)
}
