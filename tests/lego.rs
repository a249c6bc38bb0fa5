//! End-to-end tests of `posefix import lego` + `posefix run` on the lecture's LEGO log
//! (`../shared/lego`), against the independent lecture reference in `tests/support/lecture.rs`
//! (millimetres, integer ranges, no code shared with the library).
//!
//! Every test prints a line and returns when the log is not there, or fails when
//! POSEFIX_REQUIRE_SHARED is set (`.ci/run`; see `support/shared.rs`).

mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use posefix::codec::ros2::{
    Alignment, Header, JointState, Message, Odometry, Point, Pose, PoseWithCovariance,
    PoseWithCovarianceStamped, Quaternion, TwistWithCovariance,
};
use posefix::core::geometry::{quaternion_from_yaw, yaw_from_quaternion};
use serde_json::Value;
use support::lecture::{self, LectureScan, Mode};
use support::mcap_out::{self, decode_topic};
use support::{angle_diff, posefix_exits, TempDir};

/// Exit codes of `posefix run` that mean "finished" (0 ok, 3 with warnings).
const FINISHED: &[i32] = &[0, 3];
/// Position tolerance against the reference, metres (0.01 mm).
const POS_TOL_M: f64 = 1e-5;
/// Heading tolerance against the reference, radians.
const YAW_TOL: f64 = 1e-6;
/// Figures of the reference (track mode, rigid) printed before: mean / max error of the
/// corrected poses and mean error of the odometry alone, mm, and the scans with a transform.
const REF_MEAN_MM: f64 = 81.681;
const REF_MAX_MM: f64 = 235.000;
const REF_ODOM_MEAN_MM: f64 = 542.696;
const REF_SCANS_WITH_TRANSFORM: u64 = 268;
/// Tolerance of the summary figures, mm.
const SUMMARY_TOL_MM: f64 = 0.5;

/// Asserts that `got` is the figure README.md prints, `readme` with `decimals` decimals. The run
/// is deterministic (same input, same bytes on every thread count), so the tolerance is half
/// the last printed digit: the figure must round to what the README says. A method that pairs,
/// fits or feeds back differently moves these figures by far more (the reference's own
/// rounding of its ranges moves the mean by 0.0x mm only where edges flip).
fn assert_readme_figure(what: &str, got: f64, readme: f64, decimals: i32) {
    let tol = 0.5 * 10f64.powi(-decimals) + 1e-9;
    assert!(
        (got - readme).abs() <= tol,
        "{what}: {got:.4}, README.md says {readme} (tolerance {tol:.3})"
    );
}

/// `../shared/lego` (see `support/shared.rs`), or None when `test` skips.
fn dir_or_skip(test: &str) -> Option<PathBuf> {
    support::shared::lego(test)
}

fn ns_of_ms(ms: i64) -> u64 {
    u64::try_from(ms).expect("non-negative stamp") * 1_000_000
}

fn stamp_ns(h: &Header) -> u64 {
    h.stamp.to_nanos().expect("stamp after the epoch")
}

// ---------------------------------------------------------------- running the binary

fn import(dir: &Path, out: &Path, sync: Option<&str>) {
    let mut args: Vec<String> = vec![
        "import".into(),
        "lego".into(),
        dir.display().to_string(),
        "-o".into(),
        out.display().to_string(),
    ];
    if let Some(s) = sync {
        args.push("--sync".into());
        args.push(s.into());
    }
    posefix_exits(&args, &[0]);
}

/// What a run gives: the output's bytes, the corrected poses (stamp, x, y, yaw; sorted by
/// stamp), the alignments by stamp, the summary JSON and the exit code.
struct RunOut {
    bytes: Vec<u8>,
    poses: Vec<(u64, f64, f64, f64)>,
    alignments: BTreeMap<u64, Alignment>,
    summary: Value,
    code: i32,
    stderr: String,
}

fn run(input: &Path, out: &Path, extra: &[&str]) -> RunOut {
    run_method("lecture", input, out, extra)
}

fn run_method(method: &str, input: &Path, out: &Path, extra: &[&str]) -> RunOut {
    let summary_path = out.with_extension("summary.json");
    let mut args: Vec<String> = vec![
        "run".into(),
        "--method".into(),
        method.into(),
        input.display().to_string(),
        "-o".into(),
        out.display().to_string(),
        "--summary".into(),
        summary_path.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let o = posefix_exits(&args, FINISHED);
    let bytes = mcap_out::read_bytes(out);
    let summary: Value =
        serde_json::from_slice(&mcap_out::read_bytes(&summary_path)).expect("summary is JSON");
    let mut poses: Vec<(u64, f64, f64, f64)> =
        decode_topic::<PoseWithCovarianceStamped>(&bytes, "/posefix/pose")
            .into_iter()
            .map(|(_, m)| {
                assert_eq!(m.header.frame_id, "map", "frame of /posefix/pose");
                let p = m.pose.pose;
                let q = p.orientation;
                (
                    stamp_ns(&m.header),
                    p.position.x,
                    p.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w),
                )
            })
            .collect();
    poses.sort_by_key(|p| p.0);
    let mut alignments = BTreeMap::new();
    for (_, a) in decode_topic::<Alignment>(&bytes, "/posefix/alignment") {
        let s = stamp_ns(&a.header);
        assert!(
            alignments.insert(s, a).is_none(),
            "two alignments with stamp {s}"
        );
    }
    RunOut {
        bytes,
        poses,
        alignments,
        summary,
        code: o.code,
        stderr: o.stderr,
    }
}

