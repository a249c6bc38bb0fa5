//! Tests of the independent lecture reference (tests/support/lecture.rs) itself, against the
//! figures published in ../shared/lego/README.md.

mod support;

use support::lecture::*;

/// `../shared/lego` (see `support/shared.rs`), or None when `test` skips.
fn dir_or_skip(test: &str) -> Option<std::path::PathBuf> {
    support::shared::lego(test)
}

#[test]
fn figures_match_readme() {
    let Some(dir) = dir_or_skip("figures_match_readme") else {
        return;
    };
    let track = run(&dir, Mode::Track, true);
    let est = run(&dir, Mode::Estimate, true);
    assert_eq!(track.len(), 278);
    assert_eq!(est.len(), 278);

    let (tm, tx) = position_errors(&track);
    let (om, ox) = odometry_errors(&track);
    let (em, ex) = position_errors(&est);
    let (pm, px) = predicted_errors(&track);
    let with_t = track.iter().filter(|s| s.transform.is_some()).count();
    let est_with_t = est.iter().filter(|s| s.transform.is_some()).count();
    let dets: usize = track.iter().map(|s| s.detections).sum();
    eprintln!("track (rigid): position error mean {tm:.3} mm, max {tx:.3} mm");
    eprintln!("track (rigid): predicted (before correction) mean {pm:.3} mm, max {px:.3} mm");
    eprintln!("odometry alone: mean {om:.3} mm, max {ox:.3} mm");
    eprintln!("estimate (rigid, not fed back): corrected mean {em:.3} mm, max {ex:.3} mm");
    eprintln!("track: scans with a transform {with_t}/278, detections total {dets}");
    eprintln!("track: pairs histogram {:?}", pairs_histogram(&track));
    eprintln!(
        "estimate: scans with a transform {est_with_t}/278, pairs histogram {:?}",
        pairs_histogram(&est)
    );

    // README (rounded): odometry ~543 mm mean; track ~82 mm mean, ~235 mm max.
    assert_eq!(om.round(), 543.0, "odometry mean {om}");
    assert_eq!(tm.round(), 82.0, "track mean {tm}");
    assert_eq!(tx.round(), 235.0, "track max {tx}");
    // This implementation's own figures, +-1 mm (got 81.681 / 235.000 (scan 77) / 542.696).
    assert!((tm - 81.681).abs() < 1.0, "track mean {tm}");
    assert!((tx - 235.000).abs() < 1.0, "track max {tx}");
    assert!((om - 542.696).abs() < 1.0, "odometry mean {om}");
    assert_eq!(with_t, 268);
    // Odometry is the same in both modes.
    assert_eq!(odometry_errors(&est), (om, ox));
}

#[test]
fn first_scan_is_start_pose() {
    let Some(dir) = dir_or_skip("first_scan_is_start_pose") else {
        return;
    };
    let est = run(&dir, Mode::Estimate, true);
    assert_eq!(est.len(), 278);
    assert_eq!(est[0].odometry_pose, START_POSE);
    assert_eq!(est[0].predicted_pose, START_POSE);
    // Scan 0 sees all 6 landmarks, so the corrected pose is the start pose transformed.
    let t = est[0].transform.expect("scan 0 has a transform");
    assert_eq!(est[0].pose, correct_pose(START_POSE, t));
    let track = run(&dir, Mode::Track, true);
    assert_eq!(track[0].predicted_pose, START_POSE);
}

#[test]
fn unit_pieces() {
    // straight motion
    let p = filter_step((0.0, 0.0, 0.0), (10, 10));
    assert!((p.0 - 3.49).abs() < 1e-12 && p.1 == 0.0 && p.2 == 0.0);
    // turning on the spot: axle centre stays put, heading changes by (r-l)*0.349/150
    let p = filter_step((30.0, 0.0, 0.0), (-100, 100));
    let a = 200.0 * 0.349 / 150.0;
    assert!((p.2 - a).abs() < 1e-12);
    assert!((p.0 - 30.0 * a.cos()).abs() < 1e-9 && (p.1 - 30.0 * a.sin()).abs() < 1e-9);
    // derivative and cylinder detection on a synthetic scan
    let mut d = vec![1000; 660];
    for r in d.iter_mut().take(340).skip(320) {
        *r = 500;
    }
    let c = find_cylinders(&d);
    assert_eq!(c.len(), 1);
    assert!((c[0].0 - 329.5).abs() < 1e-12 && (c[0].1 - 500.0).abs() < 1e-12);
    // estimation recovers a known rigid motion
    let t0 = (1.0, 0.3f64.cos(), 0.3f64.sin(), 100.0, -50.0);
    let left = [(0.0, 0.0), (1000.0, 0.0), (0.0, 500.0)];
    let right: Vec<_> = left.iter().map(|&p| apply_transform(t0, p)).collect();
    let t = estimate_transform(&left, &right, true).unwrap();
    for (a, b) in [t0.0, t0.1, t0.2, t0.3, t0.4]
        .iter()
        .zip([t.0, t.1, t.2, t.3, t.4])
    {
        assert!((a - b).abs() < 1e-9);
    }
    assert!(estimate_transform(&left[..1], &right[..1], true).is_none());
}
