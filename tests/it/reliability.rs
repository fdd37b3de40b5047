//! What mi20 promises when things go wrong: outputs never destroy an
//! input, damaged logs keep what survives and say what was lost, and a
//! viewer that cannot run leaves an `.rrd` behind. The README's reliability
//! section lists each promise with its test here.

use std::path::{Path, PathBuf};

use crate::common::{in_dir, path_str, rerun_cli, run, stderr, stdout, tmp};
use rand::{Rng, SeedableRng};

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")
}

/// A copy of the demo in `dir`, so a command that wrongly wrote over its
/// input would show.
fn demo_copy(dir: &tempfile::TempDir) -> PathBuf {
    let copy = in_dir(dir, "match.mcap");
    std::fs::copy(demo(), &copy).unwrap();
    copy
}

fn recovered_messages(stdout: &str) -> u64 {
    stdout.split_whitespace().skip_while(|w| *w != "recovered").nth(1).and_then(|n| n.parse().ok()).unwrap_or(0)
}

#[test]
fn no_command_writes_over_its_input_under_any_name() {
    let dir = tmp();
    let log = demo_copy(&dir);
    let before = std::fs::read(&log).unwrap();
    let hard = in_dir(&dir, "hard.mcap");
    std::fs::hard_link(&log, &hard).unwrap();
    let soft = in_dir(&dir, "soft.mcap");
    std::os::unix::fs::symlink(&log, &soft).unwrap();
    let sql = in_dir(&dir, "q.sql");
    std::fs::write(&sql, "SELECT * FROM matches").unwrap();
    let (l, q) = (path_str(&log), path_str(&sql));
    for target in [&log, &hard, &soft] {
        let t = path_str(target);
        let commands: Vec<Vec<&str>> = vec![
            vec!["stats", l, "-o", t],
            vec!["stats", l, "--format", "json", "-o", t],
            vec!["analyze", l, q, "-o", t],
            vec!["view", l, "--save", t],
            vec!["calibrate", "dead-time", l, "--write-config", t],
            vec!["calibrate", "dead-time", l, "--chart", t],
            vec!["replay", l, "--from", "strategy", "-o", t],
            vec!["recover", l, "-o", t],
        ];
        for mut args in commands {
            // --force replaces an existing file, never an input.
            for force in [false, true] {
                if force {
                    args.push("--force");
                }
                let o = run(&args);
                assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
                assert!(stderr(&o).contains("is the input") && stderr(&o).contains("match.mcap"), "{args:?}: {}", stderr(&o));
                assert_eq!(std::fs::read(&log).unwrap(), before, "{args:?} changed its input");
            }
        }
    }
    // The other inputs: a strategy file, a picture, a calibration's pictures.
    let strategy = in_dir(&dir, "mine.toml");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/strategy/builtin/ball-chaser.toml"), &strategy).unwrap();
    let strategy_before = std::fs::read(&strategy).unwrap();
    let o = run(&["record", "--duration", "1", "--home", path_str(&strategy), "-o", path_str(&strategy), "--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is the input"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&strategy).unwrap(), strategy_before);
    let picture = in_dir(&dir, "frame.png");
    let frame = black_png();
    std::fs::write(&picture, &frame).unwrap();
    for args in [
        vec!["vision", path_str(&picture), "--debug-image", path_str(&picture), "--force"],
        vec!["calibrate", "colours", path_str(&picture), "--sample", "ball=10,10", "-o", path_str(&picture), "--force"],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains("is the input"), "{args:?}: {}", stderr(&o));
        assert_eq!(std::fs::read(&picture).unwrap(), frame);
    }
}

