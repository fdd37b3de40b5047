//! The `mi20` binary end to end: recording, info, recovery after SIGKILL,
//! clean stops on SIGTERM, bad input, replay determinism, and a third-party
//! reader decoding every channel.

use std::io::Cursor;
use std::os::unix::process::ExitStatusExt as _;
use std::path::Path;

use crate::common::{in_dir, path_str, python, record, run, stderr, stdout, tmp};
use mi20::log::{Filter, LogFile, LogWriter, LoggedMsg, RecordingMeta, ScanEnd, WriterOptions};
use mi20::config::{RunConfig, StrategySource, WorldSetup};

fn messages(path: &Path) -> Vec<LoggedMsg> {
    LogFile::open(path).unwrap().read_complete(&Filter::default()).unwrap()
}

/// Every message of `path` as (channel, log time, bytes), undecoded: the
/// display channels too, which mi20's typed reader leaves out.
fn raw_messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let mut raw = Vec::new();
    LogFile::open(path)
        .unwrap()
        .scan(|m| {
            raw.push((m.channel.topic.clone(), m.match_time_ns(), m.data.to_vec()));
            Ok(())
        })
        .unwrap();
    raw
}

/// The (log time, bytes) of `channel`'s messages.
fn on(raw: &[(String, u64, Vec<u8>)], channel: &str) -> Vec<(u64, Vec<u8>)> {
    raw.iter().filter(|(c, _, _)| c == channel).map(|(_, t, d)| (*t, d.clone())).collect()
}

#[test]
fn help_lists_the_subcommands_with_examples() {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for cmd in ["record", "info", "recover", "replay"] {
        assert!(text.contains(cmd), "{text}");
    }
    let o = run(&["info", "--help"]);
    assert!(stdout(&o).contains("Examples:"));
}

