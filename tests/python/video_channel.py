"""Decode an mi20 log's /camera/video channel with third-party code: the
official Python MCAP reader and Foxglove's own generated CompressedVideo
class (never the schema inside the file). Prints one JSON object:

    {"frames": n, "formats": [...], "frame_ids": [...],
     "keyframes": [index, ...], "keyframes_with_sps_pps": n,
     "stamps_match_log_times": bool, "annex_b": bool}

A keyframe is a message with an IDR NAL unit (type 5); Foxglove asks that
each also carry the SPS (7) and PPS (8).
Usage: video_channel.py LOG.mcap
"""

import json
import sys

from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from mcap.reader import make_reader


def nal_types(data):
    types, i = [], 0
    while True:
        i = data.find(b"\x00\x00\x01", i)
        if i < 0 or i + 3 >= len(data):
            return types
        types.append(data[i + 3] & 0x1F)
        i += 3


def main(path):
    out = {"frames": 0, "formats": set(), "frame_ids": set(), "keyframes": [], "keyframes_with_sps_pps": 0, "stamps_match_log_times": True, "annex_b": True}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(topics=["/camera/video"]):
            v = CompressedVideo()
            v.ParseFromString(message.data)
            out["formats"].add(v.format)
            out["frame_ids"].add(v.frame_id)
            out["annex_b"] &= v.data.startswith(b"\x00\x00\x00\x01") or v.data.startswith(b"\x00\x00\x01")
            stamp = v.timestamp.seconds * 1_000_000_000 + v.timestamp.nanos
            out["stamps_match_log_times"] &= stamp == message.log_time
            types = nal_types(v.data)
            if 5 in types:
                out["keyframes"].append(out["frames"])
                out["keyframes_with_sps_pps"] += 7 in types and 8 in types
            out["frames"] += 1
    out["formats"] = sorted(out["formats"])
    out["frame_ids"] = sorted(out["frame_ids"])
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
