//! `mi20 tournament`: closed-loop simulated matches of two strategies, one
//! seed each, played `--jobs` at a time; statistics per strategy with 95 %
//! confidence intervals, and verdicts with their intervals.
//!
//! Matches are headless (ground-truth vision, no images) so a tournament of
//! minutes of play runs in seconds; both teams run the same estimator,
//! motion and dead time, and only the strategies differ.

use std::process::ExitCode;

use anyhow::Context as _;

use crate::config::{RunConfig, StrategySource};
use crate::log::LoggedMsg;
use crate::pipeline::{registry, SimMatch};
use crate::runtime::VecSink;
use crate::stats::shards::{self, MatchRow, Shard};
use crate::stats::tournament::{summarise, verdict, Estimate, Tournament, TournamentTally};
use polars::prelude::{ParquetReader, SerReader};
use crate::stats::{MatchStats, MatchTally};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct TournamentArgs {
    /// Our strategy (built-in name or TOML file).
    #[arg(long, required_unless_present = "merge")]
    pub home: Option<String>,
    /// The opponent's strategy.
    #[arg(long, required_unless_present = "merge")]
    pub away: Option<String>,
    /// Matches to play, with seeds first-seed, first-seed + 1, ... (2 to
    /// 100000; shard a bigger study).
    #[arg(long, default_value_t = 10)]
    pub matches: u64,
    /// Length of each match, s (1 to 3600).
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Matches played at once (1 to 256).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Seed of the first match.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Play only shard K of N (0-based: 0/4 to 3/4): the matches i with
    /// i % N = K.
    #[arg(long, conflicts_with_all = ["shard_from_env", "merge"])]
    pub shard: Option<String>,
    /// Take the shard from a scheduler: a Slurm job array
    /// (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or a Kubernetes Indexed
    /// Job (JOB_COMPLETION_INDEX, with --shard-count).
    #[arg(long, conflicts_with = "merge")]
    pub shard_from_env: bool,
    /// The number of shards, where the environment does not say
    /// (a Kubernetes Indexed Job's completions).
    #[arg(long)]
    pub shard_count: Option<u64>,
    /// Write the per-match rows as Parquet into this folder
    /// (shard-K-of-N.parquet, or matches.parquet for a whole tournament).
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Summarise the Parquet shards in this folder instead of playing.
    #[arg(long)]
    pub merge: Option<PathBuf>,
    /// Play in our physics world with a world file's dead time and drive
    /// (`mi20 calibrate world` writes it).
    #[arg(long, value_name = "F", conflicts_with = "merge")]
    pub world_file: Option<PathBuf>,
    /// Print one JSON object instead of the table and verdicts.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub force: ForceArg,
}