fn summary_mm(s: &Value, key: &str, field: &str) -> f64 {
    s[key][field]
        .as_f64()
        .unwrap_or_else(|| panic!("summary has no number {key}.{field}: {s}"))
        * 1000.0
}

// ---------------------------------------------------------------- threshold cases

/// Beams of a scan that sit exactly on a threshold of the lecture's integer arithmetic: a
/// derivative of exactly ±100 mm (the 0.1 m jump), or a reading of exactly 20 mm (the valid
/// minimum). Rounding to f32 metres may put either side of the threshold.
fn threshold_beams(ranges: &[i32]) -> Vec<String> {
    let mut out = Vec::new();
    let der = lecture::derivative(ranges);
    for (i, d) in der.iter().enumerate() {
        if d.abs() == lecture::DEPTH_JUMP {
            out.push(format!(
                "beam {i}: derivative {d:+} mm (ranges[{}]={}, ranges[{}]={})",
                i - 1,
                ranges[i - 1],
                i + 1,
                ranges[i + 1]
            ));
        }
    }
    for (i, &r) in ranges.iter().enumerate() {
        if r == lecture::MIN_VALID_DISTANCE {
            out.push(format!("beam {i}: range exactly {r} mm"));
        }
    }
    out
}

/// A range as `/scan` holds it: mm -> m in f64, stored as f32 (as `posefix import lego`
/// writes it; checked against the file in `track_mode_reproduces_the_lecture`), read back as f64.
fn stored_m(mm: i32) -> f64 {
    f64::from((f64::from(mm) * 0.001) as f32)
}

/// The lecture's edges decided on the stored f32 metres against 0.1 m (the lecture's validity
/// rule kept): differs from [`lecture::lecture_edges`] only where the integer derivative is
/// exactly ±100 mm and the f32 rounding falls on the far side of 0.1 m.
fn stored_edges(d: &[i32]) -> Vec<i8> {
    let n = d.len();
    let mut e = vec![0i8; n];
    for i in 1..n.saturating_sub(1) {
        if d[i - 1] > lecture::MIN_VALID_DISTANCE && d[i + 1] > lecture::MIN_VALID_DISTANCE {
            let der = (stored_m(d[i + 1]) - stored_m(d[i - 1])) / 2.0;
            e[i] = if der < -0.1 {
                -1
            } else if der > 0.1 {
                1
            } else {
                0
            };
        }
    }
    e
}

/// The lecture's algorithm on the numbers the MCAP holds: f32 ranges (edge decisions and mean
/// depths) and f32 angle_min / angle_increment (bearings).
const STORED: lecture::Variant = lecture::Variant {
    beam_angle: lecture::beam_angle_f32,
    edges: stored_edges,
    depth: stored_mm,
};

fn stored_mm(d: i32) -> f64 {
    stored_m(d) * 1000.0
}

/// Beams where the stored-f32 edge decision differs from the lecture's integer one.
fn flipped_edges(ranges: &[i32]) -> Vec<String> {
    let (a, b) = (lecture::lecture_edges(ranges), stored_edges(ranges));
    (0..ranges.len())
        .filter(|&i| a[i] != b[i])
        .map(|i| {
            format!(
                "beam {i}: lecture ({} - {})/2 = {} mm -> edge {}, stored f32 ({:.11} - {:.11})/2 = {:.11} m -> edge {}",
                ranges[i + 1],
                ranges[i - 1],
                f64::from(ranges[i + 1] - ranges[i - 1]) / 2.0,
                a[i],
                stored_m(ranges[i + 1]),
                stored_m(ranges[i - 1]),
                (stored_m(ranges[i + 1]) - stored_m(ranges[i - 1])) / 2.0,
                b[i]
            )
        })
        .collect()
}

fn ranges_of_scan(dir: &Path, i: usize) -> Vec<i32> {
    lecture::load(dir).scans[i].1.clone()
}

/// Compares corrected poses with the reference scan by scan; returns a description of every
/// mismatching scan (empty when all match).
fn pose_mismatches(
    poses: &[(u64, f64, f64, f64)],
    reference: &[LectureScan],
) -> Vec<(usize, String)> {
    let by_stamp: BTreeMap<u64, (f64, f64, f64)> =
        poses.iter().map(|&(s, x, y, a)| (s, (x, y, a))).collect();
    let mut out = Vec::new();
    for (i, r) in reference.iter().enumerate() {
        let stamp = ns_of_ms(r.scan_ms);
        let Some(&(x, y, yaw)) = by_stamp.get(&stamp) else {
            out.push((
                i,
                format!("scan {i} (t={} ms): no /posefix/pose", r.scan_ms),
            ));
            continue;
        };
        let (rx, ry, ryaw) = (r.pose.0 / 1000.0, r.pose.1 / 1000.0, r.pose.2);
        let dpos = ((x - rx).powi(2) + (y - ry).powi(2)).sqrt();
        let dyaw = angle_diff(yaw, ryaw);
        if dpos > POS_TOL_M || dyaw.abs() > YAW_TOL {
            out.push((
                i,
                format!(
                    "scan {i} (t={} ms): posefix ({x:.9}, {y:.9}, {yaw:.12}) m/rad, reference \
                     ({rx:.9}, {ry:.9}, {ryaw:.12}); |dpos| = {:.6} mm, dyaw = {dyaw:.3e} rad",
                    r.scan_ms,
                    dpos * 1000.0
                ),
            ));
        }
    }
    out
}

