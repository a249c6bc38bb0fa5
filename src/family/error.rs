//! Why a message of a family could not be decoded into the model: the one error of every
//! decoder in [`crate::family`]. Its text is what the summaries' warnings say.

use super::MessageKind;
use crate::codec::foxglove as fx;
use crate::codec::ros2 as msg;

/// A message (or a definition) that does not decode into the model, with what was expected
/// and what was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The bytes are not CDR of the type.
    #[error(transparent)]
    Cdr(#[from] msg::DecodeError),
    /// The bytes are not JSON or protobuf of the schema.
    #[error(transparent)]
    Foxglove(#[from] fx::DecodeError),
    /// A ROS 2 header stamp before 1970 (int32 seconds), which the model cannot hold.
    #[error("{what}: header stamp {sec}.{nanosec:09} s is before the epoch")]
    BeforeEpoch {
        what: &'static str,
        sec: i32,
        nanosec: u32,
    },
    /// Beam angles that do not make a scan; `found` lists them.
    #[error("{what}: angles do not make a scan ({found})")]
    ScanAngles { what: &'static str, found: String },
    /// LaserScan range limits that are not a range.
    #[error("LaserScan: range_min {range_min} and range_max {range_max} are not a range")]
    ScanRange { range_min: f32, range_max: f32 },
    /// A foxglove.LaserScan whose origin is not finite.
    #[error("foxglove.LaserScan: its pose is not finite")]
    ScanPose,
    /// A wheel joint that the JointState does not have, or not as a finite position.
    #[error(
        "JointState: no finite position for joint `{joint}` (names {names:?}, {positions} positions)"
    )]
    NoJoint {
        joint: String,
        names: Vec<String>,
        positions: usize,
    },
    /// A foxglove.PosesInFrame without a pose.
    #[error("foxglove.PosesInFrame without poses")]
    NoPoses,
    /// A schema definition posefix does not decode (a changed ROS 2 definition, say).
    #[error("{0}")]
    Definition(String),
    /// A type other than the one the decoder is for: `found` is not `expected`.
    #[error("{found} is not {expected}")]
    WrongType {
        expected: &'static str,
        found: String,
    },
    /// A decoded message of another schema than the one asked for.
    #[error("not a {expected}")]
    NotA { expected: &'static str },
}

impl DecodeError {
    /// `kind` is not `expected` (`"a pose"`, `"decoded here"`).
    pub(crate) fn wrong_kind(kind: MessageKind, expected: &'static str) -> Self {
        DecodeError::WrongType {
            expected,
            found: format!("{kind:?}"),
        }
    }
}
