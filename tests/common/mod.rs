//! Shared fixtures for the integration tests.
#![allow(dead_code)]

pub mod hall;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mi20::msg::foxglove::{CompressedImage, CompressedVideo, RawImage};
use mi20::msg::v1::*;
use mi20::msg::Msg;

pub fn mi20() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mi20"))
}

pub fn run(args: &[&str]) -> Output {
    mi20().args(args).output().expect("mi20 runs")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

pub fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `mi20 record -o DIR/NAME EXTRA...`, which must succeed.
pub fn record(dir: &tempfile::TempDir, name: &str, extra: &[&str]) -> PathBuf {
    let out = in_dir(dir, name);
    let mut args = vec!["record", "-o", path_str(&out)];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "record failed: {}", stderr(&o));
    out
}

pub fn in_dir(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

/// A tracked match as another team's tracker writes it, with the official
/// Python MCAP writer (`tests/python/tracked_match.py`): a 9000 x 6000 mm
/// field, snapshots alone at 60 Hz for 30 s. Gives the log and the
/// script's own count of what happens in it.
pub fn tracked_match(dir: &tempfile::TempDir) -> (PathBuf, serde_json::Value) {
    let (log, expected) = (in_dir(dir, "tracked.mcap"), in_dir(dir, "expected.json"));
    let python = std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = Command::new(&python)
        .arg(root.join("tests/python/tracked_match.py"))
        .arg(root.join("logs/demo-seed7.mcap"))
        .arg(&log)
        .arg(&expected)
        .output()
        .expect("python runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let counted = serde_json::from_str(&std::fs::read_to_string(&expected).expect("the script's count")).expect("JSON");
    (log, counted)
}

fn h(frame: u64) -> Option<Header> {
    Some(Header { frame, log_time_ns: frame * 30_000_000 })
}

fn p(x: f64, y: f64) -> Option<Point2> {
    Some(Point2 { x_mm: x, y_mm: y })
}

fn pose(x: f64, y: f64, t: f64) -> Option<Pose2> {
    Some(Pose2 { x_mm: x, y_mm: y, theta_rad: t })
}

/// One message of every schema, each with non-default fields, and the
/// channel prefix to write it under (the raw image goes on `/raw` so both
/// image schemas can live in one file).
pub fn one_of_each() -> Vec<(&'static str, Msg)> {
    let ts = Some(prost_types::Timestamp { seconds: 1, nanos: 500 });
    vec![
        ("", Msg::CompressedImage(CompressedImage { timestamp: ts, frame_id: "camera".into(), data: vec![0xff, 0xd8, 1, 2], format: "jpeg".into() })),
        ("", Msg::CompressedVideo(CompressedVideo { timestamp: ts, frame_id: "camera".into(), data: vec![0, 0, 0, 1, 0x67, 0x42], format: "h264".into() })),
        ("/raw", Msg::RawImage(RawImage { timestamp: ts, frame_id: "camera".into(), width: 2, height: 1, encoding: "bgr8".into(), step: 6, data: vec![1, 2, 3, 4, 5, 6] })),
        ("", Msg::CameraFrame(CameraFrame { header: h(1), width_px: 640, height_px: 480, source: "sim".into(), dropped_frames: 2, capture_latency_ns: 12_000_000 })),
        ("", Msg::Blobs(Blobs { header: h(1), blobs: vec![Blob { colour: ColourClass::Pink as i32, centre_x_px: 10.5, centre_y_px: 20.25, area_px: 30, min_x_px: 8, min_y_px: 18, max_x_px: 13, max_y_px: 23, field: p(-100.0, 50.0), class_name: "pink".into() }], rejected_small: 2, rejected_large: 1, rejected_unused_class: 0, expected_opponents: 5, rejected_tops: vec![RejectedTop { team: "ours".into(), position: p(7.0, 8.0), reason: "patches do not match".into(), score: 0.25 }], missing_robots: vec![MissingRobot { robot_id: 4, reason: "no team patch".into() }], no_picture: String::new() })),
        ("", Msg::Snapshot(Snapshot { header: h(1), robots: vec![RobotDetection { robot_id: 3, seen: true, pose: pose(1.0, 2.0, 0.5), confidence: 0.9, match_error_mm: 1.5 }, RobotDetection { robot_id: 4, seen: false, ..Default::default() }], ball: Some(BallDetection { seen: true, position: p(3.0, -4.0) }), opponents: vec![OpponentDetection { position: p(5.0, 6.0), area_px: 40.0 }], our_colour: TeamColour::Blue as i32, expected_opponents: 5 })),
        ("", Msg::WorldData(WorldData { header: h(1), robots: vec![RobotState { robot_id: 1, team: Team::Home as i32, status: TrackStatus::Predicted as i32, observed: pose(1.0, 1.0, 0.1), predicted: pose(2.0, 2.0, 0.2), velocity: Some(Velocity2 { vx_mm_s: 10.0, vy_mm_s: -3.0 }), speed_mm_s: 10.4, angular_velocity_rad_s: 0.3, frames_missing: 2 }], opponents: vec![RobotState { robot_id: 0, team: Team::Away as i32, ..Default::default() }], ball: Some(BallState { status: TrackStatus::Tracked as i32, observed: p(1.0, 2.0), predicted: p(1.5, 2.5), velocity: Some(Velocity2 { vx_mm_s: 500.0, vy_mm_s: 0.0 }), frames_missing: 0 }), dead_time_s: 0.099, estimator: "smith".into() })),
        ("", Msg::Observations(Observations { header: h(1), players: vec![PlayerObservations { robot_id: 2, role: "keeper".into(), values: vec![ObservationValue { observation: Observation::BallX as i32, value: 0.25 }] }] })),
        ("", Msg::StrategyDecisions(StrategyDecisions { header: h(1), strategy: "one-three-rotational".into(), formation: "1-3".into(), tactic: "rotational".into(), players: vec![PlayerDecision { robot_id: 2, role: "keeper".into(), state: "S1".into(), time_in_state_s: 1.25, transitions: vec![TransitionTrace { name: "T1".into(), entry_state: "S2".into(), preferability: 3, conditions: vec![ConditionTrace { observation: Observation::BallX as i32, comparison: Comparison::Less as i32, threshold: 0.5, value: 0.25, holds: true }], enabled: true, fired: true }], transition_fired: "T1".into(), next_state: "S2".into(), plan: Some(Plan { r#type: PlanType::PenDefender as i32, index: 2, attributes: vec![PlanAttribute { name: "distance_mm".into(), value: 600.0 }] }) }] })),
        ("", Msg::ActionSet(ActionSet { header: h(1), actions: vec![Action { robot_id: 2, plan: PlanType::Keeper as i32, controller: Controller::Cosine as i32, target: pose(-1000.0, 0.0, 1.57), use_target_heading: true, pass_speed_mm_s: 100.0, max_speed_mm_s: 1500.0, speed_mm_s: 0.0, angular_velocity_rad_s: 0.0, avoid_obstacles: true }] })),
        ("", Msg::Velocities(Velocities { header: h(1), commands: vec![WheelCommand { robot_id: 2, speed_mm_s: 300.0, angular_velocity_rad_s: 1.0, left_mm_s: 262.5, right_mm_s: 337.5 }] })),
        ("", Msg::MotionPaths(MotionPaths { header: h(1), paths: vec![PlannedPath { robot_id: 2, avoidance: "astar".into(), target: p(100.0, 0.0), sub_goal: p(50.0, 60.0), waypoints: vec![Point2 { x_mm: 50.0, y_mm: 60.0 }] }] })),
        ("", Msg::MotionEvent(MotionEvent { header: h(1), robot_id: 2, kind: MotionEventKind::StuckDetected as i32, cause: "3 observed speeds below 70% of command".into(), outcome: RecoveryOutcome::Progress as i32, position: p(1090.0, 0.0) })),
        ("", Msg::RadioPacket(RadioPacket { header: h(1), sequence: 9, payload: vec![0xaa, 0x55, 9, 0], halt: true, write_error: String::new() })),
        ("", Msg::SimTruth(SimTruth { header: h(1), robots: vec![TruthRobot { team: Team::Away as i32, robot_id: 4, pose: pose(3.0, 4.0, -1.0), velocity: Some(Velocity2 { vx_mm_s: 1.0, vy_mm_s: 2.0 }), angular_velocity_rad_s: 0.5, left_mm_s: 10.0, right_mm_s: 20.0, stalled: true, stall_cause: mi20::msg::v1::StallCause::Robot as i32 }], ball: Some(TruthBall { position: p(0.0, 1.0), velocity: Some(Velocity2 { vx_mm_s: 3.0, vy_mm_s: 4.0 }) }), dead_time_s: 0.099 })),
        ("", Msg::GameEvent(GameEvent { header: h(1), kind: GameEventKind::Goal as i32, team: Team::Home as i32, ball: p(1110.0, 10.0), score: Some(Score { home: 1, away: 0 }), half: 1, detail: "goal".into() })),
    ]
}

/// Read packets from the master side of a pty until `done` says so. Each
/// read waits at most 20 s for data, so a broken sender fails the test
/// instead of hanging it.
pub fn read_packets(
    master: &std::os::fd::OwnedFd,
    deframer: &mut mi20::radio::packet::Deframer,
    out: &mut Vec<mi20::radio::packet::Packet>,
    done: impl Fn(&[mi20::radio::packet::Packet]) -> bool,
) {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    use std::os::fd::AsFd as _;
    let mut buf = [0u8; 256];
    while !done(out) {
        let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
        let ready = poll(&mut fds, PollTimeout::from(20_000u16)).unwrap();
        assert!(ready > 0, "no bytes from the radio within 20 s; got {} packets", out.len());
        match nix::unistd::read(master, &mut buf) {
            Ok(n) => out.extend(deframer.push(&buf[..n])),
            Err(nix::errno::Errno::EIO) => std::thread::yield_now(), // no slave open yet
            Err(e) => panic!("reading the pty: {e}"),
        }
    }
}

/// A copy of the log at `src` without the channels `drop` names, as
/// `mcap filter` would make it: for example the demo without `/sim/truth`,
/// which is what a real match records.
pub fn without_channels(src: &Path, dst: &Path, drop: &[&str]) -> PathBuf {
    use mi20::log::{Filter, LogFile, LogWriter, RecordingMeta, WriterOptions, METADATA_NAME};
    let log = LogFile::open(src).expect("source log");
    let (msgs, report) = log.read(&Filter::default()).expect("read");
    let meta = RecordingMeta { entries: report.metadata.get(METADATA_NAME).cloned().unwrap_or_default() };
    let mut w = LogWriter::create(dst, &meta, WriterOptions::default()).expect("create");
    for m in msgs.iter().filter(|m| !drop.contains(&m.channel.as_str())) {
        w.write_on(m.channel.strip_suffix(m.msg.topic().name()).unwrap_or(""), m.log_time_ns, &m.msg).expect("write");
    }
    w.finish().expect("finish");
    dst.to_owned()
}

/// The Python with the official MCAP and Foxglove packages, as
/// `.ci/install` sets it up (or MI20_PYTHON).
pub fn python() -> String {
    std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned())
}

/// The official Rerun CLI, as `.ci/install` puts it on PATH (or MI20_RERUN).
pub fn rerun_cli(args: &[&str]) -> Output {
    let exe = std::env::var("MI20_RERUN").unwrap_or_else(|_| "rerun".to_owned());
    Command::new(&exe).args(args).env("RERUN_ANALYTICS", "0").output().unwrap_or_else(|e| panic!("{exe}: {e}; run .ci/install"))
}

/// The `log_time` of every row of `entity` in an `.rrd`, as `rerun rrd
/// print -vvv` prints it (ISO 8601 durations: `P0D`, `PT0.03S`).
pub fn rrd_log_times(rrd: &Path, entity: &str) -> Vec<String> {
    let o = rerun_cli(&["rrd", "print", "-vvv", path_str(rrd)]);
    assert!(o.status.success(), "rerun rrd print: {}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let mut out = Vec::new();
    let mut column = None;
    for line in text.lines() {
        if line.starts_with("Chunk(") {
            column = None;
            if line.split(" - ").nth(1).is_some_and(|e| e.trim() == entity) {
                column = Some(usize::MAX);
            }
            continue;
        }
        let cells: Vec<&str> = line.trim_matches(|c| c == '│' || c == ' ').split('┆').map(str::trim).collect();
        match column {
            Some(usize::MAX) => column = cells.iter().position(|c| *c == "log_time").or(Some(usize::MAX)),
            Some(i) if cells.first().is_some_and(|c| c.starts_with("row_")) => out.extend(cells.get(i).map(|c| c.to_string())),
            _ => {}
        }
    }
    out
}

/// Append an MCAP record: opcode, length, body.
pub fn mcap_record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// Append an MCAP string: its length, then its bytes.
pub fn mcap_string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// The top-level records of an MCAP file: (offset, opcode, body length),
/// up to the footer or a length that runs past the end.
pub fn mcap_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, bytes[at], len));
        if bytes[at] == 0x02 || at + 9 + len > bytes.len() {
            break;
        }
        at += 9 + len;
    }
    out
}

/// The process state letter of `/proc/PID/stat` (`T`: stopped).
pub fn process_state(pid: u32) -> char {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    stat.rsplit(')').next().and_then(|rest| rest.trim_start().chars().next()).unwrap_or('?')
}

/// Whether no byte comes from the pty within `ms`: the wire is silent.
pub fn silent_for(master: &std::os::fd::OwnedFd, ms: u16) -> bool {
    use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
    use std::os::fd::AsFd as _;
    let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
    poll(&mut fds, PollTimeout::from(ms)).unwrap() == 0
}

/// Wait (up to 20 s, so a loaded machine is no reason to fail) until the
/// process is stopped; whether it is.
pub fn wait_stopped(pid: u32) -> bool {
    for _ in 0..2000 {
        if process_state(pid) == 'T' {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    false
}

/// A vision file, read and parsed (vision itself reads no files).
pub fn load_vision(path: &std::path::Path) -> mi20::vision::calibration::VisionCalibration {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    mi20::vision::calibration::VisionCalibration::parse(&path.display().to_string(), &text).unwrap()
}

/// Run mi20 with `args` to the end and give its exit code, its standard
/// error and its own peak resident set in MB (wait4's, the child's alone).
pub fn run_measured(args: &[&str]) -> (Option<i32>, String, f64) {
    let err = tempfile::tempfile().expect("temp file");
    let child = mi20()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(err.try_clone().expect("temp file"))
        .spawn()
        .expect("mi20 starts");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: rusage is plain data that wait4 fills in; the child is ours
    // and waited for here only (std's handle is dropped without a wait).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(waited, pid, "wait4: {}", std::io::Error::last_os_error());
    drop(child);
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    let mut text = String::new();
    let mut err = err;
    std::io::Seek::rewind(&mut err).expect("rewind");
    std::io::Read::read_to_string(&mut err, &mut text).ok();
    (code, text, usage.ru_maxrss as f64 / 1024.0)
}

/// A radio packet in a word, for the signal tables.
fn kind(p: Option<&mi20::radio::packet::Packet>) -> &'static str {
    match p {
        Some(p) if p.halt => "HALT",
        Some(_) => "drive",
        None => "none",
    }
}

/// Read from the pty until it has been silent for `ms`.
fn drain(master: &std::os::fd::OwnedFd, deframer: &mut mi20::radio::packet::Deframer, packets: &mut Vec<mi20::radio::packet::Packet>, ms: u16) {
    while !silent_for(master, ms) {
        let mut buf = [0u8; 256];
        match nix::unistd::read(master, &mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => packets.extend(deframer.push(&buf[..n])),
        }
    }
}

/// Every stop and every ending signal, sent to a command that drives the
/// robots over the pty it was started on (`spawn`): Ctrl-Z (SIGTSTP),
/// SIGTTIN, SIGTTOU and SIGSTOP, each then SIGCONT, in one process that
/// SIGINT then ends; SIGTERM and SIGHUP each end another. Asserts that the
/// robots are halted before every stop that can be caught and at every
/// end, and that every resume halts first and then drives again; gives the
/// table of the last packet before each stop or end and the first after
/// each resume.
pub fn signal_table(command: &str, spawn: &dyn Fn() -> (std::process::Child, nix::pty::OpenptyResult)) -> Vec<[String; 3]> {
    use nix::sys::signal::{kill, Signal};
    let mut rows = Vec::new();
    for ending in [Signal::SIGINT, Signal::SIGTERM, Signal::SIGHUP] {
        let (child, pty) = spawn();
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        let mut deframer = mi20::radio::packet::Deframer::default();
        let mut packets = Vec::new();
        read_packets(&pty.master, &mut deframer, &mut packets, |p| p.len() >= 5 && p.last().is_some_and(|p| !p.halt));
        let stops: &[Signal] = if ending == Signal::SIGINT { &[Signal::SIGTSTP, Signal::SIGTTIN, Signal::SIGTTOU, Signal::SIGSTOP] } else { &[] };
        for &stop in stops {
            kill(pid, stop).unwrap();
            let caught = stop != Signal::SIGSTOP;
            if caught {
                read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| p.halt));
            }
            assert!(wait_stopped(child.id()), "{command}: {stop:?} did not stop the process");
            // What was on the wire at the stop; then it stays silent.
            drain(&pty.master, &mut deframer, &mut packets, 100);
            let last = kind(packets.last()).to_owned();
            if caught {
                assert_eq!(last, "HALT", "{command}: {stop:?}: drove after the halt");
            }
            assert!(silent_for(&pty.master, 400), "{command}: sent while stopped by {stop:?}");
            let before = packets.len();
            kill(pid, Signal::SIGCONT).unwrap();
            read_packets(&pty.master, &mut deframer, &mut packets, |p| p.len() > before);
            assert!(packets[before].halt, "{command}: after {stop:?} and SIGCONT the first packet drives");
            // And then it drives again, on fresh commands.
            read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| !p.halt));
            rows.push([format!("{stop:?}, then SIGCONT"), last, "HALT".to_owned()]);
        }
        kill(pid, ending).unwrap();
        let o = child.wait_with_output().unwrap();
        drain(&pty.master, &mut deframer, &mut packets, 200);
        assert!(o.status.success(), "{command}: {ending:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(kind(packets.last()), "HALT", "{command}: the last packet after {ending:?} drives");
        rows.push([format!("{ending:?}"), "HALT".to_owned(), "-".to_owned()]);
    }
    for [signal, last, first] in &rows {
        println!("| {command} | {signal} | {last} | {first} |");
    }
    rows
}
