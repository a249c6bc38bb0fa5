//! Process-boundary tests that posefix never loses data and never crashes on damaged and hostile
//! input: truncated logs, a damaged chunk, hostile messages, every kind of valid MCAP from a
//! pipe, files that stay safe when a run fails or is killed, and inputs that are not MCAP.

mod support;

use support::rechunk::{rechunk, rechunk_uncompressed};
use support::{json_file, posefix, s, stderr};
use support::{shared, synth};

use posefix::codec::ros2::{self, Header, JointState, LaserScan, Message, Time};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

const BIN: &str = env!("CARGO_BIN_EXE_posefix");

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    support::scratch("robustness", name)
}

fn skipped(j: &serde_json::Value, counter: &str) -> u64 {
    j["skipped"][counter].as_u64().unwrap_or(0)
}

/// `posefix simulate` into `dir`: the log and its landmark map.
fn simulate(dir: &Path, scans: usize, seed: u64) -> (PathBuf, PathBuf) {
    let (log, landmarks) = (dir.join("sim.mcap"), dir.join("landmarks.json"));
    let o = posefix(&[
        "simulate",
        "-o",
        s(&log),
        "--scans",
        &scans.to_string(),
        "--seed",
        &seed.to_string(),
        "--landmarks-out",
        s(&landmarks),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    (log, landmarks)
}

/// A message as the tests compare them: topic, sequence, log and publish time, bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Msg {
    topic: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

fn msg(m: mcap::Message<'_>) -> Msg {
    Msg {
        topic: m.channel.topic.clone(),
        sequence: m.sequence,
        log_time: m.log_time,
        publish_time: m.publish_time,
        data: m.data.into_owned(),
    }
}

/// Every message of a file in file order; panics if the file does not read to its end.
fn messages(bytes: &[u8]) -> Vec<Msg> {
    mcap::MessageStream::new(bytes)
        .expect("output starts like MCAP")
        .map(|m| msg(m.expect("output reads as MCAP")))
        .collect()
}

/// Asserts that `bytes` is a complete MCAP file with a summary and statistics; returns its
/// messages.
fn valid_output(bytes: &[u8], what: &str) -> Vec<Msg> {
    let summary =
        mcap::Summary::read(bytes).unwrap_or_else(|e| panic!("{what}: summary does not read: {e}"));
    let summary = summary.unwrap_or_else(|| panic!("{what}: no summary section"));
    let stats = summary
        .stats
        .unwrap_or_else(|| panic!("{what}: no statistics"));
    let all = messages(bytes);
    assert_eq!(
        stats.message_count,
        all.len() as u64,
        "{what}: statistics disagree with the messages"
    );
    all
}

/// The messages of each chunk of a file (by its chunk indexes), with the chunk's byte range.
fn chunk_messages(bytes: &[u8]) -> Vec<(u64, u64, Vec<Msg>)> {
    let summary = mcap::Summary::read(bytes)
        .unwrap()
        .expect("input has a summary");
    let mut indexes = summary.chunk_indexes.clone();
    indexes.sort_by_key(|c| c.chunk_start_offset);
    indexes
        .iter()
        .map(|c| {
            let msgs = summary
                .stream_chunk(bytes, c)
                .unwrap()
                .map(|m| msg(m.unwrap()))
                .collect();
            (
                c.chunk_start_offset,
                c.chunk_start_offset + c.chunk_length,
                msgs,
            )
        })
        .collect()
}

/// Topics posefix writes (`/tf` only when the input has none).
fn is_posefix_topic(t: &str) -> bool {
    t.starts_with("/posefix/") || t == "/tf"
}

fn input_channel_messages(all: &[Msg]) -> Vec<Msg> {
    all.iter()
        .filter(|m| !is_posefix_topic(&m.topic))
        .cloned()
        .collect()
}

fn count(all: &[Msg], topic: &str) -> usize {
    all.iter().filter(|m| m.topic == topic).count()
}

/// Runs `f` over `items` on a few threads; returns the failures.
fn parallel<T: Sync>(items: &[T], f: impl Fn(&T) -> Result<(), String> + Sync) -> Vec<String> {
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let threads = std::thread::available_parallelism()
        .map_or(4, |n| n.get())
        .min(8);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                if let Err(e) = f(item) {
                    failures.lock().unwrap().push(e);
                }
            });
        }
    });
    failures.into_inner().unwrap()
}

// ---------------------------------------------------------------------------------------------
// 1. truncated at any byte

