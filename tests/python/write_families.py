#!/usr/bin/env python3
"""Writes the lecture's LEGO log (../shared/lego) as MCAP in several message families, with
writers independent of posefix: Python's `mcap` Writer, `mcap-ros2-support` (ROS 2, CDR from the
message definition text) and `foxglove-schemas-protobuf` + `protobuf`, and `json.dumps`.

usage: write_families.py LEGO_DIR OUT_DIR

Writes, in OUT_DIR:
  ros2.mcap               /scan LaserScan, /joint_states JointState, /initialpose, landmarks.json
  ros2-tf.mcap            /scan LaserScan (frame base_link), odometry only as /tf odom->base_link
                          (the scanner pose from the motion model below), /initialpose
  foxglove-json.mcap      /scan foxglove.LaserScan, /odom foxglove.PoseInFrame (frame odom)
  foxglove-protobuf.mcap  /scan foxglove.LaserScan, /tf foxglove.FrameTransforms odom->base_link
  mixed.mcap              /scan foxglove.LaserScan (protobuf) with ROS 2 /joint_states and
                          /initialpose (CDR)
Foxglove has no initial pose: run those with --initial-pose (the lecture's start pose).

All families carry the same beam geometry: the lecture's beam formula rounded to float32 (as a
sensor_msgs/LaserScan must store it); Foxglove's end_angle = start + 659 increments. Ranges in
metres; stamps are the scan file's milliseconds (motor record i carries scan i's stamp, as the
lecture pairs them by index).
"""

import json
import math
import os
import struct
import sys

from mcap.writer import Writer as McapWriter
from mcap_ros2.writer import Writer as Ros2Writer
from google.protobuf import descriptor_pb2
from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

import ros2_defs

TICK_M = 0.349e-3  # travel per encoder tick (degree)
WHEEL_BASE = 0.15
SCANNER_OFFSET = 0.03
BEAM_INC = 0.006135923151543
BEAM_OFFSET = -0.06981317007977318
N_BEAMS = 660


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


ANGLE_MIN = f32(-330 * BEAM_INC + BEAM_OFFSET)
ANGLE_INC = f32(BEAM_INC)
ANGLE_MAX = ANGLE_MIN + (N_BEAMS - 1) * ANGLE_INC


# ------------------------------------------------------------------ the lecture's files

def read_lego(d):
    scans, motors = [], []
    with open(os.path.join(d, "robot4_scan.txt")) as f:
        for line in f:
            w = line.split()
            if w and w[0] == "S":
                scans.append((int(w[1]), [int(v) for v in w[3:]]))
    with open(os.path.join(d, "robot4_motors.txt")) as f:
        for line in f:
            w = line.split()
            if w and w[0] == "M":
                motors.append((int(w[2]), int(w[6])))
    landmarks = []
    with open(os.path.join(d, "robot_arena_landmarks.txt")) as f:
        for line in f:
            w = line.split()
            if len(w) >= 5 and w[0] == "L" and w[1] == "C":
                landmarks.append((float(w[2]) / 1000, float(w[3]) / 1000, float(w[4]) / 1000))
    assert len(scans) == len(motors), (len(scans), len(motors))
    return scans, motors, landmarks


def scanner_poses(motors):
    """The scanner's odom pose after each motor record: the lecture's motion model in metres,
    starting at the odom origin (the first record's increment is zero)."""
    x = y = theta = 0.0
    out = []
    prev = motors[0]
    for m in motors:
        l = (m[0] - prev[0]) * TICK_M
        r = (m[1] - prev[1]) * TICK_M
        prev = m
        # from the scanner back to the axle centre
        x -= SCANNER_OFFSET * math.cos(theta)
        y -= SCANNER_OFFSET * math.sin(theta)
        if l == r:
            x += l * math.cos(theta)
            y += l * math.sin(theta)
        else:
            alpha = (r - l) / WHEEL_BASE
            rad = l / alpha + WHEEL_BASE / 2
            cx = x - rad * math.sin(theta)
            cy = y + rad * math.cos(theta)
            theta = theta + alpha
            x = cx + rad * math.sin(theta)
            y = cy - rad * math.cos(theta)
        x += SCANNER_OFFSET * math.cos(theta)
        y += SCANNER_OFFSET * math.sin(theta)
        out.append((x, y, theta))
    return out


def landmarks_json(landmarks):
    items = [{"id": i, "x": x, "y": y, "diameter": d} for i, (x, y, d) in enumerate(landmarks)]
    return json.dumps({"frame_id": "map", "landmarks": items}).encode()


