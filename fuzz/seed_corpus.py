#!/usr/bin/env python3
"""Fills the fuzz corpora from posefix-written logs (called by seed.sh).

usage: seed_corpus.py CORPUS_DIR CORRECTED.mcap [MORE.mcap ...]

- ros2_decode: the first few payloads of every message type posefix decodes or writes, each
  prefixed with the selector byte that fuzz_targets/ros2_decode.rs dispatches on, plus
  big-endian and hand-encoded Odometry / PoseStamped payloads (the LEGO log has neither).
- mcap_read, run_pipeline: small logs cut from the first log (the first scans with their
  joint states, initial pose, ground truth and landmarks attachment), written chunked (zstd,
  lz4), unchunked, and without summary.
- landmarks: the landmarks.json attachment.
"""
import hashlib
import os
import struct
import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

# selector bytes of fuzz_targets/ros2_decode.rs (selector % 13)
SELECTORS = {
    "sensor_msgs/msg/LaserScan": [0, 8],
    "sensor_msgs/msg/JointState": [1, 10],
    "nav_msgs/msg/Odometry": [2, 9],
    "geometry_msgs/msg/PointStamped": [3, 12],
    "geometry_msgs/msg/PoseStamped": [4, 12],
    "geometry_msgs/msg/PoseWithCovarianceStamped": [5, 11],
    "tf2_msgs/msg/TFMessage": [6],
    "posefix_msgs/msg/Alignment": [7],
}
PER_TYPE = 4


def save(folder, data):
    os.makedirs(folder, exist_ok=True)
    name = hashlib.sha1(data).hexdigest()
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)


class Cdr:
    """Minimal little-endian CDR writer (alignment counted after the 4-byte header)."""

    def __init__(self):
        self.b = bytearray(b"\x00\x01\x00\x00")

    def align(self, n):
        while (len(self.b) - 4) % n:
            self.b.append(0)

    def u32(self, v):
        self.align(4)
        self.b += struct.pack("<I", v)

    def i32(self, v):
        self.align(4)
        self.b += struct.pack("<i", v)

    def f64(self, *vs):
        for v in vs:
            self.align(8)
            self.b += struct.pack("<d", v)

    def string(self, s):
        raw = s.encode() + b"\x00"
        self.u32(len(raw))
        self.b += raw

    def header(self, sec, nsec, frame):
        self.i32(sec)
        self.u32(nsec)
        self.string(frame)


def odometry(i):
    w = Cdr()
    w.header(10 + i, 500, "odom")
    w.string("base_link")
    w.f64(0.1 * i, -0.2 * i, 0.0, 0.0, 0.0, 0.1 * i, 1.0)  # pose
    w.f64(*[0.0] * 36)
    w.f64(0.2, 0.0, 0.0, 0.0, 0.0, 0.05)  # twist
    w.f64(*[0.0] * 36)
    return bytes(w.b)


def pose_stamped(i):
    w = Cdr()
    w.header(10 + i, 0, "map")
    w.f64(1.0 + i, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    return bytes(w.b)


def to_big_endian(kind, data):
    """Re-encodes a payload big-endian by decoding it with the known field layout; only for
    the fixed-layout types, else None."""
    if kind == "geometry_msgs/msg/PointStamped":
        sec, nsec, ln = struct.unpack_from("<iII", data, 4)
        frame = data[16 : 16 + ln]
        off = 16 + ln
        off += (-(off - 4)) % 8
        xyz = struct.unpack_from("<3d", data, off)
        out = bytearray(b"\x00\x00\x00\x00") + struct.pack(">iII", sec, nsec, ln) + frame
        while (len(out) - 4) % 8:
            out.append(0)
        return bytes(out + struct.pack(">3d", *xyz))
    return None


def small_logs(path, corpus):
    """Cuts the first scans out of a log and writes them in several MCAP layouts."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        attachments = list(reader.iter_attachments())
        msgs = []
        scans = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.name == "sensor_msgs/msg/LaserScan":
                scans += 1
                if scans > 6:
                    break
            msgs.append((schema, channel, message))
    variants = [
        dict(compression=CompressionType.ZSTD),
        dict(compression=CompressionType.LZ4),
        dict(compression=CompressionType.NONE),
        dict(use_chunking=False),
        dict(use_chunking=False, use_statistics=False, use_summary_offsets=False,
             index_types=IndexType(0), repeat_channels=False, repeat_schemas=False),
    ]
    for keep in (len(msgs), 12):
        for opts in variants:
            out = os.path.join("/tmp", f"posefix-seed-{os.getpid()}.mcap")
            with open(out, "wb") as f:
                w = Writer(f, chunk_size=4096, **opts)
                w.start(profile=header.profile, library="posefix fuzz seed")
                schema_ids, channel_ids = {}, {}
                for schema, channel, message in msgs[:keep]:
                    if schema.id not in schema_ids:
                        schema_ids[schema.id] = w.register_schema(
                            schema.name, schema.encoding, schema.data)
                    if channel.id not in channel_ids:
                        channel_ids[channel.id] = w.register_channel(
                            channel.topic, channel.message_encoding,
                            schema_ids[schema.id], channel.metadata)
                    w.add_message(channel_ids[channel.id], message.log_time, message.data,
                                  message.publish_time, message.sequence)
                for a in attachments:
                    w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
                w.finish()
            with open(out, "rb") as f:
                data = f.read()
            os.remove(out)
            for target in ("mcap_read", "run_pipeline"):
                save(os.path.join(corpus, target), data)
    for a in attachments:
        if a.name.endswith(".json"):
            save(os.path.join(corpus, "landmarks"), a.data)


def main():
    corpus, logs = sys.argv[1], sys.argv[2:]
    counts = {}
    for path in logs:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
                sel = SELECTORS.get(schema.name)
                if sel is None or counts.get(schema.name, 0) >= PER_TYPE:
                    continue
                counts[schema.name] = counts.get(schema.name, 0) + 1
                for s in sel:
                    save(os.path.join(corpus, "ros2_decode"), bytes([s]) + message.data)
                be = to_big_endian(schema.name, message.data)
                if be is not None:
                    for s in sel:
                        save(os.path.join(corpus, "ros2_decode"), bytes([s]) + be)
    for i in range(PER_TYPE):
        for s in SELECTORS["nav_msgs/msg/Odometry"]:
            save(os.path.join(corpus, "ros2_decode"), bytes([s]) + odometry(i))
        for s in SELECTORS["geometry_msgs/msg/PoseStamped"]:
            save(os.path.join(corpus, "ros2_decode"), bytes([s]) + pose_stamped(i))
    small_logs(logs[0], corpus)


if __name__ == "__main__":
    main()