/// Asserts no mismatch; on failure names the first mismatching scan with both values and
/// whether that scan (or the scan before, whose correction it inherits) has a beam exactly on
/// a threshold of the lecture's integer arithmetic.
fn assert_poses_match(
    dir: &Path,
    what: &str,
    poses: &[(u64, f64, f64, f64)],
    reference: &[LectureScan],
) {
    assert_eq!(
        poses.len(),
        reference.len(),
        "{what}: {} /posefix/pose messages, reference has {} scans",
        poses.len(),
        reference.len()
    );
    let mism = pose_mismatches(poses, reference);
    if mism.is_empty() {
        eprintln!(
            "{what}: all {} poses within {POS_TOL_M} m and {YAW_TOL} rad of the reference",
            poses.len()
        );
        return;
    }
    let (first, text) = &mism[0];
    let mut report = format!(
        "{what}: {} of {} scans differ from the reference; first: {text}\n",
        mism.len(),
        reference.len()
    );
    report += &explain(dir, reference, *first);
    for (k, t) in mism.iter().skip(1).take(9) {
        report += &format!("  then {t}\n");
        report += &explain(dir, reference, *k);
    }
    panic!("{report}");
}

/// The reference's counts and the threshold beams of scan `k` and the one before.
fn explain(dir: &Path, reference: &[LectureScan], k: usize) -> String {
    let mut out = String::new();
    for j in [k.saturating_sub(1), k] {
        let beams = threshold_beams(&ranges_of_scan(dir, j));
        out += &format!(
            "    scan {j}: {} detections / {} pairs / transform {} in the reference; threshold beams: {}\n",
            reference[j].detections,
            reference[j].pairs,
            reference[j].transform.is_some(),
            if beams.is_empty() { "none".to_string() } else { beams.join("; ") }
        );
    }
    out
}

// ---------------------------------------------------------------- 1. track mode

/// Runs import (default sync) and a rigid track run; returns the poses (for test 3).
fn track_run(dir: &Path, tmp: &TempDir) -> (PathBuf, RunOut) {
    let input = tmp.join("lego.mcap");
    import(dir, &input, None);
    let out = run(&input, &tmp.join("track.mcap"), &["--mode", "track"]);
    (input, out)
}

