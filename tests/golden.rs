//! Golden files: `testdata/sample.mcap` (made by `posefix simulate`) and the decoded records of
//! the channels `posefix run` adds to it, as stable text next to it. `UPDATE_GOLDEN=1 cargo
//! test --test golden` rewrites them; otherwise any difference fails with the first lines that
//! differ.

mod support;

use posefix::codec::ros2::{
    Alignment, Header, Marker, MarkerArray, Message, PoseStamped, PoseWithCovarianceStamped,
    TfMessage,
};
use posefix::core::geometry::yaw_from_quaternion;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use support::mcap_out;

/// How `testdata/sample.mcap` is made (also in testdata/README.md).
const SIMULATE: [&str; 4] = ["--scans", "300", "--seed", "7"];

fn testdata(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("testdata")
        .join(name)
}

fn update() -> bool {
    std::env::var_os("UPDATE_GOLDEN").is_some_and(|v| v == "1")
}

/// Runs the binary; it must finish, with or without warnings.
fn posefix(args: &[&str]) {
    support::posefix_exits(args, &[0, 3]);
}

fn scratch(name: &str) -> PathBuf {
    support::scratch("golden", name)
}

/// The messages of a log as `(topic, log time, sequence, data)`, in file order.
fn messages(path: &Path) -> Vec<(String, u64, u32, Vec<u8>)> {
    mcap_out::messages(&mcap_out::read_bytes(path))
        .into_iter()
        .map(|m| (m.topic, m.log_time, m.sequence, m.data))
        .collect()
}

/// The topics posefix writes, each in the goldens (`every_channel_posefix_writes_is_in_the_goldens`).
const POSEFIX_TOPICS: [&str; 7] = [
    "/posefix/pose",
    "/tf",
    "/posefix/alignment",
    "/posefix/landmarks",
    "/posefix/detections",
    "/posefix/path",
    "/posefix/odometry",
];

fn stamp(h: &Header) -> String {
    format!("{}.{:09}", h.stamp.sec, h.stamp.nanosec)
}

/// One marker as stable text: every field of `visualization_msgs/msg/Marker`, metres and
/// radians to 6 decimals, colours to 3.
fn marker_text(m: &Marker) -> String {
    let p = &m.pose;
    let q = p.orientation;
    let xyz = |x: f64, y: f64, z: f64| format!("({x:.6},{y:.6},{z:.6})");
    let rgba = |c: &posefix::codec::ros2::ColorRgba| {
        format!("({:.3},{:.3},{:.3},{:.3})", c.r, c.g, c.b, c.a)
    };
    let points: Vec<String> = m.points.iter().map(|p| xyz(p.x, p.y, p.z)).collect();
    let colors: Vec<String> = m.colors.iter().map(rgba).collect();
    format!(
        "{}/{} type={} action={} stamp={} frame={} pos={} yaw={:.6} scale={} color={} lifetime={}.{:09} locked={} points={} colors={} text={:?} mesh={:?}/{}",
        m.ns,
        m.id,
        m.r#type,
        m.action,
        stamp(&m.header),
        m.header.frame_id,
        xyz(p.position.x, p.position.y, p.position.z),
        yaw_from_quaternion(q.x, q.y, q.z, q.w),
        xyz(m.scale.x, m.scale.y, m.scale.z),
        rgba(&m.color),
        m.lifetime.sec,
        m.lifetime.nanosec,
        m.frame_locked,
        points.join(";"),
        colors.join(";"),
        m.text,
        m.mesh_resource,
        m.mesh_use_embedded_materials
    )
}

