//! Process-boundary tests of `posefix eval` and `posefix plot`: on a synthetic run (and on the
//! LEGO log when ../shared/lego is there) the evaluation agrees with the run's own summary, the
//! JSON parses, the odometry is worse than the correction, the plot is a well-formed SVG or PNG
//! and the same input gives the same bytes; a file that is not a posefix output is an error.

mod support;

use support::{shared, synth};

use std::path::{Path, PathBuf};
use support::{posefix, s, stderr, stdout};

fn scratch(name: &str) -> PathBuf {
    support::scratch("eval-plot", name)
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// A synthetic log corrected by `posefix run`: (input, output, summary JSON).
fn synthetic_run(dir: &Path, scans: usize) -> (PathBuf, PathBuf, serde_json::Value) {
    let (input, output, summary) = (
        dir.join("in.mcap"),
        dir.join("out.mcap"),
        dir.join("s.json"),
    );
    synth::write_log(&input, scans);
    let o = posefix(&[
        "run",
        s(&input),
        "-o",
        s(&output),
        "--summary",
        s(&summary),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary = json(&std::fs::read_to_string(&summary).unwrap());
    (input, output, summary)
}

fn eval_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["eval"];
    all.extend_from_slice(args);
    all.push("--json");
    let o = posefix(&all);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    json(&stdout(&o))
}

#[test]
fn eval_agrees_with_the_run_summary() {
    let dir = scratch("summary");
    let (_, output, summary) = synthetic_run(&dir, 30);
    let e = eval_json(&[s(&output)]);
    assert_eq!(e["pose_topic"], "/posefix/pose");
    assert_eq!(e["truth_type"], "geometry_msgs/msg/PointStamped");
    assert_eq!(e["truth_has_heading"], false);
    assert_eq!(e["scans"]["aligned"], 30);
    assert_eq!(e["scans"]["corrected"], summary["scans_corrected"]);
    for (which, key) in [
        ("corrected", "error_corrected"),
        ("odometry", "error_odometry"),
    ] {
        let ape = &e[which]["ape"]["translation_m"];
        let sum = &summary[key];
        assert_eq!(e[which]["matched"], sum["matched"], "{which}");
        // the stamps coincide: nearest-stamp matching and the run's interpolation agree
        for (a, b) in [("mean", "mean"), ("rmse", "rms"), ("max", "max")] {
            assert!(
                (f(&ape[a]) - f(&sum[b])).abs() < 1e-9,
                "{which} {a}: eval {} summary {}",
                ape[a],
                sum[b]
            );
        }
        let rpe = &e[which]["rpe"];
        assert_eq!(rpe["frame"], "map");
        assert_eq!(f(&rpe["delta_m"]), 1.0);
        assert!(rpe["translation_m"]["n"].as_u64().unwrap() >= 2, "{rpe}");
    }
    let (c, o) = (&e["corrected"], &e["odometry"]);
    assert!(f(&o["ape"]["translation_m"]["rmse"]) > f(&c["ape"]["translation_m"]["rmse"]));
    assert!(f(&o["ape"]["translation_m"]["mean"]) > f(&c["ape"]["translation_m"]["mean"]));
    assert!(f(&o["rpe"]["translation_m"]["rmse"]) > f(&c["rpe"]["translation_m"]["rmse"]));
    // the odometry is 5 % short: over 1 m of path it is about 5 cm behind
    let rpe_odom = f(&o["rpe"]["translation_m"]["mean"]);
    assert!((rpe_odom - 0.05).abs() < 0.01, "odometry RPE {rpe_odom}");
    assert!(f(&e["gain"]["ape_rmse"]) > 1.0);

    // the text report says the same in one line
    let o = posefix(&["eval", s(&output)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    let gain = format!("{:.1}x", f(&e["gain"]["ape_rmse"]));
    assert!(text.contains("APE RMSE") && text.contains(&gain), "{text}");
    assert!(text.contains("RPE translation"), "{text}");
}

#[test]
fn a_truth_with_heading_gives_heading_errors() {
    let dir = scratch("heading");
    let (_, output, _) = synthetic_run(&dir, 20);
    // the corrected poses against themselves: a PoseWithCovarianceStamped truth, no error
    let e = eval_json(&[s(&output), "--truth", "/posefix/pose", "--delta", "0.5"]);
    assert_eq!(e["truth_has_heading"], true);
    let c = &e["corrected"];
    assert_eq!(c["matched"], 20);
    assert!(f(&c["ape"]["translation_m"]["max"]) < 1e-12);
    assert!(f(&c["ape"]["heading_deg"]["max"]) < 1e-9);
    assert_eq!(c["rpe"]["frame"], "local");
    assert!(f(&c["rpe"]["rotation_deg"]["max"]) < 1e-9);
    // the odometry, wrong in length only on a straight drive, differs from the corrected
    // headings only by the fits' noise
    assert!(f(&e["odometry"]["ape"]["heading_deg"]["max"]) < 1.0);
    assert!(f(&e["odometry"]["ape"]["translation_m"]["max"]) > 0.05);
    // a corrected error of 0: no gain ratio
    assert!(e["gain"].is_null(), "{}", e["gain"]);
}

#[test]
fn max_dt_decides_the_matches() {
    let dir = scratch("max-dt");
    let (_, output, _) = synthetic_run(&dir, 10);
    let e = eval_json(&[s(&output), "--max-dt", "0"]);
    assert_eq!(e["corrected"]["matched"], 10);
    assert_eq!(f(&e["max_dt_s"]), 0.0);
}

fn png_size(png: &[u8]) -> (u32, u32) {
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&png[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&png[16..20]), be(&png[20..24]))
}

#[test]
fn plot_writes_svg_and_png() {
    let dir = scratch("plot");
    let (_, output, _) = synthetic_run(&dir, 30);
    let svg_path = dir.join("run.svg");
    let o = posefix(&["plot", s(&output), "-o", s(&svg_path)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg "), "{}", &svg[..80.min(svg.len())]);
    assert!(svg.trim_end().ends_with("</svg>"));
    for label in [
        "ground truth",
        "odometry alone",
        "corrected",
        "landmarks",
        "x [m]",
        "y [m]",
        "time [s]",
        "pairs",
    ] {
        assert!(svg.contains(label), "no legend or axis label {label}");
    }
    for class in [
        "truth",
        "odometry",
        "corrected",
        "error-corrected",
        "error-odometry",
        "pairs-corrected",
    ] {
        assert!(
            svg.contains(&format!("<path class=\"{class}\" d=\"M")),
            "no path {class}"
        );
    }
    assert!(svg.contains("scans corrected"), "no summary in the title");
    // as many opening as closing groups, and every tag closed
    assert_eq!(svg.matches("<g").count(), svg.matches("</g>").count());
    assert_eq!(svg.matches('<').count(), svg.matches('>').count());
    // the same input gives the same bytes
    let again = dir.join("again.svg");
    let o = posefix(&["plot", s(&output), "-o", s(&again)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read(&again).unwrap(), svg.as_bytes());

    let png_path = dir.join("run.png");
    let o = posefix(&["plot", s(&output), "-o", s(&png_path)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let png = std::fs::read(&png_path).unwrap();
    let (w, h) = png_size(&png);
    assert_eq!(w, 1000);
    assert!((600..3000).contains(&h), "height {h}");
    let png2 = dir.join("run2.png");
    assert_eq!(
        posefix(&["plot", s(&output), "-o", s(&png2)]).status.code(),
        Some(0)
    );
    assert_eq!(std::fs::read(&png2).unwrap(), png);
}

#[test]
fn a_file_without_posefix_poses_is_an_error() {
    let dir = scratch("errors");
    let (input, output, _) = synthetic_run(&dir, 5);
    for cmd in [
        vec!["eval", s(&input)],
        vec!["plot", s(&input), "-o", "never.svg"],
    ] {
        let o = posefix(&cmd);
        assert_eq!(o.status.code(), Some(1), "{cmd:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("/posefix/pose") && err.contains("posefix run"),
            "{err}"
        );
    }
    assert!(!Path::new("never.svg").exists());
    // no truth on the topic named
    let o = posefix(&["eval", s(&output), "--truth", "/nothing"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no ground truth on /nothing"),
        "{}",
        stderr(&o)
    );
    // a topic of the wrong type
    let o = posefix(&["eval", s(&output), "--truth", "/scan"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("LaserScan"), "{}", stderr(&o));
    // not MCAP
    let text = dir.join("x.txt");
    std::fs::write(&text, "hello").unwrap();
    let o = posefix(&["eval", s(&text)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not an MCAP file"), "{}", stderr(&o));
    // bad parameters
    let o = posefix(&["eval", s(&output), "--delta", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--delta"), "{}", stderr(&o));
    // usage
    assert_eq!(posefix(&["plot", s(&output)]).status.code(), Some(2));
}

#[test]
fn lego_log_figures() {
    let Some(lego) = shared::lego("lego_log_figures") else {
        return;
    };
    let dir = scratch("lego");
    let (input, output) = (dir.join("lego.mcap"), dir.join("out.mcap"));
    let o = posefix(&["import", "lego", s(&lego), "-o", s(&input)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = posefix(&[
        "run",
        "--method",
        "lecture",
        s(&input),
        "-o",
        s(&output),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let e = eval_json(&[s(&output)]);
    let mm = |v: &serde_json::Value| f(v) * 1e3;
    // the README's figures: mean 81.7 / rms 91.3 / max 235.0 mm corrected, 542.7 / 731.5 mm
    // odometry alone, 268 of 278 scans corrected
    let c = &e["corrected"]["ape"]["translation_m"];
    let o = &e["odometry"]["ape"]["translation_m"];
    assert_eq!(c["n"], 278);
    for (got, want) in [
        (mm(&c["mean"]), 81.7),
        (mm(&c["rmse"]), 91.3),
        (mm(&c["max"]), 235.0),
        (mm(&o["mean"]), 542.7),
        (mm(&o["rmse"]), 731.5),
    ] {
        assert!((got - want).abs() < 0.1, "{got} mm, expected {want} mm");
    }
    assert_eq!(e["scans"]["corrected"], 268);
    assert_eq!(e["scans"]["aligned"], 278);
    assert!(f(&e["gain"]["ape_rmse"]) > 7.5);
    let png = dir.join("lego.png");
    let o = posefix(&["plot", s(&output), "-o", s(&png)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (w, _) = png_size(&std::fs::read(&png).unwrap());
    assert_eq!(w, 1000);
}

/// eval and plot read the outputs of every family: a simulated log written in each family
/// gives the same evaluation, and a plot.
#[test]
fn eval_and_plot_read_every_family() {
    let dir = scratch("families");
    let mut evals = Vec::new();
    for family in ["ros2", "foxglove-json", "foxglove-protobuf"] {
        let (log, out) = (
            dir.join(format!("{family}.mcap")),
            dir.join(format!("{family}.out.mcap")),
        );
        let sim = [
            "simulate",
            "-o",
            s(&log),
            "--scans",
            "200",
            "--seed",
            "2",
            "--family",
            family,
        ];
        assert_eq!(posefix(&sim).status.code(), Some(0));
        let o = posefix(&["run", s(&log), "-o", s(&out), "-q"]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        evals.push((family, eval_json(&[s(&out)])));
        let svg = dir.join(format!("{family}.svg"));
        let o = posefix(&["plot", s(&out), "-o", s(&svg)]);
        assert_eq!(o.status.code(), Some(0), "{family}: {}", stderr(&o));
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(
            text.starts_with("<svg") || text.starts_with("<?xml"),
            "{family}"
        );
    }
    let (_, ros) = &evals[0];
    let ape = |e: &serde_json::Value, of: &str, what: &str| e[of]["ape"][what]["rmse"].clone();
    assert!(f(&ape(ros, "corrected", "translation_m")) < 0.05, "{ros}");
    for (family, e) in &evals[1..] {
        for of in ["corrected", "odometry"] {
            for what in ["translation_m", "heading_deg"] {
                let (a, b) = (f(&ape(e, of, what)), f(&ape(ros, of, what)));
                assert!(
                    (a - b).abs() < 1e-5,
                    "{family} {of} {what}: APE {a} against {b}"
                );
            }
            assert_eq!(e[of]["matched"], ros[of]["matched"], "{family} {of}");
        }
        assert_eq!(e["scans"], ros["scans"], "{family}");
        assert_eq!(e["truth_type"], "foxglove.PoseInFrame");
    }
}

/// A channel eval does not read may have a schema posefix cannot decode: eval goes on.
#[test]
fn eval_ignores_an_undecodable_schema_it_does_not_need() {
    let dir = scratch("undecodable");
    let (log, out, odd) = (
        dir.join("in.mcap"),
        dir.join("out.mcap"),
        dir.join("odd.mcap"),
    );
    let sim = [
        "simulate",
        "-o",
        s(&log),
        "--scans",
        "50",
        "--family",
        "foxglove-protobuf",
    ];
    assert_eq!(posefix(&sim).status.code(), Some(0));
    let o = posefix(&["run", s(&log), "-o", s(&out), "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // the output, and a second scan channel whose schema data is no FileDescriptorSet
    let bytes = std::fs::read(&out).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(&odd).unwrap());
    let mut w = mcap::WriteOptions::new().profile("").create(file).unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    let schema = w
        .add_schema("foxglove.LaserScan", "protobuf", b"not a descriptor")
        .unwrap();
    let channel = w
        .add_channel(schema, "/scan_other", "protobuf", &Default::default())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: channel,
        sequence: 1,
        log_time: 1,
        publish_time: 1,
    };
    w.write_to_known_channel(&header, b"").unwrap();
    w.finish().unwrap();
    let (a, b) = (eval_json(&[s(&out)]), eval_json(&[s(&odd)]));
    assert_eq!(a["corrected"], b["corrected"]);
}

/// README.md, `posefix simulate`: on its logs `posefix run` gets the position "to about 5 mm
/// mean (35 mm max) against the ground truth, from odometry drifting by metres (`simulate -o
/// sim.mcap --scans 2000 && run sim.mcap -o out.mcap`: corrected mean 5.1 mm, odometry alone
/// 2.9 m)". That command, here, with the summary's figures and eval's reading of the output.
/// Simulation and run are deterministic for the (default) seed, so the printed figures must
/// round to the README's: ±0.05 mm on the mean, ±0.05 m on the odometry; "about 35 mm" is
/// taken as 35 to the nearest 5 mm (±2.5 mm; it is 33.9). A correction that loses a landmark,
/// pairs wrongly or feeds back badly is off by far more, as the odometry alone shows.
#[test]
fn the_readme_figures_of_the_simulated_drive() {
    let dir = scratch("readme-sim");
    let (log, out, summary) = (
        dir.join("sim.mcap"),
        dir.join("out.mcap"),
        dir.join("s.json"),
    );
    let o = posefix(&["simulate", "-o", s(&log), "--scans", "2000"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = posefix(&[
        "run",
        "--method",
        "lecture",
        s(&log),
        "-o",
        s(&out),
        "--summary",
        s(&summary),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j = json(&std::fs::read_to_string(&summary).unwrap());
    let within = |what: &str, got: f64, want: f64, tol: f64| {
        assert!(
            (got - want).abs() <= tol + 1e-9,
            "{what}: {got:.4}, README.md says {want} (tolerance {tol})"
        );
    };
    assert_eq!(j["scans"], 2000, "{j}");
    assert_eq!(j["scans_corrected"], 2000, "{j}");
    assert_eq!(j["error_corrected"]["matched"], 2000, "{j}");
    let mean_mm = f(&j["error_corrected"]["mean"]) * 1e3;
    let max_mm = f(&j["error_corrected"]["max"]) * 1e3;
    within("corrected mean, mm", mean_mm, 5.1, 0.05);
    within("corrected max, mm", max_mm, 35.0, 2.5);
    within(
        "odometry alone mean, m",
        f(&j["error_odometry"]["mean"]),
        2.9,
        0.05,
    );
    // the line the run prints
    assert!(
        stderr(&o).contains("error vs ground truth, corrected: mean 5.1 mm"),
        "{}",
        stderr(&o)
    );
    // posefix eval reads the same from the output
    let e = eval_json(&[s(&out)]);
    let c = &e["corrected"]["ape"]["translation_m"];
    assert_eq!(c["n"], 2000);
    within("eval: corrected mean, mm", f(&c["mean"]) * 1e3, 5.1, 0.05);
    within("eval: corrected max, mm", f(&c["max"]) * 1e3, 35.0, 2.5);
    within(
        "eval: odometry mean, m",
        f(&e["odometry"]["ape"]["translation_m"]["mean"]),
        2.9,
        0.05,
    );
}
