//! Per-scan alignment and pose correction: place the detections with the predicted pose, pair
//! them with the map, estimate the transform, correct the pose, and carry the correction as
//! `map_from_odom` (REP-105) into the next scan in track mode.

use crate::core::estimate::{estimate, NoTransform, Similarity};
use crate::core::geometry::{Point, Pose2};
use crate::core::pair::pair;

/// Parameters of pairing and estimation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignParams {
    /// A detection pairs with its closest landmark only when nearer than this, metres.
    pub max_pair_distance: f64,
    /// Estimate the scale too (similarity); otherwise rigid.
    pub similarity: bool,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams {
            max_pair_distance: 0.4,
            similarity: false,
        }
    }
}

/// The alignment of one scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    pub detections: usize,
    pub pairs: usize,
    /// The transform taking the predicted detections onto the map, or why there is none.
    pub transform: Result<Similarity, NoTransform>,
    /// RMS distance between paired detections (after the transform, when there is one) and
    /// their landmarks, metres; 0 without pairs.
    pub residual_rms: f64,
    /// Sum over the paired detections of their squared distance from their centroid (m²): the
    /// lever arm of the heading estimate, used for the covariance.
    pub spread_sq: f64,
    /// Centroid of the paired landmarks, map frame (the origin when there are no pairs).
    pub landmark_centroid: Point,
    /// Per detection, the landmark it was paired with (its index in the map); `None` where it
    /// was not paired.
    pub paired: Vec<Option<usize>>,
}

/// A scan's detections or paired points: on the stack up to 16.
pub type Points = smallvec::SmallVec<[Point; 16]>;

/// Aligns one scan: `cyl_laser` are the detected cylinder centres in the laser frame,
/// `map_from_laser` the predicted laser pose, `landmarks_map` the map.
#[inline(always)]
pub fn align(
    map_from_laser: &Pose2,
    cyl_laser: &[Point],
    landmarks_map: &[Point],
    params: &AlignParams,
) -> Alignment {
    let cyl_map: Points = cyl_laser.iter().map(|c| map_from_laser * c).collect();
    let pairs = pair(&cyl_map, landmarks_map, params.max_pair_distance);
    let mut paired = vec![None; cyl_laser.len()];
    for p in &pairs {
        paired[p.detection] = Some(p.landmark);
    }
    let left: Points = pairs.iter().map(|p| cyl_map[p.detection]).collect();
    let right: Points = pairs.iter().map(|p| landmarks_map[p.landmark]).collect();
    let transform = estimate(&left, &right, !params.similarity);
    let residual_rms = transform
        .unwrap_or(Similarity::IDENTITY)
        .residual_rms(&left, &right);
    let (spread_sq, landmark_centroid) = if left.is_empty() {
        (0.0, Point::origin())
    } else {
        let c = centroid(&left);
        (
            left.iter().map(|p| (p - c).norm_squared()).sum(),
            centroid(&right),
        )
    };
    Alignment {
        detections: cyl_laser.len(),
        pairs: pairs.len(),
        transform,
        residual_rms,
        spread_sq,
        landmark_centroid,
        paired,
    }
}

fn centroid(points: &[Point]) -> Point {
    Point::from(
        points
            .iter()
            .map(|p| p.coords)
            .sum::<nalgebra::Vector2<f64>>()
            / points.len() as f64,
    )
}

/// The variance written for what a pose does not know: z, roll and pitch of a planar pose
/// always, and x, y and heading of a pose the lecture's method could not correct. 1e6 (m² or
/// rad²) is what 2-D drivers publish for the dimensions they do not estimate (ros2_control's
/// diff_drive_controller: 1e6 for z, roll and pitch), which EKFs such as robot_localization
/// read as "unknown"; a 0 would read as "perfectly known".
pub const UNKNOWN_VARIANCE: f64 = 1e6;

/// A 6×6 covariance (row-major x y z roll pitch yaw) with `UNKNOWN_VARIANCE` on the diagonal
/// of `unknown` and zeros elsewhere.
pub fn unknown_covariance(unknown: &[usize]) -> [f64; 36] {
    let mut cov = [0.0; 36];
    for &i in unknown {
        cov[i * 7] = UNKNOWN_VARIANCE;
    }
    cov
}

/// The dimensions of a 6×6 pose covariance a planar pose does not estimate: z, roll, pitch.
pub const UNESTIMATED: [usize; 3] = [2, 3, 4];

