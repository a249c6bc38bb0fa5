//! Logs laid out as real robots' (issue 16), written by an independent writer: Python's
//! `mcap-ros2-support` through `tests/python/write_robot.py` (TurtleBot-style by default: odometry
//! odom→base_footprint, the static tree base_footprint→base_link→base_scan with the scanner
//! mounted backwards, a full-circle scan). `.ci/run` sets POSEFIX_REQUIRE_PYTHON=1; elsewhere
//! the tests skip when the writer is missing.

mod support;

use std::path::{Path, PathBuf};
use support::{json_file, posefix_outcome, s, Outcome};

fn python_writer_available() -> bool {
    support::python_imports(
        "mcap_ros2.writer",
        "POSEFIX_REQUIRE_PYTHON",
        "pip install mcap-ros2-support",
    )
}

/// Writes `dir/NAME.mcap` with the writer's flags.
fn write_robot(dir: &Path, name: &str, flags: &[&str]) -> PathBuf {
    let path = dir.join(format!("{name}.mcap"));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/write_robot.py");
    let mut args = vec![script, s(&path)];
    args.extend_from_slice(flags);
    support::python_ok(&args);
    path
}

/// `posefix run IN -o DIR/NAME.out.mcap --summary ... FLAGS`: the outcome and the summary.
fn run(input: &Path, flags: &[&str]) -> (Outcome, serde_json::Value, PathBuf) {
    let output = input.with_extension("out.mcap");
    let summary = input.with_extension("summary.json");
    let _ = std::fs::remove_file(&summary);
    let mut args = vec!["run", s(input), "-o", s(&output), "--summary", s(&summary)];
    args.extend_from_slice(flags);
    let o = posefix_outcome(&args);
    assert!(
        o.code == 0 || o.code == 3,
        "posefix {args:?} exited {}: {}",
        o.code,
        o.stderr
    );
    (o, json_file(&summary), output)
}

fn mean_error(summary: &serde_json::Value) -> f64 {
    summary["error_corrected"]["mean"].as_f64().unwrap()
}

