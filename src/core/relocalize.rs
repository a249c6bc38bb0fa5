//! Global relocalization: where is the laser on the map, from one scan's detections alone, with
//! no prior pose (issue 15: "posefix never loses the robot").
//!
//! The distance between two cylinders does not depend on where the robot stands. So:
//!
//! 1. Once per map, a [`PairTable`] lists every landmark pair no longer than the laser can
//!    see at once (`max_pair_length`, e.g. twice the laser's useful range), sorted by length.
//!    The pairs are enumerated through the [`LandmarkIndex`] (each landmark's neighbours within
//!    the length), so a large map costs O(n · pairs per landmark), not O(n²).
//! 2. Per scan, for pairs of detections `(i, j)`, the landmark pairs `(a, b)` whose length is
//!    within `pair_tolerance` of `|d_i - d_j|` are looked up (a binary search on the sorted
//!    lengths: the exact form of hashing by quantized length and looking in the neighbouring
//!    buckets). Each gives two rigid poses, `i→a, j→b` and `i→b, j→a` (the closed-form
//!    two-point fit of [`estimate`]).
//! 3. A pose is scored by placing every detection on the map and pairing it with a landmark
//!    within `inlier_radius` (the index again), one landmark per detection and one detection
//!    per landmark, closest pairs first. Scoring stops early once the pose cannot enter the
//!    list of candidates any more.
//! 4. The best distinct candidates (poses closer than `dedupe_distance` and `dedupe_angle` are
//!    one) are refined: the rigid least-squares fit on their inliers, re-paired within the
//!    finer `refined_inlier_radius`, refitted, a few times. Those with at least `min_inliers` inliers are returned, best first.
//!
//! The work is bounded: at most `max_detection_pairs` detection pairs (the most distinctive
//! ones: fewest matching landmark pairs, then longest) and at most `max_hypotheses` poses
//! scored. No randomness: the same input gives the same output.
//!
//! A symmetric map (a square of four cylinders) fits several poses equally well; [`ambiguity`]
//! gives the best and second-best inlier counts so that a caller can insist on a clear winner.

use crate::core::estimate::{estimate, Similarity};
use crate::core::geometry::{pose, wrap_angle, Point, Pose2};
use crate::core::index::LandmarkIndex;
use smallvec::SmallVec;

/// Two landmarks (indices into the map, `a < b`) and their distance, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkPair {
    pub length: f64,
    pub a: usize,
    pub b: usize,
}

/// Every landmark pair of a map up to a maximum length, sorted by length, with the map's
/// spatial index. Built once per map.
#[derive(Debug, Clone)]
pub struct PairTable {
    index: LandmarkIndex,
    max_pair_length: f64,
    /// Sorted by (length, a, b).
    pairs: Vec<LandmarkPair>,
}