impl Alignment {
    /// First-order covariance (6×6, row-major x y z roll pitch yaw, as in
    /// geometry_msgs/PoseWithCovariance) of a pose corrected by this alignment: the residual
    /// variance per coordinate σ² = Σ r² / (2n − dof) (dof 3 rigid, 4 similarity) gives the
    /// centroid's variance σ²/n per axis and the heading's σ²/Σ|lᵢ − l̄|²; the heading error moves
    /// the pose by its lever arm from the landmarks' centroid. z, roll and pitch are
    /// [`UNKNOWN_VARIANCE`]; so are x, y and heading when there is no transform or no
    /// redundancy (2 pairs for a similarity). Symmetric positive semi-definite: σ²/n · I plus
    /// var(yaw) · v vᵀ with v = (−a_y, a_x, 1) in x, y, yaw.
    #[inline(always)]
    pub fn covariance(&self, map_from_child: &Pose2, similarity: bool) -> [f64; 36] {
        let mut cov = unknown_covariance(&UNESTIMATED);
        let dof = if similarity { 4 } else { 3 };
        let redundancy = 2 * self.pairs as i64 - dof;
        if self.transform.is_err() || redundancy <= 0 || self.spread_sq <= 0.0 {
            return unknown_covariance(&[0, 1, 2, 3, 4, 5]);
        }
        let n = self.pairs as f64;
        let sigma_sq = self.residual_rms * self.residual_rms * n / redundancy as f64;
        let var_t = sigma_sq / n;
        let var_yaw = sigma_sq / self.spread_sq;
        let lever = map_from_child.translation.vector - self.landmark_centroid.coords;
        let (rx, ry) = (lever.x, lever.y);
        cov[0] = var_t + var_yaw * ry * ry; // x x
        cov[1] = -var_yaw * rx * ry; // x y
        cov[6] = cov[1];
        cov[7] = var_t + var_yaw * rx * rx; // y y
        cov[5] = -var_yaw * ry; // x yaw
        cov[30] = cov[5];
        cov[11] = var_yaw * rx; // y yaw
        cov[31] = cov[11];
        cov[35] = var_yaw;
        cov
    }
}

/// One scan's inputs to the correction.
#[derive(Debug, Clone)]
pub struct ScanInput<'a> {
    /// Odom-frame pose of the odometry's child frame at the scan's stamp.
    pub odom_from_child: Pose2,
    /// Pose of the laser in the odometry's child frame (identity when odometry tracks the laser).
    pub child_from_laser: Pose2,
    pub cyl_laser: &'a [Point],
}

/// One scan's corrected result.
#[derive(Debug, Clone, PartialEq)]
pub struct Corrected {
    pub alignment: Alignment,
    /// Map pose of the odometry's child frame before correction.
    pub predicted: Pose2,
    /// Map pose of the odometry's child frame after correction (the prediction when there is no
    /// transform).
    pub map_from_child: Pose2,
    /// The map→odom correction after this scan.
    pub map_from_odom: Pose2,
    /// The detected cylinder centres placed in the map by the corrected pose.
    pub detections_map: Vec<Point>,
    /// What became of the scan.
    pub status: Status,
    /// Detections whose pairing was rejected as inconsistent (always 0 for the lecture's
    /// method, which rejects nothing).
    pub outliers: usize,
    /// Covariance of `map_from_child` (6×6, row-major x y z roll pitch yaw, as in
    /// geometry_msgs/PoseWithCovariance).
    pub covariance: [f64; 36],
}

/// What the run's summary counts of an aligned scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tally {
    pub status: Status,
    /// Whether a transform was estimated.
    pub transformed: bool,
    pub residual_rms: f64,
    /// Detections paired (the inliers).
    pub pairs: usize,
}

impl Corrected {
    /// What the summary counts of it.
    pub fn tally(&self) -> Tally {
        Tally {
            status: self.status,
            transformed: self.alignment.transform.is_ok(),
            residual_rms: self.alignment.residual_rms,
            pairs: self.alignment.pairs,
        }
    }
}

/// What became of a scan, as `/posefix/alignment` says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    /// Landmarks were paired and the pose corrected with them.
    Corrected,
    /// The lecture's method: fewer than two pairs, the prediction kept.
    TooFewPairs,
    /// The lecture's method: the pairs did not determine a transform, the prediction kept.
    Degenerate,
    /// The robust method: no usable landmark, the pose is the odometry's prediction.
    Predicted,
    /// The robust method: the track is lost; the pose is dead reckoning.
    Lost,
    /// The robust method: tracking (re)started here from a consensus or a global search.
    Relocalized,
}