#[test]
fn a_scan_frame_that_no_transform_names_is_a_warning_and_exit_3() {
    if !python_writer_available() {
        return;
    }
    let dir = support::scratch("robot-logs", "no-tf-static");
    let without = write_robot(&dir, "without", &["--no-tf-static"]);
    for method in ["lecture", "robust"] {
        let (o, summary, _) = run(&without, &["--method", method]);
        // before: silent, exit 0, and the poses metres off (the laser taken at the base)
        assert_eq!(o.code, 3, "{method}: {}", o.stderr);
        assert!(
            o.stderr
                .contains("laser frame `base_scan`: no static transform names it")
                && o.stderr
                    .contains("the log has no static transforms (/tf_static)"),
            "{method}: {}",
            o.stderr
        );
        assert_eq!(
            summary["warnings"].as_array().unwrap().len(),
            1,
            "{summary}"
        );
    }
    // the same log with its mount: no warning, and centimetre poses
    let with = write_robot(&dir, "with", &[]);
    let (o, summary, _) = run(&with, &["--method", "lecture"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(mean_error(&summary) < 0.02, "{summary}");
}

#[test]
fn the_base_frame_comes_from_the_log_and_a_missing_one_names_what_the_log_has() {
    if !python_writer_available() {
        return;
    }
    let dir = support::scratch("robot-logs", "base-frame");
    // odometry only as /tf odom→base_footprint (before: with the default base_link every scan
    // was skipped as "before the first or after the last odometry message")
    let tf = write_robot(&dir, "tf", &["--odom", "tf"]);
    for method in ["lecture", "robust"] {
        let (o, summary, _) = run(&tf, &["--method", method]);
        assert_eq!(o.code, 0, "{method}: {}", o.stderr);
        assert_eq!(summary["base_frame"], "base_footprint");
        assert_eq!(summary["scans_corrected"], 150, "{summary}");
        assert!(mean_error(&summary) < 0.02, "{summary}");
    }
    // a base frame the log does not have: the warning names the one it has
    let (o, summary, _) = run(&tf, &["--base-frame", "base_link"]);
    assert_eq!(o.code, 3);
    assert_eq!(summary["scans_corrected"], 0);
    assert!(
        o.stderr.contains("to `base_link` (--base-frame) on /tf")
            && o.stderr.contains("the log's /tf has `odom→base_footprint`"),
        "{}",
        o.stderr
    );

    // nav_msgs/Odometry with child base_footprint, the laser mounted on it directly: before,
    // the mount was looked up from base_link, which no transform names (exit 3)
    let odometry = write_robot(&dir, "odometry", &["--no-base-link"]);
    let (o, summary, _) = run(&odometry, &["--method", "lecture"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(summary["base_frame"], "base_footprint");
    assert!(mean_error(&summary) < 0.02, "{summary}");
    // the wrong one given: the mount's warning names the frames of the static tree
    let (o, _, _) = run(&odometry, &["--base-frame", "base_link"]);
    assert_eq!(o.code, 3);
    assert!(
        o.stderr
            .contains("no static transform names frame `base_link`")
            && o.stderr
                .contains("the static transforms name `base_footprint`, `base_scan`"),
        "{}",
        o.stderr
    );
}

/// Every `/posefix/pose` covariance of an output, with its scan's alignment.
fn covariances(output: &Path) -> Vec<([f64; 36], posefix::codec::ros2::Alignment)> {
    use posefix::codec::ros2::{Alignment, PoseWithCovarianceStamped};
    use support::mcap_out::{decode_topic, read_bytes};
    let bytes = read_bytes(output);
    let poses: Vec<(u64, PoseWithCovarianceStamped)> = decode_topic(&bytes, "/posefix/pose");
    let alignments: Vec<(u64, Alignment)> = decode_topic(&bytes, "/posefix/alignment");
    assert_eq!(poses.len(), alignments.len());
    poses
        .into_iter()
        .zip(alignments)
        .map(|((t, p), (u, a))| {
            assert_eq!(t, u, "one alignment per pose");
            (p.pose.covariance, a)
        })
        .collect()
}

#[test]
fn every_published_covariance_is_symmetric_psd_and_says_what_is_unknown() {
    if !python_writer_available() {
        return;
    }
    let dir = support::scratch("robot-logs", "covariance");
    // a narrow scanner: some scans see too few landmarks to be corrected
    let input = write_robot(&dir, "narrow", &["--fov-deg", "60", "--beams", "120"]);
    for method in ["lecture", "robust"] {
        let (o, summary, output) = run(&input, &["--method", method]);
        let all = covariances(&output);
        assert_eq!(all.len(), 150, "{method}: {}", o.stderr);
        let mut uncorrected = 0;
        for (k, (c, a)) in all.iter().enumerate() {
            let m = nalgebra::Matrix6::from_row_slice(c);
            assert_eq!(m, m.transpose(), "{method}: scan {k}: not symmetric: {c:?}");
            let eig = m.symmetric_eigen().eigenvalues;
            assert!(
                eig.min() >= -1e-12 * eig.max().max(1.0),
                "{method}: scan {k}: not positive semi-definite, eigenvalues {eig:?}"
            );
            // before: z, roll and pitch 0 (an EKF reads "perfectly known")
            for i in [2, 3, 4] {
                assert!(
                    c[i * 7] >= 1e6,
                    "{method}: scan {k}: variance {i} = {}",
                    c[i * 7]
                );
            }
            if !a.has_transform {
                uncorrected += 1;
                if method == "lecture" {
                    // before: all zeros
                    for i in [0, 1, 5] {
                        assert!(c[i * 7] >= 1e6, "{method}: scan {k}: {c:?}");
                    }
                }
            } else {
                for i in [0, 1, 5] {
                    assert!(
                        c[i * 7] > 0.0 && c[i * 7] < 1.0,
                        "{method}: scan {k}: {c:?}"
                    );
                }
            }
        }
        assert!(uncorrected > 0, "{method}: every scan corrected: {summary}");
    }
}

#[test]
fn a_scanner_mounted_upside_down_or_tilted_is_projected_into_the_plane() {
    if !python_writer_available() {
        return;
    }
    let dir = support::scratch("robot-logs", "mounts");
    // roll π (upside down) and turned by 1 rad, 10 cm ahead: before, only the yaw of the mount
    // was used and the mirrored scan put the robot metres off
    let upside_down = write_robot(
        &dir,
        "upside-down",
        &[
            "--mount=0.1,0,0.2,3.141592653589793,0,1.0",
            "--fov-deg",
            "270",
            "--beams",
            "540",
        ],
    );
    for method in ["lecture", "robust"] {
        let (o, summary, _) = run(&upside_down, &["--method", method]);
        assert_eq!(o.code, 0, "{method}: {}", o.stderr);
        assert!(mean_error(&summary) < 0.01, "{method}: {summary}");
    }
    // tilted by 6.4° (roll 0.1, pitch 0.05): projected, and warned of
    let tilted = write_robot(
        &dir,
        "tilted",
        &[
            "--mount=0,0,0.2,0.1,0.05,3.14159",
            "--fov-deg",
            "270",
            "--beams",
            "540",
        ],
    );
    for method in ["lecture", "robust"] {
        let (o, summary, _) = run(&tilted, &["--method", method]);
        assert_eq!(o.code, 3, "{method}: {}", o.stderr);
        assert!(
            o.stderr
                .contains("laser frame `base_scan`: its scan plane is tilted by 6.4°"),
            "{method}: {}",
            o.stderr
        );
        assert!(mean_error(&summary) < 0.01, "{method}: {summary}");
    }
}

/// The detections of every scan of an output, from `/posefix/alignment`.
fn detections(output: &Path) -> Vec<u32> {
    covariances(output)
        .into_iter()
        .map(|(_, a)| a.detections)
        .collect()
}

#[test]
fn a_full_circle_scan_finds_the_cylinder_across_its_first_and_last_beam() {
    if !python_writer_available() {
        return;
    }
    let dir = support::scratch("robot-logs", "full-circle");
    // the same drive without noise, its 360 beams starting at 0 (ahead of the laser, as the
    // TurtleBot's LDS) and at π: cylinders cross the end of one where the other has none
    let at_0 = write_robot(&dir, "at-0", &["--noise", "0"]);
    let at_pi = write_robot(
        &dir,
        "at-pi",
        &["--noise", "0", "--angle-min", "3.141592653589793"],
    );
    let per_scan = |input: &Path, method: &str| {
        let (o, _, output) = run(input, &["--method", method]);
        assert_eq!(o.code, 0, "{method}: {}", o.stderr);
        detections(&output)
    };
    // the robust method's detector wraps around: every scan finds the same cylinders wherever
    // its circle starts (without the wrap, as the lecture's below: 16 of 150 scans differ by a
    // cylinder)
    let (a, b) = (per_scan(&at_0, "robust"), per_scan(&at_pi, "robust"));
    assert_eq!(a, b);
    // the lecture's has ends, as the lecture's: where a cylinder crosses them it is not seen
    let (a, b) = (per_scan(&at_0, "lecture"), per_scan(&at_pi, "lecture"));
    assert_ne!(a, b, "the test's log has cylinders across an end");
}

/// The poses and statuses of an output, exactly: every `/posefix/pose` message's bytes with
/// its log time, and every alignment's status.
fn poses_and_statuses(output: &Path) -> Vec<(u64, Vec<u8>, u8)> {
    use support::mcap_out::{read_bytes, topic_messages};
    let bytes = read_bytes(output);
    let poses = topic_messages(&bytes, "/posefix/pose");
    let statuses = covariances(output);
    assert_eq!(poses.len(), statuses.len());
    poses
        .into_iter()
        .zip(statuses)
        .map(|(p, (_, a))| (p.log_time, p.data, a.status))
        .collect()
}

#[test]
fn the_same_poses_whatever_the_chunk_size_with_a_late_tf_static() {
    if !python_writer_available() {
        return;
    }
    let dir = support::scratch("robot-logs", "chunk-size");
    // /tf_static 3 s late (within the 5 s a scan waits for its mount: every scan uses it) and
    // 8 s late (the scans of the first 3 s go without it, with a warning): before, with 32 KiB
    // chunks the mount came late or never (a channel declared in a later chunk than its
    // schema lost its messages), with 768 KiB it was there from the first scan
    for (delay, all_mounted) in [("3", true), ("8", false)] {
        for method in ["lecture", "robust"] {
            let mut outcomes = Vec::new();
            for chunk in ["32768", "262144", "786432", "4194304"] {
                let name = format!("late-{delay}-{chunk}");
                let input = write_robot(
                    &dir,
                    &name,
                    &[
                        "--tf-static-delay",
                        delay,
                        "--chunk-size",
                        chunk,
                        "--fov-deg",
                        "270",
                        "--beams",
                        "540",
                    ],
                );
                let (o, summary, output) = run(&input, &["--method", method]);
                assert_eq!(o.code == 0, all_mounted, "{name} {method}: {}", o.stderr);
                if all_mounted {
                    assert!(mean_error(&summary) < 0.01, "{name} {method}: {summary}");
                }
                outcomes.push((
                    chunk,
                    poses_and_statuses(&output),
                    summary["warnings"].clone(),
                ));
            }
            let (_, first, warnings) = &outcomes[0];
            assert_eq!(first.len(), 150);
            for (chunk, poses, w) in &outcomes[1..] {
                assert!(
                    poses == first,
                    "delay {delay} {method}: chunks of {chunk} give other poses"
                );
                assert_eq!(w, warnings, "delay {delay} {method}: chunks of {chunk}");
            }
        }
    }
}

#[test]
fn a_second_map_to_odom_is_named_and_tf_topic_writes_posefix_s_elsewhere() {
    if !python_writer_available() {
        return;
    }
    use posefix::codec::ros2::TfMessage;
    use support::mcap_out::{decode_topic, read_bytes};
    let dir = support::scratch("robot-logs", "second-map-odom");
    // a log recorded with a localizer running: map→odom on /tf at every scan
    let input = write_robot(&dir, "amcl", &["--foreign-map-odom", "/tf"]);
    let map_odom = |output: &Path, topic: &str| -> usize {
        decode_topic::<TfMessage>(&read_bytes(output), topic)
            .iter()
            .flat_map(|(_, m)| &m.transforms)
            .filter(|t| t.header.frame_id == "map" && t.child_frame_id == "odom")
            .count()
    };
    // before: posefix appended its own map→odom to the same /tf, silently
    let (o, _, output) = run(&input, &[]);
    assert_eq!(o.code, 3, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("channel /tf already carries map→odom from another publisher")
            && o.stderr.contains("--tf-topic"),
        "{}",
        o.stderr
    );
    assert_eq!(
        map_odom(&output, "/tf"),
        2 * 150,
        "the localizer's and posefix's"
    );
    // --tf-topic: posefix's on a channel of its own, the log's /tf as it was, no warning
    let (o, summary, output) = run(&input, &["--tf-topic", "/posefix/tf"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(mean_error(&summary) < 0.02, "{summary}");
    assert_eq!(map_odom(&output, "/tf"), 150);
    assert_eq!(map_odom(&output, "/posefix/tf"), 150);
    // posefix eval recovers the odometry from posefix's map→odom, not the localizer's
    let e = posefix_outcome(&["eval", s(&output), "--json"]);
    assert_eq!(e.code, 0, "{}", e.stderr);
    let e: serde_json::Value = serde_json::from_str(&e.stdout).unwrap();
    let eval_odometry = e["odometry"]["ape"]["translation_m"]["mean"]
        .as_f64()
        .unwrap();
    let run_odometry = summary["error_odometry"]["mean"].as_f64().unwrap();
    assert!(
        (eval_odometry - run_odometry).abs() < 1e-6,
        "eval {eval_odometry} run {run_odometry}"
    );
    // a topic posefix writes already is refused
    let o = posefix_outcome(&[
        "run",
        s(&input),
        "-o",
        s(&dir.join("x.mcap")),
        "--tf-topic",
        "/posefix/pose",
    ]);
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains("tf_topic must be a topic of its own"),
        "{}",
        o.stderr
    );
}
