//! Property tests of the pure stages: the closed-form estimator, the track-mode correction and
//! the pairing, on random inputs (proptest; a failing case is shrunk and printed).

use posefix::core::correct::{AlignParams, ScanInput, Tracker};
use posefix::core::estimate::{estimate, NoTransform, Similarity};
use posefix::core::geometry::{pose, wrap_angle, yaw, Point, Pose2};
use posefix::core::pair::pair;
use proptest::prelude::*;
use std::f64::consts::PI;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 512,
        ..ProptestConfig::default()
    }
}

fn point(range: f64) -> impl Strategy<Value = Point> {
    (-range..range, -range..range).prop_map(|(x, y)| Point::new(x, y))
}

/// Sum of squared distances from the centroid.
fn spread_sq(points: &[Point]) -> f64 {
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold(nalgebra::Vector2::zeros(), |s, p| s + p.coords)
        / n;
    points.iter().map(|p| (p.coords - c).norm_squared()).sum()
}

/// 2..20 points in a 20 m square, spread out: on average at least 1 m from their centroid (only
/// coincident points are degenerate for the estimator; collinear ones are fine).
fn spread_points() -> impl Strategy<Value = Vec<Point>> {
    prop::collection::vec(point(10.0), 2..=20)
        .prop_filter("points spread by at least 1 m² per point", |ps| {
            spread_sq(ps) >= ps.len() as f64
        })
}

/// A random transform: any angle, translation within ±100 m, and the scale in [0.2, 5] for a
/// similarity or 1 for a rigid motion.
fn transform(rigid: bool) -> impl Strategy<Value = Similarity> {
    let scale = if rigid {
        Just(1.0).boxed()
    } else {
        (0.2..5.0f64).boxed()
    };
    (scale, -PI..PI, -100.0..100.0f64, -100.0..100.0f64).prop_map(|(scale, angle, tx, ty)| {
        Similarity {
            scale,
            cos: angle.cos(),
            sin: angle.sin(),
            tx,
            ty,
        }
    })
}

fn assert_recovered(est: &Similarity, truth: &Similarity, tol: f64) {
    assert!(
        (est.scale - truth.scale).abs() < tol,
        "scale: {est:?} vs {truth:?}"
    );
    let dangle = wrap_angle(est.angle() - truth.angle());
    assert!(
        dangle.abs() < tol,
        "angle off by {dangle}: {est:?} vs {truth:?}"
    );
    assert!((est.tx - truth.tx).abs() < tol, "tx: {est:?} vs {truth:?}");
    assert!((est.ty - truth.ty).abs() < tol, "ty: {est:?} vs {truth:?}");
}

