//! Encoding in a family: the one [`Encoder`] that `posefix run` (pipeline/output.rs) and
//! `posefix simulate` write every family through.
//!
//! ```text
//! OUTPUT_CHANNELS   posefix's channels, once: topic, what they carry, latched
//! Encoder           per family: schema, channel metadata and message encoding of a channel;
//!                   the landmark map; the log messages simulate writes (scan, poses)
//! ScanEncoder       one batch of aligned scans into a chunk: pose, map→odom, alignment,
//!                   detections, path segment per scan
//! ```
//!
//! ROS 2 messages are written as CDR straight into the chunk, and its two markers are made once
//! per batch and set per scan; Foxglove messages are encoded into bytes and copied in.

use super::{foxglove, ros2, Family};
use crate::codec::foxglove as fx;
use crate::codec::ros2 as msg;
use crate::core::correct::Corrected;
use crate::core::geometry::Pose2;
use crate::io::mcap_writer::ChunkBuilder;
use crate::landmarks::LandmarkMap;
use crate::viz::{self, Detection, PathSegment};
use mcap::records::MessageHeader;
use std::borrow::Cow;
use std::collections::BTreeMap;

/// What an output channel of posefix carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Output {
    /// The corrected pose of the odometry's child frame.
    Pose,
    /// map→odom after each scan.
    Tf,
    /// The per-scan diagnostics.
    Alignment,
    /// The landmark map, once.
    Landmarks,
    /// Each scan's detections after the correction.
    Detections,
    /// The corrected path, a segment per scan.
    Path,
    /// The odometry alone, placed in the map frame by the initial pose: what the run corrected,
    /// for evo and Foxglove to compare without posefix.
    Odometry,
}

/// One output channel of posefix, the same in every family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputChannel {
    pub output: Output,
    pub topic: &'static str,
    /// Latched (ROS 2 QoS durability transient_local): a late subscriber gets the last one.
    pub latched: bool,
}

const fn channel(output: Output, topic: &'static str, latched: bool) -> OutputChannel {
    OutputChannel {
        output,
        topic,
        latched,
    }
}

pub const POSE_CHANNEL: OutputChannel = channel(Output::Pose, "/posefix/pose", false);
pub const TF_CHANNEL: OutputChannel = channel(Output::Tf, "/tf", false);
pub const ALIGNMENT_CHANNEL: OutputChannel =
    channel(Output::Alignment, "/posefix/alignment", false);
pub const LANDMARKS_CHANNEL: OutputChannel = channel(Output::Landmarks, viz::LANDMARKS_TOPIC, true);
pub const DETECTIONS_CHANNEL: OutputChannel =
    channel(Output::Detections, viz::DETECTIONS_TOPIC, false);
pub const PATH_CHANNEL: OutputChannel = channel(Output::Path, viz::PATH_TOPIC, false);
pub const ODOMETRY_CHANNEL: OutputChannel = channel(Output::Odometry, "/posefix/odometry", false);

/// posefix's output channels, in the order they are added to an output.
pub const OUTPUT_CHANNELS: [OutputChannel; 7] = [
    POSE_CHANNEL,
    TF_CHANNEL,
    ALIGNMENT_CHANNEL,
    LANDMARKS_CHANNEL,
    DETECTIONS_CHANNEL,
    PATH_CHANNEL,
    ODOMETRY_CHANNEL,
];

/// The channel ids of [`OUTPUT_CHANNELS`] in one output, in that order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChannelIds(pub [u16; 7]);

impl ChannelIds {
    pub fn of(&self, output: Output) -> u16 {
        self.0[output as usize]
    }
}

/// A Schema record's name, encoding and data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    pub name: &'static str,
    pub encoding: &'static str,
    pub data: Cow<'static, [u8]>,
}

/// The frames posefix's outputs are written in.
#[derive(Debug, Clone, Copy)]
pub struct Frames<'a> {
    pub map: &'a str,
    pub odom: &'a str,
}