#[test]
fn truncated_at_any_byte_keeps_every_complete_message_and_its_corrections() {
    let dir = scratch("truncated");
    let (log, landmarks) = simulate(&dir, 200, 3);
    let full = std::fs::read(&log).unwrap();
    let len = full.len() as u64;
    let chunks = chunk_messages(&full);
    let input_all = messages(&full);
    assert_eq!(
        input_all,
        chunks.iter().flat_map(|c| c.2.clone()).collect::<Vec<_>>(),
        "every message of the simulated log is in a chunk"
    );
    let footer = mcap::read::footer(&full).unwrap();
    let footer_start = len - 8 - (1 + 8 + 20);
    let header_len = u64::from_le_bytes(full[9..17].try_into().unwrap());
    let (c0_start, c0_end) = (chunks[0].0, chunks[0].1);

    let mut cuts: Vec<u64> = (1..8).collect(); // inside the magic
    cuts.extend((1..).map(|k| k * 997).take_while(|&c| c < len));
    cuts.extend([8 + 9 + header_len, 8 + 9 + header_len + 1]); // just after the header record
    cuts.extend([
        c0_start,
        c0_start + 1,
        c0_start + 9,
        c0_start + 60,
        (c0_start + c0_end) / 2,
        c0_end - 1,
        c0_end,
    ]);
    let s0 = footer.summary_start;
    cuts.extend([
        s0 - 1,
        s0,
        s0 + 1,
        s0 + 20,
        (s0 + footer_start) / 2,
        footer_start - 1,
        footer_start,
        footer_start + 1,
    ]);
    cuts.extend([len - 8, len - 1]);
    cuts.sort();
    cuts.dedup();

    let failures = parallel(&cuts, |&cut| {
        run_cut(&dir, &full, cut, &landmarks, |o, err, output, summary| {
            check_cut(cut, o, err, output, summary, &chunks, &input_all)
                .map_err(|e| format!("cut at {cut} of {len}: {e}\n--- stderr:\n{err}"))
        })
    });
    eprintln!(
        "truncated: {} cuts tested in a log of {len} bytes ({} chunks); {} outputs hold messages salvaged from a chunk cut short",
        cuts.len(),
        chunks.len(),
        SALVAGED.load(Ordering::Relaxed)
    );
    assert!(
        failures.is_empty(),
        "{} of {} cuts failed:\n{}",
        failures.len(),
        cuts.len(),
        failures.join("\n\n")
    );
}

/// A cut before the end of the header record (right after the magic, inside the header):
/// nothing was complete before it, but it is still a truncated MCAP file, not an error: an empty
/// valid output and exit 3, like every other cut.
#[test]
fn truncated_before_the_end_of_the_header_record_is_a_warning_too() {
    let dir = scratch("truncated-header");
    let (log, landmarks) = simulate(&dir, 20, 3);
    let full = std::fs::read(&log).unwrap();
    let header_end = 8 + 9 + u64::from_le_bytes(full[9..17].try_into().unwrap());
    let cuts = [8, 9, 12, 17, 18, header_end - 1];
    let failures = parallel(&cuts, |&cut| {
        run_cut(&dir, &full, cut, &landmarks, |o, err, output, summary| {
            check_cut(cut, o, err, output, summary, &[], &[])
                .map_err(|e| format!("cut at {cut}: {e}\n--- stderr:\n{err}"))
        })
    });
    assert!(
        failures.is_empty(),
        "{} of {} cuts failed:\n{}",
        failures.len(),
        cuts.len(),
        failures.join("\n\n")
    );
}

/// Cuts whose output holds messages salvaged from the chunk the cut fell into.
static SALVAGED: AtomicUsize = AtomicUsize::new(0);

/// `posefix run INPUT -o OUTPUT --landmarks LANDMARKS --summary SUMMARY`.
fn run_with_summary(input: &Path, output: &Path, landmarks: &Path, summary: &Path) -> Output {
    posefix(&[
        "run",
        s(input),
        "-o",
        s(output),
        "--landmarks",
        s(landmarks),
        "--summary",
        s(summary),
    ])
}

/// Runs posefix on the first `cut` bytes of `full` and hands `check` the process, its stderr,
/// the output and the summary; the files are removed afterwards.
fn run_cut(
    dir: &Path,
    full: &[u8],
    cut: u64,
    landmarks: &Path,
    check: impl FnOnce(&Output, &str, &Path, &Path) -> Result<(), String>,
) -> Result<(), String> {
    let input = dir.join(format!("cut-{cut}.mcap"));
    let output = dir.join(format!("cut-{cut}.out.mcap"));
    let summary = dir.join(format!("cut-{cut}.json"));
    std::fs::write(&input, &full[..cut as usize]).unwrap();
    let o = run_with_summary(&input, &output, landmarks, &summary);
    let result = check(&o, &stderr(&o), &output, &summary);
    for p in [&input, &output, &summary] {
        let _ = std::fs::remove_file(p);
    }
    result
}

