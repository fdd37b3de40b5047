//! The `mi20` binary: parse the arguments, run the command, decide the exit
//! code. Nothing else happens here.

use std::process::ExitCode;


#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    let matches = <mi20::cli::Cli as clap::CommandFactory>::command().get_matches();
    mi20::cli::output::protect_named_inputs(&matches);
    let cli = match <mi20::cli::Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    match mi20::cli::run(cli) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {}", one_line(&err));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each said once: an error that
/// already quotes its cause (`x.mcap: cannot open: No such file`) is not
/// followed by that cause again.
fn one_line(err: &anyhow::Error) -> String {
    let mut text = err.to_string();
    for cause in err.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}