impl PairTable {
    /// Lists the pairs of `landmarks` (map frame, metres) at most `max_pair_length` metres
    /// apart: the longest distance between two cylinders one scan can see, e.g. twice the
    /// laser's useful range. Landmarks with a NaN or infinite coordinate are left out; a NaN or
    /// negative length gives an empty table. Memory is one entry per pair: about
    /// `n · density · π · max_pair_length² / 2` (a 300 × 300 m map of 10,000 landmarks and
    /// 8 m: about 110,000 pairs).
    pub fn new(landmarks: &[Point], max_pair_length: f64) -> PairTable {
        let index = LandmarkIndex::new(landmarks);
        let mut pairs = Vec::new();
        if max_pair_length >= 0.0 {
            // `within` is strict; ask a hair farther and keep `<=`
            let query = max_pair_length * (1.0 + 1e-9) + 1e-12;
            for (a, p) in landmarks.iter().enumerate() {
                index.for_each_within(p, query, |b, d_sq| {
                    let length = d_sq.sqrt();
                    if b > a && length <= max_pair_length {
                        pairs.push(LandmarkPair { length, a, b });
                    }
                });
            }
        }
        pairs.sort_unstable_by(|x, y| {
            x.length
                .total_cmp(&y.length)
                .then(x.a.cmp(&y.a))
                .then(x.b.cmp(&y.b))
        });
        PairTable {
            index,
            max_pair_length,
            pairs,
        }
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there is no pair (fewer than two landmarks within the length of each other).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The maximum pair length the table was built with, metres.
    pub fn max_pair_length(&self) -> f64 {
        self.max_pair_length
    }

    /// The number of landmarks of the map the table was built from.
    pub fn landmark_count(&self) -> usize {
        self.index.len()
    }

    /// The map's spatial index.
    pub fn index(&self) -> &LandmarkIndex {
        &self.index
    }

    /// All pairs, sorted by (length, a, b).
    pub fn pairs(&self) -> &[LandmarkPair] {
        &self.pairs
    }

    /// The pairs whose length is strictly within `tolerance` of `length` (metres), sorted by
    /// length. Empty for NaN arguments.
    pub fn pairs_near(&self, length: f64, tolerance: f64) -> &[LandmarkPair] {
        let usable = tolerance > 0.0 && length.is_finite();
        if !usable {
            return &[];
        }
        let (lo, hi) = (length - tolerance, length + tolerance);
        let start = self.pairs.partition_point(|p| p.length <= lo);
        let end = self.pairs.partition_point(|p| p.length < hi);
        &self.pairs[start..end.max(start)]
    }
}

/// The parameters of [`relocalize`] (metres, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct RelocalizeParams {
    /// A detection pair matches a landmark pair when their lengths differ by less than this,
    /// metres (about 3 σ of the difference of two detections' noise). Default 0.05.
    pub pair_tolerance: f64,
    /// A detection placed on the map by a two-point pose is an inlier when a landmark is
    /// strictly closer than this, metres. Must cover the two-point pose's error at the laser's
    /// range (its heading error times the range); well below the landmarks' spacing.
    /// Default 0.2.
    pub inlier_radius: f64,
    /// The same for a refined (least-squares) pose, metres: a few σ of the detections' noise.
    /// Tighter than `inlier_radius`, so that a wrong pose that the refinement has pulled onto
    /// a few landmarks at 10–20 cm each does not count them. Default 0.1.
    pub refined_inlier_radius: f64,
    /// The fewest inliers of a valid hypothesis (at least 2 is used). Default 3.
    pub min_inliers: usize,
    /// Detection pairs shorter than this are not used to make poses (their heading is too
    /// uncertain), metres. Default 0.5.
    pub min_detection_pair_length: f64,
    /// At most this many detection pairs make poses: all when there are few detections, else
    /// the most distinctive (fewest matching landmark pairs, then longest). Default 40.
    pub max_detection_pairs: usize,
    /// At most this many poses are scored (two per detection pair and landmark pair): the
    /// bound of the work per call. Default 50,000.
    pub max_hypotheses: usize,
    /// The number of distinct candidates kept while scoring, then refined. Default 16.
    pub candidates: usize,
    /// At most this many hypotheses are returned. Default 4.
    pub max_results: usize,
    /// Two poses whose positions differ by less than this (metres) and headings by less than
    /// `dedupe_angle` (radians) are one hypothesis. Default 0.3.
    pub dedupe_distance: f64,
    /// See `dedupe_distance`, radians. Default 0.1.
    pub dedupe_angle: f64,
    /// Refinement rounds (fit on the inliers, pair again). Default 3.
    pub refine_iterations: usize,
}

impl Default for RelocalizeParams {
    fn default() -> Self {
        RelocalizeParams {
            pair_tolerance: 0.05,
            inlier_radius: 0.2,
            refined_inlier_radius: 0.1,
            min_inliers: 3,
            min_detection_pair_length: 0.5,
            max_detection_pairs: 40,
            max_hypotheses: 50_000,
            candidates: 16,
            max_results: 4,
            dedupe_distance: 0.3,
            dedupe_angle: 0.1,
            refine_iterations: 3,
        }
    }
}

/// One pose of the laser on the map and the pairs that support it.
#[derive(Debug, Clone, PartialEq)]
pub struct Hypothesis {
    /// `map_from_laser * detection_laser ≈ landmark_map`.
    pub map_from_laser: Pose2,
    /// `(detection, landmark)` index pairs, by detection; one landmark per detection and one
    /// detection per landmark.
    pub inliers: Vec<(usize, usize)>,
    /// Root mean square distance between the placed inlier detections and their landmarks,
    /// metres.
    pub residual_rms: f64,
}

/// The inlier counts of the best and second-best hypotheses (0 when missing).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ambiguity {
    pub best: usize,
    pub second: usize,
}

impl Ambiguity {
    /// Whether the best hypothesis has at least `margin` more inliers than the second (a
    /// margin of 0 accepts ties).
    pub fn is_clear(&self, margin: usize) -> bool {
        self.best >= self.second.saturating_add(margin)
    }
}

