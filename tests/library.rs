//! The library's front door: `posefix::run` and `posefix::run_bytes` do what `posefix run` does.

mod support;

use support::{posefix_ok, scratch};

fn sample() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/sample.mcap")
}

#[test]
fn run_and_run_bytes_write_what_the_command_writes() {
    let dir = scratch("library", "run");
    let by_cli = dir.join("cli.mcap");
    let by_lib = dir.join("lib.mcap");
    posefix_ok(&[
        "run",
        sample().to_str().unwrap(),
        "-o",
        by_cli.to_str().unwrap(),
        "-q",
    ]);
    let config = posefix::RunConfig::default();
    let summary = posefix::run(&sample(), &by_lib, &config).unwrap();
    let cli_bytes = std::fs::read(&by_cli).unwrap();
    assert_eq!(std::fs::read(&by_lib).unwrap(), cli_bytes);
    assert_eq!(summary.scans, 300);
    assert!(summary.scans_corrected > 290, "{summary:?}");

    let input = std::fs::read(sample()).unwrap();
    let (in_memory, bytes) = posefix::run_bytes(&input, &config).unwrap();
    assert_eq!(
        bytes, cli_bytes,
        "the landmark attachment and ids come from the summary too"
    );
    assert_eq!(in_memory.scans_corrected, summary.scans_corrected);
    assert_eq!(in_memory.messages_written, summary.messages_written);
}

#[test]
fn a_config_changes_what_the_library_computes() {
    let input = std::fs::read(sample()).unwrap();
    let lecture = posefix::RunConfig {
        method: posefix::config::Method::Lecture,
        ..posefix::RunConfig::default()
    };
    let default = posefix::run_bytes(&input, &lecture).unwrap();
    let narrow = posefix::RunConfig {
        max_pair_distance: 0.01,
        ..lecture
    };
    let narrow = posefix::run_bytes(&input, &narrow).unwrap();
    assert!(narrow.0.scans_corrected < default.0.scans_corrected / 2);
    assert_ne!(narrow.1, default.1);
}

#[test]
fn bytes_that_are_not_mcap_are_named_as_such() {
    let e = posefix::run_bytes(b"hello, world", &posefix::RunConfig::default()).unwrap_err();
    assert!(format!("{e:#}").contains("is not an MCAP file"), "{e:#}");
}