/// The messages a log of the input side carries, as `posefix simulate` writes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    LaserScan,
    /// The wheel odometry (ROS 2 nav_msgs/Odometry; Foxglove PoseInFrame in the odom frame).
    Odometry,
    /// The ground truth (ROS 2 PoseStamped; Foxglove PoseInFrame in the map frame).
    Truth,
    /// The start pose (ROS 2 PoseWithCovarianceStamped; Foxglove PoseInFrame).
    InitialPose,
    /// A static transform, the laser's mount (ROS 2 TFMessage; Foxglove FrameTransform).
    StaticTransform,
}

/// A laser scan's values, in the ROS 2 LaserScan's types (Foxglove carries the angles from
/// `angle_min` to `angle_max` and the ranges, widened to f64).
#[derive(Debug, Clone, PartialEq)]
pub struct ScanValues {
    pub angle_min: f32,
    pub angle_max: f32,
    pub angle_increment: f32,
    pub time_increment: f32,
    pub scan_time: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<f32>,
}

/// A planar pose in a frame at a stamp: position and heading (not wrapped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarPose<'a> {
    pub stamp: u64,
    pub frame_id: &'a str,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// An odometry message's values: the pose of `child_frame_id`, the velocity over the period
/// that ends at the stamp and one covariance for both (ROS 2 only: Foxglove carries the pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryValues<'a> {
    pub pose: PlanarPose<'a>,
    pub child_frame_id: &'a str,
    /// Forward speed (m/s) and turn rate (rad/s).
    pub velocity: (f64, f64),
    pub covariance: [f64; 36],
}

/// How a family writes: schemas, channel metadata and messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoder {
    Ros2,
    FoxgloveJson,
    FoxgloveProtobuf,
}

impl From<Family> for Encoder {
    fn from(family: Family) -> Self {
        match family {
            Family::Ros2 => Encoder::Ros2,
            Family::FoxgloveJson => Encoder::FoxgloveJson,
            Family::FoxgloveProtobuf => Encoder::FoxgloveProtobuf,
        }
    }
}

impl Family {
    /// The encoder of the family.
    pub fn encoder(self) -> Encoder {
        Encoder::from(self)
    }
}

impl Encoder {
    pub fn family(self) -> Family {
        match self {
            Encoder::Ros2 => Family::Ros2,
            Encoder::FoxgloveJson => Family::FoxgloveJson,
            Encoder::FoxgloveProtobuf => Family::FoxgloveProtobuf,
        }
    }

    /// The Foxglove encoding; `None` for ROS 2.
    fn fox(self) -> Option<foxglove::Encoding> {
        match self {
            Encoder::Ros2 => None,
            Encoder::FoxgloveJson => Some(foxglove::Encoding::Json),
            Encoder::FoxgloveProtobuf => Some(foxglove::Encoding::Protobuf),
        }
    }

