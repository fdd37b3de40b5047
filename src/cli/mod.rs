//! The command line: the command enum, dispatch, and the argument types
//! several commands share. Each subcommand's arguments live beside its
//! `run`, in its own file. This layer is the edge: it opens files, handles signals, reads
//! the wall clock where a command needs it, and prints.

#[macro_use]
mod say;
mod calibrate;
mod calibrate_world;
mod cut;
mod analyze;
mod diff;
mod explain;
mod export;
mod foxglove;
mod fsm;
mod import;
mod info;
mod live;
pub mod output;
mod radio;
mod vision;
mod record;
mod recover;
mod replay;
mod report;
mod stats;
mod rerun;
mod sink;
mod suspend;
mod tournament;
mod view;
mod whatif;
mod whatif_rrd;

use std::path::PathBuf;

use output::ForceArg;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

/// What the argument types beside each command's handler are written with.
mod args_prelude {
    pub use std::path::PathBuf;

    pub use clap::{Args, Subcommand};

    pub use super::output::ForceArg;
    pub use super::{CodecArgs, DiskArgs, FieldArg, LiveViewerArgs, RerunTarget, TeamColourArg};
    pub use crate::config::{EstimatorKind, MotionKind, VisionKind};
}

pub use analyze::AnalyzeArgs;
pub use calibrate::{CalibrateCommand, ColoursArgs, DeadTimeArgs, FieldArgs};
pub use cut::{CatArgs, ChannelArgs, CutArgs, FilterArgs};
pub use diff::DiffArgs;
pub use explain::ExplainArgs;
pub use export::{ExportCommand, VideoArgs};
pub use foxglove::PlayArgs;
pub use fsm::{DrawFormatArg, FsmArgs};
pub use import::{ImportCommand, ImportVideoArgs};
pub use info::InfoArgs;
pub use live::LiveArgs;
pub use radio::RadioArgs;
pub use record::RecordArgs;
pub use recover::RecoverArgs;
pub use replay::{ReplayArgs, ReplayFrom};
pub use report::ReportArgs;
pub use rerun::RerunTarget;
pub use stats::{StatsArgs, StatsFormat};
pub use tournament::TournamentArgs;
pub use view::ViewArgs;
pub use vision::VisionArgs;
pub use whatif::WhatIfArgs;

/// What mi20's exit status means, for `--help`, the man page and the README.
pub const EXIT_CODES: &str = "Exit status:
  0    done
  1    an error: bad input (the file, channel or field is named), a damaged or unfinished
       log where a whole one is needed, a failed write, or `info` finding a log unreadable
  2    the command line is wrong (unknown option, missing argument)
  141  the reader of the output went away (SIGPIPE, as `| head` makes it); a command that
       writes files finishes them first";

