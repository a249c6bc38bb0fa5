//! The robust method: an extended Kalman filter over the pose ([`crate::core::filter`]) fed by
//! an association that survives outliers, with lost-track detection and global relocalization.
//!
//! Per scan:
//!
//! 1. **Predict** the pose with the odometry increment since the previous scan; the covariance
//!    grows with the distance and the turn.
//! 2. **Associate** (tracking): each detection goes to the landmarks inside its Mahalanobis
//!    gate (the gate follows the pose's covariance plus the detection's noise); the pairs are
//!    chosen one-to-one, closest first (global nearest neighbour), and are then checked
//!    jointly: the pairs are fused, and a pair whose residual after the fusion is not
//!    consistent with its noise is rejected and the rest fused again.
//! 3. **Recover** when the gated pairs are too few for the scan's detections (a heading jump,
//!    a slip, a pose that drifted out of its gate), two fewer than the scan before, or
//!    inconsistent: with the model's noise, or fitting looser than tracking has (twice the
//!    tracked residuals' variance: a heading jump can leave the filter beside the true pose,
//!    pairing most landmarks a few centimetres off, within the model's noise but not the
//!    scanner's). Then a consensus search around the prediction, in a window much wider
//!    than the gate: every two detections whose distance equals that of two landmarks near
//!    them give a rigid pose hypothesis; the hypothesis with the most detections on a landmark wins (at least
//!    `min_consensus`), is refined by the closed-form rigid fit on its inliers, and is fused.
//!    When it lies outside the prediction's confidence region the filter restarts from it
//!    (status *relocalized*).
//! 4. **Lost**: after `lost_after` scans in a row with enough detections and no pair (or once
//!    the position's standard deviation passes `lost_sigma`), the track is lost. Each scan
//!    then searches the whole map for the constellation of its detections
//!    ([`crate::core::relocalize`]); every hypothesis is carried along by the odometry and
//!    verified on the following scans, and tracking resumes (status *relocalized*) once one
//!    hypothesis has held for `confirm_scans` scans and no other has. The dead reckoning (the
//!    belief carried on by the odometry) is one of them: a track lost among people and clutter,
//!    where one landmark at a time is seen, keeps it close, so it holds on a scan whose own
//!    gated pairs are two or more, consistent and explain the scan, and a hypothesis it rules
//!    out (outside its confidence region: a kidnap, or a look-alike elsewhere) needs two pairs
//!    more than it holds on, since three detections of landmarks and clutter fit three
//!    landmarks elsewhere on a map often enough. A hypothesis must also fit as tracking did:
//!    its residuals against the variance the tracked residuals have shown (a look-alike fits
//!    within the inlier radius, but looser than the scanner's noise); so must a consensus that
//!    would restart the filter while tracking.
//! 5. **Probation**: for `probation` scans after a relocalization, a pose resting on fewer
//!    than `min_consensus` pairs must also explain its scan: most of the landmarks it places
//!    in the scan's view must be detected, or the scan counts as a miss. Two detections fit
//!    two landmarks of the same distance in many places on a map, and a relocalization that
//!    went wrong is caught this way before it is tracked for long; a long track is not put
//!    in doubt by it, since people walking by hide landmarks from a pose that is right.
//!
//! The cylinder offset (from a detected front surface to the centre) is estimated on the way
//! when asked ([`OffsetEstimate`]): the offset at which the paired detections lie as far
//! apart as their landmarks on the map, whatever the pose. So is the odometry's distance
//! scale (`RobustParams::odometry_scale`), from the corrections along the motion: a steady
//! bias the filter would take for noise leaves it ahead of or behind the truth.

use crate::core::correct::{unknown_covariance, Alignment, Corrected, Status, Tally, UNESTIMATED};
use crate::core::estimate::{estimate, NoTransform, Similarity};
use crate::core::filter::{
    difference, inverse_symmetric, Belief, Gate, MeasurementNoise, MotionNoise, Observation,
};
use crate::core::geometry::{pose, wrap, Point, Pose2};
use crate::core::relocalize::{ambiguity, relocalize, PairTable, RelocalizeParams};
use crate::core::smooth::FilterStep;
use nalgebra::{Matrix3, Vector3};
use smallvec::SmallVec;

/// What the robust method did with a scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Track {
    /// Landmarks were paired and fused.
    Corrected,
    /// No usable landmark: the pose is the odometry's prediction.
    Predicted,
    /// The track is lost: the pose is dead reckoning and its covariance says so.
    Lost,
    /// Tracking (re)started from a consensus or a global search at this scan.
    Relocalized,
}

/// Parameters of the robust method (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustParams {
    pub motion: MotionNoise,
    pub measurement: MeasurementNoise,
    /// Gate of a single pair, squared Mahalanobis distance (9.21: 99 % for 2 degrees of
    /// freedom).
    pub gate: f64,
    /// The gate's radius never exceeds this, metres.
    pub max_gate: f64,
    /// Half width of the recovery search around each predicted detection, metres, plus
    /// `recovery_heading` times the detection's range.
    pub recovery_radius: f64,
    /// Heading error (rad) the recovery search allows for.
    pub recovery_heading: f64,
    /// A detection counts for a consensus hypothesis when it lands this close to a landmark,
    /// metres.
    pub inlier_radius: f64,
    /// Detections on a landmark a consensus needs.
    pub min_consensus: usize,
    /// Scans in a row with at least `min_consensus` detections and no pair before the track is
    /// lost.
    pub lost_after: usize,
    /// The track is lost once the position's standard deviation exceeds this, metres.
    pub lost_sigma: f64,
    /// Scans a relocalization hypothesis must hold before tracking resumes.
    pub confirm_scans: usize,
    /// Scans of probation after a relocalization (0: none), while a pose on fewer pairs
    /// than `min_consensus` that does not explain its scan (too few of the landmarks it
    /// places in view detected) counts as a miss.
    pub probation: usize,
    /// Standard deviations of the starting pose (x, y in metres, heading in radians).
    pub initial_sigma: [f64; 3],
    /// The mechanisms, each on by default (off only to measure what it does): the joint
    /// gate that follows the covariance (off: every landmark within `max_gate`, as the
    /// lecture's fixed radius),
    pub covariance_gate: bool,
    /// check that drops a fused pair whose residual fails the gate,
    pub reject: bool,
    /// the consensus search around the prediction when the gated pairs fail,
    pub recover: bool,
    /// the global search of the whole map once the track is lost,
    pub relocalize: bool,
    /// while lost, the dead reckoning as a hypothesis of its own: tracking resumes from it
    /// when it holds, and a hypothesis it rules out needs two pairs more than it holds on,
    pub dead_reckoning: bool,
    /// and the residuals of a relocalization (a new hypothesis, a candidate's verification, a
    /// consensus that restarts the filter) tested against the noise the tracked ones show,
    /// and a tracked pose that fails the same test searched for a consensus again,
    pub residual_check: bool,
    /// and the odometry's distance scale learnt from the corrections along the motion.
    pub odometry_scale: bool,
}

impl Default for RobustParams {
    fn default() -> Self {
        RobustParams {
            motion: MotionNoise::default(),
            measurement: MeasurementNoise::default(),
            gate: 9.21,
            max_gate: 1.0,
            recovery_radius: 0.5,
            recovery_heading: 0.3,
            inlier_radius: 0.1,
            min_consensus: 3,
            lost_after: 5,
            lost_sigma: 1.0,
            confirm_scans: 3,
            probation: 20,
            initial_sigma: [0.1, 0.1, 0.05],
            covariance_gate: true,
            reject: true,
            recover: true,
            relocalize: true,
            dead_reckoning: true,
            residual_check: true,
            odometry_scale: true,
        }
    }
}

/// The map as the robust method queries it: the landmarks, a spatial index over them and the
/// table of landmark-pair distances for global relocalization. Built once per map.
#[derive(Debug, Clone)]
pub struct RobustMap {
    pub landmarks: Vec<Point>,
    /// Per landmark, the class of its diameter (an index into [`OffsetEstimate`]'s classes).
    pub class: Vec<usize>,
    /// Per class, the diameter (metres; 0 when the map gives none).
    pub class_diameter: Vec<f64>,
    pairs: PairTable,
    /// The largest distance between two landmarks (the map's extent), metres.
    extent: f64,
}

/// Pairs of landmarks farther apart than this are not hashed for relocalization, metres.
const MAX_PAIR_LENGTH: f64 = 12.0;

impl RobustMap {
    /// `diameters` per landmark, 0 when unknown.
    pub fn new(landmarks: &[Point], diameters: &[f64]) -> RobustMap {
        let mut class_diameter: Vec<f64> = Vec::new();
        let class = diameters
            .iter()
            .map(|&d| {
                // one class per centimetre of diameter
                let key = (d * 100.0).round() / 100.0;
                match class_diameter.iter().position(|&c| c == key) {
                    Some(i) => i,
                    None => {
                        class_diameter.push(key);
                        class_diameter.len() - 1
                    }
                }
            })
            .collect();
        let (mut lo, mut hi) = (
            Point::new(f64::MAX, f64::MAX),
            Point::new(f64::MIN, f64::MIN),
        );
        for l in landmarks {
            lo = Point::new(lo.x.min(l.x), lo.y.min(l.y));
            hi = Point::new(hi.x.max(l.x), hi.y.max(l.y));
        }
        let extent = if landmarks.is_empty() {
            0.0
        } else {
            (hi - lo).norm()
        };
        RobustMap {
            landmarks: landmarks.to_vec(),
            class,
            class_diameter,
            pairs: PairTable::new(landmarks, MAX_PAIR_LENGTH),
            extent,
        }
    }
}

/// The cylinder offset estimated from the data, per diameter class, from the shape of each
/// scan's paired constellation (`RobustTracker::learn_offset` says how): a `WeightedMean`
/// of samples over a window of `OFFSET_WINDOW`.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetEstimate {
    /// Per class: the estimate (metres) and the samples it rests on.
    classes: Vec<(WeightedMean, u64)>,
    /// The estimate over all classes as of the last [`Self::settle`].
    overall: f64,
    /// The offset the detector placed the centres with.
    pub detector: f64,
    /// Whether the estimate follows the data (`--cylinder-offset auto`).
    pub adapt: bool,
    /// The odometry's travel since the last scan that gave samples, metres.
    travel: f64,
}

/// The weight (m²) the odometry's scale rests on at most: a thousand steps of 5 cm.
const SCALE_WINDOW: f64 = 1000.0 * 0.05 * 0.05;
/// The weight of the scale's start, 1: two hundred steps of 5 cm.
const SCALE_PRIOR: f64 = 200.0 * 0.05 * 0.05;
/// A sample of the scale is cut to these (a wheel slip, a heading jump).
const SCALE_BOUNDS: (f64, f64) = (0.8, 1.25);
/// Steps shorter than this (m) say nothing of the scale.
const SCALE_MIN_TRAVEL: f64 = 1e-3;

/// The weight an offset estimate rests on at most (a pair of detections 1 m away, whose
/// distance moves by 1 m per metre of offset, weighs 1).
const OFFSET_WINDOW: f64 = 500.0;
/// A pair of detections whose distance differs from their landmarks' by more than this says
/// nothing about the offset (one of them half hidden, or beside a person), metres.
const OFFSET_PAIR_GATE: f64 = 0.2;
/// Pairs whose distance moves by less than this per metre of offset are not used (nearly on
/// one line with the scanner: their distance is the difference of their ranges).
const OFFSET_MIN_GAIN: f64 = 0.3;
/// Once the estimates a scan's pairs would move rest on their whole window, a scan gives
/// samples only after the odometry travelled this far (metres) since the last that did: the
/// samples of a view seen again from a few centimetres on are nearly its last ones, and a
/// robot that stands (or turns on the spot: the constellation's shape does not turn with it)
/// would fill the window with one view's.
const OFFSET_SPACING: f64 = 0.2;

