//! The LEGO log as a ROS 2 MCAP: the records of [`super::lego`] become ROS 2 messages on four
//! topics, written the way rosbag2 writes a file, so that the rest of posefix (and any ROS 2
//! tool) can read it.
//!
//! ```text
//! /initialpose   geometry_msgs/msg/PoseWithCovarianceStamped  map    START_POSE, once, latched
//! /joint_states  sensor_msgs/msg/JointState                   ""     wheel angles, rad
//! /scan          sensor_msgs/msg/LaserScan                    laser  660 ranges, m
//! /ground_truth  geometry_msgs/msg/PointStamped               map    tracker position, m
//! landmarks.json (attachment, application/json)                      the landmark map
//! ```
//!
//! [`lego_messages`] is pure and builds every message; [`import_lego`] only reads the folder
//! and writes the file.

use std::borrow::Cow;
use std::f64::consts::PI;
use std::path::Path;

use super::lego::{self, LegoError, LegoLog};
use crate::codec::ros2::{
    self, Header, JointState, LaserScan, Message, Point, PointStamped, Pose, PoseWithCovariance,
    PoseWithCovarianceStamped, Quaternion, Time,
};
use crate::core::geometry::quaternion_from_yaw;
use crate::io::sink::{Sink, SinkError};

/// Why the LEGO log could not be imported: the folder, a stamp, or the output.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    Lego(#[from] LegoError),
    /// A record whose stamp `builtin_interfaces/msg/Time` cannot hold.
    #[error(
        "{file}: record {record} at {t_ms} ms with epoch {epoch_ns} ns gives a stamp outside the \
         range of builtin_interfaces/msg/Time (1970-01-01 to 2038-01-19)"
    )]
    Stamp {
        file: &'static str,
        /// 1-based.
        record: usize,
        t_ms: i64,
        epoch_ns: u64,
    },
    #[error("no embedded definition of {type_name}")]
    NoDefinition { type_name: &'static str },
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// The output could not be completed.
    #[error("cannot write {}", path.display())]
    Finish {
        path: std::path::PathBuf,
        #[source]
        source: SinkError,
    },
}

type Result<T, E = ImportError> = std::result::Result<T, E>;

/// How the records of the three logs get their stamps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sync {
    /// Motor record `i` and reference record `i` get scan `i`'s stamp: the lecture pairs the
    /// files by index, and this makes each step's three messages share one time.
    #[default]
    Index,
    /// Every record keeps its own time from its file.
    Timestamps,
}

impl crate::config::Choice for Sync {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Sync::Index,
            "index",
            "Motor record `i` and reference record `i` get scan `i`'s stamp: the lecture pairs the files by index, and this makes each step's three messages share one time",
        ),
        (
            Sync::Timestamps,
            "timestamps",
            "Every record keeps its own time from its file",
        ),
    ];
}

/// Options of the LEGO import.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImportOptions {
    pub sync: Sync,
    /// Added to every stamp, ns. With the default 0 the stamps are the files' milliseconds
    /// after the Unix epoch (the log then "starts" in January 1970).
    pub epoch_ns: u64,
}

/// What [`import_lego`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImportReport {
    pub scans: usize,
    pub joint_states: usize,
    pub ground_truth: usize,
    /// Every message written, the initial pose included.
    pub messages: u64,
}

/// One output channel: topic, ROS 2 type, and whether its QoS is transient_local (latched).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic {
    pub topic: &'static str,
    pub type_name: &'static str,
    pub transient_local: bool,
}

/// `/initialpose`: the lecture's start pose, once, latched (as RViz publishes it).
pub const INITIAL_POSE: Topic = Topic {
    topic: "/initialpose",
    type_name: ros2::POSE_WITH_COVARIANCE_STAMPED,
    transient_local: true,
};
/// `/joint_states`: the wheels' absolute angles.
pub const JOINT_STATES: Topic = Topic {
    topic: "/joint_states",
    type_name: ros2::JOINT_STATE,
    transient_local: false,
};
/// `/scan`: the laser scans.
pub const SCAN: Topic = Topic {
    topic: "/scan",
    type_name: ros2::LASER_SCAN,
    transient_local: false,
};
/// `/ground_truth`: the external tracker's positions.
pub const GROUND_TRUTH: Topic = Topic {
    topic: "/ground_truth",
    type_name: ros2::POINT_STAMPED,
    transient_local: false,
};

