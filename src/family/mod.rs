//! Message families: how the values of [`crate::core::model`] are found in, decoded from and encoded
//! into the channels of one family of robot logs.
//!
//! ```text
//! ros2      `cdr` messages, `ros2msg` schemas (sensor_msgs, nav_msgs, tf2_msgs, geometry_msgs)
//! foxglove  `json` + `jsonschema` and `protobuf` + `protobuf` (foxglove.LaserScan, PoseInFrame,
//!           PosesInFrame, FrameTransform(s)); posefix.Alignment for the diagnostics
//! ```
//!
//! A channel's meaning is decided by its schema encoding and exact schema name ([`Codec`]); a
//! log may mix families (scans in one, odometry in another). Everything posefix writes goes
//! through the family's [`Encoder`] ([`encode`]), which declares the output channels once.

pub mod encode;
mod error;
pub mod foxglove;
pub mod ros2;

pub use encode::{Encoder, Output, OutputChannel, OUTPUT_CHANNELS};
pub use error::DecodeError;

use crate::codec::foxglove as fx;
use crate::codec::foxglove::proto::ProtoDecoder;
use crate::core::correct::Status;
use crate::core::estimate::Similarity;
use crate::core::model::{PoseInFrame, Scan, StampedPose, StampedTransform, TruthSample};
use crate::core::odometry::{OdomSample, WheelSample};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A family of message encodings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// ROS 2: `cdr` messages with `ros2msg` schemas.
    Ros2,
    /// Foxglove schemas, `json` messages with `jsonschema` schemas.
    FoxgloveJson,
    /// Foxglove schemas, `protobuf` messages with FileDescriptorSet schemas.
    FoxgloveProtobuf,
}

impl Family {
    /// The channel `message_encoding` of the family.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Family::Ros2 => crate::codec::ros2::MESSAGE_ENCODING,
            Family::FoxgloveJson => fx::JSON_MESSAGE_ENCODING,
            Family::FoxgloveProtobuf => fx::PROTO_MESSAGE_ENCODING,
        }
    }

    /// The family of a schema encoding.
    pub fn of_schema_encoding(schema_encoding: &str) -> Option<Family> {
        Some(match schema_encoding {
            crate::codec::ros2::SCHEMA_ENCODING => Family::Ros2,
            fx::JSON_SCHEMA_ENCODING => Family::FoxgloveJson,
            fx::PROTO_SCHEMA_ENCODING => Family::FoxgloveProtobuf,
            _ => return None,
        })
    }

    /// The family whose channels have this schema encoding and message encoding.
    pub fn of_encodings(schema_encoding: &str, message_encoding: &str) -> Option<Family> {
        Family::of_schema_encoding(schema_encoding)
            .filter(|f| f.message_encoding() == message_encoding)
    }

    /// The name used on the command line and in the config file.
    pub fn name(self) -> &'static str {
        match self {
            Family::Ros2 => "ros2",
            Family::FoxgloveJson => "foxglove-json",
            Family::FoxgloveProtobuf => "foxglove-protobuf",
        }
    }
}

/// The message types posefix reads or writes, by meaning. `LaserScan` is either family's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MessageKind {
    LaserScan,
    Odometry,
    JointState,
    PoseWithCovarianceStamped,
    PointStamped,
    PoseStamped,
    TfMessage,
    PoseInFrame,
    PosesInFrame,
    FrameTransform,
    FrameTransforms,
    /// posefix's own diagnostics (posefix_msgs/msg/Alignment, posefix.Alignment), read back
    /// only ([`Codec::of_alignment_schema`]).
    Alignment,
}

impl MessageKind {
    /// A frame-tree type: tf2_msgs/TFMessage or foxglove.FrameTransform(s).
    pub fn is_transforms(self) -> bool {
        matches!(
            self,
            MessageKind::TfMessage | MessageKind::FrameTransform | MessageKind::FrameTransforms
        )
    }
}

/// How to decode the messages of one schema: its family, meaning and (protobuf) the decoder
/// built once from the schema's FileDescriptorSet. Cheap to clone, shared with the workers.
#[derive(Debug, Clone)]
pub struct Codec {
    pub family: Family,
    pub kind: MessageKind,
    proto: Option<Arc<ProtoDecoder>>,
}

/// A decoded message of a type posefix reads, family-independent.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    /// nav_msgs/Odometry: the odom pose of its child frame, and that frame (without a
    /// leading `/`).
    Odometry(OdomSample, String),
    Wheels(WheelSample),
    /// foxglove.PoseInFrame (or the last pose of a PosesInFrame).
    Pose(PoseInFrame),
    Transforms(Vec<StampedTransform>),
    InitialPose(StampedPose),
    Truth(TruthSample),
}