/// A weighted running mean: the plain weighted mean until the weights reach a window, then an
/// exponential one of that weight, so a wrong start is forgotten.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WeightedMean {
    value: f64,
    /// The weight the value rests on, at most the window.
    weight: f64,
}

impl WeightedMean {
    /// Moves the value towards `sample` by its share `weight` of the weights.
    fn push(&mut self, sample: f64, weight: f64, window: f64) {
        self.weight = (self.weight + weight).min(window);
        self.value += weight / self.weight * (sample - self.value);
    }
}

/// The weight of the `n`-th sample (from 1) in a running mean over `window` samples: a plain
/// mean up to the window, then an exponential one of that length (a constant, no division).
#[inline]
fn running_weight(n: u64, window: u64) -> f64 {
    if n >= window {
        1.0 / window as f64
    } else {
        1.0 / n as f64
    }
}

impl OffsetEstimate {
    /// Starts every class at `start[class]`; fixed when `adapt` is false.
    pub fn new(start: Vec<f64>, detector: f64, adapt: bool) -> OffsetEstimate {
        let mut estimate = OffsetEstimate {
            classes: start
                .into_iter()
                .map(|value| (WeightedMean { value, weight: 0.0 }, 0))
                .collect(),
            overall: detector,
            detector,
            adapt,
            travel: 0.0,
        };
        estimate.settle();
        estimate
    }

    /// The estimate over all classes, weighted by their samples (the mean of their starts
    /// while there are none); a single class's own estimate. As of the last samples a scan
    /// gave (a scan's own samples do not move it while they come).
    pub fn overall(&self) -> f64 {
        self.overall
    }

    /// Takes the samples pushed so far into [`Self::overall`].
    fn settle(&mut self) {
        self.overall = self.weighted();
    }

    fn weighted(&self) -> f64 {
        if let [(m, _)] = self.classes[..] {
            // one class (a map of one diameter, or none given): its estimate
            return m.value;
        }
        let n: u64 = self.classes.iter().map(|c| c.1).sum();
        if n == 0 {
            let k = self.classes.len().max(1) as f64;
            return self.classes.iter().map(|c| c.0.value).sum::<f64>() / k;
        }
        self.classes
            .iter()
            .map(|c| c.0.value * c.1 as f64)
            .sum::<f64>()
            / n as f64
    }

    /// Per class: the estimate (metres) and the samples it rests on.
    pub fn classes(&self) -> impl Iterator<Item = (f64, u64)> + '_ {
        self.classes.iter().map(|&(m, n)| (m.value, n))
    }

    fn of(&self, class: usize) -> f64 {
        self.classes.get(class).map_or(self.detector, |c| c.0.value)
    }

    /// Whether the estimate of `class` rests on its whole window.
    fn full(&self, class: usize) -> bool {
        self.classes
            .get(class)
            .is_some_and(|c| c.0.weight >= OFFSET_WINDOW)
    }

    /// Moves the estimate of `class` towards `sample` by its share `weight` of the weights.
    fn push(&mut self, class: usize, sample: f64, weight: f64) {
        if !self.adapt || !sample.is_finite() {
            return;
        }
        if let Some((m, n)) = self.classes.get_mut(class) {
            *n += 1;
            m.push(sample, weight, OFFSET_WINDOW);
        }
    }
}

/// One scan's input to the robust method.
#[derive(Debug, Clone, Copy)]
pub struct RobustScan<'a> {
    /// Odom-frame pose of the odometry's child frame at the scan's stamp.
    pub odom_from_child: Pose2,
    /// Pose of the laser in the child frame.
    pub child_from_laser: Pose2,
    /// Detected cylinder centres in the laser frame (placed with the detector's offset).
    pub cyl_laser: &'a [Point],
}

/// The robust method's result for one scan.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustStep {
    pub track: Track,
    /// The map pose of the child frame before the landmarks were used.
    pub predicted: Pose2,
    /// The belief after the scan (the pose written and its covariance).
    pub belief: Belief,
    /// Per detection, the landmark it was fused with.
    pub pairs: Vec<Option<usize>>,
    /// Detections that had a landmark within the search but were rejected.
    pub rejected: usize,
    /// RMS distance of the fused detections from their landmarks after the update, metres.
    pub residual_rms: f64,
    /// The detections in the child frame, placed with the estimated offset (their landmark's
    /// class's where paired): the pose written places them in the map.
    pub detections_child: Vec<Point>,
}

impl Track {
    /// The status `/posefix/alignment` gives it.
    pub fn status(self) -> Status {
        match self {
            Track::Corrected => Status::Corrected,
            Track::Predicted => Status::Predicted,
            Track::Lost => Status::Lost,
            Track::Relocalized => Status::Relocalized,
        }
    }
}

impl RobustStep {
    /// What the summary counts of the step: what its record ([`Self::into_corrected`]) says.
    pub fn tally(&self) -> Tally {
        let status = self.track.status();
        Tally {
            status,
            transformed: status.corrected(),
            residual_rms: self.residual_rms,
            pairs: self.pairs.iter().filter(|p| p.is_some()).count(),
        }
    }

    /// The step as the output's record of a scan: its child frame at `odom_from_child` in the
    /// odometry, its laser at `child_from_laser` in the child frame.
    pub fn into_corrected(self, odom_from_child: &Pose2, child_from_laser: &Pose2) -> Corrected {
        let status = self.track.status();
        let map_from_child = self.belief.mean;
        // in place: the child frame's points become the map's
        let mut detections_map = self.detections_child;
        for p in &mut detections_map {
            *p = map_from_child * *p;
        }
        let inliers = self.pairs.iter().filter(|p| p.is_some()).count();
        // the correction as the transform of the predicted detections onto the corrected ones
        let transform = if status.corrected() {
            let t =
                (map_from_child * child_from_laser) * (self.predicted * child_from_laser).inverse();
            Ok(Similarity {
                scale: 1.0,
                cos: t.rotation.cos_angle(),
                sin: t.rotation.sin_angle(),
                tx: t.translation.x,
                ty: t.translation.y,
            })
        } else {
            Err(NoTransform::TooFewPairs)
        };
        let c = self.belief.cov;
        // z, roll and pitch are not estimated: as unknown as a 2-D driver says they are
        let mut covariance = unknown_covariance(&UNESTIMATED);
        for (r, i) in [(0, 0), (1, 1), (2, 5)] {
            for (k, j) in [(0, 0), (1, 1), (2, 5)] {
                // the mean of the two triangles: symmetric to the bit, whatever rounding the
                // filter's updates left
                covariance[i * 6 + j] = 0.5 * (c[(r, k)] + c[(k, r)]);
            }
        }
        Corrected {
            alignment: Alignment {
                detections: self.pairs.len(),
                pairs: inliers,
                transform,
                residual_rms: self.residual_rms,
                spread_sq: 0.0,
                landmark_centroid: Point::origin(),
                paired: self.pairs,
            },
            predicted: self.predicted,
            map_from_child,
            map_from_odom: map_from_child * odom_from_child.inverse(),
            detections_map,
            status,
            outliers: self.rejected,
            covariance,
        }
    }
}

/// A relocalization hypothesis under verification.
#[derive(Debug, Clone, PartialEq)]
struct Candidate {
    map_from_child: Pose2,
    held: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum State {
    Tracking {
        misses: usize,
    },
    /// `reckoned`: the scans in a row on which the dead reckoning (the belief, carried by the
    /// odometry since the track was lost) has held.
    Lost {
        candidates: Vec<Candidate>,
        reckoned: usize,
    },
}

/// The robust method's fold over the scans.
#[derive(Debug, Clone)]
pub struct RobustTracker {
    belief: Belief,
    last_odom: Option<Pose2>,
    state: State,
    /// Pairs fused at the scan before.
    last_inliers: usize,
    /// Scans left of the probation that follows a relocalization, while a pose that explains
    /// too little of its scan counts as a miss.
    probation: usize,
    /// The measured scale of the detections' variance against the model's (covariance
    /// matching: the running mean of the fused residuals' normalised squares per degree of
    /// freedom), and the fusions it rests on.
    noise_scale: (f64, u64),
    /// The tracked residuals' variance per degree of freedom, m² (the running mean over
    /// scans corrected on at least `min_consensus` pairs of Σ |residual|² / (2n − 3)), and
    /// the scans it rests on: the noise the scanner shows, whatever the model says, against
    /// which a relocalization's residuals are tested.
    residual_variance: (f64, u64),
    pub offset: OffsetEstimate,
    /// The odometry's distance scale (what its travel is multiplied by), resting on a weight
    /// of m² (at most `SCALE_WINDOW`).
    odometry_scale: WeightedMean,
    params: RobustParams,
    /// The scan's detections and the buffers of its association and fusion, kept from scan
    /// to scan (nothing in them outlives a step).
    detections: Vec<Detection>,
    scratch: Scratch,
}

/// The buffers the association and the fusion fill on every scan.
#[derive(Debug, Clone, Default)]
struct Scratch {
    candidates: Vec<(f64, usize, usize)>,
    observations: Vec<Observation>,
    residuals: Vec<f64>,
}

/// A detection prepared for association: in the child frame, with its range and direction.
#[derive(Debug, Clone, Copy)]
struct Detection {
    /// Its index in the scan's detections (`RobustScan::cyl_laser`).
    input: usize,
    /// In the laser frame, as detected.
    laser: Point,
    range: f64,
    /// In the child frame, as detected (placed with the detector's offset).
    child: Point,
    /// The beam's direction in the child frame (a unit vector; zero at range 0).
    beam: nalgebra::Vector2<f64>,
}

impl Detection {
    fn new(input: usize, laser: Point, child_from_laser: &Pose2) -> Detection {
        let range = laser.coords.norm();
        let inv_range = if range > 0.0 { 1.0 / range } else { 0.0 };
        Detection {
            input,
            laser,
            range,
            // zero at range 0
            beam: child_from_laser.rotation * (laser.coords * inv_range),
            child: child_from_laser * laser,
        }
    }
}

impl RobustTracker {
    /// Starts at `map_from_child` (the initial pose) with the parameters' initial uncertainty.
    pub fn new(map_from_child: Pose2, offset: OffsetEstimate, params: RobustParams) -> Self {
        let [sx, sy, st] = params.initial_sigma;
        RobustTracker {
            belief: Belief::new(
                map_from_child,
                Matrix3::from_diagonal(&Vector3::new(sx * sx, sy * sy, st * st)),
            ),
            last_odom: None,
            state: State::Tracking { misses: 0 },
            last_inliers: 0,
            probation: 0,
            noise_scale: (1.0, 0),
            residual_variance: (0.0, 0),
            offset,
            odometry_scale: WeightedMean {
                value: 1.0,
                weight: SCALE_PRIOR,
            },
            params,
            detections: Vec::new(),
            scratch: Scratch::default(),
        }
    }

    /// The variance of detection `d` placed with `offset`: the model's at the centre's range
    /// from the scanner (along the beam: no square root), scaled by what the residuals show.
    fn variance(&self, d: &Detection, offset: f64) -> f64 {
        let range = d.range + (offset - self.offset.detector);
        self.params.measurement.variance(range) * self.noise_scale.0
    }

    /// Learns the variance scale from a fusion's residuals.
    fn learn_noise(&mut self, residual_sq_normalised: f64, pairs: usize) {
        if pairs < 2 {
            return;
        }
        let sample = residual_sq_normalised / dof(pairs) as f64 * self.noise_scale.0;
        let (v, n) = &mut self.noise_scale;
        *n += 1;
        let w = running_weight(*n, NOISE_WINDOW);
        *v = (*v + w * (sample - *v)).clamp(NOISE_SCALE_MIN, NOISE_SCALE_MAX);
    }

