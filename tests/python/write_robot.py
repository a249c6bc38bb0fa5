#!/usr/bin/env python3
"""Writes a log laid out as a real robot's, with writers independent of posefix: Python's
`mcap-ros2-support` (CDR from the message definition text). The frames and the layout are
TurtleBot-style by default: odometry on /odom (nav_msgs/Odometry, odom -> base_footprint), the
static tree base_footprint -> base_link -> base_scan on /tf_static with the scanner mounted
backwards, a 360-beam full-circle scan starting at angle 0 in frame base_scan; flags change
each of them (see --help). The world: eight cylinders (0.2 m across) inside a round wall, the
robot driving a circle, its odometry drifting (3 % long, 0.02 rad/s heading bias); ground truth
on /ground_truth (PoseStamped), the true start on /initialpose, the map as the attachment
landmarks.json (and --landmarks-out).

usage: write_robot.py OUT.mcap [flags]
"""

import argparse
import json
import math
import random


import ros2_defs

T0 = 1_700_000_000_000_000_000
SCAN_PERIOD = 100_000_000
ODOM_PERIOD = 50_000_000
LANDMARKS = [(2.6, 0.4), (1.2, 2.7), (-1.6, 2.4), (-2.8, -0.2), (-1.0, -2.6), (1.7, -2.3),
             (0.2, 3.4), (3.3, -1.2)]
RADIUS = 0.1
WALL = 5.0
CIRCLE = 1.5
SPEED = 0.3


def ros_time(t):
    return {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}