/// The output channels, in channel-id order. This is also the order of messages with equal log
/// times: the initial pose first, then a step's wheel reading, its scan, its ground truth.
pub const TOPICS: [Topic; 4] = [INITIAL_POSE, JOINT_STATES, SCAN, GROUND_TRUTH];

/// Frame of `/scan`.
pub const LASER_FRAME: &str = "laser";
/// Frame of `/ground_truth` and `/initialpose`.
pub const MAP_FRAME: &str = "map";
/// Joint names of `/joint_states`, left wheel first.
pub const WHEEL_JOINTS: [&str; 2] = ["wheel_left_joint", "wheel_right_joint"];

/// `range_min` of `/scan`, m: the lecture's validity threshold (readings of 20 mm or less are
/// invalid). The invalid readings in the log are 15 mm and are kept as they are, so they fall
/// below `range_min` and ROS consumers drop them.
pub const RANGE_MIN: f32 = 0.02;

/// `range_max` of `/scan`, m. The log does not say what the scanner's maximum is; its largest
/// reading is 2483 mm (`robot4_scan.txt`), so 5 m is taken as a sensible sensor maximum above
/// every reading (no valid reading is dropped by it).
pub const RANGE_MAX: f32 = 5.0;

/// Name of the landmark-map attachment.
pub const LANDMARKS_ATTACHMENT: &str = "landmarks.json";
/// Media type of the landmark-map attachment.
pub const LANDMARKS_MEDIA_TYPE: &str = "application/json";

/// One message to write: its topic (one of [`TOPICS`]), its per-channel sequence number
/// (starting at 1), its log time (= publish time = header stamp), ns, and its CDR payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutMessage {
    pub topic: &'static str,
    pub sequence: u32,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// `epoch_ns + t_ms * 1_000_000`, or `None` if that is before the epoch or after `u64::MAX` ns.
pub fn stamp_ns(epoch_ns: u64, t_ms: i64) -> Option<u64> {
    u64::try_from(i128::from(epoch_ns) + i128::from(t_ms) * 1_000_000).ok()
}

/// The stamps of the step records: `(motor, scan, reference)` for each, ns, as the sync mode
/// says. Out-of-range stamps are clamped (see [`check_stamps`]).
struct Stamps {
    motors: Vec<u64>,
    scans: Vec<u64>,
    reference: Vec<u64>,
}

fn clamped_stamp(epoch_ns: u64, t_ms: i64) -> u64 {
    stamp_ns(epoch_ns, t_ms).unwrap_or(if t_ms < 0 { 0 } else { u64::MAX })
}

fn stamps(log: &LegoLog, options: &ImportOptions) -> Stamps {
    let own = |t_ms: i64| clamped_stamp(options.epoch_ns, t_ms);
    let scans: Vec<u64> = log.scans.iter().map(|s| own(s.t_ms)).collect();
    // In index mode record i takes scan i's stamp; a record without a scan (never the case for
    // a log from `LegoLog::read_dir`, whose counts are equal) keeps its own.
    let paired = |i: usize, t_ms: i64| match options.sync {
        Sync::Index => scans.get(i).copied().unwrap_or_else(|| own(t_ms)),
        Sync::Timestamps => own(t_ms),
    };
    Stamps {
        motors: log
            .motors
            .iter()
            .enumerate()
            .map(|(i, m)| paired(i, m.t_ms))
            .collect(),
        reference: log
            .reference
            .iter()
            .enumerate()
            .map(|(i, r)| paired(i, r.t_ms))
            .collect(),
        scans,
    }
}

/// The earliest stamp of any message built from the log's records (ns), `None` for a log
/// without records. The initial pose and the landmark attachment get this time.
pub fn earliest_stamp(log: &LegoLog, options: &ImportOptions) -> Option<u64> {
    let s = stamps(log, options);
    s.motors
        .iter()
        .chain(&s.scans)
        .chain(&s.reference)
        .copied()
        .min()
}

