//! `--foxglove [ADDR]`: a match served live to Foxglove over the official
//! `foxglove` crate's WebSocket server, every mi20 channel and the display
//! channels ([`crate::display`]), and `mi20 play`, which serves a recorded
//! log at its own pace.
//!
//! The pipeline never waits on a client. It hands each message over a
//! bounded queue to the server's thread and moves on; when the queue is
//! full the message is dropped for Foxglove only (the log keeps
//! everything), and counted. Past the queue, the SDK keeps a bounded
//! backlog per client and drops a stalled client's oldest messages.

use std::net::SocketAddr;
use std::sync::mpsc::{sync_channel, SyncSender, TrySendError};
use std::sync::Arc;

use anyhow::Context as _;
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::display::DisplayMsg;
use crate::msg::{schema_data, Msg, PROTOBUF_ENCODING};

use super::args_prelude::*;

#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The log to play.
    pub log: PathBuf,
    /// Where to serve it.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_value = DEFAULT_ADDR, default_missing_value = DEFAULT_ADDR, value_parser = parse_addr)]
    pub foxglove: std::net::SocketAddr,
    /// Play this many times faster than the match ran.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// First second of match time to play.
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
}


/// Where `--foxglove` listens when given no address: this machine only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages the hand-over queue holds: about ten frames.
const QUEUE: usize = 256;
/// Messages the SDK keeps per client before it drops the oldest: about
/// twenty frames.
const CLIENT_BACKLOG: usize = 512;

/// An address for `--foxglove`: `HOST:PORT`, `:PORT` (loopback) or a port.
pub fn parse_addr(text: &str) -> Result<SocketAddr, String> {
    let full = if let Some(port) = text.strip_prefix(':') {
        format!("127.0.0.1:{port}")
    } else if text.parse::<u16>().is_ok() {
        format!("127.0.0.1:{text}")
    } else {
        text.to_owned()
    };
    full.parse().map_err(|_| format!("{text:?} is not HOST:PORT (for example {DEFAULT_ADDR}; 0.0.0.0:8765 serves every network)"))
}

enum Item {
    Msg(String, u64, Msg),
    Display(DisplayMsg),
    /// Playback time, for clients' clocks.
    Time(u64),
    /// Advertise a channel before its first message.
    Declare(String, String),
}

/// A running server and the queue that feeds it.
pub struct LiveFoxglove {
    tx: Option<SyncSender<Item>>,
    dropped: u64,
    offered: u64,
    thread: Option<std::thread::JoinHandle<anyhow::Result<Served>>>,
    pub addr: SocketAddr,
    /// Wait for room in the queue rather than drop (`mi20 play`, which
    /// has no match to keep up with).
    wait: bool,
}

/// What the server thread did.
struct Served {
    channels: usize,
    logged: u64,
}

/// How long the end of a run waits for Foxglove clients to take their close.
const CLOSE_WAIT: std::time::Duration = std::time::Duration::from_millis(250);

impl LiveFoxglove {
    /// Bind `addr` and start serving. Fails, naming the address, when it
    /// cannot be bound.
    pub fn start(addr: SocketAddr, name: &str) -> anyhow::Result<LiveFoxglove> {
        LiveFoxglove::start_with(addr, name, None)
    }

