//! The robust method on hard logs that posefix did not make: a world, a robot and a writer of
//! their own (`tests/python/write_hard.py`: a 16 × 11 m hall with pillars, 14 landmarks 0.16 m
//! across, a 270° scanner of 811 beams with NaN dropouts and +inf for no return, people as
//! pairs of legs, numpy for the beams and `mcap-ros2-support` for the log), scored by
//! `tests/python/score.py` with the mcap readers against the log's ground truth: the share of
//! scans off by more than 50 mm (a scan without a pose counts as off), the median error, and
//! how long a kidnapped robot takes to be back within 50 mm.
//!
//! One case changes the scanner to a coarse one (360 beams over 360°, as a TurtleBot's).
//!
//! Each case holds the goal for the robust method, and the lecture's method fails the
//! cases that need more than it has (so the log is hard). `.ci/run` sets POSEFIX_REQUIRE_PYTHON=1;
//! elsewhere the tests skip when numpy or the writer is missing.

mod support;

use std::path::{Path, PathBuf};
use support::{posefix_ok, python_json, python_ok, s};

fn python_available() -> bool {
    support::python_imports(
        "numpy, mcap_ros2.writer, mcap_ros2.decoder",
        "POSEFIX_REQUIRE_PYTHON",
        "pip install numpy mcap-ros2-support",
    )
}

/// Writes `dir/NAME.mcap` with write_hard.py's flags.
fn write_hard(dir: &Path, name: &str, flags: &[&str]) -> PathBuf {
    let path = dir.join(format!("{name}.mcap"));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/write_hard.py");
    let mut args = vec![script, s(&path)];
    args.extend_from_slice(flags);
    python_ok(&args);
    path
}

/// The people and clutter: four people walking through, fifteen cylinders not in the map.
const CROWD: [&str; 4] = ["--people", "4", "--clutter", "15"];

/// What score.py says of `posefix run INPUT --method METHOD`'s output.
struct Score {
    share_over_50mm: f64,
    median: f64,
    recovered_after_s: Option<f64>,
}

fn score(input: &Path, method: &str, kidnap_time: Option<f64>) -> Score {
    let output = input.with_extension(format!("{method}.mcap"));
    posefix_ok(&["run", s(input), "-o", s(&output), "-q", "--method", method]);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/score.py");
    let time = kidnap_time.map(|t| t.to_string());
    let mut args = vec![script, s(&output)];
    if let Some(t) = &time {
        args.extend(["--kidnap-time", t]);
    }
    let v = python_json(&args);
    eprintln!("{} --method {method}: {v}", input.display());
    Score {
        share_over_50mm: v["share_over_50mm"].as_f64().unwrap(),
        median: v["median"].as_f64().unwrap_or(f64::INFINITY),
        recovered_after_s: v["recovered_after_s"].as_f64(),
    }
}

/// The robust method's goal on one case: at most `share` of the scans off by more than 50 mm,
/// the median error at most 10 mm.
fn holds(input: &Path, share: f64, kidnap_time: Option<f64>) -> Score {
    let robust = score(input, "robust", kidnap_time);
    assert!(
        robust.share_over_50mm <= share,
        "{}: {:.2} % of the scans off by more than 50 mm (goal {:.2} %)",
        input.display(),
        100.0 * robust.share_over_50mm,
        100.0 * share
    );
    assert!(robust.median <= 0.010, "median {} m", robust.median);
    robust
}

#[test]
fn people_walking_by_and_clutter_not_in_the_map() {
    if !python_available() {
        return;
    }
    let dir = support::scratch("hard-logs", "people-clutter");
    let people = write_hard(&dir, "people", &["--people", "4"]);
    holds(&people, 0.005, None);
    let clutter = write_hard(&dir, "clutter", &["--clutter", "15"]);
    holds(&clutter, 0.002, None);
}

#[test]
fn odometry_heading_jumps_and_wheel_slips() {
    if !python_available() {
        return;
    }
    let dir = support::scratch("hard-logs", "jumps-slips");
    let jumps = write_hard(&dir, "jumps", &["--heading-jumps", "0.05"]);
    holds(&jumps, 0.01, None);
    // the lecture's fixed pairing radius loses the robot after the first jump
    assert!(score(&jumps, "lecture", None).share_over_50mm > 0.2);
    let slips = write_hard(&dir, "slips", &["--slips", "0.05"]);
    holds(&slips, 0.01, None);
}

#[test]
fn a_kidnapped_robot_is_found_again_within_three_seconds() {
    if !python_available() {
        return;
    }
    let dir = support::scratch("hard-logs", "kidnap");
    // carried a third of a lap at scan 600, 60 s into the log
    let kidnap = write_hard(&dir, "kidnap", &["--kidnap-at", "600"]);
    let robust = holds(&kidnap, 0.01, Some(60.0));
    let after = robust.recovered_after_s.expect("found again");
    assert!(after <= 3.0, "found again after {after} s");
    let lecture = score(&kidnap, "lecture", Some(60.0));
    assert!(lecture.recovered_after_s.is_none() && lecture.share_over_50mm > 0.4);
}

#[test]
fn everything_at_once() {
    if !python_available() {
        return;
    }
    let dir = support::scratch("hard-logs", "all");
    let rest = [
        "--scans",
        "2400",
        "--heading-jumps",
        "0.05",
        "--slips",
        "0.05",
        "--kidnap-at",
        "1200",
    ];
    let all = write_hard(&dir, "all", &[&CROWD[..], &rest].concat());
    let robust = holds(&all, 0.02, Some(120.0));
    assert!(robust.recovered_after_s.is_some_and(|t| t <= 3.0));
    assert!(score(&all, "lecture", Some(120.0)).share_over_50mm > 0.5);
}

#[test]
fn a_coarse_scanner_of_one_degree_a_beam() {
    if !python_available() {
        return;
    }
    // a TurtleBot's LDS: 360 beams over the full circle. A 0.16 m landmark is two beams from
    // 4.6 m on, which the lecture's rule never detects (8 % of the scans were off by more than
    // 50 mm among people and clutter before the robust detector counted the edge beams)
    let dir = support::scratch("hard-logs", "coarse");
    let scanner = ["--fov-deg", "360", "--beams", "360"];
    let crowd = write_hard(&dir, "crowd", &[&scanner[..], &CROWD].concat());
    holds(&crowd, 0.005, None);
    let jumps_kidnap = ["--heading-jumps", "0.05", "--kidnap-at", "600"];
    let hard = write_hard(
        &dir,
        "hard",
        &[&scanner[..], &CROWD, &jumps_kidnap].concat(),
    );
    let robust = holds(&hard, 0.02, Some(60.0));
    assert!(robust.recovered_after_s.is_some_and(|t| t <= 3.0));
}