fn check_cut(
    cut: u64,
    o: &Output,
    err: &str,
    output: &Path,
    summary: &Path,
    chunks: &[(u64, u64, Vec<Msg>)],
    input_all: &[Msg],
) -> Result<(), String> {
    let ensure = |ok: bool, what: String| if ok { Ok(()) } else { Err(what) };
    assert!(
        !err.contains("panicked"),
        "cut {cut}: posefix panicked: {err}"
    );
    if cut < 8 {
        ensure(
            o.status.code() == Some(1),
            format!("exit {:?}, expected 1 inside the magic", o.status.code()),
        )?;
        ensure(
            err.contains("is not an MCAP file"),
            "no `not an MCAP file`".into(),
        )?;
        return ensure(!output.exists(), "an output was written".into());
    }
    ensure(
        o.status.code() == Some(3),
        format!("exit {:?}, expected 3", o.status.code()),
    )?;
    ensure(
        err.contains(&format!("byte {cut}")),
        format!("stderr does not name byte {cut}"),
    )?;
    let bytes = std::fs::read(output).map_err(|e| format!("no output: {e}"))?;
    let out_all = std::panic::catch_unwind(|| valid_output(&bytes, "output"))
        .map_err(|_| "output is not valid MCAP".to_string())?;
    let kept = input_channel_messages(&out_all);
    ensure(
        kept.len() <= input_all.len() && kept[..] == input_all[..kept.len()],
        "the input's messages in the output are not a prefix of the input's".into(),
    )?;
    let complete: usize = chunks
        .iter()
        .filter(|c| c.1 <= cut)
        .map(|c| c.2.len())
        .sum();
    ensure(
        kept.len() >= complete,
        format!(
            "{} input messages kept, {complete} were in complete chunks",
            kept.len()
        ),
    )?;
    if kept.len() > complete {
        SALVAGED.fetch_add(1, Ordering::Relaxed);
    }
    let j = json_file(summary);
    let scans = count(&kept, "/scan");
    ensure(
        j["scans"].as_u64() == Some(scans as u64),
        format!(
            "summary counts {} scans, the output holds {scans}",
            j["scans"]
        ),
    )?;
    let skipped_scans =
        skipped(&j, "bad_scan") + skipped(&j, "no_odometry_around") + skipped(&j, "odometry_gap");
    let poses = count(&out_all, "/posefix/pose");
    ensure(
        poses as u64 == scans as u64 - skipped_scans,
        format!("{poses} poses for {scans} scans of which {skipped_scans} skipped"),
    )?;
    Ok(())
}

/// Where each message record of an uncompressed MCAP file ends, read from the bytes with no
/// MCAP library: `(chunk start, chunk end, ends of its message records)` for every chunk, in
/// file order.
fn message_record_ends(bytes: &[u8]) -> Vec<(u64, u64, Vec<u64>)> {
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    let mut chunks = Vec::new();
    let mut pos = 8; // after the magic
    while pos + 9 <= bytes.len() {
        let (opcode, len) = (bytes[pos], u64_at(pos + 1) as usize);
        let end = pos + 9 + len;
        if opcode == 0x06 {
            // chunk: start time, end time, uncompressed size, crc, compression, records length
            let name_len = u32_at(pos + 9 + 28) as usize;
            assert_eq!(name_len, 0, "chunk at byte {pos} is compressed");
            let records_len = u64_at(pos + 9 + 32) as usize;
            let mut at = pos + 9 + 40;
            assert_eq!(at + records_len, end, "chunk at byte {pos}: records length");
            let mut ends = Vec::new();
            while at < end {
                let (op, len) = (bytes[at], u64_at(at + 1) as usize);
                if op == 0x05 {
                    ends.push((at + 9 + len) as u64);
                }
                at += 9 + len;
            }
            assert_eq!(at, end, "chunk at byte {pos}: records overrun it");
            chunks.push((pos as u64, end as u64, ends));
        }
        if opcode == 0x02 {
            break; // footer
        }
        pos = end;
    }
    chunks
}

