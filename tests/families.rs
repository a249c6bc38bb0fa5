//! Message families in and out: the LEGO log written by independent Python writers as ROS 2
//! (wheel odometry, or odometry only in `/tf`), Foxglove JSON, Foxglove protobuf and a mix
//! gives the same corrected poses; a laser mounted off-centre and rotated through a chain of
//! `/tf_static` frames is corrected to the truth; outputs are in the family of the scans (or
//! `--output-family`), JSON outputs validate against their JSON Schemas and protobuf outputs
//! decode by the file's FileDescriptorSet.
//!
//! The Python parts skip when ../shared/lego or the Python packages are missing, unless
//! POSEFIX_REQUIRE_PYTHON is set.

mod support;

use posefix::codec::foxglove::{self as fx, json, proto::ProtoDecoder};
use posefix::codec::ros2::{
    self, Header, LaserScan, Message, Odometry, Pose, PoseWithCovariance,
    PoseWithCovarianceStamped, Quaternion, TfMessage, Time, Transform, TransformStamped, Vector3,
};
use posefix::core::geometry::{pose, yaw, yaw_from_quaternion, Point, Pose2};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use support::{angle_diff, posefix_exits, TempDir};

const FINISHED: &[i32] = &[0, 3];
const START: &str = "1.85,1.897,3.717551306747922";

/// A decoded `/posefix/pose`: stamp, x, y, yaw.
type Stamped = (u64, f64, f64, f64);

struct Out {
    poses: Vec<Stamped>,
    /// topic → (schema name, schema encoding, message encoding) of posefix's channels.
    channels: BTreeMap<String, (String, String, String)>,
    encodings: Vec<String>,
}

/// Reads posefix's outputs of any family.
fn read_out(path: &Path) -> Out {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Out {
        poses: vec![],
        channels: BTreeMap::new(),
        encodings: vec![],
    };
    let mut decoders: BTreeMap<u16, ProtoDecoder> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let c = &m.channel;
        if !out.encodings.contains(&c.message_encoding) {
            out.encodings.push(c.message_encoding.clone());
        }
        if !c.topic.starts_with("/posefix/") && c.topic != "/tf" {
            continue;
        }
        let s = c.schema.as_ref().unwrap();
        out.channels.insert(
            c.topic.clone(),
            (
                s.name.clone(),
                s.encoding.clone(),
                c.message_encoding.clone(),
            ),
        );
        if c.topic != "/posefix/pose" {
            continue;
        }
        let p = match c.message_encoding.as_str() {
            "cdr" => {
                let p = PoseWithCovarianceStamped::decode(&m.data).unwrap();
                let q = p.pose.pose.orientation;
                assert_eq!(p.header.frame_id, "map");
                (
                    p.header.stamp.to_nanos().unwrap(),
                    p.pose.pose.position.x,
                    p.pose.pose.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w),
                )
            }
            enc => {
                let p = if enc == "json" {
                    json::decode_pose_in_frame(&m.data).unwrap()
                } else {
                    let d = decoders
                        .entry(c.id)
                        .or_insert_with(|| ProtoDecoder::new(&s.name, &s.data).unwrap());
                    d.decode_pose_in_frame(&m.data).unwrap()
                };
                assert_eq!(p.frame_id, "map");
                let q = p.pose.orientation;
                (
                    p.timestamp.to_nanos(),
                    p.pose.position.x,
                    p.pose.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w),
                )
            }
        };
        out.poses.push(p);
    }
    out
}

