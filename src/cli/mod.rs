//! The command line: clap types only. Each subcommand's `run` lives in its
//! own file. This layer is the edge: it opens files, handles signals, reads
//! the wall clock where a command needs it, and prints.

#[macro_use]
mod say;
mod calibrate;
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

use std::path::PathBuf;

use output::ForceArg;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use crate::config::{EstimatorKind, MotionKind, VisionKind};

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

#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The log to play.
    pub log: PathBuf,
    /// Where to serve it.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_value = foxglove::DEFAULT_ADDR, default_missing_value = foxglove::DEFAULT_ADDR, value_parser = foxglove::parse_addr)]
    pub foxglove: std::net::SocketAddr,
    /// Play this many times faster than the match ran.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// First second of match time to play.
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
}

#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// The camera channel as a video (or a drawn top view when the log has
    /// no images), at the log's frame rate, optionally with what vision saw.
    #[command(after_help = "Examples:\n  mi20 export video logs/demo-seed7.mcap -o demo.mp4 --overlay\n  mi20 export video logs/headless.mcap -o top.avi")]
    Video(VideoArgs),
}

#[derive(Debug, Args)]
pub struct VideoArgs {
    /// The log to show.
    pub log: PathBuf,
    /// Draw vision's snapshot over each frame: our robots with id and
    /// heading, the opponents, the ball, and the match time.
    #[arg(long)]
    pub overlay: bool,
    /// The video to write: .mp4 (MPEG-4 part 2) or .avi (Motion JPEG).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The first log, or a replay output holding both runs.
    pub a: PathBuf,
    /// The second log.
    pub b: Option<PathBuf>,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    pub json: bool,
}

/// Output formats of `mi20 fsm`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DrawFormatArg {
    Dot,
    Mermaid,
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

/// Output formats of `mi20 stats`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StatsFormat {
    Table,
    Csv,
    Json,
    Parquet,
}

#[derive(Debug, Args)]
pub struct StatsArgs {
    /// One or more logs.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// How to print the statistics: a table, CSV, JSON, or Parquet (with -o).
    #[arg(long, value_enum, default_value = "table")]
    pub format: StatsFormat,
    /// Write to this file instead of standard output (required for parquet).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Also write the event tables (matches, shots, goals, stuck, decisions,
    /// possession_changes) and the per-frame table (frames) as Parquet
    /// files into this directory.
    #[arg(long)]
    pub export: Option<PathBuf>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}

