//! `posefix run --bag`: the output as a rosbag2 bag folder (`NAME/NAME_0.mcap` and
//! `NAME/metadata.yaml`), opened by its folder with `rosbags` (which reads metadata.yaml, as
//! Humble's `ros2 bag play` does): the counts, types, times and QoS it reads agree with the
//! MCAP's own summary, and every message decodes. Also the folder's rules: replaced when it is a
//! bag, refused when a file, no temporary left behind, Foxglove logs refused, batches of bags
//! resumed. The rosbags test skips without rosbags (CI sets POSEFIX_REQUIRE_ROSBAGS=1).

mod support;

use std::collections::BTreeMap;
use support::{listing, posefix_exits, posefix_ok, python_json, s, scratch};

fn rosbags_available() -> bool {
    support::python_imports(
        "rosbags.rosbag2, rosbags.typesys, ruamel.yaml",
        "POSEFIX_REQUIRE_ROSBAGS",
        "pip install \"rosbags>=0.11,<0.12\"",
    )
}

#[test]
fn rosbags_opens_the_folder_and_agrees_with_the_mcap() {
    if !rosbags_available() {
        return;
    }
    let dir = scratch("bag", "rosbags");
    let (input, bag) = (dir.join("in.mcap"), dir.join("out_bag"));
    posefix_ok(&["simulate", "--scans", "80", "--seed", "3", "-o", s(&input)]);
    posefix_ok(&["run", s(&input), "-o", s(&bag), "--bag", "-q"]);
    assert_eq!(listing(&bag), ["metadata.yaml", "out_bag_0.mcap"]);
    assert_eq!(listing(&dir), ["in.mcap", "out_bag"], "no temporary left");

    // the MCAP's own summary
    let bytes = std::fs::read(bag.join("out_bag_0.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    let mut counts = BTreeMap::<String, (u64, String)>::new();
    for (id, c) in &summary.channels {
        let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        counts.insert(
            c.topic.clone(),
            (n, c.schema.as_ref().unwrap().name.clone()),
        );
    }
    assert!(counts.contains_key("/posefix/alignment"));

    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/read_bag_folder.py"
    );
    let j = python_json(&[script, s(&bag)]);

    // what rosbags' reader says, from metadata.yaml
    assert_eq!(j["message_count"], stats.message_count);
    assert_eq!(j["start_time"], stats.message_start_time);
    // rosbags' end is one past the last message
    assert_eq!(j["end_time"], stats.message_end_time + 1);
    let topics = j["topics"].as_object().unwrap();
    assert_eq!(
        topics.keys().cloned().collect::<Vec<_>>(),
        counts.keys().cloned().collect::<Vec<_>>()
    );
    for (topic, (n, ty)) in &counts {
        let t = &topics[topic];
        assert_eq!(t["count"], *n, "{topic}: the count in metadata.yaml");
        assert_eq!(t["decoded"], *n, "{topic}: messages decoded");
        assert_eq!(t["type"], ty.as_str(), "{topic}");
        assert_eq!(t["serialization_format"], "cdr", "{topic}");
        assert_eq!(
            t["qos"].as_array().unwrap().len(),
            1,
            "{topic}: one QoS profile"
        );
        assert_eq!(t["qos"][0]["reliability"], "RELIABLE", "{topic}");
    }
    assert_eq!(
        topics["/tf_static"]["qos"][0]["durability"],
        "TRANSIENT_LOCAL"
    );
    assert_eq!(
        topics["/posefix/alignment"]["qos"][0]["durability"],
        "VOLATILE"
    );

    // metadata.yaml itself, as rosbag2 reads it
    let m = &j["metadata"]["rosbag2_bagfile_information"];
    assert_eq!(m["version"], 8);
    assert_eq!(m["storage_identifier"], "mcap");
    assert_eq!(
        m["relative_file_paths"],
        serde_json::json!(["out_bag_0.mcap"])
    );
    assert_eq!(m["message_count"], stats.message_count);
    let duration = stats.message_end_time - stats.message_start_time;
    assert_eq!(m["duration"]["nanoseconds"], duration);
    assert_eq!(
        m["starting_time"]["nanoseconds_since_epoch"],
        stats.message_start_time
    );
    let file = &m["files"][0];
    assert_eq!(file["path"], "out_bag_0.mcap");
    assert_eq!(file["message_count"], stats.message_count);
    assert_eq!(file["duration"]["nanoseconds"], duration);
    assert_eq!(m["compression_format"], "");
    assert_eq!(m["compression_mode"], "");
    assert_eq!(m["ros_distro"], "");
    let total: u64 = m["topics_with_message_count"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let q = &t["topic_metadata"]["qos_parsed"][0];
            // rosbag2's integer enums of versions up to 8: reliable, volatile or transient local
            assert_eq!(q["reliability"], 1);
            assert!(q["durability"] == 1 || q["durability"] == 2);
            assert_eq!(t["topic_metadata"]["type_description_hash"], "");
            t["message_count"].as_u64().unwrap()
        })
        .sum();
    assert_eq!(total, stats.message_count);
}