/// Largest position and heading difference between two pose lists of the same stamps.
fn max_diff(a: &[Stamped], b: &[Stamped]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    let mut m = (0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(b) {
        assert_eq!(p.0, q.0, "stamps differ");
        m.0 = m.0.max(((p.1 - q.1).powi(2) + (p.2 - q.2).powi(2)).sqrt());
        m.1 = m.1.max(angle_diff(p.3, q.3).abs());
    }
    m
}

fn python_available(test: &str) -> bool {
    let ok = support::python_imports(
        "mcap, mcap_ros2.writer, foxglove_schemas_protobuf, google.protobuf, jsonschema",
        "POSEFIX_REQUIRE_PYTHON",
        "pip install mcap mcap-ros2-support foxglove-schemas-protobuf jsonschema",
    );
    if !ok {
        eprintln!("{test}: skipped");
    }
    ok
}

/// `../shared/lego` (see `support/shared.rs`); missing, it fails the test when
/// POSEFIX_REQUIRE_SHARED or POSEFIX_REQUIRE_PYTHON is set, else the test skips.
fn lego_dir(test: &str) -> Option<PathBuf> {
    let d = support::shared::lego(test);
    assert!(
        d.is_some() || std::env::var_os("POSEFIX_REQUIRE_PYTHON").is_none(),
        "POSEFIX_REQUIRE_PYTHON is set but {} is missing",
        support::shared::root().join("lego").display()
    );
    d
}

/// Writes the LEGO log in every family with the Python writers.
fn write_families(dir: &Path, lego: &Path) {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/write_families.py"
    );
    let o = Command::new("python3")
        .arg(script)
        .arg(lego)
        .arg(dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "write_families.py failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn run(input: &Path, output: &Path, extra: &[&str]) {
    let mut args: Vec<String> = vec![
        "run".into(),
        input.display().to_string(),
        "-o".into(),
        output.display().to_string(),
        "-q".into(),
    ];
    args.extend(["--min-range".into(), "0.02".into()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    posefix_exits(&args, FINISHED);
}

#[test]
fn the_lego_log_in_every_family_gives_the_same_poses_and_outputs_in_its_family() {
    let test = "families";
    let Some(lego) = lego_dir(test) else { return };
    if !python_available(test) {
        return;
    }
    let dir = TempDir::new("families");
    write_families(dir.path(), &lego);
    // (input, extra flags, expected output message encoding)
    let cases: [(&str, &[&str], &str); 7] = [
        ("ros2", &[], "cdr"),
        ("ros2-tf", &[], "cdr"),
        ("foxglove-json", &["--initial-pose", START], "json"),
        ("foxglove-protobuf", &["--initial-pose", START], "protobuf"),
        ("mixed", &[], "protobuf"),
        (
            "foxglove-json",
            &[
                "--initial-pose",
                START,
                "--output-family",
                "foxglove-protobuf",
            ],
            "protobuf",
        ),
        ("ros2", &["--output-family", "foxglove-json"], "json"),
    ];
    let mut reference: Option<Vec<Stamped>> = None;
    let mut json_output = None;
    let mut proto_output = None;
    for (i, (name, extra, encoding)) in cases.iter().enumerate() {
        let output = dir.join(&format!("{name}-{i}.out.mcap"));
        run(&dir.join(&format!("{name}.mcap")), &output, extra);
        let out = read_out(&output);
        assert_eq!(out.poses.len(), 278, "{name}: a pose per scan");
        for topic in ["/posefix/pose", "/posefix/alignment", "/tf"] {
            let (_, _, enc) = out
                .channels
                .get(topic)
                .unwrap_or_else(|| panic!("{name}: no {topic}"));
            assert_eq!(enc, encoding, "{name} {extra:?}: {topic}");
        }
        if *encoding != "cdr" {
            let (schema, schema_encoding, _) = &out.channels["/posefix/pose"];
            assert_eq!(schema, "foxglove.PoseInFrame");
            assert_eq!(
                schema_encoding,
                if *encoding == "json" {
                    "jsonschema"
                } else {
                    "protobuf"
                }
            );
            assert_eq!(out.channels["/tf"].0, "foxglove.FrameTransform");
            assert_eq!(out.channels["/posefix/alignment"].0, "posefix.Alignment");
        }
        if extra.is_empty() && name.starts_with("ros2") {
            // ROS 2 stays ROS 2: no channel of another encoding is added
            assert_eq!(out.encodings, vec!["cdr".to_string()], "{name}");
        }
        if *name == "foxglove-json" && extra.len() == 2 {
            assert_eq!(out.encodings, vec!["json".to_string()], "JSON stays JSON");
            json_output = Some(output.clone());
        }
        if *name == "foxglove-protobuf" {
            assert_eq!(
                out.encodings,
                vec!["protobuf".to_string()],
                "protobuf stays protobuf"
            );
            proto_output = Some(output.clone());
        }
        match &reference {
            None => reference = Some(out.poses),
            Some(r) => {
                let (dp, dyaw) = max_diff(r, &out.poses);
                eprintln!("{name} {extra:?}: max difference to ros2: {dp:.3e} m, {dyaw:.3e} rad");
                assert!(
                    dp < 1e-6 && dyaw < 1e-6,
                    "{name} {extra:?}: {dp} m, {dyaw} rad from the ROS 2 family"
                );
            }
        }
    }
    validate_with_python(&json_output.unwrap(), &proto_output.unwrap());
}

/// JSON messages against the JSON Schemas in the file, protobuf messages by the file's
/// FileDescriptorSet, with Python's mcap reader, jsonschema and protobuf.
fn validate_with_python(json_file: &Path, proto_file: &Path) {
    const SCRIPT: &str = r#"
import sys, json, jsonschema
from mcap.reader import make_reader
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
counts = {}
for path in sys.argv[1:]:
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if not (channel.topic.startswith("/posefix/") or channel.topic == "/tf"):
                continue
            key = channel.message_encoding + " " + schema.name
            if channel.message_encoding == "json":
                assert schema.encoding == "jsonschema", schema.encoding
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            else:
                assert schema.encoding == "protobuf", schema.encoding
                fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
                pool = descriptor_pool.DescriptorPool()
                for fd in fds.file:
                    pool.Add(fd)
                cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
                m = cls.FromString(message.data)
                assert m.SerializeToString(deterministic=True) is not None
                if schema.name == "foxglove.PoseInFrame":
                    assert m.frame_id == "map", m.frame_id
                if schema.name == "foxglove.FrameTransform":
                    assert (m.parent_frame_id, m.child_frame_id) == ("map", "odom")
            counts[key] = counts.get(key, 0) + 1
print(json.dumps(counts))
"#;
    let o = Command::new("python3")
        .args(["-c", SCRIPT])
        .arg(json_file)
        .arg(proto_file)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "Python validation failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let counts: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // one per scan; PoseInFrame twice, the corrected pose and the odometry alone
    for enc in ["json", "protobuf"] {
        for (schema, per_scan) in [
            ("foxglove.PoseInFrame", 2),
            ("posefix.Alignment", 1),
            ("foxglove.FrameTransform", 1),
        ] {
            assert_eq!(
                counts[format!("{enc} {schema}")],
                278 * per_scan,
                "{enc} {schema}: {counts}"
            );
        }
    }
}

// ------------------------------------------------------------------ a laser on a mount

/// Landmarks of the synthetic field: thin cylinders, centres and radius in metres.
const FIELD: [(f64, f64); 6] = [
    (2.5, 0.5),
    (1.0, 2.5),
    (-1.5, 1.5),
    (-2.0, -1.5),
    (0.5, -2.5),
    (3.0, -1.5),
];
const RADIUS: f64 = 0.02;
const BEAMS: usize = 7200;
/// base_link → mount → laser.
fn base_from_mount() -> Pose2 {
    pose(0.15, 0.05, 0.3)
}
fn mount_from_laser() -> Pose2 {
    pose(0.05, -0.02, 0.4)
}

fn landmarks_json() -> String {
    let items: Vec<String> = FIELD
        .iter()
        .enumerate()
        .map(|(i, (x, y))| {
            format!(
                r#"{{"id": {i}, "x": {x}, "y": {y}, "diameter": {}}}"#,
                2.0 * RADIUS
            )
        })
        .collect();
    format!(
        r#"{{"frame_id": "map", "landmarks": [{}]}}"#,
        items.join(", ")
    )
}

fn beam(i: usize) -> f64 {
    -std::f64::consts::PI + i as f64 * (2.0 * std::f64::consts::PI / BEAMS as f64)
}

/// Ranges from a laser at `map_from_laser`: the nearest cylinder, +inf (no return) elsewhere.
fn ray_cast(map_from_laser: &Pose2) -> Vec<f32> {
    (0..BEAMS)
        .map(|i| {
            let a = yaw(map_from_laser) + f64::from(beam(i) as f32);
            let (ux, uy) = (a.cos(), a.sin());
            let o = map_from_laser.translation.vector;
            let mut best = f64::INFINITY;
            for (cx, cy) in FIELD {
                let (dx, dy) = (cx - o.x, cy - o.y);
                let b = ux * dx + uy * dy;
                let disc = b * b - (dx * dx + dy * dy - RADIUS * RADIUS);
                if disc >= 0.0 {
                    let t = b - disc.sqrt();
                    if t > 0.0 && t < best {
                        best = t;
                    }
                }
            }
            best as f32
        })
        .collect()
}

/// The true base pose at step `i`: a slow arc around the field's middle.
fn truth(i: usize) -> Pose2 {
    let s = i as f64 * 0.02;
    pose(0.3 * s.cos(), 0.3 * s.sin() - 0.2, s + 1.0)
}

/// The odometry: the truth with a drift growing per step (1 cm, 0.2 cm, 0.004 rad).
fn odometry(i: usize) -> Pose2 {
    let k = i as f64;
    pose(0.01 * k, 0.002 * k, 0.004 * k) * truth(i)
}

fn hdr(stamp: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp).unwrap(),
        frame_id: frame.into(),
    }
}

fn ros_pose(p: &Pose2) -> Pose {
    let [x, y, z, w] = posefix::core::geometry::quaternion_from_yaw(yaw(p));
    Pose {
        position: ros2::Point {
            x: p.translation.x,
            y: p.translation.y,
            z: 0.0,
        },
        orientation: Quaternion { x, y, z, w },
    }
}

fn transform(stamp: u64, parent: &str, child: &str, p: &Pose2) -> TransformStamped {
    let q = ros_pose(p).orientation;
    TransformStamped {
        header: hdr(stamp, parent),
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: p.translation.x,
                y: p.translation.y,
                z: 0.0,
            },
            rotation: q,
        },
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Odom {
    Topic,
    Tf,
}

/// A ROS 2 log: scans in frame `/laser` (leading slash on purpose) from the mounted laser,
/// odometry as nav_msgs/Odometry or only as `/tf`, the mount on `/tf_static` (when `mount`).
fn write_mount_log(path: &Path, scans: usize, odom: Odom, mount: bool) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let channel = |w: &mut mcap::Writer<_>, topic: &str, ty: &str| {
        let s = w
            .add_schema(
                ty,
                ros2::SCHEMA_ENCODING,
                ros2::definition(ty).unwrap().as_bytes(),
            )
            .unwrap();
        w.add_channel(
            s,
            topic,
            ros2::MESSAGE_ENCODING,
            &ros2::ros2_channel_metadata_with(topic == "/tf_static"),
        )
        .unwrap()
    };
    let scan_ch = channel(&mut w, "/scan", ros2::LASER_SCAN);
    let odom_ch = match odom {
        Odom::Topic => channel(&mut w, "/odom", ros2::ODOMETRY),
        Odom::Tf => channel(&mut w, "/tf", ros2::TF_MESSAGE),
    };
    let static_ch = channel(&mut w, "/tf_static", ros2::TF_MESSAGE);
    let initial_ch = channel(&mut w, "/initialpose", ros2::POSE_WITH_COVARIANCE_STAMPED);
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "landmarks.json".into(),
        media_type: "application/json".into(),
        data: landmarks_json().into_bytes().into(),
    })
    .unwrap();
    let t0 = 1_000_000_000u64;
    let put = |w: &mut mcap::Writer<_>, ch: u16, seq: u32, stamp: u64, data: Vec<u8>| {
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: stamp,
            publish_time: stamp,
        };
        w.write_to_known_channel(&h, &data).unwrap();
    };
    if mount {
        let tf = TfMessage {
            transforms: vec![
                transform(t0, "/base_link", "mount", &base_from_mount()),
                transform(t0, "mount", "/laser", &mount_from_laser()),
            ],
        };
        put(&mut w, static_ch, 0, t0, tf.encode());
    }
    let initial = PoseWithCovarianceStamped {
        header: hdr(t0, "map"),
        pose: PoseWithCovariance {
            pose: ros_pose(&truth(0)),
            covariance: [0.0; 36],
        },
    };
    put(&mut w, initial_ch, 0, t0, initial.encode());
    let map_from_laser = |i| truth(i) * base_from_mount() * mount_from_laser();
    for i in 0..scans {
        let stamp = t0 + i as u64 * 100_000_000;
        let o = odometry(i);
        let data = match odom {
            Odom::Topic => Odometry {
                header: hdr(stamp, "odom"),
                child_frame_id: "base_link".into(),
                pose: PoseWithCovariance {
                    pose: ros_pose(&o),
                    covariance: [0.0; 36],
                },
                ..Default::default()
            }
            .encode(),
            Odom::Tf => TfMessage {
                transforms: vec![transform(stamp, "/odom", "base_link", &o)],
            }
            .encode(),
        };
        put(&mut w, odom_ch, i as u32, stamp, data);
        let inc = 2.0 * std::f64::consts::PI / BEAMS as f64;
        let scan = LaserScan {
            header: hdr(stamp, "/laser"),
            angle_min: beam(0) as f32,
            angle_max: beam(BEAMS - 1) as f32,
            angle_increment: inc as f32,
            range_min: 0.05,
            range_max: 20.0,
            ranges: ray_cast(&map_from_laser(i)),
            ..Default::default()
        };
        put(&mut w, scan_ch, i as u32, stamp, scan.encode());
    }
    w.finish().unwrap();
}