/// Run a FIRA MiroSot robot-soccer team and record every step it takes.
#[derive(Debug, Parser)]
#[command(name = "mi20", version, about, long_about = None, propagate_version = true, after_help = EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
// Parsed once a process: a variant's size costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
pub enum Command {
    /// Print a shell completion script: `mi20 completions bash > /etc/bash_completion.d/mi20`.
    #[command(after_help = "Examples:\n  mi20 completions bash > ~/.local/share/bash-completion/completions/mi20\n  mi20 completions zsh > ~/.zfunc/_mi20\n  mi20 completions fish > ~/.config/fish/completions/mi20.fish")]
    Completions(CompletionsArgs),
    /// Print the man page, or write one page per command into a folder.
    #[command(after_help = "Examples:\n  mi20 man | man -l -\n  mi20 man --dir /usr/local/share/man/man1")]
    Man(ManArgs),
    /// Play a match and record every channel to an MCAP log under logs/.
    #[command(after_help = "Examples:\n  mi20 record\n  mi20 record --duration 60 --seed 3 -o logs/long.mcap")]
    Record(RecordArgs),
    /// Show a recorded match in the Rerun viewer, or write it as an .rrd file.
    #[command(after_help = "Examples:\n  mi20 view logs/demo-seed7.mcap\n  mi20 view logs/demo-seed7.mcap --save demo.rrd --from 5 --to 15\n  mi20 view logs/demo-seed7.mcap --connect rerun+http://127.0.0.1:9876/proxy --robot 2")]
    View(ViewArgs),
    /// Play simulated matches of two strategies with different seeds and
    /// compare them with 95 % confidence intervals.
    #[command(after_help = "Examples:\n  mi20 tournament --home one-three-rotational --away two-two-wings --matches 20\n  mi20 tournament --home my.toml --away ball-chaser --matches 10 --duration 120 --jobs 2 --json")]
    Tournament(TournamentArgs),
    /// Describe a log: channels, schemas, counts, rates, time span, metadata.
    #[command(after_help = "Examples:\n  mi20 info logs/demo.mcap\n  mi20 info logs/demo.mcap --json | jq .channels")]
    Info(InfoArgs),
    /// Rewrite a damaged or unfinished log into a valid, indexed file.
    #[command(after_help = "Example:\n  mi20 recover crashed.mcap -o crashed-recovered.mcap")]
    Recover(RecoverArgs),
    /// Copy the part of a log between two match times to a log of its own.
    #[command(after_help = "Examples:\n  mi20 cut logs/match.mcap --from 95 --to 215 -o goal.mcap\n  mi20 cut logs/match.mcap --from 300 -o second-half.mcap")]
    Cut(CutArgs),
    /// Copy a log with only some of its channels.
    #[command(after_help = "Examples:\n  mi20 filter logs/match.mcap --exclude /camera/image -o small.mcap\n  mi20 filter logs/match.mcap --topic '/sim/*' --topic /game/events -o truth.mcap")]
    Filter(FilterArgs),
    /// Print a log's messages, one a line; with --json each decoded through
    /// its channel's own schema, as one JSON object.
    #[command(after_help = "Examples:\n  mi20 cat logs/demo-seed7.mcap --topic /game/events --json\n  mi20 cat logs/demo-seed7.mcap --exclude '/camera/*' --json | jq -c .message.header")]
    Cat(CatArgs),
    /// Serve a recorded log to Foxglove at its own pace, with the display
    /// channels drawn from its messages.
    #[command(after_help = "Examples:\n  mi20 play logs/demo-seed7.mcap --foxglove\n  mi20 play logs/demo-seed7.mcap --foxglove 127.0.0.1:8766 --speed 4")]
    Play(PlayArgs),
    /// Fork a moment of a match into the simulator and play on in closed
    /// loop with a changed team, beside the recorded team on the same seeds.
    #[command(after_help = "Examples:\n  mi20 whatif logs/demo-seed7.mcap --at 12 --home two-two-rotational\n  mi20 whatif logs/match.mcap --at 95.5 --for 8 --home my.toml --seeds 40 --jobs 2 -o forks/")]
    #[command(name = "whatif")]
    WhatIf(WhatIfArgs),
    /// Re-run a recorded match from a stage on, through swapped-in components.
    #[command(after_help = "Examples:\n  mi20 replay logs/demo.mcap --from estimator --dry-run\n  mi20 replay logs/demo.mcap --from estimator --estimator smoothed -o out.mcap")]
    Replay(ReplayArgs),
    /// Check the radio link: drive the robots' wheels at a test speed over the
    /// serial port until the duration ends or Ctrl-C, then send halt.
    #[command(after_help = "Examples:\n  mi20 radio --serial /dev/ttyUSB0 --left 200 --right 200 --duration 2\n  mi20 radio --serial /dev/ttyUSB0 --robot 3 --left -150 --right 150")]
    Radio(RadioArgs),
    /// Say in plain words why a robot did what it did at a moment of a match.
    #[command(after_help = "Example:\n  mi20 explain logs/demo.mcap --robot 2 --at 12.5")]
    Explain(ExplainArgs),
    /// Draw a strategy's state machines as Graphviz dot or Mermaid.
    #[command(after_help = "Examples:\n  mi20 fsm ball-chaser | dot -Tsvg > ball-chaser.svg\n  mi20 fsm my-strategy.toml --role keeper --format mermaid")]
    Fsm(FsmArgs),
    /// Run vision on one picture and show what it found.
    #[command(after_help = "Examples:\n  mi20 vision frame.png\n  mi20 vision frame.jpg --calibration hall.toml --json --debug-image found.png")]
    Vision(VisionArgs),
    /// Calibrate the dead time from a log, or the colours from pictures.
    #[command(subcommand)]
    Calibrate(CalibrateCommand),
    /// Turn footage into a log whose /camera/image channel replays through vision.
    #[command(subcommand)]
    Import(ImportCommand),
    /// Turn a log into files to hand round: a video of the match.
    #[command(subcommand)]
    Export(ExportCommand),
    /// Play on real hardware: camera in, radio out, everything recorded.
    #[command(after_help = "Examples:\n  mi20 live --camera 0 --serial /dev/ttyUSB0 --calibration hall.toml\n  mi20 live --camera match.mp4 --serial /dev/ttyUSB0 --strategy two-two-wings -o logs/live.mcap")]
    Live(LiveArgs),
    /// Match statistics: goals, shots per second, possession, stuck events, plans, vision health.
    #[command(after_help = "Examples:\n  mi20 stats logs/match.mcap\n  mi20 stats logs/*.mcap --format csv -o season.csv\n  mi20 stats logs/match.mcap --format json | jq .teams")]
    Stats(StatsArgs),
    /// One self-contained HTML page of a match or a tournament: score, shot
    /// map, possession, heat maps, stuck events, plans, vision health.
    #[command(after_help = "Examples:\n  mi20 report logs/demo-seed7.mcap -o demo.html\n  mi20 report logs/tournament/*.mcap -o tournament.html --title 'Spring league'")]
    Report(ReportArgs),
    /// Compare two logs, or the original and replayed channels of one replay output.
    #[command(after_help = "Examples:\n  mi20 replay logs/demo.mcap --from strategy --strategy two-two-wings -o wings.mcap\n  mi20 diff wings.mcap\n  mi20 diff logs/a.mcap logs/b.mcap --json")]
    Diff(DiffArgs),
    /// Run a SQL analysis over the statistics tables of one or more logs.
    #[command(after_help = "Tables: matches, shots, goals, stuck, decisions, possession_changes (see README).\nExamples:\n  mi20 analyze logs/*.mcap analyses/shots_per_second_by_formation.sql\n  mi20 analyze logs/match.mcap analyses/stuck_events_by_zone.sql --format csv")]
    Analyze(AnalyzeArgs),
}

