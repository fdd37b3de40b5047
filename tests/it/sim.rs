//! The simulator and `mi20 record`, the main job: the full pipeline on
//! rendered pixels, determinism, the run-ahead world thread, the camera's
//! realism knobs, the referee and the options.

use std::path::{Path, PathBuf};

use crate::common::{in_dir, path_str, record, run, stderr, stdout, tmp};
use mi20::config::{RunConfig, StrategySource, WorldSetup};
use mi20::field::FRAME_PERIOD_NS;
use mi20::sim::kinematic::{HomeDriver, KinematicConfig};
use mi20::log::{Filter, LogFile, LoggedMsg};
use mi20::msg::v1::GameEventKind;
use mi20::msg::Msg;
use mi20::runtime::{Ctx, Runner, VecSink};

fn messages(path: &Path) -> Vec<LoggedMsg> {
    LogFile::open(path).unwrap().read_complete(&Filter::default()).unwrap()
}

fn stats(path: &Path) -> serde_json::Value {
    let o = run(&["stats", path_str(path), "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

#[test]
fn the_main_job_on_rendered_pixels_sees_our_robots_and_the_ball_and_repeats_itself() {
    let dir = tmp();
    let a = record(&dir, "a.mcap", &["--duration", "20", "--seed", "7"]);
    let s = stats(&a);
    let truth = &s["vision"]["against_truth"];
    println!("vision against truth: {truth}; score {}", s["teams"]);
    assert!(truth["identified_share"].as_f64().unwrap() >= 0.98, "{truth}");
    assert!(truth["ball_found_share"].as_f64().unwrap() >= 0.98, "{truth}");
    assert_eq!(truth["robot_frames"], 5 * 667);
    // Vision's health from the log alone.
    let v = &s["vision"];
    assert_eq!(v["expected_opponents"], 5, "{v}");
    assert!(v["expected_opponents_share"].as_f64().unwrap() >= 0.9 && (v["mean_opponents"].as_f64().unwrap() - 5.0).abs() < 0.2, "{v}");
    assert!(v["rejected_blobs"]["too_large"].is_u64() && v["rejected_blobs"]["unused_class"] == 0, "{v}");

    let b = record(&dir, "b.mcap", &["--duration", "20", "--seed", "7"]);
    let (ma, mb) = (messages(&a), messages(&b));
    assert_eq!(ma.len(), mb.len());
    assert!(ma == mb, "two runs of seed 7 differ");
    let o = run(&["info", path_str(&a), "--json"]);
    let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(info["metadata"]["mi20"]["vision"], "pixels");
    assert!(info["metadata"]["mi20"]["pipeline"].as_str().unwrap().contains("\"world\":\"physics\""));
}

/// The main job's match, on rendered pixels: our robots score against the
/// ball-chaser (acceptance of issue 6) within a minute, and vision keeps up.
/// The same seed played for a minute starts with exactly the 20 s match,
/// message for message.
#[test]
fn our_robots_score_against_the_ball_chaser_on_rendered_pixels() {
    let dir = tmp();
    let short = record(&dir, "short.mcap", &["--duration", "20", "--seed", "7"]);
    let s = stats(&short);
    println!("20 s, seed 7: {}", s["teams"]);
    assert!(s["vision"]["against_truth"]["identified_share"].as_f64().unwrap() >= 0.98);
    assert!(s["vision"]["against_truth"]["ball_found_share"].as_f64().unwrap() >= 0.98);
    let long = record(&dir, "long.mcap", &["--duration", "60", "--seed", "7"]);
    let s = stats(&long);
    println!("60 s, seed 7: {}", s["teams"]);
    assert!(s["teams"]["home"]["goals"].as_u64().unwrap() >= 1, "no home goal against the ball-chaser in a minute: {}", s["teams"]);
    let prefix: Vec<LoggedMsg> = messages(&long).into_iter().filter(|m| m.log_time_ns <= 666 * FRAME_PERIOD_NS).collect();
    assert!(prefix == messages(&short), "the first 20 s of the long match differ from the 20 s match");
}

/// Play `frames` frames with the world slot stepped in line, and with the
/// world on its own thread running ahead.
fn both_ways(run: &RunConfig, frames: u64) -> (Vec<(String, u64, Msg)>, Vec<(String, u64, Msg)>) {
    let registry = mi20::pipeline::registry();
    let mut in_line = Runner::new(mi20::pipeline::record_pipeline(&registry, run).unwrap(), "");
    let mut a = VecSink::default();
    for f in 0..frames {
        in_line.step(&Ctx::new(f, f * FRAME_PERIOD_NS), &[], &mut a).unwrap();
    }
    let mut ahead = mi20::pipeline::SimMatch::new(&registry, run, frames).unwrap();
    let mut b = VecSink::default();
    for f in 0..frames {
        ahead.step(f, &mut b).unwrap();
    }
    (a.messages, b.messages)
}

#[test]
fn the_world_thread_running_ahead_gives_the_same_match_as_the_world_in_line() {
    let physics = |dead_time_ms: f64| {
        let mut run = RunConfig::headless(3, StrategySource::builtin("one-three-rotational"), StrategySource::builtin("ball-chaser"));
        run.timing.dead_time_ms = dead_time_ms;
        run.finish()
    };
    let mut kinematic = physics(99.0);
    kinematic.world = WorldSetup::Kinematic { kinematic: KinematicConfig { home_driver: HomeDriver::Radio, ..KinematicConfig::default() } };
    for run in [physics(99.0), physics(0.0), physics(150.0), kinematic.finish()] {
        let what = format!("{} world, dead time {} ms", run.world.name(), run.timing.dead_time_ms);
        let (a, b) = both_ways(&run, 400);
        assert_eq!(a.len(), b.len(), "{what}");
        assert!(a == b, "{what}: the run-ahead world differs from the world in line");
    }
    assert_eq!(mi20::sim::ahead::frames_ahead(99_000_000, FRAME_PERIOD_NS), 3);
    assert_eq!(mi20::sim::ahead::frames_ahead(90_000_000, FRAME_PERIOD_NS), 2);
    assert_eq!(mi20::sim::ahead::frames_ahead(0, FRAME_PERIOD_NS), 0);
}

fn accuracy(path: &Path) -> f64 {
    stats(path)["vision"]["against_truth"]["identified_share"].as_f64().unwrap()
}

#[test]
fn vision_reads_a_distorted_lens_a_late_camera_and_motion_blur() {
    let dir = tmp();
    let sharp = record(&dir, "sharp.mcap", &["--duration", "3", "--seed", "5"]);
    let lens = record(&dir, "lens.mcap", &["--duration", "3", "--seed", "5", "--lens-k1", "-0.15"]);
    let late = record(&dir, "late.mcap", &["--duration", "3", "--seed", "5", "--camera-latency-ms", "60"]);
    let blur = record(&dir, "blur.mcap", &["--duration", "3", "--seed", "5", "--motion-blur-ms", "15"]);
    for (name, log) in [("sharp", &sharp), ("lens", &lens), ("late", &late), ("blur", &blur)] {
        let share = accuracy(log);
        println!("{name}: right id {:.1} %", share * 100.0);
        assert!(share >= 0.95, "{name}: {share}");
    }
    let image = |log: &Path, frame: usize| {
        messages(log)
            .into_iter()
            .filter_map(|m| match m.msg {
                Msg::CompressedVideo(v) => Some(v.data),
                _ => None,
            })
            .nth(frame)
            .unwrap()
    };
    // The camera's H.264 frames (record's default) differ where the pictures do.
    assert_ne!(image(&sharp, 50), image(&lens, 50), "the lens changed nothing");
    assert_ne!(image(&sharp, 50), image(&blur, 50), "motion blur changed nothing");
    let latencies: Vec<u64> = messages(&late)
        .into_iter()
        .filter_map(|m| match m.msg {
            Msg::CameraFrame(f) => Some(f.capture_latency_ns),
            _ => None,
        })
        .collect();
    assert!(!latencies.is_empty() && latencies.iter().all(|l| *l == 60_000_000));
}

#[test]
fn the_referee_plays_halves_and_ends_the_match() {
    let dir = tmp();
    let log = record(&dir, "halves.mcap", &["--duration", "10", "--half-s", "1.5", "--no-images"]);
    let events: Vec<(u64, i32, u32)> = messages(&log)
        .into_iter()
        .filter_map(|m| match m.msg {
            Msg::GameEvent(e) => Some((m.log_time_ns, e.kind, e.half)),
            _ => None,
        })
        .collect();
    let kinds: Vec<i32> = events.iter().map(|e| e.1).collect();
    for kind in [GameEventKind::MatchStart, GameEventKind::HalfStart, GameEventKind::HalfEnd, GameEventKind::KickOff, GameEventKind::MatchEnd] {
        assert!(kinds.contains(&(kind as i32)), "{kind:?} missing from {kinds:?}");
    }
    let end = events.iter().find(|e| e.1 == GameEventKind::MatchEnd as i32).unwrap();
    assert_eq!(end.2, 2);
    assert!((end.0 as f64 * 1e-9 - 3.0).abs() < 0.05, "match end at {} ns", end.0);
    // Recording stopped at the end of the match, not at --duration.
    let last = messages(&log).last().unwrap().log_time_ns;
    assert!(last as f64 * 1e-9 < 3.1, "recorded until {last} ns");
}

#[test]
fn record_options_camera_rate_opponent_and_bad_values() {
    let dir = tmp();
    let fast = record(&dir, "fast.mcap", &["--duration", "2", "--camera-fps", "50", "--away", "two-two-wings", "--no-images"]);
    let frames = messages(&fast).iter().filter(|m| m.channel == "/sim/truth").count();
    assert_eq!(frames, 100);
    let kinematic = record(&dir, "kin.mcap", &["--duration", "1", "--world", "kinematic", "--no-images"]);
    assert!(messages(&kinematic).iter().any(|m| m.channel == "/sim/truth"));
    for (args, needle) in [
        (vec!["--away", "no-such-strategy"], "no-such-strategy"),
        (vec!["--camera-fps", "1000"], "--camera-fps"),
        (vec!["--lens-k1", "3"], "lens_k1"),
        (vec!["--jpeg-quality", "0"], "--jpeg-quality"),
        (vec!["--half-s=-1"], "--half-s"),
    ] {
        let out = in_dir(&dir, "bad.mcap");
        let mut all = vec!["record", "--duration", "1", "-o", path_str(&out)];
        all.extend(args.iter().copied());
        let o = run(&all);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"));
    }
}

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")
}

/// Share of our robots' truth poses that `channel`'s snapshots report with
/// the right id within 40 mm.
fn right_ids(msgs: &[LoggedMsg], channel: &str) -> f64 {
    let truth: std::collections::BTreeMap<u64, &mi20::msg::v1::SimTruth> = msgs
        .iter()
        .filter_map(|m| match &m.msg {
            Msg::SimTruth(t) => Some((m.log_time_ns, t)),
            _ => None,
        })
        .collect();
    let (mut right, mut total) = (0, 0);
    for m in msgs.iter().filter(|m| m.channel == channel) {
        let Msg::Snapshot(s) = &m.msg else { continue };
        for r in truth[&m.log_time_ns].robots.iter().filter(|r| r.team == mi20::msg::v1::Team::Home as i32) {
            let p = r.pose.unwrap();
            total += 1;
            right += usize::from(s.robots.iter().any(|d| {
                d.robot_id == r.robot_id && d.seen && d.pose.is_some_and(|q| (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm) <= 40.0)
            }));
        }
    }
    right as f64 / total.max(1) as f64
}

#[test]
fn the_committed_demo_match_is_old_footage_that_replays_through_other_components() {
    let o = run(&["info", path_str(&demo()), "--json"]);
    assert!(o.status.success(), "logs/demo-seed7.mcap: {}", stderr(&o));
    let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(info["metadata"]["mi20"]["seed"], "7");
    let images = info["channels"].as_array().unwrap().iter().find(|c| c["topic"] == "/camera/image").cloned();
    assert_eq!(images.map(|c| c["message_count"].clone()), Some(serde_json::json!(667)), "{}", info["channels"]);

    let dir = tmp();
    let vision = in_dir(&dir, "vision.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "vision", "-o", path_str(&vision)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let replayed = messages(&vision);
    let share = right_ids(&replayed, "/replay/vision/snapshot");
    println!("vision re-run on the demo footage: {:.1} % right ids", share * 100.0);
    assert!(share >= 0.98, "{share}: if vision changed on purpose, regenerate the demo (logs/README.md)");

    let wings = in_dir(&dir, "wings.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "strategy", "--strategy", "two-two-wings", "-o", path_str(&wings)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let msgs = messages(&wings);
    let decisions = |channel: &str| msgs.iter().filter(|m| m.channel == channel).map(|m| &m.msg).collect::<Vec<_>>();
    let (recorded, swapped) = (decisions("/strategy/decisions"), decisions("/replay/strategy/decisions"));
    assert_eq!(recorded.len(), swapped.len());
    assert!(recorded != swapped, "another strategy made the same decisions");
}
