"""Write an honest log of one big chunk, as a writer with a large chunk-size
setting would: every message and metadata record of an mi20 log, read with
the official Python MCAP reader and played again and again (each pass
later by the log's span) until MIB mebibytes of message data are written,
by the official Python MCAP writer with a chunk size of CHUNK_MIB. Nothing
is damaged and nothing claims more than it holds.
Usage: big_chunk.py IN.mcap OUT.mcap CHUNK_MIB MIB
"""

import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def main(src: str, dst: str, chunk_mib: int, total_mib: int) -> int:
    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(channel.id, m.log_time, m.publish_time, m.data) for _, channel, m in reader.iter_messages(log_time_order=True)]
        f.seek(0)
        metadata = list(make_reader(f).iter_metadata())
    span = messages[-1][1] - messages[0][1] + 30_000_000
    with open(dst, "wb") as out:
        writer = Writer(out, chunk_size=chunk_mib << 20, compression=CompressionType.ZSTD)
        writer.start(profile="", library="tests/python/big_chunk.py")
        schemas = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channels = {
            cid: writer.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata)
            for cid, c in summary.channels.items()
        }
        for record in metadata:
            writer.add_metadata(record.name, record.metadata)
        written, count, lap = 0, 0, 0
        while written < total_mib << 20:
            for channel, log_time, publish_time, data in messages:
                writer.add_message(channels[channel], log_time + lap * span, data, publish_time + lap * span)
                written += len(data)
                count += 1
            lap += 1
        writer.finish()
    print(count)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])))
