//! Tournament summaries: per-strategy means over matches with 95 %
//! confidence intervals (Student's t), and paired differences between the
//! two strategies of the same matches. Pure functions over match
//! statistics.

use serde::Serialize;

use super::thesis::ThesisMeasures;
use super::{MatchStats, TeamStats};

/// A mean with its 95 % confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub low: f64,
    pub high: f64,
    pub n: usize,
}

/// The 97.5 % quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110,
        2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        d if d <= 30 => TABLE[d - 1],
        d if d <= 60 => 2.042 - (d - 30) as f64 * (2.042 - 2.000) / 30.0,
        d if d <= 120 => 2.000 - (d - 60) as f64 * (2.000 - 1.980) / 60.0,
        _ => 1.960,
    }
}

/// Mean and 95 % interval of `xs`.
pub fn estimate(xs: &[f64]) -> Estimate {
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n.max(1) as f64;
    if n < 2 {
        return Estimate { mean, low: f64::NEG_INFINITY, high: f64::INFINITY, n };
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let half = t975(n - 1) * (var / n as f64).sqrt();
    Estimate { mean, low: mean - half, high: mean + half, n }
}

/// Mean and 95 % interval of `xs`, a measure that cannot leave `[lo, hi]`
/// (a count is never below 0, a share never above 1): the t interval is
/// clamped to those bounds, and with fewer than two values it is the
/// bounds themselves.
pub fn estimate_in(xs: &[f64], lo: f64, hi: f64) -> Estimate {
    let e = estimate(xs);
    Estimate { low: e.low.max(lo), high: e.high.min(hi), ..e }
}

/// A count or a rate: never below 0.
fn counted(xs: &[f64]) -> Estimate {
    estimate_in(xs, 0.0, f64::INFINITY)
}

/// A share of the match: between 0 and 1.
fn share(xs: &[f64]) -> Estimate {
    estimate_in(xs, 0.0, 1.0)
}

impl Estimate {
    /// `0.512 [0.311, 0.713]`; with one value, no interval; with none, "no data".
    pub fn show(&self) -> String {
        match self.n {
            0 => "no data".to_owned(),
            1 => format!("{:.3} (1 match, no interval)", self.mean),
            _ => format!("{:.3} [{:.3}, {:.3}]", self.mean, self.low, self.high),
        }
    }
}

/// One side's record over the tournament.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Side {
    pub strategy: String,
    pub goals_for: Estimate,
    pub goals_against: Estimate,
    /// Goals this side put into its own net (see [`super`]).
    pub own_goals: Estimate,
    pub wins: usize,
    pub draws: usize,
    pub losses: usize,
    pub shots_per_second: Estimate,
    pub possession: Estimate,
    /// Only for our (home) pipeline, whose motion stage reports stuck events.
    pub stuck_per_minute: Option<Estimate>,
    /// The thesis's Table 14 measures (see [`super::thesis`]).
    pub shot_attempts_per_second: Estimate,
    /// Over the matches with a failed shot followed by an attempt.
    pub recovery_after_failed_shot_s: Estimate,
    pub penalty_area_three_or_more_share: Estimate,
    pub penalty_area_two_share: Estimate,
    pub long_dribbles_conceded: Estimate,
    pub long_dribbles_conceded_ending_in_shot: Estimate,
}

/// Home minus away, match by match, for each Table 14 measure.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ThesisDifferences {
    pub shot_attempts_per_second: Estimate,
    /// Over the matches where both teams have a recovery time.
    pub recovery_after_failed_shot_s: Estimate,
    pub penalty_area_three_or_more_share: Estimate,
    pub penalty_area_two_share: Estimate,
    pub long_dribbles_conceded_ending_in_shot: Estimate,
}

/// The whole tournament.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tournament {
    pub matches: usize,
    pub duration_s: f64,
    pub home: Side,
    pub away: Side,
    /// Home minus away, match by match.
    pub goal_difference: Estimate,
    pub shots_per_second_difference: Estimate,
    pub thesis_difference: ThesisDifferences,
}