/// posefix's channels of an output as stable text: one line per message (per marker of a
/// MarkerArray), metres and radians to 6 decimals (micrometres), nanosecond times.
fn golden_text(output: &Path) -> String {
    let mut s = String::new();
    for (topic, log_time, seq, data) in messages(output) {
        let line = match topic.as_str() {
            "/posefix/pose" => {
                let p = PoseWithCovarianceStamped::decode(&data).unwrap();
                let q = p.pose.pose.orientation;
                let c = p.pose.covariance;
                format!(
                    "stamp={}.{:09} frame={} x={:.6} y={:.6} yaw={:.6} cov_xx={:.3e} cov_yy={:.3e} cov_yawyaw={:.3e}",
                    p.header.stamp.sec,
                    p.header.stamp.nanosec,
                    p.header.frame_id,
                    p.pose.pose.position.x,
                    p.pose.pose.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w),
                    c[0],
                    c[7],
                    c[35]
                )
            }
            "/posefix/odometry" => {
                let p = PoseStamped::decode(&data).unwrap();
                let q = p.pose.orientation;
                format!(
                    "stamp={}.{:09} frame={} x={:.6} y={:.6} yaw={:.6}",
                    p.header.stamp.sec,
                    p.header.stamp.nanosec,
                    p.header.frame_id,
                    p.pose.position.x,
                    p.pose.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w),
                )
            }
            "/tf" => {
                let t = TfMessage::decode(&data).unwrap();
                let t = &t.transforms[0];
                let r = t.transform.rotation;
                format!(
                    "{}->{} x={:.6} y={:.6} yaw={:.6}",
                    t.header.frame_id,
                    t.child_frame_id,
                    t.transform.translation.x,
                    t.transform.translation.y,
                    yaw_from_quaternion(r.x, r.y, r.z, r.w)
                )
            }
            "/posefix/alignment" => {
                let a = Alignment::decode(&data).unwrap();
                format!(
                    "status={} detections={} pairs={} scale={:.6} angle={:.6} tx={:.6} ty={:.6} residual={:.6} inliers={} outliers={} landmarks=[{}]",
                    a.status,
                    a.detections,
                    a.pairs,
                    a.scale,
                    a.sin.atan2(a.cos),
                    a.tx,
                    a.ty,
                    a.residual_rms,
                    a.inliers,
                    a.outliers,
                    a.landmarks
                        .iter()
                        .map(i32::to_string)
                        .collect::<Vec<_>>()
                        .join(",")
                )
            }
            "/posefix/landmarks" | "/posefix/detections" | "/posefix/path" => {
                // a line per marker of the array (the landmark map has two per landmark)
                let a = MarkerArray::decode(&data).unwrap();
                let n = a.markers.len();
                if n == 0 {
                    let _ = writeln!(s, "{topic} log_time={log_time} seq={seq} markers=0");
                }
                for (i, m) in a.markers.iter().enumerate() {
                    let _ = writeln!(
                        s,
                        "{topic} log_time={log_time} seq={seq} marker={}/{n} {}",
                        i + 1,
                        marker_text(m)
                    );
                }
                continue;
            }
            _ => continue,
        };
        let _ = writeln!(s, "{topic} log_time={log_time} seq={seq} {line}");
    }
    s
}

fn check_golden(name: &str, actual: &str) {
    let path = testdata(name);
    if update() {
        std::fs::write(&path, actual).unwrap();
        eprintln!("rewrote {}", path.display());
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (make it with UPDATE_GOLDEN=1 cargo test --test golden)",
            path.display()
        )
    });
    if expected != actual {
        let diff: Vec<String> = expected
            .lines()
            .zip(actual.lines())
            .enumerate()
            .filter(|(_, (e, a))| e != a)
            .take(5)
            .map(|(i, (e, a))| format!("line {}:\n  expected {e}\n  found    {a}", i + 1))
            .collect();
        panic!(
            "{} differs ({} vs {} lines); rerun with UPDATE_GOLDEN=1 if the change is intended\n{}",
            path.display(),
            expected.lines().count(),
            actual.lines().count(),
            diff.join("\n")
        );
    }
}