/// The largest error of the detector's centre estimates over the log, with the true laser
/// poses: the bound of what any pose fit from these detections can reach.
fn detection_error(scans: usize, offset: f64) -> f64 {
    let params = posefix::core::detect::DetectParams {
        depth_jump: 0.1,
        cylinder_offset: offset,
        min_range: 0.05,
        wrap: false,
        edge_beams: false,
        series_sin_cos: false,
    };
    let inc = (2.0 * std::f64::consts::PI / BEAMS as f64) as f32;
    let beams = posefix::core::detect::BeamGeometry {
        angle_min: f64::from(beam(0) as f32),
        angle_increment: f64::from(inc),
        range_min: 0.05,
        range_max: 20.0,
    };
    let mut worst = 0.0f64;
    for i in 0..scans {
        let map_from_laser = truth(i) * base_from_mount() * mount_from_laser();
        for c in posefix::core::detect::detect(&ray_cast(&map_from_laser), &beams, &params) {
            let p = map_from_laser * c.cyl_laser;
            let nearest = FIELD
                .iter()
                .map(|(x, y)| (p - Point::new(*x, *y)).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(nearest);
        }
    }
    worst
}

/// Corrected poses of a run: (x, y, yaw) per scan.
fn corrected(output: &Path) -> Vec<Stamped> {
    read_out(output).poses
}

#[test]
fn a_laser_on_a_chain_of_static_frames_is_corrected_to_the_truth_with_odometry_or_tf() {
    let dir = TempDir::new("mount");
    let scans = 60;
    // the mean depth over a thin cylinder's front is about r·π/4 behind its front point
    let offset = RADIUS * std::f64::consts::FRAC_PI_4;
    let offset_flag = format!("{offset}");
    let eps = detection_error(scans, offset);
    eprintln!(
        "largest centre error of the detector with the true poses: {:.3} mm",
        eps * 1e3
    );
    // thin (r = 2 cm) noise-free cylinders: the detector's centre estimates are within ~0.1·r
    assert!(
        eps < 2.5e-3,
        "the synthetic field should detect to < 2.5 mm, got {eps}"
    );
    for odom in [Odom::Topic, Odom::Tf] {
        let (input, output) = (dir.join("mount.mcap"), dir.join("mount.out.mcap"));
        write_mount_log(&input, scans, odom, true);
        posefix_exits(
            &[
                "run",
                "--method",
                "lecture",
                input.to_str().unwrap(),
                "-o",
                output.to_str().unwrap(),
                "-q",
                "--cylinder-offset",
                &offset_flag,
            ],
            &[0],
        );
        let poses = corrected(&output);
        assert_eq!(poses.len(), scans);
        let mut worst = (0.0f64, 0.0f64);
        for (i, p) in poses.iter().enumerate() {
            let t = truth(i);
            worst.0 = worst
                .0
                .max(((p.1 - t.translation.x).powi(2) + (p.2 - t.translation.y).powi(2)).sqrt());
            worst.1 = worst.1.max(angle_diff(p.3, yaw(&t)).abs());
        }
        let which = if odom == Odom::Topic {
            "Odometry"
        } else {
            "/tf"
        };
        eprintln!(
            "mounted laser, odometry from {which}: largest error {:.3} mm, {:.3e} rad",
            worst.0 * 1e3,
            worst.1
        );
        // the base's error: the detections' error plus their heading error over the lever arm
        // (the base is < 0.4 m from the laser, the landmarks > 1 m away): at most 2·eps
        assert!(
            worst.0 < 2.0 * eps + 1e-6,
            "{which}: {} m (detector bound {eps})",
            worst.0
        );
        assert!(worst.1 < 2.0 * eps, "{which}: {} rad", worst.1);
        // the odometry alone is far off: the correction did the work
        let drift =
            (odometry(scans - 1).translation.vector - truth(scans - 1).translation.vector).norm();
        assert!(drift > 0.3, "{drift}");
    }
    // control: without /tf_static the laser is taken to sit at the base, and the poses are off
    let (input, output) = (dir.join("nomount.mcap"), dir.join("nomount.out.mcap"));
    write_mount_log(&input, scans, Odom::Topic, false);
    posefix_exits(
        &[
            "run",
            input.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
            "-q",
            "--cylinder-offset",
            &offset_flag,
        ],
        FINISHED,
    );
    let poses = corrected(&output);
    let err = poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            ((p.1 - truth(i).translation.x).powi(2) + (p.2 - truth(i).translation.y).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    assert!(
        err > 0.05,
        "without the mount the poses should be off, largest error {err}"
    );
}

#[test]
fn a_foxglove_scan_pose_is_its_origin_in_its_frame() {
    // a foxglove.LaserScan in frame base_link with `pose` = the laser's mount: no TF needed
    let dir = TempDir::new("fox-pose");
    let scans = 30;
    let offset = RADIUS * std::f64::consts::FRAC_PI_4;
    let eps = detection_error(scans, offset);
    let input = dir.join("fox.mcap");
    let file = std::fs::File::create(&input).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let channel = |w: &mut mcap::Writer<_>, topic: &str, name: &str| {
        let s = w
            .add_schema(
                name,
                fx::JSON_SCHEMA_ENCODING,
                json::schema(name).unwrap().as_bytes(),
            )
            .unwrap();
        w.add_channel(s, topic, fx::JSON_MESSAGE_ENCODING, &BTreeMap::new())
            .unwrap()
    };
    let scan_ch = channel(&mut w, "/scan", fx::LASER_SCAN);
    let odom_ch = channel(&mut w, "/odom", fx::POSE_IN_FRAME);
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "landmarks.json".into(),
        media_type: "application/json".into(),
        data: landmarks_json().into_bytes().into(),
    })
    .unwrap();
    let base_from_laser = base_from_mount() * mount_from_laser();
    let fox_pose = |p: &Pose2| fx::Pose {
        position: fx::Vector3 {
            x: p.translation.x,
            y: p.translation.y,
            z: 0.0,
        },
        orientation: fx::Quaternion::from_yaw(yaw(p)),
    };
    for i in 0..scans {
        let stamp = 1_000_000_000 + i as u64 * 100_000_000;
        let ts = fx::Timestamp::from_nanos(stamp);
        let odom = fx::PoseInFrame {
            timestamp: ts,
            frame_id: "/odom".into(),
            pose: fox_pose(&odometry(i)),
        };
        let scan = fx::LaserScan {
            timestamp: ts,
            frame_id: "base_link".into(),
            pose: fox_pose(&base_from_laser),
            start_angle: f64::from(beam(0) as f32),
            end_angle: f64::from(beam(0) as f32)
                + (BEAMS - 1) as f64
                    * f64::from((2.0 * std::f64::consts::PI / BEAMS as f64) as f32),
            ranges: ray_cast(&(truth(i) * base_from_laser))
                .iter()
                .map(|&r| f64::from(r))
                .collect(),
            intensities: vec![],
        };
        for (ch, data) in [
            (odom_ch, json::encode_pose_in_frame(&odom)),
            (scan_ch, json::encode_laser_scan(&scan)),
        ] {
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: stamp,
                publish_time: stamp,
            };
            w.write_to_known_channel(&h, &data).unwrap();
        }
    }
    w.finish().unwrap();
    let output = dir.join("fox.out.mcap");
    let t0 = truth(0);
    let initial = format!("{},{},{}", t0.translation.x, t0.translation.y, yaw(&t0));
    posefix_exits(
        &[
            "run",
            "--method",
            "lecture",
            input.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
            "-q",
            "--min-range",
            "0.05",
            "--cylinder-offset",
            &format!("{offset}"),
            "--initial-pose",
            &initial,
        ],
        &[0],
    );
    let out = read_out(&output);
    assert_eq!(out.encodings, vec!["json".to_string()]);
    assert_eq!(out.poses.len(), scans);
    for (i, p) in out.poses.iter().enumerate() {
        let t = truth(i);
        let e = ((p.1 - t.translation.x).powi(2) + (p.2 - t.translation.y).powi(2)).sqrt();
        assert!(
            e < 2.0 * eps + 1e-6,
            "scan {i}: {e} m (detector bound {eps})"
        );
    }
}

