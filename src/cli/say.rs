//! Printing to standard output that survives its reader going away.
//!
//! `println!` panics when standard output is a closed pipe (`mi20 replay
//! --dry-run | head`). Every command prints through [`say!`] instead: a
//! closed pipe is noted and later lines are dropped, the command finishes
//! its work (a recorder still closes its log), and `main` exits with 141,
//! as a command killed by SIGPIPE would. Another write error (a full disk
//! behind `> file`) is said once on standard error.

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};

static READER_GONE: AtomicBool = AtomicBool::new(false);
static WRITE_FAILED: AtomicBool = AtomicBool::new(false);

/// Print `args` and a newline to standard output; see the module.
pub fn line(args: std::fmt::Arguments<'_>) {
    write(args, true);
}

/// Print `args` to standard output without a newline.
pub fn text(args: std::fmt::Arguments<'_>) {
    write(args, false);
}

fn write(args: std::fmt::Arguments<'_>, newline: bool) {
    if READER_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    let written = out.write_fmt(args).and_then(|()| if newline { out.write_all(b"\n") } else { Ok(()) });
    if let Err(err) = written {
        note_error(&err);
    }
}

/// Flush standard output (a line a listening server prints must reach a
/// script that waits for it).
pub fn flush() {
    if let Err(err) = std::io::stdout().flush() {
        note_error(&err);
    }
}

/// Note a failed write to standard output (from `say!` or from a writer a
/// command holds itself).
pub fn note_error(err: &std::io::Error) {
    if err.kind() == std::io::ErrorKind::BrokenPipe {
        READER_GONE.store(true, Ordering::Relaxed);
    } else if !WRITE_FAILED.swap(true, Ordering::Relaxed) {
        eprintln!("warning: standard output: {err}");
    }
}

/// Whether standard output's reader went away while the command ran.
pub fn reader_gone() -> bool {
    READER_GONE.load(Ordering::Relaxed)
}

/// Whether an error is standard output's reader going away.
pub fn is_closed_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `println!` that never panics; see the module.
macro_rules! say {
    () => { $crate::cli::say::line(format_args!("")) };
    ($($arg:tt)*) => { $crate::cli::say::line(format_args!($($arg)*)) };
}

/// `print!` that never panics; see the module.
macro_rules! say_text {
    ($($arg:tt)*) => { $crate::cli::say::text(format_args!($($arg)*)) };
}
