//! Plain Rust structs for the ROS 2 messages posefix reads and writes, with their CDR
//! [`Encode`] / [`Decode`] impls and the [`Message`] trait (`encode` / `decode` of a whole
//! payload). Field order and types follow the `.msg` files in `schemas/ros2/`.

use super::cdr::{CdrReader, CdrWriter, Decode, DecodeError, Encode};
use super::schema;

/// A whole ROS 2 message: CDR payload with encapsulation header in and out.
pub trait Message: Encode + Decode {
    /// Schema name, `pkg/msg/Type`.
    const TYPE_NAME: &'static str;

    /// CDR payload, little-endian, with the 4-byte encapsulation header.
    fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.encode_cdr(&mut w);
        w.finish()
    }

    /// [`Message::encode`], appended to `out` (a chunk being built).
    fn encode_into(&self, out: &mut Vec<u8>) {
        let mut w = CdrWriter::append_to(std::mem::take(out));
        self.encode_cdr(&mut w);
        *out = w.finish();
    }

    /// Decodes a payload (LE or BE); trailing bytes (DDS padding) are ignored.
    fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let short = Self::TYPE_NAME
            .rsplit('/')
            .next()
            .unwrap_or(Self::TYPE_NAME);
        Self::decode_cdr(&mut CdrReader::new(bytes, short)?)
    }

    /// Full `ros2msg` definition for the MCAP Schema record.
    fn definition() -> String {
        schema::definition(Self::TYPE_NAME).expect("every Message has an embedded definition")
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// `None` if the seconds do not fit in `i32` (after 2038-01-19).
    pub fn from_nanos(nanos: u64) -> Option<Self> {
        let sec = i32::try_from(nanos / 1_000_000_000).ok()?;
        Some(Self {
            sec,
            nanosec: (nanos % 1_000_000_000) as u32,
        })
    }

    /// `None` for times before the epoch (negative `sec`).
    pub fn to_nanos(&self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        Some(sec * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`. Defaults to the identity (`w = 1`), as in ROS 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseWithCovariance`; covariance is 6x6 row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `geometry_msgs/msg/PoseWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `geometry_msgs/msg/PointStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointStamped {
    pub header: Header,
    pub point: Point,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovariance`; covariance is 6x6 row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `sensor_msgs/msg/LaserScan`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LaserScan {
    pub header: Header,
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
    pub intensities: Vec<f32>,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `nav_msgs/msg/Odometry`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// `posefix_msgs/msg/Alignment`: per-scan result of the landmark alignment.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Alignment {
    pub header: Header,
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
    /// Pairs used in the estimate (as `pairs`). Appended after `residual_rms`, as is
    /// `outliers`, so that readers of the older definition still read the prefix; a message of
    /// that definition (which ends at `residual_rms`) decodes with both 0.
    pub inliers: u32,
    /// Detections near a landmark whose pairing was rejected as inconsistent.
    pub outliers: u32,
    /// Per detection, the index in the map of the landmark it was paired with, -1 where it
    /// was not paired. Appended after `outliers`; a message of a definition before it (which
    /// ends at `outliers` or at `residual_rms`) decodes with it empty.
    pub landmarks: Vec<i32>,
}

/// The status codes, [`crate::core::correct::Status::code`] of each status.
impl Alignment {
    /// Landmarks were paired and the pose corrected with them.
    pub const STATUS_CORRECTED: u8 = 0;
    /// The lecture's method: fewer than two pairs; the pose is the prediction.
    pub const STATUS_TOO_FEW_PAIRS: u8 = 1;
    /// The lecture's method: the pairs did not determine a transform.
    pub const STATUS_DEGENERATE: u8 = 2;
    /// The robust method: no usable landmark; the pose is the odometry's prediction.
    pub const STATUS_PREDICTED: u8 = 3;
    /// The robust method: the track is lost; the pose is dead reckoning.
    pub const STATUS_LOST: u8 = 4;
    /// The robust method: tracking (re)started at this scan.
    pub const STATUS_RELOCALIZED: u8 = 5;
}

// ---- CDR impls: one `Encode`, one `Decode`, one `Message` per type, fields in schema order ----

/// Smallest encoding of a `TransformStamped` (empty strings, no padding), for count checks.
const MIN_TRANSFORM_STAMPED_BYTES: usize = 4 + 4 + 5 + 5 + 7 * 8;

impl Encode for Time {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
}
impl Decode for Time {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            sec: r.field("sec", |r| r.i32())?,
            nanosec: r.field("nanosec", |r| r.u32())?,
        })
    }
}
impl Message for Time {
    const TYPE_NAME: &'static str = schema::TIME;
}

impl Encode for Header {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.stamp);
        w.string(&self.frame_id);
    }
}
impl Decode for Header {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            stamp: r.value("stamp")?,
            frame_id: r.field("frame_id", |r| r.string())?,
        })
    }
}
impl Message for Header {
    const TYPE_NAME: &'static str = schema::HEADER;
}

impl Encode for Point {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.array_f64(&[self.x, self.y, self.z]);
    }

    fn encode_seq(items: &[Self], w: &mut CdrWriter) {
        w.fixed_seq::<24, _>(items, 8, |p, out| {
            for (out, v) in out.chunks_exact_mut(8).zip([p.x, p.y, p.z]) {
                out.copy_from_slice(&v.to_le_bytes());
            }
        });
    }
}
impl Decode for Point {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let [x, y, z] = r.array_f64()?;
        Ok(Self { x, y, z })
    }
}
impl Message for Point {
    const TYPE_NAME: &'static str = schema::POINT;
}

impl Encode for Vector3 {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.array_f64(&[self.x, self.y, self.z]);
    }
}
impl Decode for Vector3 {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let [x, y, z] = r.array_f64()?;
        Ok(Self { x, y, z })
    }
}
impl Message for Vector3 {
    const TYPE_NAME: &'static str = schema::VECTOR3;
}

impl Encode for Quaternion {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.array_f64(&[self.x, self.y, self.z, self.w]);
    }
}
impl Decode for Quaternion {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let [x, y, z, w] = r.array_f64()?;
        Ok(Self { x, y, z, w })
    }
}
impl Message for Quaternion {
    const TYPE_NAME: &'static str = schema::QUATERNION;
}

impl Encode for Pose {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.position);
        w.value(&self.orientation);
    }
}
impl Decode for Pose {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            position: r.value("position")?,
            orientation: r.value("orientation")?,
        })
    }
}
impl Message for Pose {
    const TYPE_NAME: &'static str = schema::POSE;
}

impl Encode for PoseWithCovariance {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.pose);
        w.array_f64(&self.covariance);
    }
}
impl Decode for PoseWithCovariance {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            pose: r.value("pose")?,
            covariance: r.field("covariance", |r| r.array_f64())?,
        })
    }
}
impl Message for PoseWithCovariance {
    const TYPE_NAME: &'static str = schema::POSE_WITH_COVARIANCE;
}

impl Encode for PoseWithCovarianceStamped {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.value(&self.pose);
    }
}
impl Decode for PoseWithCovarianceStamped {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            pose: r.value("pose")?,
        })
    }
}
impl Message for PoseWithCovarianceStamped {
    const TYPE_NAME: &'static str = schema::POSE_WITH_COVARIANCE_STAMPED;
}

impl Encode for PoseStamped {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.value(&self.pose);
    }
}
impl Decode for PoseStamped {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            pose: r.value("pose")?,
        })
    }
}
impl Message for PoseStamped {
    const TYPE_NAME: &'static str = schema::POSE_STAMPED;
}

impl Encode for PointStamped {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.value(&self.point);
    }
}
impl Decode for PointStamped {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            point: r.value("point")?,
        })
    }
}
impl Message for PointStamped {
    const TYPE_NAME: &'static str = schema::POINT_STAMPED;
}

impl Encode for Transform {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.translation);
        w.value(&self.rotation);
    }
}
impl Decode for Transform {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            translation: r.value("translation")?,
            rotation: r.value("rotation")?,
        })
    }
}
impl Message for Transform {
    const TYPE_NAME: &'static str = schema::TRANSFORM;
}

impl Encode for TransformStamped {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.string(&self.child_frame_id);
        w.value(&self.transform);
    }
}
impl Decode for TransformStamped {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            child_frame_id: r.field("child_frame_id", |r| r.string())?,
            transform: r.value("transform")?,
        })
    }
}
impl Message for TransformStamped {
    const TYPE_NAME: &'static str = schema::TRANSFORM_STAMPED;
}

impl Encode for Twist {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.linear);
        w.value(&self.angular);
    }
}
impl Decode for Twist {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            linear: r.value("linear")?,
            angular: r.value("angular")?,
        })
    }
}
impl Message for Twist {
    const TYPE_NAME: &'static str = schema::TWIST;
}

impl Encode for TwistWithCovariance {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.twist);
        w.array_f64(&self.covariance);
    }
}
impl Decode for TwistWithCovariance {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            twist: r.value("twist")?,
            covariance: r.field("covariance", |r| r.array_f64())?,
        })
    }
}
impl Message for TwistWithCovariance {
    const TYPE_NAME: &'static str = schema::TWIST_WITH_COVARIANCE;
}

impl Encode for LaserScan {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.f32(self.angle_min);
        w.f32(self.angle_max);
        w.f32(self.angle_increment);
        w.f32(self.time_increment);
        w.f32(self.scan_time);
        w.f32(self.range_min);
        w.f32(self.range_max);
        w.seq_f32(&self.ranges);
        w.seq_f32(&self.intensities);
    }
}
impl Decode for LaserScan {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            angle_min: r.field("angle_min", |r| r.f32())?,
            angle_max: r.field("angle_max", |r| r.f32())?,
            angle_increment: r.field("angle_increment", |r| r.f32())?,
            time_increment: r.field("time_increment", |r| r.f32())?,
            scan_time: r.field("scan_time", |r| r.f32())?,
            range_min: r.field("range_min", |r| r.f32())?,
            range_max: r.field("range_max", |r| r.f32())?,
            ranges: r.field("ranges", |r| r.seq_f32())?,
            intensities: r.field("intensities", |r| r.seq_f32())?,
        })
    }
}
impl Message for LaserScan {
    const TYPE_NAME: &'static str = schema::LASER_SCAN;
}

impl Encode for JointState {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.seq_string(&self.name);
        w.seq_f64(&self.position);
        w.seq_f64(&self.velocity);
        w.seq_f64(&self.effort);
    }
}
impl Decode for JointState {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            name: r.field("name", |r| r.seq_string())?,
            position: r.field("position", |r| r.seq_f64())?,
            velocity: r.field("velocity", |r| r.seq_f64())?,
            effort: r.field("effort", |r| r.seq_f64())?,
        })
    }
}
impl Message for JointState {
    const TYPE_NAME: &'static str = schema::JOINT_STATE;
}

impl Encode for Odometry {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.string(&self.child_frame_id);
        w.value(&self.pose);
        w.value(&self.twist);
    }
}
impl Decode for Odometry {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        Ok(Self {
            header: r.value("header")?,
            child_frame_id: r.field("child_frame_id", |r| r.string())?,
            pose: r.value("pose")?,
            twist: r.value("twist")?,
        })
    }
}
impl Message for Odometry {
    const TYPE_NAME: &'static str = schema::ODOMETRY;
}

impl Encode for TfMessage {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.seq(&self.transforms);
    }
}
impl Decode for TfMessage {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let transforms = r.field("transforms", |r| {
            r.seq::<TransformStamped>("TransformStamped", MIN_TRANSFORM_STAMPED_BYTES)
        })?;
        Ok(Self { transforms })
    }
}
impl Message for TfMessage {
    const TYPE_NAME: &'static str = schema::TF_MESSAGE;
}

impl Encode for Alignment {
    fn encode_cdr(&self, w: &mut CdrWriter) {
        w.value(&self.header);
        w.u8(self.status);
        w.u32(self.detections);
        w.u32(self.pairs);
        w.bool(self.has_transform);
        for v in [
            self.scale,
            self.cos,
            self.sin,
            self.tx,
            self.ty,
            self.residual_rms,
        ] {
            w.f64(v);
        }
        w.u32(self.inliers);
        w.u32(self.outliers);
        w.seq_i32(&self.landmarks);
    }
}
impl Decode for Alignment {
    fn decode_cdr(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let mut a = Self {
            header: r.value("header")?,
            status: r.field("status", |r| r.u8())?,
            detections: r.field("detections", |r| r.u32())?,
            pairs: r.field("pairs", |r| r.u32())?,
            has_transform: r.field("has_transform", |r| r.bool())?,
            scale: r.field("scale", |r| r.f64())?,
            cos: r.field("cos", |r| r.f64())?,
            sin: r.field("sin", |r| r.f64())?,
            tx: r.field("tx", |r| r.f64())?,
            ty: r.field("ty", |r| r.f64())?,
            residual_rms: r.field("residual_rms", |r| r.f64())?,
            inliers: 0,
            outliers: 0,
            landmarks: Vec::new(),
        };
        // a message of the definition before the counts ends here
        if r.remaining() > 0 {
            a.inliers = r.field("inliers", |r| r.u32())?;
            a.outliers = r.field("outliers", |r| r.u32())?;
        }
        // and one of the definition before the landmarks here
        if r.remaining() > 0 {
            a.landmarks = r.field("landmarks", |r| r.seq_i32())?;
        }
        Ok(a)
    }
}
impl Message for Alignment {
    const TYPE_NAME: &'static str = schema::ALIGNMENT;
}

#[cfg(test)]
mod tests {
    use super::super::cdr::DecodeErrorKind;
    use super::*;

    fn header(frame: &str) -> Header {
        Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789,
            },
            frame_id: frame.into(),
        }
    }

    fn cov(seed: f64) -> [f64; 36] {
        std::array::from_fn(|i| seed + i as f64)
    }

    fn pose() -> Pose {
        Pose {
            position: Point {
                x: 1.0,
                y: -2.0,
                z: 0.5,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.6,
                w: 0.8,
            },
        }
    }

    fn transform_stamped(child: &str) -> TransformStamped {
        TransformStamped {
            header: header("odom"),
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 {
                    x: 0.1,
                    y: 0.2,
                    z: 0.3,
                },
                rotation: Quaternion::default(),
            },
        }
    }

    #[test]
    fn encode_into_appends_the_same_payload_after_any_prefix() {
        // a chunk's record header ends at any offset: the padding counts from the payload's own
        // start, so the bytes must be exactly those of encode()
        let m = PoseWithCovarianceStamped {
            header: header("map"),
            pose: PoseWithCovariance {
                pose: pose(),
                covariance: cov(0.5),
            },
        };
        let alone = m.encode();
        for prefix in 0..9 {
            let mut out = vec![0xAB; prefix];
            m.encode_into(&mut out);
            assert_eq!(&out[..prefix], &vec![0xAB; prefix][..]);
            assert_eq!(&out[prefix..], &alone[..], "after {prefix} bytes");
        }
    }

    fn scan() -> LaserScan {
        LaserScan {
            header: header("laser"),
            angle_min: -1.5,
            angle_max: 1.5,
            angle_increment: 0.01,
            time_increment: 1e-5,
            scan_time: 0.1,
            range_min: 0.05,
            range_max: 30.0,
            ranges: (0..300).map(|i| i as f32 * 0.1).collect(),
            intensities: vec![1.0, 2.0, 3.0],
        }
    }

    fn twist_cov() -> TwistWithCovariance {
        TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: 0.5,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.1,
                },
            },
            covariance: cov(100.0),
        }
    }

    fn round_trip<T: Message + PartialEq + std::fmt::Debug>(v: T) {
        round_trip_but(v, &[])
    }

    /// [`round_trip`], where a cut of one of `older` bytes from the end is the message of an
    /// older definition (which fields were appended to), and decodes.
    fn round_trip_but<T: Message + PartialEq + std::fmt::Debug>(v: T, older: &[usize]) {
        let bytes = v.encode();
        assert_eq!(bytes[..4], [0, 1, 0, 0]);
        assert_eq!(T::decode(&bytes).unwrap(), v, "{}", T::TYPE_NAME);
        // Truncation anywhere is an error, never a panic.
        for cut in 0..bytes.len() {
            if older.iter().any(|&n| cut == bytes.len() - n) {
                assert!(T::decode(&bytes[..cut]).is_ok(), "{}", T::TYPE_NAME);
                continue;
            }
            assert!(
                T::decode(&bytes[..cut]).is_err(),
                "{} cut at {cut}",
                T::TYPE_NAME
            );
        }
        // DDS may pad payloads to a multiple of 4; trailing bytes are ignored.
        let mut padded = bytes.clone();
        padded.extend_from_slice(&[0, 0, 0]);
        assert_eq!(T::decode(&padded).unwrap(), v);
        // The definition exists and is the standard one.
        schema::check_standard(T::TYPE_NAME, &T::definition()).unwrap();
    }

    #[test]
    fn every_type_round_trips() {
        round_trip(Time {
            sec: -5,
            nanosec: 999_999_999,
        });
        round_trip(header("map"));
        round_trip(header(""));
        round_trip(pose().position);
        round_trip(pose().orientation);
        round_trip(Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        });
        round_trip(pose());
        round_trip(PoseWithCovariance {
            pose: pose(),
            covariance: cov(0.0),
        });
        round_trip(PoseWithCovarianceStamped {
            header: header("map"),
            pose: PoseWithCovariance {
                pose: pose(),
                covariance: cov(1.0),
            },
        });
        round_trip(PoseStamped {
            header: header("map"),
            pose: pose(),
        });
        round_trip(PointStamped {
            header: header("map"),
            point: pose().position,
        });
        round_trip(transform_stamped("base_link").transform);
        round_trip(transform_stamped("base_link"));
        round_trip(twist_cov().twist);
        round_trip(twist_cov());
        round_trip(scan());
        round_trip(LaserScan {
            ranges: vec![],
            intensities: vec![],
            ..scan()
        });
        round_trip(JointState {
            header: header("j"),
            name: vec!["wheel_left".into(), "wheel_right".into(), "é".into()],
            position: vec![1.0, 2.0, 3.0],
            velocity: vec![],
            effort: vec![0.5],
        });
        round_trip(Odometry {
            header: header("odom"),
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: pose(),
                covariance: cov(2.0),
            },
            twist: twist_cov(),
        });
        round_trip(TfMessage {
            transforms: vec![transform_stamped("a"), transform_stamped("base_footprint")],
        });
        round_trip(TfMessage::default());
        // the older definitions ended at residual_rms, before inliers and outliers (8 bytes),
        // and at outliers, before the landmarks (the count and 4 bytes each)
        let older = |landmarks: usize| [4 + 4 * landmarks, 4 + 4 * landmarks + 8];
        round_trip_but(
            Alignment {
                header: header("map"),
                status: Alignment::STATUS_DEGENERATE,
                detections: 7,
                pairs: 3,
                has_transform: true,
                scale: 1.0,
                cos: 0.8,
                sin: 0.6,
                tx: -1.25,
                ty: 4.5,
                residual_rms: 0.01,
                inliers: 3,
                outliers: 2,
                landmarks: vec![4, -1, 0, -1, -1, 2, -1],
            },
            &older(7),
        );
        for status in [
            Alignment::STATUS_PREDICTED,
            Alignment::STATUS_LOST,
            Alignment::STATUS_RELOCALIZED,
        ] {
            round_trip_but(
                Alignment {
                    header: header("map"),
                    status,
                    detections: 9,
                    inliers: 4,
                    outliers: u32::MAX,
                    landmarks: vec![-1; 9],
                    ..Default::default()
                },
                &older(9),
            );
        }
    }

    #[test]
    fn header_bytes_are_exact() {
        let h = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "map".into(),
        };
        assert_eq!(
            h.encode(),
            [0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0]
        );
    }

    #[test]
    fn alignment_pads_float64_after_uint8_and_bool() {
        let a = Alignment {
            header: Header::default(),
            status: 1,
            detections: 2,
            pairs: 3,
            has_transform: true,
            scale: 0.5,
            ..Default::default()
        };
        let bytes = a.encode();
        // header: sec 4..8, nanosec 8..12, len 12..16, NUL 16; status 17; pad to 20;
        // detections 20..24; pairs 24..28; has_transform 28; pad 29..36 (8-aligned from 4);
        // scale 36..44.
        assert_eq!(bytes[16..21], [0, 1, 0, 0, 2]);
        assert_eq!(bytes[28..36], [1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(bytes[36..44], 0.5f64.to_le_bytes());
        // residual_rms ends at 84, inliers, outliers and the landmarks' count follow it
        // without padding
        assert_eq!(bytes.len(), 36 + 6 * 8 + 2 * 4 + 4);
    }

    #[test]
    fn alignment_appends_the_counts_and_the_landmarks_after_the_older_definitions() {
        let a = Alignment {
            header: header("map"),
            status: Alignment::STATUS_LOST,
            detections: 6,
            pairs: 4,
            has_transform: false,
            residual_rms: 0.25,
            inliers: 4,
            outliers: 2,
            landmarks: vec![3, -1, 0, 7, -1, 1],
            ..Default::default()
        };
        let bytes = a.encode();
        let n = bytes.len();
        // the landmarks last: their count, then each as an int32
        let m = n - 4 - 6 * 4;
        assert_eq!(bytes[m - 8..m - 4], 4u32.to_le_bytes());
        assert_eq!(bytes[m - 4..m], 2u32.to_le_bytes());
        assert_eq!(bytes[m..m + 4], 6u32.to_le_bytes());
        assert_eq!(bytes[m + 4..m + 8], 3i32.to_le_bytes());
        assert_eq!(bytes[m + 8..m + 12], (-1i32).to_le_bytes());
        assert_eq!(bytes[n - 4..], 1i32.to_le_bytes());
        // the definition before the landmarks: its message is the prefix, decoding without them
        let before_landmarks = Alignment::decode(&bytes[..m]).unwrap();
        assert_eq!(
            before_landmarks,
            Alignment {
                landmarks: Vec::new(),
                ..a.clone()
            }
        );
        // the definition before the counts: also a prefix, both counts 0
        let older = Alignment::decode(&bytes[..m - 8]).unwrap();
        assert_eq!(
            older,
            Alignment {
                inliers: 0,
                outliers: 0,
                landmarks: Vec::new(),
                ..a.clone()
            }
        );
        // a message cut inside the new fields is an error, not a 0 or an empty list
        let e = Alignment::decode(&bytes[..m - 2]).unwrap_err();
        assert_eq!(e.path, "Alignment.outliers");
        let e = Alignment::decode(&bytes[..m + 2]).unwrap_err();
        assert!(e.path.starts_with("Alignment.landmarks"), "{}", e.path);
        let e = Alignment::decode(&bytes[..n - 2]).unwrap_err();
        assert!(e.path.starts_with("Alignment.landmarks"), "{}", e.path);
    }

    #[test]
    fn huge_laser_scan_errors_without_allocating() {
        let mut s = scan();
        s.ranges = vec![1.0; 650];
        s.intensities.clear();
        let mut bytes = s.encode();
        // ranges count sits right after range_max.
        let count_at = 4 + 4 + 4 + 4 + 6 + 2 + 7 * 4; // header, "laser\0" + pad, 7 floats
        assert_eq!(bytes[count_at..count_at + 4], 650u32.to_le_bytes());
        bytes[count_at..count_at + 4].copy_from_slice(&1_000_000_000u32.to_le_bytes());
        let e = LaserScan::decode(&bytes).unwrap_err();
        assert_eq!(e.path, "LaserScan.ranges");
        assert_eq!(
            e.to_string(),
            format!(
                "LaserScan.ranges: 1000000000 float32 elements need 4000000000 bytes at offset {}, only {} left",
                count_at + 4,
                bytes.len() - count_at - 4
            )
        );
    }

    #[test]
    fn truncation_messages_name_the_field() {
        let bytes = scan().encode();
        let e = LaserScan::decode(&bytes[..10]).unwrap_err();
        assert_eq!(e.path, "LaserScan.header.stamp.nanosec");
        assert!(
            matches!(
                e.kind,
                DecodeErrorKind::Truncated {
                    needed: 4,
                    left: 2,
                    ..
                }
            ),
            "{e}"
        );
        let e = LaserScan::decode(&bytes[..1]).unwrap_err();
        assert!(
            matches!(e.kind, DecodeErrorKind::Encapsulation { .. }),
            "{e}"
        );
    }

    #[test]
    fn big_endian_laser_scan() {
        // Header {sec 1, nanosec 2, frame "a"}, 7 floats of 1.0, ranges [2.0], intensities [].
        let mut b = vec![
            0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 2, b'a', 0, 0, 0,
        ];
        for _ in 0..7 {
            b.extend_from_slice(&1.0f32.to_be_bytes());
        }
        b.extend_from_slice(&1u32.to_be_bytes());
        b.extend_from_slice(&2.0f32.to_be_bytes());
        b.extend_from_slice(&0u32.to_be_bytes());
        let s = LaserScan::decode(&b).unwrap();
        assert_eq!(s.header.stamp, Time { sec: 1, nanosec: 2 });
        assert_eq!(s.header.frame_id, "a");
        assert_eq!((s.range_max, s.ranges.as_slice()), (1.0, &[2.0f32][..]));
    }

    #[test]
    fn huge_tf_message_count_errors() {
        let mut bytes = TfMessage {
            transforms: vec![transform_stamped("x")],
        }
        .encode();
        bytes[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = TfMessage::decode(&bytes).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("TFMessage.transforms: 4294967295 TransformStamped elements"),
            "{e}"
        );
    }

    #[test]
    fn time_nanos() {
        let t = Time::from_nanos(1_700_000_000_123_456_789).unwrap();
        assert_eq!(
            t,
            Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789
            }
        );
        assert_eq!(t.to_nanos(), Some(1_700_000_000_123_456_789));
        assert_eq!(Time::from_nanos(u64::MAX), None);
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_nanos(),
            None
        );
        assert_eq!(Time::default().to_nanos(), Some(0));
    }

    #[test]
    fn defaults() {
        assert_eq!(Quaternion::default().w, 1.0);
        assert_eq!(Odometry::default().pose.covariance, [0.0; 36]);
    }
}
