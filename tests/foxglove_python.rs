//! posefix's Foxglove protobuf codec against an independent implementation: Python's
//! `foxglove-schemas-protobuf` (Foxglove's own generated classes) on the `protobuf` runtime.
//!
//! - our bytes decode with Foxglove's classes to the values we wrote;
//! - our FileDescriptorSets, loaded into a fresh Python descriptor pool (what the Python `mcap`
//!   protobuf decoder does with an MCAP Schema record), decode our bytes too;
//! - Foxglove's own FileDescriptorSets (built from the package's descriptors) make a
//!   `ProtoDecoder` that decodes both Python's bytes and ours.
//!
//! Skips when python3 cannot import `foxglove_schemas_protobuf` (`pip install
//! foxglove-schemas-protobuf`), unless POSEFIX_REQUIRE_FOXGLOVE_PYTHON is set.

mod support;

use posefix::codec::foxglove::{
    proto, FrameTransform, FrameTransforms, LaserScan, Message, Pose, PoseInFrame, PosesInFrame,
    Quaternion, Timestamp, Vector3,
};
use std::path::Path;
use std::process::Command;

const SCRIPT: &str = r#"
import json, sys, os
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

d = sys.argv[1]
classes = {c.DESCRIPTOR.full_name: c for c in
           [LaserScan, PoseInFrame, PosesInFrame, FrameTransform, FrameTransforms]}

def fds(desc):
    seen, out = set(), descriptor_pb2.FileDescriptorSet()
    def add(f):
        if f.name in seen:
            return
        seen.add(f.name)
        for dep in f.dependencies:
            add(dep)
        f.CopyToProto(out.file.add())
    add(desc.file)
    return out.SerializeToString()

def vec(v): return [v.x, v.y, v.z]
def quat(q): return [q.x, q.y, q.z, q.w]
def pose(p): return {"position": vec(p.position), "orientation": quat(p.orientation)}
def ts(t): return [t.seconds, t.nanos]
def ft(t): return {"timestamp": ts(t.timestamp), "parent": t.parent_frame_id,
                   "child": t.child_frame_id, "translation": vec(t.translation),
                   "rotation": quat(t.rotation)}
def dump(m):
    n = m.DESCRIPTOR.full_name
    if n == "foxglove.LaserScan":
        return {"timestamp": ts(m.timestamp), "frame_id": m.frame_id, "pose": pose(m.pose),
                "start_angle": m.start_angle, "end_angle": m.end_angle,
                "ranges": list(m.ranges), "intensities": list(m.intensities)}
    if n == "foxglove.PoseInFrame":
        return {"timestamp": ts(m.timestamp), "frame_id": m.frame_id, "pose": pose(m.pose)}
    if n == "foxglove.PosesInFrame":
        return {"timestamp": ts(m.timestamp), "frame_id": m.frame_id,
                "poses": [pose(p) for p in m.poses]}
    if n == "foxglove.FrameTransform":
        return ft(m)
    return {"transforms": [ft(t) for t in m.transforms]}

result = {}
for name, cls in classes.items():
    ours = open(os.path.join(d, name + ".bin"), "rb").read()
    # 1. Foxglove's generated class
    by_foxglove = dump(cls.FromString(ours))
    # 2. a fresh pool from posefix's FileDescriptorSet, as an MCAP protobuf reader does
    pool = descriptor_pool.DescriptorPool()
    our_set = descriptor_pb2.FileDescriptorSet.FromString(open(os.path.join(d, name + ".fds"), "rb").read())
    for f in our_set.file:
        pool.Add(f)
    dyn = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
    by_our_schema = dump(dyn.FromString(ours))
    # 3. Foxglove's FileDescriptorSet and a message Python writes
    open(os.path.join(d, name + ".foxglove.fds"), "wb").write(fds(cls.DESCRIPTOR))
    m = cls()
    if name == "foxglove.LaserScan":
        m.timestamp.seconds, m.timestamp.nanos = 12, 34
        m.frame_id = "laser"
        m.pose.position.x = 0.25
        m.pose.orientation.w = 1.0
        m.start_angle, m.end_angle = -1.25, 1.25
        m.ranges.extend([1.0, 2.5, 0.125])
        m.intensities.extend([9.0])
    elif name == "foxglove.PoseInFrame":
        m.timestamp.seconds = 5
        m.frame_id = "map"
        m.pose.position.y = -3.5
        m.pose.orientation.z, m.pose.orientation.w = 0.6, 0.8
    elif name == "foxglove.PosesInFrame":
        m.frame_id = "odom"
        p = m.poses.add(); p.position.x = 1.0; p.orientation.w = 1.0
        p = m.poses.add(); p.position.x = 2.0; p.orientation.z = 1.0
    elif name == "foxglove.FrameTransform":
        m.parent_frame_id, m.child_frame_id = "map", "odom"
        m.translation.x = 0.5
        m.rotation.w = 1.0
    else:
        t = m.transforms.add()
        t.parent_frame_id, t.child_frame_id = "odom", "base_link"
        t.timestamp.nanos = 7
        t.rotation.x = 1.0
    open(os.path.join(d, name + ".python.bin"), "wb").write(m.SerializeToString())
    result[name] = {"by_foxglove": by_foxglove, "by_our_schema": by_our_schema}
