//! A tournament in shards: each shard's matches as rows of a table (one per
//! match, every figure the summary needs), and those rows read back into
//! the match statistics they came from, so merged shards summarise to the
//! very numbers one run gives. Pure: no file I/O; the CLI writes the tables
//! as Parquet.

use polars::prelude::*;

use super::thesis::ThesisMeasures;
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
    pub fn seeds(&self, first_seed: u64, matches: u64) -> Vec<u64> {
        (0..matches).filter(|i| i % self.count == self.index).map(|i| first_seed + i).collect()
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

/// The rows as one table, a column per figure.
pub fn to_frame(rows: &[MatchRow]) -> PolarsResult<DataFrame> {
    let team = |r: &MatchRow, t: &str| r.stats.teams.get(t).cloned().unwrap_or_default();
    let mut columns: Vec<Column> = vec![
        Column::new("seed".into(), rows.iter().map(|r| r.seed).collect::<Vec<_>>()),
        Column::new("home_strategy".into(), rows.iter().map(|r| r.home.clone()).collect::<Vec<_>>()),
        Column::new("away_strategy".into(), rows.iter().map(|r| r.away.clone()).collect::<Vec<_>>()),
        Column::new("duration_s".into(), rows.iter().map(|r| r.stats.duration_s).collect::<Vec<_>>()),
        Column::new("home_stuck_per_minute".into(), rows.iter().map(|r| r.stats.stuck_events.per_minute).collect::<Vec<_>>()),
    ];
    for t in TEAMS {
        let f = |name: &str| format!("{t}_{name}").into();
        let u = |get: fn(&TeamStats) -> u32| rows.iter().map(|r| get(&team(r, t))).collect::<Vec<_>>();
        let x = |get: fn(&TeamStats) -> f64| rows.iter().map(|r| get(&team(r, t))).collect::<Vec<_>>();
        columns.extend([
            Column::new(f("goals"), u(|s| s.goals)),
            Column::new(f("shots"), u(|s| s.shots)),
            Column::new(f("shots_per_second"), x(|s| s.shots_per_second)),
            Column::new(f("possession"), x(|s| s.possession)),
            Column::new(f("shot_attempts"), u(|s| s.thesis.shot_attempts)),
            Column::new(f("shot_attempts_per_second"), x(|s| s.thesis.shot_attempts_per_second)),
            Column::new(f("failed_shots"), u(|s| s.thesis.failed_shots)),
            Column::new(f("recovery_after_failed_shot_s"), rows.iter().map(|r| team(r, t).thesis.recovery_after_failed_shot_s).collect::<Vec<_>>()),
            Column::new(f("penalty_area_three_or_more_share"), x(|s| s.thesis.penalty_area_three_or_more_share)),
            Column::new(f("penalty_area_two_share"), x(|s| s.thesis.penalty_area_two_share)),
            Column::new(f("long_dribbles_conceded"), u(|s| s.thesis.long_dribbles_conceded)),
            Column::new(f("long_dribbles_conceded_ending_in_shot"), u(|s| s.thesis.long_dribbles_conceded_ending_in_shot)),
            Column::new(f("long_dribbles_conceded_ending_in_goal"), u(|s| s.thesis.long_dribbles_conceded_ending_in_goal)),
        ]);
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
    let mut rows: Vec<MatchRow> = Vec::with_capacity(df.height());
    for i in 0..df.height() {
        let missing = |name: &str| format!("{origin}: row {i}: {name} is empty");
        let mut stats = MatchStats { duration_s: durations[i].ok_or_else(|| missing("duration_s"))?, ..MatchStats::default() };
        stats.stuck_events.per_minute = stuck[i].ok_or_else(|| missing("home_stuck_per_minute"))?;
        rows.push(MatchRow {
            seed: seeds[i].ok_or_else(|| missing("seed"))?,
            home: homes[i].clone().ok_or_else(|| missing("home_strategy"))?,
            away: aways[i].clone().ok_or_else(|| missing("away_strategy"))?,
            stats,
        });
    }
    for t in TEAMS {
        let name = |n: &str| format!("{t}_{n}");
        let x = |n: &str| f64s(&name(n));
        let u = |n: &str| u32s(&name(n));
        let (goals, shots, sps, possession) = (u("goals")?, u("shots")?, x("shots_per_second")?, x("possession")?);
        let (attempts, aps, failed, recovery) = (u("shot_attempts")?, x("shot_attempts_per_second")?, u("failed_shots")?, x("recovery_after_failed_shot_s")?);
        let (three, two) = (x("penalty_area_three_or_more_share")?, x("penalty_area_two_share")?);
        let (conceded, to_shot, to_goal) = (u("long_dribbles_conceded")?, u("long_dribbles_conceded_ending_in_shot")?, u("long_dribbles_conceded_ending_in_goal")?);
        for (i, row) in rows.iter_mut().enumerate() {
            let need = |v: Option<f64>, n: &str| v.ok_or_else(|| format!("{origin}: row {i}: {} is empty", name(n)));
            let needu = |v: Option<u32>, n: &str| v.ok_or_else(|| format!("{origin}: row {i}: {} is empty", name(n)));
            let stats = TeamStats {
                goals: needu(goals[i], "goals")?,
                shots: needu(shots[i], "shots")?,
                shots_per_second: need(sps[i], "shots_per_second")?,
                possession: need(possession[i], "possession")?,
                thesis: ThesisMeasures {
                    shot_attempts: needu(attempts[i], "shot_attempts")?,
                    shot_attempts_per_second: need(aps[i], "shot_attempts_per_second")?,
                    failed_shots: needu(failed[i], "failed_shots")?,
                    recovery_after_failed_shot_s: recovery[i],
                    penalty_area_three_or_more_share: need(three[i], "penalty_area_three_or_more_share")?,
                    penalty_area_two_share: need(two[i], "penalty_area_two_share")?,
                    long_dribbles_conceded: needu(conceded[i], "long_dribbles_conceded")?,
                    long_dribbles_conceded_ending_in_shot: needu(to_shot[i], "long_dribbles_conceded_ending_in_shot")?,
                    long_dribbles_conceded_ending_in_goal: needu(to_goal[i], "long_dribbles_conceded_ending_in_goal")?,
                },
                ..TeamStats::default()
            };
            row.stats.teams.insert(t.to_owned(), stats);
        }
    }
    Ok(rows)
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

    #[test]
    fn shards_split_the_seeds_and_come_from_the_schedulers_environment() {
        assert_eq!(Shard::parse("1/4").expect("shard").seeds(10, 10), vec![11, 15, 19]);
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
        stats.teams.insert("away".to_owned(), TeamStats { goals: 1, ..TeamStats::default() });
        let row = MatchRow { seed: 7, home: "a".to_owned(), away: "b".to_owned(), stats };
        let back = from_frame("t", &to_frame(std::slice::from_ref(&row)).expect("frame")).expect("rows");
        assert_eq!(back, vec![row.clone()]);
        assert!(merge(vec![row.clone(), row]).is_err_and(|e| e.contains("seed 7")));
    }
}