impl Status {
    /// Every status, in the order of their wire codes.
    pub const ALL: [Status; 6] = [
        Status::Corrected,
        Status::TooFewPairs,
        Status::Degenerate,
        Status::Predicted,
        Status::Lost,
        Status::Relocalized,
    ];

    /// The code in `/posefix/alignment` (`STATUS_*` of posefix_msgs/msg/Alignment).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The status of a code.
    pub fn from_code(code: u8) -> Option<Status> {
        Status::ALL.get(code as usize).copied()
    }

    /// Its name, as the summary prints it.
    pub fn name(self) -> &'static str {
        match self {
            Status::Corrected => "corrected",
            Status::TooFewPairs => "too few pairs",
            Status::Degenerate => "degenerate",
            Status::Predicted => "predicted",
            Status::Lost => "lost",
            Status::Relocalized => "relocalized",
        }
    }

    /// Whether the pose was corrected with landmarks at this scan.
    pub fn corrected(self) -> bool {
        matches!(self, Status::Corrected | Status::Relocalized)
    }
}

/// Aligns one scan from a given `map_from_odom` and returns the corrected poses.
#[inline(always)]
pub fn correct_scan(
    map_from_odom: &Pose2,
    scan: &ScanInput<'_>,
    landmarks_map: &[Point],
    params: &AlignParams,
) -> Corrected {
    let predicted = map_from_odom * scan.odom_from_child;
    let map_from_laser = predicted * scan.child_from_laser;
    let alignment = align(&map_from_laser, scan.cyl_laser, landmarks_map, params);
    let (map_from_child, map_from_odom) = match &alignment.transform {
        Ok(t) => {
            let map_from_child = t.correct(&map_from_laser) * scan.child_from_laser.inverse();
            (
                map_from_child,
                map_from_child * scan.odom_from_child.inverse(),
            )
        }
        Err(_) => (predicted, *map_from_odom),
    };
    let map_from_laser = map_from_child * scan.child_from_laser;
    let detections_map = scan.cyl_laser.iter().map(|c| map_from_laser * c).collect();
    let status = match alignment.transform {
        Ok(_) => Status::Corrected,
        Err(NoTransform::TooFewPairs) => Status::TooFewPairs,
        Err(NoTransform::Degenerate) => Status::Degenerate,
    };
    let covariance = alignment.covariance(&map_from_child, params.similarity);
    Corrected {
        alignment,
        predicted,
        map_from_child,
        map_from_odom,
        detections_map,
        status,
        outliers: 0,
        covariance,
    }
}

/// The lecture's 04_d: each correction is carried into the next scan.
#[derive(Debug, Clone)]
pub struct Tracker {
    pub map_from_odom: Pose2,
}

