//! Honest output (issue 15), through the binary: a run of the robust method on a log whose
//! robot is kidnapped says so everywhere a user looks: the per-scan status and counts of
//! `/posefix/alignment` in every family (read back as `posefix eval` and `plot` read them), the
//! summary's status counts and the times where the track was lost and regained, `posefix eval`
//! and the marks of `posefix plot`. `--method lecture` on the same log keeps its statuses.

mod support;

use posefix::codec::ros2::Alignment;
use posefix::core::correct::Status;
use posefix::io::readback::read_run;
use serde_json::Value;
use std::path::{Path, PathBuf};
use support::{json_file, mcap_out, posefix_exits, s, scratch};

/// The scan the simulated robot is kidnapped at; scans come at 10 Hz from the log's start.
const KIDNAP_AT: u64 = 300;

/// The kidnapped log of a family, made once per test: `simulate --scans 600 --kidnap-at 300`.
fn kidnapped_log(dir: &Path, family: &str) -> PathBuf {
    let log = dir.join(format!("kidnap-{family}.mcap"));
    posefix_exits(
        &[
            "simulate",
            "--scans",
            "600",
            "--kidnap-at",
            &KIDNAP_AT.to_string(),
            "--family",
            family,
            "-o",
            s(&log),
        ],
        &[0],
    );
    log
}

/// `posefix run LOG -o OUT --summary JSON EXTRA..`: the output, the summary, stderr.
fn run(dir: &Path, log: &Path, name: &str, extra: &[&str]) -> (PathBuf, Value, String) {
    let (out, summary) = (
        dir.join(format!("{name}.mcap")),
        dir.join(format!("{name}.json")),
    );
    let mut args = vec!["run", s(log), "-o", s(&out), "--summary", s(&summary)];
    args.extend_from_slice(extra);
    let o = posefix_exits(&args, &[0]);
    (out, json_file(&summary), o.stderr)
}

fn count(summary: &Value, status: &str) -> u64 {
    summary["statuses"][status]
        .as_u64()
        .unwrap_or_else(|| panic!("no statuses.{status} in {summary}"))
}

const STATUSES: [&str; 6] = [
    "corrected",
    "too_few_pairs",
    "degenerate",
    "predicted",
    "lost",
    "relocalized",
];

/// The statuses of the summary add up to the aligned scans.
fn statuses_add_up(summary: &Value) {
    let total: u64 = STATUSES.iter().map(|st| count(summary, st)).sum();
    let aligned = summary["scans_corrected"].as_u64().unwrap()
        + summary["scans_uncorrected"].as_u64().unwrap();
    assert_eq!(total, aligned, "{}", summary["statuses"]);
    // corrected or relocalized: exactly the scans with a transform
    assert_eq!(
        count(summary, "corrected") + count(summary, "relocalized"),
        summary["scans_corrected"].as_u64().unwrap()
    );
}

/// A moment of the summary: its seconds from the log's start agree with its log time, and its
/// stamp is the scan's (scans at 10 Hz, 13 ms after the log's start, logged a few ms later).
fn check_moment(m: &Value, log_start: u64) -> f64 {
    let t = m["t_s"].as_f64().unwrap_or_else(|| panic!("no t_s in {m}"));
    let log_time = m["log_time_ns"].as_u64().unwrap();
    let stamp = m["stamp_ns"].as_u64().unwrap();
    let scan = m["scan"].as_u64().unwrap();
    assert!(
        ((log_time - log_start) as f64 / 1e9 - t).abs() < 1e-9,
        "{m}"
    );
    assert_eq!(stamp, log_start + 13_000_000 + scan * 100_000_000, "{m}");
    assert!(log_time >= stamp && log_time - stamp < 10_000_000, "{m}");
    t
}

