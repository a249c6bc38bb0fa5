//! `posefix export`: the trajectories of an output as TUM, KITTI and CSV, and the
//! `/posefix/odometry` channel they take the odometry from, in every family, for both methods.
//! evo itself reads them in `tests/evo.rs`.

mod support;

use posefix::io::readback::read_run;
use std::path::Path;
use support::{posefix_ok, s, scratch, stdout};

/// `(stamp ns, x, y, yaw)` of a TUM file's lines.
fn read_tum(text: &str) -> Vec<(u64, f64, f64, f64)> {
    text.lines()
        .map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            assert_eq!(f.len(), 8, "{l}");
            let (sec, nsec) = f[0].split_once('.').unwrap();
            let v = |i: usize| f[i].parse::<f64>().unwrap();
            let stamp = sec.parse::<u64>().unwrap() * 1_000_000_000 + nsec.parse::<u64>().unwrap();
            assert_eq!((v(3), v(4), v(5)), (0.0, 0.0, 0.0), "{l}");
            (stamp, v(1), v(2), 2.0 * v(6).atan2(v(7)))
        })
        .collect()
}

fn export(out: &Path, format: &str, which: &str) -> String {
    stdout(&posefix_ok(&[
        "export",
        s(out),
        "--format",
        format,
        "--which",
        which,
        "-o",
        "-",
    ]))
}

fn simulate_and_run(dir: &Path, family: &str, method: &str) -> std::path::PathBuf {
    let (input, out) = (
        dir.join(format!("{family}.mcap")),
        dir.join(format!("{family}.{method}.out.mcap")),
    );
    if !input.exists() {
        posefix_ok(&[
            "simulate",
            "--scans",
            "200",
            "--seed",
            "5",
            "--family",
            family,
            "-o",
            s(&input),
        ]);
    }
    posefix_ok(&["run", s(&input), "-o", s(&out), "--method", method, "-q"]);
    out
}

/// The odometry channel is the baseline eval compares with (recovered from `/tf` and the
/// alignments), the corrected trajectory is `/posefix/pose`, in every family; the file and
/// stdout get the same text.
#[test]
fn odometry_channel_and_exports_agree_with_what_eval_reads() {
    let dir = scratch("export", "families");
    for method in ["lecture", "robust"] {
        let mut by_family = Vec::new();
        for family in ["ros2", "foxglove-json", "foxglove-protobuf"] {
            let out = simulate_and_run(&dir, family, method);
            let what = format!("{family} {method}");
            let mut log = read_run(&out, "/posefix/pose", "/ground_truth").unwrap();
            assert_eq!(log.odometry.len(), log.poses.len(), "{what}");
            let channel = log.odometry.clone();
            log.odometry.clear();
            let recovered = posefix::eval::odometry_of(&log).expect("recovered");
            for (c, r) in channel.iter().zip(&recovered) {
                assert_eq!(c.stamp, r.stamp, "{what}");
                let d = (c.pose.translation.vector - r.pose.translation.vector).norm();
                assert!(
                    d < 1e-9,
                    "{what}: odometry channel {d} m from eval's at {}",
                    c.stamp
                );
                let dyaw = support::angle_diff(c.pose.rotation.angle(), r.pose.rotation.angle());
                assert!(dyaw.abs() < 1e-9, "{what}: {dyaw} rad");
            }
            let tum = read_tum(&export(&out, "tum", "odometry"));
            assert_eq!(tum.len(), channel.len());
            for (t, c) in tum.iter().zip(&channel) {
                assert_eq!(t.0, c.stamp);
                assert_eq!((t.1, t.2), (c.pose.translation.x, c.pose.translation.y));
            }
            let corrected = read_tum(&export(&out, "tum", "corrected"));
            assert_eq!(corrected.len(), log.poses.len());
            for (t, p) in corrected.iter().zip(&log.poses) {
                assert_eq!(
                    (t.0, t.1, t.2),
                    (p.stamp, p.pose.translation.x, p.pose.translation.y)
                );
                assert!(support::angle_diff(t.3, p.pose.rotation.angle()).abs() < 1e-12);
            }
            by_family.push((what, corrected, tum));
            // a file gets what stdout gets
            let file = dir.join("truth.csv");
            posefix_ok(&[
                "export",
                s(&out),
                "--format",
                "csv",
                "--which",
                "truth",
                "-o",
                s(&file),
            ]);
            let csv = std::fs::read_to_string(&file).unwrap();
            assert_eq!(csv, export(&out, "csv", "truth"));
            assert_eq!(csv.lines().next(), Some("stamp_ns,x,y,yaw"));
            assert_eq!(csv.lines().count(), log.truth.len() + 1);
            let kitti = export(&out, "kitti", "corrected");
            assert_eq!(kitti.lines().count(), log.poses.len());
            assert!(kitti.lines().all(|l| l.split(' ').count() == 12));
        }
        // the same poses in every family (the families' own test allows 1e-6 m)
        let (ros2, rest) = by_family.split_first().unwrap();
        for (what, corrected, odometry) in rest {
            for (a, b) in [(&ros2.1, corrected), (&ros2.2, odometry)] {
                assert_eq!(a.len(), b.len(), "{what}");
                for (p, q) in a.iter().zip(b.iter()) {
                    assert_eq!(p.0, q.0);
                    assert!(
                        (p.1 - q.1).abs() < 1e-6 && (p.2 - q.2).abs() < 1e-6,
                        "{what}"
                    );
                }
            }
        }
    }
}

#[test]
fn export_errors_name_the_file_and_what_is_missing() {
    let dir = scratch("export", "errors");
    let out = simulate_and_run(&dir, "ros2", "lecture");
    let o = support::posefix(&[
        "export",
        s(&out),
        "--format",
        "tum",
        "--which",
        "truth",
        "--truth",
        "/nope",
        "-o",
        "-",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = support::stderr(&o);
    assert!(
        e.contains("out.mcap") && e.contains("no ground truth on /nope"),
        "{e}"
    );
    let o = support::posefix(&["export", s(&out), "--format", "xyz", "-o", "-"]);
    assert_eq!(o.status.code(), Some(2));
}
