//! Rerun: `mi20 view` and `record --rerun`, checked with the official
//! `rerun` CLI (pip rerun-sdk of the pinned version, installed by
//! `.ci/install`).

use std::path::{Path, PathBuf};

use crate::common::{in_dir, path_str, rerun_cli, run, stderr, stdout, tmp};

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")
}

fn printed(rrd: &Path) -> String {
    let o = rerun_cli(&["rrd", "print", path_str(rrd)]);
    assert!(o.status.success(), "rerun rrd print: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn recording_id(print: &str) -> String {
    // StoreId(Recording, "mi20", "<id>")
    let at = print.find("Recording,").expect("a recording store");
    print[at..].split('"').nth(3).expect("recording id").to_owned()
}

#[test]
fn view_writes_an_rrd_of_the_demo_match_that_the_official_rerun_cli_verifies() {
    let dir = tmp();
    let rrd = in_dir(&dir, "demo.rrd");
    let o = run(&["view", path_str(&demo()), "--save", path_str(&rrd)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("667 frames"), "{}", stdout(&o));
    let v = rerun_cli(&["rrd", "verify", path_str(&rrd)]);
    assert!(v.status.success(), "rerun rrd verify: {}{}", String::from_utf8_lossy(&v.stdout), String::from_utf8_lossy(&v.stderr));
    let print = printed(&rrd);
    for entity in [
        "/field/lines",
        "/field/robots/home/0",
        "/field/robots/away/4",
        "/field/ball",
        "/field/ball/trail",
        "/field/targets/2",
        "/camera/image",
        "/camera/blobs",
        "/camera/robots",
        "/plots/speed/2/commanded",
        "/plots/speed/2/observed",
        "/plots/ball_speed",
        "/fsm/2",
        "/decisions",
        "/events",
    ] {
        assert!(print.contains(entity), "{entity} missing from the .rrd");
    }
    assert!(print.contains("Blueprint"), "no blueprint in the .rrd");

    // A replay's output shares the recording id, so it opens as a layer
    // over the original; a window and one robot are accepted too.
    let replay = in_dir(&dir, "wings.mcap");
    let o = run(&["replay", path_str(&demo()), "--from", "strategy", "--strategy", "two-two-wings", "-o", path_str(&replay)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let layer = in_dir(&dir, "wings.rrd");
    let o = run(&["view", path_str(&replay), "--save", path_str(&layer), "--from", "5", "--to", "10", "--robot", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let layer_print = printed(&layer);
    assert_eq!(recording_id(&print), recording_id(&layer_print));
    assert!(layer_print.contains("/replay/decisions"));
    assert!(!layer_print.contains("/plots/speed/3/commanded"), "--robot 2 still drew robot 3");
}

#[test]
fn connecting_to_a_viewer_that_is_not_running_is_a_clear_error_not_a_hang() {
    // A port nothing listens on: bind one, then close it.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let o = run(&["view", path_str(&demo()), "--connect", &url]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("no Rerun viewer is listening") && err.contains(&url), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn record_streams_to_rerun_while_the_match_runs_and_bad_input_is_named() {
    let dir = tmp();
    let (log, rrd) = (in_dir(&dir, "m.mcap"), in_dir(&dir, "m.rrd"));
    let o = run(&["record", "--duration", "2", "-o", path_str(&log), "--rerun", "--save", path_str(&rrd)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("rerun:"), "{}", stdout(&o));
    let v = rerun_cli(&["rrd", "verify", path_str(&rrd)]);
    assert!(v.status.success());
    let print = printed(&rrd);
    assert!(print.contains("/field/robots/home/1") && print.contains("/camera/image"));
    let o = rerun_cli(&["rrd", "print", "-vv", path_str(&rrd)]);
    let tables = String::from_utf8_lossy(&o.stdout);
    assert!(tables.contains("index_name: frame") && tables.contains("index_name: log_time"), "the frame and log_time timelines are missing");
    // The log is whole whatever the viewer did.
    let o = run(&["info", path_str(&log)]);
    assert!(o.status.success(), "{}", stderr(&o));

    let junk = in_dir(&dir, "junk.mcap");
    std::fs::write(&junk, b"not a log").unwrap();
    let o = run(&["view", path_str(&junk), "--save", path_str(&in_dir(&dir, "j.rrd"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("junk.mcap"), "{}", stderr(&o));
    let o = run(&["view", path_str(&demo()), "--save", path_str(&in_dir(&dir, "x.rrd")), "--from", "9", "--to", "3"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--to"), "{}", stderr(&o));
}

#[test]
fn a_log_without_ground_truth_still_shows_its_robots_and_ball() {
    let dir = tmp();
    let log = crate::common::without_channels(&demo(), &in_dir(&dir, "no-truth.mcap"), &["/sim/truth"]);
    let rrd = in_dir(&dir, "no-truth.rrd");
    let o = run(&["view", path_str(&log), "--save", path_str(&rrd)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let print = printed(&rrd);
    for entity in ["/field/robots/home/0", "/field/robots/home/0/predicted", "/field/robots/away/0", "/field/ball", "/field/vision/robots", "/field/vision/ball"] {
        assert!(print.contains(entity), "{entity} missing from the .rrd of a log without /sim/truth");
    }
    assert!(!print.contains("/field/truth"), "a truth layer from a log without truth");
    // Every frame holds the robots and the ball: the rows of those
    // entities, as the official CLI counts them, are the frames drawn.
    let frames: usize = stdout(&o).split_whitespace().skip_while(|w| *w != "drawn:").nth(1).and_then(|n| n.parse().ok()).expect("frames drawn");
    let o = rerun_cli(&["rrd", "print", "-vv", path_str(&rrd)]);
    let tables = String::from_utf8_lossy(&o.stdout).into_owned();
    for entity in ["/field/robots/home/0", "/field/ball"] {
        assert_eq!(rows_of(&tables, entity), frames, "{entity}: one row per frame");
    }
}

/// The rows the chunks of `entity` hold, from `rerun rrd print -vv`, whose
/// chunk lines read `Chunk(ID) with N rows (SIZE) - ENTITY - `.
fn rows_of(tables: &str, entity: &str) -> usize {
    tables
        .lines()
        .filter(|line| line.starts_with("Chunk("))
        .filter(|line| line.split(" - ").nth(1).is_some_and(|e| e.trim() == entity))
        .filter_map(|line| line.split(" with ").nth(1)?.split(' ').next()?.parse::<usize>().ok())
        .sum()
}

#[test]
fn rerun_s_own_mcap_import_draws_the_robots_the_ball_and_the_log_lines() {
    // Without mi20: `rerun mcap convert` on a recorded log. Rerun 0.36 turns
    // the point clouds into Points3D, /tf into Transform3D and /log into a
    // TextLog; SceneUpdate and ImageAnnotations stay undecoded message
    // trees (README, "Foxglove and other viewers").
    let dir = tmp();
    let log = crate::common::record(&dir, "m.mcap", &["--duration", "2"]);
    let rrd = in_dir(&dir, "m.rrd");
    let o = rerun_cli(&["mcap", "convert", path_str(&log), "-o", path_str(&rrd)]);
    assert!(o.status.success(), "rerun mcap convert: {}", String::from_utf8_lossy(&o.stderr));
    let print = printed(&rrd);
    let columns = |entity: &str| -> String {
        print
            .lines()
            .filter(|l| l.starts_with("Chunk(") && l.split(" - ").nth(1) == Some(entity))
            .filter_map(|l| l.split("data columns: ").nth(1))
            .filter(|c| !c.contains("McapChannel:"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for entity in ["/scene/points", "/scene/lines"] {
        let c = columns(entity);
        assert!(c.contains("Points3D:positions") && c.contains("Points3D:colors"), "{entity}: {c}");
    }
    assert!(columns("/log").contains("TextLog:text"), "{}", columns("/log"));
    assert!(columns("/tf").contains("Transform3D:parent_frame"), "{}", columns("/tf"));
    // The H.264 camera (record's default) as a VideoStream of Rerun's own.
    assert!(columns("/camera/video").contains("VideoStream:sample") && columns("/camera/video").contains("VideoStream:codec"), "{}", columns("/camera/video"));
}

#[test]
fn every_drawing_follows_the_field_the_user_gives() {
    let dir = tmp();
    let (log, _) = crate::common::tracked_match(&dir);
    let field = in_dir(&dir, "ssl.toml");
    std::fs::write(&field, include_str!("../python/big_field.toml")).unwrap();

    // Rerun: the SSL field's lines (x +-4500, goals 180 deep), robots 180 mm across.
    let rrd = in_dir(&dir, "ssl.rrd");
    let o = run(&["view", path_str(&log), "--field", path_str(&field), "--save", path_str(&rrd)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = rerun_cli(&["rrd", "print", "-vvv", path_str(&rrd)]);
    let text = stdout(&o);
    let lines = text.lines().skip_while(|l| !l.contains("- /field/lines -")).take(40).collect::<Vec<_>>().join("\n");
    assert!(lines.contains("[-4500.0, 3000.0], [4500.0, 3000.0]") && lines.contains("4680.0"), "{lines}");
    assert!(!lines.contains("1100.0"), "MiroSot's lines drawn: {lines}");
    let robots = text.lines().skip_while(|l| !l.contains("- /field/vision/robots -")).take(40).collect::<Vec<_>>().join("\n");
    assert!(robots.contains("[45.0"), "robot points keep MiroSot's size: {robots}");

    // The report: a viewBox around the SSL field, with every shot inside it.
    let html = in_dir(&dir, "r.html");
    let o = run(&["report", path_str(&log), "--field", path_str(&field), "-o", path_str(&html)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(&html).unwrap();
    let view_box: Vec<f64> = page.split("viewBox=\"").nth(1).unwrap().split('"').next().unwrap().split(' ').map(|v| v.parse().unwrap()).collect();
    assert!(view_box[0] <= -4680.0 && view_box[2] >= 9360.0 && view_box[3] >= 6000.0, "{view_box:?}");
    for circle in page.split("<circle cx=\"").skip(1) {
        let x: f64 = circle.split('"').next().unwrap().parse().unwrap();
        assert!(x >= view_box[0] && x <= view_box[0] + view_box[2], "a shot at x = {x} outside {view_box:?}");
    }
}

#[test]
fn a_log_of_snapshots_alone_draws_outlines_a_ball_trail_and_observed_speeds() {
    let dir = tmp();
    let (log, _) = crate::common::tracked_match(&dir);
    let rrd = in_dir(&dir, "tracked.rrd");
    let o = run(&["view", path_str(&log), "--save", path_str(&rrd)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let print = printed(&rrd);
    for entity in ["/field/robots/home/0", "/field/ball", "/field/ball/trail", "/plots/speed/0/observed", "/field/vision/robots"] {
        assert!(print.contains(entity), "{entity} missing from the view of a log of snapshots alone");
    }
    let o = rerun_cli(&["rrd", "print", "-vv", path_str(&rrd)]);
    let tables = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(rows_of(&tables, "/field/robots/home/0"), 1800, "one outline a frame");
}