/// Makes the sample log afresh (once per test run).
fn fresh_sample() -> &'static Path {
    static FRESH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    FRESH.get_or_init(|| {
        let fresh = scratch("sample").join("sample.mcap");
        let mut args = vec!["simulate", "-o", fresh.to_str().unwrap()];
        args.extend(SIMULATE);
        posefix(&args);
        // rewritten only when its records differ: the same records compressed by another
        // zstd build are not a change worth a new binary in the repository
        if update() && messages(&fresh) != messages(&testdata("sample.mcap")) {
            std::fs::copy(&fresh, testdata("sample.mcap")).unwrap();
        }
        fresh
    })
}

/// The committed sample log (rewritten first with UPDATE_GOLDEN=1).
fn sample() -> String {
    fresh_sample();
    testdata("sample.mcap").to_str().unwrap().to_owned()
}

#[test]
fn the_sample_log_is_what_simulate_makes() {
    // same records (the bytes may legitimately change with a compressor version)
    assert_eq!(
        messages(fresh_sample()),
        messages(&testdata("sample.mcap")),
        "testdata/sample.mcap is stale: UPDATE_GOLDEN=1"
    );
}

#[test]
fn track_mode_output_matches_its_golden() {
    let dir = scratch("track");
    let out = dir.join("out.mcap");
    posefix(&[
        "run",
        "--method",
        "lecture",
        &sample(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    check_golden("sample.track.golden.txt", &golden_text(&out));
}

/// The robust method (the default), smoothing included: a change of its poses, statuses or
/// covariances shows in the diff of this golden.
#[test]
fn robust_output_matches_its_golden() {
    let dir = scratch("robust");
    let out = dir.join("out.mcap");
    posefix(&["run", &sample(), "-o", out.to_str().unwrap(), "-q"]);
    check_golden("sample.robust.golden.txt", &golden_text(&out));
}

#[test]
fn estimate_mode_output_matches_its_golden() {
    let dir = scratch("estimate");
    let out = dir.join("out.mcap");
    posefix(&[
        "run",
        "--method",
        "lecture",
        &sample(),
        "-o",
        out.to_str().unwrap(),
        "--mode",
        "estimate",
        "-q",
    ]);
    check_golden("sample.estimate.golden.txt", &golden_text(&out));
}

#[test]
fn every_input_message_is_in_the_output_unchanged() {
    let dir = scratch("copy");
    let out = dir.join("out.mcap");
    posefix(&[
        "run",
        "--method",
        "lecture",
        &sample(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    let input = messages(Path::new(&sample()));
    let output: Vec<_> = messages(&out)
        .into_iter()
        .filter(|m| !m.0.starts_with("/posefix") && m.0 != "/tf")
        .collect();
    assert_eq!(input, output);
}

/// The goldens hold a line for every channel posefix writes, and only for those: a channel
/// added to the output without its golden, or one that stops being written, fails here.
#[test]
fn every_channel_posefix_writes_is_in_the_goldens() {
    let dir = scratch("channels");
    let out = dir.join("out.mcap");
    posefix(&[
        "run",
        "--method",
        "lecture",
        &sample(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    let input: std::collections::BTreeSet<String> = messages(Path::new(&sample()))
        .into_iter()
        .map(|m| m.0)
        .collect();
    let written: std::collections::BTreeSet<String> = messages(&out)
        .into_iter()
        .map(|m| m.0)
        .filter(|t| !input.contains(t))
        .collect();
    let expected: std::collections::BTreeSet<String> =
        POSEFIX_TOPICS.iter().map(|t| t.to_string()).collect();
    assert_eq!(written, expected, "the channels posefix writes");
    if update() {
        return; // the goldens are being rewritten by the other tests
    }
    for name in [
        "sample.track.golden.txt",
        "sample.estimate.golden.txt",
        "sample.robust.golden.txt",
    ] {
        let golden = std::fs::read_to_string(testdata(name)).unwrap();
        for topic in POSEFIX_TOPICS {
            assert!(
                golden.lines().any(|l| l.starts_with(&format!("{topic} "))),
                "{name} has no {topic} line"
            );
        }
    }
}
