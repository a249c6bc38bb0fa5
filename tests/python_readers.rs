//! posefix output read by independent readers: Python's `mcap` and `mcap-ros2-support`, which
//! decode every ROS 2 message from the schema text in the file (as Foxglove and ros2 bag do).
//! `.ci/run` installs them and sets POSEFIX_REQUIRE_PYTHON=1; elsewhere the test skips when they
//! are missing.

mod support;

use support::synth;

use posefix::codec::ros2::{Alignment, Message, PoseWithCovarianceStamped};
use std::path::PathBuf;
use std::process::Command;

fn python_readers_available() -> bool {
    support::python_imports(
        "mcap, mcap_ros2.decoder",
        "POSEFIX_REQUIRE_PYTHON",
        "pip install mcap mcap-ros2-support",
    )
}

#[test]
fn python_mcap_ros2_decodes_every_new_message_as_posefix_wrote_it() {
    if !python_readers_available() {
        return;
    }
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("python-readers");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 12);
    let o = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args([
            "run",
            input.to_str().unwrap(),
            "-o",
            output.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_ros2.py");
    let j = support::python_json(&[script, output.to_str().unwrap()]);

    let s = &j["summary"];
    assert_eq!(s["profile"], "ros2");
    assert_eq!(s["chunk_compression"], serde_json::json!(["zstd"]));
    assert_eq!(s["schema_encodings"], serde_json::json!(["ros2msg"]));
    assert_eq!(s["attachments"], serde_json::json!(["landmarks.json"]));
    for (topic, has_qos) in s["qos"].as_object().unwrap() {
        assert_eq!(has_qos, true, "{topic} lacks offered_qos_profiles");
    }
    // input: 12 scans, 12 joint states, 12 truth points; output adds pose, tf, alignment,
    // detections and odometry per scan, a path segment from the second scan on, and the
    // landmark map once
    assert_eq!(s["message_count"], 36 + 5 * 12 + 11 + 1);
    for topic in [
        "/scan",
        "/joint_states",
        "/ground_truth",
        "/posefix/pose",
        "/tf",
        "/posefix/alignment",
        "/posefix/detections",
        "/posefix/odometry",
    ] {
        assert_eq!(j["topics"][topic], 12, "{topic}");
    }
    assert_eq!(j["topics"]["/posefix/path"], 11);

    // the same values posefix's own decoder reads
    let bytes = std::fs::read(&output).unwrap();
    let mut poses = Vec::new();
    let mut alignments = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/posefix/pose" => poses.push(PoseWithCovarianceStamped::decode(&m.data).unwrap()),
            "/posefix/alignment" => alignments.push(Alignment::decode(&m.data).unwrap()),
            _ => {}
        }
    }
    for (ours, theirs) in poses.iter().zip(j["pose"].as_array().unwrap()) {
        assert_eq!(theirs["frame"], "map");
        assert_eq!(theirs["x"].as_f64().unwrap(), ours.pose.pose.position.x);
        assert_eq!(theirs["y"].as_f64().unwrap(), ours.pose.pose.position.y);
        assert_eq!(theirs["qz"].as_f64().unwrap(), ours.pose.pose.orientation.z);
        let cov: Vec<f64> = theirs["cov"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(cov, ours.pose.covariance.to_vec());
    }
    for (ours, theirs) in alignments.iter().zip(j["alignment"].as_array().unwrap()) {
        assert_eq!(theirs["pairs"], ours.pairs);
        assert_eq!(theirs["detections"], ours.detections);
        assert_eq!(theirs["has_transform"], ours.has_transform);
        assert_eq!(theirs["tx"].as_f64().unwrap(), ours.tx);
        assert_eq!(theirs["residual_rms"].as_f64().unwrap(), ours.residual_rms);
        assert_eq!(theirs["status"], ours.status);
        assert_eq!(theirs["inliers"], ours.inliers);
        assert_eq!(theirs["outliers"], ours.outliers);
        assert_eq!(theirs["landmarks"], serde_json::json!(ours.landmarks));
        assert_eq!(ours.landmarks.len(), ours.detections as usize);
    }
    assert_eq!(j["tf"][0]["parent"], "map");
    assert_eq!(j["tf"][0]["child"], "odom");
}