/// Checks that every stamp the log gives is representable: not before the Unix epoch, and with
/// seconds that fit the `int32` of `builtin_interfaces/msg/Time` (until 2038-01-19).
/// [`lego_messages`] clamps such stamps; [`import_lego`] refuses them with this error.
pub fn check_stamps(log: &LegoLog, options: &ImportOptions) -> Result<()> {
    let files = [
        (
            "robot4_motors.txt",
            log.motors.iter().map(|m| m.t_ms).collect::<Vec<_>>(),
        ),
        (
            "robot4_scan.txt",
            log.scans.iter().map(|s| s.t_ms).collect(),
        ),
        (
            "robot4_reference.txt",
            log.reference.iter().map(|r| r.t_ms).collect(),
        ),
    ];
    for (file, times) in files {
        for (i, &t_ms) in times.iter().enumerate() {
            let ok = stamp_ns(options.epoch_ns, t_ms).and_then(Time::from_nanos);
            if ok.is_none() {
                return Err(ImportError::Stamp {
                    file,
                    record: i + 1,
                    t_ms,
                    epoch_ns: options.epoch_ns,
                });
            }
        }
    }
    Ok(())
}

fn header(stamp_ns: u64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns).unwrap_or(Time {
            sec: i32::MAX,
            nanosec: 999_999_999,
        }),
        frame_id: frame_id.to_string(),
    }
}

/// The `/scan` message of one scan record (ranges mm → m, as `f32`; invalid readings kept).
pub fn laser_scan(scan: &lego::ScanRecord, stamp_ns: u64) -> LaserScan {
    let increment = lego::BEAM_ANGLE_INCREMENT;
    LaserScan {
        header: header(stamp_ns, LASER_FRAME),
        angle_min: lego::ANGLE_MIN as f32,
        angle_max: (lego::ANGLE_MIN + (lego::BEAM_COUNT - 1) as f64 * increment) as f32,
        angle_increment: increment as f32,
        time_increment: 0.0,
        scan_time: 0.0,
        range_min: RANGE_MIN,
        range_max: RANGE_MAX,
        ranges: scan
            .ranges_mm
            .iter()
            .map(|&mm| (f64::from(mm) * 0.001) as f32)
            .collect(),
        intensities: Vec::new(),
    }
}

/// The `/joint_states` message of one motor record (encoder degrees → rad).
pub fn joint_state(motor: &lego::MotorRecord, stamp_ns: u64) -> JointState {
    let rad = |deg: i64| deg as f64 * PI / 180.0;
    JointState {
        header: header(stamp_ns, ""),
        name: WHEEL_JOINTS.iter().map(|s| s.to_string()).collect(),
        position: vec![rad(motor.left), rad(motor.right)],
        velocity: Vec::new(),
        effort: Vec::new(),
    }
}

/// The `/ground_truth` message of one reference record (mm → m, z = 0).
pub fn ground_truth(reference: &lego::ReferenceRecord, stamp_ns: u64) -> PointStamped {
    PointStamped {
        header: header(stamp_ns, MAP_FRAME),
        point: Point {
            x: reference.x_mm / 1000.0,
            y: reference.y_mm / 1000.0,
            z: 0.0,
        },
    }
}

/// The `/initialpose` message: the lecture's [`lego::START_POSE`] (the scanner's pose), zero
/// covariance.
pub fn initial_pose(stamp_ns: u64) -> PoseWithCovarianceStamped {
    let (x, y, yaw) = lego::START_POSE;
    let [qx, qy, qz, qw] = quaternion_from_yaw(yaw);
    PoseWithCovarianceStamped {
        header: header(stamp_ns, MAP_FRAME),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point { x, y, z: 0.0 },
                orientation: Quaternion {
                    x: qx,
                    y: qy,
                    z: qz,
                    w: qw,
                },
            },
            covariance: [0.0; 36],
        },
    }
}

