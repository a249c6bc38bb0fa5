//! The Foxglove family: foxglove.LaserScan, PoseInFrame, PosesInFrame, FrameTransform(s) in
//! JSON or protobuf, decoded into [`crate::core::model`] values; the messages of a Foxglove
//! family's [`super::Encoder`]: posefix's results as foxglove.PoseInFrame (`/posefix/pose`),
//! foxglove.FrameTransform map→odom (`/tf`), posefix.Alignment (`/posefix/alignment`) and
//! foxglove.SceneUpdate, and the scans and poses `posefix simulate` writes.
//!
//! Schema names are exact (`foxglove.LaserScan`). Only finite numbers are written, so that the
//! JSON messages validate against their JSON Schemas (`schemas/foxglove/*.json`).

use super::encode::{Frames, PlanarPose, ScanValues};
use super::{AlignmentRecord, DecodeError, Decoded, MessageKind};
use crate::codec::foxglove::scene::{self, SceneUpdate};
use crate::codec::foxglove::{self as fx, json, proto::ProtoDecoder};
use crate::core::correct::Corrected;
use crate::core::detect::BeamGeometry;
use crate::core::geometry::{pose, yaw, yaw_from_quaternion, Pose2};
use crate::core::model::{isometry_3d, PoseInFrame, Scan, StampedTransform};
use crate::core::tf::normalize_frame;

/// The kind of a Foxglove schema name (exact spelling); `None` for others, posefix.Alignment
/// included (posefix writes it, never reads it).
pub fn kind_of(schema_name: &str) -> Option<MessageKind> {
    Some(match schema_name {
        fx::LASER_SCAN => MessageKind::LaserScan,
        fx::POSE_IN_FRAME => MessageKind::PoseInFrame,
        fx::POSES_IN_FRAME => MessageKind::PosesInFrame,
        fx::FRAME_TRANSFORM => MessageKind::FrameTransform,
        fx::FRAME_TRANSFORMS => MessageKind::FrameTransforms,
        _ => return None,
    })
}

/// How the messages of a channel are decoded.
#[derive(Debug, Clone, Copy)]
pub enum Decoder<'a> {
    Json,
    /// By the input's own FileDescriptorSet.
    Protobuf(&'a ProtoDecoder),
}

/// The Foxglove schema name of a kind; `None` for a ROS 2 kind.
pub fn type_name(kind: MessageKind) -> Option<&'static str> {
    Some(match kind {
        MessageKind::LaserScan => fx::LASER_SCAN,
        MessageKind::PoseInFrame => fx::POSE_IN_FRAME,
        MessageKind::PosesInFrame => fx::POSES_IN_FRAME,
        MessageKind::FrameTransform => fx::FRAME_TRANSFORM,
        MessageKind::FrameTransforms => fx::FRAME_TRANSFORMS,
        MessageKind::Alignment => fx::ALIGNMENT,
        _ => return None,
    })
}

impl Decoder<'_> {
    fn decode(&self, kind: MessageKind, data: &[u8]) -> Result<fx::Message, DecodeError> {
        let name =
            type_name(kind).ok_or_else(|| DecodeError::wrong_kind(kind, "a Foxglove type"))?;
        Ok(match self {
            Decoder::Json => json::decode(name, data),
            Decoder::Protobuf(d) => d.decode(data),
        }?)
    }
}

fn pose2(p: &fx::Pose) -> Pose2 {
    let q = &p.orientation;
    pose(
        p.position.x,
        p.position.y,
        yaw_from_quaternion(q.x, q.y, q.z, q.w),
    )
}

/// Decodes a foxglove.LaserScan. The beams are `ranges.len()` equal steps from `start_angle` to
/// `end_angle` (both included): angle_increment = (end − start) / (n − 1). Foxglove has no
/// range limits: range_min 0, range_max +inf (use `--min-range` for a sensor's minimum).
pub fn decode_scan(decoder: Decoder<'_>, data: &[u8]) -> Result<Scan, DecodeError> {
    let fx::Message::LaserScan(s) = decoder.decode(MessageKind::LaserScan, data)? else {
        return Err(DecodeError::NotA {
            expected: fx::LASER_SCAN,
        });
    };
    let n = s.ranges.len();
    let increment = if n >= 2 {
        (s.end_angle - s.start_angle) / (n - 1) as f64
    } else {
        0.0
    };
    // an increment that overflows (start and end near ±f64::MAX) is as unusable as none
    if !(s.start_angle.is_finite() && s.end_angle.is_finite() && increment.is_finite())
        || (n >= 2 && increment == 0.0)
    {
        return Err(DecodeError::ScanAngles {
            what: fx::LASER_SCAN,
            found: format!(
                "start_angle {}, end_angle {}, {n} ranges",
                s.start_angle, s.end_angle
            ),
        });
    }
    let origin = pose2(&s.pose);
    if !(origin.translation.vector.iter().all(|v| v.is_finite()) && yaw(&origin).is_finite()) {
        return Err(DecodeError::ScanPose);
    }
    Ok(Scan {
        stamp: s.timestamp.to_nanos(),
        frame_id: normalize_frame(&s.frame_id).to_owned(),
        frame_from_laser: origin,
        beams: BeamGeometry {
            angle_min: s.start_angle,
            angle_increment: increment,
            range_min: 0.0,
            range_max: f64::INFINITY,
        },
        ranges: s.ranges.iter().map(|&r| r as f32).collect(),
    })
}

