//! What the integration tests share, one module included by each test file as `mod support;`:
//!
//! * [`cli`]: running the `posefix` binary, scratch folders (its items are re-exported here);
//! * [`mcap_out`]: reading an output MCAP (messages, decoded topics, attachments);
//! * [`synth`]: a tiny synthetic ROS 2 log written with posefix's codec;
//! * [`rechunk`]: a log rewritten by the mcap crate in other chunks;
//! * [`mcap_json`]: the conformance suite's records from `.json` and from `.mcap`;
//! * [`lecture`]: the independent reference implementation of the lecture's algorithm;
//! * [`shared`]: finding `../shared` (the LEGO log, the conformance suite), skipping or failing;
//! * [`tool_available`], [`python_imports`]: the outside tools a test needs (python3 and its
//!   packages, evo), skipping or failing the same way.
//!
//! Each test file uses only some of it.

#![allow(dead_code)]

pub mod cli;
pub mod lecture;
pub mod mcap_json;
pub mod mcap_out;
pub mod rechunk;
pub mod shared;
pub mod synth;

/// Whether `program args` runs: an outside tool a test needs. When it does not, the test says
/// so and skips (the caller returns), unless the environment variable `require` is set, as CI
/// sets it: then a missing tool fails the test instead of passing as skipped. `hint` says what
/// to install.
pub fn tool_available(program: &str, args: &[&str], require: &str, hint: &str) -> bool {
    let ok = std::process::Command::new(program)
        .args(args)
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    let what = format!("{program} {}", args.join(" "));
    if !ok {
        assert!(
            std::env::var_os(require).is_none(),
            "{require} is set but `{what}` fails ({hint})"
        );
        eprintln!("skipping: `{what}` fails ({hint})");
    }
    ok
}

/// Whether python3 imports `modules` (`import a, b.c`), as [`tool_available`].
pub fn python_imports(modules: &str, require: &str, hint: &str) -> bool {
    tool_available(
        "python3",
        &["-c", &format!("import {modules}")],
        require,
        hint,
    )
}

/// The difference `a - b` of two headings, wrapped into [-pi, pi].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI {
        d - std::f64::consts::TAU
    } else {
        d
    }
}

// each test file uses a few of them
#[allow(unused_imports)]
pub use cli::{
    json_file, listing, posefix, posefix_exits, posefix_ok, posefix_outcome, python_json,
    python_ok, s, scratch, stderr, stdout, Outcome, TempDir,
};
