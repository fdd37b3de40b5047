//! The Rerun edge that `view`, `record --rerun` and `live --rerun` share:
//! where Rerun data goes (file, running viewer, spawned viewer, server),
//! and a match streamed to Rerun while it runs. No command lives here.

use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;

use super::output::{ForceArg, Output};
use crate::viz;

use super::args_prelude::*;

/// Where Rerun data goes. At most one; with none, `--spawn` when a `rerun`
/// viewer is on PATH, else `--save` next to the log.
#[derive(Debug, Args, Clone, Default)]
pub struct RerunTarget {
    /// Write an .rrd file.
    #[arg(long, value_name = "OUT.rrd", conflicts_with_all = ["connect", "spawn", "serve"])]
    pub save: Option<PathBuf>,
    /// Stream to a running viewer over gRPC, e.g. rerun+http://127.0.0.1:9876/proxy.
    #[arg(long, value_name = "URL", conflicts_with_all = ["spawn", "serve"])]
    pub connect: Option<String>,
    /// Start the `rerun` viewer (it must be on PATH) and stream to it.
    #[arg(long, conflicts_with = "serve")]
    pub spawn: bool,
    /// Host a gRPC stream on 127.0.0.1 for a browser viewer, until Ctrl-C.
    #[arg(long)]
    pub serve: bool,
}


/// The application id every mi20 recording uses in Rerun.
pub const APP_ID: &str = "mi20";

/// Where the data went, for the closing message.
pub enum Opened {
    /// An `.rrd` file, in place once the stream is closed.
    Saved(Output),
    Viewer(String),
    Served(String),
}

impl Opened {
    fn describe(&self) -> String {
        match self {
            Opened::Saved(out) => out.path().display().to_string(),
            Opened::Viewer(v) | Opened::Served(v) => v.clone(),
        }
    }
}

/// Where the `.rrd` goes when no target is named and no viewer takes the
/// stream, and the inputs it must not overwrite.
pub struct RrdDefault<'a> {
    pub path: PathBuf,
    pub inputs: &'a [&'a Path],
    pub force: ForceArg,
}

impl RerunTarget {
    /// Whether any target was named.
    pub fn is_set(&self) -> bool {
        self.save.is_some() || self.connect.is_some() || self.spawn || self.serve
    }
}

/// Whether a `rerun` executable is on PATH.
pub fn viewer_installed() -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join("rerun").is_file()))
}

/// Whether a window can open here: an X or Wayland display is named.
fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"].iter().any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()))
}

/// Fail fast, with a clear message, when nothing listens at `url`: the SDK
/// would otherwise buffer and retry quietly.
fn check_listening(url: &str) -> anyhow::Result<()> {
    let rest = url.split("://").nth(1).unwrap_or(url);
    let host_port = rest.split('/').next().unwrap_or(rest);
    let addrs: Vec<_> = host_port
        .to_socket_addrs()
        .with_context(|| format!("--connect {url}: not a host:port the viewer could listen on"))?
        .collect();
    let reachable = addrs.iter().any(|a| TcpStream::connect_timeout(a, Duration::from_secs(2)).is_ok());
    if !reachable {
        anyhow::bail!(
            "--connect {url}: no Rerun viewer is listening there (connection refused). Start one with `rerun`, or use --save FILE.rrd"
        );
    }
    Ok(())
}

/// The port the spawned viewer listens on, on 127.0.0.1 only.
pub const VIEWER_PORT: u16 = 9876;

/// How long a spawned viewer may take to start listening.
const VIEWER_START: Duration = Duration::from_secs(10);