#[test]
fn track_mode_reproduces_the_lecture() {
    let Some(dir) = dir_or_skip("track_mode_reproduces_the_lecture") else {
        return;
    };
    let tmp = TempDir::new("track");
    let reference = lecture::run(&dir, Mode::Track, true);
    let (_, out) = track_run(&dir, &tmp);
    eprintln!("track run: exit code {}; stderr:\n{}", out.code, out.stderr);

    // Detections and pairs per scan.
    let mut count_mismatches = Vec::new();
    for (i, r) in reference.iter().enumerate() {
        let stamp = ns_of_ms(r.scan_ms);
        let a = out
            .alignments
            .get(&stamp)
            .unwrap_or_else(|| panic!("no /posefix/alignment for scan {i} (t={} ms)", r.scan_ms));
        if a.detections as usize != r.detections || a.pairs as usize != r.pairs {
            count_mismatches.push(format!(
                "scan {i}: posefix {} detections / {} pairs, reference {} / {}",
                a.detections, a.pairs, r.detections, r.pairs
            ));
        }
        assert_eq!(
            a.has_transform,
            r.transform.is_some(),
            "scan {i}: has_transform"
        );
    }
    assert_eq!(
        out.alignments.len(),
        reference.len(),
        "one alignment per scan"
    );

    // The /scan ranges are the f32 metres `stored_m` assumes.
    let (input, _) = (tmp.join("lego.mcap"), ());
    let log = lecture::load(&dir);
    let scans =
        decode_topic::<posefix::codec::ros2::LaserScan>(&mcap_out::read_bytes(&input), "/scan");
    assert_eq!(scans.len(), log.scans.len());
    for ((_, m), (_, mm)) in scans.iter().zip(&log.scans) {
        assert!(
            m.ranges
                .iter()
                .zip(mm)
                .all(|(&r, &d)| f64::from(r).to_bits() == stored_m(d).to_bits()),
            "scan ranges are not the f32 of mm * 0.001"
        );
    }

    // Against the lecture itself: every difference must come from a beam whose integer
    // derivative is exactly ±100 mm and whose f32 metres land beyond 0.1 m (or from the
    // scans without a transform right after one: a rigid alignment with the same pairs
    // absorbs any earlier error, so a difference lasts only until the next corrected scan).
    let mism = pose_mismatches(&out.poses, &reference);
    let mut unexplained = Vec::new();
    let mut carried = false;
    let mism_set: std::collections::BTreeSet<usize> = mism.iter().map(|m| m.0).collect();
    for (i, text) in &mism {
        let flips = flipped_edges(&log.scans[*i].1);
        let propagated =
            carried && mism_set.contains(&(i - 1)) && reference[*i].transform.is_none();
        eprintln!(
            "track vs lecture: {text}\n    edges decided differently in this scan: {}{}",
            if flips.is_empty() {
                "none".to_string()
            } else {
                flips.join("; ")
            },
            if propagated {
                " (carried over from the previous scan)"
            } else {
                ""
            }
        );
        carried = !flips.is_empty() || propagated;
        if !carried {
            unexplained.push(format!("{text}\n{}", explain(&dir, &reference, *i)));
        }
    }
    eprintln!(
        "track vs lecture: {} of {} scans differ beyond {POS_TOL_M} m / {YAW_TOL} rad, {} unexplained",
        mism.len(),
        reference.len(),
        unexplained.len()
    );
    assert!(
        unexplained.is_empty(),
        "differences not explained by a ±100 mm threshold beam:\n{}",
        unexplained.join("\n")
    );

    // Against the lecture's algorithm on the numbers the MCAP stores: everything equal.
    let stored = lecture::run_log_variant(&log, Mode::Track, true, STORED);
    assert_poses_match(
        &dir,
        "track vs lecture on the stored f32 numbers",
        &out.poses,
        &stored,
    );
    // Detections and pairs: as the lecture's except where an edge flips; as the stored-number
    // variant everywhere.
    let mut unexplained_counts = Vec::new();
    for line in &count_mismatches {
        let i: usize = line["scan ".len()..line.find(':').unwrap()]
            .parse()
            .unwrap();
        eprintln!("track vs lecture: {line}");
        if flipped_edges(&log.scans[i].1).is_empty() {
            unexplained_counts.push(line.clone());
        }
    }
    assert!(
        unexplained_counts.is_empty(),
        "detections/pairs differ:\n{}",
        unexplained_counts.join("\n")
    );
    for (i, r) in stored.iter().enumerate() {
        let a = &out.alignments[&ns_of_ms(r.scan_ms)];
        assert_eq!(
            (a.detections as usize, a.pairs as usize),
            (r.detections, r.pairs),
            "scan {i}: detections/pairs vs the stored-number variant"
        );
    }

    // The summary against the ground truth.
    let (ref_mean, ref_max) = lecture::position_errors(&reference);
    let (ref_odom_mean, ref_odom_max) = lecture::odometry_errors(&reference);
    let ref_with_t = reference.iter().filter(|s| s.transform.is_some()).count() as u64;
    assert!(
        (ref_mean - REF_MEAN_MM).abs() < 1e-3,
        "reference mean {ref_mean}"
    );
    assert!(
        (ref_max - REF_MAX_MM).abs() < 1e-3,
        "reference max {ref_max}"
    );
    assert!(
        (ref_odom_mean - REF_ODOM_MEAN_MM).abs() < 1e-3,
        "reference odometry mean {ref_odom_mean}"
    );
    assert_eq!(ref_with_t, REF_SCANS_WITH_TRANSFORM);

    let s = &out.summary;
    let mean = summary_mm(s, "error_corrected", "mean");
    let max = summary_mm(s, "error_corrected", "max");
    let odom_mean = summary_mm(s, "error_odometry", "mean");
    let odom_max = summary_mm(s, "error_odometry", "max");
    eprintln!(
        "summary: corrected mean {mean:.3} mm max {max:.3} mm (reference {ref_mean:.3} / {ref_max:.3}); \
         odometry mean {odom_mean:.3} mm max {odom_max:.3} mm (reference {ref_odom_mean:.3} / {ref_odom_max:.3}); \
         scans_corrected {} (reference {ref_with_t})",
        s["scans_corrected"]
    );
    assert_eq!(
        s["scans"].as_u64(),
        Some(reference.len() as u64),
        "summary scans"
    );
    assert_eq!(
        s["scans_corrected"].as_u64(),
        Some(REF_SCANS_WITH_TRANSFORM),
        "summary scans_corrected"
    );
    assert_eq!(
        s["error_corrected"]["matched"].as_u64(),
        Some(reference.len() as u64),
        "summary error_corrected.matched"
    );
    assert!(
        (mean - REF_MEAN_MM).abs() <= SUMMARY_TOL_MM,
        "error_corrected.mean {mean:.3} mm, expected {REF_MEAN_MM}"
    );
    assert!(
        (max - REF_MAX_MM).abs() <= SUMMARY_TOL_MM,
        "error_corrected.max {max:.3} mm, expected {REF_MAX_MM}"
    );
    assert!(
        (odom_mean - REF_ODOM_MEAN_MM).abs() <= SUMMARY_TOL_MM,
        "error_odometry.mean {odom_mean:.3} mm, expected {REF_ODOM_MEAN_MM}"
    );

    // The rms against the truth: the reference's, computed here from its poses, and the
    // README's (its "Results on the LEGO log" block, printed to 0.1 mm).
    let rms = summary_mm(s, "error_corrected", "rms");
    let ref_rms = (reference
        .iter()
        .map(|r| (r.pose.0 - r.reference_mm.0).powi(2) + (r.pose.1 - r.reference_mm.1).powi(2))
        .sum::<f64>()
        / reference.len() as f64)
        .sqrt();
    assert!(
        (rms - ref_rms).abs() <= SUMMARY_TOL_MM,
        "error_corrected.rms {rms:.3} mm, the reference's {ref_rms:.3} mm"
    );
    assert_readme_figure("error_corrected.rms, mm", rms, 91.3, 1);
    assert_readme_figure("error_corrected.mean, mm", mean, 81.7, 1);
    assert_readme_figure("error_corrected.max, mm", max, 235.0, 1);
    assert_readme_figure("error_odometry.mean, mm", odom_mean, 542.7, 1);
    assert_readme_figure(
        "error_odometry.rms, mm",
        summary_mm(s, "error_odometry", "rms"),
        731.5,
        1,
    );
    assert_readme_figure("error_odometry.max, mm", odom_max, 1463.9, 1);
    // the mean rms residual of the fits (README: "mean residual: 23.1 mm")
    let residual = s["mean_residual"]
        .as_f64()
        .unwrap_or_else(|| panic!("summary has no mean_residual: {s}"))
        * 1000.0;
    assert_readme_figure("mean_residual, mm", residual, 23.1, 1);
    // README: "pairs per scan: 0:1 1:9 2:72 3:99 4:59 5:19 6:19"
    let hist: Vec<u64> = s["pairs_histogram"]
        .as_array()
        .unwrap_or_else(|| panic!("summary has no pairs_histogram: {s}"))
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(hist, [1, 9, 72, 99, 59, 19, 19], "pairs_histogram");
    // the lecture's algorithm on the stored numbers (the lecture itself differs where an edge
    // flips, see above)
    let ref_hist: Vec<u64> = lecture::pairs_histogram(&stored)
        .into_iter()
        .map(|n| n as u64)
        .collect();
    assert_eq!(
        hist, ref_hist,
        "pairs_histogram vs the stored-number variant"
    );
}

