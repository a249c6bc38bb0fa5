//! Process-boundary tests of `posefix run IN... -o DIR`: folders and patterns, one output and
//! summary per log plus the total, a failed log among good ones, resuming (checked, not
//! assumed), `--force`, and name conflicts refused before anything runs.

mod support;

use support::synth;

use std::path::{Path, PathBuf};
use support::{json_file, listing, posefix, s, stderr};

fn scratch(name: &str) -> PathBuf {
    support::scratch("batch", name)
}
use std::time::SystemTime;

const SCANS: usize = 8;

/// Six logs: four in `logs/`, two in `logs/sub/`.
fn six_logs(dir: &Path) -> (PathBuf, Vec<String>) {
    let logs = dir.join("logs");
    std::fs::create_dir_all(logs.join("sub")).unwrap();
    let mut names = Vec::new();
    for i in 0..6 {
        let name = format!("run_{i:02}");
        let path = if i < 4 {
            logs.join(format!("{name}.mcap"))
        } else {
            logs.join("sub").join(format!("{name}.mcap"))
        };
        synth::write_log(&path, SCANS);
        names.push(name);
    }
    // not a log: left alone by the folder walk
    std::fs::write(logs.join("notes.txt"), "not a log\n").unwrap();
    (logs, names)
}

fn mtime(p: &Path) -> SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

fn expected_listing(names: &[String]) -> Vec<String> {
    let mut want: Vec<String> = names
        .iter()
        .flat_map(|n| [format!("{n}.mcap"), format!("{n}.summary.json")])
        .chain(["posefix-batch.json".to_string()])
        .collect();
    want.sort();
    want
}

fn assert_complete_batch(out: &Path, names: &[String]) {
    assert_eq!(listing(out), expected_listing(names), "{}", out.display());
    let total = json_file(&out.join("posefix-batch.json"));
    assert_eq!(total["logs"], 6, "{total:#}");
    assert_eq!(total["done"], 6, "{total:#}");
    assert_eq!(total["failed"], 0);
    assert_eq!(total["skipped"], 0);
    assert_eq!(total["exit_code"], 0);
    let mut corrected = 0;
    for n in names {
        let summary = json_file(&out.join(format!("{n}.summary.json")));
        assert!(
            summary["input"]
                .as_str()
                .unwrap()
                .ends_with(&format!("{n}.mcap")),
            "{summary:#}"
        );
        assert_eq!(
            summary["output"].as_str().unwrap(),
            s(&std::path::absolute(out.join(format!("{n}.mcap"))).unwrap())
        );
        assert_eq!(summary["scans"], SCANS);
        corrected += summary["scans_corrected"].as_u64().unwrap();
        let bytes = std::fs::read(out.join(format!("{n}.mcap"))).unwrap();
        assert!(bytes.ends_with(posefix::io::MAGIC));
    }
    assert!(corrected > 0);
    assert_eq!(total["scans"], 6 * SCANS as u64);
    assert_eq!(total["scans_corrected"], corrected);
    assert_eq!(total["per_log"].as_array().unwrap().len(), 6);
    for log in total["per_log"].as_array().unwrap() {
        assert_eq!(log["status"], "done", "{log:#}");
        assert_eq!(log["exit_code"], 0);
    }
}

