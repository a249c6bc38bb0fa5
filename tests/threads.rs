//! The output bytes do not depend on the thread count, on a log long enough and cut into
//! chunks small enough that posefix's own chunks are built by workers and written between the
//! input's (by the delay and by the bound on chunks waiting), and every message survives.

use std::collections::BTreeMap;
use std::path::Path;
use support::rechunk::rechunk;
use support::{posefix_ok as posefix, s};

mod support;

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

    // everything of the input, and the new channels: per aligned scan pose, tf, alignment,
    // detections and odometry, a path segment from the second on, the landmark map once
    let (input_topics, full, side) = (topics(&input), topics(&outputs[0]), topics(&outputs[3]));
    let aligned = full["/posefix/pose"];
    assert!(aligned + 5 >= SCANS, "{aligned} of {SCANS} scans aligned");
    for (t, n) in &input_topics {
        assert_eq!(full.get(t), Some(n), "{t}");
    }
    for t in [
        "/posefix/alignment",
        "/posefix/detections",
        "/tf",
        "/posefix/odometry",
    ] {
        assert_eq!(full[t], aligned, "{t}");
    }
    assert_eq!(full["/posefix/path"], aligned - 1);
    assert_eq!(full["/posefix/landmarks"], 1);
    assert_eq!(full.len(), input_topics.len() + 7);
    let new: BTreeMap<String, usize> = full
        .into_iter()
        .filter(|(t, _)| !input_topics.contains_key(t))
        .collect();
    assert_eq!(side, new, "the side file holds just the new channels");
}

/// Appends a record: opcode, length, body.
fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

fn string(out: &mut Vec<u8>, s: &[u8]) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s);
}

/// `bytes` with its summary section rewritten, without summary offsets or CRC, and with
/// `/scan` declared there as a Foxglove JSON LaserScan when `at_odds`: a summary that says
/// otherwise than the data section, which declares a ROS 2 one.
fn with_summary(bytes: &[u8], at_odds: bool) -> Vec<u8> {
    use mcap::records::{op, Record};
    let field = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
    let footer_at = bytes.len() - 8 - (1 + 8 + 20);
    let summary_start = field(footer_at + 9);
    let mut out = bytes[..summary_start].to_vec();
    let mut pos = summary_start;
    while pos < footer_at {
        let (opcode, len) = (bytes[pos], field(pos + 1));
        let body = &bytes[pos + 9..pos + 9 + len];
        pos += 9 + len;
        let mut new = Vec::new();
        match mcap::parse_record(opcode, body).unwrap() {
            Record::SummaryOffset(_) => continue,
            Record::Schema { header, .. } if at_odds && header.name.ends_with("LaserScan") => {
                let json = Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("schemas/foxglove/foxglove.LaserScan.json");
                new.extend_from_slice(&header.id.to_le_bytes());
                string(&mut new, b"foxglove.LaserScan");
                string(&mut new, b"jsonschema");
                string(&mut new, &std::fs::read(json).unwrap());
            }
            Record::Channel(c) if at_odds && c.topic == "/scan" => {
                new.extend_from_slice(&c.id.to_le_bytes());
                new.extend_from_slice(&c.schema_id.to_le_bytes());
                string(&mut new, c.topic.as_bytes());
                string(&mut new, b"json");
                new.extend_from_slice(&0u32.to_le_bytes()); // no metadata
            }
            _ => new.extend_from_slice(body),
        }
        record(&mut out, opcode, &new);
    }
    let mut footer = Vec::new();
    footer.extend_from_slice(&(summary_start as u64).to_le_bytes());
    footer.extend_from_slice(&[0u8; 8 + 4]); // no summary offsets, no CRC
    record(&mut out, op::FOOTER, &footer);
    out.extend_from_slice(&bytes[bytes.len() - 8..]);
    out
}

/// Workers decode the first chunks' messages by what the summary section says of their
/// channels; a summary that says otherwise than the data section changes nothing.
#[test]
fn a_summary_at_odds_with_the_data_section_changes_nothing() {
    let dir = support::scratch("threads", "summary-at-odds");
    let (sim, input) = (dir.join("sim.mcap"), dir.join("in.mcap"));
    posefix(&["simulate", "-o", s(&sim), "--scans", "400", "--seed", "6"]);
    // many small chunks: several are in flight before the first is handled
    rechunk(&sim, &input, 16 << 10);
    let bytes = std::fs::read(&input).unwrap();
    let (honest, at_odds) = (dir.join("honest.mcap"), dir.join("at-odds.mcap"));
    std::fs::write(&honest, with_summary(&bytes, false)).unwrap();
    std::fs::write(&at_odds, with_summary(&bytes, true)).unwrap();
    let scan_schema = |p: &Path| {
        let summary = mcap::Summary::read(&std::fs::read(p).unwrap())
            .unwrap()
            .unwrap();
        let scan = summary
            .channels
            .values()
            .find(|c| c.topic == "/scan")
            .unwrap();
        scan.schema.as_ref().unwrap().name.clone()
    };
    assert_eq!(scan_schema(&honest), "sensor_msgs/msg/LaserScan");
    assert_eq!(scan_schema(&at_odds), "foxglove.LaserScan");

    // a side file: the input's summary records are not written, so nothing there sees that
    // they contradict the data section
    let mut outputs = Vec::new();
    for (name, input) in [("honest", &honest), ("at-odds", &at_odds)] {
        let out = dir.join(format!("side-{name}.mcap"));
        let args = [
            "run",
            s(input),
            "-o",
            s(&out),
            "-q",
            "--threads",
            "3",
            "--only-new",
        ];
        posefix(&args);
        outputs.push(std::fs::read(&out).unwrap());
    }
    assert!(
        outputs[0] == outputs[1],
        "the summary's word changed the output"
    );
    let corrected = topics(&dir.join("side-honest.mcap"))["/posefix/pose"];
    assert!(corrected + 5 >= 400, "{corrected} of 400 scans corrected");

    // the full output copies the summary's records too, and refuses the contradiction
    let out = dir.join("full-at-odds.mcap");
    let failed = support::posefix(&["run", s(&at_odds), "-o", s(&out), "-q", "--threads", "3"]);
    let said = support::stderr(&failed);
    let refused = said.contains("is used twice with different content");
    assert!(!failed.status.success() && refused, "{said}");
    assert!(!out.exists());
}
