"""Reads an MCAP with the Python readers the ROS 2 ecosystem uses (mcap, mcap-ros2-support),
independently of posefix: decodes every ROS 2 message from the schema text in the file and
prints, as JSON, what a test needs to compare.

usage: python3 read_ros2.py FILE.mcap
"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path):
    out = {"topics": {}, "pose": [], "tf": [], "alignment": [], "summary": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        out["summary"] = {
            "profile": header.profile,
            "message_count": summary.statistics.message_count,
            "chunk_compression": sorted({c.compression for c in summary.chunk_indexes}),
            "chunks": len(summary.chunk_indexes),
            "qos": {c.topic: "offered_qos_profiles" in c.metadata for c in summary.channels.values()},
            "schema_encodings": sorted({s.encoding for s in summary.schemas.values()}),
            "attachments": [a.name for a in reader.iter_attachments()],
        }
        for schema, channel, message, ros in reader.iter_decoded_messages(log_time_order=True):
            out["topics"][channel.topic] = out["topics"].get(channel.topic, 0) + 1
            stamp = None
            if hasattr(ros, "header"):
                stamp = ros.header.stamp.sec * 10**9 + ros.header.stamp.nanosec
            if channel.topic == "/posefix/pose":
                p = ros.pose.pose
                out["pose"].append({
                    "stamp": stamp, "frame": ros.header.frame_id,
                    "x": p.position.x, "y": p.position.y,
                    "qz": p.orientation.z, "qw": p.orientation.w,
                    "cov": list(ros.pose.covariance),
                })
            elif channel.topic == "/tf" and schema.name.endswith("TFMessage"):
                for t in ros.transforms:
                    out["tf"].append({
                        "parent": t.header.frame_id, "child": t.child_frame_id,
                        "x": t.transform.translation.x, "y": t.transform.translation.y,
                    })
            elif channel.topic == "/posefix/alignment":
                out["alignment"].append({
                    "stamp": stamp, "status": ros.status, "detections": ros.detections,
                    "pairs": ros.pairs, "has_transform": ros.has_transform, "scale": ros.scale,
                    "cos": ros.cos, "sin": ros.sin, "tx": ros.tx, "ty": ros.ty,
                    "residual_rms": ros.residual_rms,
                    "inliers": ros.inliers, "outliers": ros.outliers,
                    "landmarks": [int(v) for v in ros.landmarks],
                })
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
