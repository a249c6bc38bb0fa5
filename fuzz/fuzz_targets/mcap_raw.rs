//! The MCAP reader `posefix run` uses: `Source::for_each_raw` (posefix's own framing of the
//! top-level records, chunks undecompressed, the complete records at the start of a chunk cut
//! short salvaged), and what run then does with each record: `parse_record`, and for a chunk
//! `chunk::decompress` + `chunk::parse`. (`mcap_read` covers `for_each_record`, the mcap
//! crate's linear reader, which eval uses.) Checks:
//! - no panic, and `for_each_raw` returns `Ok` (a `Cursor` never fails, nor does the callback);
//! - it consumes no more than given, and at least the magic;
//! - every record is delivered with the offset it starts at, in order, its body exactly the
//!   bytes its header frames, except the records salvaged from a chunk cut short: those come
//!   last, as schema, channel or message records, with the chunk's offset;
//! - a clean end (`Ok(None)`) comes right after a footer and its closing magic, and a
//!   "stopped" message (`Ok(Some(_))`) otherwise;
//! - taking the body (`std::mem::take`, as run does with a chunk) leaves the next record intact.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mcap::records::op;
use posefix::io::chunk;
use posefix::io::source::{parse_record, Source};

fuzz_target!(|data: &[u8]| {
    let len = data.len() as u64;
    let reader = Box::new(std::io::Cursor::new(data.to_vec()));
    let Ok(mut source) = Source::from_reader("fuzz".into(), reader, Some(len)) else {
        return;
    };
    let mut next = 8u64; // where the next framed record must start
    let mut salvaging = false;
    let mut last_opcode = None;
    let mut count = 0usize;
    let result = source.for_each_raw(
        |opcode, body, offset| -> Result<(), posefix::io::source::SourceError> {
            count += 1;
            let at = usize::try_from(offset).expect("offset fits");
            assert!(
                offset < len,
                "record offset {offset} past the {len}-byte input"
            );
            if data[at] == opcode && !salvaging {
                // a framed record: header at `offset`, the body what its length frames
                assert_eq!(offset, next, "records out of order or skipped");
                let claimed = u64::from_le_bytes(data[at + 1..at + 9].try_into().unwrap());
                assert_eq!(
                    claimed,
                    body.len() as u64,
                    "body length is not the framed length"
                );
                assert_eq!(
                    &data[at + 9..at + 9 + body.len()],
                    &body[..],
                    "body is not the framed bytes"
                );
                next = offset + 9 + claimed;
            } else {
                // salvaged from a chunk cut short: after all the framed records, at the chunk
                assert_eq!(
                    data[at],
                    op::CHUNK,
                    "opcode {opcode:#04x} at {offset} is neither framed nor salvaged"
                );
                assert_eq!(offset, next, "salvaged records not at the chunk's offset");
                assert!(
                    matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE),
                    "salvaged {opcode:#04x}"
                );
                salvaging = true;
            }
            last_opcode = Some(opcode);
            // what run does with it
            if opcode == op::CHUNK {
                if let Ok(mcap::records::Record::Chunk { header, data }) =
                    parse_record(opcode, body)
                {
                    if let Ok(content) = chunk::decompress(&header, &data) {
                        let _ = chunk::parse(&content);
                    }
                }
            } else {
                let _ = parse_record(opcode, body);
            }
            if count % 2 == 0 {
                drop(std::mem::take(body));
            }
            Ok(())
        },
    );
    let stopped = result.expect("for_each_raw fails only on I/O or callback errors");
    let consumed = source.consumed();
    assert!(consumed <= len, "consumed {consumed} of {len} bytes");
    assert!(consumed >= 8, "consumed {consumed}: less than the magic");
    if stopped.is_none() {
        assert_eq!(
            last_opcode,
            Some(op::FOOTER),
            "a clean end without a footer"
        );
        assert!(!salvaging);
        assert_eq!(
            consumed,
            next + 8,
            "a clean end is the footer and the closing magic"
        );
        assert_eq!(&data[next as usize..consumed as usize], posefix::io::MAGIC);
    }
});