fn side(strategy: &str, stats: &[MatchStats], us: &str, them: &str, stuck: bool) -> Side {
    let gf: Vec<f64> = stats.iter().map(|s| figure(s, us, |t| f64::from(t.goals))).collect();
    let ga: Vec<f64> = stats.iter().map(|s| figure(s, them, |t| f64::from(t.goals))).collect();
    Side {
        strategy: strategy.to_owned(),
        wins: gf.iter().zip(&ga).filter(|(f, a)| f > a).count(),
        draws: gf.iter().zip(&ga).filter(|(f, a)| f == a).count(),
        losses: gf.iter().zip(&ga).filter(|(f, a)| f < a).count(),
        goals_for: counted(&gf),
        goals_against: counted(&ga),
        own_goals: counted(&stats.iter().map(|s| figure(s, us, |t| f64::from(t.own_goals))).collect::<Vec<_>>()),
        shots_per_second: counted(&stats.iter().map(|s| figure(s, us, |t| t.shots_per_second)).collect::<Vec<_>>()),
        possession: share(&stats.iter().map(|s| figure(s, us, |t| t.possession)).collect::<Vec<_>>()),
        stuck_per_minute: stuck.then(|| counted(&stats.iter().map(|s| s.stuck_events.per_minute).collect::<Vec<_>>())),
        shot_attempts_per_second: counted(&of(stats, us, |m| m.shot_attempts_per_second)),
        recovery_after_failed_shot_s: counted(&stats.iter().filter_map(|s| recovery_s(s, us)).collect::<Vec<_>>()),
        penalty_area_three_or_more_share: share(&of(stats, us, |m| m.penalty_area_three_or_more_share)),
        penalty_area_two_share: share(&of(stats, us, |m| m.penalty_area_two_share)),
        long_dribbles_conceded: counted(&of(stats, us, |m| f64::from(m.long_dribbles_conceded))),
        long_dribbles_conceded_ending_in_shot: counted(&of(stats, us, |m| f64::from(m.long_dribbles_conceded_ending_in_shot))),
    }
}

/// One figure of `team` in one match: 0 for a match without the team (a
/// team that never scored, shot or held the ball).
fn figure(s: &MatchStats, team: &str, get: impl Fn(&TeamStats) -> f64) -> f64 {
    s.teams.get(team).map_or(0.0, get)
}

/// One Table 14 measure of `team`, match by match.
fn of(stats: &[MatchStats], team: &str, measure: impl Fn(&ThesisMeasures) -> f64) -> Vec<f64> {
    stats.iter().map(|s| figure(s, team, |t| measure(&t.thesis))).collect()
}

/// `team`'s recovery time after failed shots in one match, where it has one.
fn recovery_s(s: &MatchStats, team: &str) -> Option<f64> {
    s.teams.get(team).and_then(|t| t.thesis.recovery_after_failed_shot_s)
}

fn thesis_difference(stats: &[MatchStats]) -> ThesisDifferences {
    let diff = |measure: &dyn Fn(&ThesisMeasures) -> f64| {
        estimate(&of(stats, "home", measure).iter().zip(of(stats, "away", measure)).map(|(h, a)| h - a).collect::<Vec<_>>())
    };
    ThesisDifferences {
        shot_attempts_per_second: diff(&|m| m.shot_attempts_per_second),
        recovery_after_failed_shot_s: estimate(&stats.iter().filter_map(|s| Some(recovery_s(s, "home")? - recovery_s(s, "away")?)).collect::<Vec<_>>()),
        penalty_area_three_or_more_share: diff(&|m| m.penalty_area_three_or_more_share),
        penalty_area_two_share: diff(&|m| m.penalty_area_two_share),
        long_dribbles_conceded_ending_in_shot: diff(&|m| f64::from(m.long_dribbles_conceded_ending_in_shot)),
    }
}

