//! Sizes read from a file are checked before anything is allocated: a tiny
//! file that claims a huge chunk is refused, and the largest allocation the
//! reader makes while refusing it is measured by a counting allocator. The
//! same allocator measures the heap that `mi20 stats` holds while it
//! streams a log.

// Tests and benchmarks fail by panicking, and a test reads as one story.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::too_many_lines, clippy::needless_range_loop)]
// The held-out footage was drawn with headings in -3.14..3.14, not PI.
#![allow(clippy::approx_constant)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use mi20::log::{LogFile, ScanEnd, MAX_CHUNK_BYTES};

/// The system allocator, remembering the largest single request, the bytes
/// live now and the most that were live at once.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        grew(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        grew(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// The tests that measure this process's heap run one at a time.
static MEASURING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The most heap live at once while `f` ran, above what was live before.
fn peak_heap_of<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let r = f();
    (r, PEAK.load(Ordering::Relaxed).saturating_sub(before))
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

use common::{mcap_record as record, mcap_records as records, mcap_string as string};

/// An MCAP file of a header and one chunk that claims `claimed` bytes
/// uncompressed from `data`.
fn claiming(claimed: u64, compression: &str, data: &[u8]) -> Vec<u8> {
    let mut file = b"\x89MCAP0\r\n".to_vec();
    let mut header = Vec::new();
    string(&mut header, "");
    string(&mut header, "crafted");
    record(&mut file, 0x01, &header);
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&1u64.to_le_bytes());
    chunk.extend_from_slice(&claimed.to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes());
    string(&mut chunk, compression);
    chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
    chunk.extend_from_slice(data);
    record(&mut file, 0x06, &chunk);
    file
}

/// Scan `bytes` and return how it ended and the largest allocation made.
fn scan(bytes: Vec<u8>) -> (ScanEnd, usize) {
    let _one = MEASURING.lock().unwrap_or_else(|e| e.into_inner());
    let log = LogFile::from_bytes(Path::new("crafted.mcap"), bytes).unwrap();
    LARGEST.store(0, Ordering::Relaxed);
    let report = log.scan(|_| Ok(())).unwrap();
    (report.end, LARGEST.load(Ordering::Relaxed))
}

#[test]
fn a_hundred_byte_file_claiming_a_gigabyte_chunk_is_refused_before_any_large_allocation() {
    // 12 bytes of a zstd frame header: what follows never matters.
    let zstd_start = [0x28, 0xb5, 0x2f, 0xfd, 0x00, 0x58, 0x00, 0x00, 0x10, 0x00, 0x00, 0x00];
    let bytes = claiming(1 << 30, "zstd", &zstd_start);
    assert!(bytes.len() <= 100, "{} bytes", bytes.len());
    let (end, largest) = scan(bytes);
    let ScanEnd::Truncated { reason, .. } = end else { panic!("not refused: {end:?}") };
    assert!(reason.contains("claims 1073741824 bytes") && reason.contains(&MAX_CHUNK_BYTES.to_string()), "{reason}");
    assert!(largest < 1 << 20, "the reader allocated {largest} bytes at once");

    // Under the cap but a ratio no real chunk has: refused as well.
    let (end, largest) = scan(claiming(20 << 20, "zstd", &zstd_start));
    let ScanEnd::Truncated { reason, .. } = end else { panic!("not refused: {end:?}") };
    assert!(reason.contains("a ratio over the 1024"), "{reason}");
    assert!(largest < 1 << 20, "the reader allocated {largest} bytes at once");

    // An lz4 chunk whose data holds less than it claims is refused, and the
    // reader reserved no more than the claim the ratio allows.
    let (end, largest) = scan(claiming(60 << 10, "lz4", &[0x04, 0x22, 0x4d, 0x18, 0x64, 0x40, 0xa7, 0, 0, 0, 0]));
    assert!(matches!(end, ScanEnd::Truncated { .. }), "{end:?}");
    assert!(largest < 1 << 20, "the reader allocated {largest} bytes at once");
}