    /// Whether a relocalization hypothesis' residuals are consistent with the noise the
    /// tracked residuals have shown (χ² at 99.9 % for 2n − 3 degrees of freedom). A look-alike
    /// constellation of landmarks and clutter elsewhere fits within the inlier radius, but
    /// several times looser than a scanner of centimetres fits the true pose. True before the
    /// residuals have been measured on `MEASURED_SCANS` scans.
    fn fits_like_tracking(&self, h: &crate::core::relocalize::Hypothesis) -> bool {
        let n = h.inliers.len();
        self.fits_tracked(n as f64 * h.residual_rms * h.residual_rms, n)
    }

    /// Whether `ssq` (Σ |residual|², m²) over `pairs` pairs passes the test of
    /// [`fits_like_tracking`](Self::fits_like_tracking).
    fn fits_tracked(&self, ssq: f64, pairs: usize) -> bool {
        let (variance, scans) = self.residual_variance;
        if !self.params.residual_check || scans < MEASURED_SCANS {
            return true;
        }
        // a noiseless simulation would measure 0 and refuse every pose that is not exact
        ssq <= chi2_99(dof(pairs)) * variance.max(RESIDUAL_FLOOR)
    }

    /// Σ |residual|² (m²) of `pairs` at `pose`: each detection placed with its landmark's
    /// offset.
    fn residual_ssq(
        &self,
        pose: &Pose2,
        detections: &[Detection],
        pairs: &[(usize, usize)],
        map: &RobustMap,
    ) -> f64 {
        pairs
            .iter()
            .map(|&(i, a)| {
                let q = pose * self.in_child(&detections[i], Some(map.class[a]));
                (q - map.landmarks[a]).norm_squared()
            })
            .sum()
    }

    /// Learns the tracked residuals' variance from a scan's `ssq` (Σ |residual|², m²) over
    /// `pairs` pairs.
    fn learn_residual_variance(&mut self, ssq: f64, pairs: usize) {
        if pairs < 2 || pairs < self.params.min_consensus {
            return;
        }
        let (v, n) = &mut self.residual_variance;
        let mut sample = ssq / dof(pairs) as f64;
        if *n >= MEASURED_SCANS {
            // a scan of a biased pair (a cylinder half hidden, a leg beside it) is not the
            // scanner's noise: the tail is cut at a few times the estimate
            sample = sample.min(RESIDUAL_TAIL * *v);
        }
        *n += 1;
        *v += running_weight(*n, NOISE_WINDOW) * (sample - *v);
    }

    /// The odometry's distance scale learnt so far (`None` when it is not learnt).
    pub fn odometry_scale(&self) -> Option<f64> {
        self.params
            .odometry_scale
            .then_some(self.odometry_scale.value)
    }

    /// Whether the track is lost now.
    pub fn lost(&self) -> bool {
        matches!(self.state, State::Lost { .. })
    }

    /// The detection in the child frame, placed with the offset of `class` (or the overall
    /// estimate for `None`).
    fn in_child(&self, d: &Detection, class: Option<usize>) -> Point {
        let offset = match class {
            Some(c) => self.offset.of(c),
            None => self.offset.overall(),
        };
        self.placed(d, offset)
    }

    /// The detection in the child frame, placed with `offset`.
    fn placed(&self, d: &Detection, offset: f64) -> Point {
        d.child + d.beam * (offset - self.offset.detector)
    }

    /// Processes one scan: its result, and the filter's step for the smoother.
    #[inline(always)]
    pub fn step(&mut self, scan: &RobustScan<'_>, map: &RobustMap) -> (RobustStep, FilterStep) {
        let mut jacobian = Matrix3::identity();
        let started = self.last_odom.is_some();
        let before = self.belief.mean;
        // the odometry's travel on this step, before its scale is applied
        let mut travel = 0.0;
        if let Some(last) = self.last_odom {
            let mut step = last.inverse() * scan.odom_from_child;
            travel = step.translation.vector.norm();
            step.translation.vector *= self.odometry_scale.value;
            jacobian = self.belief.predict(&step, &self.params.motion);
            if let State::Lost { candidates, .. } = &mut self.state {
                for c in candidates.iter_mut() {
                    c.map_from_child *= step;
                }
            }
        }
        self.last_odom = Some(scan.odom_from_child);
        let prior = self.belief;
        let predicted = self.belief.mean;
        // the finite detections
        let mut detections = std::mem::take(&mut self.detections);
        let mut scratch = std::mem::take(&mut self.scratch);
        detections.clear();
        detections.extend(
            scan.cyl_laser
                .iter()
                .enumerate()
                .filter(|(_, c)| c.x.is_finite() && c.y.is_finite())
                .map(|(i, c)| Detection::new(i, *c, &scan.child_from_laser)),
        );
        let mut pairs = Pairs::new();
        let Outcome {
            track,
            rejected,
            ssq,
        } = match self.state {
            State::Tracking { .. } => self.track(&detections, scan, map, &mut pairs, &mut scratch),
            State::Lost { .. } => self.search(&detections, scan, map, &mut pairs, &mut scratch),
        };
        // results per input detection
        let mut paired = vec![None; scan.cyl_laser.len()];
        for &(i, a) in &pairs {
            paired[detections[i].input] = Some(a);
        }
        let mean = self.belief.mean;
        if track == Track::Corrected && pairs.len() >= self.params.min_consensus {
            self.learn_odometry_scale(&before, &predicted, &mean, travel);
        }
        let ssq = ssq.unwrap_or_else(|| self.residual_ssq(&mean, &detections, &pairs, map));
        let residual_rms = if pairs.is_empty() {
            0.0
        } else {
            (ssq / pairs.len() as f64).sqrt()
        };
        self.offset.travel += travel;
        if matches!(track, Track::Corrected | Track::Relocalized) {
            self.learn_offset(&detections, &pairs, map);
        }
        if track == Track::Corrected {
            self.learn_residual_variance(ssq, pairs.len());
        }
        let mut di = 0;
        let detections_child = scan
            .cyl_laser
            .iter()
            .enumerate()
            .map(|(k, c)| {
                if di < detections.len() && detections[di].input == k {
                    di += 1;
                    self.in_child(&detections[di - 1], paired[k].map(|a| map.class[a]))
                } else {
                    scan.child_from_laser * c
                }
            })
            .collect();
        let mut belief = self.belief;
        if track == Track::Lost {
            // the dead reckoning says little: as little as the map's extent
            let e = map.extent.max(1.0);
            let floor =
                Matrix3::from_diagonal(&Vector3::new(e * e, e * e, std::f64::consts::PI.powi(2)));
            belief.cov = belief.cov.zip_map(&floor, |a, b| a.max(b));
            belief.cov = Matrix3::from_diagonal(&belief.cov.diagonal());
        }
        let filter = FilterStep {
            prior,
            filtered: self.belief,
            jacobian,
            // a restart or a lost track breaks the chain of the motion model
            linked: started && !matches!(track, Track::Lost | Track::Relocalized),
        };
        let step = RobustStep {
            track,
            predicted,
            belief,
            pairs: paired,
            rejected,
            residual_rms,
            detections_child,
        };
        self.detections = detections;
        self.scratch = scratch;
        (step, filter)
    }

    /// The observations of `pairs`, into `obs` (cleared first).
    #[inline(always)]
    fn observations(
        &self,
        detections: &[Detection],
        pairs: &[(usize, usize)],
        map: &RobustMap,
        obs: &mut Vec<Observation>,
    ) {
        obs.clear();
        obs.extend(pairs.iter().map(|&(i, a)| {
            let (d, offset) = (&detections[i], self.offset.of(map.class[a]));
            Observation::new(
                self.placed(d, offset),
                map.landmarks[a],
                self.variance(d, offset),
            )
        }));
    }

    /// Tracking: gated pairs, checked jointly; a consensus search when they are too few or
    /// their fusion is inconsistent with the prediction's covariance.
    #[inline(always)]
    fn track(
        &mut self,
        detections: &[Detection],
        scan: &RobustScan<'_>,
        map: &RobustMap,
        pairs: &mut Pairs,
        scratch: &mut Scratch,
    ) -> Outcome {
        let p = self.params;
        let mut rejected = self.gated_pairs(detections, map, pairs, &mut scratch.candidates);
        let prior = self.belief;
        let (mut cost, mut tracked_ssq) = (0.0, 0.0);
        if !pairs.is_empty() {
            let fused = self.fuse_checked(detections, pairs, map, scratch);
            rejected += fused.dropped;
            (cost, tracked_ssq) = (fused.cost, fused.residual_ssq);
        }
        let mut track = if pairs.is_empty() {
            Track::Predicted
        } else {
            Track::Corrected
        };
        // inconsistent with the model's noise, or fitting looser than tracking has (a heading
        // jump can leave the filter beside the true pose, pairing most landmarks a few
        // centimetres off: within the model's noise, not the scanner's)
        let loose = pairs.len() >= p.min_consensus
            && !self.fits_tracked(tracked_ssq / LOOSE_MARGIN, pairs.len());
        // the residuals at the belief are the results' too (a restart replaces them)
        let mut tracked = tracked_ssq;
        let inconsistent = !pairs.is_empty() && cost > chi2_99(2 * pairs.len()) || loose;
        // fewer pairs than the scan before by two or more: a slip may have moved the gates
        // off most landmarks while a few still pass
        let dropped = pairs.len() + 2 <= self.last_inliers;
        // the pairs a consensus must reach to be taken (see below): with fewer candidates it
        // need not be searched for
        let needed = if inconsistent {
            p.min_consensus
        } else if pairs.len() < p.min_consensus {
            p.min_consensus.max(pairs.len() + 1)
        } else {
            pairs.len() + 2
        };
        if p.recover
            && detections.len() >= needed
            && (pairs.len() < p.min_consensus || inconsistent || dropped)
        {
            let radii: SmallVec<[f64; 16]> = detections
                .iter()
                .map(|d| p.recovery_radius + p.recovery_heading * d.range)
                .collect();
            if let Some(h) = self.consensus(detections, map, &prior.mean, &radii, needed) {
                let more = if pairs.len() < p.min_consensus {
                    h.pairs.len() > pairs.len()
                } else {
                    h.pairs.len() >= pairs.len() + 2
                };
                // the consensus' own pose and covariance (its pairs fused without a prior):
                // the prediction is wrong only when the two disagree beyond both their
                // uncertainties
                let flat = Belief::new(
                    h.map_from_child,
                    Matrix3::from_diagonal(&Vector3::new(FLAT, FLAT, FLAT)),
                );
                let mut kept = h.pairs.clone();
                // and a restart from it must fit as tracking did (a look-alike of landmarks and
                // clutter near the prediction fits three pairs within the inlier radius, loosely)
                let (outside, fits) =
                    match self.fit_checked(&flat, detections, &mut kept, map, scratch) {
                        Fit {
                            belief: Some((alone, _)),
                            residual_ssq,
                            ..
                        } if kept.len() >= p.min_consensus => {
                            let d = difference(&alone.mean, &prior.mean);
                            let outside = inverse_symmetric(&(prior.cov + alone.cov))
                                .is_none_or(|i| (d.transpose() * i * d)[(0, 0)] >= CHI2_3);
                            (outside, self.fits_tracked(residual_ssq, kept.len()))
                        }
                        _ => (false, true),
                    };
                // rejecting the prediction takes more than one detection the gate refused: at
                // least two more pairs than the gate gave, or a gate that gave fewer than two
                // or an inconsistent set (a single biased detection, half hidden behind
                // another, can pull a fit of three)
                let decisive = kept.len() >= pairs.len() + 2 || pairs.len() < 2 || inconsistent;
                let inside = !outside;
                if h.pairs.len() >= p.min_consensus
                    && (more || inconsistent)
                    && (inside || decisive && fits)
                {
                    self.belief = prior;
                    if !inside {
                        // the prediction is wrong: start again from the consensus alone
                        self.belief = flat;
                    }
                    *pairs = h.pairs;
                    let fit = self.fuse_checked(detections, pairs, map, scratch);
                    rejected = h.rejected + fit.dropped;
                    tracked = fit.residual_ssq;
                    track = if inside {
                        Track::Corrected
                    } else {
                        Track::Relocalized
                    };
                }
            }
        }
        self.last_inliers = pairs.len();
        // a scan with enough detections that gives fewer than two pairs is a miss: a single
        // detection lands near some landmark wherever the robot is, so one pair confirms
        // nothing
        // and so is, on probation after a relocalization, a pose that explains too little:
        // on fewer pairs than a consensus takes, the landmarks it places in the scan's view
        // should mostly be detected (a pair of detections that fits a pair of landmarks
        // elsewhere on the map does not). Not always: people walking by hide landmarks from
        // a pose that is right, so a long track is not put in doubt by it
        if track == Track::Relocalized {
            self.probation = p.probation;
        }
        let weak = self.probation > 0
            && (2..p.min_consensus).contains(&pairs.len())
            && !explains(&self.belief.mean, pairs.len(), detections, scan, map);
        self.probation = self.probation.saturating_sub(1);
        let State::Tracking { misses } = &mut self.state else {
            unreachable!("tracking")
        };
        if detections.len() >= p.min_consensus && pairs.len() < 2 || weak {
            *misses += 1;
        } else if pairs.len() >= 2 {
            *misses = 0;
        }
        let sigma = self.belief.cov[(0, 0)].max(self.belief.cov[(1, 1)]).sqrt();
        if *misses >= p.lost_after || sigma > p.lost_sigma {
            self.state = State::Lost {
                candidates: Vec::new(),
                reckoned: 0,
            };
            track = Track::Lost;
        }
        Outcome {
            track,
            rejected,
            ssq: Some(tracked),
        }
    }

