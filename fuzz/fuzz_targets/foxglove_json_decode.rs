//! The Foxglove JSON decoders, the way `posefix run` reaches them: a `Codec` made from a
//! `jsonschema` Schema record (`Codec::of_schema`), then `decode_scan` (LaserScan) or `decode`
//! (PoseInFrame, PosesInFrame, FrameTransform, FrameTransforms), plus `json::decode` itself
//! for those and posefix.Alignment. The first byte picks the schema (`% 6`), the rest is the
//! message. Checks:
//! - no panic;
//! - the family decoder fails whenever `json::decode` does (it is built on it);
//! - a decoded message re-encodes (`json::encode`) to JSON that decodes to the same message
//!   (compared by `Debug`, so NaN compares equal to NaN and -0.0 differs from 0.0);
//! - a scan that decodes has a finite `angle_min` and `angle_increment` (non-zero for two
//!   beams or more), range_min 0, and the detector takes it without panicking;
//! - the decode holds at most `1024 · input + 1 MiB` of heap at once (a counting allocator):
//!   generous for serde_json's tree of `Value`s, far below what a length taken on trust costs.
#![no_main]

#[path = "common/heap.rs"]
mod heap;

use libfuzzer_sys::fuzz_target;
use posefix::codec::foxglove::{self as fx, json};
use posefix::core::detect::{detect, DetectParams};
use posefix::family::{Codec, Decoded, MessageKind};
use std::sync::OnceLock;

#[global_allocator]
static ALLOC: heap::Counting = heap::Counting;

/// The schemas posefix reads, then posefix.Alignment (json::decode only).
const NAMES: [&str; 6] = [
    fx::LASER_SCAN,
    fx::POSE_IN_FRAME,
    fx::POSES_IN_FRAME,
    fx::FRAME_TRANSFORM,
    fx::FRAME_TRANSFORMS,
    fx::ALIGNMENT,
];

/// The codecs of the first five names, from posefix's own JSON Schemas, made once.
fn codecs() -> &'static [Codec] {
    static CODECS: OnceLock<Vec<Codec>> = OnceLock::new();
    CODECS.get_or_init(|| {
        NAMES[..5]
            .iter()
            .map(|name| {
                let schema = json::schema(name).expect("posefix's own JSON Schema");
                Codec::of_schema(name, fx::JSON_SCHEMA_ENCODING, schema.as_bytes())
                    .expect("posefix reads this type")
                    .expect("posefix's own schema is accepted")
            })
            .collect()
    })
}

/// What the family decoder made of the message: `Some(ok?)`, `None` for Alignment.
fn family(which: usize, payload: &[u8]) -> Option<bool> {
    let codec = codecs().get(which)?;
    Some(if codec.kind == MessageKind::LaserScan {
        match codec.decode_scan(payload) {
            Ok(scan) => {
                let b = scan.beams;
                assert!(
                    b.angle_min.is_finite() && b.angle_increment.is_finite(),
                    "scan geometry not finite: {b:?}"
                );
                assert!(scan.ranges.len() < 2 || b.angle_increment != 0.0, "{b:?}");
                assert!(b.range_min == 0.0 && b.range_max >= b.range_min, "{b:?}");
                let _ = detect(&scan.ranges, &scan.beams, &DetectParams::default());
                true
            }
            Err(_) => false,
        }
    } else {
        match codec.decode(payload, ("", "")) {
            Ok(Decoded::Pose(_) | Decoded::Transforms(_)) => true,
            Ok(other) => panic!("{}: decoded as {other:?}", NAMES[which]),
            Err(_) => false,
        }
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&selector, payload)) = data.split_first() else {
        return;
    };
    let which = usize::from(selector) % NAMES.len();
    let name = NAMES[which];
    let ((fam, message), peak) =
        heap::measured(|| (family(which, payload), json::decode(name, payload)));
    let limit = 1024 * payload.len() + (1 << 20);
    assert!(
        peak <= limit,
        "{name}: decoding held {peak} heap bytes for a {}-byte message (limit {limit})",
        payload.len()
    );
    let Ok(message) = message else {
        assert_ne!(
            fam,
            Some(true),
            "{name}: the family decoder accepts what json::decode does not"
        );
        return;
    };
    assert_eq!(message.schema_name(), name);
    let once = json::encode(&message);
    let again = json::decode(name, &once).unwrap_or_else(|e| {
        panic!(
            "{name}: re-encoded message does not decode: {e}\n{}",
            String::from_utf8_lossy(&once)
        )
    });
    assert_eq!(
        format!("{message:?}"),
        format!("{again:?}"),
        "{name}: decode ∘ encode changes the message; encoded as {}",
        String::from_utf8_lossy(&once)
    );
});
