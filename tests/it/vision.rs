//! Vision on rendered frames: the synthetic camera paints random scenes,
//! the real OpenCV pipeline reads them back, and ground truth grades it.

use crate::common::run as mi20;
use mi20::msg::v1::{Point2, Pose2, SimTruth, Team, TruthBall, TruthRobot};
use mi20::sim::camera::{CameraConfig, SyntheticCamera};
use mi20::runtime::Ctx;
use mi20::vision::MatchConfig;
use mi20::camera::image::decode_image;
use mi20::vision::{Vision, VisionConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robot(team: Team, id: u32, x: f64, y: f64, theta: f64) -> TruthRobot {
    TruthRobot { team: team as i32, robot_id: id, pose: Some(Pose2 { x_mm: x, y_mm: y, theta_rad: theta }), ..Default::default() }
}

/// Ten robots at random non-overlapping poses and a ball.
fn random_scene(rng: &mut ChaCha8Rng) -> SimTruth {
    let mut placed: Vec<(f64, f64)> = Vec::new();
    let mut free = |rng: &mut ChaCha8Rng, clearance: f64| loop {
        let p = (rng.random_range(-1040.0..1040.0), rng.random_range(-840.0..840.0));
        if placed.iter().all(|q| (p.0 - q.0).hypot(p.1 - q.1) > clearance) {
            placed.push(p);
            return p;
        }
    };
    let mut robots = Vec::new();
    for team in [Team::Home, Team::Away] {
        for id in 0..5 {
            let (x, y) = free(rng, 130.0);
            robots.push(robot(team, id, x, y, rng.random_range(-3.14..3.14)));
        }
    }
    let (bx, by) = free(rng, 80.0);
    SimTruth { robots, ball: Some(TruthBall { position: Some(Point2 { x_mm: bx, y_mm: by }), velocity: None }), ..Default::default() }
}

fn angle_error(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

#[test]
fn rendered_patches_are_identified_with_the_right_id_position_and_heading() {
    let camera = SyntheticCamera::new(CameraConfig::default()).unwrap();
    let vision = Vision::new(VisionConfig::default_for(640, 480)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut visible, mut right, mut wrong) = (0, 0, 0);
    let (mut worst_mm, mut worst_deg, mut balls) = (0.0f64, 0.0f64, 0);
    let (mut worst_opponent_mm, mut opponent_sum_mm) = (0.0f64, 0.0f64);
    let frames = 60;
    for frame in 0..frames {
        let truth = random_scene(&mut rng);
        // Through JPEG, as the camera channel carries it.
        let img = camera.render(&truth, frame).unwrap();
        let jpeg = SyntheticCamera::encode_jpeg(&img, 90).unwrap();
        let seen = vision.process(&decode_image(&jpeg).unwrap(), &Ctx::new(frame, 0)).unwrap();
        for t in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            visible += 1;
            let p = t.pose.unwrap();
            let det = &seen.snapshot.robots[t.robot_id as usize];
            if let (true, Some(d)) = (det.seen, det.pose) {
                let err = (d.x_mm - p.x_mm).hypot(d.y_mm - p.y_mm);
                if err < 40.0 {
                    right += 1;
                    worst_mm = worst_mm.max(err);
                    worst_deg = worst_deg.max(angle_error(d.theta_rad, p.theta_rad).to_degrees());
                } else {
                    wrong += 1;
                }
            }
        }
        let ball = truth.ball.unwrap().position.unwrap();
        if let Some(b) = seen.snapshot.ball.unwrap().position
            && (b.x_mm - ball.x_mm).hypot(b.y_mm - ball.y_mm) < 5.0
        {
            balls += 1;
        }
        assert_eq!(seen.snapshot.opponents.len(), 5, "frame {frame}: the five opponents by their team colour");
        for t in truth.robots.iter().filter(|r| r.team == Team::Away as i32) {
            let p = t.pose.unwrap();
            let err = seen.snapshot.opponents.iter().filter_map(|o| o.position).map(|o| (o.x_mm - p.x_mm).hypot(o.y_mm - p.y_mm)).fold(f64::INFINITY, f64::min);
            worst_opponent_mm = worst_opponent_mm.max(err);
            opponent_sum_mm += err;
        }
    }
    let mean_opponent_mm = opponent_sum_mm / f64::from(5 * frames as u32);
    println!("opponents: centre error mean {mean_opponent_mm:.1} mm, worst {worst_opponent_mm:.1} mm");
    // Their team patch alone sits 19 mm behind their centre.
    assert!(mean_opponent_mm <= 6.0 && worst_opponent_mm <= 10.0, "opponent centre error: mean {mean_opponent_mm} mm, worst {worst_opponent_mm} mm");
    let rate = f64::from(right) / f64::from(visible);
    println!("identified {right} of {visible} ({:.1} %), {wrong} wrong, worst {worst_mm:.2} mm, {worst_deg:.2} deg, ball {balls}/{frames}", rate * 100.0);
    assert!(rate >= 0.99, "identified {right} of {visible}");
    assert_eq!(wrong, 0);
    assert!(worst_mm <= 5.0, "worst position error {worst_mm} mm");
    assert!(worst_deg <= 3.0, "worst heading error {worst_deg} deg");
    assert_eq!(balls, frames);
}

/// Pairs of our robots touching side by side, at random headings: count
/// the identities vision gets wrong, with the black-space check and
/// without.
#[test]
fn touching_robots_are_told_apart() {
    let camera = SyntheticCamera::new(CameraConfig::default()).unwrap();
    let plain = Vision::new(VisionConfig { matching: MatchConfig { black_space_check: false, ..MatchConfig::default() }, ..VisionConfig::default_for(640, 480) }).unwrap();
    let checked = Vision::new(VisionConfig::default_for(640, 480)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut wrong_plain, mut wrong_checked, mut robots) = (0, 0, 0);
    for frame in 0..80 {
        let mut truth = SimTruth::default();
        // Robot ids in pairs: (0,4), (1,2), (3,0), ... touching along their sides.
        let a = rng.random_range(0..5u32);
        let b = (a + rng.random_range(1..5u32)) % 5;
        let (x, y) = (rng.random_range(-600.0..600.0), rng.random_range(-500.0..500.0));
        let theta: f64 = rng.random_range(-3.14..3.14);
        let gap = 76.0 + rng.random_range(0.0..4.0);
        let (s, c) = theta.sin_cos();
        let turn: f64 = rng.random_range(-0.3..0.3);
        truth.robots.push(robot(Team::Home, a, x, y, theta));
        truth.robots.push(robot(Team::Home, b, x - s * gap, y + c * gap, theta + turn));
        robots += 2;
        let img = camera.render(&truth, frame).unwrap();
        for (vision, wrong) in [(&plain, &mut wrong_plain), (&checked, &mut wrong_checked)] {
            let seen = vision.process(&img, &Ctx::new(frame, 0)).unwrap();
            for det in seen.snapshot.robots.iter().filter(|d| d.seen) {
                let p = det.pose.unwrap();
                let truly = truth.robots.iter().find(|t| {
                    let q = t.pose.unwrap();
                    (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm) < 20.0
                });
                if truly.is_none_or(|t| t.robot_id != det.robot_id) {
                    *wrong += 1;
                }
            }
        }
    }
    println!("touching robots: {wrong_plain} wrong identities with the plain match, {wrong_checked} with the black-space check, of {robots}");
    // Matching whole tops, a neighbour's patches never make a robot of
    // their own; the check costs nothing here.
    assert_eq!(wrong_checked, 0, "plain {wrong_plain}, checked {wrong_checked}");
    assert!(wrong_plain <= 2, "plain {wrong_plain}");
}

#[test]
fn a_corrupt_image_is_a_clear_error() {
    let e = decode_image(b"\xff\xd8 this is not a jpeg").unwrap_err().to_string();
    assert!(e.contains("do not decode as an image"), "{e}");
}

#[test]
fn mi20_vision_reports_a_picture_as_json_and_draws_what_it_found() {
    let dir = tempfile::tempdir().unwrap();
    let truth = random_scene(&mut ChaCha8Rng::seed_from_u64(3));
    let img = SyntheticCamera::new(CameraConfig::default()).unwrap().render(&truth, 0).unwrap();
    let frame = dir.path().join("frame.png");
    assert!(opencv::imgcodecs::imwrite(frame.to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
    let drawn = dir.path().join("found.png");
    let o = mi20(&["vision", frame.to_str().unwrap(), "--json", "--debug-image", drawn.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["width_px"].as_u64(), v["height_px"].as_u64()), (Some(640), Some(480)));
    for t in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
        let r = &v["robots"][t.robot_id as usize];
        assert_eq!(r["seen"], true, "robot {}", t.robot_id);
        let p = t.pose.unwrap();
        assert!((r["x_mm"].as_f64().unwrap() - p.x_mm).hypot(r["y_mm"].as_f64().unwrap() - p.y_mm) < 5.0);
    }
    assert_eq!(v["opponents"].as_array().unwrap().len(), 5);
    assert!(v["ball"]["x_mm"].is_number());
    // Vision's health, with no truth to compare against.
    let h = &v["health"];
    assert_eq!((h["robots_seen"].as_u64(), h["robots_described"].as_u64()), (Some(5), Some(5)), "{h}");
    assert_eq!((h["opponents"].as_u64(), h["opponents_expected"].as_u64(), h["ball_found"].as_bool()), (Some(5), Some(5), Some(true)), "{h}");
    assert!(h["rejected_blobs"]["too_small"].is_u64() && h["rejected_blobs"]["unused_class"] == 0, "{h}");
    let written = opencv::imgcodecs::imread(drawn.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    assert_eq!(opencv::prelude::MatTraitConst::cols(&written), 640);
}

#[test]
fn mi20_vision_refuses_bad_pictures_and_calibrations_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.jpg");
    std::fs::write(&bad, b"\xff\xd8\xff\xe0 truncated jpeg").unwrap();
    let o = mi20(&["vision", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("broken.jpg") && err.contains("not a picture"), "{err}");

    let img = SyntheticCamera::new(CameraConfig::default()).unwrap().render(&SimTruth::default(), 0).unwrap();
    let frame = dir.path().join("frame.png");
    assert!(opencv::imgcodecs::imwrite(frame.to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
    let cal = dir.path().join("hall.toml");
    std::fs::write(&cal, "[colours.classes]\nball = [{ h = [5, 20], s = [100, 255], v = [60, 255] }]\n").unwrap();
    let o = mi20(&["vision", frame.to_str().unwrap(), "--calibration", cal.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("hall.toml") && err.contains("missing colour classes: yellow (ours.team_patch), blue (theirs.team_patch), green (ours.robots[0]"), "{err}");
    assert!(err.contains("pink (ours.robots[1]"), "{err}");

    // An empty picture, a sample wider than a patch, and a folder of
    // pictures of two sizes: each named, once, with no OpenCV internals.
    let empty = dir.path().join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    let o = mi20(&["vision", empty.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(1) && err.contains("empty.png") && err.contains("empty (0 bytes)") && !err.contains("Assertion"), "{err}");
    let o = mi20(&["calibrate", "colours", frame.to_str().unwrap(), "--sample", "ball=10,10,200", "-o", dir.path().join("c.toml").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(1) && err.contains("radius 200 px"), "{err}");
    let pictures = dir.path().join("mixed");
    std::fs::create_dir(&pictures).unwrap();
    assert!(opencv::imgcodecs::imwrite(pictures.join("a.png").to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
    let mut small = opencv::core::Mat::default();
    opencv::imgproc::resize(&img, &mut small, opencv::core::Size::new(320, 240), 0.0, 0.0, opencv::imgproc::INTER_AREA).unwrap();
    assert!(opencv::imgcodecs::imwrite(pictures.join("b.png").to_str().unwrap(), &small, &opencv::core::Vector::new()).unwrap());
    let o = mi20(&["import", "video", pictures.to_str().unwrap(), "-o", dir.path().join("mixed.mcap").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(1) && err.contains("b.png") && err.contains("320x240") && !err.contains("Some("), "{err}");
}

/// Rendered frames of a short scripted scene: robots driving across.
fn footage(frames: u64) -> Vec<opencv::core::Mat> {
    let camera = SyntheticCamera::new(CameraConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let base = random_scene(&mut rng);
    (0..frames)
        .map(|f| {
            let mut t = base.clone();
            for r in &mut t.robots {
                let p = r.pose.as_mut().unwrap();
                p.x_mm += 3.0 * f as f64 * p.theta_rad.cos();
                p.y_mm += 3.0 * f as f64 * p.theta_rad.sin();
            }
            camera.render(&t, f).unwrap()
        })
        .collect()
}

fn snapshots_of(log: &std::path::Path, channel: &str) -> Vec<mi20::msg::v1::Snapshot> {
    let file = mi20::log::LogFile::open(log).unwrap();
    file.read_complete(&mi20::log::Filter::default())
        .unwrap()
        .into_iter()
        .filter(|m| m.channel == channel)
        .filter_map(|m| match m.msg {
            mi20::msg::Msg::Snapshot(s) => Some(s),
            _ => None,
        })
        .collect()
}

#[test]
fn footage_imported_from_pictures_and_video_replays_through_vision() {
    let dir = tempfile::tempdir().unwrap();
    let frames = footage(12);
    // A directory of pictures...
    let pictures = dir.path().join("pictures");
    std::fs::create_dir(&pictures).unwrap();
    for (i, f) in frames.iter().enumerate() {
        let p = pictures.join(format!("frame{i:04}.png"));
        assert!(opencv::imgcodecs::imwrite(p.to_str().unwrap(), f, &opencv::core::Vector::new()).unwrap());
    }
    // ...and an MJPG video of the same frames.
    let video = dir.path().join("match.avi");
    {
        use opencv::prelude::*;
        let fourcc = opencv::videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
        let mut w = opencv::videoio::VideoWriter::new(video.to_str().unwrap(), fourcc, 33.0, opencv::core::Size::new(640, 480), true).unwrap();
        assert!(w.is_opened().unwrap(), "OpenCV cannot write MJPG video here");
        for f in &frames {
            w.write(f).unwrap();
        }
        w.release().unwrap();
    }
    for source in [pictures.to_str().unwrap(), video.to_str().unwrap()] {
        let log = dir.path().join("imported.mcap");
        let o = mi20(&["import", "video", source, "-o", log.to_str().unwrap(), "--force"]);
        assert!(o.status.success(), "{source}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("imported 12 frames (640x480)"), "{}", String::from_utf8_lossy(&o.stdout));
        let out = dir.path().join("replayed.mcap");
        let o = mi20(&["replay", log.to_str().unwrap(), "--from", "vision", "-o", out.to_str().unwrap(), "--force"]);
        assert!(o.status.success(), "{source}: {}", String::from_utf8_lossy(&o.stderr));
        let snaps = snapshots_of(&out, "/replay/vision/snapshot");
        assert_eq!(snaps.len(), 12);
        let seen: usize = snaps.iter().map(|s| s.robots.iter().filter(|r| r.seen).count()).sum();
        assert!(seen >= 58, "{source}: {seen} of 60 robot sightings");
    }
}

/// Footage has no truth and no opponent strategy: once replayed through
/// vision, `whatif` forks it from the tracks the replay recomputed, in the
/// synthetic camera's world, against the strategy it is told (ball-chaser
/// unless `--away` names one).
#[test]
fn imported_footage_replayed_through_vision_forks_from_its_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let pictures = dir.path().join("pictures");
    std::fs::create_dir(&pictures).unwrap();
    for (i, f) in footage(30).iter().enumerate() {
        let p = pictures.join(format!("frame{i:04}.png"));
        assert!(opencv::imgcodecs::imwrite(p.to_str().unwrap(), f, &opencv::core::Vector::new()).unwrap());
    }
    let imported = dir.path().join("imported.mcap");
    let o = mi20(&["import", "video", pictures.to_str().unwrap(), "-o", imported.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // An import holds the camera alone: the fork says what to do first.
    let o = mi20(&["whatif", imported.to_str().unwrap(), "--at", "0.6", "--home", "two-two-rotational"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("replay it through vision first"), "{}", String::from_utf8_lossy(&o.stderr));
    let log = dir.path().join("tracked.mcap");
    let o = mi20(&["replay", imported.to_str().unwrap(), "--from", "vision", "-o", log.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let forks = dir.path().join("forks");
    let o = mi20(&["whatif", log.to_str().unwrap(), "--at", "0.6", "--for", "1", "--home", "two-two-rotational", "--away", "deep-defence", "--seeds", "2", "-o", forks.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("started from the estimator's tracks") && out.contains("the opponent (not in the log) plays deep-defence in every fork"), "{out}");
    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(forks.join("whatif.json")).unwrap()).unwrap();
    assert_eq!(record["start_from"], "estimator");
    assert_eq!(record["forks"].as_array().unwrap().len(), 4);
    // Each fork is a simulated match of the synthetic camera's world.
    let o = mi20(&["info", forks.join("fork-seed1-recorded.mcap").to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_str(&String::from_utf8_lossy(&o.stdout)).unwrap();
    assert_eq!(info["run_config"]["world"]["implementation"], "physics");
    assert_eq!(info["run_config"]["world"]["away"]["name"], "deep-defence");
}

#[test]
fn imported_footage_holds_utc_times_and_the_field_it_shows() {
    let dir = tempfile::tempdir().unwrap();
    let pictures = dir.path().join("pictures");
    std::fs::create_dir(&pictures).unwrap();
    for (i, f) in footage(4).iter().enumerate() {
        let p = pictures.join(format!("frame{i:04}.png"));
        assert!(opencv::imgcodecs::imwrite(p.to_str().unwrap(), f, &opencv::core::Vector::new()).unwrap());
    }
    // The first picture was taken at 08:00 UTC on 1 May 2026.
    let taken = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_777_622_400);
    std::fs::File::options().write(true).open(pictures.join("frame0000.png")).unwrap().set_modified(taken).unwrap();
    let (src, log) = (pictures.to_str().unwrap(), dir.path().join("imported.mcap"));
    let started = |log: &std::path::Path| {
        let o = mi20(&["info", log.to_str().unwrap()]);
        String::from_utf8_lossy(&o.stdout).lines().find(|l| l.starts_with("started:")).unwrap_or_default().to_owned()
    };
    let o = mi20(&["import", "video", src, "-o", log.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("started 2026-05-01T08:00:00.000Z (from the modification time of"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(started(&log), "started:   2026-05-01T08:00:00.000Z (log times are UTC)");
    // --start says when it really began; a replay keeps that start.
    let o = mi20(&["import", "video", src, "--start", "2026-05-01T10:30:00+02:00", "-o", log.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("replayed.mcap");
    let o = mi20(&["replay", log.to_str().unwrap(), "--from", "vision", "-o", out.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for l in [&log, &out] {
        assert_eq!(started(l), "started:   2026-05-01T08:30:00.000Z (log times are UTC)", "{}", l.display());
    }
    let snaps = snapshots_of(&out, "/replay/vision/snapshot");
    assert_eq!(snaps.iter().map(|s| s.header.as_ref().unwrap().log_time_ns).collect::<Vec<_>>(), [0, 30_000_000, 60_000_000, 90_000_000]);
    let o = mi20(&["import", "video", src, "--start", "yesterday", "-o", log.to_str().unwrap(), "--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--start: \"yesterday\" is not an RFC 3339 time"), "{}", String::from_utf8_lossy(&o.stderr));

    // Another league's field: vision maps the calibrated corners onto it.
    let o = mi20(&["import", "video", src, "--field", "vss", "-o", log.to_str().unwrap(), "--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--field vss: vision can map another field only through a calibration"), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = dir.path().join("vss.toml");
    std::fs::write(&cal, "[field]\nwidth_px = 640\nheight_px = 480\ncorners_px = [[47, 17], [593, 17], [593, 463], [47, 463]]\n").unwrap();
    let o = mi20(&["import", "video", src, "--field", "vss", "--calibration", cal.to_str().unwrap(), "-o", log.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mi20(&["info", "--json", log.to_str().unwrap()]);
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["run_config"]["field"]["length_mm"], 1500.0);
    let o = mi20(&["replay", log.to_str().unwrap(), "--from", "vision", "-o", out.to_str().unwrap(), "--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The corner pixels are the field's corners: every ball and robot seen
    // lies on the 1500 x 1300 mm field. (The robots, MiroSot's 75 mm tops
    // drawn on a field called 1500 mm long, measure 51 mm there, so their
    // templates rightly find none.)
    let snaps = snapshots_of(&out, "/replay/vision/snapshot");
    let balls: Vec<_> = snaps.iter().filter_map(|s| s.ball.and_then(|b| b.position)).collect();
    assert_eq!(balls.len(), 4, "a ball in every frame");
    assert!(balls.iter().all(|b| b.x_mm.abs() <= 750.0 && b.y_mm.abs() <= 650.0), "{balls:?}");
    let seen: Vec<_> = snaps.into_iter().flat_map(|s| s.robots).filter(|r| r.seen).collect();
    assert!(seen.iter().all(|r| r.pose.as_ref().is_some_and(|p| p.x_mm.abs() <= 750.0 && p.y_mm.abs() <= 650.0)));
    // The simulator plays on MiroSot only, and says so.
    let o = mi20(&["record", "--duration", "0.1", "--field", "vss", "-o", dir.path().join("r.mcap").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("MiroSot 5v5 only"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn an_unreadable_video_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.mp4");
    std::fs::write(&bad, b"this is not a video at all").unwrap();
    let out = dir.path().join("x.mcap");
    let o = mi20(&["import", "video", bad.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("broken.mp4") && err.contains("cannot open"), "{err}");
    let o = mi20(&["import", "video", "/nonexistent/match.mp4", "-o", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such file"));
}

#[test]
fn colours_calibrated_from_samples_read_a_dim_unevenly_lit_hall() {
    let tops = mi20::camera::tops::Tops::default();
    let dim = CameraConfig { brightness: 0.5, vignetting: 0.6, gradient: 0.4, noise_sigma: 5.0, ..CameraConfig::default() };
    let camera = SyntheticCamera::new(dim).unwrap();
    let vision = Vision::new(VisionConfig::default_for(640, 480)).unwrap();
    let mapping = vision.mapping().clone();
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    // One picture of the hall to sample from, with the pixels of each class taken from where things are.
    let truth = random_scene(&mut rng);
    let picture = dir.path().join("hall.png");
    assert!(opencv::imgcodecs::imwrite(picture.to_str().unwrap(), &camera.render(&truth, 0).unwrap(), &opencv::core::Vector::new()).unwrap());
    let mut args = vec!["calibrate".to_owned(), "colours".to_owned(), picture.to_str().unwrap().to_owned()];
    let mut sample = |class: &str, x: f64, y: f64| {
        let (u, v) = mapping.to_image(x, y);
        args.push("--sample".to_owned());
        args.push(format!("{class}={},{},1", u.round(), v.round()));
    };
    let ball = truth.ball.unwrap().position.unwrap();
    sample("ball", ball.x_mm, ball.y_mm);
    for r in &truth.robots {
        let p = r.pose.unwrap();
        let (s, c) = p.theta_rad.sin_cos();
        let at = |(x, y): (f64, f64)| (p.x_mm + c * x - s * y, p.y_mm + s * x + c * y);
        let (tx, ty) = at(tops.ours.team_patch.centre());
        if r.team == Team::Home as i32 {
            sample("yellow", tx, ty);
            for patch in tops.ours.patches_of(r.robot_id) {
                let (x, y) = at(patch.centre());
                sample(&patch.colour, x, y);
            }
        } else {
            sample("blue", tx, ty);
        }
    }
    let out = dir.path().join("hall.toml");
    args.push("-o".to_owned());
    args.push(out.to_str().unwrap().to_owned());
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_mi20")).args(&args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = crate::common::load_vision(&out);
    let calibrated = Vision::new(cal.config_for(640, 480).unwrap()).unwrap();
    // New pictures under the same light.
    let (mut found_default, mut found_calibrated, mut total) = (0, 0, 0);
    for frame in 1..=10 {
        let t = random_scene(&mut rng);
        let img = camera.render(&t, frame).unwrap();
        total += 5;
        for (v, found) in [(&vision, &mut found_default), (&calibrated, &mut found_calibrated)] {
            let seen = v.process(&img, &Ctx::new(frame, 0)).unwrap();
            for r in t.robots.iter().filter(|r| r.team == Team::Home as i32) {
                let d = &seen.snapshot.robots[r.robot_id as usize];
                let p = r.pose.unwrap();
                if d.seen && d.pose.is_some_and(|q| (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm) < 10.0) {
                    *found += 1;
                }
            }
        }
    }
    println!("dim hall: default colours find {found_default} of {total} robots, calibrated colours {found_calibrated}");
    assert!(found_calibrated * 100 >= total * 95, "calibrated found {found_calibrated} of {total}");
}

/// `frames` pictures of footage (15 drawn, cycled by hard links) in
/// `DIR/camera`.
fn footage_pictures(dir: &tempfile::TempDir, frames: usize) {
    let pictures = dir.path().join("camera");
    std::fs::create_dir(&pictures).unwrap();
    let shots = footage(frames.min(15) as u64);
    for i in 0..frames {
        let p = pictures.join(format!("frame{i:04}.png"));
        if i < shots.len() {
            assert!(opencv::imgcodecs::imwrite(p.to_str().unwrap(), &shots[i], &opencv::core::Vector::new()).unwrap());
        } else {
            // The footage cycles: the same picture again, without drawing it again.
            std::fs::hard_link(pictures.join(format!("frame{:04}.png", i % shots.len())), &p).unwrap();
        }
    }
}

/// `mi20 live` on `frames` pictures of footage (cycled), its radio on a
/// pty: the child, the pty and the log's path.
fn live_on_footage(dir: &tempfile::TempDir, frames: usize) -> (std::process::Child, nix::pty::OpenptyResult, std::path::PathBuf) {
    live_on_footage_with(dir, frames, &[])
}

/// [`live_on_footage`] with `extra` options (its footage drawn first, if
/// [`footage_pictures`] has not drawn it yet).
fn live_on_footage_with(dir: &tempfile::TempDir, frames: usize, extra: &[&str]) -> (std::process::Child, nix::pty::OpenptyResult, std::path::PathBuf) {
    let pictures = dir.path().join("camera");
    if !pictures.exists() {
        footage_pictures(dir, frames);
    }
    let pty = nix::pty::openpty(None, None).unwrap();
    let port = nix::unistd::ttyname(&pty.slave).unwrap();
    let log = dir.path().join("live.mcap");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_mi20"))
        .args(["live", "--camera", pictures.to_str().unwrap(), "--serial", port.to_str().unwrap(), "-o", log.to_str().unwrap()])
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    (child, pty, log)
}

#[test]
fn live_plays_footage_through_every_stage_to_the_radio_and_halts_when_it_ends() {
    let dir = tempfile::tempdir().unwrap();
    let (child, pty, log) = live_on_footage(&dir, 15);
    let mut deframer = mi20::radio::packet::Deframer::default();
    let mut packets = Vec::new();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| p.halt));
    let o = child.wait_with_output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("robots halted") && out.contains("footage ended after 15 frames"), "{out}");
    // Commands went out before the halt, and some of them moved wheels.
    assert!(packets.len() >= 10, "{} packets", packets.len());
    assert!(packets.iter().any(|p| !p.halt && p.wheels.iter().any(|w| w.left_mm_s != 0.0)));
    let file = mi20::log::LogFile::open(&log).unwrap();
    let msgs = file.read_complete(&mi20::log::Filter::default()).unwrap();
    for channel in ["/camera/image", "/vision/snapshot", "/estimator/world", "/strategy/decisions", "/motion/velocities", "/rf/packets"] {
        assert_eq!(msgs.iter().filter(|m| m.channel == channel).count(), 15, "{channel}");
    }
    // Commands are logged when they went to the radio: after their frame,
    // whose time their header keeps.
    for m in msgs.iter().filter(|m| m.channel == "/motion/velocities") {
        let frame_ns = m.msg.header().map_or(0, |h| h.log_time_ns);
        assert!(m.log_time_ns > frame_ns, "a command logged at {} ns for its frame of {frame_ns} ns", m.log_time_ns);
    }
    // The file holds UTC times from the match start its metadata states;
    // readers see time from that start.
    #[allow(clippy::disallowed_methods)] // the test compares the file with the clock
    let now_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    let mut file_times = Vec::new();
    let report = file.scan(|raw| {
        file_times.push(raw.log_time_ns);
        Ok(())
    }).unwrap();
    let start = report.match_start_utc_ns.expect("a live log states its match start");
    let stated: u64 = report.metadata["mi20"][mi20::log::MATCH_START_KEY].parse().unwrap();
    assert_eq!(start, stated);
    assert!(now_ns - start < 600_000_000_000, "the match started {} s before the test's clock", (now_ns - start) / 1_000_000_000);
    assert!(file_times.iter().all(|&t| t >= start && t <= now_ns), "a file time outside the match");
    assert!(msgs.iter().all(|m| m.log_time_ns < 60_000_000_000), "readers see times from the match start");
    assert_eq!(file_times.iter().min().map(|t| t - start), msgs.iter().map(|m| m.log_time_ns).min());
    let o = mi20(&["info", log.to_str().unwrap()]);
    let date = mi20::log::time::utc_string(start);
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("started:   {date} (log times are UTC)")), "{}", String::from_utf8_lossy(&o.stdout));
    // The viewer's log_time timeline counts from the match start too.
    let rrd = dir.path().join("live.rrd");
    let o = mi20(&["view", log.to_str().unwrap(), "--save", rrd.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let times = crate::common::rrd_log_times(&rrd, "/field/ball");
    assert_eq!(times.len(), 15, "{times:?}");
    assert!(times.iter().all(|t| t.starts_with("PT") && t.ends_with('S') && !t.contains('H') && !t.contains('D')), "{times:?}");
}

#[test]
fn a_dropped_terminal_halts_live_within_a_frame() {
    let dir = tempfile::tempdir().unwrap();
    // Five seconds of footage at its own pace: the signal comes long before its end.
    let (child, pty, log) = live_on_footage(&dir, 165);
    let mut deframer = mi20::radio::packet::Deframer::default();
    let mut packets = Vec::new();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.len() >= 5);
    let before = packets.len();
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(child.id() as i32), nix::sys::signal::Signal::SIGHUP).unwrap();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| p.halt));
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("live ended: interrupted"), "{}", String::from_utf8_lossy(&o.stdout));
    // The frame in flight when the signal came may still go out (and one
    // sent between the last read and the signal counts here too); then the
    // halt. At 33 fps the halt comes within a frame of the signal.
    let after: Vec<_> = packets[before..].iter().take_while(|p| !p.halt).collect();
    assert!(after.len() <= 2, "{} commands after the signal before the halt", after.len());
    let file = mi20::log::LogFile::open(&log).unwrap();
    assert!(file.read_complete(&mi20::log::Filter::default()).is_ok(), "the recording is finished");
}

#[test]
fn live_refuses_a_missing_camera_or_port_at_start() {
    let o = mi20(&["live", "--camera", "/nonexistent/camera.mp4", "--serial", "/dev/null"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("/nonexistent/camera.mp4") && err.contains("cannot open"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("frame.png");
    assert!(opencv::imgcodecs::imwrite(frame.to_str().unwrap(), &footage(1)[0], &opencv::core::Vector::new()).unwrap());
    let o = mi20(&["live", "--camera", dir.path().to_str().unwrap(), "--serial", "/dev/mi20-no-port"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("/dev/mi20-no-port") && err.contains("cannot open"), "{err}");
}

/// The vision file of held-out footage in `tests/footage/`.
fn footage_file(name: &str) -> mi20::vision::calibration::VisionCalibration {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/footage").join(name);
    crate::common::load_vision(&path)
}

/// Right and wrong identities of our robots over `frames` random scenes
/// that `camera` paints and `vision` reads through JPEG at `quality`.
fn grade_ids(camera: &SyntheticCamera, vision: &Vision, seed: u64, frames: u64, quality: i32) -> (u32, u32, u32) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut visible, mut right, mut wrong) = (0, 0, 0);
    for frame in 0..frames {
        let truth = random_scene(&mut rng);
        let jpeg = SyntheticCamera::encode_jpeg(&camera.render(&truth, frame).unwrap(), quality).unwrap();
        let seen = vision.process(&decode_image(&jpeg).unwrap(), &Ctx::new(frame, 0)).unwrap();
        for t in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            visible += 1;
            let p = t.pose.unwrap();
            let Some(det) = seen.snapshot.robots.iter().find(|d| d.robot_id == t.robot_id) else { continue };
            if let (true, Some(d)) = (det.seen, det.pose) {
                if (d.x_mm - p.x_mm).hypot(d.y_mm - p.y_mm) < 10.0 && angle_error(d.theta_rad, p.theta_rad) < 0.1 {
                    right += 1;
                } else {
                    wrong += 1;
                }
            }
        }
    }
    (visible, right, wrong)
}

#[test]
fn layouts_given_only_as_files_are_identified() {
    // The VSS-style robots at twice the resolution: their team circles
    // cover about 170 px, far above anything mi20's own patches make.
    for (name, w, h) in [("corner-layout.toml", 640, 480), ("vss-layout.toml", 1280, 960)] {
        let cal = footage_file(name);
        let tops = cal.tops.clone().expect("the file describes the tops");
        let camera = SyntheticCamera::with_tops(CameraConfig { seed: 41, width_px: w, height_px: h, ..CameraConfig::default() }, tops).unwrap();
        let vision = Vision::new(cal.config_for(w, h).unwrap()).unwrap();
        let (visible, right, wrong) = grade_ids(&camera, &vision, 4100, 60, 90);
        println!("{name}: {right} of {visible} right ({:.1} %), {wrong} wrong", 100.0 * f64::from(right) / f64::from(visible));
        assert!(right * 100 >= visible * 99, "{name}: {right} of {visible} right");
        assert_eq!(wrong, 0, "{name}");
        // Without the file, mi20's own layout reads few of these robots.
        let plain = Vision::new(VisionConfig::default_for(w, h)).unwrap();
        let (visible_plain, right_plain, _) = grade_ids(&camera, &plain, 4100, 10, 90);
        println!("{name} read with mi20's own layout: {right_plain} of {visible_plain} right");
        assert!(right_plain * 2 < visible_plain, "{name}: the default layout found {right_plain} of {visible_plain}");
    }
}

/// The held-out surroundings: a wooden floor in the ball's hue and orange
/// things beyond the walls, the camera zoomed out to show them.
fn surroundings() -> CameraConfig {
    CameraConfig { framing: 0.85, surround: mi20::sim::camera::Surround::Wood, orange_things: 6, seed: 43, ..CameraConfig::default() }
}

#[test]
fn the_ball_is_found_on_the_field_with_orange_things_beyond_the_walls() {
    let cfg = surroundings();
    let camera = SyntheticCamera::new(cfg).unwrap();
    let mut vision_cfg = VisionConfig::default_for(640, 480);
    vision_cfg.field = camera.field();
    let vision = Vision::new(vision_cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4300);
    let (frames, mut found, mut orange_outside) = (60u64, 0, 0u32);
    for frame in 0..frames {
        let truth = random_scene(&mut rng);
        let img = camera.render(&truth, frame).unwrap();
        let seen = vision.process(&decode_image(&SyntheticCamera::encode_jpeg(&img, 85).unwrap()).unwrap(), &Ctx::new(frame, 0)).unwrap();
        let ball = truth.ball.unwrap().position.unwrap();
        if let Some(b) = seen.snapshot.ball.unwrap().position
            && (b.x_mm - ball.x_mm).hypot(b.y_mm - ball.y_mm) <= 20.0
        {
            found += 1;
        }
        // The picture really holds ball-coloured pixels beyond the walls:
        // all of them, less those inside the field mask.
        let lut = mi20::vision::colour::ColourCalibration::default_for_sim().lut().unwrap();
        let bytes = opencv::prelude::MatTraitConstManual::data_bytes(&img).unwrap();
        let orange = |spans: Option<&[(u32, u32)]>| -> u32 {
            mi20::vision::blobs::find_blobs(bytes, 640, 480, 640 * 3, &lut, spans)
                .iter()
                .filter(|b| b.class == mi20::msg::v1::ColourClass::Ball as u8)
                .map(|b| b.area)
                .sum()
        };
        orange_outside += orange(None) - orange(Some(vision.field_spans()));
    }
    println!("ball within 20 mm in {found} of {frames} frames; {} ball-coloured pixels a frame beyond the walls", orange_outside / frames as u32);
    assert!(orange_outside / frames as u32 >= 5000, "the footage must hold orange things outside: {orange_outside}");
    assert!(found * 100 >= frames * 99, "ball found in {found} of {frames}");
}

#[test]
fn frames_without_our_robots_report_none_of_ours() {
    let camera = SyntheticCamera::new(surroundings()).unwrap();
    let mut vision_cfg = VisionConfig::default_for(640, 480);
    vision_cfg.field = camera.field();
    let vision = Vision::new(vision_cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4400);
    let mut clean = 0;
    for frame in 0..60 {
        let mut truth = random_scene(&mut rng);
        truth.robots.retain(|r| r.team == Team::Away as i32);
        let img = camera.render(&truth, frame).unwrap();
        let seen = vision.process(&decode_image(&SyntheticCamera::encode_jpeg(&img, 70).unwrap()).unwrap(), &Ctx::new(frame, 0)).unwrap();
        if seen.snapshot.robots.iter().all(|r| !r.seen) {
            clean += 1;
        }
        assert_eq!(seen.snapshot.opponents.len(), 5, "frame {frame}");
    }
    assert_eq!(clean, 60, "frames with none of ours reported");
}

#[test]
fn bad_tops_in_a_vision_file_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let img = SyntheticCamera::new(CameraConfig::default()).unwrap().render(&SimTruth::default(), 0).unwrap();
    let frame = dir.path().join("frame.png");
    assert!(opencv::imgcodecs::imwrite(frame.to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
    let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/footage/vss-layout.toml")).unwrap();
    let cases = [
        (text.replace("cyan = [{ h = [82, 99], s = [120, 255], v = [110, 255] }]\n", ""), "missing colour classes: cyan (ours.robots[0] (id 0).patches[0])"),
        (text.replacen("diameter_mm = 20", "diameter_mm = 60", 1), "ours.robots[0] (id 0).patches[0]: the patch at [20, 20] reaches beyond the 75 mm top"),
        (text.replace("[theirs]", "[theirs]\nwheels = 2"), "unknown field `wheels`"),
        (format!("{text}\n[field]\nwidth_px = 640\nheight_px = 480\ncorners_px = [[593, 17], [47, 17], [47, 463], [593, 463]]\n"), "corners_px must go top left"),
    ];
    for (bad, want) in cases {
        let path = dir.path().join("team.toml");
        std::fs::write(&path, bad).unwrap();
        let o = mi20(&["vision", frame.to_str().unwrap(), "--calibration", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{want}: {err}");
        assert!(err.contains("team.toml") && err.contains(want), "{want}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn a_match_recorded_with_a_vision_file_paints_and_reads_its_robots() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("vss.mcap");
    let vss = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/footage/vss-layout.toml");
    let o = mi20(&["record", "--duration", "3", "--seed", "5", "--calibration", vss.to_str().unwrap(), "-o", log.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mi20(&["stats", log.to_str().unwrap(), "--format", "json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let truth = &s["vision"]["against_truth"];
    assert!(truth["identified_share"].as_f64().unwrap() >= 0.97, "{truth}");
    assert!(truth["ball_found_share"].as_f64().unwrap() >= 0.97, "{truth}");
    let o = mi20(&["info", log.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("vss-layout.toml"), "{}", String::from_utf8_lossy(&o.stdout));
    // A [field] section is for real footage.
    let with_field = dir.path().join("field.toml");
    std::fs::write(&with_field, format!("{}\n[field]\nwidth_px = 640\nheight_px = 480\ncorners_px = [[47, 17], [593, 17], [593, 463], [47, 463]]\n", std::fs::read_to_string(&vss).unwrap())).unwrap();
    let o = mi20(&["record", "--duration", "1", "--calibration", with_field.to_str().unwrap(), "-o", dir.path().join("x.mcap").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("field.toml") && err.contains("[field] section"), "{err}");
}

#[test]
fn parallax_correction_places_robot_tops_at_the_field_edge_within_10_mm() {
    // A camera 2.5 m up sees a 75 mm top at the field edge some 35 mm
    // further out than the robot stands.
    let camera = SyntheticCamera::new(CameraConfig { height_mm: 2500.0, seed: 45, ..CameraConfig::default() }).unwrap();
    let mut corrected = VisionConfig::default_for(640, 480);
    corrected.field = camera.field();
    assert_eq!(corrected.field.camera_height_mm, Some(2500.0));
    let mut plain = corrected.clone();
    plain.field.camera_height_mm = None;
    let (corrected, plain) = (Vision::new(corrected).unwrap(), Vision::new(plain).unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(4500);
    let (mut n, mut worst, mut worst_plain, mut ball_worst) = (0, 0.0f64, 0.0f64, 0.0f64);
    for frame in 0..60 {
        let truth = random_scene(&mut rng);
        let img = decode_image(&SyntheticCamera::encode_jpeg(&camera.render(&truth, frame).unwrap(), 90).unwrap()).unwrap();
        let (a, b) = (corrected.process(&img, &Ctx::new(frame, 0)).unwrap(), plain.process(&img, &Ctx::new(frame, 0)).unwrap());
        for t in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            let p = t.pose.unwrap();
            // At the edge: within 250 mm of a wall.
            if p.x_mm.abs() < 850.0 && p.y_mm.abs() < 650.0 {
                continue;
            }
            let err = |s: &mi20::vision::Seen| {
                let d = &s.snapshot.robots[t.robot_id as usize];
                d.pose.filter(|_| d.seen).map(|q| (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm))
            };
            if let (Some(e), Some(e_plain)) = (err(&a), err(&b)) {
                n += 1;
                worst = worst.max(e);
                worst_plain = worst_plain.max(e_plain);
            }
        }
        let ball = truth.ball.unwrap().position.unwrap();
        if let Some(q) = a.snapshot.ball.unwrap().position {
            ball_worst = ball_worst.max((q.x_mm - ball.x_mm).hypot(q.y_mm - ball.y_mm));
        }
    }
    println!("{n} robots at the edge: worst {worst:.1} mm corrected, {worst_plain:.1} mm without; ball worst {ball_worst:.1} mm");
    assert!(n >= 60, "only {n} robots at the edge");
    assert!(worst <= 10.0, "worst {worst} mm with the correction");
    assert!(worst_plain >= 25.0, "the footage must show parallax: {worst_plain} mm without the correction");
    assert!(ball_worst <= 10.0, "ball worst {ball_worst} mm");
}

/// The held-out lights, as real footage has them: frames at a third of the
/// brightness, a warm cast under spotlights (bright centre, dark corners),
/// and plain spotlights; strong JPEG compression on all.
fn held_out_lights() -> [CameraConfig; 3] {
    let base = CameraConfig { noise_sigma: 4.0, ..CameraConfig::default() };
    [
        CameraConfig { brightness: 0.33, seed: 46, ..base },
        CameraConfig { cast_bgr: [0.7, 1.0, 1.2], brightness: 0.85, vignetting: 0.5, seed: 47, ..base },
        CameraConfig { vignetting: 0.6, gradient: 0.3, seed: 48, ..base },
    ]
}

#[test]
fn colours_calibrated_on_three_frames_hold_under_dim_and_warm_lights() {
    let dir = tempfile::tempdir().unwrap();
    let tops = mi20::camera::tops::Tops::default();
    let mapping = Vision::new(VisionConfig::default_for(640, 480)).unwrap().mapping().clone();
    let lights = held_out_lights();
    // Stronger than the recorder's default of 80. At 60, chroma
    // subsampling bridges the 20 mm gap between mi20's two same-coloured
    // slots and merges them (88 % right ids in the tuning runs).
    let quality = 75;
    let jpeg = |img: &opencv::core::Mat| decode_image(&SyntheticCamera::encode_jpeg(img, quality).unwrap()).unwrap();
    // Three frames to calibrate on, one under each light, sampled where the truth says things are.
    let mut rng = ChaCha8Rng::seed_from_u64(4600);
    let mut args = vec!["calibrate".to_owned(), "colours".to_owned()];
    let mut samples = Vec::new();
    for (i, light) in lights.iter().enumerate() {
        let truth = random_scene(&mut rng);
        let img = jpeg(&SyntheticCamera::new(*light).unwrap().render(&truth, 900 + i as u64).unwrap());
        let path = dir.path().join(format!("calibrate{i}.png"));
        assert!(opencv::imgcodecs::imwrite(path.to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
        args.push(path.to_str().unwrap().to_owned());
        let mut sample = |class: &str, (x, y): (f64, f64)| {
            let (u, v) = mapping.to_image(x, y);
            samples.push(format!("--sample={class}={},{},1@{i}", u.round(), v.round()));
        };
        sample("ball", truth.ball.unwrap().position.map(|b| (b.x_mm, b.y_mm)).unwrap());
        for r in &truth.robots {
            let p = r.pose.unwrap();
            let (s, c) = p.theta_rad.sin_cos();
            let at = |(x, y): (f64, f64)| (p.x_mm + c * x - s * y, p.y_mm + s * x + c * y);
            if r.team == Team::Home as i32 {
                sample("yellow", at(tops.ours.team_patch.centre()));
                for patch in tops.ours.patches_of(r.robot_id) {
                    sample(&patch.colour, at(patch.centre()));
                }
            } else {
                sample("blue", at(tops.theirs.team_patch.centre()));
            }
        }
    }
    args.extend(samples);
    let out = dir.path().join("hall.toml");
    let preview = dir.path().join("classes.png");
    args.extend(["-o".to_owned(), out.to_str().unwrap().to_owned(), "--preview".to_owned(), preview.to_str().unwrap().to_owned()]);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_mi20")).args(&args).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("covers") && !String::from_utf8_lossy(&o.stderr).contains("warning"), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let painted = opencv::imgcodecs::imread(preview.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    assert_eq!(opencv::prelude::MatTraitConst::cols(&painted), 640);
    let cal = crate::common::load_vision(&out);
    assert!(cal.colours.as_ref().unwrap().classes["yellow"].len() >= 2, "one box per light: {:?}", cal.colours);
    let calibrated = Vision::new(cal.config_for(640, 480).unwrap()).unwrap();
    let default = Vision::new(VisionConfig::default_for(640, 480)).unwrap();
    // Sixty other frames: thirty dim, thirty warm, other scenes and noise
    // (seed 4800: the boxes' margins were tuned on the scenes of seed 4700).
    let mut rng = ChaCha8Rng::seed_from_u64(4800);
    let (mut visible, mut right, mut balls, mut right_default, mut balls_default) = (0, 0, 0, 0, 0);
    for frame in 0..60u64 {
        let light = CameraConfig { seed: 100 + frame, ..lights[(frame % 2) as usize] };
        let truth = random_scene(&mut rng);
        let img = jpeg(&SyntheticCamera::new(light).unwrap().render(&truth, frame).unwrap());
        for (vision, right, balls) in [(&calibrated, &mut right, &mut balls), (&default, &mut right_default, &mut balls_default)] {
            let seen = vision.process(&img, &Ctx::new(frame, 0)).unwrap();
            for t in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
                let p = t.pose.unwrap();
                let d = &seen.snapshot.robots[t.robot_id as usize];
                let ok = d.seen && d.pose.is_some_and(|q| (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm) < 10.0);
                *right += u32::from(ok);
            }
            let b = truth.ball.unwrap().position.unwrap();
            *balls += u32::from(seen.snapshot.ball.unwrap().position.is_some_and(|q| (q.x_mm - b.x_mm).hypot(q.y_mm - b.y_mm) <= 20.0));
        }
        visible += 5;
    }
    println!("dim and warm lights: calibrated {right} of {visible} ids, ball {balls} of 60; default colours {right_default} ids, ball {balls_default}");
    assert!(right * 100 >= visible * 97, "calibrated: {right} of {visible} ids");
    assert!(balls * 100 >= 60 * 98, "calibrated: ball in {balls} of 60");
}

#[test]
fn calibrate_field_finds_the_corners_through_a_wooden_surround_within_3_px() {
    let dir = tempfile::tempdir().unwrap();
    let camera = SyntheticCamera::new(CameraConfig { noise_sigma: 4.0, ..surroundings() }).unwrap();
    let want = camera.field().corners_px;
    let mut rng = ChaCha8Rng::seed_from_u64(4900);
    let mut pictures = Vec::new();
    for frame in 0..3 {
        let img = decode_image(&SyntheticCamera::encode_jpeg(&camera.render(&random_scene(&mut rng), frame).unwrap(), 80).unwrap()).unwrap();
        let path = dir.path().join(format!("hall{frame}.png"));
        assert!(opencv::imgcodecs::imwrite(path.to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
        pictures.push(path.to_str().unwrap().to_owned());
    }
    // One picture alone, and three together.
    for (name, images) in [("one", &pictures[..1]), ("three", &pictures[..])] {
        let out = dir.path().join(format!("{name}.toml"));
        let check = dir.path().join(format!("{name}.png"));
        let mut args: Vec<&str> = vec!["calibrate", "field"];
        args.extend(images.iter().map(String::as_str));
        args.extend(["--camera-height-mm", "2500", "--check", check.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        let o = mi20(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let cal = crate::common::load_vision(&out);
        let field = cal.field.unwrap();
        assert_eq!(field.camera_height_mm, Some(2500.0));
        let worst = field.corners_px.iter().zip(&want).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).fold(0.0, f64::max);
        println!("{name} picture(s): corners within {worst:.2} px\n{}", String::from_utf8_lossy(&o.stdout));
        assert!(worst <= 3.0, "{name}: a corner is {worst} px off: {:?} vs {want:?}", field.corners_px);
        // A check picture per picture: the name given for one, with each
        // picture's own name added for several.
        let checks: Vec<std::path::PathBuf> = match images.len() {
            1 => vec![check.clone()],
            _ => (0..images.len()).map(|i| dir.path().join(format!("{name}-hall{i}.png"))).collect(),
        };
        for c in &checks {
            let drawn = opencv::imgcodecs::imread(c.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
            assert_eq!(opencv::prelude::MatTraitConst::cols(&drawn), 640, "{}", c.display());
        }
    }
    // A lens that bends the walls, fitted.
    let bent = SyntheticCamera::new(CameraConfig { noise_sigma: 4.0, lens_k1: -0.12, ..surroundings() }).unwrap();
    let img = decode_image(&SyntheticCamera::encode_jpeg(&bent.render(&random_scene(&mut rng), 7).unwrap(), 80).unwrap()).unwrap();
    let path = dir.path().join("bent.png");
    assert!(opencv::imgcodecs::imwrite(path.to_str().unwrap(), &img, &opencv::core::Vector::new()).unwrap());
    let out = dir.path().join("bent.toml");
    let o = mi20(&["calibrate", "field", path.to_str().unwrap(), "--fit-lens", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let field = crate::common::load_vision(&out).field.unwrap();
    let k1 = field.lens.map_or(0.0, |l| l.k1);
    let worst = field.corners_px.iter().zip(&bent.field().corners_px).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).fold(0.0, f64::max);
    println!("bent lens: k1 {k1:.3} (true -0.12), corners within {worst:.2} px");
    assert!((k1 + 0.12).abs() <= 0.02 && worst <= 3.0, "k1 {k1}, corners {worst} px off");
    // Keeping a team's file, and corners given by hand.
    let team = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/footage/vss-layout.toml");
    let out = dir.path().join("team.toml");
    let o = mi20(&["calibrate", "field", &pictures[0], "--corners", "47,17,593,17,593,463,47,463", "--base", team.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cal = crate::common::load_vision(&out);
    assert!(cal.tops.is_some() && cal.colours.unwrap().classes.contains_key("cyan"));
    assert_eq!(cal.field.unwrap().corners_px[2], [593.0, 463.0]);
    let o = mi20(&["calibrate", "field", &pictures[0], "--corners", "593,17,47,17,47,463,593,463", "-o", dir.path().join("m.toml").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(1) && err.contains("corners_px must go top left"), "{err}");
    // A picture with no field in it.
    let black = dir.path().join("black.png");
    let blank = opencv::core::Mat::new_rows_cols_with_default(480, 640, opencv::core::CV_8UC3, opencv::core::Scalar::all(10.0)).unwrap();
    assert!(opencv::imgcodecs::imwrite(black.to_str().unwrap(), &blank, &opencv::core::Vector::new()).unwrap());
    let o = mi20(&["calibrate", "field", black.to_str().unwrap(), "-o", dir.path().join("b.toml").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(1) && err.contains("black.png") && err.contains("--corners"), "{err}");
}

/// Frames of a video as OpenCV reads them back.
fn video_frames(path: &std::path::Path) -> Vec<opencv::core::Mat> {
    use opencv::videoio::{VideoCapture, VideoCaptureTrait, CAP_ANY};
    let mut cap = VideoCapture::from_file(path.to_str().unwrap(), CAP_ANY).unwrap();
    let mut frames = Vec::new();
    loop {
        let mut m = opencv::core::Mat::default();
        if !cap.read(&mut m).unwrap() || opencv::prelude::MatTraitConst::empty(&m) {
            return frames;
        }
        frames.push(m);
    }
}

#[test]
fn export_video_of_the_demo_has_every_camera_frame_and_a_headless_log_a_drawn_top_view() {
    let dir = tempfile::tempdir().unwrap();
    let demo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap");
    let (plain, drawn) = (dir.path().join("demo.mp4"), dir.path().join("demo-overlay.mp4"));
    for (out, extra) in [(&plain, None), (&drawn, Some("--overlay"))] {
        let mut args = vec!["export", "video", demo.to_str().unwrap(), "-o", out.to_str().unwrap()];
        args.extend(extra);
        let o = mi20(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("667 frames of 640x480 at 33.3 fps"), "{}", String::from_utf8_lossy(&o.stdout));
    }
    let (a, b) = (video_frames(&plain), video_frames(&drawn));
    assert_eq!((a.len(), b.len()), (667, 667), "the demo's 667 camera frames");
    assert_eq!((opencv::prelude::MatTraitConst::cols(&a[0]), opencv::prelude::MatTraitConst::rows(&a[0])), (640, 480));
    let mut diff = opencv::core::Mat::default();
    opencv::core::absdiff(&a[300], &b[300], &mut diff).unwrap();
    assert!(opencv::core::sum_elems(&diff).unwrap()[0] > 10_000.0, "the overlay draws on the frames");
    // A log without images: the top view, one frame per truth.
    let headless = dir.path().join("headless.mcap");
    let o = mi20(&["record", "--duration", "2", "--no-images", "-o", headless.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let top = dir.path().join("top.avi");
    let o = mi20(&["export", "video", headless.to_str().unwrap(), "--overlay", "-o", top.to_str().unwrap()]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("a drawn top view"), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(video_frames(&top).len(), 67);
    // Refused: a name that is no video, an existing file, a log that is not one.
    let o = mi20(&["export", "video", demo.to_str().unwrap(), "-o", dir.path().join("demo.txt").to_str().unwrap()]);
    assert!(o.status.code() == Some(1) && String::from_utf8_lossy(&o.stderr).contains("name an .mp4"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mi20(&["export", "video", demo.to_str().unwrap(), "-o", plain.to_str().unwrap()]);
    assert!(o.status.code() == Some(1) && String::from_utf8_lossy(&o.stderr).contains("--force"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mi20(&["export", "video", top.to_str().unwrap(), "-o", dir.path().join("x.mp4").to_str().unwrap()]);
    assert!(o.status.code() == Some(1) && String::from_utf8_lossy(&o.stderr).contains("top.avi"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_vss_three_a_side_team_is_described_and_read_as_three_robots() {
    // The VSS-style file cut to three robots a side, as VSS plays.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/footage/vss-layout.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let three = text[..text.find("[[ours.robots]]\nid = 3").unwrap()].to_owned() + &text[text.find("[theirs]").unwrap()..];
    let cal = mi20::vision::calibration::VisionCalibration::parse("vss-3v3.toml", &three).unwrap();
    let tops = cal.tops.clone().unwrap();
    assert_eq!(tops.ours.robots.len(), 3);
    let camera = SyntheticCamera::with_tops(CameraConfig { seed: 50, ..CameraConfig::default() }, tops).unwrap();
    let vision = Vision::new(cal.config_for(640, 480).unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5000);
    let (mut right, mut opponents_right) = (0, 0);
    for frame in 0..20 {
        let mut truth = random_scene(&mut rng);
        truth.robots.retain(|r| r.robot_id < 3);
        let img = decode_image(&SyntheticCamera::encode_jpeg(&camera.render(&truth, frame).unwrap(), 90).unwrap()).unwrap();
        let seen = vision.process(&img, &Ctx::new(frame, 0)).unwrap();
        assert_eq!(seen.snapshot.robots.iter().map(|r| r.robot_id).collect::<Vec<_>>(), vec![0, 1, 2], "one detection per described robot");
        assert_eq!(seen.expected_opponents, 3);
        opponents_right += u32::from(seen.snapshot.opponents.len() == 3);
        for t in truth.robots.iter().filter(|r| r.team == Team::Home as i32) {
            let p = t.pose.unwrap();
            let d = &seen.snapshot.robots[t.robot_id as usize];
            right += u32::from(d.seen && d.pose.is_some_and(|q| (q.x_mm - p.x_mm).hypot(q.y_mm - p.y_mm) < 10.0));
        }
    }
    assert_eq!((right, opponents_right), (60, 20), "three robots a side over 20 frames");
}

#[test]
fn calibrate_field_skips_pictures_it_cannot_use_and_names_them() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, img: &opencv::core::Mat| {
        let p = dir.path().join(name);
        assert!(opencv::imgcodecs::imwrite(p.to_str().unwrap(), img, &opencv::core::Vector::new()).unwrap());
        p.to_str().unwrap().to_owned()
    };
    let good = write("good.png", &SyntheticCamera::new(CameraConfig::default()).unwrap().render(&random_scene(&mut ChaCha8Rng::seed_from_u64(5100)), 0).unwrap());
    let black = write("black.png", &opencv::core::Mat::new_rows_cols_with_default(480, 640, opencv::core::CV_8UC3, opencv::core::Scalar::all(10.0)).unwrap());
    // The camera zoomed far out: the field covers a quarter of the picture.
    let far = write("far.png", &SyntheticCamera::new(CameraConfig { framing: 0.5, ..CameraConfig::default() }).unwrap().render(&SimTruth::default(), 0).unwrap());
    let out = dir.path().join("field.toml");
    let check = dir.path().join("fitted.png");
    let o = mi20(&["calibrate", "field", &good, &black, &far, "--check", check.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("black.png: skipped, its walls were not found"), "{stderr}");
    assert!(stderr.contains("far.png: skipped: the field found covers") && stderr.contains("less than a third"), "{stderr}");
    // The field is the good picture's, with its check picture alone.
    let field = crate::common::load_vision(&out).field.unwrap();
    let want = SyntheticCamera::new(CameraConfig::default()).unwrap().field().corners_px;
    let worst = field.corners_px.iter().zip(&want).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).fold(0.0, f64::max);
    assert!(worst <= 3.0, "{worst} px");
    assert!(stdout.contains("fitted-good.png") && dir.path().join("fitted-good.png").exists() && !dir.path().join("fitted-black.png").exists(), "{stdout}");
    // No usable picture at all: an error that names them.
    let o = mi20(&["calibrate", "field", &black, &far, "-o", dir.path().join("none.toml").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("the field was found in none of") && err.contains("black.png") && err.contains("far.png") && err.contains("--corners"), "{err}");
    assert!(!dir.path().join("none.toml").exists());
}

#[test]
fn live_halts_the_robots_on_ctrl_z_and_first_again_on_the_resume() {
    // Every process gets footage of its own, long enough to outlast the stops.
    let dirs: std::cell::RefCell<Vec<tempfile::TempDir>> = std::cell::RefCell::new(Vec::new());
    let logs = std::cell::RefCell::new(Vec::new());
    let spawn = || {
        let dir = tempfile::tempdir().unwrap();
        let (child, pty, log) = live_on_footage(&dir, 900);
        dirs.borrow_mut().push(dir);
        logs.borrow_mut().push(log);
        (child, pty)
    };
    let rows = crate::common::signal_table("live", &spawn);
    assert_eq!(rows.len(), 7);
    // Every ending kept the recording whole.
    for log in logs.borrow().iter() {
        let info = mi20(&["info", log.to_str().unwrap(), "--json"]);
        assert!(String::from_utf8_lossy(&info.stdout).contains("\"status\": \"complete\""), "{}", String::from_utf8_lossy(&info.stdout));
    }
}

#[test]
fn live_finishes_its_recording_before_the_disk_is_full_and_plays_on_unrecorded() {
    // On a disk the other tests do not write to, where there is one (the
    // free space they free between the measure and live's start would
    // otherwise be room the recording may take).
    let free = |p: &std::path::Path| nix::sys::statvfs::statvfs(p).map_or(0.0, |s| s.blocks_available() as f64 * s.fragment_size() as f64 / 1e6);
    let shm = std::path::Path::new("/dev/shm");
    let dir = if free(shm) > 300.0 { tempfile::tempdir_in(shm).unwrap() } else { tempfile::tempdir().unwrap() };
    footage_pictures(&dir, 500);
    // The whole footage's log, recorded once with room to spare: the
    // footage cycles through 15 pictures, so how small it is depends on
    // what the compression finds again.
    let (child, pty, whole) = live_on_footage_with(&dir, 500, &["--min-free-mb", "0"]);
    let mut sent = Vec::new();
    crate::common::read_packets(&pty.master, &mut mi20::radio::packet::Deframer::default(), &mut sent, |p| p.last().is_some_and(|p| p.halt) && p.len() > 400);
    assert!(child.wait_with_output().unwrap().status.success());
    let whole_mb = std::fs::metadata(&whole).unwrap().len() as f64 / 1e6;
    std::fs::remove_file(&whole).unwrap();
    // The pictures' blocks are taken before the free space is measured.
    nix::unistd::sync();
    let stat = nix::sys::statvfs::statvfs(dir.path()).unwrap();
    let free_mb = stat.blocks_available() as f64 * stat.fragment_size() as f64 / 1e6;
    // Half the footage's log is left to record in. (Other tests write and
    // delete beside it: what the recording wrote counts against the room
    // whatever they free, and what they write only brings the stop sooner.)
    let (child, pty, log) = live_on_footage_with(&dir, 500, &["--min-free-mb", &format!("{:.1}", free_mb - whole_mb / 2.0)]);
    let mut deframer = mi20::radio::packet::Deframer::default();
    let mut packets = Vec::new();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| p.halt) && p.len() > 400);
    let o = child.wait_with_output().unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.status.code(), Some(1), "a recording cut short is not the one asked for: {err}");
    assert!(err.contains("under --min-free-mb") && err.contains("the match goes on unrecorded"), "{err}");
    assert!(out.contains("footage ended after 500 frames"), "the match did not play on: {out} {err}");
    let at: u64 = err.split("the recording stopped at frame ").nth(1).and_then(|t| t.split(':').next()).unwrap().parse().unwrap();
    assert!(at < 470, "stopped at frame {at}");
    // The robots were driven to the end, through frames nobody recorded.
    assert!(packets.len() >= 490 && packets.iter().skip(at as usize + 20).any(|p| !p.halt), "{} packets", packets.len());
    let file = mi20::log::LogFile::open(&log).unwrap();
    let msgs = file.read_complete(&mi20::log::Filter::default()).unwrap();
    let images = msgs.iter().filter(|m| m.channel == "/camera/image").count() as u64;
    assert_eq!(images, at + 1, "the log holds the frames up to the stop");
    println!("stopped at frame {at} of 500, the log {} bytes", std::fs::metadata(&log).unwrap().len());
}

#[test]
fn an_h264_recording_is_smaller_and_foxglove_rerun_opencv_replay_cut_and_recover_follow_it() {
    let dir = tempfile::tempdir().unwrap();
    let (video, jpeg) = (dir.path().join("h264.mcap"), dir.path().join("jpeg.mcap"));
    // H.264 is record's default; --jpeg-quality chooses JPEG.
    for (log, codec) in [(&video, &[][..]), (&jpeg, &["--jpeg-quality", "90"][..])] {
        let o = mi20(&[&["record", "--duration", "8", "--seed", "5", "-o", log.to_str().unwrap()][..], codec].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains("right id 100.0 %"), "{codec:?}: {}", String::from_utf8_lossy(&o.stdout));
    }
    let (v, j) = (std::fs::metadata(&video).unwrap().len(), std::fs::metadata(&jpeg).unwrap().len());
    println!("8 s: H.264 log {v} bytes, JPEG quality 90 log {j} bytes");
    assert!(v * 4 < j, "H.264 {v} bytes against JPEG {j}");
    // The channel, as the run configuration says it was encoded.
    let info: serde_json::Value = serde_json::from_slice(&mi20(&["info", video.to_str().unwrap(), "--json"]).stdout).unwrap();
    let channels = info["channels"].to_string();
    assert!(channels.contains("/camera/video") && channels.contains("foxglove.CompressedVideo") && !channels.contains("/camera/image"), "{channels}");
    let h264 = &info["run_config"]["world"]["physics"]["camera"]["h264"];
    assert_eq!(h264["keyframe_interval"], 66, "{}", info["run_config"]);
    assert_eq!(h264["bitrate_bps"], 500_000);
    // Foxglove's own class reads every frame: Annex B, a keyframe with its
    // parameter sets every 2 s, stamped at the log time.
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/video_channel.py");
    let python = std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let o = std::process::Command::new(python).arg(script).arg(&video).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(seen["frames"], 267, "{seen}");
    assert_eq!(seen["formats"], serde_json::json!(["h264"]));
    assert_eq!(seen["keyframes"], serde_json::json!([0, 66, 132, 198, 264]));
    assert_eq!(seen["keyframes_with_sps_pps"], 5);
    assert_eq!(seen["annex_b"], true);
    assert_eq!(seen["stamps_match_log_times"], true);
    // Replay through vision decodes exactly the pixels the decoder gave the
    // recording's vision: the same snapshots, message by message.
    let replayed = dir.path().join("replayed.mcap");
    let o = mi20(&["replay", video.to_str().unwrap(), "--from", "vision", "-o", replayed.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let msgs = mi20::log::LogFile::open(&replayed).unwrap().read_complete(&mi20::log::Filter::default()).unwrap();
    let of = |channel: &str| msgs.iter().filter(|m| m.channel == channel).map(|m| m.msg.clone()).collect::<Vec<_>>();
    let (recorded, again) = (of("/vision/snapshot"), of("/replay/vision/snapshot"));
    assert_eq!(recorded.len(), 267);
    assert!(recorded == again, "replay through vision found other things in the same frames");
    // Exported as the stream it is (.h264) and encoded again (.mp4), it
    // plays in OpenCV with every frame.
    for name in ["video.h264", "video.mp4"] {
        let out = dir.path().join(name);
        let o = mi20(&["export", "video", video.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let mut capture = opencv::videoio::VideoCapture::from_file_def(out.to_str().unwrap()).unwrap();
        let (mut frame, mut frames) = (opencv::core::Mat::default(), 0);
        while opencv::prelude::VideoCaptureTrait::read(&mut capture, &mut frame).unwrap() {
            assert_eq!((opencv::prelude::MatTraitConst::cols(&frame), opencv::prelude::MatTraitConst::rows(&frame)), (640, 480));
            frames += 1;
        }
        assert_eq!(frames, 267, "{name}");
    }
    // The viewer's recording holds the stream as Rerun's VideoStream, a
    // sample a frame, which the official CLI reads.
    let rrd = dir.path().join("video.rrd");
    let o = mi20(&["view", video.to_str().unwrap(), "--save", rrd.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = crate::common::rerun_cli(&["rrd", "print", rrd.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = String::from_utf8_lossy(&o.stdout);
    assert!(printed.contains("VideoStream:sample") && printed.contains("VideoStream:codec"), "{printed}");
    let samples: usize = printed
        .lines()
        .filter(|l| l.contains("/camera/image") && l.contains("VideoStream:sample"))
        .filter_map(|l| l.split(" with ").nth(1)?.split(' ').next()?.parse::<usize>().ok())
        .sum();
    assert_eq!(samples, 267, "{printed}");
    // A flipped byte in one chunk: recover keeps every other group, and
    // names the frames after the loss that could not be decoded, left out
    // up to the next keyframe; vision reads every frame kept.
    let mut bytes = std::fs::read(&video).unwrap();
    let chunk = crate::common::mcap_records(&bytes).into_iter().filter(|r| r.1 == 0x06).nth(2).unwrap();
    bytes[chunk.0 + 9 + chunk.2 / 2] ^= 0x40;
    let (flipped, recovered) = (dir.path().join("flipped.mcap"), dir.path().join("recovered.mcap"));
    std::fs::write(&flipped, &bytes).unwrap();
    let o = mi20(&["recover", flipped.to_str().unwrap(), "-o", recovered.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success() && said.contains("lost:") && said.contains("H.264 frames on /camera/video"), "{said}");
    let skipped: usize = said.split("skipped:  ").nth(1).and_then(|t| t.split(' ').next()).unwrap().parse().unwrap();
    let o = std::process::Command::new(std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned())).arg(script).arg(&recovered).output().unwrap();
    let kept: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let replayed = dir.path().join("recovered-replayed.mcap");
    let o = mi20(&["replay", recovered.to_str().unwrap(), "--from", "vision", "-o", replayed.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let msgs = mi20::log::LogFile::open(&replayed).unwrap().read_complete(&mi20::log::Filter::default()).unwrap();
    let whole = msgs
        .iter()
        .filter(|m| m.channel == "/replay/vision/snapshot")
        .filter(|m| matches!(&m.msg, mi20::msg::Msg::Snapshot(s) if s.robots.iter().all(|r| r.seen)))
        .count();
    println!("recovered: {} frames kept, {skipped} left out after the loss; vision saw every robot in {whole}", kept["frames"]);
    // The statistics of the replay count the frames vision had no picture for.
    let o = mi20(&["stats", replayed.to_str().unwrap()]);
    let stats = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && stats.contains("replayed    the replay's vision"), "{stats}");
    assert!(stats.contains(&format!("no picture  {skipped} of ")), "{skipped} frames left out: {stats}");
    assert!(skipped > 0, "{said}");
    assert!(whole as u64 * 100 >= kept["frames"].as_u64().unwrap() * 99, "{whole} of {} frames", kept["frames"]);
    // A cut that starts inside a group starts on a keyframe (its first
    // group encoded again) and replays through vision from its first frame.
    let cut = dir.path().join("cut.mcap");
    let o = mi20(&["cut", video.to_str().unwrap(), "--from", "2.5", "--to", "7.5", "-o", cut.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = std::process::Command::new(std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned())).arg(script).arg(&cut).output().unwrap();
    let seen: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(seen["keyframes"][0], 0, "{seen}");
    assert_eq!(seen["keyframes"][1], 48, "the recorded keyframe at 3.96 s is copied: {seen}");
    assert_eq!(seen["keyframes"][2], 114, "and the one at 5.94 s: {seen}");
    let replayed = dir.path().join("cut-replayed.mcap");
    let o = mi20(&["replay", cut.to_str().unwrap(), "--from", "vision", "-o", replayed.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let msgs = mi20::log::LogFile::open(&replayed).unwrap().read_complete(&mi20::log::Filter::default()).unwrap();
    let snapshots: Vec<&mi20::msg::v1::Snapshot> = msgs
        .iter()
        .filter(|m| m.channel == "/replay/vision/snapshot")
        .filter_map(|m| match &m.msg {
            mi20::msg::Msg::Snapshot(s) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(snapshots.len(), seen["frames"].as_u64().unwrap() as usize);
    assert!(snapshots[0].robots.iter().all(|r| r.seen), "the cut's first frame shows nothing to vision");
    let found = snapshots.iter().flat_map(|s| &s.robots).filter(|r| r.seen).count();
    assert!(found * 100 >= snapshots.len() * 5 * 99, "{found} of {} robots", snapshots.len() * 5);
}

#[test]
fn live_with_h264_reads_the_raw_frames_and_logs_them_encoded() {
    let dir = tempfile::tempdir().unwrap();
    let (child, pty, log) = live_on_footage_with(&dir, 40, &["--camera-codec", "h264"]);
    let mut deframer = mi20::radio::packet::Deframer::default();
    let mut packets = Vec::new();
    crate::common::read_packets(&pty.master, &mut deframer, &mut packets, |p| p.last().is_some_and(|p| p.halt) && p.len() > 30);
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let msgs = mi20::log::LogFile::open(&log).unwrap().read_complete(&mi20::log::Filter::default()).unwrap();
    let count = |channel: &str| msgs.iter().filter(|m| m.channel == channel).count();
    assert_eq!((count("/camera/video"), count("/camera/image")), (40, 0));
    // Vision read every frame as the camera gave it: every robot the
    // footage shows is found, the first frame too.
    let found: Vec<usize> = msgs
        .iter()
        .filter_map(|m| match &m.msg {
            mi20::msg::Msg::Snapshot(s) => Some(s.robots.iter().filter(|r| r.seen).count()),
            _ => None,
        })
        .collect();
    assert_eq!(found.len(), 40);
    assert!(found[0] > 0 && found.iter().all(|&n| n == found[0]), "{found:?}");
    // And the stream replays through vision.
    let replayed = dir.path().join("replayed.mcap");
    let o = mi20(&["replay", log.to_str().unwrap(), "--from", "vision", "-o", replayed.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
