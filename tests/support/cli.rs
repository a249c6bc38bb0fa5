//! Running the `posefix` binary (as a `std::process::Output`, or as an [`Outcome`] of exit code
//! and text), and the folders tests write in: a fresh scratch folder per test under cargo's
//! target tmp dir (kept for a look afterwards), or a [`TempDir`] removed on drop.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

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

/// A JSON file (a summary, a batch report) parsed; panics naming the file.
pub fn json_file(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: not JSON: {e}", path.display()))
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

/// Runs `python3 ARGS` and requires it to succeed (its stderr in the message): a script of
/// `tests/python` or a `-c` one-liner, as an independent reader or writer.
pub fn python_ok<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    let o = Command::new("python3")
        .args(args)
        .output()
        .expect("run python3");
    let shown: Vec<_> = args.iter().map(|a| a.as_ref().to_string_lossy()).collect();
    assert!(o.status.success(), "python3 {shown:?}: {}", stderr(&o));
    o
}

/// [`python_ok`], its stdout parsed as JSON (what the independent readers print).
pub fn python_json<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> serde_json::Value {
    let o = python_ok(args);
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("python3 printed no JSON ({e}): {}", stdout(&o)))
}

/// The names in a folder, sorted.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

// ---------------------------------------------------------------- exit code and text

/// How a run of the binary ended: exit code, stdout and stderr as text.
pub struct Outcome {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs the binary with `args`: its exit code and text; panics if it cannot be started or was
/// killed by a signal.
pub fn posefix_outcome<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Outcome {
    let out = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args(args)
        .output()
        .expect("posefix starts");
    Outcome {
        code: out.status.code().expect("posefix exits normally"),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Runs the binary and asserts the exit code is one of `ok_codes`.
pub fn posefix_exits<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(
    args: &[S],
    ok_codes: &[i32],
) -> Outcome {
    let o = posefix_outcome(args);
    assert!(
        ok_codes.contains(&o.code),
        "posefix {args:?} exited with {} (expected one of {ok_codes:?})\nstdout:\n{}\nstderr:\n{}",
        o.code,
        o.stdout,
        o.stderr
    );
    o
}

// ---------------------------------------------------------------- temporary directories

/// A fresh directory under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(label: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!(
            "posefix-test-{label}-{}-{nanos}-{n}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir)
            .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        Self(dir)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
