//! Every ROS 2 message decoder posefix has, on any bytes. The first byte picks the decoder, the
//! rest is the CDR payload. Checks: no panic; a decoded message re-encodes to bytes that decode
//! to the same bytes again (encode ∘ decode is idempotent); and the decode never holds more
//! than `64 · input + 64 KiB` bytes of heap at once (a counting global allocator measures the
//! peak), so a length field cannot make it allocate what the input could not hold.
#![no_main]

#[path = "common/heap.rs"]
mod heap;

use heap::measured;
use libfuzzer_sys::fuzz_target;
use posefix::codec::ros2::{
    Alignment, JointState, LaserScan, Message, Odometry, PointStamped, PoseStamped,
    PoseWithCovarianceStamped, TfMessage,
};
use posefix::family::ros2 as fam;
use posefix::family::MessageKind;

#[global_allocator]
static ALLOC: heap::Counting = heap::Counting;

/// encode ∘ decode is idempotent: once a payload has been decoded, its re-encoding decodes and
/// re-encodes to the same bytes (compared as bytes, so NaN fields compare too).
fn round_trip<M: Message>(payload: &[u8]) {
    if let Ok(m) = M::decode(payload) {
        let once = m.encode();
        let again = M::decode(&once)
            .unwrap_or_else(|e| panic!("{}: re-encoded message does not decode: {e}", M::TYPE_NAME))
            .encode();
        assert_eq!(once, again, "{}: encode/decode not stable", M::TYPE_NAME);
    }
}

fn decode(selector: u8, payload: &[u8]) {
    match selector % 13 {
        0 => round_trip::<LaserScan>(payload),
        1 => round_trip::<JointState>(payload),
        2 => round_trip::<Odometry>(payload),
        3 => round_trip::<PointStamped>(payload),
        4 => round_trip::<PoseStamped>(payload),
        5 => round_trip::<PoseWithCovarianceStamped>(payload),
        6 => round_trip::<TfMessage>(payload),
        7 => round_trip::<Alignment>(payload),
        8 => {
            if let Ok(scan) = fam::decode_scan(payload) {
                let b = scan.beams;
                assert!(b.angle_min.is_finite() && b.angle_increment.is_finite());
                assert!(b.angle_increment != 0.0);
                assert!(b.range_min >= 0.0 && b.range_max >= b.range_min);
                // the detector accepts whatever decode_scan accepts
                let _ = posefix::core::detect::detect(
                    &scan.ranges,
                    &scan.beams,
                    &posefix::core::detect::DetectParams::default(),
                );
            }
        }
        9 => {
            let _ = fam::decode_odometry(payload);
        }
        10 => {
            let _ = fam::decode_wheels(payload, "wheel_left_joint", "wheel_right_joint");
        }
        11 => {
            let _ = fam::decode_pose_with_covariance(payload);
        }
        _ => {
            let _ = fam::decode_truth(MessageKind::PointStamped, payload);
            let _ = fam::decode_truth(MessageKind::PoseStamped, payload);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&selector, payload)) = data.split_first() else {
        return;
    };
    let ((), peak) = measured(|| decode(selector, payload));
    let limit = 64 * payload.len() + 64 * 1024;
    assert!(
        peak <= limit,
        "decoder {} held {peak} heap bytes for a {}-byte payload (limit {limit})",
        selector % 13,
        payload.len()
    );
});
