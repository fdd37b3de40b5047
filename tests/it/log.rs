//! The log format: every schema round-trips through an MCAP file, damaged
//! files are read up to the damage, and bad input is refused with an error
//! that names the file and the problem.

use std::io::Cursor;
use std::path::Path;

use mi20::log::{Filter, LogError, LogFile, LogWriter, RecordingMeta, ScanEnd, WriterOptions};
use mi20::msg::{Msg, Topic};
use proptest::prelude::*;

fn write_all(msgs: &[(&str, Msg)], options: WriterOptions) -> Vec<u8> {
    let meta = RecordingMeta::new("mi20 test").with("seed", "7");
    let mut w = LogWriter::new(Path::new("mem.mcap"), Cursor::new(Vec::new()), &meta, options).unwrap();
    for (i, (prefix, msg)) in msgs.iter().enumerate() {
        w.write_on(prefix, i as u64 * 30_000_000, msg).unwrap();
    }
    w.finish().unwrap().into_inner()
}

/// A longer log: `frames` frames of every schema, one frame every 30 ms.
fn long_log(frames: u64) -> (Vec<u8>, Vec<(String, u64, Msg)>) {
    let samples = crate::common::one_of_each();
    let meta = RecordingMeta::new("mi20 test").with("seed", "7");
    let mut w = LogWriter::new(Path::new("mem.mcap"), Cursor::new(Vec::new()), &meta, WriterOptions::default()).unwrap();
    let mut written = Vec::new();
    for f in 0..frames {
        for (prefix, msg) in &samples {
            let t = f * 30_000_000;
            w.write_on(prefix, t, msg).unwrap();
            written.push((format!("{prefix}{}", msg.topic().name()), t, msg.clone()));
        }
    }
    (w.finish().unwrap().into_inner(), written)
}

#[test]
fn a_message_of_every_schema_round_trips() {
    let msgs = crate::common::one_of_each();
    // Every Msg variant is covered.
    let schemas: std::collections::BTreeSet<String> = msgs.iter().map(|(_, m)| m.schema_name()).collect();
    assert_eq!(schemas.len(), Msg::all_schema_names().len());
    let bytes = write_all(&msgs, WriterOptions::default());
    let log = LogFile::from_bytes(Path::new("mem.mcap"), bytes).unwrap();
    let (read, report) = log.read(&Filter::default()).unwrap();
    assert_eq!(report.end, ScanEnd::Complete);
    assert_eq!(read.len(), msgs.len());
    for ((prefix, sent), got) in msgs.iter().zip(&read) {
        assert_eq!(&got.msg, sent);
        assert_eq!(got.channel, format!("{prefix}{}", sent.topic().name()));
    }
    let meta = &report.metadata["mi20"];
    assert_eq!(meta["seed"], "7");
    assert_eq!(meta["command_line"], "mi20 test");
    assert_eq!(meta["tool_version"], env!("CARGO_PKG_VERSION"));
}

#[test]
fn schema_records_are_protobuf_descriptor_sets_naming_the_message() {
    use prost::Message as _;
    let bytes = write_all(&crate::common::one_of_each(), WriterOptions::default());
    let log = LogFile::from_bytes(Path::new("mem.mcap"), bytes).unwrap();
    let report = log.scan(|_| Ok(())).unwrap();
    for channel in report.channels.values() {
        assert_eq!(channel.schema_encoding, "protobuf");
        assert_eq!(channel.message_encoding, "protobuf");
        let set = prost_types::FileDescriptorSet::decode(channel.schema_data.as_slice()).unwrap();
        let (package, name) = channel.schema_name.rsplit_once('.').unwrap();
        assert!(
            set.file.iter().any(|f| f.package() == package && f.message_type.iter().any(|m| m.name() == name)),
            "{} not in its schema record",
            channel.schema_name
        );
        // Imports come along, so the set stands alone.
        let names: Vec<&str> = set.file.iter().map(|f| f.name()).collect();
        for f in &set.file {
            for dep in &f.dependency {
                assert!(names.contains(&dep.as_str()), "{} imports {dep}, missing", f.name());
            }
        }
    }
}

#[test]
fn the_reader_filters_by_topic_and_time_range() {
    let (bytes, written) = long_log(50);
    let log = LogFile::from_bytes(Path::new("mem.mcap"), bytes).unwrap();
    let mut filter = Filter::topics(&[Topic::VisionSnapshot, Topic::GameEvents]);
    filter.start_ns = Some(10 * 30_000_000);
    filter.end_ns = Some(20 * 30_000_000);
    let got = log.read_complete(&filter).unwrap();
    assert_eq!(got.len(), 20);
    assert!(got.iter().all(|m| (300_000_000..600_000_000).contains(&m.log_time_ns)));
    assert!(got.iter().all(|m| m.channel == "/vision/snapshot" || m.channel == "/game/events"));
    assert!(got.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    assert_eq!(written.len(), 50 * crate::common::one_of_each().len());
}

#[test]
fn chunks_close_at_least_once_per_second_of_log_time() {
    // 10 s of frames, far below the 4 MiB chunk size: only the time rule closes chunks.
    let (bytes, _) = long_log(334);
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() >= 10, "{} chunks", summary.chunk_indexes.len());
    for chunk in &summary.chunk_indexes {
        assert!(chunk.message_end_time - chunk.message_start_time < 1_000_000_000);
        assert_eq!(chunk.compression, "zstd");
    }
}

