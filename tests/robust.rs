//! The robust method end to end, through the binary, on a hard case the unit tests of
//! `core::robust` do not make: 18 s of a log lost to a damaged chunk (posefix skips it and goes
//! on). The log is a simulated drive copied with the mcap crate's writer without the messages
//! of those 18 s (what a skipped chunk leaves); the poses are scored against the log's own
//! ground truth. The robust method is back within 5 cm at most 2 s after the gap and stays
//! there; the lecture's, on the same log, is off for far longer: the case is hard.

mod support;

use posefix::io::readback::read_run;
use std::collections::HashMap;
use std::path::Path;
use support::{posefix_exits, s, scratch};

/// Copies `input` to `output` without the messages whose log time is in `[from, to)` seconds
/// after the first message.
fn without_window(input: &Path, output: &Path, from: f64, to: f64) -> usize {
    let bytes = std::fs::read(input).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let out = std::io::BufWriter::new(std::fs::File::create(output).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(out)
        .unwrap();
    let mut first = None;
    let mut dropped = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let t0 = *first.get_or_insert(m.log_time);
        let t = (m.log_time - t0) as f64 * 1e-9;
        if (from..to).contains(&t) {
            dropped += 1;
            continue;
        }
        w.write(&m).unwrap();
    }
    for a in &summary.attachment_indexes {
        w.attach(&mcap::read::attachment(&bytes, a).unwrap())
            .unwrap();
    }
    w.finish().unwrap();
    dropped
}

/// Per scan more than `after` seconds after the first truth: the position error of the written
/// pose against the truth at its stamp (metres; infinite where no pose was written for a scan
/// with truth).
fn errors_after(output: &Path, after: f64) -> Vec<f64> {
    let run = read_run(output, "/posefix/pose", "/ground_truth").unwrap();
    let after_stamp = run.truth[0].stamp + (after * 1e9) as u64;
    let poses: HashMap<u64, _> = run.poses.iter().map(|p| (p.stamp, p.pose)).collect();
    run.truth
        .iter()
        .filter(|t| t.stamp > after_stamp)
        .map(|t| match poses.get(&t.stamp) {
            Some(p) => (p.translation.vector - t.position.coords).norm(),
            None => f64::INFINITY,
        })
        .collect()
}

#[test]
fn eighteen_seconds_lost_to_a_damaged_chunk_do_not_lose_the_robot() {
    let dir = scratch("robust", "gap");
    let log = dir.join("drive.mcap");
    posefix_exits(
        &[
            "simulate",
            "--scans",
            "1200",
            "--beams",
            "660",
            "--fov",
            "4.18879",
            "-o",
            s(&log),
        ],
        &[0],
    );
    let gapped = dir.join("gapped.mcap");
    let dropped = without_window(&log, &gapped, 40.0, 58.0);
    assert!(dropped > 1000, "{dropped} messages dropped");
    let mut results = Vec::new();
    for method in ["robust", "lecture"] {
        let out = dir.join(format!("{method}.mcap"));
        posefix_exits(
            &["run", s(&gapped), "-o", s(&out), "-q", "--method", method],
            &[0, 3],
        );
        let e = errors_after(&out, 58.0);
        // the scans off by more than 5 cm, and the last of them
        let off: Vec<usize> = (0..e.len()).filter(|&i| e[i] > 0.05).collect();
        results.push((method, e.len(), off.len(), off.last().copied()));
    }
    let (_, n, _, robust_last_off) = results[0];
    let (_, _, lecture_off, _) = results[1];
    assert!(n > 500, "{n} scans after the gap");
    // back within 5 cm in at most 2 s (20 scans) after the gap, and for good
    assert!(
        robust_last_off.is_none_or(|i| i < 20),
        "robust: {results:?}"
    );
    assert!(
        lecture_off > n / 10,
        "the lecture's holds on too: {results:?}"
    );
}