#[test]
fn record_writes_every_stage_and_prints_a_summary() {
    let dir = tmp();
    let out = in_dir(&dir, "m.mcap");
    let o = run(&["record", "--duration", "3", "--seed", "7", "-o", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("score:") && text.contains("written:") && text.contains("100 frames"), "{text}");
    let msgs = messages(&out);
    for topic in [
        "/camera/frame",
        "/sim/truth",
        "/vision/snapshot",
        "/estimator/world",
        "/strategy/observations",
        "/strategy/decisions",
        "/strategy/actions",
        "/motion/velocities",
        "/motion/paths",
        "/rf/packets",
        "/game/events",
    ] {
        assert!(msgs.iter().any(|m| m.channel == topic), "no {topic}");
    }
    assert_eq!(msgs.iter().filter(|m| m.channel == "/sim/truth").count(), 100);
    // The camera as one H.264 stream, record's default.
    assert_eq!(msgs.iter().filter(|m| m.channel == "/camera/video").count(), 100);
    assert_eq!(msgs.iter().filter(|m| m.channel == "/camera/image").count(), 0);

    // --no-images: ground-truth vision, named so in the metadata, and no pixels.
    let small = in_dir(&dir, "small.mcap");
    let o = run(&["record", "--duration", "1", "--no-images", "-o", path_str(&small)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (msgs, report) = LogFile::open(&small).unwrap().read(&Filter::default()).unwrap();
    assert!(msgs.iter().all(|m| !m.channel.starts_with("/camera/video") && m.channel != "/camera/image" && m.channel != "/vision/blobs"));
    assert_eq!(report.metadata["mi20"]["vision"], "truth");
}

#[test]
fn the_same_seed_gives_the_same_match_message_for_message() {
    let dir = tmp();
    let a = messages(&record(&dir, "a.mcap", &["--duration", "5", "--seed", "3"]));
    let b = messages(&record(&dir, "b.mcap", &["--duration", "5", "--seed", "3"]));
    let c = messages(&record(&dir, "c.mcap", &["--duration", "5", "--seed", "4"]));
    assert!(!a.is_empty());
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn info_json_reports_channels_counts_span_and_metadata() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "3"]);
    let o = run(&["info", path_str(&log), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!((v["duration_s"].as_f64().unwrap() - 2.97).abs() < 1e-9);
    let channels = v["channels"].as_array().unwrap();
    let truth = channels.iter().find(|c| c["topic"] == "/sim/truth").unwrap();
    assert_eq!(truth["schema"], "mi20.v1.SimTruth");
    assert_eq!(truth["message_count"], 100);
    assert!((truth["rate_hz"].as_f64().unwrap() - 33.333).abs() < 0.01, "{truth}");
    // Rates are over the log's span: the few events of a match (a kick-off
    // and an end, close together) are well under one a second.
    let events = channels.iter().find(|c| c["topic"] == "/game/events").unwrap();
    let n = events["message_count"].as_f64().unwrap();
    assert!(n >= 2.0, "{events}");
    assert!((events["rate_hz"].as_f64().unwrap() - (n - 1.0) / 2.97).abs() < 1e-6, "{events}");
    assert_eq!(v["metadata"]["mi20"]["seed"], "7");
    assert_eq!(v["metadata"]["mi20"]["tool_version"], env!("CARGO_PKG_VERSION"));
    assert!(v["metadata"]["mi20"]["command_line"].as_str().unwrap().contains("record"));
    assert_eq!(v["status"], "complete");
    let o = run(&["info", path_str(&log)]);
    let text = stdout(&o);
    assert!(text.contains("/estimator/world") && text.contains("mi20.v1.WorldData") && text.contains("Hz"), "{text}");
}

#[test]
fn sigkill_mid_write_loses_at_most_one_second_and_recover_keeps_the_rest() {
    let dir = tmp();
    let clean = messages(&record(&dir, "clean.mcap", &["--duration", "10", "--seed", "5"]));
    let target = in_dir(&dir, "killed.mcap");
    let o = run(&["record", "--duration", "10", "--seed", "5", "--crash-at-s", "6.5", "-o", path_str(&target)]);
    assert_eq!(o.status.signal(), Some(9), "the recorder should have died of SIGKILL");
    // Nothing half-written under the real name: the match is in the partial file.
    assert!(!target.exists());
    let killed = in_dir(&dir, "killed.partial.mcap");
    let kill_ns = 6_500_000_000u64;

    // The typed reader reads the unfinished file by scanning.
    let (read, report) = LogFile::open(&killed).unwrap().read(&Filter::default()).unwrap();
    assert!(!matches!(report.end, ScanEnd::Complete));
    let must_have: Vec<_> = clean.iter().filter(|m| m.log_time_ns + 1_000_000_000 <= kill_ns).collect();
    assert!(read.len() >= must_have.len(), "{} of {} messages", read.len(), must_have.len());
    for (got, want) in read.iter().zip(&clean) {
        assert_eq!(got, want);
    }

    // info says what is wrong and fails; recover rewrites a valid file.
    let o = run(&["info", path_str(&killed)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("killed.partial.mcap") && stderr(&o).contains("unfinished") && stderr(&o).contains("mi20 recover"), "{}", stderr(&o));
    // Every reader takes it as it is, with a warning.
    let o = run(&["stats", path_str(&killed)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: ") && stderr(&o).contains("unfinished"), "{}", stderr(&o));
    let o = run(&["replay", path_str(&killed), "--from", "strategy", "-o", path_str(&in_dir(&dir, "re.mcap"))]);
    assert!(o.status.success() && stderr(&o).contains("unfinished"), "{}", stderr(&o));
    let o = run(&["view", path_str(&killed), "--save", path_str(&in_dir(&dir, "k.rrd"))]);
    assert!(o.status.success() && stderr(&o).contains("unfinished"), "{}", stderr(&o));
    let fixed = in_dir(&dir, "fixed.mcap");
    let o = run(&["recover", path_str(&killed), "-o", path_str(&fixed)]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Every message the file holds: mi20's and the display channels'.
    let mut held = 0usize;
    LogFile::open(&killed).unwrap().scan(|_| {
        held += 1;
        Ok(())
    }).unwrap();
    assert!(held > read.len());
    assert!(stdout(&o).contains(&format!("recovered {held} messages")), "{}", stdout(&o));
    let o = run(&["info", path_str(&fixed), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["status"], "complete");
    assert_eq!(v["metadata"]["mi20"]["seed"], "5");
    assert_eq!(messages(&fixed), read);
}

#[test]
fn sigterm_finishes_the_file_cleanly() {
    let dir = tmp();
    let out = in_dir(&dir, "term.mcap");
    let child = crate::common::mi20()
        .args(["record", "--realtime", "--duration", "600", "-o", path_str(&out)])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The handler is installed before the file is created; the file is
    // written under its partial name until it is finished.
    let partial = in_dir(&dir, "term.partial.mcap");
    while !partial.exists() {
        std::thread::yield_now();
    }
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(child.id() as i32), nix::sys::signal::Signal::SIGTERM).unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{:?}", o.status);
    assert!(stdout(&o).contains("interrupted"), "{}", stdout(&o));
    let (_, report) = LogFile::open(&out).unwrap().read(&Filter::default()).unwrap();
    assert_eq!(report.end, ScanEnd::Complete);
    assert!(!partial.exists(), "the finished file was moved into place");
}

#[test]
fn bad_files_give_a_clear_error_and_a_failing_exit_without_panicking() {
    let dir = tmp();
    let good = record(&dir, "good.mcap", &["--duration", "4"]);
    let bytes = std::fs::read(&good).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.mcap", Vec::new(), "empty"),
        ("random.mcap", (0..5000u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect(), "not an MCAP log"),
        ("truncated.mcap", bytes[..bytes.len() * 2 / 3].to_vec(), "mi20 recover"),
    ];
    for (name, content, expect) in cases {
        let path = in_dir(&dir, name);
        std::fs::write(&path, content).unwrap();
        let o = run(&["info", path_str(&path)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    // A channel whose schema mi20 does not know.
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = w.add_schema("ros.sensor_msgs.Image", "ros2msg", b"uint32 height").unwrap();
    let channel = w.add_channel(schema, "/camera/image", "cdr", &Default::default()).unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 0, publish_time: 0 },
        b"\0\0\0\0",
    )
    .unwrap();
    w.finish().unwrap();
    let path = in_dir(&dir, "foreign.mcap");
    std::fs::write(&path, w.into_inner().into_inner()).unwrap();
    let o = run(&["info", path_str(&path)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("foreign.mcap") && err.contains("ros.sensor_msgs.Image") && err.contains("/camera/image"), "{err}");
    // A missing file.
    let o = run(&["info", path_str(&in_dir(&dir, "nope.mcap"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope.mcap"));
}

#[test]
fn replay_with_the_same_components_reproduces_the_logged_channels_byte_for_byte() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "4"]);
    let o = run(&["replay", path_str(&log), "--from", "estimator", "--dry-run"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = stdout(&o);
    assert!(plan.contains("world") && plan.contains("recorded") && plan.contains("run smith"), "{plan}");

    let out1 = in_dir(&dir, "r1.mcap");
    let out2 = in_dir(&dir, "r2.mcap");
    for out in [&out1, &out2] {
        let o = run(&["replay", path_str(&log), "--from", "vision", "-o", path_str(out)]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&out1).unwrap(), std::fs::read(&out2).unwrap(), "replays differ");
    let msgs = messages(&out1);
    for topic in [
        "/vision/snapshot",
        "/estimator/world",
        "/strategy/observations",
        "/strategy/decisions",
        "/strategy/actions",
        "/motion/velocities",
        "/motion/paths",
        "/rf/packets",
    ] {
        let original: Vec<_> = msgs.iter().filter(|m| m.channel == topic).map(|m| (m.log_time_ns, &m.msg)).collect();
        let replayed: Vec<_> =
            msgs.iter().filter(|m| m.channel == format!("/replay{topic}")).map(|m| (m.log_time_ns, &m.msg)).collect();
        assert_eq!(original.len(), 133);
        assert_eq!(original, replayed, "{topic}");
    }
    // The replay's own display draws what the recorded one drew: the same
    // components gave the same scene, points and overlays, frame for frame.
    let raw = raw_messages(&out1);
    for channel in ["/scene/field", "/scene/points", "/camera/annotations"] {
        let replayed = on(&raw, &format!("/replay{channel}"));
        assert_eq!(replayed.len(), 133, "{channel}");
        assert!(replayed == on(&raw, channel), "/replay{channel} differs from {channel}");
    }
    // Its log has the recorded log's lines but the referee's, which stay on /log.
    use prost::Message as _;
    let lines = |c: &str| on(&raw, c).into_iter().map(|(t, d)| (t, foxglove::messages::Log::decode(d.as_slice()).unwrap())).collect::<Vec<_>>();
    let recorded: Vec<_> = lines("/log").into_iter().filter(|(_, l)| l.name != "referee").collect();
    assert!(!recorded.is_empty());
    assert_eq!(lines("/replay/log"), recorded);

    let o = run(&["info", path_str(&out1), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["metadata"]["mi20"]["open_loop"], "true");
    assert_eq!(v["metadata"]["mi20"]["mode"], "replay");

    // A swapped estimator changes its channel and nothing upstream.
    let swapped = in_dir(&dir, "s.mcap");
    let o = run(&["replay", path_str(&log), "--from", "estimator", "--estimator", "smoothed", "-o", path_str(&swapped)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let msgs = messages(&swapped);
    let world = |c: &str| msgs.iter().filter(|m| m.channel == c).map(|m| &m.msg).collect::<Vec<_>>();
    assert_eq!(world("/replay/estimator/world").len(), 133);
    assert_ne!(world("/estimator/world"), world("/replay/estimator/world"));
    assert!(world("/replay/vision/snapshot").is_empty());
    // Its scene shows the swapped estimator's robots; vision was not
    // recomputed, so there are no overlays of the replay's own.
    let raw = raw_messages(&swapped);
    assert_eq!(on(&raw, "/replay/scene/field").len(), 133);
    assert_ne!(on(&raw, "/replay/scene/field"), on(&raw, "/scene/field"));
    assert!(on(&raw, "/replay/camera/annotations").is_empty());

    // A replay of that replay writes the display afresh, each channel once.
    let again = in_dir(&dir, "again.mcap");
    let o = run(&["replay", path_str(&swapped), "--from", "motion", "-o", path_str(&again)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&again).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut names: Vec<&str> = summary.channels.values().map(|c| c.topic.as_str()).collect();
    let all = names.len();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), all, "a channel written twice: {names:?}");
    assert_eq!(on(&raw_messages(&again), "/replay/scene/field").len(), 133);
}

#[test]
fn replay_refuses_a_log_that_lacks_a_needed_channel_and_names_it() {
    let dir = tmp();
    let path = in_dir(&dir, "partial.mcap");
    let mut setup = RunConfig::headless(1, StrategySource::builtin("ball-chaser"), StrategySource::builtin("ball-chaser"));
    setup.world = WorldSetup::Kinematic { kinematic: Default::default() };
    setup.estimator = setup.estimator.with_kind(mi20::config::EstimatorKind::Differences);
    let meta = mi20::pipeline::recording_meta(&setup.finish(), "test", "record");
    let mut w = LogWriter::create(&path, &meta, WriterOptions::default()).unwrap();
    for (prefix, msg) in crate::common::one_of_each() {
        if prefix.is_empty() && msg.topic() != mi20::msg::Topic::SimTruth {
            w.write(0, &msg).unwrap();
        }
    }
    w.finish().unwrap();
    let o = run(&["replay", path_str(&path), "--from", "vision", "-o", path_str(&in_dir(&dir, "o.mcap"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/sim/truth") && stderr(&o).contains("partial.mcap"), "{}", stderr(&o));
    let o = run(&["replay", path_str(&path), "--from", "kitchen", "--dry-run"]);
    assert_eq!(o.status.code(), Some(2), "a usage error");
    assert!(stderr(&o).contains("kitchen") && stderr(&o).contains("estimator"), "{}", stderr(&o));
}

fn decode_with_python(path: &Path) -> serde_json::Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/decode_log.py");
    let o = std::process::Command::new(python()).arg(script).arg(path).output().expect("python3 runs");
    assert!(
        o.status.success(),
        "the Python mcap reader failed (pip install mcap mcap-protobuf-support): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_official_python_reader_decodes_every_channel() {
    let dir = tmp();
    // One message of every schema...
    let fixture = in_dir(&dir, "every-schema.mcap");
    let mut w = LogWriter::create(&fixture, &RecordingMeta::new("test"), WriterOptions::default()).unwrap();
    let samples = crate::common::one_of_each();
    for (prefix, msg) in &samples {
        w.write_on(prefix, 1, msg).unwrap();
    }
    w.finish().unwrap();
    let v = decode_with_python(&fixture);
    let channels = v["channels"].as_object().unwrap();
    assert_eq!(channels.len(), samples.len());
    for (prefix, msg) in &samples {
        let c = &channels[&format!("{prefix}{}", msg.topic().name())];
        assert_eq!(c["schema"], msg.schema_name());
        assert_eq!(c["count"], 1);
    }
    assert_eq!(channels["/camera/image"]["first"]["format"], "jpeg");
    assert_eq!(channels["/raw/camera/image"]["first"]["encoding"], "bgr8");
    let decision = &channels["/strategy/decisions"]["first"]["players"][0];
    assert_eq!(decision["plan"]["type"], "PLAN_TYPE_PEN_DEFENDER");
    assert_eq!(decision["plan"]["attributes"][0]["value"], 600.0);
    assert_eq!(decision["transitions"][0]["conditions"][0]["comparison"], "COMPARISON_LESS");
    assert_eq!(channels["/vision/snapshot"]["first"]["robots"][0]["pose"]["theta_rad"], 0.5);

    // ...and a recorded match: the same counts as our own reader.
    let log = record(&dir, "m.mcap", &["--duration", "2"]);
    let v = decode_with_python(&log);
    let ours = messages(&log);
    // (mi20's readers skip the display channels, which Python decodes too:
    // the Foxglove test below checks those.)
    let channels: serde_json::Map<String, serde_json::Value> =
        v["channels"].as_object().unwrap().iter().filter(|(t, _)| !mi20::display::is_display_channel(t)).map(|(t, c)| (t.clone(), c.clone())).collect();
    assert_eq!(v["channels"].as_object().unwrap().len(), channels.len() + mi20::display::CHANNELS.len(), "every display channel is there");
    for (topic, c) in &channels {
        let count = ours.iter().filter(|m| &m.channel == topic).count() as u64;
        assert_eq!(c["count"].as_u64(), Some(count), "{topic}");
    }
    let our_channels: std::collections::BTreeSet<&str> = ours.iter().map(|m| m.channel.as_str()).collect();
    assert_eq!(channels.len(), our_channels.len());
    assert!(channels.contains_key("/strategy/decisions") && channels.contains_key("/rf/packets"));
}

#[test]
fn foxglove_display_channels_decode_with_foxglove_s_own_python_classes() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "4"]);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/foxglove_channels.py");
    let o = std::process::Command::new(python()).arg(script).arg(&log).output().expect("python3 runs");
    assert!(o.status.success(), "pip install foxglove-schemas-protobuf mcap mcap-protobuf-support: {}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for (channel, schema) in mi20::display::CHANNELS {
        assert_eq!(v["schemas"][channel], schema, "{channel}");
        assert!(v["counts"][channel].as_u64() > Some(0), "{channel}: {}", v["counts"]);
    }
    // One scene per camera frame.
    let frames = messages(&log).iter().filter(|m| m.channel == "/camera/frame").count() as u64;
    assert_eq!(v["counts"]["/scene/field"].as_u64(), Some(frames));
    assert_eq!(v["frames"].as_u64(), Some(frames), "home robot 0 has a box in every scene");
    assert_eq!(v["box_sizes_m"], serde_json::json!([0.075]));
    // Its box is where the simulator put it: vision and the estimator's
    // error, a few millimetres.
    let mut errors: Vec<f64> = v["robot_errors_mm"].as_array().unwrap().iter().filter_map(|e| e.as_f64()).collect();
    assert_eq!(errors.len() as u64, frames);
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    assert!(median < 10.0 && worst < 40.0, "box against /sim/truth: median {median:.1} mm, worst {worst:.1} mm");
    let mut headings: Vec<f64> = v["heading_errors_rad"].as_array().unwrap().iter().filter_map(|e| e.as_f64()).collect();
    headings.sort_by(f64::total_cmp);
    assert!(headings[headings.len() / 2] < 0.1, "heading: median {:.3} rad", headings[headings.len() / 2]);
    let ids: Vec<&str> = v["entity_ids"].as_array().unwrap().iter().filter_map(|e| e.as_str()).collect();
    assert_eq!(v["layout_ids"], serde_json::json!(["field"]), "the field's lines, on a topic of their own");
    assert_eq!(v["counts"]["/scene/layout"].as_u64(), Some(1));
    for id in ["ball", "robot/home/0", "robot/home/4", "robot/away/0", "target/0", "truth/robot/home/0", "truth/ball"] {
        assert!(ids.contains(&id), "{id} in {ids:?}");
    }
    assert_eq!(v["transforms"], serde_json::json!(["world->field"]));
    // The field's lines once, the robots and the ball in every frame.
    assert_eq!(v["counts"]["/scene/lines"].as_u64(), Some(1));
    assert_eq!(v["counts"]["/scene/points"].as_u64(), Some(frames));
    assert!(v["cloud_points"]["/scene/lines"].as_u64() > Some(500), "{}", v["cloud_points"]);
    // Ten robots' corners and fronts and the ball, in the frames that track them all.
    let points = v["cloud_points"]["/scene/points"].as_u64().unwrap_or(0);
    assert!(points <= frames * (10 * 5 + 4) && points * 100 >= frames * (10 * 5 + 4) * 95, "{points} points in {frames} frames");
    assert!(v["annotated_blobs"].as_u64() > Some(frames) && v["annotated_circles"].as_u64() > Some(frames), "blobs and robots over the image");
    let lines = v["log_lines"].as_array().unwrap();
    assert!(lines.iter().any(|l| l["name"] == "referee" && l["message"].as_str().is_some_and(|m| m.starts_with("kick off"))), "{lines:?}");
    assert!(lines.iter().any(|l| l["name"].as_str().is_some_and(|n| n.starts_with("strategy/"))), "decisions in /log");
}

/// Start `mi20 ARGS` with its stdout piped, and read it up to the line
/// that names the Foxglove server's address. The caller waits on the child.
#[allow(clippy::zombie_processes)]
fn serving(args: &[&str]) -> (std::process::Child, std::io::BufReader<std::process::ChildStdout>, String) {
    use std::io::BufRead as _;
    let mut child = crate::common::mi20().args(args).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        assert!(out.read_line(&mut line).unwrap() > 0, "mi20 {args:?} ended before it served");
        if let Some(rest) = line.strip_prefix("foxglove: serving ") {
            let url = rest.split_whitespace().find(|w| w.starts_with("ws://")).unwrap().to_owned();
            return (child, out, url);
        }
    }
}

fn foxglove_client(url: &str, topic: &str, mode: &str) -> std::process::Command {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/foxglove_client.py");
    let mut c = std::process::Command::new(python());
    c.arg(script).args([url, topic, mode]);
    c
}

/// The log times a client received, checked to be whole frames apart.
fn received(o: &std::process::Output) -> (serde_json::Value, Vec<u64>) {
    assert!(o.status.success(), "the Foxglove client (pip install websockets): {}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let times: Vec<u64> = v["log_times_ns"].as_array().unwrap().iter().filter_map(|t| t.as_u64()).collect();
    (v, times)
}

#[test]
fn a_foxglove_client_sees_a_recorded_match_live_at_the_frame_rate() {
    use std::io::Read as _;
    let dir = tmp();
    let log = in_dir(&dir, "m.mcap");
    // Six seconds, so a client that a loaded machine starts late (the
    // Python client subscribed after 2.5 s of a 3 s match in one CI run)
    // still sees 40 frames or more.
    let (mut child, mut out, url) = serving(&["record", "--realtime", "--duration", "6", "--foxglove", "127.0.0.1:0", "-o", path_str(&log)]);
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");
    let client = foxglove_client(&url, "/scene/field", "read").output().unwrap();
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    assert!(child.wait().unwrap().success());
    let (v, times) = received(&client);
    assert_eq!(v["schema"], "foxglove.SceneUpdate");
    for c in ["/scene/field", "/tf", "/estimator/world", "/camera/video", "/strategy/decisions"] {
        assert!(v["channels"].as_array().unwrap().iter().any(|t| t == c), "{c} advertised: {}", v["channels"]);
    }
    // A client that keeps up gets every frame from when it subscribed on:
    // one scene each 30 ms of match time, each with robot 0's box.
    assert!(times.len() >= 40, "{} scenes of 200 frames", times.len());
    assert!(times.windows(2).all(|w| w[1] - w[0] == 30_000_000), "gaps: {times:?}");
    assert_eq!(v["decoded"].as_u64(), Some(times.len() as u64));
    assert!(rest.contains("foxglove: ") && rest.contains("0 dropped for Foxglove"), "{rest}");
}

/// The match thread only offers Foxglove a message (a full queue drops it
/// for Foxglove), so a client that stops reading cannot hold the match up.
/// How late frames run against the wall clock depends on the machine's
/// load (nine of a hundred in one full test run on a loaded two-core
/// machine), so this asserts what does not: the log is the one a match
/// without Foxglove writes, every frame of it.
#[test]
fn a_stalled_foxglove_client_takes_nothing_from_the_match_s_log() {
    use std::io::{BufRead as _, Read as _};
    let dir = tmp();
    let log = in_dir(&dir, "m.mcap");
    let (mut child, mut out, url) = serving(&["record", "--realtime", "--duration", "3", "--foxglove", "127.0.0.1:0", "-o", path_str(&log)]);
    // Subscribed to every channel, camera frames too, and never reading.
    let mut stalled = foxglove_client(&url, "/camera/video", "stall").stdout(std::process::Stdio::piped()).spawn().unwrap();
    let mut said = String::new();
    std::io::BufReader::new(stalled.stdout.as_mut().unwrap()).read_line(&mut said).unwrap();
    assert_eq!(said.trim(), "subscribed");
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    let status = child.wait().unwrap();
    let _ = stalled.kill();
    let _ = stalled.wait();
    assert!(status.success(), "{rest}");
    assert!(rest.lines().any(|l| l.starts_with("paced:")), "{rest}");
    let frames = messages(&log).iter().filter(|m| m.channel == "/camera/frame").count();
    assert_eq!(frames, 100, "{rest}");
    assert!(rest.contains("dropped for Foxglove (none from the log)"), "{rest}");
    // It says what it handed over, not that a client that read nothing was served.
    assert!(rest.contains("handed to the server") && !rest.contains("served at"), "{rest}");
    // The same match without Foxglove: the same messages and display, at
    // the same times.
    let alone = record(&dir, "alone.mcap", &["--duration", "3"]);
    let key = |m: &LoggedMsg| (m.channel.clone(), m.log_time_ns, m.msg.clone());
    assert!(messages(&log).iter().map(key).eq(messages(&alone).iter().map(key)), "the stalled client changed the log");
    assert!(raw_messages(&log) == raw_messages(&alone), "the stalled client changed the display channels");
}

#[test]
fn play_serves_a_log_at_its_own_pace_from_its_first_frame() {
    use std::io::Read as _;
    let demo = concat!(env!("CARGO_MANIFEST_DIR"), "/logs/demo-seed7.mcap");
    // The demo has no display channels (it predates them): play draws them.
    let (mut child, mut out, url) = serving(&["play", demo, "--foxglove", "127.0.0.1:0", "--speed", "25"]);
    let client = foxglove_client(&url, "/scene/field", "read").output().unwrap();
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    assert!(child.wait().unwrap().success(), "{rest}");
    let (_, times) = received(&client);
    let frames: Vec<u64> = messages(Path::new(demo)).iter().filter(|m| m.channel == "/camera/frame").map(|m| m.log_time_ns).collect();
    assert_eq!(times, frames, "one scene per frame of the demo, none missed");
    let o = run(&["play", demo, "--foxglove", "256.0.0.1:1"]);
    assert_eq!(o.status.code(), Some(2), "a bad address is a usage error: {}", stderr(&o));
    assert!(stderr(&o).contains("256.0.0.1:1"), "{}", stderr(&o));
}

/// Played from inside an H.264 group, the client gets the group from its
/// keyframe, so Foxglove's decoder starts there; every frame parses as
/// Foxglove's own CompressedVideo.
#[test]
fn play_from_inside_an_h264_group_starts_the_video_on_its_keyframe() {
    use std::io::Read as _;
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "3"]);
    let (mut child, mut out, url) = serving(&["play", path_str(&log), "--foxglove", "127.0.0.1:0", "--speed", "25", "--from", "1.0"]);
    let client = foxglove_client(&url, "/camera/video", "read").output().unwrap();
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    assert!(child.wait().unwrap().success(), "{rest}");
    let (v, times) = received(&client);
    assert_eq!(v["schema"], "foxglove.CompressedVideo");
    assert_eq!(v["first_is_keyframe"], true, "{v}");
    let frames: Vec<u64> = messages(&log).iter().filter(|m| m.channel == "/camera/video").map(|m| m.log_time_ns).collect();
    assert_eq!(frames.len(), 100);
    // The keyframe at 0 s and every frame after it, the second's before
    // the pace starts at 1.0 s.
    assert_eq!(times, frames, "the group from its keyframe and every frame after");
    assert_eq!(v["decoded"].as_u64(), Some(times.len() as u64));
}

#[test]
fn play_serves_a_replay_s_own_display_beside_the_recorded_one() {
    use std::io::Read as _;
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "2", "--no-images"]);
    let replayed = in_dir(&dir, "wings.mcap");
    let o = run(&["replay", path_str(&log), "--from", "strategy", "--strategy", "two-two-wings", "-o", path_str(&replayed)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (mut child, mut out, url) = serving(&["play", path_str(&replayed), "--foxglove", "127.0.0.1:0", "--speed", "25"]);
    let client = foxglove_client(&url, "/replay/scene/field", "read").output().unwrap();
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    assert!(child.wait().unwrap().success(), "{rest}");
    let (_, times) = received(&client);
    let frames: Vec<u64> = messages(&replayed).iter().filter(|m| m.channel == "/replay/strategy/decisions").map(|m| m.log_time_ns).collect();
    assert!(!frames.is_empty());
    assert_eq!(times, frames, "one replayed scene per frame the replay decided");
}

#[test]
fn the_radio_sends_wheel_speeds_over_a_pty_and_a_halt_packet_on_sigterm() {
    radio_halts_on(nix::sys::signal::Signal::SIGTERM);
}

#[test]
fn a_dropped_terminal_halts_the_robots_too() {
    radio_halts_on(nix::sys::signal::Signal::SIGHUP);
}

/// `mi20 radio` drives robot 2 over a pty until `signal`, then halts it.
fn radio_halts_on(signal: nix::sys::signal::Signal) {
    let pty = nix::pty::openpty(None, None).unwrap();
    let slave = nix::unistd::ttyname(&pty.slave).unwrap();
    let slave = slave.to_str().unwrap();
    let child = crate::common::mi20()
        .args(["radio", "--serial", slave, "--left", "250", "--right", "-125.5", "--robot", "2"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut deframer = mi20::radio::packet::Deframer::default();
    let mut packets = Vec::new();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.len() >= 5);
    for (i, p) in packets.iter().enumerate() {
        assert!(!p.halt);
        assert_eq!(p.wheels[2].left_mm_s, 250.0);
        assert_eq!(p.wheels[2].right_mm_s, -125.5);
        assert!(p.wheels.iter().enumerate().all(|(id, w)| id == 2 || (w.left_mm_s == 0.0 && w.right_mm_s == 0.0)));
        assert_eq!(p.sequence as usize, i);
    }
    assert_eq!(deframer.skipped_bytes, 0);
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(child.id() as i32), signal).unwrap();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| p.halt));
    let halt = packets.last().unwrap();
    assert!(halt.wheels.iter().all(|w| w.left_mm_s == 0.0 && w.right_mm_s == 0.0));
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("halted"), "{}", stdout(&o));
}

#[test]
fn a_missing_serial_port_is_a_clear_error_at_start() {
    let o = run(&["radio", "--serial", "/dev/mi20-no-such-port", "--duration", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/dev/mi20-no-such-port") && stderr(&o).contains("cannot open"), "{}", stderr(&o));
}

#[test]
fn calibrate_dead_time_recovers_the_simulated_dead_time_within_10_ms() {
    let dir = tmp();
    for dead_time in [66.0, 99.0, 150.0] {
        let log = record(&dir, &format!("dt{dead_time}.mcap"), &["--duration", "20", "--seed", "2", "--dead-time-ms", &dead_time.to_string()]);
        let config = in_dir(&dir, &format!("estimator{dead_time}.toml"));
        let chart = in_dir(&dir, &format!("lag{dead_time}.png"));
        let o = run(&["calibrate", "dead-time", path_str(&log), "--json", "--write-config", path_str(&config), "--chart", path_str(&chart)]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let found = v["dead_time_ms"].as_f64().unwrap();
        println!("dead time {dead_time} ms: found {found:.1} ± {:.1} ms, R² {:.3}", v["uncertainty_ms"], v["fit_r2"]);
        assert!((found - dead_time).abs() <= 10.0, "{dead_time}: {v}");
        assert!(v["uncertainty_ms"].as_f64().unwrap() > 0.0 && !v["per_robot"].as_array().unwrap().is_empty());
        let written = std::fs::read_to_string(&config).unwrap();
        assert!(written.contains("[estimator]") && written.contains(&format!("dead_time_ms = {found:.1}")), "{written}");
        assert!(std::fs::metadata(&chart).unwrap().len() > 1000);
    }
}

/// Over seeds, the estimate has no bias beyond a millisecond at any of
/// three dead times, and its stated 95 % interval covers the dead time the
/// simulator was given in at least 95 % of the runs. (Before packets took
/// effect at their due time and the tyres pushed at the motors' mid-step
/// speed, the estimates were 2 to 6 ms short and the interval covered the
/// truth in none of 10 seeds.)
#[test]
fn calibrate_dead_time_is_unbiased_over_seeds_and_its_interval_covers_the_truth() {
    let dir = tmp();
    let (mut runs, mut covered) = (0, 0);
    for dead_time in [66.0, 99.0, 150.0] {
        let mut found = Vec::new();
        for seed in 101..=110 {
            let name = format!("dt{dead_time}-{seed}.mcap");
            let log = record(&dir, &name, &["--duration", "60", "--seed", &seed.to_string(), "--vision", "truth", "--no-images", "--dead-time-ms", &dead_time.to_string()]);
            let o = run(&["calibrate", "dead-time", path_str(&log), "--json", "--max-lag-ms", "200"]);
            assert!(o.status.success(), "{}", stderr(&o));
            let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
            let (ms, half) = (v["dead_time_ms"].as_f64().unwrap(), v["uncertainty_ms"].as_f64().unwrap());
            let interval = v["interval_95_ms"].as_array().unwrap();
            assert!((interval[0].as_f64().unwrap() - (ms - half)).abs() < 1e-9 && (interval[1].as_f64().unwrap() - (ms + half)).abs() < 1e-9);
            println!("dead time {dead_time} ms, seed {seed}: {ms:.2} ± {half:.2} ms");
            runs += 1;
            covered += usize::from((ms - dead_time).abs() <= half);
            found.push(ms);
        }
        let bias = found.iter().sum::<f64>() / found.len() as f64 - dead_time;
        println!("dead time {dead_time} ms: bias {bias:+.2} ms over 10 seeds");
        assert!(bias.abs() < 1.0, "{dead_time} ms: bias {bias:+.2} ms ({found:?})");
    }
    assert!(covered * 100 >= runs * 95, "the 95 % interval covered the truth in {covered} of {runs} runs");
}

#[test]
fn calibrate_dead_time_names_the_missing_control_history() {
    let dir = tmp();
    let path = in_dir(&dir, "no-control.mcap");
    let mut w = LogWriter::create(&path, &RecordingMeta::new("test"), WriterOptions::default()).unwrap();
    for (prefix, msg) in crate::common::one_of_each() {
        if prefix.is_empty() && msg.topic() != mi20::msg::Topic::MotionVelocities {
            w.write(0, &msg).unwrap();
        }
    }
    w.finish().unwrap();
    let o = run(&["calibrate", "dead-time", path_str(&path)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/motion/velocities") && stderr(&o).contains("control history"), "{}", stderr(&o));
}

/// The Smith predictor's pose one dead time ahead against the raw estimate,
/// both compared with the true pose one dead time later, on moving robots.
#[test]
fn the_smith_predictor_and_the_kalman_filter_beat_the_raw_estimate_one_dead_time_ahead() {
    use mi20::msg::Msg;
    let dir = tmp();
    for estimator in ["smith", "kalman"] {
        let log = record(&dir, &format!("{estimator}.mcap"), &["--duration", "20", "--seed", "3", "--vision", "truth", "--estimator", estimator]);
        let msgs = messages(&log);
        let truth: Vec<_> = msgs.iter().filter_map(|m| match &m.msg { Msg::SimTruth(t) => Some(t), _ => None }).collect();
        let world: Vec<_> = msgs.iter().filter_map(|m| match &m.msg { Msg::WorldData(w) => Some(w), _ => None }).collect();
        let (mut predicted, mut raw) = (Vec::new(), Vec::new());
        // 99 ms is 3.3 frames: the truth 3 and 4 frames later, interpolated.
        for k in 0..truth.len().saturating_sub(5) {
            for r in world[k].robots.iter().filter(|r| r.status == mi20::msg::v1::TrackStatus::Tracked as i32) {
                let at = |j: usize| truth[j].robots.iter().find(|t| t.team == 1 && t.robot_id == r.robot_id).and_then(|t| t.pose).unwrap();
                let (now, a, b) = (at(k), at(k + 3), at(k + 4));
                let (tx, ty) = (a.x_mm + 0.3 * (b.x_mm - a.x_mm), a.y_mm + 0.3 * (b.y_mm - a.y_mm));
                let moved = (tx - now.x_mm).hypot(ty - now.y_mm);
                if !(10.0..200.0).contains(&moved) {
                    continue; // standing still, or a kick-off reset
                }
                let (p, o) = (r.predicted.unwrap(), r.observed.unwrap());
                predicted.push((p.x_mm - tx).hypot(p.y_mm - ty));
                raw.push((o.x_mm - tx).hypot(o.y_mm - ty));
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let n = raw.len();
        let (p, o) = (median(&mut predicted), median(&mut raw));
        println!("{estimator}: median error one dead time ahead {p:.1} mm predicted, {o:.1} mm raw, over {n} moving samples");
        assert!(n > 200, "{estimator}: only {n} samples");
        assert!(p < o / 3.0, "{estimator}: predicted {p:.1} mm, raw {o:.1} mm");
    }
}

#[test]
fn stats_reports_the_documented_json_csv_parquet_and_totals() {
    let dir = tmp();
    let a = record(&dir, "a.mcap", &["--duration", "8", "--seed", "3", "--vision", "truth"]);
    let b = record(&dir, "b.mcap", &["--duration", "8", "--seed", "4", "--vision", "truth"]);
    let o = run(&["stats", path_str(&a), "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["duration_s"].as_f64().unwrap() > 7.9);
    for team in ["home", "away"] {
        for key in ["goals", "own_goals", "shots", "shots_per_second", "possession"] {
            assert!(v["teams"][team][key].is_number(), "teams.{team}.{key}: {v}");
        }
    }
    for key in ["count", "per_minute", "recovered_share"] {
        assert!(v["stuck_events"][key].is_number(), "stuck_events.{key}");
    }
    assert_eq!(v["thresholds"]["shot_speed_mm_s"], 1000.0);
    let possession = v["teams"]["home"]["possession"].as_f64().unwrap() + v["teams"]["away"]["possession"].as_f64().unwrap();
    assert!(possession <= 1.0 + 1e-9);
    // The counts agree with the log's own events.
    let events = messages(&a).iter().filter(|m| m.channel == "/motion/events").filter(|m| matches!(&m.msg, mi20::msg::Msg::MotionEvent(e) if e.kind == 1)).count();
    assert_eq!(v["stuck_events"]["count"].as_u64(), Some(events as u64));

    let csv = in_dir(&dir, "season.csv");
    let o = run(&["stats", path_str(&a), path_str(&b), "--format", "csv", "-o", path_str(&csv)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "header, two logs, total: {text}");
    assert!(lines[0].starts_with("log,duration_s,home_goals") && lines[3].starts_with("total,"));
    let parquet = in_dir(&dir, "season.parquet");
    let o = run(&["stats", path_str(&a), path_str(&b), "--format", "parquet", "-o", path_str(&parquet)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(&std::fs::read(&parquet).unwrap()[..4], b"PAR1");
    let o = run(&["stats", path_str(&a), path_str(&b), "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["logs"].as_array().unwrap().len(), 2);
    assert!(v["totals"]["duration_s"].as_f64().unwrap() > 15.9);
    assert!(v["totals"]["home_own_goals"].is_number() && v["totals"]["away_own_goals"].is_number(), "{v}");
    let o = run(&["stats", path_str(&a)]);
    assert!(stdout(&o).contains("shots") && stdout(&o).contains("possession") && stdout(&o).contains("thresholds"));
}

#[test]
fn stats_refuses_a_log_with_no_usable_channels() {
    let dir = tmp();
    let path = in_dir(&dir, "images-only.mcap");
    let mut w = LogWriter::create(&path, &RecordingMeta::new("test"), WriterOptions::default()).unwrap();
    w.write(0, &crate::common::one_of_each()[2].1).unwrap(); // a CameraFrame only
    w.finish().unwrap();
    let o = run(&["stats", path_str(&path)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("images-only.mcap") && stderr(&o).contains("/sim/truth"), "{}", stderr(&o));
}

#[test]
fn diff_shows_no_divergence_for_the_same_strategy_and_where_another_one_differs() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "4", "--seed", "3"]);
    let same = in_dir(&dir, "same.mcap");
    let o = run(&["replay", path_str(&log), "--from", "strategy", "-o", path_str(&same)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["diff", path_str(&same), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["diff"]["first_divergence"].is_null(), "{}", v["diff"]);
    assert_eq!(v["diff"]["channels"]["/strategy/decisions"][0], 133);
    assert_eq!(v["diff"]["channels"]["/strategy/decisions"][1], 0);
    assert!(v["diff"]["robots"]["0"]["same_plan_share"].as_f64() == Some(1.0));

    let wings = in_dir(&dir, "wings.mcap");
    let o = run(&["replay", path_str(&log), "--from", "strategy", "--strategy", "two-two-wings", "-o", path_str(&wings)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["diff", path_str(&wings)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("first divergence: 0.000 s on /strategy/decisions"), "{text}");
    assert!(text.contains("same plan") && text.contains("shots/s"), "{text}");
    let o = run(&["diff", path_str(&wings), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let shares: Vec<f64> = (0..5).map(|i| v["diff"]["robots"][i.to_string()]["same_plan_share"].as_f64().unwrap()).collect();
    assert!(shares.iter().any(|s| *s < 0.9), "{shares:?}");
    // Two separate logs compare too, and a log without a replay asks for a second one.
    let o = run(&["diff", path_str(&log), path_str(&log)]);
    assert!(stdout(&o).contains("no divergence"), "{}", stdout(&o));
    // `diff ORIGINAL REPLAY` compares the replay's own channels, and says so.
    let o = run(&["diff", path_str(&log), path_str(&wings)]);
    let text = stdout(&o);
    assert!(text.contains("first divergence: 0.000 s on /strategy/decisions"), "{text}");
    assert!(text.contains("comparing a's recorded channels against b's replayed ones (/replay/...)"), "{text}");
    let o = run(&["diff", path_str(&log), path_str(&same), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["diff"]["first_divergence"].is_null(), "{}", v["diff"]);
    assert!(v["compared"].as_str().unwrap().contains("b's replayed"), "{v}");
    let o = run(&["diff", path_str(&log)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/replay"), "{}", stderr(&o));
    let o = run(&["replay", path_str(&log), "--from", "motion", "--avoidance", "teleport", "--dry-run"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("teleport"), "{}", stderr(&o));
}

#[test]
fn analyze_runs_the_shipped_sql_and_names_bad_sql_and_missing_tables() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "6", "--seed", "3", "--vision", "truth"]);
    let analyses = concat!(env!("CARGO_MANIFEST_DIR"), "/analyses");
    for (file, column) in [
        ("shots_per_second_by_formation.sql", "shots_per_second"),
        ("stuck_events_by_zone.sql", "stuck_events"),
        ("time_from_losing_the_ball_to_the_next_shot.sql", "seconds_to_next_shot"),
        ("own_goals_by_plan.sql", "own_goals"),
    ] {
        let o = run(&["analyze", path_str(&log), &format!("{analyses}/{file}"), "--format", "csv"]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        assert!(stdout(&o).lines().next().unwrap_or("").contains(column), "{file}: {}", stdout(&o));
    }
    // The formation table holds the match: one row, 1-3, with its duration.
    let o = run(&["analyze", path_str(&log), &format!("{analyses}/shots_per_second_by_formation.sql"), "--format", "csv"]);
    let lines: Vec<String> = stdout(&o).lines().map(str::to_owned).collect();
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(lines[1].starts_with("1-3,1,"), "{lines:?}");

    let bad = in_dir(&dir, "bad.sql");
    std::fs::write(&bad, "SELEKT * FROM shots").unwrap();
    let o = run(&["analyze", path_str(&log), path_str(&bad)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("bad.sql") && stderr(&o).contains("tables: matches, shots"), "{}", stderr(&o));
    let missing = in_dir(&dir, "missing.sql");
    std::fs::write(&missing, "SELECT * FROM passes").unwrap();
    let o = run(&["analyze", path_str(&log), path_str(&missing)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing.sql") && stderr(&o).contains("passes"), "{}", stderr(&o));

    let export = in_dir(&dir, "tables");
    let o = run(&["stats", path_str(&log), "--export", path_str(&export)]);
    assert!(o.status.success(), "{}", stderr(&o));
    for table in ["matches", "shots", "goals", "stuck", "decisions", "possession_changes"] {
        let bytes = std::fs::read(export.join(format!("{table}.parquet"))).unwrap();
        assert_eq!(&bytes[..4], b"PAR1", "{table}");
    }
}

/// A match stopped before its first frame (here: too short to hold one; in
/// the field: a signal at start-up) still leaves a finished log and succeeds.
#[test]
fn a_match_with_no_frames_leaves_a_valid_empty_log_and_succeeds() {
    let dir = tmp();
    let out = in_dir(&dir, "empty.mcap");
    let o = run(&["record", "--duration", "0.01", "-o", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("no frames were played"), "{}", stdout(&o));
    let (msgs, report) = LogFile::open(&out).unwrap().read(&Filter::default()).unwrap();
    assert_eq!(report.end, ScanEnd::Complete);
    assert!(msgs.is_empty());
}

#[test]
fn a_reader_that_goes_away_ends_the_output_quietly_and_errors_are_said_once() {
    use std::io::BufRead as _;
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    let demo = path_str(&demo).to_owned();
    for args in [vec!["info", demo.as_str()], vec!["diff", demo.as_str(), demo.as_str()]] {
        for _ in 0..20 {
            // `mi20 ... | head -1`
            let mut child = crate::common::mi20().args(&args).stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
            let mut first = String::new();
            std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
            assert!(!first.is_empty(), "{args:?}: no first line");
            let o = child.wait_with_output().unwrap();
            let err = stderr(&o);
            assert!(!err.contains("panicked"), "{args:?}: {err}");
            assert!(o.status.success() || o.status.signal() == Some(13), "{args:?}: {:?} {err}", o.status);
        }
    }
    let o = run(&["info", "/nonexistent/match.mcap"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
}

#[test]
fn calibration_refuses_a_lag_range_it_cannot_search() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    for value in ["1e9", "-5", "NaN", "0", "inf"] {
        let o = run(&["calibrate", "dead-time", path_str(&demo), &format!("--max-lag-ms={value}")]);
        assert_eq!(o.status.code(), Some(1), "--max-lag-ms={value}");
        assert!(stderr(&o).contains("--max-lag-ms must be 1 to 2000"), "{value}: {}", stderr(&o));
    }
}

#[test]
fn a_directory_or_a_fifo_is_refused_by_name_without_waiting() {
    let dir = tmp();
    let fifo = in_dir(&dir, "pipe.mcap");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRUSR | nix::sys::stat::Mode::S_IWUSR).unwrap();
    for (path, what) in [(dir.path().to_path_buf(), "a directory"), (fifo, "not a regular file")] {
        for command in ["info", "stats", "recover"] {
            let mut args = vec![command, path_str(&path)];
            if command == "recover" {
                args.extend(["-o", "/dev/null"]);
            }
            let o = run(&args);
            assert_eq!(o.status.code(), Some(1), "{args:?}");
            assert!(stderr(&o).contains(path_str(&path)) && stderr(&o).contains(what), "{args:?}: {}", stderr(&o));
        }
    }
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    let o = run(&["view", path_str(&demo), "--robot", "99", "--save", path_str(&in_dir(&dir, "x.rrd"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--robot must be 0 to 4"), "{}", stderr(&o));
}

/// `mi20 cut` keeps the messages between two match times byte for byte,
/// with the input's metadata and every channel, and records the cut;
/// `mi20 filter` keeps or drops channels; both refuse what would be a
/// mistake, naming it, and write nothing then.
#[test]
fn cut_and_filter_copy_part_of_a_log_and_refuse_mistakes() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "4", "--seed", "3"]);
    let all = messages(&log);

    let cut = in_dir(&dir, "cut.mcap");
    let o = run(&["cut", path_str(&log), "--from", "1", "--to", "2.5", "-o", path_str(&cut)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let kept = messages(&cut);
    let window: Vec<&LoggedMsg> = all.iter().filter(|m| (1_000_000_000..=2_500_000_000).contains(&m.log_time_ns)).collect();
    assert_eq!(kept.len(), window.len());
    // Byte for byte, but for the camera's frames before the stream's first
    // keyframe in the cut (frame 66, at 1.98 s): that group starts inside
    // the cut and is encoded again, from a keyframe of its own.
    let encoded_again = |m: &LoggedMsg| m.channel == "/camera/video" && m.log_time_ns < 1_980_000_000;
    assert!(kept.iter().zip(&window).all(|(a, b)| a.channel == b.channel && a.log_time_ns == b.log_time_ns && (a.msg == b.msg || encoded_again(a))));
    assert!(kept.iter().zip(&window).any(|(a, b)| encoded_again(a) && a.msg != b.msg), "the first group is encoded again");
    let file = LogFile::open(&cut).unwrap();
    let meta = file.summary_metadata().unwrap();
    assert_eq!(meta["mi20.cut"]["from_s"], "1");
    assert_eq!(meta["mi20.cut"]["to_s"], "2.5");
    assert_eq!(meta["mi20"], LogFile::open(&log).unwrap().summary_metadata().unwrap()["mi20"]);
    // The referee's channel stays, though no event fell in the window.
    assert_eq!(file.summary_topics().unwrap(), LogFile::open(&log).unwrap().summary_topics().unwrap());
    let o = run(&["stats", path_str(&cut), "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A third-party reader takes the cut as it takes the original.
    let decoded = decode_with_python(&cut);
    let truth_frames = window.iter().filter(|m| m.channel == "/sim/truth").count() as u64;
    assert_eq!(decoded["channels"]["/sim/truth"]["count"].as_u64(), Some(truth_frames));

    let small = in_dir(&dir, "small.mcap");
    let o = run(&["filter", path_str(&log), "--exclude", "/camera/*", "-o", path_str(&small)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rest = messages(&small);
    assert!(rest.iter().all(|m| !m.channel.starts_with("/camera/")));
    assert_eq!(rest.len(), all.iter().filter(|m| !m.channel.starts_with("/camera/")).count());
    let truth = in_dir(&dir, "truth.mcap");
    let o = run(&["filter", path_str(&log), "--topic", "/sim/truth", "-o", path_str(&truth)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(LogFile::open(&truth).unwrap().summary_topics().unwrap().into_iter().collect::<Vec<_>>(), ["/sim/truth"]);

    let refused = in_dir(&dir, "refused.mcap");
    for (args, needle) in [
        (vec!["cut", path_str(&log), "--from", "3", "--to", "2"], "must come after --from"),
        (vec!["cut", path_str(&log), "--from", "60"], "no message lies between 60 s and the end"),
        (vec!["filter", path_str(&log), "--topic", "/sim/turth"], "no channel matches \"/sim/turth\""),
        (vec!["filter", path_str(&log)], "--topic"),
    ] {
        let mut args = args;
        args.extend(["-o", path_str(&refused)]);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!refused.exists(), "{args:?} left a file");
    }
    let o = run(&["cut", path_str(&log), "--from", "1", "-o", path_str(&cut)]);
    assert!(stderr(&o).contains("--force") && o.status.code() == Some(1), "{}", stderr(&o));
}

/// `cat` on the demo: one line a message; with `--json`, each decoded
/// through its channel's schema, as the reader decodes it.
#[test]
fn cat_prints_the_demo_one_message_a_line_and_decodes_it_as_json() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    let all = messages(&demo);
    let o = run(&["cat", path_str(&demo)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().count(), all.len());
    let o = run(&["cat", path_str(&demo), "--topic", "/game/events", "--topic", "/vision/*", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stdout(&o).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let want = all.iter().filter(|m| m.channel == "/game/events" || m.channel.starts_with("/vision/")).count();
    assert_eq!(lines.len(), want);
    let events: Vec<&serde_json::Value> = lines.iter().filter(|l| l["topic"] == "/game/events").collect();
    assert_eq!(events[0]["message"]["kind"], "GAME_EVENT_KIND_MATCH_START", "{}", events[0]);
    // The first snapshot as JSON holds what the reader decodes.
    let first = all.iter().find(|m| m.channel == "/vision/snapshot").unwrap();
    let mi20::msg::Msg::Snapshot(s) = &first.msg else { panic!("not a snapshot") };
    let line = lines.iter().find(|l| l["topic"] == "/vision/snapshot").unwrap();
    assert_eq!(line["log_time_ns"], first.log_time_ns);
    let r = &line["message"]["robots"][0];
    assert_eq!((r["robot_id"].as_u64(), r["pose"]["x_mm"].as_f64()), (Some(0), s.robots[0].pose.map(|p| p.x_mm)), "{line}");
    // Excluding, and asking for a channel the log lacks.
    let o = run(&["cat", path_str(&demo), "--exclude", "/camera/*", "--json"]);
    assert!(o.status.success() && !stdout(&o).contains("/camera/"), "{}", stderr(&o));
    let o = run(&["cat", path_str(&demo), "--topic", "/nope"]);
    assert!(o.status.code() == Some(1) && stderr(&o).contains("no message on the channels asked for"), "{}", stderr(&o));
}

/// The demo cut from 5 s to 10 s is a log that `info`, `stats` and
/// `replay` take, holding those 5 s.
#[test]
fn the_demo_cut_from_5_to_10_s_is_read_by_info_stats_and_replay() {
    let dir = tmp();
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    let cut = in_dir(&dir, "cut.mcap");
    let o = run(&["cut", path_str(&demo), "--from", "5", "--to", "10", "-o", path_str(&cut)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = serde_json::from_str::<serde_json::Value>(&stdout(&run(&["info", path_str(&cut), "--json"]))).unwrap();
    let kept = messages(&cut);
    let (first, last) = (kept.iter().map(|m| m.log_time_ns).min().unwrap(), kept.iter().map(|m| m.log_time_ns).max().unwrap());
    assert!(first >= 5_000_000_000 && last <= 10_000_000_000 && last - first > 4_900_000_000, "{first} to {last}");
    assert!(info.to_string().contains("/sim/truth"), "{info}");
    let o = run(&["stats", path_str(&cut)]);
    assert!(o.status.success() && stdout(&o).contains("5.0 s"), "{}{}", stdout(&o), stderr(&o));
    let replayed = in_dir(&dir, "replayed.mcap");
    let o = run(&["replay", path_str(&cut), "--from", "strategy", "-o", path_str(&replayed)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(messages(&replayed).iter().any(|m| m.channel == "/replay/strategy/actions"));
}

/// Every option of every command says what it is for, completions cover
/// every command, and the man pages carry the exit status.
#[test]
fn every_option_has_help_and_completions_and_man_pages_cover_every_command() {
    use clap::CommandFactory as _;
    fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
        for arg in cmd.get_arguments() {
            let id = arg.get_id().as_str();
            if id != "help" && id != "version" && arg.get_help().is_none() && arg.get_long_help().is_none() {
                missing.push(format!("{path} {id}"));
            }
            // clap prints a default it knows itself; the text must not say it again.
            let says_default = arg.get_help().is_some_and(|h| h.to_string().contains("[default:"));
            if says_default && !arg.get_default_values().is_empty() {
                missing.push(format!("{path} {id}: [default: ...] said twice"));
            }
        }
        for sub in cmd.get_subcommands() {
            walk(sub, &format!("{path} {}", sub.get_name()), missing);
        }
    }
    let cmd = mi20::cli::Cli::command();
    let mut missing = Vec::new();
    walk(&cmd, "mi20", &mut missing);
    assert!(missing.is_empty(), "options without help text: {missing:?}");
    let names: Vec<&str> = cmd.get_subcommands().map(|c| c.get_name()).collect();
    for shell in ["bash", "zsh", "fish"] {
        let o = run(&["completions", shell]);
        assert!(o.status.success(), "{}", stderr(&o));
        let script = stdout(&o);
        for name in &names {
            assert!(script.contains(name), "{shell} completions lack {name}");
        }
    }
    let o = run(&["man"]);
    assert!(o.status.success() && stdout(&o).starts_with(".ie") && stdout(&o).contains(".TH mi20 1") && stdout(&o).contains("Exit status"), "{}", stderr(&o));
    let dir = tmp();
    let o = run(&["man", "--dir", path_str(dir.path())]);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in &names {
        let page = std::fs::read_to_string(dir.path().join(format!("mi20-{name}.1"))).unwrap();
        assert!(page.contains(&format!(".TH mi20-{name} 1")), "{name}: {}", &page[..200.min(page.len())]);
    }
    let o = run(&["--help"]);
    assert!(stdout(&o).contains("Exit status:") && stdout(&o).contains("141"), "{}", stdout(&o));
    let o = run(&["play", "--help"]);
    assert_eq!(stdout(&o).matches("[default: 127.0.0.1:8765]").count(), 1, "{}", stdout(&o));
}

#[test]
fn replay_offers_only_the_slots_it_can_start_from() {
    use clap::CommandFactory as _;
    let cmd = mi20::cli::Cli::command();
    let replay = cmd.find_subcommand("replay").unwrap();
    let from = replay.get_arguments().find(|a| a.get_id() == "from").unwrap();
    let offered: Vec<String> = from.get_possible_values().iter().map(|v| v.get_name().to_owned()).collect();
    assert_eq!(offered, ["vision", "estimator", "strategy", "motion"]);
    let o = run(&["completions", "bash"]);
    let script = stdout(&o);
    let line = script.lines().find(|l| l.contains("vision estimator strategy motion")).expect("replay --from in the completions");
    assert!(!line.contains("world") && !line.contains("radio"), "{line}");
    let demo = concat!(env!("CARGO_MANIFEST_DIR"), "/logs/demo-seed7.mcap");
    for slot in ["world", "radio"] {
        let o = run(&["replay", demo, "--from", slot, "--dry-run"]);
        assert_eq!(o.status.code(), Some(2), "--from {slot}: {}", stderr(&o));
        assert!(stderr(&o).contains("possible values: vision, estimator, strategy, motion"), "{}", stderr(&o));
    }
}

/// `mi20 COMMAND > closed pipe`: the pipe's reader is gone before the
/// command starts, so its first line already meets a closed pipe.
fn into_a_closed_pipe(args: &[&str]) -> std::process::Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    crate::common::mi20().args(args).stdout(writer).stderr(std::process::Stdio::piped()).output().unwrap()
}

#[test]
fn every_command_that_prints_ends_with_141_into_a_closed_pipe_and_finishes_its_files_first() {
    use mi20::sim::camera::{CameraConfig, SyntheticCamera};
    let dir = tmp();
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    let demo = path_str(&demo).to_owned();
    let sql = concat!(env!("CARGO_MANIFEST_DIR"), "/analyses/own_goals_by_plan.sql");
    let img = SyntheticCamera::new(CameraConfig::default()).unwrap().render(&mi20::msg::v1::SimTruth::default(), 0).unwrap();
    let frame = in_dir(&dir, "frame.png");
    assert!(opencv::imgcodecs::imwrite(path_str(&frame), &img, &opencv::core::Vector::new()).unwrap());
    let out = |name: &str| path_str(&in_dir(&dir, name)).to_owned();
    let (rec, rep, cut, filt, rrd, html, fixed) =
        (out("rec.mcap"), out("rep.mcap"), out("cut.mcap"), out("filt.mcap"), out("v.rrd"), out("r.html"), out("fixed.mcap"));
    let commands: Vec<Vec<&str>> = vec![
        vec!["completions", "bash"],
        vec!["man"],
        vec!["info", &demo],
        vec!["cat", &demo],
        vec!["stats", &demo, &demo],
        vec!["diff", &demo, &demo],
        vec!["explain", &demo, "--robot", "1", "--at", "5"],
        vec!["fsm", "one-three-thesis"],
        vec!["analyze", &demo, sql],
        vec!["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--matches", "2", "--duration", "1"],
        vec!["vision", path_str(&frame)],
        vec!["calibrate", "dead-time", &demo],
        vec!["replay", &demo, "--from", "strategy", "--dry-run"],
        vec!["replay", &demo, "--from", "strategy", "--strategy", "ball-chaser", "-o", &rep],
        vec!["record", "--duration", "0.5", "-o", &rec],
        vec!["cut", &demo, "--from", "1", "--to", "2", "-o", &cut],
        vec!["filter", &demo, "--topic", "/sim/truth", "-o", &filt],
        vec!["view", &demo, "--save", &rrd],
        vec!["report", &demo, "-o", &html],
        vec!["recover", &demo, "-o", &fixed],
    ];
    for args in &commands {
        let o = into_a_closed_pipe(args);
        let err = stderr(&o);
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{args:?}: {err}");
        assert!(o.status.code() == Some(141) || o.status.signal() == Some(13), "{args:?}: {:?} {err}", o.status);
    }
    for log in [&rec, &rep, &cut, &filt, &fixed] {
        let o = run(&["info", log, "--json"]);
        assert!(o.status.success(), "{log}: {}", stderr(&o));
        let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(info["status"], "complete", "{log}: {info}");
    }
    for file in [&rrd, &html] {
        assert!(std::fs::metadata(file).map(|m| m.len() > 1000).unwrap_or(false), "{file} was not written");
    }
}

#[test]
fn tournament_shows_progress_on_a_terminal_and_keeps_intervals_to_what_a_measure_can_be() {
    use std::io::Read as _;
    // stderr on a terminal: the matches played so far are shown.
    let pty = nix::pty::openpty(None, None).unwrap();
    let o = crate::common::mi20()
        .args(["tournament", "--home", "ball-chaser", "--away", "one-three-thesis", "--matches", "4", "--duration", "2", "--json"])
        .stderr(std::process::Stdio::from(pty.slave))
        .output()
        .unwrap();
    assert!(o.status.success());
    let mut master = std::fs::File::from(pty.master);
    nix::fcntl::fcntl(&master, nix::fcntl::FcntlArg::F_SETFL(nix::fcntl::OFlag::O_NONBLOCK)).unwrap();
    let mut seen = Vec::new();
    let _ = master.read_to_end(&mut seen);
    let seen = String::from_utf8_lossy(&seen);
    assert!(seen.contains("/4 matches"), "no progress on the terminal: {seen:?}");
    // Counts never below 0, shares never above 1, whatever the t interval says.
    let t: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for side in ["home", "away"] {
        for count in ["goals_for", "goals_against", "own_goals", "shots_per_second", "long_dribbles_conceded"] {
            assert!(t[side][count]["low"].as_f64().unwrap() >= 0.0, "{side} {count}: {}", t[side][count]);
        }
        for share in ["possession", "penalty_area_two_share", "penalty_area_three_or_more_share"] {
            let e = &t[side][share];
            assert!(e["low"].as_f64().unwrap() >= 0.0 && e["high"].as_f64().unwrap() <= 1.0, "{side} {share}: {e}");
        }
    }
    // A script gets no progress, only the result.
    let o = run(&["tournament", "--home", "ball-chaser", "--away", "one-three-thesis", "--matches", "2", "--duration", "1"]);
    assert!(o.status.success() && !stderr(&o).contains("matches,"), "{}", stderr(&o));
    assert!(!stdout(&o).contains("inf") && !stdout(&o).contains("-0.000"), "{}", stdout(&o));
}

#[test]
fn stats_of_several_logs_prints_one_readable_row_each_whatever_the_terminal_width() {
    let demo = concat!(env!("CARGO_MANIFEST_DIR"), "/logs/demo-seed7.mcap");
    let legacy = concat!(env!("CARGO_MANIFEST_DIR"), "/logs/legacy-layout-seed3.mcap");
    for columns in ["40", "300"] {
        let o = crate::common::mi20().args(["stats", demo, legacy]).env("COLUMNS", columns).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let text = stdout(&o);
        let header = text.lines().find(|l| l.starts_with("log ")).unwrap_or_else(|| panic!("no table: {text}"));
        for column in ["duration s", "score h-a", "own goals h-a", "shots h-a", "shots/s home", "possession home", "stuck/min"] {
            assert!(header.contains(column), "{column} missing: {header}");
        }
        assert!(!text.contains('…') && !text.contains('┆'), "{text}");
        let rows: Vec<&str> = text.lines().skip_while(|l| !l.starts_with("log ")).skip(1).collect();
        assert_eq!(rows.len(), 3, "{text}");
        assert!(rows[0].starts_with(demo) && rows[1].starts_with(legacy) && rows[2].starts_with("total"), "{text}");
        assert!(rows[0].contains("20.0") && rows[2].contains("25.0"), "{text}");
    }
}

#[test]
fn a_cut_carries_the_field_drawn_once_before_its_window_to_its_start() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "3", "--vision", "truth"]);
    let cut = in_dir(&dir, "cut.mcap");
    let o = run(&["cut", path_str(&log), "--from", "1", "--to", "2", "-o", path_str(&cut)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let raw = raw_messages(&cut);
    for latched in mi20::display::LATCHED_CHANNELS {
        let original = on(&raw_messages(&log), latched);
        assert_eq!(original.len(), 1, "{latched} in the recording");
        let carried = on(&raw, latched);
        assert_eq!(carried.len(), 1, "{latched} in the cut");
        assert_eq!(carried[0].0, 1_000_000_000, "{latched} moved to the cut's start");
        assert_eq!(carried[0].1, original[0].1, "{latched}: the same bytes");
    }
    // Nothing else from before the window comes along.
    assert!(raw.iter().all(|(_, t, _)| (1_000_000_000..=2_000_000_000).contains(t)), "a message outside the window");
    assert_eq!(on(&raw, "/sim/truth").len(), on(&raw_messages(&log), "/sim/truth").iter().filter(|(t, _)| (1_000_000_000..=2_000_000_000).contains(t)).count());
}

#[test]
fn ctrl_z_halts_the_robots_before_the_process_stops_and_any_resume_halts_first() {
    let spawn = || {
        let pty = nix::pty::openpty(None, None).unwrap();
        let slave = nix::unistd::ttyname(&pty.slave).unwrap();
        let child = crate::common::mi20()
            .args(["radio", "--serial", slave.to_str().unwrap(), "--left", "100", "--right", "100"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        (child, pty)
    };
    let rows = crate::common::signal_table("radio", &spawn);
    assert_eq!(rows.len(), 7);
}