fn transform_of(t: &fx::FrameTransform) -> StampedTransform {
    let q = &t.rotation;
    StampedTransform {
        stamp: t.timestamp.to_nanos(),
        parent: normalize_frame(&t.parent_frame_id).to_owned(),
        child: normalize_frame(&t.child_frame_id).to_owned(),
        parent_from_child: pose(
            t.translation.x,
            t.translation.y,
            yaw_from_quaternion(q.x, q.y, q.z, q.w),
        ),
        parent_from_child_3d: isometry_3d(
            [t.translation.x, t.translation.y, t.translation.z],
            [q.x, q.y, q.z, q.w],
        ),
    }
}

/// Decodes a PoseInFrame, PosesInFrame (its last pose) or FrameTransform(s).
pub fn decode(
    decoder: Decoder<'_>,
    kind: MessageKind,
    data: &[u8],
) -> Result<Decoded, DecodeError> {
    Ok(match decoder.decode(kind, data)? {
        fx::Message::PoseInFrame(p) => Decoded::Pose(PoseInFrame {
            stamp: p.timestamp.to_nanos(),
            frame_id: normalize_frame(&p.frame_id).to_owned(),
            pose: pose2(&p.pose),
        }),
        fx::Message::PosesInFrame(p) => {
            let last = p.poses.last().ok_or(DecodeError::NoPoses)?;
            Decoded::Pose(PoseInFrame {
                stamp: p.timestamp.to_nanos(),
                frame_id: normalize_frame(&p.frame_id).to_owned(),
                pose: pose2(last),
            })
        }
        fx::Message::FrameTransform(t) => Decoded::Transforms(vec![transform_of(&t)]),
        fx::Message::FrameTransforms(t) => {
            Decoded::Transforms(t.transforms.iter().map(transform_of).collect())
        }
        other => {
            return Err(DecodeError::WrongType {
                expected: "decoded here",
                found: other.schema_name().to_owned(),
            })
        }
    })
}

/// Decodes posefix's posefix.Alignment.
pub fn decode_alignment(decoder: Decoder<'_>, data: &[u8]) -> Result<AlignmentRecord, DecodeError> {
    let fx::Message::Alignment(a) = decoder.decode(MessageKind::Alignment, data)? else {
        return Err(DecodeError::NotA {
            expected: fx::ALIGNMENT,
        });
    };
    let transform = [a.scale, a.cos, a.sin, a.tx, a.ty];
    Ok(AlignmentRecord::of(
        a.timestamp.to_nanos(),
        a.status,
        [a.detections, a.pairs, a.inliers, a.outliers],
        a.has_transform.then_some(transform),
        a.residual_rms,
        &a.landmarks,
    ))
}

// ---------------------------------------------------------------------------------------------
// Encoding
// ---------------------------------------------------------------------------------------------

/// The two encodings of the Foxglove schemas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Json,
    Protobuf,
}

/// Schema encoding and data of a schema posefix writes in a Foxglove family: the JSON Schema
/// from `schemas/foxglove/`, or the FileDescriptorSet compiled from its `.proto` files.
pub fn schema(encoding: Encoding, name: &str) -> (&'static str, &'static [u8]) {
    match encoding {
        Encoding::Protobuf => (
            fx::PROTO_SCHEMA_ENCODING,
            fx::proto::schema_data(name).expect("posefix's own .proto files are embedded"),
        ),
        Encoding::Json if name == scene::SCENE_UPDATE => {
            (fx::JSON_SCHEMA_ENCODING, scene::json_schema().as_bytes())
        }
        Encoding::Json => (
            fx::JSON_SCHEMA_ENCODING,
            json::schema(name)
                .expect("posefix's own JSON Schemas are embedded")
                .as_bytes(),
        ),
    }
}

/// A Foxglove message in `encoding`.
pub fn encode(encoding: Encoding, m: &fx::Message) -> Vec<u8> {
    match encoding {
        Encoding::Protobuf => fx::proto::encode(m),
        Encoding::Json => json::encode(m),
    }
}

