//! The Foxglove layout in `foxglove/posefix.json` against what posefix writes: every topic the
//! layout shows is in an output (or its input), every plotted or inspected field is a field of
//! the message, and the pose layer's settings are the ones Foxglove's 3D panel knows.

mod support;

use support::synth;

use serde_json::Value;
use std::collections::BTreeSet;

fn layout() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/foxglove/posefix.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The topics of a posefix output of the synthetic log, and its schema texts by topic.
fn output_topics() -> (BTreeSet<String>, std::collections::BTreeMap<String, String>) {
    let dir = support::scratch("layout", "output");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 8);
    support::posefix_ok(&["run", support::s(&input), "-o", support::s(&output), "-q"]);
    let bytes = std::fs::read(&output).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut topics = BTreeSet::new();
    let mut schemas = std::collections::BTreeMap::new();
    for c in summary.channels.values() {
        topics.insert(c.topic.clone());
        if let Some(s) = &c.schema {
            schemas.insert(
                c.topic.clone(),
                String::from_utf8_lossy(&s.data).into_owned(),
            );
        }
    }
    (topics, schemas)
}

#[test]
fn the_layout_shows_what_posefix_writes() {
    let layout = layout();
    let (topics, schemas) = output_topics();
    let panels = layout["configById"].as_object().unwrap();
    let three_d = panels
        .iter()
        .find(|(id, _)| id.starts_with("3D!"))
        .map(|(_, p)| p)
        .expect("a 3D panel");
    assert_eq!(three_d["followTf"], "map");
    let shown: Vec<&String> = three_d["topics"].as_object().unwrap().keys().collect();
    for t in &shown {
        assert!(
            topics.contains(*t),
            "the layout shows {t}, which the output lacks"
        );
    }
    for t in [
        "/scan",
        "/posefix/landmarks",
        "/posefix/detections",
        "/posefix/pose",
        "/posefix/path",
    ] {
        assert!(
            shown.iter().any(|s| *s == t),
            "the 3D panel does not show {t}"
        );
    }

    // Foxglove's pose layer (PoseStamped, PoseWithCovarianceStamped, PoseInFrame) knows these
    // settings and no others: an unknown key is silently ignored, so a typo would go unseen
    let known = [
        "visible",
        "type",
        "axisScale",
        "arrowScale",
        "color",
        "showCovariance",
        "covarianceColor",
    ];
    let pose = three_d["topics"]["/posefix/pose"].as_object().unwrap();
    for key in pose.keys() {
        assert!(
            known.contains(&key.as_str()),
            "pose setting {key} is not one of Foxglove's"
        );
    }
    assert!(["axis", "arrow"].contains(&pose["type"].as_str().unwrap()));

    // the plot and the raw view name fields of /posefix/alignment
    let alignment = &schemas["/posefix/alignment"];
    let mut paths = 0;
    for (id, panel) in panels {
        let values: Vec<&str> = if id.starts_with("Plot!") {
            panel["paths"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["value"].as_str().unwrap())
                .collect()
        } else if id.starts_with("RawMessages!") {
            vec![panel["topicPath"].as_str().unwrap()]
        } else {
            continue;
        };
        for v in values {
            let (topic, field) = v.split_once('.').unwrap_or((v, ""));
            assert!(
                topics.contains(topic),
                "{id} reads {topic}, which the output lacks"
            );
            if !field.is_empty() {
                assert_eq!(topic, "/posefix/alignment");
                let declared = alignment
                    .lines()
                    .any(|l| l.split_whitespace().nth(1) == Some(field));
                assert!(
                    declared,
                    "{id}: {field} is not a field of Alignment:\n{alignment}"
                );
            }
            paths += 1;
        }
    }
    assert!(paths >= 4, "{paths} plotted or inspected paths");
}