/// A log a command reads whole: refused, naming it, when it cannot be
/// read; a warning when its writer was stopped before it finished.
fn readable(log: &crate::log::LogFile, report: &crate::log::ScanReport) -> anyhow::Result<()> {
    log.require_readable(report)?;
    if let Some(w) = report.unfinished_warning(log.path()) {
        eprintln!("warning: {w}");
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// One log (a match) or several (a tournament).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// The HTML page to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The page's title [default: the log's name, or the number of matches].
    #[arg(long)]
    pub title: Option<String>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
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
pub struct AnalyzeArgs {
    /// Logs, then the SQL file (the last argument ending in .sql).
    #[arg(required = true, num_args = 2..)]
    pub inputs: Vec<PathBuf>,
    /// How to print the result: a table, CSV, JSON, or Parquet (with -o).
    #[arg(long, value_enum, default_value = "table")]
    pub format: StatsFormat,
    /// Write to this file instead of standard output (required for parquet).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct LiveArgs {
    /// Camera device number, stream URL, video file or directory of pictures.
    #[arg(long)]
    pub camera: String,
    /// Serial port of the radio transmitter.
    #[arg(long)]
    pub serial: String,
    /// The serial port's speed, bits a second.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Our strategy: a built-in name or a TOML file.
    #[arg(long, default_value = "one-three-rotational")]
    pub strategy: String,
    /// Vision calibration (colours, field corners, our colour).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Estimator configuration, as `mi20 calibrate dead-time --write-config` writes it.
    #[arg(long)]
    pub estimator_config: Option<PathBuf>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output log [default: logs/live-<date>-<time>.mcap].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Stream the match to Rerun as it runs (see `mi20 record --rerun`).
    #[arg(long)]
    pub rerun: bool,
    #[command(flatten)]
    pub rerun_target: RerunTarget,
    /// Serve the match live to Foxglove (see `mi20 record --foxglove`).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = foxglove::DEFAULT_ADDR, value_parser = foxglove::parse_addr)]
    pub foxglove: Option<std::net::SocketAddr>,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Subcommand)]
pub enum ImportCommand {
    /// A video file, a stream URL, a camera device number or a directory of pictures.
    #[command(after_help = "Examples:\n  mi20 import video match.mp4 -o logs/match.mcap\n  mi20 import video frames/ --fps 33 --calibration hall.toml -o logs/hall.mcap\n  mi20 replay logs/match.mcap --from vision -o replayed.mcap")]
    Video(ImportVideoArgs),
}

#[derive(Debug, Args)]
pub struct ImportVideoArgs {
    /// The footage.
    pub source: String,
    /// Vision calibration to store with the log, for replays through vision.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Frame rate when the source does not declare one (pictures) [default: 33.33].
    #[arg(long)]
    pub fps: Option<f64>,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<u64>,
    /// When the footage began, as RFC 3339 (2026-12-16T15:13:47Z or with an offset) [default: from
    /// the files' modification times, else now]. The log holds UTC times from it.
    #[arg(long, value_name = "TIME")]
    pub start: Option<String>,
    #[command(flatten)]
    pub field: FieldArg,
    /// The log to write.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Estimate the dead time from the control history and the speeds vision observed.
    #[command(after_help = "Examples:\n  mi20 calibrate dead-time logs/match.mcap\n  mi20 calibrate dead-time logs/match.mcap --json --write-config estimator.toml --chart lag.png")]
    DeadTime(DeadTimeArgs),
    /// Write a vision calibration from pixels sampled on pictures of the hall.
    #[command(after_help = "Examples:\n  mi20 calibrate colours hall.png --sample ball=312,240 --sample yellow=100,80,3 --sample blue=400,90 \\\n      --sample green=108,74,2 --sample pink=95,70,2 -o hall.toml\n  mi20 calibrate colours a.png b.png --sample ball=10,20@1 ... -o hall.toml\n  mi20 calibrate colours hall.png --mask hall-labels.png -o hall.toml --preview classes.png")]
    Colours(ColoursArgs),
    /// Find the field in pictures from its white walls (or take its corners
    /// as pixels) and write the [field] section of a vision file, with a
    /// check picture of the fitted outline.
    #[command(after_help = "Examples:\n  mi20 calibrate field hall.png -o field.toml --check fitted.png\n  \
        mi20 calibrate field a.png b.png c.png --camera-height-mm 2500 --base team.toml -o team-field.toml\n  \
        mi20 calibrate field hall.png --corners 47,17,593,17,593,463,47,463 -o field.toml")]
    Field(FieldArgs),
}

#[derive(Debug, Args)]
pub struct FieldArgs {
    /// Pictures of the whole field from the camera as it will play; with
    /// several, each corner is the median of what each picture gives. A
    /// picture whose walls are not found, whose field covers less than a
    /// third of it, or whose walls do not fit straight lines (2.5 px RMS at
    /// 640 px wide) is skipped with a warning.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// The field corners as pixels instead, TLX,TLY,TRX,TRY,BRX,BRY,BLX,BLY:
    /// top left, top right, bottom right, bottom left (our goal on the
    /// left), where the walls' inner edges would meet without the corner
    /// triangles.
    #[arg(long, value_name = "PIXELS")]
    pub corners: Option<String>,
    /// The camera's height above the floor, mm, for the parallax correction
    /// of robot tops and the ball.
    #[arg(long)]
    pub camera_height_mm: Option<f64>,
    /// Fit the lens as well: the radial distortion k1 that makes the walls
    /// straightest (focal length the image width, centred).
    #[arg(long)]
    pub fit_lens: bool,
    /// A vision file to start from: its other sections are kept (its
    /// comments are not), its [field] replaced.
    #[arg(long, value_name = "VISION.toml")]
    pub base: Option<PathBuf>,
    /// Write each picture the field was found in with the fitted field
    /// drawn over it: OUT.png for one picture, OUT-PICTURE.png (the
    /// picture's own name added) for several.
    #[arg(long, value_name = "OUT.png")]
    pub check: Option<PathBuf>,
    /// The vision file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct ColoursArgs {
    /// Pictures of the field under the hall's light.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// CLASS=X,Y[,RADIUS][@IMAGE]: pixels of a colour class (ball, yellow,
    /// blue, green, pink, or any class your robot tops name) around X,Y
    /// within RADIUS (default 2, at most 20) on picture IMAGE (0-based,
    /// default 0). Each picture's samples of a class make one HSV box.
    #[arg(long = "sample")]
    pub samples: Vec<String>,
    /// A label picture the size of the first picture whose grey values mark
    /// the classes: 1 ball, 2 yellow, 3 blue, 4 green, 5 pink, 0 unlabelled.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Our team colour, written to the calibration.
    #[arg(long, value_enum, default_value = "yellow")]
    pub our_colour: TeamColourArg,
    /// Write the first picture with each class's pixels painted over it.
    #[arg(long, value_name = "OUT.png")]
    pub preview: Option<PathBuf>,
    /// No class may cover more than this percentage of the field in any
    /// picture: a box that takes in the floor is narrowed (its saturation
    /// and value floors raised while it keeps 95 % of its samples), and a
    /// warning says so when that is not enough.
    #[arg(long, default_value_t = 1.0, value_name = "PERCENT")]
    pub warn_share: f64,
    /// A vision file whose [field] says where the field is in these
    /// pictures, so coverage is measured over your field [default: the
    /// --base file's, else the synthetic camera's framing].
    #[arg(long, value_name = "VISION.toml")]
    pub field: Option<PathBuf>,
    /// A vision file to start from: its other sections are kept (its
    /// comments are not), its [colours] and our_colour replaced.
    #[arg(long, value_name = "VISION.toml")]
    pub base: Option<PathBuf>,
    /// The calibration file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct DeadTimeArgs {
    /// A log with /motion/velocities (the control history) and /vision/snapshot.
    pub log: PathBuf,
    /// Print one JSON object instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Longest lag to search, ms.
    #[arg(long, default_value_t = 400.0)]
    pub max_lag_ms: f64,
    /// Write the estimate as `[estimator] dead_time_ms = ...` to this TOML file.
    #[arg(long)]
    pub write_config: Option<PathBuf>,
    /// Save a chart of commanded (shifted by the estimate) against observed speed.
    #[arg(long)]
    pub chart: Option<PathBuf>,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct VisionArgs {
    /// The picture (PNG, JPEG, anything OpenCV reads).
    pub image: PathBuf,
    /// Vision calibration (colours, field corners, our colour) [default: the synthetic camera's].
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Print one JSON object (with vision's health) instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Write the picture with what vision found drawn on it.
    #[arg(long)]
    pub debug_image: Option<PathBuf>,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct ExplainArgs {
    /// The recorded log.
    pub log: PathBuf,
    /// Robot id (0 to 4).
    #[arg(long)]
    pub robot: u32,
    /// Log time in seconds; the last decision at or before it is explained.
    #[arg(long)]
    pub at: f64,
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

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Match length in seconds of log time (at most 3600: an hour's
    /// recording is some 4.5 GB with images).
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Seed of every random choice in the match.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Output file [default: logs/match-<date>-<time>-seed<N>.mcap].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Estimator implementation.
    #[arg(long, value_enum, default_value_t = EstimatorKind::Smith)]
    pub estimator: EstimatorKind,
    /// Estimator configuration (TOML with an [estimator] table, as
    /// `mi20 calibrate dead-time --write-config` writes it).
    #[arg(long)]
    pub estimator_config: Option<PathBuf>,
    /// Our strategy: a built-in name or a TOML file.
    #[arg(long, default_value = "one-three-rotational")]
    pub home: String,
    /// The opponent's strategy: a built-in name or a TOML file (physics world).
    #[arg(long, default_value = "ball-chaser")]
    pub away: String,
    /// World: `physics` (rapier2d field, referee, opponent strategy) or
    /// `kinematic` (the small scripted world, opponents ignore --away).
    #[arg(long, value_enum, default_value = "physics")]
    pub world: crate::config::SimWorldKind,
    /// Length of a half, s (at most 3600); the match ends after two.
    #[arg(long, default_value_t = 300.0)]
    pub half_s: f64,
    /// Dead time between a radio command and its effect on the robots, ms;
    /// the estimator and the stuck detector assume the same [default: the
    /// --estimator-config file's dead_time_ms, else 99].
    #[arg(long)]
    pub dead_time_ms: Option<f64>,
    /// Vision: `pixels` reads the rendered camera images with OpenCV;
    /// `truth` takes the simulator's ground truth (recorded as such).
    #[arg(long, value_enum, default_value_t = VisionKind::Pixels)]
    pub vision: VisionKind,
    /// Write no camera images (implies --vision truth), so long batch runs stay small.
    #[arg(long)]
    pub no_images: bool,
    /// Vision file (colours, our colour, both teams' robot tops), stored in
    /// the log: the synthetic camera paints the tops it describes and vision
    /// reads them [default: mi20's own robots].
    #[arg(long, value_name = "F")]
    pub calibration: Option<PathBuf>,
    /// Camera resolution, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480")]
    pub resolution: String,
    /// Camera frame rate; every stage runs once per frame.
    #[arg(long, default_value_t = 1e9 / crate::field::FRAME_PERIOD_NS as f64)]
    pub camera_fps: f64,
    /// Camera latency, ms: each image shows the world this long ago.
    #[arg(long, default_value_t = 0.0)]
    pub camera_latency_ms: f64,
    /// Exposure time for motion blur, ms (0 = sharp).
    #[arg(long, default_value_t = 0.0)]
    pub motion_blur_ms: f64,
    /// Camera height above the field, mm: robot tops and the ball show
    /// parallax, which vision is given to correct (0 = none).
    #[arg(long, default_value_t = 0.0)]
    pub camera_height_mm: f64,
    /// Radial lens distortion k1 (0 = perfect lens; -0.1 is a typical barrel).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub lens_k1: f64,
    /// Sensor noise, standard deviation in grey levels.
    #[arg(long, default_value_t = 4.0)]
    pub noise: f64,
    /// JPEG quality of the recorded images, 1-100.
    #[arg(long, default_value_t = 80)]
    pub jpeg_quality: i32,
    /// Pace the match to the wall clock instead of running as fast as possible.
    #[arg(long)]
    pub realtime: bool,
    #[command(flatten)]
    pub field: FieldArg,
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
    /// Fault injection for crash tests: kill this process with SIGKILL right
    /// after the frame at this log time (seconds) is written.
    #[arg(long, hide = true)]
    pub crash_at_s: Option<f64>,
    #[command(flatten)]
    pub force: ForceArg,
}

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

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The recorded log.
    pub log: PathBuf,
    #[command(flatten)]
    pub target: RerunTarget,
    /// First second of log time to show.
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// Last second of log time to show.
    #[arg(long, value_name = "T")]
    pub to: Option<f64>,
    /// Show only this robot's plots, targets and decisions.
    #[arg(long, value_name = "N")]
    pub robot: Option<u32>,
    #[command(flatten)]
    pub field: FieldArg,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct TournamentArgs {
    /// Our strategy (built-in name or TOML file).
    #[arg(long, required_unless_present = "merge")]
    pub home: Option<String>,
    /// The opponent's strategy.
    #[arg(long, required_unless_present = "merge")]
    pub away: Option<String>,
    /// Matches to play, with seeds first-seed, first-seed + 1, ... (2 to
    /// 100000; shard a bigger study).
    #[arg(long, default_value_t = 10)]
    pub matches: u64,
    /// Length of each match, s (1 to 3600).
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Matches played at once (1 to 256).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Seed of the first match.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Play only shard K of N (0-based: 0/4 to 3/4): the matches i with
    /// i % N = K.
    #[arg(long, conflicts_with_all = ["shard_from_env", "merge"])]
    pub shard: Option<String>,
    /// Take the shard from a scheduler: a Slurm job array
    /// (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or a Kubernetes Indexed
    /// Job (JOB_COMPLETION_INDEX, with --shard-count).
    #[arg(long, conflicts_with = "merge")]
    pub shard_from_env: bool,
    /// The number of shards, where the environment does not say
    /// (a Kubernetes Indexed Job's completions).
    #[arg(long)]
    pub shard_count: Option<u64>,
    /// Write the per-match rows as Parquet into this folder
    /// (shard-K-of-N.parquet, or matches.parquet for a whole tournament).
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Summarise the Parquet shards in this folder instead of playing.
    #[arg(long)]
    pub merge: Option<PathBuf>,
    /// Print one JSON object instead of the table and verdicts.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub force: output::ForceArg,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The MCAP log.
    pub file: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged or unfinished log.
    pub input: PathBuf,
    /// Where to write the recovered log.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct CutArgs {
    /// The log to cut.
    pub input: PathBuf,
    /// First match time to keep, s from the match start (as `mi20 info` and `view --from` count).
    #[arg(long, default_value_t = 0.0)]
    pub from: f64,
    /// Last match time to keep, s [default: the end].
    #[arg(long)]
    pub to: Option<f64>,
    /// Where to write the cut log.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
}

#[derive(Debug, Args)]
pub struct FilterArgs {
    /// The log to filter.
    pub input: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// Where to write the filtered log.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub force: ForceArg,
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

/// Which channels a log tool takes (`filter`, `cat`).
#[derive(Debug, Args)]
pub struct ChannelArgs {
    /// Only this channel (repeat for more; a trailing `*` matches a prefix, as in `/camera/*`).
    #[arg(long)]
    pub topic: Vec<String>,
    /// Not this channel (repeat for more; a trailing `*` matches a prefix).
    #[arg(long)]
    pub exclude: Vec<String>,
}

#[derive(Debug, Args)]
pub struct CatArgs {
    /// The log to print.
    pub input: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// One JSON object a line: topic, log time from the match start (ns),
    /// schema and the decoded message.
    #[arg(long)]
    pub json: bool,
}

/// The slots a replay can start from: `Slot::REPLAYABLE`, as the command
/// line offers them (so `--help` and the completions offer nothing replay
/// refuses).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReplayFrom {
    Vision,
    Estimator,
    Strategy,
    Motion,
}

impl ReplayFrom {
    pub fn slot(self) -> crate::pipeline::Slot {
        use crate::pipeline::Slot;
        match self {
            ReplayFrom::Vision => Slot::Vision,
            ReplayFrom::Estimator => Slot::Estimator,
            ReplayFrom::Strategy => Slot::Strategy,
            ReplayFrom::Motion => Slot::Motion,
        }
    }
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recorded log.
    pub log: PathBuf,
    /// First slot to recompute (the world stays as recorded, and the radio
    /// only encodes what motion decided).
    #[arg(long, value_enum)]
    pub from: ReplayFrom,
    /// Estimator implementation to run instead of the recorded one.
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorKind>,
    /// Strategy to run instead of the recorded one: a built-in name or a TOML file.
    #[arg(long)]
    pub strategy: Option<String>,
    /// Collision avoidance for motion: none, local-field, global-field,
    /// single-obstacle, astar or hybrid.
    #[arg(long)]
    pub avoidance: Option<String>,
    /// Motion implementation to run instead of the recorded one.
    #[arg(long, value_enum)]
    pub motion: Option<MotionKind>,
    /// Vision calibration (TOML, as `mi20 calibrate colours` writes it) to
    /// run vision with; needs --from vision.
    #[arg(long)]
    pub vision_calibration: Option<PathBuf>,
    /// Output log: the original channels plus the recomputed ones under /replay.
    #[arg(short, long, required_unless_present = "dry_run")]
    pub output: Option<PathBuf>,
    /// Print which slots are recorded and which implementation runs each one.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub force: ForceArg,
}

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
        Command::Play(args) => foxglove::play(args),
        Command::Radio(args) => radio::run(args),
        Command::Explain(args) => explain::run(args),
        Command::Fsm(args) => fsm::run(args),
        Command::Vision(args) => vision::run(args),
        Command::Calibrate(CalibrateCommand::DeadTime(args)) => calibrate::dead_time(args),
        Command::Calibrate(CalibrateCommand::Colours(args)) => calibrate::colours(args),
        Command::Calibrate(CalibrateCommand::Field(args)) => calibrate::field(args),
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