def quat_rpy(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rot_rpy(roll, pitch, yaw):
    """R = Rz(yaw) Ry(pitch) Rx(roll), rows."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def pose_msg(x, y, yaw, z=0.0, roll=0.0, pitch=0.0):
    qx, qy, qz, qw = quat_rpy(roll, pitch, yaw)
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def transform(t, parent, child, x, y, yaw, z=0.0, roll=0.0, pitch=0.0):
    qx, qy, qz, qw = quat_rpy(roll, pitch, yaw)
    return {"header": {"stamp": ros_time(t), "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": {"x": x, "y": y, "z": z},
                          "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}}


def true_pose(t):
    """The robot's true map pose at log time t: a circle about the origin, counter-clockwise."""
    a = (t - T0) * 1e-9 * SPEED / CIRCLE
    return (CIRCLE * math.cos(a), CIRCLE * math.sin(a), a + math.pi / 2)


def cast(ox, oy, ux, uy):
    """Horizontal distance from (ox, oy) along the unit (ux, uy) to a cylinder or the wall."""
    best = math.inf
    for cx, cy in LANDMARKS:
        dx, dy = cx - ox, cy - oy
        b = ux * dx + uy * dy
        disc = b * b - (dx * dx + dy * dy - RADIUS * RADIUS)
        if disc >= 0:
            s = b - math.sqrt(disc)
            if 0 < s < best:
                best = s
    # the wall: |o + s u| = WALL
    b = ox * ux + oy * uy
    s = -b + math.sqrt(b * b - (ox * ox + oy * oy - WALL * WALL))
    return min(best, s)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--scans", type=int, default=150)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--base-frame", default="base_footprint")
    p.add_argument("--laser-frame", default="base_scan")
    p.add_argument("--odom", choices=["odometry", "tf"], default="odometry",
                   help="odometry as nav_msgs/Odometry on /odom or as odom->base on /tf")
    p.add_argument("--mount", default="-0.05,0.02,0.17,0,0,3.141592653589793",
                   help="base_link -> laser: x,y,z,roll,pitch,yaw (m, rad)")
    p.add_argument("--no-base-link", action="store_true",
                   help="mount the laser on the base frame directly (no base_link between)")
    p.add_argument("--no-tf-static", action="store_true")
    p.add_argument("--tf-static-delay", type=float, default=0.0,
                   help="log /tf_static this many seconds after the start")
    p.add_argument("--fov-deg", type=float, default=360.0)
    p.add_argument("--beams", type=int, default=360)
    p.add_argument("--angle-min", type=float, default=None,
                   help="default: 0 for a full circle, -fov/2 otherwise")
    p.add_argument("--foreign-map-odom", default=None,
                   help="also log map->odom on this topic every scan, as a localizer would")
    p.add_argument("--noise", type=float, default=0.005, help="range noise (m, standard deviation)")
    p.add_argument("--chunk-size", type=int, default=1024 * 1024)
    p.add_argument("--landmarks-out", default=None)
    a = p.parse_args()

    rng = random.Random(a.seed)
    mx, my, mz, mroll, mpitch, myaw = (float(v) for v in a.mount.split(","))
    rot = rot_rpy(mroll, mpitch, myaw)
    full = abs(a.fov_deg - 360.0) < 1e-9
    inc = math.radians(a.fov_deg) / (a.beams if full else a.beams - 1)
    angle_min = a.angle_min if a.angle_min is not None else (
        0.0 if full else -math.radians(a.fov_deg) / 2)
    mount_parent = a.base_frame if a.no_base_link else "base_link"

    landmarks = json.dumps({"frame_id": "map", "landmarks": [
        {"id": i, "x": x, "y": y, "diameter": 2 * RADIUS} for i, (x, y) in enumerate(LANDMARKS)]})
    if a.landmarks_out:
        with open(a.landmarks_out, "w") as f:
            f.write(landmarks)

    # the odometry: the true increments 3 % long and a heading bias of 0.02 rad/s
    end = T0 + (a.scans + 1) * SCAN_PERIOD
    odom = []
    ox, oy, oyaw = 0.0, 0.0, 0.0
    prev = true_pose(T0)
    t = T0
    while t <= end:
        cur = true_pose(t)
        # the increment in the robot's previous frame
        dx, dy = cur[0] - prev[0], cur[1] - prev[1]
        c, s = math.cos(prev[2]), math.sin(prev[2])
        fx, fy = (c * dx + s * dy) * 1.03, (-s * dx + c * dy) * 1.03
        dyaw = cur[2] - prev[2] + 0.02 * ODOM_PERIOD * 1e-9 * (t > T0)
        ox += math.cos(oyaw) * fx - math.sin(oyaw) * fy
        oy += math.sin(oyaw) * fx + math.cos(oyaw) * fy
        oyaw += dyaw
        odom.append((t, ox, oy, oyaw))
        prev = cur
        t += ODOM_PERIOD

    messages = []  # (log_time, order, topic, schema, msg)
    order = [0]

    def add(log_time, topic, schema, msg):
        order[0] += 1
        messages.append((log_time, order[0], topic, schema, msg))

    start = true_pose(T0)
    add(T0, "/initialpose", "geometry_msgs/msg/PoseWithCovarianceStamped", {
        "header": {"stamp": ros_time(T0), "frame_id": "map"},
        "pose": {"pose": pose_msg(*start), "covariance": [0.0] * 36}})
    if not a.no_tf_static:
        transforms = [transform(T0, mount_parent, a.laser_frame, mx, my, myaw, mz, mroll, mpitch)]
        if not a.no_base_link:
            transforms.insert(0, transform(T0, a.base_frame, "base_link", 0.0, 0.0, 0.0, 0.01))
        add(T0 + int(a.tf_static_delay * 1e9), "/tf_static", "tf2_msgs/msg/TFMessage",
            {"transforms": transforms})
    for (t, x, y, yaw) in odom:
        log = t + 2_000_000
        if a.odom == "odometry":
            add(log, "/odom", "nav_msgs/msg/Odometry", {
                "header": {"stamp": ros_time(t), "frame_id": "odom"},
                "child_frame_id": a.base_frame,
                "pose": {"pose": pose_msg(x, y, yaw), "covariance": [0.0] * 36},
                "twist": {"twist": {"linear": {"x": SPEED, "y": 0.0, "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": SPEED / CIRCLE}},
                          "covariance": [0.0] * 36}})
        else:
            add(log, "/tf", "tf2_msgs/msg/TFMessage",
                {"transforms": [transform(t, "odom", a.base_frame, x, y, yaw)]})
    for k in range(a.scans):
        t = T0 + k * SCAN_PERIOD + 13_000_000
        bx, by, byaw = true_pose(t)
        c, s = math.cos(byaw), math.sin(byaw)
        lx, ly = bx + c * mx - s * my, by + s * mx + c * my
        ranges = []
        for i in range(a.beams):
            ang = angle_min + i * inc
            d = (math.cos(ang), math.sin(ang), 0.0)
            dbx = rot[0][0] * d[0] + rot[0][1] * d[1]
            dby = rot[1][0] * d[0] + rot[1][1] * d[1]
            h = math.hypot(dbx, dby)
            ux, uy = (c * dbx - s * dby) / h, (s * dbx + c * dby) / h
            r = cast(lx, ly, ux, uy) / h + rng.gauss(0.0, a.noise)
            ranges.append(r if r < 8.0 else math.inf)
        add(t + 5_000_000, "/scan", "sensor_msgs/msg/LaserScan", {
            "header": {"stamp": ros_time(t), "frame_id": a.laser_frame},
            "angle_min": angle_min, "angle_max": angle_min + (a.beams - 1) * inc,
            "angle_increment": inc, "time_increment": 0.0, "scan_time": 0.1,
            "range_min": 0.12, "range_max": 8.0, "ranges": ranges, "intensities": []})
        add(t + 5_000_000, "/ground_truth", "geometry_msgs/msg/PoseStamped", {
            "header": {"stamp": ros_time(t), "frame_id": "map"}, "pose": pose_msg(bx, by, byaw)})
        if a.foreign_map_odom:
            # map->odom as a localizer publishes it: the true base pose times the inverse odom
            o = min(odom, key=lambda q: abs(q[0] - t))
            oc, os_ = math.cos(o[3]), math.sin(o[3])
            yaw = byaw - o[3]
            yc, ys = math.cos(yaw), math.sin(yaw)
            tx = bx - (yc * o[1] - ys * o[2])
            ty = by - (ys * o[1] + yc * o[2])
            del oc, os_
            add(t + 6_000_000, a.foreign_map_odom, "tf2_msgs/msg/TFMessage",
                {"transforms": [transform(t, "map", "odom", tx, ty, yaw)]})
    messages.sort(key=lambda m: (m[0], m[1]))

    ros2_defs.write(a.out, messages, landmarks, T0, chunk_size=a.chunk_size)


if __name__ == "__main__":
    main()