impl From<DrawFormatArg> for crate::strategy::explain::DrawFormat {
    fn from(f: DrawFormatArg) -> Self {
        match f {
            DrawFormatArg::Dot => crate::strategy::explain::DrawFormat::Dot,
            DrawFormatArg::Mermaid => crate::strategy::explain::DrawFormat::Mermaid,
        }
    }
}

/// A team colour on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TeamColourArg {
    Yellow,
    Blue,
}

impl TeamColourArg {
    pub fn name(self) -> &'static str {
        match self {
            TeamColourArg::Yellow => "yellow",
            TeamColourArg::Blue => "blue",
        }
    }
}

/// The viewers a match streams to as it is played (`record`, `live`).
#[derive(Debug, Default, Args)]
pub struct LiveViewerArgs {
    /// Stream the match to Rerun as it runs (to --save, --connect, --spawn or
    /// --serve; without one, a viewer on PATH or an .rrd next to the log).
    #[arg(long)]
    pub rerun: bool,
    #[command(flatten)]
    pub rerun_target: RerunTarget,
    /// Serve the match live to Foxglove's WebSocket protocol on ADDR
    /// [default: 127.0.0.1:8765; 0.0.0.0:8765 serves every network]: every
    /// channel of the log and the display channels. A slow client loses
    /// messages, counted; the match never waits for it.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = foxglove::DEFAULT_ADDR, value_parser = foxglove::parse_addr)]
    pub foxglove: Option<std::net::SocketAddr>,
}

/// How camera frames are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CameraCodec {
    /// Each frame a JPEG on `/camera/image` (foxglove.CompressedImage), as every log before.
    Jpeg,
    /// An H.264 stream on `/camera/video` (foxglove.CompressedVideo, Annex B), about ten times
    /// smaller; every reader follows it, and `replay --from vision` decodes it
    H264,
}

/// `--camera-codec` and the H.264 encoder's settings.
#[derive(Clone, Copy, Debug, Args)]
pub struct CodecArgs {
    /// How the camera frames are stored in the log [default: h264 for `record`, whose frames the
    /// seed renders again; jpeg for `live` and `import`, whose footage vision is tuned on]. An
    /// option of one codec (--jpeg-quality, --h264-kbit-s, --keyframe-s) chooses it
    #[arg(long, value_enum)]
    pub camera_codec: Option<CameraCodec>,
    /// H.264: the target bit rate, kbit/s (50 to 50000) [default: 500, for 640x480 frames; raise
    /// it for larger or noisier ones]
    #[arg(long, value_name = "KBIT_S")]
    pub h264_kbit_s: Option<u32>,
    /// H.264: a keyframe every this many seconds (0.1 to 2), so a seek or a cut starts cleanly
    /// [default: 2]
    #[arg(long, value_name = "S")]
    pub keyframe_s: Option<f64>,
}