print(json.dumps(result))
"#;

fn available() -> bool {
    support::python_imports(
        "foxglove_schemas_protobuf.LaserScan_pb2",
        "POSEFIX_REQUIRE_FOXGLOVE_PYTHON",
        "pip install foxglove-schemas-protobuf",
    )
}

fn pose(x: f64, yaw: f64) -> Pose {
    Pose {
        position: Vector3 {
            x,
            y: -2.5,
            z: 0.125,
        },
        orientation: Quaternion::from_yaw(yaw),
    }
}

fn stamp() -> Timestamp {
    Timestamp {
        sec: 1_700_000_001,
        nsec: 999_999_999,
    }
}

fn transform(parent: &str, child: &str) -> FrameTransform {
    FrameTransform {
        timestamp: stamp(),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Vector3 {
            x: 1.0 / 3.0,
            y: 0.0,
            z: -7.0,
        },
        rotation: Quaternion::from_yaw(2.5),
    }
}

fn samples() -> Vec<Message> {
    vec![
        Message::LaserScan(LaserScan {
            timestamp: stamp(),
            frame_id: "laser_ö".into(),
            pose: pose(0.09, 0.0),
            start_angle: -2.0,
            end_angle: 2.0,
            ranges: (0..360).map(|i| f64::from(i) * 0.01 + 0.1).collect(),
            intensities: vec![1.0, 0.0, 3.0],
        }),
        Message::PoseInFrame(PoseInFrame {
            timestamp: stamp(),
            frame_id: "map".into(),
            pose: pose(1.5, -0.7),
        }),
        Message::PosesInFrame(PosesInFrame {
            timestamp: stamp(),
            frame_id: "odom".into(),
            poses: vec![pose(1.0, 0.1), Pose::default(), pose(3.0, 3.0)],
        }),
        Message::FrameTransform(transform("map", "odom")),
        Message::FrameTransforms(FrameTransforms {
            transforms: vec![
                transform("odom", "base_link"),
                transform("base_link", "laser"),
            ],
        }),
    ]
}

fn dump_vec(v: &Vector3) -> serde_json::Value {
    serde_json::json!([v.x, v.y, v.z])
}
fn dump_quat(q: &Quaternion) -> serde_json::Value {
    serde_json::json!([q.x, q.y, q.z, q.w])
}
fn dump_pose(p: &Pose) -> serde_json::Value {
    serde_json::json!({"position": dump_vec(&p.position), "orientation": dump_quat(&p.orientation)})
}
fn dump_ts(t: Timestamp) -> serde_json::Value {
    serde_json::json!([t.sec, t.nsec])
}
fn dump_ft(t: &FrameTransform) -> serde_json::Value {
    serde_json::json!({"timestamp": dump_ts(t.timestamp), "parent": t.parent_frame_id,
        "child": t.child_frame_id, "translation": dump_vec(&t.translation),
        "rotation": dump_quat(&t.rotation)})
}

/// The same shape as the script's `dump`.
fn dump(m: &Message) -> serde_json::Value {
    use serde_json::json;
    match m {
        Message::LaserScan(s) => json!({"timestamp": dump_ts(s.timestamp), "frame_id": s.frame_id,
            "pose": dump_pose(&s.pose), "start_angle": s.start_angle, "end_angle": s.end_angle,
            "ranges": s.ranges, "intensities": s.intensities}),
        Message::PoseInFrame(p) => {
            json!({"timestamp": dump_ts(p.timestamp), "frame_id": p.frame_id,
            "pose": dump_pose(&p.pose)})
        }
        Message::PosesInFrame(p) => {
            json!({"timestamp": dump_ts(p.timestamp), "frame_id": p.frame_id,
            "poses": p.poses.iter().map(dump_pose).collect::<Vec<_>>()})
        }
        Message::FrameTransform(t) => dump_ft(t),
        Message::FrameTransforms(t) => {
            json!({"transforms": t.transforms.iter().map(dump_ft).collect::<Vec<_>>()})
        }
        Message::Alignment(_) => unreachable!("not a Foxglove schema"),
    }
}

