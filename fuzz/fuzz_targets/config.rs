//! The TOML config parser on any UTF-8 text: no panics; a parsed config validates (or not)
//! without panicking; errors name a line within the text.
#![no_main]

use libfuzzer_sys::fuzz_target;
use posefix::config::RunConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match RunConfig::from_toml(text, "fuzz") {
        Ok(config) => {
            if config.validate().is_ok() {
                let _ = config.detect_params();
                let _ = config.align_params();
                let _ = config.robot();
                let _ = config.max_odom_gap_ns();
            }
        }
        Err(e) => {
            // line_column counts the line of a position at the very end too
            let lines = text.matches('\n').count() + 1;
            assert!(
                e.line <= lines,
                "error line {} past the {lines} lines: {e}",
                e.line
            );
            if e.line > 0 {
                assert!(e.column >= 1, "line without a column: {e}");
            }
            assert_eq!(e.source, "fuzz");
        }
    }
});