/// Appends a Foxglove message in `encoding` to `out` (the bytes of [`encode`]; JSON is
/// written in place).
pub fn encode_into(encoding: Encoding, m: &fx::Message, out: &mut Vec<u8>) {
    match encoding {
        Encoding::Protobuf => out.extend_from_slice(&fx::proto::encode(m)),
        Encoding::Json => json::encode_into(m, out),
    }
}

/// Appends a SceneUpdate in `encoding` to `out` (the bytes of [`encode_scene`]).
pub fn encode_scene_into(encoding: Encoding, update: &SceneUpdate, out: &mut Vec<u8>) {
    match encoding {
        Encoding::Protobuf => out.extend_from_slice(&scene::encode_proto(update)),
        Encoding::Json => scene::encode_json_into(update, out),
    }
}

/// A SceneUpdate in `encoding`.
pub fn encode_scene(encoding: Encoding, update: &SceneUpdate) -> Vec<u8> {
    match encoding {
        Encoding::Protobuf => scene::encode_proto(update),
        Encoding::Json => scene::encode_json(update),
    }
}

/// A finite number (0 for NaN or ±inf), so that JSON outputs validate.
fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

fn fox_pose(p: &Pose2) -> fx::Pose {
    fx::Pose {
        position: fx::Vector3 {
            x: finite(p.translation.x),
            y: finite(p.translation.y),
            z: 0.0,
        },
        orientation: fx::Quaternion::from_yaw(finite(yaw(p))),
    }
}

/// `/posefix/pose`: the corrected map pose of the odometry's child frame.
pub fn encode_pose(encoding: Encoding, stamp: u64, c: &Corrected, map_frame: &str) -> Vec<u8> {
    encode(encoding, &pose_message(stamp, c, map_frame))
}

/// [`encode_pose`]'s message.
pub fn pose_message(stamp: u64, c: &Corrected, map_frame: &str) -> fx::Message {
    fx::Message::PoseInFrame(fx::PoseInFrame {
        timestamp: fx::Timestamp::from_nanos(stamp),
        frame_id: map_frame.into(),
        pose: fox_pose(&c.map_from_child),
    })
}

/// `/tf`: map→odom after the scan.
pub fn encode_tf(encoding: Encoding, stamp: u64, c: &Corrected, frames: &Frames<'_>) -> Vec<u8> {
    encode(encoding, &tf_message(stamp, c, frames))
}

/// [`encode_tf`]'s message.
pub fn tf_message(stamp: u64, c: &Corrected, frames: &Frames<'_>) -> fx::Message {
    let p = fox_pose(&c.map_from_odom);
    fx::Message::FrameTransform(fx::FrameTransform {
        timestamp: fx::Timestamp::from_nanos(stamp),
        parent_frame_id: frames.map.into(),
        child_frame_id: frames.odom.into(),
        translation: p.position,
        rotation: p.orientation,
    })
}

/// `/posefix/alignment`: the per-scan diagnostics.
pub fn encode_alignment(encoding: Encoding, stamp: u64, frame_id: &str, c: &Corrected) -> Vec<u8> {
    encode(encoding, &alignment_message(stamp, frame_id, c))
}

/// [`encode_alignment`]'s message.
pub fn alignment_message(stamp: u64, frame_id: &str, c: &Corrected) -> fx::Message {
    let a = &c.alignment;
    let status = c.status.code();
    let t = a.transform.ok();
    let v =
        |f: fn(&crate::core::estimate::Similarity) -> f64| t.as_ref().map_or(0.0, |t| finite(f(t)));
    let m = fx::Alignment {
        timestamp: fx::Timestamp::from_nanos(stamp),
        frame_id: frame_id.into(),
        status,
        detections: a.detections as u32,
        pairs: a.pairs as u32,
        has_transform: t.is_some(),
        scale: v(|t| t.scale),
        cos: v(|t| t.cos),
        sin: v(|t| t.sin),
        tx: v(|t| t.tx),
        ty: v(|t| t.ty),
        residual_rms: finite(a.residual_rms),
        inliers: a.pairs as u32,
        outliers: c.outliers as u32,
        landmarks: super::landmark_codes(&a.paired),
    };
    fx::Message::Alignment(m)
}

/// A foxglove.LaserScan with the identity pose, from `angle_min` to `angle_max`.
pub fn laser_scan(encoding: Encoding, stamp: u64, frame_id: &str, s: &ScanValues) -> Vec<u8> {
    let m = fx::LaserScan {
        timestamp: fx::Timestamp::from_nanos(stamp),
        frame_id: frame_id.into(),
        pose: fx::Pose::default(),
        start_angle: f64::from(s.angle_min),
        end_angle: f64::from(s.angle_max),
        ranges: s.ranges.iter().map(|&r| f64::from(r)).collect(),
        intensities: Vec::new(),
    };
    encode(encoding, &fx::Message::LaserScan(m))
}