fn same_transform(a: &Similarity, b: &Similarity, tol: f64) {
    for (x, y, what) in [
        (a.scale, b.scale, "scale"),
        (a.cos, b.cos, "cos"),
        (a.sin, b.sin, "sin"),
        (a.tx, b.tx, "tx"),
        (a.ty, b.ty, "ty"),
    ] {
        assert!((x - y).abs() < tol, "{what}: {a:?} vs {b:?}");
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_rigid_motion_is_recovered(left in spread_points(), truth in transform(true)) {
        let right: Vec<Point> = left.iter().map(|p| truth.apply(p)).collect();
        let est = estimate(&left, &right, true).unwrap();
        prop_assert_eq!(est.scale, 1.0);
        assert_recovered(&est, &truth, 1e-9);
        prop_assert!(est.residual_rms(&left, &right) < 1e-9);
    }

    #[test]
    fn a_similarity_is_recovered(left in spread_points(), truth in transform(false)) {
        let right: Vec<Point> = left.iter().map(|p| truth.apply(p)).collect();
        let est = estimate(&left, &right, false).unwrap();
        assert_recovered(&est, &truth, 1e-9);
        prop_assert!(est.residual_rms(&left, &right) < 1e-9);
    }

    /// Permuting the pairs (both lists the same way) gives the same transform, also for data
    /// that no transform fits exactly.
    #[test]
    fn the_order_of_the_pairs_does_not_matter(
        left in spread_points(),
        truth in transform(false),
        noise in prop::collection::vec(point(0.2), 20),
        rigid in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let right: Vec<Point> = left
            .iter()
            .zip(&noise)
            .map(|(p, n)| truth.apply(p) + n.coords)
            .collect();
        let mut order: Vec<usize> = (0..left.len()).collect();
        // Fisher-Yates with a small LCG: proptest shrinks the seed, not the permutation
        let mut s = seed;
        for i in (1..order.len()).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            order.swap(i, (s >> 33) as usize % (i + 1));
        }
        let left2: Vec<Point> = order.iter().map(|&i| left[i]).collect();
        let right2: Vec<Point> = order.iter().map(|&i| right[i]).collect();
        let a = estimate(&left, &right, rigid);
        let b = estimate(&left2, &right2, rigid);
        match (a, b) {
            (Ok(a), Ok(b)) => same_transform(&a, &b, 1e-12),
            (a, b) => prop_assert_eq!(a, b),
        }
    }

    /// Fewer than two pairs never give a transform; coincident points never either.
    #[test]
    fn too_few_or_coincident_points_give_no_transform(p in point(10.0), q in point(10.0), n in 2..10usize) {
        prop_assert_eq!(estimate(&[p], &[q], true), Err(NoTransform::TooFewPairs));
        prop_assert_eq!(estimate(&[], &[], false), Err(NoTransform::TooFewPairs));
        let same = vec![p; n];
        let other: Vec<Point> = (0..n).map(|i| Point::new(q.x + i as f64, q.y)).collect();
        prop_assert_eq!(estimate(&same, &other, false), Err(NoTransform::Degenerate));
        prop_assert_eq!(estimate(&other, &same, true), Err(NoTransform::Degenerate));
    }
}

// ---------------------------------------------------------------------------------------------
// Track mode on noise-free simulated data

/// Landmarks on a 3×3 grid of 2.5 m cells, each jittered by at most ±0.5 m, so any two are at
/// least 1.5 m apart; `n` of the nine cells are used.
fn landmark_map() -> impl Strategy<Value = Vec<Point>> {
    (
        3..=9usize,
        prop::collection::vec((-0.5..0.5f64, -0.5..0.5f64), 9),
    )
        .prop_map(|(n, jitter)| {
            (0..n)
                .map(|i| {
                    let (cx, cy) = ((i % 3) as f64 * 2.5, (i / 3) as f64 * 2.5);
                    Point::new(cx + jitter[i].0, cy + jitter[i].1)
                })
                .collect()
        })
}

/// One step: forward travel, turn, the odometry's error (dx, dy, dyaw) and the visibility mask.
type Step = (f64, f64, (f64, f64, f64), u16);

