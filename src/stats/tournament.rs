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

/// A mean and variance kept as values arrive (Welford's update), so a
/// tournament of any length is summarised in constant memory. Values pushed
/// in the same order give the same bits.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Running {
    n: usize,
    mean: f64,
    /// The sum of squared deviations from the mean.
    m2: f64,
}

impl Running {
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let delta = x - self.mean;
        self.mean += delta / self.n as f64;
        self.m2 += delta * (x - self.mean);
    }

    pub fn of(xs: &[f64]) -> Running {
        let mut r = Running::default();
        xs.iter().for_each(|&x| r.push(x));
        r
    }

    /// Mean and 95 % interval of the values so far.
    pub fn estimate(&self) -> Estimate {
        let (n, mean) = (self.n, self.mean);
        if n < 2 {
            return Estimate { mean, low: f64::NEG_INFINITY, high: f64::INFINITY, n };
        }
        let var = self.m2 / (n - 1) as f64;
        let half = t975(n - 1) * (var / n as f64).sqrt();
        Estimate { mean, low: mean - half, high: mean + half, n }
    }

    /// As [`Running::estimate`], for a measure that cannot leave `[lo, hi]`
    /// (a count is never below 0, a share never above 1): the t interval is
    /// clamped to those bounds, and with fewer than two values it is the
    /// bounds themselves.
    pub fn estimate_in(&self, lo: f64, hi: f64) -> Estimate {
        let e = self.estimate();
        Estimate { low: e.low.max(lo), high: e.high.min(hi), ..e }
    }

    /// A count or a rate: never below 0.
    fn counted(&self) -> Estimate {
        self.estimate_in(0.0, f64::INFINITY)
    }

    /// A share of the match: between 0 and 1.
    fn share(&self) -> Estimate {
        self.estimate_in(0.0, 1.0)
    }
}

/// Mean and 95 % interval of `xs`.
pub fn estimate(xs: &[f64]) -> Estimate {
    Running::of(xs).estimate()
}

/// Mean and 95 % interval of `xs`, a measure that cannot leave `[lo, hi]`
/// (see [`Running::estimate_in`]).
pub fn estimate_in(xs: &[f64], lo: f64, hi: f64) -> Estimate {
    Running::of(xs).estimate_in(lo, hi)
}

#[cfg(test)]
fn counted(xs: &[f64]) -> Estimate {
    Running::of(xs).counted()
}

