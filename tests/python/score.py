#!/usr/bin/env python3
"""Scores a posefix output against the ground truth in it, with readers independent of posefix
(Python's `mcap` and `mcap-ros2-support`): every scan of the input (a /scan message) is matched
by stamp with /posefix/pose and /ground_truth; a scan without a pose counts as off.

Prints one JSON object: scans, poses, the share of scans off by more than 50 mm, the median,
RMS and largest position error (m), and, with --kidnap-time T (seconds of log time), the time
from T to the first pose after it that is back within 50 mm and stays so for 10 poses.

usage: score.py OUTPUT.mcap [--kidnap-time T]
"""

import argparse
import json
import math

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def stamp(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def main():
    p = argparse.ArgumentParser()
    p.add_argument("output")
    p.add_argument("--kidnap-time", type=float, default=None)
    a = p.parse_args()
    scans, poses, truth = [], {}, {}
    with open(a.output, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics = ["/scan", "/posefix/pose", "/ground_truth"]
        for _, channel, message, m in reader.iter_decoded_messages(topics=topics):
            t = stamp(m.header)
            if channel.topic == "/scan":
                scans.append(t)
            elif channel.topic == "/posefix/pose":
                poses[t] = (m.pose.pose.position.x, m.pose.pose.position.y)
            else:
                truth[t] = (m.pose.position.x, m.pose.position.y)
    errors = []
    for t in scans:
        if t in poses and t in truth:
            (x, y), (tx, ty) = poses[t], truth[t]
            errors.append((t, math.hypot(x - tx, y - ty)))
        else:
            errors.append((t, math.inf))
    finite = sorted(e for _, e in errors if math.isfinite(e))
    out = {
        "scans": len(scans),
        "poses": len(finite),
        "share_over_50mm": sum(e > 0.05 for _, e in errors) / len(errors),
        "median": finite[len(finite) // 2] if finite else None,
        "rms": math.sqrt(sum(e * e for e in finite) / len(finite)) if finite else None,
        "max": finite[-1] if finite else None,
    }
    if a.kidnap_time is not None:
        t0 = errors[0][0] + int(a.kidnap_time * 1e9)
        after = [(t, e) for t, e in errors if t >= t0]
        out["recovered_after_s"] = None
        for k in range(len(after)):
            if all(e <= 0.05 for _, e in after[k:k + 10]) and len(after[k:k + 10]) == 10:
                out["recovered_after_s"] = (after[k][0] - t0) * 1e-9
                break
    print(json.dumps(out))


if __name__ == "__main__":
    main()
