//! The ROS 2 family: which schemas mean what, decoding them into [`crate::core::model`] values,
//! and the messages of the ROS 2 [`super::Encoder`]: posefix's results (REP-105 frames, `cdr`)
//! and the scans and poses `posefix simulate` writes.

use super::encode::{Frames, OdometryValues, PlanarPose, ScanValues};
use super::{AlignmentRecord, DecodeError, MessageKind};
use crate::codec::ros2::{
    self as msg, Alignment, Header, JointState, LaserScan, Message, Odometry, Pose, PoseStamped,
    PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, TfMessage, Time, Transform,
    TransformStamped, Twist, TwistWithCovariance, Vector3,
};
use crate::core::correct::Corrected;
use crate::core::detect::BeamGeometry;
use crate::core::geometry::{pose, quaternion_from_yaw, yaw, yaw_from_quaternion, Point, Pose2};
use crate::core::model::{
    isometry_3d, PoseInFrame, Scan, StampedPose, StampedTransform, TruthSample,
};
use crate::core::odometry::{OdomSample, WheelSample};
use crate::core::tf::normalize_frame;

/// The kind of a channel, by its schema name (`pkg/msg/Type` or `pkg/Type`) and encodings.
pub fn kind_of(
    schema_name: &str,
    schema_encoding: &str,
    message_encoding: &str,
) -> Option<MessageKind> {
    if schema_encoding != msg::SCHEMA_ENCODING || message_encoding != msg::MESSAGE_ENCODING {
        return None;
    }
    let kind = match msg::normalize_type_name(schema_name).as_str() {
        msg::LASER_SCAN => MessageKind::LaserScan,
        msg::ODOMETRY => MessageKind::Odometry,
        msg::JOINT_STATE => MessageKind::JointState,
        msg::POSE_WITH_COVARIANCE_STAMPED => MessageKind::PoseWithCovarianceStamped,
        msg::POINT_STAMPED => MessageKind::PointStamped,
        msg::POSE_STAMPED => MessageKind::PoseStamped,
        msg::TF_MESSAGE => MessageKind::TfMessage,
        _ => return None,
    };
    Some(kind)
}

/// The ROS 2 type name (`pkg/msg/Type`) of a kind; `None` for a Foxglove kind.
pub fn type_name(kind: MessageKind) -> Option<&'static str> {
    Some(match kind {
        MessageKind::LaserScan => msg::LASER_SCAN,
        MessageKind::Odometry => msg::ODOMETRY,
        MessageKind::JointState => msg::JOINT_STATE,
        MessageKind::PoseWithCovarianceStamped => msg::POSE_WITH_COVARIANCE_STAMPED,
        MessageKind::PointStamped => msg::POINT_STAMPED,
        MessageKind::PoseStamped => msg::POSE_STAMPED,
        MessageKind::TfMessage => msg::TF_MESSAGE,
        MessageKind::Alignment => msg::ALIGNMENT,
        _ => return None,
    })
}

/// Checks that an input's definition of a type we decode is the standard one, so that a
/// changed definition is rejected rather than misread.
pub fn check_definition(kind: MessageKind, schema_data: &[u8]) -> Result<(), DecodeError> {
    let name = type_name(kind).ok_or_else(|| DecodeError::wrong_kind(kind, "a ROS 2 type"))?;
    let text = std::str::from_utf8(schema_data)
        .map_err(|e| DecodeError::Definition(format!("{name}: schema text is not UTF-8: {e}")))?;
    match kind {
        // posefix's own diagnostics, in a log of an older posefix too
        MessageKind::Alignment => {
            msg::check_standard_or_older(name, text, msg::ALIGNMENT_OLDER_FIELDS)
        }
        _ => msg::check_standard(name, text),
    }
    .map_err(DecodeError::Definition)
}

fn stamp_of(stamp: &Time, what: &'static str) -> Result<u64, DecodeError> {
    stamp.to_nanos().ok_or(DecodeError::BeforeEpoch {
        what,
        sec: stamp.sec,
        nanosec: stamp.nanosec,
    })
}

fn pose_of(p: &Pose) -> Pose2 {
    let q = &p.orientation;
    pose(
        p.position.x,
        p.position.y,
        yaw_from_quaternion(q.x, q.y, q.z, q.w),
    )
}