/// The ambiguity of [`relocalize`]'s answer (its hypotheses sorted best first).
pub fn ambiguity(hypotheses: &[Hypothesis]) -> Ambiguity {
    let count = |k: usize| hypotheses.get(k).map_or(0, |h| h.inliers.len());
    Ambiguity {
        best: count(0),
        second: count(1),
    }
}

/// The inliers of one pose while scoring: on the stack up to 16.
type Inliers = SmallVec<[(usize, usize); 16]>;

/// A scored pose.
#[derive(Debug, Clone)]
struct Candidate {
    transform: Similarity,
    inliers: Inliers,
    /// Generation order: the last tie-break, for determinism.
    order: usize,
}

/// Scratch space of the scoring, reused across poses.
#[derive(Default)]
struct Scratch {
    /// `(distance², detection, landmark)` within the inlier radius.
    close: Vec<(f64, usize, usize)>,
    detection_used: Vec<bool>,
}

/// Finds where the laser is on the map from the detections of one scan (laser frame, metres):
/// the best hypotheses, best first (most inliers, then smallest residual), each with at least
/// `params.min_inliers` inliers; empty when none is found. `landmarks` must be the map
/// `table` was built from (a map of another size gives an empty answer). Detections with a
/// NaN or infinite coordinate are skipped (their indices are kept for the others).
pub fn relocalize(
    detections: &[Point],
    landmarks: &[Point],
    table: &PairTable,
    params: &RelocalizeParams,
) -> Vec<Hypothesis> {
    let min_inliers = params.min_inliers.max(2);
    if landmarks.len() != table.landmark_count() {
        return Vec::new();
    }
    let dets: Vec<(usize, Point)> = detections
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, p)| p.x.is_finite() && p.y.is_finite())
        .collect();
    if dets.len() < min_inliers {
        return Vec::new();
    }
    let pairs = detection_pairs(&dets, table, params);
    let mut scratch = Scratch::default();
    let keep = params.candidates.max(1);
    let mut candidates: Vec<Candidate> = Vec::with_capacity(keep + 1);
    let mut scored = 0usize;
    'pairs: for &(i, j) in &pairs {
        let (di, dj) = (dets[i].1, dets[j].1);
        let length = (dj - di).norm();
        for lp in table.pairs_near(length, params.pair_tolerance) {
            for (a, b) in [(lp.a, lp.b), (lp.b, lp.a)] {
                if scored >= params.max_hypotheses {
                    break 'pairs;
                }
                scored += 1;
                let Ok(transform) = estimate(&[di, dj], &[landmarks[a], landmarks[b]], true) else {
                    continue;
                };
                // a pose that cannot beat the worst kept candidate is abandoned early
                let need = if candidates.len() >= keep {
                    candidates[keep - 1].inliers.len() + 1
                } else {
                    min_inliers
                };
                let mut inliers = Inliers::new();
                if !score(
                    &transform,
                    &dets,
                    table,
                    params.inlier_radius,
                    need,
                    &mut inliers,
                    &mut scratch,
                ) {
                    continue;
                }
                offer(
                    &mut candidates,
                    keep,
                    Candidate {
                        transform,
                        inliers,
                        order: scored,
                    },
                    params,
                );
            }
        }
    }
    let mut refined: Vec<(Candidate, f64)> = Vec::new();
    for candidate in candidates {
        let Some((candidate, rms)) = refine(candidate, &dets, landmarks, table, params) else {
            continue;
        };
        if candidate.inliers.len() < min_inliers {
            continue;
        }
        // refinement may bring two candidates onto one pose: keep the better
        let better = |x: &(Candidate, f64), y: &(Candidate, f64)| {
            x.0.inliers.len() > y.0.inliers.len()
                || (x.0.inliers.len() == y.0.inliers.len() && x.1 < y.1)
        };
        let entry = (candidate, rms);
        match refined
            .iter()
            .position(|r| same_pose(&r.0.transform, &entry.0.transform, params))
        {
            Some(k) => {
                if better(&entry, &refined[k]) {
                    refined[k] = entry;
                }
            }
            None => refined.push(entry),
        }
    }
    refined.sort_by(|x, y| {
        y.0.inliers
            .len()
            .cmp(&x.0.inliers.len())
            .then(x.1.total_cmp(&y.1))
            .then(x.0.order.cmp(&y.0.order))
    });
    refined
        .into_iter()
        .take(params.max_results)
        .map(|(c, rms)| Hypothesis {
            map_from_laser: pose(c.transform.tx, c.transform.ty, c.transform.angle()),
            inliers: c.inliers.iter().map(|&(k, l)| (dets[k].0, l)).collect(),
            residual_rms: rms,
        })
        .collect()
}

