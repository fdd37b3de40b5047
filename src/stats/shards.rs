//! A tournament in shards: each shard's matches as rows of a table (one per
//! match, every figure the summary needs), and those rows read back into
//! the match statistics they came from, so merged shards summarise to the
//! very numbers one run gives. Pure: no file I/O; the CLI writes the tables
//! as Parquet.

use polars::prelude::*;

use super::{MatchStats, TeamStats};

/// Which matches a shard plays: the `index`-th of `count`, 0-based, takes
/// the match numbers `i` with `i % count == index`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// `K/N`, 0-based: `0/4` to `3/4`.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (k, n) = text.split_once('/').ok_or_else(|| format!("--shard must be K/N (0-based, as 0/4 to 3/4), got {text:?}"))?;
        let num = |s: &str| s.trim().parse::<u64>().map_err(|_| format!("--shard must be K/N with whole numbers, got {text:?}"));
        Shard::new(num(k)?, num(n)?)
    }

    pub fn new(index: u64, count: u64) -> Result<Shard, String> {
        if count == 0 || index >= count {
            return Err(format!("shard {index} of {count}: the index must be 0 to {}", count.saturating_sub(1)));
        }
        Ok(Shard { index, count })
    }

    /// From a scheduler's environment: a Slurm job array
    /// (`SLURM_ARRAY_TASK_ID` counted from `SLURM_ARRAY_TASK_MIN`, of
    /// `SLURM_ARRAY_TASK_COUNT`), else a Kubernetes Indexed Job
    /// (`JOB_COMPLETION_INDEX`, of `count`, the Job's `completions`).
    pub fn from_env(var: impl Fn(&str) -> Option<String>, count: Option<u64>) -> Result<Shard, String> {
        let num = |name: &str| -> Result<Option<u64>, String> {
            var(name).map(|v| v.trim().parse::<u64>().map_err(|_| format!("{name}={v:?} is not a whole number"))).transpose()
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let total = num("SLURM_ARRAY_TASK_COUNT")?.or(count).ok_or("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not; give --shard-count")?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let index = id.checked_sub(min).ok_or_else(|| format!("SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"))?;
            return Shard::new(index, total);
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let total = count.ok_or("JOB_COMPLETION_INDEX is set; give the Job's completions as --shard-count")?;
            return Shard::new(index, total);
        }
        Err("--shard-from-env: neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX is set".to_owned())
    }

    /// The seeds of this shard among `matches` matches from `first_seed`.
    pub fn seeds(&self, first_seed: u64, matches: u64) -> impl Iterator<Item = u64> {
        let (index, count) = (self.index, self.count.max(1));
        (index..matches).step_by(count as usize).map(move |i| first_seed + i)
    }

    /// How many of `matches` matches this shard plays.
    pub fn share_of(&self, matches: u64) -> u64 {
        matches.saturating_sub(self.index).div_ceil(self.count.max(1))
    }
}

/// One match of a shard: its seed, the two strategies and its statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct MatchRow {
    pub seed: u64,
    pub home: String,
    pub away: String,
    pub stats: MatchStats,
}

const TEAMS: [&str; 2] = ["home", "away"];

/// A per-team figure of a row: how to read it from a team's statistics and
/// how to put it back.
enum Figure {
    Count(fn(&TeamStats) -> u32, fn(&mut TeamStats, u32)),
    Value(fn(&TeamStats) -> f64, fn(&mut TeamStats, f64)),
    /// A figure some matches lack (null in the table).
    Maybe(fn(&TeamStats) -> Option<f64>, fn(&mut TeamStats, Option<f64>)),
}