// ---------------------------------------------------------------- 2. estimate mode

#[test]
fn estimate_mode_reproduces_the_lecture_transforms() {
    let Some(dir) = dir_or_skip("estimate_mode_reproduces_the_lecture_transforms") else {
        return;
    };
    let tmp = TempDir::new("estimate");
    let reference = lecture::run(&dir, Mode::Estimate, true);
    let input = tmp.join("lego.mcap");
    import(&dir, &input, None);
    let out = run(&input, &tmp.join("estimate.mcap"), &["--mode", "estimate"]);
    assert_eq!(
        out.alignments.len(),
        reference.len(),
        "one alignment per scan"
    );

    // Against the lecture itself: the transforms differ only by the f32 rounding of the
    // LaserScan's angle_min / angle_increment; print the largest differences.
    let mut worst = [0.0f64; 5];
    let mut over = 0usize;
    for r in &reference {
        let a = &out.alignments[&ns_of_ms(r.scan_ms)];
        if let (Some((la, c, s, tx, ty)), true) = (r.transform, a.has_transform) {
            let d = [
                (a.scale - la).abs(),
                (a.cos - c).abs(),
                (a.sin - s).abs(),
                (a.tx * 1000.0 - tx).abs(),
                (a.ty * 1000.0 - ty).abs(),
            ];
            if d[0] > 1e-9 || d[1] > 1e-9 || d[2] > 1e-9 || d[3] > 0.01 || d[4] > 0.01 {
                over += 1;
            }
            for k in 0..5 {
                worst[k] = worst[k].max(d[k]);
            }
        }
    }
    eprintln!(
        "estimate vs lecture (f64 angles): {over} scans beyond 1e-9 / 0.01 mm; largest |d| scale {:.3e}, cos {:.3e}, \
         sin {:.3e}, tx {:.3e} mm, ty {:.3e} mm",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );

    // Against the lecture's algorithm on the numbers the MCAP stores: within 1e-9 / 0.01 mm.
    let reference = lecture::run_log_variant(&lecture::load(&dir), Mode::Estimate, true, STORED);
    let mut bad = Vec::new();
    for (i, r) in reference.iter().enumerate() {
        let a = &out.alignments[&ns_of_ms(r.scan_ms)];
        let line = match r.transform {
            None if !a.has_transform => continue,
            None => format!("scan {i}: posefix has a transform {a:?}, reference none"),
            Some(_) if !a.has_transform => format!(
                "scan {i}: posefix has no transform (status {}), reference {:?}",
                a.status, r.transform
            ),
            Some((la, c, s, tx, ty)) => {
                let ok = (a.scale - la).abs() <= 1e-9
                    && (a.cos - c).abs() <= 1e-9
                    && (a.sin - s).abs() <= 1e-9
                    && (a.tx * 1000.0 - tx).abs() <= 0.01
                    && (a.ty * 1000.0 - ty).abs() <= 0.01;
                if ok {
                    continue;
                }
                format!(
                    "scan {i}: posefix (scale {}, cos {}, sin {}, tx {} mm, ty {} mm), reference ({la}, {c}, {s}, {tx}, {ty})",
                    a.scale,
                    a.cos,
                    a.sin,
                    a.tx * 1000.0,
                    a.ty * 1000.0
                )
            }
        };
        let beams = threshold_beams(&ranges_of_scan(&dir, i));
        bad.push(format!("{line}; threshold beams: {beams:?}"));
    }
    for (i, r) in reference.iter().enumerate() {
        let a = &out.alignments[&ns_of_ms(r.scan_ms)];
        if a.detections as usize != r.detections || a.pairs as usize != r.pairs {
            bad.push(format!(
                "scan {i}: posefix {} detections / {} pairs, reference {} / {}",
                a.detections, a.pairs, r.detections, r.pairs
            ));
        }
    }
    let with_t = out.alignments.values().filter(|a| a.has_transform).count();
    eprintln!(
        "estimate: {with_t} of {} scans with a transform, {} differ from the reference",
        reference.len(),
        bad.len()
    );
    assert!(
        bad.is_empty(),
        "{} scans differ:\n{}",
        bad.len(),
        bad.join("\n")
    );
    // Estimate mode: the pose is the odometry corrected by the scan's own transform.
    assert_poses_match(
        &dir,
        "estimate vs lecture on the stored f32 numbers",
        &out.poses,
        &reference,
    );
}

// ---------------------------------------------------------------- 3. Odometry messages