/// A cut inside a chunk: the chunk's messages whose records end before the cut are in the
/// output (README: "the complete records at the start of a chunk cut short included"), with
/// the corrections of their scans, and not one message more. The log is `posefix simulate`'s,
/// rewritten in small uncompressed chunks so that where each record ends is known from the
/// file's bytes (read here without posefix or the mcap crate); the output is read with the mcap
/// crate.
#[test]
fn a_cut_inside_a_chunk_keeps_the_messages_that_end_before_the_cut() {
    let dir = scratch("salvage");
    let (sim, landmarks) = simulate(&dir, 40, 11);
    let log = dir.join("uncompressed.mcap");
    rechunk_uncompressed(&sim, &log, 16 << 10);
    let full = std::fs::read(&log).unwrap();
    let input_all = messages(&full);
    let chunks = message_record_ends(&full);
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    assert_eq!(
        chunks.iter().map(|c| c.2.len()).sum::<usize>(),
        input_all.len(),
        "every message is in a chunk"
    );
    let with_msgs: Vec<(u64, u64, Vec<Msg>)> = {
        let mut next = 0;
        chunks
            .iter()
            .map(|(start, end, ends)| {
                let m = input_all[next..next + ends.len()].to_vec();
                next += ends.len();
                (*start, *end, m)
            })
            .collect()
    };
    // cuts inside every chunk: in its header, at its first record, around the ends of its
    // first, middle and last message records, and its last byte
    let mut cuts = Vec::new();
    for (start, end, ends) in &chunks {
        cuts.extend([start + 20, start + 49]);
        for e in [ends[0], ends[ends.len() / 2], ends[ends.len() - 1]] {
            cuts.extend([e - 1, e, e + 1]);
        }
        cuts.push(end - 1);
    }
    cuts.retain(|c| chunks.iter().any(|(s, e, _)| s < c && c < e));
    cuts.sort();
    cuts.dedup();
    let salvaging = AtomicUsize::new(0);
    let failures = parallel(&cuts, |&cut| {
        // the messages before the cut: whole chunks, then the complete records of the cut one
        let expected = chunks
            .iter()
            .flat_map(|c| &c.2)
            .filter(|&&e| e <= cut)
            .count();
        let in_cut_chunk = chunks
            .iter()
            .filter(|(s, e, _)| *s < cut && cut < *e)
            .flat_map(|c| &c.2)
            .filter(|&&e| e <= cut)
            .count();
        if in_cut_chunk > 0 {
            salvaging.fetch_add(1, Ordering::Relaxed);
        }
        run_cut(&dir, &full, cut, &landmarks, |o, err, output, summary| {
            check_cut(cut, o, err, output, summary, &with_msgs, &input_all)?;
            let out = messages(&std::fs::read(output).unwrap());
            let kept = input_channel_messages(&out);
            if kept[..] != input_all[..expected] {
                return Err(format!(
                    "{} input messages in the output, {expected} end before the cut ({in_cut_chunk} of them in the chunk it cuts)",
                    kept.len()
                ));
            }
            Ok(())
        })
        .map_err(|e| format!("cut at {cut}: {e}"))
    });
    assert!(
        failures.is_empty(),
        "{} of {} cuts failed:\n{}",
        failures.len(),
        cuts.len(),
        failures.join("\n")
    );
    // not vacuous: most cuts fall after a complete record of their chunk
    let salvaging = salvaging.into_inner();
    eprintln!(
        "salvage: {} cuts inside {} uncompressed chunks, {salvaging} after complete records of the chunk cut",
        cuts.len(),
        chunks.len()
    );
    assert!(
        salvaging * 2 > cuts.len(),
        "only {salvaging} of {} cuts have complete records in the chunk cut short",
        cuts.len()
    );
}

// ---------------------------------------------------------------------------------------------
// 2. a damaged chunk

#[test]
fn a_damaged_chunk_is_skipped_and_counted_the_rest_kept() {
    let dir = scratch("damaged-chunk");
    let (sim, landmarks) = simulate(&dir, 200, 3);
    let log = dir.join("chunked.mcap");
    rechunk(&sim, &log, 64 * 1024);
    let mut bytes = std::fs::read(&log).unwrap();
    let chunks = chunk_messages(&bytes);
    assert!(chunks.len() >= 5, "{} chunks", chunks.len());
    let k = chunks.len() / 2;
    let (start, end) = (chunks[k].0, chunks[k].1);
    // opcode, length, start, end, uncompressed size, crc, compression (4 + "zstd"), data length
    let data_start = start + 9 + 8 + 8 + 8 + 4 + 4 + 4 + 8;
    assert_eq!(&bytes[start as usize + 9 + 28 + 4..][..4], b"zstd");
    let at = (data_start + (end - data_start) / 2) as usize;
    bytes[at] ^= 0x5a;
    let damaged = dir.join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();

    let (output, summary) = (dir.join("out.mcap"), dir.join("out.json"));
    let o = run_with_summary(&damaged, &output, &landmarks, &summary);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains(&format!("chunk at byte {start}")),
        "stderr does not name the chunk at byte {start}: {err}"
    );
    let lost = chunks[k].2.len();
    assert!(
        err.contains(&format!("{lost} messages lost")),
        "stderr does not give the {lost} messages: {err}"
    );
    let j = json_file(&summary);
    assert_eq!(skipped(&j, "bad_chunk"), 1, "{j}");
    let out_all = valid_output(&std::fs::read(&output).unwrap(), "output");
    let expected: Vec<Msg> = chunks
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != k)
        .flat_map(|(_, c)| c.2.clone())
        .collect();
    assert_eq!(
        input_channel_messages(&out_all),
        expected,
        "the other chunks' messages, all of them, in order"
    );
    let scans = count(&expected, "/scan") as u64;
    assert_eq!(j["scans"].as_u64(), Some(scans));
    let skipped_scans =
        skipped(&j, "no_odometry_around") + skipped(&j, "odometry_gap") + skipped(&j, "bad_scan");
    assert_eq!(
        count(&out_all, "/posefix/pose") as u64,
        scans - skipped_scans
    );
    eprintln!(
        "damaged chunk: {} of {} chunks, at byte {start}, byte {at} flipped; {} messages lost, {} kept",
        k + 1,
        chunks.len(),
        chunks[k].2.len(),
        expected.len()
    );

    let strict = dir.join("strict.mcap");
    let o = posefix(&[
        "run",
        s(&damaged),
        "-o",
        s(&strict),
        "--landmarks",
        s(&landmarks),
        "--strict",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("chunk at byte {start}")),
        "{}",
        stderr(&o)
    );
    assert!(!strict.exists());
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("strict"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

// ---------------------------------------------------------------------------------------------
// 3. hostile messages

fn header(stamp: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp).unwrap(),
        frame_id: frame.into(),
    }
}