    fn start_with(addr: SocketAddr, name: &str, listener: Option<Arc<Subscriptions>>) -> anyhow::Result<LiveFoxglove> {
        let ctx = Context::new();
        let mut server = WebSocketServer::new()
            .name(name)
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .capabilities([foxglove::websocket::Capability::Time])
            .message_backlog_size(CLIENT_BACKLOG);
        if let Some(l) = listener {
            server = server.listener(l);
        }
        let server = server
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("--foxglove {addr}: cannot serve there: {e}"))?;
        let addr = SocketAddr::new(addr.ip(), server.port());
        let (tx, rx) = sync_channel::<Item>(QUEUE);
        let thread = std::thread::Builder::new()
            .name("mi20 foxglove".to_owned())
            .spawn(move || -> anyhow::Result<Served> {
                let mut channels: std::collections::BTreeMap<String, Arc<RawChannel>> = Default::default();
                let mut logged = 0;
                let mut channel_for = |name: &str, schema: &str| -> anyhow::Result<Arc<RawChannel>> {
                    if let Some(c) = channels.get(name) {
                        return Ok(c.clone());
                    }
                    let data = schema_data(schema)?;
                    let c = ChannelBuilder::new(name)
                        .context(&ctx)
                        .message_encoding(PROTOBUF_ENCODING)
                        .schema(Schema::new(schema, PROTOBUF_ENCODING, data))
                        .build_raw()
                        .with_context(|| format!("the Foxglove channel {name}"))?;
                    channels.insert(name.to_owned(), c.clone());
                    Ok(c)
                };
                for item in rx {
                    let (channel, t, bytes) = match item {
                        Item::Msg(channel, t, msg) => {
                            let c = channel_for(&channel, &msg.schema_name())?;
                            (c, t, msg.encode())
                        }
                        Item::Display(d) => (channel_for(d.channel, d.schema_name)?, d.log_time_ns, d.data),
                        Item::Time(t) => {
                            server.broadcast_time(t);
                            continue;
                        }
                        Item::Declare(channel, schema) => {
                            channel_for(&channel, &schema)?;
                            continue;
                        }
                    };
                    channel.log_with_meta(&bytes, PartialMetadata { log_time: Some(t) });
                    logged += 1;
                }
                let served = Served { channels: channels.len(), logged };
                drop(channels);
                // Clients are closed; one that stopped reading cannot take
                // its close frame, and is left to the process's end after
                // a short wait (a stalled client must not hold up the end
                // of a match).
                let stopping = server.stop();
                let (done_tx, done_rx) = std::sync::mpsc::channel();
                std::thread::spawn(move || {
                    stopping.wait_blocking();
                    let _ = done_tx.send(());
                });
                let _ = done_rx.recv_timeout(CLOSE_WAIT);
                Ok(served)
            })
            .context("starting the Foxglove thread")?;
        Ok(LiveFoxglove { tx: Some(tx), dropped: 0, offered: 0, thread: Some(thread), addr, wait: false })
    }

    fn send(&mut self, item: Item) {
        let Some(tx) = &self.tx else { return };
        self.offered += 1;
        if self.wait {
            if tx.send(item).is_err() {
                self.tx = None;
            }
            return;
        }
        match tx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => self.dropped += 1,
            // The thread ended (its error comes out of finish).
            Err(TrySendError::Disconnected(_)) => self.tx = None,
        }
    }

    /// Hand one of the pipeline's messages over; never blocks.
    pub fn offer(&mut self, prefix: &str, log_time_ns: u64, msg: &Msg) {
        self.send(Item::Msg(format!("{prefix}{}", msg.topic().name()), log_time_ns, msg.clone()));
    }

    /// Hand a display message over; never blocks.
    pub fn offer_display(&mut self, d: &DisplayMsg) {
        self.send(Item::Display(d.clone()));
    }

    /// Advertise `channel` of schema `schema` now, before its first
    /// message (this one waits for room in the queue).
    pub fn declare(&mut self, channel: &str, schema: &str) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Item::Declare(channel.to_owned(), schema.to_owned()));
        }
    }

    /// Tell clients the playback time.
    pub fn time(&mut self, log_time_ns: u64) {
        if let Some(tx) = &self.tx {
            let _ = tx.try_send(Item::Time(log_time_ns));
        }
    }

    /// Stop serving and say what went out.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.tx = None;
        let served = match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(result)) => result?,
            _ => anyhow::bail!("the Foxglove thread failed"),
        };
        // What each client received is the server's and its connection's
        // business: a client that stops reading loses what its send queue
        // cannot hold. Say what was handed over, not what arrived.
        say!(
            "foxglove: {} of {} messages on {} channels handed to the server at ws://{} (what a slow client received may be less); \
             {} dropped for Foxglove (none from the log)",
            served.logged, self.offered, served.channels, self.addr, self.dropped
        );
        Ok(())
    }
}