/// `a⁻¹ ∘ b` for 2-D poses (x, y, heading).
fn relative(a: (f64, f64, f64), b: (f64, f64, f64)) -> (f64, f64, f64) {
    let (c, s) = (a.2.cos(), a.2.sin());
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    (c * dx + s * dy, -s * dx + c * dy, b.2 - a.2)
}

/// Rewrites the imported log with `/odom` (nav_msgs/msg/Odometry) in place of `/joint_states`.
fn write_odometry_log(dir: &Path, imported: &[u8], reference: &[LectureScan], out: &Path) {
    let summary = mcap::Summary::read(imported)
        .expect("summary reads")
        .expect("the import has a summary");
    let file = std::fs::File::create(out).expect("create odometry log");
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .expect("writer");

    // Every input channel but /joint_states, with its ids.
    let mut channels: Vec<_> = summary.channels.values().cloned().collect();
    channels.sort_by_key(|c| c.id);
    let mut joint_channel = None;
    for c in &channels {
        if c.topic == "/joint_states" {
            joint_channel = Some(c.id);
            continue;
        }
        let schema_id = match &c.schema {
            Some(s) => w
                .add_schema_with_id(s.id, &s.name, &s.encoding, &s.data)
                .expect("schema"),
            None => 0,
        };
        w.add_channel_with_id(c.id, schema_id, &c.topic, &c.message_encoding, &c.metadata)
            .expect("channel");
    }
    let joint_channel = joint_channel.expect("the import has /joint_states");
    let def =
        posefix::codec::ros2::definition("nav_msgs/msg/Odometry").expect("Odometry definition");
    let odom_schema = w
        .add_schema("nav_msgs/msg/Odometry", "ros2msg", def.as_bytes())
        .expect("odometry schema");
    let odom_channel = w
        .add_channel(
            odom_schema,
            "/odom",
            "cdr",
            &posefix::codec::ros2::ros2_channel_metadata(),
        )
        .expect("odometry channel");

    let odometry = lecture::odometry(&lecture::load(dir));
    assert_eq!(odometry.len(), reference.len());
    let mut k = 0usize;
    for m in mcap::MessageStream::new(imported).expect("import reads") {
        let m = m.expect("message");
        if m.channel.id != joint_channel {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: m.channel.id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                },
                &m.data,
            )
            .expect("copy message");
            continue;
        }
        let js = JointState::decode(&m.data).expect("joint state decodes");
        let (x, y, yaw) = relative(lecture::START_POSE, odometry[k]);
        let [qx, qy, qz, qw] = quaternion_from_yaw(yaw);
        let msg = Odometry {
            header: Header {
                stamp: js.header.stamp,
                frame_id: "odom".into(),
            },
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: x / 1000.0,
                        y: y / 1000.0,
                        z: 0.0,
                    },
                    orientation: Quaternion {
                        x: qx,
                        y: qy,
                        z: qz,
                        w: qw,
                    },
                },
                covariance: [0.0; 36],
            },
            twist: TwistWithCovariance::default(),
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: odom_channel,
                sequence: (k + 1) as u32,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &msg.encode(),
        )
        .expect("odometry message");
        k += 1;
    }
    assert_eq!(k, odometry.len(), "one odometry message per joint state");
    for a in mcap_out::attachments(imported) {
        w.attach(&mcap::Attachment {
            log_time: a.log_time,
            create_time: a.create_time,
            name: a.name,
            media_type: a.media_type,
            data: a.data.into(),
        })
        .expect("attachment");
    }
    w.finish().expect("finish odometry log");
}

#[test]
fn odometry_messages_give_the_same_result() {
    let Some(dir) = dir_or_skip("odometry_messages_give_the_same_result") else {
        return;
    };
    let tmp = TempDir::new("odom");
    let reference = lecture::run(&dir, Mode::Track, true);
    let (input, joint) = track_run(&dir, &tmp);
    let imported = mcap_out::read_bytes(&input);
    let odom_log = tmp.join("odom_in.mcap");
    write_odometry_log(&dir, &imported, &reference, &odom_log);

    let written = mcap_out::read_bytes(&odom_log);
    assert!(mcap_out::topic_messages(&written, "/joint_states").is_empty());
    assert_eq!(
        mcap_out::topic_messages(&written, "/odom").len(),
        reference.len()
    );
    assert_eq!(
        mcap_out::attachments(&written).len(),
        mcap_out::attachments(&imported).len()
    );

    let out = run(&odom_log, &tmp.join("odom_out.mcap"), &["--mode", "track"]);
    eprintln!(
        "odometry run: exit code {}; summary odometry_topic {}",
        out.code, out.summary["odometry_topic"]
    );
    assert_eq!(
        out.poses.len(),
        joint.poses.len(),
        "as many poses as with joint states"
    );
    let mut worst = (0.0f64, 0usize);
    for (i, (a, b)) in out.poses.iter().zip(&joint.poses).enumerate() {
        assert_eq!(a.0, b.0, "pose {i}: stamps differ");
        let d = ((a.1 - b.1).powi(2) + (a.2 - b.2).powi(2)).sqrt();
        if d > worst.0 {
            worst = (d, i);
        }
        assert!(
            d <= POS_TOL_M && angle_diff(a.3, b.3).abs() <= YAW_TOL,
            "pose {i} (stamp {}): with /odom ({:.9}, {:.9}, {:.12}), with /joint_states ({:.9}, {:.9}, {:.12})",
            a.0,
            a.1,
            a.2,
            a.3,
            b.1,
            b.2,
            b.3
        );
    }
    eprintln!(
        "odometry vs joint states: largest position difference {:.3e} mm (pose {})",
        worst.0 * 1000.0,
        worst.1
    );
    // And with the lecture's algorithm on the stored numbers.
    let stored = lecture::run_log_variant(&lecture::load(&dir), Mode::Track, true, STORED);
    assert_poses_match(
        &dir,
        "track with /odom vs lecture on the stored f32 numbers",
        &out.poses,
        &stored,
    );
}

