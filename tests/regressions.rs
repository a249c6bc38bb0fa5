//! Inputs the fuzzers (`fuzz/`) found to crash posefix, minimised, with their bytes inline.
//! Each test runs the input the way its fuzz target did and checks that it now ends in an
//! error (or a result) without a panic and without an allocation out of proportion to it.

mod support;

use posefix::config::RunConfig;
use posefix::io::source::Source;
use posefix::landmarks::{parse_lecture, LandmarkMap};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use support::shared;

// ---------------------------------------------------------------------------------------------
// Peak heap use of the current thread (tests run in parallel threads, so per thread).

struct PerThreadPeak;

thread_local! {
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn grow(n: usize) {
    let _ = LIVE.try_with(|live| {
        live.set(live.get() + n);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(live.get())));
    });
}

fn shrink(n: usize) {
    let _ = LIVE.try_with(|live| live.set(live.get().saturating_sub(n)));
}

unsafe impl GlobalAlloc for PerThreadPeak {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        shrink(layout.size());
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            grow(new_size);
            shrink(layout.size());
        }
        p
    }
}

#[global_allocator]
static ALLOC: PerThreadPeak = PerThreadPeak;

/// Runs `f` and returns its value with the most heap this thread held on top of what it held
/// before.
fn peak_of<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let out = f();
    (out, PEAK.with(Cell::get).saturating_sub(base))
}

/// What reading a log may hold at most beyond the input itself: buffers of the reader, not a
/// length field's claim.
const READ_LIMIT: usize = 16 << 20;

/// The `mcap_read` target: read every record.
fn read_all(bytes: &[u8]) -> anyhow::Result<usize> {
    let reader = Box::new(std::io::Cursor::new(bytes.to_vec()));
    let mut source = Source::from_reader("regression".into(), reader, None)?;
    let mut n = 0;
    source.for_each_record(|_| -> anyhow::Result<()> {
        n += 1;
        Ok(())
    })?;
    Ok(n)
}

/// The `run_pipeline` target: `posefix run` with the lecture's landmarks.
fn run_pipeline(bytes: &[u8]) -> anyhow::Result<()> {
    let landmarks: LandmarkMap = parse_lecture(
        "L C 1291.0 1881.0 55.0\nL C 482.0 682.0 55.0\nL C 1191.0 747.0 55.0\n",
        "regression",
    )?;
    let dir = std::env::temp_dir().join(format!("posefix-regression-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let out = dir.join(format!("{:016x}.mcap", fxhash(bytes)));
    let reader = Box::new(std::io::Cursor::new(bytes.to_vec()));
    let mut source = Source::from_reader("regression".into(), reader, Some(bytes.len() as u64))?;
    let config = RunConfig {
        threads: 1,
        ..RunConfig::default()
    };
    let result = posefix::pipeline::run(&config, Some(landmarks), &mut source, &out).map(|_| ());
    let _ = std::fs::remove_file(&out);
    Ok(result?)
}

fn fxhash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100000001b3)
    })
}

// ---------------------------------------------------------------------------------------------
// mcap_read: a string length past the end of its record (mcap reserves the claimed length)

/// `fuzz/artifacts/mcap_read/oom-…`, minimised: the magic and a 4-byte Header record whose
/// profile string claims 0xffffff17 bytes. The mcap crate reserved the 4 GiB before noticing
/// the record is too short (libFuzzer: out-of-memory, malloc(4294901761)).
const HEADER_CLAIMING_4_GIB_PROFILE: &[u8] = &[
    0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a, // magic
    0x01, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // Header, 4 bytes
    0x17, 0xff, 0xff, 0xff, // profile length 0xffffff17, and nothing after it
];