#[test]
fn an_existing_output_is_replaced_only_with_force_and_never_half_written() {
    let dir = tmp();
    let log = demo_copy(&dir);
    let out = in_dir(&dir, "stats.json");
    std::fs::write(&out, "keep me").unwrap();
    let o = run(&["stats", path_str(&log), "--format", "json", "-o", path_str(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("stats.json: exists; pass --force"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me");
    let o = run(&["stats", path_str(&log), "--format", "json", "-o", path_str(&out), "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(v["teams"]["home"]["shots"].is_u64());
    // Nothing is left under a partial name, and a failed write leaves the
    // old file as it was.
    assert!(!in_dir(&dir, "stats.partial.json").exists());
    let o = run(&["analyze", path_str(&log), path_str(&in_dir(&dir, "missing.sql")), "-o", path_str(&out), "--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(v == serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&out).unwrap()).unwrap());
    assert!(!in_dir(&dir, "stats.partial.json").exists());
}

#[test]
fn recover_names_one_lost_chunk_once_and_sums_up_apart() {
    let dir = tmp();
    let mut b = std::fs::read(demo()).unwrap();
    b[2_000_000] ^= 0xff;
    let damaged = in_dir(&dir, "flipped.mcap");
    std::fs::write(&damaged, &b).unwrap();
    let o = run(&["recover", path_str(&damaged), "-o", path_str(&in_dir(&dir, "fixed.mcap"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    // One chunk lost: one line says where, and one line sums up; no second
    // "lost ... after byte" reads like another loss.
    assert_eq!(text.matches("lost:").count(), 1, "{text}");
    assert!(!text.contains("after byte"), "{text}");
    let all = text.lines().find(|l| l.starts_with("in all:")).unwrap_or_else(|| panic!("{text}"));
    assert!(all.contains("in the stretch above"), "{all}");
}

#[test]
fn recover_steps_over_damaged_chunks_and_names_every_lost_span() {
    let dir = tmp();
    let bytes = std::fs::read(demo()).unwrap();
    let total = 8130.0;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
    let (mut kept, mut flips) = (0.0, 0);
    let damaged = in_dir(&dir, "flipped.mcap");
    let out = in_dir(&dir, "recovered.mcap");
    for _ in 0..50 {
        let mut b = bytes.clone();
        let at = rng.random_range(8..b.len());
        b[at] ^= 1 << rng.random_range(0..8);
        std::fs::write(&damaged, &b).unwrap();
        let o = run(&["recover", path_str(&damaged), "-o", path_str(&out), "--force"]);
        assert!(o.status.success(), "flip at {at}: {}", stderr(&o));
        let n = recovered_messages(&stdout(&o));
        // What recover says it kept is what the file holds.
        let read = mi20::log::LogFile::open(&out).unwrap().read_complete(&mi20::log::Filter::default()).unwrap().len() as u64;
        assert_eq!(n, read, "flip at {at}");
        if n < total as u64 {
            assert!(stdout(&o).contains("lost:"), "flip at {at} lost {} messages unnamed: {}", total as u64 - n, stdout(&o));
        }
        kept += n as f64 / total;
        flips += 1;
    }
    let mean = kept / flips as f64;
    println!("recover kept {:.1} % of the messages on average over {flips} flips", 100.0 * mean);
    assert!(mean >= 0.9, "kept {:.1} % on average", 100.0 * mean);
}

#[test]
fn a_record_of_unknown_kind_is_damage_with_the_counts_not_a_complete_log() {
    let dir = tmp();
    let mut bytes = std::fs::read(demo()).unwrap();
    let chunk = crate::common::mcap_records(&bytes).into_iter().filter(|r| r.1 == 0x06).nth(2).expect("a third chunk").0;
    bytes[chunk] = 0x80;
    let log = in_dir(&dir, "unknown.mcap");
    std::fs::write(&log, &bytes).unwrap();
    let o = run(&["info", path_str(&log), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["status"], "damaged");
    let problem = v["problems"][0].as_str().unwrap();
    assert!(problem.contains("the summary promises 8130 messages but") && problem.contains(&format!("0x80 at byte {chunk}")), "{problem}");
    let o = run(&["stats", path_str(&log)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("unknown.mcap") && stderr(&o).contains("promises 8130"), "{}", stderr(&o));
    let o = run(&["recover", path_str(&log), "-o", path_str(&in_dir(&dir, "r.mcap"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("of the 8130 its summary promises") && stdout(&o).contains("opcode 0x80"), "{}", stdout(&o));
}

#[test]
fn garbage_after_the_magic_is_damage_not_a_stopped_writer() {
    let dir = tmp();
    let mut bytes = mcap_magic();
    bytes.extend((0..4000u32).map(|i| (i.wrapping_mul(2654435761) >> 11) as u8 | 0x40));
    let log = in_dir(&dir, "garbage.mcap");
    std::fs::write(&log, &bytes).unwrap();
    let o = run(&["info", path_str(&log)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("damaged at byte 8") && stderr(&o).contains("no MCAP record starts here"), "{}", stderr(&o));
}

/// A black 640 x 480 picture, as PNG.
fn black_png() -> Vec<u8> {
    use opencv::core::{Mat, Scalar, Vector, CV_8UC3};
    let image = Mat::new_rows_cols_with_default(480, 640, CV_8UC3, Scalar::all(0.0)).unwrap();
    let mut png = Vector::<u8>::new();
    assert!(opencv::imgcodecs::imencode(".png", &image, &mut png, &Vector::new()).unwrap());
    png.iter().collect()
}

fn mcap_magic() -> Vec<u8> {
    b"\x89MCAP0\r\n".to_vec()
}

#[test]
fn with_no_display_view_saves_the_rrd_instead_of_waiting_on_a_viewer() {
    let _port = VIEWER_PORT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp();
    let log = demo_copy(&dir);
    let o = crate::common::mi20().args(["view", path_str(&log)]).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rrd = in_dir(&dir, "match.rrd");
    assert!(String::from_utf8_lossy(&o.stderr).contains("no display for the Rerun viewer"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout(&o).contains(&format!("written:  {}", rrd.display())), "{}", stdout(&o));
    assert!(rerun_cli(&["rrd", "verify", path_str(&rrd)]).status.success());
    // Asked for a window where none can open: the same, and the existing
    // .rrd is replaced only with --force.
    let o = crate::common::mi20().args(["view", path_str(&log), "--spawn"]).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no display") && stderr(&o).contains("match.rrd: exists; pass --force"), "{}", stderr(&o));
    let o = crate::common::mi20().args(["view", path_str(&log), "--spawn", "--force"]).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_viewer_that_dies_at_start_is_noticed_and_the_rrd_saved() {
    let _port = VIEWER_PORT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp();
    let log = demo_copy(&dir);
    // A display nobody serves: the real viewer starts and exits at once.
    let o = crate::common::mi20().args(["view", path_str(&log)]).env("DISPLAY", ":193").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("the rerun viewer exited at once with status") || err.contains("did not listen"), "{err}");
    assert!(err.contains("saving") && in_dir(&dir, "match.rrd").exists(), "{err}");
}

/// One viewer test at a time: they share the viewer's port.
static VIEWER_PORT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The local addresses listening on TCP `port`, from /proc/net/tcp and
/// tcp6, as hex (`0100007F` is 127.0.0.1, `00000000` every interface).
fn listening_on(port: u16) -> Vec<String> {
    let mut out = Vec::new();
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let text = std::fs::read_to_string(table).unwrap_or_default();
        for line in text.lines().skip(1) {
            let cols: Vec<&str> = line.split_whitespace().collect();
            let (Some(local), Some(state)) = (cols.get(1), cols.get(3)) else { continue };
            let Some((addr, p)) = local.split_once(':') else { continue };
            if *state == "0A" && u16::from_str_radix(p, 16) == Ok(port) {
                out.push(addr.to_owned());
            }
        }
    }
    out
}

/// Stop every process whose command line holds all of `words`.
fn kill_processes_with(words: &[&str]) {
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else { continue };
        let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if words.iter().all(|w| cmdline.contains(w)) {
            let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL);
        }
    }
}

#[test]
fn the_spawned_viewer_listens_on_loopback_only() {
    let _port = VIEWER_PORT.lock().unwrap_or_else(|e| e.into_inner());
    // A real display and a software GPU, as .ci/install provides them.
    let n = 100 + std::process::id() % 100;
    let display = format!(":{n}");
    let mut xvfb = std::process::Command::new("Xvfb")
        .args([display.as_str(), "-screen", "0", "1280x800x24", "-nolisten", "tcp"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("Xvfb (run .ci/install)");
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    while !socket.exists() {
        assert!(xvfb.try_wait().unwrap().is_none(), "Xvfb exited");
        std::thread::yield_now();
    }
    let dir = tmp();
    let log = demo_copy(&dir);
    // The viewer inherits mi20's standard output: to files, so that
    // waiting on mi20 does not wait on the viewer.
    let (out, err) = (in_dir(&dir, "out.txt"), in_dir(&dir, "err.txt"));
    let status = crate::common::mi20()
        .args(["view", path_str(&log), "--spawn"])
        .env("DISPLAY", &display)
        .env("WGPU_BACKEND", "vulkan")
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .status()
        .unwrap();
    let listening = listening_on(9876);
    kill_processes_with(&["rerun", "--port=9876"]);
    let _ = xvfb.kill();
    let _ = xvfb.wait();
    let (out, err) = (std::fs::read_to_string(out).unwrap(), std::fs::read_to_string(err).unwrap());
    assert!(status.success(), "{err}");
    assert!(out.contains("sent to:  the spawned viewer at rerun+http://127.0.0.1:9876/proxy"), "{out}");
    assert!(!listening.is_empty(), "nothing listened on port 9876");
    assert!(listening.iter().all(|a| a == "0100007F"), "the viewer listens beyond loopback: {listening:?}");

    // --serve hosts the stream itself, on loopback too, until a signal.
    while !listening_on(9876).is_empty() {
        std::thread::yield_now(); // the killed viewer's socket closing
    }
    let mut serve = crate::common::mi20()
        .args(["view", path_str(&log), "--serve"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let listening = loop {
        let l = listening_on(9876);
        if !l.is_empty() {
            break l;
        }
        assert!(serve.try_wait().unwrap().is_none(), "view --serve exited");
        std::thread::yield_now();
    };
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(serve.id() as i32), nix::sys::signal::Signal::SIGINT).unwrap();
    assert!(serve.wait().unwrap().success());
    assert!(listening.iter().all(|a| a == "0100007F"), "--serve listens beyond loopback: {listening:?}");
}

#[test]
fn every_numeric_option_is_refused_outside_its_range_by_name() {
    let cases: [(&[&str], &str); 14] = [
        (&["record", "--duration", "NaN"], "--duration"),
        (&["record", "--min-free-mb", "NaN"], "--min-free-mb"),
        (&["live", "--camera", "0", "--serial", "/dev/null", "--min-free-mb=-5"], "--min-free-mb"),
        (&["record", "--camera-fps", "1e9"], "--camera-fps"),
        (&["record", "--jpeg-quality", "0"], "--jpeg-quality"),
        (&["record", "--noise", "inf"], "--noise"),
        (&["radio", "--serial", "/dev/null", "--left", "NaN"], "--left"),
        (&["radio", "--serial", "/dev/null", "--right", "1e6"], "--right"),
        (&["radio", "--serial", "/dev/null", "--duration", "1e30"], "--duration"),
        (&["radio", "--serial", "/dev/null", "--baud", "1"], "--baud"),
        (&["live", "--camera", "0", "--serial", "/dev/null", "--duration=-1"], "--duration"),
        (&["view", "logs/demo-seed7.mcap", "--from", "NaN"], "--from"),
        (&["explain", "logs/demo-seed7.mcap", "--robot", "1", "--at", "inf"], "--at"),
        (&["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--duration", "0.5"], "--duration"),
    ];
    for (args, option) in cases {
        let o = crate::common::mi20().current_dir(env!("CARGO_MANIFEST_DIR")).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(option) && err.contains("must be"), "{args:?}: {err}");
    }
}

#[test]
fn every_command_that_loads_a_strategy_says_its_warnings() {
    let dir = tmp();
    let chaser = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/strategy/builtin/ball-chaser.toml")).unwrap();
    // Without K3 nothing leaves the keeper's "clear" state.
    let k3 = chaser.find("[[roles.transitions]]\nname = \"K3\"").unwrap();
    let end = k3 + chaser[k3..].find("\n\n").unwrap();
    let text = format!("{}{}", &chaser[..k3], &chaser[end + 2..]);
    let strategy = in_dir(&dir, "dead-end.toml");
    std::fs::write(&strategy, text).unwrap();
    let s = path_str(&strategy);
    let log = demo_copy(&dir);
    let out = in_dir(&dir, "r.mcap");
    for args in [
        vec!["fsm", s],
        vec!["record", "--duration", "0.1", "--home", s, "-o", path_str(&in_dir(&dir, "m.mcap"))],
        vec!["replay", path_str(&log), "--from", "strategy", "--strategy", s, "-o", path_str(&out)],
        vec!["tournament", "--home", "ball-chaser", "--away", s, "--matches", "2", "--duration", "1"],
    ] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("dead-end.toml:") && stderr(&o).contains("state \"clear\" is a dead end"), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn the_smaller_defects_each_get_a_clear_answer() {
    let _port = VIEWER_PORT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp();
    let log = demo_copy(&dir);
    // A log with no messages is nothing to compare with.
    let empty = crate::common::record(&dir, "empty.mcap", &["--duration", "0.01"]);
    let o = run(&["diff", path_str(&empty), path_str(&log)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("empty.mcap: holds no messages"), "{}", stderr(&o));
    // A time past the end of the log.
    let o = run(&["explain", path_str(&log), "--robot", "2", "--at", "1e300"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--at 1e300 s is after the end of") && stderr(&o).contains("(19.980 s)"), "{}", stderr(&o));
    // A second server on a port that is taken is refused, not claimed.
    let taken = std::net::TcpListener::bind(("127.0.0.1", 9876)).unwrap();
    let o = run(&["view", path_str(&log), "--serve"]);
    drop(taken);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--serve: 127.0.0.1:9876 is taken"), "{}", stderr(&o));
}

#[test]
fn a_file_any_option_reads_is_an_input_that_force_never_replaces() {
    let dir = tmp();
    let vision = in_dir(&dir, "vis.toml");
    let text = include_str!("../footage/corner-layout.toml");
    std::fs::write(&vision, text).unwrap();
    let o = run(&["record", "--duration", "0.3", "--calibration", path_str(&vision), "-o", path_str(&vision), "--force"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("is the input") && stderr(&o).contains("vis.toml"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&vision).unwrap(), text, "the vision file was replaced");
    let field = in_dir(&dir, "h.toml");
    let field_text = include_str!("../python/big_field.toml");
    std::fs::write(&field, field_text).unwrap();
    let demo = demo();
    for args in [
        vec!["report", path_str(&demo), "--field", path_str(&field), "-o", path_str(&field), "--force"],
        vec!["stats", path_str(&demo), "--field", path_str(&field), "--format", "json", "-o", path_str(&field), "--force"],
        vec!["view", path_str(&demo), "--field", path_str(&field), "--save", path_str(&field), "--force"],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("is the input"), "{args:?}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&field).unwrap(), field_text, "{args:?} replaced the field file");
    }
}

/// The demo's first `len` bytes as `DIR/NAME`: a log whose writer was
/// stopped there.
fn demo_cut_at(dir: &tempfile::TempDir, name: &str, len: usize) -> PathBuf {
    let path = in_dir(dir, name);
    std::fs::write(&path, &std::fs::read(demo()).unwrap()[..len]).unwrap();
    path
}

#[test]
fn a_killed_recording_recovers_into_the_name_it_was_to_have_as_its_readers_suggest() {
    let dir = tmp();
    let partial = demo_cut_at(&dir, "match.partial.mcap", 3_000_000);
    let o = run(&["info", path_str(&partial)]);
    let whole = in_dir(&dir, "match.mcap");
    let suggested = format!("mi20 recover {} -o {}", path_str(&partial), path_str(&whole));
    assert!(stderr(&o).contains(&suggested), "{}", stderr(&o));
    let o = run(&["recover", path_str(&partial), "-o", path_str(&whole)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&partial).unwrap(), &std::fs::read(demo()).unwrap()[..3_000_000], "the input was touched");
    let o = run(&["info", path_str(&whole), "--json"]);
    let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(info["status"], "complete");
    assert!(std::fs::read_dir(dir.path()).unwrap().count() == 2, "a partial file was left behind");
}

#[test]
fn absurd_sizes_are_refused_by_option_before_anything_runs() {
    for (args, option) in [
        (vec!["record", "--duration", "1e30"], "--duration"),
        (vec!["record", "--half-s", "1e30"], "--half-s"),
        (vec!["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--matches", "1000000000"], "--matches"),
        (vec!["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--jobs", "100000"], "--jobs"),
        (vec!["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--jobs", "0"], "--jobs"),
        (vec!["tournament", "--home", "ball-chaser", "--away", "ball-chaser", "--duration", "1e9"], "--duration"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(option) && !stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
        assert!(stdout(&o).is_empty(), "{args:?} started: {}", stdout(&o));
    }
}

#[test]
fn a_cut_short_log_is_said_to_be_by_cat_and_in_what_filter_and_cut_write() {
    let dir = tmp();
    let short = demo_cut_at(&dir, "short.mcap", 5_349_195);
    let o = run(&["cat", path_str(&short)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("short.mcap: unfinished"), "cat said nothing: {}", stderr(&o));
    let status = |log: &Path, record: &str| {
        let o = run(&["info", path_str(log), "--json"]);
        let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        info["metadata"][record]["input_status"].as_str().unwrap_or_default().to_owned()
    };
    let filtered = in_dir(&dir, "filtered.mcap");
    let o = run(&["filter", path_str(&short), "--topic", "/sim/truth", "-o", path_str(&filtered)]);
    assert!(o.status.success() && stderr(&o).contains("mi20.filter.input_status"), "{}", stderr(&o));
    assert!(status(&filtered, "mi20.filter").starts_with("unfinished: its writer stopped at byte"), "{}", status(&filtered, "mi20.filter"));
    let cut = in_dir(&dir, "cut.mcap");
    let o = run(&["cut", path_str(&short), "--from", "1", "--to", "3", "-o", path_str(&cut)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(status(&cut, "mi20.cut").starts_with("unfinished"), "{}", status(&cut, "mi20.cut"));
    let whole = in_dir(&dir, "whole.mcap");
    let o = run(&["cut", path_str(&demo()), "--from", "1", "--to", "3", "-o", path_str(&whole)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(status(&whole, "mi20.cut"), "complete");
}

#[test]
fn a_flip_in_the_summary_or_footer_is_noticed_and_the_whole_data_still_reads() {
    let dir = tmp();
    let bytes = std::fs::read(demo()).unwrap();
    // The footer: opcode, length, summary start, summary offset start, CRC; then the magic.
    let footer = bytes.len() - 8 - 29;
    assert_eq!(bytes[footer], 0x02);
    let summary_start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize;
    let flipped = in_dir(&dir, "flipped.mcap");
    let span = bytes.len() - 8 - summary_start;
    for k in 0..24 {
        let at = summary_start + k * span / 24;
        let mut b = bytes.clone();
        b[at] ^= 0x04;
        std::fs::write(&flipped, &b).unwrap();
        let o = run(&["info", path_str(&flipped), "--json"]);
        let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap_or_else(|_| panic!("flip at {at}: {}", stderr(&o)));
        assert_ne!(info["status"], "complete", "a flip at byte {at} (summary from {summary_start}) went unnoticed");
        assert_eq!(o.status.code(), Some(1), "flip at {at}");
        // What is readable is read: the data before the summary is whole.
        assert_eq!(info["message_count"], 8130, "flip at {at}: {}", info["problems"]);
    }
}

#[test]
fn a_chunk_length_that_claims_a_gibibyte_is_damage_not_an_unfinished_log() {
    let dir = tmp();
    let mut bytes = std::fs::read(demo()).unwrap();
    // The first chunk's length field.
    let mut pos = 8;
    while bytes[pos] != 0x06 {
        pos += 9 + u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
    }
    bytes[pos + 1..pos + 9].copy_from_slice(&(1u64 << 30).to_le_bytes());
    let log = in_dir(&dir, "gib.mcap");
    std::fs::write(&log, &bytes).unwrap();
    let o = run(&["info", path_str(&log), "--json"]);
    let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(info["status"], "damaged", "{}", info["problems"]);
    let problem = info["problems"][0].as_str().unwrap();
    assert!(problem.contains("the length is damaged") && problem.contains("in all past the damage"), "{problem}");
    let o = run(&["recover", path_str(&log), "-o", path_str(&in_dir(&dir, "fixed.mcap"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let kept = mi20::log::LogFile::open(&in_dir(&dir, "fixed.mcap")).unwrap().read_complete(&mi20::log::Filter::default()).unwrap().len();
    assert!(kept * 10 >= 8130 * 9, "recover kept {kept} of 8130");
}

/// The free space of the disk holding `dir`, in MB.
fn free_mb(dir: &Path) -> f64 {
    let stat = nix::sys::statvfs::statvfs(dir).unwrap();
    stat.blocks_available() as f64 * stat.fragment_size() as f64 / 1e6
}

#[test]
fn a_recording_stops_before_the_disk_is_full_and_finishes_its_log() {
    let dir = tmp();
    // Asked to leave more than the disk has: refused before anything is written.
    let refused = in_dir(&dir, "refused.mcap");
    let o = run(&["record", "--duration", "1", "--min-free-mb", "1e9", "-o", path_str(&refused)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("refused.mcap: its disk has") && stderr(&o).contains("under --min-free-mb"), "{}", stderr(&o));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "a file was written");

    // The disk fills as it records: the match stops in time and the log is
    // finished. (Other tests write and delete beside it: what the recording
    // wrote counts against the room whatever they free, and 300 s of match
    // with images are far more than the 30 MB allowed.)
    let log = in_dir(&dir, "filling.mcap");
    nix::unistd::sync();
    let leave = format!("{:.0}", free_mb(dir.path()) - 30.0);
    let o = run(&["record", "--duration", "300", "--min-free-mb", &leave, "-o", path_str(&log)]);
    assert_eq!(o.status.code(), Some(1), "a match cut short by the disk is not the match asked for: {}", stderr(&o));
    assert!(stderr(&o).contains("of the 300.00 asked: the disk holding") && stderr(&o).contains("the log is finished and valid"), "{}", stderr(&o));
    let info = run(&["info", path_str(&log)]);
    assert!(info.status.success() && stdout(&info).contains("status:    complete"), "{}", stdout(&info));
    let seconds: f64 = stdout(&info).lines().find_map(|l| l.strip_prefix("duration:")).and_then(|d| d.split_whitespace().next()).unwrap().parse().unwrap();
    assert!(seconds < 300.0, "{seconds}");
    // It says so with the statistics it still prints.
    assert!(stdout(&o).contains("statistics"), "{}", stdout(&o));
}

#[test]
fn a_flip_where_no_chunk_crc_looks_is_noticed_by_the_data_section_crc() {
    let dir = tmp();
    let bytes = std::fs::read(demo()).unwrap();
    let records = crate::common::mcap_records(&bytes);
    // A message index after a chunk, and a chunk's end time: neither is
    // under a chunk's own CRC, and no reader of messages needs them.
    let index = records.iter().filter(|r| r.1 == 0x07).nth(3).unwrap().0;
    let chunk = records.iter().filter(|r| r.1 == 0x06).nth(2).unwrap().0;
    let flipped = in_dir(&dir, "flipped.mcap");
    for at in [index + 9 + 20, chunk + 9 + 9] {
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        std::fs::write(&flipped, &b).unwrap();
        let o = run(&["info", path_str(&flipped), "--json"]);
        let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(info["status"], "data damaged", "a flip at byte {at} went unnoticed: {}", info["problems"]);
        assert_eq!(o.status.code(), Some(1));
        assert_eq!(info["message_count"], 8130);
        // Every reader says so, and reads every message.
        let o = run(&["stats", path_str(&flipped)]);
        assert!(o.status.success() && stderr(&o).contains("the data section's CRC"), "{}", stderr(&o));
        let o = run(&["recover", path_str(&flipped), "-o", path_str(&in_dir(&dir, "fixed.mcap")), "--force"]);
        assert!(stdout(&o).contains("damaged:  outside the messages") && stdout(&o).contains("recovered 8130 messages"), "{}", stdout(&o));
        let o = run(&["info", path_str(&in_dir(&dir, "fixed.mcap"))]);
        assert!(stdout(&o).contains("status:    complete"), "{}", stdout(&o));
    }
}
