//! `mi20 analyze`: a SQL file over the statistics tables of some logs.

use std::io::Write as _;
use std::process::ExitCode;

use anyhow::Context as _;
use polars::prelude::*;

use super::StatsFormat;
use crate::stats::files::of_files;
use crate::stats::tables::{query, Tables};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Logs, then the SQL file (the last argument ending in .sql).
    #[arg(required = true, num_args = 2..)]
    pub inputs: Vec<PathBuf>,
    /// How to print the result: a table, CSV, JSON, or Parquet (with -o).
    #[arg(long, value_enum, default_value = "table")]
    pub format: StatsFormat,
    /// Write to this file instead of standard output (required for parquet).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}


pub fn run(args: AnalyzeArgs) -> anyhow::Result<ExitCode> {
    let Some((sql_path, logs)) = args.inputs.split_last().filter(|(p, _)| p.extension().is_some_and(|e| e == "sql")) else {
        anyhow::bail!("the last argument must be the .sql file, after the logs");
    };
    let inputs: Vec<&std::path::Path> = args.inputs.iter().map(std::path::PathBuf::as_path).collect();
    if let Some(path) = &args.output {
        super::output::Output::check(path, &inputs, args.force)?;
    }
    let sql = std::fs::read_to_string(sql_path).with_context(|| format!("{}: cannot read", sql_path.display()))?;
    // The frames table (a row per frame and robot) is gathered only for a
    // query that names it.
    let frames = sql.to_lowercase().contains(crate::stats::tables::FRAMES_TABLE);
    let mut rows = if frames { Tables::with_frames() } else { Tables::default() };
    for (_, _, log_rows) in of_files(logs, true, frames, args.field.definitions()?)? {
        rows.append(log_rows.unwrap_or_default());
    }
    let all = rows.into_frames()?;
    let mut result = query(&all, &sql).map_err(|e| {
        let names: Vec<&str> = all.iter().map(|(n, _)| *n).collect();
        anyhow::anyhow!("{}: {e} (tables: {})", sql_path.display(), names.join(", "))
    })?;
    if result.height() == 0 {
        let empty: Vec<&str> = all.iter().filter(|(_, df)| df.height() == 0).map(|(n, _)| *n).collect();
        let why = if empty.is_empty() { "every table has rows; the query's conditions matched none".to_owned() } else { format!("empty tables: {}", empty.join(", ")) };
        eprintln!("{}: no rows ({why})", sql_path.display());
    }
    if args.format == StatsFormat::Parquet {
        let Some(path) = &args.output else { anyhow::bail!("--format parquet needs -o FILE") };
        super::output::write_file(path, &inputs, args.force, |partial| super::stats::write_parquet_oldest(&mut result, partial))?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = super::output::Destination::open(args.output.as_deref(), &inputs, args.force)?;
    match args.format {
        StatsFormat::Table => writeln!(out, "{result}")?,
        StatsFormat::Csv => CsvWriter::new(&mut out).finish(&mut result)?,
        StatsFormat::Json => JsonWriter::new(&mut out).with_json_format(JsonFormat::Json).finish(&mut result)?,
        StatsFormat::Parquet => unreachable!("written above"),
    }
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}