    /// The gated, one-to-one pairs of the current belief, into `pairs`; returns how many
    /// detections had a landmark in their gate but lost it to a closer detection.
    #[inline(always)]
    fn gated_pairs(
        &self,
        detections: &[Detection],
        map: &RobustMap,
        pairs: &mut Pairs,
        candidates: &mut Vec<(f64, usize, usize)>,
    ) -> usize {
        let p = self.params;
        candidates.clear();
        let offset = self.offset.overall();
        let mut with_candidate = 0;
        // whether a detection or a landmark may have two candidates: a bit per landmark index
        // modulo 64 (a bit set twice is a conflict or an index 64 apart)
        let (mut landmarks, mut conflict) = (0u64, false);
        for (i, d) in detections.iter().enumerate() {
            let child = self.placed(d, offset);
            let (q, s) = self.belief.place(&child, self.variance(d, offset));
            let Some(gate) = Gate::of(q, &s) else {
                continue;
            };
            // the circle around the gate's ellipse: its radius² is the gate times S's largest
            // eigenvalue, which the trace bounds (S is positive definite). A landmark inside the
            // ellipse is inside either circle, so the wider one finds the same pairs, without
            // a square root
            let r_sq = if p.covariance_gate {
                // both finite (the gate's S is): the smaller, without `min`'s care for NaN
                let (r_sq, max_sq) = (p.gate * gate.trace(), p.max_gate * p.max_gate);
                if r_sq < max_sq {
                    r_sq
                } else {
                    max_sq
                }
            } else {
                p.max_gate * p.max_gate
            };
            let before = candidates.len();
            // in the index's order: one_to_one orders the candidates fully where two may
            // conflict
            map.pairs.index().for_each_within_sq(&q, r_sq, |a, _| {
                let m = gate.distance_sq(&map.landmarks[a]);
                if m < p.gate || !p.covariance_gate {
                    candidates.push((m, i, a));
                    let bit = 1u64 << (a % 64);
                    conflict |= landmarks & bit != 0;
                    landmarks |= bit;
                }
            });
            let found = candidates.len() - before;
            conflict |= found > 1;
            with_candidate += usize::from(found > 0);
        }
        if conflict {
            one_to_one(candidates, pairs);
        } else {
            // a landmark for each detection with one, none twice (the common case): all of
            // them, in the detections' order
            pairs.clear();
            pairs.extend(candidates.iter().map(|&(_, i, a)| (i, a)));
        }
        with_candidate - pairs.len()
    }

    /// Fuses `pairs` into the belief; a pair whose residual after the fusion exceeds the gate
    /// is dropped (the worst first) and the rest fused again from the prior. Returns the fit
    /// (how many were dropped, the fusion's cost, its residuals).
    #[inline(always)]
    fn fuse_checked(
        &mut self,
        detections: &[Detection],
        pairs: &mut Pairs,
        map: &RobustMap,
        scratch: &mut Scratch,
    ) -> Fit {
        let fit = self.fit_checked(&self.belief, detections, pairs, map, scratch);
        if let Some((belief, ssq)) = fit.belief {
            self.learn_noise(ssq, pairs.len());
            self.belief = belief;
        }
        fit
    }

    /// `prior` with `pairs` fused, dropping the worst pair while its residual after the fusion
    /// exceeds the gate (`pairs` keeps the rest). `None` when no pair is left.
    #[inline(always)]
    fn fit_checked(
        &self,
        prior: &Belief,
        detections: &[Detection],
        pairs: &mut Pairs,
        map: &RobustMap,
        scratch: &mut Scratch,
    ) -> Fit {
        let mut dropped = 0;
        let Scratch {
            observations: obs,
            residuals,
            ..
        } = scratch;
        while !pairs.is_empty() {
            self.observations(detections, pairs, map, obs);
            // from the prior: the iterated update converges from it in one to three steps, as
            // it did from a closed-form fit of the same pairs (the same poses on every hard
            // case, with less work)
            let mut b = *prior;
            let cost = b.update_with_residuals(obs, residuals);
            // the residuals normalised by their noise: their sum, and the worst; and their sum
            // in m²
            let (mut ssq, mut residual_ssq) = (0.0, 0.0);
            let mut worst = (0.0, 0);
            for (k, (&r, o)) in residuals.iter().zip(obs.iter()).enumerate() {
                ssq += r;
                residual_ssq += r * o.variance;
                if r > worst.0 {
                    worst = (r, k);
                }
            }
            if !self.params.reject
                || worst.0 <= self.params.gate
                || pairs.len() == 1 && worst.0 <= self.params.gate * 4.0
            {
                return Fit {
                    belief: Some((b, ssq)),
                    residual_ssq,
                    dropped,
                    cost,
                };
            }
            pairs.remove(worst.1);
            dropped += 1;
        }
        Fit {
            belief: None,
            residual_ssq: 0.0,
            dropped,
            cost: 0.0,
        }
    }

    /// The best consensus hypothesis near `around`: detection `i` may go to any landmark within
    /// `radii[i]` of where `around` places it. `None` when there is none, or when it could not
    /// reach `needed` pairs (fewer detections or landmarks among the candidates): its pairs
    /// are one-to-one among them.
    fn consensus(
        &self,
        detections: &[Detection],
        map: &RobustMap,
        around: &Pose2,
        radii: &[f64],
        needed: usize,
    ) -> Option<Hypothesis> {
        let offset = self.offset.overall();
        let child: SmallVec<[Point; 16]> =
            detections.iter().map(|d| self.placed(d, offset)).collect();
        let mut cands: SmallVec<[(usize, usize); 64]> = SmallVec::new();
        let mut near = crate::core::index::Neighbours::new();
        for (i, c) in child.iter().enumerate() {
            near.clear();
            map.pairs.index().within(&(around * c), radii[i], &mut near);
            cands.extend(near.iter().map(|&a| (i, a)));
        }
        let with_candidate = distinct(cands.iter().map(|c| c.0));
        if with_candidate < needed || distinct(cands.iter().map(|c| c.1)) < needed {
            return None;
        }
        let tol = self.params.inlier_radius;
        let mut best: Option<(usize, f64, Pose2)> = None;
        for (x, &(i, a)) in cands.iter().enumerate() {
            for &(j, b) in &cands[x + 1..] {
                if i == j || a == b {
                    continue;
                }
                let dd = (child[i] - child[j]).norm();
                let dl = (map.landmarks[a] - map.landmarks[b]).norm();
                if (dd - dl).abs() > 2.0 * tol || dd < 2.0 * tol {
                    continue;
                }
                let h = two_point_pose(&child[i], &child[j], &map.landmarks[a], &map.landmarks[b]);
                let (n, cost) = score(&h, &child, &cands, map, tol);
                let better = match best {
                    None => true,
                    Some((bn, bc, _)) => n > bn || n == bn && cost < bc,
                };
                if better {
                    best = Some((n, cost, h));
                }
            }
        }
        let (_, _, mut h) = best?;
        // refine on the inliers, twice
        let mut pairs = SmallVec::new();
        for _ in 0..2 {
            pairs = inliers(&h, &child, &cands, map, tol);
            let left: SmallVec<[Point; 16]> = pairs.iter().map(|&(i, _)| child[i]).collect();
            let right: SmallVec<[Point; 16]> =
                pairs.iter().map(|&(_, a)| map.landmarks[a]).collect();
            if let Ok(t) = estimate(&left, &right, true) {
                h = compose_fit(&t);
            }
        }
        Some(Hypothesis {
            map_from_child: h,
            rejected: with_candidate - pairs.len(),
            pairs,
        })
    }