#[test]
fn the_command_line_names_the_file_and_the_claim() {
    let dir = common::tmp();
    let path = common::in_dir(&dir, "bomb.mcap");
    std::fs::write(&path, claiming(1 << 30, "zstd", &[0x28, 0xb5, 0x2f, 0xfd])).unwrap();
    for command in [vec!["info"], vec!["stats"], vec!["view", "--save", "/dev/null"]] {
        let mut args = command.clone();
        args.insert(1, common::path_str(&path));
        let o = common::run(&args);
        assert_eq!(o.status.code(), Some(1), "{command:?}: {}", common::stderr(&o));
        let e = common::stderr(&o);
        assert!(e.contains("bomb.mcap") && e.contains("claims 1073741824 bytes"), "{command:?}: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
}

#[test]
fn statistics_stream_a_long_log_in_the_heap_of_a_few_chunks() {
    // Two minutes of play, headless: 4000 frames of truth, snapshots and decisions.
    let dir = common::tmp();
    let path = common::record(&dir, "long.mcap", &["--duration", "120", "--no-images", "--seed", "5"]);
    let _one = MEASURING.lock().unwrap_or_else(|e| e.into_inner());
    let (decoded, whole) = peak_heap_of(|| {
        let log = LogFile::open(&path).unwrap();
        log.read_complete(&mi20::stats::files::stats_filter()).unwrap().len()
    });
    let (stats, streamed) = peak_heap_of(|| mi20::stats::files::of_file(&path).unwrap());
    assert!(decoded > 12_000 && stats.duration_s > 119.0, "{decoded} messages, {} s", stats.duration_s);
    eprintln!("peak heap of stats over {decoded} messages: streamed {streamed} B, whole {whole} B");
    // Decoding the statistics' channels whole holds them all at once; the
    // stream holds a few chunks and the tally's counters.
    assert!(streamed * 8 < whole, "streamed stats peaked at {streamed} B of heap, reading the channels whole at {whole} B");
    assert!(streamed < 8 << 20, "streamed stats peaked at {streamed} B of heap");
    // And they are the statistics of the whole log.
    let messages = LogFile::open(&path).unwrap().read_complete(&mi20::stats::files::stats_filter()).unwrap();
    let whole_stats = mi20::stats::compute(&messages, &mi20::field::FieldGeometry::MIROSOT, &mi20::stats::Thresholds::default());
    assert_eq!(stats, whole_stats);
}

/// Structure-aware damage to an MCAP file: a record's opcode, its length
/// field, a chunk's compression name, its claimed size or its CRC, or one
/// byte anywhere. Returns what was done, for the failure message.
fn mutate(bytes: &mut [u8], rng: &mut impl rand::Rng) -> String {
    let recs = records(bytes);
    let (at, opcode, _) = recs[rng.random_range(0..recs.len())];
    let chunks: Vec<usize> = recs.iter().filter(|r| r.1 == 0x06).map(|r| r.0).collect();
    let chunk = chunks[rng.random_range(0..chunks.len())];
    // A chunk's body: start, end times (8 + 8), uncompressed size (8), CRC (4), compression (4 + n).
    let body = chunk + 9;
    match rng.random_range(0..6) {
        0 => {
            let new = [0x00, 0x03, 0x05, 0x07, 0x0f, 0x80, 0xff][rng.random_range(0..7)];
            bytes[at] = new;
            format!("opcode 0x{opcode:02x} at {at} -> 0x{new:02x}")
        }
        1 => {
            let len = match rng.random_range(0..3) {
                0 => rng.random::<u64>(),
                1 => u64::MAX,
                _ => u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()).wrapping_add(rng.random_range(1..64)),
            };
            bytes[at + 1..at + 9].copy_from_slice(&len.to_le_bytes());
            format!("length of the record at {at} -> {len}")
        }
        2 => {
            let name = [*b"lz4\0", *b"zzz\0", *b"\0\0\0\0"][rng.random_range(0..3)];
            bytes[body + 32..body + 35].copy_from_slice(&name[..3]);
            format!("compression of the chunk at {chunk} -> {:?}", String::from_utf8_lossy(&name[..3]))
        }
        3 => {
            let size = [0u64, 1, u64::MAX, 300 << 20, rng.random_range(0..(8 << 20))][rng.random_range(0..5)];
            bytes[body + 16..body + 24].copy_from_slice(&size.to_le_bytes());
            format!("uncompressed size of the chunk at {chunk} -> {size}")
        }
        4 => {
            bytes[body + 24..body + 28].copy_from_slice(&rng.random::<u32>().to_le_bytes());
            format!("CRC of the chunk at {chunk}")
        }
        _ => {
            let i = rng.random_range(8..bytes.len());
            bytes[i] ^= 1 << rng.random_range(0..8);
            format!("a bit of byte {i}")
        }
    }
}

/// A property test of the reader over 200 structure-aware mutations of the
/// demo: no panic, a bounded heap, and no loss unreported.
#[test]
fn damaged_logs_never_panic_stay_in_bounded_memory_and_report_every_loss() {
    use rand::SeedableRng as _;
    let _one = MEASURING.lock().unwrap_or_else(|e| e.into_inner());
    let original = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("logs/demo-seed7.mcap")).unwrap();
    let total = LogFile::from_bytes(Path::new("demo.mcap"), original.clone()).unwrap().scan(|_| Ok(())).unwrap().messages;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let (mut worst_heap, mut losses) = (0, 0);
    for _ in 0..200 {
        let mut bytes = original.clone();
        let what = mutate(&mut bytes, &mut rng);
        let run = std::panic::catch_unwind(|| {
            let log = LogFile::from_bytes(Path::new("damaged.mcap"), bytes).unwrap();
            let (plain, plain_heap) = peak_heap_of(|| log.scan(|_| Ok(())).unwrap());
            let (salvaged, salvage_heap) = peak_heap_of(|| log.salvage(|_| Ok(())).unwrap());
            (plain, salvaged, plain_heap.max(salvage_heap))
        });
        let Ok((plain, salvaged, heap)) = run else { panic!("the reader panicked on: {what}") };
        worst_heap = worst_heap.max(heap);
        // Every loss is reported: a walk that read fewer messages than the
        // log holds does not call it complete, and a salvage names a span.
        // (A record turned into a message by the damage reads as one more.)
        if plain.messages != total {
            assert_ne!(plain.end, ScanEnd::Complete, "{what}: {} of {total} messages read and called complete", plain.messages);
        }
        if salvaged.messages < total {
            losses += 1;
            assert!(!salvaged.lost.is_empty() || salvaged.end != ScanEnd::Complete, "{what}: {} of {total} salvaged, no loss reported", salvaged.messages);
        }
        // What the lost spans say they held never exceeds what is missing.
        let said: u64 = salvaged.lost.iter().flat_map(|l| l.messages.values()).sum();
        assert!(salvaged.messages.min(total) + said <= total, "{what}: {} read and {said} lost of {total}", salvaged.messages);
        // Salvage keeps at least what a plain walk reads.
        assert!(salvaged.messages >= plain.messages, "{what}: salvaged {} of the {} a plain walk reads", salvaged.messages, plain.messages);
        assert!(heap < 64 << 20, "{what}: the reader's heap peaked at {heap} B");
    }
    eprintln!("200 damaged logs: {losses} lost messages, each reported; the reader's heap peaked at {} MB", worst_heap >> 20);
}