    /// The MCAP profile of a log of this family only (`ros2`, or none).
    pub fn profile(self) -> &'static str {
        match self {
            Encoder::Ros2 => "ros2",
            _ => "",
        }
    }

    /// The channels' `message_encoding`.
    pub fn message_encoding(self) -> &'static str {
        self.family().message_encoding()
    }

    /// The schema name of an output channel.
    pub fn output_type(self, output: Output) -> &'static str {
        use Output as O;
        match (self, output) {
            (Encoder::Ros2, O::Pose) => msg::POSE_WITH_COVARIANCE_STAMPED,
            (Encoder::Ros2, O::Tf) => msg::TF_MESSAGE,
            (Encoder::Ros2, O::Alignment) => msg::ALIGNMENT,
            (Encoder::Ros2, O::Landmarks | O::Detections | O::Path) => msg::MARKER_ARRAY,
            (Encoder::Ros2, O::Odometry) => msg::POSE_STAMPED,
            (_, O::Pose | O::Odometry) => fx::POSE_IN_FRAME,
            (_, O::Tf) => fx::FRAME_TRANSFORM,
            (_, O::Alignment) => fx::ALIGNMENT,
            (_, O::Landmarks | O::Detections | O::Path) => fx::scene::SCENE_UPDATE,
        }
    }

    /// The schema name of an input-side message.
    pub fn input_type(self, input: Input) -> &'static str {
        match (self, input) {
            (Encoder::Ros2, Input::LaserScan) => msg::LASER_SCAN,
            (Encoder::Ros2, Input::Odometry) => msg::ODOMETRY,
            (Encoder::Ros2, Input::Truth) => msg::POSE_STAMPED,
            (Encoder::Ros2, Input::InitialPose) => msg::POSE_WITH_COVARIANCE_STAMPED,
            (Encoder::Ros2, Input::StaticTransform) => msg::TF_MESSAGE,
            (_, Input::LaserScan) => fx::LASER_SCAN,
            (_, Input::StaticTransform) => fx::FRAME_TRANSFORM,
            (_, _) => fx::POSE_IN_FRAME,
        }
    }

    /// The Schema record of a type this family writes (`name` one of [`Encoder::output_type`]
    /// or [`Encoder::input_type`]): the full `ros2msg` definition, the JSON Schema or the
    /// FileDescriptorSet, all embedded.
    pub fn schema(self, name: &'static str) -> Schema {
        match self.fox() {
            None => Schema {
                name,
                encoding: msg::SCHEMA_ENCODING,
                data: Cow::Owned(
                    msg::definition(name)
                        .expect("posefix's own schemas are embedded")
                        .into_bytes(),
                ),
            },
            Some(encoding) => {
                let (encoding, data) = foxglove::schema(encoding, name);
                Schema {
                    name,
                    encoding,
                    data: Cow::Borrowed(data),
                }
            }
        }
    }

    /// Channel metadata: ROS 2's `offered_qos_profiles` (transient_local when latched), none
    /// for Foxglove.
    pub fn channel_metadata(self, latched: bool) -> BTreeMap<String, String> {
        match self {
            Encoder::Ros2 => msg::ros2_channel_metadata_with(latched),
            _ => BTreeMap::new(),
        }
    }

    /// `/posefix/landmarks`: the landmark map, drawn in `frame_id`.
    pub fn landmarks(self, map: &LandmarkMap, frame_id: &str, stamp: u64) -> Vec<u8> {
        match self.fox() {
            None => msg::Message::encode(&viz::landmarks_marker_array(map, frame_id, stamp)),
            Some(e) => foxglove::encode_scene(e, &viz::landmarks_scene(map, frame_id, stamp)),
        }
    }

    /// A laser scan (Foxglove: foxglove.LaserScan with the identity pose).
    pub fn laser_scan(self, stamp: u64, frame_id: &str, s: &ScanValues) -> Vec<u8> {
        match self.fox() {
            None => ros2::laser_scan(stamp, frame_id, s),
            Some(e) => foxglove::laser_scan(e, stamp, frame_id, s),
        }
    }

    /// A ground-truth pose (ROS 2 PoseStamped).
    pub fn truth(self, p: &PlanarPose<'_>) -> Vec<u8> {
        match self.fox() {
            None => ros2::pose_stamped(p),
            Some(e) => foxglove::pose_in_frame(e, p),
        }
    }

    /// An initial pose (ROS 2 PoseWithCovarianceStamped with `covariance`).
    pub fn initial_pose(self, p: &PlanarPose<'_>, covariance: [f64; 36]) -> Vec<u8> {
        match self.fox() {
            None => ros2::pose_with_covariance_stamped(p, covariance),
            Some(e) => foxglove::pose_in_frame(e, p),
        }
    }

    /// A transform: the pose `p` of `child` in `p.frame_id` (ROS 2 a TFMessage of one
    /// transform, Foxglove a FrameTransform).
    pub fn transform(self, p: &PlanarPose<'_>, child: &str) -> Vec<u8> {
        match self.fox() {
            None => ros2::transform(p, child),
            Some(e) => foxglove::transform(e, p, child),
        }
    }

    /// An odometry message (Foxglove: its pose as a PoseInFrame in the odom frame).
    pub fn odometry(self, o: &OdometryValues<'_>) -> Vec<u8> {
        match self.fox() {
            None => ros2::odometry(o),
            Some(e) => foxglove::pose_in_frame(e, &o.pose),
        }
    }
}