/// `posefix simulate --family` writes the same log in each family: scans as foxglove.LaserScan,
/// odometry, ground truth and initial pose as foxglove.PoseInFrame; posefix corrects each to
/// the same poses, starts from the same initial pose, and measures the same truth error.
#[test]
fn a_simulated_log_in_every_family_gives_the_same_correction() {
    let dir = TempDir::new("sim-families");
    let summary = |family: &str| -> (serde_json::Value, Out) {
        let (log, out, json) = (
            dir.join(&format!("sim-{family}.mcap")),
            dir.join(&format!("out-{family}.mcap")),
            dir.join(&format!("out-{family}.json")),
        );
        let sim = ["simulate", "-o", log.to_str().unwrap(), "--scans", "300"];
        posefix_exits(
            &[&sim[..], &["--seed", "4", "--family", family]].concat(),
            &[0],
        );
        let (o, j) = (out.to_str().unwrap(), json.to_str().unwrap());
        posefix_exits(
            &["run", log.to_str().unwrap(), "-o", o, "-q", "--summary", j],
            &[0],
        );
        let read = std::fs::read_to_string(&json).unwrap();
        (serde_json::from_str(&read).unwrap(), read_out(&out))
    };
    let (ros, ros_out) = summary("ros2");
    assert!(ros["scans_corrected"].as_u64().unwrap() >= 290, "{ros}");
    for (family, encoding) in [("foxglove-json", "json"), ("foxglove-protobuf", "protobuf")] {
        let (fox, fox_out) = summary(family);
        for key in ["scans", "scans_corrected", "pairs_histogram"] {
            assert_eq!(fox[key], ros[key], "{family}: {key}");
        }
        // the same values, but the beam angles come from start and end angle in f64
        let (dx, dyaw) = max_diff(&fox_out.poses, &ros_out.poses);
        assert!(
            dx < 1e-6 && dyaw < 1e-6,
            "{family}: poses differ by {dx} m, {dyaw} rad"
        );
        for key in ["error_corrected", "error_odometry"] {
            let (f, r) = (&fox[key], &ros[key]);
            assert_eq!(f["matched"], r["matched"], "{family}: {key}");
            assert_eq!(r["matched"].as_u64(), Some(300), "{key}");
            let (f, r) = (f["mean"].as_f64().unwrap(), r["mean"].as_f64().unwrap());
            assert!(
                (f - r).abs() < 1e-6,
                "{family}: truth error of {key}, {f} against {r}"
            );
        }
        assert_eq!(fox_out.encodings, vec![encoding.to_string()], "{family}");
        let (schema, ..) = &fox_out.channels["/posefix/pose"];
        assert_eq!(schema, fx::POSE_IN_FRAME);
    }
}