#[test]
fn a_file_without_summary_is_read_by_scanning_up_to_its_last_whole_record() {
    let (bytes, written) = long_log(100);
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    // Cut the file in the middle of the last chunk, as a writer killed
    // mid-write leaves it: everything before that chunk survives.
    let last = summary.chunk_indexes.last().unwrap();
    let cut = (last.chunk_start_offset + last.chunk_length / 2) as usize;
    let log = LogFile::from_bytes(Path::new("crashed.mcap"), bytes[..cut].to_vec()).unwrap();
    let (got, report) = log.read(&Filter::default()).unwrap();
    assert_eq!(report.end, ScanEnd::Unfinished { offset: last.chunk_start_offset }, "a write cut short is an unfinished file");
    let expected: Vec<_> = written.iter().filter(|(_, t, _)| *t < last.message_start_time).collect();
    assert_eq!(got.len(), expected.len());
    for (g, (c, t, m)) in got.iter().zip(expected) {
        assert_eq!((&g.channel, g.log_time_ns, &g.msg), (c, *t, m));
    }
    // Strict reading takes it too; the warning names the file, the byte and the way out.
    assert_eq!(log.read_complete(&Filter::default()).unwrap(), got);
    let warning = report.unfinished_warning(log.path()).unwrap();
    assert!(warning.contains("crashed.mcap") && warning.contains(&format!("byte {}", last.chunk_start_offset)) && warning.contains("mi20 recover"), "{warning}");
    // Cut cleanly at the chunk boundary: the same.
    let log = LogFile::from_bytes(Path::new("stopped.mcap"), bytes[..last.chunk_start_offset as usize].to_vec()).unwrap();
    let (again, report) = log.read(&Filter::default()).unwrap();
    assert!(matches!(report.end, ScanEnd::Unfinished { .. }));
    assert_eq!(again, got);
}

#[test]
fn bad_input_is_refused_with_the_file_and_the_problem() {
    let dir = crate::common::tmp();
    let empty = crate::common::in_dir(&dir, "empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let err = LogFile::open(&empty).err().unwrap();
    assert!(matches!(err, LogError::Empty { .. }));
    assert!(err.to_string().contains("empty.mcap") && err.to_string().contains("empty"));

    let random = crate::common::in_dir(&dir, "random.mcap");
    std::fs::write(&random, b"\x00\x01garbage that is not a log at all").unwrap();
    let err = LogFile::open(&random).err().unwrap().to_string();
    assert!(err.contains("random.mcap") && err.contains("not an MCAP log"), "{err}");

    let missing = crate::common::in_dir(&dir, "missing.mcap");
    let err = LogFile::open(&missing).err().unwrap().to_string();
    assert!(err.contains("missing.mcap") && err.contains("cannot open"), "{err}");
}

#[test]
fn a_channel_with_an_unknown_schema_is_named_in_the_error() {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = w.add_schema("acme.Telemetry", "jsonschema", b"{}").unwrap();
    let channel = w.add_channel(schema, "/vision/snapshot", "json", &Default::default()).unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 0, publish_time: 0 },
        b"{}",
    )
    .unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let log = LogFile::from_bytes(Path::new("foreign.mcap"), bytes).unwrap();
    let err = log.read(&Filter::default()).err().unwrap().to_string();
    assert!(err.contains("foreign.mcap") && err.contains("/vision/snapshot") && err.contains("acme.Telemetry"), "{err}");
}

#[test]
fn a_message_that_does_not_decode_names_channel_and_time() {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let data = mi20::msg::schema_data("mi20.v1.Snapshot").unwrap();
    let schema = w.add_schema("mi20.v1.Snapshot", "protobuf", &data).unwrap();
    let channel = w.add_channel(schema, "/vision/snapshot", "protobuf", &Default::default()).unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 1_500_000_000, publish_time: 0 },
        &[0xff, 0xff, 0xff],
    )
    .unwrap();
    w.finish().unwrap();
    let log = LogFile::from_bytes(Path::new("bad.mcap"), w.into_inner().into_inner()).unwrap();
    let err = log.read(&Filter::default()).err().unwrap().to_string();
    assert!(err.contains("bad.mcap") && err.contains("/vision/snapshot") && err.contains("1.500 s"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Random bytes never panic the reader.
    #[test]
    fn random_bytes_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..4096), with_magic in any::<bool>()) {
        if with_magic {
            let mut v = mcap::MAGIC.to_vec();
            v.append(&mut bytes);
            bytes = v;
        }
        if let Ok(log) = LogFile::from_bytes(Path::new("fuzz.mcap"), bytes) {
            let _ = log.read(&Filter::default());
        }
    }

    /// A valid log cut at any byte yields a prefix of what was written.
    #[test]
    fn a_cut_log_yields_a_prefix(cut_permille in 0u64..1000) {
        let (bytes, written) = long_log(40);
        let cut = (bytes.len() as u64 * cut_permille / 1000) as usize;
        let Ok(log) = LogFile::from_bytes(Path::new("cut.mcap"), bytes[..cut].to_vec()) else {
            prop_assert!(cut < mcap::MAGIC.len());
            return Ok(());
        };
        let (got, _) = log.read(&Filter::default()).unwrap();
        prop_assert!(got.len() <= written.len());
        for (g, (c, t, m)) in got.iter().zip(&written) {
            prop_assert_eq!((&g.channel, g.log_time_ns, &g.msg), (c, *t, m));
        }
    }

    /// Flipping one byte never panics the reader.
    #[test]
    fn a_flipped_byte_never_panics(at_permille in 0u64..1000, value in any::<u8>()) {
        let (mut bytes, _) = long_log(20);
        let at = (bytes.len() as u64 * at_permille / 1000) as usize;
        bytes[at] = value;
        if let Ok(log) = LogFile::from_bytes(Path::new("flip.mcap"), bytes) {
            let _ = log.read(&Filter::default());
        }
    }
}
