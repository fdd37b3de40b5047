//! `mi20 fsm`: draw a strategy's state machines.

use std::process::ExitCode;

use super::FsmArgs;
use crate::strategy::explain::draw;
use crate::config::StrategySource;

pub fn run(args: FsmArgs) -> anyhow::Result<ExitCode> {
    let loaded = StrategySource::resolve(&args.strategy)?.load()?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let text = draw(&loaded.strategy, args.role.as_deref(), args.format.into()).map_err(anyhow::Error::msg)?;
    say_text!("{text}");
    Ok(ExitCode::SUCCESS)
}
