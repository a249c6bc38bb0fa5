//! Foxglove message codec: the Foxglove schemas posefix reads and writes (`foxglove.LaserScan`,
//! `foxglove.PoseInFrame`, `foxglove.PosesInFrame`, `foxglove.FrameTransform`,
//! `foxglove.FrameTransforms`) and posefix's own diagnostics (`posefix.Alignment`), in both of
//! Foxglove's encodings. Pure: bytes in, values out, and back.
//!
//! ```text
//! mod    the message structs, schema names, MCAP encodings, DecodeError
//! json   `json` messages with `jsonschema` schemas (schemas/foxglove/*.json, embedded)
//! proto  `protobuf` messages with FileDescriptorSet schemas (schemas/foxglove/**/*.proto,
//!        compiled by build.rs); decoding by the input's own FileDescriptorSet
//! ```
//!
//! Both decoders follow proto3 semantics for what is missing: a missing number is 0, a missing
//! string empty, a missing list empty, a missing `pose` / `orientation` / `rotation` the
//! identity (a message that is present keeps its fields' defaults, so `{"w": 0}` stays 0).

pub mod json;
pub mod proto;
pub mod scene;
mod wire;

use std::fmt;

/// Schema name of `foxglove.LaserScan`.
pub const LASER_SCAN: &str = "foxglove.LaserScan";
/// Schema name of `foxglove.PoseInFrame`.
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
/// Schema name of `foxglove.PosesInFrame`.
pub const POSES_IN_FRAME: &str = "foxglove.PosesInFrame";
/// Schema name of `foxglove.FrameTransform`.
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
/// Schema name of `foxglove.FrameTransforms`.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of posefix's diagnostics, `posefix.Alignment`.
pub const ALIGNMENT: &str = "posefix.Alignment";

/// Every top-level schema this codec reads and writes.
pub const SCHEMA_NAMES: [&str; 6] = [
    LASER_SCAN,
    POSE_IN_FRAME,
    POSES_IN_FRAME,
    FRAME_TRANSFORM,
    FRAME_TRANSFORMS,
    ALIGNMENT,
];

/// MCAP channel `message_encoding` of JSON messages.
pub const JSON_MESSAGE_ENCODING: &str = "json";
/// MCAP schema `encoding` of JSON Schemas.
pub const JSON_SCHEMA_ENCODING: &str = "jsonschema";
/// MCAP channel `message_encoding` of protobuf messages.
pub const PROTO_MESSAGE_ENCODING: &str = "protobuf";
/// MCAP schema `encoding` of protobuf FileDescriptorSets.
pub const PROTO_SCHEMA_ENCODING: &str = "protobuf";

/// A Foxglove time: seconds and nanoseconds since the Unix epoch (`google.protobuf.Timestamp`
/// in protobuf, `{"sec", "nsec"}` in JSON).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp {
    pub sec: u32,
    pub nsec: u32,
}

impl Timestamp {
    /// Nanoseconds since the epoch (an `nsec` of a second or more carries into the seconds).
    pub fn to_nanos(self) -> u64 {
        u64::from(self.sec) * 1_000_000_000 + u64::from(self.nsec)
    }

    /// The timestamp of `nanos` since the epoch, `nsec` below one second; saturates at
    /// `u32::MAX` seconds (the year 2106), past which a Foxglove time cannot go.
    pub fn from_nanos(nanos: u64) -> Self {
        let sec = nanos / 1_000_000_000;
        match u32::try_from(sec) {
            Ok(sec) => Timestamp {
                sec,
                nsec: (nanos % 1_000_000_000) as u32,
            },
            Err(_) => Timestamp {
                sec: u32::MAX,
                nsec: 999_999_999,
            },
        }
    }
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.Quaternion`. Its `Default` is the identity rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// The identity rotation (0, 0, 0, 1).
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The rotation by `yaw` radians about +z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (yaw / 2.0).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion::IDENTITY
    }
}

/// `foxglove.Pose`. Its `Default` is the identity pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

/// `foxglove.LaserScan`: a planar scan, `ranges` at equal steps from `start_angle` to
/// `end_angle` (both included), measured from `pose` in `frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LaserScan {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub pose: Pose,
    pub start_angle: f64,
    pub end_angle: f64,
    pub ranges: Vec<f64>,
    pub intensities: Vec<f64>,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseInFrame {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub pose: Pose,
}

/// `foxglove.PosesInFrame`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PosesInFrame {
    pub timestamp: Timestamp,
    pub frame_id: String,
    pub poses: Vec<Pose>,
}

/// `foxglove.FrameTransform`: the pose of `child_frame_id` in `parent_frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameTransform {
    pub timestamp: Timestamp,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// `posefix.Alignment`: per-scan result of the landmark alignment, the Foxglove-family twin of
/// `posefix_msgs/msg/Alignment` (its `header` as `timestamp` + `frame_id`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Alignment {
    pub timestamp: Timestamp,
    pub frame_id: String,
    /// One of the `STATUS_*` constants.
    pub status: u8,
    pub detections: u32,
    pub pairs: u32,
    pub has_transform: bool,
    pub scale: f64,
    pub cos: f64,
    pub sin: f64,
    pub tx: f64,
    pub ty: f64,
    pub residual_rms: f64,
    /// Pairs used in the estimate (as `pairs`); 0 when a message or its schema lacks the field.
    pub inliers: u32,
    /// Detections near a landmark whose pairing was rejected as inconsistent; 0 when absent.
    pub outliers: u32,
    /// Per detection, the index in the map of the landmark it was paired with, -1 where it
    /// was not paired; empty when a message or its schema lacks the field.
    pub landmarks: Vec<i32>,
}