/// A std_msgs/Header read in place: the stamp and the frame id, borrowed.
fn header_in_place<'a>(r: &mut msg::CdrReader<'a>) -> Result<(Time, &'a str), msg::DecodeError> {
    r.field("header", |r| {
        Ok((r.value("stamp")?, r.field("frame_id", |r| r.str())?))
    })
}

/// Decodes a LaserScan, checking its beam geometry. Reads the fields in place: the frame id
/// borrowed, the intensities checked for length but not read (posefix does not use them).
pub fn decode_scan(data: &[u8]) -> Result<Scan, DecodeError> {
    let mut r = msg::CdrReader::new(data, "LaserScan")?;
    let (stamp, frame_id) = r.field("header", |r| {
        Ok((r.value::<Time>("stamp")?, r.field("frame_id", |r| r.str())?))
    })?;
    let mut f32s = [0f32; 7];
    for (v, name) in f32s.iter_mut().zip([
        "angle_min",
        "angle_max",
        "angle_increment",
        "time_increment",
        "scan_time",
        "range_min",
        "range_max",
    ]) {
        *v = r.field(name, |r| r.f32())?;
    }
    let [angle_min, angle_max, angle_increment, _, _, range_min, range_max] = f32s;
    let ranges = r.field("ranges", |r| r.seq_f32())?;
    r.field("intensities", |r| r.skip_seq_f32())?;
    let stamp = stamp_of(&stamp, "LaserScan")?;
    let (amin, amax, inc) = (
        f64::from(angle_min),
        f64::from(angle_max),
        f64::from(angle_increment),
    );
    if !(amin.is_finite() && amax.is_finite() && inc.is_finite())
        || inc == 0.0
        || (amax - amin) * inc < 0.0
    {
        return Err(DecodeError::ScanAngles {
            what: "LaserScan",
            found: format!("angle_min {amin}, angle_max {amax}, angle_increment {inc}"),
        });
    }
    if !(range_min >= 0.0 && range_max >= range_min) {
        return Err(DecodeError::ScanRange {
            range_min,
            range_max,
        });
    }
    let beams = BeamGeometry {
        angle_min: amin,
        angle_increment: inc,
        range_min: f64::from(range_min),
        range_max: f64::from(range_max),
    };
    Ok(Scan {
        stamp,
        frame_id: normalize_frame(frame_id).to_owned(),
        frame_from_laser: Pose2::identity(),
        beams,
        ranges,
    })
}

/// Decodes an Odometry message into the odom-frame pose of its child frame.
pub fn decode_odometry(data: &[u8]) -> Result<OdomSample, DecodeError> {
    Ok(decode_odometry_of(data)?.0)
}

/// [`decode_odometry`], and the child frame (without a leading `/`): the base frame of the
/// robot, when the command line does not name it.
pub fn decode_odometry_of(data: &[u8]) -> Result<(OdomSample, String), DecodeError> {
    let (stamp, pose, child) = match odometry_in_place(data) {
        Some(fields) => fields,
        None => odometry_by_reader(data)?,
    };
    Ok((
        odom_sample((stamp, pose))?,
        normalize_frame(child).to_owned(),
    ))
}

fn odom_sample((stamp, pose): (Time, Pose)) -> Result<OdomSample, DecodeError> {
    Ok(OdomSample {
        stamp: stamp_of(&stamp, "Odometry")?,
        odom_from_child: pose_of(&pose),
    })
}

/// The stamp and pose of a well-formed little-endian Odometry, read at their offsets: a
/// payload is read this way several times per scan. Anything else (`None`) goes through
/// [`odometry_by_reader`], which names what is wrong; the two agree wherever this one answers.
fn odometry_in_place(data: &[u8]) -> Option<(Time, Pose, &str)> {
    // offsets and alignment count from the end of the encapsulation header
    let body = data.strip_prefix(&msg::CDR_LE_HEADER)?;
    let word = |at: usize| -> Option<[u8; 4]> { body.get(at..at + 4)?.try_into().ok() };
    let stamp = Time {
        sec: i32::from_le_bytes(word(0)?),
        nanosec: u32::from_le_bytes(word(4)?),
    };
    // frame_id, child_frame_id: a length, then that many bytes ending in NUL, UTF-8
    let mut at = 8;
    let mut child = "";
    for _ in 0..2 {
        let len = u32::from_le_bytes(word(at)?) as usize;
        let bytes = body.get(at + 4..(at + 4).checked_add(len)?)?;
        let (&nul, text) = bytes.split_last()?;
        if nul != 0 {
            return None;
        }
        child = std::str::from_utf8(text).ok()?;
        at = (at + 4 + len).next_multiple_of(4);
    }
    let at = at.next_multiple_of(8);
    let f = |k: usize| -> Option<f64> {
        let at = at + 8 * k;
        Some(f64::from_le_bytes(body.get(at..at + 8)?.try_into().ok()?))
    };
    let pose = Pose {
        position: msg::Point {
            x: f(0)?,
            y: f(1)?,
            z: f(2)?,
        },
        orientation: Quaternion {
            x: f(3)?,
            y: f(4)?,
            z: f(5)?,
            w: f(6)?,
        },
    };
    Some((stamp, pose, child))
}

