//! The data beside the checkout that some tests read: `../shared/lego` (the lecture's LEGO log)
//! and `../shared/mcap-conformance` (the official MCAP conformance suite). `POSEFIX_SHARED=DIR`
//! reads them from `DIR` instead of `../shared`. Where they are missing a test says that it
//! skips, unless `POSEFIX_REQUIRE_SHARED` is set (`.ci/run` sets it): then it fails, naming the
//! path it looked for, so that a CI run without the data cannot pass as "ok".

use std::path::{Path, PathBuf};

/// The env var that names another folder than `../shared`.
pub const SHARED_VAR: &str = "POSEFIX_SHARED";
/// The env var that makes missing shared data a failure.
pub const REQUIRE_VAR: &str = "POSEFIX_REQUIRE_SHARED";

/// `$POSEFIX_SHARED`, else `../shared` beside the checkout.
pub fn root() -> PathBuf {
    match std::env::var_os(SHARED_VAR) {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("shared"),
    }
}

/// Whether missing shared data fails the tests.
pub fn required() -> bool {
    std::env::var_os(REQUIRE_VAR).is_some()
}

/// `ROOT/sub` when `ROOT/sub/marker` exists. Otherwise: fails when required, else says that
/// `test` skips and returns None.
pub fn dir(sub: &str, marker: &str, test: &str) -> Option<PathBuf> {
    let d = root().join(sub);
    let probe = d.join(marker);
    if probe.exists() {
        return Some(d);
    }
    assert!(
        !required(),
        "{REQUIRE_VAR} is set but {} is missing ({test} needs it; {SHARED_VAR}=DIR reads DIR instead of ../shared)",
        probe.display()
    );
    eprintln!(
        "skipping {test}: {} not found (set {SHARED_VAR}=DIR to read it elsewhere, {REQUIRE_VAR}=1 to fail instead)",
        probe.display()
    );
    None
}

/// The lecture's LEGO log, `../shared/lego`.
pub fn lego(test: &str) -> Option<PathBuf> {
    dir("lego", "robot4_scan.txt", test)
}

/// The MCAP conformance suite, `../shared/mcap-conformance`.
pub fn conformance(test: &str) -> Option<PathBuf> {
    dir("mcap-conformance", "OneMessage", test)
}