/// `mi20 play`: serve a log at its own pace (or `--speed` times faster),
/// with the display channels drawn afresh from its messages. It waits for
/// a client to subscribe before the first message, so nothing is missed.
pub fn play(args: super::PlayArgs) -> anyhow::Result<std::process::ExitCode> {
    use crate::log::{Filter, LogFile, METADATA_NAME};
    if !(args.speed.is_finite() && (0.01..=1000.0).contains(&args.speed)) {
        anyhow::bail!("--speed must be between 0.01 and 1000, got {}", args.speed);
    }
    let origin = args.log.display().to_string();
    let log = LogFile::open(&args.log)?;
    let report = log.scan(|_| Ok(()))?;
    super::readable(&log, &report)?;
    let meta = report.metadata.get(METADATA_NAME).cloned().unwrap_or_default();
    let mapping = crate::config::RunConfig::from_metadata(&origin, &meta).ok().as_ref().and_then(crate::pipeline::camera_mapping);
    let (field, _) = crate::stats::files::definitions(&origin, &meta)?;
    let mut display = crate::display::Display::new(mapping.clone(), field);
    // A replay's log: its own outputs drawn too, as `mi20 replay` writes them.
    let recomputed: std::collections::BTreeSet<crate::msg::Topic> = report
        .channels
        .values()
        .filter_map(|c| crate::msg::Topic::from_channel(&c.topic))
        .filter(|(prefix, _)| *prefix == crate::display::REPLAY_PREFIX)
        .map(|(_, topic)| topic)
        .collect();
    let mut replay_display = (!recomputed.is_empty()).then(|| crate::display::Display::replay(mapping, field, recomputed));
    let subscribed = Arc::new(Subscriptions::default());
    let mut server = LiveFoxglove::start_with(args.foxglove, "mi20 play", Some(subscribed.clone()))?;
    server.wait = true;
    // Every channel is advertised at once, and the first frame is held
    // until a client subscribes to one.
    for c in report.channels.values().filter(|c| crate::msg::Topic::from_channel(&c.topic).is_some()) {
        server.declare(&c.topic, &c.schema_name);
    }
    for (channel, schema) in display.channels().into_iter().chain(replay_display.iter().flat_map(|d| d.channels())) {
        server.declare(channel, schema);
    }
    say!("foxglove: serving {origin} at ws://{} (waiting for a client to subscribe)", server.addr);
    super::say::flush();
    let from_ns = args.from.map_or(0, |s| (s.max(0.0) * 1e9) as u64);
    let mut shown = Vec::new();
    let mut clock: Option<(std::time::Instant, u64)> = None;
    let mut last_t = None;
    // Played from inside an H.264 group, the frames since its keyframe go
    // first, so the client's decoder starts on the keyframe.
    let mut group = Vec::new();
    for m in log.stream(&Filter::default()) {
        let m = m.with_context(|| origin.clone())?;
        let prefix = crate::msg::Topic::from_channel(&m.channel).map_or("", |(p, _)| p);
        display.offer(prefix, m.log_time_ns, &m.msg, &mut shown);
        if let Some(d) = &mut replay_display {
            d.offer(prefix, m.log_time_ns, &m.msg, &mut shown);
        }
        if m.log_time_ns < from_ns {
            shown.clear();
            if let Msg::CompressedVideo(v) = &m.msg {
                if crate::camera::h264::is_keyframe(&v.data) {
                    group.clear();
                }
                group.push(m);
            }
            continue;
        }
        if last_t != Some(m.log_time_ns) {
            let (start, t0) = *clock.get_or_insert_with(|| {
                subscribed.wait_for_first();
                #[allow(clippy::disallowed_methods)] // play paces against the wall clock, at the edge only
                let now = std::time::Instant::now();
                (now, m.log_time_ns)
            });
            let due = std::time::Duration::from_secs_f64((m.log_time_ns - t0) as f64 * 1e-9 / args.speed);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            server.time(m.log_time_ns);
            last_t = Some(m.log_time_ns);
        }
        for earlier in group.drain(..) {
            let prefix = crate::msg::Topic::from_channel(&earlier.channel).map_or("", |(p, _)| p);
            server.offer(prefix, earlier.log_time_ns, &earlier.msg);
        }
        for d in shown.drain(..) {
            server.offer_display(&d);
        }
        server.offer(prefix, m.log_time_ns, &m.msg);
    }
    display.finish(&mut shown);
    if let Some(d) = &mut replay_display {
        d.finish(&mut shown);
    }
    for d in shown.drain(..) {
        server.offer_display(&d);
    }
    // The server closes its clients when it stops, and drops what their
    // queues still hold: half a second lets the last frame reach them.
    std::thread::sleep(std::time::Duration::from_millis(500));
    server.finish()?;
    Ok(std::process::ExitCode::SUCCESS)
}

/// Counts subscriptions, so `mi20 play` can wait for its first client.
#[derive(Default)]
pub struct Subscriptions {
    count: std::sync::Mutex<u64>,
    changed: std::sync::Condvar,
}

impl Subscriptions {
    fn wait_for_first(&self) {
        let Ok(mut count) = self.count.lock() else { return };
        while *count == 0 {
            match self.changed.wait(count) {
                Ok(c) => count = c,
                Err(_) => return,
            }
        }
    }
}

impl foxglove::websocket::ServerListener for Subscriptions {
    fn on_subscribe(&self, _client: foxglove::websocket::Client, _channel: foxglove::websocket::ChannelView) {
        if let Ok(mut count) = self.count.lock() {
            *count += 1;
            self.changed.notify_all();
        }
    }
}
