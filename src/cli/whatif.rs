//! `mi20 whatif`: fork a logged moment into the simulator and play it on in
//! closed loop with a changed team, beside the recorded team on the same
//! seeds (see [`crate::whatif`]).
//!
//! The record is a folder: one log per fork (`fork-seed<N>-changed.mcap`,
//! `fork-seed<N>-recorded.mcap`), each a simulated match of its own with
//! its run configuration and the fork it came from in its metadata, so
//! `stats`, `view`, `report` and `replay` read every fork as they read any
//! match; `whatif.json` indexes them with the answer; `whatif.rrd` draws
//! every fork's ball as a ghost trajectory over the recorded match, from
//! the fork on. One log per fork rather than one log of many channels:
//! every reader already understands a match log, and a fork's log is the
//! same whether one or forty were played.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;

use super::args_prelude::*;
use super::sink::LogSink;
use crate::config::{RunConfig, StrategySource};
use crate::log::{Filter, LogFile, LogWriter, WriterOptions, METADATA_NAME};
use crate::pipeline::registry;
use crate::whatif::{answer, fork_run, play, play_from_kickoff, read_fork, Answer, Changes, Fork, Outcome, Until};

#[derive(Debug, Args)]
pub struct WhatIfArgs {
    /// The recorded log.
    pub log: PathBuf,
    /// Match time to fork at, s from the match start (as `info` and `view` count).
    #[arg(long)]
    pub at: f64,
    /// Seconds to play from the fork [default: until the next stoppage (a
    /// goal, a free ball, the end of a half), at most 10 s].
    #[arg(long = "for", value_name = "S")]
    pub for_s: Option<f64>,
    /// Our strategy in the changed forks: a built-in name or a TOML file.
    #[arg(long)]
    pub home: Option<String>,
    /// The opponent's strategy in the changed forks. For footage, whose
    /// opponent's strategy nobody logged, the opponent of every fork
    /// [default there: ball-chaser].
    #[arg(long)]
    pub away: Option<String>,
    /// Our estimator in the changed forks.
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorKind>,
    /// Our motion in the changed forks.
    #[arg(long, value_enum)]
    pub motion: Option<MotionKind>,
    /// Vision in every fork [default: the log's; pixels of the synthetic
    /// camera for footage].
    #[arg(long, value_enum)]
    pub vision: Option<VisionKind>,
    /// The strategy the recorded team played, for a log that states no run
    /// configuration (another program wrote it).
    #[arg(long)]
    pub baseline: Option<String>,
    /// Start every fork from the state exactly as logged: the seeds then
    /// vary only the simulator's noise (the camera's, the referee's).
    #[arg(long)]
    pub exact: bool,
    /// Re-run the logged match from kick-off with its own run configuration
    /// to the fork, and fork from the state it reaches there: exactly the
    /// match's, the physics engine's contacts and both teams' internals
    /// included (a log of our simulator's; costs the match up to --at).
    /// The start is not perturbed: the seeds vary only the simulator's
    /// noise, and the log's own seed plays the log on.
    #[arg(long, conflicts_with = "exact")]
    pub from_kickoff: bool,
    /// Pairs of forks (a changed and a recorded one per seed).
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// The first seed; the pairs take seeds first .. first + seeds - 1.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Forks played at a time.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// A folder for the forks' logs, `whatif.json` and `whatif.rrd`.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub force: ForceArg,
}

/// The longest fork, s.
const MAX_FOR_S: f64 = 600.0;
/// A fork that waits for a stoppage ends after this long.
const STOPPAGE_WITHIN_S: f64 = 10.0;

/// What the record of a what-if holds, as `whatif.json` writes it.
#[derive(serde::Serialize)]
struct Record<'a> {
    log: String,
    at_s: f64,
    start_from: crate::whatif::StartFrom,
    spread: crate::sim::fork::Spread,
    placed: Vec<String>,
    changes: Vec<String>,
    /// How closely the recorded forks follow the logged ball over the
    /// first second (median of the forks' mean distances), mm.
    fidelity_mm: Option<f64>,
    /// The same for our robots (over the robots the log tracks), mm.
    robots_fidelity_mm: Option<f64>,
    answer: &'a Answer,
    forks: Vec<ForkEntry<'a>>,
}