impl CodecArgs {
    /// The codec asked for: `--camera-codec`, else the codec whose own
    /// option was given (`jpeg_given`: `--jpeg-quality`), else the
    /// command's `default`. A codec named beside the other's options is
    /// refused.
    pub fn codec(&self, default: CameraCodec, jpeg_given: bool) -> anyhow::Result<CameraCodec> {
        let h264_given = self.h264_kbit_s.is_some() || self.keyframe_s.is_some();
        match (self.camera_codec, h264_given, jpeg_given) {
            (Some(CameraCodec::Jpeg), true, _) => anyhow::bail!("--h264-kbit-s and --keyframe-s are for --camera-codec h264, not jpeg"),
            (Some(CameraCodec::H264), _, true) => anyhow::bail!("--jpeg-quality is for --camera-codec jpeg, not h264"),
            (None, true, true) => anyhow::bail!("--jpeg-quality and --h264-kbit-s/--keyframe-s name two codecs; choose one with --camera-codec"),
            (Some(codec), _, _) => Ok(codec),
            (None, true, false) => Ok(CameraCodec::H264),
            (None, false, true) => Ok(CameraCodec::Jpeg),
            (None, false, false) => Ok(default),
        }
    }

    /// The encoder settings for frames of `size` at `fps`, when the codec
    /// is H.264 (see [`CodecArgs::codec`]); refused by option when they
    /// make no sense.
    pub fn h264(&self, codec: CameraCodec, fps: f64, size: (u32, u32)) -> anyhow::Result<Option<crate::camera::h264::H264Settings>> {
        if codec != CameraCodec::H264 {
            return Ok(None);
        }
        let default = crate::camera::h264::H264Settings::DEFAULT;
        let kbit_s = self.h264_kbit_s.unwrap_or(default.bitrate_bps / 1000);
        let keyframe_s = self.keyframe_s.unwrap_or(DEFAULT_KEYFRAME_S);
        check_range("--h264-kbit-s", f64::from(kbit_s), 50.0, 50_000.0, "")?;
        check_range("--keyframe-s", keyframe_s, 0.1, 2.0, " s")?;
        if !size.0.is_multiple_of(2) || !size.1.is_multiple_of(2) {
            anyhow::bail!("--camera-codec h264 needs an even width and height, got {}x{}", size.0, size.1);
        }
        Ok(Some(crate::camera::h264::H264Settings {
            bitrate_bps: kbit_s * 1000,
            keyframe_interval: ((keyframe_s * fps).floor() as u32).max(1),
            frame_rate_hz: fps as f32,
        }))
    }
}

/// A keyframe every 2 s: the longest a seek, a cut or a damaged group
/// waits for a clean start.
const DEFAULT_KEYFRAME_S: f64 = 2.0;

/// `--min-free-mb`: a recording stops before its disk is full.
#[derive(Clone, Copy, Debug, Args)]
pub struct DiskArgs {
    /// Stop recording, and finish the log, once the disk it is written to has less than this many
    /// MB free (checked every second of the match; 0 writes until the disk is full)
    #[arg(long, value_name = "MB", default_value_t = output::DEFAULT_MIN_FREE_MB)]
    pub min_free_mb: f64,
}

/// `--field`: the field to measure on, instead of the one each log states.
#[derive(Debug, Default, Args)]
pub struct FieldArg {
    /// The field: `mirosot-5v5`, `mirosot-11v11`, `vss`, or a field file (TOML with [field],
    /// optional [sizes] and [stats]; see src/stats/league.rs). Readers measure on it instead of
    /// the field each log states; import stores it in the log (record and live play on MiroSot
    /// 5v5 only)
    #[arg(long = "field", value_name = "NAME|FILE")]
    pub field: Option<String>,
}

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(Debug, Args)]
pub struct ManArgs {
    /// Write mi20.1 and one mi20-COMMAND.1 per command into this folder
    /// instead of printing mi20.1.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    #[command(flatten)]
    pub force: ForceArg,
}

