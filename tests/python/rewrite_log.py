"""Write a log as another program would: read every message of an mi20 log
with the official Python MCAP reader, and write them to a new file with the
official Python protobuf writer (`mcap-protobuf-support`), which builds its
own schema records from the message classes. Nothing of mi20's writer is
used. Usage: rewrite_log.py IN.mcap OUT.mcap
"""

import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.writer import Writer


def main(src: str, dst: str) -> int:
    count = 0
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        writer = Writer(out)
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            writer.write_message(
                topic=channel.topic,
                message=decoded,
                log_time=message.log_time,
                publish_time=message.publish_time,
            )
            count += 1
        writer.finish()
    print(count)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