// ---------------------------------------------------------------- 4. similarity

#[test]
fn similarity_mode_runs() {
    let Some(dir) = dir_or_skip("similarity_mode_runs") else {
        return;
    };
    let tmp = TempDir::new("similarity");
    let (input, rigid) = track_run(&dir, &tmp);
    let sim = run(
        &input,
        &tmp.join("similarity.mcap"),
        &["--mode", "track", "--similarity"],
    );
    assert_eq!(sim.poses.len(), rigid.poses.len(), "same number of poses");
    assert_eq!(
        sim.alignments.len(),
        rigid.alignments.len(),
        "same number of alignments"
    );

    let scales: Vec<f64> = sim
        .alignments
        .values()
        .filter(|a| a.has_transform)
        .map(|a| a.scale)
        .collect();
    let not_one = scales.iter().filter(|&&s| s != 1.0).count();
    let (smin, smax) = scales
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &s| (a.min(s), b.max(s)));
    assert!(
        rigid
            .alignments
            .values()
            .all(|a| !a.has_transform || a.scale == 1.0),
        "rigid run has scale 1"
    );

    let diffs: Vec<f64> = sim
        .poses
        .iter()
        .zip(&rigid.poses)
        .map(|(a, b)| {
            assert_eq!(a.0, b.0);
            ((a.1 - b.1).powi(2) + (a.2 - b.2).powi(2)).sqrt()
        })
        .collect();
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let max = diffs.iter().cloned().fold(0.0, f64::max);
    let sim_err = summary_mm(&sim.summary, "error_corrected", "mean");
    let rigid_err = summary_mm(&rigid.summary, "error_corrected", "mean");
    eprintln!(
        "similarity: {not_one} of {} transforms with scale != 1 (range {smin:.6} .. {smax:.6}); \
         position vs rigid: mean {:.2} mm, max {:.2} mm; error vs ground truth: similarity mean {sim_err:.3} mm, \
         rigid mean {rigid_err:.3} mm",
        scales.len(),
        mean * 1000.0,
        max * 1000.0
    );

    // The reference's similarity run, for comparison.
    let reference = lecture::run(&dir, Mode::Track, false);
    let (ref_sim_mean, _) = lecture::position_errors(&reference);
    eprintln!("similarity reference: error mean {ref_sim_mean:.3} mm");

    assert!(
        not_one * 2 > scales.len(),
        "most similarity transforms have scale != 1"
    );
    assert!(
        smin > 0.8 && smax < 1.25,
        "scales stay near 1: {smin} .. {smax}"
    );
    assert!(
        mean < 0.05,
        "similarity poses stay within 5 cm of the rigid ones on average: {mean} m"
    );
    assert!(max < 0.3, "and within 30 cm at worst: {max} m");
    assert!(
        sim_err < 0.5 * summary_mm(&sim.summary, "error_odometry", "mean"),
        "still much better than odometry"
    );
}

// ---------------------------------------------------------------- 4b. the robust method

/// The goal of the robust method on the lecture's log (mean error at most 69 mm, largest
/// below 150 mm; the lecture's fit gives 81.7 / 235.0 mm, its extended Kalman filter 69.0 /
/// 152.1 mm), with every default: smoothing, the learnt cylinder offset, the motion model. A
/// log that is tracked from start to end is never lost.
#[test]
fn the_robust_method_beats_the_lecture_on_its_own_log() {
    let Some(dir) = dir_or_skip("the_robust_method_beats_the_lecture_on_its_own_log") else {
        return;
    };
    let tmp = TempDir::new("robust");
    let input = tmp.join("lego.mcap");
    import(&dir, &input, None);
    let r = run_method("robust", &input, &tmp.join("robust.mcap"), &[]);
    let s = &r.summary;
    let (mean, max) = (
        summary_mm(s, "error_corrected", "mean"),
        summary_mm(s, "error_corrected", "max"),
    );
    eprintln!(
        "robust on the LEGO log: mean {mean:.1} mm, largest {max:.1} mm; {}",
        s["statuses"]
    );
    assert_eq!(
        s["error_corrected"]["matched"], 278,
        "every scan has a pose"
    );
    assert!(mean <= 69.0, "mean error {mean:.1} mm, goal at most 69 mm");
    assert!(max < 150.0, "largest error {max:.1} mm, goal below 150 mm");
    // one restart at most: in the fast turn at 30.4 s the odometry turns 0.4 rad more than
    // three landmarks half a metre away say, the gates pair none of them, and their consensus
    // restarts the filter. So it does with a fixed offset of 0.088 m or more (the lecture's
    // 0.09 m among them; the gates still reach them at 0.085 m); a motion model that lets the
    // filter wander restarts it more often (two false relocalizations at 10 % along and across)
    assert!(
        s["statuses"]["relocalized"].as_u64().unwrap_or(0) <= 1,
        "at most one restart on a log that never loses the robot: {}",
        s["statuses"]
    );
    assert_eq!(
        s["statuses"]["lost"].as_u64().unwrap_or(0),
        0,
        "{}",
        s["statuses"]
    );
}