def ns(ms):
    return ms * 1_000_000


def quat(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


START = (1.85, 1.897, 3.717551306747922)

# ------------------------------------------------------------------ ROS 2 definitions

# the shared definitions (ros2_defs), and JointState for the wheel odometry
DEFS = {
    "sensor_msgs/msg/LaserScan": ros2_defs.DEFS["sensor_msgs/msg/LaserScan"],
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n" + ros2_defs.SEP + ros2_defs.HEADER + ros2_defs.SEP + ros2_defs.TIME
    ),
    "geometry_msgs/msg/PoseWithCovarianceStamped":
        ros2_defs.DEFS["geometry_msgs/msg/PoseWithCovarianceStamped"],
    "tf2_msgs/msg/TFMessage": ros2_defs.DEFS["tf2_msgs/msg/TFMessage"],
}


def ros_time(stamp_ns):
    return {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000}


def ros_scan(stamp, ranges_mm, frame):
    return {
        "header": {"stamp": ros_time(stamp), "frame_id": frame},
        "angle_min": ANGLE_MIN, "angle_max": ANGLE_MAX, "angle_increment": ANGLE_INC,
        "time_increment": 0.0, "scan_time": 0.0, "range_min": 0.0, "range_max": 1000.0,
        "ranges": [r / 1000 for r in ranges_mm], "intensities": [],
    }