fn steps() -> impl Strategy<Value = Vec<Step>> {
    prop::collection::vec(
        (
            0.0..0.25f64,
            -0.3..0.3f64,
            (-0.03..0.03f64, -0.03..0.03f64, -0.005..0.005f64),
            any::<u16>(),
        ),
        1..30,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// The robot drives a random path among the landmarks; its odometry drifts by a random
    /// error at every step; each scan sees a random subset (at least two) of the landmarks,
    /// exactly. Starting from the true map_from_odom, the tracker's corrected pose is the truth
    /// at every scan, and its map_from_odom puts the drifting odometry onto the truth.
    #[test]
    fn track_mode_returns_the_ground_truth(
        landmarks in landmark_map(),
        start in (0.0..5.0f64, 0.0..5.0f64, -PI..PI),
        mount in (-0.1..0.1f64, -0.1..0.1f64, -0.5..0.5f64),
        odom_start in (-3.0..3.0f64, -3.0..3.0f64, -PI..PI),
        steps in steps(),
        similarity in any::<bool>(),
    ) {
        let child_from_laser = pose(mount.0, mount.1, mount.2);
        let params = AlignParams { max_pair_distance: 0.4, similarity };
        let mut truth = pose(start.0, start.1, start.2);
        let mut odom_from_child = pose(odom_start.0, odom_start.1, odom_start.2);
        let mut tracker = Tracker { map_from_odom: truth * odom_from_child.inverse() };
        let n = landmarks.len();
        for (k, &(forward, turn, (ex, ey, eyaw), mask)) in steps.iter().enumerate() {
            if k > 0 {
                let motion = pose(forward, 0.0, turn);
                truth *= motion;
                odom_from_child = odom_from_child * motion * pose(ex, ey, eyaw);
            }
            let map_from_laser = truth * child_from_laser;
            let visible: Vec<usize> = (0..n)
                .filter(|&i| i == k % n || i == (k + 1) % n || mask & (1 << i) != 0)
                .collect();
            let cyl_laser: Vec<Point> = visible
                .iter()
                .map(|&i| map_from_laser.inverse() * landmarks[i])
                .collect();
            let scan = ScanInput { odom_from_child, child_from_laser, cyl_laser: &cyl_laser };
            let out = tracker.step(&scan, &landmarks, &params);
            prop_assert_eq!(out.alignment.pairs, visible.len(), "scan {}", k);
            prop_assert!(out.alignment.transform.is_ok(), "scan {}", k);
            assert_pose_eq(&out.map_from_child, &truth, 1e-9, k);
            assert_pose_eq(&(tracker.map_from_odom * odom_from_child), &truth, 1e-9, k);
            prop_assert!(out.alignment.residual_rms < 1e-9);
        }
    }
}

fn assert_pose_eq(a: &Pose2, b: &Pose2, tol: f64, scan: usize) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dyaw = wrap_angle(yaw(a) - yaw(b));
    assert!(
        dp < tol && dyaw.abs() < tol,
        "scan {scan}: {a:?} is not {b:?} (position off by {dp}, yaw by {dyaw})"
    );
}

// ---------------------------------------------------------------------------------------------
// Pairing

proptest! {
    #![proptest_config(config())]

    /// Every detection with a landmark strictly within `max` pairs with its nearest one (the
    /// first listed on a tie), exactly once, in detection order; no other detection pairs.
    #[test]
    fn pairing_picks_the_nearest_within_the_limit(
        detections in prop::collection::vec(point(5.0), 0..30),
        landmarks in prop::collection::vec(point(5.0), 0..30),
        max in 0.0..3.0f64,
    ) {
        let pairs = pair(&detections, &landmarks, max);
        let mut expected = Vec::new();
        for (d, c) in detections.iter().enumerate() {
            let nearest = landmarks
                .iter()
                .enumerate()
                .map(|(i, l)| (i, (c - l).norm_squared()))
                .fold(None, |best: Option<(usize, f64)>, (i, d2)| match best {
                    Some((_, b)) if b <= d2 => best,
                    _ => Some((i, d2)),
                });
            if let Some((l, d2)) = nearest {
                if d2 < max * max {
                    expected.push((d, l));
                }
            }
        }
        let got: Vec<(usize, usize)> = pairs.iter().map(|p| (p.detection, p.landmark)).collect();
        prop_assert_eq!(&got, &expected);
        for p in &pairs {
            let dist = (detections[p.detection] - landmarks[p.landmark]).norm();
            prop_assert!(dist < max, "paired at {} beyond {}", dist, max);
            for l in &landmarks {
                prop_assert!((detections[p.detection] - l).norm_squared()
                    >= (detections[p.detection] - landmarks[p.landmark]).norm_squared());
            }
        }
    }

    /// Duplicated landmarks: ties go to the first listed.
    #[test]
    fn pairing_ties_go_to_the_first_landmark(c in point(5.0), l in point(0.3), copies in 2..5usize) {
        let landmark = Point::new(c.x + l.x, c.y + l.y);
        let landmarks = vec![landmark; copies];
        let pairs = pair(&[c], &landmarks, 1.0);
        prop_assert_eq!(pairs.len(), 1);
        prop_assert_eq!(pairs[0].landmark, 0);
    }
}