/// Open the Rerun stream for `target`; `rrd` is where the data is saved
/// when no target is given and no viewer can be shown.
pub fn open(target: &RerunTarget, recording_id: &str, rrd: &RrdDefault<'_>) -> anyhow::Result<(rerun::RecordingStream, Opened)> {
    let builder = || {
        rerun::RecordingStreamBuilder::new(APP_ID)
            .recording_id(recording_id)
            .with_default_blueprint(viz::blueprint())
            .default_enabled(true)
    };
    let save = |path: &Path| -> anyhow::Result<(rerun::RecordingStream, Opened)> {
        let out = Output::create(path, rrd.inputs, rrd.force)?;
        let rec = builder().save(out.partial()).with_context(|| format!("{}: cannot write the .rrd file", path.display()))?;
        Ok((rec, Opened::Saved(out)))
    };
    if let Some(path) = &target.save {
        return save(path);
    }
    if let Some(url) = &target.connect {
        check_listening(url)?;
        let rec = builder().connect_grpc_opts(url.clone()).with_context(|| format!("--connect {url}"))?;
        return Ok((rec, Opened::Viewer(url.clone())));
    }
    if target.serve {
        // The SDK would claim to serve on a port another process holds.
        std::net::TcpListener::bind(("127.0.0.1", VIEWER_PORT))
            .with_context(|| format!("--serve: 127.0.0.1:{VIEWER_PORT} is taken (another viewer or server?)"))?;
        let rec = builder()
            .serve_grpc_opts("127.0.0.1", VIEWER_PORT, rerun::ServerOptions::default())
            .with_context(|| format!("--serve: cannot host the gRPC stream on 127.0.0.1:{VIEWER_PORT}"))?;
        return Ok((rec, Opened::Served(format!("rerun+http://127.0.0.1:{VIEWER_PORT}/proxy"))));
    }
    if target.spawn || viewer_installed() {
        if !viewer_installed() {
            anyhow::bail!("--spawn: no `rerun` viewer on PATH; install it with `pip install rerun-sdk==0.36.3`, or use --save FILE.rrd");
        }
        // No window can open, or the viewer died: the data is saved
        // instead, and the note says where.
        if !display_available() {
            eprintln!("note: no display for the Rerun viewer (DISPLAY and WAYLAND_DISPLAY are unset); saving {} instead", rrd.path.display());
            return save(&rrd.path);
        }
        match spawn_viewer() {
            Ok(url) => {
                let rec = builder().connect_grpc_opts(url.clone()).context("connecting to the spawned viewer")?;
                return Ok((rec, Opened::Viewer(format!("the spawned viewer at {url}"))));
            }
            Err(why) => {
                eprintln!("note: {why}; saving {} instead", rrd.path.display());
                return save(&rrd.path);
            }
        }
    }
    save(&rrd.path)
}