/// The leading fields posefix uses, by the general reader: header, child frame, pose (not its
/// covariance, not the twist).
fn odometry_by_reader(data: &[u8]) -> Result<(Time, Pose, &str), DecodeError> {
    let mut r = msg::CdrReader::new(data, "Odometry")?;
    let (stamp, _) = header_in_place(&mut r)?;
    let child = r.field("child_frame_id", |r| r.str())?;
    let pose: Pose = r.field("pose", |r| r.value("pose"))?;
    Ok((stamp, pose, child))
}

/// Decodes a TFMessage into its transforms (frame ids without a leading `/`).
pub fn decode_tf(data: &[u8]) -> Result<Vec<StampedTransform>, DecodeError> {
    let m = TfMessage::decode(data)?;
    m.transforms
        .iter()
        .map(|t| {
            let q = &t.transform.rotation;
            Ok(StampedTransform {
                stamp: stamp_of(&t.header.stamp, "TFMessage")?,
                parent: normalize_frame(&t.header.frame_id).to_owned(),
                child: normalize_frame(&t.child_frame_id).to_owned(),
                parent_from_child: pose(
                    t.transform.translation.x,
                    t.transform.translation.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w),
                ),
                parent_from_child_3d: isometry_3d(
                    [
                        t.transform.translation.x,
                        t.transform.translation.y,
                        t.transform.translation.z,
                    ],
                    [q.x, q.y, q.z, q.w],
                ),
            })
        })
        .collect()
}

/// Decodes a JointState into the two wheel angles, found by joint name (or, without names, as
/// the first two positions).
pub fn decode_wheels(data: &[u8], left: &str, right: &str) -> Result<WheelSample, DecodeError> {
    let j = JointState::decode(data)?;
    let stamp = stamp_of(&j.header.stamp, "JointState")?;
    let position = |joint: &str, fallback: usize| -> Result<f64, DecodeError> {
        let index = if j.name.is_empty() {
            Some(fallback)
        } else {
            j.name.iter().position(|n| n == joint)
        };
        let found = index.and_then(|i| j.position.get(i)).copied();
        found
            .filter(|v| v.is_finite())
            .ok_or_else(|| DecodeError::NoJoint {
                joint: joint.to_owned(),
                names: j.name.clone(),
                positions: j.position.len(),
            })
    };
    Ok(WheelSample {
        stamp,
        left: position(left, 0)?,
        right: position(right, 1)?,
    })
}

/// Decodes a PoseWithCovarianceStamped (an `/initialpose`).
pub fn decode_pose_with_covariance(data: &[u8]) -> Result<StampedPose, DecodeError> {
    let p = PoseWithCovarianceStamped::decode(data)?;
    Ok(StampedPose {
        stamp: stamp_of(&p.header.stamp, "PoseWithCovarianceStamped")?,
        pose: pose_of(&p.pose.pose),
    })
}

/// Decodes the stamped pose of a PoseWithCovarianceStamped, PoseStamped, Odometry or
/// PointStamped (heading 0), whole, with its frame.
pub fn decode_pose_in_frame(kind: MessageKind, data: &[u8]) -> Result<PoseInFrame, DecodeError> {
    let (header, p) = match kind {
        MessageKind::PoseWithCovarianceStamped => {
            let m = PoseWithCovarianceStamped::decode(data)?;
            (m.header, m.pose.pose)
        }
        MessageKind::PoseStamped => {
            let m = PoseStamped::decode(data)?;
            (m.header, m.pose)
        }
        MessageKind::Odometry => {
            let m = Odometry::decode(data)?;
            (m.header, m.pose.pose)
        }
        MessageKind::PointStamped => {
            let m = msg::PointStamped::decode(data)?;
            let p = Pose {
                position: m.point,
                ..Pose::default()
            };
            (m.header, p)
        }
        other => return Err(DecodeError::wrong_kind(other, "a pose")),
    };
    Ok(PoseInFrame {
        stamp: stamp_of(&header.stamp, type_name(kind).unwrap_or_default())?,
        frame_id: normalize_frame(&header.frame_id).to_owned(),
        pose: pose_of(&p),
    })
}

