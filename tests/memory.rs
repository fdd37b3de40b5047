//! Peak memory of commands given hostile input: option values that ask for
//! huge buffers, and a small file whose chunks claim a gigabyte each. The
//! tests have a binary of their own, so the children's peak (getrusage of
//! the waited-for children) is theirs alone. The promise: under 300 MB each, also for
//! an honest log whose one chunk is as large as the reader accepts.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

mod common;

use std::io::Write as _;

use common::{in_dir, mcap_record as put, mcap_string as string, mi20, path_str, run, stderr, stdout, tmp};

/// The largest resident set of any child waited for so far, in MB.
fn children_peak_mb() -> f64 {
    let usage = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN).unwrap();
    usage.max_rss() as f64 / 1024.0 // Linux reports kB
}

/// A small MCAP file of `chunks` chunks, each the zstd of 1 GiB of zeros,
/// claiming that size, as a zip bomb would.
fn bomb(chunks: usize) -> Vec<u8> {
    let mut zeros = zstd::stream::Encoder::new(Vec::new(), 19).unwrap();
    let block = vec![0u8; 1 << 20];
    for _ in 0..1024 {
        zeros.write_all(&block).unwrap();
    }
    let data = zeros.finish().unwrap();
    let mut file = b"\x89MCAP0\r\n".to_vec();
    let mut header = Vec::new();
    string(&mut header, "");
    string(&mut header, "bomb");
    put(&mut file, 0x01, &header);
    for i in 0..chunks as u64 {
        let mut chunk = Vec::new();
        chunk.extend_from_slice(&(i * 1_000_000_000).to_le_bytes());
        chunk.extend_from_slice(&(i * 1_000_000_000 + 1).to_le_bytes());
        chunk.extend_from_slice(&(1u64 << 30).to_le_bytes());
        chunk.extend_from_slice(&0u32.to_le_bytes());
        string(&mut chunk, "zstd");
        chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
        chunk.extend_from_slice(&data);
        put(&mut file, 0x06, &chunk);
    }
    file
}