def ros_initial_pose(stamp):
    qx, qy, qz, qw = quat(START[2])
    return {
        "header": {"stamp": ros_time(stamp), "frame_id": "map"},
        "pose": {"pose": {"position": {"x": START[0], "y": START[1], "z": 0.0},
                          "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}},
                 "covariance": [0.0] * 36},
    }


def ros_joints(stamp, m):
    deg = math.pi / 180
    return {
        "header": {"stamp": ros_time(stamp), "frame_id": ""},
        "name": ["wheel_left_joint", "wheel_right_joint"],
        "position": [m[0] * deg, m[1] * deg], "velocity": [], "effort": [],
    }


def ros_tf(stamp, pose):
    qx, qy, qz, qw = quat(pose[2])
    return {"transforms": [{
        "header": {"stamp": ros_time(stamp), "frame_id": "odom"},
        "child_frame_id": "base_link",
        "transform": {"translation": {"x": pose[0], "y": pose[1], "z": 0.0},
                      "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
    }]}


def write_ros2(path, lego, tf_odometry):
    scans, motors, landmarks = lego
    poses = scanner_poses(motors)
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schemas = {name: w.register_msgdef(name, text) for name, text in DEFS.items()}
        w.add_attachment(0, 0, "landmarks.json", "application/json", landmarks_json(landmarks))
        w.write_message("/initialpose", schemas["geometry_msgs/msg/PoseWithCovarianceStamped"],
                        ros_initial_pose(ns(scans[0][0])), ns(scans[0][0]), ns(scans[0][0]))
        for i, ((t, ranges), m) in enumerate(zip(scans, motors)):
            stamp = ns(t)
            if tf_odometry:
                w.write_message("/tf", schemas["tf2_msgs/msg/TFMessage"], ros_tf(stamp, poses[i]),
                                stamp, stamp, i)
            else:
                w.write_message("/joint_states", schemas["sensor_msgs/msg/JointState"],
                                ros_joints(stamp, m), stamp, stamp, i)
            frame = "base_link" if tf_odometry else "laser"
            w.write_message("/scan", schemas["sensor_msgs/msg/LaserScan"],
                            ros_scan(stamp, ranges, frame), stamp, stamp, i)
        w.finish()


# ------------------------------------------------------------------ Foxglove

def fds_of(message_class):
    out, seen = descriptor_pb2.FileDescriptorSet(), set()

    def add(fd):
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(out.file.add())

    add(message_class.DESCRIPTOR.file)
    return out.SerializeToString()


SCHEMA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "schemas", "foxglove")


def json_schema(name):
    with open(os.path.join(SCHEMA_DIR, name + ".json"), "rb") as f:
        return f.read()


def fox_time(stamp):
    return {"sec": stamp // 1_000_000_000, "nsec": stamp % 1_000_000_000}


def json_scan(stamp, ranges_mm):
    return json.dumps({
        "timestamp": fox_time(stamp), "frame_id": "base_link",
        "pose": {"position": {"x": 0, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
        "start_angle": ANGLE_MIN, "end_angle": ANGLE_MAX,
        "ranges": [r / 1000 for r in ranges_mm], "intensities": [],
    }).encode()


def json_pose(stamp, pose):
    qx, qy, qz, qw = quat(pose[2])
    return json.dumps({
        "timestamp": fox_time(stamp), "frame_id": "odom",
        "pose": {"position": {"x": pose[0], "y": pose[1], "z": 0.0},
                 "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}},
    }).encode()


def proto_scan(stamp, ranges_mm):
    m = LaserScan()
    m.timestamp.FromNanoseconds(stamp)
    m.frame_id = "base_link"
    m.pose.orientation.w = 1.0
    m.start_angle = ANGLE_MIN
    m.end_angle = ANGLE_MAX
    m.ranges.extend(r / 1000 for r in ranges_mm)
    return m.SerializeToString()


def proto_tf(stamp, pose):
    m = FrameTransforms()
    t = m.transforms.add()
    t.timestamp.FromNanoseconds(stamp)
    t.parent_frame_id = "odom"
    t.child_frame_id = "base_link"
    t.translation.x, t.translation.y = pose[0], pose[1]
    t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w = quat(pose[2])
    return m.SerializeToString()


def write_foxglove(path, lego, encoding):
    scans, motors, landmarks = lego
    poses = scanner_poses(motors)
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="", library="write_families.py")
        if encoding == "json":
            scan_schema = w.register_schema("foxglove.LaserScan", "jsonschema", json_schema("foxglove.LaserScan"))
            odom_schema = w.register_schema("foxglove.PoseInFrame", "jsonschema", json_schema("foxglove.PoseInFrame"))
            scan_ch = w.register_channel("/scan", "json", scan_schema)
            odom_ch = w.register_channel("/odom", "json", odom_schema)
            enc_scan, enc_odom = json_scan, json_pose
        else:
            scan_schema = w.register_schema("foxglove.LaserScan", "protobuf", fds_of(LaserScan))
            odom_schema = w.register_schema("foxglove.FrameTransforms", "protobuf", fds_of(FrameTransforms))
            scan_ch = w.register_channel("/scan", "protobuf", scan_schema)
            odom_ch = w.register_channel("/tf", "protobuf", odom_schema)
            enc_scan, enc_odom = proto_scan, proto_tf
        w.add_attachment(0, 0, "landmarks.json", "application/json", landmarks_json(landmarks))
        for i, (t, ranges) in enumerate(scans):
            stamp = ns(t)
            w.add_message(odom_ch, stamp, enc_odom(stamp, poses[i]), stamp, i)
            w.add_message(scan_ch, stamp, enc_scan(stamp, ranges), stamp, i)
        w.finish()


def write_mixed(path, lego):
    """Scans in Foxglove protobuf, wheel odometry and the initial pose in ROS 2 CDR."""
    scans, motors, landmarks = lego
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        joints = w.register_msgdef("sensor_msgs/msg/JointState", DEFS["sensor_msgs/msg/JointState"])
        initial = w.register_msgdef("geometry_msgs/msg/PoseWithCovarianceStamped",
                                    DEFS["geometry_msgs/msg/PoseWithCovarianceStamped"])
        raw = w._writer  # the underlying mcap Writer, for the protobuf channel
        scan_schema = raw.register_schema("foxglove.LaserScan", "protobuf", fds_of(LaserScan))
        scan_ch = raw.register_channel("/scan", "protobuf", scan_schema)
        w.add_attachment(0, 0, "landmarks.json", "application/json", landmarks_json(landmarks))
        w.write_message("/initialpose", initial, ros_initial_pose(ns(scans[0][0])), ns(scans[0][0]), ns(scans[0][0]))
        for i, ((t, ranges), m) in enumerate(zip(scans, motors)):
            stamp = ns(t)
            w.write_message("/joint_states", joints, ros_joints(stamp, m), stamp, stamp, i)
            raw.add_message(scan_ch, stamp, proto_scan(stamp, ranges), stamp, i)
        w.finish()


def main():
    lego_dir, out = sys.argv[1], sys.argv[2]
    lego = read_lego(lego_dir)
    os.makedirs(out, exist_ok=True)
    write_ros2(os.path.join(out, "ros2.mcap"), lego, tf_odometry=False)
    write_ros2(os.path.join(out, "ros2-tf.mcap"), lego, tf_odometry=True)
    write_foxglove(os.path.join(out, "foxglove-json.mcap"), lego, "json")
    write_foxglove(os.path.join(out, "foxglove-protobuf.mcap"), lego, "protobuf")
    write_mixed(os.path.join(out, "mixed.mcap"), lego)


if __name__ == "__main__":
    main()
