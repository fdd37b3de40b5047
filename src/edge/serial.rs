//! The serial radio link. A sender thread owns the port, so the pipeline
//! never waits on it: packets are handed over through a bounded channel and
//! dropped (and counted) when the link falls behind.
//!
//! * Writes time out after the configured timeout and are reported.
//! * A lost port is reopened, at most once per `reconnect_interval`.
//! * Watchdog: when no packet arrives from the pipeline for `watchdog`, the
//!   sender sends halt packets, so robots never run away from a stalled
//!   pipeline.
//! * On shutdown (and drop) it sends a halt packet before closing.

use std::io::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::radio::packet::{encode, Packet};

/// How to reach the radio.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialConfig {
    pub port: String,
    pub baud: u32,
    pub timeout: Duration,
    pub watchdog: Duration,
    pub reconnect_interval: Duration,
}

impl SerialConfig {
    pub fn new(port: &str) -> SerialConfig {
        SerialConfig {
            port: port.to_owned(),
            baud: 115_200,
            timeout: Duration::from_millis(20),
            watchdog: Duration::from_millis(250),
            reconnect_interval: Duration::from_millis(500),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    #[error("serial port {port}: cannot open: {source}")]
    Open { port: String, source: serialport::Error },
}

/// Counters the sender keeps, readable while it runs.
#[derive(Debug, Default)]
pub struct LinkStats {
    pub packets_sent: AtomicU64,
    pub halts_sent: AtomicU64,
    pub write_errors: AtomicU64,
    pub dropped: AtomicU64,
    pub reconnects: AtomicU64,
}

enum Command {
    /// A packet, and when it was handed over.
    Send(Packet, std::time::Instant),
    /// Halt now, drop the drive packets queued before it and every one
    /// after it until a `Resume`, and say when the halt is on the wire.
    Hold(SyncSender<()>),
    /// Halt once more and drive again on the packets that follow.
    Resume(SyncSender<()>),
    Shutdown,
}

/// A handle that halts the robots from another thread (a signal's): the
/// halt goes out before anything queued, and it returns once written.
#[derive(Clone)]
pub struct Halter {
    tx: SyncSender<Command>,
}

impl Halter {
    /// Halt the robots and hold them (every drive packet is dropped until
    /// [`Halter::resume`]), waiting up to `wait` for the halt to be
    /// written; false when the sender did not answer in time (or is gone).
    pub fn hold(&self, wait: Duration) -> bool {
        let (done, written) = mpsc::sync_channel(1);
        self.tx.send(Command::Hold(done)).is_ok() && written.recv_timeout(wait).is_ok()
    }

    /// Halt the robots once more, then let the packets that follow drive.
    pub fn resume(&self, wait: Duration) -> bool {
        let (done, written) = mpsc::sync_channel(1);
        self.tx.send(Command::Resume(done)).is_ok() && written.recv_timeout(wait).is_ok()
    }
}

/// The running link.
pub struct RadioLink {
    tx: SyncSender<Command>,
    worker: Option<JoinHandle<()>>,
    stats: Arc<LinkStats>,
    last_error: Arc<Mutex<Option<String>>>,
}

fn open(cfg: &SerialConfig) -> Result<Box<dyn serialport::SerialPort>, SerialError> {
    serialport::new(&cfg.port, cfg.baud)
        .timeout(cfg.timeout)
        .open()
        .map_err(|source| SerialError::Open { port: cfg.port.clone(), source })
}

impl RadioLink {
    /// Open the port (a missing port is an error at once) and start the
    /// sender thread.
    pub fn open(cfg: SerialConfig) -> Result<RadioLink, SerialError> {
        let port = open(&cfg)?;
        let (tx, rx) = mpsc::sync_channel::<Command>(4);
        let stats = Arc::new(LinkStats::default());
        let last_error = Arc::new(Mutex::new(None));
        let worker = {
            let stats = stats.clone();
            let last_error = last_error.clone();
            std::thread::Builder::new()
                .name("mi20-radio".to_owned())
                .spawn(move || sender(cfg, port, rx, &stats, &last_error))
                .ok()
        };
        Ok(RadioLink { tx, worker, stats, last_error })
    }

    /// Hand a packet to the sender without waiting. Returns false when the
    /// link is behind and the packet was dropped.
    pub fn send(&self, packet: Packet) -> bool {
        #[allow(clippy::disallowed_methods)] // the edge: a packet's age decides whether it is stale
        let made = std::time::Instant::now();
        match self.tx.try_send(Command::Send(packet, made)) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// A handle to halt the robots from a signal's thread.
    pub fn halter(&self) -> Halter {
        Halter { tx: self.tx.clone() }
    }

    /// The most recent write error, if any, cleared by reading it.
    pub fn take_error(&self) -> Option<String> {
        self.last_error.lock().ok().and_then(|mut e| e.take())
    }

    /// Send a halt packet and stop the sender.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        // A blocking send: the shutdown must reach the sender.
        let _ = self.tx.send(Command::Shutdown);
        if let Some(worker) = self.worker.take() {
            let _ = worker.join();
        }
    }
}

impl Drop for RadioLink {
    fn drop(&mut self) {
        self.stop();
    }
}

type Port = Option<Box<dyn serialport::SerialPort>>;

/// Write a halt, counted in the sequence; gives when it was written.
fn halt(write: &mut impl FnMut(&Packet, &mut Port), port: &mut Port, sequence: &mut u8) -> std::time::Instant {
    write(&Packet::halt(*sequence), port);
    *sequence = sequence.wrapping_add(1);
    #[allow(clippy::disallowed_methods)] // the edge: the watchdog runs on the wall clock
    std::time::Instant::now()
}

/// Beyond the watchdog, how much longer than it a gap between writes may
/// be before the sender takes it for a frozen process.
const FREEZE_MARGIN: Duration = Duration::from_millis(50);

fn sender(
    cfg: SerialConfig,
    port: Box<dyn serialport::SerialPort>,
    rx: mpsc::Receiver<Command>,
    stats: &LinkStats,
    last_error: &Mutex<Option<String>>,
) {
    let mut port = Some(port);
    let mut sequence = 0u8;
    #[allow(clippy::disallowed_methods)] // the edge: the watchdog runs on the wall clock
    let mut last_write = std::time::Instant::now();
    // Stopped by Ctrl-Z: no packet drives until the resume.
    let mut held = false;
    #[allow(clippy::disallowed_methods)] // the edge: reconnect pacing runs on the wall clock
    let mut last_reconnect = std::time::Instant::now();
    let mut write = |packet: &Packet, port: &mut Option<Box<dyn serialport::SerialPort>>| {
        if port.is_none() {
            #[allow(clippy::disallowed_methods)]
            let now = std::time::Instant::now();
            if now.duration_since(last_reconnect) >= cfg.reconnect_interval {
                last_reconnect = now;
                if let Ok(p) = open(&cfg) {
                    stats.reconnects.fetch_add(1, Ordering::Relaxed);
                    *port = Some(p);
                }
            }
        }
        let Some(p) = port.as_mut() else {
            stats.write_errors.fetch_add(1, Ordering::Relaxed);
            return;
        };
        let bytes = encode(packet);
        match p.write_all(&bytes).and_then(|()| p.flush()) {
            Ok(()) => {
                stats.packets_sent.fetch_add(1, Ordering::Relaxed);
                if packet.halt {
                    stats.halts_sent.fetch_add(1, Ordering::Relaxed);
                }
            }
            Err(e) => {
                stats.write_errors.fetch_add(1, Ordering::Relaxed);
                if let Ok(mut slot) = last_error.lock() {
                    *slot = Some(format!("serial port {}: write failed: {e}", cfg.port));
                }
                // Timeouts leave the port in place; anything else reopens it.
                if e.kind() != std::io::ErrorKind::TimedOut {
                    *port = None;
                }
            }
        }
    };
    loop {
        match rx.recv_timeout(cfg.watchdog) {
            Ok(Command::Send(_, _)) if held => {
                stats.dropped.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Command::Send(mut packet, made)) => {
                #[allow(clippy::disallowed_methods)]
                let now = std::time::Instant::now();
                // Longer than the watchdog since the last write: the process
                // was stopped (SIGSTOP, a debugger) and the watchdog with it.
                // Halt before anything else, and drive only on packets made
                // since: one older than the watchdog is stale.
                if now.duration_since(last_write) > cfg.watchdog + FREEZE_MARGIN {
                    halt(&mut write, &mut port, &mut sequence);
                }
                if now.duration_since(made) > cfg.watchdog {
                    stats.dropped.fetch_add(1, Ordering::Relaxed);
                } else {
                    packet.sequence = sequence;
                    sequence = sequence.wrapping_add(1);
                    write(&packet, &mut port);
                }
                last_write = now;
            }
            Ok(Command::Hold(done)) => {
                last_write = halt(&mut write, &mut port, &mut sequence);
                held = true;
                // What was queued before the halt is stale: drive only on
                // packets sent after it.
                let mut shutdown = false;
                while let Ok(queued) = rx.try_recv() {
                    match queued {
                        Command::Send(..) => {
                            stats.dropped.fetch_add(1, Ordering::Relaxed);
                        }
                        Command::Hold(other) | Command::Resume(other) => {
                            let _ = other.send(());
                        }
                        Command::Shutdown => shutdown = true,
                    }
                }
                let _ = done.send(());
                if shutdown {
                    write(&Packet::halt(sequence), &mut port);
                    return;
                }
            }
            Ok(Command::Resume(done)) => {
                last_write = halt(&mut write, &mut port, &mut sequence);
                held = false;
                let _ = done.send(());
            }
            Ok(Command::Shutdown) | Err(RecvTimeoutError::Disconnected) => {
                write(&Packet::halt(sequence), &mut port);
                return;
            }
            Err(RecvTimeoutError::Timeout) => {
                // The pipeline stalled: stop the robots until it comes back.
                last_write = halt(&mut write, &mut port, &mut sequence);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radio::packet::{Deframer, WheelSpeeds};
    use std::os::fd::AsFd as _;

    /// Read packets from a pty master until `done`; each wait is bounded so a
    /// failure cannot hang the suite.
    fn read_until(master: &std::os::fd::OwnedFd, done: impl Fn(&[Packet]) -> bool) -> Vec<Packet> {
        use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
        let mut deframer = Deframer::default();
        let mut out = Vec::new();
        let mut buf = [0u8; 256];
        while !done(&out) {
            let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
            assert!(poll(&mut fds, PollTimeout::from(20_000u16)).unwrap() > 0, "no bytes within 20 s");
            let n = nix::unistd::read(master, &mut buf).unwrap();
            out.extend(deframer.push(&buf[..n]));
        }
        out
    }

    #[test]
    fn a_stalled_pipeline_makes_the_watchdog_send_halt_and_shutdown_halts_too() {
        let pty = nix::pty::openpty(None, None).unwrap();
        let path = nix::unistd::ttyname(&pty.slave).unwrap();
        let mut cfg = SerialConfig::new(path.to_str().unwrap());
        cfg.watchdog = Duration::from_millis(5);
        let link = RadioLink::open(cfg).unwrap();
        let wheels = [WheelSpeeds { left_mm_s: 300.0, right_mm_s: 300.0 }; crate::field::TEAM_SIZE];
        assert!(link.send(Packet { sequence: 0, halt: false, spin: false, wheels }));
        // The pipeline now sends nothing: the next packets are halts.
        // One thread writes the packets in turn and counts each after its
        // write returns: once the fourth has arrived, the second and third
        // are counted.
        let got = read_until(&pty.master, |p| p.len() >= 4);
        assert!(!got[0].halt && got[0].wheels[0].left_mm_s == 300.0);
        assert!(got[1..].iter().all(|p| p.halt), "{got:?}");
        assert!(link.stats().halts_sent.load(Ordering::Relaxed) >= 2);
        link.shutdown();
        let after = read_until(&pty.master, |p| !p.is_empty());
        assert!(after.last().is_some_and(|p| p.halt));
    }

    #[test]
    fn a_missing_port_names_itself() {
        let err = RadioLink::open(SerialConfig::new("/dev/mi20-missing")).err().unwrap().to_string();
        assert!(err.contains("/dev/mi20-missing") && err.contains("cannot open"), "{err}");
    }
}