#[derive(serde::Serialize)]
struct ForkEntry<'a> {
    log: Option<String>,
    #[serde(flatten)]
    outcome: &'a Outcome,
}

pub fn run(args: WhatIfArgs) -> anyhow::Result<ExitCode> {
    check(&args)?;
    let origin = args.log.display().to_string();
    let log = LogFile::open(&args.log)?;
    let meta = log.summary_metadata().or_else(|| leading_metadata(&log).ok()).unwrap_or_default();
    let meta = meta.get(METADATA_NAME).cloned().unwrap_or_default();
    let recorded = recorded_run(&args, &origin, &meta)?;
    let at_ns = (args.at * 1e9).round() as u64;
    let filter = crate::whatif::fork_filter(at_ns);
    // Streamed, not gathered: the fork keeps the last seconds' frames only.
    let mut damaged = None;
    let messages = log.stream(&filter).map_while(|m| m.map_err(|e| damaged = Some(e)).ok());
    let fork = read_fork(&origin, messages, at_ns, &recorded);
    if let Some(e) = damaged {
        return Err(anyhow::Error::new(e).context(format!("{origin}: reading the match up to {:.2} s", args.at)));
    }
    let fork = fork?;
    // The fork is at the frame its state is of.
    let at_ns = fork.state.time_ns;
    let footage = recorded.world.physics().is_none();
    let (changes, fallback_away) = changes(&args, footage)?;
    let described = describe(&changes, footage, &fallback_away);
    if args.from_kickoff && (fork.from != crate::whatif::StartFrom::Truth || footage) {
        anyhow::bail!("{origin}: --from-kickoff re-runs a match of our simulator from its run configuration, and this log is not one (no /sim/truth at the fork, or no simulated world)");
    }
    if !changes.any() {
        anyhow::bail!("name what changes in the changed forks: --home, --away, --estimator or --motion (the recorded team plays in the others)");
    }
    let until = until(&args, &recorded);
    if let Some(dir) = &args.output {
        prepare(dir, &args)?;
    }
    let jobs: Vec<(u64, bool)> = (args.first_seed..args.first_seed + args.seeds).flat_map(|s| [(s, true), (s, false)]).collect();
    let common = Common {
        registry: registry(),
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        origin: origin.clone(),
        at_s: at_ns as f64 * 1e-9,
        until,
        from_kickoff: args.from_kickoff.then(|| (recorded.clone(), fork.clone())),
    };
    let played = crate::stats::files::in_parallel(&jobs, args.jobs, |&(seed, changed)| {
        let run = fork_run(&recorded, &changes, changed, seed, &fallback_away);
        let state = if args.exact || args.from_kickoff { fork.state.clone() } else { fork.state.perturbed(&fork.spread, seed) };
        let path = args.output.as_ref().map(|dir| dir.join(fork_name(seed, changed)));
        play_one(&common, &run, &state, path.as_deref(), changed)
            .with_context(|| format!("the {} fork of seed {seed}", if changed { "changed" } else { "recorded" }))
    });
    let outcomes = played.into_iter().collect::<anyhow::Result<Vec<Outcome>>>()?;
    let answer = answer(at_ns, &outcomes);
    let period_ns = recorded.timing.frame_period_ns.max(1);
    let second = (1e9 / period_ns as f64).round() as usize;
    let logged = super::whatif_rrd::recorded_path(&log, at_ns + 1, at_ns + (second as u64 + 1) * period_ns)?;
    let fidelity = crate::whatif::fidelity(&logged, &outcomes, second);
    if let Some(dir) = &args.output {
        write_record(dir, &args, &fork, &described, fidelity, &answer, &outcomes)?;
        super::whatif_rrd::write(&dir.join("whatif.rrd"), &log, &fork, at_ns, &outcomes, dir, args.force)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&answer)?);
    } else {
        print_table(&origin, &fork, &described, &answer);
        if let Some(f) = fidelity.ball_mm {
            let robots = fidelity.robots_mm.map_or(String::new(), |r| format!(", our robots within {r:.0} mm"));
            say!("the recorded forks follow the log over the first second: the ball within {f:.0} mm{robots} (median of each fork's mean distance)");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn check(args: &WhatIfArgs) -> anyhow::Result<()> {
    super::check_range("--at", args.at, 0.0, 1e6, " s")?;
    if let Some(s) = args.for_s {
        super::check_range("--for", s, 0.03, MAX_FOR_S, " s")?;
    }
    if !(1..=1000).contains(&args.seeds) {
        anyhow::bail!("--seeds must be 1 to 1000, got {}", args.seeds);
    }
    if !(1..=256).contains(&args.jobs) {
        anyhow::bail!("--jobs must be 1 to 256, got {}", args.jobs);
    }
    Ok(())
}

fn leading_metadata(log: &LogFile) -> anyhow::Result<std::collections::BTreeMap<String, std::collections::BTreeMap<String, String>>> {
    let filter = Filter::topics(&[]);
    let mut stream = log.stream(&filter);
    Ok(stream.leading_metadata()?.clone())
}

/// The run the log states, or for a log without one, a run of footage
/// with the `--baseline` strategy.
fn recorded_run(args: &WhatIfArgs, origin: &str, meta: &std::collections::BTreeMap<String, String>) -> anyhow::Result<RunConfig> {
    if meta.contains_key(crate::config::METADATA_KEY) || meta.contains_key("pipeline") {
        return Ok(RunConfig::from_metadata(origin, meta)?);
    }
    let Some(baseline) = &args.baseline else {
        anyhow::bail!(
            "{origin}: states no run configuration (another program wrote it), so the strategy its team played is unknown; \
             name it with --baseline STRATEGY"
        );
    };
    let home = super::strategy("--baseline", baseline)?;
    Ok(RunConfig::footage(origin, crate::config::Timing::default(), home))
}

/// The changes the options name, and the opponent of footage.
fn changes(args: &WhatIfArgs, footage: bool) -> anyhow::Result<(Changes, StrategySource)> {
    let away = args.away.as_deref().map(|a| super::strategy("--away", a)).transpose()?;
    let fallback = match (&away, footage) {
        (Some(a), true) => a.clone(),
        _ => StrategySource::builtin("ball-chaser"),
    };
    let changes = Changes {
        home: args.home.as_deref().map(|h| super::strategy("--home", h)).transpose()?,
        away: if footage { None } else { away },
        estimator: args.estimator,
        motion: args.motion,
        vision: args.vision,
    };
    Ok((changes, fallback))
}

fn describe(changes: &Changes, footage: bool, fallback_away: &StrategySource) -> Vec<String> {
    let mut words = Vec::new();
    if let Some(h) = &changes.home {
        words.push(format!("home strategy -> {} ({})", h.name, h.origin));
    }
    if let Some(a) = &changes.away {
        words.push(format!("away strategy -> {} ({})", a.name, a.origin));
    }
    if let Some(e) = changes.estimator {
        words.push(format!("estimator -> {e}"));
    }
    if let Some(m) = changes.motion {
        words.push(format!("motion -> {m}"));
    }
    if footage {
        words.push(format!("the opponent (not in the log) plays {} in every fork", fallback_away.name));
    }
    words
}

fn until(args: &WhatIfArgs, run: &RunConfig) -> Until {
    let period_s = run.timing.frame_period_ns.max(1) as f64 * 1e-9;
    match args.for_s {
        Some(s) => Until::Frames((s / period_s).round().max(1.0) as u64),
        None => Until::Stoppage { frames: (STOPPAGE_WITHIN_S / period_s).round() as u64 },
    }
}

fn fork_name(seed: u64, changed: bool) -> String {
    format!("fork-seed{seed}-{}.mcap", if changed { "changed" } else { "recorded" })
}

/// Refuse now an output that could not be written, before any fork plays.
fn prepare(dir: &Path, args: &WhatIfArgs) -> anyhow::Result<()> {
    if dir.is_file() {
        anyhow::bail!("{}: is a file; -o names a folder for the forks", dir.display());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut names = vec!["whatif.json".to_owned(), "whatif.rrd".to_owned()];
    names.extend((args.first_seed..args.first_seed + args.seeds).flat_map(|s| [fork_name(s, true), fork_name(s, false)]));
    for name in names {
        super::output::Output::check(&dir.join(name), &[&args.log], args.force)?;
    }
    Ok(())
}

/// What every fork of one what-if shares.
struct Common {
    registry: crate::pipeline::Registry,
    command_line: String,
    origin: String,
    at_s: f64,
    until: Until,
    /// With `--from-kickoff`: the log's run and the fork, which the re-run
    /// must reach.
    from_kickoff: Option<(RunConfig, Fork)>,
}

/// Play one fork into `sink`, as the options say.
fn play_into(common: &Common, run: &RunConfig, state: &crate::sim::fork::ForkState, sink: &mut dyn crate::runtime::Sink) -> anyhow::Result<Outcome> {
    Ok(match &common.from_kickoff {
        Some((logged, fork)) => play_from_kickoff(&common.registry, logged, fork, run, common.until, sink)?,
        None => play(&common.registry, run, state, common.until, sink)?,
    })
}

/// Play one fork, into its log at `path` when there is one.
fn play_one(common: &Common, run: &RunConfig, state: &crate::sim::fork::ForkState, path: Option<&Path>, changed: bool) -> anyhow::Result<Outcome> {
    let Common { command_line, origin, at_s, .. } = common;
    let mut outcome = match path {
        None => play_into(common, run, state, &mut crate::pipeline::Discard)?,
        Some(path) => {
            let meta = crate::pipeline::recording_meta(run, command_line, "whatif")
                .with("whatif_of", origin.as_str())
                .with("whatif_at_s", format!("{at_s:.3}"))
                .with("whatif_side", if changed { "changed" } else { "recorded" });
            // `prepare` has checked every fork's name against the inputs and
            // `--force` before any fork played.
            let out = super::output::Output::recording(path, &[], super::output::ForceArg { force: true })?;
            let writer = LogWriter::create(out.partial(), &meta, WriterOptions::default())?;
            let mut sink = LogSink::new(writer, crate::pipeline::camera_mapping(run), run.field);
            let quality = run.world.physics().map_or(80, |(p, _)| p.jpeg_quality);
            let h264 = run.world.h264().map(crate::camera::h264::H264Encoder::new).transpose()?;
            let outcome = play_into(common, run, state, &mut ForkFrames { inner: &mut sink, quality, h264 })?;
            sink.finish()?;
            out.commit()?;
            outcome
        }
    };
    outcome.changed = changed;
    Ok(outcome)
}

/// Writes the raw frames a fork's vision read (`CameraConfig::raw_frames`)
/// into its log as a recording of its run holds them: an H.264 stream of
/// its own (a keyframe first) when the run's camera encodes H.264, else
/// JPEG at the run's quality.
struct ForkFrames<'a> {
    inner: &'a mut dyn crate::runtime::Sink,
    quality: i32,
    h264: Option<crate::camera::h264::H264Encoder>,
}

impl crate::runtime::Sink for ForkFrames<'_> {
    fn emit(&mut self, prefix: &str, log_time_ns: u64, msg: &crate::msg::Msg) -> Result<(), crate::runtime::SinkError> {
        let crate::msg::Msg::RawImage(raw) = msg else {
            return self.inner.emit(prefix, log_time_ns, msg);
        };
        let frame = crate::camera::image::raw_to_mat(raw)
            .and_then(|img| crate::sim::camera::SyntheticCamera::encoded_frame(&img, log_time_ns, self.h264.as_mut(), self.quality))
            .map_err(crate::runtime::SinkError::new)?;
        self.inner.emit(prefix, log_time_ns, &frame)
    }
}

fn write_record(dir: &Path, args: &WhatIfArgs, fork: &Fork, described: &[String], fidelity: crate::whatif::Fidelity, answer: &Answer, outcomes: &[Outcome]) -> anyhow::Result<()> {
    let record = Record {
        log: args.log.display().to_string(),
        at_s: fork.state.time_ns as f64 * 1e-9,
        start_from: fork.from,
        spread: fork.spread,
        placed: fork.placed.iter().map(|(t, id)| format!("{} {id}", t.name())).collect(),
        changes: described.to_vec(),
        fidelity_mm: fidelity.ball_mm,
        robots_fidelity_mm: fidelity.robots_mm,
        answer,
        forks: outcomes.iter().map(|o| ForkEntry { log: Some(fork_name(o.seed, o.changed)), outcome: o }).collect(),
    };
    let text = serde_json::to_string_pretty(&record)?;
    super::output::write_file(&dir.join("whatif.json"), &[&args.log], args.force, |partial| {
        std::fs::write(partial, text.as_bytes()).with_context(|| format!("{}: cannot write", partial.display()))
    })
}

fn print_table(origin: &str, fork: &Fork, described: &[String], a: &Answer) {
    let from = match fork.from {
        crate::whatif::StartFrom::Truth => "the simulator's truth",
        crate::whatif::StartFrom::Estimator => "the estimator's tracks",
        crate::whatif::StartFrom::Vision => "vision's snapshots",
    };
    say!("what if, at {:.2} s of {origin} (started from {from}; spread {:.1} mm, {:.3} rad, {:.0} mm/s):", a.at_s, fork.spread.position_mm, fork.spread.heading_rad, fork.spread.velocity_mm_s);
    for d in described {
        say!("  {d}");
    }
    if !fork.placed.is_empty() {
        let placed: Vec<String> = fork.placed.iter().map(|(t, id)| format!("{} {id}", t.name())).collect();
        say!("  not tracked at the fork, placed at kick-off spots: {}", placed.join(", "));
    }
    say!("{:<26} {:>24} {:>24}", "per fork (95 % interval)", "changed", "recorded");
    let e = |x: &crate::stats::tournament::Estimate| match x.n {
        0 => "none".to_owned(),
        1 => format!("{:.2} (one fork)", x.mean),
        _ => format!("{:.2} [{:.2}, {:.2}]", x.mean, x.low, x.high),
    };
    let rows: [(&str, String, String); 7] = [
        ("goals for", e(&a.changed.goals_for), e(&a.recorded.goals_for)),
        ("goals against", e(&a.changed.goals_against), e(&a.recorded.goals_against)),
        ("shots for", e(&a.changed.shots_for), e(&a.recorded.shots_for)),
        ("shots against", e(&a.changed.shots_against), e(&a.recorded.shots_against)),
        ("s to our first shot", e(&a.changed.first_shot_s), e(&a.recorded.first_shot_s)),
        ("possession", e(&a.changed.possession), e(&a.recorded.possession)),
        ("ball ends at x, mm", e(&a.changed.ball_end_x_mm), e(&a.recorded.ball_end_x_mm)),
    ];
    for (name, c, r) in rows {
        say!("{name:<26} {c:>24} {r:>24}");
    }
    say!("{:<26} {:>24} {:>24}", "forks with a shot of ours", format!("{} of {}", a.changed.shot_in, a.changed.forks), format!("{} of {}", a.recorded.shot_in, a.recorded.forks));
    say!("paired over {} seeds: goal difference {:+.2} [{:+.2}, {:+.2}], shots {:+.2} [{:+.2}, {:+.2}]", a.seeds, a.goal_difference.mean, a.goal_difference.low, a.goal_difference.high, a.shots_for.mean, a.shots_for.low, a.shots_for.high);
    say!("{}", a.verdict);
}
