//! posefix outputs read by the libraries Foxglove itself is built on: `tests/node/read_outputs.mjs`
//! opens them with `McapIndexedReader` (@mcap/core), reads every new channel in time order,
//! validates Foxglove JSON against @foxglove/schemas, decodes ROS 2 from the file's schema text
//! and protobuf from the file's FileDescriptorSet. `.ci/run` installs the packages
//! (`npm ci --prefix tests/node`) and sets POSEFIX_REQUIRE_NODE=1; elsewhere the test skips
//! when `node` or `tests/node/node_modules` is missing.

mod support;

use support::synth;

use std::path::{Path, PathBuf};
use std::process::Command;

const SCANS: usize = 6;

fn node_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("node")
}

fn node_available() -> bool {
    let node = Command::new("node")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    let modules = node_dir()
        .join("node_modules")
        .join("@mcap")
        .join("core")
        .is_dir();
    if !(node && modules) {
        let why = if node {
            "tests/node/node_modules is missing (npm ci --prefix tests/node)"
        } else {
            "node is not on PATH"
        };
        assert!(
            std::env::var_os("POSEFIX_REQUIRE_NODE").is_none(),
            "POSEFIX_REQUIRE_NODE is set but {why}"
        );
        eprintln!("skipping: {why}");
        return false;
    }
    true
}

/// A fresh scratch folder under cargo's target tmp dir.
fn scratch(name: &str) -> PathBuf {
    support::scratch("node", name)
}

fn run_posefix(input: &Path, output: &Path, family: Option<&str>) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_posefix"));
    cmd.args(["run", "-q"]).arg(input).arg("-o").arg(output);
    if let Some(f) = family {
        cmd.args(["--output-family", f]);
    }
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "posefix run {family:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn foxglove_readers_read_every_family() {
    if !node_available() {
        return;
    }
    let dir = scratch("node-readers");
    let input = dir.join("drive.mcap");
    synth::write_log(&input, SCANS);
    let mut outputs = Vec::new();
    for family in [None, Some("foxglove-json"), Some("foxglove-protobuf")] {
        let out = dir.join(format!("{}.mcap", family.unwrap_or("ros2")));
        run_posefix(&input, &out, family);
        outputs.push(out);
    }
    let o = Command::new("node")
        .arg(node_dir().join("read_outputs.mjs"))
        .args([
            "--expect",
            "/posefix/landmarks",
            "--expect",
            "/posefix/detections",
            "--expect",
            "/posefix/path",
        ])
        .args(&outputs)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success(),
        "read_outputs.mjs failed:\n{stdout}\n{stderr}"
    );
    let ok = stdout.lines().filter(|l| l.starts_with("ok ")).count();
    assert_eq!(ok, 3, "{stdout}");
    assert!(stdout.contains("3 passed, 0 failed"), "{stdout}");
}

#[test]
fn the_reader_fails_on_a_file_it_cannot_read() {
    if !node_available() {
        return;
    }
    let dir = scratch("node-readers-fail");
    let input = dir.join("drive.mcap");
    synth::write_log(&input, SCANS);
    // the input has none of posefix's channels: the reader must say so and exit non-zero
    let o = Command::new("node")
        .arg(node_dir().join("read_outputs.mjs"))
        .arg(&input)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("no channel /posefix/pose"), "{stderr}");
    // and a file that is not MCAP at all
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file").unwrap();
    let o = Command::new("node")
        .arg(node_dir().join("read_outputs.mjs"))
        .arg(&junk)
        .output()
        .unwrap();
    assert!(!o.status.success());
}
