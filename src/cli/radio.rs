//! `mi20 radio`: drive the robots at a test speed over the serial radio.

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;

use crate::edge::serial::{RadioLink, SerialConfig};
use crate::field::{FRAME_PERIOD_NS, TEAM_SIZE};
use crate::radio::packet::{Packet, WheelSpeeds};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct RadioArgs {
    /// Serial port of the radio transmitter.
    #[arg(long)]
    pub serial: String,
    /// The serial port's speed, bits a second.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Left wheel speed in mm/s.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub left: f64,
    /// Right wheel speed in mm/s.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub right: f64,
    /// Drive only this robot id (0 to 4); the others get zero.
    #[arg(long)]
    pub robot: Option<u32>,
    /// Seconds to send for [default: until Ctrl-C].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Write timeout in milliseconds.
    #[arg(long, default_value_t = 20)]
    pub timeout_ms: u64,
}


pub fn run(args: RadioArgs) -> anyhow::Result<ExitCode> {
    if let Some(id) = args.robot
        && id as usize >= TEAM_SIZE
    {
        anyhow::bail!("--robot must be 0 to {}, got {id}", TEAM_SIZE - 1);
    }
    let limit = crate::radio::packet::MAX_WHEEL_SPEED_MM_S;
    super::check_range("--left", args.left, -limit, limit, " mm/s")?;
    super::check_range("--right", args.right, -limit, limit, " mm/s")?;
    if let Some(d) = args.duration {
        super::check_range("--duration", d, 0.001, super::MAX_DURATION_S, " s")?;
    }
    super::check_range("--baud", f64::from(args.baud), super::BAUD_RANGE.0, super::BAUD_RANGE.1, "")?;
    super::check_range("--timeout-ms", args.timeout_ms as f64, 1.0, 1000.0, " ms")?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in super::ENDING_SIGNALS {
        signal_hook::flag::register(signal, stop.clone()).context("installing the signal handler")?;
    }
    let mut cfg = SerialConfig::new(&args.serial);
    cfg.baud = args.baud;
    cfg.timeout = Duration::from_millis(args.timeout_ms);
    let link = RadioLink::open(cfg)?;
    let resumes = super::suspend::halt_on_suspend(link.halter())?;
    let mut wheels = [WheelSpeeds::default(); TEAM_SIZE];
    for (id, w) in wheels.iter_mut().enumerate() {
        if args.robot.is_none_or(|r| r as usize == id) {
            *w = WheelSpeeds { left_mm_s: args.left, right_mm_s: args.right };
        }
    }
    say!("sending on {} at {} baud; Ctrl-C halts the robots", args.serial, args.baud);
    #[allow(clippy::disallowed_methods)] // the edge: packets go out at the camera rate on the wall clock
    let started = std::time::Instant::now();
    // The pacing restarts after a stop: the frames missed while stopped are
    // not sent in a burst.
    #[allow(clippy::disallowed_methods)]
    let (mut since, mut frame, mut resumed) = (std::time::Instant::now(), 0u64, 0u64);
    while !stop.load(Ordering::Relaxed) {
        if args.duration.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
            break;
        }
        let now_resumed = resumes.load(Ordering::Relaxed);
        if now_resumed != resumed {
            resumed = now_resumed;
            #[allow(clippy::disallowed_methods)]
            let now = std::time::Instant::now();
            (since, frame) = (now, 0);
        }
        link.send(Packet { sequence: 0, halt: false, spin: false, wheels });
        if let Some(e) = link.take_error() {
            eprintln!("warning: {e}");
        }
        frame += 1;
        let due = Duration::from_nanos(frame * FRAME_PERIOD_NS);
        if let Some(wait) = due.checked_sub(since.elapsed()) {
            std::thread::sleep(wait);
        }
    }
    let stats = link.stats();
    let (sent, errors, dropped) = (
        stats.packets_sent.load(Ordering::Relaxed),
        stats.write_errors.load(Ordering::Relaxed),
        stats.dropped.load(Ordering::Relaxed),
    );
    link.shutdown();
    say!("halted; {sent} packets sent before the halt, {errors} write errors, {dropped} dropped");
    Ok(if errors == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}
