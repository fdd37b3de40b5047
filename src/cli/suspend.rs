//! Robots halted on a stop: Ctrl-Z (SIGTSTP) and a background read or
//! write of the terminal (SIGTTIN, SIGTTOU) would freeze the process with
//! the robots on their last wheel speeds, and the watchdog frozen with it.
//! Here those signals halt the robots first and then stop the process; on
//! SIGCONT (after any stop, SIGSTOP's too) the robots are halted again
//! before anything queued while stopped, and the command resumes driving
//! only on packets made after the resume. SIGSTOP itself cannot be caught:
//! then the firmware's timeout is the only guard (`schemas/radio-packet.md`).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;
use signal_hook::consts::{SIGCONT, SIGTSTP, SIGTTIN, SIGTTOU};

use crate::edge::serial::Halter;

/// How long a halt may take to reach the wire before the process stops
/// anyway.
const HALT_WAIT: Duration = Duration::from_millis(1000);

/// Halt through `halter` on every stop and resume (see the module). The
/// counter returned counts the resumes, so a loop that paces itself on the
/// wall clock can start its schedule afresh instead of catching up.
pub fn halt_on_suspend(halter: Halter) -> anyhow::Result<Arc<AtomicU64>> {
    let resumes = Arc::new(AtomicU64::new(0));
    let mut signals = signal_hook::iterator::Signals::new([SIGTSTP, SIGTTIN, SIGTTOU, SIGCONT]).context("installing the stop handler")?;
    let counter = resumes.clone();
    std::thread::Builder::new()
        .name("mi20-suspend".to_owned())
        .spawn(move || {
            for signal in signals.forever() {
                if signal == SIGCONT {
                    halter.resume(HALT_WAIT);
                    counter.fetch_add(1, Ordering::Relaxed);
                } else {
                    halter.hold(HALT_WAIT);
                    // The robots stand still: now stop as the signal asked.
                    let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGSTOP);
                }
            }
        })
        .context("starting the stop handler")?;
    Ok(resumes)
}
