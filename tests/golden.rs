//! Golden files: `testdata/sample.mcap` (made by `posefix simulate`) and the decoded records of
//! the channels `posefix run` adds to it, as stable text next to it. `UPDATE_GOLDEN=1 cargo
//! test --test golden` rewrites them; otherwise any difference fails with the first lines that
//! differ.

use posefix::codec::ros2::{Alignment, Message, PoseWithCovarianceStamped, TfMessage};
use posefix::core::geometry::yaw_from_quaternion;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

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

fn posefix(args: &[&str]) -> std::process::Output {
    let o = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        matches!(o.status.code(), Some(0 | 3)),
        "posefix {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("golden-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The messages of a log as `(topic, log time, sequence, data)`, in file order.
fn messages(path: &Path) -> Vec<(String, u64, u32, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (
                m.channel.topic.clone(),
                m.log_time,
                m.sequence,
                m.data.into_owned(),
            )
        })
        .collect()
}

/// posefix's channels of an output as stable text: one line per message, metres and radians
/// to 6 decimals (micrometres), nanosecond times.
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
                    "status={} detections={} pairs={} scale={:.6} angle={:.6} tx={:.6} ty={:.6} residual={:.6}",
                    a.status,
                    a.detections,
                    a.pairs,
                    a.scale,
                    a.sin.atan2(a.cos),
                    a.tx,
                    a.ty,
                    a.residual_rms
                )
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
        if update() {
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
    posefix(&["run", &sample(), "-o", out.to_str().unwrap(), "-q"]);
    check_golden("sample.track.golden.txt", &golden_text(&out));
}

#[test]
fn estimate_mode_output_matches_its_golden() {
    let dir = scratch("estimate");
    let out = dir.join("out.mcap");
    posefix(&[
        "run",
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
    posefix(&["run", &sample(), "-o", out.to_str().unwrap(), "-q"]);
    let input = messages(Path::new(&sample()));
    let output: Vec<_> = messages(&out)
        .into_iter()
        .filter(|m| !m.0.starts_with("/posefix") && m.0 != "/tf")
        .collect();
    assert_eq!(input, output);
}