    /// Lost: verify the candidates, look for new ones over the whole map, and resume once one
    /// has held.
    fn search(
        &mut self,
        detections: &[Detection],
        scan: &RobustScan<'_>,
        map: &RobustMap,
        pairs: &mut Pairs,
        scratch: &mut Scratch,
    ) -> Outcome {
        let p = self.params;
        let State::Lost {
            candidates,
            reckoned,
        } = &mut self.state
        else {
            unreachable!("lost")
        };
        if !p.relocalize {
            return Outcome {
                track: Track::Lost,
                rejected: 0,
                ssq: None,
            };
        }
        let mut kept = std::mem::take(candidates);
        let reckoned = *reckoned;
        // the dead reckoning is a hypothesis too, and the likeliest while the track was lost
        // among people and clutter rather than by a kidnap: it holds on a scan whose gated
        // pairs (its own covariance's gates) are two or more, consistent, and explain the scan
        let mut local = Pairs::new();
        let mut local_rejected = 0;
        let mut reckoning = None;
        if p.dead_reckoning && detections.len() >= 2 {
            local_rejected = self.gated_pairs(detections, map, &mut local, &mut scratch.candidates);
            if local.len() >= 2 {
                let fit = self.fit_checked(&self.belief, detections, &mut local, map, scratch);
                local_rejected += fit.dropped;
                if let Some((b, _)) = fit.belief {
                    if local.len() >= 2
                        && fit.cost <= chi2_99(2 * local.len())
                        && explains(&b.mean, local.len(), detections, scan, map)
                    {
                        reckoning = Some(b);
                    }
                }
            }
        }
        let reckoned = if reckoning.is_some() { reckoned + 1 } else { 0 };
        let support = if reckoning.is_some() { local.len() } else { 0 };
        // verification: each candidate's own consensus in a small window
        let child: SmallVec<[Point; 16]> =
            detections.iter().map(|d| self.in_child(d, None)).collect();
        let radii: SmallVec<[f64; 16]> = detections.iter().map(|_| 2.0 * p.inlier_radius).collect();
        let mut next: Vec<Candidate> = Vec::new();
        for c in kept.drain(..) {
            if detections.len() < p.min_consensus {
                next.push(c); // nothing to test it with: carry it on
                continue;
            }
            if let Some(h) =
                self.consensus(detections, map, &c.map_from_child, &radii, p.min_consensus)
            {
                // held: enough pairs, explaining the scan, fitting as tracking did
                let ssq = self.residual_ssq(&h.map_from_child, detections, &h.pairs, map);
                if h.pairs.len() >= p.min_consensus
                    && explains(&h.map_from_child, h.pairs.len(), detections, scan, map)
                    && self.fits_tracked(ssq, h.pairs.len())
                {
                    next.push(Candidate {
                        map_from_child: h.map_from_child,
                        held: c.held + 1,
                    });
                }
            }
        }
        if detections.len() >= p.min_consensus {
            let rp = RelocalizeParams {
                refined_inlier_radius: p.inlier_radius,
                min_inliers: p.min_consensus,
                ..RelocalizeParams::default()
            };
            let found = relocalize(&child, &map.landmarks, &map.pairs, &rp);
            // a look-alike constellation elsewhere may come within one inlier of the truth on
            // a large map: a new hypothesis needs a margin of two (it is verified on the next
            // scans anyway)
            let clear = ambiguity(&found).is_clear(2);
            for h in found.iter().take(if clear { 1 } else { MAX_CANDIDATES }) {
                if !explains(&h.map_from_laser, h.inliers.len(), detections, scan, map)
                    || !self.fits_like_tracking(h)
                {
                    continue;
                }
                // a hypothesis the dead reckoning rules out (a kidnap, or a look-alike
                // elsewhere) needs two pairs more than the dead reckoning holds on: a track
                // lost among people and clutter keeps its dead reckoning close, and three
                // clutter cylinders and landmarks fit three landmarks elsewhere often enough
                if h.inliers.len() < support + 2
                    && self.belief.pose_distance_sq(&h.map_from_laser) >= CHI2_3
                {
                    continue;
                }
                let fresh = next.iter().all(|c| {
                    let d = difference(&c.map_from_child, &h.map_from_laser);
                    d.x.hypot(d.y) > 0.3 || d.z.abs() > 0.1
                });
                if fresh && next.len() < MAX_CANDIDATES {
                    next.push(Candidate {
                        map_from_child: h.map_from_laser,
                        held: 1,
                    });
                }
            }
        }
        // a winner: held long enough, and the only one that has; a candidate the dead
        // reckoning agrees with is no rival of it
        next.sort_by_key(|c| std::cmp::Reverse(c.held));
        let agrees = |c: &Candidate| self.belief.pose_distance_sq(&c.map_from_child) < CHI2_3;
        let winner = match next.as_slice() {
            [first, rest @ ..]
                if first.held >= p.confirm_scans
                    && rest.iter().all(|c| c.held + 1 < first.held)
                    && (!p.dead_reckoning || reckoned + 1 < first.held || agrees(first)) =>
            {
                Some(first.map_from_child)
            }
            _ => None,
        };
        if let (None, Some(b)) = (winner, reckoning) {
            if reckoned >= p.confirm_scans && next.iter().all(|c| c.held < reckoned || agrees(c)) {
                self.belief = b;
                self.state = State::Tracking { misses: 0 };
                self.probation = p.probation;
                *pairs = local;
                return Outcome {
                    track: Track::Relocalized,
                    rejected: local_rejected,
                    ssq: None,
                };
            }
        }
        if let Some(w) = winner {
            let [sx, sy, st] = p.initial_sigma;
            self.belief = Belief::new(
                w,
                Matrix3::from_diagonal(&Vector3::new(sx * sx, sy * sy, st * st)),
            );
            self.state = State::Tracking { misses: 0 };
            self.probation = p.probation;
            let mut rejected = self.gated_pairs(detections, map, pairs, &mut scratch.candidates);
            let fit = self.fuse_checked(detections, pairs, map, scratch);
            rejected += fit.dropped;
            return Outcome {
                track: Track::Relocalized,
                rejected,
                ssq: Some(fit.residual_ssq),
            };
        }
        self.state = State::Lost {
            candidates: next,
            reckoned,
        };
        Outcome {
            track: Track::Lost,
            rejected: 0,
            ssq: None,
        }
    }

    /// Learns the odometry's distance scale from a corrected scan: the correction along the
    /// predicted motion (from `before` to `predicted`; the filter's mean is `corrected`) over
    /// the odometry's `travel` is the share of the step its scale was off by, seen through
    /// the filter's gain, so the estimate moves towards the scale whose corrections along the
    /// motion are zero on average. Each sample weighs its travel² (a long step says more than
    /// a short one; a turn on the spot nothing); a wheel slip's sample is cut at the bounds.
    ///
    /// An odometry that runs long or short leaves the filter behind or ahead of the truth
    /// along the path (a 3 % short one, 4.6 mm behind on a 180° view, smoothed): its model
    /// takes the odometry's errors for zero-mean noise, and no lag of smoothing takes a
    /// steady bias away.
    #[inline(always)]
    fn learn_odometry_scale(
        &mut self,
        before: &Pose2,
        predicted: &Pose2,
        corrected: &Pose2,
        travel: f64,
    ) {
        if !self.params.odometry_scale || travel < SCALE_MIN_TRAVEL {
            return;
        }
        let moved = predicted.translation.vector - before.translation.vector;
        let along = (corrected.translation.vector - predicted.translation.vector)
            .dot(&(moved / moved.norm().max(SCALE_MIN_TRAVEL)));
        let scale = &mut self.odometry_scale;
        let sample = (scale.value + along / travel).clamp(SCALE_BOUNDS.0, SCALE_BOUNDS.1);
        scale.push(sample, travel * travel, SCALE_WINDOW);
    }

    /// Learns the cylinder offsets from the shape of the paired constellation, which no pose
    /// changes: two detections placed with the right offsets are as far apart as their
    /// landmarks on the map. For detections `i`, `j` (directions `uᵢ`, `uⱼ` from the scanner)
    /// placed with offsets `oᵢ`, `oⱼ` at distance `D`, the distance moves by `gᵢ = (cᵢ − cⱼ)·uᵢ / D`
    /// per metre of `oᵢ` and by `gⱼ = −(cᵢ − cⱼ)·uⱼ / D` per metre of `oⱼ`; the gap `L − D` to
    /// the landmarks' distance `L` gives the sample `o + (L − D) / g` (with `g = gᵢ + gⱼ` for two
    /// landmarks of one class), weighted by `g²` over the pair's variance.
    ///
    /// The pairs are in scan order, and each detection goes with the one half the list
    /// further on (the last of an odd count with the first): the pairs far apart in bearing,
    /// whose distance the offset moves most, `⌈n / 2⌉` of them instead of all `n (n − 1) / 2`.
    ///
    /// The radial residuals of the fused pose say the same on a view all around, but not on
    /// a view to one side: a pose that leans ahead of the truth (a filter behind an odometry
    /// that runs long) reads as a shorter offset, and the shorter offset pulls the pose
    /// further ahead (a 180° view learnt 52 mm for 65 mm).
    #[inline(always)]
    fn learn_offset(
        &mut self,
        detections: &[Detection],
        pairs: &[(usize, usize)],
        map: &RobustMap,
    ) {
        let n = pairs.len();
        if !self.offset.adapt || n < self.params.min_consensus.max(2) {
            return;
        }
        if self.offset.travel < OFFSET_SPACING
            && pairs.iter().all(|&(_, a)| self.offset.full(map.class[a]))
        {
            return;
        }
        self.offset.travel = 0.0;
        let unit_weight = 2.0 * self.params.measurement.variance(1.0);
        let half = n.div_ceil(2);
        // every detection once (an odd count's first twice): a scan gives ⌈n / 2⌉ samples,
        // whether its count is odd or even
        let (ahead, behind) = pairs.split_at(half);
        for (&(i, a), &(j, b)) in ahead.iter().zip(behind.iter().chain(&pairs[..1])) {
            let (di, dj) = (&detections[i], &detections[j]);
            if di.range <= 0.0 || dj.range <= 0.0 {
                continue;
            }
            let (ca, cb) = (map.class[a], map.class[b]);
            let (oa, ob) = (self.offset.of(ca), self.offset.of(cb));
            // in the child frame, whose distances are the laser's: the detections placed, and
            // their directions from the scanner
            let (ui, uj) = (&di.beam, &dj.beam);
            let d = self.placed(di, oa) - self.placed(dj, ob);
            let distance = d.norm();
            let gap = (map.landmarks[a] - map.landmarks[b]).norm() - distance;
            if distance <= 0.0 || gap.abs() > OFFSET_PAIR_GATE {
                continue;
            }
            let w = unit_weight / (self.variance(di, oa) + self.variance(dj, ob));
            let along = 1.0 / distance;
            let (gi, gj) = (d.dot(ui) * along, -d.dot(uj) * along);
            let mut sample = |class, offset, g: f64| {
                if g > OFFSET_MIN_GAIN {
                    self.offset.push(class, offset + gap / g, w * g * g);
                }
            };
            if ca == cb {
                sample(ca, oa, gi + gj);
            } else {
                // one class at a time, the other held: at the estimates' common fixed point
                // the gaps vanish
                sample(ca, oa, gi);
                sample(cb, ob, gj);
            }
        }
        self.offset.settle();
    }
}

/// Pairs (detection, landmark): filled in place by the association, never returned by value
/// (they are a few hundred bytes, moved several times a scan otherwise).
type Pairs = SmallVec<[(usize, usize); 16]>;

const MAX_CANDIDATES: usize = 8;
/// Fusions the variance scale averages over.
const NOISE_WINDOW: u64 = 200;
/// The variance scale stays within these (σ from 0.5× to 5× the model's).
const NOISE_SCALE_MIN: f64 = 0.25;
const NOISE_SCALE_MAX: f64 = 25.0;
/// Scans the tracked residuals' variance rests on before a relocalization's residuals are
/// tested against it.
const MEASURED_SCANS: u64 = 20;
/// The least variance the residual check assumes, m² per degree of freedom (1 mm).
const RESIDUAL_FLOOR: f64 = 1e-6;
/// A scan's residual variance enters the running mean at most this many times the mean.
const RESIDUAL_TAIL: f64 = 3.0;
/// 99.9 % of χ² with 3 degrees of freedom.
const CHI2_3: f64 = 16.27;

/// What [`RobustTracker::fit_checked`] gives: the posterior and its normalised squared
/// residuals (none when every pair was dropped), the pairs dropped, the fusion's cost.
struct Fit {
    belief: Option<(Belief, f64)>,
    /// Σ |residual|² (m²) of the pairs kept, at the posterior (0 when none is left): what
    /// [`RobustTracker::residual_ssq`] gives at its mean.
    residual_ssq: f64,
    dropped: usize,
    cost: f64,
}

/// Negative information: whether a hypothesis `map_from_child` on which `matched` detections
/// land on a landmark also explains the landmarks it does not see. The landmarks it places
/// inside the scan's envelope (the bearings and the range of its detections) should mostly
/// be detected: a look-alike constellation elsewhere puts landmarks in view that the scan does
/// not have.
fn explains(
    map_from_child: &Pose2,
    matched: usize,
    detections: &[Detection],
    scan: &RobustScan<'_>,
    map: &RobustMap,
) -> bool {
    let (mut lo, mut hi, mut far) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for d in detections {
        let b = d.laser.y.atan2(d.laser.x);
        lo = lo.min(b);
        hi = hi.max(b);
        far = far.max(d.range);
    }
    let map_from_laser = map_from_child * scan.child_from_laser;
    let laser_from_map = map_from_laser.inverse();
    let mut near = crate::core::index::Neighbours::new();
    let origin = Point::from(map_from_laser.translation.vector);
    map.pairs.index().within(&origin, far, &mut near);
    let expected = near
        .iter()
        .filter(|&&a| {
            let l = laser_from_map * map.landmarks[a];
            let b = l.y.atan2(l.x);
            b >= lo && b <= hi
        })
        .count();
    2 * matched >= expected
}

/// The degrees of freedom of a rigid fit's residuals over `pairs` pairs: 2n − 3, at least 1.
fn dof(pairs: usize) -> usize {
    (2 * pairs).saturating_sub(3).max(1)
}

/// A tracked fit is loose when its residuals fail the check at this multiple of the tracked
/// variance: the variance is pooled over scans, and a scan of far landmarks is looser than the
/// mean (at 1x the check called for a consensus on 85 of the 3,000 scans of a clean
/// simulation, at 2x on none, and still on the heading jump's 5-8 cm RMS).
const LOOSE_MARGIN: f64 = 2.0;

/// Variance of a prior that says nothing (m², rad²): a fit from the observations alone.
const FLAT: f64 = 1e4;

/// The 99.9 % quantile of χ² with `k` degrees of freedom (Wilson–Hilferty).
fn chi2_99(k: usize) -> f64 {
    // the degrees of freedom of a scan's pairs, up to 32 pairs, computed once
    static TABLE: std::sync::LazyLock<[f64; 65]> =
        std::sync::LazyLock::new(|| std::array::from_fn(wilson_hilferty_99));
    TABLE
        .get(k)
        .copied()
        .unwrap_or_else(|| wilson_hilferty_99(k))
}

fn wilson_hilferty_99(k: usize) -> f64 {
    let k = k.max(1) as f64;
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + 3.09 * a.sqrt()).powi(3)
}

