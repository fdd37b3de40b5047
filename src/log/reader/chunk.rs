//! One record from bytes, and a chunk's bounded decompression.

use super::*;

/// Largest uncompressed chunk the reader accepts: 256 MiB, 64 times the
/// chunks mi20 writes, and room for a chunk that holds one large image.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Largest ratio of a chunk's uncompressed to its compressed size. Real
/// chunks (protobuf messages, JPEG frames) compress at most tens of times;
/// a chunk of zeros that claims a gigabyte from a few kilobytes is a bomb.
pub const MAX_COMPRESSION_RATIO: u64 = 1024;

/// Decompress a chunk and check it against its header. Every size is
/// checked before anything is allocated, and the output grows with what the
/// data really holds, never by what a damaged length field claims.
pub(super) fn decompress_chunk<'a>(header: &mcap::records::ChunkHeader, data: &'a [u8]) -> Result<Cow<'a, [u8]>, String> {
    let claimed = header.uncompressed_size;
    if claimed > MAX_CHUNK_BYTES {
        return Err(format!("a chunk claims {claimed} bytes uncompressed, more than the {MAX_CHUNK_BYTES} mi20 accepts"));
    }
    let compressed = data.len() as u64;
    if header.compression.is_empty() && claimed != compressed {
        return Err(format!("an uncompressed chunk holds {compressed} bytes, its header says {claimed}"));
    }
    if claimed > compressed.saturating_mul(MAX_COMPRESSION_RATIO).max(64 << 10) {
        return Err(format!(
            "a chunk claims {claimed} bytes uncompressed from {compressed} compressed, a ratio over the {MAX_COMPRESSION_RATIO} mi20 accepts"
        ));
    }
    let size = claimed as usize;
    // Read at most one byte more than claimed, to tell "too long" apart.
    let inflate = |reader: &mut dyn std::io::Read, what: &str| -> Result<Vec<u8>, String> {
        // Reserve for a chunk of the size mi20 writes at most; grow past it
        // only as the data really holds more.
        let mut out = Vec::with_capacity(size.min(8 << 20));
        reader.take(claimed + 1).read_to_end(&mut out).map_err(|e| format!("a{what} chunk does not decompress: {e}"))?;
        Ok(out)
    };
    let content: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            let mut decoder = zstd::stream::read::Decoder::with_buffer(data).map_err(|e| format!("a zstd chunk does not decompress: {e}"))?;
            // A streaming writer's window may exceed a small chunk (8 MiB
            // covers zstd's levels up to 19), but never needs to exceed both
            // that and the content: a damaged frame header cannot make the
            // decoder allocate more.
            let window_log = ((claimed.max(1 << 10) - 1).ilog2() + 1).max(23);
            decoder.window_log_max(window_log).map_err(|e| format!("a zstd chunk does not decompress: {e}"))?;
            Cow::Owned(inflate(&mut decoder, " zstd")?)
        }
        "lz4" => Cow::Owned(inflate(&mut lz4_flex::frame::FrameDecoder::new(data), "n lz4")?),
        other => return Err(format!("chunk compression {other:?} is not supported (mi20 reads zstd, lz4 and none)")),
    };
    if content.len() != size {
        return Err(format!("a chunk holds {} bytes uncompressed, its header says {size}", content.len()));
    }
    if header.uncompressed_crc != 0 {
        let computed = crc32fast::hash(&content);
        if computed != header.uncompressed_crc {
            return Err(format!(
                "a chunk's CRC is {computed:08x}, its header says {:08x}",
                header.uncompressed_crc
            ));
        }
    }
    Ok(content)
}

/// Whether `opcode` is one of the record kinds the MCAP format defines.
pub(super) fn defined_opcode(opcode: u8) -> bool {
    (0x01..=0x0f).contains(&opcode)
}

/// Why the record at `pos` is not whole: `Ok` when it is a record the
/// file ends inside (a writer stopped mid-write: a known opcode whose
/// length runs past the end, or a chunk still marked as being written),
/// else what makes it no record at all.
pub(super) fn cut_short(buf: &[u8], pos: usize) -> Result<(), String> {
    let opcode = buf[pos];
    if !defined_opcode(opcode) {
        return Err(format!("no MCAP record starts here (opcode 0x{opcode:02x} is not one the format defines)"));
    }
    let Some(len_bytes) = buf.get(pos + 1..pos + 9) else { return Ok(()) };
    let len = u64::from_le_bytes(len_bytes.try_into().unwrap_or_default());
    // The mcap writer marks a chunk it is still writing with a length of
    // all ones, and fills the length in when it closes the chunk.
    if len > 1 << 40 && len != u64::MAX {
        return Err(format!("a record (opcode 0x{opcode:02x}) claims {len} bytes, which no writer writes"));
    }
    Ok(())
}

/// The opcode and body of the record starting at `pos`, if it is whole.
pub(super) fn record_at(buf: &[u8], pos: usize) -> Option<(u8, &[u8])> {
    let opcode = *buf.get(pos)?;
    let len_bytes: [u8; 8] = buf.get(pos + 1..pos + 9)?.try_into().ok()?;
    let len = usize::try_from(u64::from_le_bytes(len_bytes)).ok()?;
    let start = pos + 9;
    let body = buf.get(start..start.checked_add(len)?)?;
    // Opcode 0 is reserved by the format: a run of zero bytes is a tail the
    // writer never filled in.
    if opcode == 0 {
        return None;
    }
    Some((opcode, body))
}
