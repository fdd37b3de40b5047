//! `mi20 fsm`: draw a strategy's state machines.

use std::process::ExitCode;

use crate::strategy::explain::draw;
use crate::config::StrategySource;

use super::args_prelude::*;

/// Output formats of `mi20 fsm`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DrawFormatArg {
    Dot,
    Mermaid,
}

#[derive(Debug, Args)]
pub struct FsmArgs {
    /// A built-in strategy name or a TOML file.
    pub strategy: String,
    /// Draw only this role.
    #[arg(long)]
    pub role: Option<String>,
    /// Graphviz dot or Mermaid.
    #[arg(long, value_enum, default_value = "dot")]
    pub format: DrawFormatArg,
}


pub fn run(args: FsmArgs) -> anyhow::Result<ExitCode> {
    let loaded = StrategySource::resolve(&args.strategy)?.load()?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let text = draw(&loaded.strategy, args.role.as_deref(), args.format.into()).map_err(anyhow::Error::msg)?;
    say_text!("{text}");
    Ok(ExitCode::SUCCESS)
}
