//! Ctrl-C (SIGINT) and SIGTERM during a run remove the temporary output
//! (`.NAME.posefix-PID.tmp`), and the process ends as the signal ends it. The run reads a big
//! simulated log from a pipe that is fed only half of it, so the signal always comes while
//! the temporary file exists and the run is under way (no timing involved: the test waits for
//! the file, then signals).

mod support;

use std::io::Write;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, Stdio};
use support::{posefix_ok, s, scratch};

fn big_log(dir: &Path) -> Vec<u8> {
    let log = dir.join("big.mcap");
    posefix_ok(&["simulate", "--scans", "3000", "--seed", "4", "-o", s(&log)]);
    std::fs::read(&log).unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    n.sort();
    n
}

fn signal_mid_run(signal: i32, name: &str) {
    let dir = scratch("signals", name);
    let bytes = big_log(&dir);
    let out_dir = dir.join("out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let out = out_dir.join("out.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args(["run", "-", "-o", s(&out), "-q"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let tmp = out_dir.join(format!(".out.mcap.posefix-{}.tmp", child.id()));
    let mut stdin = child.stdin.take().unwrap();
    // half the log, the pipe kept open: the run waits for the rest
    let feeder = std::thread::spawn(move || {
        stdin.write_all(&bytes[..bytes.len() / 2]).unwrap();
        stdin
    });
    let stdin = feeder.join().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !tmp.exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "no temporary output {} appeared",
            tmp.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
    let status = child.wait().unwrap();
    drop(stdin);
    assert_eq!(
        status.signal(),
        Some(signal),
        "{status:?}: ended by the signal"
    );
    assert!(!tmp.exists(), "{} left behind", tmp.display());
    assert_eq!(
        names(&out_dir),
        Vec::<String>::new(),
        "nothing left in the output folder"
    );
}

#[test]
fn sigterm_mid_run_removes_the_temporary_output() {
    signal_mid_run(libc::SIGTERM, "term");
}

#[test]
fn ctrl_c_mid_run_removes_the_temporary_output() {
    signal_mid_run(libc::SIGINT, "int");
}

/// A full disk names the file that could not be written (`/dev/full`: every write fails with
/// ENOSPC).
#[test]
fn a_full_disk_names_the_output() {
    if !Path::new("/dev/full").exists() {
        eprintln!("skipping: no /dev/full");
        return;
    }
    let dir = scratch("signals", "full");
    let input = dir.join("in.mcap");
    posefix_ok(&["simulate", "--scans", "50", "-o", s(&input)]);
    let o = support::posefix(&["run", s(&input), "-o", "/dev/full"]);
    assert_eq!(o.status.code(), Some(1));
    let e = support::stderr(&o);
    assert!(
        e.contains("cannot write /dev/full") && e.contains("No space left on device"),
        "{e}"
    );
}