/// One headless match of `home` against `away` with `seed`, in our physics
/// world or in one fitted to another (`world`).
pub fn play(home: &StrategySource, away: &StrategySource, seed: u64, duration_s: f64, world: Option<&crate::sim::calibrate::WorldFit>) -> anyhow::Result<MatchStats> {
    let registry = registry();
    let mut run = RunConfig::headless(seed, home.clone(), away.clone());
    if let (Some(fit), crate::config::WorldSetup::Physics { physics, .. }) = (world, &mut run.world) {
        fit.apply(physics);
        run.timing.dead_time_ms = fit.dead_time_ms;
        run = run.finish();
    }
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


/// The most matches one tournament (or one shard) plays. Memory does not
/// grow with the count (the matches are summarised as they are played);
/// this bounds the time one machine is asked for, and a bigger study is
/// sharded across machines.
pub const MAX_MATCHES: u64 = 100_000;

pub fn run(args: TournamentArgs) -> anyhow::Result<ExitCode> {
    if let Some(dir) = &args.merge {
        let rows = read_shards(dir)?;
        let (Some(first), Some(last)) = (rows.first(), rows.last()) else { anyhow::bail!("{}: no shard holds a match", dir.display()) };
        let seeds = format!("{}..{}", first.seed, last.seed);
        let (home, away) = (first.home.clone(), first.away.clone());
        let stats: Vec<MatchStats> = rows.into_iter().map(|r| r.stats).collect();
        eprintln!("merged {} matches from {}", stats.len(), dir.display());
        return report(&summarise(&home, &away, &stats), &seeds, args.json);
    }
    if args.matches < 2 {
        anyhow::bail!("--matches must be at least 2 for a confidence interval, got {}", args.matches);
    }
    if !(args.duration.is_finite() && (1.0..=3600.0).contains(&args.duration)) {
        anyhow::bail!("--duration must be 1 to 3600 s, got {}", args.duration);
    }
    if !(1..=256).contains(&args.jobs) {
        anyhow::bail!("--jobs must be 1 to 256, got {}", args.jobs);
    }
    let shard = match (&args.shard, args.shard_from_env) {
        (Some(text), _) => Shard::parse(text).map_err(anyhow::Error::msg)?,
        (None, true) => Shard::from_env(|k| std::env::var(k).ok(), args.shard_count).map_err(anyhow::Error::msg)?,
        (None, false) => Shard::WHOLE,
    };
    let here = args.matches / shard.count.max(1) + 1;
    if here > MAX_MATCHES {
        anyhow::bail!(
            "--matches {} leaves about {here} matches to this process, and one plays at most {MAX_MATCHES}; shard a study this big across \
             machines with --shard K/N (or --shard-from-env)",
            args.matches
        );
    }
    let (home_name, away_name) = (args.home.clone().unwrap_or_default(), args.away.clone().unwrap_or_default());
    // Refuse a bad strategy before any match starts; every match plays the
    // same text.
    let home = super::strategy("--home", &home_name)?;
    let away = super::strategy("--away", &away_name)?;
    let world = super::record::world_file(args.world_file.as_deref())?.map(|(_, fit)| fit);
    let export = match &args.export {
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
            let name = if shard == Shard::WHOLE { "matches.parquet".to_owned() } else { format!("shard-{}-of-{}.parquet", shard.index, shard.count) };
            let path = dir.join(name);
            super::output::Output::check(&path, &[], args.force)?;
            Some(path)
        }
        None => None,
    };
    let played = shard.share_of(args.matches);
    let progress = progress_bar(played);
    let mut tally = TournamentTally::default();
    let mut parts = match &export { Some(path) => Some(Parts::new(path)?), None => None };
    // Matches are played a batch at a time and summarised in seed order as
    // each batch ends, so memory does not grow with the count and the
    // figures do not depend on which job finished first.
    let mut seeds = shard.seeds(args.first_seed, args.matches);
    loop {
        let batch: Vec<u64> = seeds.by_ref().take(BATCH).collect();
        if batch.is_empty() {
            break;
        }
        let results = crate::stats::files::in_parallel(&batch, args.jobs, |&seed| {
            let played = play(&home, &away, seed, args.duration, world.as_ref()).with_context(|| format!("seed {seed}"));
            if let Some(bar) = &progress {
                bar.inc(1);
            }
            played
        });
        let stats = results.into_iter().collect::<anyhow::Result<Vec<MatchStats>>>()?;
        stats.iter().for_each(|s| tally.push(s));
        if let Some(parts) = &mut parts {
            let rows: Vec<MatchRow> =
                batch.iter().zip(stats).map(|(&seed, stats)| MatchRow { seed, home: home_name.clone(), away: away_name.clone(), stats }).collect();
            parts.write(&rows)?;
        }
    }
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    if let (Some(path), Some(parts)) = (&export, parts) {
        parts.finish(path, args.force)?;
        eprintln!("exported {played} matches to {}", path.display());
    }
    if played < 2 {
        // One shard's share of a small tournament: its rows are the result.
        eprintln!("shard {}/{} played {played} match(es); merge the shards with --merge for the summary", shard.index, shard.count);
        return Ok(ExitCode::SUCCESS);
    }
    let mut range = format!("{}..{}", args.first_seed, args.first_seed + args.matches - 1);
    if shard != Shard::WHOLE {
        range += &format!(" (shard {} of {}: every {}th)", shard.index, shard.count, shard.count);
    }
    report(&tally.finish(&home_name, &away_name), &range, args.json)
}

/// Matches played between two updates of the summary: their figures are
/// all a tournament keeps, whatever its length.
const BATCH: usize = 256;

/// The exported rows, a batch to a Parquet file in a folder beside the
/// table, joined into the table by polars' streaming engine at the end: a
/// tournament's export does not hold its rows either.
struct Parts {
    dir: PathBuf,
    files: Vec<PathBuf>,
}

impl Parts {
    fn new(table: &std::path::Path) -> anyhow::Result<Parts> {
        let name = table.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let dir = table.with_file_name(format!(".{name}.parts"));
        if dir.exists() {
            std::fs::remove_dir_all(&dir).with_context(|| format!("{}: cannot clear an earlier run's parts", dir.display()))?;
        }
        std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
        Ok(Parts { dir, files: Vec::new() })
    }

    fn write(&mut self, rows: &[MatchRow]) -> anyhow::Result<()> {
        let path = self.dir.join(format!("part-{:06}.parquet", self.files.len()));
        let mut frame = shards::to_frame(rows)?;
        super::stats::write_parquet_oldest(&mut frame, &path)?;
        self.files.push(path);
        Ok(())
    }

