//! The whole `posefix run` pipeline on any bytes, with a fixed landmark map. Errors are fine,
//! panics are not. The output goes into memory (`pipeline::run_into`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use posefix::config::RunConfig;
use posefix::io::source::Source;
use posefix::landmarks::{parse_lecture, LandmarkMap};
use std::sync::OnceLock;

/// The lecture's arena (millimetres in the lecture format).
const LANDMARKS: &str = "L C 1291.0 1881.0 55.0\nL C 482.0 682.0 55.0\nL C 1191.0 747.0 55.0\n\
                         L C 1693.0 1043.0 55.0\nL C 383.0 1458.0 55.0\nL C 1805.0 190.0 55.0\n";

fn landmarks() -> &'static LandmarkMap {
    static MAP: OnceLock<LandmarkMap> = OnceLock::new();
    MAP.get_or_init(|| parse_lecture(LANDMARKS, "fuzz").expect("the lecture's landmarks parse"))
}

fuzz_target!(|data: &[u8]| {
    let reader = Box::new(std::io::Cursor::new(data.to_vec()));
    let Ok(mut source) = Source::from_reader("fuzz".into(), reader, Some(data.len() as u64)) else {
        return;
    };
    let config = RunConfig {
        // one worker: a pool of all cores per input would only slow the fuzzer down
        threads: 1,
        ..RunConfig::default()
    };
    let peek =
        posefix::io::source::peek_summary_bytes(data, posefix::pipeline::LANDMARKS_ATTACHMENT);
    let out = Vec::with_capacity(data.len());
    let _ = posefix::pipeline::run_into(&config, Some(landmarks().clone()), peek, &mut source, out);
});