/// Every per-team figure, by column name (`home_` or `away_` in front), in
/// table order: the one list both [`to_frame`] and [`from_frame`] follow.
const TEAM_FIGURES: [(&str, Figure); 14] = [
    ("goals", Figure::Count(|s| s.goals, |s, v| s.goals = v)),
    ("own_goals", Figure::Count(|s| s.own_goals, |s, v| s.own_goals = v)),
    ("shots", Figure::Count(|s| s.shots, |s, v| s.shots = v)),
    ("shots_per_second", Figure::Value(|s| s.shots_per_second, |s, v| s.shots_per_second = v)),
    ("possession", Figure::Value(|s| s.possession, |s, v| s.possession = v)),
    ("shot_attempts", Figure::Count(|s| s.thesis.shot_attempts, |s, v| s.thesis.shot_attempts = v)),
    ("shot_attempts_per_second", Figure::Value(|s| s.thesis.shot_attempts_per_second, |s, v| s.thesis.shot_attempts_per_second = v)),
    ("failed_shots", Figure::Count(|s| s.thesis.failed_shots, |s, v| s.thesis.failed_shots = v)),
    (
        "recovery_after_failed_shot_s",
        Figure::Maybe(|s| s.thesis.recovery_after_failed_shot_s, |s, v| s.thesis.recovery_after_failed_shot_s = v),
    ),
    (
        "penalty_area_three_or_more_share",
        Figure::Value(|s| s.thesis.penalty_area_three_or_more_share, |s, v| s.thesis.penalty_area_three_or_more_share = v),
    ),
    ("penalty_area_two_share", Figure::Value(|s| s.thesis.penalty_area_two_share, |s, v| s.thesis.penalty_area_two_share = v)),
    ("long_dribbles_conceded", Figure::Count(|s| s.thesis.long_dribbles_conceded, |s, v| s.thesis.long_dribbles_conceded = v)),
    (
        "long_dribbles_conceded_ending_in_shot",
        Figure::Count(|s| s.thesis.long_dribbles_conceded_ending_in_shot, |s, v| s.thesis.long_dribbles_conceded_ending_in_shot = v),
    ),
    (
        "long_dribbles_conceded_ending_in_goal",
        Figure::Count(|s| s.thesis.long_dribbles_conceded_ending_in_goal, |s, v| s.thesis.long_dribbles_conceded_ending_in_goal = v),
    ),
];

/// The rows as one table, a column per figure.
pub fn to_frame(rows: &[MatchRow]) -> PolarsResult<DataFrame> {
    let mut columns: Vec<Column> = vec![
        Column::new("seed".into(), rows.iter().map(|r| r.seed).collect::<Vec<_>>()),
        Column::new("home_strategy".into(), rows.iter().map(|r| r.home.clone()).collect::<Vec<_>>()),
        Column::new("away_strategy".into(), rows.iter().map(|r| r.away.clone()).collect::<Vec<_>>()),
        Column::new("duration_s".into(), rows.iter().map(|r| r.stats.duration_s).collect::<Vec<_>>()),
        Column::new("home_stuck_per_minute".into(), rows.iter().map(|r| r.stats.stuck_events.per_minute).collect::<Vec<_>>()),
    ];
    // A team a row does not have (never in mi20's own rows) reads as zeros.
    let absent = TeamStats::default();
    for t in TEAMS {
        let teams: Vec<&TeamStats> = rows.iter().map(|r| r.stats.teams.get(t).unwrap_or(&absent)).collect();
        for (name, figure) in &TEAM_FIGURES {
            let name = format!("{t}_{name}").into();
            columns.push(match figure {
                Figure::Count(get, _) => Column::new(name, teams.iter().map(|s| get(s)).collect::<Vec<_>>()),
                Figure::Value(get, _) => Column::new(name, teams.iter().map(|s| get(s)).collect::<Vec<_>>()),
                Figure::Maybe(get, _) => Column::new(name, teams.iter().map(|s| get(s)).collect::<Vec<_>>()),
            });
        }
    }
    DataFrame::new(rows.len(), columns)
}

/// The rows of a table [`to_frame`] wrote; `origin` names it in errors.
pub fn from_frame(origin: &str, df: &DataFrame) -> Result<Vec<MatchRow>, String> {
    let err = |name: &str, e: PolarsError| format!("{origin}: column {name}: {e}");
    let f64s = |name: &str| -> Result<Vec<Option<f64>>, String> { Ok(df.column(name).and_then(|c| c.f64().cloned()).map_err(|e| err(name, e))?.iter().collect()) };
    let u32s = |name: &str| -> Result<Vec<Option<u32>>, String> { Ok(df.column(name).and_then(|c| c.u32().cloned()).map_err(|e| err(name, e))?.iter().collect()) };
    let strs = |name: &str| -> Result<Vec<Option<String>>, String> {
        Ok(df.column(name).and_then(|c| c.str().cloned()).map_err(|e| err(name, e))?.iter().map(|s| s.map(str::to_owned)).collect())
    };
    let seeds: Vec<Option<u64>> = df.column("seed").and_then(|c| c.u64().cloned()).map_err(|e| err("seed", e))?.iter().collect();
    let (homes, aways, durations, stuck) = (strs("home_strategy")?, strs("away_strategy")?, f64s("duration_s")?, f64s("home_stuck_per_minute")?);
    let missing = |i: usize, name: &str| format!("{origin}: row {i}: {name} is empty");
    let mut rows: Vec<MatchRow> = Vec::with_capacity(df.height());
    for i in 0..df.height() {
        let mut stats = MatchStats { duration_s: durations[i].ok_or_else(|| missing(i, "duration_s"))?, ..MatchStats::default() };
        stats.stuck_events.per_minute = stuck[i].ok_or_else(|| missing(i, "home_stuck_per_minute"))?;
        rows.push(MatchRow {
            seed: seeds[i].ok_or_else(|| missing(i, "seed"))?,
            home: homes[i].clone().ok_or_else(|| missing(i, "home_strategy"))?,
            away: aways[i].clone().ok_or_else(|| missing(i, "away_strategy"))?,
            stats,
        });
    }
    for t in TEAMS {
        for (name, figure) in &TEAM_FIGURES {
            let name = format!("{t}_{name}");
            match figure {
                Figure::Count(_, set) => {
                    for (i, (row, v)) in rows.iter_mut().zip(u32s(&name)?).enumerate() {
                        set(team_of(row, t), v.ok_or_else(|| missing(i, &name))?);
                    }
                }
                Figure::Value(_, set) => {
                    for (i, (row, v)) in rows.iter_mut().zip(f64s(&name)?).enumerate() {
                        set(team_of(row, t), v.ok_or_else(|| missing(i, &name))?);
                    }
                }
                Figure::Maybe(_, set) => {
                    for (row, v) in rows.iter_mut().zip(f64s(&name)?) {
                        set(team_of(row, t), v);
                    }
                }
            }
        }
    }
    Ok(rows)
}