fn good_scan(stamp: u64, x: f64) -> LaserScan {
    let beams = 720;
    let inc = 2.0 * std::f64::consts::PI / beams as f64;
    LaserScan {
        header: header(stamp, "laser"),
        angle_min: -std::f64::consts::PI as f32,
        angle_max: (-std::f64::consts::PI + (beams - 1) as f64 * inc) as f32,
        angle_increment: inc as f32,
        range_min: 0.05,
        range_max: 10.0,
        ranges: synth::ray_cast(x, 0.0, 0.0),
        ..Default::default()
    }
}

/// The hostile scan payloads, by name, each a replacement for scan `i`.
fn hostile(i: usize, stamp: u64, x: f64) -> Option<(&'static str, Vec<u8>)> {
    Some(match i {
        5 => ("short CDR", good_scan(stamp, x).encode()[..30].to_vec()),
        8 => {
            // the frame id's length (after the encapsulation header and the stamp) past the end
            let mut b = good_scan(stamp, x).encode();
            b[12..16].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
            ("string length past the end", b)
        }
        11 => {
            // no ranges nor intensities: the ranges' length is the payload's 8th byte from the end
            let mut b = LaserScan {
                ranges: vec![],
                ..good_scan(stamp, x)
            }
            .encode();
            let n = b.len();
            b[n - 8..n - 4].copy_from_slice(&1_000_000_000u32.to_le_bytes());
            ("10^9 ranges", b)
        }
        14 => (
            "NaN angles",
            LaserScan {
                angle_min: f32::NAN,
                ..good_scan(stamp, x)
            }
            .encode(),
        ),
        17 => {
            let g = good_scan(stamp, x);
            (
                "inverted angles",
                LaserScan {
                    angle_increment: -g.angle_increment,
                    ..g
                }
                .encode(),
            )
        }
        _ => return None,
    })
}

/// A ROS 2 log of `scans` scans like the synthetic one, five of them hostile, and a LaserScan
/// channel in an unknown message encoding; returns the number of hostile scans.
fn write_hostile_log(path: &Path, scans: usize) -> usize {
    let file = std::fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(file))
        .unwrap();
    let meta: BTreeMap<String, String> = ros2::ros2_channel_metadata();
    let mut channel = |topic: &str, ty: &str, encoding: &str| {
        let s = w
            .add_schema(
                ty,
                ros2::SCHEMA_ENCODING,
                ros2::definition(ty).unwrap().as_bytes(),
            )
            .unwrap();
        w.add_channel(s, topic, encoding, &meta).unwrap()
    };
    let odd_ch = channel("/scan_odd", ros2::LASER_SCAN, "x-unknown-encoding");
    let scan_ch = channel("/scan", ros2::LASER_SCAN, ros2::MESSAGE_ENCODING);
    let joint_ch = channel("/joint_states", ros2::JOINT_STATE, ros2::MESSAGE_ENCODING);
    let mut bad = 0;
    for i in 0..scans {
        let stamp = 1_000_000_000 + i as u64 * 100_000_000;
        let x = 0.1 * i as f64;
        let wheel = 0.095 * i as f64 / posefix::lego::WHEEL_RADIUS;
        let joints = JointState {
            header: header(stamp, ""),
            name: vec!["wheel_left_joint".into(), "wheel_right_joint".into()],
            position: vec![wheel, wheel],
            ..Default::default()
        };
        let scan = match hostile(i, stamp, x) {
            Some((_, b)) => {
                bad += 1;
                b
            }
            None => good_scan(stamp, x).encode(),
        };
        let mut records = vec![(joint_ch, joints.encode()), (scan_ch, scan)];
        if i % 7 == 3 {
            records.push((odd_ch, good_scan(stamp, x).encode()));
        }
        for (ch, data) in records {
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32 + 1,
                log_time: stamp,
                publish_time: stamp,
            };
            w.write_to_known_channel(&h, &data).unwrap();
        }
    }
    w.finish().unwrap();
    bad
}