/// A Foxglove ground truth in another frame than the map is not taken for one: the run says so
/// once, naming the topic and the frame, and measures no truth error.
#[test]
fn a_foxglove_truth_outside_the_map_frame_is_named_not_used() {
    let dir = TempDir::new("sim-truth-frame");
    let (sim, log, out) = (
        dir.join("sim.mcap"),
        dir.join("odom-truth.mcap"),
        dir.join("out.mcap"),
    );
    let args = ["simulate", "-o", sim.to_str().unwrap(), "--scans", "50"];
    posefix_exits(&[&args[..], &["--family", "foxglove-json"]].concat(), &[0]);
    // the same log, its truth said to be in `odom`
    let bytes = std::fs::read(&sim).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(&log).unwrap());
    let mut w = mcap::WriteOptions::new().profile("").create(file).unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let mut m = m.unwrap();
        if m.channel.topic == "/ground_truth" {
            let text = String::from_utf8(m.data.to_vec()).unwrap();
            assert!(text.contains(r#""frame_id":"map""#), "{text}");
            let moved = text.replace(r#""frame_id":"map""#, r#""frame_id":"odom""#);
            m.data = moved.into_bytes().into();
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
    let json = dir.join("out.json");
    let (l, o, j) = (
        log.to_str().unwrap(),
        out.to_str().unwrap(),
        json.to_str().unwrap(),
    );
    let landmarks = dir.join("landmarks.json");
    std::fs::write(&landmarks, attachment(&bytes, "landmarks.json")).unwrap();
    let run = ["run", l, "-o", o, "-q", "--summary", j, "--landmarks"];
    posefix_exits(&[&run[..], &[landmarks.to_str().unwrap()]].concat(), &[3]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let warnings: Vec<&str> = s["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let named: Vec<_> = warnings
        .iter()
        .filter(|w| w.contains("/ground_truth"))
        .collect();
    assert_eq!(named.len(), 1, "{warnings:?}");
    assert!(
        named[0].contains("frame `odom`") && named[0].contains("`map`"),
        "{}",
        named[0]
    );
    assert!(s["error_corrected"].is_null(), "{s}");
    assert!(s["scans_corrected"].as_u64().unwrap() > 40, "{s}");
}

/// The data of the attachment `name` of an MCAP file.
fn attachment(bytes: &[u8], name: &str) -> Vec<u8> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let index = summary
        .attachment_indexes
        .iter()
        .find(|a| a.name == name)
        .unwrap();
    mcap::read::attachment(bytes, index)
        .unwrap()
        .data
        .into_owned()
}
