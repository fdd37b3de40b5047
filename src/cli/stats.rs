//! `mi20 stats`: match statistics of one or more logs.

use std::io::Write as _;
use std::process::ExitCode;

use anyhow::Context as _;
use polars::prelude::*;

use std::path::PathBuf;

use super::output::{write_file, Destination};
use crate::stats::tables::Tables;
use crate::stats::{summary_table, MatchStats};

pub use crate::stats::files::{of_file, of_files};

use super::args_prelude::*;

/// Output formats of `mi20 stats`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StatsFormat {
    Table,
    Csv,
    Json,
    Parquet,
}

#[derive(Debug, Args)]
pub struct StatsArgs {
    /// One or more logs.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// How to print the statistics: a table, CSV, JSON, or Parquet (with -o).
    #[arg(long, value_enum, default_value = "table")]
    pub format: StatsFormat,
    /// Write to this file instead of standard output (required for parquet).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write the event tables (matches, shots, goals, stuck, decisions,
    /// possession_changes) and the per-frame table (frames) as Parquet
    /// files into this directory.
    #[arg(long)]
    pub export: Option<PathBuf>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}



pub fn run(args: StatsArgs) -> anyhow::Result<ExitCode> {
    let inputs: Vec<&std::path::Path> = args.logs.iter().map(PathBuf::as_path).collect();
    if let Some(path) = &args.output {
        super::output::Output::check(path, &inputs, args.force)?;
    }
    let mut all = Vec::new();
    let mut tables = Tables::with_frames();
    for (name, stats, rows) in of_files(&args.logs, args.export.is_some(), true, args.field.definitions()?)? {
        all.push((name, stats));
        tables.append(rows.unwrap_or_default());
    }
    if let Some(dir) = &args.export {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
        let mut names = Vec::new();
        for (name, mut table) in tables.into_frames()? {
            let path = dir.join(format!("{name}.parquet"));
            write_file(&path, &inputs, args.force, |partial| write_parquet_oldest(&mut table, partial))?;
            names.push(name);
        }
        eprintln!("exported {} to {}", names.join(", "), dir.display());
    }
    if args.format == StatsFormat::Parquet {
        let Some(path) = &args.output else { anyhow::bail!("--format parquet needs -o FILE") };
        let mut table = summary_table(&all)?;
        write_file(path, &inputs, args.force, |partial| write_parquet_oldest(&mut table, partial))?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = Destination::open(args.output.as_deref(), &inputs, args.force)?;
    match args.format {
        StatsFormat::Json => {
            let value = if all.len() == 1 {
                serde_json::to_value(&all[0].1)?
            } else {
                let table = summary_table(&all)?;
                let total = table.height() - 1;
                serde_json::json!({
                    "logs": all.iter().map(|(name, s)| serde_json::json!({ "log": name, "stats": s })).collect::<Vec<_>>(),
                    "totals": {
                        "duration_s": table.column("duration_s")?.f64()?.get(total),
                        "home_goals": table.column("home_goals")?.u32()?.get(total),
                        "away_goals": table.column("away_goals")?.u32()?.get(total),
                        "home_own_goals": table.column("home_own_goals")?.u32()?.get(total),
                        "away_own_goals": table.column("away_own_goals")?.u32()?.get(total),
                        "home_shots": table.column("home_shots")?.u32()?.get(total),
                        "away_shots": table.column("away_shots")?.u32()?.get(total),
                        "stuck_events": table.column("stuck_events")?.u32()?.get(total),
                    },
                })
            };
            writeln!(out, "{}", serde_json::to_string_pretty(&value)?)?;
        }
        StatsFormat::Table => {
            for (name, s) in &all {
                print_one(&mut out, name, s)?;
            }
            if all.len() > 1 {
                write!(out, "{}", side_by_side(&summary_table(&all)?)?)?;
            }
        }
        StatsFormat::Csv => {
            let mut table = summary_table(&all)?;
            CsvWriter::new(&mut out).finish(&mut table)?;
        }
        StatsFormat::Parquet => unreachable!("written above"),
    }
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}

/// The logs side by side, one row each and a total, every column shown
/// in full with its unit, whatever the terminal's width (polars' own
/// display hides columns and wraps numbers to fit one).
fn side_by_side(table: &DataFrame) -> PolarsResult<String> {
    let text = |name: &str| -> PolarsResult<Vec<String>> {
        let c = table.column(name)?;
        Ok(match c.dtype() {
            DataType::String => c.str()?.iter().map(|v| v.unwrap_or("").to_owned()).collect(),
            DataType::Float64 => c.f64()?.iter().map(|v| v.map_or("-".to_owned(), |v| format!("{v:.3}"))).collect(),
            _ => c.cast(&DataType::String)?.str()?.iter().map(|v| v.unwrap_or("-").to_owned()).collect(),
        })
    };
    let pair = |home: &str, away: &str, sep: &str| -> PolarsResult<Vec<String>> {
        Ok(text(home)?.into_iter().zip(text(away)?).map(|(h, a)| format!("{h}{sep}{a}")).collect())
    };
    let percent = |name: &str| -> PolarsResult<Vec<String>> {
        Ok(table.column(name)?.f64()?.iter().map(|v| v.map_or("-".to_owned(), |v| format!("{:.0} %", v * 100.0))).collect())
    };
    let columns: Vec<(&str, Vec<String>, bool)> = vec![
        ("log", text("log")?, false),
        ("duration s", table.column("duration_s")?.f64()?.iter().map(|v| v.map_or("-".to_owned(), |v| format!("{v:.1}"))).collect(), true),
        ("score h-a", pair("home_goals", "away_goals", "-")?, true),
        ("own goals h-a", pair("home_own_goals", "away_own_goals", "-")?, true),
        ("shots h-a", pair("home_shots", "away_shots", "-")?, true),
        ("shots/s home", text("home_shots_per_s")?, true),
        ("shots/s away", text("away_shots_per_s")?, true),
        ("possession home", percent("home_possession")?, true),
        ("stuck", text("stuck_events")?, true),
        ("stuck/min", table.column("stuck_per_minute")?.f64()?.iter().map(|v| v.map_or("-".to_owned(), |v| format!("{v:.1}"))).collect(), true),
    ];
    let widths: Vec<usize> = columns.iter().map(|(head, cells, _)| cells.iter().map(|c| c.chars().count()).chain([head.len()]).max().unwrap_or(0)).collect();
    let line = |cells: Vec<&str>| -> String {
        let parts: Vec<String> = cells
            .iter()
            .zip(&columns)
            .zip(&widths)
            .map(|((cell, (_, _, right)), &w)| if *right { format!("{cell:>w$}") } else { format!("{cell:<w$}") })
            .collect();
        parts.join("  ").trim_end().to_owned() + "\n"
    };
    let mut out = String::from("\n");
    out += &line(columns.iter().map(|(head, _, _)| *head).collect());
    for row in 0..table.height() {
        out += &line(columns.iter().map(|(_, cells, _)| cells.get(row).map_or("", String::as_str)).collect());
    }
    Ok(out)
}

/// The vision health lines of `stats`' text output.
fn print_vision(out: &mut dyn std::io::Write, v: &crate::stats::VisionHealth) -> anyhow::Result<()> {
    let rates: Vec<String> = v.detection_rate_by_robot.iter().map(|(id, r)| format!("{id}: {:.0} %", r * 100.0)).collect();
    writeln!(out, "  vision      robots {}; ball {:.0} %", rates.join(", "), v.ball_detection_rate * 100.0)?;
    if let (Some(e), Some(share), Some(r)) = (v.expected_opponents, v.expected_opponents_share, v.rejected_blobs) {
        writeln!(
            out,
            "  health      opponents {:.2} a frame, {e} expected in {:.0} % of frames; blobs dropped: {} too small, {} too large, {} of unused classes",
            v.mean_opponents,
            share * 100.0,
            r.too_small,
            r.too_large,
            r.unused_class
        )?;
    }
    if v.frames_without_picture > 0 {
        writeln!(out, "  no picture  {} of {} frames (an H.264 stream before a keyframe, or frames left out of a recovered log)", v.frames_without_picture, v.frames)?;
    }
    if let Some(a) = &v.against_truth {
        writeln!(
            out,
            "  vs truth    right id {:.1} % of {} robot frames ({} misplaced); ball {:.1} % of {} frames within {} mm, {:.1} % within {} mm",
            a.identified_share * 100.0,
            a.robot_frames,
            a.misplaced,
            a.ball_found_share * 100.0,
            a.ball_frames,
            crate::stats::TRUTH_MATCH_MM,
            a.ball_close_share * 100.0,
            crate::stats::BALL_CLOSE_MM
        )?;
        if a.ball_off_field_frames > 0 {
            writeln!(out, "  off field   the truth's ball beyond the walls in {} frames, not compared (a simulator let it through a wall)", a.ball_off_field_frames)?;
        }
    }
    Ok(())
}

/// The human summary of one log (also what `mi20 record` prints).
pub fn print_one(out: &mut dyn std::io::Write, name: &str, s: &MatchStats) -> anyhow::Result<()> {
    let (h, a) = (s.teams.get("home").cloned().unwrap_or_default(), s.teams.get("away").cloned().unwrap_or_default());
    writeln!(out, "{name}: {:.1} s", s.duration_s)?;
    let unknown = s.teams.get("unknown").map_or(String::new(), |u| format!(" ({} to a team the referee did not name)", u.goals));
    writeln!(out, "  score       home {} - {} away{unknown}, goals from {}", h.goals, a.goals, s.goals_from)?;
    if h.own_goals + a.own_goals > 0 {
        writeln!(out, "  own goals   home {}   away {} (put into their own net)", h.own_goals, a.own_goals)?;
    }
    writeln!(out, "  counted     from {} (shots, possession)", s.source)?;
    if s.positions_off_field > 0 {
        writeln!(
            out,
            "  warning     {} of {} positions lie off the {} x {} mm field; is it the field this log was recorded on?",
            s.positions_off_field, s.positions, s.field.length_mm, s.field.width_mm
        )?;
    }
    writeln!(
        out,
        "  shots       home {} ({} on goal, {:.3}/s)   away {} ({} on goal, {:.3}/s)",
        h.shots, h.shots_on_goal, h.shots_per_second, a.shots, a.shots_on_goal, a.shots_per_second
    )?;
    if let (Some(vh), Some(va)) = (s.vision_shots.get("home"), s.vision_shots.get("away")) {
        writeln!(out, "  from vision home {vh} shots   away {va} shots")?;
    }
    writeln!(out, "  possession  home {:.0} %   away {:.0} %", h.possession * 100.0, a.possession * 100.0)?;
    let (ht, at) = (&h.thesis, &a.thesis);
    writeln!(out, "  attempts    home {} ({:.3}/s)   away {} ({:.3}/s)", ht.shot_attempts, ht.shot_attempts_per_second, at.shot_attempts, at.shot_attempts_per_second)?;
    let recovery = |m: &crate::stats::thesis::ThesisMeasures| match m.recovery_after_failed_shot_s {
        Some(s) => format!("{s:.2} s after {} failed shots", m.failed_shots),
        None => format!("- ({} failed shots)", m.failed_shots),
    };
    writeln!(out, "  recovery    home {}   away {}", recovery(ht), recovery(at))?;
    writeln!(
        out,
        "  pen. area   3+ robots home {:.0} % away {:.0} %; 2 robots home {:.0} % away {:.0} %",
        ht.penalty_area_three_or_more_share * 100.0,
        at.penalty_area_three_or_more_share * 100.0,
        ht.penalty_area_two_share * 100.0,
        at.penalty_area_two_share * 100.0
    )?;
    let dribbles = |m: &crate::stats::thesis::ThesisMeasures| {
        format!("{} ({} to a shot, {} to a goal)", m.long_dribbles_conceded, m.long_dribbles_conceded_ending_in_shot, m.long_dribbles_conceded_ending_in_goal)
    };
    writeln!(out, "  long dribbles conceded  home {}   away {}", dribbles(ht), dribbles(at))?;
    writeln!(
        out,
        "  stuck       {} events ({:.1}/min, mean {:.2} s, {:.0} % recovered)",
        s.stuck_events.count,
        s.stuck_events.per_minute,
        s.stuck_events.mean_duration_s,
        s.stuck_events.recovered_share * 100.0
    )?;
    if let Some(t) = &s.stuck_events.against_truth {
        let causes: Vec<String> = t.stalls_by_cause.iter().map(|(c, n)| format!("{c} {n}")).collect();
        writeln!(
            out,
            "  vs stalls   precision {:.1} % ({} of {} detections), recall {:.1} % ({} of {} stalls: {}); {} more in recoveries, {} bumps under {} frames; stalled {:.1} % of the time",
            t.precision * 100.0,
            t.true_detections,
            t.detections,
            t.recall * 100.0,
            t.caught,
            t.stalls,
            if causes.is_empty() { "none".to_owned() } else { causes.join(", ") },
            t.during_recovery,
            t.short,
            crate::stats::stalls::MIN_STALL_FRAMES,
            t.stalled_share * 100.0
        )?;
    }
    if let Some(v) = &s.vision {
        print_vision(out, v)?;
    }
    if let Some(v) = &s.replayed_vision {
        writeln!(out, "  replayed    the replay's vision (/replay/vision/...), on the same frames:")?;
        print_vision(out, v)?;
    }
    let th = &s.thresholds;
    writeln!(
        out,
        "  thresholds  shot {:.0} mm/s (placed above {:.0}), contact {:.1} mm, possession {:.0}/{:.0} mm, lapsing after {:.1} s",
        th.shot_speed_mm_s, th.placed_speed_mm_s, th.contact_mm, th.possession_near_mm, th.possession_far_mm, th.possession_lapse_s
    )?;
    Ok(())
}

/// Write `table` as Parquet at polars' oldest compatibility level (plain
/// strings, no string views), so pyarrow before 15 reads it. Polars' eager
/// `ParquetWriter` always writes the newest level; its streaming sink takes
/// the level from the options, oldest by default.
pub fn write_parquet_oldest(table: &mut DataFrame, path: &std::path::Path) -> anyhow::Result<()> {
    sink_parquet_oldest(table.clone().lazy(), path)
}

/// Stream `table` into a Parquet file at `path`, as [`write_parquet_oldest`].
pub fn sink_parquet_oldest(table: LazyFrame, path: &std::path::Path) -> anyhow::Result<()> {
    // The sink writes where it is told: the caller's partial file.
    let target = SinkTarget::Path(PlRefPath::from(path.to_str().ok_or_else(|| anyhow::anyhow!("{}: not a UTF-8 path", path.display()))?));
    let options = ParquetWriteOptions { compat_level: Some(CompatLevel::oldest()), ..ParquetWriteOptions::default() };
    table
        .sink(SinkDestination::File { target }, FileWriteFormat::Parquet(std::sync::Arc::new(options)), UnifiedSinkArgs::default())?
        .collect()
        .map_err(|e| anyhow::anyhow!("{}: cannot write Parquet: {e}", path.display()))?;
    Ok(())
}