#[test]
fn a_folder_or_patterns_give_one_output_and_summary_per_log_and_a_total() {
    let dir = scratch("folder");
    let (logs, names) = six_logs(&dir);

    let out = dir.join("out-folder");
    let o = posefix(&["run", s(&logs), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("posefix batch: 6 logs: 6 done"),
        "{}",
        stderr(&o)
    );
    assert_complete_batch(&out, &names);

    // patterns, expanded by posefix (no shell here); the logs reached twice count once
    let out = dir.join("out-glob");
    let top = format!("{}/*.mcap", s(&logs));
    let all = format!("{}/**/*.mcap", s(&logs));
    let o = posefix(&["run", &top, &all, "-o", s(&out), "--jobs", "3", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    assert_complete_batch(&out, &names);
    assert_eq!(json_file(&out.join("posefix-batch.json"))["jobs"], 3);

    // the bytes do not depend on how many logs run at once
    for n in &names {
        let a = std::fs::read(dir.join("out-folder").join(format!("{n}.mcap"))).unwrap();
        let b = std::fs::read(out.join(format!("{n}.mcap"))).unwrap();
        assert!(
            a == b,
            "{n}: outputs differ between --jobs 3 and the default"
        );
    }

    // one input file into an existing folder is a batch of one
    let one = dir.join("one");
    std::fs::create_dir(&one).unwrap();
    let first = logs.join("run_00.mcap");
    let o = posefix(&["run", s(&first), "-o", s(&one), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        listing(&one),
        ["posefix-batch.json", "run_00.mcap", "run_00.summary.json"]
    );
}

#[test]
fn a_corrupt_log_fails_alone_and_the_total_names_it() {
    let dir = scratch("corrupt");
    let (logs, names) = six_logs(&dir);
    std::fs::write(logs.join("broken.mcap"), "hello, world\n").unwrap();
    let out = dir.join("out");
    let o = posefix(&["run", s(&logs), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("broken.mcap") && e.contains("not an MCAP file"),
        "{e}"
    );
    assert!(e.contains("1 of 7 logs failed"), "{e}");
    // the six good ones are done, nothing is written for the broken one
    assert_eq!(listing(&out), expected_listing(&names));
    let total = json_file(&out.join("posefix-batch.json"));
    assert_eq!(
        (
            total["logs"].as_u64(),
            total["done"].as_u64(),
            total["failed"].as_u64()
        ),
        (Some(7), Some(6), Some(1))
    );
    assert_eq!(total["exit_code"], 1);
    assert_eq!(total["failures_by_reason"]["not_mcap"], 1, "{total:#}");
    let failed: Vec<&serde_json::Value> = total["per_log"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["status"] == "failed")
        .collect();
    assert_eq!(failed.len(), 1);
    assert!(failed[0]["input"]
        .as_str()
        .unwrap()
        .ends_with("broken.mcap"));
    assert_eq!(failed[0]["exit_code"], 1);
    let message = failed[0]["message"].as_str().unwrap();
    assert!(
        message.contains("broken.mcap") && message.contains("not an MCAP file"),
        "{message}"
    );

    // a rerun skips the six and tries the broken one again
    let o = posefix(&["run", s(&logs), "-o", s(&out), "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let total = json_file(&out.join("posefix-batch.json"));
    assert_eq!(
        (total["skipped"].as_u64(), total["failed"].as_u64()),
        (Some(6), Some(1))
    );
}

#[test]
fn a_rerun_skips_complete_logs_and_force_redoes_them() {
    let dir = scratch("resume");
    let (logs, names) = six_logs(&dir);
    let out = dir.join("out");
    let o = posefix(&["run", s(&logs), "-o", s(&out), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let files: Vec<PathBuf> = names
        .iter()
        .flat_map(|n| {
            [
                out.join(format!("{n}.mcap")),
                out.join(format!("{n}.summary.json")),
            ]
        })
        .collect();
    let before: Vec<SystemTime> = files.iter().map(|f| mtime(f)).collect();
    let first_total = json_file(&out.join("posefix-batch.json"));
    std::thread::sleep(std::time::Duration::from_millis(20));

    let o = posefix(&["run", s(&logs), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("already complete, skipped"),
        "{}",
        stderr(&o)
    );
    let total = json_file(&out.join("posefix-batch.json"));
    assert_eq!(
        (total["skipped"].as_u64(), total["done"].as_u64()),
        (Some(6), Some(0)),
        "{total:#}"
    );
    // the figures of the complete logs still add up
    assert_eq!(total["scans_corrected"], first_total["scans_corrected"]);
    for log in total["per_log"].as_array().unwrap() {
        assert_eq!(log["status"], "skipped");
    }
    let after: Vec<SystemTime> = files.iter().map(|f| mtime(f)).collect();
    assert_eq!(before, after, "a skipped log was written");

    let o = posefix(&["run", s(&logs), "-o", s(&out), "--force", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let total = json_file(&out.join("posefix-batch.json"));
    assert_eq!(
        (total["skipped"].as_u64(), total["done"].as_u64()),
        (Some(0), Some(6)),
        "{total:#}"
    );
    assert_eq!(total["per_log"][0]["redone_because"], "--force");
    for (f, t) in files.iter().zip(&before) {
        assert_ne!(mtime(f), *t, "{} not redone by --force", f.display());
    }
    assert_complete_batch(&out, &names);
}

#[test]
fn a_truncated_output_or_a_summary_of_another_file_is_redone() {
    let dir = scratch("damaged");
    let (logs, names) = six_logs(&dir);
    let out = dir.join("out");
    let o = posefix(&["run", s(&logs), "-o", s(&out), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let good = std::fs::read(out.join("run_00.mcap")).unwrap();

    // run_00: output cut short; run_01: its summary names another input; run_02: summary gone;
    // run_03: summary not JSON; run_04: the output lost messages the summary counts
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(out.join("run_00.mcap"))
        .unwrap();
    f.set_len(good.len() as u64 / 2).unwrap();
    drop(f);
    let path = out.join("run_01.summary.json");
    let mut summary = json_file(&path);
    summary["input"] = serde_json::Value::String(s(&logs.join("run_05.mcap")).to_string());
    std::fs::write(&path, serde_json::to_string_pretty(&summary).unwrap()).unwrap();
    std::fs::remove_file(out.join("run_02.summary.json")).unwrap();
    std::fs::write(out.join("run_03.summary.json"), "{\"input\": ").unwrap();
    let path = out.join("run_04.summary.json");
    let mut summary = json_file(&path);
    summary["messages_written"] =
        serde_json::json!(summary["messages_written"].as_u64().unwrap() + 1);
    std::fs::write(&path, serde_json::to_string_pretty(&summary).unwrap()).unwrap();

    let o = posefix(&["run", s(&logs), "-o", s(&out), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let total = json_file(&out.join("posefix-batch.json"));
    assert_eq!(
        (total["done"].as_u64(), total["skipped"].as_u64()),
        (Some(5), Some(1)),
        "{total:#}"
    );
    let log = |i: usize| {
        total["per_log"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| {
                l["input"]
                    .as_str()
                    .unwrap()
                    .ends_with(&format!("{}.mcap", names[i]))
            })
            .unwrap()
            .clone()
    };
    assert!(
        log(0)["redone_because"]
            .as_str()
            .unwrap()
            .contains("truncated"),
        "{:#}",
        log(0)
    );
    assert!(
        log(1)["redone_because"]
            .as_str()
            .unwrap()
            .contains("names the input"),
        "{:#}",
        log(1)
    );
    assert_eq!(log(2)["status"], "done");
    assert!(
        log(3)["redone_because"]
            .as_str()
            .unwrap()
            .contains("does not parse"),
        "{:#}",
        log(3)
    );
    assert!(
        log(4)["redone_because"]
            .as_str()
            .unwrap()
            .contains("messages"),
        "{:#}",
        log(4)
    );
    assert_eq!(log(5)["status"], "skipped");
    assert_eq!(std::fs::read(out.join("run_00.mcap")).unwrap(), good);
    assert_complete_batch_after_resume(&out, &names);
}

/// After a repairing rerun, one more rerun finds everything complete.
fn assert_complete_batch_after_resume(out: &Path, names: &[String]) {
    assert_eq!(listing(out), expected_listing(names));
    let logs_dir = out.parent().unwrap().join("logs");
    let o = posefix(&["run", s(&logs_dir), "-o", s(out), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json_file(&out.join("posefix-batch.json"))["skipped"], 6);
}

#[test]
fn two_inputs_of_the_same_name_are_a_usage_error_before_anything_runs() {
    let dir = scratch("conflict");
    for sub in ["a", "b"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        synth::write_log(&dir.join(sub).join("drive.mcap"), 3);
    }
    synth::write_log(&dir.join("a").join("other.mcap"), 3);
    let out = dir.join("out");
    let o = posefix(&["run", s(&dir.join("a")), s(&dir.join("b")), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("a/drive.mcap") && e.contains("b/drive.mcap") && e.contains("both write"),
        "{e}"
    );
    assert!(!out.exists(), "something ran");

    // other usage errors of a batch, also before anything runs
    let o = posefix(&[
        "run",
        s(&dir.join("a")),
        "-o",
        s(&out),
        "--summary",
        s(&dir.join("s.json")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--summary"), "{}", stderr(&o));
    let pattern = format!("{}/*.nothing", s(&dir));
    let o = posefix(&["run", &pattern, "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no file matches"), "{}", stderr(&o));
    let o = posefix(&[
        "run",
        s(&dir.join("a")),
        s(&dir.join("missing.mcap")),
        "-o",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing.mcap"), "{}", stderr(&o));
    // the output folder as the input folder would overwrite the inputs
    let o = posefix(&["run", s(&dir.join("a")), "-o", s(&dir.join("a"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("refusing"), "{}", stderr(&o));
    assert!(!out.exists(), "something ran");
}

/// The overall bar of a batch (logs done of the total, scans per second): drawn under a
/// terminal only, never with --quiet.
#[test]
fn a_batch_progress_bar_only_on_a_terminal() {
    let dir = scratch("progress");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for name in ["a", "b"] {
        synth::write_log(&logs.join(format!("{name}.mcap")), 10);
    }
    let out = dir.join("out");
    // stderr is a pipe here: no bar
    let o = posefix(&["run", s(&logs), "-o", s(&out), "--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("/2 logs"), "{}", stderr(&o));
    if std::process::Command::new("script")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("skipping the terminal half: `script` not found");
        return;
    }
    let run = |extra: &str| {
        let cmd = format!(
            "{} run {} -o {} --force {extra}",
            env!("CARGO_BIN_EXE_posefix"),
            s(&logs),
            s(&out)
        );
        let o = std::process::Command::new("script")
            .args(["-qec", &cmd, "/dev/null"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let shown = run("");
    assert!(
        shown.contains("/2 logs") && shown.contains("scans/s"),
        "{shown}"
    );
    // the logs' own lines still come through, above the bar
    assert!(shown.contains("scans"), "{shown}");
    assert!(!run("--quiet").contains("/2 logs"));
}

/// A batch that finished with warnings exits 3, or 0 with --warnings-ok (for `set -e`).
#[test]
fn warnings_ok_makes_a_batch_with_warnings_exit_0() {
    let dir = scratch("warnings-ok");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for name in ["a", "b"] {
        synth::write_log(&logs.join(format!("{name}.mcap")), 4);
    }
    let out = dir.join("out");
    // joint names that are not in the messages: every scan skipped, a warning per log
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            s(&logs),
            "-o",
            s(&out),
            "--force",
            "-q",
            "--left-joint",
            "l",
        ];
        args.extend(extra);
        posefix(&args)
    };
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let o = run(&["--warnings-ok"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json_file(&out.join("posefix-batch.json"))["exit_code"], 3);
}