#[cfg(test)]
fn share(xs: &[f64]) -> Estimate {
    Running::of(xs).share()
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

/// One side's figures as matches arrive.
#[derive(Clone, Debug, Default)]
struct SideTally {
    goals_for: Running,
    goals_against: Running,
    own_goals: Running,
    wins: usize,
    draws: usize,
    losses: usize,
    shots_per_second: Running,
    possession: Running,
    stuck_per_minute: Running,
    shot_attempts_per_second: Running,
    recovery_after_failed_shot_s: Running,
    penalty_area_three_or_more_share: Running,
    penalty_area_two_share: Running,
    long_dribbles_conceded: Running,
    long_dribbles_conceded_ending_in_shot: Running,
}

impl SideTally {
    fn push(&mut self, s: &MatchStats, us: &str, them: &str) {
        let (gf, ga) = (figure(s, us, |t| f64::from(t.goals)), figure(s, them, |t| f64::from(t.goals)));
        self.goals_for.push(gf);
        self.goals_against.push(ga);
        match gf.total_cmp(&ga) {
            std::cmp::Ordering::Greater => self.wins += 1,
            std::cmp::Ordering::Equal => self.draws += 1,
            std::cmp::Ordering::Less => self.losses += 1,
        }
        self.own_goals.push(figure(s, us, |t| f64::from(t.own_goals)));
        self.shots_per_second.push(figure(s, us, |t| t.shots_per_second));
        self.possession.push(figure(s, us, |t| t.possession));
        self.stuck_per_minute.push(s.stuck_events.per_minute);
        let thesis = |measure: fn(&ThesisMeasures) -> f64| figure(s, us, |t| measure(&t.thesis));
        self.shot_attempts_per_second.push(thesis(|m| m.shot_attempts_per_second));
        if let Some(r) = recovery_s(s, us) {
            self.recovery_after_failed_shot_s.push(r);
        }
        self.penalty_area_three_or_more_share.push(thesis(|m| m.penalty_area_three_or_more_share));
        self.penalty_area_two_share.push(thesis(|m| m.penalty_area_two_share));
        self.long_dribbles_conceded.push(thesis(|m| f64::from(m.long_dribbles_conceded)));
        self.long_dribbles_conceded_ending_in_shot.push(thesis(|m| f64::from(m.long_dribbles_conceded_ending_in_shot)));
    }

    /// `stuck`: only our (home) pipeline's motion stage reports stuck events.
    fn finish(&self, strategy: &str, stuck: bool) -> Side {
        Side {
            strategy: strategy.to_owned(),
            goals_for: self.goals_for.counted(),
            goals_against: self.goals_against.counted(),
            own_goals: self.own_goals.counted(),
            wins: self.wins,
            draws: self.draws,
            losses: self.losses,
            shots_per_second: self.shots_per_second.counted(),
            possession: self.possession.share(),
            stuck_per_minute: stuck.then(|| self.stuck_per_minute.counted()),
            shot_attempts_per_second: self.shot_attempts_per_second.counted(),
            recovery_after_failed_shot_s: self.recovery_after_failed_shot_s.counted(),
            penalty_area_three_or_more_share: self.penalty_area_three_or_more_share.share(),
            penalty_area_two_share: self.penalty_area_two_share.share(),
            long_dribbles_conceded: self.long_dribbles_conceded.counted(),
            long_dribbles_conceded_ending_in_shot: self.long_dribbles_conceded_ending_in_shot.counted(),
        }
    }
}

/// One figure of `team` in one match: 0 for a match without the team (a
/// team that never scored, shot or held the ball).
fn figure(s: &MatchStats, team: &str, get: impl Fn(&TeamStats) -> f64) -> f64 {
    s.teams.get(team).map_or(0.0, get)
}

/// `team`'s recovery time after failed shots in one match, where it has one.
fn recovery_s(s: &MatchStats, team: &str) -> Option<f64> {
    s.teams.get(team).and_then(|t| t.thesis.recovery_after_failed_shot_s)
}

/// A tournament's figures as its matches arrive: what it keeps does not
/// grow with the number of matches. Matches pushed in the same order (seed
/// order, as `tournament` and `--merge` push them) give the same bits.
#[derive(Clone, Debug, Default)]
pub struct TournamentTally {
    matches: usize,
    duration_s: f64,
    home: SideTally,
    away: SideTally,
    goal_difference: Running,
    shots_per_second_difference: Running,
    thesis_difference: [Running; 5],
}

impl TournamentTally {
    pub fn push(&mut self, s: &MatchStats) {
        self.matches += 1;
        self.duration_s += s.duration_s;
        self.home.push(s, "home", "away");
        self.away.push(s, "away", "home");
        let diff = |get: &dyn Fn(&TeamStats) -> f64| figure(s, "home", get) - figure(s, "away", get);
        self.goal_difference.push(diff(&|t| f64::from(t.goals)));
        self.shots_per_second_difference.push(diff(&|t| t.shots_per_second));
        let d = &mut self.thesis_difference;
        d[0].push(diff(&|t| t.thesis.shot_attempts_per_second));
        if let (Some(h), Some(a)) = (recovery_s(s, "home"), recovery_s(s, "away")) {
            d[1].push(h - a);
        }
        d[2].push(diff(&|t| t.thesis.penalty_area_three_or_more_share));
        d[3].push(diff(&|t| t.thesis.penalty_area_two_share));
        d[4].push(diff(&|t| f64::from(t.thesis.long_dribbles_conceded_ending_in_shot)));
    }

    /// The summary of the matches of `home` against `away` pushed so far.
    pub fn finish(&self, home: &str, away: &str) -> Tournament {
        let d = &self.thesis_difference;
        Tournament {
            matches: self.matches,
            duration_s: self.duration_s / self.matches.max(1) as f64,
            home: self.home.finish(home, true),
            away: self.away.finish(away, false),
            goal_difference: self.goal_difference.estimate(),
            shots_per_second_difference: self.shots_per_second_difference.estimate(),
            thesis_difference: ThesisDifferences {
                shot_attempts_per_second: d[0].estimate(),
                recovery_after_failed_shot_s: d[1].estimate(),
                penalty_area_three_or_more_share: d[2].estimate(),
                penalty_area_two_share: d[3].estimate(),
                long_dribbles_conceded_ending_in_shot: d[4].estimate(),
            },
        }
    }
}

/// Summarise matches of `home` against `away`.
pub fn summarise(home: &str, away: &str, stats: &[MatchStats]) -> Tournament {
    let mut tally = TournamentTally::default();
    stats.iter().for_each(|s| tally.push(s));
    tally.finish(home, away)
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
    fn the_running_interval_is_the_two_pass_one() {
        let xs: Vec<f64> = (0..1000).map(|i| ((i * 7919) % 113) as f64 * 0.37 + 1e6).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        let e = estimate(&xs);
        assert!((e.mean - mean).abs() < 1e-6, "{e:?} {mean}");
        let half = t975(999) * (var / 1000.0).sqrt();
        assert!(((e.high - e.mean) - half).abs() < 1e-9 * half.max(1.0), "{e:?} {half}");
        assert_eq!(e.n, 1000);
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