#[test]
fn the_folder_is_replaced_only_when_a_bag_and_foxglove_logs_are_refused() {
    let dir = scratch("bag", "rules");
    let input = dir.join("in.mcap");
    posefix_ok(&["simulate", "--scans", "20", "-o", s(&input)]);
    let bag = dir.join("b");
    posefix_ok(&["run", s(&input), "-o", s(&bag), "--bag", "-q"]);
    let first = std::fs::read(bag.join("metadata.yaml")).unwrap();
    // an existing bag folder is replaced, by a complete one
    std::fs::write(bag.join("old_0.mcap"), b"stale").unwrap();
    posefix_ok(&["run", s(&input), "-o", s(&bag), "--bag", "-q"]);
    assert_eq!(listing(&bag), ["b_0.mcap", "metadata.yaml"]);
    assert_eq!(std::fs::read(bag.join("metadata.yaml")).unwrap(), first);
    let summary = dir.join("b.json");
    posefix_ok(&[
        "run",
        s(&input),
        "-o",
        s(&bag),
        "--bag",
        "-q",
        "--summary",
        s(&summary),
    ]);
    let j = support::json_file(&summary);
    assert_eq!(j["output"], s(&bag), "the summary names the folder");
    posefix_ok(&["verify", s(&bag.join("b_0.mcap")), "--summary", s(&summary)]);

    // a file is not a folder
    let file = dir.join("f");
    std::fs::write(&file, b"mine").unwrap();
    let o = posefix_exits(&["run", s(&input), "-o", s(&file), "--bag", "-q"], &[1]);
    assert!(o.stderr.contains("is a file"), "{}", o.stderr);
    assert_eq!(std::fs::read(&file).unwrap(), b"mine");
    // the input inside the folder it would replace
    let inside = bag.join("b_0.mcap");
    let o = posefix_exits(&["run", s(&inside), "-o", s(&bag), "--bag", "-q"], &[1]);
    assert!(o.stderr.contains("inside the bag folder"), "{}", o.stderr);
    assert!(inside.is_file());
    // stdout is not a folder
    let o = posefix_exits(&["run", s(&input), "-o", "-", "--bag"], &[2]);
    assert!(o.stderr.contains("-o FOLDER"), "{}", o.stderr);
    // Foxglove: refused up front as an output family, after the run as an input
    let o = posefix_exits(
        &[
            "run",
            s(&input),
            "-o",
            s(&dir.join("fx")),
            "--bag",
            "--output-family",
            "foxglove-json",
        ],
        &[2],
    );
    assert!(o.stderr.contains("ROS 2 topics only"), "{}", o.stderr);
    let foxglove = dir.join("fox.mcap");
    posefix_ok(&[
        "simulate",
        "--scans",
        "20",
        "--family",
        "foxglove-json",
        "-o",
        s(&foxglove),
    ]);
    let o = posefix_exits(
        &["run", s(&foxglove), "-o", s(&dir.join("fx")), "--bag", "-q"],
        &[1],
    );
    assert!(o.stderr.contains("is not a ROS 2 topic"), "{}", o.stderr);
    assert!(o.stderr.contains("run without --bag"), "{}", o.stderr);
    assert_eq!(
        listing(&dir),
        ["b", "b.json", "f", "fox.mcap", "in.mcap"],
        "nothing left of the refused runs"
    );
}

#[test]
fn a_batch_writes_one_bag_per_log_and_resumes() {
    let dir = scratch("bag", "batch");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for (name, seed) in [("a.mcap", "1"), ("b.mcap", "2")] {
        posefix_ok(&[
            "simulate",
            "--scans",
            "20",
            "--seed",
            seed,
            "-o",
            s(&logs.join(name)),
        ]);
    }
    let out = dir.join("out");
    posefix_ok(&["run", s(&logs), "-o", s(&out), "--bag", "-q"]);
    assert_eq!(
        listing(&out),
        [
            "a",
            "a.summary.json",
            "b",
            "b.summary.json",
            "posefix-batch.json"
        ]
    );
    assert_eq!(listing(&out.join("a")), ["a_0.mcap", "metadata.yaml"]);
    let report = support::json_file(&out.join("posefix-batch.json"));
    assert_eq!(report["logs"], 2);
    // the second run finds both complete
    posefix_ok(&["run", s(&logs), "-o", s(&out), "--bag", "-q"]);
    let report = support::json_file(&out.join("posefix-batch.json"));
    let statuses: Vec<&str> = report["per_log"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["status"].as_str().unwrap())
        .collect();
    assert_eq!(statuses, ["skipped", "skipped"], "{report}");
    // a bag without its metadata.yaml is redone
    std::fs::remove_file(out.join("a").join("metadata.yaml")).unwrap();
    posefix_ok(&["run", s(&logs), "-o", s(&out), "--bag", "-q"]);
    assert!(out.join("a").join("metadata.yaml").is_file());
}