#[test]
fn a_kidnapped_robot_is_reported_lost_or_relocalized_in_the_summary_eval_and_plot() {
    let dir = scratch("honest", "kidnap");
    let log = kidnapped_log(&dir, "ros2");
    let (out, summary, stderr) = run(&dir, &log, "robust", &[]);
    statuses_add_up(&summary);
    let (lost, relocalized) = (count(&summary, "lost"), count(&summary, "relocalized"));
    assert!(lost > 0 || relocalized > 0, "{}", summary["statuses"]);

    // the times: every episode and relocalization named, one of them at the kidnap
    let tracking = &summary["tracking"];
    let log_start = tracking["log_start_ns"].as_u64().unwrap();
    assert_eq!(
        log_start, 1_700_000_000_000_000_000,
        "simulate's first stamp"
    );
    let mut times = Vec::new();
    let episodes = tracking["lost_episodes"].as_array().unwrap();
    assert_eq!(
        tracking["lost_episodes_total"].as_u64(),
        Some(episodes.len() as u64)
    );
    for e in episodes {
        let at = check_moment(&e["lost"], log_start);
        times.push(at);
        if e["regained"].is_object() {
            let back = check_moment(&e["regained"], log_start);
            assert!(back > at, "{e}");
            assert!((e["duration_s"].as_f64().unwrap() - (back - at)).abs() < 1e-6);
            assert!(["relocalized", "corrected"].contains(&e["regained_by"].as_str().unwrap()));
            assert!(e["scans"].as_u64().unwrap() >= 1);
        }
    }
    let relocalizations = tracking["relocalizations"].as_array().unwrap();
    assert_eq!(relocalizations.len() as u64, relocalized.min(20));
    times.extend(relocalizations.iter().map(|m| check_moment(m, log_start)));
    assert!(
        !times.is_empty(),
        "no episode and no relocalization: {tracking}"
    );
    let kidnap_s = KIDNAP_AT as f64 * 0.1;
    assert!(
        times
            .iter()
            .any(|&t| (kidnap_s..kidnap_s + 10.0).contains(&t)),
        "nothing named in the 10 s after the kidnap at {kidnap_s} s: {times:?}"
    );
    if lost > 0 {
        assert!(!episodes.is_empty(), "{tracking}");
        assert!(stderr.contains("  track lost at "), "{stderr}");
    }
    assert!(
        stderr.contains(&format!(" {lost} lost")) || lost == 0,
        "{stderr}"
    );
    // the offsets the robust method estimated, per diameter class of the simulated map
    let offsets = &summary["cylinder_offsets"];
    assert_eq!(offsets["mode"], "auto");
    let classes = offsets["classes"].as_array().unwrap();
    assert!(!classes.is_empty());
    for c in classes {
        let (d, o) = (
            c["diameter_m"].as_f64().unwrap(),
            c["offset_m"].as_f64().unwrap(),
        );
        assert!(o > 0.0 && o < d, "{c}");
    }
    assert!(stderr.contains("  cylinder offset (auto): "), "{stderr}");
    // the odometry's distance scale it learnt: the simulator's odometry is unbiased
    let scale = summary["odometry_scale"].as_f64().unwrap();
    assert!((scale - 1.0).abs() < 0.02, "{scale}");
    assert!(
        stderr.contains(&format!("  odometry distance scale (learnt): {scale:.4}\n")),
        "{stderr}"
    );

    // /posefix/alignment: a status per scan, the counts as the summary has them
    let alignments: Vec<Alignment> =
        mcap_out::decode_topic::<Alignment>(&mcap_out::read_bytes(&out), "/posefix/alignment")
            .into_iter()
            .map(|(_, a)| a)
            .collect();
    assert_eq!(alignments.len(), 600);
    for (st, code) in [
        ("lost", Alignment::STATUS_LOST),
        ("relocalized", Alignment::STATUS_RELOCALIZED),
        ("predicted", Alignment::STATUS_PREDICTED),
    ] {
        let n = alignments.iter().filter(|a| a.status == code).count() as u64;
        assert_eq!(n, count(&summary, st), "{st}");
    }
    for a in &alignments {
        assert_eq!(a.inliers, a.pairs, "{a:?}");
        assert!(a.inliers + a.outliers <= a.detections, "{a:?}");
        // a pose written while lost is never called corrected
        if a.status == Alignment::STATUS_LOST {
            assert!(!a.has_transform, "{a:?}");
        }
    }

    // eval sees the statuses
    let o = posefix_exits(&["eval", s(&out), "--json"], &[0]);
    let e: Value = serde_json::from_str(&o.stdout).unwrap();
    for st in ["lost", "relocalized", "predicted"] {
        assert_eq!(e["scans"][st].as_u64(), Some(count(&summary, st)), "{st}");
    }
    let text = posefix_exits(&["eval", s(&out)], &[0]).stdout;
    if lost > 0 {
        assert!(text.contains(&format!(", {lost} lost")), "{text}");
    }

    // the plot marks the lost stretches and the relocalizations, with their legend entries
    let svg_path = dir.join("robust.svg");
    posefix_exits(&["plot", s(&out), "-o", s(&svg_path)], &[0]);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    if lost > 0 {
        assert!(svg.contains("class=\"lost-span\""), "no lost span");
        assert!(svg.contains("class=\"corrected-lost\""), "no lost path");
        assert!(svg.contains(">lost (dead reckoning)<") && svg.contains(">lost<"));
    }
    if relocalized > 0 {
        assert!(
            svg.contains("class=\"relocalized\""),
            "no relocalization marker"
        );
        assert!(svg.contains("class=\"relocalized-time\""));
        assert!(svg.contains(">relocalized<"));
    }
}

