//! A tiny synthetic ROS 2 log for process-boundary tests, written with posefix's codec and the
//! mcap crate's writer: a laser at known poses among three cylinders inside a round wall,
//! wheel odometry, ground truth, and the landmark map as an attachment.

use posefix::codec::ros2::{
    self, Header, JointState, LaserScan, Message, Point, PointStamped, Time,
};
use std::collections::BTreeMap;
use std::path::Path;

pub const LANDMARKS_JSON: &str = r#"{"frame_id": "map", "landmarks": [
  {"id": 0, "x": 2.0, "y": 0.5, "diameter": 0.2},
  {"id": 1, "x": 1.0, "y": 2.0, "diameter": 0.2},
  {"id": 2, "x": -1.0, "y": 1.2, "diameter": 0.2}
]}
"#;

const CYLINDERS: [(f64, f64); 3] = [(2.0, 0.5), (1.0, 2.0), (-1.0, 1.2)];
const RADIUS: f64 = 0.1;
const WALL: f64 = 4.0;
const BEAMS: usize = 720;

/// Ranges seen by a laser at (x, y, yaw): the nearest cylinder, else the round wall.
pub fn ray_cast(x: f64, y: f64, yaw: f64) -> Vec<f32> {
    let inc = 2.0 * std::f64::consts::PI / BEAMS as f64;
    (0..BEAMS)
        .map(|i| {
            let a = yaw - std::f64::consts::PI + i as f64 * inc;
            let (ux, uy) = (a.cos(), a.sin());
            let mut best = WALL;
            for (cx, cy) in CYLINDERS {
                let (dx, dy) = (cx - x, cy - y);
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

fn header(stamp: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp).unwrap(),
        frame_id: frame.into(),
    }
}

/// Writes a log with `scans` scans 0.1 s apart: the robot drives straight along +x from
/// (0, 0, 0) at 0.1 m per scan, its wheel odometry 5 % short.
pub fn write_log(path: &Path, scans: usize) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let meta: BTreeMap<String, String> = ros2::ros2_channel_metadata();
    let channel = |w: &mut mcap::Writer<_>, topic: &str, ty: &str| {
        let s = w
            .add_schema(
                ty,
                ros2::SCHEMA_ENCODING,
                ros2::definition(ty).unwrap().as_bytes(),
            )
            .unwrap();
        w.add_channel(s, topic, ros2::MESSAGE_ENCODING, &meta)
            .unwrap()
    };
    let scan_ch = channel(&mut w, "/scan", ros2::LASER_SCAN);
    let joint_ch = channel(&mut w, "/joint_states", ros2::JOINT_STATE);
    let truth_ch = channel(&mut w, "/ground_truth", ros2::POINT_STAMPED);
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "landmarks.json".into(),
        media_type: "application/json".into(),
        data: LANDMARKS_JSON.as_bytes().into(),
    })
    .unwrap();
    let wheel_radius = posefix::lego::WHEEL_RADIUS;
    for i in 0..scans {
        let stamp = 1_000_000_000 + i as u64 * 100_000_000;
        let x = 0.1 * i as f64;
        // odometry 5 % short: the wheels turned as if for 0.095 m per step
        let wheel = 0.095 * i as f64 / wheel_radius;
        let joints = JointState {
            header: header(stamp, ""),
            name: vec!["wheel_left_joint".into(), "wheel_right_joint".into()],
            position: vec![wheel, wheel],
            ..Default::default()
        };
        let inc = 2.0 * std::f64::consts::PI / BEAMS as f64;
        let scan = LaserScan {
            header: header(stamp, "laser"),
            angle_min: -std::f64::consts::PI as f32,
            angle_max: (-std::f64::consts::PI + (BEAMS - 1) as f64 * inc) as f32,
            angle_increment: inc as f32,
            range_min: 0.05,
            range_max: 10.0,
            ranges: ray_cast(x, 0.0, 0.0),
            ..Default::default()
        };
        let truth = PointStamped {
            header: header(stamp, "map"),
            point: Point { x, y: 0.0, z: 0.0 },
        };
        for (ch, data) in [
            (joint_ch, joints.encode()),
            (scan_ch, scan.encode()),
            (truth_ch, truth.encode()),
        ] {
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32 + 1,
                log_time: stamp,
                publish_time: stamp,
            };
            w.write_to_known_channel(&h, &data).unwrap();
        }
    }
    w.finish().unwrap();
}
