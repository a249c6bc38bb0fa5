//! The values that flow between the stages, independent of any message family: what posefix
//! reads from a log and what it writes back. Times are nanoseconds since the Unix epoch; lengths
//! metres; angles radians (REP-103).

use crate::core::correct::{Corrected, Tally};
use crate::core::detect::{BeamGeometry, Cylinder};
use crate::core::geometry::{Point, Pose2};
use crate::core::robust::RobustStep;
use std::borrow::Cow;

/// A decoded laser scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub stamp: u64,
    pub frame_id: String,
    /// Pose of the scan's origin (where the beams start, angle 0 along its x axis) in
    /// `frame_id`: identity for sensor_msgs/LaserScan, the `pose` of a foxglove.LaserScan.
    pub frame_from_laser: Pose2,
    pub beams: BeamGeometry,
    pub ranges: Vec<f32>,
}

/// The per-scan result of the parallel stage: a scan reduced to its cylinders.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Position of the scan among the scans of the log, in file order.
    pub ordinal: usize,
    pub log_time: u64,
    pub publish_time: u64,
    pub stamp: u64,
    pub frame_id: String,
    /// Pose of the scan's origin in `frame_id` (see [`Scan::frame_from_laser`]).
    pub frame_from_laser: Pose2,
    /// Cylinders in the scan's origin frame.
    pub cylinders: Vec<Cylinder>,
}

/// A stamped position from a ground-truth topic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    pub stamp: u64,
    pub position: Point,
}

/// A stamped pose, such as an `/initialpose` message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    pub stamp: u64,
    pub pose: Pose2,
}

/// A stamped transform of a frame tree (tf2_msgs/TFMessage, foxglove.FrameTransform): the pose
/// of `child` in `parent`. Frame ids without a leading `/`.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedTransform {
    pub stamp: u64,
    pub parent: String,
    pub child: String,
    pub parent_from_child: Pose2,
    /// The whole 3-D transform (`parent_from_child` is its x, y and yaw): a laser's mount may
    /// be tilted or upside down.
    pub parent_from_child_3d: nalgebra::Isometry3<f64>,
}

/// The 3-D transform of a translation and a rotation quaternion `(x, y, z, w)`, normalized (a
/// zero quaternion is taken as no rotation).
pub fn isometry_3d(t: [f64; 3], q: [f64; 4]) -> nalgebra::Isometry3<f64> {
    let q = nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]);
    let rotation = nalgebra::UnitQuaternion::try_new(q, 1e-12).unwrap_or_default();
    nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(t[0], t[1], t[2]), rotation)
}

/// A stamped pose in a named frame (foxglove.PoseInFrame, the last pose of a PosesInFrame).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseInFrame {
    pub stamp: u64,
    /// Without a leading `/`.
    pub frame_id: String,
    pub pose: Pose2,
}

/// An aligned scan's record: the output's [`Corrected`], or the robust method's step it is made
/// from where the scan's messages are encoded (a worker), not where the scans are folded.
#[derive(Debug, Clone, PartialEq)]
// nearly every scan is aligned: boxing the large variant would cost an allocation per scan
#[allow(clippy::large_enum_variant)]
pub enum Record {
    Corrected(Corrected),
    Robust(RobustRecord),
}

/// The robust method's step of a scan, with the poses its record is made with.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustRecord {
    pub step: RobustStep,
    /// The odometry's pose of its child frame at the scan.
    pub odom_from_child: Pose2,
    /// The laser's pose in the child frame.
    pub child_from_laser: Pose2,
}

impl Record {
    /// What the summary counts of the scan.
    pub fn tally(&self) -> Tally {
        match self {
            Record::Corrected(c) => c.tally(),
            Record::Robust(r) => r.step.tally(),
        }
    }

    /// Map pose of the odometry's child frame after correction.
    pub fn map_from_child(&self) -> Pose2 {
        match self {
            Record::Corrected(c) => c.map_from_child,
            Record::Robust(r) => r.step.belief.mean,
        }
    }

    /// The record as the output writes it: borrowed when it is one, made from a robust step
    /// (whose lists it takes: the step is left without detections and pairs).
    pub fn corrected(&mut self) -> Cow<'_, Corrected> {
        match self {
            Record::Corrected(c) => Cow::Borrowed(c),
            Record::Robust(r) => {
                let s = &mut r.step;
                let step = RobustStep {
                    pairs: std::mem::take(&mut s.pairs),
                    detections_child: std::mem::take(&mut s.detections_child),
                    ..*s
                };
                Cow::Owned(step.into_corrected(&r.odom_from_child, &r.child_from_laser))
            }
        }
    }
}

/// What happened to one scan.
#[derive(Debug, Clone, PartialEq)]
// nearly every scan is aligned: boxing the large variant would cost an allocation per scan
#[allow(clippy::large_enum_variant)]
pub enum ScanOutcome {
    /// Odometry was found at the scan's stamp: it was aligned (corrected or not).
    Aligned {
        record: Record,
        /// Map pose of the odometry's child frame from the odometry alone: the initial
        /// map→odom, never corrected.
        odometry: Pose2,
    },
    /// No odometry around the scan's stamp: skipped, nothing written.
    NoOdometry(crate::core::odometry::OdomMiss),
}

/// One scan's result, in the order the output is written.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanResult {
    pub observation: Observation,
    pub outcome: ScanOutcome,
}
