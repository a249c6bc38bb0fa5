//! Process-boundary tests of the `posefix` binary: exit codes, error messages a user can act
//! on, flags over config file over defaults, and that a failed run leaves no output.

mod support;

use support::synth;

use std::path::PathBuf;
use std::process::Command;
use support::{json_file, posefix, s, stderr};

fn scratch(name: &str) -> PathBuf {
    support::scratch("cli", name)
}

#[test]
fn corrects_a_synthetic_log_and_exits_0() {
    let dir = scratch("ok");
    let (input, output, summary) = (
        dir.join("in.mcap"),
        dir.join("out.mcap"),
        dir.join("s.json"),
    );
    synth::write_log(&input, 20);
    // the odometry errs by 5 %, beyond the 2 % the robust method's motion model assumes by
    // default: the run says so
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--summary",
        s(&summary),
        "--odom-noise-distance",
        "0.05",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j = json_file(&summary);
    assert_eq!(j["scans"], 20);
    assert_eq!(j["scans_corrected"], 20, "{j}");
    // the odometry is 5 % short (up to 9.5 cm at the end); the correction removes most of it
    let corrected = j["error_corrected"]["max"].as_f64().unwrap();
    let odometry = j["error_odometry"]["max"].as_f64().unwrap();
    assert!(
        odometry > 0.09 && corrected < 0.03,
        "corrected {corrected} odometry {odometry}"
    );
    // no temporary file is left next to the output
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn usage_errors_exit_2() {
    let o = posefix(&["run", "in.mcap"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--output"), "{}", stderr(&o));
    let o = posefix(&["run", "in.mcap", "-o", "x.mcap", "--initial-pose", "1,2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("X,Y,YAW"), "{}", stderr(&o));
}

#[test]
fn missing_and_non_mcap_inputs_exit_1_naming_the_file() {
    let dir = scratch("bad-input");
    let out = dir.join("out.mcap");
    let o = posefix(&["run", s(&dir.join("nope.mcap")), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope.mcap"), "{}", stderr(&o));

    let text = dir.join("notes.mcap");
    std::fs::write(&text, "hello, world\n").unwrap();
    let o = posefix(&["run", s(&text), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("not an MCAP file") && e.contains("68 65 6C 6C 6F"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn a_bad_landmarks_file_names_line_and_column_and_writes_nothing() {
    let dir = scratch("bad-landmarks");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 3);
    let lm = dir.join("map.csv");
    std::fs::write(&lm, "x,y\n1.0,2.0\n3.0,abc\n").unwrap();
    let o = posefix(&["run", s(&input), "-o", s(&output), "--landmarks", s(&lm)]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("map.csv:3:5"), "{e}");
    assert!(e.contains("abc"), "{e}");
    assert!(!output.exists());
}

#[test]
fn a_bad_config_names_line_and_column_and_writes_nothing() {
    let dir = scratch("bad-config");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 3);
    let cfg = dir.join("posefix.toml");
    std::fs::write(&cfg, "mode = \"track\"\ndepth_jmp = 0.2\n").unwrap();
    let o = posefix(&["run", s(&input), "-o", s(&output), "--config", s(&cfg)]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("posefix.toml:2:1") && e.contains("depth_jmp"),
        "{e}"
    );
    assert!(!output.exists());

    std::fs::write(&cfg, "max_pair_distance = -1.0\n").unwrap();
    let o = posefix(&["run", s(&input), "-o", s(&output), "--config", s(&cfg)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("max_pair_distance"), "{}", stderr(&o));
}

#[test]
fn flags_override_the_config_file() {
    let dir = scratch("override");
    let (input, output, summary) = (
        dir.join("in.mcap"),
        dir.join("out.mcap"),
        dir.join("s.json"),
    );
    synth::write_log(&input, 5);
    let cfg = dir.join("posefix.toml");
    // pairing radius too small for anything to pair
    std::fs::write(&cfg, "method = \"lecture\"\nmax_pair_distance = 0.000001\n").unwrap();
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--config",
        s(&cfg),
        "--summary",
        s(&summary),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json_file(&summary)["scans_corrected"], 0);
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--config",
        s(&cfg),
        "--max-pair-distance",
        "0.4",
        "--summary",
        s(&summary),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(json_file(&summary)["scans_corrected"], 5);
}

#[test]
fn no_landmark_map_is_a_clear_error() {
    let dir = scratch("no-map");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 3);
    // copy the log without its attachment
    let bytes = std::fs::read(&input).unwrap();
    let stripped = dir.join("stripped.mcap");
    {
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(std::io::BufWriter::new(
                std::fs::File::create(&stripped).unwrap(),
            ))
            .unwrap();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            w.write(&m.unwrap()).unwrap();
        }
        w.finish().unwrap();
    }
    let o = posefix(&["run", s(&stripped), "-o", s(&output)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no landmark map") && stderr(&o).contains("--landmarks"),
        "{}",
        stderr(&o)
    );
    assert!(!output.exists());
}

#[test]
fn refuses_to_overwrite_its_input() {
    let dir = scratch("overwrite");
    let input = dir.join("in.mcap");
    synth::write_log(&input, 3);
    let before = std::fs::read(&input).unwrap();
    let link = dir.join("link.mcap");
    std::fs::hard_link(&input, &link).unwrap();
    for out in [&input, &link] {
        let o = posefix(&["run", s(&input), "-o", s(out)]);
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("refusing"), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&input).unwrap(), before);
}

#[test]
fn scans_without_odometry_are_skipped_and_counted() {
    let dir = scratch("no-odom");
    let (input, output, summary) = (
        dir.join("in.mcap"),
        dir.join("out.mcap"),
        dir.join("s.json"),
    );
    synth::write_log(&input, 4);
    // an explicit odometry topic that carries nothing we can use
    let o = posefix(&["run", s(&input), "-o", s(&output), "--odom-topic", "/nope"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nope"), "{}", stderr(&o));
    // joint names that are not in the messages: every joint state is a bad record, every scan skipped
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--left-joint",
        "l",
        "--summary",
        s(&summary),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let j = json_file(&summary);
    assert_eq!(j["skipped"]["bad_odometry"], 4, "{j}");
    assert_eq!(j["scans_corrected"], 0);
    assert!(output.exists(), "the copy is still written");
    // --warnings-ok: the same run exits 0 for `set -e` scripts, still saying what was skipped
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--left-joint",
        "l",
        "--warnings-ok",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("skipped"), "{}", stderr(&o));
    // and an error is still an error
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--odom-topic",
        "/nope",
        "--warnings-ok",
    ]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn summary_dash_writes_the_json_to_stdout() {
    let dir = scratch("summary-stdout");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 6);
    let o = posefix(&["run", s(&input), "-o", s(&output), "--summary", "-"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["scans_corrected"], 6, "{j}");
    assert_eq!(j["output"], s(&output));
    // the log still goes to stderr, and no file named `-` is made
    assert!(stderr(&o).contains("scans"), "{}", stderr(&o));
    assert!(!std::path::Path::new("-").exists());
    // both on stdout: a usage error, before anything is written
    let o = posefix(&["run", s(&input), "-o", "-", "--summary", "-"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--summary - and -o -"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn pipes_in_and_out_give_the_same_bytes_as_files() {
    let dir = scratch("pipe");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 8);
    let o = posefix(&["run", s(&input), "-o", s(&output), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let piped = Command::new(env!("CARGO_BIN_EXE_posefix"))
        .args(["run", "-", "-o", "-", "-q"])
        .stdin(std::fs::File::open(&input).unwrap())
        .output()
        .unwrap();
    assert_eq!(piped.status.code(), Some(0), "{}", stderr(&piped));
    assert_eq!(piped.stdout, std::fs::read(&output).unwrap());
}

#[test]
fn only_new_writes_a_side_file_with_just_the_new_channels() {
    let dir = scratch("side");
    let (input, output) = (dir.join("in.mcap"), dir.join("side.mcap"));
    synth::write_log(&input, 6);
    let o = posefix(&["run", s(&input), "-o", s(&output), "--only-new", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bytes = std::fs::read(&output).unwrap();
    let mut topics: Vec<String> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap().channel.topic.clone())
        .collect();
    topics.dedup();
    topics.sort();
    topics.dedup();
    assert_eq!(
        topics,
        [
            "/posefix/alignment",
            "/posefix/detections",
            "/posefix/landmarks",
            "/posefix/odometry",
            "/posefix/path",
            "/posefix/pose",
            "/tf"
        ]
    );
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // pose, tf, alignment, detections and odometry per scan, a path segment from the second
    // scan on, the landmark map once
    assert_eq!(summary.stats.unwrap().message_count, 5 * 6 + 5 + 1);
}

#[test]
fn a_progress_bar_only_on_a_terminal() {
    let dir = scratch("progress");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 30);
    // stderr is a pipe here: no bar
    let o = posefix(&["run", s(&input), "-o", s(&output)]);
    assert!(!stderr(&o).contains("scans/s"), "{}", stderr(&o));
    // under a pseudo-terminal (util-linux `script`), the bar is drawn; --quiet removes it
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipping the terminal half: `script` not found");
        return;
    }
    let run = |extra: &str| {
        let cmd = format!(
            "{} run {} -o {} {extra}",
            env!("CARGO_BIN_EXE_posefix"),
            s(&input),
            s(&output)
        );
        let o = Command::new("script")
            .args(["-qec", &cmd, "/dev/null"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    assert!(run("").contains("scans/s"));
    assert!(!run("--quiet").contains("scans/s"));
}

#[test]
fn compression_of_the_new_chunks_changes_no_message() {
    let dir = scratch("compression");
    let input = dir.join("in.mcap");
    synth::write_log(&input, 20);
    let mut decoded = Vec::new();
    for c in ["zstd", "lz4", "none"] {
        let output = dir.join(format!("{c}.mcap"));
        let o = posefix(&[
            "run",
            s(&input),
            "-o",
            s(&output),
            "--only-new",
            "-q",
            "--compression",
            c,
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let bytes = std::fs::read(&output).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let names: std::collections::BTreeSet<&str> = summary
            .chunk_indexes
            .iter()
            .map(|i| i.compression.as_str())
            .collect();
        let want = if c == "none" { "" } else { c };
        assert_eq!(names.into_iter().collect::<Vec<_>>(), [want], "{c}");
        let messages: Vec<(String, u64, Vec<u8>)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.topic.clone(), m.log_time, m.data.into_owned())
            })
            .collect();
        assert!(messages.len() >= 4 * 20, "{} messages", messages.len());
        decoded.push(messages);
    }
    assert!(decoded[0] == decoded[1] && decoded[0] == decoded[2]);
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&dir.join("x.mcap")),
        "--compression",
        "brotli",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_device_or_pipe_as_output_is_written_not_replaced() {
    let dir = scratch("device-output");
    let input = dir.join("in.mcap");
    synth::write_log(&input, 6);
    // a link to the process's stdout, as /dev/stdout is (made here, so that a regression
    // replaces this link and not the machine's /dev/stdout)
    let link = dir.join("stdout");
    std::os::unix::fs::symlink("/proc/self/fd/1", &link).unwrap();
    let dash = posefix(&["run", s(&input), "-o", "-", "-q"]);
    let dev = posefix(&["run", s(&input), "-o", s(&link), "-q"]);
    assert_eq!(dev.status.code(), Some(0), "{}", stderr(&dev));
    assert!(dash.stdout.len() > 1000);
    assert!(
        dev.stdout == dash.stdout,
        "-o {} differs from -o -",
        link.display()
    );
    let meta = std::fs::symlink_metadata(&link).unwrap();
    assert!(
        meta.file_type().is_symlink(),
        "the link was replaced by a file"
    );
}

/// The hard-case flags of `posefix simulate` are the library's options, and `run` takes the log.
#[test]
fn simulate_flags_for_the_hard_cases() {
    use posefix::simulate::{write_simulation, SimulateOptions};
    let dir = scratch("simulate-hard");
    let (cli, lib, out) = (
        dir.join("cli.mcap"),
        dir.join("lib.mcap"),
        dir.join("out.mcap"),
    );
    let args = [
        "simulate",
        "-o",
        s(&cli),
        "--scans",
        "60",
        "--beams",
        "660",
        "--fov",
        "4.18879",
        "--landmarks",
        "12",
        "--people",
        "2",
        "--clutter",
        "4",
        "--heading-jumps",
        "0.5",
        "--heading-jump-max",
        "0.2",
        "--slips",
        "0.5",
        "--slip-max",
        "0.1",
        "--kidnap-at",
        "30",
        "--kidnap-fraction",
        "0.25",
        "--arena-width",
        "9",
        "--arena-height",
        "7",
    ];
    let o = posefix(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("2 people, 4 clutter") && stderr(&o).contains("kidnapped at 3.000 s"),
        "{}",
        stderr(&o)
    );
    let options = SimulateOptions {
        scans: 60,
        beams: 660,
        fov: 4.18879,
        landmarks: 12,
        people: 2,
        clutter: 4,
        heading_jump_rate: 0.5,
        heading_jump_max: 0.2,
        slip_rate: 0.5,
        slip_max: 0.1,
        kidnap_at: Some(30),
        kidnap_fraction: 0.25,
        arena_width: 9.0,
        arena_height: 7.0,
        ..SimulateOptions::default()
    };
    write_simulation(&options, &lib).unwrap();
    assert_eq!(std::fs::read(&cli).unwrap(), std::fs::read(&lib).unwrap());
    let o = posefix(&["run", s(&cli), "-o", s(&out), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));

    // flags that do not go together, and values out of range
    let o = posefix(&["simulate", "-o", s(&lib), "--fov", "1", "--fov-deg", "60"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = posefix(&["simulate", "-o", s(&lib), "--kidnap-fraction", "0.5"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = posefix(&[
        "simulate",
        "-o",
        s(&lib),
        "--scans",
        "10",
        "--kidnap-at",
        "10",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("kidnap"), "{}", stderr(&o));
}

/// `posefix verify`: the one definition of a complete output (what a batch's resume and the Ray
/// integration check), by the run's summary or a message count.
#[test]
fn verify_says_whether_an_output_is_complete() {
    let dir = scratch("verify");
    let (input, output, summary) = (
        dir.join("in.mcap"),
        dir.join("out.mcap"),
        dir.join("s.json"),
    );
    synth::write_log(&input, 5);
    let o = posefix(&["run", s(&input), "-o", s(&output), "--summary", s(&summary)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = posefix(&["verify", s(&output), "--summary", s(&summary)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let n = json_file(&summary)["messages_written"].as_u64().unwrap();
    let o = posefix(&["verify", s(&output), "--messages", &(n + 1).to_string()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(&format!("holds {n} messages, its summary says {}", n + 1)),
        "{}",
        stderr(&o)
    );
    let bytes = std::fs::read(&output).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 30]).unwrap();
    let o = posefix(&["verify", s(&cut), "--summary", s(&summary)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("cut.mcap is truncated or not MCAP"),
        "{}",
        stderr(&o)
    );
    let mut crc = bytes.clone();
    let at = crc.len() - 9 - 8;
    crc[at] ^= 0xff;
    std::fs::write(&cut, &crc).unwrap();
    let o = posefix(&["verify", s(&cut), "--messages", &n.to_string()]);
    assert!(stderr(&o).contains("fails its CRC"), "{}", stderr(&o));
    let o = posefix(&["verify", s(&output)]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "--summary or --messages is required"
    );
}

/// A stdout whose reader has gone, for good: one end of a socket pair with the other closed,
/// so every write fails with EPIPE at once (a pipe closed by `head` does the same, only later).
fn closed_stdout() -> std::process::Stdio {
    let (ours, theirs) = std::os::unix::net::UnixStream::pair().unwrap();
    drop(ours);
    std::process::Stdio::from(std::os::fd::OwnedFd::from(theirs))
}

#[test]
fn a_closed_stdout_ends_every_command_quietly() {
    let dir = scratch("closed-pipe");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    synth::write_log(&input, 8);
    let o = posefix(&["run", s(&input), "-o", s(&output), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for args in [
        vec!["eval", s(&output)],
        vec!["eval", s(&output), "--json"],
        vec!["run", s(&input), "-o", "-", "-q"],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_posefix"))
            .args(&args)
            .stdout(closed_stdout())
            .output()
            .unwrap();
        let err = stderr(&o);
        // before: "failed printing to stdout: Broken pipe" and a panic's exit code 101
        assert_eq!(o.status.code(), Some(0), "posefix {args:?}: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "posefix {args:?}: {err}"
        );
    }
}