    fn finish(self, table: &std::path::Path, force: ForceArg) -> anyhow::Result<()> {
        let files: Vec<_> = self.files.iter().map(|p| polars::prelude::PlRefPath::from(p.to_string_lossy().as_ref())).collect();
        let joined = polars::prelude::LazyFrame::scan_parquet_files(files.into(), polars::prelude::ScanArgsParquet::default())
            .with_context(|| format!("{}: cannot read the parts back", self.dir.display()))?;
        super::output::write_file(table, &[], force, |partial| super::stats::sink_parquet_oldest(joined, partial))?;
        std::fs::remove_dir_all(&self.dir).with_context(|| format!("{}: cannot remove", self.dir.display()))?;
        Ok(())
    }
}

/// Matches played so far, on standard error when it is a terminal (a
/// script or a scheduler's log gets only the result).
fn progress_bar(matches: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal as _;
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(matches);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} matches, {elapsed} ({eta} left)")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Some(bar)
}

/// Every shard table in `dir`, merged in seed order.
fn read_shards(dir: &std::path::Path) -> anyhow::Result<Vec<MatchRow>> {
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        anyhow::bail!("{}: no .parquet shard in this folder", dir.display());
    }
    let mut rows = Vec::new();
    for path in &paths {
        let origin = path.display().to_string();
        let file = std::fs::File::open(path).with_context(|| format!("{origin}: cannot open"))?;
        let frame = ParquetReader::new(file).finish().with_context(|| format!("{origin}: not a Parquet table"))?;
        rows.extend(shards::from_frame(&origin, &frame).map_err(anyhow::Error::msg)?);
    }
    shards::merge(rows).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))
}

/// The summary as a table with verdicts, or as JSON.
fn report(t: &Tournament, seeds: &str, json: bool) -> anyhow::Result<ExitCode> {
    if json {
        say!("{}", serde_json::to_string_pretty(t)?);
        return Ok(ExitCode::SUCCESS);
    }
    say!("{} matches of {:.0} s, seeds {seeds}, ground-truth vision; means with 95 % confidence intervals", t.matches, t.duration_s);
    say!("{:<24} {:>26} {:>26}", "", t.home.strategy, t.away.strategy);
    say!("{:<24} {:>26} {:>26}", "goals for", t.home.goals_for.show(), t.away.goals_for.show());
    say!("{:<24} {:>26} {:>26}", "goals against", t.home.goals_against.show(), t.away.goals_against.show());
    say!("{:<24} {:>26} {:>26}", "  own goals", t.home.own_goals.show(), t.away.own_goals.show());
    let wdl = |s: &crate::stats::tournament::Side| format!("{}-{}-{}", s.wins, s.draws, s.losses);
    say!("{:<24} {:>26} {:>26}", "won-drawn-lost", wdl(&t.home), wdl(&t.away));
    say!("{:<24} {:>26} {:>26}", "shots per second", t.home.shots_per_second.show(), t.away.shots_per_second.show());
    say!("{:<24} {:>26} {:>26}", "possession", t.home.possession.show(), t.away.possession.show());
    let stuck = t.home.stuck_per_minute.as_ref().map_or("-".to_owned(), Estimate::show);
    say!("{:<24} {:>26} {:>26}", "stuck events per minute", stuck, "(not reported)");
    say!();
    say!("the thesis's Table 14 measures (docs/table-14.md)");
    let rows: [(&str, fn(&crate::stats::tournament::Side) -> &Estimate); 6] = [
        ("shot attempts per second", |s| &s.shot_attempts_per_second),
        ("recovery after failed shot, s", |s| &s.recovery_after_failed_shot_s),
        ("3+ in own penalty area", |s| &s.penalty_area_three_or_more_share),
        ("2 in own penalty area", |s| &s.penalty_area_two_share),
        ("long dribbles conceded", |s| &s.long_dribbles_conceded),
        ("  ending in shot or goal", |s| &s.long_dribbles_conceded_ending_in_shot),
    ];
    for (name, get) in rows {
        say!("{:<32} {:>22} {:>22}", name, get(&t.home).show(), get(&t.away).show());
    }
    say!();
    say!("verdict: {}", verdict(t, "goals per match", &t.goal_difference, ""));
    say!("verdict: {}", verdict(t, "shots per second", &t.shots_per_second_difference, "/s"));
    let d = &t.thesis_difference;
    say!("verdict: {}", verdict(t, "shot attempts per second", &d.shot_attempts_per_second, "/s"));
    say!("verdict: {}", verdict(t, "time from a failed shot to the next attempt", &d.recovery_after_failed_shot_s, " s"));
    say!("verdict: {}", verdict(t, "time with 3+ robots in its penalty area", &d.penalty_area_three_or_more_share, ""));
    say!("verdict: {}", verdict(t, "time with 2 robots in its penalty area", &d.penalty_area_two_share, ""));
    say!("verdict: {}", verdict(t, "long dribbles conceded ending in a shot or goal", &d.long_dribbles_conceded_ending_in_shot, ""));
    Ok(ExitCode::SUCCESS)
}