/// Decodes posefix's posefix_msgs/msg/Alignment.
pub fn decode_alignment(data: &[u8]) -> Result<AlignmentRecord, DecodeError> {
    let a = Alignment::decode(data)?;
    let transform = [a.scale, a.cos, a.sin, a.tx, a.ty];
    Ok(AlignmentRecord::of(
        stamp_of(&a.header.stamp, "Alignment")?,
        a.status,
        [a.detections, a.pairs, a.inliers, a.outliers],
        a.has_transform.then_some(transform),
        a.residual_rms,
        &a.landmarks,
    ))
}

/// Decodes a ground-truth position from a PointStamped or PoseStamped.
pub fn decode_truth(kind: MessageKind, data: &[u8]) -> Result<TruthSample, DecodeError> {
    // in place: the header's stamp and the position (PointStamped's point, PoseStamped's
    // pose.position, both a Point right after the header)
    let (root, field) = match kind {
        MessageKind::PointStamped => ("PointStamped", "point"),
        MessageKind::PoseStamped => ("PoseStamped", "pose"),
        other => return Err(DecodeError::wrong_kind(other, "a ground-truth type")),
    };
    let mut r = msg::CdrReader::new(data, root)?;
    let (stamp, _) = header_in_place(&mut r)?;
    let p: msg::Point = match kind {
        MessageKind::PointStamped => r.value(field),
        // the orientation too: the whole message must be there, as a full decode requires
        _ => r.field(field, |r| {
            let position = r.value("position")?;
            r.value::<Quaternion>("orientation")?;
            Ok(position)
        }),
    }?;
    Ok(TruthSample {
        stamp: stamp_of(&stamp, "ground truth")?,
        position: Point::new(p.x, p.y),
    })
}

fn header(stamp: u64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp).unwrap_or_default(),
        frame_id: frame_id.into(),
    }
}

/// A geometry_msgs/Pose on the ground: at (x, y), turned by `yaw` about +z.
fn ground_pose(x: f64, y: f64, yaw: f64) -> Pose {
    let [qx, qy, qz, qw] = quaternion_from_yaw(yaw);
    Pose {
        position: msg::Point { x, y, z: 0.0 },
        orientation: Quaternion {
            x: qx,
            y: qy,
            z: qz,
            w: qw,
        },
    }
}

fn ros_pose(p: &Pose2) -> Pose {
    ground_pose(p.translation.x, p.translation.y, yaw(p))
}

/// `/posefix/pose`: the corrected map pose of the odometry's child frame, with the covariance
/// of the fit.
pub fn pose_message(stamp: u64, c: &Corrected, frames: &Frames<'_>) -> PoseWithCovarianceStamped {
    PoseWithCovarianceStamped {
        header: header(stamp, frames.map),
        pose: PoseWithCovariance {
            pose: ros_pose(&c.map_from_child),
            covariance: c.covariance,
        },
    }
}

/// `/tf`: map→odom after the scan.
pub fn tf_message(stamp: u64, c: &Corrected, frames: &Frames<'_>) -> TfMessage {
    let p = ros_pose(&c.map_from_odom);
    TfMessage {
        transforms: vec![TransformStamped {
            header: header(stamp, frames.map),
            child_frame_id: frames.odom.into(),
            transform: Transform {
                translation: Vector3 {
                    x: p.position.x,
                    y: p.position.y,
                    z: 0.0,
                },
                rotation: p.orientation,
            },
        }],
    }
}

/// `/posefix/alignment`: the per-scan diagnostics.
pub fn alignment_message(stamp: u64, frame_id: &str, c: &Corrected) -> Alignment {
    let a = &c.alignment;
    let status = c.status.code();
    let t = a.transform.ok();
    let t0 = t.unwrap_or(crate::core::estimate::Similarity {
        scale: 0.0,
        cos: 0.0,
        sin: 0.0,
        tx: 0.0,
        ty: 0.0,
    });
    Alignment {
        header: header(stamp, frame_id),
        status,
        detections: a.detections as u32,
        pairs: a.pairs as u32,
        has_transform: t.is_some(),
        scale: t0.scale,
        cos: t0.cos,
        sin: t0.sin,
        tx: t0.tx,
        ty: t0.ty,
        residual_rms: a.residual_rms,
        inliers: a.pairs as u32,
        outliers: c.outliers as u32,
        landmarks: super::landmark_codes(&a.paired),
    }
}

