//! What the process-boundary tests share: running the `posefix` binary, its output as text,
//! and a fresh scratch folder per test.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the binary under test.
pub fn posefix(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args(args)
        .output()
        .expect("run posefix")
}

/// Runs the binary under test and requires it to succeed.
pub fn posefix_ok(args: &[&str]) -> Output {
    let o = posefix(args);
    assert!(o.status.success(), "posefix {args:?}: {}", stderr(&o));
    o
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh, empty folder `GROUP-NAME` for one test.
pub fn scratch(group: &str, name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{group}-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}