/// The status values are those of `posefix_msgs/msg/Alignment`, one definition for every family.
impl Alignment {
    pub const STATUS_CORRECTED: u8 = crate::codec::ros2::Alignment::STATUS_CORRECTED;
    pub const STATUS_TOO_FEW_PAIRS: u8 = crate::codec::ros2::Alignment::STATUS_TOO_FEW_PAIRS;
    pub const STATUS_DEGENERATE: u8 = crate::codec::ros2::Alignment::STATUS_DEGENERATE;
    pub const STATUS_PREDICTED: u8 = crate::codec::ros2::Alignment::STATUS_PREDICTED;
    pub const STATUS_LOST: u8 = crate::codec::ros2::Alignment::STATUS_LOST;
    pub const STATUS_RELOCALIZED: u8 = crate::codec::ros2::Alignment::STATUS_RELOCALIZED;
}

/// Any message of [`SCHEMA_NAMES`], as [`json::decode`] and [`proto::ProtoDecoder::decode`]
/// return it.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    LaserScan(LaserScan),
    PoseInFrame(PoseInFrame),
    PosesInFrame(PosesInFrame),
    FrameTransform(FrameTransform),
    FrameTransforms(FrameTransforms),
    Alignment(Alignment),
}

impl Message {
    /// The message's schema name, e.g. `foxglove.LaserScan`.
    pub fn schema_name(&self) -> &'static str {
        match self {
            Message::LaserScan(_) => LASER_SCAN,
            Message::PoseInFrame(_) => POSE_IN_FRAME,
            Message::PosesInFrame(_) => POSES_IN_FRAME,
            Message::FrameTransform(_) => FRAME_TRANSFORM,
            Message::FrameTransforms(_) => FRAME_TRANSFORMS,
            Message::Alignment(_) => ALIGNMENT,
        }
    }
}

/// Why a message could not be decoded, where, and what was found instead.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeError {
    /// Path of the value, from the schema name down, e.g.
    /// `foxglove.FrameTransforms.transforms[2].rotation.w`.
    pub path: String,
    pub kind: DecodeErrorKind,
}

/// The kinds of [`DecodeError`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeErrorKind {
    /// The bytes are not JSON (1-based line and column of the problem).
    Json {
        line: usize,
        column: usize,
        message: String,
    },
    /// The bytes are not a protobuf message of the schema (truncated, bad wire type, ...).
    Protobuf { message: String },
    /// A value of the wrong type or out of range.
    Mismatch { expected: String, found: String },
    /// A [`proto::ProtoDecoder`] asked for a message of another schema than it was made for.
    WrongSchema {
        decoder: String,
        requested: &'static str,
    },
    /// A schema name this codec does not know.
    UnknownSchema { name: String },
}

impl DecodeError {
    pub(crate) fn new(kind: DecodeErrorKind) -> Self {
        DecodeError {
            path: String::new(),
            kind,
        }
    }

    pub(crate) fn mismatch(expected: impl Into<String>, found: impl Into<String>) -> Self {
        Self::new(DecodeErrorKind::Mismatch {
            expected: expected.into(),
            found: found.into(),
        })
    }

    /// Prefixes the path with a field name (or an index segment such as `[3]`): errors are made
    /// at the leaf and named on the way up, which costs nothing when decoding succeeds.
    pub(crate) fn at(mut self, segment: &str) -> Self {
        if self.path.is_empty() {
            self.path = segment.to_owned();
        } else if self.path.starts_with('[') {
            self.path.insert_str(0, segment);
        } else {
            self.path.insert(0, '.');
            self.path.insert_str(0, segment);
        }
        self
    }