fn planar_pose(p: &PlanarPose<'_>) -> Pose {
    ground_pose(p.x, p.y, p.yaw)
}

/// A sensor_msgs/LaserScan without intensities.
pub fn laser_scan(stamp: u64, frame_id: &str, s: &ScanValues) -> Vec<u8> {
    LaserScan {
        header: header(stamp, frame_id),
        angle_min: s.angle_min,
        angle_max: s.angle_max,
        angle_increment: s.angle_increment,
        time_increment: s.time_increment,
        scan_time: s.scan_time,
        range_min: s.range_min,
        range_max: s.range_max,
        ranges: s.ranges.clone(),
        intensities: Vec::new(),
    }
    .encode()
}

/// A tf2_msgs/TFMessage of one transform: the pose `p` of `child` in `p.frame_id`.
pub fn transform(p: &PlanarPose<'_>, child: &str) -> Vec<u8> {
    let pose = planar_pose(p);
    TfMessage {
        transforms: vec![TransformStamped {
            header: header(p.stamp, p.frame_id),
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 {
                    x: pose.position.x,
                    y: pose.position.y,
                    z: 0.0,
                },
                rotation: pose.orientation,
            },
        }],
    }
    .encode()
}

/// A geometry_msgs/PoseStamped.
pub fn pose_stamped(p: &PlanarPose<'_>) -> Vec<u8> {
    PoseStamped {
        header: header(p.stamp, p.frame_id),
        pose: planar_pose(p),
    }
    .encode()
}

/// A geometry_msgs/PoseWithCovarianceStamped.
pub fn pose_with_covariance_stamped(p: &PlanarPose<'_>, covariance: [f64; 36]) -> Vec<u8> {
    PoseWithCovarianceStamped {
        header: header(p.stamp, p.frame_id),
        pose: PoseWithCovariance {
            pose: planar_pose(p),
            covariance,
        },
    }
    .encode()
}

/// A nav_msgs/Odometry: the pose and the planar twist, both with the covariance.
pub fn odometry(o: &OdometryValues<'_>) -> Vec<u8> {
    let (v, w) = o.velocity;
    Odometry {
        header: header(o.pose.stamp, o.pose.frame_id),
        child_frame_id: o.child_frame_id.into(),
        pose: PoseWithCovariance {
            pose: planar_pose(&o.pose),
            covariance: o.covariance,
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: v,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: w,
                },
            },
            covariance: o.covariance,
        },
    }
    .encode()
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// Reading at the offsets gives what the general reader gives, error text included: on
        /// well-formed messages with any frame names and on every truncation, flipped byte
        /// and big-endian header of them.
        #[test]
        fn odometry_in_place_agrees_with_the_reader(
            frame in "[a-z_/é]{0,12}",
            child in "[a-z_/]{0,12}",
            sec in proptest::num::i32::ANY,
            values in proptest::array::uniform7(-1e3f64..1e3),
            cut in proptest::num::usize::ANY,
            flip in proptest::num::usize::ANY,
            bits in 1u8..=255,
            mutation in 0u8..4,
        ) {
            let m = msg::Odometry {
                header: Header { stamp: Time { sec, nanosec: 999 }, frame_id: frame },
                child_frame_id: child,
                pose: PoseWithCovariance {
                    pose: Pose {
                        position: msg::Point { x: values[0], y: values[1], z: values[2] },
                        orientation: Quaternion { x: values[3], y: values[4], z: values[5], w: values[6] },
                    },
                    ..Default::default()
                },
                ..Default::default()
            };
            let mut data = m.encode();
            match mutation {
                0 => {}
                1 => data.truncate(cut % (data.len() + 1)),
                2 => { let k = flip % data.len(); data[k] ^= bits; }
                _ => data[..4].copy_from_slice(&msg::CDR_BE_HEADER),
            }
            proptest::prop_assert_eq!(
                decode_odometry_of(&data),
                odometry_by_reader(&data).and_then(|(stamp, pose, child)| {
                    Ok((odom_sample((stamp, pose))?, normalize_frame(child).to_owned()))
                })
            );
        }
    }
}
