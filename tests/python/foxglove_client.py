"""A Foxglove WebSocket client (protocol foxglove.sdk.v1), for the tests of
`--foxglove` and `mi20 play`, with nothing of mi20's code.

    foxglove_client.py URL TOPIC read
        subscribe to TOPIC and read until the server closes; print one JSON
        object: {"channels": [...], "log_times_ns": [...], "schema": name,
        "decoded": n} where decoded counts messages that parse as the
        advertised Foxglove schema (foxglove-schemas-protobuf): a scene
        with robot 0's box, or an H.264 frame of CompressedVideo; for
        video also "first_is_keyframe" (an IDR picture with its SPS).
    foxglove_client.py URL TOPIC stall
        subscribe to every channel, then never read again: the stalled
        client. Prints "subscribed" once it has, then sleeps until killed.
"""

import asyncio
import json
import socket
import struct
import sys
from urllib.parse import urlparse

import websockets
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 1


def nal_types(annex_b: bytes) -> set:
    """The NAL unit types of an Annex B access unit."""
    types, i = set(), annex_b.find(b"\x00\x00\x01")
    while i >= 0 and i + 3 < len(annex_b):
        types.add(annex_b[i + 3] & 0x1F)
        i = annex_b.find(b"\x00\x00\x01", i + 3)
    return types


async def advertised(ws, want):
    """Channels advertised until one of topic `want` is there (or all, for
    `want` None after the first advertise)."""
    channels = {}
    while True:
        msg = await ws.recv()
        if isinstance(msg, bytes):
            continue
        op = json.loads(msg)
        if op.get("op") == "advertise":
            for c in op["channels"]:
                channels[c["id"]] = c
            if want is None or any(c["topic"] == want for c in channels.values()):
                return channels


def stalled_socket(url: str) -> socket.socket:
    """A socket with a tiny receive buffer: once the client stops reading,
    the server's writes to it block within a few messages."""
    u = urlparse(url)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((u.hostname, u.port))
    return sock


async def main(url: str, topic: str, mode: str) -> int:
    sock = stalled_socket(url) if mode == "stall" else None
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None, sock=sock) as ws:
        if mode == "stall":
            channels = await advertised(ws, topic)
            subs = [{"id": i + 1, "channelId": cid} for i, cid in enumerate(sorted(channels))]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            print("subscribed", flush=True)
            # Never read again: the server's queue for this client fills.
            await asyncio.sleep(3600)
            return 0
        channels = await advertised(ws, topic)
        (cid, c), = [(i, c) for i, c in channels.items() if c["topic"] == topic]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": cid}]}))
        times, decoded, first_is_keyframe = [], 0, None
        try:
            async for msg in ws:
                if not isinstance(msg, bytes) or msg[0] != MESSAGE_DATA:
                    continue
                sub, log_time = struct.unpack_from("<IQ", msg, 1)
                if sub != 7:
                    continue
                times.append(log_time)
                if c["schemaName"] == "foxglove.SceneUpdate":
                    scene = SceneUpdate.FromString(msg[13:])
                    decoded += any(e.id == "robot/home/0" for e in scene.entities)
                elif c["schemaName"] == "foxglove.CompressedVideo":
                    video = CompressedVideo.FromString(msg[13:])
                    decoded += video.format == "h264" and video.data[:4] == b"\x00\x00\x00\x01"
                    if first_is_keyframe is None:
                        first_is_keyframe = nal_types(video.data) >= {5, 7, 8}
        except websockets.ConnectionClosed:
            pass
        out = {"channels": sorted(c["topic"] for c in channels.values()), "log_times_ns": times, "schema": c["schemaName"], "decoded": decoded}
        if first_is_keyframe is not None:
            out["first_is_keyframe"] = first_is_keyframe
        print(json.dumps(out))
        return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main(*sys.argv[1:4])))