/// Run one command. Errors carry the context a user needs (file, channel,
/// time); the caller prints them.
/// Refuse `value` of option `name` unless it is a finite number from `lo`
/// to `hi` (NaN and infinity are refused too), naming the option and the
/// range.
pub fn check_range(name: &str, value: f64, lo: f64, hi: f64, unit: &str) -> anyhow::Result<()> {
    if !(value.is_finite() && (lo..=hi).contains(&value)) {
        anyhow::bail!("{name} must be {lo} to {hi}{unit}, got {value}");
    }
    Ok(())
}

/// The strategy `option` names (a built-in or a file), with the warnings
/// its file raises said on standard error: every command that loads a
/// strategy says them, as `mi20 fsm` does.
pub fn strategy(option: &str, name_or_path: &str) -> anyhow::Result<crate::config::StrategySource> {
    use anyhow::Context as _;
    let source = crate::config::StrategySource::resolve(name_or_path).with_context(|| option.to_owned())?;
    for w in source.load()?.warnings {
        eprintln!("warning: {option}: {w}");
    }
    Ok(source)
}

/// The baud rates a serial radio may run at.
pub const BAUD_RANGE: (f64, f64) = (1200.0, 4_000_000.0);

/// The longest run `--duration` takes: a day.
pub const MAX_DURATION_S: f64 = 86_400.0;

/// The signals that end a run the way Ctrl-C does: the robots are halted
/// and the log is finished. SIGHUP is among them, so a dropped ssh session
/// does not leave the robots on their last wheel speeds.
pub const ENDING_SIGNALS: [i32; 3] = [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM, signal_hook::consts::SIGHUP];

/// A log a command reads whole: refused, naming it, when it cannot be
/// read; a warning when its writer was stopped before it finished, when it
/// is damaged outside its messages, or when its run configuration does not
/// read.
pub fn readable(log: &crate::log::LogFile, report: &crate::log::ScanReport) -> anyhow::Result<()> {
    log.require_readable(report)?;
    if let Some(w) = report.unfinished_warning(log.path()) {
        eprintln!("warning: {w}");
    }
    if let Some(w) = crate::config::RunConfig::unreadable_warning(&log.path().display().to_string(), report.metadata.get(crate::log::METADATA_NAME)) {
        eprintln!("warning: {w}");
    }
    Ok(())
}

/// A rewrite (`cut`, `filter`, `recover`) keeps its input's metadata as it
/// is: a run configuration that does not read is said, as every reader
/// says it.
pub fn warn_of_run_config(log: &crate::log::LogFile) {
    let filter = crate::log::Filter::default();
    let mut stream = log.stream(&filter);
    if let Ok(metadata) = stream.leading_metadata()
        && let Some(w) = crate::config::RunConfig::unreadable_warning(&log.path().display().to_string(), metadata.get(crate::log::METADATA_NAME))
    {
        eprintln!("warning: {w}");
    }
}

impl FieldArg {
    /// The field and thresholds `--field` names, read and checked; `None`
    /// when not given.
    pub fn definitions(&self) -> anyhow::Result<Option<crate::stats::files::Definitions>> {
        use crate::stats::league;
        let Some(arg) = &self.field else { return Ok(None) };
        if let Some(known) = league::preset(arg) {
            return Ok(Some(known));
        }
        let text = std::fs::read_to_string(arg)
            .map_err(|e| anyhow::anyhow!("--field {arg}: neither a known field ({}) nor a field file: cannot read: {e}", league::preset_names()))?;
        league::parse_file(arg, &text).map(Some).map_err(anyhow::Error::msg)
    }

    /// The same, named as the user gave it, for a run configuration.
    pub fn choice(&self) -> anyhow::Result<Option<crate::config::FieldChoice>> {
        Ok(self.definitions()?.map(|(geometry, thresholds)| crate::config::FieldChoice {
            origin: format!("--field {}", self.field.as_deref().unwrap_or_default()),
            geometry,
            thresholds,
        }))
    }
}

impl Command {
    /// Commands that read logs or files and print what they find, writing
    /// no log, no socket and no serial port.
    fn reports_only(&self) -> bool {
        matches!(
            self,
            Command::Info(_)
                | Command::Cat(_)
                | Command::Completions(_)
                | Command::Explain(_)
                | Command::Fsm(_)
                | Command::Stats(_)
                | Command::Diff(_)
                | Command::Analyze(_)
                | Command::Tournament(_)
        )
    }
}