/// What the association did with a scan (its pairs are in the caller's [`Pairs`]).
struct Outcome {
    track: Track,
    rejected: usize,
    /// Σ |residual|² of the pairs at the belief, when the association computed it.
    ssq: Option<f64>,
}

struct Hypothesis {
    map_from_child: Pose2,
    pairs: Pairs,
    rejected: usize,
}

/// How many different values `values` holds.
fn distinct(values: impl Iterator<Item = usize>) -> usize {
    let mut s: SmallVec<[usize; 64]> = values.collect();
    s.sort_unstable();
    s.dedup();
    s.len()
}

/// Chooses pairs one-to-one into `pairs`, the smallest distance first (ties by detection, then
/// landmark).
fn one_to_one(candidates: &mut [(f64, usize, usize)], pairs: &mut Pairs) {
    pairs.clear();
    if !conflicting(candidates) {
        // no detection or landmark twice (the common case): the greedy choice takes them all
        pairs.extend(candidates.iter().map(|&(_, i, a)| (i, a)));
        // the candidates come detection by detection, so usually in order already
        if !pairs.is_sorted() {
            pairs.sort_unstable();
        }
        return;
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    for &(_, i, a) in candidates.iter() {
        if pairs.iter().all(|&(pi, pa)| pi != i && pa != a) {
            pairs.push((i, a));
        }
    }
    pairs.sort_unstable();
}

/// Whether a detection or a landmark is in more than one candidate. A bit per index modulo
/// 64 finds that there is none in one pass (the common case); a bit set twice, which a
/// repeated index always sets, is checked pair by pair.
fn conflicting(candidates: &[(f64, usize, usize)]) -> bool {
    let (mut detections, mut landmarks) = (0u64, 0u64);
    for &(_, i, a) in candidates {
        let (bi, ba) = (1u64 << (i % 64), 1u64 << (a % 64));
        if detections & bi != 0 || landmarks & ba != 0 {
            return candidates
                .iter()
                .enumerate()
                .any(|(x, c)| candidates[x + 1..].iter().any(|o| o.1 == c.1 || o.2 == c.2));
        }
        detections |= bi;
        landmarks |= ba;
    }
    false
}

/// The rigid pose putting child-frame points `ci`, `cj` onto `li`, `lj` (the midpoints
/// coincide, the directions agree).
fn two_point_pose(ci: &Point, cj: &Point, li: &Point, lj: &Point) -> Pose2 {
    let dc = cj - ci;
    let dl = lj - li;
    let th = wrap(dl.y.atan2(dl.x) - dc.y.atan2(dc.x));
    let rot = nalgebra::UnitComplex::new(th);
    let mc = nalgebra::center(ci, cj);
    let ml = nalgebra::center(li, lj);
    let t = ml.coords - rot * mc.coords;
    pose(t.x, t.y, th)
}

/// The pose of a rigid fit (child points → map).
fn compose_fit(t: &Similarity) -> Pose2 {
    pose(t.tx, t.ty, t.angle())
}

/// One-to-one inliers of hypothesis `h` among the candidate pairs.
fn inliers(
    h: &Pose2,
    child: &[Point],
    cands: &[(usize, usize)],
    map: &RobustMap,
    tol: f64,
) -> Pairs {
    let mut within: SmallVec<[(f64, usize, usize); 32]> = cands
        .iter()
        .filter_map(|&(i, a)| {
            let r = (h * child[i] - map.landmarks[a]).norm_squared();
            (r < tol * tol).then_some((r, i, a))
        })
        .collect();
    let mut pairs = Pairs::new();
    one_to_one(&mut within, &mut pairs);
    pairs
}

/// How many candidate pairs hypothesis `h` makes inliers (one-to-one), and their summed
/// squared residual.
fn score(
    h: &Pose2,
    child: &[Point],
    cands: &[(usize, usize)],
    map: &RobustMap,
    tol: f64,
) -> (usize, f64) {
    let pairs = inliers(h, child, cands, map, tol);
    let cost = pairs
        .iter()
        .map(|&(i, a)| (h * child[i] - map.landmarks[a]).norm_squared())
        .sum();
    (pairs.len(), cost)
}

#[cfg(test)]
mod tests {
    //! Each mechanism on its own hard case, in a small world of our own: a robot driving
    //! circles among 12 landmarks, detections with centimetre noise, odometry with a scale
    //! error. Every test runs the case with the mechanism on and off and asserts that it is the
    //! mechanism that makes the difference.
    use super::*;
    use std::f64::consts::{PI, TAU};

    /// A small deterministic generator (xorshift), uniform in [0, 1).
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        /// Roughly normal (the sum of four uniforms), standard deviation `sigma`.
        fn normal(&mut self, sigma: f64) -> f64 {
            let s: f64 = (0..4).map(|_| self.uniform() - 0.5).sum();
            s * sigma * (3.0f64).sqrt()
        }
    }

    /// What happens to the drive.
    #[derive(Clone, Copy)]
    struct Case {
        /// A person beside a landmark that hides it, every `people`-th scan (0: never).
        people: usize,
        /// A heading jump of this many radians in the odometry at scan `at`.
        jump: f64,
        /// The robot carried a third of a lap at scan `at` (the odometry does not see it).
        kidnap: bool,
        at: usize,
        /// The true cylinder radius and the offset the detector places centres with, when
        /// they differ (otherwise both 0.1 m), and whether the offset is learnt.
        offset: Option<(f64, f64)>,
        learn_offset: bool,
        /// Half the scanner's field of view, rad.
        half_view: f64,
        /// How much longer than the truth the odometry's distances are (a share).
        odometry_long: f64,
    }

    impl Default for Case {
        /// Nothing happens; a view of 4 rad, an odometry 1 % long.
        fn default() -> Case {
            Case {
                people: 0,
                jump: 0.0,
                kidnap: false,
                at: 0,
                offset: None,
                learn_offset: false,
                half_view: 2.0,
                odometry_long: 0.01,
            }
        }
    }

    const SCANS: usize = 600;
    /// Radius of the drive's circle around the arena's centre, metres; 0.03 m per scan.
    const CIRCLE: f64 = 3.0;
    const STEP: f64 = 0.03 / CIRCLE;

    fn landmarks() -> Vec<Point> {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut out: Vec<Point> = Vec::new();
        while out.len() < 12 {
            let p = Point::new(rng.uniform() * 10.0 - 5.0, rng.uniform() * 10.0 - 5.0);
            let r = p.coords.norm();
            let clear = (r - CIRCLE).abs() > 0.6 && out.iter().all(|q| (p - q).norm() > 1.0);
            if clear {
                out.push(p);
            }
        }
        out
    }

    fn truth_at(k: usize, kidnapped: bool) -> Pose2 {
        let a = k as f64 * STEP + if kidnapped { TAU / 3.0 } else { 0.0 };
        pose(CIRCLE * a.cos(), CIRCLE * a.sin(), a + PI / 2.0)
    }

    /// Runs the case; per scan the position error (metres) and the track.
    fn drive(case: Case, params: RobustParams) -> Vec<(f64, Track)> {
        drive_among(case, params, &[])
    }

    /// [`drive`] with `far` landmarks in the map besides the arena's (out of the scanner's
    /// reach).
    fn drive_among(case: Case, params: RobustParams, far: &[Point]) -> Vec<(f64, Track)> {
        drive_learning(case, params, far).0
    }

    /// [`drive_among`], and the offset estimate at the end.
    fn drive_learning(
        case: Case,
        params: RobustParams,
        far: &[Point],
    ) -> (Vec<(f64, Track)>, OffsetEstimate) {
        let arena = landmarks();
        let lm: Vec<Point> = arena.iter().chain(far).copied().collect();
        let (radius, detector) = case.offset.unwrap_or((0.1, 0.1));
        // a map without diameters: the estimate starts at the detector's offset
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let start = vec![detector; map.class_diameter.len()];
        let offset = OffsetEstimate::new(start, detector, case.learn_offset);
        let mut tracker = RobustTracker::new(truth_at(0, false), offset, params);
        let mut rng = Rng(42);
        let mut odom = truth_at(0, false);
        let mut out = Vec::new();
        for k in 0..SCANS {
            let kidnapped = case.kidnap && k >= case.at;
            let truth = truth_at(k, kidnapped);
            if k > 0 {
                // the odometry sees the motion without the kidnap, 1 % long, with noise
                let step = truth_at(k - 1, false).inverse() * truth_at(k, false);
                let mut v = crate::core::filter::vector_of(&step);
                v.x *= 1.0 + case.odometry_long;
                v.z += rng.normal(0.002) + if k == case.at { case.jump } else { 0.0 };
                odom *= pose(v.x, v.y, v.z);
            }
            let mut cyl: Vec<Point> = Vec::new();
            let hidden = case.people > 0 && k % case.people == 0;
            for (i, l) in arena.iter().enumerate() {
                let c = truth.inverse() * l;
                let range = c.coords.norm();
                if range > 6.0 || c.y.atan2(c.x).abs() > case.half_view {
                    continue;
                }
                let dir = c.coords / range;
                // the front surface plus the detector's offset, with noise along and across
                let along = range - radius + detector + rng.normal(0.01);
                let across = rng.normal(0.01);
                let mut p = Point::from(dir * along + Vector2::new(-dir.y, dir.x) * across);
                if hidden && i % 3 == 0 {
                    // a person beside the landmark hides it and is detected 0.2 m from it
                    p = Point::from(dir * (along - 0.05) + Vector2::new(-dir.y, dir.x) * 0.2);
                }
                cyl.push(p);
            }
            let scan = RobustScan {
                odom_from_child: odom,
                child_from_laser: Pose2::identity(),
                cyl_laser: &cyl,
            };
            let (step, _) = tracker.step(&scan, &map);
            let err = (step.belief.mean.translation.vector - truth.translation.vector).norm();
            out.push((err, step.track));
        }
        (out, tracker.offset)
    }

    fn off(errors: &[(f64, Track)], limit: f64) -> usize {
        errors.iter().filter(|e| e.0 > limit).count()
    }

    fn largest(errors: &[(f64, Track)]) -> f64 {
        errors.iter().map(|e| e.0).fold(0.0, f64::max)
    }

    use nalgebra::Vector2;

    /// The summary counts what the written record says: the step's tally (on the main thread)
    /// and its record's (made by a worker) agree for every track.
    #[test]
    fn a_steps_tally_is_its_records() {
        for track in [
            Track::Corrected,
            Track::Predicted,
            Track::Lost,
            Track::Relocalized,
        ] {
            let step = RobustStep {
                track,
                predicted: pose(1.0, 2.0, 0.3),
                belief: Belief::new(
                    pose(1.02, 1.99, 0.31),
                    Matrix3::from_diagonal(&Vector3::new(1e-4, 2e-4, 3e-5)),
                ),
                pairs: vec![Some(3), None, Some(0), Some(7)],
                rejected: 1,
                residual_rms: 0.012,
                detections_child: vec![Point::new(2.0, 0.5); 4],
            };
            let tally = step.tally();
            let record = step.into_corrected(&pose(0.5, 0.5, 0.1), &pose(0.1, 0.0, 0.0));
            assert_eq!(tally, record.tally(), "{track:?}");
            assert_eq!(tally.pairs, 3);
            assert_eq!(
                tally.transformed,
                track != Track::Predicted && track != Track::Lost
            );
        }
    }

    #[test]
    fn conflicts_are_found_whatever_the_indices() {
        let c = |v: &[(usize, usize)]| v.iter().map(|&(i, a)| (0.0, i, a)).collect::<Vec<_>>();
        assert!(!conflicting(&c(&[(0, 3), (1, 5), (2, 7)])));
        // the same landmark twice, the same detection twice
        assert!(conflicting(&c(&[(0, 3), (1, 5), (2, 3)])));
        assert!(conflicting(&c(&[(0, 3), (0, 5)])));
        // 3 and 67 share a bit but are different landmarks; 70 and 70 are one, far apart
        assert!(!conflicting(&c(&[(0, 3), (1, 67), (2, 131)])));
        assert!(conflicting(&c(&[(0, 70), (1, 9), (2, 70)])));
        assert!(conflicting(&c(&[(65, 1), (1, 2), (65, 3)])));
        // and one_to_one keeps the closest of a conflict
        let mut cands = vec![(0.5, 0, 70), (0.1, 1, 70), (0.2, 0, 4)];
        let mut pairs = Pairs::new();
        one_to_one(&mut cands, &mut pairs);
        assert_eq!(pairs.as_slice(), &[(0, 4), (1, 70)]);
    }

    #[test]
    fn clean_drive_is_tracked_to_centimetres() {
        let e = drive(Case::default(), RobustParams::default());
        assert!(largest(&e) < 0.03, "largest error {}", largest(&e));
        assert!(e.iter().all(|x| x.1 == Track::Corrected));
    }

    #[test]
    fn the_joint_check_rejects_people_beside_landmarks() {
        // every third landmark hidden by a person beside it, all the time
        let case = Case {
            people: 1,
            ..Case::default()
        };
        let params = |covariance_gate, reject| RobustParams {
            covariance_gate,
            max_gate: if covariance_gate { 1.0 } else { 0.4 },
            reject,
            ..RobustParams::default()
        };
        // with the check, behind the covariance gate or the lecture's fixed 0.4 m
        for gate in [true, false] {
            let e = drive(case, params(gate, true));
            assert!(largest(&e) < 0.03, "gate {gate}: {}", largest(&e));
        }
        // without it (and without the residual check, which would search a consensus on the
        // scans the people loosen, a second line of defence)
        let without = drive(
            case,
            RobustParams {
                residual_check: false,
                ..params(true, false)
            },
        );
        assert!(
            off(&without, 0.03) > 100,
            "without: {} off",
            off(&without, 0.03)
        );
    }

    #[test]
    fn the_consensus_recovers_from_a_heading_jump() {
        let case = Case {
            jump: 0.25,
            at: 200,
            ..Case::default()
        };
        // without the global search, so that only the consensus can bring the track back
        let on = drive(
            case,
            RobustParams {
                relocalize: false,
                ..RobustParams::default()
            },
        );
        let without = drive(
            case,
            RobustParams {
                recover: false,
                relocalize: false,
                ..RobustParams::default()
            },
        );
        // back on track within a few scans of the jump, and never lost
        let after = &on[205..];
        assert!(
            off(after, 0.03) == 0,
            "with the consensus: {}",
            largest(after)
        );
        assert!(!on.iter().any(|x| x.1 == Track::Lost));
        assert!(
            off(&without[205..], 0.05) > 100,
            "without: {}",
            off(&without[205..], 0.05)
        );
    }

    #[test]
    fn a_kidnapped_robot_is_relocalized_within_three_seconds() {
        let case = Case {
            kidnap: true,
            at: 200,
            ..Case::default()
        };
        let on = drive(case, RobustParams::default());
        // 10 scans a second: back within 30 scans, and said so
        let back = (200..on.len()).find(|&k| on[k..].iter().all(|x| x.0 < 0.03));
        assert!(
            back.is_some_and(|k| k < 230),
            "back at scan {back:?}, errors {:?}",
            &on[200..240]
        );
        assert!(on[200..230].iter().any(|x| x.1 == Track::Relocalized));
        // while wrong, the pose is not called corrected for long
        let wrong_corrected = on[200..]
            .iter()
            .filter(|x| x.0 > 0.5 && x.1 == Track::Corrected)
            .count();
        assert!(
            wrong_corrected < 10,
            "{wrong_corrected} wrong scans called corrected"
        );
        let without = drive(
            case,
            RobustParams {
                relocalize: false,
                ..RobustParams::default()
            },
        );
        assert!(off(&without[230..], 0.5) > 300, "without the global search");
    }

    #[test]
    fn a_wrong_relocalization_on_two_pairs_is_given_up_on_probation() {
        // the robot stands facing +y and sees two landmarks, A and B; 10 m away the map has
        // a look-alike pair A', B' with five more landmarks between them and the robot
        let lm = vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(11.0, 0.0),
            Point::new(10.3, -1.0),
            Point::new(10.5, -0.8),
            Point::new(10.7, -1.0),
            Point::new(10.4, -1.3),
            Point::new(10.6, -1.3),
        ];
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let truth = pose(0.5, -2.0, PI / 2.0);
        let cyl: Vec<Point> = lm[..2].iter().map(|l| truth.inverse() * l).collect();
        let run = |probation: usize| -> Vec<Track> {
            let params = RobustParams {
                probation,
                ..RobustParams::default()
            };
            let offset = OffsetEstimate::new(vec![0.1], 0.1, false);
            // as a relocalization onto the look-alike would leave it
            let wrong = pose(10.5, -2.0, PI / 2.0);
            let mut tracker = RobustTracker::new(wrong, offset, params);
            tracker.probation = params.probation;
            (0..12)
                .map(|_| {
                    let scan = RobustScan {
                        odom_from_child: Pose2::identity(),
                        child_from_laser: Pose2::identity(),
                        cyl_laser: &cyl,
                    };
                    tracker.step(&scan, &map).0.track
                })
                .collect()
        };
        let on = run(RobustParams::default().probation);
        let off = run(0);
        // without probation the two pairs hold the wrong pose as corrected for good
        assert!(off.iter().all(|&t| t == Track::Corrected), "{off:?}");
        // on probation the scans that do not explain themselves are misses: lost after
        // `lost_after` of them
        let lost_after = RobustParams::default().lost_after;
        assert_eq!(on[lost_after - 1], Track::Lost, "{on:?}");
        assert!(on[..lost_after - 1].iter().all(|&t| t == Track::Corrected));
        // and the right pose on the same two pairs explains its scan
        let scan = RobustScan {
            odom_from_child: Pose2::identity(),
            child_from_laser: Pose2::identity(),
            cyl_laser: &cyl,
        };
        let detections: Vec<Detection> = cyl
            .iter()
            .enumerate()
            .map(|(i, c)| Detection::new(i, *c, &Pose2::identity()))
            .collect();
        assert!(explains(&truth, 2, &detections, &scan, &map));
    }

    #[test]
    fn a_track_lost_among_clutter_resumes_from_its_dead_reckoning_not_from_a_look_alike() {
        // the robot sees landmarks A and B and a clutter cylinder X beside them; 20 m away the
        // map has A', B', C' in the shape of A, B, X: the global search finds only that
        // (three inliers against the truth's two)
        let lm = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(20.0, 0.0),
            Point::new(22.0, 0.0),
            Point::new(21.0, 1.5),
        ];
        let clutter = Point::new(1.0, 1.5);
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let truth = pose(1.0, -3.0, PI / 2.0);
        let cyl: Vec<Point> = [lm[0], lm[1], clutter]
            .iter()
            .map(|l| truth.inverse() * l)
            .collect();
        let run = |dead_reckoning: bool| -> Vec<(Track, f64)> {
            let params = RobustParams {
                dead_reckoning,
                ..RobustParams::default()
            };
            let offset = OffsetEstimate::new(vec![0.1], 0.1, false);
            // lost (people hid the landmarks for a while), the dead reckoning still right
            let mut tracker = RobustTracker::new(truth, offset, params);
            tracker.state = State::Lost {
                candidates: Vec::new(),
                reckoned: 0,
            };
            (0..8)
                .map(|_| {
                    let scan = RobustScan {
                        odom_from_child: Pose2::identity(),
                        child_from_laser: Pose2::identity(),
                        cyl_laser: &cyl,
                    };
                    let step = tracker.step(&scan, &map).0;
                    let d = difference(&step.belief.mean, &truth);
                    (step.track, d.x.hypot(d.y))
                })
                .collect()
        };
        let confirm = RobustParams::default().confirm_scans;
        let on = run(true);
        let off = run(false);
        // without it the look-alike is taken, 20 m off
        let wrong = off.iter().position(|s| s.0 == Track::Relocalized);
        assert!(wrong.is_some_and(|k| off[k].1 > 19.0), "{off:?}");
        // with it the dead reckoning holds for `confirm_scans` scans and tracking resumes there
        assert_eq!(on[confirm - 1].0, Track::Relocalized, "{on:?}");
        assert!(on[..confirm - 1].iter().all(|s| s.0 == Track::Lost));
        assert!(on[confirm - 1..].iter().all(|s| s.1 < 0.05), "{on:?}");
        assert!(
            on[confirm..].iter().all(|s| s.0 == Track::Corrected),
            "{on:?}"
        );
    }

    /// A tracker that has tracked `at` among landmarks A..D (`lm[..4]`) for 30 scans with
    /// millimetre residuals, with the residual check on or off.
    fn tracked_among_a_to_d(
        at: Pose2,
        lm: &[Point],
        map: &RobustMap,
        check: bool,
    ) -> RobustTracker {
        let params = RobustParams {
            residual_check: check,
            ..RobustParams::default()
        };
        let offset = OffsetEstimate::new(vec![0.1], 0.1, false);
        let mut tracker = RobustTracker::new(at, offset, params);
        for k in 0..30 {
            let e = if k % 2 == 0 { 0.004 } else { -0.004 };
            let cyl: Vec<Point> = lm[..4]
                .iter()
                .enumerate()
                .map(|(i, l)| at.inverse() * l + Vector2::new(e, if i % 2 == 0 { e } else { -e }))
                .collect();
            assert_eq!(tracker.step(&still(&cyl), map).0.track, Track::Corrected);
        }
        tracker
    }

    /// A scan of a robot standing still with its laser at the child frame's origin.
    fn still(cyl_laser: &[Point]) -> RobustScan<'_> {
        RobustScan {
            odom_from_child: Pose2::identity(),
            child_from_laser: Pose2::identity(),
            cyl_laser,
        }
    }

    #[test]
    fn a_relocalization_that_fits_looser_than_tracking_did_is_refused() {
        // tracked among A..D with millimetre residuals, then lost; the scan shows three
        // cylinders that no landmark near the dead reckoning explains, in the shape of A', B',
        // C' 30 m away but for C', 6 cm out of place: within the search's inlier radius, and
        // three times the residuals tracking showed
        let lm = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(1.0, 2.0),
            Point::new(-1.0, 1.5),
            Point::new(32.0, 2.5),
            Point::new(29.0, 2.5),
            Point::new(29.9, 4.56),
        ];
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let truth = pose(0.5, -2.5, PI / 2.0);
        let look_alike = pose(30.5, -2.5, PI / 2.0);
        let shown = [
            Point::new(5.0, -1.5),
            Point::new(5.0, 1.5),
            Point::new(7.0, 0.6),
        ];
        let run = |residual_check: bool| -> Vec<(Track, f64)> {
            let mut tracker = tracked_among_a_to_d(truth, &lm, &map, residual_check);
            tracker.state = State::Lost {
                candidates: Vec::new(),
                reckoned: 0,
            };
            (0..8)
                .map(|_| {
                    let step = tracker.step(&still(&shown), &map).0;
                    let d = difference(&step.belief.mean, &look_alike);
                    (step.track, d.x.hypot(d.y))
                })
                .collect()
        };
        let off = run(false);
        let on = run(true);
        // without the check the look-alike is taken after `confirm_scans` scans
        let k = RobustParams::default().confirm_scans - 1;
        assert_eq!(off[k].0, Track::Relocalized, "{off:?}");
        assert!(off[k].1 < 0.1, "{off:?}");
        // with it the track stays lost: a pose that fits so loosely is not the truth
        assert!(on.iter().all(|s| s.0 == Track::Lost), "{on:?}");
    }

    #[test]
    fn the_residual_check_assumes_a_millimetre_at_least() {
        // a noiseless simulation measures no residual at all: a pose a fraction of a
        // millimetre off must still pass, a centimetre off must not
        let offset = OffsetEstimate::new(vec![0.1], 0.1, false);
        let mut tracker = RobustTracker::new(Pose2::identity(), offset, RobustParams::default());
        tracker.residual_variance = (0.0, 100);
        assert!(tracker.fits_tracked(3.0 * 0.0005f64.powi(2), 3));
        assert!(!tracker.fits_tracked(3.0 * 0.01f64.powi(2), 3));
    }

    #[test]
    fn a_consensus_that_fits_looser_than_tracking_did_does_not_restart_the_filter() {
        // tracked among A..D with millimetre residuals; then the scan shows three cylinders
        // that land 0.6 m beside E, F, G (G 6 cm out of their shape): the gates give nothing,
        // the consensus around the prediction finds E, F, G, loosely
        let tracked_at = pose(0.5, -2.5, PI / 2.0);
        let beside = pose(1.1, -2.5, PI / 2.0);
        let shown = [
            Point::new(5.0, -1.5),
            Point::new(5.0, 1.5),
            Point::new(7.0, 0.6),
        ];
        let mut lm = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(1.0, 2.0),
            Point::new(-1.0, 1.5),
        ];
        lm.extend(shown.iter().map(|c| beside * c));
        lm[6].y += 0.06;
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let run = |residual_check: bool| -> (Track, f64) {
            let mut tracker = tracked_among_a_to_d(tracked_at, &lm, &map, residual_check);
            let step = tracker.step(&still(&shown), &map).0;
            let d = difference(&step.belief.mean, &beside);
            (step.track, d.x.hypot(d.y))
        };
        let off = run(false);
        assert_eq!(off.0, Track::Relocalized, "{off:?}");
        assert!(off.1 < 0.1, "{off:?}");
        let on = run(true);
        assert_eq!(on.0, Track::Predicted, "{on:?}");
        assert!(on.1 > 0.5, "{on:?}");
    }

    #[test]
    fn a_pose_that_places_unseen_landmarks_in_view_does_not_explain_the_scan() {
        let lm = landmarks();
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let truth = truth_at(0, false);
        let seen: Vec<Detection> = lm
            .iter()
            .map(|l| truth.inverse() * l)
            .filter(|c| c.coords.norm() < 6.0 && c.y.atan2(c.x).abs() < 2.0)
            .enumerate()
            .map(|(i, c)| Detection::new(i, c, &Pose2::identity()))
            .collect();
        assert!(seen.len() >= 4, "{} landmarks in view", seen.len());
        let scan = RobustScan {
            odom_from_child: truth,
            child_from_laser: Pose2::identity(),
            cyl_laser: &[],
        };
        // every landmark in view matched, or half of them: explained
        assert!(explains(&truth, seen.len(), &seen, &scan, &map));
        assert!(explains(&truth, seen.len().div_ceil(2), &seen, &scan, &map));
        // one of them matched: the others are in view and not there
        assert!(!explains(&truth, 1, &seen, &scan, &map));
    }

    #[test]
    fn a_map_of_ten_thousand_landmarks_tracks_and_relocalizes_as_the_small_one() {
        // a 100 x 100 grid, 3 m apart, far from the arena
        let far: Vec<Point> = (0..10_000)
            .map(|k| Point::new(100.0 + 3.0 * (k % 100) as f64, 3.0 * (k / 100) as f64))
            .collect();
        for case in [
            Case::default(),
            Case {
                kidnap: true,
                at: 200,
                ..Case::default()
            },
        ] {
            let small = drive(case, RobustParams::default());
            let large = drive_among(case, RobustParams::default(), &far);
            // tracking queries the index near the robot only: the same poses
            let n = if case.kidnap { case.at } else { small.len() };
            assert_eq!(small[..n], large[..n]);
            // relocalization searches the whole map and still finds the arena
            let back = large[..]
                .iter()
                .rposition(|x| x.0 >= 0.03)
                .map_or(0, |k| k + 1);
            assert!(back < 230, "back at scan {back}");
        }
    }

    #[test]
    fn the_cylinder_offset_is_learnt_from_the_residuals() {
        // 0.11 m cylinders detected with the lecture's 0.09 m offset
        let case = Case {
            offset: Some((0.055, 0.09)),
            ..Case::default()
        };
        let rms =
            |e: &[(f64, Track)]| (e.iter().map(|x| x.0 * x.0).sum::<f64>() / e.len() as f64).sqrt();
        let learnt = drive(
            Case {
                learn_offset: true,
                ..case
            },
            RobustParams::default(),
        );
        let fixed = drive(case, RobustParams::default());
        assert!(
            rms(&learnt[300..]) < 0.5 * rms(&fixed[300..]),
            "learnt {} fixed {}",
            rms(&learnt[300..]),
            rms(&fixed[300..])
        );
    }

    #[test]
    fn the_offset_is_learnt_from_a_view_to_one_side_behind_a_long_odometry() {
        // a half-circle view and an odometry 3 % long: the filter's pose leans ahead of the
        // truth, and detections seen only ahead would read the lean as a shorter offset (the
        // fused pose's radial residuals learnt 0.040 m here, and the pose leaned further)
        let case = Case {
            offset: Some((0.055, 0.09)),
            learn_offset: true,
            half_view: PI / 2.0,
            odometry_long: 0.03,
            ..Case::default()
        };
        let (errors, offset) = drive_learning(case, RobustParams::default(), &[]);
        let learnt = offset.overall();
        assert!(
            (learnt - 0.055).abs() < 0.003,
            "learnt {learnt} m for 0.055 m"
        );
        assert_eq!(
            off(&errors[300..], 0.05),
            0,
            "{:?}",
            largest(&errors[300..])
        );
    }

    #[test]
    fn a_full_offset_estimate_takes_samples_only_after_travel() {
        // four landmarks seen without noise; with the estimate's window full, scans from a
        // robot that stands give no samples, one after 0.25 m of odometry does; with the
        // window not yet full every scan does
        let lm = [
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(1.0, 2.0),
            Point::new(-1.0, 1.5),
        ];
        let map = RobustMap::new(&lm, &[0.0; 4]);
        let at = pose(0.5, -2.5, PI / 2.0);
        let seen = |from: Pose2| -> Vec<Point> { lm.iter().map(|l| from.inverse() * l).collect() };
        let samples = |t: &RobustTracker| t.offset.classes[0].1;
        let tracker = |full: bool| {
            let offset = OffsetEstimate::new(vec![0.1], 0.1, true);
            let mut t = RobustTracker::new(at, offset, RobustParams::default());
            if full {
                t.offset.classes[0].0.weight = OFFSET_WINDOW;
            }
            t
        };
        let cyl = seen(at);
        let mut filling = tracker(false);
        let mut full = tracker(true);
        for _ in 0..5 {
            assert_eq!(filling.step(&still(&cyl), &map).0.track, Track::Corrected);
            assert_eq!(full.step(&still(&cyl), &map).0.track, Track::Corrected);
        }
        assert!(samples(&filling) >= 5, "{}", samples(&filling));
        assert_eq!(samples(&full), 0);
        let ahead = pose(0.25, 0.0, 0.0);
        let moved = RobustScan {
            odom_from_child: ahead,
            ..still(&[])
        };
        let cyl = seen(at * ahead);
        let step = full
            .step(
                &RobustScan {
                    cyl_laser: &cyl,
                    ..moved
                },
                &map,
            )
            .0;
        assert_eq!(step.track, Track::Corrected);
        assert!(samples(&full) > 0);
    }

    #[test]
    fn the_odometry_scale_is_learnt_and_the_filter_no_longer_lags() {
        // an odometry 5 % long and a half-circle view: the filter, which takes the odometry's
        // errors for zero-mean noise, leans ahead of the truth along the path
        let case = Case {
            half_view: PI / 2.0,
            odometry_long: 0.05,
            ..Case::default()
        };
        let rms =
            |e: &[(f64, Track)]| (e.iter().map(|x| x.0 * x.0).sum::<f64>() / e.len() as f64).sqrt();
        let learnt = drive(case, RobustParams::default());
        let off = drive(
            case,
            RobustParams {
                odometry_scale: false,
                ..RobustParams::default()
            },
        );
        let (learnt, off) = (rms(&learnt[300..]), rms(&off[300..]));
        assert!(learnt < 0.7 * off, "learnt {learnt} m, without {off} m");
    }

    #[test]
    fn a_tracked_pose_that_fits_looser_than_tracking_did_is_searched_again() {
        // tracked among A..D with millimetre residuals; then the robot has slid 0.12 m to its
        // right, unseen by the odometry, and its scan shows E..I. Where the detections land
        // from the prediction lie three other landmarks, 4-6 cm off each in its own
        // direction: the gates pair them, within the model's noise (centimetres at 5 m) but
        // not the scanner's
        let at = pose(0.5, -2.5, PI / 2.0);
        let truth = at * pose(0.0, -0.12, 0.0);
        let shown = [
            Point::new(4.5, -1.5),
            Point::new(5.0, 1.0),
            Point::new(4.0, 0.3),
            Point::new(5.5, -0.6),
            Point::new(4.2, 2.0),
        ];
        let mut lm = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(1.0, 2.0),
            Point::new(-1.0, 1.5),
        ];
        lm.extend(shown.iter().map(|c| truth * c));
        let beside = [
            Vector2::new(0.05, 0.0),
            Vector2::new(-0.03, 0.05),
            Vector2::new(0.0, -0.06),
        ];
        lm.extend(shown.iter().zip(beside).map(|(c, e)| at * c + e));
        let map = RobustMap::new(&lm, &vec![0.0; lm.len()]);
        let run = |residual_check: bool| -> (Track, f64) {
            let mut tracker = tracked_among_a_to_d(at, &lm, &map, residual_check);
            let step = tracker.step(&still(&shown), &map).0;
            let d = difference(&step.belief.mean, &truth);
            (step.track, d.x.hypot(d.y))
        };
        // without the check the pose stays beside the truth, as corrected
        let off = run(false);
        assert_eq!(off.0, Track::Corrected, "{off:?}");
        assert!(off.1 > 0.08, "{off:?}");
        // with it the consensus of E..I restarts the filter there
        let on = run(true);
        assert_eq!(on.0, Track::Relocalized, "{on:?}");
        assert!(on.1 < 0.01, "{on:?}");
    }
}
