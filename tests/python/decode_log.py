"""Decode every message of an mi20 log with the official Python MCAP reader.

This is the third-party check of the log format: it uses only `mcap` and
`mcap-protobuf-support` from PyPI and the schema records inside the file,
never mi20's own code. It prints one JSON object:

    {"channels": {topic: {"schema": name, "count": n, "first": {...}}}}

where "first" is the first message of the channel as protobuf JSON.
"""

import json
import sys

from google.protobuf.json_format import MessageToDict
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path: str) -> int:
    channels = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            entry = channels.setdefault(
                channel.topic, {"schema": schema.name, "count": 0, "first": None}
            )
            if decoded.DESCRIPTOR.full_name != schema.name:
                print(
                    f"{path}: channel {channel.topic}: decoded as "
                    f"{decoded.DESCRIPTOR.full_name}, schema says {schema.name}",
                    file=sys.stderr,
                )
                return 1
            entry["count"] += 1
            if entry["first"] is None:
                entry["first"] = MessageToDict(
                    decoded, preserving_proto_field_name=True
                )
    json.dump({"channels": channels}, sys.stdout, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