    pub(crate) fn at_index(self, index: usize) -> Self {
        self.at(&format!("[{index}]"))
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = &self.path;
        match &self.kind {
            DecodeErrorKind::Json {
                line,
                column,
                message,
            } => write!(
                f,
                "{path}: invalid JSON at line {line}, column {column}: {message}"
            ),
            DecodeErrorKind::Protobuf { message } => {
                write!(f, "{path}: invalid protobuf message: {message}")
            }
            DecodeErrorKind::Mismatch { expected, found } => {
                write!(f, "{path}: expected {expected}, found {found}")
            }
            DecodeErrorKind::WrongSchema { decoder, requested } => write!(
                f,
                "{path}: this protobuf decoder was made for {decoder}, cannot decode {requested}"
            ),
            DecodeErrorKind::UnknownSchema { name } => write!(
                f,
                "unknown schema {name:?}, expected one of {}",
                SCHEMA_NAMES.join(", ")
            ),
        }
    }
}

impl std::error::Error for DecodeError {}

#[cfg(test)]
pub(crate) mod samples {
    //! Messages with every field set (non-default), shared by the json and proto tests.
    use super::*;

    pub fn pose(k: f64) -> Pose {
        Pose {
            position: Vector3 {
                x: 1.5 + k,
                y: -2.25,
                z: 0.1,
            },
            orientation: Quaternion::from_yaw(0.3 + k),
        }
    }

    pub fn stamp() -> Timestamp {
        Timestamp {
            sec: 1_700_000_123,
            nsec: 456_789_012,
        }
    }

    pub fn laser_scan() -> LaserScan {
        LaserScan {
            timestamp: stamp(),
            frame_id: "laser \"front\"/é\n".into(),
            pose: pose(0.0),
            start_angle: -std::f64::consts::FRAC_PI_2,
            end_angle: std::f64::consts::FRAC_PI_2,
            ranges: vec![0.0, 1.25, 3.3333333333333335, 1e-300, 12345.678],
            intensities: vec![100.0, 0.0, 7.5, 1.0, 2.0],
        }
    }

    pub fn pose_in_frame() -> PoseInFrame {
        PoseInFrame {
            timestamp: stamp(),
            frame_id: "map".into(),
            pose: pose(1.0),
        }
    }

    pub fn poses_in_frame() -> PosesInFrame {
        PosesInFrame {
            timestamp: stamp(),
            frame_id: "odom".into(),
            poses: vec![pose(0.0), Pose::default(), pose(2.0)],
        }
    }

    pub fn frame_transform() -> FrameTransform {
        FrameTransform {
            timestamp: stamp(),
            parent_frame_id: "map".into(),
            child_frame_id: "odom".into(),
            translation: Vector3 {
                x: 0.5,
                y: -0.75,
                z: 0.0,
            },
            rotation: Quaternion::from_yaw(-2.0),
        }
    }

    pub fn frame_transforms() -> FrameTransforms {
        let mut second = frame_transform();
        second.parent_frame_id = "odom".into();
        second.child_frame_id = "base_link".into();
        second.rotation = Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        FrameTransforms {
            transforms: vec![frame_transform(), second],
        }
    }

    pub fn alignment() -> Alignment {
        Alignment {
            timestamp: stamp(),
            frame_id: "map".into(),
            status: Alignment::STATUS_DEGENERATE,
            detections: 7,
            pairs: 5,
            has_transform: true,
            scale: 1.0001,
            cos: 0.9998,
            sin: -0.019,
            tx: 0.031,
            ty: -0.002,
            residual_rms: 0.0123,
            inliers: 5,
            outliers: 2,
            landmarks: vec![3, -1, 0, 6, -1, 2, 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamp_nanos() {
        let t = Timestamp::from_nanos(1_700_000_000_123_456_789);
        assert_eq!(
            t,
            Timestamp {
                sec: 1_700_000_000,
                nsec: 123_456_789
            }
        );
        assert_eq!(t.to_nanos(), 1_700_000_000_123_456_789);
        assert_eq!(Timestamp::from_nanos(0), Timestamp::default());
        assert_eq!(Timestamp::from_nanos(u64::MAX).sec, u32::MAX);
        let carried = Timestamp {
            sec: 1,
            nsec: 1_500_000_000,
        };
        assert_eq!(carried.to_nanos(), 2_500_000_000);
    }

    #[test]
    fn error_paths_are_named_on_the_way_up() {
        let e = DecodeError::mismatch("number", "string \"a\"")
            .at("w")
            .at("rotation")
            .at_index(2)
            .at("transforms")
            .at(FRAME_TRANSFORMS);
        assert_eq!(e.path, "foxglove.FrameTransforms.transforms[2].rotation.w");
        assert_eq!(
            e.to_string(),
            "foxglove.FrameTransforms.transforms[2].rotation.w: expected number, found string \"a\""
        );
    }

    #[test]
    fn defaults_are_identity() {
        assert_eq!(Pose::default().orientation, Quaternion::IDENTITY);
        assert_eq!(Quaternion::default(), Quaternion::IDENTITY);
        let q = Quaternion::from_yaw(std::f64::consts::PI);
        assert!((q.z - 1.0).abs() < 1e-15 && q.w.abs() < 1e-15);
    }
}
