//! `mi20 report`: the HTML page of a match or a tournament.

use std::process::ExitCode;

use crate::report::{html, MatchPage};
use crate::stats::files::of_files;

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// One log (a match) or several (a tournament).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// The HTML page to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The page's title [default: the log's name, or the number of matches].
    #[arg(long)]
    pub title: Option<String>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}


pub fn run(args: ReportArgs) -> anyhow::Result<ExitCode> {
    let inputs: Vec<&std::path::Path> = args.logs.iter().map(std::path::PathBuf::as_path).collect();
    super::output::Output::check(&args.output, &inputs, args.force)?;
    let mut pages = Vec::new();
    for (name, stats, tables) in of_files(&args.logs, true, true, args.field.definitions()?)? {
        let frames = tables.unwrap_or_default().into_frames()?;
        pages.push(MatchPage::new(&name, stats, &frames)?);
    }
    let title = args.title.clone().unwrap_or_else(|| match pages.as_slice() {
        [one] => format!("mi20: {}", one.name),
        many => format!("mi20: {} matches", many.len()),
    });
    let page = html(&title, &pages);
    super::output::write_file(&args.output, &inputs, args.force, |partial| {
        std::fs::write(partial, &page).map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", args.output.display()))
    })?;
    say!("written:  {} ({} match{}, {} KiB)", args.output.display(), pages.len(), if pages.len() == 1 { "" } else { "es" }, page.len() / 1024);
    Ok(ExitCode::SUCCESS)
}
