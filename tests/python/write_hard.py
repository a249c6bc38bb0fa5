#!/usr/bin/env python3
"""Writes a hard log for the robust method, with a world, a robot and a writer of its own, none
of them posefix's: Python's `mcap-ros2-support` writes the messages (CDR from the message
definition text), numpy casts the beams.

The world: a 16 x 11 m hall with two square pillars, 14 cylinder landmarks 0.16 m across. The
robot drives laps of a rounded rectangle at 0.5 m/s; its scanner sits 0.2 m ahead of base_link
and sees 270 degrees in 811 beams out to 12 m (10 Hz, 1 cm range noise, 0.3 % of the beams a
NaN dropout, no return is +inf as REP-117 says). Odometry (nav_msgs/Odometry on /odom at 25 Hz)
drifts: 2 % long, a heading bias of 0.01 rad/s, and noise on each step.

The hard cases, each off by default and deterministic for a seed:
  --people N         people walking between random points of the hall at 1 m/s: two legs each,
                     0.12 m across, 0.25 m apart, which the scanner sees as two small cylinders
  --clutter N        static cylinders that are not in the map, 0.06 to 0.5 m across
  --heading-jumps R  odometry heading jumps (a bump), R per second, 0.05 to 0.25 rad either way
  --slips R          wheel slips: R per second, the odometry counts 0.1 to 0.4 m that the robot
                     did not drive
  --kidnap-at K      at scan K the robot is carried a third of a lap along its path, and the
                     odometry does not see it

The ground truth is on /ground_truth (PoseStamped, base_link in map), the true start on
/initialpose, the map is the attachment landmarks.json.

usage: write_hard.py OUT.mcap [flags]
"""

import argparse
import json
import math

import numpy as np

import ros2_defs

T0 = 1_650_000_000_000_000_000
SCAN_PERIOD = 100_000_000
ODOM_PERIOD = 40_000_000
HALL = (-8.0, -5.5, 8.0, 5.5)  # x0, y0, x1, y1
PILLARS = [(-3.5, 0.0, 0.6), (3.5, 0.0, 0.6)]  # centre x, y, half side
LANDMARK_RADIUS = 0.08
LANDMARKS = [(-6.9, -4.3), (-2.1, -4.6), (2.4, -4.4), (6.8, -4.1), (7.1, 0.4), (6.5, 4.5),
             (1.9, 4.6), (-2.6, 4.4), (-6.7, 4.2), (-7.0, 0.3), (-1.2, -1.6), (1.1, 1.7),
             (-0.6, 2.3), (0.9, -2.4)]
# the path: a rounded rectangle around the pillars, counter-clockwise
PATH_HALF = (5.5, 3.0)
PATH_CORNER = 1.5
SPEED = 0.5
MOUNT_X = 0.2
FOV = math.radians(270.0)
BEAMS = 811
RANGE_MAX = 12.0


def ros_time(t):
    return {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}