/// Every message of the import, in log-time order, with per-channel sequence numbers from 1.
///
/// Stamps are `epoch_ns + t_ms * 1_000_000` (see [`Sync`] for which record's `t_ms`); each
/// message's header stamp equals its log time. Messages with equal log times are in the order
/// of [`TOPICS`] (initial pose, joint state, scan, ground truth), and within one topic in record
/// order (the sort is stable). The initial pose is one message at [`earliest_stamp`], so it
/// precedes the first wheel reading; a log without records gives no messages.
///
/// Stamps outside `builtin_interfaces/msg/Time`'s range are clamped here; [`check_stamps`]
/// finds them first.
pub fn lego_messages(log: &LegoLog, options: &ImportOptions) -> Vec<OutMessage> {
    let s = stamps(log, options);
    let Some(start) = s
        .motors
        .iter()
        .chain(&s.scans)
        .chain(&s.reference)
        .copied()
        .min()
    else {
        return Vec::new();
    };
    // (log time, rank in TOPICS, topic, payload), sorted stably by (time, rank).
    let mut out: Vec<(u64, usize, &'static str, Vec<u8>)> =
        Vec::with_capacity(1 + log.motors.len() + log.scans.len() + log.reference.len());
    out.push((start, 0, INITIAL_POSE.topic, initial_pose(start).encode()));
    for (m, &t) in log.motors.iter().zip(&s.motors) {
        out.push((t, 1, JOINT_STATES.topic, joint_state(m, t).encode()));
    }
    for (scan, &t) in log.scans.iter().zip(&s.scans) {
        out.push((t, 2, SCAN.topic, laser_scan(scan, t).encode()));
    }
    for (r, &t) in log.reference.iter().zip(&s.reference) {
        out.push((t, 3, GROUND_TRUTH.topic, ground_truth(r, t).encode()));
    }
    out.sort_by_key(|&(t, rank, ..)| (t, rank));
    let mut sequences = [0u32; TOPICS.len()];
    out.into_iter()
        .map(|(log_time, rank, topic, data)| {
            sequences[rank] += 1;
            OutMessage {
                topic,
                sequence: sequences[rank],
                log_time,
                data,
            }
        })
        .collect()
}

/// Reads the lecture's log folder `dir` and writes it to `output` as a ROS 2 MCAP (profile
/// `ros2`, one schema per type with the full `ros2msg` definition, `cdr` channels with
/// rosbag2's `offered_qos_profiles`, the landmark map attached as `landmarks.json`). The file
/// appears at `output` only once complete.
pub fn import_lego(dir: &Path, output: &Path, options: &ImportOptions) -> Result<ImportReport> {
    let log = LegoLog::read_dir(dir)?;
    check_stamps(&log, options)?;
    let messages = lego_messages(&log, options);
    let start = earliest_stamp(&log, options).unwrap_or(options.epoch_ns);

    let mut sink = Sink::create(output, "ros2")?;
    let mut channel_ids = [0u16; TOPICS.len()];
    for (id, topic) in channel_ids.iter_mut().zip(TOPICS) {
        let definition = ros2::definition(topic.type_name).ok_or(ImportError::NoDefinition {
            type_name: topic.type_name,
        })?;
        let schema = sink.add_schema(
            topic.type_name,
            ros2::SCHEMA_ENCODING,
            definition.as_bytes(),
        )?;
        *id = sink.add_channel(
            schema,
            topic.topic,
            ros2::MESSAGE_ENCODING,
            &ros2::ros2_channel_metadata_with(topic.transient_local),
        )?;
    }
    let landmarks = crate::landmarks::to_json(&log.landmarks);
    sink.attach(&mcap::Attachment {
        log_time: start,
        create_time: start,
        name: LANDMARKS_ATTACHMENT.to_string(),
        media_type: LANDMARKS_MEDIA_TYPE.to_string(),
        data: Cow::Borrowed(landmarks.as_bytes()),
    })?;
    for m in &messages {
        let rank = TOPICS
            .iter()
            .position(|t| t.topic == m.topic)
            .expect("lego_messages uses the topics of TOPICS");
        sink.write(
            &mcap::records::MessageHeader {
                channel_id: channel_ids[rank],
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.log_time,
            },
            &m.data,
        )?;
    }
    let written = sink.finish().map_err(|source| ImportError::Finish {
        path: output.to_path_buf(),
        source,
    })?;
    Ok(ImportReport {
        scans: log.scans.len(),
        joint_states: log.motors.len(),
        ground_truth: log.reference.len(),
        messages: written.messages,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::lego::{MotorRecord, ReferenceRecord, ScanRecord};
    use crate::landmarks::{Landmark, LandmarkMap};

    /// Two steps; the motor record of each step is older than its scan, the reference younger.
    fn tiny() -> LegoLog {
        LegoLog {
            motors: vec![
                MotorRecord {
                    t_ms: 204,
                    left: 180,
                    right: -90,
                },
                MotorRecord {
                    t_ms: 524,
                    left: 360,
                    right: 0,
                },
            ],
            scans: vec![
                ScanRecord {
                    t_ms: 315,
                    ranges_mm: vec![189, 15, 2483],
                },
                ScanRecord {
                    t_ms: 600,
                    ranges_mm: vec![1000, 20, 21],
                },
            ],
            reference: vec![
                ReferenceRecord {
                    t_ms: 378,
                    x_mm: 1850.0,
                    y_mm: 1897.0,
                },
                ReferenceRecord {
                    t_ms: 610,
                    x_mm: 1853.5,
                    y_mm: -12.0,
                },
            ],
            landmarks: LandmarkMap {
                frame_id: "map".into(),
                landmarks: vec![Landmark {
                    id: 0,
                    x: 1.291,
                    y: 1.881,
                    diameter: 0.055,
                }],
            },
        }
    }

    fn summary(msgs: &[OutMessage]) -> Vec<(&'static str, u32, u64)> {
        msgs.iter()
            .map(|m| (m.topic, m.sequence, m.log_time))
            .collect()
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn index_sync_stamps_and_order() {
        let msgs = lego_messages(&tiny(), &ImportOptions::default());
        assert_eq!(
            summary(&msgs),
            vec![
                ("/initialpose", 1, 315 * MS),
                ("/joint_states", 1, 315 * MS),
                ("/scan", 1, 315 * MS),
                ("/ground_truth", 1, 315 * MS),
                ("/joint_states", 2, 600 * MS),
                ("/scan", 2, 600 * MS),
                ("/ground_truth", 2, 600 * MS),
            ]
        );
        // Header stamps equal the log times.
        let js = JointState::decode(&msgs[4].data).unwrap();
        assert_eq!(js.header.stamp.to_nanos(), Some(600 * MS));
        let gt = PointStamped::decode(&msgs[6].data).unwrap();
        assert_eq!(gt.header.stamp.to_nanos(), Some(600 * MS));
    }

    #[test]
    fn timestamp_sync_keeps_own_times_with_epoch() {
        let epoch = 1_700_000_000_000_000_000;
        let options = ImportOptions {
            sync: Sync::Timestamps,
            epoch_ns: epoch,
        };
        let msgs = lego_messages(&tiny(), &options);
        assert_eq!(
            summary(&msgs),
            vec![
                ("/initialpose", 1, epoch + 204 * MS),
                ("/joint_states", 1, epoch + 204 * MS),
                ("/scan", 1, epoch + 315 * MS),
                ("/ground_truth", 1, epoch + 378 * MS),
                ("/joint_states", 2, epoch + 524 * MS),
                ("/scan", 2, epoch + 600 * MS),
                ("/ground_truth", 2, epoch + 610 * MS),
            ]
        );
        for m in &msgs {
            let stamp = match m.topic {
                "/initialpose" => PoseWithCovarianceStamped::decode(&m.data).unwrap().header,
                "/joint_states" => JointState::decode(&m.data).unwrap().header,
                "/scan" => LaserScan::decode(&m.data).unwrap().header,
                "/ground_truth" => PointStamped::decode(&m.data).unwrap().header,
                t => panic!("unexpected topic {t}"),
            }
            .stamp;
            assert_eq!(stamp.to_nanos(), Some(m.log_time), "{}", m.topic);
        }
        assert_eq!(earliest_stamp(&tiny(), &options), Some(epoch + 204 * MS));
    }

    #[test]
    fn equal_times_across_steps_stay_in_record_order() {
        let mut log = tiny();
        for m in &mut log.motors {
            m.t_ms = 100;
        }
        let msgs = lego_messages(
            &log,
            &ImportOptions {
                sync: Sync::Timestamps,
                epoch_ns: 0,
            },
        );
        let js: Vec<_> = msgs
            .iter()
            .filter(|m| m.topic == "/joint_states")
            .map(|m| JointState::decode(&m.data).unwrap().position[0])
            .collect();
        assert_eq!(js, vec![PI, 2.0 * PI]);
        assert_eq!(msgs[0].topic, "/initialpose");
        assert_eq!(msgs[0].log_time, 100 * MS);
    }

    #[test]
    fn scan_conversion() {
        let msgs = lego_messages(&tiny(), &ImportOptions::default());
        let scan = LaserScan::decode(&msgs[2].data).unwrap();
        assert_eq!(scan.header.frame_id, "laser");
        assert_eq!(scan.ranges, vec![0.189f32, 0.015, 2.483]);
        assert!(scan.ranges[1] < scan.range_min);
        assert!(scan.ranges.iter().all(|&r| r <= scan.range_max));
        assert_eq!(scan.range_min, 0.02);
        assert_eq!(scan.range_max, RANGE_MAX);
        assert_eq!(scan.angle_min, lego::ANGLE_MIN as f32);
        assert_eq!(scan.angle_increment, lego::BEAM_ANGLE_INCREMENT as f32);
        let max = lego::ANGLE_MIN + 659.0 * lego::BEAM_ANGLE_INCREMENT;
        assert_eq!(scan.angle_max, max as f32);
        assert!((f64::from(scan.angle_max) - lego::beam_angle(659)).abs() < 1e-6);
        assert_eq!((scan.time_increment, scan.scan_time), (0.0, 0.0));
        assert!(scan.intensities.is_empty());
        let scan2 = LaserScan::decode(&msgs[5].data).unwrap();
        assert_eq!(scan2.ranges, vec![1.0f32, 0.02, 0.021]);
    }

    #[test]
    fn joint_state_and_ground_truth_conversion() {
        let msgs = lego_messages(&tiny(), &ImportOptions::default());
        let js = JointState::decode(&msgs[1].data).unwrap();
        assert_eq!(js.name, vec!["wheel_left_joint", "wheel_right_joint"]);
        assert_eq!(js.position, vec![PI, -PI / 2.0]);
        assert!(js.velocity.is_empty() && js.effort.is_empty());
        assert_eq!(js.header.frame_id, "");
        let gt = PointStamped::decode(&msgs[6].data).unwrap();
        assert_eq!(gt.header.frame_id, "map");
        assert_eq!(
            gt.point,
            Point {
                x: 1.8535,
                y: -0.012,
                z: 0.0
            }
        );
    }

    #[test]
    fn initial_pose_is_the_start_pose() {
        let msgs = lego_messages(&tiny(), &ImportOptions::default());
        let p = PoseWithCovarianceStamped::decode(&msgs[0].data).unwrap();
        assert_eq!(p.header.frame_id, "map");
        assert_eq!(p.header.stamp.to_nanos(), Some(315 * MS));
        let pose = p.pose.pose;
        assert_eq!(
            (pose.position.x, pose.position.y, pose.position.z),
            (1.850, 1.897, 0.0)
        );
        let q = pose.orientation;
        let yaw = crate::core::geometry::yaw_from_quaternion(q.x, q.y, q.z, q.w);
        assert!((crate::core::geometry::wrap_angle(yaw - lego::START_POSE.2)).abs() < 1e-12);
        assert_eq!((q.x, q.y), (0.0, 0.0));
        assert!(p.pose.covariance.iter().all(|&c| c == 0.0));
        assert_eq!(msgs.iter().filter(|m| m.topic == "/initialpose").count(), 1);
    }

    #[test]
    fn empty_log_and_stamp_range() {
        let mut log = tiny();
        log.motors.clear();
        log.scans.clear();
        log.reference.clear();
        assert!(lego_messages(&log, &ImportOptions::default()).is_empty());
        assert_eq!(earliest_stamp(&log, &ImportOptions::default()), None);

        assert_eq!(stamp_ns(0, 204), Some(204 * MS));
        assert_eq!(stamp_ns(5 * MS, -3), Some(2 * MS));
        assert_eq!(stamp_ns(0, -1), None);
        assert_eq!(stamp_ns(u64::MAX, 1), None);
        assert!(check_stamps(&tiny(), &ImportOptions::default()).is_ok());
        let mut log = tiny();
        log.reference[1].t_ms = -5;
        let e = check_stamps(&log, &ImportOptions::default()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("robot4_reference.txt: record 2 at -5 ms"),
            "{e}"
        );
        let late = ImportOptions {
            sync: Sync::Index,
            epoch_ns: 3_000_000_000 * 1_000_000_000,
        };
        assert!(check_stamps(&tiny(), &late).is_err());
    }

    #[test]
    fn imports_the_lecture_log() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/lego");
        if !dir.exists() {
            println!("skipped: {} does not exist", dir.display());
            return;
        }
        let out = std::env::temp_dir().join(format!(
            "posefix-import-test-{}-{:?}.mcap",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos()
        ));
        let report = import_lego(&dir, &out, &ImportOptions::default()).unwrap();
        let bytes = std::fs::read(&out).unwrap();
        std::fs::remove_file(&out).unwrap();
        assert_eq!(
            report,
            ImportReport {
                scans: 278,
                joint_states: 278,
                ground_truth: 278,
                messages: 278 * 3 + 1
            }
        );

        // Header: profile ros2.
        let first = mcap::read::LinearReader::new(&bytes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        match first {
            mcap::records::Record::Header(h) => assert_eq!(h.profile, "ros2"),
            r => panic!("first record is not the header: {r:?}"),
        }

        // Messages: counts per topic, log-time order, sequences, encodings.
        let mut counts = std::collections::BTreeMap::<String, u32>::new();
        let mut last_time = 0;
        let mut first_scan_time = None;
        let mut first_topic = None;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert!(m.log_time >= last_time);
            last_time = m.log_time;
            assert_eq!(m.publish_time, m.log_time);
            let n = counts.entry(m.channel.topic.clone()).or_default();
            *n += 1;
            assert_eq!(m.sequence, *n);
            first_topic.get_or_insert(m.channel.topic.clone());
            assert_eq!(m.channel.message_encoding, "cdr");
            assert!(m.channel.metadata.contains_key("offered_qos_profiles"));
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "ros2msg");
            if m.channel.topic == "/scan" {
                let scan = LaserScan::decode(&m.data).unwrap();
                assert_eq!(scan.ranges.len(), 660);
                assert!(scan.ranges.iter().all(|&r| r <= scan.range_max));
                first_scan_time.get_or_insert(m.log_time);
            }
        }
        assert_eq!(first_scan_time, Some(315 * MS));
        assert_eq!(first_topic.as_deref(), Some("/initialpose"));
        assert_eq!(counts["/scan"], 278);
        assert_eq!(counts["/joint_states"], 278);
        assert_eq!(counts["/ground_truth"], 278);
        assert_eq!(counts["/initialpose"], 1);

        // Summary: schemas, channels, attachment.
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.schemas.len(), 4);
        for s in summary.schemas.values() {
            assert_eq!(s.encoding, "ros2msg");
            assert_eq!(
                std::str::from_utf8(&s.data).unwrap(),
                ros2::definition(&s.name).unwrap()
            );
        }
        assert_eq!(summary.channels.len(), 4);
        for c in summary.channels.values() {
            assert_eq!(c.message_encoding, "cdr");
            let qos = &c.metadata["offered_qos_profiles"];
            let latched = c.topic == "/initialpose";
            assert_eq!(*qos, ros2::qos_profiles_yaml(latched), "{}", c.topic);
        }
        assert_eq!(summary.attachment_indexes.len(), 1);
        let index = &summary.attachment_indexes[0];
        assert_eq!(index.name, "landmarks.json");
        assert_eq!(index.media_type, "application/json");
        assert_eq!(index.log_time, 315 * MS);
        let attachment = mcap::read::attachment(&bytes, index).unwrap();
        let map = crate::landmarks::parse_json(
            std::str::from_utf8(&attachment.data).unwrap(),
            "landmarks.json",
        )
        .unwrap();
        assert_eq!(map.landmarks.len(), 6);
    }
}