/// The unminimised artifact: a conformance file (`OneMessage`) mutated so that its Channel
/// record's metadata map holds a string claiming 0x1fffffff bytes.
const CHANNEL_METADATA_STRING_CLAIMING_512_MIB: &[u8] = &[
    0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a, 0x01, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x03, 0x19, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x01, 0x00, 0x07, 0x00, 0x00, 0x00, 0x45, 0x78, 0x61, 0x6d, 0x70, 0x6c, 0x65, 0x01,
    0x00, 0x00, 0x00, 0x63, 0x03, 0x00, 0x00, 0x00, 0x04, 0x05, 0x06, 0x04, 0x26, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00, 0x07, 0x00, 0x00, 0x00, 0x65, 0x78, 0x61, 0x6d,
    0x70, 0x6c, 0x65, 0x01, 0x00, 0xff, 0xff, 0xff, 0x1f, 0x00, 0x00, 0x00, 0x03, 0x00, 0x00, 0x00,
    0x66, 0x6f, 0x6f, 0x03, 0x00, 0x00, 0x00, 0x62, 0x61, 0x72, 0x05, 0x19, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x01, 0x00, 0x0a, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x02, 0x03, 0x0f, 0x04, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x1f, 0xa1, 0x20, 0xfb, 0x04, 0x26, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x01, 0x00, 0x01, 0x00, 0x07, 0x00, 0x00, 0x00, 0x65, 0x78, 0x61, 0x6d, 0x70, 0x6c,
    0x65, 0x01, 0x00, 0x00, 0x00, 0x61, 0x0e, 0x00, 0x00, 0x00, 0x03, 0x00, 0x00, 0x00, 0x66, 0x6f,
    0x6f, 0x03, 0x00, 0x00, 0x00, 0x62, 0x61, 0x72, 0x02, 0x14, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x99, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x7f, 0xe7, 0x6a, 0x66, 0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a,
];

#[test]
fn mcap_read_header_claiming_a_4_gib_profile() {
    let (result, peak) = peak_of(|| read_all(HEADER_CLAIMING_4_GIB_PROFILE));
    let e = result.expect_err("a 4-byte Header cannot hold its profile");
    assert!(format!("{e:#}").contains("opcode 0x01"), "{e:#}");
    assert!(peak < READ_LIMIT, "reading held {peak} bytes");
}

#[test]
fn mcap_read_channel_metadata_string_claiming_512_mib() {
    let (result, peak) = peak_of(|| read_all(CHANNEL_METADATA_STRING_CLAIMING_512_MIB));
    let e = result.expect_err("the Channel record cannot hold its metadata");
    assert!(format!("{e:#}").contains("opcode 0x04"), "{e:#}");
    assert!(peak < READ_LIMIT, "reading held {peak} bytes");
}

#[test]
fn run_pipeline_on_the_oversized_string_inputs() {
    for bytes in [
        HEADER_CLAIMING_4_GIB_PROFILE,
        CHANNEL_METADATA_STRING_CLAIMING_512_MIB,
    ] {
        let (_result, peak) = peak_of(|| run_pipeline(bytes));
        assert!(peak < READ_LIMIT, "the pipeline held {peak} bytes");
    }
}

/// Every record type with a string, each claiming more bytes than its record holds, straight
/// through `parse_record`: an error, not an allocation.
#[test]
fn parse_record_rejects_every_string_past_the_end() {
    use mcap::records::op;
    let huge = 0xffff_fff0u32.to_le_bytes();
    let cases: Vec<(u8, Vec<u8>)> = vec![
        (op::HEADER, huge.to_vec()),
        (op::SCHEMA, [&[1, 0][..], &huge].concat()),
        (op::CHANNEL, [&[1, 0, 1, 0][..], &huge].concat()),
        // a channel with a metadata map whose value string claims too much
        (
            op::CHANNEL,
            [
                &[
                    1, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 16, 0, 0, 0, 1, 0, 0, 0, b'k',
                ][..],
                &huge,
            ]
            .concat(),
        ),
        (op::CHUNK, [&[0u8; 28][..], &huge].concat()),
        (
            op::CHUNK_INDEX,
            [&[0u8; 32][..], &[0, 0, 0, 0], &[0u8; 8], &huge].concat(),
        ),
        (op::ATTACHMENT, [&[0u8; 16][..], &huge].concat()),
        (
            op::ATTACHMENT_INDEX,
            [&[0u8; 40][..], &[0, 0, 0, 0], &huge].concat(),
        ),
        (op::METADATA, huge.to_vec()),
        (op::METADATA_INDEX, [&[0u8; 16][..], &huge].concat()),
    ];
    for (opcode, body) in cases {
        let (result, peak) =
            peak_of(|| posefix::io::source::parse_record(opcode, &body).map(|_| ()));
        assert!(result.is_err(), "opcode 0x{opcode:02x} parsed");
        assert!(
            peak < 1 << 20,
            "opcode 0x{opcode:02x}: parsing held {peak} bytes"
        );
    }
}