#[test]
fn every_family_reads_back_the_statuses_and_counts_it_wrote() {
    let dir = scratch("honest", "families");
    for family in ["ros2", "foxglove-json", "foxglove-protobuf"] {
        let log = kidnapped_log(&dir, family);
        let (out, summary, _) = run(&dir, &log, family, &["-q"]);
        statuses_add_up(&summary);
        // through the library's readback, as eval and plot read it
        let read = read_run(&out, "/posefix/pose", "/ground_truth").unwrap();
        assert_eq!(read.alignments.len(), 600, "{family}");
        for (st, status) in [
            ("corrected", Status::Corrected),
            ("predicted", Status::Predicted),
            ("lost", Status::Lost),
            ("relocalized", Status::Relocalized),
        ] {
            let n = read
                .alignments
                .iter()
                .filter(|a| a.status == Some(status))
                .count() as u64;
            assert_eq!(n, count(&summary, st), "{family}: {st}");
        }
        assert!(count(&summary, "lost") + count(&summary, "relocalized") > 0);
        for a in &read.alignments {
            assert_eq!(a.inliers, a.pairs, "{family}: {a:?}");
            assert!(a.inliers + a.outliers <= a.detections, "{family}: {a:?}");
        }
    }
}

#[test]
fn the_lecture_keeps_its_statuses_and_its_summary_gains_only_their_counts() {
    let dir = scratch("honest", "lecture");
    let log = kidnapped_log(&dir, "ros2");
    let (out, summary, stderr) = run(&dir, &log, "lecture", &["--method", "lecture"]);
    statuses_add_up(&summary);
    for st in ["predicted", "lost", "relocalized"] {
        assert_eq!(count(&summary, st), 0, "{st}");
    }
    for key in ["tracking", "cylinder_offsets", "odometry_scale"] {
        assert!(summary.get(key).is_none(), "{key} in {summary}");
    }
    assert!(stderr.contains("  status: "), "{stderr}");
    assert!(
        !stderr.contains("lost") && !stderr.contains("offset"),
        "{stderr}"
    );
    let alignments =
        mcap_out::decode_topic::<Alignment>(&mcap_out::read_bytes(&out), "/posefix/alignment");
    assert_eq!(alignments.len(), 600);
    for (_, a) in &alignments {
        assert!(a.status <= Alignment::STATUS_DEGENERATE, "{a:?}");
        assert_eq!((a.inliers, a.outliers), (a.pairs, 0), "{a:?}");
    }
    let svg_path = dir.join("lecture.svg");
    posefix_exits(&["plot", s(&out), "-o", s(&svg_path)], &[0]);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(!svg.contains("lost") && !svg.contains("relocalized"));
}
