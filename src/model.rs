//! The values that flow between the stages, independent of any message family: what posefix
//! reads from a log and what it writes back. Times are nanoseconds since the Unix epoch; lengths
//! metres; angles radians (REP-103).

use crate::correct::Corrected;
use crate::detect::{BeamGeometry, Cylinder};
use crate::geometry::{Point, Pose2};

/// A decoded laser scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub stamp: u64,
    pub frame_id: String,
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

/// What happened to one scan.
#[derive(Debug, Clone, PartialEq)]
pub enum ScanOutcome {
    /// Odometry was found at the scan's stamp: it was aligned (corrected or not).
    Aligned {
        corrected: Corrected,
        /// Map pose of the odometry's child frame from the odometry alone: the initial
        /// map→odom, never corrected.
        odometry: Pose2,
    },
    /// No odometry around the scan's stamp: skipped, nothing written.
    NoOdometry(crate::odometry::OdomMiss),
}

/// One scan's result, in the order the output is written.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanResult {
    pub observation: Observation,
    pub outcome: ScanOutcome,
}
