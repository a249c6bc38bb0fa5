//! The Foxglove protobuf decoders, the way `posefix run` reaches them: a `Codec` made from a
//! `protobuf` Schema record (`Codec::of_schema`, which builds a `ProtoDecoder` from the
//! record's FileDescriptorSet), then `decode_scan` (LaserScan) or `decode` (PoseInFrame,
//! PosesInFrame, FrameTransform, FrameTransforms); and the `ProtoDecoder` itself for those and
//! posefix.Alignment: `decode` (the wire fast path for LaserScan and PoseInFrame when the schema
//! is laid out as posefix's own, else the general prost-reflect decoder), `decode_dynamic`
//! (always the general one) and the typed `decode_*` methods.
//!
//! Input: `selector, message` when `selector / 6` is even: the schema is posefix's own
//! (`proto::schema_data`); `selector, n (u16 LE), schema[n], message` when it is odd: the
//! schema data comes from the input (mutated FileDescriptorSets; an input whose schema is not
//! one posefix can decode stops there). `selector % 6` picks the message type.
//!
//! Checks:
//! - no panic;
//! - `decode` and `decode_dynamic` agree, result and error alike (compared by `Debug`, so NaN
//!   equals NaN): where the wire reader decodes, the general decoder decodes the same;
//! - the typed `decode_*` method agrees with `decode_dynamic`;
//! - the family decoder fails whenever `decode` does;
//! - a decoded message re-encodes (`proto::encode`, posefix's canonical proto3) to bytes that
//!   posefix's own decoder decodes to the same message;
//! - a scan that decodes has a finite `angle_min` and `angle_increment` (non-zero for two
//!   beams or more), and the detector takes it;
//! - decoding holds at most `1024 · input + 1 MiB` of heap at once (a counting allocator).
#![no_main]

#[path = "common/heap.rs"]
mod heap;

use libfuzzer_sys::fuzz_target;
use posefix::codec::foxglove::proto::{self, ProtoDecoder};
use posefix::codec::foxglove::{self as fx, DecodeError, Message};
use posefix::core::detect::{detect, DetectParams};
use posefix::family::{Codec, Decoded, MessageKind};
use std::sync::OnceLock;

#[global_allocator]
static ALLOC: heap::Counting = heap::Counting;

/// The schemas posefix reads, then posefix.Alignment (ProtoDecoder only: `Codec` does not
/// read it).
const NAMES: [&str; 6] = [
    fx::LASER_SCAN,
    fx::POSE_IN_FRAME,
    fx::POSES_IN_FRAME,
    fx::FRAME_TRANSFORM,
    fx::FRAME_TRANSFORMS,
    fx::ALIGNMENT,
];

fn own_schema(which: usize) -> &'static [u8] {
    proto::schema_data(NAMES[which]).expect("posefix's own FileDescriptorSet")
}

/// posefix's own decoders, made once.
fn builtin(which: usize) -> &'static ProtoDecoder {
    static DECODERS: OnceLock<Vec<ProtoDecoder>> = OnceLock::new();
    &DECODERS.get_or_init(|| {
        (0..NAMES.len())
            .map(|i| ProtoDecoder::new(NAMES[i], own_schema(i)).expect("posefix's own schema"))
            .collect()
    })[which]
}

/// The codecs of posefix's own schemas for the first five names, made once.
fn builtin_codec(which: usize) -> &'static Codec {
    static CODECS: OnceLock<Vec<Codec>> = OnceLock::new();
    &CODECS.get_or_init(|| {
        (0..5)
            .map(|i| {
                Codec::of_schema(NAMES[i], fx::PROTO_SCHEMA_ENCODING, own_schema(i))
                    .expect("posefix reads this type")
                    .expect("posefix's own schema is accepted")
            })
            .collect()
    })[which]
}

/// The typed method of the decoder's type, as a `Message`.
fn typed(d: &ProtoDecoder, which: usize, bytes: &[u8]) -> Result<Message, DecodeError> {
    match which {
        0 => d.decode_laser_scan(bytes).map(Message::LaserScan),
        1 => d.decode_pose_in_frame(bytes).map(Message::PoseInFrame),
        2 => d.decode_poses_in_frame(bytes).map(Message::PosesInFrame),
        3 => d.decode_frame_transform(bytes).map(Message::FrameTransform),
        4 => d
            .decode_frame_transforms(bytes)
            .map(Message::FrameTransforms),
        _ => d.decode_alignment(bytes).map(Message::Alignment),
    }
}

