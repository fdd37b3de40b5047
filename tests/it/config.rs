//! The run configuration travels in every log: a replay rebuilds what ran
//! from the log alone, whatever happened to the files since; an override
//! changes only what it names; derived settings follow the dead time and the
//! frame rate; old logs still replay.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use crate::common::{in_dir, path_str, record, run, stderr, stdout, tmp};
use mi20::config::{RunConfig, StrategySource, METADATA_KEY};
use mi20::log::{Filter, LogFile, LogWriter, RecordingMeta, WriterOptions, METADATA_NAME};

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_str(&stdout(o)).unwrap()
}

fn info(path: &Path) -> serde_json::Value {
    json(&run(&["info", path_str(path), "--json"]))
}

/// Replay `log` from `from` with `extra` options and return `mi20 diff`'s
/// first divergence (null when the recomputed channels equal the recorded).
fn divergence(dir: &tempfile::TempDir, log: &Path, from: &str, extra: &[&str]) -> serde_json::Value {
    let out = in_dir(dir, &format!("replay-{from}-{}.mcap", extra.len()));
    // Each call replaces the output of the one before.
    let mut args = vec!["replay", path_str(log), "--from", from, "-o", path_str(&out), "--force"];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "replay {args:?}: {}", stderr(&o));
    let d = json(&run(&["diff", path_str(&out), "--json"]));
    assert!(d["diff"].is_object(), "{d}");
    d["diff"]["first_divergence"].clone()
}

fn builtin(name: &str) -> &'static str {
    mi20::strategy::file::BUILTIN.iter().find(|(n, _)| *n == name).unwrap().1
}

/// A strategy that is not one-three-rotational, under the name `name`: a
/// replay that ran anything but the log's own copy would diverge from the
/// first frame.
fn custom_strategy(name: &str) -> String {
    let text = builtin("two-two-wings");
    let renamed = text.replacen("name = \"two-two-wings\"", &format!("name = \"{name}\""), 1);
    assert_ne!(renamed, text);
    renamed
}

#[test]
fn a_log_recorded_with_a_strategy_file_replays_without_divergence_after_the_file_is_deleted() {
    let dir = tmp();
    let file = in_dir(&dir, "my.toml");
    std::fs::write(&file, custom_strategy("my-wings")).unwrap();
    let log = record(&dir, "m.mcap", &["--duration", "4", "--seed", "5", "--no-images", "--home", path_str(&file)]);
    std::fs::remove_file(&file).unwrap();
    let i = info(&log);
    assert_eq!(i["run_config"]["strategy"]["home"]["name"], "my-wings");
    assert_eq!(i["run_config"]["strategy"]["home"]["toml"].as_str(), Some(custom_strategy("my-wings").as_str()));
    assert!(i["run_config"]["strategy"]["home"]["content_hash"].as_str().unwrap().starts_with("sha256:"));
    for from in ["estimator", "strategy", "motion"] {
        assert!(divergence(&dir, &log, from, &[]).is_null(), "--from {from} diverged");
    }
    // Today's built-in is another strategy: running it instead does diverge.
    assert!(!divergence(&dir, &log, "strategy", &["--strategy", "one-three-rotational"]).is_null());
}

/// A copy of `log` whose run configuration has `edit` applied, as a build
/// that wrote it would have: the messages are copied unchanged.
fn with_run_config(log: &Path, out: &Path, edit: impl Fn(&mut RunConfig)) {
    let file = LogFile::open(log).unwrap();
    let (msgs, report) = file.read(&Filter::default()).unwrap();
    let mut meta = report.metadata[METADATA_NAME].clone();
    let mut config = RunConfig::from_json("log", &meta[METADATA_KEY]).unwrap();
    edit(&mut config);
    meta.insert(METADATA_KEY.to_owned(), config.to_json());
    let mut w = LogWriter::new(out, Cursor::new(Vec::new()), &RecordingMeta { entries: meta }, WriterOptions::default()).unwrap();
    for m in &msgs {
        w.write(m.log_time_ns, &m.msg).unwrap();
    }
    std::fs::write(out, w.finish().unwrap().into_inner()).unwrap();
}