/// An Attachment record that ends right after its data length: the mcap crate sliced
/// `body[header_len..body.len() - 4]` and panicked (found while fixing the strings above; the
/// same check covers it).
#[test]
fn parse_record_attachment_without_room_for_its_crc() {
    use mcap::records::op;
    let mut body = vec![0u8; 16]; // log_time, create_time
    body.extend_from_slice(&[1, 0, 0, 0, b'a']); // name "a"
    body.extend_from_slice(&[0, 0, 0, 0]); // media_type ""
    body.extend_from_slice(&0u64.to_le_bytes()); // data length 0, then no CRC
    for cut in 0..=3 {
        let mut b = body.clone();
        b.extend(std::iter::repeat_n(0u8, cut));
        let result = std::panic::catch_unwind(|| {
            posefix::io::source::parse_record(op::ATTACHMENT, &b).is_err()
        });
        assert_eq!(result.ok(), Some(true), "{cut} bytes after the data length");
    }
    // with its 4 CRC bytes it parses
    body.extend_from_slice(&[0, 0, 0, 0]);
    assert!(posefix::io::source::parse_record(op::ATTACHMENT, &body).is_ok());
}

/// Valid records of every type with strings still parse (the check walks them as mcap does).
#[test]
fn parse_record_accepts_the_conformance_files() {
    let Some(dir) = shared::conformance("parse_record_accepts_the_conformance_files") else {
        return;
    };
    let mut files = 0;
    let mut stack = vec![dir];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "mcap") {
                let bytes = std::fs::read(&path).unwrap();
                read_all(&bytes).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                files += 1;
            }
        }
    }
    assert!(files > 0);
}

/// A FileDescriptorSet whose file has a syntax prost-reflect does not know (`file { syntax:
/// "x" }`) made prost-reflect 0.16.5 panic while it built its error (found by the fuzz targets
/// run_pipeline and foxglove_proto_decode). It is a rejected schema, named as such.
#[test]
fn a_protobuf_schema_with_an_unknown_syntax_is_rejected_not_a_panic() {
    const FDS: &[u8] = &[0x0a, 0x03, 0x62, 0x01, 0x78];
    let r = posefix::family::Codec::of_schema("foxglove.PoseInFrame", "protobuf", FDS);
    let Some(Err(rejected)) = r else {
        panic!("expected a rejected schema, found {r:?}");
    };
    assert!(
        rejected.reason.contains("syntax `x`"),
        "{}",
        rejected.reason
    );
}

/// The same schema in an 81-byte log: `posefix run` names the channel's schema in a warning
/// and exits 3, it does not panic (exit 101).
#[test]
fn a_log_with_that_schema_runs_to_the_end() {
    const LOG: &[u8] = &[
        0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a, 0x01, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x03, 0x2f, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x14, 0x00, 0x00, 0x00, 0x66, 0x6f, 0x78, 0x67, 0x6c,
        0x6f, 0x76, 0x65, 0x2e, 0x50, 0x6f, 0x73, 0x65, 0x49, 0x6e, 0x46, 0x72, 0x61, 0x6d, 0x65,
        0x08, 0x00, 0x00, 0x00, 0x70, 0x72, 0x6f, 0x74, 0x6f, 0x62, 0x75, 0x66, 0x05, 0x00, 0x00,
        0x00, 0x0a, 0x03, 0x62, 0x01, 0x78,
    ];
    let dir = support::scratch("regressions", "unknown-syntax");
    let input = dir.join("in.mcap");
    std::fs::write(&input, LOG).unwrap();
    let out = dir.join("out.mcap");
    let o = support::posefix(&["run", input.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", support::stderr(&o));
}

/// A foxglove.LaserScan whose angle span overflows (start and end near ±f64::MAX) has no usable
/// increment: rejected as a bad scan, as a ROS 2 scan with an infinite increment is.
#[test]
fn a_foxglove_scan_whose_angle_span_overflows_is_rejected() {
    let codec = posefix::family::Codec::of_schema("foxglove.LaserScan", "jsonschema", b"{}")
        .unwrap()
        .unwrap();
    let bad = codec.decode_scan(br#"{"start_angle":-1e308,"end_angle":1e308,"ranges":[0,0]}"#);
    assert!(bad.is_err(), "{bad:?}");
    let good = codec.decode_scan(br#"{"start_angle":-1,"end_angle":1,"ranges":[0,0,0]}"#);
    assert!(good.is_ok(), "{good:?}");
}