/// What the script writes as `<name>.python.bin`.
fn python_message(name: &str) -> Message {
    let zero = Vector3::default();
    match name {
        "foxglove.LaserScan" => Message::LaserScan(LaserScan {
            timestamp: Timestamp { sec: 12, nsec: 34 },
            frame_id: "laser".into(),
            pose: Pose {
                position: Vector3 { x: 0.25, ..zero },
                orientation: Quaternion::IDENTITY,
            },
            start_angle: -1.25,
            end_angle: 1.25,
            ranges: vec![1.0, 2.5, 0.125],
            intensities: vec![9.0],
        }),
        "foxglove.PoseInFrame" => Message::PoseInFrame(PoseInFrame {
            timestamp: Timestamp { sec: 5, nsec: 0 },
            frame_id: "map".into(),
            pose: Pose {
                position: Vector3 { y: -3.5, ..zero },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.6,
                    w: 0.8,
                },
            },
        }),
        "foxglove.PosesInFrame" => Message::PosesInFrame(PosesInFrame {
            timestamp: Timestamp::default(),
            frame_id: "odom".into(),
            poses: vec![
                Pose {
                    position: Vector3 { x: 1.0, ..zero },
                    orientation: Quaternion::IDENTITY,
                },
                Pose {
                    position: Vector3 { x: 2.0, ..zero },
                    orientation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 1.0,
                        w: 0.0,
                    },
                },
            ],
        }),
        // Python leaves the timestamp unset: absent, the default time
        "foxglove.FrameTransform" => Message::FrameTransform(FrameTransform {
            timestamp: Timestamp::default(),
            parent_frame_id: "map".into(),
            child_frame_id: "odom".into(),
            translation: Vector3 { x: 0.5, ..zero },
            rotation: Quaternion::IDENTITY,
        }),
        _ => Message::FrameTransforms(FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: Timestamp { sec: 0, nsec: 7 },
                parent_frame_id: "odom".into(),
                child_frame_id: "base_link".into(),
                translation: zero,
                rotation: Quaternion {
                    x: 1.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                },
            }],
        }),
    }
}

#[test]
fn foxglove_python_classes_and_posefix_agree_both_ways() {
    if !available() {
        return;
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("foxglove-python");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let messages = samples();
    for m in &messages {
        let name = m.schema_name();
        std::fs::write(dir.join(format!("{name}.bin")), proto::encode(m)).unwrap();
        std::fs::write(
            dir.join(format!("{name}.fds")),
            proto::schema_data(name).unwrap(),
        )
        .unwrap();
    }
    let out = Command::new("python3")
        .args(["-c", SCRIPT, dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();

    for m in &messages {
        let name = m.schema_name();
        let want = dump(m);
        assert_eq!(
            result[name]["by_foxglove"], want,
            "{name}: Foxglove's class"
        );
        assert_eq!(
            result[name]["by_our_schema"], want,
            "{name}: our FileDescriptorSet in Python"
        );

        let fds = std::fs::read(dir.join(format!("{name}.foxglove.fds"))).unwrap();
        let decoder = proto::ProtoDecoder::new(name, &fds).unwrap();
        assert_eq!(
            &decoder.decode(&proto::encode(m)).unwrap(),
            m,
            "{name}: ours by Foxglove's schema"
        );
        let python_bytes = std::fs::read(dir.join(format!("{name}.python.bin"))).unwrap();
        assert_eq!(
            decoder.decode(&python_bytes).unwrap(),
            python_message(name),
            "{name}: Python's bytes by Foxglove's schema"
        );
        assert_eq!(
            proto::ProtoDecoder::builtin(name)
                .unwrap()
                .decode(&python_bytes)
                .unwrap(),
            python_message(name),
            "{name}: Python's bytes by our schema"
        );
    }
}

const VALIDATE: &str = r#"
import json, sys, os
import jsonschema
d = sys.argv[1]
count = 0
for f in sorted(os.listdir(d)):
    if not f.endswith(".msg.json"):
        continue
    name = f[: -len(".msg.json")].rsplit(".", 1)[0]
    schema = json.load(open(os.path.join(d, name + ".schema.json")))
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(json.load(open(os.path.join(d, f))), schema)
    count += 1
print(count)
"#;

/// Our JSON encodings validate against our JSON Schemas with Python's `jsonschema`.
#[test]
fn json_encodings_validate_against_the_json_schemas_in_python() {
    use posefix::codec::foxglove::{json, Alignment};
    let ok = Command::new("python3")
        .args(["-c", "import jsonschema"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        eprintln!("skipping: python3 with jsonschema not found (pip install jsonschema)");
        return;
    }
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("foxglove-jsonschema");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut messages = samples();
    messages.push(Message::Alignment(Alignment {
        timestamp: stamp(),
        frame_id: "map".into(),
        status: Alignment::STATUS_CORRECTED,
        detections: 6,
        pairs: 4,
        has_transform: true,
        scale: 1.0,
        cos: 0.5,
        sin: -0.5,
        tx: 0.01,
        ty: 0.02,
        residual_rms: 0.003,
        inliers: 4,
        outliers: 1,
        landmarks: vec![2, -1, 0, 5, -1, 1],
    }));
    messages.push(Message::Alignment(Alignment {
        timestamp: stamp(),
        frame_id: "map".into(),
        status: Alignment::STATUS_LOST,
        detections: 5,
        outliers: 5,
        landmarks: vec![-1; 5],
        ..Alignment::default()
    }));
    messages.push(Message::Alignment(Alignment::default()));
    for (i, m) in messages.iter().enumerate() {
        let name = m.schema_name();
        std::fs::write(
            dir.join(format!("{name}.schema.json")),
            json::schema(name).unwrap(),
        )
        .unwrap();
        std::fs::write(dir.join(format!("{name}.{i}.msg.json")), json::encode(m)).unwrap();
    }
    let out = Command::new("python3")
        .args(["-c", VALIDATE, dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        messages.len().to_string()
    );
}