#[test]
fn hostile_options_and_zip_bombs_stay_under_300_mb() {
    let dir = tmp();
    let bytes = bomb(3);
    println!("bomb: {} kB claiming 3 GiB", bytes.len() / 1024);
    assert!(bytes.len() < 200 << 10, "{} bytes", bytes.len());
    let (a, b) = (in_dir(&dir, "bomb.mcap"), in_dir(&dir, "bomb2.mcap"));
    std::fs::write(&a, &bytes).unwrap();
    std::fs::write(&b, &bytes).unwrap();
    let sql = in_dir(&dir, "q.sql");
    std::fs::write(&sql, "SELECT * FROM matches").unwrap();
    let out = |name: &str| path_str(&in_dir(&dir, name)).to_owned();
    let (pa, pb, q) = (path_str(&a), path_str(&b), path_str(&sql));
    let (o1, o2, o3, o4) = (out("o.rrd"), out("o.mcap"), out("r.mcap"), out("o.toml"));
    let refused: Vec<Vec<&str>> = vec![
        vec!["info", pa],
        vec!["stats", pa],
        vec!["stats", pa, pb],
        vec!["analyze", pa, pb, q],
        vec!["view", pa, "--save", &o1],
        vec!["replay", pa, "--from", "strategy", "-o", &o2],
        vec!["diff", pa, pb],
        vec!["explain", pa, "--robot", "1", "--at", "1e300"],
        vec!["calibrate", "dead-time", pa, "--write-config", &o4],
        vec!["record", "--dead-time-ms", "1e9"],
        vec!["record", "--dead-time-ms", "NaN"],
        vec!["record", "--duration=-5"],
        vec!["calibrate", "dead-time", pa, "--max-lag-ms", "1e9"],
        vec!["calibrate", "dead-time", pa, "--max-lag-ms", "NaN"],
    ];
    for args in &refused {
        let o = run(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
        let peak = children_peak_mb();
        assert!(peak < 300.0, "{args:?}: children peaked at {peak:.0} MB");
    }
    // recover keeps what it can (nothing) and says so.
    let o = run(&["recover", pa, "-o", &o3]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A match of 0 or 1 frames: a valid log, in little memory.
    for d in ["0.01", "0.03"] {
        let o = run(&["record", "--duration", d, "-o", &out(&format!("short{d}.mcap"))]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let peak = children_peak_mb();
    println!("the children's peak resident set: {peak:.0} MB");
    assert!(peak < 300.0, "children peaked at {peak:.0} MB");
}

/// `tests/python/big_chunk.py`: the demo's messages again and again in
/// chunks of `mib` MiB, `mib` MiB of them, as `DIR/NAME`; with the number
/// of messages written.
fn big_chunk_log(dir: &tempfile::TempDir, name: &str, mib: u32) -> (std::path::PathBuf, u64) {
    let log = in_dir(dir, name);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = std::env::var("MI20_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let o = std::process::Command::new(&python)
        .arg(root.join("tests/python/big_chunk.py"))
        .arg(root.join("logs/demo-seed7.mcap"))
        .arg(&log)
        .args([mib.to_string(), mib.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (log, String::from_utf8_lossy(&o.stdout).trim().parse().unwrap())
}

/// An honest log of one chunk just under the reader's cap (the demo's
/// messages played again until 31 MiB, written by the official Python MCAP
/// writer with a large chunk size): every reading command reads it whole,
/// and each stays under the promise.
#[test]
fn an_honest_chunk_at_the_cap_costs_every_reading_command_under_300_mb() {
    let dir = tmp();
    let (log, written) = big_chunk_log(&dir, "big-chunk.mcap", 31);
    let bytes = std::fs::read(&log).unwrap();
    let biggest = common::mcap_records(&bytes)
        .into_iter()
        .filter(|&(_, opcode, _)| opcode == 0x06)
        .map(|(at, _, _)| u64::from_le_bytes(bytes[at + 9 + 16..at + 9 + 24].try_into().unwrap()))
        .max()
        .unwrap();
    println!("one chunk of {biggest} bytes uncompressed ({} MiB), {written} messages", biggest >> 20);
    assert!(biggest > 30 << 20 && biggest <= mi20::log::MAX_CHUNK_BYTES, "{biggest}");
    drop(bytes);
    let info = run(&["info", path_str(&log)]);
    assert!(info.status.success(), "{}", stderr(&info));
    assert!(stdout(&info).contains("status:    complete"), "{}", stdout(&info));
    assert!(stdout(&info).contains(&format!("messages:  {written}")), "{}", stdout(&info));
    let l = path_str(&log);
    let out = |name: &str| path_str(&in_dir(&dir, name)).to_owned();
    let (o1, o2, o3, o4, o5, o6, o7) = (out("f.mcap"), out("c.mcap"), out("r.html"), out("v.rrd"), out("rec.mcap"), out("p.mcap"), out("e.mp4"));
    let readers: Vec<Vec<&str>> = vec![
        vec!["cat", l],
        vec!["stats", l],
        vec!["filter", l, "--exclude", "/camera/image", "-o", &o1],
        vec!["cut", l, "--from", "1", "--to", "5", "-o", &o2],
        vec!["report", l, "-o", &o3],
        vec!["view", l, "--save", &o4],
        vec!["recover", l, "-o", &o5],
        vec!["replay", l, "--from", "strategy", "-o", &o6],
        vec!["export", "video", l, "-o", &o7],
        vec!["diff", l, l],
    ];
    for args in &readers {
        let o = mi20().args(args).stdout(std::process::Stdio::null()).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("warning"), "{args:?} warned on an honest log: {}", stderr(&o));
        let peak = children_peak_mb();
        println!("{:<8} peak so far {peak:.0} MB", args[0]);
        assert!(peak < 300.0, "{args:?}: children peaked at {peak:.0} MB");
    }

    // A chunk over the cap (a writer set to 40 MiB chunks) is refused by
    // name, with what to do, in the same memory: not read into twice its
    // size as before.
    let (over, _) = big_chunk_log(&dir, "over-cap.mcap", 40);
    for args in [vec!["info", path_str(&over)], vec!["stats", path_str(&over)]] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("over-cap.mcap") && e.contains(&format!("more than the {} mi20 accepts", mi20::log::MAX_CHUNK_BYTES)), "{e}");
        assert!(e.contains("smaller chunks"), "{e}");
        let peak = children_peak_mb();
        assert!(peak < 300.0, "{args:?}: children peaked at {peak:.0} MB");
    }
}

/// A tournament keeps no figure per match: thirty times the matches take
/// the same memory (before, each match's figures were kept until the
/// summary, and 10,000,000 matches passed 3 GB in seconds).
#[test]
fn a_tournament_s_memory_does_not_grow_with_its_matches() {
    let play = |matches: &str| {
        let (code, err, peak) = common::run_measured(&["tournament", "--home", "one-three-rotational", "--away", "ball-chaser", "--matches", matches, "--duration", "1"]);
        assert_eq!(code, Some(0), "{err}");
        println!("{matches} matches of 1 s: peak {peak:.1} MB");
        peak
    };
    let (few, many) = (play("200"), play("6000"));
    assert!(many < few + 12.0, "200 matches peaked at {few:.1} MB, 6000 at {many:.1} MB");
}