impl Tracker {
    #[inline(always)]
    pub fn step(
        &mut self,
        scan: &ScanInput<'_>,
        landmarks_map: &[Point],
        params: &AlignParams,
    ) -> Corrected {
        let out = correct_scan(&self.map_from_odom, scan, landmarks_map, params);
        self.map_from_odom = out.map_from_odom;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::{pose, yaw};

    fn landmarks() -> Vec<Point> {
        vec![
            Point::new(1.0, 1.0),
            Point::new(3.0, 0.5),
            Point::new(2.0, 3.0),
        ]
    }

    /// Cylinders as a laser at `map_from_laser` would see the landmarks.
    fn seen_from(map_from_laser: &Pose2) -> Vec<Point> {
        landmarks()
            .iter()
            .map(|l| map_from_laser.inverse() * l)
            .collect()
    }

    #[test]
    fn a_slightly_wrong_prediction_is_corrected_to_the_truth() {
        let truth = pose(2.0, 1.5, 0.3);
        let cyl_laser = seen_from(&truth);
        let odom_from_child = pose(0.5, 0.0, 0.0);
        // map_from_odom off by 5 cm and 0.02 rad
        let wrong = truth * odom_from_child.inverse() * pose(0.05, -0.03, 0.02);
        let scan = ScanInput {
            odom_from_child,
            child_from_laser: Pose2::identity(),
            cyl_laser: &cyl_laser,
        };
        let out = correct_scan(&wrong, &scan, &landmarks(), &AlignParams::default());
        assert_eq!(out.alignment.pairs, 3);
        assert!((out.map_from_child.translation.vector - truth.translation.vector).norm() < 1e-9);
        assert!((yaw(&out.map_from_child) - 0.3).abs() < 1e-9);
        assert!(out.alignment.residual_rms < 1e-9);
        // the new map_from_odom puts the odometry pose onto the truth
        let again = out.map_from_odom * odom_from_child;
        assert!((again.translation.vector - truth.translation.vector).norm() < 1e-9);
    }

    #[test]
    fn an_offset_laser_mount_is_respected() {
        let map_from_base = pose(2.0, 1.5, -0.4);
        let base_from_laser = pose(0.1, 0.05, 0.5);
        let cyl_laser = seen_from(&(map_from_base * base_from_laser));
        let odom_from_child = pose(1.0, 1.0, 1.0);
        let wrong = map_from_base * odom_from_child.inverse() * pose(-0.04, 0.02, -0.03);
        let scan = ScanInput {
            odom_from_child,
            child_from_laser: base_from_laser,
            cyl_laser: &cyl_laser,
        };
        let out = correct_scan(&wrong, &scan, &landmarks(), &AlignParams::default());
        assert!(
            (out.map_from_child.translation.vector - map_from_base.translation.vector).norm()
                < 1e-9
        );
        assert!((yaw(&out.map_from_child) - -0.4).abs() < 1e-9);
    }

    #[test]
    fn the_covariance_spreads_the_heading_error_by_its_lever_arm() {
        // 4 pairs with residual 2 cm: σ² = 0.02² · 4 / (8 − 3) = 3.2e-4, centroid variance
        // σ²/4 = 8e-5, heading variance σ²/2 = 1.6e-4; the pose is (2, 3) from the centroid
        let alignment = Alignment {
            detections: 4,
            pairs: 4,
            transform: Ok(Similarity::IDENTITY),
            residual_rms: 0.02,
            spread_sq: 2.0,
            landmark_centroid: Point::new(1.0, 2.0),
            paired: (0..4).map(Some).collect(),
        };
        let cov = alignment.covariance(&pose(3.0, 5.0, 0.0), false);
        let expected = [
            (0, 8e-5 + 1.6e-4 * 9.0), // x x: + heading · ry²
            (1, -1.6e-4 * 6.0),       // x y: − heading · rx · ry
            (7, 8e-5 + 1.6e-4 * 4.0), // y y: + heading · rx²
            (5, -1.6e-4 * 3.0),       // x yaw: − heading · ry
            (11, 1.6e-4 * 2.0),       // y yaw: heading · rx
            (35, 1.6e-4),             // yaw yaw
        ];
        for (i, v) in expected {
            assert!(
                (cov[i] - v).abs() < 1e-15,
                "cov[{i}] = {}, expected {v}",
                cov[i]
            );
        }
        for (r, c) in [(0, 1), (0, 5), (1, 5)] {
            assert_eq!(cov[r * 6 + c], cov[c * 6 + r], "symmetric at ({r}, {c})");
        }
        // z, roll and pitch are unknown, and uncorrelated with the rest
        for i in UNESTIMATED {
            assert_eq!(cov[i * 7], UNKNOWN_VARIANCE);
            for j in (0..6).filter(|&j| j != i) {
                assert_eq!((cov[i * 6 + j], cov[j * 6 + i]), (0.0, 0.0));
            }
        }
        // without a transform, or without redundancy, nothing is known
        let none = Alignment {
            transform: Err(NoTransform::TooFewPairs),
            ..alignment.clone()
        };
        let two = Alignment {
            pairs: 2,
            ..alignment.clone()
        };
        for cov in [
            none.covariance(&pose(3.0, 5.0, 0.0), false),
            two.covariance(&pose(3.0, 5.0, 0.0), true),
        ] {
            assert_eq!(cov, unknown_covariance(&[0, 1, 2, 3, 4, 5]));
        }
        // the similarity's extra degree of freedom leaves less redundancy: larger variances
        assert!(alignment.covariance(&pose(3.0, 5.0, 0.0), true)[35] > cov[35]);
    }

    #[test]
    fn without_a_transform_the_prediction_stays() {
        let cyl_laser = vec![Point::new(1.0, 0.0)];
        let scan = ScanInput {
            odom_from_child: pose(1.0, 0.0, 0.0),
            child_from_laser: Pose2::identity(),
            cyl_laser: &cyl_laser,
        };
        let start = pose(0.0, 1.0, 0.0);
        let mut tracker = Tracker {
            map_from_odom: start,
        };
        let out = tracker.step(&scan, &landmarks(), &AlignParams::default());
        assert_eq!(out.alignment.transform, Err(NoTransform::TooFewPairs));
        assert_eq!(out.map_from_child, start * pose(1.0, 0.0, 0.0));
        assert_eq!(tracker.map_from_odom, start);
    }
}
