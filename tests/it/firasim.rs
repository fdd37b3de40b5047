//! A world nobody here wrote: rSim (RoboCIn's VSS simulator on ODE) behind
//! the FIRASim protocol, through `tests/python/rsim_bridge.py`.

use std::io::{BufRead as _, BufReader};
use std::process::{Child, Command, Stdio};

use crate::common::*;

/// The Python that has rc-robosim (`.ci/install` puts it in a venv of
/// CPython 3.10).
fn rsim_python() -> String {
    std::env::var("MI20_RSIM_PYTHON").unwrap_or_else(|_| format!("{}/.cache/mi20/rsim/bin/python", std::env::var("HOME").unwrap_or_default()))
}

/// A free UDP port on the loopback.
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The bridge, listening for commands on `commands` and sending
/// environments to `vision`; returns once it says it is ready.
fn bridge(commands: &str, vision: &str) -> Child {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut child = Command::new(rsim_python())
        .arg(root.join("tests/python/rsim_bridge.py"))
        .args(["--commands", commands, "--vision", vision, "--idle-s", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}; run .ci/install", rsim_python()));
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "ready", "the bridge did not start");
    child
}

#[test]
fn a_match_through_the_firasim_protocol_against_rsim_is_a_log_like_any_other() {
    let dir = tmp();
    let (commands, vision) = (format!("127.0.0.1:{}", free_port()), format!("127.0.0.1:{}", free_port()));
    let mut sim = bridge(&commands, &vision);
    let log = in_dir(&dir, "rsim.mcap");
    let o = run(&[
        "record", "--world", "firasim", "--firasim-vision", &vision, "--firasim-command", &commands, "--duration", "8", "--seed", "3",
        "--no-images", "-o", path_str(&log),
    ]);
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(o.status.success(), "{}", stderr(&o));

    let info: serde_json::Value = serde_json::from_str(&stdout(&run(&["info", path_str(&log), "--json"]))).unwrap();
    assert_eq!(info["status"], "complete");
    assert_eq!(info["run_config"]["world"]["implementation"], "firasim");
    assert_eq!(info["run_config"]["world"]["firasim"]["command_addr"], commands.as_str());
    // The frames are rSim's: our referee placed both teams at the kick-off
    // through the protocol, and the robots then drove in its physics.
    let o = run(&["cat", path_str(&log), "--topic", "/sim/truth", "--json"]);
    let truths: Vec<serde_json::Value> = stdout(&o).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(truths.len(), 267);
    let pose = |t: &serde_json::Value, team: &str, id: u64| {
        let r = t["message"]["robots"].as_array().unwrap().iter().find(|r| r["team"] == team && r["robot_id"] == id).cloned().unwrap();
        (r["pose"]["x_mm"].as_f64().unwrap(), r["pose"]["y_mm"].as_f64().unwrap())
    };
    // Our keeper stands at its kick-off spot after the first replacement.
    let keeper = pose(&truths[1], "TEAM_HOME", 0);
    assert!((keeper.0 + 1000.0).abs() < 60.0 && keeper.1.abs() < 60.0, "{keeper:?}");
    let moved = (0..5)
        .map(|id| {
            let (a, b) = (pose(&truths[1], "TEAM_HOME", id), pose(truths.last().unwrap(), "TEAM_HOME", id));
            (a.0 - b.0).hypot(a.1 - b.1)
        })
        .fold(0.0, f64::max);
    assert!(moved > 200.0, "our robots barely moved in rSim: {moved} mm");
    // Every reader takes it.
    assert!(run(&["stats", path_str(&log)]).status.success());
    let o = run(&["view", path_str(&log), "--save", path_str(&in_dir(&dir, "rsim.rrd"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["report", path_str(&log), "-o", path_str(&in_dir(&dir, "rsim.html"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["replay", path_str(&log), "--from", "strategy", "--strategy", "two-two-rotational", "-o", path_str(&in_dir(&dir, "replay.mcap"))]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn without_a_simulator_the_firasim_world_says_where_it_waited() {
    let dir = tmp();
    let vision = format!("127.0.0.1:{}", free_port());
    let log = in_dir(&dir, "none.mcap");
    let o = run(&["record", "--world", "firasim", "--firasim-vision", &vision, "--duration", "1", "--no-images", "-o", path_str(&log)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no environment from the simulator") && stderr(&o).contains(&vision), "{}", stderr(&o));
}

#[test]
fn calibrate_world_fits_our_physics_to_rsim_and_predicts_runs_it_was_not_fitted_on_better() {
    let dir = tmp();
    let (commands, vision) = (format!("127.0.0.1:{}", free_port()), format!("127.0.0.1:{}", free_port()));
    let mut sim = bridge(&commands, &vision);
    let mut logs = Vec::new();
    for seed in ["5", "6"] {
        let log = in_dir(&dir, &format!("rsim{seed}.mcap"));
        let o = run(&[
            "record", "--world", "firasim", "--firasim-vision", &vision, "--firasim-command", &commands, "--duration", "20", "--seed", seed,
            "--no-images", "-o", path_str(&log),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        logs.push(log);
    }
    let _ = sim.kill();
    let _ = sim.wait();
    let world = in_dir(&dir, "rsim-world.toml");
    let o = run(&["calibrate", "world", path_str(&logs[0]), "--held-out", path_str(&logs[1]), "-o", path_str(&world), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let (before, after) = (r["before"]["mean_mm"][1].as_f64().unwrap(), r["after"]["mean_mm"][1].as_f64().unwrap());
    assert!(r["after"]["runs"].as_u64() > Some(30), "{r}");
    // rSim's robots answer at once and are slower than ours: fitted, our
    // robot given rSim's commands ends nearer where rSim's did.
    assert!(after < before * 0.5, "1 s error: ours {before:.0} mm, fitted {after:.0} mm");
    assert!(r["fitted"]["dead_time_ms"].as_f64() < Some(40.0), "{r}");
    assert!(r["fitted"]["max_wheel_mm_s"].as_f64() < Some(1600.0), "{r}");
    // The world file plays: our physics world with rSim's drive.
    let fitted = in_dir(&dir, "fitted.mcap");
    let o = run(&["record", "--world-file", path_str(&world), "--duration", "2", "--no-images", "-o", path_str(&fitted)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value = serde_json::from_str(&stdout(&run(&["info", path_str(&fitted), "--json"]))).unwrap();
    assert_eq!(info["run_config"]["world"]["physics"]["wheel_base_mm"], r["fitted"]["wheel_base_mm"].as_f64().map(|b| (b * 10.0).round() / 10.0).unwrap());
    // A tournament plays in it too; a world file out of range is refused.
    let o = run(&["tournament", "--home", "one-three-rotational", "--away", "ball-chaser", "--matches", "2", "--duration", "2", "--world-file", path_str(&world)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bad = in_dir(&dir, "bad-world.toml");
    std::fs::write(&bad, "[physics]\ndead_time_ms = 0\nwheel_accel_mm_s2 = 1e9\nmax_wheel_mm_s = 1000\nwheel_base_mm = 70\ntyre_friction = 1\n").unwrap();
    let o = run(&["record", "--world-file", path_str(&bad), "--duration", "1", "--no-images", "-o", path_str(&in_dir(&dir, "x.mcap"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("wheel_accel_mm_s2 must be"), "{}", stderr(&o));
    // A log without our commands cannot be fitted to.
    let stripped = in_dir(&dir, "no-commands.mcap");
    assert!(run(&["filter", path_str(&logs[0]), "--exclude", "/motion/velocities", "-o", path_str(&stripped)]).status.success());
    let o = run(&["calibrate", "world", path_str(&stripped)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/motion/velocities"), "{}", stderr(&o));
}