/// A LaserScan channel in a message encoding posefix does not know: its messages are copied,
/// and the user is told why they were not used (not a silent "no scans in the input").
#[test]
fn a_scan_channel_in_an_unknown_encoding_is_named_in_a_warning() {
    let dir = scratch("unknown-encoding");
    let (log, landmarks) = (dir.join("odd.mcap"), dir.join("landmarks.json"));
    std::fs::write(&landmarks, synth::LANDMARKS_JSON).unwrap();
    {
        let file = std::fs::File::create(&log).unwrap();
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(std::io::BufWriter::new(file))
            .unwrap();
        let def = ros2::definition(ros2::LASER_SCAN).unwrap();
        let schema = w
            .add_schema(ros2::LASER_SCAN, ros2::SCHEMA_ENCODING, def.as_bytes())
            .unwrap();
        let ch = w
            .add_channel(
                schema,
                "/scan",
                "x-unknown-encoding",
                &ros2::ros2_channel_metadata(),
            )
            .unwrap();
        for i in 0..5u32 {
            let stamp = 1_000_000_000 + u64::from(i) * 100_000_000;
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i + 1,
                log_time: stamp,
                publish_time: stamp,
            };
            w.write_to_known_channel(&h, &good_scan(stamp, 0.0).encode())
                .unwrap();
        }
        w.finish().unwrap();
    }
    let output = dir.join("out.mcap");
    let o = posefix(&[
        "run",
        s(&log),
        "-o",
        s(&output),
        "--landmarks",
        s(&landmarks),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let out_all = valid_output(&std::fs::read(&output).unwrap(), "output");
    assert_eq!(
        input_channel_messages(&out_all),
        messages(&std::fs::read(&log).unwrap())
    );
    assert!(
        err.lines().any(|l| l.contains("warning")
            && l.contains("/scan")
            && l.contains("x-unknown-encoding")),
        "no warning names the channel and its encoding: {err}"
    );
}

/// Peak resident set size of a command in kB, from `/usr/bin/time -v`, with its output.
fn peak_rss_kb(args: &[&str]) -> Option<(u64, Output)> {
    if !Path::new("/usr/bin/time").exists() {
        return None;
    }
    let o = Command::new("/usr/bin/time")
        .arg("-v")
        .arg(BIN)
        .args(args)
        .output()
        .ok()?;
    let kb = stderr(&o).lines().find_map(|l| {
        l.trim()
            .strip_prefix("Maximum resident set size (kbytes):")
            .map(|v| v.trim().parse().unwrap())
    })?;
    Some((kb, o))
}

#[test]
fn hostile_messages_are_counted_never_a_panic() {
    let dir = scratch("hostile");
    let (log, landmarks) = (dir.join("hostile.mcap"), dir.join("landmarks.json"));
    std::fs::write(&landmarks, synth::LANDMARKS_JSON).unwrap();
    let scans = 30;
    let bad = write_hostile_log(&log, scans);
    let (output, summary) = (dir.join("out.mcap"), dir.join("out.json"));
    let o = run_with_summary(&log, &output, &landmarks, &summary);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let j = json_file(&summary);
    assert_eq!(skipped(&j, "bad_scan"), bad as u64, "{j}");
    assert_eq!(j["scans"].as_u64(), Some(scans as u64), "{j}");
    assert_eq!(j["scan_topic"], "/scan", "{j}");
    // every message of the input is copied, the hostile ones and the unknown encoding's too
    let input_all = messages(&std::fs::read(&log).unwrap());
    let out_all = valid_output(&std::fs::read(&output).unwrap(), "output");
    assert_eq!(input_channel_messages(&out_all), input_all);
    assert_eq!(
        count(&out_all, "/posefix/pose"),
        scans - bad,
        "one pose per good scan"
    );

    match peak_rss_kb(&[
        "run",
        s(&log),
        "-o",
        s(&dir.join("rss.mcap")),
        "--landmarks",
        s(&landmarks),
        "--threads",
        "2",
    ]) {
        Some((kb, o)) => {
            assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
            eprintln!("hostile log (one scan claiming 10^9 ranges): peak RSS {kb} kB");
            assert!(kb < 100 * 1024, "peak RSS {kb} kB");
        }
        None => eprintln!("skipped the peak RSS check: no /usr/bin/time -v"),
    }
}

// ---------------------------------------------------------------------------------------------
// 4. every valid MCAP from a pipe

fn conformance_files(test: &str) -> Option<Vec<PathBuf>> {
    let root = shared::conformance(test)?;
    let mut files = Vec::new();
    let mut dirs = vec![root];
    while let Some(d) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "mcap") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(!files.is_empty(), "no .mcap files in the conformance suite");
    Some(files)
}

/// The variant flags of a conformance file name (`TenMessages-ch-pad-st` → ch, pad, st).
fn variant(p: &Path) -> Vec<String> {
    p.file_stem()
        .unwrap()
        .to_string_lossy()
        .split('-')
        .skip(1)
        .map(String::from)
        .collect()
}

/// Messages, attachment names and metadata names of a complete MCAP file.
fn contents(bytes: &[u8]) -> (Vec<Msg>, Vec<String>, Vec<String>) {
    let all = valid_output(bytes, "output");
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut attachments: Vec<String> = summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.clone())
        .collect();
    let mut metadata: Vec<String> = summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.clone())
        .collect();
    attachments.sort();
    metadata.sort();
    (all, attachments, metadata)
}

