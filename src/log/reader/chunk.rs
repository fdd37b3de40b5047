//! One record from bytes, and a chunk's bounded decompression.

use super::*;

/// Largest uncompressed chunk the reader accepts: 32 MiB, 8 times the
/// chunks mi20 writes and room for a chunk that holds one large raw image
/// (a 4K RGB frame is 25 MB). A chunk is read whole, so this bounds what a
/// reader holds at once: with its decoded messages, an honest chunk of this
/// size keeps every reading command under the 300 MB the README promises
/// (`tests/memory.rs`).
pub const MAX_CHUNK_BYTES: u64 = 32 << 20;

/// Largest ratio of a chunk's uncompressed to its compressed size. Real
/// chunks (protobuf messages, JPEG frames) compress at most tens of times;
/// a chunk of zeros that claims a gigabyte from a few kilobytes is a bomb.
pub const MAX_COMPRESSION_RATIO: u64 = 1024;

/// Decompress a chunk and check it against its header. Every size is
/// checked before anything is allocated: the claim is bounded by
/// [`MAX_CHUNK_BYTES`] and by [`MAX_COMPRESSION_RATIO`] times the bytes
/// really there, and the content is decompressed straight into a buffer of
/// the claimed size (no decoder window, no growing copies), so a chunk
/// costs its content once.
pub(super) fn decompress_chunk<'a>(header: &mcap::records::ChunkHeader, data: &'a [u8]) -> Result<Cow<'a, [u8]>, String> {
    let claimed = header.uncompressed_size;
    if claimed > MAX_CHUNK_BYTES {
        return Err(format!(
            "a chunk claims {claimed} bytes uncompressed, more than the {MAX_CHUNK_BYTES} mi20 accepts \
             (write it again in smaller chunks, a chunk-size option of any MCAP writer, to read it)"
        ));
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
    let content: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            // One pass into the claimed size: content beyond it fails as a
            // buffer too small, which is the chunk lying about its size.
            let mut out = Vec::with_capacity(size);
            let mut decoder = zstd::bulk::Decompressor::new().map_err(|e| format!("a zstd chunk does not decompress: {e}"))?;
            match decoder.decompress_to_buffer(data, &mut out) {
                Ok(_) => Cow::Owned(out),
                Err(e) if e.to_string().contains("too small") => {
                    return Err(format!("a zstd chunk holds more than the {size} bytes its header says"));
                }
                Err(e) => return Err(format!("a zstd chunk does not decompress: {e}")),
            }
        }
        "lz4" => {
            // Read at most one byte more than claimed, to tell "too long" apart.
            let mut out = Vec::with_capacity(size + 1);
            lz4_flex::frame::FrameDecoder::new(data)
                .take(claimed + 1)
                .read_to_end(&mut out)
                .map_err(|e| format!("an lz4 chunk does not decompress: {e}"))?;
            Cow::Owned(out)
        }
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