/// One aligned scan's place and result, to be encoded.
pub struct ScanMessages<'a> {
    pub log_time: u64,
    /// The scan's header stamp.
    pub stamp: u64,
    /// Number of the scan among the aligned ones, from 1.
    pub sequence: u32,
    pub corrected: &'a Corrected,
    /// From the second aligned scan on: the path from the previous corrected position.
    pub segment: Option<&'a PathSegment>,
    /// The odometry alone at the scan's stamp, in the map frame (the initial map→odom times
    /// the odometry's pose).
    pub odometry: &'a Pose2,
}

/// Encodes the messages of aligned scans into chunks, one batch at a time; keeps what it can
/// reuse from scan to scan (the ROS 2 markers, the list of detections).
pub struct ScanEncoder<'a> {
    encoder: Encoder,
    frames: Frames<'a>,
    ids: ChannelIds,
    detections: Vec<Detection>,
    /// ROS 2: the detections and path markers, set per scan.
    markers: Option<(viz::DetectionsMarker, viz::PathMarker)>,
}

impl<'a> ScanEncoder<'a> {
    pub fn new(encoder: Encoder, frames: Frames<'a>, ids: ChannelIds) -> Self {
        let markers = (encoder == Encoder::Ros2).then(|| {
            (
                viz::DetectionsMarker::new(frames.map),
                viz::PathMarker::new(frames.map),
            )
        });
        ScanEncoder {
            encoder,
            frames,
            ids,
            detections: Vec::new(),
            markers,
        }
    }

