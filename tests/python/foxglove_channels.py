"""Decode the Foxglove display channels of an mi20 log with third-party code.

Reads the file with the official Python MCAP reader (`mcap`), decodes each
display channel with Foxglove's own generated classes
(`foxglove-schemas-protobuf`, never the schema inside the file), and
`/sim/truth` through the file's schema record (`mcap-protobuf-support`).
It prints one JSON object:

    {"counts": {topic: n}, "schemas": {topic: name},
     "robot_errors_mm": [...], "heading_errors_rad": [...],
     "entity_ids": [...], "frames": n, "log_lines": [...],
     "annotated_blobs": n, "annotated_circles": n, "transforms": [...]}

where the errors compare the box of home robot 0 on `/scene/field` with the
truth's pose at the same log time.
"""

import json
import math
import sys

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

CLASSES = {
    "/scene/field": SceneUpdate,
    "/scene/layout": SceneUpdate,
    "/tf": FrameTransforms,
    "/camera/annotations": ImageAnnotations,
    "/log": Log,
    "/scene/points": PointCloud,
    "/scene/lines": PointCloud,
}


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def main(path: str) -> int:
    counts, schemas = {}, {}
    boxes, truth = {}, {}
    entity_ids, layout_ids, log_lines, transforms = set(), set(), [], set()
    blobs = circles = 0
    cloud_points = {}
    decode_truth = DecoderFactory()
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            if topic == "/sim/truth":
                decoder = decode_truth.decoder_for(channel.message_encoding, schema)
                t = decoder(message.data)
                for r in t.robots:
                    if r.team == 1 and r.robot_id == 0:
                        truth[message.log_time] = (r.pose.x_mm, r.pose.y_mm, r.pose.theta_rad)
                continue
            cls = CLASSES.get(topic)
            if cls is None:
                continue
            if schema.name != cls.DESCRIPTOR.full_name:
                print(f"{path}: {topic} has schema {schema.name}, expected {cls.DESCRIPTOR.full_name}", file=sys.stderr)
                return 1
            msg = cls.FromString(message.data)
            counts[topic] = counts.get(topic, 0) + 1
            schemas[topic] = schema.name
            if topic == "/scene/field":
                for e in msg.entities:
                    entity_ids.add(e.id)
                    if e.frame_id != "field":
                        print(f"{path}: entity {e.id} is in frame {e.frame_id!r}", file=sys.stderr)
                        return 1
                    if e.id == "robot/home/0" and e.cubes:
                        c = e.cubes[0]
                        boxes[message.log_time] = (c.pose.position.x, c.pose.position.y, yaw(c.pose.orientation), c.size.x)
            elif topic == "/scene/layout":
                layout_ids.update(e.id for e in msg.entities if e.lines and e.frame_id == "field")
            elif topic == "/log":
                log_lines.append({"name": msg.name, "level": msg.level, "message": msg.message})
            elif topic == "/camera/annotations":
                blobs += len(msg.points)
                circles += len(msg.circles)
            elif topic in ("/scene/points", "/scene/lines"):
                if msg.point_stride != 16 or msg.frame_id != "field":
                    print(f"{path}: {topic}: stride {msg.point_stride}, frame {msg.frame_id!r}", file=sys.stderr)
                    return 1
                cloud_points[topic] = cloud_points.get(topic, 0) + len(msg.data) // msg.point_stride
            elif topic == "/tf":
                for tf in msg.transforms:
                    transforms.add(f"{tf.parent_frame_id}->{tf.child_frame_id}")
    errors, headings = [], []
    for t, (x, y, theta, _size) in sorted(boxes.items()):
        if t not in truth:
            continue
        tx, ty, tt = truth[t]
        errors.append(math.hypot(x * 1000.0 - tx, y * 1000.0 - ty))
        headings.append(abs(math.remainder(theta - tt, math.tau)))
    sizes = sorted({round(b[3], 4) for b in boxes.values()})
    json.dump(
        {
            "counts": counts,
            "schemas": schemas,
            "robot_errors_mm": errors,
            "heading_errors_rad": headings,
            "box_sizes_m": sizes,
            "entity_ids": sorted(entity_ids),
            "layout_ids": sorted(layout_ids),
            "frames": len(boxes),
            "log_lines": log_lines,
            "annotated_blobs": blobs,
            "annotated_circles": circles,
            "transforms": sorted(transforms),
            "cloud_points": cloud_points,
        },
        sys.stdout,
        sort_keys=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
