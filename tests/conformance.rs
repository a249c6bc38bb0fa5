//! MCAP conformance: every file of the official suite (`../shared/mcap-conformance`) must pass
//! through `posefix run` without loss.
//!
//! * `conformance_json_parser_self_check` reads each input `.mcap` directly and compares it with
//!   its `.json`; it checks this test's own reader/parser, independent of posefix.
//! * `conformance_posefix_passthrough` runs `posefix run IN -o OUT --landmarks L.json` on each
//!   file (none holds scans, so the run must finish with warnings: exit code 3) and compares OUT
//!   with the `.json`: header profile, schemas, channels, messages per channel (in order),
//!   attachments and metadata. Index/summary/statistics/chunk records are not compared.
//!
//! Both collect every failing file and report them all, grouped by kind, before failing.

mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use support::mcap_json::{compare, content_from_json_file, content_from_mcap_file};
use support::{mcap_json, shared};

const LANDMARKS_JSON: &str =
    r#"{"frame_id":"map","landmarks":[{"id":0,"x":1.0,"y":2.0,"diameter":0.05}]}"#;
/// Files in the conformance suite, as README.md states.
const CONFORMANCE_FILES: usize = 416;
/// Exit code of `posefix run` when it finished with warnings (here: "no scans").
const EXIT_WARNINGS: i32 = 3;
/// A single conformance file is tiny; anything slower than this is a hang.
const RUN_TIMEOUT: Duration = Duration::from_secs(60);

/// One failing file: its name relative to the suite, a kind for grouping, and the detail.
struct Failure {
    file: String,
    kind: String,
    detail: String,
}

/// The suite (`../shared/mcap-conformance`, see `support/shared.rs`), or None when `test` skips.
fn suite_dir(test: &str) -> Option<PathBuf> {
    shared::conformance(test)
}

fn collect_mcaps(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect_mcaps(&p, out);
        } else if p.extension().is_some_and(|x| x == "mcap") {
            out.push(p);
        }
    }
}

fn relative_name(root: &Path, file: &Path) -> String {
    file.strip_prefix(root)
        .unwrap_or(file)
        .display()
        .to_string()
}

fn truncate(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_owned()
    } else {
        let head: String = s.chars().take(max).collect();
        format!("{head}…")
    }
}