/// A foxglove.FrameTransform: the pose `p` of `child` in `p.frame_id`.
pub fn transform(encoding: Encoding, p: &PlanarPose<'_>, child: &str) -> Vec<u8> {
    let m = fx::FrameTransform {
        timestamp: fx::Timestamp::from_nanos(p.stamp),
        parent_frame_id: p.frame_id.into(),
        child_frame_id: child.into(),
        translation: fx::Vector3 {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        rotation: fx::Quaternion::from_yaw(p.yaw),
    };
    encode(encoding, &fx::Message::FrameTransform(m))
}

/// A foxglove.PoseInFrame of a planar pose.
pub fn pose_in_frame(encoding: Encoding, p: &PlanarPose<'_>) -> Vec<u8> {
    encode(encoding, &pose_in_frame_message(p))
}

/// [`pose_in_frame`]'s message.
pub fn pose_in_frame_message(p: &PlanarPose<'_>) -> fx::Message {
    fx::Message::PoseInFrame(fx::PoseInFrame {
        timestamp: fx::Timestamp::from_nanos(p.stamp),
        frame_id: p.frame_id.into(),
        pose: fx::Pose {
            position: fx::Vector3 {
                x: p.x,
                y: p.y,
                z: 0.0,
            },
            orientation: fx::Quaternion::from_yaw(p.yaw),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_foxglove_scan_maps_to_the_model() {
        let s = fx::LaserScan {
            timestamp: fx::Timestamp { sec: 3, nsec: 5 },
            frame_id: "/base_link".into(),
            pose: fx::Pose {
                position: fx::Vector3 {
                    x: 0.2,
                    y: -0.1,
                    z: 0.3,
                },
                orientation: fx::Quaternion::from_yaw(0.5),
            },
            start_angle: -1.0,
            end_angle: 1.0,
            ranges: vec![1.0, 2.0, f64::INFINITY, 4.0, 5.0],
            intensities: vec![],
        };
        for (decoder, bytes) in [
            (Decoder::Json, json::encode_laser_scan(&s)),
            (
                Decoder::Protobuf(&ProtoDecoder::builtin(fx::LASER_SCAN).unwrap()),
                fx::proto::encode_laser_scan(&s),
            ),
        ] {
            let scan = decode_scan(decoder, &bytes).unwrap();
            assert_eq!(scan.stamp, 3_000_000_005);
            assert_eq!(scan.frame_id, "base_link");
            assert!((scan.beams.angle_increment - 0.5).abs() < 1e-15);
            assert_eq!(scan.beams.range_max, f64::INFINITY);
            assert_eq!(scan.ranges[2], f32::INFINITY);
            assert!((yaw(&scan.frame_from_laser) - 0.5).abs() < 1e-12);
            assert!((scan.frame_from_laser.translation.x - 0.2).abs() < 1e-12);
        }
    }

    #[test]
    fn poses_and_transforms_decode() {
        let p = fx::PosesInFrame {
            timestamp: fx::Timestamp { sec: 1, nsec: 0 },
            frame_id: "/odom".into(),
            poses: vec![fx::Pose::default(), fox_pose(&pose(1.0, 2.0, 0.25))],
        };
        let d = decode(
            Decoder::Json,
            MessageKind::PosesInFrame,
            &json::encode_poses_in_frame(&p),
        )
        .unwrap();
        let Decoded::Pose(p) = d else { panic!("{d:?}") };
        assert_eq!(p.frame_id, "odom");
        assert!((p.pose.translation.y - 2.0).abs() < 1e-12 && (yaw(&p.pose) - 0.25).abs() < 1e-12);
        let empty = fx::PosesInFrame::default();
        assert!(decode(
            Decoder::Json,
            MessageKind::PosesInFrame,
            &json::encode_poses_in_frame(&empty)
        )
        .is_err());
    }

    #[test]
    fn json_outputs_are_finite() {
        let c = Corrected {
            alignment: crate::core::correct::Alignment {
                detections: 1,
                pairs: 0,
                transform: Err(crate::core::estimate::NoTransform::TooFewPairs),
                residual_rms: f64::NAN,
                spread_sq: 0.0,
                landmark_centroid: crate::core::geometry::Point::origin(),
                paired: vec![None],
            },
            predicted: Pose2::identity(),
            map_from_child: Pose2::identity(),
            map_from_odom: Pose2::identity(),
            detections_map: vec![crate::core::geometry::Point::origin()],
            status: crate::core::correct::Status::TooFewPairs,
            outliers: 0,
            covariance: [0.0; 36],
        };
        let text = String::from_utf8(encode_alignment(Encoding::Json, 0, "map", &c)).unwrap();
        assert!(!text.contains("NaN"), "{text}");
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["residual_rms"], 0.0);
    }
}