#[test]
fn every_kind_of_valid_mcap_reads_from_a_pipe_as_from_the_file() {
    let Some(files) =
        conformance_files("every_kind_of_valid_mcap_reads_from_a_pipe_as_from_the_file")
    else {
        return;
    };
    let dir = scratch("pipe");
    let landmarks = dir.join("landmarks.json");
    std::fs::write(&landmarks, synth::LANDMARKS_JSON).unwrap();
    // a sample: every fourth file, and every file of the variants most at risk from a pipe
    let sample: Vec<PathBuf> = files
        .iter()
        .enumerate()
        .filter(|(i, p)| {
            let v = variant(p);
            let has = |f: &str| v.iter().any(|x| x == f);
            i % 4 == 0
                || v.is_empty()
                || (has("pad") && !has("sum"))
                || (has("ch") && !has("chx") && !has("mx"))
        })
        .map(|(_, p)| p.clone())
        .collect();
    let has = |p: &PathBuf, f: &str| variant(p).iter().any(|x| x == f);
    let n = |pred: &dyn Fn(&PathBuf) -> bool| sample.iter().filter(|p| pred(p)).count();
    let (unchunked, unindexed, summaryless, padded) = (
        n(&|p| !has(p, "ch")),
        n(&|p| !has(p, "chx") && !has(p, "mx")),
        n(&|p| !has(p, "sum")),
        n(&|p| has(p, "pad")),
    );
    assert!(unchunked > 0 && unindexed > 0 && summaryless > 0 && padded > 0);

    let failures = parallel(&sample, |file| {
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let (from_file, from_pipe) = (
            dir.join(format!("{name}.file.mcap")),
            dir.join(format!("{name}.pipe.mcap")),
        );
        let o = posefix(&[
            "run",
            s(file),
            "-o",
            s(&from_file),
            "--landmarks",
            s(&landmarks),
        ]);
        if o.status.code() != Some(3) {
            return Err(format!(
                "{name} from the file: exit {:?}: {}",
                o.status.code(),
                stderr(&o)
            ));
        }
        let mut child = Command::new(BIN)
            .args([
                "run",
                "-",
                "-o",
                s(&from_pipe),
                "--landmarks",
                s(&landmarks),
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let bytes = std::fs::read(file).unwrap();
        let mut stdin = child.stdin.take().unwrap();
        let feeder = std::thread::spawn(move || {
            // small writes, so the reader sees the input arrive in pieces
            for piece in bytes.chunks(7) {
                if stdin.write_all(piece).is_err() {
                    break;
                }
            }
        });
        let o = child.wait_with_output().unwrap();
        feeder.join().unwrap();
        if o.status.code() != Some(3) {
            return Err(format!(
                "{name} from a pipe: exit {:?}: {}",
                o.status.code(),
                stderr(&o)
            ));
        }
        let a = std::panic::catch_unwind(|| contents(&std::fs::read(&from_file).unwrap()));
        let b = std::panic::catch_unwind(|| contents(&std::fs::read(&from_pipe).unwrap()));
        let _ = std::fs::remove_file(&from_file);
        let _ = std::fs::remove_file(&from_pipe);
        match (a, b) {
            (Ok(a), Ok(b)) if a == b => Ok(()),
            (Ok(a), Ok(b)) => Err(format!(
                "{name}: the pipe's output differs from the file's:\n{a:?}\n{b:?}"
            )),
            _ => Err(format!("{name}: an output is not valid MCAP")),
        }
    });
    eprintln!(
        "pipe: {} of {} conformance files ({unchunked} unchunked, {unindexed} unindexed, {summaryless} summary-less, {padded} padded)",
        sample.len(),
        files.len()
    );
    assert!(
        failures.is_empty(),
        "{} of {} failed:\n{}",
        failures.len(),
        sample.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// 5. files are safe

fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_failed_run_leaves_the_existing_output_untouched() {
    let dir = scratch("failed-run");
    let (log, landmarks) = simulate(&dir, 200, 3);
    let output = dir.join("out.mcap");
    std::fs::write(&output, b"precious").unwrap();
    let before = names_in(&dir);
    // fails after the whole input was read: the scan topic named is not in it
    let o = posefix(&[
        "run",
        s(&log),
        "-o",
        s(&output),
        "--landmarks",
        s(&landmarks),
        "--scan-topic",
        "/nope",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&output).unwrap(), b"precious");
    assert_eq!(names_in(&dir), before, "no temporary file left");
    // a bad landmarks file
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"landmarks\": [{\"x\": 1.0, \"y\": }]}").unwrap();
    let o = posefix(&["run", s(&log), "-o", s(&output), "--landmarks", s(&bad)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.json"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&output).unwrap(), b"precious");
    // an input that ends early without a header record
    let fresh = dir.join("fresh.mcap");
    std::fs::write(dir.join("empty.mcap"), b"").unwrap();
    let o = posefix(&[
        "run",
        s(&dir.join("empty.mcap")),
        "-o",
        s(&fresh),
        "--landmarks",
        s(&landmarks),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!fresh.exists());
}

#[test]
fn a_killed_run_leaves_no_half_file_and_the_existing_output_untouched() {
    let dir = scratch("killed");
    let (log, landmarks) = simulate(&dir, 6000, 3);
    let output = dir.join("out.mcap");
    std::fs::write(&output, b"precious").unwrap();
    let fresh = dir.join("fresh.mcap");
    for (target, delay_ms) in [(&output, 300u64), (&fresh, 300), (&output, 1000)] {
        let mut child = Command::new(BIN)
            .args([
                "run",
                s(&log),
                "-o",
                s(target),
                "--landmarks",
                s(&landmarks),
                "-q",
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill(); // SIGKILL
        let status = child.wait().unwrap();
        // it may have finished before the kill came (also just before it): then nothing was
        // killed, and the output is rightly replaced
        let finished = {
            use std::os::unix::process::ExitStatusExt;
            status.signal().is_none()
        };
        if finished {
            eprintln!("the run finished within {delay_ms} ms: nothing killed");
            continue;
        }
        assert_eq!(
            std::fs::read(&output).unwrap(),
            b"precious",
            "the existing output was touched"
        );
        assert!(!fresh.exists(), "a half file under the output name");
        // a killed process cannot clean up: its temporary file is hidden, next to the output
        for name in names_in(&dir) {
            if name.ends_with(".tmp") {
                assert!(
                    name.starts_with('.') && name.contains(".posefix-"),
                    "{name}"
                );
                let _ = std::fs::remove_file(dir.join(&name));
            }
        }
    }
    // and a run to the end replaces the output with a complete one
    let o = posefix(&[
        "run",
        s(&log),
        "-o",
        s(&output),
        "--landmarks",
        s(&landmarks),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    valid_output(&std::fs::read(&output).unwrap(), "output");
}

#[test]
fn refuses_to_write_over_its_input_through_a_link() {
    let dir = scratch("links");
    let (log, landmarks) = simulate(&dir, 50, 3);
    let before = std::fs::read(&log).unwrap();
    let link = dir.join("link.mcap");
    std::os::unix::fs::symlink(&log, &link).unwrap();
    let hard = dir.join("hard.mcap");
    std::fs::hard_link(&log, &hard).unwrap();
    for out in [&log, &link, &hard] {
        let o = posefix(&["run", s(&log), "-o", s(out), "--landmarks", s(&landmarks)]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("refusing to write the output over the input"),
            "{}",
            stderr(&o)
        );
    }
    // also with the link as the input
    let o = posefix(&["run", s(&link), "-o", s(&log), "--landmarks", s(&landmarks)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&log).unwrap(), before);
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
}

#[test]
fn refuses_to_write_mcap_to_a_terminal() {
    let dir = scratch("terminal");
    let (log, landmarks) = simulate(&dir, 20, 3);
    if !Path::new("/usr/bin/script").exists() {
        eprintln!("skipped: no script(1) to give posefix a terminal");
        return;
    }
    let cmd = format!("{BIN} run {} -o - --landmarks {}", s(&log), s(&landmarks));
    let o = Command::new("/usr/bin/script")
        .args(["-qec", &cmd, "/dev/null"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).into_owned() + &stderr(&o);
    if text.contains("script:") && o.status.code() != Some(1) {
        eprintln!("skipped: script(1) could not give posefix a terminal: {text}");
        return;
    }
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(
        text.contains("refusing to write binary MCAP to a terminal"),
        "{text}"
    );
    assert!(!text.contains("MCAP0"), "MCAP bytes reached the terminal");
}

// ---------------------------------------------------------------------------------------------
// 6. not MCAP, unreadable

#[test]
fn not_mcap_or_unreadable_input_exits_1_describing_it() {
    let dir = scratch("not-mcap");
    let landmarks = dir.join("landmarks.json");
    std::fs::write(&landmarks, synth::LANDMARKS_JSON).unwrap();
    let png = dir.join("picture.mcap");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap();
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let folder = dir.join("folder.mcap");
    std::fs::create_dir(&folder).unwrap();
    let missing = dir.join("missing.mcap");
    let output = dir.join("out.mcap");
    for (input, expect) in [
        (&png, "89 50 4E 47 0D 0A 1A 0A (\".PNG....\")"),
        (&empty, "nothing (the file is empty)"),
        (&missing, "cannot open input"),
    ] {
        let o = posefix(&[
            "run",
            s(input),
            "-o",
            s(&output),
            "--landmarks",
            s(&landmarks),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{}: {err}", input.display());
        assert!(
            err.contains(expect),
            "{}: expected `{expect}` in: {err}",
            input.display()
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!output.exists());
        if input != &missing {
            assert!(err.contains("is not an MCAP file"), "{err}");
        }
    }
    // a folder that cannot be read as a byte stream: given as stdin (an argument that is a
    // folder means a batch of the *.mcap inside, see below)
    let o = Command::new(BIN)
        .args(["run", "-", "-o", s(&output), "--landmarks", s(&landmarks)])
        .stdin(std::fs::File::open(&folder).unwrap())
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot read <stdin>") && err.contains("directory"),
        "{err}"
    );
    assert!(!output.exists());
    // a folder as the input is a batch: with no *.mcap inside, a usage error naming it
    let o = posefix(&[
        "run",
        s(&folder),
        "-o",
        s(&output),
        "--landmarks",
        s(&landmarks),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("folder.mcap"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(names_in(&dir).len(), 4, "{:?}", names_in(&dir));
}
