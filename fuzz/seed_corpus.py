#!/usr/bin/env python3
"""Fills the fuzz corpora from posefix-written logs (called by seed.sh).

usage: seed_corpus.py CORPUS_DIR CORRECTED.mcap [MORE.mcap ...]
       seed_corpus.py --foxglove CORPUS_DIR [FDS_DIR] FOXGLOVE.mcap [MORE.mcap ...]

- ros2_decode: the first few payloads of every message type posefix decodes or writes, each
  prefixed with the selector byte that fuzz_targets/ros2_decode.rs dispatches on, plus
  big-endian and hand-encoded Odometry / PoseStamped payloads (the LEGO log has neither).
- mcap_read, mcap_raw, run_pipeline: small logs cut from the first log (the first scans with
  their joint states, initial pose, ground truth and landmarks attachment), written chunked
  (zstd, lz4), unchunked, and without summary.
- landmarks: the landmarks.json attachment.

With --foxglove (logs of `posefix simulate --family foxglove-json|foxglove-protobuf` and their
`posefix run` outputs):
- foxglove_json_decode: the first few JSON messages of every Foxglove type, prefixed with the
  selector byte of fuzz_targets/foxglove_json_decode.rs, plus hand-written PosesInFrame and
  FrameTransforms (posefix writes neither) and JSON in the spellings the decoder accepts
  (camelCase, NaN tokens, numbers in strings, nulls);
- foxglove_proto_decode: the same for protobuf, each message twice: `selector, message` (posefix's
  own schema) and `selector + 6, len (u16 LE), FileDescriptorSet, message` (the schema from the
  input: the log's Schema record, or FDS_DIR/<name>.fds, the sets posefix's build.rs compiles);
- mcap_read, mcap_raw, run_pipeline: small logs cut from each log, as above.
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

# selector % 6 of fuzz_targets/foxglove_{json,proto}_decode.rs
FOXGLOVE = [
    "foxglove.LaserScan",
    "foxglove.PoseInFrame",
    "foxglove.PosesInFrame",
    "foxglove.FrameTransform",
    "foxglove.FrameTransforms",
    "posefix.Alignment",
]
MCAP_TARGETS = ("mcap_read", "mcap_raw", "run_pipeline")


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
            if schema.name.lstrip(".") in ("sensor_msgs/msg/LaserScan", "foxglove.LaserScan"):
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
            for target in MCAP_TARGETS:
                save(os.path.join(corpus, target), data)
    for a in attachments:
        if a.name.endswith(".json"):
            save(os.path.join(corpus, "landmarks"), a.data)


class Pb:
    """Minimal protobuf writer (posefix's canonical layout: zero scalars left out)."""

    def __init__(self):
        self.b = bytearray()

    def varint(self, v):
        while True:
            byte = v & 0x7F
            v >>= 7
            if v:
                self.b.append(byte | 0x80)
            else:
                self.b.append(byte)
                return self

    def key(self, field, wire):
        return self.varint(field << 3 | wire)

    def double(self, field, v):
        if v != 0.0:
            self.key(field, 1)
            self.b += struct.pack("<d", v)
        return self

    def uint(self, field, v):
        if v:
            self.key(field, 0).varint(v)
        return self

    def bytes(self, field, data):
        self.key(field, 2).varint(len(data))
        self.b += data
        return self

    def string(self, field, s):
        return self.bytes(field, s.encode()) if s else self

    def message(self, field, sub):
        return self.bytes(field, bytes(sub.b))


def pb_stamp(sec, nsec):
    return Pb().uint(1, sec).uint(2, nsec)


def pb_pose(x, y, qz, qw):
    pos = Pb().double(1, x).double(2, y)
    ori = Pb().double(3, qz).double(4, qw)
    return Pb().message(1, pos).message(2, ori)


def pb_transform(i):
    t = Pb().message(1, pb_stamp(5 + i, 250)).string(2, "map").string(3, "odom")
    t.message(4, Pb().double(1, 0.5 * i).double(2, -0.25))
    return t.message(5, Pb().double(3, 0.1 * i).double(4, 1.0))


def hand_foxglove():
    """(type, json bytes or None, protobuf bytes or None) for what posefix's logs lack."""
    out = []
    poses = Pb().message(1, pb_stamp(3, 7)).string(2, "odom")
    for i in range(3):
        poses.message(3, pb_pose(1.0 + i, -0.5 * i, 0.1 * i, 1.0))
    out.append(("foxglove.PosesInFrame", None, bytes(poses.b)))
    out.append(("foxglove.PosesInFrame", None, bytes(Pb().message(1, pb_stamp(0, 0)).b)))
    out.append(("foxglove.FrameTransform", None, bytes(pb_transform(1).b)))
    ts = Pb()
    for i in range(3):
        ts.message(1, pb_transform(i))
    out.append(("foxglove.FrameTransforms", None, bytes(ts.b)))
    pose = '{"position": {"x": 1.5, "y": -2, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0.2, "w": 0.98}}'
    texts = {
        "foxglove.PosesInFrame": [
            '{"timestamp": {"sec": 3, "nsec": 7}, "frame_id": "odom", "poses": [%s, %s]}' % (pose, pose),
            '{"timestamp": {"sec": 1}, "frameId": "/odom", "poses": []}',
        ],
        "foxglove.FrameTransform": [
            '{"timestamp": {"sec": 5, "nsec": 250}, "parent_frame_id": "map", "child_frame_id": "odom",'
            ' "translation": {"x": 0.5, "y": -0.25, "z": 0}, "rotation": {"x": 0, "y": 0, "z": 0.1, "w": 1}}',
            '{"parentFrameId": "map", "childFrameId": "odom", "translation": {"x": "NaN", "y": "1.5"},'
            ' "rotation": null, "message_id": 3}',
        ],
        "foxglove.FrameTransforms": [
            '{"transforms": [{"parent_frame_id": "map", "child_frame_id": "odom"},'
            ' {"parent_frame_id": "odom", "child_frame_id": "base_link", "translation": {"x": 1e-3}}]}',
            '{"transforms": []}',
        ],
        "foxglove.LaserScan": [
            '{"timestamp": {"sec": 2, "nsec": 0}, "frame_id": "laser", "start_angle": -1.5,'
            ' "end_angle": 1.5, "ranges": [1, 2.5, Infinity, NaN, null, "3"], "intensities": []}',
            '{"start_angle": -1e300, "end_angle": 1e300, "ranges": [1, 2, 3]}',
        ],
        "foxglove.PoseInFrame": [
            '{"timestamp": {"sec": 4.0, "nsec": "12"}, "frame_id": "map", "pose": %s}' % pose,
        ],
        "posefix.Alignment": [
            '{"timestamp": {"sec": 1, "nsec": 2}, "frame_id": "map", "status": 0, "detections": 5,'
            ' "pairs": 4, "has_transform": true, "scale": 1, "cos": 1, "sin": 0, "tx": 0.1,'
            ' "ty": -0.2, "residual_rms": 0.01}',
        ],
    }
    for name, docs in texts.items():
        for doc in docs:
            out.append((name, doc.encode(), None))
    return out


def foxglove(corpus, fds_dir, logs):
    """Seeds of the two Foxglove decoder targets, and small logs of each log."""
    fds = {}
    if fds_dir:
        for name in FOXGLOVE:
            path = os.path.join(fds_dir, name + ".fds")
            if os.path.exists(path):
                with open(path, "rb") as f:
                    fds[name] = f.read()
    counts = {}

    def add(name, encoding, data):
        sel = FOXGLOVE.index(name)
        if encoding == "json":
            save(os.path.join(corpus, "foxglove_json_decode"), bytes([sel]) + data)
        else:
            folder = os.path.join(corpus, "foxglove_proto_decode")
            save(folder, bytes([sel]) + data)
            schema = fds.get(name)
            if schema is not None and len(schema) < 1 << 16:
                save(folder, bytes([sel + 6]) + struct.pack("<H", len(schema)) + schema + data)

    for path in logs:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
                name = schema.name.lstrip(".")
                if name not in FOXGLOVE:
                    continue
                enc = channel.message_encoding
                if enc == "protobuf" and name not in fds and len(schema.data) < 1 << 16:
                    fds[name] = schema.data
                if counts.get((name, enc), 0) >= PER_TYPE:
                    continue
                counts[(name, enc)] = counts.get((name, enc), 0) + 1
                add(name, enc, message.data)
    for name, text, pb in hand_foxglove():
        if text is not None:
            add(name, "json", text)
        if pb is not None:
            add(name, "protobuf", pb)
    for path in logs:
        small_logs(path, corpus)


def main():
    if sys.argv[1] == "--foxglove":
        corpus, rest = sys.argv[2], sys.argv[3:]
        fds_dir = rest.pop(0) if rest and os.path.isdir(rest[0]) else None
        foxglove(corpus, fds_dir, rest)
        return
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