/// The detection pairs `(i, j)` (indices into `dets`) that make poses: long enough, short
/// enough for the table, at most `max_detection_pairs` of them, fewest matching landmark pairs
/// first, then longest, then by index.
fn detection_pairs(
    dets: &[(usize, Point)],
    table: &PairTable,
    params: &RelocalizeParams,
) -> Vec<(usize, usize)> {
    let mut ranked: Vec<(usize, f64, usize, usize)> = Vec::new();
    for i in 0..dets.len() {
        for j in i + 1..dets.len() {
            let length = (dets[j].1 - dets[i].1).norm();
            // false for a NaN minimum too
            let long_enough = length >= params.min_detection_pair_length;
            if !long_enough {
                continue;
            }
            let matches = table.pairs_near(length, params.pair_tolerance).len();
            if matches > 0 {
                ranked.push((matches, length, i, j));
            }
        }
    }
    ranked.sort_unstable_by(|x, y| {
        x.0.cmp(&y.0)
            .then(y.1.total_cmp(&x.1))
            .then(x.2.cmp(&y.2))
            .then(x.3.cmp(&y.3))
    });
    ranked
        .into_iter()
        .take(params.max_detection_pairs)
        .map(|(_, _, i, j)| (i, j))
        .collect()
}

/// Places every detection with `transform` and pairs it with a landmark within `radius`
/// (metres), closest pairs first, one to one; fills `inliers` (`(index into dets, landmark)`,
/// by detection). Returns false, early, when fewer than `need` detections can be inliers.
fn score(
    transform: &Similarity,
    dets: &[(usize, Point)],
    table: &PairTable,
    radius: f64,
    need: usize,
    inliers: &mut Inliers,
    scratch: &mut Scratch,
) -> bool {
    inliers.clear();
    scratch.close.clear();
    let mut reachable = 0usize;
    for (k, (_, d)) in dets.iter().enumerate() {
        let placed = transform.apply(d);
        let before = scratch.close.len();
        table.index().for_each_within(&placed, radius, |l, d_sq| {
            scratch.close.push((d_sq, k, l));
        });
        if scratch.close.len() > before {
            reachable += 1;
        }
        if reachable + (dets.len() - k - 1) < need {
            return false;
        }
    }
    scratch
        .close
        .sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    scratch.detection_used.clear();
    scratch.detection_used.resize(dets.len(), false);
    for &(_, k, l) in &scratch.close {
        if !scratch.detection_used[k] && !inliers.iter().any(|&(_, m)| m == l) {
            scratch.detection_used[k] = true;
            inliers.push((k, l));
        }
    }
    inliers.sort_unstable();
    inliers.len() >= need
}

/// Whether two transforms are the same pose within the dedupe distance and angle.
fn same_pose(x: &Similarity, y: &Similarity, params: &RelocalizeParams) -> bool {
    let (dx, dy) = (x.tx - y.tx, x.ty - y.ty);
    (dx * dx + dy * dy).sqrt() < params.dedupe_distance
        && wrap_angle(x.angle() - y.angle()).abs() < params.dedupe_angle
}

/// Adds a scored pose to the candidates (sorted by inliers, most first, then by order): it
/// replaces a near-identical one with fewer inliers, or takes a place among the best `keep`.
fn offer(candidates: &mut Vec<Candidate>, keep: usize, new: Candidate, params: &RelocalizeParams) {
    if let Some(k) = candidates
        .iter()
        .position(|c| same_pose(&c.transform, &new.transform, params))
    {
        if new.inliers.len() <= candidates[k].inliers.len() {
            return;
        }
        candidates.remove(k);
    }
    let at = candidates.partition_point(|c| c.inliers.len() >= new.inliers.len());
    if at < keep {
        candidates.insert(at, new);
        candidates.truncate(keep);
    }
}

