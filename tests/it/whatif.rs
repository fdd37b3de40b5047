//! `mi20 whatif`: forks of a logged moment, played on in closed loop with a
//! changed team and with the recorded one, recorded as logs every reader
//! takes.

use std::path::Path;

use crate::common::*;

/// The truth of a log as (log time, ball, every robot by team and id).
fn truths(log: &Path) -> Vec<(u64, (f64, f64), Vec<((String, u64), (f64, f64))>)> {
    let o = run(&["cat", path_str(log), "--topic", "/sim/truth", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    stdout(&o)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let m = &v["message"];
            let ball = (m["ball"]["position"]["x_mm"].as_f64().unwrap(), m["ball"]["position"]["y_mm"].as_f64().unwrap());
            let robots = m["robots"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| ((r["team"].as_str().unwrap().to_owned(), r["robot_id"].as_u64().unwrap()), (r["pose"]["x_mm"].as_f64().unwrap(), r["pose"]["y_mm"].as_f64().unwrap())))
                .collect();
            (v["log_time_ns"].as_u64().unwrap(), ball, robots)
        })
        .collect()
}

#[test]
fn whatif_forks_a_moment_plays_both_teams_on_the_same_seeds_and_records_every_fork() {
    let dir = tmp();
    let log = record(&dir, "match.mcap", &["--duration", "20", "--seed", "12", "--no-images"]);
    let forks = in_dir(&dir, "forks");
    let args = ["whatif", path_str(&log), "--at", "8", "--home", "two-two-rotational", "--seeds", "3", "--jobs", "2", "-o", path_str(&forks), "--json"];
    let o = run(&[&args[..], &["--force"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let answer: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(answer["seeds"], 3);
    assert_eq!((answer["changed"]["forks"].as_u64(), answer["recorded"]["forks"].as_u64()), (Some(3), Some(3)));
    assert!(answer["verdict"].as_str().unwrap().contains("of 3 forks"), "{answer}");
    // The fork is at a frame: 8 s falls between two, so the one before.
    assert!((answer["at_s"].as_f64().unwrap() - 7.98).abs() < 1e-9, "{answer}");

    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(forks.join("whatif.json")).unwrap()).unwrap();
    assert_eq!(record["start_from"], "truth");
    assert_eq!(record["forks"].as_array().unwrap().len(), 6);
    for side in ["changed", "recorded"] {
        for seed in 1..=3 {
            let fork = forks.join(format!("fork-seed{seed}-{side}.mcap"));
            let o = run(&["info", path_str(&fork), "--json"]);
            assert!(o.status.success(), "{}: {}", fork.display(), stderr(&o));
            let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
            let home = info["run_config"]["strategy"]["home"]["name"].as_str().unwrap().to_owned();
            assert_eq!(home, if side == "changed" { "two-two-rotational" } else { "one-three-rotational" }, "{fork:?}");
            assert_eq!(info["metadata"]["mi20"]["whatif_side"], side);
            // The fork plays on from the frame after the fork.
            assert!((info["start_s"].as_f64().unwrap() - 8.01).abs() < 1e-6, "{}", info["start_s"]);
            assert!(run(&["stats", path_str(&fork)]).status.success());
        }
    }
    // The ghosts: every fork's ball over the recorded one, in a file the
    // official Rerun CLI reads.
    let rrd = forks.join("whatif.rrd");
    let v = rerun_cli(&["rrd", "verify", path_str(&rrd)]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let printed = String::from_utf8_lossy(&rerun_cli(&["rrd", "print", path_str(&rrd)]).stdout).into_owned();
    for entity in ["/field/whatif/recorded/ball", "/field/whatif/changed/seed1/ball", "/field/whatif/recorded/seed3/ball"] {
        assert!(printed.contains(entity), "{entity} missing from {printed}");
    }

    // `view` of the what-if's folder draws the recorded match with every
    // fork's ball over it, read from the forks' own logs; `view` of one
    // fork's log draws that fork with its siblings' ghosts.
    for (given, name) in [(forks.clone(), "folder.rrd"), (forks.join("fork-seed2-changed.mcap"), "fork.rrd")] {
        let rrd = in_dir(&dir, name);
        let shown = run(&["view", path_str(&given), "--save", path_str(&rrd)]);
        assert!(shown.status.success(), "{}", stderr(&shown));
        assert!(stdout(&shown).contains("ghosts:   6 forks from 7.98 s"), "{}", stdout(&shown));
        let printed = String::from_utf8_lossy(&rerun_cli(&["rrd", "print", path_str(&rrd)]).stdout).into_owned();
        for entity in ["/field/truth/ball", "/field/whatif/fork", "/field/whatif/changed/seed1/ball", "/field/whatif/recorded/seed3/ball"] {
            assert!(printed.contains(entity), "{name}: {entity} missing from {printed}");
        }
    }
    let folder = run(&["view", path_str(dir.path()), "--save", path_str(&in_dir(&dir, "x.rrd"))]);
    assert_eq!(folder.status.code(), Some(1));
    assert!(stderr(&folder).contains("is a folder without whatif.json"), "{}", stderr(&folder));

    // The same command gives the same forks, byte for byte.
    let before: Vec<Vec<u8>> = (1..=3).map(|s| std::fs::read(forks.join(format!("fork-seed{s}-changed.mcap"))).unwrap()).collect();
    let o2 = run(&[&args[..], &["--force"]].concat());
    assert!(o2.status.success(), "{}", stderr(&o2));
    assert_eq!(stdout(&o), stdout(&o2));
    for (s, bytes) in (1..=3).zip(before) {
        assert!(std::fs::read(forks.join(format!("fork-seed{s}-changed.mcap"))).unwrap() == bytes, "seed {s} differs on a second run");
    }
}

#[test]
fn a_fork_from_the_exact_state_follows_the_logged_match_at_first() {
    let dir = tmp();
    let log = record(&dir, "match.mcap", &["--duration", "12", "--seed", "21", "--no-images"]);
    let forks = in_dir(&dir, "forks");
    let o = run(&["whatif", path_str(&log), "--at", "6", "--for", "0.5", "--exact", "--away", "ball-chaser", "--seeds", "1", "-o", path_str(&forks)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let logged = truths(&log);
    let forked = truths(&forks.join("fork-seed1-recorded.mcap"));
    assert_eq!(forked.len(), 17, "0.5 s of frames");
    // Both pipelines ran over the two seconds before the fork and the
    // packets on the air arrive, so the first frames stand where the match
    // stood: within 2 mm a frame on, 10 mm three frames on (a fork of
    // seed 12 at 10 s that held the away motors instead of warming the
    // away team up was 47 mm off two frames on). The physics then drifts
    // (its contact solver starts afresh) and the match is chaotic, so only
    // the start is compared.
    for (k, (t, ball, robots)) in forked.iter().take(3).enumerate() {
        let bound = if k == 0 { 2.0 } else { 10.0 };
        let (_, b, r) = logged.iter().find(|(lt, _, _)| lt == t).expect("the same frame in the log");
        assert!((ball.0 - b.0).hypot(ball.1 - b.1) < bound, "ball at {t}: {ball:?} vs {b:?}");
        for (key, p) in robots {
            let (_, q) = r.iter().find(|(k, _)| k == key).unwrap();
            assert!((p.0 - q.0).hypot(p.1 - q.1) < bound, "robot {key:?} at {t}: {p:?} vs {q:?}");
        }
    }
}

#[test]
fn a_pixel_fork_hands_vision_the_camera_frames_raw_and_vision_reads_them() {
    let dir = tmp();
    let log = record(&dir, "match.mcap", &["--duration", "6", "--seed", "4"]);
    let forks = in_dir(&dir, "forks");
    let o = run(&["whatif", path_str(&log), "--at", "4", "--for", "1.5", "--exact", "--away", "ball-chaser", "--seeds", "1", "-o", path_str(&forks)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let fork = forks.join("fork-seed1-recorded.mcap");
    let info: serde_json::Value = serde_json::from_str(&stdout(&run(&["info", path_str(&fork), "--json"]))).unwrap();
    // The fork's run configuration says so, and its log holds the frames
    // as a recording of its run does: an H.264 stream of its own, from a
    // keyframe.
    let camera = &info["run_config"]["world"]["physics"]["camera"];
    assert_eq!(camera["raw_frames"], true, "{camera}");
    assert_eq!(info["metadata"]["mi20"]["vision"], "pixels");
    let channels = info["channels"].as_array().unwrap();
    let video = channels.iter().find(|c| c["topic"] == "/camera/video").unwrap();
    assert_eq!((video["schema"].as_str(), video["message_count"].as_u64()), (Some("foxglove.CompressedVideo"), Some(50)), "{video}");
    let frames = messages(&fork);
    let first = frames.iter().find(|(c, ..)| c == "/camera/video").unwrap();
    let first = <mi20::msg::foxglove::CompressedVideo as prost::Message>::decode(&first.2[..]).unwrap();
    assert!(mi20::camera::h264::is_keyframe(&first.data), "the fork's stream starts on a keyframe");
    // And replays through vision from its first frame.
    let replayed = in_dir(&dir, "fork-replayed.mcap");
    let o = run(&["replay", path_str(&fork), "--from", "vision", "-o", path_str(&replayed)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&run(&["stats", path_str(&replayed), "--format", "json"]))).unwrap();
    let again = &s["replayed_vision"]["against_truth"];
    assert!(again["identified_share"].as_f64().unwrap() >= 0.95, "vision on the decoded frames: {again}");
    assert_eq!(s["replayed_vision"]["frames_without_picture"], 0, "{}", s["replayed_vision"]);
    // Pixel vision read the raw frames: it found every robot and the ball.
    let s: serde_json::Value = serde_json::from_str(&stdout(&run(&["stats", path_str(&fork), "--format", "json"]))).unwrap();
    let truth = &s["vision"]["against_truth"];
    assert!(truth["identified_share"].as_f64().unwrap() >= 0.98, "{truth}");
    assert!(truth["ball_found_share"].as_f64().unwrap() >= 0.98, "{truth}");
    // The recorded match's own camera reads no raw frames.
    let recorded: serde_json::Value = serde_json::from_str(&stdout(&run(&["info", path_str(&log), "--json"]))).unwrap();
    assert!(recorded["run_config"]["world"]["physics"]["camera"].get("raw_frames").is_none());
}

#[test]
fn whatif_forks_a_log_without_truth_from_its_tracks_and_refuses_what_it_cannot_fork() {
    let dir = tmp();
    let log = record(&dir, "match.mcap", &["--duration", "15", "--seed", "12", "--no-images"]);
    let tracked = without_channels(&log, &in_dir(&dir, "tracked.mcap"), &["/sim/truth"]);
    let forks = in_dir(&dir, "forks");
    let o = run(&["whatif", path_str(&tracked), "--at", "6", "--home", "two-two-rotational", "--seeds", "2", "-o", path_str(&forks)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("started from the estimator's tracks"), "{}", stdout(&o));
    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(forks.join("whatif.json")).unwrap()).unwrap();
    assert_eq!(record["start_from"], "estimator");
    // The uncertainty of a tracked start is measured, never below the floor.
    assert!(record["spread"]["position_mm"].as_f64().unwrap() >= 1.0, "{record}");

    // After the end of the log there is nothing to fork.
    let o = run(&["whatif", path_str(&log), "--at", "40", "--home", "ball-chaser"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no truth, no estimator tracks and no vision at 40.00 s") && stderr(&o).contains("14.97 s"), "{}", stderr(&o));
    // A fork that changes nothing is refused before it plays.
    let o = run(&["whatif", path_str(&log), "--at", "5"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("name what changes"), "{}", stderr(&o));
    // A log another program wrote, of another league's field.
    let (foreign, _) = tracked_match(&dir);
    let o = run(&["whatif", path_str(&foreign), "--at", "5", "--home", "ball-chaser"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no run configuration") && stderr(&o).contains("--baseline"), "{}", stderr(&o));
    let o = run(&["whatif", path_str(&foreign), "--at", "5", "--home", "ball-chaser", "--baseline", "one-three-rotational"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("off the MiroSot 5v5 field"), "{}", stderr(&o));
}

/// Every message of a log as (channel, log time, the bytes as written).
fn messages(log: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(log).unwrap();
    mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap()).map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned())).collect()
}

#[test]
fn a_fork_from_kickoff_with_nothing_changed_plays_the_logged_match_on_bit_for_bit() {
    let dir = tmp();
    // With images: the synthetic camera's noise and pixel vision too.
    let log = record(&dir, "match.mcap", &["--duration", "6", "--seed", "5"]);
    let forks = in_dir(&dir, "forks");
    let o = run(&["whatif", path_str(&log), "--at", "3", "--for", "2", "--from-kickoff", "--first-seed", "5", "--seeds", "2", "--away", "two-two-wings", "-o", path_str(&forks), "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The display's own opening (the field's layout once, the state
    // machines' first lines) is the fork log's, not the match's.
    let display = |c: &str| c.starts_with("/scene/") || c == "/log";
    let logged = messages(&log);
    let fork = |name: &str| messages(&forks.join(name)).into_iter().filter(|(c, ..)| !display(c)).collect::<Vec<_>>();
    let same = fork("fork-seed5-recorded.mcap");
    let (first, last) = (same.first().unwrap().1, same.last().unwrap().1);
    assert_eq!((first, last), (3_030_000_000, 5_010_000_000), "the fork plays the 2 s after 3 s: 67 frames");
    let mut expected: Vec<_> = logged.into_iter().filter(|(c, t, _)| (first..=last).contains(t) && !display(c)).collect();
    let mut got = same.clone();
    expected.sort();
    got.sort();
    assert!(got.iter().any(|(c, ..)| c == "/camera/video") && got.iter().any(|(c, ..)| c == "/rf/packets"));
    assert_eq!(got.len(), expected.len());
    assert!(got == expected, "the recorded fork of the log's own seed is the logged match, message for message and byte for byte");
    // Another seed draws the camera's noise anew, and the changed opponent
    // plays otherwise: neither is the log.
    for other in ["fork-seed6-recorded.mcap", "fork-seed5-changed.mcap"] {
        let mut f = fork(other);
        f.sort();
        assert!(f != expected, "{other} should differ from the log");
    }
    // Foxglove's own classes decode a fork's display channels: its scenes
    // are its own, one per frame from the fork on.
    let changed = forks.join("fork-seed5-changed.mcap");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/foxglove_channels.py");
    let o = std::process::Command::new(python()).arg(script).arg(&changed).output().expect("python3 runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for (channel, schema) in mi20::display::CHANNELS {
        assert_eq!(v["schemas"][channel], schema, "{channel}");
    }
    assert_eq!(v["counts"]["/scene/field"].as_u64(), Some(67), "{}", v["counts"]);
    assert!(v["annotated_circles"].as_u64() > Some(67), "the robots vision found over the fork's images: {}", v["annotated_circles"]);

    // A log that is not one of our simulator's is refused.
    let filtered = in_dir(&dir, "no-truth.mcap");
    assert!(run(&["filter", path_str(&log), "--exclude", "/sim/truth", "-o", path_str(&filtered)]).status.success());
    let o = run(&["whatif", path_str(&filtered), "--at", "3", "--for", "1", "--from-kickoff", "--home", "two-two-rotational", "--seeds", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--from-kickoff re-runs a match of our simulator"), "{}", stderr(&o));
}