/// One `/posefix/alignment` message as read back, in any family.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignmentRecord {
    pub stamp: u64,
    /// What became of the scan; `None` for a status code this posefix does not know.
    pub status: Option<Status>,
    pub detections: u32,
    pub pairs: u32,
    /// Pairs used in the estimate (0 in a log of a posefix before the field).
    pub inliers: u32,
    /// Detections whose pairing was rejected as inconsistent.
    pub outliers: u32,
    /// The transform, when the scan was corrected.
    pub transform: Option<Similarity>,
    pub residual_rms: f64,
    /// Per detection (in the order of `/posefix/detections`), the landmark it was paired with:
    /// its index in the map (as `/posefix/landmarks` draws it), `None` where it was not paired
    /// (a negative in the message). Empty in a log of a posefix before the field.
    pub landmarks: Vec<Option<u32>>,
}

/// The per-detection landmarks as `/posefix/alignment` carries them: the landmark's index in
/// the map, -1 where the detection was not paired.
pub fn landmark_codes(paired: &[Option<usize>]) -> Vec<i32> {
    paired
        .iter()
        .map(|l| {
            l.map_or(-1, |l| {
                i32::try_from(l).expect("a map of fewer than 2^31 landmarks")
            })
        })
        .collect()
}

/// [`landmark_codes`] read back: `None` for a negative.
fn landmarks_of(codes: &[i32]) -> Vec<Option<u32>> {
    codes.iter().map(|&c| u32::try_from(c).ok()).collect()
}

impl AlignmentRecord {
    /// From the fields both families' Alignment messages have: the status code, the counts
    /// (detections, pairs, inliers, outliers), the transform (scale, cos, sin, tx, ty) when
    /// there is one, the residual, the landmarks' codes.
    fn of(
        stamp: u64,
        status: u8,
        [detections, pairs, inliers, outliers]: [u32; 4],
        transform: Option<[f64; 5]>,
        residual_rms: f64,
        landmarks: &[i32],
    ) -> Self {
        AlignmentRecord {
            stamp,
            status: Status::from_code(status),
            detections,
            pairs,
            inliers,
            outliers,
            transform: transform.map(|[scale, cos, sin, tx, ty]| Similarity {
                scale,
                cos,
                sin,
                tx,
                ty,
            }),
            residual_rms,
            landmarks: landmarks_of(landmarks),
        }
    }
}

/// A schema of a type posefix reads whose definition it cannot decode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rejected {
    pub family: Family,
    pub kind: MessageKind,
    pub reason: String,
}

impl Codec {
    /// The codec of a Schema record: `None` when posefix does not read the type, [`Rejected`]
    /// (to be reported) when it does but the definition is not one posefix can decode.
    pub fn of_schema(name: &str, encoding: &str, data: &[u8]) -> Option<Result<Codec, Rejected>> {
        if encoding == crate::codec::ros2::SCHEMA_ENCODING {
            let kind = ros2::kind_of(name, encoding, crate::codec::ros2::MESSAGE_ENCODING)?;
            let family = Family::Ros2;
            return Some(match ros2::check_definition(kind, data) {
                Ok(()) => Ok(Codec {
                    family,
                    kind,
                    proto: None,
                }),
                Err(e) => Err(Rejected {
                    family,
                    kind,
                    reason: e.to_string(),
                }),
            });
        }
        let family = match encoding {
            fx::JSON_SCHEMA_ENCODING => Family::FoxgloveJson,
            fx::PROTO_SCHEMA_ENCODING => Family::FoxgloveProtobuf,
            _ => return None,
        };
        let bare = if family == Family::FoxgloveProtobuf {
            name.strip_prefix('.').unwrap_or(name)
        } else {
            name
        };
        let kind = foxglove::kind_of(bare)?;
        if family == Family::FoxgloveJson {
            return Some(Ok(Codec {
                family,
                kind,
                proto: None,
            }));
        }
        Some(match ProtoDecoder::new(bare, data) {
            Ok(d) => Ok(Codec {
                family,
                kind,
                proto: Some(Arc::new(d)),
            }),
            Err(e) => Err(Rejected {
                family,
                kind,
                reason: e.to_string(),
            }),
        })
    }

    /// Whether a channel of this schema with `message_encoding` is readable.
    pub fn accepts(&self, message_encoding: &str) -> bool {
        message_encoding == self.family.message_encoding()
    }

    /// The codec of a `/posefix/alignment` Schema record (kept apart from [`Codec::of_schema`]:
    /// a run does not read posefix's own diagnostics): `None` for another type.
    pub fn of_alignment_schema(
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Option<Result<Codec, Rejected>> {
        let family = Family::of_schema_encoding(encoding)?;
        let kind = MessageKind::Alignment;
        let codec = |proto| Codec {
            family,
            kind,
            proto,
        };
        let rejected = |reason| Rejected {
            family,
            kind,
            reason,
        };
        Some(match family {
            Family::Ros2 => {
                if crate::codec::ros2::normalize_type_name(name) != crate::codec::ros2::ALIGNMENT {
                    return None;
                }
                ros2::check_definition(kind, data)
                    .map(|()| codec(None))
                    .map_err(|e| rejected(e.to_string()))
            }
            Family::FoxgloveJson if name == fx::ALIGNMENT => Ok(codec(None)),
            Family::FoxgloveProtobuf if name.strip_prefix('.').unwrap_or(name) == fx::ALIGNMENT => {
                ProtoDecoder::new(fx::ALIGNMENT, data)
                    .map(|d| codec(Some(Arc::new(d))))
                    .map_err(|e| rejected(e.to_string()))
            }
            _ => return None,
        })
    }

    /// The exact schema name of the codec's type (`pkg/msg/Type` in ROS 2).
    pub fn type_name(&self) -> &'static str {
        match self.family {
            Family::Ros2 => ros2::type_name(self.kind),
            _ => foxglove::type_name(self.kind),
        }
        .expect("a codec's kind belongs to its family")
    }

