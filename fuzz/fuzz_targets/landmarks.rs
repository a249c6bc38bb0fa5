//! The landmark parsers on any UTF-8 text: no panics; errors point into the text; a parsed map
//! survives `to_json` → `parse_json` unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use posefix::error::ParseError;
use posefix::landmarks::{parse_auto, parse_csv, parse_json, parse_lecture, to_json, LandmarkMap};

fn check(text: &str, result: Result<LandmarkMap, ParseError>) {
    match result {
        Ok(map) => {
            let json = to_json(&map);
            let back = parse_json(&json, "fuzz-roundtrip")
                .unwrap_or_else(|e| panic!("to_json output does not parse: {e}\n{json}"));
            assert_eq!(back, map, "round trip changed the map\n{json}");
            assert_eq!(to_json(&back), json, "to_json is not stable");
        }
        Err(e) => {
            let lines = text.matches('\n').count() + 1;
            assert!(
                e.line <= lines,
                "error line {} past the {lines} lines: {e}",
                e.line
            );
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    check(text, parse_auto(text, "fuzz"));
    check(text, parse_json(text, "fuzz"));
    check(text, parse_csv(text, "fuzz"));
    check(text, parse_lecture(text, "fuzz"));
});