/// Summarise matches of `home` against `away`.
pub fn summarise(home: &str, away: &str, stats: &[MatchStats]) -> Tournament {
    Tournament {
        matches: stats.len(),
        duration_s: stats.iter().map(|s| s.duration_s).sum::<f64>() / stats.len().max(1) as f64,
        home: side(home, stats, "home", "away", true),
        away: side(away, stats, "away", "home", false),
        goal_difference: estimate(
            &stats.iter().map(|s| figure(s, "home", |t| f64::from(t.goals)) - figure(s, "away", |t| f64::from(t.goals))).collect::<Vec<_>>(),
        ),
        shots_per_second_difference: estimate(
            &stats.iter().map(|s| figure(s, "home", |t| t.shots_per_second) - figure(s, "away", |t| t.shots_per_second)).collect::<Vec<_>>(),
        ),
        thesis_difference: thesis_difference(stats),
    }
}

/// A verdict in words, with its interval: which side is ahead on `what`,
/// or that the interval cannot tell them apart.
pub fn verdict(t: &Tournament, what: &str, diff: &Estimate, unit: &str) -> String {
    if diff.n < 2 {
        return format!("{what}: {} paired match(es), too few to compare {} and {}", diff.n, t.home.strategy, t.away.strategy);
    }
    let interval = format!("{:+.3}{unit} (95 % CI {:+.3} to {:+.3}, {} matches)", diff.mean, diff.low, diff.high, diff.n);
    if diff.low > 0.0 {
        format!("{} has more {what} than {}: {interval}", t.home.strategy, t.away.strategy)
    } else if diff.high < 0.0 {
        format!("{} has more {what} than {}: {interval}", t.away.strategy, t.home.strategy)
    } else {
        format!("no clear difference in {what} between {} and {}: {interval}", t.home.strategy, t.away.strategy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_matches_a_worked_example() {
        // Mean 5, sample sd 1.5811, n 5: half-width 2.776 * 1.5811 / sqrt(5) = 1.963.
        let e = estimate(&[3.0, 4.0, 5.0, 6.0, 7.0]);
        assert!((e.mean - 5.0).abs() < 1e-12);
        assert!((e.high - e.mean - 1.963).abs() < 1e-3, "{e:?}");
        assert_eq!(estimate(&[2.0]).n, 1);
        assert!(estimate(&[2.0]).high.is_infinite());
        assert!((t975(1000) - 1.96).abs() < 1e-9);
    }

    #[test]
    fn intervals_keep_to_what_the_measure_can_be_and_say_when_there_is_no_data() {
        // Mostly 0 with one 2: the t interval reaches below zero, a count cannot.
        let goals = counted(&[0.0, 0.0, 0.0, 2.0, 0.0]);
        assert_eq!(goals.low, 0.0);
        assert!(goals.high > goals.mean);
        let possession = share(&[0.9, 1.0, 1.0, 0.95]);
        assert!(possession.high <= 1.0 && possession.low < possession.mean, "{possession:?}");
        assert_eq!(counted(&[]).show(), "no data");
        assert_eq!(share(&[0.5]).show(), "0.500 (1 match, no interval)");
        assert_eq!((share(&[0.5]).low, share(&[0.5]).high), (0.0, 1.0));
        assert!(!counted(&[0.0, 1.0]).show().contains("inf"));
    }

    #[test]
    fn the_verdict_names_the_side_ahead_only_when_the_interval_excludes_zero() {
        let t = summarise("a", "b", &[]);
        let ahead = Estimate { mean: 0.5, low: 0.1, high: 0.9, n: 8 };
        let unclear = Estimate { mean: 0.5, low: -0.1, high: 1.1, n: 8 };
        let behind = Estimate { mean: -0.5, low: -0.9, high: -0.1, n: 8 };
        assert!(verdict(&t, "goals", &ahead, "").starts_with("a has more goals than b"));
        assert!(verdict(&t, "goals", &behind, "").starts_with("b has more goals than a"));
        assert!(verdict(&t, "goals", &unclear, "").starts_with("no clear difference"));
    }
}
