//! Analysis on old footage and on many matches: replaying the committed demo
//! log, statistics of a log written by another program, and tournaments.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{in_dir, path_str, run, stderr, stdout, tmp};

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")
}

/// The demo, written to `out` by the official Python MCAP writer
/// (`tests/python/rewrite_log.py` with `options`).
fn python_rewrite(out: &Path, options: &[&str]) {
    let python = std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/rewrite_log.py");
    let o = Command::new(&python).arg(&script).arg(demo()).arg(out).args(options).output().expect("python runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_str(&stdout(o)).unwrap()
}

#[test]
fn replaying_the_demo_with_its_own_strategy_diverges_nowhere_and_another_one_is_located() {
    let dir = tmp();
    let same = in_dir(&dir, "same.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "strategy", "-o", path_str(&same)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d = json(&run(&["diff", path_str(&same), "--json"]));
    assert!(d["diff"].is_object(), "{d}");
    assert!(d["diff"]["first_divergence"].is_null(), "{}", d["diff"]["first_divergence"]);

    let wings = in_dir(&dir, "wings.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "strategy", "--strategy", "two-two-wings", "-o", path_str(&wings)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d = json(&run(&["diff", path_str(&wings), "--json"]));
    let first = &d["diff"]["first_divergence"];
    assert_eq!(first["channel"], "/strategy/decisions", "{first}");
    assert!(first["time_s"].as_f64().is_some() && !first["robot_id"].is_null(), "{first}");
    let text = stdout(&run(&["diff", path_str(&wings)]));
    assert!(text.contains("first divergence") && text.contains("same plan"), "{text}");
}

#[test]
fn a_log_written_by_the_python_mcap_writer_gives_the_same_statistics() {
    let dir = tmp();
    let foreign = in_dir(&dir, "foreign.mcap");
    python_rewrite(&foreign, &[]);
    let ours = json(&run(&["stats", path_str(&demo()), "--format", "json"]));
    let theirs = json(&run(&["stats", path_str(&foreign), "--format", "json"]));
    assert_eq!(ours, theirs);
    assert!(ours["teams"]["home"]["possession"].as_f64().unwrap() > 0.0);
    // The foreign file's schemas are Python's own, not ours.
    let info = json(&run(&["info", path_str(&foreign), "--json"]));
    assert!(info["metadata"].get("mi20").is_none(), "{}", info["metadata"]);
}

#[test]
fn a_tournament_reports_both_strategies_with_intervals_and_a_verdict() {
    let o = run(&["tournament", "--home", "one-three-rotational", "--away", "ball-chaser", "--matches", "4", "--duration", "10", "--json"]);
    let t = json(&o);
    assert_eq!(t["matches"], 4);
    for side in ["home", "away"] {
        let s = &t[side];
        let (w, d, l) = (s["wins"].as_u64().unwrap(), s["draws"].as_u64().unwrap(), s["losses"].as_u64().unwrap());
        assert_eq!(w + d + l, 4);
        for key in ["goals_for", "goals_against", "shots_per_second", "possession"] {
            let e = &s[key];
            let (low, mean, high) = (e["low"].as_f64().unwrap(), e["mean"].as_f64().unwrap(), e["high"].as_f64().unwrap());
            assert!(low <= mean && mean <= high, "{side} {key}: {e}");
        }
    }
    assert_eq!(t["home"]["goals_for"]["mean"], t["away"]["goals_against"]["mean"]);
    assert!(t["home"]["stuck_per_minute"]["mean"].as_f64().unwrap() > 0.0);

    let text = stdout(&run(&["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--matches", "2", "--duration", "5"]));
    assert!(text.contains("verdict:") && text.contains("95 % CI"), "{text}");
    for (args, needle) in [(vec!["--away", "ball-chaser", "--matches", "1"], "--matches"), (vec!["--away", "nope"], "nope")] {
        let mut all = vec!["tournament", "--home", "ball-chaser", "--duration", "2"];
        all.extend(args);
        let o = run(&all);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
    }
}

#[test]
fn every_built_in_strategy_plays_away_and_the_deep_defence_stays_back() {
    for away in ["one-three-rotational", "one-three-thesis", "two-two-wings", "two-two-rotational", "ball-chaser", "deep-defence"] {
        let t = json(&run(&["tournament", "--home", "ball-chaser", "--away", away, "--matches", "2", "--duration", "8", "--json"]));
        assert_eq!(t["away"]["strategy"], away);
        assert_eq!(t["matches"], 2, "{away}: {t}");
    }
    // The wall keeps robots in front of its own goal far more of the time
    // than a team that chases.
    let t = json(&run(&["tournament", "--home", "ball-chaser", "--away", "deep-defence", "--matches", "2", "--duration", "20", "--json"]));
    let (chaser, deep) = (t["home"]["penalty_area_two_share"]["mean"].as_f64().unwrap(), t["away"]["penalty_area_two_share"]["mean"].as_f64().unwrap());
    let deep3 = t["away"]["penalty_area_three_or_more_share"]["mean"].as_f64().unwrap();
    assert!(deep + deep3 > chaser + 0.2, "deep-defence 2: {deep}, 3+: {deep3}; ball-chaser 2: {chaser}");
}

#[test]
fn four_slurm_shards_merged_give_the_json_of_one_run() {
    let dir = tmp();
    let shards = in_dir(&dir, "shards");
    let base = ["tournament", "--home", "one-three-rotational", "--away", "two-two-wings", "--matches", "10", "--duration", "6", "--jobs", "1", "--json"];
    // Four processes at once, each told its task by Slurm's variables
    // (an array of 1-4, as `sbatch --array=1-4` sets them).
    let children: Vec<_> = (1..=4)
        .map(|task| {
            crate::common::mi20()
                .args(base)
                .args(["--shard-from-env", "--export", path_str(&shards)])
                .env("SLURM_ARRAY_TASK_ID", task.to_string())
                .env("SLURM_ARRAY_TASK_MIN", "1")
                .env("SLURM_ARRAY_TASK_COUNT", "4")
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("mi20 starts")
        })
        .collect();
    for child in children {
        let o = child.wait_with_output().expect("mi20 runs");
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let mut names: Vec<String> = std::fs::read_dir(&shards).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["shard-0-of-4.parquet", "shard-1-of-4.parquet", "shard-2-of-4.parquet", "shard-3-of-4.parquet"]);
    let merged = run(&["tournament", "--merge", path_str(&shards), "--json"]);
    let whole = run(&base);
    assert!(merged.status.success() && whole.status.success(), "{}{}", stderr(&merged), stderr(&whole));
    assert_eq!(stdout(&merged), stdout(&whole));
    let t = json(&merged);
    assert_eq!(t["matches"], 10);
    assert!(t["home"]["shot_attempts_per_second"]["mean"].as_f64().is_some(), "{t}");
    // A shard played twice is refused, naming the seed.
    std::fs::copy(shards.join("shard-1-of-4.parquet"), shards.join("again.parquet")).unwrap();
    let o = run(&["tournament", "--merge", path_str(&shards)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is in two shards"), "{}", stderr(&o));
}

#[test]
fn replay_swaps_the_motion_and_the_vision_calibration_and_names_bad_ones() {
    let dir = tmp();
    let cal = in_dir(&dir, "hall.toml");
    // Colours as mi20's defaults but a stricter ball: vision re-run with it.
    std::fs::write(&cal, "our_colour = \"yellow\"\n").unwrap();
    let out = in_dir(&dir, "recal.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "vision", "--vision-calibration", path_str(&cal), "--motion", "thesis", "-o", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = json(&run(&["info", path_str(&out), "--json"]));
    let channels = info["channels"].as_array().unwrap();
    assert!(channels.iter().any(|c| c["topic"] == "/replay/vision/snapshot"), "{channels:?}");
    assert!(info["metadata"]["mi20"]["replay_run_config"].as_str().unwrap().contains("our_colour"), "{}", info["metadata"]);

    std::fs::write(&cal, "our_colour = \"red\"\n").unwrap();
    let o = run(&["replay", path_str(&demo()), "--from", "vision", "--vision-calibration", path_str(&cal), "-o", path_str(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("hall.toml") && stderr(&o).contains("red"), "{}", stderr(&o));
    // An implementation that does not exist is a wrong command line (2),
    // refused by the slot's own type with the names it has.
    let o = run(&["replay", path_str(&demo()), "--from", "strategy", "--motion", "warp-drive", "--dry-run"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("warp-drive") && stderr(&o).contains("thesis"), "{}", stderr(&o));
}

/// Shots counted from vision agree with shots counted from the truth on a
/// simulated 10-minute match (a short match has too few shots to tell).
#[test]
fn shots_seen_by_vision_agree_with_the_truth_over_ten_minutes() {
    let dir = tmp();
    let log = crate::common::record(&dir, "ten.mcap", &["--duration", "600", "--seed", "7"]);
    let s = json(&run(&["stats", path_str(&log), "--format", "json"]));
    let truth: u64 = ["home", "away"].iter().map(|t| s["teams"][t]["shots"].as_u64().unwrap()).sum();
    let vision: u64 = ["home", "away"].iter().map(|t| s["vision_shots"][t].as_u64().unwrap()).sum();
    println!("shots over ten minutes: truth {truth}, vision {vision}");
    assert!(truth >= 10, "too few shots to compare: {truth}");
    // Vision misses some shots: a ball struck in a frame where vision
    // lost it, or whose speed its noise keeps under the threshold. Seed 7
    // measured 36 of 40 with the thesis's stuck rule, 37 of 44 with the
    // robot model's (a different match).
    assert!(vision.abs_diff(truth) as f64 <= 0.2 * truth as f64, "vision {vision} vs truth {truth}");
    assert!(s["vision"]["against_truth"]["identified_share"].as_f64().unwrap() >= 0.98);
}

/// The rows of `mi20 analyze LOG SQL --format json`.
fn analysis_rows(log: &Path, sql: &str) -> Vec<serde_json::Value> {
    let sql = Path::new(env!("CARGO_MANIFEST_DIR")).join("analyses").join(sql);
    let v = json(&run(&["analyze", path_str(log), path_str(&sql), "--format", "json"]));
    v.as_array().cloned().unwrap_or_default()
}

#[test]
fn a_log_without_ground_truth_is_measured_from_vision_by_stats_and_every_shipped_analysis() {
    let dir = tmp();
    let log = crate::common::without_channels(&demo(), &in_dir(&dir, "no-truth.mcap"), &["/sim/truth"]);
    let stats = json(&run(&["stats", path_str(&log), "--format", "json"]));
    assert_eq!((stats["source"].as_str(), stats["goals_from"].as_str()), (Some("vision"), Some("referee")), "{stats}");
    let home_shots = stats["teams"]["home"]["shots"].as_u64().unwrap();
    assert!(home_shots > 0, "the demo's vision should see our shots: {stats}");
    assert_eq!(Some(home_shots), stats["vision_shots"]["home"].as_u64());
    let by_formation = analysis_rows(&log, "shots_per_second_by_formation.sql");
    assert_eq!(by_formation.iter().map(|r| r["shots"].as_u64().unwrap()).sum::<u64>(), home_shots, "{by_formation:?}");
    let stuck = analysis_rows(&log, "stuck_events_by_zone.sql");
    assert_eq!(stuck.iter().map(|r| r["stuck_events"].as_u64().unwrap()).sum::<u64>(), stats["stuck_events"]["count"].as_u64().unwrap());
    // Every loss of the ball followed by one of our shots has a row.
    let after_loss = analysis_rows(&log, "time_from_losing_the_ball_to_the_next_shot.sql");
    assert!(after_loss.iter().all(|r| r["seconds_to_next_shot"].as_f64().is_some_and(|s| s > 0.0)), "{after_loss:?}");
    // A log with poses only on /estimator/world is counted from it.
    let tracked = crate::common::without_channels(&demo(), &in_dir(&dir, "tracked.mcap"), &["/sim/truth", "/vision/snapshot"]);
    let t = json(&run(&["stats", path_str(&tracked), "--format", "json"]));
    assert_eq!(t["source"], "estimator", "{t}");
    assert!(t["duration_s"].as_f64().unwrap() > 19.0 && t["positions"].as_u64().unwrap() > 0, "{t}");
    assert_eq!(t["positions_off_field"], 0);
    let possession = t["teams"]["home"]["possession"].as_f64().unwrap() + t["teams"]["away"]["possession"].as_f64().unwrap();
    assert!(possession > 0.0, "{t}");
    // A query with nothing to count says which table was empty.
    let empty = in_dir(&dir, "goals.sql");
    std::fs::write(&empty, "SELECT * FROM stuck WHERE kind = 'NO_SUCH_KIND'").unwrap();
    let o = run(&["analyze", path_str(&log), path_str(&empty)]);
    assert!(o.status.success() && stderr(&o).contains("no rows"), "{}", stderr(&o));
}

#[test]
fn a_channel_another_program_added_is_listed_and_skipped_by_every_command() {
    let dir = tmp();
    let merged = in_dir(&dir, "merged.mcap");
    python_rewrite(&merged, &["--foreign-json", "/team/notes", "--with-metadata"]);
    let info = json(&run(&["info", path_str(&merged), "--json"]));
    let notes = info["channels"].as_array().unwrap().iter().find(|c| c["topic"] == "/team/notes").cloned().expect("listed");
    assert_eq!((notes["foreign"].as_bool(), notes["message_count"].as_u64()), (Some(true), Some(20)), "{notes}");
    assert!(info["problems"].as_array().unwrap().is_empty(), "{}", info["problems"]);
    assert!(stdout(&run(&["info", path_str(&merged)])).contains("not mi20's"));
    // The statistics are the demo's own.
    assert_eq!(json(&run(&["stats", path_str(&merged), "--format", "json"])), json(&run(&["stats", path_str(&demo()), "--format", "json"])));
    let replay = in_dir(&dir, "replay.mcap");
    for args in [
        vec!["view", path_str(&merged), "--save", path_str(&in_dir(&dir, "merged.rrd"))],
        vec!["replay", path_str(&merged), "--from", "strategy", "-o", path_str(&replay)],
        vec!["diff", path_str(&merged), path_str(&demo())],
        vec!["explain", path_str(&merged), "--robot", "1", "--at", "5"],
        vec!["calibrate", "dead-time", path_str(&merged)],
    ] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    // The replay keeps the channel, message for message, with its schema.
    let info = json(&run(&["info", path_str(&replay), "--json"]));
    let kept = info["channels"].as_array().unwrap().iter().find(|c| c["topic"] == "/team/notes").cloned().expect("kept by replay");
    assert_eq!((kept["schema"].as_str(), kept["message_count"].as_u64()), (Some("team.Note"), Some(20)), "{kept}");
}

/// RoboCup SSL division A's size, as a field file for `--field`.
const BIG_FIELD: &str = include_str!("../python/big_field.toml");

#[test]
fn a_tracked_match_on_a_bigger_field_follows_the_definitions_with_its_field_file() {
    let dir = tmp();
    let (log, want) = crate::common::tracked_match(&dir);
    // The script's own count: one shot each, home's on goal and in.
    assert_eq!((want["shots"]["home"].as_u64(), want["shots"]["away"].as_u64(), want["goals"]["home"].as_u64()), (Some(1), Some(1), Some(1)), "{want}");

    // Read as MiroSot, the positions are off the field, and stats says so.
    let o = run(&["stats", path_str(&log)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("positions lie off the 2200 x 1800 mm field"), "{}", stdout(&o));

    let field = in_dir(&dir, "ssl.toml");
    std::fs::write(&field, BIG_FIELD).unwrap();
    let got = json(&run(&["stats", path_str(&log), "--field", path_str(&field), "--format", "json"]));
    assert_eq!((got["source"].as_str(), got["goals_from"].as_str()), (Some("vision"), Some("vision crossings")), "{got}");
    assert_eq!(got["positions_off_field"], 0, "{got}");
    assert_eq!(got["field"]["length_mm"], 9000.0);
    // Its wall-clock times count from the first message.
    assert!((got["duration_s"].as_f64().unwrap() - 30.0).abs() < 0.05, "{got}");
    // `cat --json` decodes the other writer's messages through the schema
    // they carry: every frame, our six robots in each.
    let o = run(&["cat", path_str(&log), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stdout(&o).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 1800, "30 s at 60 frames a second");
    assert!(lines.iter().all(|l| l["topic"] == "/vision/snapshot" && l["message"]["robots"].as_array().is_some_and(|r| r.len() == 6)), "{}", lines[0]);
    assert_eq!(lines[0]["log_time_ns"], 0);
    let info = stdout(&run(&["info", path_str(&log)]));
    assert!(info.contains("started:   2025-07-15T10:00:00.000Z (log times are UTC)") && info.contains("(0.000 s to 29.983 s from the match start)"), "{info}");
    for team in ["home", "away"] {
        let t = &got["teams"][team];
        assert_eq!(t["shots"], want["shots"][team], "{team} shots: {got}");
        assert_eq!(t["shots_on_goal"], want["shots_on_goal"][team], "{team} shots on goal");
        assert_eq!(t["goals"], want["goals"][team], "{team} goals");
        let (p, q) = (t["possession"].as_f64().unwrap(), want["possession"][team].as_f64().unwrap());
        assert!((p - q).abs() < 1e-9, "{team} possession {p} against {q}");
    }
    // A name that is neither a known field nor a file says which fields are known.
    let o = run(&["stats", path_str(&log), "--field", "nope"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope") && stderr(&o).contains("mirosot-5v5"), "{}", stderr(&o));
    // A field file with a typo is refused, naming it.
    std::fs::write(&field, BIG_FIELD.replace("goal_width_mm", "goal_widht_mm")).unwrap();
    let o = run(&["stats", path_str(&log), "--field", path_str(&field)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("ssl.toml") && stderr(&o).contains("goal_widht_mm"), "{}", stderr(&o));
}

#[test]
fn dead_time_from_another_teams_identification_run_at_60_and_15_hz() {
    let dir = tmp();
    let python = std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/single_robot.py");
    let write = |name: &str, rate: &str, extra: &[&str]| {
        let log = in_dir(&dir, name);
        let o = Command::new(&python).arg(&script).arg(demo()).arg(&log).args([rate, "28"]).args(extra).output().expect("python runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        log
    };
    for rate in ["60", "15"] {
        let log = write(&format!("id{rate}.mcap"), rate, &[]);
        let e = json(&run(&["calibrate", "dead-time", path_str(&log), "--json"]));
        let ms = e["dead_time_ms"].as_f64().unwrap();
        assert!((ms - 28.0).abs() < 3.0, "{rate} Hz: {ms} ms against the 28 ms put in: {e}");
        assert_eq!(e["commands_at_frame_times"], false);
        let text = stdout(&run(&["calibrate", "dead-time", path_str(&log)]));
        assert!(text.contains(&format!("at {rate}.0 fps")) && text.contains("median gap"), "{text}");
    }
    // Commands stamped with their frame's time: the estimate counts from the
    // frame's exposure, so it is the script's 6 ms of processing plus the
    // 28 ms of dead time, and the output says so.
    let log = write("frames.mcap", "60", &["--stamp-at-frames"]);
    let e = json(&run(&["calibrate", "dead-time", path_str(&log), "--json"]));
    assert_eq!(e["commands_at_frame_times"], true, "{e}");
    let ms = e["dead_time_ms"].as_f64().unwrap();
    assert!((ms - 34.0).abs() < 3.0, "{ms} ms against 28 ms of dead time and 6 of processing: {e}");
    let text = stdout(&run(&["calibrate", "dead-time", path_str(&log)]));
    assert!(text.contains("warning: the commands' log times are the frames' times") && text.contains("processing time plus the radio's dead"), "{text}");
}

/// Parquet that mi20 writes opens in pyarrow 12 (before string views) and
/// in DuckDB, from a venv `.ci/install` makes.
#[test]
fn parquet_exports_open_in_pyarrow_12_and_duckdb() {
    let venv = std::env::var("MI20_PYARROW12_VENV").map(std::path::PathBuf::from).unwrap_or_else(|_| {
        std::path::PathBuf::from(std::env::var("HOME").unwrap()).join(".cache/mi20/pyarrow12")
    });
    let python = venv.join("bin/python");
    assert!(python.exists(), "{}: no pyarrow 12 venv; run .ci/install", venv.display());
    let dir = tmp();
    let export = in_dir(&dir, "export");
    let o = run(&["stats", path_str(&demo()), "--export", path_str(&export)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = in_dir(&dir, "summary.parquet");
    let o = run(&["stats", path_str(&demo()), "--format", "parquet", "-o", path_str(&summary)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let shard = in_dir(&dir, "shards");
    let o = run(&["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--matches", "2", "--duration", "5", "--shard", "0/1", "--export", path_str(&shard)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let script = r#"
import sys, glob, pyarrow, pyarrow.parquet as pq, duckdb
assert pyarrow.__version__ == "12.0.1", pyarrow.__version__
for path in sys.argv[1:]:
    t = pq.read_table(path)
    n = duckdb.sql(f"select count(*) from read_parquet('{path}')").fetchone()[0]
    assert n == t.num_rows, (path, n, t.num_rows)
    print(path.rsplit("/", 1)[-1], t.num_rows, t.num_columns)
"#;
    let mut files: Vec<String> = std::fs::read_dir(&export).unwrap().map(|e| e.unwrap().path().display().to_string()).collect();
    files.extend(std::fs::read_dir(&shard).unwrap().map(|e| e.unwrap().path().display().to_string()));
    files.push(path_str(&summary).to_owned());
    files.sort();
    let o = Command::new(&python).arg("-c").arg(script).args(&files).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = String::from_utf8_lossy(&o.stdout);
    println!("{read}");
    assert_eq!(read.lines().count(), files.len());
    assert!(read.lines().any(|l| l.starts_with("decisions.parquet 3335 ")), "{read}");

    // Typed columns, nulls, the match key and the frames table, as pyarrow
    // 12 and DuckDB see them.
    let worlds = mi20::log::LogFile::open(&demo()).unwrap().read(&mi20::log::Filter::topics(&[mi20::msg::Topic::EstimatorWorld])).unwrap().0;
    // One row per frame and robot the estimator tracks.
    let tracked: usize = worlds.iter().map(|m| match &m.msg {
        mi20::msg::Msg::WorldData(w) => w.robots.len() + w.opponents.len(),
        _ => 0,
    }).sum();
    let worlds = worlds.len();
    let copy = in_dir(&dir, "copy.mcap");
    let o = run(&["filter", path_str(&demo()), "--exclude", "/camera/image", "-o", path_str(&copy)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let copied = in_dir(&dir, "copied");
    let o = run(&["stats", path_str(&copy), "--export", path_str(&copied)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let script = r#"
import sys, pyarrow as pa, pyarrow.parquet as pq, duckdb
export, copied, worlds, tracked = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
m = pq.read_table(f"{export}/matches.parquet")
assert m.schema.field("duration").type == pa.duration("ns"), m.schema
assert m.schema.field("recorded_at_utc").type == pa.timestamp("ns"), m.schema
row = m.to_pylist()[0]
assert row["seed"] == 7 and row["home_strategy"] == "one-three-rotational" and row["away_strategy"] == "ball-chaser", row
assert row["our_colour"] == "yellow", row
assert (row["home_goals"], row["away_goals"]) is not None and row["match_start_utc"] is None, row
assert row["match_key"].startswith("mi20-"), row
# The key is the log's, not the file's: a filtered copy under another name has it too.
c = pq.read_table(f"{copied}/matches.parquet").to_pylist()[0]
assert c["match_key"] == row["match_key"] and c["log"] != row["log"], (c, row)
for table in ["shots", "goals", "stuck", "decisions", "possession_changes", "frames"]:
    t = pq.read_table(f"{export}/{table}.parquet")
    assert t.schema.field("t").type == pa.duration("ns"), (table, t.schema)
    assert t.schema.field("match_key").type in (pa.string(), pa.large_string()), (table, t.schema)
shots = pq.read_table(f"{export}/shots.parquet")
assert shots.schema.field("robot_id").nullable
goals = pq.read_table(f"{export}/goals.parquet")
assert goals.schema.field("own_goal").type == pa.bool_() and goals.schema.field("last_touch_robot_id").nullable, goals.schema
assert goals.num_rows == row["home_goals"] + row["away_goals"], (goals.num_rows, row)
frames = f"read_parquet('{export}/frames.parquet')"
n_frames, per_frame = duckdb.sql(f"select count(distinct frame), max(n) from (select frame, count(*) n from {frames} group by frame)").fetchone()
assert n_frames == worlds, (n_frames, worlds)
rows = duckdb.sql(f"select count(*) from {frames}").fetchone()[0]
assert rows == tracked and per_frame == 10, (rows, tracked, per_frame)
# Commands on our robots' rows, none on the opponents'.
home_cmd, away_cmd = duckdb.sql(f"select count(cmd_left_mm_s) filter (where team = 'home'), count(cmd_left_mm_s) filter (where team = 'away') from {frames}").fetchone()
assert home_cmd > 0.95 * worlds * 5 and away_cmd == 0, (home_cmd, away_cmd)
print("typed", rows)
"#;
    let o = Command::new(&python).arg("-c").arg(script).args([path_str(&export), path_str(&copied), &worlds.to_string(), &tracked.to_string()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("typed "));
}

#[test]
fn the_report_of_the_demo_opens_in_headless_chromium_and_asks_for_nothing() {
    let dir = tmp();
    let html = in_dir(&dir, "demo.html");
    let o = run(&["report", path_str(&demo()), "-o", path_str(&html)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("written:"), "{}", stdout(&o));
    let page = std::fs::read_to_string(&html).unwrap();
    // Nothing to fetch: the only URL is SVG's namespace.
    let urls: Vec<&str> = page
        .match_indices("://")
        .map(|(i, _)| {
            let scheme = page[..i].rfind(|c: char| !c.is_ascii_alphabetic()).map_or(0, |j| j + 1);
            &page[scheme..(i + 25).min(page.len())]
        })
        .collect();
    assert!(urls.iter().all(|u| u.starts_with("http://www.w3.org/2000/svg")), "{urls:?}");
    assert!(!urls.is_empty());

    let shot = in_dir(&dir, "demo.png");
    let node_path = std::env::var("MI20_NODE_PATH")
        .unwrap_or_else(|_| format!("{}/.cache/mi20/node/node_modules", std::env::var("HOME").unwrap()));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/js/report_check.cjs");
    let o = Command::new("node").arg(script).arg(&html).arg(&shot).env("NODE_PATH", &node_path).output().expect("node runs");
    assert!(o.status.success(), "headless Chromium (run .ci/install): {}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The page itself is the one request, and nothing failed or complained.
    assert_eq!(v["requests"], serde_json::json!([format!("file://{}", html.display())]), "{v}");
    assert_eq!(v["failed"], serde_json::json!([]));
    assert_eq!(v["errors"], serde_json::json!([]));
    assert_eq!(v["title"], format!("mi20: {}", demo().display()));
    // Shot map, stuck map, possession, ten heat maps, plans.
    assert!(v["svgs"].as_u64() >= Some(14), "{}", v["svgs"]);
    assert!(v["field_box"]["width"].as_f64() > Some(400.0), "{}", v["field_box"]);
    let stats: serde_json::Value = serde_json::from_slice(&run(&["stats", path_str(&demo()), "--format", "json"]).stdout).unwrap();
    let score = format!("{} – {}", stats["teams"]["home"]["goals"], stats["teams"]["away"]["goals"]);
    assert!(v["score"].as_str().is_some_and(|s| s.contains(&score)), "{} against {score}", v["score"]);
    assert!(std::fs::read(&shot).unwrap().starts_with(b"\x89PNG"));

    // A tournament: a summary of every match, then each.
    let cut = in_dir(&dir, "cut.mcap");
    assert!(run(&["cut", path_str(&demo()), "--from", "5", "--to", "10", "-o", path_str(&cut)]).status.success());
    let both = in_dir(&dir, "both.html");
    let o = run(&["report", path_str(&demo()), path_str(&cut), "-o", path_str(&both)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(&both).unwrap();
    assert!(page.contains("<title>mi20: 2 matches</title>") && page.contains("home won "), "a summary");
    assert_eq!(page.matches("<section>").count(), 2);
    // An existing page is not written over without --force.
    let o = run(&["report", path_str(&demo()), "-o", path_str(&both)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("both.html") && stderr(&o).contains("--force"), "{}", stderr(&o));
}

/// Seed 1's two minutes hold own goals of ours (on the tuning seeds, so
/// nothing is measured here that a held-out figure rests on): the shipped
/// analyses name the plan behind each and where it happened, and their
/// rows add up to `stats`.
#[test]
fn own_goals_by_plan_accounts_for_every_own_goal_stats_counts() {
    let dir = tmp();
    let log = crate::common::record(&dir, "own.mcap", &["--duration", "120", "--seed", "8", "--no-images"]);
    let stats = json(&run(&["stats", path_str(&log), "--format", "json"]));
    let ours = stats["teams"]["home"]["own_goals"].as_u64().expect("own goals");
    assert!(ours > 0, "seed 8 has own goals of ours: {stats}");
    let rows = analysis_rows(&log, "own_goals_by_plan.sql");
    assert_eq!(rows.iter().map(|r| r["own_goals"].as_u64().unwrap()).sum::<u64>(), ours, "{rows:?}");
    assert!(rows.iter().all(|r| r["plan"].as_str().is_some_and(|p| !p.is_empty() && p != "?")), "{rows:?}");
    // Own goal context: the same goals, one row each, with our robot within
    // contact of the ball at the last touch.
    let context = analysis_rows(&log, "own_goal_context.sql");
    assert_eq!(context.len() as u64, ours, "{context:?}");
    for r in &context {
        let at = |k: &str| r[k].as_f64().unwrap();
        assert!((at("x_mm") - at("ball_x_mm")).hypot(at("y_mm") - at("ball_y_mm")) < 100.0, "{r}");
        assert!(at("goal_t_s") >= at("last_touch_t_s"), "{r}");
    }
}

#[test]
fn a_log_another_program_wrote_replays_from_the_slots_the_user_names_with_defaults_said() {
    let dir = tmp();
    let (log, _) = crate::common::tracked_match(&dir);
    // Nothing named: refused, saying what to name.
    let o = run(&["replay", path_str(&log), "--from", "strategy", "--dry-run"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("has no mi20 run configuration") && stderr(&o).contains("--strategy NAME|FILE"), "{}", stderr(&o));
    // Named: it replays, and says which defaults it took (the frame rate is the log's own 60 Hz).
    let out = in_dir(&dir, "replayed.mcap");
    let o = run(&["replay", path_str(&log), "--from", "estimator", "--estimator", "smith", "--strategy", "ball-chaser", "-o", path_str(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("what was not named runs with defaults: motion thesis, a frame every 16.67 ms (the log's own)"), "{text}");
    let defaults = text.lines().find(|l| l.contains("runs with defaults")).unwrap();
    assert!(!defaults.contains("vision") && !defaults.contains("estimator") && !defaults.contains("strategy"), "{defaults}");
    let info: serde_json::Value = serde_json::from_str(&stdout(&run(&["info", path_str(&out), "--json"]))).unwrap();
    let channels = info["channels"].as_array().unwrap();
    let decisions = channels.iter().find(|c| c["topic"] == "/replay/strategy/decisions").expect("the replay's decisions");
    assert_eq!(decisions["message_count"], 1800);
    assert!(info["metadata"]["mi20"]["replay_defaults"].as_str().unwrap().contains("motion thesis"), "{}", info["metadata"]);
}

#[test]
fn opponents_keep_their_ids_through_kick_offs_and_shots_and_frames_name_them_alike() {
    let dir = tmp();
    // Seed 12 (not a held-out seed) has a goal each way in 40 s, so two
    // kick-offs, and three shots by the away team, with the JPEG frames it
    // was chosen on (vision reads what the codec leaves, and the match
    // follows what vision read).
    let log = in_dir(&dir, "m.mcap");
    let o = run(&["record", "--seed", "12", "--duration", "40", "--camera-codec", "jpeg", "-o", path_str(&log)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stats = json(&run(&["stats", path_str(&log), "--format", "json"]));
    let goals: u64 = ["home", "away"].iter().map(|t| stats["teams"][t]["goals"].as_u64().unwrap_or(0)).sum();
    assert!(goals >= 1, "the match needs a goal and its kick-off: {}", stats["teams"]);
    let sql = in_dir(&dir, "ids.sql");
    std::fs::write(
        &sql,
        "SELECT s.t_s, s.source, s.robot_id AS shot_id, f.robot_id AS frame_id, \
         SQRT((f.x_mm - f.ball_x_mm) * (f.x_mm - f.ball_x_mm) + (f.y_mm - f.ball_y_mm) * (f.y_mm - f.ball_y_mm)) AS d \
         FROM shots s JOIN frames f ON f.log = s.log AND f.t_s = s.t_s \
         WHERE s.team = 'away' AND f.team = 'away' AND f.x_mm IS NOT NULL AND f.ball_x_mm IS NOT NULL",
    )
    .unwrap();
    let rows = json(&run(&["analyze", path_str(&log), path_str(&sql), "--format", "json"]));
    let rows = rows.as_array().unwrap_or_else(|| panic!("{rows}"));
    // Per shot, the away track nearest the ball in that frame.
    let mut nearest: std::collections::BTreeMap<String, (f64, serde_json::Value, serde_json::Value)> = Default::default();
    for r in rows {
        let key = format!("{} {}", r["source"], r["t_s"]);
        let d = r["d"].as_f64().unwrap();
        if nearest.get(&key).is_none_or(|(best, _, _)| d < *best) {
            nearest.insert(key, (d, r["shot_id"].clone(), r["frame_id"].clone()));
        }
    }
    let agree = nearest.values().filter(|(_, shot, frame)| shot == frame).count();
    assert!(nearest.len() >= 3, "too few away shots to judge: {nearest:?}");
    assert!(agree * 4 >= nearest.len() * 3, "{agree} of {} away shots name the robot the frames name: {nearest:?}", nearest.len());
    // Never more opponents' ids than the five on the field.
    let ids = in_dir(&dir, "n.sql");
    std::fs::write(&ids, "SELECT COUNT(DISTINCT robot_id) AS n FROM frames WHERE team = 'away'").unwrap();
    let n = json(&run(&["analyze", path_str(&log), path_str(&ids), "--format", "json"]));
    assert_eq!(n[0]["n"], 5, "{n}");
}

#[test]
fn the_report_lists_the_goals_marks_them_on_a_timeline_and_sums_up_each_robot() {
    let dir = tmp();
    let log = in_dir(&dir, "m.mcap");
    let o = run(&["record", "--seed", "8", "--duration", "40", "--no-images", "-o", path_str(&log)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stats = json(&run(&["stats", path_str(&log), "--format", "json"]));
    let goals: u64 = ["home", "away"].iter().map(|t| stats["teams"][t]["goals"].as_u64().unwrap()).sum();
    let own: u64 = ["home", "away"].iter().map(|t| stats["teams"][t]["own_goals"].as_u64().unwrap()).sum();
    assert!(goals >= 1, "{}", stats["teams"]);
    let html = in_dir(&dir, "r.html");
    let o = run(&["report", path_str(&log), "-o", path_str(&html)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(&html).unwrap();
    let section = |title: &str| page.split(&format!("<h3>{title}</h3>")).nth(1).unwrap_or_else(|| panic!("no {title} section")).split("<h3>").next().unwrap().to_owned();
    // The goal list: one row a goal, own goals said.
    let list = section("Goals");
    assert_eq!(list.matches("<tr><td>").count() as u64, goals, "{list}");
    assert_eq!(list.matches("own goal").count() as u64, own, "{list}");
    // Goals and shots on the timeline.
    let timeline = section("Goals and shots over time");
    assert_eq!(timeline.matches("goal for ").count() as u64, goals, "{timeline}");
    let shots: u64 = ["home", "away"].iter().map(|t| stats["teams"][t]["shots"].as_u64().unwrap()).sum();
    assert_eq!(timeline.matches(" shot by ").count() as u64, shots, "{timeline}");
    // Each robot: ten rows, with distance run, touches and our robots'
    // time stuck; the touches are the statistics' own, robot by robot.
    let robots = section("Each robot");
    assert_eq!(robots.matches("<tr><td>").count(), 10, "{robots}");
    assert!(robots.contains("<td>home 0</td>") && robots.contains(" m</td>") && robots.contains("<th>touches</th>"), "{robots}");
    // The opponents too: plain `stats` names them by the tracker's ids, as
    // the report (which reads the tracks for its heat maps) does.
    let mut touched = 0;
    for team in ["home", "away"] {
        for (id, n) in stats["teams"][team]["touches_by_robot"].as_object().expect("touches by robot") {
            let n = n.as_u64().unwrap();
            touched += n;
            let row = robots.split(&format!("<tr><td>{team} {id}</td>")).nth(1).unwrap_or_else(|| panic!("no row for {team} {id}: {robots}"));
            assert!(row.split("</tr>").next().unwrap().contains(&format!("<td>{n}</td>")), "{team} {id} touched {n} times: {row}");
        }
    }
    assert!(touched > 0, "nobody touched the ball in 40 s: {}", stats["teams"]);
    // Plans as strips over time, and the stuck events summed up per robot,
    // not one row of coordinates each.
    assert!(section("Plans over time").matches("<text").count() == 5, "{}", section("Plans over time"));
    let stuck = section("Stuck events");
    assert!(!stuck.contains(") mm</td>") && stuck.matches("<tr><td>home ").count() <= 5, "{stuck}");
    // The shot map names its shooters.
    assert!(page.contains("shot by robot") || shots == 0, "no shooter named");
}


#[test]
fn a_python_written_log_without_a_data_crc_still_tells_damage_outside_its_messages() {
    let dir = tmp();
    let clean = in_dir(&dir, "python.mcap");
    python_rewrite(&clean, &["--with-metadata"]);
    let bytes = std::fs::read(&clean).unwrap();
    let records = crate::common::mcap_records(&bytes);
    let info = json(&run(&["info", path_str(&clean), "--json"]));
    assert_eq!(info["status"], "complete", "{}", info["problems"]);
    let index = records.iter().find(|r| r.1 == 0x07 && r.2 > 30).unwrap().0;
    let chunk = records.iter().filter(|r| r.1 == 0x06).nth(1).unwrap().0;
    // A message index entry's offset, a chunk's end time, and a message
    // index's opcode turned into one the format does not define.
    let damages: [(usize, u8, &str); 3] = [(index + 9 + 2 + 4 + 8 + 2, 0x10, "message index"), (chunk + 9 + 9, 0x01, "span log times"), (index, 0x20, "does not define")];
    let damaged = in_dir(&dir, "damaged.mcap");
    for (at, bit, said) in damages {
        let mut b = bytes.clone();
        b[at] ^= bit;
        std::fs::write(&damaged, &b).unwrap();
        let o = run(&["info", path_str(&damaged), "--json"]);
        assert_eq!(o.status.code(), Some(1), "{said}: {}", stderr(&o));
        let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(info["status"], "data damaged", "{said}: {}", info["problems"]);
        assert!(info["problems"].to_string().contains(said), "{said}: {}", info["problems"]);
        let o = run(&["stats", path_str(&damaged)]);
        assert!(o.status.success() && stderr(&o).contains("damaged"), "{said}: {}", stderr(&o));
    }
}

#[test]
fn a_run_configuration_that_does_not_read_is_said_by_every_reader() {
    let dir = tmp();
    // A log of this build's layout (the demo's is an earlier one), as the
    // official Python writer writes it again.
    let fresh = crate::common::record(&dir, "fresh.mcap", &["--duration", "2", "--no-images"]);
    let clean = in_dir(&dir, "python.mcap");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/rewrite_log.py");
    let python = std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let o = Command::new(&python).arg(&script).arg(&fresh).arg(&clean).arg("--with-metadata").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut bytes = std::fs::read(&clean).unwrap();
    // The Python writer keeps metadata outside the chunks and states no
    // data CRC: a flipped bit in a field's name is damage no CRC sees.
    let field = b"pursuit_speed_mm_s";
    let at = bytes.windows(field.len()).position(|w| w == field).expect("the run configuration's motion settings");
    bytes[at + 15] ^= 0x20;
    let damaged = in_dir(&dir, "damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let (d, out) = (path_str(&damaged), path_str(&in_dir(&dir, "out.mcap")).to_owned());
    for args in [vec!["stats", d], vec!["cat", d], vec!["filter", d, "--exclude", "/tf", "-o", &out, "--force"], vec!["recover", d, "-o", &out, "--force"]] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("is not a run configuration") && stderr(&o).contains("cannot be replayed"), "{args:?}: {}", stderr(&o));
    }
    let o = run(&["replay", d, "--from", "strategy", "-o", &out, "--force"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
}
