//! Every ROS 2 message decoder posefix has, on any bytes. The first byte picks the decoder, the
//! rest is the CDR payload. Checks: no panic; a decoded message re-encodes to bytes that decode
//! to the same bytes again (encode ∘ decode is idempotent); and the decode never holds more
//! than `64 · input + 64 KiB` bytes of heap at once (a counting global allocator measures the
//! peak), so a length field cannot make it allocate what the input could not hold.
#![no_main]

use libfuzzer_sys::fuzz_target;
use posefix::codec::ros2::{
    Alignment, JointState, LaserScan, Message, Odometry, PointStamped, PoseStamped,
    PoseWithCovarianceStamped, TfMessage,
};
use posefix::family::ros2 as fam;
use posefix::family::MessageKind;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// Counts live heap bytes and their peak.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grow(n: usize) {
    let live = LIVE.fetch_add(n, Relaxed) + n;
    PEAK.fetch_max(live, Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            // the old and the new block both exist for a moment
            grow(new_size);
            LIVE.fetch_sub(layout.size(), Relaxed);
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Runs `f` and returns its value with the peak heap bytes it added.
fn measured<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = LIVE.load(Relaxed);
    PEAK.store(base, Relaxed);
    let out = f();
    (out, PEAK.load(Relaxed).saturating_sub(base))
}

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