/// Team `t`'s statistics in `row`.
fn team_of<'r>(row: &'r mut MatchRow, t: &str) -> &'r mut TeamStats {
    row.stats.teams.entry(t.to_owned()).or_default()
}

/// Shards' rows as one tournament: in seed order, every seed once, all of
/// the same two strategies and match length.
pub fn merge(mut rows: Vec<MatchRow>) -> Result<Vec<MatchRow>, String> {
    rows.sort_by_key(|r| r.seed);
    if let Some(w) = rows.windows(2).find(|w| w[0].seed == w[1].seed) {
        return Err(format!("seed {} is in two shards", w[0].seed));
    }
    if let Some(first) = rows.first() {
        for r in &rows {
            if (r.home.as_str(), r.away.as_str()) != (first.home.as_str(), first.away.as_str()) {
                return Err(format!("seed {} played {} against {}, seed {} {} against {}", first.seed, first.home, first.away, r.seed, r.home, r.away));
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::thesis::ThesisMeasures;

    #[test]
    fn shards_split_the_seeds_and_come_from_the_schedulers_environment() {
        let shard = Shard::parse("1/4").expect("shard");
        assert_eq!(shard.seeds(10, 10).collect::<Vec<_>>(), vec![11, 15, 19]);
        assert_eq!(shard.share_of(10), 3);
        assert_eq!(Shard::parse("3/4").expect("shard").share_of(3), 0);
        assert_eq!(Shard::WHOLE.share_of(7), 7);
        assert!(Shard::parse("4/4").is_err_and(|e| e.contains("0 to 3")));
        assert!(Shard::parse("x").is_err());
        let env = |pairs: &'static [(&'static str, &'static str)]| move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| (*v).to_owned());
        let slurm = env(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "1")]);
        assert_eq!(Shard::from_env(slurm, None), Ok(Shard { index: 2, count: 4 }));
        assert_eq!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "5")]), Some(8)), Ok(Shard { index: 5, count: 8 }));
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "5")]), None).is_err_and(|e| e.contains("--shard-count")));
        assert!(Shard::from_env(env(&[]), None).is_err());
    }

    #[test]
    fn rows_survive_the_table_and_a_seed_in_two_shards_is_refused() {
        let mut stats = MatchStats { duration_s: 120.0, ..MatchStats::default() };
        stats.stuck_events.per_minute = 61.5;
        let thesis = ThesisMeasures { shot_attempts: 9, shot_attempts_per_second: 0.075, recovery_after_failed_shot_s: Some(4.25), ..ThesisMeasures::default() };
        stats.teams.insert("home".to_owned(), TeamStats { goals: 2, shots: 4, shots_per_second: 1.0 / 30.0, possession: 0.4, thesis, ..TeamStats::default() });
        stats.teams.insert("away".to_owned(), TeamStats { goals: 1, own_goals: 1, ..TeamStats::default() });
        let row = MatchRow { seed: 7, home: "a".to_owned(), away: "b".to_owned(), stats };
        let back = from_frame("t", &to_frame(std::slice::from_ref(&row)).expect("frame")).expect("rows");
        assert_eq!(back, vec![row.clone()]);
        assert!(merge(vec![row.clone(), row]).is_err_and(|e| e.contains("seed 7")));
    }
}