    fn fox(&self) -> foxglove::Decoder<'_> {
        match &self.proto {
            Some(p) => foxglove::Decoder::Protobuf(p),
            None => foxglove::Decoder::Json,
        }
    }

    /// Decodes a laser scan of either family.
    pub fn decode_scan(&self, data: &[u8]) -> Result<Scan, DecodeError> {
        match self.family {
            Family::Ros2 => ros2::decode_scan(data),
            _ => foxglove::decode_scan(self.fox(), data),
        }
    }

    /// Decodes a stamped pose of any type that carries one: ROS 2 PoseWithCovarianceStamped,
    /// PoseStamped, Odometry and PointStamped (heading 0), Foxglove PoseInFrame and
    /// PosesInFrame (the last pose).
    pub fn decode_pose(&self, data: &[u8]) -> Result<PoseInFrame, DecodeError> {
        match self.family {
            Family::Ros2 => ros2::decode_pose_in_frame(self.kind, data),
            _ => match foxglove::decode(self.fox(), self.kind, data)? {
                Decoded::Pose(p) => Ok(p),
                _ => Err(DecodeError::wrong_kind(self.kind, "a pose")),
            },
        }
    }

    /// Decodes posefix's per-scan diagnostics (a codec of [`Codec::of_alignment_schema`]).
    pub fn decode_alignment(&self, data: &[u8]) -> Result<AlignmentRecord, DecodeError> {
        match self.family {
            Family::Ros2 => ros2::decode_alignment(data),
            _ => foxglove::decode_alignment(self.fox(), data),
        }
    }

    /// Decodes any other message posefix reads; `wheels` names the JointState joints.
    pub fn decode(&self, data: &[u8], wheels: (&str, &str)) -> Result<Decoded, DecodeError> {
        use MessageKind as K;
        if self.family != Family::Ros2 {
            return foxglove::decode(self.fox(), self.kind, data);
        }
        Ok(match self.kind {
            K::Odometry => {
                let (sample, child) = ros2::decode_odometry_of(data)?;
                Decoded::Odometry(sample, child)
            }
            K::JointState => Decoded::Wheels(ros2::decode_wheels(data, wheels.0, wheels.1)?),
            K::PoseWithCovarianceStamped => {
                Decoded::InitialPose(ros2::decode_pose_with_covariance(data)?)
            }
            K::PointStamped | K::PoseStamped => {
                Decoded::Truth(ros2::decode_truth(self.kind, data)?)
            }
            K::TfMessage => Decoded::Transforms(ros2::decode_tf(data)?),
            other => return Err(DecodeError::wrong_kind(other, "decoded here")),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_recognised_by_encoding_and_exact_name() {
        let ros = crate::codec::ros2::definition(crate::codec::ros2::LASER_SCAN).unwrap();
        let c = Codec::of_schema("sensor_msgs/LaserScan", "ros2msg", ros.as_bytes())
            .unwrap()
            .unwrap();
        assert_eq!((c.family, c.kind), (Family::Ros2, MessageKind::LaserScan));
        assert!(c.accepts("cdr") && !c.accepts("json"));
        let j = Codec::of_schema("foxglove.LaserScan", "jsonschema", b"{}")
            .unwrap()
            .unwrap();
        assert_eq!(
            (j.family, j.kind),
            (Family::FoxgloveJson, MessageKind::LaserScan)
        );
        assert!(Codec::of_schema("foxglove.laserscan", "jsonschema", b"{}").is_none());
        assert!(Codec::of_schema("foxglove.LaserScan", "flatbuffer", b"").is_none());
        let fds = fx::proto::schema_data(fx::FRAME_TRANSFORM).unwrap();
        let p = Codec::of_schema("foxglove.FrameTransform", "protobuf", fds)
            .unwrap()
            .unwrap();
        assert_eq!(
            (p.family, p.kind),
            (Family::FoxgloveProtobuf, MessageKind::FrameTransform)
        );
        // a FileDescriptorSet without the message is rejected with the decoder's reason
        let e = Codec::of_schema("foxglove.LaserScan", "protobuf", fds)
            .unwrap()
            .unwrap_err();
        assert!(e.reason.contains("foxglove.LaserScan"), "{e:?}");
        assert_eq!(e.kind, MessageKind::LaserScan);
    }
}