#[test]
fn a_log_replays_as_it_ran_after_a_built_in_strategy_is_edited() {
    // Record with a strategy text, then mark it in the log as the built-in
    // one-three-rotational of the build that ran: to this build, that
    // built-in has since been edited (its text is today's, not the log's).
    let dir = tmp();
    let file = in_dir(&dir, "then.toml");
    std::fs::write(&file, custom_strategy("one-three-rotational")).unwrap();
    let recorded = record(&dir, "then.mcap", &["--duration", "4", "--seed", "6", "--no-images", "--home", path_str(&file)]);
    let log = in_dir(&dir, "builtin-then.mcap");
    with_run_config(&recorded, &log, |c| c.strategy.home.origin = "builtin:one-three-rotational".to_owned());
    let stored = info(&log)["run_config"]["strategy"]["home"].clone();
    assert_eq!(stored["origin"], "builtin:one-three-rotational");
    assert_ne!(stored["content_hash"].as_str(), Some(StrategySource::builtin("one-three-rotational").content_hash.as_str()));
    assert!(divergence(&dir, &log, "strategy", &[]).is_null(), "the replay did not run the log's own text");
    assert!(!divergence(&dir, &log, "strategy", &["--strategy", "one-three-rotational"]).is_null());
    // A stored text that no longer matches its hash is refused, naming it.
    let tampered = in_dir(&dir, "tampered.mcap");
    with_run_config(&recorded, &tampered, |c| c.strategy.home.toml.push_str("\n# edited by hand\n"));
    let o = run(&["replay", path_str(&tampered), "--from", "strategy", "--dry-run"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("tampered.mcap") && stderr(&o).contains("does not match its hash"), "{}", stderr(&o));
}

#[test]
fn an_override_replaces_only_what_it_names_and_info_shows_both() {
    let dir = tmp();
    let log = record(&dir, "m.mcap", &["--duration", "2", "--seed", "4", "--no-images"]);
    let out = in_dir(&dir, "wings.mcap");
    let o = run(&["replay", path_str(&log), "--from", "strategy", "--strategy", "two-two-wings", "-o", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("override: strategy one-three-rotational"), "{}", stdout(&o));
    let i = info(&out);
    let (mut original, mut replayed) = (i["run_config"].clone(), i["replay_run_config"].clone());
    assert_eq!(original["strategy"]["home"]["name"], "one-three-rotational");
    assert_eq!(replayed["strategy"]["home"]["name"], "two-two-wings");
    original["strategy"]["home"] = serde_json::Value::Null;
    replayed["strategy"]["home"] = serde_json::Value::Null;
    assert_eq!(original, replayed, "the replay changed more than the strategy");
    let overrides = i["replay_overrides"].as_array().unwrap();
    assert_eq!(overrides.len(), 1, "{overrides:?}");
    assert!(overrides[0].as_str().unwrap().contains("-> two-two-wings (builtin:two-two-wings, sha256:"), "{overrides:?}");
    let text = stdout(&run(&["info", path_str(&out)]));
    assert!(text.contains("replayed with:") && text.contains("override: strategy"), "{text}");
}

#[test]
fn the_stuck_window_follows_the_dead_time_and_the_camera_rate_and_calibration_states_the_logs_frame_period() {
    let dir = tmp();
    let log = record(&dir, "fast.mcap", &["--duration", "8", "--seed", "2", "--no-images", "--dead-time-ms", "150", "--camera-fps", "60"]);
    let i = info(&log);
    let c = &i["run_config"];
    assert_eq!(c["timing"]["frame_period_ns"], 16_666_667);
    assert_eq!(c["motion"]["config"]["stuck"]["dead_time_frames"], 9);
    assert_eq!(c["estimator"]["config"]["dead_time_ms"], 150.0);
    assert_eq!(c["world"]["physics"]["dead_time_ms"], 150.0);
    let o = run(&["calibrate", "dead-time", path_str(&log)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("at 60.0 fps, a frame every 16.67 ms from the log's run configuration"), "{text}");
    let v = json(&run(&["calibrate", "dead-time", path_str(&log), "--json"]));
    assert_eq!(v["frame_period_ns"], 16_666_667);
    let frames = v["dead_time_ms"].as_f64().unwrap() / 16.666_667;
    assert!((frames - 9.0).abs() < 1.0, "{v}");
}

#[test]
fn a_misspelt_plan_attribute_is_refused_with_file_line_and_plan() {
    let dir = tmp();
    let file = in_dir(&dir, "typo.toml");
    let typo = builtin("one-three-thesis").replacen("\nplan = \"PEN_DEFENDER\"", "\nplan = \"PEN_DEFENDER\"\nattributes = { line_stpe_mm = 140 }", 1);
    assert!(typo.contains("line_stpe_mm"));
    std::fs::write(&file, typo).unwrap();
    let o = run(&["record", "--duration", "1", "--no-images", "--home", path_str(&file), "-o", path_str(&in_dir(&dir, "x.mcap"))]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("typo.toml:") && e.contains("PEN_DEFENDER") && e.contains("line_stpe_mm"), "{e}");
    assert!(!in_dir(&dir, "x.mcap").exists(), "a refused run left a log");
}

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")
}

fn legacy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/legacy-layout-seed3.mcap")
}

#[test]
fn logs_of_the_previous_metadata_layout_replay_without_divergence() {
    let dir = tmp();
    for log in [demo(), legacy()] {
        let meta = LogFile::open(&log).unwrap().scan(|_| Ok(())).unwrap().metadata;
        assert!(!meta[METADATA_NAME].contains_key(METADATA_KEY), "{}: not a log of the previous layout", log.display());
        let i = info(&log);
        assert!(i["run_config"]["strategy"]["home"]["origin"].as_str().unwrap().contains("resolved when this log was read"), "{i}");
        for from in ["estimator", "strategy", "motion"] {
            assert!(divergence(&dir, &log, from, &[]).is_null(), "{} --from {from} diverged", log.display());
        }
    }
    // The demo has images, recorded by the vision of its day: today's
    // vision, re-run on its footage, reads it as well against the truth.
    let out = in_dir(&dir, "replay-vision.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "vision", "-o", path_str(&out), "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let msgs = LogFile::open(&out).unwrap().read_complete(&mi20::log::Filter::default()).unwrap();
    let truth: std::collections::BTreeMap<u64, mi20::msg::v1::SimTruth> = msgs
        .iter()
        .filter_map(|m| match &m.msg {
            mi20::msg::Msg::SimTruth(t) => Some((m.log_time_ns, t.clone())),
            _ => None,
        })
        .collect();
    let (mut robots, mut right) = (0, 0);
    for m in msgs.iter().filter(|m| m.channel == "/replay/vision/snapshot") {
        let (mi20::msg::Msg::Snapshot(s), Some(t)) = (&m.msg, truth.get(&m.log_time_ns)) else { continue };
        for r in t.robots.iter().filter(|r| r.team == mi20::msg::v1::Team::Home as i32) {
            robots += 1;
            let p = r.pose.unwrap();
            right += u32::from(s.robots.iter().any(|d| d.robot_id == r.robot_id && d.seen && d.pose.is_some_and(|q| (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm) < 40.0)));
        }
    }
    assert_eq!(robots, 5 * 667);
    assert!(f64::from(right) >= 0.99 * f64::from(robots), "today's vision on the demo's footage: {right} of {robots}");
}