def pose_msg(x, y, yaw):
    return {"position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}


def path_pose(s):
    """The pose at arc length s along the rounded rectangle (x, y, heading)."""
    hx, hy, r = PATH_HALF[0], PATH_HALF[1], PATH_CORNER
    straight_x, straight_y = 2 * (hx - r), 2 * (hy - r)
    arc = math.pi / 2 * r
    lap = 2 * (straight_x + straight_y) + 4 * arc
    s %= lap
    # segments: bottom edge going +x, corner, right edge +y, corner, top -x, corner, left -y
    corners = [(hx - r, -hy + r), (hx - r, hy - r), (-hx + r, hy - r), (-hx + r, -hy + r)]
    starts = [(-hx + r, -hy), (hx, -hy + r), (hx - r, hy), (-hx, hy - r)]
    lengths = [straight_x, straight_y, straight_x, straight_y]
    for k in range(4):
        heading = k * math.pi / 2
        if s < lengths[k]:
            x0, y0 = starts[k]
            return (x0 + s * math.cos(heading), y0 + s * math.sin(heading), heading)
        s -= lengths[k]
        if s < arc:
            cx, cy = corners[k]
            a = heading - math.pi / 2 + s / r
            return (cx + r * math.cos(a), cy + r * math.sin(a), heading + s / r)
        s -= arc
    raise AssertionError("s beyond the lap")


def lap_length():
    hx, hy, r = PATH_HALF[0], PATH_HALF[1], PATH_CORNER
    return 2 * (2 * (hx - r) + 2 * (hy - r)) + 2 * math.pi * r


def cast(ox, oy, angles, circles):
    """Distances from (ox, oy) along the world angles to the nearest circle, pillar or wall."""
    ux, uy = np.cos(angles), np.sin(angles)
    best = np.full(angles.shape, np.inf)
    if len(circles):
        c = np.asarray(circles)
        dx, dy = c[:, 0] - ox, c[:, 1] - oy
        b = np.outer(ux, dx) + np.outer(uy, dy)
        disc = b * b - (dx * dx + dy * dy - c[:, 2] ** 2)
        with np.errstate(invalid="ignore"):
            s = b - np.sqrt(disc)
        s = np.where((disc >= 0) & (s > 0), s, np.inf)
        best = np.minimum(best, s.min(axis=1))
    # axis-aligned boxes: the hall from inside, the pillars from outside
    boxes = [(cx - h, cy - h, cx + h, cy + h) for cx, cy, h in PILLARS]
    with np.errstate(divide="ignore", invalid="ignore"):
        for x0, y0, x1, y1 in boxes:
            tx0, tx1 = (x0 - ox) / ux, (x1 - ox) / ux
            ty0, ty1 = (y0 - oy) / uy, (y1 - oy) / uy
            near = np.maximum(np.minimum(tx0, tx1), np.minimum(ty0, ty1))
            far = np.minimum(np.maximum(tx0, tx1), np.maximum(ty0, ty1))
            hit = (near <= far) & (near > 0)
            best = np.minimum(best, np.where(hit, near, np.inf))
        x0, y0, x1, y1 = HALL
        tx = np.where(ux > 0, (x1 - ox) / ux, (x0 - ox) / ux)
        ty = np.where(uy > 0, (y1 - oy) / uy, (y0 - oy) / uy)
        best = np.minimum(best, np.minimum(np.abs(tx), np.abs(ty)))
    return best


def free_point(rng, keep_out):
    """A random point of the hall away from the pillars, the landmarks and `keep_out`."""
    while True:
        x, y = rng.uniform(HALL[0] + 0.6, HALL[2] - 0.6), rng.uniform(HALL[1] + 0.6, HALL[3] - 0.6)
        if any(abs(x - cx) < h + 0.5 and abs(y - cy) < h + 0.5 for cx, cy, h in PILLARS):
            continue
        if any(math.hypot(x - px, y - py) < d for px, py, d in keep_out):
            continue
        return x, y


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--scans", type=int, default=1200)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--people", type=int, default=0)
    p.add_argument("--clutter", type=int, default=0)
    p.add_argument("--heading-jumps", type=float, default=0.0)
    p.add_argument("--slips", type=float, default=0.0)
    p.add_argument("--kidnap-at", type=int, default=None)
    p.add_argument("--landmarks-out", default=None)
    p.add_argument("--fov-deg", type=float, default=270.0, help="the scanner's field of view")
    p.add_argument("--beams", type=int, default=BEAMS)
    p.add_argument("--landmark-diameter", type=float, default=2 * LANDMARK_RADIUS, help="m")
    a = p.parse_args()
    landmark_radius = a.landmark_diameter / 2
    fov = math.radians(a.fov_deg)
    rng = np.random.default_rng(a.seed)

    landmarks = json.dumps({"frame_id": "map", "landmarks": [
        {"id": i, "x": x, "y": y, "diameter": 2 * landmark_radius}
        for i, (x, y) in enumerate(LANDMARKS)]})
    if a.landmarks_out:
        with open(a.landmarks_out, "w") as f:
            f.write(landmarks)

    # static clutter, kept off the path and a little away from the landmarks
    path_points = [path_pose(s)[:2] for s in np.arange(0.0, lap_length(), 0.25)]
    keep = [(x, y, 0.5) for x, y in LANDMARKS] + [(x, y, 0.7) for x, y in path_points]
    clutter = []
    for _ in range(a.clutter):
        x, y = free_point(rng, keep + [(cx, cy, 0.6) for cx, cy, _ in clutter])
        clutter.append((x, y, rng.uniform(0.03, 0.25)))

    # people: each walks from random point to random point at 1 m/s
    people = []
    for _ in range(a.people):
        x, y = free_point(rng, [])
        people.append({"x": x, "y": y, "goal": free_point(rng, []), "phase": rng.uniform(0, 6.3)})

    def people_at(dt):
        legs = []
        for q in people:
            gx, gy = q["goal"]
            d = math.hypot(gx - q["x"], gy - q["y"])
            if d < 0.2:
                q["goal"] = free_point(rng, [])
                continue
            hx, hy = (gx - q["x"]) / d, (gy - q["y"]) / d
            q["x"] += hx * 1.0 * dt
            q["y"] += hy * 1.0 * dt
            q["phase"] += 2 * math.pi * 1.8 * dt
            swing = 0.25 * math.sin(q["phase"])
            for side in (-1, 1):
                legs.append((q["x"] - hy * 0.125 * side + hx * swing * side,
                             q["y"] + hx * 0.125 * side + hy * swing * side, 0.06))
        return legs

    # the truth: arc length along the path, with the kidnap's jump
    lap = lap_length()
    kidnap_t = None if a.kidnap_at is None else T0 + a.kidnap_at * SCAN_PERIOD + 1

    def carried(t):
        """How far along its path the kidnap has carried the robot at t."""
        return lap / 3 if kidnap_t is not None and t >= kidnap_t else 0.0

    def truth(t):
        return path_pose((t - T0) * 1e-9 * SPEED + carried(t))

    # the odometry: integrated from the increments the wheels report, without the kidnap (the
    # wheels turn where the robot is: after it, the increments of the path a third of a lap on)
    end = T0 + (a.scans + 1) * SCAN_PERIOD
    jumps_per_step = a.heading_jumps * ODOM_PERIOD * 1e-9
    slips_per_step = a.slips * ODOM_PERIOD * 1e-9
    odom = []
    ox, oy, oyaw = 0.0, 0.0, 0.0
    t = T0
    prev_s = 0.0
    while t <= end:
        s = (t - T0) * 1e-9 * SPEED
        a0, a1 = path_pose(prev_s + carried(t)), path_pose(s + carried(t))
        ds = s - prev_s
        dyaw = math.remainder(a1[2] - a0[2], 2 * math.pi)
        ds = ds * 1.02 + rng.normal(0.0, 0.002) * (ds > 0)
        dyaw += 0.01 * ODOM_PERIOD * 1e-9 + rng.normal(0.0, 0.0015)
        if rng.random() < jumps_per_step:
            dyaw += rng.choice([-1, 1]) * rng.uniform(0.05, 0.25)
        if rng.random() < slips_per_step:
            ds += rng.uniform(0.1, 0.4)
        mid = oyaw + dyaw / 2
        ox += ds * math.cos(mid)
        oy += ds * math.sin(mid)
        oyaw += dyaw
        odom.append((t, ox, oy, oyaw))
        prev_s = s
        t += ODOM_PERIOD

    messages = []  # (log_time, order, topic, schema, msg)

    def add(log_time, topic, schema, msg):
        messages.append((log_time, len(messages), topic, schema, msg))

    start = truth(T0)
    add(T0, "/initialpose", "geometry_msgs/msg/PoseWithCovarianceStamped", {
        "header": {"stamp": ros_time(T0), "frame_id": "map"},
        "pose": {"pose": pose_msg(*start), "covariance": [0.0] * 36}})
    add(T0, "/tf_static", "tf2_msgs/msg/TFMessage", {"transforms": [{
        "header": {"stamp": ros_time(T0), "frame_id": "base_link"}, "child_frame_id": "laser",
        "transform": {"translation": {"x": MOUNT_X, "y": 0.0, "z": 0.3},
                      "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]})
    # the odometry starts at the origin of odom, as a robot's does
    for (t, x, y, yaw) in odom:
        add(t + 1_000_000, "/odom", "nav_msgs/msg/Odometry", {
            "header": {"stamp": ros_time(t), "frame_id": "odom"},
            "child_frame_id": "base_link",
            "pose": {"pose": pose_msg(x, y, yaw), "covariance": [0.0] * 36},
            "twist": {"twist": {"linear": {"x": SPEED, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                      "covariance": [0.0] * 36}})
    beam_angles = -fov / 2 + np.arange(a.beams) * (fov / (a.beams - 1))
    last = T0
    for k in range(a.scans):
        t = T0 + k * SCAN_PERIOD + 7_000_000
        legs = people_at((t - last) * 1e-9)
        last = t
        bx, by, byaw = truth(t)
        lx, ly = bx + math.cos(byaw) * MOUNT_X, by + math.sin(byaw) * MOUNT_X
        circles = [(x, y, landmark_radius) for x, y in LANDMARKS] + clutter + legs
        r = cast(lx, ly, byaw + beam_angles, circles) + rng.normal(0.0, 0.01, a.beams)
        r = np.where(r > RANGE_MAX, np.inf, r)
        r = np.where(rng.random(a.beams) < 0.003, np.nan, r)
        add(t + 4_000_000, "/scan", "sensor_msgs/msg/LaserScan", {
            "header": {"stamp": ros_time(t), "frame_id": "laser"},
            "angle_min": float(beam_angles[0]), "angle_max": float(beam_angles[-1]),
            "angle_increment": fov / (a.beams - 1), "time_increment": 0.0, "scan_time": 0.1,
            "range_min": 0.05, "range_max": RANGE_MAX, "ranges": r.astype(np.float32).tolist(),
            "intensities": []})
        add(t + 4_000_000, "/ground_truth", "geometry_msgs/msg/PoseStamped", {
            "header": {"stamp": ros_time(t), "frame_id": "map"}, "pose": pose_msg(bx, by, byaw)})
    messages.sort(key=lambda m: (m[0], m[1]))

    ros2_defs.write(a.out, messages, landmarks, T0)


if __name__ == "__main__":
    main()