    /// Appends a scan's messages to `chunk`, in this order: pose, map→odom, alignment,
    /// detections, path segment (when there is one, with the sequence before the scan's),
    /// odometry.
    pub fn push(&mut self, chunk: &mut ChunkBuilder, s: &ScanMessages<'_>) {
        let (c, stamp, frames, ids) = (s.corrected, s.stamp, self.frames, self.ids);
        let header = |output, sequence| MessageHeader {
            channel_id: ids.of(output),
            sequence,
            log_time: s.log_time,
            publish_time: s.log_time,
        };
        let h = |output| header(output, s.sequence);
        self.detections.clear();
        self.detections
            .extend(
                c.detections_map
                    .iter()
                    .zip(&c.alignment.paired)
                    .map(|(p, landmark)| Detection {
                        x: p.x,
                        y: p.y,
                        paired: landmark.is_some(),
                    }),
            );
        let path = || header(Output::Path, s.sequence - 1);
        let odometry = PlanarPose {
            stamp,
            frame_id: frames.map,
            x: s.odometry.translation.x,
            y: s.odometry.translation.y,
            yaw: crate::core::geometry::yaw(s.odometry),
        };
        match (self.encoder.fox(), &mut self.markers) {
            // CDR straight into the chunk
            (None, Some((detections, path_marker))) => {
                use msg::Message as _;
                let pose = ros2::pose_message(stamp, c, &frames);
                chunk.push_with(&h(Output::Pose), |out| pose.encode_into(out));
                let tf = ros2::tf_message(stamp, c, &frames);
                chunk.push_with(&h(Output::Tf), |out| tf.encode_into(out));
                let alignment = ros2::alignment_message(stamp, frames.map, c);
                chunk.push_with(&h(Output::Alignment), |out| alignment.encode_into(out));
                detections.set(stamp, &self.detections);
                chunk.push_with(&h(Output::Detections), |out| detections.0.encode_into(out));
                if let Some(seg) = s.segment {
                    path_marker.set(stamp, seg);
                    chunk.push_with(&path(), |out| path_marker.0.encode_into(out));
                }
                chunk.push(&h(Output::Odometry), &ros2::pose_stamped(&odometry));
            }
            // JSON straight into the chunk too
            (Some(e), _) => {
                let mut message = |header, m: fx::Message| {
                    chunk.push_with(&header, |out| foxglove::encode_into(e, &m, out));
                };
                message(
                    h(Output::Pose),
                    foxglove::pose_message(stamp, c, frames.map),
                );
                message(h(Output::Tf), foxglove::tf_message(stamp, c, &frames));
                let alignment = foxglove::alignment_message(stamp, frames.map, c);
                message(h(Output::Alignment), alignment);
                let detections = viz::detections_scene(frames.map, stamp, &self.detections);
                chunk.push_with(&h(Output::Detections), |out| {
                    foxglove::encode_scene_into(e, &detections, out)
                });
                if let Some(seg) = s.segment {
                    let update = viz::path_scene(frames.map, stamp, seg);
                    chunk.push_with(&path(), |out| foxglove::encode_scene_into(e, &update, out));
                }
                let odometry = foxglove::pose_in_frame_message(&odometry);
                chunk.push_with(&h(Output::Odometry), |out| {
                    foxglove::encode_into(e, &odometry, out)
                });
            }
            (None, None) => unreachable!("a ROS 2 scan encoder has its markers"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::correct::Status;
    use crate::family::{Codec, Decoded};
    use prost::Message as _;

    const FAMILIES: [Family; 3] = [Family::Ros2, Family::FoxgloveJson, Family::FoxgloveProtobuf];

    fn codec(encoder: Encoder, name: &'static str) -> Codec {
        let schema = encoder.schema(name);
        let codec = Codec::of_schema(schema.name, schema.encoding, &schema.data)
            .unwrap_or_else(|| panic!("{name} is not read"))
            .unwrap();
        assert!(codec.accepts(encoder.message_encoding()));
        codec
    }

    #[test]
    fn channel_ids_follow_the_declaration() {
        for (k, c) in OUTPUT_CHANNELS.iter().enumerate() {
            assert_eq!(c.output as usize, k, "{c:?}");
        }
        let ids = ChannelIds([1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(ids.of(Output::Path), 6);
        assert_eq!(ids.of(Output::Odometry), 7);
        assert!(OUTPUT_CHANNELS
            .iter()
            .filter(|c| c.latched)
            .all(|c| c.output == Output::Landmarks));
    }

    #[test]
    fn every_schema_is_embedded_and_of_its_family() {
        for family in FAMILIES {
            let e = family.encoder();
            assert_eq!(e.family(), family);
            let outputs = OUTPUT_CHANNELS.map(|c| e.output_type(c.output));
            let inputs = [
                Input::LaserScan,
                Input::Odometry,
                Input::Truth,
                Input::InitialPose,
            ]
            .map(|i| e.input_type(i));
            for name in outputs.into_iter().chain(inputs) {
                let s = e.schema(name);
                assert!(!s.data.is_empty(), "{family:?} {name}");
                assert_eq!(
                    Family::of_encodings(s.encoding, e.message_encoding()),
                    Some(family)
                );
            }
        }
    }

    #[test]
    fn what_simulate_writes_decodes_back_in_every_family() {
        let scan = ScanValues {
            angle_min: -1.0,
            angle_max: 1.0,
            angle_increment: 0.5,
            time_increment: 0.0,
            scan_time: 0.1,
            range_min: 0.0,
            range_max: f32::INFINITY,
            ranges: vec![1.0, 2.0, f32::INFINITY, 4.0, 5.0],
        };
        let at = PlanarPose {
            stamp: 1_700_000_000_013_000_000,
            frame_id: "map",
            x: 1.5,
            y: -2.0,
            yaw: 0.25,
        };
        for family in FAMILIES {
            let e = family.encoder();
            let c = codec(e, e.input_type(Input::LaserScan));
            let s = c
                .decode_scan(&e.laser_scan(at.stamp, "laser", &scan))
                .unwrap();
            assert_eq!((s.stamp, s.frame_id.as_str()), (at.stamp, "laser"));
            assert_eq!(s.ranges, scan.ranges);
            assert!((s.beams.angle_increment - 0.5).abs() < 1e-12, "{family:?}");
            let truth = codec(e, e.input_type(Input::Truth));
            let p = truth.decode_pose(&e.truth(&at)).unwrap();
            assert_eq!((p.stamp, p.frame_id.as_str()), (at.stamp, "map"));
            assert!((p.pose.translation.x - 1.5).abs() < 1e-12);
            assert!((p.pose.rotation.angle() - 0.25).abs() < 1e-12);
            let odometry = OdometryValues {
                pose: PlanarPose {
                    frame_id: "odom",
                    ..at
                },
                child_frame_id: "base_link",
                velocity: (0.4, 0.1),
                covariance: [0.0; 36],
            };
            let o = codec(e, e.input_type(Input::Odometry));
            let data = e.odometry(&odometry);
            match o.decode(&data, ("", "")).unwrap() {
                Decoded::Odometry(s, child) => {
                    assert_eq!(s.stamp, at.stamp);
                    assert_eq!(child, "base_link");
                }
                Decoded::Pose(p) => assert_eq!(p.frame_id, "odom"),
                other => panic!("{other:?}"),
            }
        }
    }

    /// A scan's result as the alignment of `status` with `pairs` used and `outliers` rejected.
    fn corrected(status: Status, pairs: usize, outliers: usize) -> Corrected {
        use crate::core::correct::Alignment;
        use crate::core::estimate::{NoTransform, Similarity};
        let transform = if status.corrected() {
            Ok(Similarity {
                scale: 1.0,
                cos: 0.6,
                sin: 0.8,
                tx: 0.25,
                ty: -0.5,
            })
        } else {
            Err(NoTransform::TooFewPairs)
        };
        let detections = pairs + outliers + 1;
        Corrected {
            alignment: Alignment {
                detections,
                pairs,
                transform,
                residual_rms: 0.0125,
                spread_sq: 0.0,
                landmark_centroid: crate::core::geometry::Point::origin(),
                // the first `pairs` detections paired with landmarks 1, 3, 5, ...
                paired: (0..detections)
                    .map(|i| (i < pairs).then_some(2 * i + 1))
                    .collect(),
            },
            predicted: Pose2::identity(),
            map_from_child: Pose2::identity(),
            map_from_odom: Pose2::identity(),
            detections_map: Vec::new(),
            status,
            outliers,
            covariance: [0.0; 36],
        }
    }

    /// `/posefix/alignment` as the family writes it (what [`ScanEncoder::push`] writes).
    fn alignment_bytes(e: Encoder, stamp: u64, c: &Corrected) -> Vec<u8> {
        use msg::Message as _;
        match e.fox() {
            None => ros2::alignment_message(stamp, "map", c).encode(),
            Some(encoding) => foxglove::encode_alignment(encoding, stamp, "map", c),
        }
    }

    #[test]
    fn the_alignment_status_and_counts_read_back_in_every_family() {
        let stamp = 1_700_000_030_413_000_000;
        for family in FAMILIES {
            let e = family.encoder();
            let schema = e.schema(e.output_type(Output::Alignment));
            let codec = Codec::of_alignment_schema(schema.name, schema.encoding, &schema.data)
                .unwrap()
                .unwrap();
            for (status, pairs, outliers) in [
                (Status::Corrected, 6, 0),
                (Status::TooFewPairs, 1, 0),
                (Status::Degenerate, 2, 0),
                (Status::Predicted, 0, 0),
                (Status::Lost, 0, 4),
                (Status::Relocalized, 5, 3),
            ] {
                let c = corrected(status, pairs, outliers);
                let a = codec
                    .decode_alignment(&alignment_bytes(e, stamp, &c))
                    .unwrap();
                let what = format!("{family:?} {status:?}");
                assert_eq!(a.stamp, stamp, "{what}");
                assert_eq!(a.status, Some(status), "{what}");
                assert_eq!(a.detections as usize, c.alignment.detections, "{what}");
                assert_eq!(a.pairs as usize, pairs, "{what}");
                assert_eq!(a.inliers as usize, pairs, "{what}");
                assert_eq!(a.outliers as usize, outliers, "{what}");
                assert_eq!(a.transform, c.alignment.transform.ok(), "{what}");
                let landmarks: Vec<Option<u32>> = (0..c.alignment.detections)
                    .map(|i| (i < pairs).then_some(2 * i as u32 + 1))
                    .collect();
                assert_eq!(a.landmarks, landmarks, "{what}");
            }
        }
    }

    #[test]
    fn an_alignment_of_an_older_posefix_reads_back_without_the_counts() {
        let ours = msg::definition(msg::ALIGNMENT).unwrap();
        let without = |names: &[&str]| {
            ours.lines()
                .filter(|l| !names.iter().any(|n| l.contains(n)))
                .collect::<Vec<_>>()
                .join("\n")
        };
        let c = corrected(Status::Corrected, 4, 0);
        let bytes = alignment_bytes(Encoder::Ros2, 5, &c);
        // the landmarks' count and 4 bytes per detection
        let landmarks = 4 + 4 * c.alignment.detections;
        // ROS 2: the definition and the message end at outliers
        let older = without(&["landmarks"]);
        let codec =
            Codec::of_alignment_schema(msg::ALIGNMENT, msg::SCHEMA_ENCODING, older.as_bytes())
                .unwrap()
                .unwrap();
        let a = codec
            .decode_alignment(&bytes[..bytes.len() - landmarks])
            .unwrap();
        assert_eq!(
            (a.status, a.pairs, a.inliers, a.outliers, a.landmarks),
            (Some(Status::Corrected), 4, 4, 0, Vec::new())
        );
        // ROS 2: the definition and the message end at residual_rms
        let older = without(&["inliers", "outliers", "landmarks"]);
        let codec =
            Codec::of_alignment_schema(msg::ALIGNMENT, msg::SCHEMA_ENCODING, older.as_bytes())
                .unwrap()
                .unwrap();
        let a = codec
            .decode_alignment(&bytes[..bytes.len() - landmarks - 8])
            .unwrap();
        assert_eq!(
            (a.status, a.pairs, a.inliers, a.outliers, a.landmarks),
            (Some(Status::Corrected), 4, 0, 0, Vec::new())
        );
        // protobuf: a FileDescriptorSet whose Alignment ends at field `last`
        let older_proto = |last: i32| {
            let set = fx::proto::schema_data(fx::ALIGNMENT).unwrap();
            let mut set = prost_reflect::prost_types::FileDescriptorSet::decode(set).unwrap();
            for file in &mut set.file {
                for m in &mut file.message_type {
                    if m.name() == "Alignment" {
                        m.field.retain(|f| f.number() <= last);
                    }
                }
            }
            let older = set.encode_to_vec();
            Codec::of_alignment_schema(fx::ALIGNMENT, fx::PROTO_SCHEMA_ENCODING, &older)
                .unwrap()
                .unwrap()
        };
        // without the landmarks, then without the counts too
        for last in [14, 12] {
            let codec = older_proto(last);
            let bytes = alignment_bytes(Encoder::FoxgloveProtobuf, 5, &c);
            let a = codec.decode_alignment(&bytes).unwrap();
            let counts = if last == 14 { (4, 0) } else { (0, 0) };
            assert_eq!(
                (a.status, (a.inliers, a.outliers), a.landmarks),
                (Some(Status::Corrected), counts, Vec::new()),
                "fields up to {last}"
            );
        }
        // without the two counts, a lost scan's outliers are not read either
        let codec = older_proto(12);
        let bytes = alignment_bytes(Encoder::FoxgloveProtobuf, 5, &corrected(Status::Lost, 0, 3));
        let a = codec.decode_alignment(&bytes).unwrap();
        assert_eq!(
            (a.status, a.inliers, a.outliers),
            (Some(Status::Lost), 0, 0)
        );
    }
}