/// Runs `check` on every file with a few threads; returns the failures sorted by file name.
fn run_parallel<F>(root: &Path, files: &[PathBuf], check: F) -> Vec<Failure>
where
    F: Fn(&Path) -> Result<(), (String, String)> + Sync,
{
    let threads = std::thread::available_parallelism()
        .map_or(4, |n| n.get())
        .clamp(1, 8);
    let chunk = files.len().div_ceil(threads).max(1);
    let mut failures: Vec<Failure> = std::thread::scope(|s| {
        let handles: Vec<_> = files
            .chunks(chunk)
            .map(|part| {
                let check = &check;
                s.spawn(move || {
                    part.iter()
                        .filter_map(|f| {
                            check(f).err().map(|(kind, detail)| Failure {
                                file: relative_name(root, f),
                                kind,
                                detail,
                            })
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("worker thread panicked"))
            .collect()
    });
    failures.sort_by(|a, b| a.file.cmp(&b.file));
    failures
}

/// Prints all failures grouped by kind and panics if there are any.
fn report(test: &str, total: usize, failures: &[Failure], elapsed: Duration) {
    println!(
        "{test}: {} of {total} files pass, {} fail ({:.1} s)",
        total - failures.len(),
        failures.len(),
        elapsed.as_secs_f64()
    );
    if failures.is_empty() {
        return;
    }
    let mut groups: BTreeMap<&str, Vec<&Failure>> = BTreeMap::new();
    for f in failures {
        groups.entry(f.kind.as_str()).or_default().push(f);
    }
    let mut msg = format!(
        "{test}: {} of {total} conformance files fail\n",
        failures.len()
    );
    for (kind, list) in &groups {
        msg.push_str(&format!("\n== {kind}: {} files\n", list.len()));
        for f in list {
            msg.push_str(&format!("  {}: {}\n", f.file, truncate(&f.detail, 400)));
        }
    }
    panic!("{msg}");
}

fn json_for(mcap: &Path) -> PathBuf {
    mcap.with_extension("json")
}

fn compare_with_json(mcap_to_read: &Path, json: &Path) -> Result<(), (String, String)> {
    let expected = content_from_json_file(json)
        .map_err(|e| ("json".to_owned(), format!("{}: {e}", json.display())))?;
    let actual = content_from_mcap_file(mcap_to_read).map_err(|e| ("read".to_owned(), e))?;
    match compare(&expected, &actual) {
        None => Ok(()),
        Some(d) => Err((d.kind.to_owned(), d.detail)),
    }
}

#[test]
fn conformance_json_parser_self_check() {
    let Some(root) = suite_dir("conformance_json_parser_self_check") else {
        return;
    };
    let mut files = Vec::new();
    collect_mcaps(&root, &mut files);
    assert!(!files.is_empty(), "no .mcap files under {}", root.display());
    let start = Instant::now();
    let failures = run_parallel(&root, &files, |f| compare_with_json(f, &json_for(f)));
    report(
        "conformance_json_parser_self_check",
        files.len(),
        &failures,
        start.elapsed(),
    );
}

/// Runs `posefix run` on one file; returns its exit code, or a failure.
fn run_posefix(
    input: &Path,
    output: &Path,
    landmarks: &Path,
    log_stem: &Path,
) -> Result<i32, (String, String)> {
    let stdout_path = log_stem.with_extension("stdout");
    let stderr_path = log_stem.with_extension("stderr");
    let io_err = |e: std::io::Error| ("spawn".to_owned(), format!("cannot run posefix: {e}"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .arg("run")
        .arg(input)
        .arg("-o")
        .arg(output)
        .arg("--landmarks")
        .arg(landmarks)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&stdout_path).map_err(io_err)?)
        .stderr(std::fs::File::create(&stderr_path).map_err(io_err)?)
        .spawn()
        .map_err(io_err)?;
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().map_err(io_err)? {
            break st;
        }
        if start.elapsed() > RUN_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err((
                "timeout".to_owned(),
                format!("posefix run did not finish within {RUN_TIMEOUT:?}"),
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    match status.code() {
        Some(EXIT_WARNINGS) => Ok(EXIT_WARNINGS),
        code => {
            // Error lines say most; otherwise the last few lines of stderr.
            let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
            let errors: Vec<&str> = lines
                .iter()
                .copied()
                .filter(|l| l.to_lowercase().contains("error"))
                .collect();
            let shown = if errors.is_empty() {
                &lines[lines.len().saturating_sub(3)..]
            } else {
                &errors[..]
            };
            Err((
                format!(
                    "exit code {}",
                    code.map_or("none (signal)".to_owned(), |c| c.to_string())
                ),
                format!(
                    "expected exit code {EXIT_WARNINGS} (no scans); stderr: {}",
                    shown.join(" | ")
                ),
            ))
        }
    }
}

#[test]
fn conformance_posefix_passthrough() {
    let Some(root) = suite_dir("conformance_posefix_passthrough") else {
        return;
    };
    let mut files = Vec::new();
    collect_mcaps(&root, &mut files);
    assert!(!files.is_empty(), "no .mcap files under {}", root.display());
    // README.md: "All 416 files of the MCAP conformance suite pass through without loss"
    assert_eq!(
        files.len(),
        CONFORMANCE_FILES,
        "the suite under {} holds another number of files than README.md names",
        root.display()
    );

    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("conformance-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).expect("create temp dir");
    let landmarks = tmp.join("landmarks.json");
    std::fs::write(&landmarks, LANDMARKS_JSON).expect("write landmarks file");

    let start = Instant::now();
    let failures = run_parallel(&root, &files, |input| {
        let stem = relative_name(&root, input).replace(['/', '\\'], "__");
        let output = tmp.join(&stem);
        let log_stem = tmp.join(format!("{stem}.log"));
        run_posefix(input, &output, &landmarks, &log_stem)?;
        if !output.is_file() {
            return Err((
                "no output".to_owned(),
                format!(
                    "exit code {EXIT_WARNINGS} but {} was not written",
                    output.display()
                ),
            ));
        }
        compare_with_json(&output, &json_for(input))
    });
    let elapsed = start.elapsed();
    if failures.is_empty() {
        let _ = std::fs::remove_dir_all(&tmp);
    } else {
        println!("outputs and posefix logs kept in {}", tmp.display());
    }
    report(
        "conformance_posefix_passthrough",
        files.len(),
        &failures,
        elapsed,
    );
}

/// The comparison must notice a change in any compared field (guards against a vacuous check).
#[test]
fn conformance_comparison_detects_differences() {
    let Some(root) = suite_dir("conformance_comparison_detects_differences") else {
        return;
    };
    let pick = |rel: &str| {
        let mcap = root.join(rel);
        let expected = content_from_json_file(&json_for(&mcap)).expect("parse json");
        let actual = content_from_mcap_file(&mcap).expect("read mcap");
        assert!(
            compare(&expected, &actual).is_none(),
            "{rel} must match its own json"
        );
        (expected, actual)
    };
    type Mutation = fn(&mut mcap_json::Content);
    let cases: &[(&str, &str, Mutation)] = &[
        (
            "TenMessages/TenMessages-ch-chx-mx-rch-rsh-st-sum.mcap",
            "header",
            |c| c.header_profiles[0].push('x'),
        ),
        (
            "TenMessages/TenMessages-ch-chx-mx-rch-rsh-st-sum.mcap",
            "header",
            |c| c.header_profiles.push(String::new()),
        ),
        ("TenMessages/TenMessages-ch.mcap", "schemas", |c| {
            c.schemas[0].data.push(0)
        }),
        ("TenMessages/TenMessages-ch.mcap", "schemas", |c| {
            c.schemas[0].name.push('x')
        }),
        ("TenMessages/TenMessages-ch.mcap", "schemas", |c| {
            c.schemas.clear()
        }),
        ("TenMessages/TenMessages-ch.mcap", "channels", |c| {
            c.channels[0].topic.push('x')
        }),
        ("TenMessages/TenMessages-ch.mcap", "channels", |c| {
            c.channels[0].metadata.insert("k".into(), "v".into());
        }),
        ("TenMessages/TenMessages-ch.mcap", "channels", |c| {
            let mut extra = c.channels[0].clone();
            extra.id = 99;
            c.channels.push(extra);
        }),
        ("TenMessages/TenMessages-ch.mcap", "messages", |c| {
            c.messages.swap(1, 2)
        }),
        ("TenMessages/TenMessages-ch.mcap", "messages", |c| {
            c.messages[9].publish_time += 1
        }),
        ("TenMessages/TenMessages-ch.mcap", "messages", |c| {
            c.messages[3].log_time += 1
        }),
        ("TenMessages/TenMessages-ch.mcap", "messages", |c| {
            c.messages[3].sequence += 1
        }),
        ("TenMessages/TenMessages-ch.mcap", "messages", |c| {
            c.messages[0].data[0] ^= 1
        }),
        ("TenMessages/TenMessages-ch.mcap", "messages", |c| {
            c.messages.pop();
        }),
        (
            "OneSchemalessMessage/OneSchemalessMessage.mcap",
            "messages",
            |c| c.messages[0].channel_id = 7,
        ),
        ("OneAttachment/OneAttachment.mcap", "attachments", |c| {
            c.attachments[0].create_time += 1
        }),
        ("OneAttachment/OneAttachment.mcap", "attachments", |c| {
            c.attachments[0].media_type.push('x')
        }),
        ("OneAttachment/OneAttachment.mcap", "attachments", |c| {
            c.attachments[0].data.clear()
        }),
        ("OneAttachment/OneAttachment.mcap", "attachments", |c| {
            c.attachments.clear()
        }),
        ("OneMetadata/OneMetadata.mcap", "metadata", |c| {
            c.metadata[0].name.push('x')
        }),
        ("OneMetadata/OneMetadata.mcap", "metadata", |c| {
            c.metadata[0].metadata.insert("foo".into(), "baz".into());
        }),
        ("NoData/NoData.mcap", "metadata", |c| {
            c.metadata.push(mcap_json::Metadata {
                name: "m".into(),
                metadata: BTreeMap::new(),
            })
        }),
    ];
    for (i, (rel, kind, mutate)) in cases.iter().enumerate() {
        let (expected, mut actual) = pick(rel);
        mutate(&mut actual);
        let d = compare(&expected, &actual)
            .unwrap_or_else(|| panic!("case {i} ({rel}): change not detected"));
        assert_eq!(d.kind, *kind, "case {i} ({rel}): {d}");
    }
    // A repeated channel id with different content is a conflict.
    let (expected, mut actual) = pick("TenMessages/TenMessages-ch.mcap");
    let mut changed = actual.channels[0].clone();
    changed.message_encoding.push('x');
    actual.add_channel(changed);
    assert_eq!(
        compare(&expected, &actual).map(|d| d.kind),
        Some("conflict")
    );
}