/// What the family decoder made of the message: `Some(ok?)`, `None` for Alignment.
fn family(codec: Option<&Codec>, payload: &[u8]) -> Option<bool> {
    let codec = codec?;
    Some(if codec.kind == MessageKind::LaserScan {
        match codec.decode_scan(payload) {
            Ok(scan) => {
                let b = scan.beams;
                assert!(
                    b.angle_min.is_finite() && b.angle_increment.is_finite(),
                    "scan geometry not finite: {b:?}"
                );
                assert!(scan.ranges.len() < 2 || b.angle_increment != 0.0, "{b:?}");
                let _ = detect(&scan.ranges, &scan.beams, &DetectParams::default());
                true
            }
            Err(_) => false,
        }
    } else {
        match codec.decode(payload, ("", "")) {
            Ok(Decoded::Pose(_) | Decoded::Transforms(_)) => true,
            Ok(other) => panic!("decoded as {other:?}"),
            Err(_) => false,
        }
    })
}

/// `decode`, `decode_dynamic` and the typed method on `bytes`; they must agree.
fn decode_all(d: &ProtoDecoder, which: usize, bytes: &[u8]) -> Result<Message, DecodeError> {
    let fast = d.decode(bytes);
    let general = d.decode_dynamic(bytes);
    let (f, g) = (format!("{fast:?}"), format!("{general:?}"));
    assert_eq!(f, g, "{}: decode and decode_dynamic disagree", NAMES[which]);
    let t = typed(d, which, bytes);
    assert_eq!(
        format!("{t:?}"),
        g,
        "{}: the typed decoder disagrees",
        NAMES[which]
    );
    fast
}

fuzz_target!(|data: &[u8]| {
    let Some((&selector, rest)) = data.split_first() else {
        return;
    };
    let which = usize::from(selector) % NAMES.len();
    let name = NAMES[which];
    let from_input = (selector as usize / NAMES.len()) % 2 == 1;
    let input_codec;
    let input_decoder;
    let (decoder, codec, payload): (&ProtoDecoder, Option<&Codec>, &[u8]) = if from_input {
        let Some((n, rest)) = rest.split_first_chunk::<2>() else {
            return;
        };
        let n = usize::from(u16::from_le_bytes(*n)).min(rest.len());
        let (schema, payload) = rest.split_at(n);
        // the same decoder Codec::of_schema builds, for the typed methods and Alignment
        let Ok(d) = ProtoDecoder::new(name, schema) else {
            if which < 5 {
                let c = Codec::of_schema(name, fx::PROTO_SCHEMA_ENCODING, schema);
                assert!(
                    matches!(c, Some(Err(_))),
                    "{name}: Codec accepts a schema ProtoDecoder rejects"
                );
            }
            return;
        };
        input_decoder = d;
        input_codec = (which < 5).then(|| {
            Codec::of_schema(name, fx::PROTO_SCHEMA_ENCODING, schema)
                .expect("posefix reads this type")
                .expect("Codec accepts a schema ProtoDecoder accepts")
        });
        (&input_decoder, input_codec.as_ref(), payload)
    } else {
        (
            builtin(which),
            (which < 5).then(|| builtin_codec(which)),
            rest,
        )
    };

    let ((fam, message), peak) =
        heap::measured(|| (family(codec, payload), decode_all(decoder, which, payload)));
    let limit = 1024 * data.len() + (1 << 20);
    assert!(
        peak <= limit,
        "{name}: decoding held {peak} heap bytes for a {}-byte input (limit {limit})",
        data.len()
    );
    let Ok(message) = message else {
        assert_ne!(
            fam,
            Some(true),
            "{name}: the family decoder accepts what decode does not"
        );
        return;
    };
    assert_eq!(message.schema_name(), name);
    let once = proto::encode(&message);
    let again = decode_all(builtin(which), which, &once)
        .unwrap_or_else(|e| panic!("{name}: re-encoded message does not decode: {e}"));
    assert_eq!(
        format!("{message:?}"),
        format!("{again:?}"),
        "{name}: decode ∘ encode changes the message"
    );
});