/// Refines a candidate: the rigid fit on its inliers, paired again with the fitted pose within
/// the finer `refined_inlier_radius`, fitted again, until the pairs do not change, up to
/// `refine_iterations` rounds. Returns the fitted transform with the inliers it was fitted to,
/// and its residual (metres); `None` if no fit exists.
fn refine(
    mut candidate: Candidate,
    dets: &[(usize, Point)],
    landmarks: &[Point],
    table: &PairTable,
    params: &RelocalizeParams,
) -> Option<(Candidate, f64)> {
    let mut scratch = Scratch::default();
    let mut left: Vec<Point> = Vec::new();
    let mut right: Vec<Point> = Vec::new();
    let fit = |inliers: &Inliers, left: &mut Vec<Point>, right: &mut Vec<Point>| {
        left.clear();
        right.clear();
        for &(k, l) in inliers {
            left.push(dets[k].1);
            right.push(landmarks[l]);
        }
        estimate(left, right, true).ok()
    };
    let mut transform = fit(&candidate.inliers, &mut left, &mut right)?;
    for _ in 0..params.refine_iterations {
        let mut again = Inliers::new();
        let radius = params.refined_inlier_radius;
        score(&transform, dets, table, radius, 0, &mut again, &mut scratch);
        if again == candidate.inliers {
            break;
        }
        // fewer than two pairs within the finer radius: the pose is not supported
        transform = fit(&again, &mut left, &mut right)?;
        candidate.inliers = again;
    }
    // `left`, `right` hold the final inliers
    fit(&candidate.inliers, &mut left, &mut right)?;
    let rms = transform.residual_rms(&left, &right);
    candidate.transform = transform;
    Some((candidate, rms))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::yaw;
    use rand_chacha::rand_core::{RngCore, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::time::Instant;

    struct Rng(ChaCha8Rng);

    impl Rng {
        fn new(seed: u64) -> Rng {
            Rng(ChaCha8Rng::seed_from_u64(seed))
        }
        fn uniform(&mut self) -> f64 {
            (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.uniform()
        }
        fn normal(&mut self) -> f64 {
            let u1 = 1.0 - self.uniform();
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    const RANGE: f64 = 4.0;

    /// The landmarks within `RANGE` of the laser at `truth`, in the laser frame with `noise`
    /// (σ, metres) on each coordinate, then `outliers` clutter points within the range; the
    /// true `(detection, landmark)` pairs.
    fn scan(
        rng: &mut Rng,
        map: &[Point],
        truth: &Pose2,
        noise: f64,
        outliers: usize,
    ) -> (Vec<Point>, Vec<(usize, usize)>) {
        let laser_from_map = truth.inverse();
        let mut detections = Vec::new();
        let mut truth_pairs = Vec::new();
        for (l, p) in map.iter().enumerate() {
            let q = laser_from_map * p;
            if q.coords.norm() < RANGE {
                truth_pairs.push((detections.len(), l));
                detections.push(Point::new(
                    q.x + noise * rng.normal(),
                    q.y + noise * rng.normal(),
                ));
            }
        }
        for _ in 0..outliers {
            let (r, a) = (rng.range(0.5, RANGE), rng.range(-3.1, 3.1));
            detections.push(Point::new(r * a.cos(), r * a.sin()));
        }
        (detections, truth_pairs)
    }

    fn assert_near(h: &Hypothesis, truth: &Pose2) {
        let dp = (h.map_from_laser.translation.vector - truth.translation.vector).norm();
        let da = wrap_angle(yaw(&h.map_from_laser) - yaw(truth)).abs();
        assert!(
            dp < 0.02 && da < 0.01,
            "{h:?} vs {truth:?}: {dp} m, {da} rad"
        );
    }

    fn random_map(rng: &mut Rng, n: usize, w: f64, h: f64) -> Vec<Point> {
        (0..n)
            .map(|_| Point::new(rng.range(0.0, w), rng.range(0.0, h)))
            .collect()
    }

    /// A random pose in the `w × h` box from which at least `visible` landmarks are in range.
    fn pose_seeing(rng: &mut Rng, map: &[Point], w: f64, h: f64, visible: usize) -> Pose2 {
        loop {
            let p = pose(rng.range(0.0, w), rng.range(0.0, h), rng.range(-3.1, 3.1));
            let seen = map
                .iter()
                .filter(|l| (*l - Point::from(p.translation.vector)).norm() < RANGE)
                .count();
            if seen >= visible {
                return p;
            }
        }
    }

    /// (a) 12 landmarks in an 8 × 6 m arena, ten random poses, 1 cm noise and 3 outliers: the
    /// best hypothesis is the true pose, within 2 cm and 0.01 rad, with the true pairs.
    #[test]
    fn small_arena_finds_the_true_pose() {
        let mut rng = Rng::new(11);
        let map = random_map(&mut rng, 12, 8.0, 6.0);
        let table = PairTable::new(&map, 2.0 * RANGE);
        let params = RelocalizeParams::default();
        let mut total = std::time::Duration::ZERO;
        let trials = 10;
        for _ in 0..trials {
            let truth = pose_seeing(&mut rng, &map, 8.0, 6.0, 4);
            let (detections, truth_pairs) = scan(&mut rng, &map, &truth, 0.01, 3);
            let start = Instant::now();
            let hypotheses = relocalize(&detections, &map, &table, &params);
            total += start.elapsed();
            let best = hypotheses.first().expect("a hypothesis");
            assert_near(best, &truth);
            for pair in &truth_pairs {
                assert!(best.inliers.contains(pair), "{pair:?} in {best:?}");
            }
            assert!(best.residual_rms < 0.03, "{best:?}");
        }
        println!(
            "relocalize: 12 landmarks ({} pairs): {:?} per scan",
            table.len(),
            total / trials
        );
    }

    /// (b) The same on 10,000 landmarks over 300 × 300 m: correct, and timed (printed, not
    /// asserted).
    #[test]
    fn large_map_finds_the_true_pose() {
        let mut rng = Rng::new(12);
        let map = random_map(&mut rng, 10_000, 300.0, 300.0);
        let start = Instant::now();
        let table = PairTable::new(&map, 2.0 * RANGE);
        let built = start.elapsed();
        let params = RelocalizeParams::default();
        let mut total = std::time::Duration::ZERO;
        let trials = 5;
        for _ in 0..trials {
            let truth = pose_seeing(&mut rng, &map, 300.0, 300.0, 5);
            let (detections, _) = scan(&mut rng, &map, &truth, 0.01, 3);
            let start = Instant::now();
            let hypotheses = relocalize(&detections, &map, &table, &params);
            total += start.elapsed();
            let best = hypotheses.first().expect("a hypothesis");
            assert_near(best, &truth);
            println!(
                "relocalize: 10,000 landmarks, {} detections: {:?}",
                detections.len(),
                ambiguity(&hypotheses)
            );
        }
        println!(
            "relocalize: 10,000 landmarks ({} pairs, table built in {built:?}): {:?} per scan",
            table.len(),
            total / trials
        );
    }

    /// (c) Fewer than three detections (or only NaN ones) give no hypothesis.
    #[test]
    fn too_few_detections_give_nothing() {
        let mut rng = Rng::new(13);
        let map = random_map(&mut rng, 12, 8.0, 6.0);
        let table = PairTable::new(&map, 2.0 * RANGE);
        let params = RelocalizeParams::default();
        let truth = pose(4.0, 3.0, 0.5);
        let laser_from_map = truth.inverse();
        let two = [laser_from_map * map[0], laser_from_map * map[1]];
        assert!(relocalize(&two, &map, &table, &params).is_empty());
        assert!(relocalize(&two[..1], &map, &table, &params).is_empty());
        assert!(relocalize(&[], &map, &table, &params).is_empty());
        let nan = Point::new(f64::NAN, 0.0);
        assert!(relocalize(&[two[0], nan, two[1]], &map, &table, &params).is_empty());
        assert_eq!(ambiguity(&[]), Ambiguity { best: 0, second: 0 });
    }

    /// (d) A square of four: four poses (a quarter turn apart) fit all four detections; the
    /// ambiguity says so.
    #[test]
    fn a_symmetric_map_is_ambiguous() {
        let map = [
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(2.0, 2.0),
            Point::new(0.0, 2.0),
        ];
        let table = PairTable::new(&map, 2.0 * RANGE);
        assert_eq!(table.len(), 6);
        let truth = pose(0.7, 1.2, 0.3);
        let laser_from_map = truth.inverse();
        let detections: Vec<Point> = map.iter().map(|p| laser_from_map * p).collect();
        let hypotheses = relocalize(&detections, &map, &table, &RelocalizeParams::default());
        assert_eq!(hypotheses.len(), 4, "{hypotheses:?}");
        assert!(hypotheses.iter().all(|h| h.inliers.len() == 4));
        assert!(hypotheses.iter().any(|h| {
            (h.map_from_laser.translation.vector - truth.translation.vector).norm() < 1e-9
        }));
        let a = ambiguity(&hypotheses);
        assert_eq!(a, Ambiguity { best: 4, second: 4 });
        assert!(a.is_clear(0) && !a.is_clear(1));
    }

    /// (e) The same input twice gives the same output, to the bit.
    #[test]
    fn deterministic() {
        let mut rng = Rng::new(14);
        let map = random_map(&mut rng, 2000, 120.0, 120.0);
        let table = PairTable::new(&map, 2.0 * RANGE);
        let again = PairTable::new(&map, 2.0 * RANGE);
        assert_eq!(table.pairs(), again.pairs());
        let params = RelocalizeParams::default();
        for _ in 0..3 {
            let truth = pose_seeing(&mut rng, &map, 120.0, 120.0, 4);
            let (detections, _) = scan(&mut rng, &map, &truth, 0.01, 3);
            let first = relocalize(&detections, &map, &table, &params);
            assert!(!first.is_empty());
            assert_eq!(first, relocalize(&detections, &map, &again, &params));
            assert_eq!(first, relocalize(&detections, &map, &table, &params));
        }
    }

    /// The table holds exactly the brute-force pairs up to the length, sorted.
    #[test]
    fn pair_table_equals_brute_force() {
        let mut rng = Rng::new(15);
        let mut map = random_map(&mut rng, 300, 30.0, 20.0);
        map.push(Point::new(f64::NAN, 1.0));
        let table = PairTable::new(&map, 5.0);
        let mut brute = Vec::new();
        for a in 0..map.len() {
            for b in a + 1..map.len() {
                let length = (map[a] - map[b]).norm();
                if length <= 5.0 {
                    brute.push((a, b));
                }
            }
        }
        let mut got: Vec<(usize, usize)> = table.pairs().iter().map(|p| (p.a, p.b)).collect();
        assert!(table.pairs().windows(2).all(|w| w[0].length <= w[1].length));
        got.sort_unstable();
        assert_eq!(got, brute);
        let near = table.pairs_near(3.0, 0.1);
        assert!(!near.is_empty());
        assert!(near.iter().all(|p| (p.length - 3.0).abs() < 0.1));
        let count = table
            .pairs()
            .iter()
            .filter(|p| (p.length - 3.0).abs() < 0.1)
            .count();
        assert_eq!(near.len(), count);
        assert!(table.pairs_near(f64::NAN, 0.1).is_empty());
        assert!(PairTable::new(&map, f64::NAN).is_empty());
        assert!(PairTable::new(&[], 5.0).is_empty());
    }

    /// Garbage does not panic: NaN detections among good ones are skipped (the answer keeps
    /// the caller's indices), a mismatched map or NaN parameters give nothing.
    #[test]
    fn odd_inputs_do_not_panic() {
        let mut rng = Rng::new(16);
        let map = random_map(&mut rng, 12, 8.0, 6.0);
        let table = PairTable::new(&map, 2.0 * RANGE);
        let truth = pose_seeing(&mut rng, &map, 8.0, 6.0, 5);
        let (mut detections, _) = scan(&mut rng, &map, &truth, 0.01, 0);
        detections.insert(0, Point::new(f64::NAN, f64::INFINITY));
        let params = RelocalizeParams::default();
        let hypotheses = relocalize(&detections, &map, &table, &params);
        assert_near(&hypotheses[0], &truth);
        assert!(hypotheses[0].inliers.iter().all(|&(d, _)| d != 0));
        assert!(relocalize(&detections, &map[..11], &table, &params).is_empty());
        let nan = RelocalizeParams {
            pair_tolerance: f64::NAN,
            inlier_radius: f64::NAN,
            ..params.clone()
        };
        assert!(relocalize(&detections, &map, &table, &nan).is_empty());
        let zero = RelocalizeParams {
            max_hypotheses: 0,
            candidates: 0,
            max_results: 0,
            max_detection_pairs: 0,
            refine_iterations: 0,
            min_inliers: 0,
            ..params
        };
        assert!(relocalize(&detections, &map, &table, &zero).is_empty());
        let coincident = vec![Point::new(1.0, 1.0); 5];
        let table = PairTable::new(&coincident, 8.0);
        assert!(relocalize(
            &coincident,
            &coincident,
            &table,
            &RelocalizeParams::default()
        )
        .is_empty());
    }
}
