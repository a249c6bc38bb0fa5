"""Opens a posefix output with the Python `rosbags` library (what evo and many ROS 2 tools read
bags with) and decodes every message of every channel from the message definitions embedded in
the file alone (an empty type store: nothing of rosbags' own ROS 2 types is used). Prints, as
JSON, per topic the type, the count in the file's summary and the messages decoded, the fields
of /posefix/alignment and /posefix/odometry for the test to compare, each scan's detections
(/posefix/detections: position and colour) and the landmark map's cylinders (/posefix/landmarks:
marker id and position).

usage: python3 read_rosbags.py FILE.mcap
"""
import json
import sys
from importlib.metadata import version

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def stamp(header):
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def main(path):
    typestore = get_typestore(Stores.EMPTY)
    out = {"rosbags": version("rosbags"), "topics": {}, "alignment": [], "odometry": [],
           "detections": [], "landmarks": []}
    with Reader(path) as reader:
        for c in reader.connections:
            typestore.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            out["topics"][c.topic] = {"type": c.msgtype, "count": c.msgcount, "decoded": 0}
        for c, _, raw in reader.messages():
            m = typestore.deserialize_cdr(raw, c.msgtype)
            out["topics"][c.topic]["decoded"] += 1
            if c.topic == "/posefix/alignment":
                out["alignment"].append({
                    "stamp": stamp(m.header), "frame": m.header.frame_id, "status": m.status,
                    "detections": m.detections, "pairs": m.pairs,
                    "has_transform": m.has_transform, "scale": m.scale, "cos": m.cos,
                    "sin": m.sin, "tx": m.tx, "ty": m.ty, "residual_rms": m.residual_rms,
                    "inliers": m.inliers, "outliers": m.outliers,
                    "landmarks": [int(v) for v in m.landmarks],
                    "STATUS_RELOCALIZED": m.STATUS_RELOCALIZED,
                })
            elif c.topic == "/posefix/detections":
                for k in m.markers:
                    if k.ns == "detections":
                        out["detections"].append({
                            "stamp": stamp(k.header),
                            "points": [[p.x, p.y] for p in k.points],
                            "green": [float(c.g) > float(c.r) for c in k.colors],
                        })
            elif c.topic == "/posefix/landmarks":
                for k in m.markers:
                    if k.ns == "landmarks" and k.type == k.CYLINDER:
                        out["landmarks"].append({"id": k.id, "x": k.pose.position.x, "y": k.pose.position.y})
            elif c.topic == "/posefix/odometry":
                out["odometry"].append({
                    "stamp": stamp(m.header), "frame": m.header.frame_id,
                    "x": m.pose.position.x, "y": m.pose.position.y,
                })
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