/// Start a viewer that listens on 127.0.0.1 only (its own default is
/// every interface) and wait until it does. A viewer that exits first is
/// noticed at once, with its status.
fn spawn_viewer() -> Result<String, String> {
    let opts = rerun::SpawnOptions {
        port: VIEWER_PORT,
        extra_args: vec!["--bind".to_owned(), "127.0.0.1".to_owned()],
        ..rerun::SpawnOptions::default()
    };
    let url = format!("rerun+http://127.0.0.1:{VIEWER_PORT}/proxy");
    let listening = || TcpStream::connect_timeout(&std::net::SocketAddr::from(([127, 0, 0, 1], VIEWER_PORT)), Duration::from_millis(200)).is_ok();
    let info = rerun::spawn(&opts).map_err(|e| format!("cannot start the rerun viewer: {e}"))?;
    let Some(pid) = info.child_pid else {
        // A viewer (or something) already listens there: the SDK reuses it.
        return Ok(url);
    };
    let pid = nix::unistd::Pid::from_raw(pid as i32);
    #[allow(clippy::disallowed_methods)] // the edge waits on a child process
    let started = std::time::Instant::now();
    let mut launcher_done = false;
    while started.elapsed() < VIEWER_START {
        if listening() {
            return Ok(url);
        }
        if !launcher_done {
            use nix::sys::wait::{waitpid, WaitPidFlag, WaitStatus};
            match waitpid(pid, Some(WaitPidFlag::WNOHANG)) {
                Ok(WaitStatus::StillAlive) => {}
                // A launcher may hand over to the viewer it forked and exit 0.
                Ok(WaitStatus::Exited(_, 0)) => launcher_done = true,
                Ok(WaitStatus::Exited(_, code)) => return Err(format!("the rerun viewer exited at once with status {code}")),
                Ok(WaitStatus::Signaled(_, signal, _)) => return Err(format!("the rerun viewer was killed by {signal}")),
                Ok(_) => {}
                Err(e) => return Err(format!("cannot watch the rerun viewer: {e}")),
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Err(format!("the rerun viewer did not listen on 127.0.0.1:{VIEWER_PORT} within {} s", VIEWER_START.as_secs()))
}

/// Flush, put a saved file in place and say where the data went; exit 1
/// when it never arrived.
pub fn close(rec: rerun::RecordingStream, opened: Opened) -> anyhow::Result<()> {
    match &opened {
        Opened::Saved(_) => rec.flush_blocking().context("writing the .rrd file")?,
        _ => rec.flush_with_timeout(Duration::from_secs(10)).context("sending to the Rerun viewer")?,
    }
    drop(rec);
    match opened {
        Opened::Saved(out) => {
            let path = out.commit()?;
            say!("written:  {} (open it with `rerun {}`)", path.display(), path.display());
        }
        Opened::Viewer(to) => say!("sent to:  {to}"),
        Opened::Served(url) => say!("serving:  {url}"),
    }
    Ok(())
}

/// What the viewer follows of a run: its field, thresholds and camera
/// geometry.
pub fn setup_of(run: &crate::config::RunConfig) -> viz::LogSetup {
    viz::LogSetup { field: run.field, thresholds: run.stats, camera: crate::pipeline::camera_mapping(run), tracks_from_snapshots: false }
}

/// A match streamed to Rerun while it runs, off the pipeline thread: the
/// pipeline hands each message over a bounded queue and never waits. When
/// the viewer falls behind, the queue fills and messages are dropped for the
/// viewer only (the log keeps everything), and counted.
pub struct LiveRerun {
    tx: Option<std::sync::mpsc::SyncSender<(String, u64, crate::msg::Msg)>>,
    dropped: u64,
    thread: Option<std::thread::JoinHandle<anyhow::Result<u64>>>,
    opened: Option<Opened>,
}

/// Messages the queue holds: about ten frames.
const LIVE_QUEUE: usize = 160;

impl LiveRerun {
    /// `setup`: the run's field, statistics thresholds and camera geometry,
    /// which the viewer's shot events and overlays follow.
    pub fn start(target: &RerunTarget, recording_id: &str, rrd: &RrdDefault<'_>, setup: viz::LogSetup) -> anyhow::Result<LiveRerun> {
        let (rec, opened) = open(target, recording_id, rrd)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<(String, u64, crate::msg::Msg)>(LIVE_QUEUE);
        let thread = std::thread::Builder::new()
            .name("mi20 rerun".to_owned())
            .spawn(move || -> anyhow::Result<u64> {
                let mut frame = viz::Frame::new(&rec, &setup)?;
                let mut current: Option<u64> = None;
                let mut frames = 0;
                for (channel, log_time_ns, msg) in rx {
                    let f = msg.header().map_or(current.unwrap_or(0), |h| h.frame);
                    if current.is_some_and(|c| c != f) {
                        frame.end(&rec)?;
                        frames += 1;
                    }
                    current = Some(f);
                    frame.add(f, &crate::log::LoggedMsg { channel, log_time_ns, msg });
                }
                if current.is_some() {
                    frame.end(&rec)?;
                    frames += 1;
                }
                rec.flush_with_timeout(Duration::from_secs(10)).context("sending to Rerun")?;
                Ok(frames)
            })
            .context("starting the Rerun thread")?;
        Ok(LiveRerun { tx: Some(tx), dropped: 0, thread: Some(thread), opened: Some(opened) })
    }

    /// Hand a message over; never blocks.
    pub fn offer(&mut self, prefix: &str, log_time_ns: u64, msg: &crate::msg::Msg) {
        let Some(tx) = &self.tx else { return };
        let channel = format!("{prefix}{}", msg.topic().name());
        if tx.try_send((channel, log_time_ns, msg.clone())).is_err() {
            self.dropped += 1;
        }
    }

    /// Close the stream and say what reached Rerun.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.tx = None;
        let frames = match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(result)) => result?,
            _ => anyhow::bail!("the Rerun thread failed"),
        };
        let to = self.opened.as_ref().map(Opened::describe).unwrap_or_default();
        if let Some(Opened::Saved(out)) = self.opened.take() {
            out.commit()?;
        }
        say!("rerun:    {frames} frames to {to}; {} messages dropped for the viewer (none from the log)", self.dropped);
        Ok(())
    }
}
