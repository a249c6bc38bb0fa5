//! The output bytes do not depend on the thread count, on a log long enough and cut into
//! chunks small enough that posefix's own chunks are built by workers and written between the
//! input's (by the delay and by the bound on chunks waiting), and every message survives.

use std::collections::BTreeMap;
use std::path::Path;
use support::{posefix_ok as posefix, s};

#[path = "support/cli.rs"]
mod support;

/// Rewrites `input` with the mcap crate's writer in chunks of about `chunk_size` bytes.
fn rechunk(input: &Path, output: &Path, chunk_size: u64) {
    let bytes = std::fs::read(input).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let out = std::io::BufWriter::new(std::fs::File::create(output).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .chunk_size(Some(chunk_size))
        .create(out)
        .unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    for a in &summary.attachment_indexes {
        let a = mcap::read::attachment(&bytes, a).unwrap();
        w.attach(&a).unwrap();
    }
    w.finish().unwrap();
}

/// Messages per topic.
fn topics(path: &Path) -> BTreeMap<String, usize> {
    let bytes = std::fs::read(path).unwrap();
    let mut n = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        *n.entry(m.unwrap().channel.topic.clone()).or_default() += 1;
    }
    n
}

#[test]
fn same_bytes_for_every_thread_count_on_many_chunks() {
    let dir = support::scratch("threads", "many-chunks");
    let (sim, input) = (dir.join("sim.mcap"), dir.join("in.mcap"));
    const SCANS: usize = 3000;
    posefix(&[
        "simulate",
        "-o",
        s(&sim),
        "--scans",
        &SCANS.to_string(),
        "--seed",
        "5",
    ]);
    rechunk(&sim, &input, 48 << 10);
    let chunks = mcap::Summary::read(&std::fs::read(&input).unwrap())
        .unwrap()
        .unwrap()
        .chunk_indexes
        .len();
    // (328 here) more input chunks than the delay before an own chunk is written
    assert!(chunks > 40, "{chunks} input chunks");

    let mut outputs = Vec::new();
    for (threads, extra) in [
        ("1", None),
        ("2", None),
        ("3", None),
        ("2", Some("--only-new")),
    ] {
        let out = dir.join(format!("out-{threads}-{}.mcap", extra.is_some()));
        let mut args = vec!["run", s(&input), "-o", s(&out), "-q", "--threads", threads];
        args.extend(extra);
        posefix(&args);
        outputs.push(out);
    }
    let bytes: Vec<Vec<u8>> = outputs[..3]
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    assert!(bytes[0] == bytes[1], "--threads 1 and 2 differ");
    assert!(bytes[0] == bytes[2], "--threads 1 and 3 differ");

    // everything of the input, and the new channels: per aligned scan pose, tf, alignment and
    // detections, a path segment from the second on, the landmark map once
    let (input_topics, full, side) = (topics(&input), topics(&outputs[0]), topics(&outputs[3]));
    let aligned = full["/posefix/pose"];
    assert!(aligned + 5 >= SCANS, "{aligned} of {SCANS} scans aligned");
    for (t, n) in &input_topics {
        assert_eq!(full.get(t), Some(n), "{t}");
    }
    for t in ["/posefix/alignment", "/posefix/detections", "/tf"] {
        assert_eq!(full[t], aligned, "{t}");
    }
    assert_eq!(full["/posefix/path"], aligned - 1);
    assert_eq!(full["/posefix/landmarks"], 1);
    assert_eq!(full.len(), input_topics.len() + 6);
    let new: BTreeMap<String, usize> = full
        .into_iter()
        .filter(|(t, _)| !input_topics.contains_key(t))
        .collect();
    assert_eq!(side, new, "the side file holds just the new channels");
}
