//! posefix output opened by the Python `rosbags` library (0.11), as evo and many ROS 2 tools
//! open bags: every channel, `posefix_msgs/msg/Alignment` included, decodes from the message
//! definitions posefix embeds, to the values posefix wrote. `.ci/run` installs it and sets
//! POSEFIX_REQUIRE_ROSBAGS=1; elsewhere the test skips when it is missing.

mod support;

use posefix::codec::ros2::{Alignment, Message, PoseStamped};
use support::{posefix_ok, python_json, s, scratch};

fn rosbags_available() -> bool {
    support::python_imports(
        "rosbags.rosbag2, rosbags.typesys",
        "POSEFIX_REQUIRE_ROSBAGS",
        "pip install \"rosbags>=0.11,<0.12\"",
    )
}

#[test]
fn rosbags_decodes_every_channel_from_the_embedded_definitions() {
    if !rosbags_available() {
        return;
    }
    let dir = scratch("rosbags", "every-channel");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    posefix_ok(&["simulate", "--scans", "120", "--seed", "2", "-o", s(&input)]);
    posefix_ok(&["run", s(&input), "-o", s(&output), "-q"]);

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_rosbags.py");
    let j = python_json(&[script, s(&output)]);
    assert!(
        j["rosbags"].as_str().unwrap().starts_with("0.11."),
        "rosbags {}",
        j["rosbags"]
    );

    // every channel of the file, each message decoded, as many as the file holds
    let bytes = std::fs::read(&output).unwrap();
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    let mut alignments = Vec::new();
    let mut odometry = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        match m.channel.topic.as_str() {
            "/posefix/alignment" => alignments.push(Alignment::decode(&m.data).unwrap()),
            "/posefix/odometry" => odometry.push(PoseStamped::decode(&m.data).unwrap()),
            _ => {}
        }
    }
    let topics = j["topics"].as_object().unwrap();
    assert_eq!(
        topics.keys().cloned().collect::<Vec<_>>(),
        counts.keys().cloned().collect::<Vec<_>>()
    );
    for (topic, &n) in &counts {
        let t = &topics[topic];
        assert_eq!(t["count"], n, "{topic}: the count rosbags reads");
        assert_eq!(t["decoded"], n, "{topic}: messages rosbags decoded");
    }
    assert_eq!(
        topics["/posefix/alignment"]["type"],
        "posefix_msgs/msg/Alignment"
    );
    assert_eq!(
        topics["/posefix/odometry"]["type"],
        "geometry_msgs/msg/PoseStamped"
    );

    // the same values posefix wrote
    let theirs = j["alignment"].as_array().unwrap();
    assert_eq!(theirs.len(), alignments.len());
    for (ours, theirs) in alignments.iter().zip(theirs) {
        let stamp = ours.header.stamp.sec as u64 * 1_000_000_000 + ours.header.stamp.nanosec as u64;
        assert_eq!(theirs["stamp"], stamp);
        assert_eq!(theirs["frame"], "map");
        assert_eq!(theirs["status"], ours.status);
        assert_eq!(theirs["detections"], ours.detections);
        assert_eq!(theirs["pairs"], ours.pairs);
        assert_eq!(theirs["has_transform"], ours.has_transform);
        for (key, v) in [
            ("scale", ours.scale),
            ("cos", ours.cos),
            ("sin", ours.sin),
            ("tx", ours.tx),
            ("ty", ours.ty),
            ("residual_rms", ours.residual_rms),
        ] {
            assert_eq!(theirs[key].as_f64().unwrap(), v, "{key}");
        }
        assert_eq!(theirs["inliers"], ours.inliers);
        assert_eq!(theirs["outliers"], ours.outliers);
        assert_eq!(theirs["landmarks"], serde_json::json!(ours.landmarks));
        // the constants of the .msg, from the embedded definition
        assert_eq!(theirs["STATUS_RELOCALIZED"], 5);
    }
    // the landmarks of the alignment, as rosbags decodes them: one per detection of the scan's
    // /posefix/detections, -1 exactly for the red (unpaired) ones, and each paired detection
    // within the robust method's largest gate of its landmark (the /posefix/landmarks cylinder
    // of that marker id), where the corrected pose placed it
    let gate = posefix::core::robust::RobustParams::default().max_gate;
    let cylinders: std::collections::HashMap<i64, (f64, f64)> = j["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            let f = |k: &str| l[k].as_f64().unwrap();
            (l["id"].as_i64().unwrap(), (f("x"), f("y")))
        })
        .collect();
    assert!(!cylinders.is_empty(), "the map's cylinders");
    let detections: std::collections::HashMap<u64, &serde_json::Value> = j["detections"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| (d["stamp"].as_u64().unwrap(), d))
        .collect();
    let (mut paired, mut far) = (0, 0.0f64);
    for a in j["alignment"].as_array().unwrap() {
        let landmarks = a["landmarks"].as_array().unwrap();
        assert_eq!(
            landmarks.len() as u64,
            a["detections"].as_u64().unwrap(),
            "{a}"
        );
        assert_eq!(
            landmarks
                .iter()
                .filter(|l| l.as_i64().unwrap() >= 0)
                .count() as u64,
            a["pairs"].as_u64().unwrap(),
            "{a}"
        );
        let Some(d) = detections.get(&a["stamp"].as_u64().unwrap()) else {
            assert!(landmarks.is_empty(), "a scan without detections: {a}");
            continue;
        };
        let points = d["points"].as_array().unwrap();
        assert_eq!(points.len(), landmarks.len(), "{a}");
        for ((l, p), green) in landmarks
            .iter()
            .zip(points)
            .zip(d["green"].as_array().unwrap())
        {
            let l = l.as_i64().unwrap();
            assert_eq!(
                l >= 0,
                green.as_bool().unwrap(),
                "paired exactly when green: {a}"
            );
            if l < 0 {
                continue;
            }
            let (x, y) = cylinders[&l];
            let dist = (p[0].as_f64().unwrap() - x).hypot(p[1].as_f64().unwrap() - y);
            assert!(
                dist < gate,
                "detection {p} paired with landmark {l} at {dist} m: {a}"
            );
            paired += 1;
            far = far.max(dist);
        }
    }
    assert!(paired > 0, "pairs to check");
    eprintln!("{paired} pairs, the farthest {far:.3} m from its landmark");
    let theirs = j["odometry"].as_array().unwrap();
    assert_eq!(theirs.len(), odometry.len());
    for (ours, theirs) in odometry.iter().zip(theirs) {
        assert_eq!(theirs["frame"], "map");
        assert_eq!(theirs["x"].as_f64().unwrap(), ours.pose.position.x);
        assert_eq!(theirs["y"].as_f64().unwrap(), ours.pose.position.y);
    }
}