/// `mi20 info LOG | head`: when the reader of our output goes away, end
/// quietly as Unix tools do (killed by SIGPIPE, 141 in the shell) instead
/// of printing into the closed pipe. Only for commands that report: a recorder
/// keeps Rust's default (the signal ignored, the write an error), so a
/// viewer that disconnects never costs it the log it is writing.
fn quiet_on_closed_pipe() {
    // SAFETY: setting a signal's disposition to the default before any
    // thread starts; no handler runs.
    let _ = unsafe { nix::sys::signal::signal(nix::sys::signal::Signal::SIGPIPE, nix::sys::signal::SigHandler::SigDfl) };
}

/// The reader of standard output went away (as a command killed by SIGPIPE).
const EXIT_READER_GONE: u8 = 141;

/// Run the command; a closed standard output ends it with 141 (see `say`).
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    if cli.command.reports_only() {
        quiet_on_closed_pipe();
    }
    match run_command(cli) {
        Err(err) if say::is_closed_pipe(&err) => Ok(ExitCode::from(EXIT_READER_GONE)),
        Ok(_) if say::reader_gone() => Ok(ExitCode::from(EXIT_READER_GONE)),
        other => other,
    }
}

fn run_command(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Record(args) => record::run(args),
        Command::Completions(args) => {
            use clap::CommandFactory as _;
            clap_complete::generate(args.shell, &mut Cli::command(), "mi20", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
        Command::Man(args) => man(args),
        Command::Info(args) => info::run(args),
        Command::View(args) => view::run(args),
        Command::Tournament(args) => tournament::run(args),
        Command::Recover(args) => recover::run(args),
        Command::Cut(args) => cut::cut(args),
        Command::Filter(args) => cut::filter(args),
        Command::Cat(args) => cut::cat(args),
        Command::Replay(args) => replay::run(args),
        Command::WhatIf(args) => whatif::run(args),
        Command::Play(args) => foxglove::play(args),
        Command::Radio(args) => radio::run(args),
        Command::Explain(args) => explain::run(args),
        Command::Fsm(args) => fsm::run(args),
        Command::Vision(args) => vision::run(args),
        Command::Calibrate(CalibrateCommand::DeadTime(args)) => calibrate::dead_time(args),
        Command::Calibrate(CalibrateCommand::Colours(args)) => calibrate::colours(args),
        Command::Calibrate(CalibrateCommand::Field(args)) => calibrate::field(args),
        Command::Calibrate(CalibrateCommand::World(args)) => calibrate_world::run(args),
        Command::Import(ImportCommand::Video(args)) => import::video(args),
        Command::Export(ExportCommand::Video(args)) => export::video(args),
        Command::Live(args) => live::run(args),
        Command::Stats(args) => stats::run(args),
        Command::Report(args) => report::run(args),
        Command::Diff(args) => diff::run(args),
        Command::Analyze(args) => analyze::run(args),
    }
}

/// `mi20 man`: the man page of mi20 (with the exit status), and with
/// `--dir` one page per command.
fn man(args: ManArgs) -> anyhow::Result<ExitCode> {
    use clap::CommandFactory as _;
    let cmd = Cli::command();
    let render = |cmd: clap::Command| -> anyhow::Result<Vec<u8>> {
        let mut page = Vec::new();
        clap_mangen::Man::new(cmd).render(&mut page)?;
        Ok(page)
    };
    let Some(dir) = args.dir else {
        std::io::Write::write_all(&mut std::io::stdout(), &render(cmd)?)?;
        return Ok(ExitCode::SUCCESS);
    };
    std::fs::create_dir_all(&dir).map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", dir.display()))?;
    let mut pages = vec![("mi20".to_owned(), cmd.clone())];
    for sub in cmd.get_subcommands() {
        let name = format!("mi20-{}", sub.get_name());
        let bin = format!("mi20 {}", sub.get_name());
        pages.push((name.clone(), sub.clone().display_name(name).bin_name(bin).version(env!("CARGO_PKG_VERSION"))));
    }
    for (name, page) in pages {
        let path = dir.join(format!("{name}.1"));
        let text = render(page)?;
        output::write_file(&path, &[], args.force, |partial| std::fs::write(partial, &text).map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", partial.display())))?;
    }
    say!("written:  {} pages to {}", cmd.get_subcommands().count() + 1, dir.display());
    Ok(ExitCode::SUCCESS)
}