// ---------------------------------------------------------------- 5. --sync timestamps

#[test]
fn sync_timestamps_variant() {
    let Some(dir) = dir_or_skip("sync_timestamps_variant") else {
        return;
    };
    let tmp = TempDir::new("sync");
    let (_, index) = track_run(&dir, &tmp);
    let input = tmp.join("lego_ts.mcap");
    import(&dir, &input, Some("timestamps"));
    let ts = run(&input, &tmp.join("ts.mcap"), &["--mode", "track"]);
    eprintln!(
        "sync timestamps: exit code {}; stderr:\n{}",
        ts.code, ts.stderr
    );

    for (name, r) in [("index", &index), ("timestamps", &ts)] {
        let s = &r.summary;
        eprintln!(
            "sync {name}: scans {} corrected {} uncorrected {} skipped {}; error corrected mean {:.3} mm rms {:.3} mm \
             max {:.3} mm (matched {}); odometry mean {:.3} mm rms {:.3} mm max {:.3} mm (matched {})",
            s["scans"],
            s["scans_corrected"],
            s["scans_uncorrected"],
            s["skipped"],
            summary_mm(s, "error_corrected", "mean"),
            summary_mm(s, "error_corrected", "rms"),
            summary_mm(s, "error_corrected", "max"),
            s["error_corrected"]["matched"],
            summary_mm(s, "error_odometry", "mean"),
            summary_mm(s, "error_odometry", "rms"),
            summary_mm(s, "error_odometry", "max"),
            s["error_odometry"]["matched"],
        );
        assert!(
            summary_mm(s, "error_corrected", "mean")
                < 0.5 * summary_mm(s, "error_odometry", "mean"),
            "sync {name}: corrected error well below the odometry's"
        );
        assert!(
            s["error_corrected"]["matched"].as_u64().unwrap_or(0) > 250,
            "sync {name}: poses matched with the truth"
        );
        assert!(!r.poses.is_empty());
    }
    let n_ts = ts.poses.len();
    assert!(
        n_ts + 10 >= index.poses.len(),
        "timestamps sync keeps nearly every scan: {n_ts}"
    );

    // README.md, "Damaged and hostile input": `--sync index` 81.7 mm (max 235.0 mm, 278
    // matched), `--sync timestamps` 81.0 mm (max 222.4 mm, 276 matched: the last scan comes
    // after the last motor record and is skipped), odometry alone 542.7 vs 546.6 mm; printed to
    // 0.1 mm, so the figures must round to them (see assert_readme_figure).
    for (name, r, mean, max, matched, odom_mean) in [
        ("index", &index, 81.7, 235.0, 278, 542.7),
        ("timestamps", &ts, 81.0, 222.4, 276, 546.6),
    ] {
        let s = &r.summary;
        let fig = |key, field| summary_mm(s, key, field);
        assert_readme_figure(
            &format!("sync {name}: error_corrected.mean, mm"),
            fig("error_corrected", "mean"),
            mean,
            1,
        );
        assert_readme_figure(
            &format!("sync {name}: error_corrected.max, mm"),
            fig("error_corrected", "max"),
            max,
            1,
        );
        assert_readme_figure(
            &format!("sync {name}: error_odometry.mean, mm"),
            fig("error_odometry", "mean"),
            odom_mean,
            1,
        );
        assert_eq!(
            (
                s["error_corrected"]["matched"].as_u64(),
                s["error_odometry"]["matched"].as_u64()
            ),
            (Some(matched), Some(matched)),
            "sync {name}: poses matched with the truth"
        );
    }
    assert_eq!(
        ts.summary["skipped"]["no_odometry_around"].as_u64(),
        Some(1),
        "sync timestamps: the last scan, after the last motor record, is skipped: {}",
        ts.summary
    );
    assert_eq!(
        ts.summary["scans"].as_u64(),
        Some(278),
        "sync timestamps: scans"
    );
}

// ---------------------------------------------------------------- 6. threads

#[test]
fn thread_count_does_not_change_the_bytes() {
    let Some(dir) = dir_or_skip("thread_count_does_not_change_the_bytes") else {
        return;
    };
    let tmp = TempDir::new("threads");
    let input = tmp.join("lego.mcap");
    import(&dir, &input, None);
    let one = run(&input, &tmp.join("t1.mcap"), &["--threads", "1"]);
    let two = run(&input, &tmp.join("t2.mcap"), &["--threads", "2"]);
    let four = run(
        &input,
        &tmp.join("t4.mcap"),
        &["--threads", "4", "--mode", "track"],
    );
    assert!(!one.bytes.is_empty());
    assert!(
        one.bytes == two.bytes,
        "--threads 1 and --threads 2 give different files ({} vs {} bytes)",
        one.bytes.len(),
        two.bytes.len()
    );
    assert!(
        one.bytes == four.bytes,
        "--threads 1 and --threads 4 give different files"
    );
    let est1 = run(
        &input,
        &tmp.join("e1.mcap"),
        &["--threads", "1", "--mode", "estimate"],
    );
    let est2 = run(
        &input,
        &tmp.join("e2.mcap"),
        &["--threads", "2", "--mode", "estimate"],
    );
    assert!(
        est1.bytes == est2.bytes,
        "estimate mode: --threads 1 and 2 give different files"
    );
    eprintln!(
        "threads: {} bytes (track), {} bytes (estimate), identical across thread counts",
        one.bytes.len(),
        est1.bytes.len()
    );
}
